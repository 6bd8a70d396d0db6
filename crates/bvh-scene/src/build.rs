//! BVH construction: obvhs' PLOC builder (with its spatial pre-splits when the
//! preset asks for them) and reinsertion optimizer, then the CWBVH or collapsed
//! BVH2 layout. The builders are the ones of obvhs' `build_cwbvh_from_tris` /
//! `build_bvh2_from_tris`, minus their debug-build validation passes (which cost
//! more than the build itself on 10⁶ triangles), with padded primitive boxes.

use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    bvh2::{Bvh2, leaf_collapser::collapse, reinsertion::ReinsertionOptimizer},
    cwbvh::{CwBvh, bvh2_to_cwbvh::bvh2_to_cwbvh},
    ploc::PlocBuilder,
    splits::split_aabbs_preset,
    triangle::Triangle,
};

use crate::BuildPreset;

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

/// PLOC + reinsertion: the binary tree both layouts start from.
fn ploc_bvh2(triangles: &[Triangle], config: &BvhBuildParams) -> Bvh2 {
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
    bvh2
}

/// The CWBVH (Ylitie et al. 2017) of `triangles`, leaves of at most 3 primitives.
pub(crate) fn cwbvh(triangles: &[Triangle], preset: BuildPreset) -> CwBvh {
    let config = params(preset);
    let bvh2 = ploc_bvh2(triangles, &config);
    bvh2_to_cwbvh(&bvh2, config.max_prims_per_leaf.clamp(1, 3), true, false)
}

/// The binary BVH of `triangles` with leaves collapsed by SAH.
pub(crate) fn bvh2(triangles: &[Triangle], preset: BuildPreset) -> Bvh2 {
    let config = params(preset);
    let mut bvh2 = ploc_bvh2(triangles, &config);
    let mut reinsertion = ReinsertionOptimizer::default();
    collapse(
        &mut bvh2,
        config.max_prims_per_leaf.clamp(1, 255),
        config.collapse_traversal_cost,
    );
    reinsertion.run(
        &mut bvh2,
        config.reinsertion_batch_ratio * config.post_collapse_reinsertion_batch_ratio_multiplier,
        None,
    );
    bvh2.nodes.shrink_to_fit();
    bvh2
}
