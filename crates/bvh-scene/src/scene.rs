//! The loaded scene and its ray queries.

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{Mat4, Vec2, Vec3, Vec3A, Vec4};
use obvhs::triangle::Triangle;

use std::mem::MaybeUninit;

use crate::bvh::PacketHit;
use crate::bvh::{Accel, BvhLayout, Entry, Job, NodeRay, NodeTest, Primitives, Query, STACK, Walk};
#[cfg(target_arch = "x86_64")]
use crate::bvh::{PacketJob, WideBvh};
use crate::load::{self, Geometry, TriRecord};
use crate::triangle::{BaryTerms, ShearedRay, Single, SoaTriangle, Tri4, closest_in_order};
use crate::{
    Aabb, AlphaMode, AreaLight, Camera, CameraSelector, Hit, Light, LoadOptions, Material,
    PrimitiveHit, Projection, Ray, RayWalk, SceneError, SceneLecture, SceneStats, ShadowRay,
    Texture,
};

/// Rays the packet queries ([`Scene::intersect_packet`],
/// [`Scene::occluded_packet`]) trace together: the lanes of an AVX register.
pub const PACKET_LANES: usize = 8;

/// Vertical field of view of the default camera: 40°.
pub const DEFAULT_CAMERA_YFOV: f32 = 40.0 * std::f32::consts::PI / 180.0;

/// A glTF scene flattened to world-space triangles in a BVH.
pub struct Scene {
    /// Materials; [`Hit::material`] indexes this. A default material is appended
    /// for primitives that name none.
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    /// Punctual lights (or the documented default light when the file has none
    /// and no emissive triangles).
    pub lights: Vec<Light>,
    /// Emissive triangles.
    pub area_lights: Vec<AreaLight>,
    /// Cameras in node order (instances of glTF cameras).
    pub cameras: Vec<Camera>,
    /// Scene-level lecture parameters from `extras`.
    pub lecture: SceneLecture,
    pub stats: SceneStats,
    /// World-space bounds of all triangles.
    pub bounds: Aabb,
    path: PathBuf,
    accel: Accel,
    /// Intersection data per BVH slot (a triangle appears in several slots only
    /// with the spatial pre-splits of the `Slow`/`VerySlow` presets), for the
    /// binary layout, whose traversal tests slots. Empty for the wide layout:
    /// its leaves hold their triangles (alpha masks test the leaf's, a hit's
    /// barycentrics come from its leaf), and brute force rebuilds a slot's
    /// triangle from the vertices ([`Scene::slot_triangle`]), bit for bit.
    /// Measured 2026-12-15 on the 10⁶-triangle sphere: 150 → 101 bytes per
    /// triangle, and the build 0.271 / 0.292 → 0.258 / 0.275 s (best / median
    /// of 10 alternating runs; 48 MB fewer fresh pages to fault in and write).
    slots: Vec<SoaTriangle>,
    /// Slot → triangle; empty when it is the identity (no pre-splits).
    slot_to_tri: Vec<u32>,
    /// Triangles in BVH order (first occurrence).
    tris: Vec<TriRecord>,
    /// BVH order → source order ([`Scene::source_triangle`]).
    sources: Vec<u32>,
    geometry: Geometry,
    /// Per material: the alpha cutoff when `alphaMode` is MASK.
    cutoffs: Vec<Option<f32>>,
    any_masked: bool,
    /// Power of two by which BVH and slot coordinates are scaled (see [`bvh_scale`]).
    scale: f32,
}

/// obvhs' CWBVH node test clamps the entry distance to at least `1e-4` (absolute,
/// `cwbvh::node::EPSILON`), so it misses every hit closer than 10⁻⁴ units to the
/// ray origin: 1 % of the width of MetalRoughSpheresNoTextures (a 1 cm scene).
/// The BVH therefore lives in a frame scaled by `S = 2ᵏ` chosen so the largest
/// coordinate magnitude is about 2²⁰: multiplying by a power of two is exact in
/// floating point, and so is every step of the ray–triangle test (t scales by S,
/// barycentrics are unchanged), so results equal the unscaled ones bit for bit,
/// while the 10⁻⁴ window shrinks to ~10⁻¹⁰ of the scene size. Products in the
/// triangle test stay below (2²⁰)³ = 2⁶⁰, far from f32 overflow.
fn bvh_scale(positions: &[Vec3]) -> f32 {
    let c = positions
        .iter()
        .fold(0.0f32, |m, p| m.max(p.abs().max_element()))
        .max(f32::MIN_POSITIVE);
    let k = (20 - c.log2().ceil() as i32).clamp(-60, 60);
    2.0f32.powi(k)
}

/// `a / |a|` and `b / |b|`, each `None` where its reciprocal length is not a
/// positive finite number (zero, subnormal or non-finite vector):
/// `Vec3::try_normalize` of both, bit for bit (the same `1/sqrt(v·v)` times
/// `v`; IEEE square roots and quotients are correctly rounded lane by lane),
/// with the square roots and the divisions of both done as one 4-lane
/// operation each, so the hit's two normalisations cost one latency chain,
/// and the test as two comparisons (`0 < r < ∞` is false for NaN) instead of a
/// float classification. Helper of [`Scene::make_hit`].
#[inline(always)]
fn units_or_none(a: Vec3A, b: Vec3A) -> (Option<Vec3A>, Option<Vec3A>) {
    let r4 = Vec4::ONE / Vec4::new(a.dot(a), b.dot(b), 1.0, 1.0).sqrt();
    // `0 < r < ∞` of both lanes as two vector comparisons and one mask: as
    // scalar tests, the compiler turned them into integer range checks on
    // the bits with branches, ≈ 30 instructions per hit (callgrind, Cornell
    // box), for the same answers.
    let ok = (r4.cmpgt(Vec4::ZERO) & r4.cmplt(Vec4::INFINITY)).bitmask();
    let r = r4.to_array();
    (
        (ok & 1 != 0).then(|| a * r[0]),
        (ok & 2 != 0).then(|| b * r[1]),
    )
}

/// `a.is_finite() && b.is_finite()` as one lane-wise test: `|x| < ∞` is
/// false exactly for ±∞ and NaN. Helper of [`Scene::occluded`].
#[inline(always)]
fn both_finite(a: Vec3A, b: Vec3A) -> bool {
    let inf = Vec3A::splat(f32::INFINITY);
    (a.abs().cmplt(inf) & b.abs().cmplt(inf)).all()
}

/// obvhs' `Ray::new(origin, direction, tmin, tmax)`, bit for bit, with the
/// inverse direction computed in lanes: obvhs' `safe_inverse` per component
/// is `1/x`, or `signum(x)/ε` = `±2²³` (exact: `copysign` of a power of two)
/// where `|x| ≤ ε` (`ε = f32::EPSILON`; it keeps the slab test finite for
/// axis-parallel rays). One division and a select instead of three divisions
/// and three branches, for the rays a renderer makes per path vertex. The
/// direction must be finite (`Ray::new` debug-asserts it; here a non-finite
/// one gives a non-finite inverse).
#[inline(always)]
pub fn finite_ray(origin: Vec3A, direction: Vec3A, tmin: f32, tmax: f32) -> Ray {
    let small = direction.abs().cmple(Vec3A::splat(f32::EPSILON));
    let clamped = Vec3A::splat(1.0 / f32::EPSILON).copysign(direction);
    Ray {
        origin,
        direction,
        inv_direction: Vec3A::select(small, clamped, Vec3A::ONE / direction),
        tmin,
        tmax,
    }
}

fn vec3a(v: Vec3) -> Vec3A {
    Vec3A::from(v)
}

impl Scene {
    /// Loads a `.gltf` or `.glb` file (CWBVH layout).
    pub fn load(path: &Path, options: &LoadOptions) -> Result<Scene, SceneError> {
        Self::load_with_layout(path, options, BvhLayout::default())
    }

    /// Loads with an explicit BVH layout (the tests and benches compare both).
    pub fn load_with_layout(
        path: &Path,
        options: &LoadOptions,
        layout: BvhLayout,
    ) -> Result<Scene, SceneError> {
        let start = Instant::now();
        let loaded = load::load(path, options)?;
        if loaded.geometry.triangles.is_empty() {
            return Err(SceneError::NoTriangles {
                path: path.to_path_buf(),
            });
        }
        let mut scene = Self::build(path, loaded, options, layout);
        scene.stats.load_seconds = start.elapsed().as_secs_f64();
        Ok(scene)
    }

