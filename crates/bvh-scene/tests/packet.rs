//! The packet queries (`Scene::intersect_packet`, `intersect_primitive_packet`,
//! `occluded_packet`)
//! and the interleaved stream (`Scene::intersect_primitives`) against the
//! single-ray ones, bit for bit: every field of every hit, and
//! every occlusion answer, for packets of every size, coherent (one origin,
//! nearby directions: the paths of a pixel) and incoherent, rays aimed at
//! shared edges and vertices (equal-distance ties between leaves), bounded
//! and unbounded, with `tmin > 0`, and invalid shadow queries. The wide
//! layout traces packets with AVX; the binary layout and alpha-masked scenes
//! take the ray-by-ray path, which must agree as well.

mod common;

use std::path::Path;

use bvh_scene::{
    BuildPreset, BvhLayout, Hit, LoadOptions, Ray, RayWalk, STREAM_WALKS, Scene, ShadowRay,
};
use common::{GltfBuilder, Rng};
use glam::{Vec3, Vec3A};
use serde_json::json;

fn load(path: &Path, preset: BuildPreset, layout: BvhLayout) -> Scene {
    let options = LoadOptions {
        scene: None,
        preset,
    };
    Scene::load_with_layout(path, &options, layout).unwrap_or_else(|e| panic!("{e}"))
}

/// A soup of 3000 random triangles of three sizes (overlapping: many leaves
/// per ray) and a 12×12 grid of fans (each interior vertex shared by 6–8
/// triangles, in different leaves), optionally alpha-masked.
fn soup_and_grid(name: &str, masked: bool) -> std::path::PathBuf {
    let mut rng = Rng::new(11);
    let mut pos = Vec::new();
    for _ in 0..3000 {
        let c = Vec3::new(
            rng.range(-6.0, 6.0),
            rng.range(-6.0, 6.0),
            rng.range(-6.0, 6.0),
        );
        let s = [0.05f32, 0.5, 4.0][rng.below(3)];
        for _ in 0..3 {
            let v = c + rng.direction() * s * rng.f32();
            pos.extend_from_slice(&[v.x, v.y, v.z]);
        }
    }
    let n = 12u32;
    let (mut gp, mut gi) = (Vec::new(), Vec::new());
    for j in 0..=n {
        for i in 0..=n {
            gp.extend_from_slice(&[i as f32 * 0.5 - 3.0, j as f32 * 0.5 - 3.0, 7.0]);
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i;
            let (b, c, d) = (a + 1, a + n + 1, a + n + 2);
            if (i + j) % 2 == 0 {
                gi.extend_from_slice(&[a, b, d, a, d, c]);
            } else {
                gi.extend_from_slice(&[a, b, c, b, d, c]);
            }
        }
    }
    let mut b = GltfBuilder::new();
    let soup = b.floats(&pos, "VEC3");
    let material = masked.then(|| b.material(json!({"alphaMode": "MASK", "alphaCutoff": 0.5})));
    b.mesh(json!({"POSITION": soup}), None, 4, material);
    let pa = b.floats(&gp, "VEC3");
    let ia = b.indices(&gi, 5125);
    b.mesh(json!({"POSITION": pa}), Some(ia), 4, None);
    b.node(json!({"mesh": 0}));
    b.node(json!({"mesh": 1}));
    b.write(&common::temp_dir(name), name)
}

/// The grid's vertices and edge midpoints (where rays tie between leaves).
fn grid_targets() -> Vec<Vec3> {
    let mut t = Vec::new();
    for j in 1..12 {
        for i in 1..12 {
            let v = Vec3::new(i as f32 * 0.5 - 3.0, j as f32 * 0.5 - 3.0, 7.0);
            t.push(v);
            t.push((v + Vec3::new(v.x + 0.5, v.y, 7.0)) * 0.5);
        }
    }
    t
}

