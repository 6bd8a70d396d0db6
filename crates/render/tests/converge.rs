//! Convergence studies on scenes with a closed-form answer (scenes/README.md),
//! and the known-answer table read from scenes/expected.json.

use std::path::PathBuf;

use bvh_scene::{LoadOptions, Scene};
use glam::Vec3;
use render::converge::{
    ConvergeConfig, Coverage, KnownScene, Mask, Method, Reference, Target, classify_pixels,
    run_convergence,
};
use render::{
    Film, IntegratorKind, PixelRect, RenderControl, RenderSettings, SamplerKind, Strategy,
};

fn scenes_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

fn expected_json() -> String {
    std::fs::read_to_string(scenes_dir().join("expected.json")).expect("scenes/expected.json")
}

fn load(name: &str) -> Scene {
    Scene::load(&scenes_dir().join(name), &LoadOptions::default()).expect("scene loads")
}

fn known(name: &str) -> KnownScene {
    KnownScene::from_expected(&expected_json(), name)
        .unwrap()
        .unwrap_or_else(|| panic!("{name} has a known answer"))
}

fn uniform(t: Result<Target, String>) -> f32 {
    match t {
        Ok(Target::Uniform(v)) => {
            assert!(v.x == v.y && v.y == v.z);
            v.x
        }
        other => panic!("expected a uniform answer, got {other:?}"),
    }
}

const PATH: Method = Method::new(IntegratorKind::Path, Strategy::Cosine);
const DIRECT: Method = Method::new(IntegratorKind::Direct, Strategy::Cosine);
const HEMI: Method = Method::new(IntegratorKind::Hemisphere, Strategy::Cosine);

#[test]
fn known_answers_follow_expected_json() {
    let b = known("box-emissive.gltf");
    assert_eq!(uniform(b.answer(PATH, None)), 1.0);
    assert_eq!(uniform(b.answer(PATH, Some(2))), 0.75);
    assert_eq!(uniform(b.answer(PATH, Some(3))), 0.875);
    assert_eq!(uniform(b.answer(DIRECT, None)), 0.75);
    assert_eq!(uniform(b.answer(HEMI, None)), 0.75);

    let f = known("furnace.gltf");
    match f.answer(PATH, None) {
        Ok(Target::HitMiss { hit, background }) => {
            assert_eq!(hit, Vec3::splat(0.8));
            assert_eq!(background, Vec3::ONE);
        }
        other => panic!("furnace: {other:?}"),
    }

    let s = known("sphere-inside-point.gltf");
    assert_eq!(uniform(s.answer(DIRECT, None)), 0.5);
    assert_eq!(uniform(s.answer(PATH, None)), 1.0);
    assert_eq!(uniform(s.answer(PATH, Some(3))), 0.75);
    assert!(s.answer(HEMI, None).is_err());

    for name in ["cornell-box-point.gltf", "lecture-point.gltf"] {
        assert!(matches!(
            known(name).answer(DIRECT, None),
            Ok(Target::Probe { .. })
        ));
        assert!(known(name).answer(PATH, None).is_err());
    }
    assert!(
        KnownScene::from_expected(&expected_json(), "cornell-box.gltf")
            .unwrap()
            .is_none()
    );
}

