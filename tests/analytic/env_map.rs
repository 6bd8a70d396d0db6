//! The lat-long environment map: OpenEXR's orientation and pixel-centre
//! mapping (`ImfEnvmap.cpp`, `LatLongMap`: longitude `atan2(x, z)`, latitude
//! `asin(y)`, pixel position `(0.5 − lon/2π)·(W−1)`, `(0.5 − lat/π)·(H−1)`),
//! seen through cameras, and its importance sampling.

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};
use render::environment::uv_to_direction;
use render::{Environment, EnvironmentSpec, IntegratorKind, RenderSettings, SamplerKind, Strategy};
use serde_json::json;

use crate::common::{Z, load, region_mean, render, temp_dir};
use crate::gltf_build::{Cam, Mat, Quad, write_latlong_exr, write_scene};

/// A scene with nothing but a camera at the origin looking along `forward` (and
/// one small quad 50 m behind it, so the file has a mesh).
fn camera_only(dir: &Path, name: &str, forward: Vec3, up: Vec3, yfov: f32) -> PathBuf {
    let b = -50.0 * forward;
    let (s, t) = (
        forward.any_orthonormal_vector(),
        forward.cross(forward.any_orthonormal_vector()),
    );
    let corners = [b - s - t, b + s - t, b + s + t, b - s + t].map(|c| c * 1.0);
    write_scene(
        dir,
        name,
        &[Quad {
            corners,
            material: 0,
        }],
        &[Mat::lambert(0.5)],
        Cam {
            position: Vec3::ZERO,
            forward,
            up,
            yfov,
        },
        json!({}),
    )
}

