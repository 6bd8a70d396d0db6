//! The environment: radiance arriving from infinitely far away along directions
//! that leave the scene. Black, uniform, or an equirectangular (latitude–longitude)
//! map importance-sampled by its luminance.
//!
//! # Orientation (OpenEXR's lat-long convention, `ImfEnvmap.cpp`, `LatLongMap`)
//! For a direction `d`: longitude `φ = atan2(d.x, d.z)`, latitude
//! `λ = asin(d.y/|d|)` (`acos(r/|d|)·sign(d.y)` near the poles, `r = |(d.x, d.z)|`,
//! as OpenEXR computes it); the map coordinates are `u = 0.5 − φ/(2π)`,
//! `v = 0.5 − λ/π`, both in `[0, 1]`, and the **pixel position** is
//! `(u·(W − 1), v·(H − 1))` in pixel-centre units (`LatLongMap::pixelPosition`:
//! `x · (max.x − min.x) + min.x`). So the centre of texel column 0 and of column
//! `W − 1` both lie on the seam `φ = ±π` (−Z), the image centre looks along +Z,
//! `u = 0.25` along +X, row 0's centre is the +Y pole and row `H − 1`'s the −Y
//! pole. glTF's world is +Y up as well, so no axis swap is needed; a camera
//! looking down −Z sees the map's left/right edges.
//!
//! # Texels and sampling
//! Lookups are nearest-texel in that pixel-centre grid: texel `(i, j)` covers
//! `u·(W−1) ∈ [i − ½, i + ½]`, `v·(H−1) ∈ [j − ½, j + ½]` clipped to the map
//! (edge columns and rows cover half a texel). Its exact solid angle is
//! `ΔΩᵢⱼ = 2π·Δuᵢ · (cos θ_top − cos θ_bottom)` with `θ = π v` the polar angle
//! from +Y. Sampling picks a texel with probability `Pᵢⱼ ∝ luminance·ΔΩᵢⱼ`
//! (`brdf::Distribution2D` over the texel grid), then a direction uniformly in
//! the texel's solid angle (uniform in `φ` and in `cos θ`), so the density is
//! piecewise constant, `p(ω) = Pᵢⱼ/ΔΩᵢⱼ` — exact, with no `1/sin θ`
//! singularity at the poles (pbrt-v4 §12.5.2 samples the same distribution in
//! `(u, v)` and divides by `2π² sin θ`; here the change of variables is done per
//! texel in closed form).

use std::path::{Path, PathBuf};

use glam::{Vec2, Vec3};

use brdf::Distribution2D;
use brdf::warp::{sample_uniform_sphere, uniform_sphere_pdf};

use std::f32::consts::PI;

/// Rec.709 luminance weights (the sampling weight of a texel).
const LUMINANCE: Vec3 = Vec3::new(0.2126, 0.7152, 0.0722);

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

/// The decoder's error, said plainly where it is only a bare IO error: the
/// Radiance decoder reports a file that ends early as "failed to fill whole
/// buffer".
fn read_message(e: &image::ImageError) -> String {
    match e {
        image::ImageError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            format!("the file ends early (truncated?): {io}")
        }
        other => other.to_string(),
    }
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
    /// Per column: the `u` range `[lo, hi]` it covers (module docs).
    columns: Vec<(f32, f32)>,
    /// Per row: `(cos θ_top, cos θ_bottom)` of the band it covers.
    rows: Vec<(f32, f32)>,
    distribution: Distribution2D,
    /// `false` when every texel is black (nothing to sample).
    has_energy: bool,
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
            message: read_message(&e),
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

/// `(u, v)` of a direction in OpenEXR's lat-long convention (module docs):
/// `LatLongMap::latLong` followed by `pixelPosition` for a unit data window.
pub fn direction_to_uv(d: Vec3) -> Vec2 {
    let len = d.length();
    let r = (d.z * d.z + d.x * d.x).sqrt();
    // OpenEXR's two branches: acos near the poles (where asin loses precision).
    let lat = if r < d.y.abs() {
        (r / len).clamp(-1.0, 1.0).acos() * d.y.signum()
    } else {
        (d.y / len).clamp(-1.0, 1.0).asin()
    };
    let lon = if d.x == 0.0 && d.z == 0.0 {
        0.0
    } else {
        d.x.atan2(d.z)
    };
    Vec2::new(0.5 - lon / (2.0 * PI), 0.5 - lat / PI)
}

