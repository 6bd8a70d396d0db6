//! `path` (and `direct`, which is `path` with at most 2 segments, as Mitsuba's
//! `direct` is a path tracer of max depth 2): unidirectional path tracing of the
//! rendering equation with next-event estimation and multiple importance
//! sampling (Veach 1997, ch. 9; pbrt-v4 §13.4).
//!
//! At every vertex: each delta light (point, spot, directional) is sampled
//! exactly — it is one direction, so light sampling is the only strategy; one
//! emissive triangle (chosen by power) and one environment direction are
//! sampled and weighted against BSDF sampling with the power heuristic; then
//! the BSDF picks the next direction, and an emitter or the environment found
//! that way gets the complementary weight.
//!
//! Depth: Mitsuba's `max_depth` counts path segments. The camera ray is segment
//! 1 (emitters seen directly: depth 1); a light sample or a BSDF-sampled
//! continuation from the vertex at the end of segment `k` makes segment `k+1`
//! and is taken only when `k + 1 ≤ max_depth`.
//!
//! Dimensions: after the camera's (the pixel position), each vertex draws, in
//! this order, the emitter point (2D), the environment direction (2D), the
//! lobe choice (1D), the BSDF direction (2D) and, from the fourth bounce on,
//! Russian roulette's number (1D). The first two are drawn before the ray
//! that finds the vertex is traced (they do not depend on it); a skipped
//! dimension (`SkipSampler`) keeps every later one's value.
//!
//! Russian roulette after 3 bounces: continue with probability
//! `q = min(max(β), 0.95)` and divide by it (Mitsuba 3's `path`; the 0.95 keeps
//! some termination probability for throughputs near 1, e.g. a white furnace).

use bvh_scene::Ray;
use glam::{Vec3, Vec3A};

use super::shading::ShadingPoint;
use super::{
    Counters, Depth, SHADOW_EPS, SampleResult, SceneContext, first_hit_aovs, power_heuristic,
    unbounded_ray,
};
use crate::lights::{AreaSample, punctual_at};
use crate::material::PhysicalBsdf;
use crate::sampler::SkipSampler;

/// Bounces before Russian roulette starts.
const RR_START_BOUNCE: u32 = 3;
/// Upper bound of the continuation probability.
const RR_MAX_CONTINUE: f32 = 0.95;

