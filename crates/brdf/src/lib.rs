//! Reflectance models of the lecture (`../shared/LECTURE.md`), their sampling, and a
//! Monte-Carlo integrator for the hemisphere integral. Pure math: glam only, no IO,
//! no threads, no errors (constructors clamp; `debug_assert!` on NaN).
//!
//! # Conventions (pbrt's, stated once)
//! - Every model works in a local shading frame with `z` = the normal ([`Frame`]).
//! - `wo` points to the viewer (`V`), `wi` to the light (`V'`); both unit length.
//! - [`Bsdf::eval`]`(wo, wi)` is the BRDF value `R(P,V,V')` **without** the cosine.
//! - [`Bsdf::pdf`]`(wo, wi)` is per unit solid angle.
//! - [`Bsdf::sample`]`(wo, uc, u)` takes its random numbers as arguments and returns
//!   `Some(BsdfSample)` with `pdf > 0`, `f == eval(wo, wi)`, `pdf == pdf(wo, wi)`.
//! - Nothing is reflected below the horizon (`wo.z <= 0` or `wi.z <= 0` gives 0).
//! - RGB throughout (`Vec3`), scene-linear Rec.709.
//!
//! (Mitsuba 3's `eval` includes the cosine and its `wi` points to the viewer: the
//! reverse of ours.)
//!
//! STUB: the API below is the contract with `render`; add freely, do not rename.

pub mod frame;
pub mod model;
pub mod sampler;

pub use frame::Frame;
pub use model::{Bsdf, BsdfSample, Lobe};
