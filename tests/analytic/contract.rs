//! The render library's contract beyond known answers: cancellation and time
//! limits, `compare()`'s layers and metrics, the lecture-point probe, pixel
//! filters, non-finite samples, and which integrators coincide.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use glam::{DVec3, Vec3};
use render::camera::{CameraModel, resolve_resolution};
use render::renderer::probe_ray;
use render::{
    CropWindow, Film, IntegratorKind, Layer, PixelFilter, RenderControl, RenderSettings,
    RenderStatus, SamplerKind, compare, diff_films,
};
use serde_json::Value;

use crate::common::{Z, load, region_mean, render, scene_path, temp_dir};

fn bits(l: &Layer) -> Vec<u32> {
    l.data.iter().map(|v| v.to_bits()).collect()
}

/// Every pixel of a partial render is either untouched (`samples = 0`, every
/// layer 0, finite) or, with `n` samples (the end of one of the render's
/// waves), bit-identical in every layer to the complete render at `n` spp
/// (`full(n)`): a sample's value depends on its index, not on the spp.
/// Returns the number of rendered pixels.
fn check_partial(partial: &Film, full: &dyn Fn(u32) -> Film) -> usize {
    let n = partial.data_window.area();
    let samples = partial.layer("samples").expect("samples");
    let mut counts: Vec<u32> = (0..n).map(|p| samples.pixel(p)[0] as u32).collect();
    counts.sort_unstable();
    counts.dedup();
    let fulls: Vec<(u32, Film)> = counts
        .into_iter()
        .filter(|&c| c > 0)
        .map(|c| (c, full(c)))
        .collect();
    let mut rendered = 0;
    for p in 0..n {
        let count = samples.pixel(p)[0] as u32;
        if count == 0 {
            for l in &partial.layers {
                assert!(
                    l.pixel(p).iter().all(|v| *v == 0.0),
                    "unrendered pixel {p} has layer `{}` = {:?}",
                    l.name,
                    l.pixel(p)
                );
            }
        } else {
            rendered += 1;
            let Some((_, full)) = fulls.iter().find(|(c, _)| *c == count) else {
                unreachable!("every count has its render");
            };
            assert_eq!(partial.data_window, full.data_window);
            for (a, b) in partial.layers.iter().zip(&full.layers) {
                let (a, b) = (a.pixel(p), b.pixel(p));
                assert!(
                    a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "rendered pixel {p} differs from the complete render at {count} spp"
                );
            }
        }
    }
    rendered
}

fn heavy() -> RenderSettings {
    RenderSettings {
        width: Some(64),
        height: Some(64),
        spp: 16,
        seed: 9,
        integrator: IntegratorKind::Path,
        threads: Some(2),
        ..Default::default()
    }
}

/// Cancel set from another thread: the progress callback (called after each
/// tile's part of a wave) hands over to a controller thread and waits until
/// that thread has set `cancel`, so the render is cancelled after the first
/// tile of its first wave (deterministically, without timing): status
/// Partial, 256 ≤ rendered pixels < 4096 in whole tile rows, each with the
/// first wave's 8 samples and equal to the complete 8-spp render bit for bit.
#[test]
fn cancel_from_another_thread_gives_partial() {
    let scene = load("cornell-box.gltf");
    let s = heavy();
    let full = render(&scene, &s);
    assert_eq!(full.stats.status, RenderStatus::Complete);
    let at = |spp: u32| render(&scene, &RenderSettings { spp, ..s.clone() }).film;
    let cancel = Arc::new(AtomicBool::new(false));
    let (tile_done, tile_rx) = mpsc::sync_channel::<()>(0);
    let (cancelled, cancelled_rx) = mpsc::sync_channel::<()>(0);
    let controller = {
        let cancel = Arc::clone(&cancel);
        std::thread::spawn(move || {
            if tile_rx.recv().is_ok() {
                cancel.store(true, Ordering::SeqCst);
                let _ = cancelled.send(());
            }
        })
    };
    let first = std::sync::Mutex::new(Some((tile_done, cancelled_rx)));
    let control = RenderControl {
        cancel: Arc::clone(&cancel),
        progress: Some(Box::new(move |_, _| {
            let handshake = first.lock().map(|mut g| g.take()).unwrap_or(None);
            if let Some((tx, rx)) = handshake {
                let _ = tx.send(());
                let _ = rx.recv();
            }
        })),
    };
    let out = render::render(&scene, &s, &control).expect("render");
    controller.join().expect("controller thread");
    assert_eq!(out.stats.status, RenderStatus::Partial);
    let rendered = check_partial(&out.film, &at);
    eprintln!("cancelled render: {rendered} of 4096 pixels rendered");
    assert!(
        (256..4096).contains(&rendered),
        "{rendered} pixels rendered"
    );
    assert_eq!(rendered % 16, 0, "whole tile rows only");
    let samples = out.film.layer("samples").expect("samples");
    assert!(
        samples.data.iter().all(|&n| n == 0.0 || n == 8.0),
        "only the first wave"
    );
}

