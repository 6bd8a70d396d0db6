//! The lecture's specular lobe `Km · cosˢ α` (LECTURE.md, "Phong, the standard model"),
//! energy-normalized, in its two forms: the mirror form (`α` between `wi` and the
//! mirror direction of `wo`) and the half-vector form (`α = acos<H,N>`, Blinn).
use crate::model::{Bsdf, BsdfSample, Lobe, nn, non_negative, same_upper_hemisphere};
use crate::warp;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// Which angle `α` the lobe `cosˢ α` is measured with (LECTURE.md, note under
/// "Phong, the standard model": both are wanted, named apart).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LobeForm {
    /// `α = acos<H,N>`, `H = normalize(V + V')`: the lecture's formula (Blinn 1977).
    HalfVector,
    /// `α` = angle between `V'` and the mirror direction of `V` (Phong 1975).
    Mirror,
}

/// Mirror direction of `wo` about the local normal `z`: `(−x, −y, z)`.
pub fn reflect_local(wo: Vec3) -> Vec3 {
    Vec3::new(-wo.x, -wo.y, wo.z)
}

/// `cos α` of the lobe, clamped to `≥ 0`, for directions in the upper hemisphere.
/// Symmetric in `wo`, `wi` for both forms: `wi · reflect(wo) = wo · reflect(wi)` and
/// `H` is symmetric — hence both lobes are reciprocal.
pub fn cos_alpha(form: LobeForm, wo: Vec3, wi: Vec3) -> f32 {
    match form {
        LobeForm::Mirror => wi.dot(reflect_local(wo)).max(0.0),
        // wo + wi ≠ 0 for two upper-hemisphere directions, so the half vector exists.
        LobeForm::HalfVector => (wo + wi).normalize_or_zero().z.max(0.0),
    }
}

/// `cosˢ` with `0⁰ = 1` (s = 0 is a constant lobe).
fn pow_s(c: f32, s: f32) -> f32 {
    if s == 0.0 { 1.0 } else { c.powf(s) }
}

/// Normalization of the mirror lobe: `(s+2)/(2π)`, so that the albedo
/// `∫ (s+2)/(2π) cosˢ α cos θ' dω` is exactly 1 at normal incidence (Lafortune &
/// Willems 1994; Mitsuba 0.6 `phong`). Off the normal it is `< 1` (tested on a grid).
pub fn mirror_normalization(s: f32) -> f32 {
    (s + 2.0) / (2.0 * PI)
}

/// Exact normalization of the half-vector lobe (Giesen 2009, "Derivation of Phong and
/// Blinn-Phong BRDF normalization factors"):
/// `(s+2)(s+4) / (8π (2^(−s/2) + s))` — the albedo `∫ c · cosˢ θ_h · cos θ' dω` is
/// exactly 1 at normal incidence (`wo = N`).
pub fn blinn_exact_normalization(s: f64) -> f64 {
    (s + 2.0) * (s + 4.0) / (8.0 * std::f64::consts::PI * ((-s / 2.0).exp2() + s))
}

/// The common approximation `(s+8)/(8π)` (Akenine-Möller et al., Real-Time Rendering
/// 3rd ed., §7.6). It equals the exact factor at `s = 0` and tends to it as `s → ∞`;
/// in between it is *larger* (never smaller) by at most 7.53 % (at s ≈ 8.8; tested), so the
/// normal-incidence albedo is `Km · ratio ∈ [Km, 1.0753 Km]`: it overshoots and is
/// therefore *not* energy conserving for `Km` near 1.
pub fn blinn_approx_normalization(s: f64) -> f64 {
    (s + 8.0) / (8.0 * std::f64::consts::PI)
}

/// Normalized mirror-form Phong lobe (Mitsuba 0.6 `phong`, specular part):
/// `f = Km · (s+2)/(2π) · cosˢ α_r`. Sampled with `cos α_r = u^(1/(s+1))` about the
/// mirror direction; directions that fall below the horizon give `None`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhongMirror {
    pub km: Vec3,
    pub s: f32,
    norm: f32,
}

