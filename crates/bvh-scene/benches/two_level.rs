//! Flattened instances vs a two-level BVH (TLAS over instances, one BLAS per
//! unique mesh primitive) on MetalRoughSpheresNoTextures, for issue 2
//! ("Instancing"). Three configurations, all obvhs CWBVH, PLOC Medium preset:
//!
//! - `flat-project`: the project's [`bvh_scene::Scene`] (flattened, full [`bvh_scene::Hit`]
//!   per closest hit: barycentrics, normals, uv, material);
//! - `flat-obvhs`: a CWBVH over all world triangles built here, returning only `t`
//!   (isolates the layout from the project's per-hit shading work);
//! - `two-level`: a prototype built here: a CWBVH BLAS per unique primitive (deduped
//!   by its POSITION and index accessors) in its own frame, a CWBVH TLAS over the
//!   instances' world boxes, and per instance the ray moved into the BLAS frame by
//!   the inverse instance matrix. The transformed direction is not normalized, so
//!   `t` is the same number in every frame and BLAS hits compare directly.
//!
//! obvhs' `CwBvh::ray_traverse_tlas_blas` is not used: it never transforms the ray
//! (its docs say so), which only fits BLASes already in world space, i.e. no
//! sharing. The prototype nests two `ray_traverse` calls instead (the obvhs docs
//! suggest two separate traversals on the CPU); the TLAS closure returns the BLAS's
//! closest `t`, so the TLAS shrinks `tmax` exactly as for a triangle.
//!
//! Build times are wall-clock medians of [`BUILD_REPEATS`] builds (rayon, all
//! cores), traversal is single-threaded criterion with `Throughput::Elements`.
//! The setup checks that all three give the same closest `t` (10⁻⁴ relative) on
//! 10⁴ rays and panics otherwise. It prints its figures; none are kept in the repository.
//!
//! `cargo bench -p bvh-scene --bench two_level -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

use bvh_scene::{DEFAULT_CAMERA_YFOV, LoadOptions, Scene, default_camera};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{Affine3A, Mat4, Vec3, Vec3A};
use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    bvh2::reinsertion::ReinsertionOptimizer,
    cwbvh::{CwBvh, bvh2_to_cwbvh::bvh2_to_cwbvh, node::CwBvhNode},
    ploc::PlocBuilder,
    ray::{Ray, RayHit},
    rt_triangle::RtTriangle,
};

/// Rays per traversal set (a 316 × 316 primary grid; as many random rays).
const RAYS: usize = 100_000;
/// Rays of the correctness check (half primary, half random).
const CHECK_RAYS: usize = 10_000;
/// Relative part of the `t` tolerance: the three configurations run the same
/// Möller–Trumbore test, on triangles whose vertices went through different
/// single-precision transforms (object → world for the flat BVHs, the ray's
/// origin world → object for the two-level one), a few ulps (~10⁻⁶ relative)
/// each; 10⁻⁴ is far above that and far below the gap between two surfaces.
const T_REL_TOL: f32 = 1e-4;
/// Absolute part, in units of `u·C` (u = 2⁻²⁴, C the largest world coordinate
/// magnitude). Each transform rounds a point by at most ~4u·C per coordinate (3
/// products and 3 sums, all terms ≤ C), so the surface moves relative to the ray
/// by ≲ 8√3·u·C between the flat and the two-level frame, and `t` by that over
/// |cos θ|. That is absolute, not relative to `t`: the check found random rays
/// starting 10⁻⁷ m from a sphere (|Δt| ≈ 10⁻¹⁰ m ≈ 0.25u·C, 2·10⁻⁴ relative).
/// 64u·C covers the worst case down to |cos θ| ≈ 0.2 and is still 4·10⁻⁶ of the
/// scene size, far below the distance to any other surface.
const T_ABS_TOL_ULPS: f32 = 64.0;
const BUILD_REPEATS: usize = 3;
/// Passes per configuration and ray set of the CPU-time measurement.
const CPU_ROUNDS: usize = 5;

fn next(state: &mut u64) -> f32 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 40) as f32 / (1u64 << 24) as f32
}