    fn build(path: &Path, loaded: load::Loaded, options: &LoadOptions, layout: BvhLayout) -> Scene {
        let load::Loaded {
            geometry,
            materials,
            textures,
            mut lights,
            cameras,
            lecture,
            unique_triangles,
            degenerate_triangles,
            meshes,
            instances,
            skipped_primitives,
            mut warnings,
        } = loaded;
        let mut geometry = geometry;
        let records = std::mem::take(&mut geometry.triangles);
        let record_sources = std::mem::take(&mut geometry.sources);
        let p = &geometry.positions;
        let scale = bvh_scale(p);
        let input: Vec<Triangle> = records
            .iter()
            .map(|r| Triangle {
                v0: vec3a(p[r.vertices[0] as usize] * scale),
                v1: vec3a(p[r.vertices[1] as usize] * scale),
                v2: vec3a(p[r.vertices[2] as usize] * scale),
            })
            .collect();
        let (accel, primitive_indices, slots, build_time) =
            Accel::build(&input, options.preset, layout);

        // Reorder once by primitive_indices: triangles by first occurrence, slots 1:1.
        const UNSEEN: u32 = u32::MAX;
        let mut new_index = vec![UNSEEN; records.len()];
        let mut tris = Vec::with_capacity(records.len());
        let mut sources = Vec::with_capacity(records.len());
        let mut slot_to_tri = Vec::with_capacity(primitive_indices.len());
        for &old in &primitive_indices {
            let old = old as usize;
            if new_index[old] == UNSEEN {
                new_index[old] = tris.len() as u32;
                tris.push(records[old]);
                sources.push(record_sources[old]);
            }
            slot_to_tri.push(new_index[old]);
        }
        drop(input);
        drop(primitive_indices);
        if slot_to_tri.len() == tris.len() {
            slot_to_tri = Vec::new();
        } else {
            slot_to_tri.shrink_to_fit();
        }

        let mut bounds = Aabb::empty();
        for t in &tris {
            for &v in &t.vertices {
                bounds.extend(vec3a(geometry.positions[v as usize]));
            }
        }

        // Emissive triangles → area lights.
        let mut area_lights = Vec::new();
        for (i, t) in tris.iter().enumerate() {
            let m = &materials[t.material as usize];
            if m.emissive.max_element() <= 0.0 {
                continue;
            }
            // With an emissive texture, the mean of the texture at the three vertices
            // and the centroid scales the power estimate; a triangle where all four
            // are black is not an emitter (lamp textures are mostly black).
            let texture_mean = match &m.emissive_texture {
                None => Vec3::ONE,
                Some(tr) => {
                    let uv = |k: usize| {
                        geometry
                            .uvs
                            .get(t.vertices[k] as usize)
                            .copied()
                            .unwrap_or(Vec2::ZERO)
                    };
                    let centroid = (uv(0) + uv(1) + uv(2)) / 3.0;
                    match textures.get(tr.texture as usize) {
                        Some(tex) => {
                            [uv(0), uv(1), uv(2), centroid]
                                .iter()
                                .map(|&u| tex.sample(tr.apply(u)).truncate())
                                .sum::<Vec3>()
                                / 4.0
                        }
                        None => Vec3::ONE,
                    }
                }
            };
            if texture_mean.max_element() <= 0.0 {
                continue;
            }
            let [a, b, c] = t.vertices.map(|v| geometry.positions[v as usize]);
            let area = 0.5 * (b - a).cross(c - a).length();
            let sides = if m.double_sided { 2.0 } else { 1.0 };
            // Power of a Lambertian emitter of radiance L over area A, per side: Φ = π·A·L.
            area_lights.push(AreaLight {
                primitive: i as u32,
                radiance: m.emissive,
                area,
                power: std::f32::consts::PI * area * sides * m.emissive * texture_mean,
                double_sided: m.double_sided,
            });
        }
        let file_lights = lights.len();
        if lights.is_empty() && area_lights.is_empty() {
            lights.push(default_light());
            warnings.push(
                "the scene has no lights: added the default directional light \
                 (irradiance π W/m², travelling along −(1, 1, 1)/√3)"
                    .to_owned(),
            );
        }
        if cameras.is_empty() {
            warnings.push(format!(
                "the scene has no camera: the default camera frames the bounds \
                 (yfov 40°, on +Z looking down −Z, bounding sphere fits) — {:?}",
                default_camera(&bounds).world_from_camera.w_axis.truncate()
            ));
        }

        let cutoffs: Vec<Option<f32>> = materials
            .iter()
            .map(|m| match m.alpha_mode {
                AlphaMode::Mask { cutoff } => Some(cutoff),
                _ => None,
            })
            .collect();
        let any_masked = cutoffs.iter().any(Option::is_some);

        let count = |f: fn(&Light) -> bool| lights[..file_lights].iter().filter(|l| f(l)).count();
        let mut stats = SceneStats {
            unique_triangles,
            triangles: tris.len(),
            degenerate_triangles,
            meshes,
            instances,
            materials: materials.len(),
            textures: textures.len(),
            point_lights: count(|l| matches!(l, Light::Point { .. })),
            spot_lights: count(|l| matches!(l, Light::Spot { .. })),
            directional_lights: count(|l| matches!(l, Light::Directional { .. })),
            area_lights: area_lights.len(),
            cameras: cameras.len(),
            bvh_nodes: accel.node_count(),
            memory_bytes: 0,
            build_seconds: build_time.as_secs_f64(),
            load_seconds: 0.0,
            skipped_primitives,
            warnings,
        };
        geometry.positions.shrink_to_fit();
        geometry.normals.shrink_to_fit();
        geometry.uvs.shrink_to_fit();
        geometry.colors.shrink_to_fit();
        let mut scene = Scene {
            materials,
            textures,
            lights,
            area_lights,
            cameras,
            lecture,
            stats: SceneStats::default(),
            bounds,
            path: path.to_path_buf(),
            accel,
            slots,
            slot_to_tri,
            tris,
            sources,
            geometry,
            cutoffs,
            any_masked,
            scale,
        };
        stats.memory_bytes = scene.memory_bytes();
        scene.stats = stats;
        scene
    }

    fn memory_bytes(&self) -> usize {
        let g = &self.geometry;
        self.accel.memory_bytes()
            + self.slots.capacity() * size_of::<SoaTriangle>()
            + self.slot_to_tri.capacity() * 4
            + self.tris.capacity() * size_of::<TriRecord>()
            + self.sources.capacity() * 4
            + g.positions.capacity() * size_of::<Vec3>()
            + g.normals.capacity() * size_of::<Vec3>()
            + g.uvs.capacity() * size_of::<Vec2>()
            + g.colors.capacity() * size_of::<Vec4>()
            + self
                .textures
                .iter()
                .map(|t| t.texels.capacity() * size_of::<Vec4>())
                .sum::<usize>()
    }

    /// Slot `slot`'s triangle in the BVH frame: the binary layout's copy, or
    /// the one the build saw, `positions × scale` of its vertices (the same
    /// products, so the same bits as the leaves').
    #[inline(always)]
    fn slot_triangle(&self, slot: usize) -> SoaTriangle {
        if let Some(t) = self.slots.get(slot) {
            return *t;
        }
        let rec = &self.tris[self.tri_of_slot(slot)];
        let p = &self.geometry.positions;
        SoaTriangle::new(rec.vertices.map(|v| vec3a(p[v as usize] * self.scale)))
    }

    /// The number of BVH slots.
    fn slot_count(&self) -> usize {
        if self.slot_to_tri.is_empty() {
            self.tris.len()
        } else {
            self.slot_to_tri.len()
        }
    }

    #[inline]
    fn tri_of_slot(&self, slot: usize) -> usize {
        if self.slot_to_tri.is_empty() {
            slot
        } else {
            self.slot_to_tri[slot] as usize
        }
    }

    /// Ray–triangle test of one BVH slot within `[ray.tmin, tmax]`, alpha mask
    /// applied: `t` or ∞. The mask (a texture or vertex-colour lookup) is only
    /// evaluated for triangles of MASK materials that the ray hits.
    #[inline(always)]
    fn test(&self, ray: &ShearedRay, tmax: f32, slot: usize) -> f32 {
        self.test_triangle(ray, tmax, slot, &self.slot_triangle(slot))
    }