impl PhongMirror {
    /// `km` and `s` are clamped to `≥ 0` (NaN → 0).
    pub fn new(km: Vec3, s: f32) -> PhongMirror {
        let s = nn(s);
        PhongMirror {
            km: non_negative(km),
            s,
            norm: mirror_normalization(s),
        }
    }
}

impl Bsdf for PhongMirror {
    fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if !same_upper_hemisphere(wo, wi) {
            return Vec3::ZERO;
        }
        let c = wi.dot(reflect_local(wo));
        if c <= 0.0 {
            return Vec3::ZERO;
        }
        // f = Km · (s+2)/(2π) · cosˢ α_r (Mitsuba 0.6 phong).
        self.km * (self.norm * pow_s(c, self.s))
    }

    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if !same_upper_hemisphere(wo, wi) {
            return 0.0;
        }
        warp::phong_lobe_pdf(wi.dot(reflect_local(wo)), self.s)
    }

    fn sample(&self, wo: Vec3, _uc: f32, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = warp::sample_phong_lobe_about(reflect_local(wo), self.s, u);
        let pdf = self.pdf(wo, wi);
        // pdf is 0 below the horizon and where cosˢ underflows: nothing to return there.
        (pdf > 0.0).then(|| BsdfSample {
            wi,
            f: self.eval(wo, wi),
            pdf,
            lobe: Lobe::Glossy,
        })
    }

    fn albedo_hint(&self) -> Vec3 {
        self.km
    }
}

/// Which normalization the half-vector lobe uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlinnNorm {
    /// Giesen 2009: albedo exactly `Km` at normal incidence, `≤ Km` elsewhere (tested).
    Exact,
    /// `(s+8)/(8π)`: cheap, overshoots the exact factor by up to 7.53 % (tested, reported).
    Approx,
}

impl BlinnNorm {
    /// The factor `c(s)` in `f = Km · c(s) · cosˢ θ_h`.
    pub fn factor(self, s: f32) -> f32 {
        let s = f64::from(s);
        (match self {
            BlinnNorm::Exact => blinn_exact_normalization(s),
            BlinnNorm::Approx => blinn_approx_normalization(s),
        }) as f32
    }
}

/// Normalized half-vector (Blinn-Phong) lobe: `f = Km · c(s) · cosˢ θ_h`,
/// `θ_h = acos<H,N>` (the lecture's `α`). Sampled by drawing `H` with
/// `cos θ_h = u^(1/(s+1))` and reflecting `wo` about it; `pdf = p_H / (4 wo·H)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlinnPhong {
    pub km: Vec3,
    pub s: f32,
    pub norm: BlinnNorm,
    factor: f32,
}

impl BlinnPhong {
    /// `km` and `s` are clamped to `≥ 0` (NaN → 0).
    pub fn new(km: Vec3, s: f32, norm: BlinnNorm) -> BlinnPhong {
        let s = nn(s);
        BlinnPhong {
            km: non_negative(km),
            s,
            norm,
            factor: norm.factor(s),
        }
    }
}

impl Bsdf for BlinnPhong {
    fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if !same_upper_hemisphere(wo, wi) {
            return Vec3::ZERO;
        }
        // f = Km · c(s) · cosˢ θ_h, H = normalize(V + V') (LECTURE.md "Vectors").
        let cos_h = cos_alpha(LobeForm::HalfVector, wo, wi);
        self.km * (self.factor * pow_s(cos_h, self.s))
    }

    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if !same_upper_hemisphere(wo, wi) {
            return 0.0;
        }
        warp::blinn_half_vector_pdf(wo, wi, self.s)
    }

    fn sample(&self, wo: Vec3, _uc: f32, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = warp::sample_blinn_half_vector(wo, self.s, u)?;
        let pdf = self.pdf(wo, wi);
        (pdf > 0.0).then(|| BsdfSample {
            wi,
            f: self.eval(wo, wi),
            pdf,
            lobe: Lobe::Glossy,
        })
    }

    fn albedo_hint(&self) -> Vec3 {
        self.km
    }
}