/// Inverse of [`direction_to_uv`]: OpenEXR's `LatLongMap::direction`,
/// `(sin φ cos λ, sin λ, cos φ cos λ)`.
pub fn uv_to_direction(uv: Vec2) -> Vec3 {
    let lat = -PI * (uv.y - 0.5);
    let lon = -2.0 * PI * (uv.x - 0.5);
    let (sl, cl) = lat.sin_cos();
    Vec3::new(lon.sin() * cl, sl, lon.cos() * cl)
}

/// OpenEXR's pixel position (pixel-centre units) of direction `d` in a `w × h`
/// map: `(u·(w − 1), v·(h − 1))`.
pub fn pixel_position(d: Vec3, w: usize, h: usize) -> Vec2 {
    let uv = direction_to_uv(d);
    Vec2::new(uv.x * (w.max(1) - 1) as f32, uv.y * (h.max(1) - 1) as f32)
}

/// The range of a coordinate in `[0, 1]` covered by texel `i` of `n` in the
/// pixel-centre grid: `[(i − ½)/(n − 1), (i + ½)/(n − 1)] ∩ [0, 1]`; the whole
/// interval for `n = 1` (OpenEXR maps a one-texel axis to latitude/longitude 0).
fn texel_range(i: usize, n: usize) -> (f32, f32) {
    if n <= 1 {
        return (0.0, 1.0);
    }
    let step = 1.0 / (n - 1) as f64;
    let lo = ((i as f64 - 0.5) * step).max(0.0);
    let hi = ((i as f64 + 0.5) * step).min(1.0);
    (lo as f32, hi as f32)
}

/// Nearest texel index of the pixel-centre coordinate `p` (`round`, clamped).
fn nearest(p: f32, n: usize) -> usize {
    if !p.is_finite() {
        return 0;
    }
    (p.round().max(0.0) as usize).min(n - 1)
}

