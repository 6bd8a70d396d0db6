//! Reflectance models of the lecture (`../shared/LECTURE.md`), their sampling, and a
//! Monte-Carlo integrator for the hemisphere integral. Pure math: glam only, no IO,
//! no threads, no errors (constructors clamp; `debug_assert!` on NaN).
//!
//! # Conventions (pbrt's, stated once)
//! - Every model works in a local shading frame with `z` = the normal ([`Frame`]).
//! - `wo` points to the viewer (the lecture's `V`), `wi` to the light (`V'`); both unit.
//! - [`Bsdf::eval`]`(wo, wi)` is the BRDF value `R(P,V,V')` **without** the cosine.
//! - [`Bsdf::pdf`]`(wo, wi)` is per unit solid angle.
//! - [`Bsdf::sample`]`(wo, uc, u)` takes its random numbers as arguments and returns
//!   `Some(BsdfSample)` with `pdf > 0`, `f == eval(wo, wi)`, `pdf == pdf(wo, wi)`.
//! - Nothing is reflected below the horizon (`wo.z <= 0` or `wi.z <= 0` gives 0).
//! - RGB throughout (`Vec3`), scene-linear Rec.709; angles in radians.
//!
//! (Mitsuba 3's `eval` includes the cosine and its `wi` points to the viewer: the
//! reverse of ours.)
//!
//! # Models
//! [`Lambert`] `ρ/π`; [`PhongMirror`] `Km·(s+2)/(2π)·cosˢα_r`; [`BlinnPhong`]
//! `Km·c(s)·cosˢθ_h` with [`BlinnNorm::Exact`] (Giesen 2009) or [`BlinnNorm::Approx`]
//! `(s+8)/(8π)`; [`Mix`] of a diffuse and a glossy lobe sampled by lobe luminance;
//! [`Material`], the closed enum `render` stores; [`LectureMaterial`].
//!
//! # Classic and physical readings of the lecture's material
//! The lecture's discrete model (LECTURE.md, "Phong with distance") computes per point light
//!
//! ```text
//! I_i / (D_i² + k) · [Kd·cos θ' + Km·cosˢ α]            (classic_bracket)
//! ```
//!
//! The integral form with a point light (a delta of intensity `I_i` at distance `D_i`)
//! collapses to `f(wo, wi) · cos θ' · I_i / D_i²`. With the physical reading
//! `f = ρ/π + Km'·c(s)·cosˢ α` ([`LectureMaterial::physical`]) that is
//!
//! ```text
//! I_i / D_i² · [(ρ/π)·cos θ' + Km'·c(s)·cosˢ α·cos θ']  (classic_bracket_normalized
//!                                                         = point_light_response)
//! ```
//!
//! so the two agree term by term exactly when
//! 1. `k = 0`;
//! 2. **diffuse**: `Kd_classic = ρ/π` — the factor π: a classic `Kd` of 1 reflects π
//!    times the energy a white Lambert surface can; the physical reading takes `ρ = Kd`
//!    and divides by π;
//! 3. **specular**: `Km_classic · cosˢ α = Km'·c(s)·cosˢ α·cos θ'` — the normalization
//!    `c(s)` (`(s+2)/(2π)` mirror form, Giesen's `(s+2)(s+4)/(8π(2^(−s/2)+s))`
//!    half-vector form) makes the lobe's albedo at normal incidence `Km'`; and the
//!    classic specular term has **no** `cos θ'` (Phong 1975) while the BRDF form does;
//! 4. **energy**: the physical reading scales `Kd, Km` so that `Kd' + Km' ≤ 1` per channel
//!    ([`EnergyClamp`] reports it); the classic one does not (LECTURE.md, "Energy
//!    bookkeeping").
//!
//! The ambient term `Ia·Ka` is kept as is in both readings: it is the integral form's
//! answer for an unoccluded uniform environment of radiance `Ia` over a Lambert surface
//! with `ρ = Ka`.
//!
//! # Sampling and integration
//! [`warp`] (with [`Distribution1D`], [`Distribution2D`]), [`sampler`] ([`PcgSampler`],
//! [`SobolSampler`]), [`hemisphere`] (the estimator with [`Strategy`]) and
//! [`quadrature`] (its deterministic oracle).

pub mod distribution;
pub mod frame;
pub mod hemisphere;
pub mod lambert;
pub mod lecture;
pub mod material;
pub mod model;
pub mod phong;
pub mod quadrature;
pub mod sampler;
pub mod warp;

pub use distribution::{Distribution1D, Distribution2D};
pub use frame::Frame;
pub use hemisphere::{
    DirectionDistribution, DirectionSample, Estimate, Heuristic, Integrand, Strategy, UniformCone,
};
pub use lambert::Lambert;
pub use lecture::{EnergyClamp, LectureMaterial, PhysicalLecture};
pub use material::{Glossy, Material, Mix};
pub use model::{Bsdf, BsdfSample, Lobe, luminance};
pub use phong::{BlinnNorm, BlinnPhong, LobeForm, PhongMirror};
pub use sampler::{PcgSampler, Sampler, SobolSampler};
