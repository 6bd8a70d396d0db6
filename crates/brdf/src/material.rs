//! The closed set of models `render` uses, dispatched by `match`, and the two-lobe
//! mixture (diffuse + glossy) that is the lecture's material read physically.
use crate::lambert::Lambert;
use crate::model::{Bsdf, BsdfSample, luminance};
use crate::phong::{BlinnPhong, PhongMirror};
use glam::{Vec2, Vec3};

/// The glossy lobe of a [`Mix`]: one of the two forms of the lecture's `Km · cosˢ α`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Glossy {
    Mirror(PhongMirror),
    HalfVector(BlinnPhong),
}

impl Bsdf for Glossy {
    fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        match self {
            Glossy::Mirror(m) => m.eval(wo, wi),
            Glossy::HalfVector(m) => m.eval(wo, wi),
        }
    }
    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match self {
            Glossy::Mirror(m) => m.pdf(wo, wi),
            Glossy::HalfVector(m) => m.pdf(wo, wi),
        }
    }
    fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        match self {
            Glossy::Mirror(m) => m.sample(wo, uc, u),
            Glossy::HalfVector(m) => m.sample(wo, uc, u),
        }
    }
    fn albedo_hint(&self) -> Vec3 {
        match self {
            Glossy::Mirror(m) => m.albedo_hint(),
            Glossy::HalfVector(m) => m.albedo_hint(),
        }
    }
}

/// `f = f_diffuse + f_glossy` (Mitsuba 0.6 `phong`: `ρd/π + ρs·(n+2)/(2π)·cosⁿα`).
///
/// Sampling picks the diffuse lobe with probability
/// `p_d = Y(ρ) / (Y(ρ) + Y(Km))` (`Y` = luminance of the lobe's albedo,
/// [`luminance`]) using `uc`, then samples that lobe with `u`; the returned pdf is the
/// combined one-sample-MIS density `p_d · pdf_d + (1 − p_d) · pdf_g`, and `f` the whole
/// sum, so the contract holds whichever lobe drew the direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mix {
    pub diffuse: Lambert,
    pub glossy: Glossy,
    /// Probability of picking the diffuse lobe; 0 and 1 included.
    p_diffuse: f32,
    /// Both lobes black: nothing to sample.
    black: bool,
}

impl Mix {
    pub fn new(diffuse: Lambert, glossy: Glossy) -> Mix {
        let (yd, yg) = (
            luminance(diffuse.albedo_hint()),
            luminance(glossy.albedo_hint()),
        );
        let total = yd + yg;
        let black = total <= 0.0;
        Mix {
            diffuse,
            glossy,
            p_diffuse: if black { 0.5 } else { yd / total },
            black,
        }
    }

    /// Probability that `sample` uses the diffuse lobe.
    pub fn diffuse_probability(&self) -> f32 {
        self.p_diffuse
    }
}

impl Bsdf for Mix {
    fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        self.diffuse.eval(wo, wi) + self.glossy.eval(wo, wi)
    }

    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if self.black {
            return 0.0;
        }
        let p = self.p_diffuse;
        // Skip a lobe that is never picked: its pdf times 0 is 0 anyway.
        let pd = if p > 0.0 {
            p * self.diffuse.pdf(wo, wi)
        } else {
            0.0
        };
        let pg = if p < 1.0 {
            (1.0 - p) * self.glossy.pdf(wo, wi)
        } else {
            0.0
        };
        pd + pg
    }

    fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        if self.black {
            return None;
        }
        let picked = if uc < self.p_diffuse {
            self.diffuse.sample(wo, uc, u)
        } else {
            self.glossy.sample(wo, uc, u)
        }?;
        let pdf = self.pdf(wo, picked.wi);
        (pdf > 0.0).then(|| BsdfSample {
            wi: picked.wi,
            f: self.eval(wo, picked.wi),
            pdf,
            lobe: picked.lobe,
        })
    }

    fn albedo_hint(&self) -> Vec3 {
        self.diffuse.albedo_hint() + self.glossy.albedo_hint()
    }
}

/// Every model `render` can put on a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Material {
    Lambert(Lambert),
    PhongMirror(PhongMirror),
    BlinnPhong(BlinnPhong),
    /// Diffuse + glossy, e.g. [`crate::LectureMaterial::physical`].
    Mix(Mix),
}

impl Bsdf for Material {
    #[inline]
    fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        match self {
            Material::Lambert(m) => m.eval(wo, wi),
            Material::PhongMirror(m) => m.eval(wo, wi),
            Material::BlinnPhong(m) => m.eval(wo, wi),
            Material::Mix(m) => m.eval(wo, wi),
        }
    }
    #[inline]
    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match self {
            Material::Lambert(m) => m.pdf(wo, wi),
            Material::PhongMirror(m) => m.pdf(wo, wi),
            Material::BlinnPhong(m) => m.pdf(wo, wi),
            Material::Mix(m) => m.pdf(wo, wi),
        }
    }
    #[inline]
    fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        match self {
            Material::Lambert(m) => m.sample(wo, uc, u),
            Material::PhongMirror(m) => m.sample(wo, uc, u),
            Material::BlinnPhong(m) => m.sample(wo, uc, u),
            Material::Mix(m) => m.sample(wo, uc, u),
        }
    }
    #[inline]
    fn eval_pdf(&self, wo: Vec3, wi: Vec3) -> (Vec3, f32) {
        match self {
            Material::Lambert(m) => m.eval_pdf(wo, wi),
            Material::PhongMirror(m) => m.eval_pdf(wo, wi),
            Material::BlinnPhong(m) => m.eval_pdf(wo, wi),
            Material::Mix(m) => m.eval_pdf(wo, wi),
        }
    }
    fn albedo_hint(&self) -> Vec3 {
        match self {
            Material::Lambert(m) => m.albedo_hint(),
            Material::PhongMirror(m) => m.albedo_hint(),
            Material::BlinnPhong(m) => m.albedo_hint(),
            Material::Mix(m) => m.albedo_hint(),
        }
    }
}

impl From<Lambert> for Material {
    fn from(m: Lambert) -> Material {
        Material::Lambert(m)
    }
}
impl From<PhongMirror> for Material {
    fn from(m: PhongMirror) -> Material {
        Material::PhongMirror(m)
    }
}
impl From<BlinnPhong> for Material {
    fn from(m: BlinnPhong) -> Material {
        Material::BlinnPhong(m)
    }
}
impl From<Mix> for Material {
    fn from(m: Mix) -> Material {
        Material::Mix(m)
    }
}