impl EnvMap {
    /// `texels` row-major, row 0 at the top (+Y); `width, height ≥ 1` and
    /// `texels.len() == width·height` (missing texels read as black).
    pub fn new(width: usize, height: usize, mut texels: Vec<Vec3>) -> EnvMap {
        let (width, height) = (width.max(1), height.max(1));
        texels.resize(width * height, Vec3::ZERO);
        let columns: Vec<(f32, f32)> = (0..width).map(|i| texel_range(i, width)).collect();
        // θ = π v; cos θ falls from +1 (v = 0, +Y) to −1 (v = 1).
        let rows: Vec<(f32, f32)> = (0..height)
            .map(|j| {
                let (lo, hi) = texel_range(j, height);
                ((PI * lo).cos(), (PI * hi).cos())
            })
            .collect();
        let mut weights = Vec::with_capacity(width * height);
        for (j, row) in rows.iter().enumerate() {
            for (i, col) in columns.iter().enumerate() {
                let d_omega = texel_solid_angle(*col, *row);
                let lum = texels[j * width + i].dot(LUMINANCE).max(0.0);
                weights.push(lum * d_omega);
            }
        }
        let has_energy = weights.iter().any(|w| *w > 0.0);
        EnvMap {
            width,
            height,
            distribution: Distribution2D::new(&weights, width, height),
            texels,
            columns,
            rows,
            has_energy,
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }

    /// The texel `(column, row)` a direction falls in (nearest pixel centre).
    pub fn texel_of(&self, dir: Vec3) -> (usize, usize) {
        let p = pixel_position(dir, self.width, self.height);
        (nearest(p.x, self.width), nearest(p.y, self.height))
    }

    /// Solid angle covered by texel `(i, j)`.
    pub fn texel_solid_angle(&self, i: usize, j: usize) -> f32 {
        texel_solid_angle(self.columns[i], self.rows[j])
    }

    /// The value of texel `(i, j)`.
    pub fn texel(&self, i: usize, j: usize) -> Vec3 {
        self.texels[j * self.width + i]
    }

    pub fn lookup(&self, dir: Vec3) -> Vec3 {
        let (i, j) = self.texel_of(dir);
        self.texel(i, j)
    }

    /// Probability of picking texel `(i, j)`.
    fn texel_probability(&self, i: usize, j: usize) -> f32 {
        let (w, h) = (self.width as f32, self.height as f32);
        let centre = Vec2::new((i as f32 + 0.5) / w, (j as f32 + 0.5) / h);
        // Distribution2D's density is constant per cell of area 1/(W·H).
        self.distribution.pdf(centre) / (w * h)
    }

    fn sample(&self, u: Vec2) -> Option<EnvSample> {
        if !self.has_energy {
            return None;
        }
        let s = self.distribution.sample(u);
        let (i, j) = s.cell;
        let (i, j) = (i.min(self.width - 1), j.min(self.height - 1));
        // Position inside the cell, reused as two uniform numbers (stratified by the cell).
        let fx = (s.uv.x * self.width as f32 - i as f32).clamp(0.0, 1.0);
        let fy = (s.uv.y * self.height as f32 - j as f32).clamp(0.0, 1.0);
        let (u_lo, u_hi) = self.columns[i];
        let (c_top, c_bottom) = self.rows[j];
        let uu = u_lo + fx * (u_hi - u_lo);
        let cos_t = (c_top - fy * (c_top - c_bottom)).clamp(-1.0, 1.0);
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let lon = 2.0 * PI * (0.5 - uu);
        let (sp, cp) = lon.sin_cos();
        let wi = Vec3::new(sin_t * sp, cos_t, sin_t * cp);
        let d_omega = self.texel_solid_angle(i, j);
        let p = self.texel_probability(i, j);
        if !(p > 0.0 && d_omega > 0.0) {
            return None;
        }
        Some(EnvSample {
            wi,
            radiance: self.texel(i, j),
            pdf: p / d_omega,
        })
    }

    fn pdf(&self, dir: Vec3) -> f32 {
        if !self.has_energy {
            return 0.0;
        }
        let (i, j) = self.texel_of(dir);
        let d_omega = self.texel_solid_angle(i, j);
        if d_omega <= 0.0 {
            return 0.0;
        }
        self.texel_probability(i, j) / d_omega
    }
}

/// `ΔΩ = 2π·Δu·(cos θ_top − cos θ_bottom)`.
fn texel_solid_angle(col: (f32, f32), row: (f32, f32)) -> f32 {
    (2.0 * PI * (col.1 - col.0) * (row.0 - row.1)).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use brdf::{PcgSampler, Sampler};
    use glam::UVec2;

    /// OpenEXR's `LatLongMap`: image centre +Z, `u = 0.25` +X, `u = 0.75` −X,
    /// top +Y; pixel centres at `u·(W−1)`, so the first and last column centres
    /// both lie on the −Z seam.
    #[test]
    fn orientation_matches_openexr() {
        assert!((direction_to_uv(Vec3::Z) - Vec2::new(0.5, 0.5)).length() < 1e-6);
        assert!((direction_to_uv(Vec3::X) - Vec2::new(0.25, 0.5)).length() < 1e-6);
        assert!((direction_to_uv(Vec3::NEG_X) - Vec2::new(0.75, 0.5)).length() < 1e-6);
        assert!(direction_to_uv(Vec3::Y).y.abs() < 1e-6);
        assert!((direction_to_uv(Vec3::NEG_Y).y - 1.0).abs() < 1e-6);
        for &d in &[Vec3::new(0.3, 0.5, -0.8), Vec3::new(-0.9, -0.1, 0.2)] {
            let d = d.normalize();
            assert!((uv_to_direction(direction_to_uv(d)) - d).length() < 1e-5);
        }
        // 9 × 5 map: column centres at u = i/8, row centres at v = j/4.
        let p = pixel_position(Vec3::X, 9, 5);
        assert!((p - Vec2::new(2.0, 2.0)).length() < 1e-5, "{p}");
        let m = EnvMap::new(9, 5, vec![Vec3::ONE; 45]);
        assert_eq!(m.texel_of(Vec3::Z), (4, 2));
        assert_eq!(m.texel_of(Vec3::X), (2, 2));
        assert_eq!(m.texel_of(Vec3::Y), (4, 0));
        // −Z is on the seam: columns 0 and 8, picked by the side it is approached from.
        assert_eq!(m.texel_of(Vec3::new(1e-3, 0.0, -1.0)).0, 0);
        assert_eq!(m.texel_of(Vec3::new(-1e-3, 0.0, -1.0)).0, 8);
        // Each texel centre's direction maps back to the texel centre exactly.
        for j in 0..5 {
            for i in 0..9 {
                let d = uv_to_direction(Vec2::new(i as f32 / 8.0, j as f32 / 4.0));
                let p = pixel_position(d, 9, 5);
                // Poles have no longitude; columns 0 and 8 are both the seam.
                let seam = i == 0 || i == 8;
                let ok_x = (p.x - i as f32).abs() < 1e-4
                    || (seam && (p.x.abs() < 1e-4 || (p.x - 8.0).abs() < 1e-4));
                if j != 0 && j != 4 {
                    assert!(ok_x, "({i},{j}) → {p}");
                }
                assert!((p.y - j as f32).abs() < 1e-4, "({i},{j}) → {p}");
            }
        }
    }

    /// Texel solid angles tile the sphere: Σ ΔΩ = 4π (to f32 rounding, 1e-5).
    #[test]
    fn texel_solid_angles_sum_to_the_sphere() {
        for (w, h) in [(1, 1), (2, 3), (9, 5), (64, 32)] {
            let m = EnvMap::new(w, h, vec![Vec3::ONE; w * h]);
            let mut sum = 0.0f64;
            for j in 0..h {
                for i in 0..w {
                    sum += f64::from(m.texel_solid_angle(i, j));
                }
            }
            let four_pi = 4.0 * std::f64::consts::PI;
            assert!((sum - four_pi).abs() < 1e-5 * four_pi, "{w}×{h}: {sum}");
        }
    }

    /// `E[L/p] = ∫ L dω = Σ Lᵢⱼ ΔΩᵢⱼ` (exact for the nearest-texel map), and the
    /// density reported by `pdf(dir)` equals the one `sample` used. The estimator
    /// `L/p` of a luminance-proportional sampler is constant for a grey map
    /// (variance 0 up to f32 rounding), so for a grey map the bound is 1e-4
    /// relative; a coloured map's s.e. is measured and the bound is 5 s.e.
    #[test]
    fn importance_sampling_is_unbiased() {
        let (w, h) = (16, 8);
        let texels: Vec<Vec3> = (0..w * h)
            .map(|i| {
                let g = if i % 7 == 0 {
                    10.0
                } else {
                    0.1 + (i % 3) as f32
                };
                Vec3::new(g, 0.5 * g + (i % 5) as f32, 1.0)
            })
            .collect();
        let m = EnvMap::new(w, h, texels);
        for c in 0..3 {
            let mut exact = 0.0f64;
            for j in 0..h {
                for i in 0..w {
                    exact += f64::from(m.texel(i, j)[c]) * f64::from(m.texel_solid_angle(i, j));
                }
            }
            let env = Environment::Map(m.clone());
            let mut s = PcgSampler::new(3);
            let n = 100_000u32;
            let (mut sum, mut sum2) = (0.0f64, 0.0f64);
            let mut mismatches = 0u32;
            for k in 0..n {
                s.start_pixel_sample(UVec2::ZERO, k);
                let es = env.sample(s.next_2d()).expect("non-black map samples");
                // A direction within f32 rounding of a texel border may map back to
                // the neighbour texel; count those (expected ≈ 10⁻⁶ of the samples).
                let pdf = env.pdf(es.wi);
                if (pdf - es.pdf).abs() > 1e-4 * es.pdf || env.radiance(es.wi) != es.radiance {
                    mismatches += 1;
                }
                let v = f64::from(es.radiance[c] / es.pdf);
                sum += v;
                sum2 += v * v;
            }
            assert!(
                mismatches <= n / 1000,
                "{mismatches} samples disagree with pdf()"
            );
            let mean = sum / f64::from(n);
            let se = ((sum2 / f64::from(n) - mean * mean).max(0.0) / f64::from(n)).sqrt();
            assert!(
                (mean - exact).abs() < 5.0 * se + 1e-4 * exact,
                "channel {c}: {mean} vs {exact} ± {se}"
            );
        }
    }

    /// A Radiance `.hdr` whose pixel data stops early is reported as such
    /// (the decoder alone says "failed to fill whole buffer"); the same
    /// header with all 16 pixels loads.
    #[test]
    fn a_truncated_hdr_says_it_ends_early() {
        let dir = std::env::temp_dir().join(format!("render-env-trunc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let header = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 4\n".to_vec();
        let pixel = [128u8, 128, 128, 129]; // RGBE of (1, 1, 1)
        let whole: Vec<u8> = header.iter().copied().chain(pixel.repeat(16)).collect();
        let cut = &whole[..header.len() + 4 * 5];
        let (ok, bad) = (dir.join("whole.hdr"), dir.join("cut.hdr"));
        std::fs::write(&ok, &whole).expect("write");
        std::fs::write(&bad, cut).expect("write");
        assert!(Environment::load_map(&ok).is_ok());
        match Environment::load_map(&bad) {
            Err(e) => assert!(e.to_string().contains("ends early"), "{e}"),
            Ok(_) => panic!("a truncated map loaded"),
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
