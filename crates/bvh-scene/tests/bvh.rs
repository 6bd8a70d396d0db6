//! BVH closest hit and occlusion against brute force, for every builder preset
//! and both BVH layouts, on every staged glTF/GLB and on synthetic scenes.
//!
//! The brute-force answers do not depend on the BVH, so they are computed once per
//! scene (from the first build) and compared with every build. Triangle indices
//! differ between builds (BVH order), so triangles are compared by their vertices.

mod common;

use std::path::Path;

use bvh_scene::{BuildPreset, BvhLayout, Hit, LoadOptions, Ray, Scene};
use common::{GltfBuilder, Rng};
use glam::{Vec3, Vec3A};
use rayon::prelude::*;
use serde_json::json;

/// Closest-hit rays per scene (the issue asks ≥ 10⁵).
const RAYS: usize = 100_000;
/// On the 1.04 M-triangle MetalRoughSpheresNoTextures, brute force costs
/// 10⁶ triangle tests per ray; 3·10³ rays (3·10⁹ tests, ~10 s on 2 cores) still
/// hit ~10³ distinct spheres' triangles, while 10⁵ would take ~5 min.
const RAYS_HUGE: usize = 3_000;

struct Query {
    ray: Ray,
    t_max: f32,
}

/// Half the rays aim at a random point of a random triangle (so most hit), half
/// are uniform in position and direction; origins in the bounds grown by 20 %.
fn make_rays(scene: &Scene, n: usize, seed: u64) -> Vec<Query> {
    let mut rng = Rng::new(seed);
    let lo = Vec3::from(scene.bounds.min);
    let hi = Vec3::from(scene.bounds.max);
    let ext = (hi - lo).max(Vec3::splat(1e-3));
    let (lo, hi) = (lo - 0.2 * ext, hi + 0.2 * ext);
    (0..n)
        .map(|i| {
            let o = Vec3::new(
                rng.range(lo.x, hi.x),
                rng.range(lo.y, hi.y),
                rng.range(lo.z, hi.z),
            );
            let (d, dist) = if i % 2 == 0 {
                let [a, b, c] = scene.triangle(rng.below(scene.triangle_count()) as u32);
                let (mut u, mut v) = (rng.f32(), rng.f32());
                if u + v > 1.0 {
                    (u, v) = (1.0 - u, 1.0 - v);
                }
                let target = a + (b - a) * u + (c - a) * v;
                let d = target - o;
                (d.normalize_or(Vec3::X), d.length())
            } else {
                (rng.direction(), ext.length())
            };
            Query {
                ray: Ray::new(Vec3A::from(o), Vec3A::from(d), 0.0, f32::INFINITY),
                t_max: dist * rng.range(0.01, 2.0),
            }
        })
        .collect()
}

fn same_hit(sa: &Scene, a: &Option<Hit>, sb: &Scene, b: &Option<Hit>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => {
            // Same triangle, or another one at the same t to 1e-5 relative (a tie:
            // shared edges, overlapping coplanar triangles).
            let close = (a.t - b.t).abs() <= 1e-5 * a.t.abs().max(b.t.abs());
            let same_tri = sa.triangle(a.primitive) == sb.triangle(b.primitive);
            (same_tri && a.t == b.t) || close
        }
        _ => false,
    }
}

fn check_scene(
    name: &str,
    load: &dyn Fn(BuildPreset, BvhLayout) -> Scene,
    rays: usize,
    presets: &[BuildPreset],
) {
    let reference = load(BuildPreset::Fastest, BvhLayout::Cwbvh);
    let queries = make_rays(&reference, rays, 0x5eed_0000 + rays as u64);
    let expected: Vec<(Option<Hit>, bool)> = queries
        .par_iter()
        .map(|q| {
            (
                reference.intersect_brute_force(&q.ray),
                reference.occluded_brute_force(
                    q.ray.origin.into(),
                    q.ray.direction.into(),
                    q.t_max,
                ),
            )
        })
        .collect();
    let hits = expected.iter().filter(|e| e.0.is_some()).count();
    let blocked = expected.iter().filter(|e| e.1).count();
    eprintln!(
        "{name}: {} tris, {rays} rays, {hits} hit, {blocked} occluded",
        reference.triangle_count()
    );
    for layout in BvhLayout::ALL {
        // Every preset on the default CWBVH layout; BVH2 (the alternative layout,
        // same builder up to the BVH2→CWBVH conversion) with Fastest and Medium.
        for &preset in presets {
            if layout == BvhLayout::Bvh2
                && !matches!(preset, BuildPreset::Fastest | BuildPreset::Medium)
            {
                continue;
            }
            let scene = load(preset, layout);
            let bad: Vec<usize> = (0..queries.len())
                .into_par_iter()
                .filter(|&i| {
                    let q = &queries[i];
                    let hit = scene.intersect(&q.ray);
                    let occ = scene.occluded(q.ray.origin.into(), q.ray.direction.into(), q.t_max);
                    !same_hit(&scene, &hit, &reference, &expected[i].0) || occ != expected[i].1
                })
                .collect();
            if let Some(&i) = bad.first() {
                let q = &queries[i];
                panic!(
                    "{name} {preset:?} {layout:?}: {} of {rays} rays differ; first: {:?} bvh {:?} brute {:?} occluded bvh {} brute {}",
                    bad.len(),
                    q.ray,
                    scene
                        .intersect(&q.ray)
                        .map(|h| (h.t, scene.triangle(h.primitive))),
                    expected[i]
                        .0
                        .map(|h| (h.t, reference.triangle(h.primitive))),
                    scene.occluded(q.ray.origin.into(), q.ray.direction.into(), q.t_max),
                    expected[i].1
                );
            }
        }
    }
}

