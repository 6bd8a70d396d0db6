//! The hemisphere estimator against closed forms and the quadrature oracle, strategies
//! against each other, convergence rates and variance orderings.
//!
//! Tolerances. An estimate of `n` i.i.d. samples has standard error `σ/√n`; by the
//! CLT `|mean − truth| ≤ 4·s.e.` fails with probability ≈ 6·10⁻⁵ per channel. The
//! seeds are fixed, so a pass is reproducible; the bound is not tuned to the seed.
//! `ROUNDING` adds the f32 rounding of `eval` (~1e-7 relative per sample) so that
//! zero-variance estimators are judged by their rounding error, not by 0.
use crate::util::dir;
use brdf::hemisphere::Integrand;
use brdf::{
    BlinnNorm, BlinnPhong, Bsdf, DirectionDistribution, Estimate, Heuristic, Lambert, PcgSampler,
    PhongMirror, Sampler, SobolSampler, Strategy, UniformCone,
};
use glam::{UVec2, Vec3};

/// Relative allowance for f32 rounding in an estimate (~10 ulps of accumulated error).
const ROUNDING: f32 = 1e-6;

fn strategies<'a>(light: &'a dyn DirectionDistribution) -> Vec<(&'static str, Strategy<'a>)> {
    vec![
        ("uniform", Strategy::Uniform),
        ("cosine", Strategy::Cosine),
        ("bsdf", Strategy::Bsdf),
        ("light", Strategy::Light(light)),
        (
            "mis-balance",
            Strategy::Mis {
                light,
                heuristic: Heuristic::Balance,
            },
        ),
        (
            "mis-power",
            Strategy::Mis {
                light,
                heuristic: Heuristic::Power,
            },
        ),
    ]
}

fn within(name: &str, e: &Estimate, truth: Vec3) {
    let tol = 4.0 * e.std_error + ROUNDING * truth.abs();
    eprintln!(
        "{name}: mean {:.6} truth {:.6} s.e. {:.6} ({:.2} s.e.)",
        e.mean,
        truth,
        e.std_error,
        ((e.mean - truth) / e.std_error.max(Vec3::splat(1e-30)))
            .abs()
            .max_element()
    );
    assert!(
        (e.mean - truth).abs().cmple(tol).all(),
        "{name}: {} vs {truth} (tolerance {tol})",
        e.mean
    );
}

/// Pairwise agreement within 4 combined standard errors.
fn agree(what: &str, es: &[(&str, Estimate)]) {
    for (i, (na, a)) in es.iter().enumerate() {
        for (nb, b) in &es[i + 1..] {
            let se = (a.std_error * a.std_error + b.std_error * b.std_error).powf(0.5);
            let tol = 4.0 * se + ROUNDING * a.mean.abs().max(b.mean.abs());
            assert!(
                (a.mean - b.mean).abs().cmple(tol).all(),
                "{what}: {na} {} vs {nb} {}",
                a.mean,
                b.mean
            );
        }
    }
}

const N: u32 = 1 << 16;

#[test]
fn white_furnace_gives_rho_for_every_strategy() {
    let rho = Vec3::new(0.3, 0.6, 0.9);
    let m = Lambert::new(rho);
    // The "light" here is the whole hemisphere (a cone of half-angle π/2).
    let sky = UniformCone::new(Vec3::Z, std::f32::consts::FRAC_PI_2);
    for wo in [dir(0.0, 0.0), dir(1.2, 0.5)] {
        let it = Integrand::new(&m, wo, |_| Vec3::ONE);
        for (name, st) in strategies(&sky) {
            let e = it.estimate(st, &mut PcgSampler::new(7), UVec2::ZERO, N);
            within(&format!("furnace {name}"), &e, rho);
            if name == "cosine" || name == "bsdf" {
                // f·cos/pdf = (ρ/π)·cos θ/(cos θ/π) = ρ for every sample: zero variance.
                assert!(
                    e.std_error.cmple(ROUNDING * rho).all(),
                    "{name}: s.e. {} not 0",
                    e.std_error
                );
            }
            if name == "uniform" {
                // Y = 2ρ cos θ, cos θ ~ U(0,1): σ² = ρ²/3. The sample variance has relative
                // s.e. √((κ−1)/n) with kurtosis κ = 9/5, i.e. 0.35 % at n = 2¹⁶; allow 5×.
                let ratio = e.variance() / (rho * rho / 3.0);
                eprintln!("furnace uniform: variance / (ρ²/3) = {ratio:.4}");
                assert!((ratio - Vec3::ONE).abs().max_element() < 5.0 * (0.8f32 / N as f32).sqrt());
            }
        }
    }
}

/// A sphere of angular radius `delta` at the zenith with radiance `l`.
fn sphere_light(delta: f32, l: Vec3) -> impl Fn(Vec3) -> Vec3 {
    let c = delta.cos();
    move |wi: Vec3| if wi.z >= c { l } else { Vec3::ZERO }
}