/// CPU time this thread has run, in ns (`/proc/thread-self/schedstat`, first
/// field), so throughput can also be quoted per CPU-second: on the shared,
/// overloaded machine wall time mostly measures the scheduler.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Closest-hit rays per CPU-second, in millions, over `passes` passes of `set`.
fn cpu_mrays(set: &[Ray], passes: usize, mut f: impl FnMut(&Ray) -> bool) -> Option<f64> {
    let start = thread_cpu_ns()?;
    for _ in 0..passes {
        black_box(set.iter().filter(|r| f(r)).count());
    }
    let ns = thread_cpu_ns()? - start;
    Some((passes * set.len()) as f64 / ns as f64 * 1e3)
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "n/a".to_owned())
}

// ---------------------------------------------------------------- glTF → meshes

/// One unique primitive in its own (object) frame.
struct Mesh {
    positions: Vec<Vec3>,
    /// Non-degenerate triangles.
    triangles: Vec<[u32; 3]>,
}

struct Instance {
    world_from_object: Mat4,
    mesh: usize,
}

/// Meshes deduped by (POSITION accessor, index accessor) and their instances in
/// the default scene (node transforms composed depth-first). Only `TRIANGLES`
/// occur in this asset; anything else panics (a bench on a known file).
fn load_instances(path: &Path) -> (Vec<Mesh>, Vec<Instance>) {
    let (doc, buffers, _) = gltf::import(path).expect("import the glTF");
    let mut meshes = Vec::new();
    let mut key_to_mesh = std::collections::HashMap::new();
    let mut instances = Vec::new();
    let scene = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .expect("a scene");
    let mut stack: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            for prim in mesh.primitives() {
                assert_eq!(prim.mode(), gltf::mesh::Mode::Triangles, "TRIANGLES only");
                let key = (
                    prim.get(&gltf::Semantic::Positions)
                        .expect("POSITION")
                        .index(),
                    prim.indices().map(|a| a.index()),
                );
                let index = *key_to_mesh.entry(key).or_insert_with(|| {
                    let reader = prim.reader(|b| Some(&buffers[b.index()]));
                    let positions: Vec<Vec3> = reader
                        .read_positions()
                        .expect("positions")
                        .map(Vec3::from)
                        .collect();
                    let indices: Vec<u32> = match reader.read_indices() {
                        Some(i) => i.into_u32().collect(),
                        None => (0..positions.len() as u32).collect(),
                    };
                    let triangles = indices
                        .chunks_exact(3)
                        .map(|c| [c[0], c[1], c[2]])
                        .filter(|&[a, b, c]| {
                            let (a, b, c) = (
                                positions[a as usize],
                                positions[b as usize],
                                positions[c as usize],
                            );
                            // Exactly-zero area, as the project drops them.
                            (b - a).cross(c - a) != Vec3::ZERO
                        })
                        .collect();
                    meshes.push(Mesh {
                        positions,
                        triangles,
                    });
                    meshes.len() - 1
                });
                instances.push(Instance {
                    world_from_object: world,
                    mesh: index,
                });
            }
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    (meshes, instances)
}

// ---------------------------------------------------------------- shared build

/// The project's robustness measures, redone here (see `src/bvh.rs` and
/// `src/scene.rs`): coordinates scaled by a power of two `2ᵏ` so the largest
/// magnitude is about 2²⁰ (exact in floating point; it moves obvhs' absolute
/// 10⁻⁴ CWBVH entry-distance clamp far below the scene size, and it keeps object
/// frames of sub-millimetre meshes away from `safe_inverse`'s 1.2·10⁻⁷ direction
/// floor once rays are transformed into them).
fn pow2_scale(max_abs: f32) -> f32 {
    let c = max_abs.max(f32::MIN_POSITIVE);
    2.0f32.powi((20 - c.log2().ceil() as i32).clamp(-60, 60))
}

/// Box padding `8u·(C + D)` of the project (`src/bvh.rs::box_padding`): a
/// grazing ray on a box flat along an axis can miss it by one slab-test rounding,
/// which is below `4u·(C + D)` (C the largest coordinate, D the diagonal).
fn box_padding(bounds: &Aabb) -> f32 {
    let c = bounds.min.abs().max(bounds.max.abs()).max_element();
    8.0 * (f32::EPSILON / 2.0) * (c + bounds.diagonal().length())
}

