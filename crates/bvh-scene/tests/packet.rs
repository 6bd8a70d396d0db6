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
    BuildPreset, BvhLayout, Hit, LoadOptions, PACKET_LANES, Ray, RayWalk, STREAM_WALKS, Scene,
    ShadowRay, offset_ray_origin,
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
    soup_and_grid_of(name, masked, 3000, 12)
}

/// [`soup_and_grid`] with `soup` random triangles and an `n`×`n` grid.
fn soup_and_grid_of(name: &str, masked: bool, soup: usize, n: u32) -> std::path::PathBuf {
    let mut rng = Rng::new(11);
    let mut pos = Vec::new();
    for _ in 0..soup {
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
    grid_targets_of(12)
}

/// [`grid_targets`] of an `n`×`n` grid.
fn grid_targets_of(n: u32) -> Vec<Vec3> {
    let mut t = Vec::new();
    for j in 1..n {
        for i in 1..n {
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

/// The rays of 8 paths traced in lockstep lanes, as a path tracer that runs
/// them together makes them: the lanes at different depths, so each packet
/// holds bounces off points all over the scene in cosine-distributed
/// directions, and shadow rays from those points to random points on
/// `targets` (the lights of a path tracer), bounded just short of them; some
/// lanes idle (partial packets of 1–8 rays). Every packet's closest hits and
/// occlusion answers must equal the single-ray queries', bit for bit.
fn check_lockstep_paths(scene: &Scene, targets: &[Vec3], what: &str, seed: u64) -> (usize, usize) {
    let mut rng = Rng::new(seed);
    let ext = Vec3::from(scene.bounds.max) - Vec3::from(scene.bounds.min);
    let lo = Vec3::from(scene.bounds.min);
    // Directions with equal or zero components (signed), where the
    // dominant-axis choice and the near planes tie.
    let special: Vec<Vec3> = [-1.0f32, -0.0, 0.0, 1.0]
        .iter()
        .flat_map(|&x| [-1.0f32, -0.0, 0.0, 1.0].map(move |y| (x, y)))
        .flat_map(|(x, y)| [-1.0f32, -0.0, 0.0, 1.0].map(move |z| Vec3::new(x, y, z)))
        .filter(|d| d.length_squared() > 0.0)
        .collect();
    let camera = |rng: &mut Rng| {
        let o = lo + ext * Vec3::new(rng.f32(), rng.f32(), rng.f32());
        let t = targets[rng.below(targets.len())];
        let d = if rng.below(4) == 0 {
            special[rng.below(special.len())]
        } else {
            (t - o).normalize()
        };
        Ray::new(Vec3A::from(o), Vec3A::from(d), 0.0, f32::INFINITY)
    };
    // Lane l's next ray; restarted at a random depth so the lanes differ.
    let mut lanes: Vec<Ray> = (0..PACKET_LANES).map(|_| camera(&mut rng)).collect();
    let (mut hits, mut blocked) = (0, 0);
    // Packets of one special direction from random origins (coherent),
    // closest hit and occlusion.
    for (k, &d) in special.iter().enumerate() {
        let count = 1 + k % PACKET_LANES;
        let rays: Vec<Ray> = (0..count)
            .map(|_| {
                let o = lo + ext * Vec3::new(rng.f32(), rng.f32(), rng.f32());
                Ray::new(Vec3A::from(o), Vec3A::from(d), 0.0, f32::INFINITY)
            })
            .collect();
        let mut packet = vec![None; count];
        scene.intersect_packet(&rays, &mut packet);
        let shadows: Vec<ShadowRay> = rays
            .iter()
            .map(|r| ShadowRay {
                origin: r.origin.into(),
                direction: d,
                t_max: rng.range(0.0, 1.5) * ext.length(),
            })
            .collect();
        let mut occluded = vec![false; count];
        scene.occluded_packet(&shadows, &mut occluded);
        for ((r, p), (q, &o)) in rays.iter().zip(&packet).zip(shadows.iter().zip(&occluded)) {
            assert_eq!(bits(p), bits(&scene.intersect(r)), "{what}: {r:?}");
            assert_eq!(
                o,
                scene.occluded(q.origin, q.direction, q.t_max),
                "{what}: {q:?}"
            );
            hits += usize::from(p.is_some());
        }
    }
    for round in 0..600 {
        // A partial packet every fourth round: its size 1–8.
        let count = if round % 4 == 3 {
            1 + rng.below(PACKET_LANES)
        } else {
            PACKET_LANES
        };
        let rays: Vec<Ray> = lanes[..count].to_vec();
        let mut packet = vec![None; count];
        scene.intersect_packet(&rays, &mut packet);
        let mut shadows = Vec::with_capacity(count);
        for (l, (r, p)) in rays.iter().zip(&packet).enumerate() {
            let single = scene.intersect(r);
            assert_eq!(
                bits(p),
                bits(&single),
                "{what}: round {round} lane {l}: {r:?}"
            );
            hits += usize::from(single.is_some());
            let Some(h) = single else {
                lanes[l] = camera(&mut rng);
                continue;
            };
            let n = Vec3::from(if h.front_face {
                h.geometric_normal
            } else {
                -h.geometric_normal
            });
            let o = offset_ray_origin(h.point.into(), n);
            let target = targets[rng.below(targets.len())]
                + (Vec3::new(rng.f32(), rng.f32(), rng.f32()) - 0.5) * 0.02 * ext.length();
            let to = target - o;
            let dist = to.length();
            if dist > 0.0 {
                shadows.push(ShadowRay {
                    origin: o,
                    direction: to / dist,
                    t_max: dist * (1.0 - 1e-3),
                });
            }
            // Cosine-weighted about n (Malley's method), or a restart.
            lanes[l] = if rng.below(5) == 0 {
                camera(&mut rng)
            } else {
                let (u1, u2) = (rng.f32(), rng.f32());
                let (rad, phi) = (u1.sqrt(), std::f32::consts::TAU * u2);
                let (t, b) = n.any_orthonormal_pair();
                let d =
                    (rad * phi.cos()) * t + (rad * phi.sin()) * b + (1.0 - u1).max(0.0).sqrt() * n;
                Ray::new(
                    Vec3A::from(o),
                    Vec3A::from(d.normalize()),
                    0.0,
                    f32::INFINITY,
                )
            };
        }
        let mut occluded = vec![false; shadows.len()];
        scene.occluded_packet(&shadows, &mut occluded);
        for (q, &o) in shadows.iter().zip(&occluded) {
            assert_eq!(
                o,
                scene.occluded(q.origin, q.direction, q.t_max),
                "{what}: round {round}: {q:?}"
            );
            blocked += usize::from(o);
        }
    }
    (hits, blocked)
}

/// Small scenes (a few wide nodes, so a packet's rays share most of its
/// nodes and leaves) against the single-ray queries, bit for bit: the
/// Cornell box (32 triangles, 3 nodes) and a small soup with a grid of fans
/// (ties on shared edges and vertices), with the batches of [`check`] and
/// lockstep paths.
#[test]
fn small_scenes_packets_equal_single_rays() {
    let cornell = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell-box.gltf");
    let soup = soup_and_grid_of("packet-small-soup", false, 16, 4);
    for (path, name) in [(&cornell, "cornell"), (&soup, "small soup")] {
        for preset in [BuildPreset::Fastest, BuildPreset::Medium] {
            let scene = load(path, preset, BvhLayout::Cwbvh);
            let what = format!("{name} {preset:?}");
            let targets = if name == "cornell" {
                mesh_targets(&scene)
            } else {
                grid_targets_of(4)
            };
            assert!(
                scene.stats.bvh_nodes <= 16,
                "{what}: {} nodes (not a small tree)",
                scene.stats.bvh_nodes
            );
            let (hits, blocked) = check(&scene, &targets, &what, 5);
            let (path_hits, path_blocked) = check_lockstep_paths(&scene, &targets, &what, 6);
            eprintln!(
                "{what}: {} nodes; batches {hits} hits, {blocked} blocked; \
                 paths {path_hits} hits, {path_blocked} blocked",
                scene.stats.bvh_nodes
            );
            assert!(
                hits > 2000 && blocked > 500,
                "{what}: {hits} hits, {blocked} blocked"
            );
            assert!(
                path_hits > 2000 && path_blocked > 100,
                "{what}: paths {path_hits} hits, {path_blocked} blocked"
            );
        }
    }
}

/// Lockstep paths (incoherent packets: lanes at different depths, origins
/// and directions) in the larger scenes.
#[test]
fn lockstep_paths_equal_single_rays() {
    let plain = soup_and_grid("packet-soup-paths", false);
    let scene = load(&plain, BuildPreset::Medium, BvhLayout::Cwbvh);
    let (hits, blocked) = check_lockstep_paths(&scene, &grid_targets(), "soup", 7);
    assert!(
        hits > 2000 && blocked > 100,
        "soup: {hits} hits, {blocked} blocked"
    );
    let Some(assets) = common::assets() else {
        return;
    };
    let path = assets.join("gltf/stanford/bunny.glb");
    if path.exists() {
        let scene = load(&path, BuildPreset::Medium, BvhLayout::Cwbvh);
        let (hits, blocked) = check_lockstep_paths(&scene, &mesh_targets(&scene), "bunny", 8);
        assert!(
            hits > 1000 && blocked > 100,
            "bunny: {hits} hits, {blocked} blocked"
        );
    }
}