#[test]
fn spherical_light_lambert_is_rho_l_sin2_delta_for_every_strategy() {
    let rho = Vec3::new(0.25, 0.5, 0.75);
    let l = Vec3::new(2.0, 1.0, 0.5);
    let m = Lambert::new(rho);
    for delta in [0.15f32, 0.6, 1.2] {
        let light = UniformCone::new(Vec3::Z, delta);
        // ∫_cone (ρ/π) L cos θ dω = 2ρL ∫₀^δ cos θ sin θ dθ = ρ L sin²δ.
        let truth = rho * l * delta.sin().powi(2);
        let it = Integrand::new(&m, dir(0.5, 1.0), sphere_light(delta, l));
        let mut all = Vec::new();
        for (name, st) in strategies(&light) {
            let e = it.estimate(st, &mut PcgSampler::new(11), UVec2::new(1, 2), N);
            within(&format!("sphere δ={delta} lambert {name}"), &e, truth);
            all.push((name, e));
        }
        agree(&format!("sphere δ={delta} lambert"), &all);
    }
}

#[test]
fn phong_lobes_match_the_quadrature_oracle_for_every_strategy() {
    let km = Vec3::new(0.8, 0.6, 0.4);
    let models: Vec<(&str, Box<dyn Bsdf>)> = vec![
        ("mirror s=20", Box::new(PhongMirror::new(km, 20.0))),
        ("mirror s=200", Box::new(PhongMirror::new(km, 200.0))),
        (
            "blinn s=50",
            Box::new(BlinnPhong::new(km, 50.0, BlinnNorm::Exact)),
        ),
    ];
    let delta = 0.4f32;
    let light = UniformCone::new(Vec3::Z, delta);
    for (name, m) in &models {
        // wo at 15°: the mirror direction is inside the light (δ = 23°), part of the
        // lobe is not — the integrand is smooth within the cap, zero outside it.
        let it = Integrand::new(m.as_ref(), dir(0.26, 0.0), sphere_light(delta, Vec3::ONE));
        // The oracle integrates only the cap θ ≤ δ, where the integrand is smooth;
        // doubling its resolution changes it by < 1e-6 relative (checked).
        let q = it.quadrature_band(0.0, f64::from(delta), 96, 384);
        let q2 = it.quadrature_band(0.0, f64::from(delta), 192, 768);
        assert!(
            (q - q2).abs().max_element() < 1e-6 * q.max_element(),
            "{name}: oracle not converged {q} vs {q2}"
        );
        let truth = q.as_vec3();
        let mut all = Vec::new();
        for (sname, st) in strategies(&light) {
            let e = it.estimate(st, &mut PcgSampler::new(13), UVec2::new(4, 4), N);
            within(&format!("sphere δ={delta} {name} {sname}"), &e, truth);
            all.push((sname, e));
        }
        agree(name, &all);
    }
}

/// Least-squares slope of `ln y` against `ln x`.
fn slope(xs: &[f64], ys: &[f64]) -> f64 {
    let (lx, ly): (Vec<f64>, Vec<f64>) = xs.iter().zip(ys).map(|(x, y)| (x.ln(), y.ln())).unzip();
    let n = lx.len() as f64;
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx).powi(2)).sum();
    sxy / sxx
}

/// RMSE over `REPLICATES` independent replicates (pixels) for each sample count.
fn rmse_curve<S: Sampler>(mut sampler: S, counts: &[u32]) -> Vec<f64> {
    const REPLICATES: u32 = 256;
    let rho = Vec3::splat(0.5);
    let m = Lambert::new(rho);
    let delta = 0.7f32;
    let truth = f64::from(0.5 * delta.sin().powi(2));
    let it = Integrand::new(&m, dir(0.3, 0.0), sphere_light(delta, Vec3::ONE));
    counts
        .iter()
        .map(|&n| {
            let mse: f64 = (0..REPLICATES)
                .map(|r| {
                    let e = it.estimate(Strategy::Cosine, &mut sampler, UVec2::new(r, 17), n);
                    (f64::from(e.mean.y) - truth).powi(2)
                })
                .sum::<f64>()
                / f64::from(REPLICATES);
            mse.sqrt()
        })
        .collect()
}