    /// [`Scene::test`] with the slot's triangle at hand (`tri`, from a leaf).
    #[inline(always)]
    fn test_triangle(&self, ray: &ShearedRay, tmax: f32, slot: usize, tri: &SoaTriangle) -> f32 {
        let t = ray.intersect(tri, tmax);
        if self.any_masked && t < f32::INFINITY {
            self.alpha_test(ray, slot, tri, t)
        } else {
            t
        }
    }

    /// [`Scene::test`] of the lanes of a leaf packet in order, keeping the
    /// first smallest distance (the alpha-masked path): the slot, `t` and the
    /// lane's triangle.
    fn test_lanes(
        &self,
        ray: &ShearedRay,
        tmax: f32,
        leaf: &Tri4,
    ) -> Option<(usize, f32, SoaTriangle)> {
        let first = leaf.first as usize;
        let (slot, t) =
            closest_in_order(first..first + leaf.count as usize, tmax, |slot, tmax| {
                self.test_triangle(ray, tmax, slot, &leaf.lane(slot - first))
            })?;
        Some((slot, t, leaf.lane(slot - first)))
    }

    /// The alpha mask of a hit at `t` on `slot`: `t`, or ∞ when cut out. Kept
    /// out of line (rare, and large): the triangle test stays small enough to
    /// be inlined into the traversal loop.
    #[cold]
    #[inline(never)]
    fn alpha_test(&self, ray: &ShearedRay, slot: usize, triangle: &SoaTriangle, t: f32) -> f32 {
        let tri = self.tri_of_slot(slot);
        if let Some(cutoff) = self.cutoffs[self.tris[tri].material as usize] {
            let b = ray.barycentrics(triangle);
            // glTF 2.0 §3.9.4: MASK renders alpha ≥ cutoff, discards the rest.
            if self.base_color_at(tri, b).w < cutoff {
                return f32::INFINITY;
            }
        }
        t
    }

    /// `ray` in the BVH frame: origin and t range times the scale, direction kept.
    #[inline]
    fn to_bvh(&self, ray: &Ray) -> Ray {
        Ray {
            origin: ray.origin * self.scale,
            direction: ray.direction,
            inv_direction: ray.inv_direction,
            tmin: ray.tmin * self.scale,
            tmax: ray.tmax * self.scale,
        }
    }

