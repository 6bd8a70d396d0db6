//! `hemisphere`: the naive estimator of the lecture's integral form
//! (LECTURE.md, "The integral form"), one direction per camera sample:
//!
//! `L(P,V) ≈ Le + R(P,V,V')·L(P,−V')·cos θ' / p(V')`
//!
//! with `V'` drawn uniformly (`p = 1/(2π)`), cosine-weighted (`p = cos θ'/π`), or
//! by the BRDF's own sampling. No light sampling: delta lights (point, spot,
//! directional) have zero probability of being hit and contribute nothing; the
//! renderer warns when the scene has them.

use bvh_scene::Ray;
use glam::Vec3;

use super::shading::ShadingPoint;
use super::{Counters, SampleResult, SceneContext, first_hit_aovs, spawn_ray};
use crate::settings::Strategy;
use brdf::Sampler;
use brdf::warp::{
    cosine_hemisphere_pdf, sample_cosine_hemisphere, sample_uniform_hemisphere,
    uniform_hemisphere_pdf,
};

pub(super) fn li<S: Sampler>(
    ctx: &SceneContext,
    ray: &Ray,
    sampler: &mut S,
    counters: &mut Counters,
    strategy: Strategy,
) -> SampleResult {
    counters.rays += 1;
    let dir = Vec3::from(ray.direction);
    let Some(hit) = ctx.scene.intersect(ray) else {
        return SampleResult::miss(ctx.environment.radiance(dir));
    };
    let mat = ctx.materials.at(ctx.scene, &hit);
    let sp = ShadingPoint::new(&hit, ray.direction);
    let wo = sp.wo_local();
    let mut l = ctx.scene.emission(&hit);
    let uc = sampler.next_1d();
    let u = sampler.next_2d();
    let sampled = match strategy {
        Strategy::Uniform => {
            let wi = sample_uniform_hemisphere(u);
            Some((wi, uniform_hemisphere_pdf()))
        }
        Strategy::Cosine => {
            let wi = sample_cosine_hemisphere(u);
            Some((wi, cosine_hemisphere_pdf(wi.z)))
        }
        Strategy::Brdf => mat.bsdf.sample(wo, uc, u).map(|s| (s.wi, s.pdf)),
    };
    if let Some((wi_local, pdf)) = sampled {
        let wi = sp.frame.to_world(wi_local);
        let f = mat.bsdf.eval(wo, wi_local);
        if pdf > 0.0 && wi_local.z > 0.0 && sp.same_side(wi) && f.max_element() > 0.0 {
            counters.rays += 1;
            let next = spawn_ray(sp.p.into(), sp.ng.into(), wi.into());
            let li = match ctx.scene.intersect(&next) {
                Some(h2) => ctx.scene.emission(&h2),
                None => ctx.environment.radiance(wi.into()),
            };
            // R·L·cos θ' / p.
            l += f * li * (wi_local.z / pdf);
        }
    }
    first_hit_aovs(l, &hit, mat.bsdf.albedo().into())
}