/// RMSE ∝ N^(−1/2) for independent samples, faster for scrambled Sobol.
///
/// Tolerance: the MSE at each N is a mean of R = 256 squared errors; for roughly
/// Gaussian errors (kurtosis 3) its relative s.e. is √(2/R), so RMSE has relative s.e.
/// √(1/(2R)) ≈ 0.044 and `ln RMSE` s.d. ≈ 0.044. The least-squares slope over 5 points
/// spaced ln 4 apart then has s.d. 0.044/√(Σ(x − x̄)²) = 0.044/4.38 ≈ 0.010: the
/// issue's ±0.1 is 10 s.d.
/// For Owen-scrambled Sobol and an integrand with a discontinuity along a curve
/// (the light's rim) the RMSE falls as N^(−3/4) (Owen 1997, "Scrambled net variance
/// for integrals of smooth functions"; He & Owen 2015 for discontinuous ones); we
/// require a slope below −0.6, i.e. clearly steeper than −1/2.
#[test]
fn rmse_slopes_pcg_half_sobol_steeper() {
    let counts = [16u32, 64, 256, 1024, 4096];
    let xs: Vec<f64> = counts.iter().map(|&n| f64::from(n)).collect();
    let pcg = rmse_curve(PcgSampler::new(99), &counts);
    let sobol = rmse_curve(SobolSampler::new(99), &counts);
    let (sp, ss) = (slope(&xs, &pcg), slope(&xs, &sobol));
    eprintln!("RMSE pcg {pcg:?} slope {sp:.3}");
    eprintln!("RMSE sobol {sobol:?} slope {ss:.3}");
    assert!((sp + 0.5).abs() <= 0.1, "PCG slope {sp}");
    assert!(
        ss < -0.6 && ss < sp - 0.1,
        "Sobol slope {ss} not steeper than PCG {sp}"
    );
}

/// Variance of strategy `a` is below that of `b`, beyond the uncertainty of the
/// variance estimates. For samples bounded by `|Y − μ| ≤ M`, the sample variance s²
/// has `Var(s²) ≈ (μ₄ − σ⁴)/n ≤ M²σ²/n`, i.e. relative s.e. ≤ `M/(σ√n)`; we require
/// the two variances to be separated by 5 such s.e. each.
fn var_below(what: &str, a: &Estimate, ma: f32, b: &Estimate, mb: f32) {
    let (va, vb) = (a.variance().y, b.variance().y);
    let n = a.samples as f32;
    let ra = ma / (va.sqrt() * n.sqrt());
    let rb = mb / (vb.sqrt() * n.sqrt());
    eprintln!(
        "{what}: variance {va:.4e} vs {vb:.4e} (ratio {:.3e}; rel. s.e. bounds {ra:.3}, {rb:.3})",
        va / vb
    );
    assert!(
        va * (1.0 + 5.0 * ra) < vb * (1.0 - 5.0 * rb).max(0.0),
        "{what}: {va} not below {vb}"
    );
}

#[test]
fn cosine_beats_uniform_for_lambert() {
    let rho = Vec3::splat(0.8);
    let m = Lambert::new(rho);
    // A smooth sky, brighter towards the zenith: Lᵢ = 1 + cos θ ∈ [1, 2].
    let it = Integrand::new(&m, dir(0.4, 0.0), |wi: Vec3| Vec3::splat(1.0 + wi.z));
    let u = it.estimate(Strategy::Uniform, &mut PcgSampler::new(3), UVec2::ZERO, N);
    let c = it.estimate(Strategy::Cosine, &mut PcgSampler::new(3), UVec2::ZERO, N);
    // Bounds of Y: uniform 2πf·cos·Lᵢ ≤ 2ρ·2; cosine ρ·Lᵢ ≤ 2ρ.
    var_below(
        "lambert sky: cosine vs uniform",
        &c,
        2.0 * 0.8,
        &u,
        4.0 * 0.8,
    );
}

#[test]
fn bsdf_sampling_beats_cosine_for_sharp_lobes() {
    let km = Vec3::splat(0.9);
    for (name, m, s) in [
        (
            "mirror s=50",
            Box::new(PhongMirror::new(km, 50.0)) as Box<dyn Bsdf>,
            50.0f32,
        ),
        ("mirror s=500", Box::new(PhongMirror::new(km, 500.0)), 500.0),
        (
            "blinn s=100",
            Box::new(BlinnPhong::new(km, 100.0, BlinnNorm::Exact)),
            100.0,
        ),
    ] {
        let it = Integrand::new(m.as_ref(), dir(0.5, 0.0), |wi: Vec3| {
            Vec3::splat(1.0 + 0.5 * wi.x)
        });
        let b = it.estimate(Strategy::Bsdf, &mut PcgSampler::new(5), UVec2::ZERO, N);
        let c = it.estimate(Strategy::Cosine, &mut PcgSampler::new(5), UVec2::ZERO, N);
        // Bounds of Y with Lᵢ ≤ 1.5 and cos ≤ 1. Cosine: Y = π·f·Lᵢ ≤ π·Km·c(s)·1.5.
        // BSDF, mirror: f/pdf = Km·(s+2)/(s+1). BSDF, half-vector:
        // f/pdf = Km·c(s)·2π·4(wo·H)/(s+1) ≤ Km·c(s)·8π/(s+1).
        let (c_s, f_over_pdf) = if name.starts_with("blinn") {
            let c = BlinnNorm::Exact.factor(s);
            (c, c * 8.0 * std::f32::consts::PI / (s + 1.0))
        } else {
            (brdf::phong::mirror_normalization(s), (s + 2.0) / (s + 1.0))
        };
        let mc = std::f32::consts::PI * 0.9 * c_s * 1.5;
        let mb = 0.9 * f_over_pdf * 1.5;
        var_below(&format!("{name}: bsdf vs cosine"), &b, mb, &c, mc);
    }
}
