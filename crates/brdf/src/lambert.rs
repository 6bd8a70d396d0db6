//! Lambert, ideal diffuse reflection (LECTURE.md, "Lambert").
use crate::model::{Bsdf, BsdfSample, Lobe, non_negative, same_upper_hemisphere};
use crate::warp;
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

/// `R(P,V,V') = ρ/π`, `0 ≤ ρ` (the albedo; `ρ ≤ 1` for energy conservation, not enforced
/// here so that a caller can build a furnace test with any `ρ`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lambert {
    pub rho: Vec3,
}

impl Lambert {
    /// `rho` is clamped to `≥ 0`.
    pub fn new(rho: Vec3) -> Lambert {
        Lambert {
            rho: non_negative(rho),
        }
    }
}

impl Bsdf for Lambert {
    #[inline]
    fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        // LECTURE.md "Lambert": R = ρ/π.
        if same_upper_hemisphere(wo, wi) {
            self.rho * FRAC_1_PI
        } else {
            Vec3::ZERO
        }
    }

    #[inline]
    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if same_upper_hemisphere(wo, wi) {
            warp::cosine_hemisphere_pdf(wi.z)
        } else {
            0.0
        }
    }

    #[inline]
    fn sample(&self, wo: Vec3, _uc: f32, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = warp::sample_cosine_hemisphere(u);
        let pdf = self.pdf(wo, wi);
        // pdf == 0 exactly on the horizon (wi.z == 0): no usable direction there.
        (pdf > 0.0).then(|| BsdfSample {
            wi,
            f: self.eval(wo, wi),
            pdf,
            lobe: Lobe::Diffuse,
        })
    }

    #[inline]
    fn eval_pdf(&self, wo: Vec3, wi: Vec3) -> (Vec3, f32) {
        // One hemisphere test for both.
        if same_upper_hemisphere(wo, wi) {
            (self.rho * FRAC_1_PI, warp::cosine_hemisphere_pdf(wi.z))
        } else {
            (Vec3::ZERO, 0.0)
        }
    }

    fn albedo_hint(&self) -> Vec3 {
        self.rho
    }
}
