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
                    for c in v.iter().take(3) {
                        assert!((c - 1.0).abs() <= 1e-6, "{name} background ({x},{y}) = {c}");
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
/// tessellated spheres (README). Tested on the 4 × 4 pixels at the image
/// centre (the floor point right below the light, the brightest region), so
/// the ratio's standard error can be made small enough to resolve that ±0.5 %
/// band at a modest cost:
///
/// - a pilot render (64 spp) measures the per-sample relative standard
///   deviation `σ_rel = (σ̂/m)·√(P·n)` of the region mean (P pixels, n spp);
/// - the test render then takes `n = ⌈(Z·σ_rel/δ)²/P⌉` spp with `δ = 2.5e-3`,
///   so that its `Z·σ̂_ratio ≈ δ`, half the width of the band: a 1 % error in
///   the emitter's radiance, its pdf or its sampling would fail the test;
/// - the reference is the point light's image of the same pixels by
///   quadrature (no variance), so `σ̂_ratio = ratio·σ̂/m` from the area light's
///   variance layer alone; assertion:
///   `ratio ∈ [0.99571 − Z·σ̂_ratio, 1.00479 + Z·σ̂_ratio]`.
///
/// Measured: σ_rel ≈ 1.3–1.5 → 4–6·10⁵ spp on 16 pixels, σ̂_ratio ≈ 5e-4
/// (about 9 s per radius on 2 cores: the slowest test of this binary).
#[test]
fn spherical_light_approaches_point_light() {
    let crop = render::CropWindow {
        x0: 10.0 / 24.0,
        x1: 14.0 / 24.0,
        y0: 10.0 / 24.0,
        y1: 14.0 / 24.0,
    };
    let s = RenderSettings {
        crop,
        ..settings(IntegratorKind::Direct, 24, 64)
    };
    // The point light's image of the crop by quadrature: 32 × 32 midpoint rays
    // per pixel, floor radiance (ρ/π)·I·h/d³ (ρ = 0.5, I = 1, h = 1) at each
    // floor hit. The footprint is ~1 cm where the radiance varies on a 1 m
    // scale, so the midpoint rule's error is ~1e-8 relative: σ̂ = 0.
    let point_scene = load("spherical-light-point.gltf");
    let cam = point_scene
        .camera(&bvh_scene::CameraSelector::Default)
        .expect("camera");
    let model = render::camera::CameraModel::new(&cam, 24, 24);
    let k = 32;
    let mut quad = 0.0f64;
    for py in 10..14 {
        for px in 10..14 {
            for sy in 0..k {
                for sx in 0..k {
                    let raster = glam::Vec2::new(
                        px as f32 + (sx as f32 + 0.5) / k as f32,
                        py as f32 + (sy as f32 + 0.5) / k as f32,
                    );
                    let ray = model.generate_ray(raster);
                    let o = glam::Vec3::from(ray.origin).as_dvec3();
                    let d = glam::Vec3::from(ray.direction).as_dvec3();
                    let q = o + d * (-o.y / d.y);
                    let dist = (q - glam::DVec3::Y).length();
                    quad += 0.5 / std::f64::consts::PI / dist.powi(3);
                }
            }
        }
    }
    let mp = quad / f64::from(16 * k * k);
    // Cross-check: the renderer's point-light image of the crop (pixel jitter is
    // its only variance).
    let point = render(&point_scene, &s);
    let (mr, sep, p) = region_mean(&point.film, 0, |_, _| true);
    eprintln!("point light crop: quadrature {mp:.6}, render {mr:.6} ± {sep:.1e}");
    assert!(
        (mr - mp).abs() <= 1e-6 * mp + Z * sep,
        "point image {mr} vs {mp}"
    );
    let delta = 2.5e-3;
    for r in ["0.2", "0.05", "0.0125"] {
        let scene = load(&format!("spherical-light-{r}.gltf"));
        let pilot = render(&scene, &s);
        let (m0, se0, _) = region_mean(&pilot.film, 0, |_, _| true);
        let sigma_rel = se0 / m0 * ((p as f64) * f64::from(s.spp)).sqrt();
        let spp = ((Z * sigma_rel / delta).powi(2) / p as f64).ceil() as u32;
        let out = render(
            &scene,
            &RenderSettings {
                spp,
                seed: 17,
                ..s.clone()
            },
        );
        let (m, se, _) = region_mean(&out.film, 0, |_, _| true);
        let ratio = m / mp;
        let se_ratio = ratio * se / m;
        eprintln!(
            "spherical light r = {r}: σ_rel/sample {sigma_rel:.3} → {spp} spp; ratio {ratio:.5} ± {se_ratio:.1e} (band [0.99571, 1.00479])"
        );
        assert!(
            ratio >= 0.99571 - Z * se_ratio && ratio <= 1.00479 + Z * se_ratio,
            "r = {r}: ratio {ratio} ± {se_ratio}"
        );
    }
}
