//! BVH construction (obvhs PLOC builder + reinsertion, then CWBVH or BVH2) and
//! traversal dispatch. The builders are the ones of obvhs'
//! `build_cwbvh_from_tris` / `build_bvh2_from_tris`, minus their debug-build
//! validation passes (which cost more than the build itself on 10⁶ triangles).

use std::time::{Duration, Instant};

use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    bvh2::{Bvh2, leaf_collapser::collapse, reinsertion::ReinsertionOptimizer},
    cwbvh::{CwBvh, bvh2_to_cwbvh::bvh2_to_cwbvh},
    ploc::PlocBuilder,
    ray::{Ray, RayHit},
    splits::split_aabbs_preset,
    triangle::Triangle,
};

use crate::BuildPreset;

/// The BVH layout used for traversal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum BvhLayout {
    /// Compressed 8-wide BVH (Ylitie et al. 2017), SIMD node tests; the default
    /// (faster traversal here, see the crate docs for numbers).
    #[default]
    Cwbvh,
    /// Binary BVH with collapsed leaves of up to 8 triangles.
    Bvh2,
}

impl BvhLayout {
    pub const ALL: [BvhLayout; 2] = [BvhLayout::Cwbvh, BvhLayout::Bvh2];
}

pub(crate) fn params(preset: BuildPreset) -> BvhBuildParams {
    match preset {
        BuildPreset::Fastest => BvhBuildParams::fastest_build(),
        BuildPreset::VeryFast => BvhBuildParams::very_fast_build(),
        BuildPreset::Fast => BvhBuildParams::fast_build(),
        BuildPreset::Medium => BvhBuildParams::medium_build(),
        BuildPreset::Slow => BvhBuildParams::slow_build(),
        BuildPreset::VerySlow => BvhBuildParams::very_slow_build(),
    }
}

/// Padding of every primitive box. obvhs' slab test rounds in both directions, so
/// a ray grazing a box that is flat along an axis (an axis-aligned wall: zero
/// thickness) can miss it by one rounding — the brute-force test found such a
/// ray in the Cornell box. Each slab distance `(b − o)·(1/d)` is off by at most
/// about `ulp(b) + ulp(o) + 2u·|b − o|` in units of `|1/d|` (u = 2⁻²⁴), i.e. below
/// `4u·(C + D)` with `C` the largest coordinate magnitude and `D` the scene
/// diagonal. Padding boxes by twice that, `8u·(C + D)`, puts the true hit point
/// strictly inside every slab by more than the rounding error. Scale-aware: it
/// grows with the coordinates, as the error does.
fn box_padding(triangles: &[Triangle]) -> f32 {
    let mut bounds = Aabb::empty();
    for t in triangles {
        bounds = bounds.union(&t.aabb());
    }
    let c = bounds.min.abs().max(bounds.max.abs()).max_element();
    let d = bounds.diagonal().length();
    let u = f32::EPSILON / 2.0;
    8.0 * u * (c + d)
}

fn padded(aabb: &Aabb, pad: f32) -> Aabb {
    Aabb::new(aabb.min - pad, aabb.max + pad)
}

pub(crate) enum Accel {
    Cw(CwBvh),
    Bin(Bvh2),
}

