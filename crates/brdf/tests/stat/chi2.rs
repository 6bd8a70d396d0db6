//! Chi-square goodness-of-fit harness for direction samplers (pbrt-v4
//! `src/pbrt/bsdfs_test.cpp` and Mitsuba 3 `chi2.py` design):
//! - (θ, φ) histogram of odd resolution over a spherical cap `θ ∈ [0, θ_max]`;
//! - `SAMPLES` ≥ 10⁶ samples from a fixed-seed PCG stream;
//! - expected count per cell = N × ∫_cell pdf dω by Gauss–Legendre (`QUAD`² nodes per
//!   cell, `sin θ` Jacobian, f64);
//! - one extra cell for `None` (no sample), expected N × (1 − ∫ pdf);
//! - cells with expected count < 5 are pooled into one;
//! - any sample outside the cap, non-unit, NaN, or in a cell whose expected count is 0
//!   fails outright;
//! - the p-value from statrs' χ² survival function, compared against the Šidák-corrected
//!   significance `1 − (1 − α)^(1/m)` for the `m` tests of a group, `α = 0.01`.
use brdf::Sampler;
use brdf::quadrature::GaussLegendre;
use glam::{UVec2, Vec2, Vec3};
use statrs::distribution::{ChiSquared, ContinuousCDF};

pub const SAMPLES: u32 = 1_000_000;
/// Odd resolutions (Mitsuba 3: odd sizes avoid cell edges on symmetry planes).
pub const N_THETA: usize = 45;
pub const N_PHI: usize = 91;
/// GL nodes per cell per axis. The densities are smooth within a cell except at kinks
/// of `max(0, cos)`; 6² nodes integrate a cell to ~1e-6 relative, far below the
/// 1/√count ≈ 1e-3 statistical resolution of the largest cells.
const QUAD: usize = 6;
pub const ALPHA: f64 = 0.01;
/// Pooling threshold (pbrt-v4, Mitsuba 3).
const MIN_EXPECTED: f64 = 5.0;

/// Per-test significance after the Šidák correction for `m` tests.
pub fn sidak(m: usize) -> f64 {
    1.0 - (1.0 - ALPHA).powf(1.0 / m as f64)
}

#[derive(Debug)]
pub struct Chi2 {
    pub statistic: f64,
    pub dof: usize,
    pub p_value: f64,
    pub pooled_cells: usize,
    pub none_observed: u64,
    pub none_expected: f64,
}

/// Run the test for a sampler `sample(uc, u) -> Option<direction>` with density `pdf`
/// (per solid angle) on the cap `θ ≤ theta_max` about `z`. `Err` on an impossible
/// sample (the outright failures above).
pub fn chi2_directions(
    theta_max: f64,
    seed: u64,
    mut sample: impl FnMut(f32, Vec2) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f64,
) -> Result<Chi2, String> {
    let cells = N_THETA * N_PHI;
    let dtheta = theta_max / N_THETA as f64;
    let dphi = std::f64::consts::TAU / N_PHI as f64;
    let cell_of = |w: Vec3| -> Option<usize> {
        let theta = f64::from(w.z.clamp(-1.0, 1.0)).acos();
        let mut phi = f64::from(w.y).atan2(f64::from(w.x));
        if phi < 0.0 {
            phi += std::f64::consts::TAU;
        }
        let i = (theta / dtheta) as usize;
        let j = ((phi / dphi) as usize).min(N_PHI - 1);
        // theta == theta_max exactly (e.g. a cone's rim) belongs to the last row.
        let i = if i == N_THETA && theta <= theta_max {
            N_THETA - 1
        } else {
            i
        };
        (i < N_THETA).then_some(i * N_PHI + j)
    };

    let mut observed = vec![0u64; cells];
    let mut none = 0u64;
    let mut rng = brdf::PcgSampler::new(seed);
    for k in 0..SAMPLES {
        rng.start_pixel_sample(UVec2::ZERO, k);
        let uc = rng.next_1d();
        let u = rng.next_2d();
        match sample(uc, u) {
            None => none += 1,
            Some(w) => {
                // 1e-4: a unit vector from f32 warps is within a few ulps of length 1.
                if !w.is_finite() || (w.length() - 1.0).abs() > 1e-4 {
                    return Err(format!("sample {k}: not a unit direction: {w}"));
                }
                match cell_of(w) {
                    Some(c) => observed[c] += 1,
                    None => {
                        return Err(format!(
                            "sample {k}: {w} outside the domain θ ≤ {theta_max}"
                        ));
                    }
                }
            }
        }
    }

    let gl = GaussLegendre::new(QUAD);
    let n = f64::from(SAMPLES);
    let mut expected = vec![0.0f64; cells];
    for i in 0..N_THETA {
        for j in 0..N_PHI {
            let (t0, p0) = (i as f64 * dtheta, j as f64 * dphi);
            let integral = gl.integrate(t0, t0 + dtheta, |t| {
                let (st, ct) = t.sin_cos();
                st * gl.integrate(p0, p0 + dphi, |p| {
                    let w = Vec3::new((st * p.cos()) as f32, (st * p.sin()) as f32, ct as f32);
                    pdf(w)
                })
            });
            expected[i * N_PHI + j] = n * integral;
        }
    }
    let total: f64 = expected.iter().sum();
    // A slightly negative remainder is quadrature error on a density that integrates to 1.
    let none_expected = (n - total).max(0.0);
    for (c, (&o, &e)) in observed.iter().zip(&expected).enumerate() {
        if o > 0 && e <= 0.0 {
            return Err(format!(
                "{o} samples in cell {c} (θ row {}, φ col {}) whose pdf is 0",
                c / N_PHI,
                c % N_PHI
            ));
        }
    }
    let mut pairs: Vec<(f64, u64)> = expected.into_iter().zip(observed).collect();
    pairs.push((none_expected, none));
    chi2_from_counts(&pairs).map(|(statistic, dof, p_value, pooled_cells)| Chi2 {
        statistic,
        dof,
        p_value,
        pooled_cells,
        none_observed: none,
        none_expected,
    })
}

/// Pearson's statistic over `(expected, observed)` cells with pooling; returns
/// `(statistic, dof, p, pooled cells)`.
pub fn chi2_from_counts(cells: &[(f64, u64)]) -> Result<(f64, usize, f64, usize), String> {
    let (mut stat, mut used) = (0.0f64, 0usize);
    let (mut pool_e, mut pool_o, mut pooled) = (0.0f64, 0u64, 0usize);
    for &(e, o) in cells {
        if e < MIN_EXPECTED {
            pool_e += e;
            pool_o += o;
            pooled += 1;
        } else {
            stat += (o as f64 - e).powi(2) / e;
            used += 1;
        }
    }
    if pool_e > 0.0 {
        stat += (pool_o as f64 - pool_e).powi(2) / pool_e;
        used += 1;
    } else if pool_o > 0 {
        return Err(format!("{pool_o} samples where the pdf integrates to 0"));
    }
    if used < 2 {
        return Err("fewer than two cells: nothing to test".into());
    }
    let dof = used - 1;
    let p = ChiSquared::new(dof as f64)
        .map_err(|e| e.to_string())?
        .sf(stat);
    Ok((stat, dof, p, pooled))
}