    /// Closest hit along `ray` within `[ray.tmin, ray.tmax]`; alpha-masked
    /// fragments are skipped. Shading data (normals, uv) is computed for the
    /// closest hit only, after the traversal.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.accel.dispatch(Intersect(self, ray))
    }

    /// [`Scene::intersect`] without the shading data (normals, uv, material):
    /// the same closest hit, for ray-query benchmarks and users that shade
    /// themselves.
    pub fn intersect_primitive(&self, ray: &Ray) -> Option<PrimitiveHit> {
        self.accel.dispatch(IntersectPrimitive(self, ray))
    }

    /// `true` when anything blocks the segment from `origin` along unit `direction`
    /// within `[0, t_max)`. Pass an origin already offset with [`offset_ray_origin`].
    /// Stops at the first blocker found (any-hit), not the closest.
    pub fn occluded(&self, origin: Vec3, direction: Vec3, t_max: f32) -> bool {
        let (o, d) = (vec3a(origin), vec3a(direction));
        // `!(t > 0)`, not `t <= 0`: a NaN t_max is rejected too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(t_max > 0.0) || !both_finite(o, d) {
            return false;
        }
        let ray = finite_ray(o, d, 0.0, t_max);
        self.accel.dispatch(Occluded(self, ray))
    }

    /// [`Scene::intersect`] of each ray of `rays` into the same position of
    /// `hits` (the shorter of the two sets the count): the same hits, bit for
    /// bit, whatever rays share a call. The rays are traced together, up to
    /// [`PACKET_LANES`] at a time (one walk of the tree, each leaf triangle
    /// tested against all of them in SIMD lanes), so that a batch of rays
    /// shares each node and triangle fetch; on CPUs without AVX, and in scenes
    /// with alpha-masked materials, ray by ray. Worth it for coherent rays
    /// (camera rays of neighbouring pixels on the Cornell box: 1.75× the rays/s
    /// of one at a time); rays that diverge cost more than alone (the packet
    /// walks the union of their paths: diffuse bounces 0.87×).
    pub fn intersect_packet(&self, rays: &[Ray], hits: &mut [Option<Hit>]) {
        self.closest_packets(
            rays,
            hits,
            |s, r, f| s.make_hit(r, f.bary, f.slot, f.t),
            Scene::intersect,
        );
    }

    /// [`Scene::intersect_primitive`] of each ray of `rays` into the same
    /// position of `hits`, traced in packets as [`Scene::intersect_packet`]
    /// (without the shading data): for coherent rays, such as a ray file's
    /// camera rays.
    pub fn intersect_primitive_packet(&self, rays: &[Ray], hits: &mut [Option<PrimitiveHit>]) {
        self.closest_packets(
            rays,
            hits,
            |s, _, f| s.primitive_hit(f.t, f.bary, f.slot),
            Scene::intersect_primitive,
        );
    }

    /// The packet queries' loop: packets of [`PACKET_LANES`] rays, whose hits
    /// `make` turns into `O`s (from the ray in the BVH frame), or `single` on
    /// each ray where packets are not traced.
    #[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
    fn closest_packets<O>(
        &self,
        rays: &[Ray],
        hits: &mut [Option<O>],
        make: impl Fn(&Scene, &Ray, PacketHit) -> O + Copy,
        single: impl Fn(&Scene, &Ray) -> Option<O>,
    ) {
        let n = rays.len().min(hits.len());
        let (rays, hits) = (&rays[..n], &mut hits[..n]);
        #[cfg(target_arch = "x86_64")]
        if !self.any_masked
            && let Some(bvh) = self.accel.packet_bvh()
        {
            for (rays, hits) in rays.chunks(PACKET_LANES).zip(hits.chunks_mut(PACKET_LANES)) {
                // `packet_bvh` is `Some` only with AVX, so the job runs; were
                // it not to, the rays would still be traced, one by one.
                if bvh
                    .run_packet(IntersectPacket(self, rays, hits, make))
                    .is_none()
                {
                    for (ray, hit) in rays.iter().zip(hits.iter_mut()) {
                        *hit = single(self, ray);
                    }
                }
            }
            return;
        }
        for (ray, hit) in rays.iter().zip(hits.iter_mut()) {
            *hit = single(self, ray);
        }
    }

    /// [`Scene::intersect_primitive`] of each ray of `rays` into the same
    /// position of `hits` (the shorter of the two sets the count): the same
    /// hits, bit for bit. For many independent rays (a ray file, Embree's
    /// `rtcIntersect1` on each): [`STREAM_WALKS`] single-ray traversals are
    /// interleaved step by step (a node or a leaf each), so that while one
    /// waits for a node or leaf to arrive from memory the other's work runs,
    /// and their cache misses overlap; incoherent rays into a large mesh are
    /// bound by that latency. Unlike [`Scene::intersect_packet`], the rays
    /// do not share a walk, so incoherent ones lose nothing.
    pub fn intersect_primitives(&self, rays: &[Ray], hits: &mut [Option<PrimitiveHit>]) {
        let n = rays.len().min(hits.len());
        self.accel
            .dispatch(IntersectStream(self, &rays[..n], &mut hits[..n]));
    }

    /// [`Scene::intersect_primitive`] of each ray of `rays` into `hits`, in
    /// the mode `walk` chooses ([`RayWalk::Auto`] decides once for the whole
    /// slice: pass batches of about a thousand rays from one source).
    pub fn intersect_primitives_by(
        &self,
        rays: &[Ray],
        hits: &mut [Option<PrimitiveHit>],
        walk: RayWalk,
    ) {
        let walk = match walk {
            RayWalk::Auto if mean_cosine(rays) >= COHERENT => RayWalk::Packet,
            RayWalk::Auto if self.stats.memory_bytes >= CACHE_RESIDENT => RayWalk::Interleaved,
            RayWalk::Auto => RayWalk::Single,
            w => w,
        };
        match walk {
            RayWalk::Packet => self.intersect_primitive_packet(rays, hits),
            RayWalk::Interleaved => self.intersect_primitives(rays, hits),
            RayWalk::Single | RayWalk::Auto => {
                for (ray, hit) in rays.iter().zip(hits.iter_mut()) {
                    *hit = self.intersect_primitive(ray);
                }
            }
        }
    }

    /// [`Scene::occluded`] of each query of `rays` into the same position of
    /// `out` (the shorter of the two sets the count), traced together as in
    /// [`Scene::intersect_packet`].
    pub fn occluded_packet(&self, rays: &[ShadowRay], out: &mut [bool]) {
        let n = rays.len().min(out.len());
        let (rays, out) = (&rays[..n], &mut out[..n]);
        #[cfg(target_arch = "x86_64")]
        if !self.any_masked
            && let Some(bvh) = self.accel.packet_bvh()
        {
            for (rays, out) in rays.chunks(PACKET_LANES).zip(out.chunks_mut(PACKET_LANES)) {
                // As in `closest_packets`: one by one if the job did not run.
                if bvh.run_packet(OccludedPacket(self, rays, out)).is_none() {
                    for (r, o) in rays.iter().zip(out.iter_mut()) {
                        *o = self.occluded(r.origin, r.direction, r.t_max);
                    }
                }
            }
            return;
        }
        for (r, o) in rays.iter().zip(out.iter_mut()) {
            *o = self.occluded(r.origin, r.direction, r.t_max);
        }
    }

    /// Closest hit by testing every triangle: the oracle for BVH tests.
    pub fn intersect_brute_force(&self, ray: &Ray) -> Option<Hit> {
        let ray = self.to_bvh(ray);
        let sheared = ShearedRay::new(&ray);
        let mut best = (ray.tmax, usize::MAX);
        for slot in 0..self.slot_count() {
            let t = self.test(&sheared, ray.tmax, slot);
            if t < best.0 {
                best = (t, slot);
            }
        }
        (best.1 != usize::MAX).then(|| {
            let b = sheared.barycentrics(&self.slot_triangle(best.1));
            self.make_hit(&ray, b, best.1, best.0)
        })
    }

    /// [`Scene::intersect_brute_force`] of every ray of `rays`, with identical
    /// results (each ray still scans the slots in increasing order and keeps the
    /// first smallest t), but tiled: the rays of the batch meet a block of
    /// triangles while it is in cache, so a 10⁶-triangle scene (48 MB of slot
    /// triangles) is assembled once per batch instead of once per ray.
    pub fn intersect_brute_force_many(&self, rays: &[Ray]) -> Vec<Option<Hit>> {
        // 2048 slots × 48 B = 96 KiB: the block stays in L2 across the batch.
        const BLOCK: usize = 2048;
        let prepared: Vec<(Ray, ShearedRay)> = rays
            .iter()
            .map(|r| {
                let r = self.to_bvh(r);
                (r, ShearedRay::new(&r))
            })
            .collect();
        let mut best: Vec<(f32, usize)> =
            prepared.iter().map(|(r, _)| (r.tmax, usize::MAX)).collect();
        let slots = self.slot_count();
        let mut block = Vec::with_capacity(BLOCK);
        for start in (0..slots).step_by(BLOCK) {
            let end = (start + BLOCK).min(slots);
            block.clear();
            block.extend((start..end).map(|slot| self.slot_triangle(slot)));
            for ((ray, sheared), best) in prepared.iter().zip(best.iter_mut()) {
                for (slot, tri) in (start..end).zip(&block) {
                    let t = self.test_triangle(sheared, ray.tmax, slot, tri);
                    if t < best.0 {
                        *best = (t, slot);
                    }
                }
            }
        }
        prepared
            .iter()
            .zip(best)
            .map(|((ray, sheared), (t, slot))| {
                (slot != usize::MAX).then(|| {
                    self.make_hit(
                        ray,
                        sheared.barycentrics(&self.slot_triangle(slot)),
                        slot,
                        t,
                    )
                })
            })
            .collect()
    }

    /// Occlusion by testing every triangle: the oracle for [`Scene::occluded`].
    pub fn occluded_brute_force(&self, origin: Vec3, direction: Vec3, t_max: f32) -> bool {
        // `!(t > 0)`, not `t <= 0`: a NaN t_max is rejected too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(t_max > 0.0) || !origin.is_finite() || !direction.is_finite() {
            return false;
        }
        let ray = self.to_bvh(&Ray::new(vec3a(origin), vec3a(direction), 0.0, t_max));
        let sheared = ShearedRay::new(&ray);
        (0..self.slot_count()).any(|slot| self.test(&sheared, ray.tmax, slot) < ray.tmax)
    }

    /// The [`PrimitiveHit`] of a hit at `t` (BVH frame) on `slot` with
    /// barycentrics `b`.
    #[inline(always)]
    fn primitive_hit(&self, t: f32, b: Vec2, slot: usize) -> PrimitiveHit {
        PrimitiveHit {
            t: t / self.scale,
            barycentrics: b,
            primitive: self.tri_of_slot(slot) as u32,
        }
    }

    /// `ray` and `t` are in the BVH frame; `b` are the hit's barycentrics
    /// (of v1, v2) on the slot's triangle.
    ///
    /// Inlined into the query (so it is compiled with the query's vector
    /// width, `bvh::run_avx`) and computed in `Vec3A` lanes: every lane's
    /// products and sums are those of the `Vec3` formulas, in the same order,
    /// so the hit is the same bit for bit.
    #[inline(always)]
    fn make_hit(&self, ray: &Ray, b: Vec2, slot: usize, t: f32) -> Hit {
        let tri = self.tri_of_slot(slot);
        let rec = &self.tris[tri];
        let [i0, i1, i2] = rec.vertices.map(|v| v as usize);
        let g = &self.geometry;
        // The per-vertex arrays cut to the positions' length (one check each):
        // an index checked against `positions` needs no check against the
        // others, 4 bounds checks per hit instead of 6 (uvs: 1 instead of 3).
        // Callgrind, Cornell box `path` (128², 16 spp, one thread): a
        // closest-hit query 589.5 → 587.8 instructions, the run 1,422.64 M →
        // 1,420.98 M.
        let pos = &g.positions[..];
        let nrm = &g.normals[..pos.len()];
        let (p0, p1, p2) = (vec3a(pos[i0]), vec3a(pos[i1]), vec3a(pos[i2]));
        let b0 = 1.0 - b.x - b.y;
        // The point from barycentrics, not origin + t·dir: its error is relative to
        // the vertices only, which is what the origin offset is sized for (RT Gems ch. 6).
        let point = p0 * b0 + p1 * b.x + p2 * b.y;
        let ns = vec3a(nrm[i0]) * b0 + vec3a(nrm[i1]) * b.x + vec3a(nrm[i2]) * b.y;
        let (ng, ns) = units_or_none((p1 - p0).cross(p2 - p0), ns);
        let ng = ng.unwrap_or(Vec3A::ZERO);
        let ns = match ns {
            Some(n) if n.dot(ng) < 0.0 => -n,
            Some(n) => n,
            None => ng,
        };
        let uv = if g.uvs.is_empty() {
            Vec2::ZERO
        } else {
            let uvs = &g.uvs[..pos.len()];
            uvs[i0] * b0 + uvs[i1] * b.x + uvs[i2] * b.y
        };
        Hit {
            t: t / self.scale,
            point,
            geometric_normal: ng,
            front_face: ray.direction.dot(ng) < 0.0,
            shading_normal: ns,
            uv,
            barycentrics: b,
            material: rec.material,
            primitive: tri as u32,
        }
    }

    fn uv_at(&self, tri: usize, b: Vec2) -> Vec2 {
        let g = &self.geometry;
        if g.uvs.is_empty() {
            return Vec2::ZERO;
        }
        let [i0, i1, i2] = self.tris[tri].vertices.map(|v| v as usize);
        g.uvs[i0] * (1.0 - b.x - b.y) + g.uvs[i1] * b.x + g.uvs[i2] * b.y
    }

    fn base_color_at(&self, tri: usize, b: Vec2) -> Vec4 {
        let rec = &self.tris[tri];
        let m = &self.materials[rec.material as usize];
        let mut c = m.base_color;
        if let Some(tr) = &m.base_color_texture
            && let Some(tex) = self.textures.get(tr.texture as usize)
        {
            c *= tex.sample(tr.apply(self.uv_at(tri, b)));
        }
        let g = &self.geometry;
        if !g.colors.is_empty() {
            let [i0, i1, i2] = rec.vertices.map(|v| v as usize);
            c *= g.colors[i0] * (1.0 - b.x - b.y) + g.colors[i1] * b.x + g.colors[i2] * b.y;
        }
        c
    }

    /// The camera chosen by `selector`, or the default camera framing the bounds
    /// when the scene has none and `selector` is `Default`.
    pub fn camera(&self, selector: &CameraSelector) -> Result<Camera, SceneError> {
        let missing = |s: String| SceneError::NoSuchCamera {
            path: self.path.clone(),
            selector: s,
            count: self.cameras.len(),
        };
        match selector {
            CameraSelector::Default => Ok(self
                .cameras
                .first()
                .cloned()
                .unwrap_or_else(|| default_camera(&self.bounds))),
            CameraSelector::Index(i) => self
                .cameras
                .get(*i)
                .cloned()
                .ok_or_else(|| missing(format!("index {i}"))),
            CameraSelector::Name(n) => self
                .cameras
                .iter()
                .find(|c| c.name.as_deref() == Some(n.as_str()))
                .cloned()
                .ok_or_else(|| missing(format!("named `{n}`"))),
        }
    }

    /// Base colour at a hit: factor × texture (linear) × `COLOR_0`.
    pub fn base_color(&self, hit: &Hit) -> Vec4 {
        self.base_color_at(hit.primitive as usize, hit.barycentrics)
    }

    /// (metallic, roughness) at a hit: factors × texture.
    pub fn metallic_roughness(&self, hit: &Hit) -> Vec2 {
        let m = &self.materials[hit.material as usize];
        let mut mr = Vec2::new(m.metallic, m.roughness);
        if let Some(tr) = &m.metallic_roughness_texture
            && let Some(tex) = self.textures.get(tr.texture as usize)
        {
            let s = tex.sample(tr.apply(hit.uv));
            // glTF: metalness in B, roughness in G.
            mr *= Vec2::new(s.z, s.y);
        }
        mr
    }

    /// Emitted radiance leaving the hit towards the ray's origin
    /// (zero on the back face unless double-sided).
    pub fn emission(&self, hit: &Hit) -> Vec3 {
        let m = &self.materials[hit.material as usize];
        if m.emissive == Vec3::ZERO || (!hit.front_face && !m.double_sided) {
            return Vec3::ZERO;
        }
        let mut e = m.emissive;
        if let Some(tr) = &m.emissive_texture
            && let Some(tex) = self.textures.get(tr.texture as usize)
        {
            e *= tex.sample(tr.apply(hit.uv)).truncate();
        }
        e
    }

    /// Number of triangles (BVH order).
    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// The index of triangle `primitive` (BVH order, as in [`Hit::primitive`]) in
    /// the scene's source order: the world-space triangle soup of the reference
    /// engines (`../shared/peers/README.md`: `.tris` files, Embree primitive ids).
    ///
    /// Order: nodes as trimesh walks a glTF scene graph — a stack seeded with the
    /// root nodes in file order, popping the last entry and pushing its children
    /// in file order (pre-order, last root and last child first); within a node
    /// its mesh's triangle primitives in file order; within a primitive its
    /// triangles in index order (strips as glTF §3.7.2.1 numbers them).
    /// Degenerate (zero-area) triangles, which the loader drops, keep their
    /// numbers: ids skip over them, exactly as in a soup that kept them, so the
    /// result is not dense when `stats.degenerate_triangles > 0`.
    /// `TRIANGLE_FAN` primitives (absent from trimesh's soup) come after all
    /// others. A bijection onto its image; equal to `primitive` for no scene in
    /// particular (the BVH reorders).
    pub fn source_triangle(&self, primitive: u32) -> u32 {
        self.sources[primitive as usize]
    }

    /// World-space vertices of triangle `primitive` (BVH order).
    pub fn triangle(&self, primitive: u32) -> [Vec3; 3] {
        self.tris[primitive as usize]
            .vertices
            .map(|v| self.geometry.positions[v as usize])
    }

    /// Material index of triangle `primitive`.
    pub fn triangle_material(&self, primitive: u32) -> u32 {
        self.tris[primitive as usize].material
    }

    /// Unit geometric normal of triangle `primitive` (winding-oriented).
    pub fn triangle_normal(&self, primitive: u32) -> Vec3 {
        let [a, b, c] = self.triangle(primitive);
        (b - a).cross(c - a).normalize_or_zero()
    }
}

