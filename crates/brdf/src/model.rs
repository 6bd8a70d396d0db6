//! The BSDF interface.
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
    /// Unit direction towards the light, local frame.
    pub wi: Vec3,
    /// `eval(wo, wi)` (no cosine).
    pub f: Vec3,
    /// `pdf(wo, wi)`, per solid angle, `> 0`.
    pub pdf: f32,
    pub lobe: Lobe,
}

/// A reflectance model in the local frame (see the crate docs for conventions).
pub trait Bsdf {
    fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3;
    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32;
    fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample>;
}
