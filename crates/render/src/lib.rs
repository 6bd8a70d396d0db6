//! `render`: camera, film, integrators and EXR/PNG output for `bvh-scene` scenes.
//!
//! The lecture's discrete lighting model ([`IntegratorKind::Discrete`]) and the
//! integral form estimated by Monte Carlo ([`IntegratorKind::Direct`],
//! [`IntegratorKind::Hemisphere`], [`IntegratorKind::Path`]) render the same
//! scene with the same camera; [`compare()`] puts them side by side with their
//! difference. Pixel values are scene-linear Rec.709 radiance (W·sr⁻¹·m⁻²).
//!
//! Entry points: [`render()`], [`compare()`], [`write_exr`], [`read_exr`],
//! [`write_png_preview`], [`diff_films`]. Renders are deterministic per
//! (seed, pixel, sample index): bit-identical for any thread count and crop split.

pub mod bench_suite;
pub mod camera;
pub mod compare;
pub mod converge;
pub mod environment;
pub mod film;
mod integrator;
pub mod lights;
pub mod material;
pub mod metrics;
pub mod output;
pub mod plot;
pub mod renderer;
mod sampler;
pub mod settings;

pub use compare::{CompareOutput, compare};
pub use converge::{
    ConvergeConfig, ConvergeError, ConvergeReport, KnownScene, Mask, Method, Reference,
    run_convergence,
};
pub use environment::{Environment, EnvironmentError};
pub use film::{Film, Layer, PixelRect};
pub use metrics::{LayerMetrics, MetricsError, diff_films};
pub use output::{
    Compression, ExrMetadata, OutputError, ToneMap, read_exr, read_exr_attributes, write_exr,
    write_png_preview,
};
pub use renderer::{
    ProbeOutput, RenderControl, RenderError, RenderOutput, RenderStats, RenderStatus, probe_ray,
    render,
};
pub use settings::{
    CropWindow, EnvironmentSpec, IntegratorKind, PixelFilter, RenderSettings, SamplerKind,
    SettingsError, Strategy,
};
