//! The lecture's material `Ka, Kd, Km, s` (LECTURE.md, "Phong, the standard model") in
//! its two readings. See the crate docs, "Classic and physical readings", for how they
//! relate.
use crate::lambert::Lambert;
use crate::material::{Glossy, Material, Mix};
use crate::model::{nn, non_negative};
use crate::phong::{BlinnNorm, BlinnPhong, LobeForm, PhongMirror, cos_alpha, mirror_normalization};
use glam::Vec3;
use std::f32::consts::FRAC_1_PI;

/// The lecture's coefficients, RGB. Constructors clamp them to `≥ 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LectureMaterial {
    /// Ambient `Ka`: the term `Ia · Ka`.
    pub ka: Vec3,
    /// Diffuse `Kd`.
    pub kd: Vec3,
    /// Specular (mirror-like) `Km`.
    pub km: Vec3,
    /// Shininess exponent `s ≥ 0`.
    pub s: f32,
    /// How `α` is measured.
    pub lobe: LobeForm,
}

/// Whether [`LectureMaterial::physical`] had to scale `Kd + Km` down to 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EnergyClamp {
    /// `Kd + Km ≤ 1` in every channel already; coefficients used as given.
    Unchanged,
    /// Channels with `Kd + Km > 1` were scaled by `factor = 1/(Kd + Km)` (1 elsewhere).
    Scaled { factor: Vec3 },
}

/// The physical reading of a [`LectureMaterial`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicalLecture {
    /// Lambert `ρ = Kd'` + normalized lobe with weight `Km'` (`'` = after clamping).
    pub mix: Mix,
    pub clamp: EnergyClamp,
    /// The ambient coefficient, unchanged: `Ia · Ka` is the unoccluded uniform-
    /// environment answer, `Ka = ρ` for Lambert (LECTURE.md, "How the two forms meet").
    pub ka: Vec3,
}

impl PhysicalLecture {
    pub fn material(&self) -> Material {
        Material::Mix(self.mix)
    }
    pub fn clamped(&self) -> bool {
        matches!(self.clamp, EnergyClamp::Scaled { .. })
    }
}

impl LectureMaterial {
    pub fn new(ka: Vec3, kd: Vec3, km: Vec3, s: f32, lobe: LobeForm) -> LectureMaterial {
        LectureMaterial {
            ka: non_negative(ka),
            kd: non_negative(kd),
            km: non_negative(km),
            s: nn(s),
            lobe,
        }
    }

    /// `Ia · Ka` (LECTURE.md, "Ambient").
    pub fn ambient(&self, ia: Vec3) -> Vec3 {
        ia * self.ka
    }

    /// The lecture's bracket `Kd·cos θ' + Km·cosˢ α` (LECTURE.md, "Phong with
    /// distance"), unnormalized, the cosine included in the diffuse term only, exactly as
    /// written; 0 if `wo` or `wi` is below the horizon. The discrete model multiplies it
    /// by `I_i / (D_i² + k)`.
    pub fn classic_bracket(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        let ca = cos_alpha(self.lobe, wo, wi);
        let lobe = if self.s == 0.0 { 1.0 } else { ca.powf(self.s) };
        // LECTURE.md "Phong, the standard model": Kd·cos θ' + Km·cosˢ α.
        self.kd * wi.z + self.km * if ca > 0.0 { lobe } else { 0.0 }
    }

    /// The bracket with the physical coefficients: `(Kd'/π)·cos θ' + Km'·c(s)·cosˢ α·cos θ'`
    /// where `c(s)` is the lobe's normalization (`(s+2)/(2π)` mirror, Giesen's exact
    /// factor half-vector) and `'` marks the clamped coefficients. Equal (to rounding) to
    /// `self.physical().mix.point_light_response(wo, wi) = f(wo, wi)·cos θ'`: the point
    /// where the discrete and the integral form meet.
    pub fn classic_bracket_normalized(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        let (kd, km, _) = self.clamped_coefficients();
        let ca = cos_alpha(self.lobe, wo, wi);
        let lobe = if ca <= 0.0 {
            0.0
        } else if self.s == 0.0 {
            1.0
        } else {
            ca.powf(self.s)
        };
        kd * FRAC_1_PI * wi.z + km * (self.normalization() * lobe * wi.z)
    }