fn bounds_of(points: impl Iterator<Item = Vec3A>) -> Aabb {
    let mut b = Aabb::empty();
    for p in points {
        b.extend(p);
    }
    b
}

/// PLOC + reinsertion + BVH2 → CWBVH, as the project's `Accel::build`.
fn build_cwbvh(aabbs: &[Aabb], max_prims_per_leaf: u32) -> CwBvh {
    let config = BvhBuildParams::medium_build();
    let mut bvh2 = PlocBuilder::with_capacity(aabbs.len()).build(
        config.ploc_search_distance,
        aabbs,
        (0..aabbs.len() as u32).collect(),
        config.sort_precision,
        config.search_depth_threshold,
    );
    ReinsertionOptimizer::default().run(&mut bvh2, config.reinsertion_batch_ratio, None);
    bvh2_to_cwbvh(&bvh2, max_prims_per_leaf, true, false)
}

/// CWBVH over triangles; returns the BVH (primitive indices dropped) and the
/// triangles in leaf order.
fn build_triangle_bvh(tris: &[[Vec3A; 3]]) -> (CwBvh, Vec<RtTriangle>) {
    let bounds = bounds_of(tris.iter().flatten().copied());
    let pad = box_padding(&bounds);
    let aabbs: Vec<Aabb> = tris
        .iter()
        .map(|t| {
            let b = Aabb::from_points(t);
            Aabb::new(b.min - pad, b.max + pad)
        })
        .collect();
    let mut bvh = build_cwbvh(
        &aabbs,
        BvhBuildParams::medium_build()
            .max_prims_per_leaf
            .clamp(1, 3),
    );
    let ordered = bvh
        .primitive_indices
        .iter()
        .map(|&i| {
            let [a, b, c] = tris[i as usize];
            RtTriangle::new(a, b, c)
        })
        .collect();
    bvh.primitive_indices = Vec::new();
    bvh.nodes.shrink_to_fit();
    (bvh, ordered)
}

fn node_bytes(bvh: &CwBvh) -> usize {
    bvh.nodes.capacity() * size_of::<CwBvhNode>() + bvh.primitive_indices.capacity() * 4
}

/// Ray in a frame `scale` times the world: origin and t range scaled, direction kept.
fn scaled(ray: &Ray, scale: f32) -> Ray {
    Ray {
        origin: ray.origin * scale,
        tmin: ray.tmin * scale,
        tmax: ray.tmax * scale,
        ..*ray
    }
}

// ---------------------------------------------------------------- flat (obvhs)

struct Flat {
    bvh: CwBvh,
    tris: Vec<RtTriangle>,
    scale: f32,
}

impl Flat {
    fn build(meshes: &[Mesh], instances: &[Instance], scale: f32) -> Flat {
        let s = Mat4::from_scale(Vec3::splat(scale));
        let world: Vec<[Vec3A; 3]> = instances
            .iter()
            .flat_map(|inst| {
                let m = s * inst.world_from_object;
                let mesh = &meshes[inst.mesh];
                mesh.triangles.iter().map(move |t| {
                    t.map(|v| Vec3A::from(m.transform_point3(mesh.positions[v as usize])))
                })
            })
            .collect();
        let (bvh, tris) = build_triangle_bvh(&world);
        Flat { bvh, tris, scale }
    }

    fn bytes(&self) -> usize {
        node_bytes(&self.bvh) + self.tris.capacity() * size_of::<RtTriangle>()
    }

    /// Closest hit: world `t`.
    fn intersect(&self, ray: &Ray) -> Option<f32> {
        let mut hit = RayHit::none();
        self.bvh
            .ray_traverse(scaled(ray, self.scale), &mut hit, |r, p| {
                self.tris[p].intersect(r)
            })
            .then(|| hit.t / self.scale)
    }
}

// ---------------------------------------------------------------- two-level

struct Blas {
    bvh: CwBvh,
    tris: Vec<RtTriangle>,
}

