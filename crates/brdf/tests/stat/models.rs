//! Deterministic properties of every model: reciprocity, non-negativity, the horizon,
//! directional albedo (closed forms, ≤ 1), and the sample/eval/pdf contract.
use crate::util::{dir, models, wo_grid};
use brdf::phong::{blinn_approx_normalization, blinn_exact_normalization};
use brdf::quadrature::integrate_band;
use brdf::{
    BlinnNorm, BlinnPhong, Bsdf, Lambert, LectureMaterial, LobeForm, PcgSampler, PhongMirror,
    Sampler,
};
use glam::{DVec3, UVec2, Vec3};
use std::f64::consts::PI;

/// Random unit directions on the sphere (both hemispheres), fixed seed.
fn directions(n: u32, seed: u64) -> Vec<Vec3> {
    let mut s = PcgSampler::new(seed);
    (0..n)
        .map(|i| {
            s.start_pixel_sample(UVec2::ZERO, i);
            brdf::warp::sample_uniform_sphere(s.next_2d())
        })
        .collect()
}

#[test]
fn reciprocal_non_negative_and_zero_below_horizon() {
    let dirs = directions(400, 1);
    for (name, m) in models() {
        for (k, &a) in dirs.iter().enumerate() {
            for &b in dirs.iter().skip(k % 7).step_by(7) {
                let (fab, fba) = (m.eval(a, b), m.eval(b, a));
                assert!(
                    fab.is_finite() && fab.min_element() >= 0.0,
                    "{name}: f({a}, {b}) = {fab}"
                );
                // 1e-5 relative: the two orders differ only by f32 rounding (dot
                // products summed in another order, normalize of a + b vs b + a).
                let tol = 1e-5 * fab.max_element().max(fba.max_element()).max(1e-6);
                assert!(
                    (fab - fba).abs().max_element() <= tol,
                    "{name}: f({a},{b}) = {fab} ≠ f({b},{a}) = {fba}"
                );
                // eval_pdf is the two calls, bit for bit (both sides of the horizon).
                let (f, p) = m.eval_pdf(a, b);
                assert_eq!(
                    (f, p.to_bits()),
                    (fab, m.pdf(a, b).to_bits()),
                    "{name}: eval_pdf({a}, {b})"
                );
                if a.z <= 0.0 || b.z <= 0.0 {
                    assert_eq!(fab, Vec3::ZERO, "{name}: non-zero below the horizon");
                    assert_eq!(m.pdf(a, b), 0.0, "{name}: pdf below the horizon");
                }
                assert!(m.pdf(a, b) >= 0.0);
            }
        }
    }
}

#[test]
fn sample_contract_holds_for_every_model() {
    let mut s = PcgSampler::new(2);
    for (name, m) in models() {
        let (mut some, mut total) = (0u32, 0u32);
        for (w, &wo) in wo_grid().iter().enumerate() {
            for i in 0..2000 {
                s.start_pixel_sample(UVec2::new(w as u32, 0), i);
                let (uc, u) = (s.next_1d(), s.next_2d());
                total += 1;
                if let Some(x) = m.sample(wo, uc, u) {
                    some += 1;
                    assert!(x.pdf > 0.0 && x.pdf.is_finite(), "{name}: pdf {}", x.pdf);
                    assert!(x.wi.z > 0.0, "{name}: wi below the horizon");
                    // 1e-5: warps produce unit vectors to a few f32 ulps.
                    assert!(
                        (x.wi.length() - 1.0).abs() < 1e-5,
                        "{name}: |wi| = {}",
                        x.wi.length()
                    );
                    assert_eq!(x.f, m.eval(wo, x.wi), "{name}: f ≠ eval");
                    assert_eq!(x.pdf, m.pdf(wo, x.wi), "{name}: pdf ≠ pdf()");
                }
            }
            // Below the horizon nothing is sampled.
            let below = Vec3::new(wo.x, wo.y, -wo.z.max(0.01)).normalize();
            assert!(
                m.sample(below, 0.3, glam::Vec2::new(0.4, 0.6)).is_none(),
                "{name}: sampled for wo below"
            );
        }
        eprintln!("contract {name}: {some}/{total} samples returned");
        assert!(some > total / 4, "{name}: sample almost never succeeds");
    }
}