    /// `c(s)` of the physical lobe.
    pub fn normalization(&self) -> f32 {
        match self.lobe {
            LobeForm::Mirror => mirror_normalization(self.s),
            LobeForm::HalfVector => BlinnNorm::Exact.factor(self.s),
        }
    }

    /// `Kd', Km'` with `Kd' + Km' ≤ 1` per channel (scaled together, keeping their ratio).
    fn clamped_coefficients(&self) -> (Vec3, Vec3, EnergyClamp) {
        let sum = self.kd + self.km;
        let factor = Vec3::select(sum.cmpgt(Vec3::ONE), sum.recip(), Vec3::ONE);
        let clamp = if factor == Vec3::ONE {
            EnergyClamp::Unchanged
        } else {
            EnergyClamp::Scaled { factor }
        };
        (self.kd * factor, self.km * factor, clamp)
    }

    /// Physical reading: Lambert `ρ = Kd'` plus the normalized lobe weighted `Km'`
    /// (mirror form: `(s+2)/(2π)`; half-vector form: Giesen's exact factor), each
    /// normalized lobe has albedo ≤ its weight, so the sum has albedo ≤ `Kd' + Km' ≤ 1`.
    pub fn physical(&self) -> PhysicalLecture {
        let (kd, km, clamp) = self.clamped_coefficients();
        let glossy = match self.lobe {
            LobeForm::Mirror => Glossy::Mirror(PhongMirror::new(km, self.s)),
            LobeForm::HalfVector => {
                Glossy::HalfVector(BlinnPhong::new(km, self.s, BlinnNorm::Exact))
            }
        };
        PhysicalLecture {
            mix: Mix::new(Lambert::new(kd), glossy),
            clamp,
            ka: self.ka,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Bsdf;

    #[test]
    fn normalized_bracket_is_the_point_light_response() {
        let wo = Vec3::new(0.3, 0.1, 0.9).normalize();
        for lobe in [LobeForm::Mirror, LobeForm::HalfVector] {
            let m = LectureMaterial::new(
                Vec3::ZERO,
                Vec3::new(0.5, 0.7, 0.2),
                Vec3::new(0.6, 0.2, 0.1),
                30.0,
                lobe,
            );
            let p = m.physical();
            assert!(p.clamped(), "0.5 + 0.6 > 1 in red");
            for k in 0..50 {
                let wi = Vec3::new(-0.3 + k as f32 * 0.01, -0.1, 0.8).normalize();
                let a = m.classic_bracket_normalized(wo, wi);
                let b = p.mix.point_light_response(wo, wi);
                // 1e-5 relative: the two differ only in the order of f32 operations.
                assert!(
                    (a - b).abs().max_element() <= 1e-5 * b.max_element().max(1e-3),
                    "{lobe:?} {a} vs {b}"
                );
            }
        }
        let ok = LectureMaterial::new(
            Vec3::ZERO,
            Vec3::splat(0.4),
            Vec3::splat(0.6),
            5.0,
            LobeForm::Mirror,
        );
        assert_eq!(ok.physical().clamp, EnergyClamp::Unchanged);
    }

    #[test]
    fn classic_bracket_is_the_lecture_formula() {
        let m = LectureMaterial::new(
            Vec3::ZERO,
            Vec3::splat(0.5),
            Vec3::splat(0.25),
            2.0,
            LobeForm::HalfVector,
        );
        // wo = wi = N: cos θ' = 1, H = N so cos α = 1: bracket = Kd + Km.
        assert_eq!(m.classic_bracket(Vec3::Z, Vec3::Z), Vec3::splat(0.75));
        let wi = Vec3::new(0.6, 0.0, 0.8);
        let h = (Vec3::Z + wi).normalize();
        let expect = 0.5 * 0.8 + 0.25 * h.z * h.z;
        assert!((m.classic_bracket(Vec3::Z, wi).x - expect).abs() < 1e-6);
        assert_eq!(m.classic_bracket(Vec3::Z, -wi), Vec3::ZERO);
    }
}
