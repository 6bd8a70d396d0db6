//! Cross-crate tests with known answers: `bvh-scene` + `brdf` + `render` on the
//! project's scenes (`scenes/README.md` states every answer and its geometric
//! error bound). One test binary, one module per area (ripgrep's layout).
//!
//! # Tolerances
//! A Monte-Carlo quantity `Q̂` (a pixel or a region mean) is tested as
//! `|Q̂ − Q| ≤ b + Z·σ̂`, where `b` is the scene's deterministic error bound from
//! `scenes/README.md` (tessellation), and `σ̂` is the standard error estimated
//! from the samples themselves: the renderer's `variance` layer holds per pixel
//! `s²/n` (the squared standard error of the pixel mean); pixels are independent
//! (each has its own hashed random numbers), so a mean over `P` pixels has
//! `σ̂ = sqrt(Σ varᵢ)/P`. `Z = 5`: for a normal error a 5σ excursion has
//! probability 6·10⁻⁷; the seeds are fixed, so the tests are deterministic anyway.

mod common;
mod contract;
mod determinism;
mod emissive_texture;
mod env_map;
mod exr_io;
mod gltf_build;
mod known_answers;
mod meeting_point;