/// The scene's triangle centroids and vertices.
fn mesh_targets(scene: &Scene) -> Vec<Vec3> {
    (0..scene.triangle_count() as u32)
        .flat_map(|i| {
            let [a, b, c] = scene.triangle(i);
            [(a + b + c) / 3.0, a]
        })
        .collect()
}

/// Batches of rays of every size 1–8 and longer ones (several packets per
/// call), in four kinds: coherent, incoherent, aimed at `targets` (ties, on
/// shared vertices and edges), and bounded with `tmin > 0`.
fn batches(scene: &Scene, targets: &[Vec3], seed: u64) -> Vec<Vec<Ray>> {
    let mut rng = Rng::new(seed);
    let ext = Vec3::from(scene.bounds.max) - Vec3::from(scene.bounds.min);
    let size = ext.length();
    let lo = Vec3::from(scene.bounds.min) - 0.1 * ext;
    let hi = Vec3::from(scene.bounds.max) + 0.1 * ext;
    let point = |rng: &mut Rng| {
        Vec3::new(
            rng.range(lo.x, hi.x),
            rng.range(lo.y, hi.y),
            rng.range(lo.z, hi.z),
        )
    };
    let mut out = Vec::new();
    for b in 0..1200 {
        let count = [1, 2, 3, 5, 7, 8, 8, 8, 13, 21][b % 10];
        let kind = (b / 10) % 4;
        let origin = point(&mut rng);
        let axis = rng.direction();
        let rays = (0..count)
            .map(|_| {
                let (o, d, tmin, tmax) = match kind {
                    // One origin, directions within ~0.05 rad of one axis.
                    0 => (
                        origin,
                        (axis + rng.direction() * 0.05).normalize(),
                        0.0,
                        f32::INFINITY,
                    ),
                    1 => (point(&mut rng), rng.direction(), 0.0, f32::INFINITY),
                    2 => {
                        let t = targets[rng.below(targets.len())];
                        let o = t + rng.direction() * size * rng.range(0.03, 0.5);
                        (o, (t - o).normalize(), 0.0, f32::INFINITY)
                    }
                    _ => (
                        point(&mut rng),
                        rng.direction(),
                        rng.range(0.0, 0.1) * size,
                        rng.range(0.0, 0.6) * size,
                    ),
                };
                Ray::new(Vec3A::from(o), Vec3A::from(d), tmin, tmax)
            })
            .collect();
        out.push(rays);
    }
    out
}

/// Every field, bit for bit (`Debug` prints each float's shortest
/// round-trip form, signed zeros included).
fn bits(h: &Option<Hit>) -> String {
    format!("{h:?}")
}

/// `Scene::intersect_primitives` (interleaved walks) against
/// `Scene::intersect_primitive` on all the rays of `batches` at once, and on
/// streams shorter and longer than its walks.
fn check_stream(scene: &Scene, rays: &[Ray], what: &str) {
    for n in [0, 1, 3, STREAM_WALKS, STREAM_WALKS + 1, 1000, rays.len()] {
        let rays = &rays[..n.min(rays.len())];
        let mut hits = vec![None; rays.len()];
        scene.intersect_primitives(rays, &mut hits);
        for (r, h) in rays.iter().zip(&hits) {
            assert_eq!(
                format!("{h:?}"),
                format!("{:?}", scene.intersect_primitive(r)),
                "{what}: stream of {n}, ray {r:?}"
            );
        }
        for walk in [
            RayWalk::Auto,
            RayWalk::Single,
            RayWalk::Interleaved,
            RayWalk::Packet,
        ] {
            let mut by = vec![None; rays.len()];
            scene.intersect_primitives_by(rays, &mut by, walk);
            assert_eq!(
                format!("{by:?}"),
                format!("{hits:?}"),
                "{what}: {walk:?}, {n} rays"
            );
        }
    }
}

