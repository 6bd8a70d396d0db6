//! Warps from the unit square `[0,1)²` to directions and points, each with its density
//! and (where practical) its inverse. Densities of directions are per unit solid angle.
//! Formulas follow pbrt-v4 (Pharr, Jakob, Humphreys 2023, ch. A.5 "Sampling Functions").
use crate::frame::Frame;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, FRAC_PI_2, FRAC_PI_4, PI, TAU};

pub use crate::distribution::{Distribution1D, Distribution2D};

/// `φ ∈ [0, 2π)` of a direction, as a fraction of a turn in `[0, 1)`.
fn turn_fraction(v: Vec3) -> f32 {
    let phi = v.y.atan2(v.x);
    let t = if phi < 0.0 { phi + TAU } else { phi } / TAU;
    // atan2 of a tiny negative y rounds to a full turn: keep the result < 1.
    if t >= 1.0 { 0.0 } else { t }
}

/// Direction with polar cosine `cos_theta` about `z` and azimuth `2π·u_phi`.
fn spherical(cos_theta: f32, u_phi: f32) -> Vec3 {
    // max(0): 1 − cos² can round below 0 when cos_theta ≈ ±1.
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    let (s, c) = (TAU * u_phi).sin_cos();
    Vec3::new(sin_theta * c, sin_theta * s, cos_theta)
}

// ---------------------------------------------------------------- uniform hemisphere

/// Uniform over the upper hemisphere: `cos θ = u₀`, `φ = 2π u₁`; pdf `1/(2π)`.
pub fn sample_uniform_hemisphere(u: Vec2) -> Vec3 {
    spherical(u.x, u.y)
}

/// `1/(2π)` (for `z ≥ 0`).
pub fn uniform_hemisphere_pdf() -> f32 {
    0.5 * FRAC_1_PI
}

/// Inverse of [`sample_uniform_hemisphere`].
pub fn invert_uniform_hemisphere(w: Vec3) -> Vec2 {
    Vec2::new(w.z, turn_fraction(w))
}

// ---------------------------------------------------------------- uniform sphere

/// Uniform over the sphere: `z = 1 − 2u₀`, `φ = 2π u₁`; pdf `1/(4π)`.
pub fn sample_uniform_sphere(u: Vec2) -> Vec3 {
    spherical(1.0 - 2.0 * u.x, u.y)
}

/// `1/(4π)`.
pub fn uniform_sphere_pdf() -> f32 {
    0.25 * FRAC_1_PI
}

/// Inverse of [`sample_uniform_sphere`].
pub fn invert_uniform_sphere(w: Vec3) -> Vec2 {
    Vec2::new((1.0 - w.z) * 0.5, turn_fraction(w))
}

// ---------------------------------------------------------------- concentric disk, cosine

/// Shirley & Chiu 1997 concentric map of `[0,1)²` onto the unit disk (area preserving
/// up to the constant π, low distortion).
#[inline]
pub fn sample_concentric_disk(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o == Vec2::ZERO {
        return Vec2::ZERO;
    }
    // θ = φ (first case, |o.x| > |o.y|: r = o.x, φ = π/4 · o.y/o.x) or π/2 − φ
    // (second: r = o.y, φ = π/4 · o.x/o.y), with φ ∈ [−π/4, π/4]; so
    // (cos θ, sin θ) = (cos φ, sin φ) or (sin φ, cos φ), and only the small
    // angle φ goes through `sin_cos_quarter`. The case picks operands by
    // selects, not a branch: it is a coin flip per sample (a mispredicted
    // branch every other draw), and both cases then run the same operations.
    let first = o.x.abs() > o.y.abs();
    let (r, t) = if first { (o.x, o.y) } else { (o.y, o.x) };
    let (s, c) = sin_cos_quarter(FRAC_PI_4 * (t / r));
    let (a, b) = if first { (c, s) } else { (s, c) };
    r * Vec2::new(a, b)
}

/// `(sin x, cos x)` for `|x| ≤ π/4` by the minimax polynomials of Cephes'
/// `sinf`/`cosf` on that interval (S. L. Moshier, Cephes Math Library 2.2,
/// `sinf.c`), without the range reduction and the libm call: relative error
/// below 2·10⁻⁷ there (tested against f64 `sin_cos`).
#[inline]
fn sin_cos_quarter(x: f32) -> (f32, f32) {
    let z = x * x;
    let s = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * x + x;
    let c = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    (s, c)
}