fn axes() -> [(&'static str, Vec3, Vec3); 6] {
    [
        ("+X", Vec3::X, Vec3::Y),
        ("-X", Vec3::NEG_X, Vec3::Y),
        ("+Y", Vec3::Y, Vec3::NEG_Z),
        ("-Y", Vec3::NEG_Y, Vec3::Z),
        ("+Z", Vec3::Z, Vec3::Y),
        ("-Z", Vec3::NEG_Z, Vec3::Y),
    ]
}

/// Index (0..6, in [`axes`] order) of the dominant axis of `d`.
fn dominant_axis(d: Vec3) -> usize {
    let a = d.abs();
    if a.x >= a.y && a.x >= a.z {
        if d.x > 0.0 { 0 } else { 1 }
    } else if a.y >= a.z {
        if d.y > 0.0 { 2 } else { 3 }
    } else if d.z > 0.0 {
        4
    } else {
        5
    }
}

/// A synthetic 64 × 32 map whose texel `(i, j)` holds `k + 1` (in R, G and B
/// scaled 1, 2, 3) where `k` is the dominant axis of the texel centre's
/// direction in OpenEXR's convention (`u = i/63`, `v = j/31`). A camera at
/// the origin looking along each axis with a 0.2 rad field of view sees only
/// texels of that axis's region (every ray is within 0.15 rad of the axis, the
/// region boundaries are ≥ 0.6 rad away), so every pixel reads exactly `k + 1`:
/// the test fails for any swapped, mirrored or rotated convention.
#[test]
fn cameras_along_the_axes_see_their_regions() {
    let dir = temp_dir("env-axes");
    let (w, h) = (64usize, 32usize);
    let value = |k: usize| (k as f32 + 1.0) * Vec3::new(1.0, 2.0, 3.0);
    let map = dir.join("axes.exr");
    write_latlong_exr(&map, w, h, |i, j| {
        let d = uv_to_direction(Vec2::new(
            i as f32 / (w - 1) as f32,
            j as f32 / (h - 1) as f32,
        ));
        value(dominant_axis(d))
    });
    for (k, (name, forward, up)) in axes().into_iter().enumerate() {
        let scene = bvh_scene::Scene::load(
            &camera_only(&dir, &format!("cam{k}"), forward, up, 0.2),
            &bvh_scene::LoadOptions::default(),
        )
        .expect("load");
        let out = render(
            &scene,
            &RenderSettings {
                width: Some(8),
                height: Some(8),
                spp: 4,
                integrator: IntegratorKind::Direct,
                environment: EnvironmentSpec::Map(map.clone()),
                ..Default::default()
            },
        );
        let beauty = out.film.layer("").expect("beauty");
        for p in 0..64 {
            let v = beauty.pixel(p);
            assert_eq!(
                Vec3::new(v[0], v[1], v[2]),
                value(k),
                "camera along {name}: pixel {p} reads {v:?}"
            );
        }
    }
}

/// Pixel-centre mapping: texel `(i, j)` of a `W × H` map covers pixel
/// positions `[i − ½, i + ½] × [j − ½, j + ½]` (OpenEXR's `pixelPosition` puts
/// texel centres at `u = i/(W−1)`). Directions at `u = (i + δ)/(W−1)`,
/// `v = (j + ε)/(H−1)`, `δ, ε ∈ {−0.45, 0, 0.45}`, must read texel `(i, j)`
/// from a map loaded from an EXR file (which also checks the row order: row 0
/// = +Y). A `u·W` convention reads the neighbour for about half of them.
#[test]
fn lookups_use_openexr_pixel_centres() {
    let dir = temp_dir("env-centres");
    let (w, h) = (8usize, 5usize);
    let map = dir.join("ids.exr");
    let id = |i: usize, j: usize| Vec3::new(i as f32 + 1.0, j as f32 + 1.0, 0.5);
    write_latlong_exr(&map, w, h, id);
    let env = Environment::load_map(&map).expect("load map");
    for j in 0..h {
        for i in 0..w {
            for dx in [-0.45f32, 0.0, 0.45] {
                for dy in [-0.45f32, 0.0, 0.45] {
                    let u = ((i as f32 + dx) / (w - 1) as f32).clamp(0.0, 1.0);
                    let v = ((j as f32 + dy) / (h - 1) as f32).clamp(0.0, 1.0);
                    // The poles themselves have no longitude: test rows 0 and H − 1
                    // only inside the map.
                    if v == 0.0 || v == 1.0 {
                        continue;
                    }
                    let got = env.radiance(uv_to_direction(Vec2::new(u, v)));
                    if u == 0.0 || u == 1.0 {
                        // The seam: columns 0 and W − 1 are the same directions.
                        assert!(
                            got == id(0, j) || got == id(w - 1, j),
                            "seam ({i},{j}): {got}"
                        );
                    } else {
                        assert_eq!(got, id(i, j), "({i}{dx:+},{j}{dy:+}) read {got}");
                    }
                }
            }
        }
    }
}

/// `OrientationLatLong.exr` (OpenEXR test images: "indicates the directions
/// of the environment's x, y and z axes"): seen from inside, looking along each
/// horizontal axis with +Y up, the map draws black axis lines from the view
/// centre up (towards +Y) and sideways towards the positive one of the other
/// horizontal axes (+Z in the ±X views, +X in the ±Z views); the opposite side
/// and below are white paper with light blue text. Rendered through a camera
/// (yfov 0.1 rad, 21 × 21 px), the mean of the 9 pixels on each arm of the
/// centre cross is dark (< 0.25) or bright (> 0.5); the measured means are
/// ≈ 0.03–0.15 and ≈ 0.7–0.95.
#[test]
fn openexr_orientation_asset() {
    let Some(path) = asset("env/openexr/OrientationLatLong.exr") else {
        return;
    };
    let dir = temp_dir("env-asset");
    let views = [
        ("+X", Vec3::X, Vec3::Z),
        ("+Z", Vec3::Z, Vec3::X),
        ("-X", Vec3::NEG_X, Vec3::Z),
        ("-Z", Vec3::NEG_Z, Vec3::X),
    ];
    for (k, (name, forward, positive_other)) in views.into_iter().enumerate() {
        let scene = bvh_scene::Scene::load(
            &camera_only(&dir, &format!("view{k}"), forward, Vec3::Y, 0.1),
            &bvh_scene::LoadOptions::default(),
        )
        .expect("load");
        let out = render(
            &scene,
            &RenderSettings {
                width: Some(21),
                height: Some(21),
                spp: 4,
                integrator: IntegratorKind::Direct,
                environment: EnvironmentSpec::Map(path.clone()),
                ..Default::default()
            },
        );
        let lum = |x: u32, y: u32| {
            let v = out
                .film
                .layer("")
                .expect("beauty")
                .pixel(out.film.index_of(x, y).expect("px"));
            f64::from(v[0] + v[1] + v[2]) / 3.0
        };
        let arm = |f: &dyn Fn(u32) -> (u32, u32)| {
            (2..11)
                .map(|s| {
                    let (x, y) = f(s);
                    lum(x, y)
                })
                .sum::<f64>()
                / 9.0
        };
        let right = arm(&|s| (10 + s, 10));
        let left = arm(&|s| (10 - s, 10));
        let up = arm(&|s| (10, 10 - s));
        let down = arm(&|s| (10, 10 + s));
        // Camera right = forward × up: is the positive other axis on the right?
        let positive_right = forward.cross(Vec3::Y).dot(positive_other) > 0.0;
        let (dark_side, bright_side) = if positive_right {
            (right, left)
        } else {
            (left, right)
        };
        eprintln!(
            "OrientationLatLong {name}: up {up:.3} down {down:.3} towards +other {dark_side:.3} away {bright_side:.3}"
        );
        assert!(
            up < 0.25 && dark_side < 0.25,
            "{name}: expected black axis lines, got up {up}, side {dark_side}"
        );
        assert!(
            down > 0.5 && bright_side > 0.5,
            "{name}: expected paper, got down {down}, side {bright_side}"
        );
    }
}

/// `$RENDER_ASSETS/<rel>` or `<repo>/../shared/assets/<rel>`; `None` (with the
/// reason printed) when absent.
fn asset(rel: &str) -> Option<PathBuf> {
    let root = std::env::var_os("RENDER_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets"));
    let p = root.join(rel);
    if p.is_file() {
        Some(p)
    } else {
        eprintln!(
            "skipping: asset {} not found (set RENDER_ASSETS)",
            p.display()
        );
        None
    }
}