/// The default light of a scene without any: a directional light of irradiance
/// π W/m² (white), travelling along −(1, 1, 1)/√3 (from the upper right front, as
/// seen by the default camera). With it a white Lambertian surface facing the
/// light has radiance ρ·cos θ = 1 × cos θ.
pub fn default_light() -> Light {
    Light::Directional {
        direction: -Vec3::ONE.normalize(),
        irradiance: Vec3::splat(std::f32::consts::PI),
    }
}

/// The default camera of a scene without any: perspective, yfov 40°, aspect of
/// the image, looking down −Z (+Y up) at the centre `c` of the bounding sphere
/// (radius `r` = half the bounds' diagonal) from `c + (0, 0, d)`,
/// `d = r / sin(yfov/2)`, so the sphere fits the vertical field of view.
pub fn default_camera(bounds: &Aabb) -> Camera {
    let c = Vec3::from(bounds.center());
    let r = (0.5 * Vec3::from(bounds.diagonal()).length()).max(1e-3);
    let d = r / (0.5 * DEFAULT_CAMERA_YFOV).sin();
    Camera {
        name: Some("default".to_owned()),
        world_from_camera: Mat4::from_translation(c + Vec3::new(0.0, 0.0, d)),
        projection: Projection::Perspective {
            yfov: DEFAULT_CAMERA_YFOV,
            aspect_ratio: None,
            // Nothing of the scene is nearer than d − r; 10⁻³·d keeps znear > 0.
            znear: (d - r).max(1e-3 * d),
        },
    }
}

/// Offsets a hit point along the geometric normal `n` (towards the side the new
/// ray leaves from) so that the new ray cannot hit its own surface, scale-aware
/// (Wächter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection",
/// Ray Tracing Gems, ch. 6). Pass `n` flipped to the side of the outgoing ray.
///
/// Far from the origin the point moves by `256·n` units in the last place of
/// each coordinate (integer arithmetic on the float bits, so the step scales with
/// the coordinate's magnitude); within `1/32` of an axis plane, where ulps get
/// tiny, it moves by the fixed `n/65536` instead. The constants are the paper's,
/// sized for points computed from barycentrics of f32 vertices.
///
/// `-of_i` is `wrapping_neg`: only `n ≤ −2²³` reaches `i32::MIN`, which no
/// unit normal does.
///
/// On x86-64 the three coordinates are offset in SSE2 lanes
/// (`offset_ray_origin_sse2`), bit for bit as this scalar form.
#[inline]
pub fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
    #[cfg(target_arch = "x86_64")]
    return offset_ray_origin_sse2(p, n);
    #[cfg(not(target_arch = "x86_64"))]
    return offset_ray_origin_scalar(p, n);
}

/// [`offset_ray_origin`]'s constants: within `ORIGIN` of an axis plane the
/// point moves by `FLOAT_SCALE·n`, elsewhere by `INT_SCALE·n` ulps.
const ORIGIN: f32 = 1.0 / 32.0;
const FLOAT_SCALE: f32 = 1.0 / 65536.0;
const INT_SCALE: f32 = 256.0;

/// [`offset_ray_origin`] coordinate by coordinate (the reference of the SSE2 form).
#[cfg(any(test, not(target_arch = "x86_64")))]
fn offset_ray_origin_scalar(p: Vec3, n: Vec3) -> Vec3 {
    let of = |p: f32, n: f32| -> f32 {
        let of_i = (INT_SCALE * n) as i32;
        let bits = p.to_bits() as i32;
        let moved =
            f32::from_bits(
                bits.wrapping_add(if p < 0.0 { of_i.wrapping_neg() } else { of_i }) as u32,
            );
        if p.abs() < ORIGIN {
            p + FLOAT_SCALE * n
        } else {
            moved
        }
    };
    Vec3::new(of(p.x, n.x), of(p.y, n.y), of(p.z, n.z))
}

