//! The environment: radiance arriving from infinitely far away along directions
//! that leave the scene. Black, uniform, or an equirectangular (latitude–longitude)
//! map importance-sampled by its luminance.
//!
//! # Orientation (OpenEXR's lat-long convention, `ImfEnvmap.h`)
//! For a unit direction `d`: longitude `φ = atan2(d.x, d.z)`, latitude
//! `λ = asin(d.y)`; the map coordinates are `u = 0.5 − φ/(2π)`, `v = 0.5 − λ/π`
//! (`u` to the right, `v` down, both in `[0, 1]`). So the image centre looks
//! along +Z, `u = 0.25` along +X, the top row is +Y (up) and the left/right
//! edges are −Z. Texels are piecewise constant (nearest lookup), which makes the
//! sampling density exact: `p(ω) = p(u,v) / (2π² sin θ)` with `θ = π v` the polar
//! angle from +Y (pbrt-v4 §12.5.2 uses the same change of variables).

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};

use brdf::Distribution2D;
use brdf::warp::{sample_uniform_sphere, uniform_sphere_pdf};

/// Errors loading an environment map.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvironmentError {
    #[error("{path}: cannot read environment map: {message}")]
    Read { path: PathBuf, message: String },
    #[error("{path}: environment map has no pixels")]
    Empty { path: PathBuf },
    #[error("{path}: environment map has non-finite or negative texels")]
    BadTexels { path: PathBuf },
}

/// A direction sampled on the environment.
#[derive(Clone, Copy, Debug)]
pub struct EnvSample {
    /// Unit direction towards the environment (world space).
    pub wi: Vec3,
    pub radiance: Vec3,
    /// Per solid angle.
    pub pdf: f32,
}

/// The environment of a render.
#[derive(Clone, Debug)]
pub enum Environment {
    Black,
    Uniform(Vec3),
    Map(EnvMap),
}

/// An equirectangular radiance map with its sampling distribution.
#[derive(Clone, Debug)]
pub struct EnvMap {
    width: usize,
    height: usize,
    texels: Vec<Vec3>,
    distribution: Distribution2D,
}

impl Environment {
    pub fn uniform(l: Vec3) -> Environment {
        if l.max_element() > 0.0 {
            Environment::Uniform(l)
        } else {
            Environment::Black
        }
    }