/// Inverse of [`sample_concentric_disk`] (pbrt-v4 `InvertUniformDiskConcentric`).
pub fn invert_concentric_disk(p: Vec2) -> Vec2 {
    let mut theta = p.y.atan2(p.x);
    let r = p.length();
    let o = if theta.abs() < FRAC_PI_4 || theta.abs() > 3.0 * FRAC_PI_4 {
        let r = r.copysign(p.x);
        if p.x < 0.0 {
            theta += if p.y < 0.0 { PI } else { -PI };
        }
        Vec2::new(r, r * theta / FRAC_PI_4)
    } else {
        let r = r.copysign(p.y);
        if p.y < 0.0 {
            theta += PI;
        }
        Vec2::new(-r * (theta - FRAC_PI_2) / FRAC_PI_4, r)
    };
    ((o + Vec2::ONE) * 0.5).clamp(Vec2::ZERO, Vec2::splat(1.0 - f32::EPSILON * 0.5))
}

/// Cosine-weighted hemisphere by Malley's method: lift the concentric disk point to
/// the hemisphere. pdf `cos θ / π`.
#[inline]
pub fn sample_cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = sample_concentric_disk(u);
    // max(0): |d|² can round above 1 at the disk's rim.
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

/// `cos θ / π` for `cos θ > 0`, else 0.
#[inline]
pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * FRAC_1_PI
}

/// Inverse of [`sample_cosine_hemisphere`].
pub fn invert_cosine_hemisphere(w: Vec3) -> Vec2 {
    invert_concentric_disk(Vec2::new(w.x, w.y))
}

// ---------------------------------------------------------------- Phong lobe

/// Phong lobe about `z`: `cos α = u₀^(1/(s+1))`, `φ = 2π u₁`; pdf
/// `(s+1)/(2π) · cosˢ α` over the hemisphere around the axis (Lafortune & Willems 1994).
pub fn sample_phong_lobe(s: f32, u: Vec2) -> Vec3 {
    spherical(u.x.powf(1.0 / (s + 1.0)), u.y)
}

/// `(s+1)/(2π) · cosˢ α` for `cos α > 0`, else 0.
pub fn phong_lobe_pdf(cos_alpha: f32, s: f32) -> f32 {
    if cos_alpha <= 0.0 {
        return 0.0;
    }
    let c = if s == 0.0 { 1.0 } else { cos_alpha.powf(s) };
    (s + 1.0) * 0.5 * FRAC_1_PI * c
}

/// Inverse of [`sample_phong_lobe`]: `u₀ = cos^(s+1) α`.
pub fn invert_phong_lobe(w: Vec3, s: f32) -> Vec2 {
    Vec2::new(w.z.max(0.0).powf(s + 1.0), turn_fraction(w))
}

/// Phong lobe about the unit `axis` (world or local, whatever `axis` is in).
pub fn sample_phong_lobe_about(axis: Vec3, s: f32, u: Vec2) -> Vec3 {
    Frame::from_normal(axis).to_world(sample_phong_lobe(s, u))
}

// ---------------------------------------------------------------- half-vector lobe

/// Blinn half-vector sampling in the local frame: draw `H` from the Phong lobe about
/// `N = z`, reflect `wo` about it: `wi = 2(wo·H)H − wo`. `None` when `wo·H ≤ 0` (no
/// `wi` has this `H` as its half vector) or `wi` is below the horizon.
pub fn sample_blinn_half_vector(wo: Vec3, s: f32, u: Vec2) -> Option<Vec3> {
    let h = sample_phong_lobe(s, u);
    let wo_h = wo.dot(h);
    if wo_h <= 0.0 {
        return None;
    }
    let wi = 2.0 * wo_h * h - wo;
    (wi.z > 0.0).then_some(wi)
}

/// Density of [`sample_blinn_half_vector`] per solid angle of `wi`:
/// `p_H(H) / (4 wo·H)` with `p_H = (s+1)/(2π) cosˢ θ_h` — the Jacobian
/// `dω_H/dω_i = 1/(4 wo·H)` of reflection (Torrance & Sparrow 1967; Walter et al. 2007
/// eq. 14). 0 if either direction is below the horizon.
pub fn blinn_half_vector_pdf(wo: Vec3, wi: Vec3, s: f32) -> f32 {
    if wo.z <= 0.0 || wi.z <= 0.0 {
        return 0.0;
    }
    let h = (wo + wi).normalize_or_zero();
    let wo_h = wo.dot(h);
    if wo_h <= 0.0 {
        return 0.0;
    }
    phong_lobe_pdf(h.z, s) / (4.0 * wo_h)
}

