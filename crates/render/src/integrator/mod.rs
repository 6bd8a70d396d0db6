//! The estimators of a pixel sample's radiance, dispatched by `match` over a
//! closed enum (no trait objects).
//!
//! Ray epsilons: secondary rays start at [`bvh_scene::offset_ray_origin`] (a
//! scale-aware offset along the geometric normal, Wächter & Binder 2019), so
//! they need no `tmin`; shadow rays toward a point at distance `d` test
//! `(0, d·(1 − SHADOW_EPS))` so that the light's own surface (an emissive
//! triangle) is not counted as its occluder.

mod albedo;
mod discrete;
mod hemisphere;
mod path;
mod shading;

use bvh_scene::{Hit, Ray, Scene};
use glam::{Vec3, Vec3A};

use crate::environment::Environment;
use crate::lights::LightSet;
use crate::material::MaterialTable;
use crate::sampler::SkipSampler;
use crate::settings::{IntegratorKind, Strategy};

/// Relative shortening of shadow rays toward sampled points on emitters: the
/// segment ends `d·1e-4` before the light, far above the offset origin's error
/// (~`1e-6` relative, Wächter & Binder) and far below any geometry's gap.
pub(crate) const SHADOW_EPS: f32 = 1.0e-4;

/// What one camera sample contributes to the film.
///
/// The vectors in `Vec3A` lanes, so that writing them here and reading them
/// in [`crate::renderer::PixelAccumulator::add`] take one store and one load
/// each, not a pair and a single lane (the same values): −11.5 instructions a
/// sample (callgrind, Cornell box `path`, 128², 16 spp).
#[derive(Clone, Copy, Debug)]
pub(crate) struct SampleResult {
    pub radiance: Vec3A,
    /// 1 when the camera ray hit geometry, 0 when it saw the environment.
    pub alpha: f32,
    pub albedo: Vec3A,
    pub normal: Vec3A,
    /// Camera distance of the first hit; `+∞` for none. The accumulator takes
    /// only finite ones (what `Option::filter(is_finite)` kept), without a
    /// discriminant to store and test: −5.6 instructions a sample (callgrind,
    /// Cornell box `path`, 128², 16 spp).
    pub depth: f32,
}

impl SampleResult {
    pub fn miss(radiance: Vec3) -> SampleResult {
        SampleResult {
            radiance: radiance.into(),
            alpha: 0.0,
            albedo: Vec3A::ZERO,
            normal: Vec3A::ZERO,
            depth: f32::INFINITY,
        }
    }
}

pub(crate) fn first_hit_aovs(radiance: Vec3, hit: &Hit, albedo: Vec3A) -> SampleResult {
    SampleResult {
        radiance: radiance.into(),
        alpha: 1.0,
        albedo,
        normal: hit.shading_normal,
        depth: hit.t,
    }
}

/// Per-thread counters.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Counters {
    pub rays: u64,
}

/// Path length limits in Mitsuba's counting: `max_depth` segments, 1 = only what
/// the camera ray sees emitting, 2 = direct lighting.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Depth {
    Unbounded,
    Segments(u32),
}

impl Depth {
    /// `true` when a path of `segments` segments may still be extended.
    pub fn allows(self, segments: u32) -> bool {
        match self {
            Depth::Unbounded => true,
            Depth::Segments(m) => segments <= m,
        }
    }
}

/// Shadow rays in the `discrete` integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Shadows {
    On,
    Off,
}

/// Everything the estimators read; shared by all threads.
pub(crate) struct SceneContext<'a> {
    pub scene: &'a Scene,
    pub lights: LightSet,
    /// The scene's materials converted once ([`MaterialTable`]).
    pub materials: MaterialTable,
    pub environment: Environment,
    /// `Ia` of the discrete model.
    pub ambient: Vec3,
    /// `k` of `1/(D² + k)`.
    pub attenuation_k: f32,
    pub shadows: Shadows,
}

/// The integrator chosen by [`IntegratorKind`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Integrator {
    Albedo,
    Discrete,
    Direct,
    Hemisphere(Strategy),
    Path(Depth),
}

impl Integrator {
    pub fn new(kind: IntegratorKind, strategy: Strategy, max_depth: Option<u32>) -> Integrator {
        match kind {
            IntegratorKind::Albedo => Integrator::Albedo,
            IntegratorKind::Discrete => Integrator::Discrete,
            IntegratorKind::Direct => Integrator::Direct,
            IntegratorKind::Hemisphere => Integrator::Hemisphere(strategy),
            IntegratorKind::Path => Integrator::Path(match max_depth {
                None => Depth::Unbounded,
                Some(d) => Depth::Segments(d),
            }),
        }
    }

    pub fn li<S: SkipSampler>(
        &self,
        ctx: &SceneContext,
        ray: &Ray,
        sampler: &mut S,
        counters: &mut Counters,
    ) -> SampleResult {
        // `direct` is `path` of depth 2: one call site for both.
        let depth = match *self {
            Integrator::Albedo => return albedo::li(ctx, ray, counters),
            Integrator::Discrete => return discrete::li(ctx, ray, counters),
            Integrator::Hemisphere(strategy) => {
                return hemisphere::li(ctx, ray, sampler, counters, strategy);
            }
            Integrator::Direct => Depth::Segments(2),
            Integrator::Path(depth) => depth,
        };
        path::li(ctx, ray, sampler, counters, depth)
    }
}

/// A ray from `p` (offset off the surface with geometric normal `ng`) along unit `d`.
pub(crate) fn spawn_ray(p: Vec3, ng: Vec3, d: Vec3) -> Ray {
    let n = if ng.dot(d) >= 0.0 { ng } else { -ng };
    let o = bvh_scene::offset_ray_origin(p, n);
    unbounded_ray(Vec3A::from(o), Vec3A::from(d))
}

/// `Ray::new(o, d, 0, ∞)`, bit for bit, with the inverse direction computed in
/// lanes ([`bvh_scene::finite_ray`]; `d` is finite on every path).
#[inline(always)]
pub(crate) fn unbounded_ray(o: Vec3A, d: Vec3A) -> Ray {
    bvh_scene::finite_ray(o, d, 0.0, f32::INFINITY)
}

/// The offset origin for a ray leaving `p` along `d`.
pub(crate) fn offset_origin(p: Vec3, ng: Vec3, d: Vec3) -> Vec3 {
    let n = if ng.dot(d) >= 0.0 { ng } else { -ng };
    bvh_scene::offset_ray_origin(p, n)
}

/// Power heuristic with β = 2 (Veach 1997, eq. 9.13): `w = p_a² / (p_a² + p_b²)`.
pub(crate) fn power_heuristic(pa: f32, pb: f32) -> f32 {
    let a = pa * pa;
    let b = pb * pb;
    if a == 0.0 {
        0.0
    } else if !(a + b).is_finite() {
        // pa is infinite (or both huge): the other strategy's weight vanishes.
        if a.is_finite() { 0.0 } else { 1.0 }
    } else {
        a / (a + b)
    }
}