/// `path` with the independent sampler on box-emissive.gltf (every pixel 1.0):
/// the fitted slope of ln RMSE against ln spp is −0.5 ± 0.1, and the error falls
/// from level to level.
///
/// Tolerance. The path estimator is unbiased here (Russian roulette is unbiased;
/// float error ~1e-7 ≪ the RMSE ≥ ~3e-3 at 256 spp), so `E[MSE(n)] = σ̄²/n` and
/// ln RMSE = −½ ln n + c + noise. Over P independent pixels (the scene is grey: a
/// pixel's R, G, B are one value, so P = 32², not 3P) the MSE estimate has relative
/// standard deviation `sqrt((κₙ − 1)/P)` with κₙ = 3 + (κ − 3)/n the kurtosis of
/// the mean of n samples (κ that of one sample), so
/// `sdⱼ = sd(ln RMSE at nⱼ) ≈ ½·sqrt((κₙⱼ − 1)/P)` — 1/sqrt(2P) = 0.022 for Gaussian
/// errors. Path samples are heavy-tailed (roulette weights, long paths), so κ is
/// measured here from the single-sample image (the level-0 render itself), not
/// assumed. The levels use independent seeds, so the OLS slope
/// `Σ (xⱼ − x̄) yⱼ / Sxx` (xⱼ = ln nⱼ) has
/// `SE = sqrt(Σ (xⱼ − x̄)² sdⱼ²) / Sxx`. The test asserts 5·SE ≤ 0.1 (so ±0.1 is a
/// ≥ 5σ band: it fails only if the convergence rate itself is wrong) and then
/// the slope. Monotone: between consecutive levels E[ln(RMSEⱼ₊₁/RMSEⱼ)] = −½ ln 2
/// = −0.347 with sd `sqrt(sdⱼ² + sdⱼ₊₁²)`; each step must stay below
/// −0.347 + 5 sd (which is < 0 whenever 5 sd < 0.347: then "strictly decreasing").
#[test]
fn path_on_the_emissive_box_converges_at_minus_one_half() {
    let scene = load("box-emissive.gltf");
    let settings = RenderSettings {
        width: Some(32),
        height: Some(32),
        sampler: SamplerKind::Independent,
        seed: 7,
        ..RenderSettings::default()
    };
    let config = ConvergeConfig {
        settings: settings.clone(),
        methods: vec![PATH],
        spp_max: 256,
        mask: Mask::All,
    };
    let reference = Reference::Known(known("box-emissive.gltf"));
    let control = RenderControl::default();
    let report =
        run_convergence(&scene, "box-emissive.gltf", &config, &reference, &control).unwrap();
    let m = &report.methods[0];
    assert!(m.skipped.is_none());
    let p = (32 * 32) as f64;
    assert_eq!(m.pixels, 32 * 32);
    let spps: Vec<u32> = m.levels.iter().map(|l| l.spp).collect();
    assert_eq!(spps, vec![1, 2, 4, 8, 16, 32, 64, 128, 256]);

    // κ of one sample: the spp-1 render with level 0's seed, errors against 1.0.
    let one = render::render(
        &scene,
        &RenderSettings {
            spp: 1,
            integrator: IntegratorKind::Path,
            ..settings
        },
        &control,
    )
    .unwrap();
    let beauty = one.film.layer("").unwrap();
    let (mut m2, mut m4) = (0.0f64, 0.0f64);
    for i in 0..32 * 32 {
        let e = f64::from(beauty.pixel(i)[0]) - 1.0;
        m2 += e * e / p;
        m4 += e.powi(4) / p;
    }
    let kappa = m4 / (m2 * m2);
    let sd: Vec<f64> = spps
        .iter()
        .map(|&n| 0.5 * ((3.0 + (kappa - 3.0) / f64::from(n) - 1.0).max(0.0) / p).sqrt())
        .collect();
    let x: Vec<f64> = spps.iter().map(|&n| f64::from(n).ln()).collect();
    let xm = x.iter().sum::<f64>() / x.len() as f64;
    let sxx: f64 = x.iter().map(|v| (v - xm).powi(2)).sum();
    let se = x
        .iter()
        .zip(&sd)
        .map(|(v, s)| (v - xm).powi(2) * s * s)
        .sum::<f64>()
        .sqrt()
        / sxx;
    let fit = m.fit_spp.unwrap();
    eprintln!(
        "{}\nkurtosis {kappa:.2}, derived slope SE {se:.4}",
        report.to_markdown()
    );
    assert!(5.0 * se <= 0.1, "the test cannot resolve ±0.1: SE {se}");
    assert!(
        (fit.slope + 0.5).abs() <= 0.1,
        "slope {} ± {} (derived SE {se})",
        fit.slope,
        fit.slope_std_error
    );
    let half_ln2 = 0.5 * std::f64::consts::LN_2;
    for (j, w) in m.levels.windows(2).enumerate() {
        let step = (w[1].rmse / w[0].rmse).ln();
        let bound = -half_ln2 + 5.0 * (sd[j].powi(2) + sd[j + 1].powi(2)).sqrt();
        assert!(
            step < bound,
            "RMSE {} spp {} → {} spp {}: ln ratio {step} ≥ {bound}",
            w[0].spp,
            w[0].rmse,
            w[1].spp,
            w[1].rmse
        );
    }
    // Every output lists every level.
    assert_eq!(report.to_csv().lines().count(), 1 + 9);
    assert!(report.to_markdown().contains("| path | 256 |"));
}