/// [`offset_ray_origin_scalar`] in SSE2 lanes: the same IEEE products and
/// sums, and Rust's saturating `as i32` rebuilt from `cvttps2dq` (which gives
/// `i32::MIN` for NaN and out-of-range lanes): lanes `≥ 2³¹` flipped to
/// `i32::MAX`, NaN lanes to 0. The scalar form's three saturating casts and
/// branches took ≈ 40 instructions per path vertex (callgrind, Cornell box).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn offset_ray_origin_sse2(p: Vec3, n: Vec3) -> Vec3 {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is part of x86-64; no intrinsic here touches memory.
    unsafe {
        let (p4, n4) = (__m128::from(vec3a(p)), __m128::from(vec3a(n)));
        let zero = _mm_setzero_ps();
        let x = _mm_mul_ps(_mm_set1_ps(INT_SCALE), n4);
        let big = _mm_castps_si128(_mm_cmpge_ps(x, _mm_set1_ps(2_147_483_648.0)));
        let ordered = _mm_castps_si128(_mm_cmpord_ps(x, x));
        // i32::MIN ^ !0 = i32::MAX for the big lanes; NaN lanes masked to 0.
        let of_i = _mm_and_si128(_mm_xor_si128(_mm_cvttps_epi32(x), big), ordered);
        // Where p < 0: −of_i (wrapping) = (of_i ^ !0) − !0.
        let neg = _mm_castps_si128(_mm_cmplt_ps(p4, zero));
        let of_i = _mm_sub_epi32(_mm_xor_si128(of_i, neg), neg);
        let moved = _mm_castsi128_ps(_mm_add_epi32(_mm_castps_si128(p4), of_i));
        let near_plane = _mm_add_ps(p4, _mm_mul_ps(_mm_set1_ps(FLOAT_SCALE), n4));
        let abs = _mm_andnot_ps(_mm_set1_ps(-0.0), p4);
        let small = _mm_cmplt_ps(abs, _mm_set1_ps(ORIGIN));
        let r = _mm_or_ps(_mm_and_ps(small, near_plane), _mm_andnot_ps(small, moved));
        Vec3::from(Vec3A::from(r))
    }
}

/// Where a [`Tester`] takes its ray's [`ShearedRay`] from: one made
/// beforehand (`&ShearedRay`, the interleaved walks) or [`LazyShear`].
trait ShearSource {
    /// The ray's sheared form, for a primitive test.
    fn sheared(&mut self) -> &ShearedRay;
    /// [`ShearedRay::bary_terms`] of `tri` (after the traversal).
    fn terms(&self, tri: &SoaTriangle) -> BaryTerms;
}

impl ShearSource for &ShearedRay {
    #[inline(always)]
    fn sheared(&mut self) -> &ShearedRay {
        self
    }

    #[inline(always)]
    fn terms(&self, tri: &SoaTriangle) -> BaryTerms {
        self.bary_terms(tri)
    }
}

/// The [`ShearedRay`] of a ray made at its first primitive test, not before
/// the traversal: a ray whose walk reaches no leaf (a shadow ray leaving a
/// wall of the Cornell box, whose leaf boxes are flat, misses them all) skips
/// its setup (the axis choice, a division, the permuted copies), for one test
/// of a flag per leaf visit. The same `ShearedRay::new`, so the same hits.
/// Measured with callgrind (Cornell box, `path`, 128², 16 spp, one thread):
/// a shadow ray 306.2 → 284.0 instructions, the run 1,475.5 M → 1,464.1 M.
struct LazyShear<'a> {
    ray: &'a Ray,
    sheared: Option<ShearedRay>,
}

impl<'a> LazyShear<'a> {
    fn new(ray: &'a Ray) -> Self {
        LazyShear { ray, sheared: None }
    }
}

impl ShearSource for LazyShear<'_> {
    #[inline(always)]
    fn sheared(&mut self) -> &ShearedRay {
        let ray = self.ray;
        self.sheared.get_or_insert_with(|| ShearedRay::new(ray))
    }

    #[inline(always)]
    fn terms(&self, tri: &SoaTriangle) -> BaryTerms {
        match &self.sheared {
            Some(s) => s.bary_terms(tri),
            None => ShearedRay::new(self.ray).bary_terms(tri),
        }
    }
}

/// The primitive tests of one ray, for the traversal.
struct Tester<'a, S> {
    scene: &'a Scene,
    ray: S,
}

impl<'a, S: ShearSource> Tester<'a, S> {
    fn new(scene: &'a Scene, ray: S) -> Self {
        Tester { scene, ray }
    }
}

impl<S: ShearSource> Primitives for Tester<'_, S> {
    #[inline(always)]
    fn slot(&mut self, tmax: f32, slot: usize) -> f32 {
        let scene = self.scene;
        scene.test(self.ray.sheared(), tmax, slot)
    }

    #[inline(always)]
    fn single(&mut self, tmax: f32, leaf: &Single) -> f32 {
        let scene = self.scene;
        let ray = self.ray.sheared();
        if scene.any_masked {
            scene.test_triangle(ray, tmax, leaf.first as usize, &leaf.tri)
        } else {
            ray.intersect(&leaf.tri, tmax)
        }
    }

    #[inline(always)]
    fn packet(&mut self, tmax: f32, leaf: &Tri4) -> Option<(usize, f32, BaryTerms)> {
        let scene = self.scene;
        let ray = self.ray.sheared();
        if scene.any_masked {
            let (slot, t, tri) = scene.test_lanes(ray, tmax, leaf)?;
            Some((slot, t, ray.bary_terms(&tri)))
        } else {
            ray.intersect4(leaf, tmax)
        }
    }

    #[inline(always)]
    fn terms(&self, tri: &SoaTriangle) -> BaryTerms {
        self.ray.terms(tri)
    }
}

// The three ray queries, each run by [`Accel::dispatch`] with the node test
// the CPU supports inlined into the whole query (ray setup, traversal,
// primitive tests, hit data).

/// The closest hit of `ray` with node test `T`: the ray in the BVH frame, the
/// slot, the distance and the barycentrics.
#[inline(always)]
fn closest<T: NodeTest>(
    scene: &Scene,
    accel: &Accel,
    ray: &Ray,
) -> Option<(Ray, usize, f32, Vec2)> {
    // Made before the traversal ([`LazyShear`] is for shadow rays): 93 % of
    // these rays test a triangle here, and made lazily the query cost more
    // (598.4 → 630.7 instructions, callgrind, Cornell box `path`).
    let r = scene.to_bvh(ray);
    let sheared = ShearedRay::new(&r);
    let found = accel.closest::<T, _>(&r, &mut Tester::new(scene, &sheared))?;
    let bary = found
        .bary
        .unwrap_or_else(|| sheared.barycentrics(&scene.slot_triangle(found.slot)));
    Some((r, found.slot, found.t, bary))
}

/// [`Scene::intersect`].
struct Intersect<'a>(&'a Scene, &'a Ray);

impl Job for Intersect<'_> {
    type Output = Option<Hit>;

    #[inline(always)]
    fn run<T: NodeTest>(self, accel: &Accel) -> Option<Hit> {
        let Intersect(scene, ray) = self;
        let (r, slot, t, bary) = closest::<T>(scene, accel, ray)?;
        Some(scene.make_hit(&r, bary, slot, t))
    }
}

/// [`Scene::intersect_primitive`].
struct IntersectPrimitive<'a>(&'a Scene, &'a Ray);

impl Job for IntersectPrimitive<'_> {
    type Output = Option<PrimitiveHit>;

    #[inline(always)]
    fn run<T: NodeTest>(self, accel: &Accel) -> Option<PrimitiveHit> {
        let IntersectPrimitive(scene, ray) = self;
        let (_, slot, t, bary) = closest::<T>(scene, accel, ray)?;
        Some(scene.primitive_hit(t, bary, slot))
    }
}

/// [`Scene::occluded`] (the ray already validated).
struct Occluded<'a>(&'a Scene, Ray);