/// An instance as the TLAS leaf sees it.
struct TlasLeaf {
    /// BVH-world frame (world × `scale`) → the BLAS's frame (object × its own
    /// power-of-two scale). Affine, so `t` is preserved with the direction
    /// transformed but not normalized.
    blas_from_bvh: Affine3A,
    blas: u32,
}

struct TwoLevel {
    tlas: CwBvh,
    /// In TLAS leaf order (so `tlas.primitive_indices` is not needed).
    leaves: Vec<TlasLeaf>,
    blas: Vec<Blas>,
    scale: f32,
}

impl TwoLevel {
    fn build(meshes: &[Mesh], instances: &[Instance], scale: f32) -> TwoLevel {
        let mut blas_scales = Vec::with_capacity(meshes.len());
        let blas = meshes
            .iter()
            .map(|mesh| {
                let c = mesh
                    .positions
                    .iter()
                    .fold(0.0f32, |m, p| m.max(p.abs().max_element()));
                let s = pow2_scale(c);
                blas_scales.push(s);
                let tris: Vec<[Vec3A; 3]> = mesh
                    .triangles
                    .iter()
                    .map(|t| t.map(|v| Vec3A::from(mesh.positions[v as usize] * s)))
                    .collect();
                let (bvh, tris) = build_triangle_bvh(&tris);
                Blas { bvh, tris }
            })
            .collect::<Vec<_>>();
        // Instance boxes in the BVH-world frame, from the transformed vertices the
        // instance actually uses (tighter than transformed object boxes).
        let world_scale = Mat4::from_scale(Vec3::splat(scale));
        let boxes: Vec<Aabb> = instances
            .iter()
            .map(|inst| {
                let m = world_scale * inst.world_from_object;
                let mesh = &meshes[inst.mesh];
                bounds_of(
                    mesh.triangles
                        .iter()
                        .flatten()
                        .map(|&v| Vec3A::from(m.transform_point3(mesh.positions[v as usize]))),
                )
            })
            .collect();
        let pad = box_padding(&boxes.iter().fold(Aabb::empty(), |a, b| a.union(b)));
        let padded: Vec<Aabb> = boxes
            .iter()
            .map(|b| Aabb::new(b.min - pad, b.max + pad))
            .collect();
        // One instance per TLAS leaf slot: every "primitive" costs a BLAS walk.
        let mut tlas = build_cwbvh(&padded, 1);
        let leaves = tlas
            .primitive_indices
            .iter()
            .map(|&i| {
                let inst = &instances[i as usize];
                let s_b = blas_scales[inst.mesh];
                // x_blas = s_b · M⁻¹ · (x_bvh / scale)
                let m = Mat4::from_scale(Vec3::splat(s_b))
                    * inst.world_from_object.inverse()
                    * Mat4::from_scale(Vec3::splat(1.0 / scale));
                TlasLeaf {
                    blas_from_bvh: Affine3A::from_mat4(m),
                    blas: inst.mesh as u32,
                }
            })
            .collect();
        tlas.primitive_indices = Vec::new();
        tlas.nodes.shrink_to_fit();
        TwoLevel {
            tlas,
            leaves,
            blas,
            scale,
        }
    }

    /// (TLAS bytes incl. instance records, BLAS node bytes, BLAS triangle bytes).
    fn bytes(&self) -> (usize, usize, usize) {
        (
            node_bytes(&self.tlas) + self.leaves.capacity() * size_of::<TlasLeaf>(),
            self.blas.iter().map(|b| node_bytes(&b.bvh)).sum(),
            self.blas
                .iter()
                .map(|b| b.tris.capacity() * size_of::<RtTriangle>())
                .sum(),
        )
    }

    /// Closest hit: world `t`, TLAS leaf, BLAS triangle.
    fn intersect(&self, ray: &Ray) -> Option<(f32, u32, u32)> {
        let mut hit = RayHit::none();
        let mut triangle = u32::MAX;
        let found = self
            .tlas
            .ray_traverse(scaled(ray, self.scale), &mut hit, |r, leaf| {
                let l = &self.leaves[leaf];
                let blas = &self.blas[l.blas as usize];
                let local = Ray::new(
                    l.blas_from_bvh.transform_point3a(r.origin),
                    l.blas_from_bvh.transform_vector3a(r.direction),
                    r.tmin,
                    r.tmax,
                );
                let mut h = RayHit::none();
                if blas
                    .bvh
                    .ray_traverse(local, &mut h, |lr, p| blas.tris[p].intersect(lr))
                {
                    triangle = h.primitive_id;
                    h.t
                } else {
                    f32::INFINITY
                }
            });
        found.then(|| (hit.t / self.scale, hit.primitive_id, triangle))
    }