/// A reference image that holds the constant gives the very same errors as the
/// constant (the renders are deterministic per seed); NaN pixels are excluded.
#[test]
fn reference_image_equals_the_constant_and_excludes_nan() {
    let scene = load("box-emissive.gltf");
    let config = ConvergeConfig {
        settings: RenderSettings {
            width: Some(16),
            height: Some(16),
            ..RenderSettings::default()
        },
        methods: vec![PATH],
        spp_max: 4,
        mask: Mask::All,
    };
    let control = RenderControl::default();
    let constant = run_convergence(
        &scene,
        "box",
        &config,
        &Reference::Constant(Vec3::ONE),
        &control,
    )
    .unwrap();
    let rect = PixelRect {
        x0: 0,
        y0: 0,
        x1: 16,
        y1: 16,
    };
    let mut film = Film::with_standard_layers(16, 16, rect);
    film.layers[0].data.fill(1.0);
    let image = run_convergence(
        &scene,
        "box",
        &config,
        &Reference::Image(Box::new(film.clone())),
        &control,
    )
    .unwrap();
    // Same seeds, same renders: the same errors (the seconds differ, of course).
    let errs = |r: &render::ConvergeReport| -> Vec<(u32, f64, f64)> {
        r.methods[0]
            .levels
            .iter()
            .map(|l| (l.spp, l.rmse, l.rel_mse))
            .collect()
    };
    assert_eq!(errs(&constant), errs(&image));
    film.layers[0].pixel_mut(5)[0] = f32::NAN;
    let masked = run_convergence(
        &scene,
        "box",
        &config,
        &Reference::Image(Box::new(film)),
        &control,
    )
    .unwrap();
    assert_eq!(masked.methods[0].pixels, 16 * 16 - 1);
}

/// In the closed emissive box the incident radiance is uniform (Le·Σρᵏ), so
/// cosine (= Lambert BRDF) sampling gives f·cos/pdf·L = ρ·L for every direction:
/// an exact estimator, reported as such with no slope; uniform sampling is not
/// (f·cos/pdf = 2ρ cos θ varies). (In the furnace cosine sampling is exact only
/// up to the rare shading-normal directions that re-hit the sphere.)
#[test]
fn exact_estimators_are_reported_without_a_slope() {
    let scene = load("box-emissive.gltf");
    let config = ConvergeConfig {
        settings: RenderSettings {
            width: Some(16),
            height: Some(16),
            ..RenderSettings::default()
        },
        methods: vec![
            HEMI,
            Method::new(IntegratorKind::Hemisphere, Strategy::Brdf),
            Method::new(IntegratorKind::Hemisphere, Strategy::Uniform),
        ],
        spp_max: 16,
        mask: Mask::All,
    };
    let reference = Reference::Known(known("box-emissive.gltf"));
    let report = run_convergence(
        &scene,
        "box",
        &config,
        &reference,
        &RenderControl::default(),
    )
    .unwrap();
    let exact: Vec<bool> = report.methods.iter().map(|m| m.zero_variance).collect();
    assert_eq!(exact, vec![true, true, false]);
    assert!(report.methods[0].fit_spp.is_none() && report.methods[2].fit_spp.is_some());
    assert!(report.to_markdown().contains("zero-variance estimator"));
    assert_eq!(report.series_spp().len(), 1);
}

/// The furnace's pixel classes match the sphere's projected disc: its outline lies
/// at angular radius 0.252386–0.252680 rad (scenes/README.md), i.e. at raster
/// radius r = tan(θ)/tan(yfov/2)·H/2 from the centre; a 5×5 grid over the pixel
/// ± ½ pixel sees a single class exactly when the whole 2×2-pixel square is on one
/// side. So `hit` pixels lie within r_out + 0 and beyond r_in − √2 (none missing
/// inside), `background` ones beyond r_in − √2, and the count of hits is bracketed
/// by the disc areas π(r_in − √2)² … π r_out².
#[test]
fn furnace_pixels_split_into_sphere_background_and_silhouette() {
    let scene = load("furnace.gltf");
    let n = 64u32;
    let settings = RenderSettings {
        width: Some(n),
        height: Some(n),
        ..RenderSettings::default()
    };
    let (w, h, cov) = classify_pixels(&scene, &settings).unwrap();
    assert_eq!((w, h), (n, n));
    let half_tan = (std::f64::consts::FRAC_PI_4 / 2.0).tan();
    let radius = |theta: f64| theta.tan() / half_tan * f64::from(n) / 2.0;
    let (r_in, r_out) = (radius(0.252386), radius(0.252680));
    let mut hits = 0usize;
    for (i, c) in cov.iter().enumerate() {
        let x = (i as u32 % n) as f64 + 0.5 - f64::from(n) / 2.0;
        let y = (i as u32 / n) as f64 + 0.5 - f64::from(n) / 2.0;
        let d = (x * x + y * y).sqrt();
        match c {
            Coverage::Hit => {
                hits += 1;
                assert!(d <= r_out, "hit pixel at distance {d} > {r_out}");
            }
            Coverage::Background => assert!(d >= r_in - 2f64.sqrt(), "background at {d}"),
            Coverage::Mixed => assert!(
                d >= r_in - 2.0 * 2f64.sqrt() && d <= r_out + 2.0 * 2f64.sqrt(),
                "silhouette pixel at {d}, outline at {r_in}…{r_out}"
            ),
        }
    }
    let pi = std::f64::consts::PI;
    let lo = pi * (r_in - 2.0 * 2f64.sqrt()).powi(2);
    let hi = pi * r_out.powi(2);
    assert!(
        (lo..=hi).contains(&(hits as f64)),
        "{hits} hits not in {lo}…{hi}"
    );
}