/// A 1 ms time limit on a render whose every 16 × 16 tile takes far longer
/// (path tracing, 256 spp: ≥ 65 000 paths per tile): status Partial; whatever
/// was rendered equals the complete render at its samples (of a crop, to keep
/// the reference cheap: the same pixels as the full frame, by determinism).
#[test]
fn time_limit_gives_partial() {
    let scene = load("cornell-box.gltf");
    let s = RenderSettings {
        spp: 256,
        crop: CropWindow {
            x0: 0.25,
            x1: 0.75,
            y0: 0.25,
            y1: 0.75,
        },
        ..heavy()
    };
    let out = render::render(
        &scene,
        &RenderSettings {
            time_limit: Some(Duration::from_millis(1)),
            ..s.clone()
        },
        &RenderControl::default(),
    )
    .expect("render");
    assert_eq!(out.stats.status, RenderStatus::Partial);
    let at = |spp: u32| render(&scene, &RenderSettings { spp, ..s.clone() }).film;
    let rendered = check_partial(&out.film, &at);
    let samples = out.film.layer("samples").expect("samples");
    eprintln!("1 ms time limit: {rendered} of 1024 pixels rendered");
    assert!(
        samples.data.iter().all(|&n| n < 256.0),
        "not one pixel at 256 spp"
    );
}

/// `compare()` reports one progress for both renders: every call has the
/// same total, both renders' samples (2 × pixels × spp), and the last of
/// the second render reaches it.
#[test]
fn compare_progress_spans_both_renders() {
    let scene = load("lecture-point.gltf");
    let s = RenderSettings {
        width: Some(40),
        height: Some(24),
        spp: 20,
        threads: Some(2),
        ..Default::default()
    };
    let calls = Arc::new(std::sync::Mutex::new(Vec::new()));
    let seen = Arc::clone(&calls);
    let control = RenderControl {
        cancel: Arc::new(AtomicBool::new(false)),
        progress: Some(Box::new(move |done, total| {
            if let Ok(mut v) = seen.lock() {
                v.push((done, total));
            }
        })),
    };
    compare(&scene, &s, IntegratorKind::Direct, &control).expect("compare");
    let calls = calls.lock().expect("progress calls").clone();
    let all = 2 * 40 * 24 * 20;
    assert!(calls.iter().all(|&(_, t)| t == all), "{calls:?}");
    assert_eq!(calls.iter().map(|&(d, _)| d).max(), Some(all));
    assert!(
        calls.iter().any(|&(d, _)| d <= all / 2) && calls.iter().any(|&(d, _)| d > all / 2),
        "both halves: {calls:?}"
    );
}