fn load_file(path: &Path) -> impl Fn(BuildPreset, BvhLayout) -> Scene + '_ {
    move |preset, layout| {
        Scene::load_with_layout(
            path,
            &LoadOptions {
                scene: None,
                preset,
            },
            layout,
        )
        .unwrap_or_else(|e| panic!("{e}"))
    }
}

#[test]
fn bvh_matches_brute_force_on_staged_assets() {
    let Some(assets) = common::assets() else {
        return;
    };
    for path in common::gltf_files(&assets.join("gltf")) {
        let huge = path.to_string_lossy().contains("MetalRoughSpheres");
        let name = path
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        // Building the 1.04 M-triangle scene 12 times (the pre-split presets take
        // seconds each) would dominate the suite; there two presets per layout are
        // checked, every preset being checked on all other scenes (bunny: 69 k).
        let (rays, presets): (usize, &[BuildPreset]) = if huge {
            (RAYS_HUGE, &[BuildPreset::Fastest, BuildPreset::Medium])
        } else {
            (RAYS, &BuildPreset::ALL)
        };
        check_scene(&name, &load_file(&path), rays, presets);
    }
}

/// A random triangle soup (long thin, tiny and huge triangles mixed, many overlapping)
/// plus a grid of coplanar quads sharing edges (ties), and an alpha-masked quad.
#[test]
fn bvh_matches_brute_force_on_synthetic_soup() {
    let dir = common::temp_dir("soup");
    let mut rng = Rng::new(7);
    let mut pos = Vec::new();
    for _ in 0..5000 {
        let c = Vec3::new(
            rng.range(-10.0, 10.0),
            rng.range(-10.0, 10.0),
            rng.range(-10.0, 10.0),
        );
        let s = [0.01f32, 0.3, 3.0][rng.below(3)];
        for _ in 0..3 {
            let v = c + rng.direction() * s * rng.f32();
            pos.extend_from_slice(&[v.x, v.y, v.z]);
        }
    }
    // 20×20 grid of unit quads in y = 0: shared edges give equal-t ties.
    let mut grid_p = Vec::new();
    let mut grid_i = Vec::new();
    for j in 0..=20 {
        for i in 0..=20 {
            grid_p.extend_from_slice(&[i as f32 - 10.0, 0.0, j as f32 - 10.0]);
        }
    }
    for j in 0..20u32 {
        for i in 0..20u32 {
            let a = j * 21 + i;
            grid_i.extend_from_slice(&[a, a + 21, a + 1, a + 1, a + 21, a + 22]);
        }
    }
    let mut b = GltfBuilder::new();
    let soup = b.floats(&pos, "VEC3");
    b.mesh(json!({"POSITION": soup}), None, 4, None);
    let gp = b.floats(&grid_p, "VEC3");
    let gi = b.indices(&grid_i, 5125);
    b.mesh(json!({"POSITION": gp}), Some(gi), 4, None);
    // An alpha-masked copy of the grid at y = 2 whose vertex colours' alpha ramps
    // 0 → 1 along x: half of it is cut out.
    let colors: Vec<f32> = (0..=20)
        .flat_map(|_| (0..=20).flat_map(|i| [1.0, 1.0, 1.0, i as f32 / 20.0]))
        .collect();
    let ca = b.floats(&colors, "VEC4");
    let m = b.material(json!({"alphaMode": "MASK", "alphaCutoff": 0.5}));
    b.mesh(json!({"POSITION": gp, "COLOR_0": ca}), Some(gi), 4, Some(m));
    b.node(json!({"mesh": 0}));
    b.node(json!({"mesh": 1}));
    b.node(json!({"mesh": 2, "translation": [0.0, 2.0, 0.0]}));
    let path = b.write(&dir, "soup");
    check_scene("soup", &load_file(&path), RAYS, &BuildPreset::ALL);
}