/// The furnace study runs every default method, masks the sphere, and writes
/// every output (Markdown, CSV, JSON, two PNG plots).
#[test]
fn furnace_study_writes_tables_and_plots() {
    let scene = load("furnace.gltf");
    let config = ConvergeConfig {
        settings: RenderSettings {
            width: Some(24),
            height: Some(24),
            ..RenderSettings::default()
        },
        methods: Method::DEFAULT.to_vec(),
        spp_max: 8,
        mask: Mask::Hit,
    };
    let report = run_convergence(
        &scene,
        "furnace.gltf",
        &config,
        &Reference::Known(known("furnace.gltf")),
        &RenderControl::default(),
    )
    .unwrap();
    assert_eq!(report.methods.len(), 5);
    for m in &report.methods {
        assert!(m.skipped.is_none(), "{}: {:?}", m.method, m.skipped);
        assert_eq!(m.levels.len(), 4);
        assert!(m.pixels > 0 && m.pixels < 24 * 24);
        assert!(m.levels.iter().all(|l| l.rmse.is_finite()));
        // No slope is fitted exactly when the errors are at float round-off.
        assert_eq!(m.fit_spp.is_none(), m.zero_variance, "{}", m.method);
    }
    let dir = std::env::temp_dir().join(format!("render-converge-test-{}", std::process::id()));
    let files = report.write_all(&dir).unwrap();
    assert_eq!(files.len(), 5);
    let csv = std::fs::read_to_string(dir.join("converge.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 5 * 4);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("converge.json")).unwrap()).unwrap();
    assert_eq!(json["methods"].as_array().unwrap().len(), 5);
    let png = image::open(dir.join("converge.png")).unwrap();
    assert_eq!(
        (png.width(), png.height()),
        (render::plot::PLOT_WIDTH, render::plot::PLOT_HEIGHT)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `render bench`'s suite on a tiny configuration: every group and every figure
/// is in the table (no timing is asserted: timings are not test material).
#[test]
fn bench_suite_tiny_has_every_row() {
    use render::bench_suite::{BenchConfig, SuiteSize, default_assets_dir, run_suite};
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let env = std::env::var("RENDER_ASSETS").ok();
    let mut config = BenchConfig::new(
        SuiteSize::Tiny,
        scenes_dir(),
        Some(default_assets_dir(&repo, env.as_deref())),
    );
    config.threads = 2;
    let bunny = config.bunny().is_some();
    if !bunny {
        eprintln!("bunny.glb not found (RENDER_ASSETS or ../shared/assets): its rows are skipped");
    }
    let report = run_suite(&config, &|_| {}, &Default::default()).unwrap();
    assert!(!report.stopped);
    let count = |group: &str, metric: &str| {
        report
            .figures
            .iter()
            .filter(|f| f.group == group && f.metric == metric)
            .count()
    };
    let meshes = 1 + usize::from(bunny);
    for metric in ["build s", "Mtris/s", "bytes/tri"] {
        assert_eq!(
            count("BVH build", metric),
            meshes * config.presets.len(),
            "{metric}"
        );
    }
    for metric in ["closest-hit Mrays/s", "occlusion Mrays/s"] {
        // primary + random, 1 thread + all threads.
        assert_eq!(count("Traversal", metric), meshes * 2 * 2, "{metric}");
    }
    for metric in ["eval ns/op", "sample ns/op"] {
        assert_eq!(count("BRDF", metric), 2, "{metric}");
    }
    assert_eq!(count("Cornell box", "Msamples/s"), 2 * 2);
    assert_eq!(count("Cornell box", "Mrays/s"), 2 * 2);
    assert_eq!(count("Cornell box", "parallel efficiency %"), 2);
    assert!(
        report
            .figures
            .iter()
            .all(|f| f.value.is_finite() && f.value > 0.0)
    );
    let md = report.to_markdown();
    assert!(md.starts_with("Machine: "));
    assert_eq!(
        md.lines()
            .filter(|l| l.starts_with("| ") && !l.starts_with("| group"))
            .count(),
        report.figures.len()
    );
    assert_eq!(md.contains("bunny skipped"), !bunny);
}

/// The suite stopped by its cancel flag (set from the progress callback as
/// the `path` warm-up render is announced, so that render starts cancelled
/// and comes back partial) keeps every figure measured before: the builds,
/// the traversal, the BRDFs and the Cornell box's `direct` rows; the `path`
/// rows are left out, not filled from the cut-short render, and the report
/// says it was stopped. It fails if a partial render's figures are kept or
/// the stop discards the report.
#[test]
fn bench_suite_stopped_keeps_the_figures_measured() {
    use render::bench_suite::{BenchConfig, SuiteSize, run_suite};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let mut config = BenchConfig::new(SuiteSize::Tiny, scenes_dir(), None);
    config.threads = 2;
    let cancel = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&cancel);
    let on_step = move |what: &str| {
        if what.starts_with("Cornell box: path warm-up") {
            flag.store(true, Ordering::Relaxed);
        }
    };
    let report = run_suite(&config, &on_step, &cancel).unwrap();
    assert!(report.stopped);
    let rows = |group: &str, needle: &str| {
        report
            .figures
            .iter()
            .filter(|f| f.group == group && f.subject.contains(needle))
            .count()
    };
    assert!(rows("BVH build", "") > 0);
    assert!(rows("Traversal", "") > 0);
    assert!(rows("BRDF", "") > 0);
    // direct: Msamples/s and Mrays/s at 1 and 2 threads, and the efficiency.
    assert_eq!(rows("Cornell box", "direct"), 5);
    assert_eq!(rows("Cornell box", "path"), 0);
    assert!(report.to_markdown().contains("**Partial**"));
}

/// A study stopped by its control's cancel flag (set here from the progress
/// callback once the 4-spp level's last sample is in) keeps the levels
/// completed before the stop, equal bit for bit to those of the study that
/// ends at 4 spp; the 8-spp level (which rendered nothing) is left out, the
/// report says where it stopped, and the methods after it are skipped. It
/// fails if the stop discards the study (as it did before: an error) or keeps
/// the stopped level.
#[test]
fn a_stopped_study_keeps_the_levels_done() {
    let scene = load("box-emissive.gltf");
    let config = ConvergeConfig {
        settings: RenderSettings {
            width: Some(24),
            height: Some(24),
            sampler: SamplerKind::Independent,
            seed: 3,
            threads: Some(2),
            ..RenderSettings::default()
        },
        methods: vec![DIRECT, PATH],
        spp_max: 64,
        mask: Mask::All,
    };
    let reference = Reference::Known(known("box-emissive.gltf"));
    let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = std::sync::Arc::clone(&cancel);
    let control = RenderControl {
        cancel,
        progress: Some(Box::new(move |done, total| {
            if total == 4 * 24 * 24 && done == total {
                flag.store(true, std::sync::atomic::Ordering::Relaxed);
            }
        })),
    };
    let stopped = run_convergence(&scene, "box", &config, &reference, &control).unwrap();
    let upto4 = ConvergeConfig {
        spp_max: 4,
        methods: vec![DIRECT],
        ..config.clone()
    };
    let full =
        run_convergence(&scene, "box", &upto4, &reference, &RenderControl::default()).unwrap();
    let at = stopped.stopped.as_ref().expect("marked as stopped");
    assert_eq!((at.method.as_str(), at.spp), ("direct", 8));
    assert!(full.stopped.is_none());
    let (d, want) = (&stopped.methods[0], &full.methods[0]);
    let spps: Vec<u32> = d.levels.iter().map(|l| l.spp).collect();
    assert_eq!(spps, [1, 2, 4]);
    for (a, b) in d.levels.iter().zip(&want.levels) {
        assert_eq!(a.rmse.to_bits(), b.rmse.to_bits(), "{} spp", a.spp);
        assert_eq!(a.samples, b.samples);
    }
    assert!(d.fit_spp.is_some());
    assert_eq!(stopped.methods.len(), 2);
    assert!(stopped.methods[1].skipped.is_some());
    assert!(stopped.methods[1].levels.is_empty());
    assert!(stopped.to_markdown().contains("**Partial**"));
}