/// The furnace sphere (ρ = 0.8) under a constant map of radiance 1 reads what
/// it reads under the uniform environment: the map is sampled by texel solid
/// angle (the distribution differs from the uniform sphere's only by the
/// texel grid), so both estimates are unbiased for 0.8. Tolerance: the
/// two region means agree within Z·√(σ̂₁² + σ̂₂²), and each is within
/// 6e-4 + Z·σ̂ of 0.8 (the README's shading-normal bias bound); the
/// background reads exactly 1 (a lookup, no variance: 1e-6).
#[test]
fn furnace_under_a_constant_map_equals_uniform() {
    let dir = temp_dir("env-furnace");
    let map = dir.join("one.exr");
    write_latlong_exr(&map, 32, 16, |_, _| Vec3::ONE);
    let scene = load("furnace.gltf");
    let size = 24u32;
    let tan_half = (45f64.to_radians() / 2.0).tan();
    let pitch = 2.0 * tan_half / f64::from(size);
    let angle = |x: u32, y: u32| {
        let u = (2.0 * (f64::from(x) + 0.5) / f64::from(size) - 1.0) * tan_half;
        let v = (2.0 * (f64::from(y) + 0.5) / f64::from(size) - 1.0) * tan_half;
        (u * u + v * v).sqrt().atan()
    };
    let inside = |x: u32, y: u32| angle(x, y) < 0.252386 - 2.0 * pitch;
    let mut means = Vec::new();
    for env in [
        EnvironmentSpec::Map(map.clone()),
        EnvironmentSpec::Uniform(Vec3::ONE),
    ] {
        let out = render(
            &scene,
            &RenderSettings {
                width: Some(size),
                height: Some(size),
                spp: 256,
                seed: 5,
                sampler: SamplerKind::Independent,
                integrator: IntegratorKind::Direct,
                environment: env.clone(),
                ..Default::default()
            },
        );
        let (m, se, n) = region_mean(&out.film, 1, inside);
        eprintln!("furnace under {env:?}: sphere {m:.5} ± {se:.1e} over {n} px");
        assert!((m - 0.8).abs() <= 6e-4 + Z * se, "{env:?}: {m} ± {se}");
        let beauty = out.film.layer("").expect("beauty");
        let corner = beauty.pixel(0);
        assert!((corner[0] - 1.0).abs() <= 1e-6, "background {corner:?}");
        means.push((m, se));
    }
    let (a, b) = (means[0], means[1]);
    assert!(
        (a.0 - b.0).abs() <= Z * (a.1 * a.1 + b.1 * b.1).sqrt(),
        "map {a:?} vs uniform {b:?}"
    );
}

