//! `discrete`: the lecture's standard model with distance (LECTURE.md, "Phong with
//! distance"), over the scene's punctual lights:
//!
//! `I = Ia·Ka + Σᵢ Iᵢ/(Dᵢ² + k) · [Kd·cos θ'ᵢ + Km·cosˢ αᵢ]`
//!
//! per RGB channel; for a directional light the distance term is dropped and
//! `Iᵢ` is its irradiance. Spot falloff and range windows as
//! `KHR_lights_punctual` says ([`crate::lights`]). Emissive surfaces add their
//! emission; rays that miss show the environment. No randomness here: the
//! renderer's pixel jitter is the only random number.

use bvh_scene::Ray;
use glam::Vec3;

use super::shading::ShadingPoint;
use super::{
    Counters, SHADOW_EPS, SampleResult, SceneContext, Shadows, first_hit_aovs, offset_origin,
};
use crate::lights::punctual_at;

pub(super) fn li(ctx: &SceneContext, ray: &Ray, counters: &mut Counters) -> SampleResult {
    counters.rays += 1;
    let dir = Vec3::from(ray.direction);
    let Some(hit) = ctx.scene.intersect(ray) else {
        return SampleResult::miss(ctx.environment.radiance(dir));
    };
    let mat = ctx.materials.at(ctx.scene, &hit);
    let sp = ShadingPoint::new(&hit, ray.direction);
    let wo = sp.wo_local();
    let lec = &mat.lecture;
    // I = Ia·Ka (LECTURE.md, "Ambient") plus what the surface emits.
    let mut l = ctx.ambient * lec.ka + ctx.scene.emission(&hit);
    for light in &ctx.lights.punctual {
        let Some(ps) = punctual_at(light, sp.p.into()) else {
            continue;
        };
        if !sp.same_side(ps.wi.into()) {
            continue;
        }
        let wi = sp.frame.to_local(ps.wi.into());
        let bracket = lec.classic_bracket(wo, wi);
        if bracket.max_element() <= 0.0 {
            continue;
        }
        if ctx.shadows == Shadows::On {
            counters.rays += 1;
            let t_max = ps
                .distance
                .map_or(f32::INFINITY, |d| d * (1.0 - SHADOW_EPS));
            if ctx.scene.occluded(
                offset_origin(sp.p.into(), sp.ng.into(), ps.wi),
                ps.wi,
                t_max,
            ) {
                continue;
            }
        }
        // Iᵢ/(Dᵢ² + k); a directional light has no distance term.
        let falloff = ps
            .distance
            .map_or(1.0, |d| 1.0 / (d * d + ctx.attenuation_k));
        l += ps.intensity * falloff * bracket;
    }
    first_hit_aovs(l, &hit, mat.bsdf.albedo().into())
}