// ---------------------------------------------------------------- uniform cone

/// Uniform over the cone of directions within `acos(cos_max)` of `z` (a spherical light
/// seen from outside): `cos θ = 1 − u₀ (1 − cos_max)`; pdf `1 / (2π (1 − cos_max))`.
pub fn sample_uniform_cone(cos_max: f32, u: Vec2) -> Vec3 {
    spherical(1.0 - u.x * (1.0 - cos_max), u.y)
}

/// `1/(2π(1 − cos_max))` inside the cone, 0 outside. `cos_max < 1` required for a
/// finite density (a cone of zero width is a delta; use a point light instead).
pub fn uniform_cone_pdf(cos_theta: f32, cos_max: f32) -> f32 {
    if cos_theta < cos_max || cos_max >= 1.0 {
        0.0
    } else {
        0.5 * FRAC_1_PI / (1.0 - cos_max)
    }
}

/// Inverse of [`sample_uniform_cone`].
pub fn invert_uniform_cone(w: Vec3, cos_max: f32) -> Vec2 {
    Vec2::new((1.0 - w.z) / (1.0 - cos_max), turn_fraction(w))
}

// ---------------------------------------------------------------- triangle

/// Uniform barycentrics `(b₀, b₁, b₂)` on a triangle: `b₀ = 1 − √u₀`, `b₁ = u₁ √u₀`
/// (Turk 1990; pbrt-v3 `UniformSampleTriangle`). The point `b₀p₀ + b₁p₁ + b₂p₂` has
/// density `1/area` per unit area.
#[inline]
pub fn sample_uniform_triangle(u: Vec2) -> Vec3 {
    let r = u.x.sqrt();
    let b0 = 1.0 - r;
    let b1 = u.y * r;
    Vec3::new(b0, b1, (1.0 - b0 - b1).max(0.0))
}

/// Inverse of [`sample_uniform_triangle`] (`b₀ = 1` maps to `u = (0, 0)`).
pub fn invert_uniform_triangle(b: Vec3) -> Vec2 {
    let r = 1.0 - b.x;
    if r <= 0.0 {
        return Vec2::ZERO;
    }
    Vec2::new(r * r, (b.y / r).min(1.0 - f32::EPSILON * 0.5))
}

/// A uniform point on the triangle `p0 p1 p2`, with its density `1/area` (0 for a
/// degenerate triangle, whose points are not a density).
pub fn sample_triangle_point(p: [Vec3; 3], u: Vec2) -> (Vec3, f32) {
    let b = sample_uniform_triangle(u);
    let point = b.x * p[0] + b.y * p[1] + b.z * p[2];
    (point, triangle_pdf(p))
}

