//! What to render: plain data, validated once before rendering.

use std::path::PathBuf;
use std::time::Duration;

use bvh_scene::CameraSelector;
use glam::Vec3;

/// Which estimator computes a pixel's radiance.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum IntegratorKind {
    /// The lecture's standard model with distance, over the punctual lights.
    Discrete,
    /// Emitted + one bounce of the reflectance equation, light + BSDF sampling, MIS.
    #[default]
    Direct,
    /// Only hemisphere sampling at the first hit (the lecture's integral literally).
    Hemisphere,
    /// Unbounded path tracing with next-event estimation and MIS.
    Path,
    /// Quick preview: base colour × |cos| to the camera.
    Albedo,
}

impl IntegratorKind {
    pub const ALL: [IntegratorKind; 5] = [
        IntegratorKind::Discrete,
        IntegratorKind::Direct,
        IntegratorKind::Hemisphere,
        IntegratorKind::Path,
        IntegratorKind::Albedo,
    ];

    pub fn name(self) -> &'static str {
        match self {
            IntegratorKind::Discrete => "discrete",
            IntegratorKind::Direct => "direct",
            IntegratorKind::Hemisphere => "hemisphere",
            IntegratorKind::Path => "path",
            IntegratorKind::Albedo => "albedo",
        }
    }
}

/// Direction sampling of the `hemisphere` integrator.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Strategy {
    /// pdf `1/(2π)`.
    Uniform,
    /// pdf `cos θ/π`.
    #[default]
    Cosine,
    /// The BSDF's own sampling routine.
    Brdf,
}

impl Strategy {
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Uniform => "uniform",
            Strategy::Cosine => "cosine",
            Strategy::Brdf => "brdf",
        }
    }
}

/// Which sample generator feeds the estimators.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SamplerKind {
    /// Independent uniform numbers (PCG32 hashed per pixel sample).
    Independent,
    /// Low-discrepancy (Sobol) when available; see [`crate::renderer`].
    #[default]
    Sobol,
}

/// The environment seen by rays that leave the scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum EnvironmentSpec {
    /// Use the scene's extras (`env_radiance`), else black.
    #[default]
    None,
    /// Uniform radiance from every direction.
    Uniform(Vec3),
    /// Equirectangular (lat-long) `.exr` or `.hdr` map, OpenEXR orientation.
    Map(PathBuf),
}

/// A crop window in fractions of the full frame, as pbrt's `cropwindow`:
/// pixels `x ∈ [⌈W·x0⌉, ⌈W·x1⌉)`, `y ∈ [⌈H·y0⌉, ⌈H·y1⌉)`, `y` down.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CropWindow {
    pub x0: f32,
    pub x1: f32,
    pub y0: f32,
    pub y1: f32,
}

impl Default for CropWindow {
    fn default() -> Self {
        CropWindow {
            x0: 0.0,
            x1: 1.0,
            y0: 0.0,
            y1: 1.0,
        }
    }
}

/// Pixel reconstruction filter.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum PixelFilter {
    /// The mean over the pixel square (uniform jitter).
    #[default]
    Box,
    /// Samples drawn from a truncated Gaussian of standard deviation `radius/2`
    /// around the pixel centre (filter importance sampling, weights all 1).
    Gaussian { radius: f32 },
}

/// Everything a render needs besides the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// `None` → from the camera's aspect and the other dimension (512 tall by default).
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub spp: u32,
    pub seed: u64,
    pub integrator: IntegratorKind,
    pub strategy: Strategy,
    pub sampler: SamplerKind,
    /// Path segments as Mitsuba counts them (1 = emitters only, 2 = direct); `None` = unbounded.
    pub max_depth: Option<u32>,
    /// Shadow rays in the `discrete` integrator.
    pub shadows: bool,
    /// Override of the scene's ambient intensity `Ia`.
    pub ambient: Option<Vec3>,
    /// Override of the scene's attenuation constant `k`.
    pub attenuation_k: Option<f32>,
    pub environment: EnvironmentSpec,
    pub camera: CameraSelector,
    pub crop: CropWindow,
    pub filter: PixelFilter,
    pub time_limit: Option<Duration>,
    /// `None` = all cores; the library builds its own rayon pool.
    pub threads: Option<usize>,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: None,
            height: None,
            spp: 16,
            seed: 0,
            integrator: IntegratorKind::Direct,
            strategy: Strategy::Cosine,
            sampler: SamplerKind::Sobol,
            max_depth: None,
            shadows: true,
            ambient: None,
            attenuation_k: None,
            environment: EnvironmentSpec::None,
            camera: CameraSelector::Default,
            crop: CropWindow::default(),
            filter: PixelFilter::Box,
            time_limit: None,
            threads: None,
        }
    }
}