impl Job for Occluded<'_> {
    type Output = bool;

    #[inline(always)]
    fn run<T: NodeTest>(self, accel: &Accel) -> bool {
        let Occluded(scene, ray) = self;
        let r = scene.to_bvh(&ray);
        accel.any::<T, _>(&r, &mut Tester::new(scene, LazyShear::new(&r)))
    }
}

/// [`RayWalk::Auto`]: the mean cosine between consecutive directions at or
/// above which a batch is traced in packets. Camera rays of neighbouring
/// pixels agree to ~10⁻³ rad (cosine ≈ 1); uniformly random directions
/// average 0, cosine-weighted bounces off neighbouring points ≈ 0.5.
const COHERENT: f32 = 0.9;

/// [`RayWalk::Auto`]: scenes whose BVH, triangles and shading data take fewer
/// bytes (2× a 2 MiB L2) stay in cache, so that there is no latency for
/// interleaving to hide, only its overhead (Cornell box random rays: −25 %
/// interleaved).
const CACHE_RESIDENT: usize = 4 << 20;

/// Mean cosine of the angle between consecutive rays' directions (1 for
/// fewer than two rays; zero directions count as 0).
fn mean_cosine(rays: &[Ray]) -> f32 {
    if rays.len() < 2 {
        return 1.0;
    }
    let sum: f32 = rays
        .windows(2)
        .map(|w| {
            let (a, b) = (w[0].direction, w[1].direction);
            let n = (a.length_squared() * b.length_squared()).sqrt();
            if n > 0.0 { a.dot(b) / n } else { 0.0 }
        })
        .sum();
    sum / (rays.len() - 1) as f32
}

/// Traversals [`Scene::intersect_primitives`] interleaves. First measured
/// with the branchy node test, on the 10⁶-triangle sphere's random rays
/// (`render rays`, 1 thread, rays per CPU-second against 1.52–1.58 M one at
/// a time): 2 walks 1.88–1.99 M, 3 2.01–2.10, 4 2.10–2.18, 6 and 8 1.89–2.24
/// (no better). Re-tuned 2026-12-25 with the `Avx2` ordered node test (each
/// child hit prefetched when pushed; Zen 4, 1 MiB L2, the bunny's 7 MB in
/// L3), `render rays --threads 1`, binaries alternated, M rays/s median
/// (best) of 8–15 rounds, hits bit-identical (`cmp`):
/// - bunny random: 4 walks 5.59 (5.88), 6 5.84 (6.03), 8 6.07 (6.17);
///   a later, slower host: 4 3.96 (4.32), 8 4.40 (4.88), 10 4.83 (5.09),
///   12 4.38 (4.77), 16 4.39 (4.94); again: 4 4.08, 8 4.54, 10 4.59, 12 4.55;
/// - sphere random: 4 2.75 (3.04), 6 3.22 (3.58), 8 3.62 (3.80); later
///   4 2.47, 8 3.35, 10 3.75, 12 3.94 (4.17), 16 3.72 (4.42);
/// - 2 threads (medians of 8): bunny 4 9.14, 8 9.96, 10 9.33, 12 9.01;
///   sphere 4 5.02, 8 6.56, 10 6.74, 12 6.95;
/// - just above `CACHE_RESIDENT` (a 45,056-triangle sphere, 4.41 MiB,
///   random rays, 6 alternating rounds): 4 walks 3.16–3.53, 10 walks
///   3.48–4.00 (6 of 6), one ray at a time 2.76–3.03.
///
/// With the pushes prefetched, each walk's next node is in flight while the
/// others step: more walks hide more latency until the walks' own state
/// (10 stacks of `STACK` entries, 15 KB) crowds L1. 10 for the bunny,
/// the scene where the margin over Embree was thin (12 is as good on the
/// sphere, not on the bunny at 2 threads).
pub const STREAM_WALKS: usize = 10;

/// [`Scene::intersect_primitives`].
struct IntersectStream<'a>(&'a Scene, &'a [Ray], &'a mut [Option<PrimitiveHit>]);

/// The rays of an interleaved stream, by walk: the index of the ray, its
/// sheared form, its node-test constants and its walk (written in place when
/// a walk takes its next ray).
struct Walkers<R> {
    index: [usize; STREAM_WALKS],
    sheared: [ShearedRay; STREAM_WALKS],
    node_ray: [R; STREAM_WALKS],
    walk: [Walk; STREAM_WALKS],
}

impl Job for IntersectStream<'_> {
    type Output = ();
    const INTERLEAVED: bool = true;

    #[inline(always)]
    fn run<T: NodeTest>(self, accel: &Accel) {
        let IntersectStream(scene, rays, hits) = self;
        let bvh = match accel.wide() {
            Some(b) if !b.is_empty() && b.stack_len() <= STACK && !rays.is_empty() => b,
            // The binary layout, an empty scene or a tree too deep for the
            // on-stack stacks: ray by ray.
            _ => {
                for (ray, hit) in rays.iter().zip(hits.iter_mut()) {
                    *hit = IntersectPrimitive(scene, ray).run::<T>(accel);
                }
                return;
            }
        };
        let r0 = scene.to_bvh(&rays[0]);
        let mut w = Walkers {
            index: [0; STREAM_WALKS],
            sheared: [ShearedRay::new(&r0); STREAM_WALKS],
            node_ray: [T::prepare(&NodeRay::new(&r0)); STREAM_WALKS],
            walk: [Walk::new(&r0); STREAM_WALKS],
        };
        #[inline(always)]
        fn begin<T: NodeTest>(
            w: &mut Walkers<T::Ray>,
            k: usize,
            scene: &Scene,
            rays: &[Ray],
            i: usize,
        ) {
            let ray = scene.to_bvh(&rays[i]);
            w.index[k] = i;
            w.sheared[k] = ShearedRay::new(&ray);
            w.node_ray[k] = T::prepare(&NodeRay::new(&ray));
            w.walk[k] = Walk::new(&ray);
        }
        let mut stacks = [[const { MaybeUninit::<Entry>::uninit() }; STACK]; STREAM_WALKS];
        let mut next = 0;
        // Bit k: walk k has a ray.
        let mut live = 0u32;
        for k in 0..STREAM_WALKS.min(rays.len()) {
            begin::<T>(&mut w, k, scene, rays, k);
            live |= 1 << k;
            next += 1;
        }
        while live != 0 {
            for (k, stack) in stacks.iter_mut().enumerate() {
                if live & (1 << k) == 0 {
                    continue;
                }
                let mut f = Tester::new(scene, &w.sheared[k]);
                if bvh.step::<T, _>(
                    Query::Closest,
                    &mut w.walk[k],
                    &w.node_ray[k],
                    &mut f,
                    stack,
                ) {
                    continue;
                }
                hits[w.index[k]] = bvh.finish(Query::Closest, &w.walk[k], &f).map(|found| {
                    let b = found.bary.unwrap_or_else(|| {
                        w.sheared[k].barycentrics(&scene.slot_triangle(found.slot))
                    });
                    scene.primitive_hit(found.t, b, found.slot)
                });
                if next < rays.len() {
                    begin::<T>(&mut w, k, scene, rays, next);
                    next += 1;
                } else {
                    live &= !(1 << k);
                }
            }
        }
    }
}

/// [`Scene::intersect_packet`] of at most [`PACKET_LANES`] rays.
#[cfg(target_arch = "x86_64")]
struct IntersectPacket<'a, O, F>(&'a Scene, &'a [Ray], &'a mut [Option<O>], F);

#[cfg(target_arch = "x86_64")]
impl<O, F: Fn(&Scene, &Ray, PacketHit) -> O> PacketJob for IntersectPacket<'_, O, F> {
    type Output = ();

    /// `F` makes the caller's hit from the ray (in the BVH frame) and the
    /// packet's hit.
    #[inline(always)]
    fn run(self, bvh: &WideBvh) {
        let IntersectPacket(scene, rays, hits, make) = self;
        let n = rays.len().min(hits.len()).min(PACKET_LANES);
        if n == 0 {
            return;
        }
        // Lanes past n repeat ray 0 (not traced).
        let r: [Ray; PACKET_LANES] =
            std::array::from_fn(|l| scene.to_bvh(&rays[if l < n { l } else { 0 }]));
        let sheared: [ShearedRay; PACKET_LANES] = std::array::from_fn(|l| ShearedRay::new(&r[l]));
        let mut found = [None; PACKET_LANES];
        // SAFETY: `PacketJob::run` runs inside `run_packet`'s AVX function.
        unsafe { bvh.closest_packet(&r[..n], &sheared[..n], &mut found[..n]) };
        for ((hit, f), r) in hits[..n].iter_mut().zip(&found).zip(&r) {
            *hit = f.map(|f: PacketHit| make(scene, r, f));
        }
    }
}