/// `1/area` of the triangle, 0 if degenerate.
pub fn triangle_pdf(p: [Vec3; 3]) -> f32 {
    let area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
    if area > 0.0 { 1.0 / area } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> impl Iterator<Item = Vec2> {
        (0..23).flat_map(|i| {
            (0..29).map(move |j| Vec2::new((i as f32 + 0.31) / 23.0, (j as f32 + 0.77) / 29.0))
        })
    }

    // 2e-4: the inverses go through atan2/sqrt/powf, a few hundred f32 ulps at worst near
    // the poles where φ is ill-conditioned; the round trip must still land in the same
    // tiny neighbourhood.
    const INV_EPS: f32 = 2e-4;

    fn close(a: Vec2, b: Vec2) -> bool {
        (a - b).abs().max_element() < INV_EPS
    }

    #[test]
    fn warps_are_unit_and_invert() {
        for u in grid() {
            for (name, w, back) in [
                (
                    "hemisphere",
                    sample_uniform_hemisphere(u),
                    invert_uniform_hemisphere(sample_uniform_hemisphere(u)),
                ),
                (
                    "sphere",
                    sample_uniform_sphere(u),
                    invert_uniform_sphere(sample_uniform_sphere(u)),
                ),
                (
                    "cosine",
                    sample_cosine_hemisphere(u),
                    invert_cosine_hemisphere(sample_cosine_hemisphere(u)),
                ),
                (
                    "phong",
                    sample_phong_lobe(20.0, u),
                    invert_phong_lobe(sample_phong_lobe(20.0, u), 20.0),
                ),
                (
                    "cone",
                    sample_uniform_cone(0.6, u),
                    invert_uniform_cone(sample_uniform_cone(0.6, u), 0.6),
                ),
            ] {
                assert!(
                    (w.length() - 1.0).abs() < 1e-5,
                    "{name} {u}: |w| = {}",
                    w.length()
                );
                assert!(close(back, u), "{name}: {u} -> {w} -> {back}");
            }
            let b = sample_uniform_triangle(u);
            assert!(b.min_element() >= 0.0 && (b.element_sum() - 1.0).abs() < 1e-6);
            assert!(close(invert_uniform_triangle(b), u), "triangle {u}");
        }
    }

    /// The polynomial sine and cosine on `[−π/4, π/4]` (a dense grid and both
    /// ends) are within 2·10⁻⁷ relative (a few f32 ulps) of f64 `sin_cos`.
    #[test]
    fn quarter_sin_cos_is_accurate() {
        let n = 100_000;
        for k in 0..=n {
            let x = (-1.0 + 2.0 * k as f32 / n as f32) * FRAC_PI_4;
            let (s, c) = sin_cos_quarter(x);
            let (s64, c64) = f64::from(x).sin_cos();
            let rel = |a: f32, b: f64| ((f64::from(a) - b) / b.abs().max(1e-30)).abs();
            assert!(x == 0.0 || rel(s, s64) < 2e-7, "sin {x}: {s} vs {s64}");
            assert!(rel(c, c64) < 2e-7, "cos {x}: {c} vs {c64}");
        }
    }

    /// The select form of the concentric map equals the branchy form it
    /// replaced (the first case's operands, else the second's), bit for bit,
    /// on a dense grid, the diagonals |o.x| = |o.y|, the axes, and the centre.
    #[test]
    fn concentric_disk_selects_equal_the_branches() {
        fn branchy(u: Vec2) -> Vec2 {
            let o = 2.0 * u - Vec2::ONE;
            if o == Vec2::ZERO {
                return Vec2::ZERO;
            }
            if o.x.abs() > o.y.abs() {
                let (s, c) = sin_cos_quarter(FRAC_PI_4 * (o.y / o.x));
                o.x * Vec2::new(c, s)
            } else {
                let (s, c) = sin_cos_quarter(FRAC_PI_4 * (o.x / o.y));
                o.y * Vec2::new(s, c)
            }
        }
        let n = 1024;
        let grid = (0..n)
            .flat_map(|i| (0..n).map(move |j| Vec2::new(i as f32 / n as f32, j as f32 / n as f32)));
        let diagonals = (0..n).flat_map(|i| {
            let t = i as f32 / n as f32;
            [
                Vec2::new(t, t),
                Vec2::new(t, 1.0 - t),
                Vec2::new(0.5, t),
                Vec2::new(t, 0.5),
            ]
        });
        for u in grid
            .chain(diagonals)
            .chain([Vec2::splat(0.5), Vec2::splat(1.0 - f32::EPSILON)])
        {
            let (a, b) = (sample_concentric_disk(u), branchy(u));
            assert_eq!(
                (a.x.to_bits(), a.y.to_bits()),
                (b.x.to_bits(), b.y.to_bits()),
                "{u}: {a} vs {b}"
            );
        }
    }

    #[test]
    fn concentric_disk_inverts() {
        for u in grid() {
            let d = sample_concentric_disk(u);
            assert!(d.length() <= 1.0 + 1e-6);
            assert!(
                close(invert_concentric_disk(d), u),
                "{u} -> {d} -> {}",
                invert_concentric_disk(d)
            );
        }
    }

    #[test]
    fn half_vector_sample_reflects_about_h() {
        let wo = Vec3::new(0.5, -0.2, 0.8).normalize();
        for u in grid() {
            if let Some(wi) = sample_blinn_half_vector(wo, 10.0, u) {
                let h = sample_phong_lobe(10.0, u);
                assert!(((wo + wi).normalize() - h).length() < 1e-4);
                assert!(blinn_half_vector_pdf(wo, wi, 10.0) > 0.0);
            }
        }
    }

    #[test]
    fn triangle_pdf_is_inverse_area() {
        let p = [
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.0, 3.0, 0.0),
        ];
        assert!((triangle_pdf(p) - 1.0 / 3.0).abs() < 1e-7);
        assert_eq!(triangle_pdf([Vec3::ZERO, Vec3::X, 2.0 * Vec3::X]), 0.0);
    }
}