/// A setting that cannot be rendered (the CLI maps these to exit status 2).
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum SettingsError {
    #[error("samples per pixel must be at least 1")]
    ZeroSpp,
    #[error("crop window {x0},{x1},{y0},{y1} is invalid: need 0 ≤ x0 < x1 ≤ 1 and 0 ≤ y0 < y1 ≤ 1")]
    BadCrop { x0: f32, x1: f32, y0: f32, y1: f32 },
    #[error("crop window {x0},{x1},{y0},{y1} covers no pixel of a {width}×{height} image")]
    EmptyCrop {
        x0: f32,
        x1: f32,
        y0: f32,
        y1: f32,
        width: u32,
        height: u32,
    },
    #[error("unknown camera {selector}")]
    UnknownCamera { selector: String },
    #[error("image size must be at least 1×1 (got {width}×{height})")]
    ZeroSize { width: u32, height: u32 },
    #[error("image size {width}×{height} is too large (at most {max} pixels per side)")]
    TooLarge { width: u32, height: u32, max: u32 },
    #[error("max depth must be at least 1 (1 = emitters only)")]
    ZeroMaxDepth,
    #[error("threads must be at least 1")]
    ZeroThreads,
    #[error("attenuation constant k must be finite and ≥ 0 (got {0})")]
    BadAttenuation(f32),
    #[error("{what} must be finite and ≥ 0 (got {value})")]
    BadColor { what: &'static str, value: String },
    #[error("Gaussian filter radius must be finite and > 0 (got {0})")]
    BadFilter(f32),
}

/// Largest image side accepted (keeps `width·height·channels` far from overflow).
pub const MAX_IMAGE_SIDE: u32 = 1 << 15;

impl RenderSettings {
    /// Checks everything that does not need the scene.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if self.spp == 0 {
            return Err(SettingsError::ZeroSpp);
        }
        let c = self.crop;
        let ok = |a: f32, b: f32| a.is_finite() && b.is_finite() && 0.0 <= a && a < b && b <= 1.0;
        if !(ok(c.x0, c.x1) && ok(c.y0, c.y1)) {
            return Err(SettingsError::BadCrop {
                x0: c.x0,
                x1: c.x1,
                y0: c.y0,
                y1: c.y1,
            });
        }
        let w = self.width.unwrap_or(1);
        let h = self.height.unwrap_or(1);
        if w == 0 || h == 0 {
            return Err(SettingsError::ZeroSize {
                width: w,
                height: h,
            });
        }
        if w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
            return Err(SettingsError::TooLarge {
                width: w,
                height: h,
                max: MAX_IMAGE_SIDE,
            });
        }
        if self.max_depth == Some(0) {
            return Err(SettingsError::ZeroMaxDepth);
        }
        if self.threads == Some(0) {
            return Err(SettingsError::ZeroThreads);
        }
        if let Some(k) = self.attenuation_k
            && !(k.is_finite() && k >= 0.0)
        {
            return Err(SettingsError::BadAttenuation(k));
        }
        let color_ok = |v: Vec3| v.is_finite() && v.min_element() >= 0.0;
        if let Some(a) = self.ambient
            && !color_ok(a)
        {
            return Err(SettingsError::BadColor {
                what: "ambient",
                value: format!("{a}"),
            });
        }
        if let EnvironmentSpec::Uniform(e) = self.environment
            && !color_ok(e)
        {
            return Err(SettingsError::BadColor {
                what: "environment radiance",
                value: format!("{e}"),
            });
        }
        if let PixelFilter::Gaussian { radius } = self.filter
            && !(radius.is_finite() && radius > 0.0)
        {
            return Err(SettingsError::BadFilter(radius));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid() {
        assert_eq!(RenderSettings::default().validate(), Ok(()));
    }

    #[test]
    fn rejects_bad_values() {
        let s = RenderSettings {
            spp: 0,
            ..Default::default()
        };
        assert_eq!(s.validate(), Err(SettingsError::ZeroSpp));
        let s = RenderSettings {
            crop: CropWindow {
                x0: 0.5,
                x1: 0.5,
                y0: 0.0,
                y1: 1.0,
            },
            ..Default::default()
        };
        assert!(matches!(s.validate(), Err(SettingsError::BadCrop { .. })));
        let s = RenderSettings {
            max_depth: Some(0),
            ..Default::default()
        };
        assert_eq!(s.validate(), Err(SettingsError::ZeroMaxDepth));
        let s = RenderSettings {
            width: Some(0),
            ..Default::default()
        };
        assert!(matches!(s.validate(), Err(SettingsError::ZeroSize { .. })));
    }
}