    /// Loads an `.exr` or `.hdr` lat-long map.
    pub fn load_map(path: &Path) -> Result<Environment, EnvironmentError> {
        let img = image::open(path).map_err(|e| EnvironmentError::Read {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let img = img.into_rgb32f();
        let (w, h) = (img.width() as usize, img.height() as usize);
        if w == 0 || h == 0 {
            return Err(EnvironmentError::Empty {
                path: path.to_path_buf(),
            });
        }
        let texels: Vec<Vec3> = img.pixels().map(|p| Vec3::new(p[0], p[1], p[2])).collect();
        if texels
            .iter()
            .any(|t| !t.is_finite() || t.min_element() < 0.0)
        {
            return Err(EnvironmentError::BadTexels {
                path: path.to_path_buf(),
            });
        }
        Ok(Environment::Map(EnvMap::new(w, h, texels)))
    }

    pub fn is_black(&self) -> bool {
        matches!(self, Environment::Black)
    }

    /// Radiance arriving from direction `dir` (unit, pointing away from the scene).
    pub fn radiance(&self, dir: Vec3) -> Vec3 {
        match self {
            Environment::Black => Vec3::ZERO,
            Environment::Uniform(l) => *l,
            Environment::Map(m) => m.lookup(dir),
        }
    }

    /// Draws a direction with density [`Self::pdf`]; `None` for a black environment.
    pub fn sample(&self, u: Vec2) -> Option<EnvSample> {
        match self {
            Environment::Black => None,
            Environment::Uniform(l) => Some(EnvSample {
                wi: sample_uniform_sphere(u),
                radiance: *l,
                pdf: uniform_sphere_pdf(),
            }),
            Environment::Map(m) => m.sample(u),
        }
    }

    /// Solid-angle density of [`Self::sample`] at `dir`.
    pub fn pdf(&self, dir: Vec3) -> f32 {
        match self {
            Environment::Black => 0.0,
            Environment::Uniform(_) => uniform_sphere_pdf(),
            Environment::Map(m) => m.pdf(dir),
        }
    }
}

/// `(u, v)` of a unit direction in OpenEXR's lat-long convention (module docs).
pub fn direction_to_uv(d: Vec3) -> Vec2 {
    let lon = if d.x == 0.0 && d.z == 0.0 {
        0.0
    } else {
        d.x.atan2(d.z)
    };
    let lat = d.y.clamp(-1.0, 1.0).asin();
    Vec2::new(
        0.5 - lon * (0.5 * std::f32::consts::FRAC_1_PI),
        0.5 - lat * std::f32::consts::FRAC_1_PI,
    )
}

/// Inverse of [`direction_to_uv`].
pub fn uv_to_direction(uv: Vec2) -> Vec3 {
    let theta = std::f32::consts::PI * uv.y;
    let lon = 2.0 * std::f32::consts::PI * (0.5 - uv.x);
    let (st, ct) = theta.sin_cos();
    Vec3::new(st * lon.sin(), ct, st * lon.cos())
}

impl EnvMap {
    /// `texels` row-major, row 0 at the top (`v = 0`, +Y).
    pub fn new(width: usize, height: usize, texels: Vec<Vec3>) -> EnvMap {
        // Sampling weight: luminance × sin θ of the row centre (the lat-long map's
        // solid angle per texel is ∝ sin θ).
        let mut weights = Vec::with_capacity(width * height);
        for y in 0..height {
            let sin_t = (std::f32::consts::PI * (y as f32 + 0.5) / height as f32).sin();
            for x in 0..width {
                let t = texels[y * width + x];
                weights.push(t.dot(Vec3::new(0.2126, 0.7152, 0.0722)).max(0.0) * sin_t);
            }
        }
        EnvMap {
            width,
            height,
            distribution: Distribution2D::new(&weights, width, height),
            texels,
        }
    }

    fn texel(&self, uv: Vec2) -> Vec3 {
        let x = ((uv.x.rem_euclid(1.0) * self.width as f32) as usize).min(self.width - 1);
        let y = ((uv.y.clamp(0.0, 1.0) * self.height as f32) as usize).min(self.height - 1);
        self.texels[y * self.width + x]
    }

    pub fn lookup(&self, dir: Vec3) -> Vec3 {
        self.texel(direction_to_uv(dir))
    }

    fn sample(&self, u: Vec2) -> Option<EnvSample> {
        let s = self.distribution.sample(u);
        let (uv, pdf_uv) = (s.uv, s.pdf);
        let sin_t = (std::f32::consts::PI * uv.y).sin();
        if pdf_uv <= 0.0 || sin_t <= 0.0 {
            return None;
        }
        let pdf = pdf_uv / (2.0 * std::f32::consts::PI * std::f32::consts::PI * sin_t);
        Some(EnvSample {
            wi: uv_to_direction(uv),
            radiance: self.texel(uv),
            pdf,
        })
    }

    fn pdf(&self, dir: Vec3) -> f32 {
        let uv = direction_to_uv(dir);
        let sin_t = (std::f32::consts::PI * uv.y).sin();
        if sin_t <= 0.0 {
            return 0.0;
        }
        self.distribution.pdf(Vec2::new(uv.x.rem_euclid(1.0), uv.y))
            / (2.0 * std::f32::consts::PI * std::f32::consts::PI * sin_t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use brdf::{PcgSampler, Sampler};
    use glam::UVec2;

    #[test]
    fn orientation_matches_openexr() {
        // Image centre looks along +Z, u = 0.25 along +X, top is +Y.
        assert!((direction_to_uv(Vec3::Z) - Vec2::new(0.5, 0.5)).length() < 1e-6);
        assert!((direction_to_uv(Vec3::X) - Vec2::new(0.25, 0.5)).length() < 1e-6);
        assert!((direction_to_uv(Vec3::NEG_X) - Vec2::new(0.75, 0.5)).length() < 1e-6);
        assert!(direction_to_uv(Vec3::Y).y.abs() < 1e-6);
        for &d in &[Vec3::new(0.3, 0.5, -0.8), Vec3::new(-0.9, -0.1, 0.2)] {
            let d = d.normalize();
            assert!((uv_to_direction(direction_to_uv(d)) - d).length() < 1e-5);
        }
    }

    /// `E[L/p] = ∫ L dω`: for a map with one bright texel row region, the
    /// importance-sampled estimate of ∫L dω matches the exact sum over texels
    /// `Σ L_ij ΔΩ_ij`, `ΔΩ = (2π/W)(cos θ_top − cos θ_bottom)`. With 10⁵ samples the
    /// estimator's relative s.e. is measured and the bound is 5 s.e.
    #[test]
    fn importance_sampling_is_unbiased() {
        let (w, h) = (16, 8);
        let texels: Vec<Vec3> = (0..w * h)
            .map(|i| {
                Vec3::splat(if i % 7 == 0 {
                    10.0
                } else {
                    0.1 + (i % 3) as f32
                })
            })
            .collect();
        let m = EnvMap::new(w, h, texels.clone());
        let mut exact = 0.0f64;
        for y in 0..h {
            let t0 = std::f64::consts::PI * y as f64 / h as f64;
            let t1 = std::f64::consts::PI * (y + 1) as f64 / h as f64;
            let dw = 2.0 * std::f64::consts::PI / w as f64 * (t0.cos() - t1.cos());
            for x in 0..w {
                exact += f64::from(texels[y * w + x].x) * dw;
            }
        }
        // pdf(direction) at every cell centre equals the 2D density / (2π² sin θ).
        for y in 0..h {
            for x in 0..w {
                let uv = Vec2::new((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
                let expect = m.distribution.pdf(uv)
                    / (2.0
                        * std::f32::consts::PI
                        * std::f32::consts::PI
                        * (std::f32::consts::PI * uv.y).sin());
                let got = m.pdf(uv_to_direction(uv));
                assert!(
                    (got - expect).abs() <= 1e-4 * expect,
                    "cell ({x},{y}): {got} vs {expect}"
                );
            }
        }
        let env = Environment::Map(m);
        let mut s = PcgSampler::new(3);
        let n = 100_000u32;
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for i in 0..n {
            s.start_pixel_sample(UVec2::ZERO, i);
            let es = env.sample(s.next_2d()).expect("non-black map samples");
            let v = f64::from(es.radiance.x / es.pdf);
            sum += v;
            sum2 += v * v;
        }
        let mean = sum / f64::from(n);
        let se = ((sum2 / f64::from(n) - mean * mean) / f64::from(n)).sqrt();
        assert!(
            (mean - exact).abs() < 5.0 * se + 1e-4 * exact,
            "{mean} vs {exact} ± {se}"
        );
    }
}
