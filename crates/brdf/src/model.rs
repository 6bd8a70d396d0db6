//! The BSDF interface shared by every model.
use glam::{Vec2, Vec3};

/// Which lobe produced a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lobe {
    Diffuse,
    Glossy,
}

/// A direction drawn by [`Bsdf::sample`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    /// Unit direction towards the light, local frame, `wi.z > 0`.
    pub wi: Vec3,
    /// `eval(wo, wi)` (no cosine), bit-identical to calling `eval`.
    pub f: Vec3,
    /// `pdf(wo, wi)`, per solid angle, `> 0`, bit-identical to calling `pdf`.
    pub pdf: f32,
    /// The lobe that drew `wi` (the value `f`/`pdf` are of the whole model).
    pub lobe: Lobe,
}

/// A reflectance model in the local frame (see the crate docs for conventions).
///
/// Contract (tested for every model in `tests/contract.rs`): if `sample` returns
/// `Some(s)`, then `s.wi.z > 0`, `s.pdf > 0`, `s.f == eval(wo, s.wi)` and
/// `s.pdf == pdf(wo, s.wi)`. `sample` may return `None` (direction below the
/// horizon, `wo.z <= 0`, black material); the probability of `None` is exactly the
/// mass `1 − ∫ pdf dω` that `pdf` does not account for, so `f·cos/pdf` over the
/// returned samples (and 0 for `None`) is an unbiased estimator.
pub trait Bsdf {
    /// BRDF value `R(P, V, V')` (LECTURE.md, "The integral form"), without the cosine.
    fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3;
    /// Density of `sample`'s `wi` per unit solid angle.
    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32;
    /// Draw `wi` from the random numbers `uc` (lobe choice) and `u` (direction), all in `[0, 1)`.
    fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample>;
    /// The model's albedo scale (`ρ` for Lambert, `Km` for a normalized lobe, their sum
    /// for a mixture): the directional albedo at normal incidence for every normalized
    /// model here, an upper bound for `wo` off the normal (tested on a grid).
    fn albedo_hint(&self) -> Vec3;

    /// `(eval(wo, wi), pdf(wo, wi))`, bit-identical to the two calls, for the MIS
    /// weight of a light sample (a closed enum dispatches once for both).
    fn eval_pdf(&self, wo: Vec3, wi: Vec3) -> (Vec3, f32) {
        (self.eval(wo, wi), self.pdf(wo, wi))
    }

    /// What a point light of unit intensity at unit distance contributes:
    /// `f(wo, wi) · cos θ'` (LECTURE.md, "How the two forms meet": the integral collapses
    /// to `R(P,V,V'_i) · I_i · cos θ'_i / D_i²`).
    fn point_light_response(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        self.eval(wo, wi) * wi.z.max(0.0)
    }
}

/// Rec. 709 luminance `Y = 0.2126 R + 0.7152 G + 0.0722 B` (ITU-R BT.709-6, item 3.2),
/// used to pick a lobe of a mixture by its albedo.
pub fn luminance(c: Vec3) -> f32 {
    c.dot(Vec3::new(0.2126, 0.7152, 0.0722))
}

/// Both directions strictly above the horizon: the support of every model here.
pub(crate) fn same_upper_hemisphere(wo: Vec3, wi: Vec3) -> bool {
    wo.z > 0.0 && wi.z > 0.0
}

/// Clamp an RGB coefficient to `[0, ∞)`, mapping NaN to 0 (constructors never fail).
pub(crate) fn non_negative(c: Vec3) -> Vec3 {
    debug_assert!(!c.is_nan(), "NaN coefficient {c}");
    Vec3::new(nn(c.x), nn(c.y), nn(c.z))
}

/// A non-negative finite exponent or weight: NaN and negatives become 0.
pub(crate) fn nn(x: f32) -> f32 {
    if x > 0.0 { x } else { 0.0 }
}