/// `compare()`: layers `discrete.*`, `integral.*` (R, G, B, A and the
/// render's `samples`), `diff.*`; `diff` is the
/// f32 difference `integral − discrete` of the two layers exactly, per pixel;
/// the metrics rows equal what `diff_films` reports for the two images; on
/// `lecture-point.gltf` (point lights, k = 0, Kd = ρ/π) the difference is
/// float rounding only: max |diff| ≤ 1e-5 × the brightest pixel.
#[test]
fn compare_layers_and_metrics() {
    let scene = load("lecture-point.gltf");
    let s = RenderSettings {
        width: Some(32),
        height: Some(32),
        spp: 2,
        seed: 4,
        ..Default::default()
    };
    let c = compare(
        &scene,
        &s,
        IntegratorKind::Direct,
        &RenderControl::default(),
    )
    .expect("compare");
    let layer = |name: &str| c.film.layer(name).unwrap_or_else(|| panic!("layer {name}"));
    let (d, i, diff) = (layer("discrete"), layer("integral"), layer("diff"));
    assert_eq!(d.channels, ["R", "G", "B", "A", "samples"]);
    assert_eq!(i.channels, ["R", "G", "B", "A", "samples"]);
    // Each render's own sample counts: all 2 in a complete compare.
    for l in [d, i] {
        assert!((0..l.data.len() / 5).all(|p| l.pixel(p)[4] == 2.0));
    }
    assert_eq!(diff.channels, ["R", "G", "B"]);
    let names: Vec<String> = c.film.channels().into_iter().map(|(n, _)| n).collect();
    for n in [
        "discrete.R",
        "integral.B",
        "diff.G",
        "R",
        "A",
        "variance.R",
        "samples",
    ] {
        assert!(
            names.iter().any(|m| m == n),
            "channel {n} missing: {names:?}"
        );
    }
    let px = c.film.data_window.area();
    let mut max_value = 0.0f32;
    for p in 0..px {
        for ch in 0..3 {
            let expect = i.pixel(p)[ch] - d.pixel(p)[ch];
            assert_eq!(
                diff.pixel(p)[ch].to_bits(),
                expect.to_bits(),
                "pixel {p} channel {ch}"
            );
            max_value = max_value.max(d.pixel(p)[ch].abs());
        }
    }
    // The metrics against diff_films on the two images as plain beauty films.
    let as_film = |l: &Layer| Film {
        full_width: c.film.full_width,
        full_height: c.film.full_height,
        data_window: c.film.data_window,
        layers: vec![Layer {
            name: String::new(),
            channels: l.channels.clone(),
            data: l.data.clone(),
        }],
    };
    let m = diff_films(&as_film(d), &as_film(i)).expect("same size");
    let row = c
        .metrics
        .iter()
        .find(|r| r.layer == "diff")
        .expect("diff row");
    assert_eq!(
        (row.mean, row.rmse, row.rel_mse, row.max_abs),
        (m[0].mean, m[0].rmse, m[0].rel_mse, m[0].max_abs)
    );
    eprintln!(
        "lecture-point compare: max |diff| {:.3e} (max value {max_value:.3})",
        row.max_abs
    );
    assert!(
        row.max_abs <= 1e-5 * f64::from(max_value),
        "max |diff| {}",
        row.max_abs
    );
    assert!(c.metrics.iter().any(|r| r.layer == "discrete"));
    assert!(c.metrics.iter().any(|r| r.layer == "integral"));
}

/// `scenes/expected.json` → `lecture-point.gltf`: the floor probe point, its
/// image position and its radiance.
struct Probe {
    point: DVec3,
    image_uv: [f64; 2],
    radiance: DVec3,
    lights: Vec<(DVec3, DVec3)>,
    rho: f64,
}