/// [`Scene::occluded_packet`] of at most [`PACKET_LANES`] queries.
#[cfg(target_arch = "x86_64")]
struct OccludedPacket<'a>(&'a Scene, &'a [ShadowRay], &'a mut [bool]);

#[cfg(target_arch = "x86_64")]
impl PacketJob for OccludedPacket<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self, bvh: &WideBvh) {
        let OccludedPacket(scene, queries, out) = self;
        // The queries `occluded` would trace, packed; the others are `false`.
        let mut rays = [Ray::new(Vec3A::ZERO, Vec3A::X, 0.0, 1.0); PACKET_LANES];
        let mut from = [0usize; PACKET_LANES];
        let mut n = 0;
        for (i, (q, o)) in queries
            .iter()
            .zip(out.iter_mut())
            .enumerate()
            .take(PACKET_LANES)
        {
            *o = false;
            let (origin, d) = (vec3a(q.origin), vec3a(q.direction));
            // As `Scene::occluded`: `!(t > 0)` also rejects a NaN t_max.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(q.t_max > 0.0) || !both_finite(origin, d) {
                continue;
            }
            rays[n] = scene.to_bvh(&Ray::new(origin, d, 0.0, q.t_max));
            from[n] = i;
            n += 1;
        }
        if n == 0 {
            return;
        }
        let sheared: [ShearedRay; PACKET_LANES] =
            std::array::from_fn(|l| ShearedRay::new(&rays[if l < n { l } else { 0 }]));
        // SAFETY: `PacketJob::run` runs inside `run_packet`'s AVX function.
        let hit = unsafe { bvh.any_packet(&rays[..n], &sheared[..n]) };
        for (l, &i) in from[..n].iter().enumerate() {
            out[i] = hit & (1 << l) != 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3Swizzles;

    /// [`units_or_none`] equals `Vec3::try_normalize` of each vector, bit for
    /// bit, for ordinary, tiny, huge, zero and non-finite vectors (in both
    /// argument positions, so each lane of the fused division is checked).
    #[test]
    fn units_or_none_equals_try_normalize() {
        let values = [
            0.0,
            -0.0,
            1.0,
            -3.25,
            1e-20,
            f32::from_bits(1),
            1e19,
            f32::MAX,
            f32::INFINITY,
            f32::NAN,
        ];
        let bits = |v: Option<Vec3A>| v.map(|v| v.to_array().map(f32::to_bits));
        let mut vectors = vec![Vec3::new(0.3, -0.7, 0.2), Vec3::new(1e-3, 2e-3, -5e-4)];
        for &x in &values {
            for lane in 0..3 {
                let mut v = [0.5f32, -0.25, 2.0];
                v[lane] = x;
                vectors.push(Vec3::from_array(v));
                vectors.push(Vec3::splat(x));
            }
        }
        for &a in &vectors {
            for &b in &vectors {
                let (ua, ub) = units_or_none(a.into(), b.into());
                assert_eq!(bits(ua), bits(a.try_normalize().map(Vec3A::from)), "{a:?}");
                assert_eq!(bits(ub), bits(b.try_normalize().map(Vec3A::from)), "{b:?}");
            }
        }
    }

    /// The SSE2 [`offset_ray_origin`] equals the scalar form bit for bit, for
    /// every combination of special and ordinary point and normal
    /// coordinates (±0, the 1/32 boundary, tiny, huge, ±∞, NaN, out-of-range
    /// normals that saturate the integer step).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn offset_ray_origin_sse2_equals_scalar() {
        let p_values = [
            0.0,
            -0.0,
            ORIGIN,
            -ORIGIN,
            f32::from_bits(ORIGIN.to_bits() - 1),
            0.3,
            -17.5,
            1e-30,
            f32::from_bits(1),
            3e38,
            -f32::MAX,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        let n_values = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.577,
            -0.31,
            1e-9,
            8.4e6,
            -8.4e6,
            1e9,
            -1e9,
            1e30,
            -1e30,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        let bits = |v: Vec3| v.to_array().map(f32::to_bits);
        let mut checked = 0;
        for (i, &p) in p_values.iter().enumerate() {
            for (j, &n) in n_values.iter().enumerate() {
                // Each lane sees every (p, n) pair; the other lanes vary too.
                let pv = Vec3::new(p, p_values[(i + 3) % p_values.len()], -p);
                let nv = Vec3::new(n, n_values[(j + 5) % n_values.len()], -n);
                for (a, b) in [(pv, nv), (pv.zxy(), nv.yzx())] {
                    let (fast, reference) =
                        (offset_ray_origin_sse2(a, b), offset_ray_origin_scalar(a, b));
                    let ok = bits(fast)
                        .iter()
                        .zip(bits(reference))
                        .zip(fast.to_array().iter().zip(reference.to_array()))
                        // NaN payloads aside (either NaN is a rejected origin).
                        .all(|((x, y), (u, v))| *x == y || (u.is_nan() && v.is_nan()));
                    assert!(ok, "p {a:?} n {b:?}: {fast:?} vs {reference:?}");
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 2 * p_values.len() * n_values.len());
    }

    /// [`finite_ray`] equals obvhs' `Ray::new` bit for bit (every field), for
    /// components around `Ray::new`'s `|x| ≤ ε` threshold, signed zeros,
    /// subnormals, `f32::MAX` and ordinary directions (infinite and NaN
    /// components are skipped: `Ray::new` rejects them in debug builds).
    #[test]
    fn finite_ray_equals_ray_new() {
        let eps = f32::EPSILON;
        let specials = [
            0.0,
            -0.0,
            eps,
            -eps,
            f32::from_bits(eps.to_bits() + 1),
            -f32::from_bits(eps.to_bits() + 1),
            f32::from_bits(eps.to_bits() - 1),
            1.0e-45,
            -1.0e-45,
            f32::MIN_POSITIVE,
            0.3,
            -0.7,
            1.0,
            -1.0,
            3e38,
            f32::MAX,
            f32::INFINITY,
            f32::NAN,
        ];
        let o = Vec3A::new(1.0, -2.0, 3.5);
        let bits = |r: &Ray| {
            (
                r.origin.to_array().map(f32::to_bits),
                r.direction.to_array().map(f32::to_bits),
                r.inv_direction.to_array().map(f32::to_bits),
                r.tmin.to_bits(),
                r.tmax.to_bits(),
            )
        };
        let mut compared = 0;
        for &x in &specials {
            for &y in &specials {
                for d in [
                    Vec3A::new(x, y, 0.5),
                    Vec3A::new(0.25, x, y),
                    Vec3A::new(y, -0.5, x),
                ] {
                    if !d.is_finite() {
                        continue;
                    }
                    for (tmin, tmax) in [(0.0, f32::INFINITY), (1e-3, 2.5)] {
                        let (a, b) = (finite_ray(o, d, tmin, tmax), Ray::new(o, d, tmin, tmax));
                        assert_eq!(bits(&a), bits(&b), "d = {d}");
                        compared += 1;
                    }
                }
            }
        }
        assert_eq!(compared, 2 * 3 * 16 * 16);
    }

    /// [`both_finite`] equals `Vec3::is_finite` of both vectors with every
    /// lane of either set to each special value in turn.
    #[test]
    fn both_finite_equals_is_finite() {
        let values = [
            0.0,
            -0.0,
            1.0,
            f32::from_bits(1),
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
            f32::from_bits(0x7f80_0001),
        ];
        for &x in &values {
            for lane in 0..6 {
                let mut v = [0.5f32; 6];
                v[lane] = x;
                let (a, b) = (Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]));
                assert_eq!(
                    both_finite(a.into(), b.into()),
                    a.is_finite() && b.is_finite(),
                    "{a:?} {b:?}"
                );
            }
        }
    }
}