    /// How many BLASes a closest-hit query enters (the TLAS walk of
    /// [`TwoLevel::intersect`], counting leaf visits).
    fn blas_visits(&self, ray: &Ray) -> usize {
        let mut visits = 0;
        let mut hit = RayHit::none();
        self.tlas
            .ray_traverse(scaled(ray, self.scale), &mut hit, |r, leaf| {
                visits += 1;
                let l = &self.leaves[leaf];
                let blas = &self.blas[l.blas as usize];
                let local = Ray::new(
                    l.blas_from_bvh.transform_point3a(r.origin),
                    l.blas_from_bvh.transform_vector3a(r.direction),
                    r.tmin,
                    r.tmax,
                );
                let mut h = RayHit::none();
                if blas
                    .bvh
                    .ray_traverse(local, &mut h, |lr, p| blas.tris[p].intersect(lr))
                {
                    h.t
                } else {
                    f32::INFINITY
                }
            });
        visits
    }
}

// ---------------------------------------------------------------- rays

/// Primary rays: a 316 × 316 pinhole grid from the default camera framing the
/// bounds; random rays: origins uniform in the bounds, uniform directions.
fn rays(bounds: &Aabb) -> (Vec<Ray>, Vec<Ray>) {
    let cam = default_camera(bounds);
    let eye = cam.world_from_camera.w_axis.truncate();
    let side = (RAYS as f32).sqrt() as usize;
    let tan = (0.5 * DEFAULT_CAMERA_YFOV).tan();
    let primary = (0..side * side)
        .map(|k| {
            let (x, y) = (
                ((k % side) as f32 + 0.5) / side as f32 * 2.0 - 1.0,
                ((k / side) as f32 + 0.5) / side as f32 * 2.0 - 1.0,
            );
            let d = cam
                .world_from_camera
                .transform_vector3(Vec3::new(x * tan, -y * tan, -1.0))
                .normalize();
            Ray::new_inf(Vec3A::from(eye), Vec3A::from(d))
        })
        .collect();
    let (lo, hi) = (Vec3::from(bounds.min), Vec3::from(bounds.max));
    let mut s = 7u64;
    let random = (0..RAYS)
        .map(|_| {
            let o = lo + (hi - lo) * Vec3::new(next(&mut s), next(&mut s), next(&mut s));
            // Rejection-sample the unit ball so directions are uniform on the sphere.
            let d = loop {
                let v = Vec3::new(next(&mut s), next(&mut s), next(&mut s)) * 2.0 - 1.0;
                let l2 = v.length_squared();
                if l2 > 1e-6 && l2 <= 1.0 {
                    break v / l2.sqrt();
                }
            };
            Ray::new_inf(Vec3A::from(o), Vec3A::from(d))
        })
        .collect();
    (primary, random)
}

/// Same closest hit within `T_REL_TOL·t + T_ABS_TOL_ULPS·u·C`, `c` = C.
fn same_t(a: Option<f32>, b: Option<f32>, c: f32) -> bool {
    let abs = T_ABS_TOL_ULPS * (f32::EPSILON / 2.0) * c;
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => (a - b).abs() <= T_REL_TOL * a.abs().max(b.abs()) + abs,
        _ => false,
    }
}

fn median_seconds(mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..BUILD_REPEATS)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[BUILD_REPEATS / 2]
}

const MB: f64 = 1e6;