/// Directional albedo `∫ f(wo, wi) cos θᵢ dωᵢ` by quadrature over the hemisphere in
/// the normal's frame (the horizon is the domain's edge, so the integrand has no kink
/// inside it). `n_theta` GL nodes in θ and `2·n_theta` in φ; [`resolution`] picks
/// enough to resolve a lobe of width ~1/√s; the normal-incidence closed forms below
/// check this very quadrature to `QUAD_TOL`.
fn albedo(m: &dyn Bsdf, wo: Vec3, n_theta: usize) -> DVec3 {
    integrate_band(0.0, PI / 2.0, n_theta, 2 * n_theta, |wi| {
        m.eval(wo, wi) * wi.z
    })
}

/// Nodes for a lobe of exponent `s`: the node spacing (π/2)/n must be well below the
/// lobe width ~1/√s: `n = 48 + 12√s` gives ≥ 7 nodes per lobe width for every `s`.
fn resolution(s: f32) -> usize {
    48 + (12.0 * s.sqrt()) as usize
}

/// The quadrature resolves the albedo to this relative accuracy (checked at normal
/// incidence against the closed forms, for every `s` used).
const QUAD_TOL: f64 = 1e-4;

const EXPONENTS: [f32; 7] = [0.0, 1.0, 5.0, 20.0, 100.0, 300.0, 1000.0];

#[test]
fn lambert_albedo_is_exactly_rho() {
    let rho = Vec3::new(0.2, 0.5, 0.9);
    let m = Lambert::new(rho);
    for wo in wo_grid() {
        let a = albedo(&m, wo, 32);
        assert!(
            (a - rho.as_dvec3()).abs().max_element() < 1e-5,
            "wo {wo}: {a} vs {rho}"
        );
    }
}

#[test]
fn normal_incidence_closed_forms_and_approximation_overshoot() {
    for s in EXPONENTS {
        // Mirror lobe: ∫ (s+2)/(2π) cosˢθ cosθ dω = 1 at wo = N.
        let mirror = albedo(&PhongMirror::new(Vec3::ONE, s), Vec3::Z, resolution(s)).x;
        assert!(
            (mirror - 1.0).abs() < QUAD_TOL,
            "mirror s={s}: albedo {mirror}"
        );
        // Half-vector lobe: ∫ cosˢθ_h cosθ dω = 8π(2^(−s/2)+s)/((s+2)(s+4)) (Giesen 2009),
        // so the exact factor gives 1 and the approximation gives approx/exact.
        let exact = albedo(
            &BlinnPhong::new(Vec3::ONE, s, BlinnNorm::Exact),
            Vec3::Z,
            resolution(s),
        )
        .x;
        assert!(
            (exact - 1.0).abs() < QUAD_TOL,
            "blinn exact s={s}: albedo {exact}"
        );
        let approx = albedo(
            &BlinnPhong::new(Vec3::ONE, s, BlinnNorm::Approx),
            Vec3::Z,
            resolution(s),
        )
        .x;
        let ratio =
            blinn_approx_normalization(f64::from(s)) / blinn_exact_normalization(f64::from(s));
        assert!(
            (approx - ratio).abs() < QUAD_TOL * ratio,
            "blinn approx s={s}: {approx} vs {ratio}"
        );
        eprintln!(
            "albedo at normal incidence, s={s}: mirror {mirror:.6}, blinn exact {exact:.6}, approx {approx:.6} \
             (overshoot {:+.3} %)",
            (approx - 1.0) * 100.0
        );
        assert!(
            approx >= 1.0 - QUAD_TOL,
            "the approximation undershoots at s={s}"
        );
    }
    // The approximation's worst overshoot over a fine grid of s (closed form).
    let (worst, at) = (0..100_000)
        .map(|i| {
            let s = f64::from(i) * 0.01;
            (
                blinn_approx_normalization(s) / blinn_exact_normalization(s),
                s,
            )
        })
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
    eprintln!(
        "(s+8)/(8π) overshoots the exact factor by at most {:.3} % at s = {at}",
        (worst - 1.0) * 100.0
    );
    assert!(
        worst > 1.0 && worst < 1.0753,
        "documented bound 7.53 %: got {worst}"
    );
    for s in [0.0f64, 1e-3, 1.0, 8.76, 1e3, 1e6] {
        assert!(
            blinn_approx_normalization(s) >= blinn_exact_normalization(s) * (1.0 - 1e-12),
            "undershoot at s={s}"
        );
    }
}

