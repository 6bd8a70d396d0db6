//! glTF 2.0 scenes flattened into world-space triangles inside an obvhs BVH,
//! with closest-hit ([`Scene::intersect`]) and shadow ([`Scene::occluded`]) queries.
//!
//! This is the only crate of the workspace that names `obvhs` or `gltf`; the ray
//! type is re-exported as [`Ray`] so that callers never do.
//!
//! Conventions (glTF's): right-handed world, +Y up, metres, radians, linear
//! Rec.709 colour. Cameras look down their local −Z with +Y up.
//!
//! # Loading
//! `.gltf` (external `.bin`, `data:` URIs) and `.glb`; the default scene or
//! [`LoadOptions::scene`]; `matrix`/TRS node transforms composed depth-first.
//! Normals transform by the inverse transpose; a negative-determinant transform
//! swaps two vertices so counter-clockwise stays front. `TRIANGLES`, `STRIP`,
//! `FAN`, indexed (u8/u16/u32) or not, sparse accessors, every component type
//! (normalized or not: `KHR_mesh_quantization`) are read by a bounds-checked
//! reader of our own. `POINTS`/`LINES*` are skipped with a warning naming the
//! mesh; exactly-zero-area triangles are dropped and counted.
//! Required extensions accepted: [`SUPPORTED_REQUIRED_EXTENSIONS`]; any other in
//! `extensionsRequired` is [`SceneError::UnsupportedExtension`].
//!
//! # Instancing: flattened (measured against a two-level BVH)
//! Every instance is transformed to world space, so traversal is one BVH walk and
//! shading data is indexed directly by the hit. Both layouts were measured on
//! MetalRoughSpheresNoTextures (12,207 unique triangles in 123 instances of 26
//! primitives, 1,040,213 in the scene) by `benches/two_level.rs` (a TLAS over
//! instance boxes, one CWBVH per unique primitive, rays moved into instance space
//! unnormalized so `t` stays in world units; obvhs' `ray_traverse_tlas_blas` does
//! not transform rays, so two nested `ray_traverse` calls):
//!
//! | layout | build | BVH + triangles | primary Mrays/CPU-s | random Mrays/CPU-s |
//! |---|---|---|---|---|
//! | flattened (this crate) | 1.73 s | 75 MB (+32 MB shading) | 2.50 | 0.78 |
//! | two-level prototype | 0.014 s | 0.9 MB | 5.03 | 2.53 |
//!
//! Two-level wins on that heavily instanced scene (2–2.4× faster traversal, 85×
//! less memory, 100× faster build; rays enter 0.4–0.8 instance BVHs each), and
//! still wins with deliberately overlapping instances (2.4–7 BLASes per ray).
//! Every other scene we ship or stage is not instanced, where two-level saves
//! nothing and costs a matrix per instance. We keep flattening for now, for the
//! simplicity of one BVH and direct shading indices; the right next step is the
//! usual hybrid (single-use meshes flattened, shared meshes as instances) — see
//! the notes of issue 2.
//!
//! # BVH
//! PLOC (our own, `build/ploc.rs`: every pass parallel, obvhs' tree node for
//! node) + obvhs' reinsertion, preset [`LoadOptions::preset`], layout
//! [`BvhLayout`] (CWBVH by default; BVH2 selectable with
//! [`Scene::load_with_layout`]). Triangles and shading records are reordered
//! once by `primitive_indices`; [`Scene::source_triangle`] maps back to the
//! file's order (the peers' triangle soup, Embree's primitive ids).
//!
//! Traversal of the wide layout (`bvh.rs`, our own): each 8-wide node keeps its
//! children's exact f32 boxes (the BVH2's, not the CWBVH's 8-bit ones: no
//! dequantization per visit, no 10⁻⁴ entry clamp, and no box wider than it
//! must be), one AVX pass when the CPU has AVX (detected at run time; the binary
//! stays portable) or two SSE/NEON halves, bit-identical; explicit child
//! references; a stack of (child, entry distance) visited nearest first, one- and
//! two-hit nodes without sorting, entries beyond the closest hit skipped on pop
//! (Embree's single-ray scheme). Leaves of 2–4 triangles are 4-wide packets
//! tested at once, single triangles the scalar test, both the watertight test of
//! Woop, Benthin and Wald (2013) with the same operations in the same order.
//! The whole query (ray setup, traversal, tests, hit data) is compiled once per
//! vector width and chosen by one branch ([`Scene::intersect`],
//! [`Scene::intersect_primitive`], [`Scene::occluded`], which stops at the first
//! blocker). Pushed children are prefetched; single-triangle leaves take one
//! cache line, packets three, and the hit's barycentrics come from the packet
//! test that found it (its lane values: no second test of the triangle;
//! Cornell path tracer −4.2 % instructions). [`Hit`]'s vectors are `Vec3A`, so
//! shading's 16-byte loads are forwarded from the query's 16-byte stores
//! (as `Vec3` they stalled, ≈ 4 % of the path tracer's time). Measured with callgrind, instructions per ray of the peers'
//! bunny random set (262,144 rays): 1,549 with obvhs' `traverse!` and our node
//! test (`Scene::intersect`, shading data included) → 689 with this traversal,
//! same query → 628 with `Scene::intersect_primitive` (no shading data, what
//! Embree returns); the prefetches then add ≈ 10 % instructions (691 random,
//! 546 primary) but cut the random rays' wall time by ≈ 10–20 % (they wait on
//! memory, IPC < 1). In the Cornell box path tracer (64², 32 spp) the ray
//! queries fell from ≈ 6,300 to ≈ 4,100 instructions per sample (whole process
//! now 7,932, hit shading data included). All six peers ray sets agree with
//! Embree (`check`: 0 bad).
//!
//! Then the layout (each measured in `build.rs` / `bvh.rs`): leaves of up to 4
//! triangles (a full packet; the CWBVH's count stops at 3) cut the 10⁶-triangle
//! sphere's nodes by 30 % and sped random rays up 13–17 %; the node and leaf
//! arrays are advised as transparent huge pages (Linux), +11–16 % on the same
//! rays (page walks, not only cache misses, are what incoherent rays wait on).
//! Tried and dropped (measured): 8-bit quantized nodes for the lower levels
//! (128 B instead of 224: callgrind's cache model counted 33 % fewer L2 misses
//! on random sphere rays, but wall time did not move and primary rays lost
//! 15 %), and leaves of several packets (fewer nodes again, but the extra loop
//! cost more than it saved).
//!
//! Many rays at once (2026-12-15; same hits bit for bit as the single-ray
//! queries, tested against them): [`Scene::intersect_primitives`] interleaves
//! [`STREAM_WALKS`] single-ray walks (4 until 2026-12-25, now 10: see its
//! doc), a node or leaf visit each in turn, so that one ray's cache misses
//! overlap with the others' work. On the peers'
//! random rays into the 10⁶-triangle sphere, 1 thread: 1.52–1.58 → 2.13–2.18 M
//! rays per CPU-second (2 walks: 1.9–2.0; 6 and 8: no better than 4), bunny
//! random +5 %; but coherent rays lose 17–20 % (+22 % instructions: the walks'
//! state lives in memory) and so do rays into a scene that fits in cache
//! (Cornell box random −25 %), which is why `render rays --walk auto`
//! interleaves only incoherent chunks of large scenes. On CPUs with AVX2 the
//! interleaved walks order each node's children without branches (2026-12-25,
//! the `Avx2` tier in `bvh.rs`: with four walks alternating, the per-count
//! branches went unpredictable, 8.5 simulated mispredicts a bunny random
//! ray): bunny random rays with `--walk auto` 3.37 → 4.24 M rays/s on 1 thread,
//! 5.40 → 6.51 on 2 (medians of 7 alternating pairs, AMD EPYC); Cornell box
//! random rays still lose interleaved (15.6–15.9 against 17–19 M single).
//! Also tried (branch `qnode`, measured, not merged): 128-byte nodes with
//! 16-bit child planes on a per-node grid: −20 % L1 misses on the bunny's
//! random rays but +25 % instructions (the decode), camera rays −10 to −18 %. [`Scene::intersect_packet`],
//! [`Scene::intersect_primitive_packet`] (`render rays`' camera rays: sphere
//! +13 %, 9.1–9.4 → 10.5–10.7 M rays/s, 1 thread) and
//! [`Scene::occluded_packet`] walk up to [`PACKET_LANES`] = 8 rays as one
//! packet (`bvh/packet.rs` module docs): on the Cornell box, 8
//! neighbouring pixels' camera rays 14.0 → 24.5 M rays/s closest-hit and
//! 16.4 → 37.2 occlusion (criterion, 1 thread), but diverging rays cost more
//! than alone (diffuse bounces: 9.2 → 8.0 closest-hit), so the path tracer,
//! whose paths of a pixel diverge after the first bounce, does not use them.
//!
//! Robustness measures found by the brute-force tests: primitive boxes are
//! padded by `8u·(C + D)` (grazing rays missed flat boxes), and the BVH lives in a
//! frame scaled by an exact power of two (obvhs' BVH2 traversal and the
//! 10⁻⁴-unit window that its CWBVH test had: results stay bit-identical).
//!
//! # Lecture extras (schema)
//! Material (`materials[i].extras`):
//! ```json
//! {"lecture": {"Ka": [0.1, 0.1, 0.1], "Kd": [0.5, 0.4, 0.3], "Km": [0.2, 0.2, 0.2],
//!              "s": 32.0, "lobe": "half-vector"}}
//! ```
//! Missing `Ka`/`Kd`/`Km` are 0, `s` is 1, `lobe` is `"half-vector"` (or `"mirror"`).
//! Scene (`scenes[i].extras`, each key falling back to `asset.extras`):
//! ```json
//! {"lecture": {"Ia": [0.2, 0.2, 0.2], "k": 0.0}, "environment": {"radiance": [1.0, 1.0, 1.0]}}
//! ```
//! → [`SceneLecture`]. Malformed values are [`SceneError::Invalid`] naming
//! `material i extras.lecture` or `scene i extras`.
//!
//! # Lights, cameras, defaults
//! `KHR_lights_punctual`: `color × intensity` as radiant intensity (1 cd ≙ 1 W/sr)
//! or irradiance (1 lx ≙ 1 W/m²), `range` kept. Emissive triangles become
//! [`AreaLight`]s (radiance `emissiveFactor × KHR_materials_emissive_strength`;
//! with an emissive texture, triangles black at their vertices and centroid are
//! skipped and the power uses that 4-sample mean). Without any light, the
//! [`default_light`] (directional, irradiance π, along −(1,1,1)/√3) is added;
//! without a camera, [`default_camera`] (yfov 40°, on +Z looking down −Z, the
//! bounding sphere fits vertically). Both are recorded in `stats.warnings`.
//!
//! THE PUBLIC API BELOW IS THE CONTRACT WITH `render`: add to it freely, but do
//! not rename or remove items without updating every caller.

mod accessor;
mod build;
mod bvh;
mod error;
mod extras;
mod load;
mod scene;
mod texture;
mod triangle;
mod types;

pub use bvh::BvhLayout;
pub use error::SceneError;
pub use load::SUPPORTED_REQUIRED_EXTENSIONS;
pub use scene::{
    DEFAULT_CAMERA_YFOV, PACKET_LANES, STREAM_WALKS, Scene, default_camera, default_light,
    finite_ray, offset_ray_origin,
};
pub use texture::srgb_to_linear;
pub use types::{
    AlphaMode, AreaLight, BuildPreset, Camera, CameraSelector, Hit, LectureParams, Light,
    LoadOptions, LobeForm, Material, PrimitiveHit, Projection, RayWalk, SceneLecture, SceneStats,
    ShadowRay, Texture, TextureRef, WrapMode,
};

/// The ray type of the BVH (origin, direction, inverse direction, `tmin`, `tmax`).
pub use obvhs::ray::Ray;

/// Axis-aligned bounding box.
pub use obvhs::aabb::Aabb;