fn check(scene: &Scene, targets: &[Vec3], what: &str, seed: u64) -> (usize, usize) {
    let all: Vec<Ray> = batches(scene, targets, seed).concat();
    check_stream(scene, &all, what);
    let (mut hits, mut blocked) = (0, 0);
    let mut rng = Rng::new(seed ^ 0xabcd);
    let size = (Vec3::from(scene.bounds.max) - Vec3::from(scene.bounds.min)).length();
    for rays in batches(scene, targets, seed) {
        let mut prims = vec![None; rays.len()];
        scene.intersect_primitive_packet(&rays, &mut prims);
        for (r, p) in rays.iter().zip(&prims) {
            let single = scene.intersect_primitive(r);
            assert_eq!(format!("{p:?}"), format!("{single:?}"), "{what}: ray {r:?}");
        }
        let mut packet = vec![None; rays.len()];
        scene.intersect_packet(&rays, &mut packet);
        for (r, p) in rays.iter().zip(&packet) {
            let single = scene.intersect(r);
            assert_eq!(bits(p), bits(&single), "{what}: ray {r:?}");
            hits += usize::from(single.is_some());
        }
        // Shadow queries along the same rays: t_max from the closest hit
        // (just before, at and beyond it), random, and invalid ones.
        let shadows: Vec<ShadowRay> = rays
            .iter()
            .zip(&packet)
            .map(|(r, h)| {
                let t = h.as_ref().map_or(0.3 * size, |h| h.t);
                let t_max = match rng.below(8) {
                    0 => t,
                    1 => t * 0.999,
                    2 => f32::INFINITY,
                    3 => [0.0, -1.0, f32::NAN][rng.below(3)],
                    _ => rng.range(0.0, 0.6) * size,
                };
                let direction = if rng.below(50) == 0 {
                    Vec3::new(f32::NAN, 0.0, 1.0)
                } else {
                    r.direction.into()
                };
                ShadowRay {
                    origin: r.origin.into(),
                    direction,
                    t_max,
                }
            })
            .collect();
        let mut occluded = vec![false; shadows.len()];
        scene.occluded_packet(&shadows, &mut occluded);
        for (q, &o) in shadows.iter().zip(&occluded) {
            assert_eq!(
                o,
                scene.occluded(q.origin, q.direction, q.t_max),
                "{what}: {q:?}"
            );
            blocked += usize::from(o);
        }
    }
    (hits, blocked)
}

#[test]
fn packets_equal_single_rays_bit_for_bit() {
    #[cfg(target_arch = "x86_64")]
    if !std::arch::is_x86_feature_detected!("avx") {
        eprintln!("no AVX: the packet queries trace ray by ray here (checked all the same)");
    }
    let plain = soup_and_grid("packet-soup", false);
    let masked = soup_and_grid("packet-soup-masked", true);
    for (path, name) in [(&plain, "soup"), (&masked, "masked soup")] {
        for layout in BvhLayout::ALL {
            for preset in [BuildPreset::Fastest, BuildPreset::Medium] {
                let scene = load(path, preset, layout);
                let what = format!("{name} {layout:?} {preset:?}");
                let (hits, blocked) = check(&scene, &grid_targets(), &what, 3);
                eprintln!("{what}: {hits} hits, {blocked} shadow rays blocked");
                // The rays must exercise both outcomes (a test of nothing fails nothing).
                assert!(
                    hits > 2000 && blocked > 1000,
                    "{what}: {hits} hits, {blocked} blocked"
                );
            }
        }
    }
}

#[test]
fn packets_equal_single_rays_on_the_bunny() {
    let Some(assets) = common::assets() else {
        return;
    };
    let path = assets.join("gltf/stanford/bunny.glb");
    if !path.exists() {
        eprintln!("skipped: {} is absent", path.display());
        return;
    }
    let scene = load(&path, BuildPreset::Medium, BvhLayout::Cwbvh);
    let (hits, blocked) = check(&scene, &mesh_targets(&scene), "bunny", 9);
    eprintln!("bunny: {hits} hits, {blocked} shadow rays blocked");
    assert!(
        hits > 2000 && blocked > 1000,
        "{hits} hits, {blocked} blocked"
    );
}
