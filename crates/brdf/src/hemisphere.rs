//! Monte-Carlo estimate of the lecture's integral form (LECTURE.md, "The integral form")
//! `L(wo) = ∫_Ω f(wo, wi) · Lᵢ(wi) · cos θᵢ dωᵢ` for a given incident radiance `Lᵢ`
//! (local frame), by a selectable sampling strategy; and its quadrature oracle.
use crate::frame::Frame;
use crate::model::Bsdf;
use crate::quadrature;
use crate::sampler::Sampler;
use crate::warp;
use glam::{DVec3, UVec2, Vec2, Vec3};

/// A direction drawn by a [`DirectionDistribution`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionSample {
    /// Unit direction (local frame).
    pub wi: Vec3,
    /// Density per solid angle, `> 0`.
    pub pdf: f32,
}

/// A caller-supplied distribution of incident directions, e.g. the solid angle of a
/// light: the "light" strategy samples it. `sample` returns `None` (counted as a zero
/// contribution) or a direction with `pdf(wi) == sample.pdf > 0`.
pub trait DirectionDistribution {
    fn sample(&self, u: Vec2) -> Option<DirectionSample>;
    fn pdf(&self, wi: Vec3) -> f32;
}

/// Uniform directions in a cone: the solid angle subtended by a sphere of angular
/// radius `δ` seen from outside (pbrt-v4 §6.2.4, `Sphere::Sample(ctx)`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UniformCone {
    frame: Frame,
    cos_max: f32,
}

impl UniformCone {
    /// Cone about the unit `axis` with half-angle `half_angle` (clamped to `[0, π]`).
    pub fn new(axis: Vec3, half_angle: f32) -> UniformCone {
        let a = half_angle.clamp(0.0, std::f32::consts::PI);
        UniformCone {
            frame: Frame::from_normal(axis),
            cos_max: a.cos(),
        }
    }
    pub fn cos_max(&self) -> f32 {
        self.cos_max
    }
}

impl DirectionDistribution for UniformCone {
    fn sample(&self, u: Vec2) -> Option<DirectionSample> {
        let local = warp::sample_uniform_cone(self.cos_max, u);
        let wi = self.frame.to_world(local);
        let pdf = self.pdf(wi);
        // A direction that rounds to just outside the cone has pdf 0: drop it.
        (pdf > 0.0).then_some(DirectionSample { wi, pdf })
    }
    fn pdf(&self, wi: Vec3) -> f32 {
        warp::uniform_cone_pdf(wi.dot(self.frame.n), self.cos_max)
    }
}

/// MIS weighting heuristic (Veach & Guibas 1995, "Optimally combining sampling
/// techniques for Monte Carlo rendering", §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Heuristic {
    /// `w_a = p_a / (p_a + p_b)`.
    Balance,
    /// `w_a = p_a² / (p_a² + p_b²)` (exponent β = 2).
    Power,
}

impl Heuristic {
    /// Weight of the technique with density `pa` against `pb`, for one sample each.
    pub fn weight(self, pa: f32, pb: f32) -> f64 {
        let (a, b) = (f64::from(pa), f64::from(pb));
        let (a, b) = match self {
            Heuristic::Balance => (a, b),
            Heuristic::Power => (a * a, b * b),
        };
        if a + b > 0.0 { a / (a + b) } else { 0.0 }
    }
}

/// How directions are drawn.
#[derive(Clone, Copy)]
pub enum Strategy<'a> {
    /// Uniform over the hemisphere, `p = 1/(2π)`.
    Uniform,
    /// Cosine-weighted, `p = cos θ / π`.
    Cosine,
    /// The model's own [`Bsdf::sample`].
    Bsdf,
    /// The caller's distribution only; unbiased if it covers the support of `f·Lᵢ·cos`.
    Light(&'a dyn DirectionDistribution),
    /// One BSDF sample and one light sample per estimator sample, combined with `heuristic`
    /// (Veach & Guibas 1995, multi-sample model with n₁ = n₂ = 1).
    Mis {
        light: &'a dyn DirectionDistribution,
        heuristic: Heuristic,
    },
}

/// A Monte-Carlo estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub mean: Vec3,
    /// `sqrt(s² / n)` with the unbiased sample variance `s²` (∞ for `n < 2`).
    pub std_error: Vec3,
    pub samples: u64,
}

impl Estimate {
    /// Sample variance of one estimator sample, `s² = n · std_error²`.
    pub fn variance(&self) -> Vec3 {
        self.std_error * self.std_error * self.samples as f32
    }
}

/// The integrand `f(wo, ·) · Lᵢ(·) · cos θ` of one shading point.
pub struct Integrand<'a, B: Bsdf + ?Sized, L: Fn(Vec3) -> Vec3> {
    pub bsdf: &'a B,
    /// Towards the viewer, local frame, `wo.z > 0` for anything non-zero.
    pub wo: Vec3,
    /// Incident radiance `Lᵢ(wi)` from direction `wi` (local frame).
    pub incident: L,
}

