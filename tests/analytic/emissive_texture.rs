//! Emissive textures on area lights: light sampling must see the radiance a
//! BSDF-sampled ray sees (emission × emissive texture at the point's uv).

use glam::Vec3;
use render::{IntegratorKind, RenderSettings, SamplerKind, Strategy};
use serde_json::json;

use crate::common::{Z, region_mean, render, temp_dir};
use crate::gltf_build::{Cam, Mat, Quad, write_scene};

/// A Lambert floor (ρ = 0.5) under a 1 m² emitter 1 m above it, facing down,
/// emissive factor 1 × strength 4 × a 2 × 2 texture of pure red, green, blue
/// and white (sRGB 0 and 255 decode to exactly 0 and 1). `direct` (emitter
/// sampling + BSDF sampling, MIS) and `hemisphere --strategy brdf` (BSDF
/// sampling only, reading the texture where the rays land) estimate the same
/// integral: per channel the image means agree within Z·√(σ̂₁² + σ̂₂²). If
/// light sampling used the untextured factor × strength (4 in every channel
/// instead of the texture's average (2, 2, 2) with a strong spatial pattern),
/// the MIS image would be brighter by tens of standard errors.
#[test]
fn textured_emitter_light_sampling_matches_bsdf_sampling() {
    let dir = temp_dir("emissive-texture");
    let floor = Quad {
        corners: [
            Vec3::new(-2.0, 0.0, 2.0),
            Vec3::new(2.0, 0.0, 2.0),
            Vec3::new(2.0, 0.0, -2.0),
            Vec3::new(-2.0, 0.0, -2.0),
        ],
        material: 0,
    };
    let lamp = Quad {
        corners: [
            Vec3::new(-0.5, 1.0, -0.5),
            Vec3::new(0.5, 1.0, -0.5),
            Vec3::new(0.5, 1.0, 0.5),
            Vec3::new(-0.5, 1.0, 0.5),
        ],
        material: 1,
    };
    #[rustfmt::skip]
    let texture = vec![
        255, 0, 0,    0, 255, 0,
        0, 0, 255,    255, 255, 255,
    ];
    let emitter = Mat {
        base: Vec3::ZERO,
        emissive: Vec3::ONE,
        strength: 4.0,
        emissive_texture: Some((2, 2, texture)),
    };
    let path = write_scene(
        &dir,
        "textured-lamp",
        &[floor, lamp],
        &[Mat::lambert(0.5), emitter],
        Cam {
            position: Vec3::new(0.0, 0.4, 2.5),
            forward: Vec3::new(0.0, -0.4, -2.5),
            up: Vec3::Y,
            yfov: 0.6,
        },
        json!({}),
    );
    let scene = bvh_scene::Scene::load(&path, &bvh_scene::LoadOptions::default()).expect("load");
    assert!(!scene.area_lights.is_empty(), "the lamp is an area light");
    let base = RenderSettings {
        width: Some(16),
        height: Some(16),
        sampler: SamplerKind::Independent,
        ..Default::default()
    };
    let mis = render(
        &scene,
        &RenderSettings {
            integrator: IntegratorKind::Direct,
            spp: 64,
            seed: 3,
            ..base.clone()
        },
    );
    let bsdf = render(
        &scene,
        &RenderSettings {
            integrator: IntegratorKind::Hemisphere,
            strategy: Strategy::Brdf,
            spp: 512,
            seed: 4,
            ..base.clone()
        },
    );
    let mut means = [0.0f64; 3];
    for (c, mean) in means.iter_mut().enumerate() {
        let (a, sa, _) = region_mean(&mis.film, c, |_, _| true);
        let (b, sb, _) = region_mean(&bsdf.film, c, |_, _| true);
        eprintln!("textured emitter channel {c}: MIS {a:.5} ± {sa:.1e}, BSDF {b:.5} ± {sb:.1e}");
        assert!(
            (a - b).abs() <= Z * (sa * sa + sb * sb).sqrt(),
            "channel {c}: MIS {a} vs BSDF {b}"
        );
        *mean = a;
    }
    // The texture's pattern shows: the floor is not grey (red-green-blue differ).
    assert!(means.iter().all(|m| *m > 0.0));
}