impl Accel {
    /// Builds over `triangles`; returns the BVH and the core build time.
    pub(crate) fn build(
        triangles: &[Triangle],
        preset: BuildPreset,
        layout: BvhLayout,
    ) -> (Accel, Duration) {
        let config = params(preset);
        let start = Instant::now();
        let pad = box_padding(triangles);
        let mut bvh2 = if config.pre_split {
            let mut largest_half_area = 0.0f32;
            let mut avg_area = 0.0f32;
            let mut aabbs: Vec<Aabb> = triangles
                .iter()
                .map(|tri| {
                    let aabb = tri.aabb();
                    let half_area = aabb.half_area();
                    largest_half_area = half_area.max(largest_half_area);
                    avg_area += half_area;
                    aabb
                })
                .collect();
            let mut indices: Vec<u32> = (0..triangles.len() as u32).collect();
            avg_area /= triangles.len().max(1) as f32;
            split_aabbs_preset(
                &mut aabbs,
                &mut indices,
                triangles,
                avg_area,
                largest_half_area,
            );
            for aabb in &mut aabbs {
                *aabb = padded(aabb, pad);
            }
            PlocBuilder::with_capacity(aabbs.len()).build(
                config.ploc_search_distance,
                &aabbs,
                indices,
                config.sort_precision,
                config.search_depth_threshold,
            )
        } else {
            let aabbs: Vec<Aabb> = triangles.iter().map(|t| padded(&t.aabb(), pad)).collect();
            PlocBuilder::with_capacity(triangles.len()).build(
                config.ploc_search_distance,
                &aabbs,
                (0..triangles.len() as u32).collect(),
                config.sort_precision,
                config.search_depth_threshold,
            )
        };
        bvh2.uses_spatial_splits = config.pre_split;
        let mut reinsertion = ReinsertionOptimizer::default();
        reinsertion.run(&mut bvh2, config.reinsertion_batch_ratio, None);
        let accel = match layout {
            BvhLayout::Cwbvh => Accel::Cw(bvh2_to_cwbvh(
                &bvh2,
                config.max_prims_per_leaf.clamp(1, 3),
                true,
                false,
            )),
            BvhLayout::Bvh2 => {
                collapse(
                    &mut bvh2,
                    config.max_prims_per_leaf.clamp(1, 255),
                    config.collapse_traversal_cost,
                );
                reinsertion.run(
                    &mut bvh2,
                    config.reinsertion_batch_ratio
                        * config.post_collapse_reinsertion_batch_ratio_multiplier,
                    None,
                );
                Accel::Bin(bvh2)
            }
        };
        (accel, start.elapsed())
    }

    pub(crate) fn primitive_indices(&self) -> &[u32] {
        match self {
            Accel::Cw(b) => &b.primitive_indices,
            Accel::Bin(b) => &b.primitive_indices,
        }
    }

    /// Rewrites the slot → primitive mapping to the identity: the caller has reordered
    /// its primitives by it (so the mapping is no longer needed; kept small).
    pub(crate) fn drop_primitive_indices(&mut self) {
        match self {
            Accel::Cw(b) => {
                b.primitive_indices = Vec::new();
                b.nodes.shrink_to_fit();
            }
            Accel::Bin(b) => {
                b.primitive_indices = Vec::new();
                b.nodes.shrink_to_fit();
            }
        }
    }

    pub(crate) fn node_count(&self) -> usize {
        match self {
            Accel::Cw(b) => b.nodes.len(),
            Accel::Bin(b) => b.nodes.len(),
        }
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        match self {
            Accel::Cw(b) => b.nodes.capacity() * size_of::<obvhs::cwbvh::node::CwBvhNode>(),
            Accel::Bin(b) => b.nodes.capacity() * size_of::<obvhs::bvh2::node::Bvh2Node>(),
        }
    }

    #[inline]
    pub(crate) fn closest<F: FnMut(&Ray, usize) -> f32>(
        &self,
        ray: Ray,
        hit: &mut RayHit,
        f: F,
    ) -> bool {
        match self {
            Accel::Cw(b) => b.ray_traverse(ray, hit, f),
            Accel::Bin(b) => b.ray_traverse(ray, hit, f),
        }
    }

    #[inline]
    pub(crate) fn miss<F: FnMut(&Ray, usize) -> f32>(&self, ray: Ray, f: F) -> bool {
        match self {
            Accel::Cw(b) => b.ray_traverse_miss(ray, f),
            Accel::Bin(b) => b.ray_traverse_miss(ray, f),
        }
    }
}