fn benches(c: &mut Criterion) {
    let assets = std::env::var_os("RENDER_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/assets"));
    let path = assets
        .join("gltf/khronos/MetalRoughSpheresNoTextures/glTF/MetalRoughSpheresNoTextures.gltf");
    if !path.exists() {
        eprintln!("skipping the two-level bench: {} not found", path.display());
        return;
    }
    eprintln!(
        "load average at start: {} ({} rayon threads for builds)",
        load_average(),
        rayon::current_num_threads()
    );

    // Builds, back to back.
    let project = Scene::load(&path, &LoadOptions::default()).expect("project load");
    let mut project_build = vec![project.stats.build_seconds];
    let project_load = median_seconds(|| {
        let s = Scene::load(&path, &LoadOptions::default()).expect("project load");
        project_build.push(s.stats.build_seconds);
    });
    project_build.sort_by(f64::total_cmp);
    let project_build = project_build[project_build.len() / 2];

    let start = Instant::now();
    let (meshes, instances) = load_instances(&path);
    let import_seconds = start.elapsed().as_secs_f64();
    let unique: usize = meshes.iter().map(|m| m.triangles.len()).sum();
    let total: usize = instances
        .iter()
        .map(|i| meshes[i.mesh].triangles.len())
        .sum();
    eprintln!(
        "{} instances of {} unique primitives: {unique} unique triangles, {total} in the scene \
         (project: {} / {}); gltf import {import_seconds:.3} s",
        instances.len(),
        meshes.len(),
        project.stats.unique_triangles,
        project.stats.triangles
    );
    assert_eq!(
        total, project.stats.triangles,
        "same triangles as the project"
    );
    let (_, world_max) = world_bounds(&meshes, &instances);
    let scale = pow2_scale(world_max);

    let flat = Flat::build(&meshes, &instances, scale);
    let flat_seconds = median_seconds(|| {
        black_box(Flat::build(&meshes, &instances, scale));
    });
    let two = TwoLevel::build(&meshes, &instances, scale);
    let two_seconds = median_seconds(|| {
        black_box(TwoLevel::build(&meshes, &instances, scale));
    });

    let project_bvh =
        project.stats.bvh_nodes * size_of::<CwBvhNode>() + total * size_of::<RtTriangle>();
    let (tlas_b, blas_nodes_b, blas_tris_b) = two.bytes();
    eprintln!(
        "build (median of {BUILD_REPEATS}, s): flat-project {project_build:.3} (BVH; whole load {project_load:.3}), \
         flat-obvhs {flat_seconds:.3} (flatten + BVH), two-level {two_seconds:.3} (all BLAS + TLAS)"
    );
    eprintln!(
        "memory (MB): flat-project {:.2} total ({:.2} nodes+triangles, {} nodes), \
         flat-obvhs {:.2} ({} nodes), two-level {:.3} (TLAS+instances {:.4}, BLAS nodes {:.3}, \
         BLAS triangles {:.3}; {} TLAS nodes, {} BLAS nodes)",
        project.stats.memory_bytes as f64 / MB,
        project_bvh as f64 / MB,
        project.stats.bvh_nodes,
        flat.bytes() as f64 / MB,
        flat.bvh.nodes.len(),
        (tlas_b + blas_nodes_b + blas_tris_b) as f64 / MB,
        tlas_b as f64 / MB,
        blas_nodes_b as f64 / MB,
        blas_tris_b as f64 / MB,
        two.tlas.nodes.len(),
        two.blas.iter().map(|b| b.bvh.nodes.len()).sum::<usize>()
    );

    let (primary, random) = rays(&project.bounds);

    // Correctness: the same closest t from all three on 10⁴ rays.
    let check = primary
        .iter()
        .step_by(primary.len() / (CHECK_RAYS / 2))
        .take(CHECK_RAYS / 2)
        .chain(random.iter().take(CHECK_RAYS / 2));
    let (mut hits, mut bad) = (0usize, Vec::new());
    let (mut worst_rel, mut worst_abs, mut worst_normal) = (0.0f32, 0.0f32, 0.0f32);
    for (k, ray) in check.enumerate() {
        let project_hit = project.intersect(ray);
        let p = project_hit.map(|h| h.t);
        let f = flat.intersect(ray);
        let t = two.intersect(ray).map(|h| h.0);
        hits += p.is_some() as usize;
        if let (Some(p), Some(t)) = (p, t) {
            worst_rel = worst_rel.max((p - t).abs() / p);
            let ulps = (p - t).abs() / (f32::EPSILON / 2.0 * world_max);
            worst_abs = worst_abs.max(ulps);
            // The part of the error the derivation bounds: along the normal.
            let cos = project_hit.map_or(1.0, |h| h.geometric_normal.dot(ray.direction).abs());
            worst_normal = worst_normal.max(ulps * cos);
        }
        if !(same_t(p, f, world_max) && same_t(p, t, world_max)) {
            let mesh = two.intersect(ray).map(|h| two.leaves[h.1 as usize].blas);
            bad.push((k, ray.origin, ray.direction, mesh, p, f, t));
        }
    }
    assert!(
        bad.is_empty(),
        "{} of {CHECK_RAYS} rays disagree (ray, origin, direction, two-level mesh, project t, flat-obvhs t, two-level t): {:?}",
        bad.len(),
        &bad[..bad.len().min(10)]
    );
    eprintln!(
        "correctness: {CHECK_RAYS} rays agree ({hits} hits); two-level vs project: \
         max |Δt|/t {worst_rel:.2e}, max |Δt| {worst_abs:.3} u·C, \
         max |Δt·cos θ| {worst_normal:.3} u·C (C = {world_max:.4})"
    );

    for (kind, set) in [("primary", &primary), ("random", &random)] {
        let visits: usize = set.iter().map(|r| two.blas_visits(r)).sum();
        let hit_share =
            set.iter().filter(|r| flat.intersect(r).is_some()).count() as f64 / set.len() as f64;
        eprintln!(
            "{kind}: {:.1} % hit, two-level enters {:.2} BLASes per ray",
            100.0 * hit_share,
            visits as f64 / set.len() as f64
        );
    }
    // Load-independent figures, configurations interleaved pass by pass.
    for (kind, set) in [("primary", &primary), ("random", &random)] {
        let mut m = [Vec::new(), Vec::new(), Vec::new()];
        for _ in 0..CPU_ROUNDS {
            m[0].extend(cpu_mrays(set, 1, |r| project.intersect(r).is_some()));
            m[1].extend(cpu_mrays(set, 1, |r| flat.intersect(r).is_some()));
            m[2].extend(cpu_mrays(set, 1, |r| two.intersect(r).is_some()));
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        };
        eprintln!(
            "{kind}, Mrays per CPU-second (median of {CPU_ROUNDS} interleaved passes): \
             flat-project {:.3}, flat-obvhs {:.3}, two-level {:.3}",
            median(&mut m[0]),
            median(&mut m[1]),
            median(&mut m[2])
        );
    }
    for (kind, set) in [("primary", &primary), ("random", &random)] {
        let mut g = c.benchmark_group(format!("two_level/closest/{kind}"));
        g.sample_size(10);
        g.throughput(Throughput::Elements(set.len() as u64));
        g.bench_function("flat-project", |b| {
            b.iter(|| {
                set.iter()
                    .filter(|r| project.intersect(r).is_some())
                    .count()
            })
        });
        g.bench_function("flat-obvhs", |b| {
            b.iter(|| set.iter().filter(|r| flat.intersect(r).is_some()).count())
        });
        g.bench_function("two-level", |b| {
            b.iter(|| set.iter().filter(|r| two.intersect(r).is_some()).count())
        });
        g.finish();
    }
    needles(c, &meshes);
    eprintln!("load average at end: {}", load_average());
}

