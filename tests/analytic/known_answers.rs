//! Scenes with closed-form answers (scenes/README.md, "Known-answer scenes").

use render::{IntegratorKind, RenderSettings, SamplerKind};

use crate::common::{Z, load, pixels, region_mean, render};

fn settings(kind: IntegratorKind, size: u32, spp: u32) -> RenderSettings {
    RenderSettings {
        width: Some(size),
        height: Some(size),
        spp,
        seed: 7,
        integrator: kind,
        sampler: SamplerKind::Independent,
        ..Default::default()
    }
}

/// pbrt-v4's analytic scene: inside a closed Lambert sphere (ρ = 0.5) with a point
/// light of intensity π at the centre: path = 1.0, direct = 0.5 (README bounds:
/// path ∈ [0.999715, 1.000570] → |L − 1| ≤ 6e-4; direct |L − 0.5| ≤ 3e-4).
#[test]
fn sphere_inside_point_light() {
    let scene = load("sphere-inside-point.gltf");
    let out = render(&scene, &settings(IntegratorKind::Direct, 24, 4));
    for (i, (v, var)) in pixels(&out.film, 1).into_iter().enumerate() {
        assert!(
            (v - 0.5).abs() <= 3e-4 + Z * var.sqrt(),
            "direct pixel {i}: {v}"
        );
    }
    let (m, se, _) = region_mean(&out.film, 1, |_, _| true);
    eprintln!("sphere direct: mean {m:.6} ± {se:.2e} (expect 0.5)");

    let out = render(&scene, &settings(IntegratorKind::Path, 24, 64));
    let (m, se, n) = region_mean(&out.film, 1, |_, _| true);
    eprintln!("sphere path: mean {m:.6} ± {se:.2e} over {n} px (expect 1.0)");
    assert!((m - 1.0).abs() <= 6e-4 + Z * se, "path mean {m} ± {se}");
    for c in [0, 2] {
        let (mc, sec, _) = region_mean(&out.film, c, |_, _| true);
        assert!(
            (mc - 1.0).abs() <= 6e-4 + Z * sec,
            "path channel {c}: {mc} ± {sec}"
        );
    }
    assert_eq!(out.stats.nonfinite_dropped, 0);
}

/// The furnace: a Lambert sphere (ρ) in a uniform environment of radiance 1
/// reads ρ on the sphere and 1 around it, with `direct` and `path`. Pixels whose
/// footprint touches the silhouette ring (angular radius 0.252386–0.252680 rad,
/// README) are excluded with a margin of 2 pixel pitches.
fn furnace(name: &str, rho: f64) {
    let scene = load(name);
    let size = 32u32;
    let tan_half = (45f64.to_radians() / 2.0).tan();
    let pitch = 2.0 * tan_half / f64::from(size);
    let angle = |x: u32, y: u32| {
        let u = (2.0 * (f64::from(x) + 0.5) / f64::from(size) - 1.0) * tan_half;
        let v = (2.0 * (f64::from(y) + 0.5) / f64::from(size) - 1.0) * tan_half;
        (u * u + v * v).sqrt().atan()
    };
    let inside = |x: u32, y: u32| angle(x, y) < 0.252386 - 2.0 * pitch;
    let outside = |x: u32, y: u32| angle(x, y) > 0.252680 + 2.0 * pitch;
    for kind in [IntegratorKind::Direct, IntegratorKind::Path] {
        let out = render(&scene, &settings(kind, size, 32));
        let (m, se, n) = region_mean(&out.film, 1, inside);
        eprintln!("{name} {kind:?}: sphere {m:.5} ± {se:.1e} over {n} px (expect {rho})");
        // ρ·δ²/4 ≤ 4.6e-4 (ρ = 0.8) or 5.7e-4 (ρ = 1): the shading-normal bias bound.
        assert!(
            (m - rho).abs() <= 6e-4 + Z * se,
            "{name} {kind:?} sphere {m} ± {se}"
        );
        let beauty = out.film.layer("").expect("beauty");
        for y in 0..size {
            for x in 0..size {
                if outside(x, y) {
                    let i = out.film.index_of(x, y).expect("pixel");
                    let v = beauty.pixel(i);
                    for c in 0..3 {
                        assert!(
                            (v[c] - 1.0).abs() <= 1e-6,
                            "{name} background ({x},{y}) = {}",
                            v[c]
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn furnace_sphere_reads_rho() {
    furnace("furnace.gltf", 0.8);
}

/// ρ = 1: the sphere vanishes (reads exactly the environment).
#[test]
fn white_furnace_sphere_vanishes() {
    furnace("furnace-white.gltf", 1.0);
}

/// A closed box whose walls reflect ρ = 0.5 and emit Le = 0.5: every pixel reads
/// `Le·Σ_{k<d} ρᵏ`: 0.5 (d = 1), 0.75 (d = 2), 1.0 (unbounded). Exact for any
/// closed geometry, so the tolerance is Z·σ̂ only (plus f32 accumulation, 1e-6).
#[test]
fn emissive_box_depths() {
    let scene = load("box-emissive.gltf");
    for (depth, expect) in [
        (Some(1), 0.5),
        (Some(2), 0.75),
        (Some(3), 0.875),
        (None, 1.0),
    ] {
        let s = RenderSettings {
            max_depth: depth,
            ..settings(IntegratorKind::Path, 16, 64)
        };
        let out = render(&scene, &s);
        let (m, se, _) = region_mean(&out.film, 0, |_, _| true);
        eprintln!("box depth {depth:?}: {m:.5} ± {se:.1e} (expect {expect})");
        assert!(
            (m - expect).abs() <= 1e-6 + Z * se,
            "depth {depth:?}: {m} ± {se}"
        );
    }
    // `direct` is path with 2 segments.
    let out = render(&scene, &settings(IntegratorKind::Direct, 16, 64));
    let (m, se, _) = region_mean(&out.film, 0, |_, _| true);
    assert!((m - 0.75).abs() <= 1e-6 + Z * se, "direct: {m} ± {se}");
}

/// A small spherical emitter of intensity 1 W/sr lights the floor like a point
/// light of I = 1 at its centre: E/E_point ∈ [0.99571, 1.00479] for the
/// tessellated spheres (README). Tested on the mean over the image (the emitter
/// is outside the frame), with the ratio's standard error from both images.
#[test]
fn spherical_light_approaches_point_light() {
    let s = settings(IntegratorKind::Direct, 24, 16);
    let point = render(&load("spherical-light-point.gltf"), &s);
    let (mp, sep, _) = region_mean(&point.film, 0, |_, _| true);
    for r in ["0.2", "0.05", "0.0125"] {
        let out = render(&load(&format!("spherical-light-{r}.gltf")), &s);
        let (m, se, _) = region_mean(&out.film, 0, |_, _| true);
        let ratio = m / mp;
        let se_ratio = ratio * ((se / m).powi(2) + (sep / mp).powi(2)).sqrt();
        let rmse = render::diff_films(&point.film, &out.film).expect("same size")[0].rmse;
        eprintln!(
            "spherical light r = {r}: mean ratio {ratio:.5} ± {se_ratio:.1e}, RMSE vs point {rmse:.3e}"
        );
        assert!(
            ratio >= 0.99571 - Z * se_ratio && ratio <= 1.00479 + Z * se_ratio,
            "r = {r}: ratio {ratio} ± {se_ratio}"
        );
    }
}