fn probe() -> Probe {
    let text = std::fs::read_to_string(scene_path("expected.json")).expect("expected.json");
    let v: Value = serde_json::from_str(&text).expect("json");
    let e = &v["lecture-point.gltf"];
    let v3 = |x: &Value| {
        DVec3::new(
            x[0].as_f64().unwrap(),
            x[1].as_f64().unwrap(),
            x[2].as_f64().unwrap(),
        )
    };
    let fp = &e["floor_probe"];
    Probe {
        point: v3(&fp["point"]),
        image_uv: [
            fp["image_uv"][0].as_f64().unwrap(),
            fp["image_uv"][1].as_f64().unwrap(),
        ],
        radiance: v3(&fp["radiance"]),
        lights: e["lights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|l| (v3(&l["position"]), v3(&l["intensity_W_sr"])))
            .collect(),
        rho: 0.5,
    }
}

impl Probe {
    /// Floor radiance `(ρ/π) Σ I·cos θ/d²` at floor point `q` (y = 0, normal +Y),
    /// both lights unshadowed (true around the probe, README).
    fn analytic(&self, q: DVec3) -> DVec3 {
        let mut l = DVec3::ZERO;
        for (pos, i) in &self.lights {
            let v = *pos - q;
            let d2 = v.length_squared();
            l += *i * (v.y / d2.sqrt()).max(0.0) / d2;
        }
        l * self.rho / std::f64::consts::PI
    }
}

/// The lecture-point probe: (1) the closed form above reproduces
/// expected.json's radiance (1e-6 relative); (2) projecting the probe point
/// with the camera gives expected.json's image_uv (1e-4); (3) `discrete` and
/// `direct` shading the exact ray from the camera through the point equal it
/// to 1e-5 relative (f32 rounding; point lights only, so `direct` has no
/// variance: σ̂ = 0 is asserted); (4) the pixel containing the point, rendered
/// alone at 1024², lies between the smallest and largest closed-form radiance
/// at its four corners' floor points (a box-filtered pixel is a mean over its
/// footprint, and over a footprint of ~3 mm the radiance is monotone), with
/// 1e-5 relative slack.
#[test]
fn lecture_point_probe() {
    let pr = probe();
    let at_point = pr.analytic(pr.point);
    assert!((at_point - pr.radiance).abs().max_element() <= 1e-6 * pr.radiance.max_element());
    let scene = load("lecture-point.gltf");
    let cam = scene
        .camera(&bvh_scene::CameraSelector::Default)
        .expect("camera");
    let size = 1024u32;
    let (w, h) = resolve_resolution(&cam, Some(size), Some(size));
    let model = CameraModel::new(&cam, w, h);
    let p = pr.point.as_vec3();
    let raster = model.project(p).expect("in front");
    let uv = [
        f64::from(raster.x) / f64::from(w),
        f64::from(raster.y) / f64::from(h),
    ];
    assert!(
        (uv[0] - pr.image_uv[0]).abs() < 1e-4 && (uv[1] - pr.image_uv[1]).abs() < 1e-4,
        "{uv:?}"
    );
    let tol = |v: DVec3| 1e-5 * v.max_element();
    for kind in [IntegratorKind::Discrete, IntegratorKind::Direct] {
        let s = RenderSettings {
            spp: 8,
            seed: 1,
            ..Default::default()
        };
        let origin = model.position();
        let out = probe_ray(&scene, &s, kind, origin, p - origin).expect("probe");
        let l = out.radiance.as_dvec3();
        eprintln!(
            "lecture-point probe {kind:?}: {l:.6} (expected {:.6})",
            pr.radiance
        );
        assert!(
            (l - pr.radiance).abs().max_element() <= tol(pr.radiance),
            "{kind:?}: {l}"
        );
        assert_eq!(out.variance, Vec3::ZERO, "point lights only: no variance");
        assert_eq!(out.samples, 8);
    }
    // (4) The pixel itself.
    let (px, py) = (raster.x.floor() as u32, raster.y.floor() as u32);
    let floor_hit = |rx: f32, ry: f32| {
        let r = model.generate_ray(glam::Vec2::new(rx, ry));
        let (o, d) = (
            Vec3::from(r.origin).as_dvec3(),
            Vec3::from(r.direction).as_dvec3(),
        );
        o + d * (-o.y / d.y)
    };
    let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
        .map(|(a, b)| pr.analytic(floor_hit(px as f32 + a, py as f32 + b)));
    let lo = corners
        .iter()
        .fold(DVec3::splat(f64::MAX), |m, c| m.min(*c));
    let hi = corners
        .iter()
        .fold(DVec3::splat(f64::MIN), |m, c| m.max(*c));
    let crop = CropWindow {
        x0: (px as f32 - 0.5) / w as f32,
        x1: (px as f32 + 0.5) / w as f32,
        y0: (py as f32 - 0.5) / h as f32,
        y1: (py as f32 + 0.5) / h as f32,
    };
    for kind in [IntegratorKind::Discrete, IntegratorKind::Direct] {
        let out = render(
            &scene,
            &RenderSettings {
                width: Some(w),
                height: Some(h),
                spp: 16,
                integrator: kind,
                crop,
                ..Default::default()
            },
        );
        assert_eq!(out.film.data_window.area(), 1);
        assert_eq!((out.film.data_window.x0, out.film.data_window.y0), (px, py));
        let v = out.film.layer("").expect("beauty").pixel(0);
        let v = DVec3::new(v[0].into(), v[1].into(), v[2].into());
        eprintln!("lecture-point pixel ({px},{py}) {kind:?}: {v:.6} in [{lo:.6}, {hi:.6}]");
        assert!(
            v.cmpge(lo - DVec3::splat(tol(hi))).all() && v.cmple(hi + DVec3::splat(tol(hi))).all(),
            "{kind:?}: pixel {v} outside [{lo}, {hi}]"
        );
    }
}

/// Box and Gaussian filters keep a constant image constant: in the white
/// furnace (ρ = 1 sphere in radiance 1) every pixel's expectation is 1; the
/// image mean is within 6e-4 (the README's shading-normal bias bound, 5.7e-4)
/// plus Z·σ̂ of 1, and pixels whose whole filter support sees only the
/// environment read exactly 1 (1e-6). And a Gaussian-filtered render is
/// bit-identical when rendered as 4 crops.
#[test]
fn filters_keep_constant_images_and_determinism() {
    let scene = load("furnace-white.gltf");
    let size = 24u32;
    let tan_half = (45f64.to_radians() / 2.0).tan();
    let pitch = 2.0 * tan_half / f64::from(size);
    for filter in [PixelFilter::Box, PixelFilter::Gaussian { radius: 1.5 }] {
        let s = RenderSettings {
            width: Some(size),
            height: Some(size),
            spp: 16,
            seed: 2,
            filter,
            sampler: SamplerKind::Independent,
            ..Default::default()
        };
        let out = render(&scene, &s);
        let (m, se, _) = region_mean(&out.film, 0, |_, _| true);
        eprintln!("white furnace {filter:?}: mean {m:.5} ± {se:.1e}");
        assert!((m - 1.0).abs() <= 6e-4 + Z * se, "{filter:?}: {m} ± {se}");
        // Support radius in pixels: ½√2 (box), `radius` (Gaussian); plus the ring.
        let support = match filter {
            PixelFilter::Gaussian { radius } => f64::from(radius),
            _ => 0.75,
        };
        let beauty = out.film.layer("").expect("beauty");
        for y in 0..size {
            for x in 0..size {
                let u = (2.0 * (f64::from(x) + 0.5) / f64::from(size) - 1.0) * tan_half;
                let v = (2.0 * (f64::from(y) + 0.5) / f64::from(size) - 1.0) * tan_half;
                if (u * u + v * v).sqrt().atan() > 0.252680 + (support + 0.5) * pitch {
                    let px = beauty.pixel(out.film.index_of(x, y).expect("px"));
                    assert!(
                        (px[0] - 1.0).abs() <= 1e-6,
                        "{filter:?} background ({x},{y}) {px:?}"
                    );
                }
            }
        }
    }
    let cornell = load("cornell-box.gltf");
    let base = RenderSettings {
        width: Some(40),
        height: Some(36),
        spp: 4,
        seed: 8,
        integrator: IntegratorKind::Path,
        filter: PixelFilter::Gaussian { radius: 2.0 },
        ..Default::default()
    };
    let one = render(&cornell, &base);
    let mut pasted = one.film.clone();
    for l in &mut pasted.layers {
        l.data.fill(-1.0);
    }
    for (x0, x1, y0, y1) in [
        (0.0, 0.45, 0.0, 0.3),
        (0.45, 1.0, 0.0, 0.3),
        (0.0, 0.45, 0.3, 1.0),
        (0.45, 1.0, 0.3, 1.0),
    ] {
        let part = render(
            &cornell,
            &RenderSettings {
                crop: CropWindow { x0, x1, y0, y1 },
                threads: Some(1),
                ..base.clone()
            },
        );
        pasted.paste(&part.film);
    }
    for (a, b) in one.film.layers.iter().zip(&pasted.layers) {
        assert!(
            bits(a) == bits(b),
            "Gaussian crops differ in layer `{}`",
            a.name
        );
    }
}

/// A point light of intensity 3·10³⁸ W/sr (finite in f32) 0.5 m above a floor
/// makes the irradiance `I/d²` overflow to +∞ in f32: every lit floor sample
/// is non-finite. They are dropped and counted, never reach a pixel: every
/// layer of every pixel is finite, the dropped count equals spp × pixels −
/// Σ samples, and the render reports it in a warning.
#[test]
fn non_finite_samples_never_reach_a_pixel() {
    let dir = temp_dir("nonfinite");
    let path = crate::gltf_build::write_scene(
        &dir,
        "overflow",
        &[crate::gltf_build::Quad {
            corners: [
                Vec3::new(-2.0, 0.0, 2.0),
                Vec3::new(2.0, 0.0, 2.0),
                Vec3::new(2.0, 0.0, -2.0),
                Vec3::new(-2.0, 0.0, -2.0),
            ],
            material: 0,
        }],
        &[crate::gltf_build::Mat::lambert(0.5)],
        crate::gltf_build::Cam {
            position: Vec3::new(0.0, 1.0, 1.5),
            forward: Vec3::new(0.0, -1.0, -1.5),
            up: Vec3::Y,
            yfov: 0.8,
        },
        serde_json::json!({}),
    );
    crate::gltf_build::add_point_light(&path, Vec3::new(0.0, 0.5, 0.0), 3.0e38);
    let scene = bvh_scene::Scene::load(&path, &bvh_scene::LoadOptions::default()).expect("load");
    let spp = 4u32;
    let out = render(
        &scene,
        &RenderSettings {
            width: Some(12),
            height: Some(12),
            spp,
            integrator: IntegratorKind::Direct,
            ..Default::default()
        },
    );
    for l in &out.film.layers {
        assert!(
            l.data.iter().all(|v| v.is_finite()),
            "layer `{}` has a non-finite value",
            l.name
        );
    }
    let kept: f64 = out
        .film
        .layer("samples")
        .expect("samples")
        .data
        .iter()
        .map(|v| f64::from(*v))
        .sum();
    let dropped = out.stats.nonfinite_dropped;
    eprintln!("overflowing light: {dropped} samples dropped, {kept} kept");
    assert!(dropped > 0);
    assert_eq!(dropped as f64, f64::from(spp) * 144.0 - kept);
    assert_eq!(out.stats.samples, u64::from(spp) * 144);
    assert!(
        out.stats.warnings.iter().any(|w| w.contains("non-finite")),
        "{:?}",
        out.stats.warnings
    );
}

/// `direct` is `path` with max depth 2 (Mitsuba's counting): bit-identical
/// films on the area-lit Cornell box. `hemisphere` warns when the scene has
/// delta lights (and not when it has none).
#[test]
fn direct_is_path_depth_two_and_hemisphere_warns() {
    let scene = load("cornell-box.gltf");
    let s = RenderSettings {
        width: Some(24),
        height: Some(24),
        spp: 4,
        seed: 6,
        ..Default::default()
    };
    let direct = render(
        &scene,
        &RenderSettings {
            integrator: IntegratorKind::Direct,
            ..s.clone()
        },
    );
    let path2 = render(
        &scene,
        &RenderSettings {
            integrator: IntegratorKind::Path,
            max_depth: Some(2),
            ..s.clone()
        },
    );
    for (a, b) in direct.film.layers.iter().zip(&path2.film.layers) {
        assert!(
            bits(a) == bits(b),
            "direct vs path depth 2 differ in `{}`",
            a.name
        );
    }
    let hemi = RenderSettings {
        integrator: IntegratorKind::Hemisphere,
        ..s.clone()
    };
    let area_only = render(&scene, &hemi);
    assert!(
        !area_only.stats.warnings.iter().any(|w| w.contains("delta")),
        "{:?}",
        area_only.stats.warnings
    );
    let point = render(&load("cornell-box-point.gltf"), &hemi);
    assert!(
        point.stats.warnings.iter().any(|w| w.contains("delta")),
        "{:?}",
        point.stats.warnings
    );
    // The probe API reports the same warning.
    let cam = load("cornell-box-point.gltf");
    let pr = probe_ray(
        &cam,
        &hemi,
        IntegratorKind::Hemisphere,
        Vec3::new(0.0, 0.27, 0.8),
        Vec3::NEG_Z,
    )
    .expect("probe");
    assert!(pr.warnings.iter().any(|w| w.contains("delta")));
}