#[test]
fn normalized_models_have_albedo_at_most_one() {
    let lectures =
        |lobe, s| LectureMaterial::new(Vec3::ZERO, Vec3::splat(0.45), Vec3::splat(0.55), s, lobe);
    let mut worst = (0.0f64, String::new());
    for s in EXPONENTS {
        let normalized: Vec<(String, Box<dyn Bsdf>)> = vec![
            (
                format!("mirror s={s}"),
                Box::new(PhongMirror::new(Vec3::ONE, s)),
            ),
            (
                format!("blinn exact s={s}"),
                Box::new(BlinnPhong::new(Vec3::ONE, s, BlinnNorm::Exact)),
            ),
            (
                format!("lecture mirror s={s}"),
                Box::new(lectures(LobeForm::Mirror, s).physical().material()),
            ),
            (
                format!("lecture half s={s}"),
                Box::new(lectures(LobeForm::HalfVector, s).physical().material()),
            ),
        ];
        for (name, m) in &normalized {
            for deg in (0..90).step_by(10).chain([75, 85, 87, 89]) {
                let wo = dir((deg as f32).to_radians(), 0.7);
                let a = albedo(m.as_ref(), wo, resolution(s)).max_element();
                if a > worst.0 {
                    worst = (a, format!("{name} at {deg}°"));
                }
                assert!(a <= 1.0 + QUAD_TOL, "{name}: albedo {a} > 1 at θo = {deg}°");
            }
        }
    }
    eprintln!(
        "largest albedo of a normalized model on the grid: {:.6} ({})",
        worst.0, worst.1
    );
}

#[test]
fn lecture_physical_clamps_and_reports() {
    let m = LectureMaterial::new(
        Vec3::ZERO,
        Vec3::new(0.8, 0.2, 0.5),
        Vec3::new(0.6, 0.2, 0.5),
        10.0,
        LobeForm::Mirror,
    );
    let p = m.physical();
    match p.clamp {
        brdf::EnergyClamp::Scaled { factor } => {
            assert!(
                (factor - Vec3::new(1.0 / 1.4, 1.0, 1.0))
                    .abs()
                    .max_element()
                    < 1e-6,
                "{factor}"
            );
        }
        brdf::EnergyClamp::Unchanged => panic!("0.8 + 0.6 > 1 not clamped"),
    }
    // The diffuse lobe has ρ = Kd' and the whole albedo at normal incidence is Kd' + Km'.
    let a = albedo(&p.material(), Vec3::Z, resolution(10.0));
    assert!(
        (a - DVec3::new(1.0, 0.4, 1.0)).abs().max_element() < QUAD_TOL,
        "{a}"
    );
}

/// The mixture picks its diffuse lobe with probability `Y(ρ)/(Y(ρ)+Y(Km))`: the share
/// of `Lobe::Diffuse` samples is binomial with that `p` (a glossy pick can still return
/// `None`, so we count picks by `uc` against the samples' lobes: every `uc < p` that
/// yields a sample must be diffuse, every other one glossy).
#[test]
fn mixture_picks_lobes_by_luminance() {
    let kd = Vec3::new(0.5, 0.3, 0.2);
    let km = Vec3::new(0.1, 0.4, 0.3);
    let m = LectureMaterial::new(Vec3::ZERO, kd, km, 20.0, LobeForm::HalfVector)
        .physical()
        .mix;
    let p = brdf::luminance(kd) / (brdf::luminance(kd) + brdf::luminance(km));
    assert!((m.diffuse_probability() - p).abs() < 1e-6);
    let mut s = PcgSampler::new(9);
    let wo = dir(0.4, 0.2);
    let n = 100_000u32;
    let mut diffuse = 0u32;
    for i in 0..n {
        s.start_pixel_sample(UVec2::ZERO, i);
        let (uc, u) = (s.next_1d(), s.next_2d());
        if let Some(x) = m.sample(wo, uc, u) {
            assert_eq!(
                x.lobe == brdf::Lobe::Diffuse,
                uc < p,
                "lobe {:?} for uc {uc}",
                x.lobe
            );
            diffuse += u32::from(x.lobe == brdf::Lobe::Diffuse);
        }
    }
    // Lambert never returns None for wo above the horizon, so the diffuse count is
    // Binomial(n, p): within 4 s.d. = 4√(n p (1−p)).
    let sd = (f64::from(n) * f64::from(p) * (1.0 - f64::from(p))).sqrt();
    let dev = (f64::from(diffuse) - f64::from(n) * f64::from(p)).abs();
    eprintln!(
        "mixture: {diffuse}/{n} diffuse picks, p = {p:.4}, {:.2} s.d.",
        dev / sd
    );
    assert!(dev < 4.0 * sd);
}