/// MIS (`direct`: map sampling + BSDF sampling, power heuristic) against pure
/// BSDF sampling (`hemisphere --strategy brdf`) on a Lambert plane (ρ = 0.5)
/// under a map with a small bright "sun" (one texel 2000×, the rest 0.05–0.3):
/// both are unbiased for the same integral, so the image means per channel
/// agree within Z·√(σ̂₁² + σ̂₂²) (σ̂ from each render's variance layer). A
/// sampler whose pdf disagrees with its samples (e.g. a texel-offset or a wrong
/// sin θ Jacobian) biases the MIS side by far more than that.
#[test]
fn mis_under_a_map_agrees_with_bsdf_sampling() {
    let dir = temp_dir("env-mis");
    let map = dir.join("sun.exr");
    let (w, h) = (32usize, 16usize);
    write_latlong_exr(&map, w, h, |i, j| {
        if (i, j) == (11, 4) {
            Vec3::new(2000.0, 1800.0, 1500.0)
        } else {
            Vec3::new(0.05 + 0.01 * i as f32, 0.1, 0.3 - 0.015 * j as f32)
        }
    });
    let plane = Quad {
        corners: [
            Vec3::new(-20.0, 0.0, 20.0),
            Vec3::new(20.0, 0.0, 20.0),
            Vec3::new(20.0, 0.0, -20.0),
            Vec3::new(-20.0, 0.0, -20.0),
        ],
        material: 0,
    };
    let path = write_scene(
        &dir,
        "plane",
        &[plane],
        &[Mat::lambert(0.5)],
        Cam {
            position: Vec3::new(0.0, 1.0, 0.0),
            forward: Vec3::new(0.0, -1.0, -0.3),
            up: Vec3::Y,
            yfov: 0.8,
        },
        json!({}),
    );
    let scene = bvh_scene::Scene::load(&path, &bvh_scene::LoadOptions::default()).expect("load");
    let base = RenderSettings {
        width: Some(16),
        height: Some(16),
        sampler: SamplerKind::Independent,
        environment: EnvironmentSpec::Map(map),
        ..Default::default()
    };
    let mis = render(
        &scene,
        &RenderSettings {
            integrator: IntegratorKind::Direct,
            spp: 64,
            seed: 1,
            ..base.clone()
        },
    );
    let bsdf = render(
        &scene,
        &RenderSettings {
            integrator: IntegratorKind::Hemisphere,
            strategy: Strategy::Brdf,
            spp: 1024,
            seed: 2,
            ..base.clone()
        },
    );
    for c in 0..3 {
        let (a, sa, _) = region_mean(&mis.film, c, |_, _| true);
        let (b, sb, _) = region_mean(&bsdf.film, c, |_, _| true);
        eprintln!(
            "plane under sun map, channel {c}: MIS {a:.5} ± {sa:.1e}, BSDF {b:.5} ± {sb:.1e}"
        );
        assert!(
            (a - b).abs() <= Z * (sa * sa + sb * sb).sqrt(),
            "channel {c}: {a} vs {b}"
        );
        // The MIS estimate must be the sharper one (that is what it is for).
        assert!(sa < sb, "MIS s.e. {sa} ≥ BSDF s.e. {sb}");
    }
}
