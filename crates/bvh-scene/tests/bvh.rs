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
/// Every 16th ray is instead axis-parallel, aimed at a triangle's point along
/// ±x, ±y or ±z, its two zero components `+0.0` or `−0.0` at random (a `−0.0`
/// once inverted the node test's slab on that axis: every box around the
/// origin was missed).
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
            if i % 16 == 15 {
                let [a, b, c] = scene.triangle(rng.below(scene.triangle_count()) as u32);
                let (u, v) = (rng.f32() * 0.5, rng.f32() * 0.5);
                let target = a + (b - a) * u + (c - a) * v;
                let axis = rng.below(3);
                let sign = if rng.f32() < 0.5 { -1.0 } else { 1.0 };
                let mut d = [0.0f32; 3].map(|_| if rng.f32() < 0.5 { -0.0 } else { 0.0 });
                d[axis] = sign;
                let d = Vec3::from(d);
                let dist = ext[axis] * rng.range(0.05, 1.2);
                return Query {
                    ray: Ray::new(
                        Vec3A::from(target - d * dist),
                        Vec3A::from(d),
                        0.0,
                        f32::INFINITY,
                    ),
                    t_max: dist * rng.range(0.5, 2.0),
                };
            }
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
    let start = std::time::Instant::now();
    let reference = load(BuildPreset::Fastest, BvhLayout::Cwbvh);
    let queries = make_rays(&reference, rays, 0x5eed_0000 + rays as u64);
    // Occlusion on [0, t_max) is "the closest hit on [0, ∞) is nearer than t_max":
    // the same ray (origin, direction, tmin 0) gives every triangle the same t, so
    // the closest brute-force hit answers both oracles (halving the brute force).
    // `occluded_brute_force` itself is checked against that on the first rays.
    let expected: Vec<(Option<Hit>, bool)> = queries
        .par_chunks(64)
        .flat_map_iter(|chunk| {
            let rays: Vec<Ray> = chunk.iter().map(|q| q.ray).collect();
            let hits = reference.intersect_brute_force_many(&rays);
            chunk.iter().zip(hits).map(|(q, hit)| {
                let blocked = hit.is_some_and(|h| h.t < q.t_max);
                (hit, blocked)
            })
        })
        .collect();
    // The tiled oracle is the plain one, reordered: check that on the first rays.
    for (q, e) in queries.iter().zip(&expected).take(200) {
        let plain = reference.intersect_brute_force(&q.ray);
        assert_eq!(
            plain.map(|h| (h.t, h.primitive)),
            e.0.map(|h| (h.t, h.primitive)),
            "{name}: tiled brute force differs"
        );
    }
    for (q, e) in queries.iter().zip(&expected).take(1000) {
        let o =
            reference.occluded_brute_force(q.ray.origin.into(), q.ray.direction.into(), q.t_max);
        assert_eq!(
            o, e.1,
            "{name}: occluded_brute_force disagrees with the closest hit"
        );
    }
    let hits = expected.iter().filter(|e| e.0.is_some()).count();
    let blocked = expected.iter().filter(|e| e.1).count();
    eprintln!(
        "{name}: {} tris, {rays} rays, {hits} hit, {blocked} occluded (brute force {:.1} s)",
        reference.triangle_count(),
        start.elapsed().as_secs_f64()
    );
    let start = std::time::Instant::now();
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
    eprintln!(
        "{name}: builds and BVH queries {:.1} s",
        start.elapsed().as_secs_f64()
    );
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

/// PERF.md's lost hit: bunny random ray 66583 (Embree: t = 6.64e-6, primitive
/// 67138 of the peers' soup). The hit is 6.6 µm from the origin, inside the 10⁻⁴
/// window of obvhs' CWBVH node test; it must be found by both layouts.
#[test]
fn bunny_ray_66583_hits_next_to_its_origin() {
    let Some(assets) = common::assets() else {
        return;
    };
    let path = assets.join("gltf/stanford/bunny.glb");
    if !path.is_file() {
        eprintln!("skipping: {} not found", path.display());
        return;
    }
    let ray = Ray::new(
        Vec3A::new(-0.0503727, 0.03357393, -0.00127898),
        Vec3A::new(0.7064802, -0.6606739, 0.25376308),
        0.0,
        f32::INFINITY,
    );
    for layout in BvhLayout::ALL {
        let scene = load_file(&path)(BuildPreset::Medium, layout);
        let hit = scene.intersect(&ray).expect("the ray hits the bunny");
        // Embree's t to its check tolerance (1e-4 relative + 1e-5 absolute would
        // accept anything this close; 1e-4 relative alone is asked here).
        assert!(
            (hit.t - 6.642557e-6).abs() <= 1e-4 * 6.642557e-6,
            "{layout:?}: t = {}",
            hit.t
        );
        assert_eq!(scene.source_triangle(hit.primitive), 67138, "{layout:?}");
        assert!(scene.occluded(ray.origin.into(), ray.direction.into(), 1e-5));
        assert!(!scene.occluded(ray.origin.into(), ray.direction.into(), 6.6e-6));
    }
}