impl<'a, B: Bsdf + ?Sized, L: Fn(Vec3) -> Vec3> Integrand<'a, B, L> {
    pub fn new(bsdf: &'a B, wo: Vec3, incident: L) -> Self {
        Integrand { bsdf, wo, incident }
    }

    /// `f(wo, wi) · Lᵢ(wi) · cos θᵢ`, 0 below the horizon.
    pub fn value(&self, wi: Vec3) -> Vec3 {
        if wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        self.bsdf.eval(self.wo, wi) * (self.incident)(wi) * wi.z
    }

    /// One sample of the estimator with `strategy`, drawing from `sampler` (which must
    /// already be started on the wanted pixel sample).
    pub fn sample_once<S: Sampler + ?Sized>(
        &self,
        strategy: Strategy<'_>,
        sampler: &mut S,
    ) -> DVec3 {
        let weighted = |v: Vec3, pdf: f32, w: f64| -> DVec3 {
            if pdf > 0.0 {
                v.as_dvec3() * (w / f64::from(pdf))
            } else {
                DVec3::ZERO
            }
        };
        match strategy {
            Strategy::Uniform => {
                let wi = warp::sample_uniform_hemisphere(sampler.next_2d());
                weighted(self.value(wi), warp::uniform_hemisphere_pdf(), 1.0)
            }
            Strategy::Cosine => {
                let wi = warp::sample_cosine_hemisphere(sampler.next_2d());
                weighted(self.value(wi), warp::cosine_hemisphere_pdf(wi.z), 1.0)
            }
            Strategy::Bsdf => {
                let uc = sampler.next_1d();
                let u = sampler.next_2d();
                match self.bsdf.sample(self.wo, uc, u) {
                    Some(s) => weighted(s.f * (self.incident)(s.wi) * s.wi.z, s.pdf, 1.0),
                    None => DVec3::ZERO,
                }
            }
            Strategy::Light(light) => match light.sample(sampler.next_2d()) {
                Some(s) => weighted(self.value(s.wi), s.pdf, 1.0),
                None => DVec3::ZERO,
            },
            Strategy::Mis { light, heuristic } => {
                let uc = sampler.next_1d();
                let u = sampler.next_2d();
                let ul = sampler.next_2d();
                let from_bsdf = match self.bsdf.sample(self.wo, uc, u) {
                    Some(s) => {
                        let w = heuristic.weight(s.pdf, light.pdf(s.wi));
                        weighted(s.f * (self.incident)(s.wi) * s.wi.z, s.pdf, w)
                    }
                    None => DVec3::ZERO,
                };
                let from_light = match light.sample(ul) {
                    Some(s) => {
                        let w = heuristic.weight(s.pdf, self.bsdf.pdf(self.wo, s.wi));
                        weighted(self.value(s.wi), s.pdf, w)
                    }
                    None => DVec3::ZERO,
                };
                from_bsdf + from_light
            }
        }
    }

    /// `samples` estimator samples, sample `i` drawn as pixel sample `i` of `pixel`.
    pub fn estimate<S: Sampler + ?Sized>(
        &self,
        strategy: Strategy<'_>,
        sampler: &mut S,
        pixel: UVec2,
        samples: u32,
    ) -> Estimate {
        // Welford's running mean and sum of squared deviations, in f64.
        let (mut mean, mut m2) = (DVec3::ZERO, DVec3::ZERO);
        for i in 0..samples {
            sampler.start_pixel_sample(pixel, i);
            let x = self.sample_once(strategy, sampler);
            let delta = x - mean;
            mean += delta / f64::from(i + 1);
            m2 += delta * (x - mean);
        }
        let n = f64::from(samples);
        let std_error = if samples >= 2 {
            (m2 / ((n - 1.0) * n)).map(f64::sqrt).as_vec3()
        } else {
            Vec3::INFINITY
        };
        Estimate {
            mean: mean.as_vec3(),
            std_error,
            samples: u64::from(samples),
        }
    }

    /// Deterministic oracle: [`quadrature::integrate_band`] of the integrand over
    /// `θ ∈ [theta_min, theta_max]`.
    pub fn quadrature_band(
        &self,
        theta_min: f64,
        theta_max: f64,
        n_theta: usize,
        n_phi: usize,
    ) -> DVec3 {
        quadrature::integrate_band(theta_min, theta_max, n_theta, n_phi, |w| self.value(w))
    }

    /// Deterministic oracle over the whole hemisphere.
    pub fn quadrature(&self, n_theta: usize, n_phi: usize) -> DVec3 {
        self.quadrature_band(0.0, std::f64::consts::FRAC_PI_2, n_theta, n_phi)
    }
}