/// Inlined into the render loop, so the scene constants it reads (slice
/// pointers and lengths of `ctx`) are loaded once per tile, not per sample
/// (which also needs the loop's function, `renderer::render_tile_with`, to
/// stay out of line: see there).
#[inline(always)]
pub(super) fn li<S: SkipSampler>(
    ctx: &SceneContext,
    camera_ray: &Ray,
    sampler: &mut S,
    counters: &mut Counters,
    depth: Depth,
) -> SampleResult {
    // Radiance and throughput in `Vec3A` lanes (the `Vec3` products lane by lane).
    let mut l = Vec3A::ZERO;
    let mut beta = Vec3A::ONE;
    // The ray being traced: the camera's, then `next` (where each
    // continuation is built in place; no copy of either).
    let mut next: Ray;
    let mut ray: &Ray = camera_ray;
    // The sample's AOVs: a miss's until the camera ray's hit (bounce 0) sets
    // them; the radiance is filled in at the end. A `SampleResult` from the
    // start, not an `Option` matched at the end: −9.4 instructions a sample
    // (callgrind, Cornell box `path`, 128², 16 spp).
    let mut result = SampleResult::miss(Vec3::ZERO);
    // Vertex the current ray left from and the BSDF pdf that chose its direction.
    let mut prev: Option<(Vec3, f32)> = None;
    let mut bounce = 0u32;
    // Rays traced, added to `counters` once.
    let mut rays = 0u64;
    // Constants of the scene, read once per path.
    let has_area = ctx.lights.has_area();
    let env_black = ctx.environment.is_black();
    loop {
        // The first random numbers of the vertex this ray finds (the emitter
        // point, the environment direction; module docs, "Dimensions"),
        // drawn while the ray is traced. Unused if the ray escapes or the
        // path ends there. A dimension whose value would not be used is
        // skipped: without emissive triangles `sample_area_point` returns
        // `None` for any numbers, and a black environment samples nothing.
        let u_area = if has_area {
            Some(sampler.next_2d())
        } else {
            sampler.skip_2d();
            None
        };
        let u_env = if env_black {
            sampler.skip_2d();
            None
        } else {
            Some(sampler.next_2d())
        };
        rays += 1;
        // Matched by reference: the hit stays where `intersect` wrote it.
        let found = ctx.scene.intersect(ray);
        let Some(hit) = &found else {
            if !env_black {
                let dir = Vec3::from(ray.direction);
                let le = Vec3A::from(ctx.environment.radiance(dir));
                if le.max_element() > 0.0 {
                    let w = match prev {
                        None => 1.0,
                        Some((_, bsdf_pdf)) => power_heuristic(bsdf_pdf, ctx.environment.pdf(dir)),
                    };
                    l += beta * le * w;
                }
            }
            break;
        };
        // The BSDF and its per-vertex answers, precomputed per material.
        let mut converted = None;
        let shaded = ctx.materials.shaded_at(ctx.scene, hit, &mut converted);
        let bsdf: &PhysicalBsdf = &shaded.bsdf;
        if bounce == 0 {
            result = first_hit_aovs(Vec3::ZERO, hit, shaded.albedo);
        }
        // Emission found by the camera ray or by BSDF sampling (none on
        // materials with a zero emissive factor).
        if ctx.materials.may_emit(hit.material) {
            let le = Vec3A::from(ctx.scene.emission(hit));
            if le.max_element() > 0.0 {
                let w = match (prev, ctx.lights.area_index(hit.primitive)) {
                    (Some((p_prev, bsdf_pdf)), Some(light)) => power_heuristic(
                        bsdf_pdf,
                        ctx.lights.area_pdf(light, p_prev, hit.point.into()),
                    ),
                    _ => 1.0,
                };
                l += beta * le * w;
            }
        }
        // Segments so far: bounce + 1. Anything more makes segment bounce + 2.
        if !depth.allows(bounce + 2) || shaded.black {
            break;
        }
        let sp = ShadingPoint::new(hit, ray.direction);
        let wo = sp.wo_local();
        // Every ray leaving this vertex passes `same_side` first, so it leaves on
        // `sp.ng`'s side: all share this offset origin (what `offset_origin`
        // would return for each, bit for bit).
        let origin = bvh_scene::offset_ray_origin(sp.p.into(), sp.ng.into());
        // The emitter point (independent of the vertex), made only for a
        // vertex that is shaded, not while the ray is traced for one that may
        // escape or end the path (16 % of them here): −15.9 instructions a
        // sample (callgrind, Cornell box `path`, 128², 16 spp).
        let area_point = u_area.and_then(|u| ctx.lights.sample_area_point(u));

        // Next-event estimation: delta lights, exactly.
        for light in &ctx.lights.punctual {
            let Some(ps) = punctual_at(light, sp.p.into()) else {
                continue;
            };
            let ps_wi = Vec3A::from(ps.wi);
            if !sp.same_side(ps_wi) {
                continue;
            }
            let wi = sp.frame.to_local(ps_wi);
            let f = bsdf.eval(wo, wi);
            if f.max_element() <= 0.0 {
                continue;
            }
            rays += 1;
            let t_max = ps
                .distance
                .map_or(f32::INFINITY, |d| d * (1.0 - SHADOW_EPS));
            if ctx.scene.occluded(origin, ps.wi, t_max) {
                continue;
            }
            // Point/spot: E = I/d²; directional: E = irradiance.
            let li = ps.distance.map_or(ps.intensity, |d| ps.intensity / (d * d));
            l += beta * Vec3A::from(f) * Vec3A::from(li) * wi.z;
        }
        // The vertex's other numbers: the lobe choice (skipped for a
        // single-lobe BSDF, which ignores it: any value gives the same
        // sample) and the BSDF direction.
        let uc = if shaded.lobe_choice {
            sampler.next_1d()
        } else {
            sampler.skip_1d();
            0.0
        };
        let u = sampler.next_2d();

        // The light sample and the BSDF sample (with the ray it continues
        // on) depend on nothing the shadow rays find, so both are computed
        // before either shadow ray: their division and square-root chains
        // overlap instead of waiting on each other and on the traversal.
        let area_sample = area_point.and_then(|a| ctx.lights.area_sample_toward(&a, sp.p));
        let continuation = bsdf.sample(wo, uc, u).map(|s| (s, sp.frame.to_world(s.wi)));
        // The ray it continues on, built where the next iteration reads it
        // (`ray` is not read after `sp`, so `next` may be overwritten here),
        // not built aside and copied there at the end: −12.5 instructions a
        // sample (callgrind, Cornell box `path`, 128², 16 spp). Without a
        // continuation the path ends below and this ray is never traced.
        next = unbounded_ray(
            Vec3A::from(origin),
            continuation.map_or(Vec3A::ZERO, |(_, wi)| wi),
        );

        // One emissive triangle, MIS against the BSDF.
        if let Some(a) = area_sample
            && a.radiance.max_element() > 0.0
        {
            // `wi.z` is `a.wi · n`: the shading-normal half of `same_side`.
            let wi = sp.frame.to_local(a.wi);
            if wi.z > 0.0 && a.wi.dot(sp.ng) > 0.0 {
                // f and the BSDF's pdf of `wi` for the MIS weight, in one dispatch.
                let (f, bsdf_pdf) = bsdf.eval_pdf(wo, wi);
                if f.max_element() > 0.0 {
                    rays += 1;
                    if let Some(le) = visible_emission(ctx, origin, &a) {
                        let w = power_heuristic(a.pdf, bsdf_pdf);
                        l += beta * Vec3A::from(f) * le * (wi.z * w / a.pdf);
                    }
                }
            }
        }
        // One environment direction, MIS against the BSDF.
        if let Some(e) = u_env.and_then(|u| ctx.environment.sample(u))
            && e.radiance.max_element() > 0.0
            && sp.same_side(e.wi.into())
        {
            let wi = sp.frame.to_local(e.wi.into());
            let f = bsdf.eval(wo, wi);
            if f.max_element() > 0.0 {
                rays += 1;
                if !ctx.scene.occluded(origin, e.wi, f32::INFINITY) {
                    let w = power_heuristic(e.pdf, bsdf.pdf(wo, wi));
                    l += beta * Vec3A::from(f) * Vec3A::from(e.radiance) * (wi.z * w / e.pdf);
                }
            }
        }

        // BSDF sampling of the next direction.
        let Some((s, wi)) = continuation else {
            break;
        };
        if !sp.same_side(wi) {
            break;
        }
        beta *= Vec3A::from(s.f) * (s.wi.z / s.pdf);
        if beta.max_element() <= 0.0 {
            break;
        }
        bounce += 1;
        if bounce > RR_START_BOUNCE {
            let q = beta.max_element().min(RR_MAX_CONTINUE);
            if sampler.next_1d() >= q {
                break;
            }
            beta /= q;
        }
        prev = Some((sp.p.into(), s.pdf));
        ray = &next;
    }
    counters.rays += rays;
    result.radiance = l;
    result
}

