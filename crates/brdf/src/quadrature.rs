//! Deterministic quadrature over (parts of) the hemisphere: Gauss–Legendre in `θ` ×
//! the uniform (trapezoidal, spectrally accurate for periodic integrands) rule in `φ`.
//! The test oracle for smooth integrands.
use glam::{DVec3, Vec3};

/// Gauss–Legendre nodes and weights on `[−1, 1]`, computed in f64 by Newton's method on
/// `P_n` with the three-term recurrence (Press et al., Numerical Recipes 3rd ed. §4.6.1,
/// `gauleg`). Exact for polynomials of degree `≤ 2n − 1`.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussLegendre {
    pub nodes: Vec<f64>,
    pub weights: Vec<f64>,
}

impl GaussLegendre {
    /// `n ≥ 1` nodes (0 is taken as 1).
    pub fn new(n: usize) -> GaussLegendre {
        let n = n.max(1);
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        for i in 0..n.div_ceil(2) {
            // Initial guess: Tricomi's approximation of the i-th root.
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0f64, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                let pn = if n == 1 { x } else { p1 };
                let pn1 = if n == 1 { 1.0 } else { p0 };
                dp = n as f64 * (x * pn - pn1) / (x * x - 1.0);
                let dx = pn / dp;
                x -= dx;
                // 1e-15: Newton converges quadratically; stop at f64 resolution.
                if dx.abs() < 1e-15 {
                    break;
                }
            }
            nodes[i] = -x;
            nodes[n - 1 - i] = x;
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            weights[i] = w;
            weights[n - 1 - i] = w;
        }
        GaussLegendre { nodes, weights }
    }

    /// `∫_a^b g(x) dx`.
    pub fn integrate(&self, a: f64, b: f64, mut g: impl FnMut(f64) -> f64) -> f64 {
        let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
        self.nodes
            .iter()
            .zip(&self.weights)
            .map(|(&x, &w)| w * g(mid + half * x))
            .sum::<f64>()
            * half
    }
}

/// `∫ g(ω) dω` over the band `θ ∈ [theta_min, theta_max]` (all `φ`) of directions
/// about `z`: `n_theta` Gauss–Legendre nodes in `θ` with the `sin θ` Jacobian, `n_phi`
/// equally spaced (offset by half a step) nodes in `φ`. Put band edges on the
/// integrand's discontinuities (e.g. a light's rim) so each band is smooth.
pub fn integrate_band(
    theta_min: f64,
    theta_max: f64,
    n_theta: usize,
    n_phi: usize,
    mut g: impl FnMut(Vec3) -> Vec3,
) -> DVec3 {
    let gl = GaussLegendre::new(n_theta);
    let n_phi = n_phi.max(1);
    let dphi = std::f64::consts::TAU / n_phi as f64;
    let (mid, half) = (0.5 * (theta_min + theta_max), 0.5 * (theta_max - theta_min));
    let mut sum = DVec3::ZERO;
    for (&x, &w) in gl.nodes.iter().zip(&gl.weights) {
        let theta = mid + half * x;
        let (st, ct) = theta.sin_cos();
        let mut ring = DVec3::ZERO;
        for j in 0..n_phi {
            let phi = (j as f64 + 0.5) * dphi;
            let (sp, cp) = phi.sin_cos();
            let dir = Vec3::new((st * cp) as f32, (st * sp) as f32, ct as f32);
            ring += g(dir).as_dvec3();
        }
        sum += ring * (w * st * dphi);
    }
    sum * half
}

/// `∫ g(ω) dω` over the whole upper hemisphere.
pub fn integrate_hemisphere(n_theta: usize, n_phi: usize, g: impl FnMut(Vec3) -> Vec3) -> DVec3 {
    integrate_band(0.0, std::f64::consts::FRAC_PI_2, n_theta, n_phi, g)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_is_exact_for_polynomials() {
        for n in [1usize, 2, 5, 16, 33] {
            let gl = GaussLegendre::new(n);
            assert!(
                (gl.weights.iter().sum::<f64>() - 2.0).abs() < 1e-13,
                "n={n}"
            );
            for deg in 0..(2 * n) {
                let exact = if deg % 2 == 1 {
                    0.0
                } else {
                    2.0 / (deg as f64 + 1.0)
                };
                let got = gl.integrate(-1.0, 1.0, |x| x.powi(deg as i32));
                // 1e-12: f64 roundoff summed over ≤ 33 nodes.
                assert!(
                    (got - exact).abs() < 1e-12,
                    "n={n} deg={deg}: {got} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn hemisphere_area_and_cosine() {
        let area = integrate_hemisphere(8, 8, |_| Vec3::ONE);
        assert!((area.x - std::f64::consts::TAU).abs() < 1e-10);
        // ∫ cos θ dω = π. Directions pass through f32, hence 1e-6.
        let c = integrate_hemisphere(8, 8, |w| Vec3::splat(w.z));
        assert!((c.x - std::f64::consts::PI).abs() < 1e-6);
    }
}