/// World bounds of the instanced geometry and its largest coordinate magnitude.
fn world_bounds(meshes: &[Mesh], instances: &[Instance]) -> (Aabb, f32) {
    let b = bounds_of(instances.iter().flat_map(|inst| {
        let mesh = &meshes[inst.mesh];
        mesh.positions
            .iter()
            .map(move |&p| Vec3A::from(inst.world_from_object.transform_point3(p)))
    }));
    (b, b.min.abs().max(b.max.abs()).max_element())
}

/// The counter-case: the asset's sphere (its most-instanced mesh) as 98 randomly
/// rotated needles (scaled 0.3 × 0.3 × 8), centres uniform in a cube as wide as
/// half a needle, so the instance boxes overlap heavily. Same triangle count as
/// the asset; flat-obvhs vs two-level only (no glTF file, so no project Scene).
fn needles(c: &mut Criterion, meshes: &[Mesh]) {
    let sphere = (0..meshes.len())
        .max_by_key(|&i| meshes[i].triangles.len())
        .expect("a mesh");
    let r = meshes[sphere]
        .positions
        .iter()
        .fold(0.0f32, |m, p| m.max(p.length()));
    let mut s = 11u64;
    let instances: Vec<Instance> = (0..98)
        .map(|_| {
            let axis = loop {
                let v = Vec3::new(next(&mut s), next(&mut s), next(&mut s)) * 2.0 - 1.0;
                if v.length_squared() > 1e-6 && v.length_squared() <= 1.0 {
                    break v.normalize();
                }
            };
            let angle = std::f32::consts::PI * next(&mut s);
            let centre = (Vec3::new(next(&mut s), next(&mut s), next(&mut s)) - 0.5) * 8.0 * r;
            Instance {
                world_from_object: Mat4::from_scale_rotation_translation(
                    Vec3::new(0.3, 0.3, 8.0),
                    glam::Quat::from_axis_angle(axis, angle),
                    centre,
                ),
                mesh: sphere,
            }
        })
        .collect();
    let (bounds, world_max) = world_bounds(meshes, &instances);
    let scale = pow2_scale(world_max);
    let start = Instant::now();
    let flat = Flat::build(meshes, &instances, scale);
    let flat_seconds = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let two = TwoLevel::build(meshes, &instances, scale);
    let two_seconds = start.elapsed().as_secs_f64();
    let (tlas_b, blas_nodes_b, blas_tris_b) = two.bytes();
    eprintln!(
        "needles: {} triangles; build (one run, s) flat-obvhs {flat_seconds:.3}, two-level \
         {two_seconds:.3}; memory (MB) flat-obvhs {:.2}, two-level {:.3}",
        flat.tris.len(),
        flat.bytes() as f64 / MB,
        (tlas_b + blas_nodes_b + blas_tris_b) as f64 / MB
    );
    let (primary, random) = rays(&bounds);
    let check = primary
        .iter()
        .step_by(primary.len() / (CHECK_RAYS / 2))
        .take(CHECK_RAYS / 2)
        .chain(random.iter().take(CHECK_RAYS / 2));
    let bad: Vec<_> = check
        .map(|ray| (flat.intersect(ray), two.intersect(ray).map(|h| h.0)))
        .filter(|&(f, t)| !same_t(f, t, world_max))
        .collect();
    assert!(
        bad.is_empty(),
        "needles: {} of {CHECK_RAYS} rays disagree (flat-obvhs t, two-level t): {:?}",
        bad.len(),
        &bad[..bad.len().min(10)]
    );
    for (kind, set) in [("primary", &primary), ("random", &random)] {
        let visits: usize = set.iter().map(|r| two.blas_visits(r)).sum();
        let (mut f, mut t) = (Vec::new(), Vec::new());
        for _ in 0..CPU_ROUNDS {
            f.extend(cpu_mrays(set, 1, |r| flat.intersect(r).is_some()));
            t.extend(cpu_mrays(set, 1, |r| two.intersect(r).is_some()));
        }
        f.sort_by(f64::total_cmp);
        t.sort_by(f64::total_cmp);
        eprintln!(
            "needles {kind}: {CHECK_RAYS} check rays agree; two-level enters {:.2} BLASes per \
             ray; Mrays per CPU-second: flat-obvhs {:.3}, two-level {:.3}",
            visits as f64 / set.len() as f64,
            f.get(f.len() / 2).copied().unwrap_or(f64::NAN),
            t.get(t.len() / 2).copied().unwrap_or(f64::NAN)
        );
        let mut g = c.benchmark_group(format!("two_level/needles/{kind}"));
        g.sample_size(10);
        g.throughput(Throughput::Elements(set.len() as u64));
        g.bench_function("flat-obvhs", |b| {
            b.iter(|| set.iter().filter(|r| flat.intersect(r).is_some()).count())
        });
        g.bench_function("two-level", |b| {
            b.iter(|| set.iter().filter(|r| two.intersect(r).is_some()).count())
        });
        g.finish();
    }
}

criterion_group!(two_level, benches);
criterion_main!(two_level);