/// The radiance the sampled emitter point `a` sends to the ray origin `o`, or
/// `None` when something blocks the segment.
///
/// An untextured emitter emits `a.radiance` everywhere: a shadow (any-hit) ray
/// up to `d·(1 − SHADOW_EPS)` decides. A textured one varies over the triangle,
/// so light sampling must see what BSDF sampling sees at that point
/// (`Scene::emission` at the hit, emissive texture at its uv): a closest-hit
/// ray up to `d·(1 + SHADOW_EPS)` finds the emitter (or an occluder in front of
/// it) and the emission is read at its hit. A hit closer than `d·(1 − SHADOW_EPS)`
/// is an occluder; a ray that misses the emitter (only possible within f32
/// rounding of its edge, where the neighbour triangle is hit instead) counts
/// the neighbour's emission, whatever it is.
fn visible_emission(ctx: &SceneContext, o: Vec3, a: &AreaSample) -> Option<Vec3A> {
    if !a.textured {
        return (!ctx
            .scene
            .occluded(o, a.wi.into(), a.distance * (1.0 - SHADOW_EPS)))
        .then_some(a.radiance);
    }
    let ray = Ray::new(Vec3A::from(o), a.wi, 0.0, a.distance * (1.0 + SHADOW_EPS));
    let hit = ctx.scene.intersect(&ray)?;
    if hit.t < a.distance * (1.0 - SHADOW_EPS) {
        return None;
    }
    Some(ctx.scene.emission(&hit).into())
}