/// Hits at 10⁻⁶ … 10⁻³ of the scene size from the origin, in a 1 cm scene (the
/// size of MetalRoughSpheresNoTextures) and a 100 m one: the BVH must find every
/// one of them at the distance the brute force finds (no tmin clamp, no node
/// epsilon in scene units: obvhs' 10⁻⁴ entry clamp is 10⁻² of the 1 cm scene).
/// 10⁻⁶ ≈ 8 ulps of the coordinates is the floor: nearer than the rounding of
/// the vertices, the watertight test's t (a weighted sum of sheared coordinates
/// of magnitude `size`, as in Embree's robust mode) is not determined by them.
#[test]
fn hits_next_to_the_origin_are_found_at_any_scale() {
    let (p, _, _, idx) = common::quad();
    for size in [0.01f32, 100.0] {
        let mut b = GltfBuilder::new();
        let scaled: Vec<f32> = p.iter().map(|c| c * size).collect();
        let pa = b.floats(&scaled, "VEC3");
        let ia = b.indices(&idx, 5123);
        b.mesh(json!({"POSITION": pa}), Some(ia), 4, None);
        b.node(json!({"mesh": 0}));
        let dir = common::temp_dir("near-origin");
        let path = b.write(&dir, "quad");
        let mut rng = Rng::new(11);
        for layout in BvhLayout::ALL {
            let scene = load_file(&path)(BuildPreset::Medium, layout);
            for k in 0..2000 {
                // Height above the quad z = 0: 10⁻⁶ … 10⁻³ of its size.
                let h = size * 10f32.powf(rng.range(-6.0, -3.0));
                let o = Vec3::new(rng.range(0.1, 0.9) * size, rng.range(0.1, 0.9) * size, h);
                // Downwards, tilted up to 60° off the normal (from above or below).
                let mut d = rng.direction();
                d.z = -d.z.abs().max(0.5);
                let d = d.normalize();
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                let (o, d) = (o * Vec3::new(1.0, 1.0, sign), d * Vec3::new(1.0, 1.0, sign));
                let ray = Ray::new(o.into(), d.into(), 0.0, f32::INFINITY);
                let hit = scene.intersect(&ray);
                let brute = scene.intersect_brute_force(&ray);
                let expected_t = h / -(d.z * sign);
                // The test subtracts coordinates of magnitude `size` (the shear), so
                // t carries an absolute error of a few of their ulps (2⁻²³·size):
                // 8 ulps, plus 10⁻³ relative for the rest.
                let tol = 1e-3 * expected_t + 8.0 * f32::EPSILON * size;
                match (hit, brute) {
                    (Some(a), Some(b)) => {
                        assert!(
                            a.t == b.t && (a.t - expected_t).abs() <= tol,
                            "size {size} {layout:?}: t {} brute {} expected {expected_t}",
                            a.t,
                            b.t
                        );
                    }
                    other => panic!("size {size} {layout:?}: h = {h}: {other:?}"),
                }
            }
        }
    }
}

/// Watertightness: rays aimed (to f32 rounding) at the shared vertices and edge
/// midpoints of a triangulated grid far from the origin must hit. A test that is not watertight lets some of them through between
/// two triangles; Woop et al.'s test cannot (its edge functions of a shared edge
/// are the same products).
#[test]
fn rays_through_shared_edges_and_vertices_hit() {
    // 16×16 grid in z = 0, unit cells; a fan of 8 triangles around every interior vertex.
    let n = 16u32;
    let mut pos = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            pos.extend_from_slice(&[i as f32 * 0.37, j as f32 * 0.29, 0.0]);
        }
    }
    let mut ind = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i;
            let (b, c, d) = (a + 1, a + n + 1, a + n + 2);
            // Alternate the diagonal so both orientations of shared edges occur.
            if (i + j) % 2 == 0 {
                ind.extend_from_slice(&[a, b, d, a, d, c]);
            } else {
                ind.extend_from_slice(&[a, b, c, b, d, c]);
            }
        }
    }
    let mut b = GltfBuilder::new();
    let pa = b.floats(&pos, "VEC3");
    let ia = b.indices(&ind, 5125);
    b.mesh(json!({"POSITION": pa}), Some(ia), 4, None);
    b.node(json!({"mesh": 0, "translation": [1000.0, -3.0, 7.0]}));
    let dir = common::temp_dir("watertight");
    let path = b.write(&dir, "grid");
    let mut rng = Rng::new(5);
    for layout in BvhLayout::ALL {
        let scene = load_file(&path)(BuildPreset::Medium, layout);
        let mut leaks = 0;
        let mut total = 0;
        for j in 1..n {
            for i in 1..n {
                let v = Vec3::new(1000.0 + i as f32 * 0.37, -3.0 + j as f32 * 0.29, 7.0);
                let right = Vec3::new(1000.0 + (i + 1) as f32 * 0.37, v.y, 7.0);
                // The vertex and the midpoint of the edge to its right (in f32).
                for target in [v, (v + right) * 0.5] {
                    for _ in 0..8 {
                        let o = target + rng.direction() * rng.range(0.5, 5.0);
                        let d = (target - o).normalize();
                        let ray = Ray::new(o.into(), d.into(), 0.0, f32::INFINITY);
                        total += 1;
                        if scene.intersect(&ray).is_none() {
                            leaks += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(leaks, 0, "{layout:?}: {leaks} of {total} rays leaked");
    }
}
