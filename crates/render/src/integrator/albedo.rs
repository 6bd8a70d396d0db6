//! `albedo`: the quick preview. Base colour × |cos| between the shading normal
//! and the viewing ray at the first hit; emission added so lights show; the
//! environment behind. No light transport: an honest picture of the geometry
//! and materials, not of the lighting.

use bvh_scene::Ray;
use glam::Vec3;

use super::{Counters, SampleResult, SceneContext, first_hit_aovs};

pub(super) fn li(ctx: &SceneContext, ray: &Ray, counters: &mut Counters) -> SampleResult {
    counters.rays += 1;
    let dir = Vec3::from(ray.direction);
    match ctx.scene.intersect(ray) {
        None => SampleResult::miss(ctx.environment.radiance(dir)),
        Some(hit) => {
            let mat = ctx.materials.at(ctx.scene, &hit);
            let cos = Vec3::from(hit.shading_normal).dot(dir).abs();
            let radiance = mat.base_color * cos + ctx.scene.emission(&hit);
            first_hit_aovs(radiance, &hit, mat.bsdf.albedo().into())
        }
    }
}
