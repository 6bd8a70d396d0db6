//! Where the lecture's discrete model and the integral form meet, and where the
//! naive hemisphere estimator converges.

use render::{IntegratorKind, RenderSettings, SamplerKind, Strategy};

use crate::common::{Z, load, pixels, region_mean, render};

/// Point lights, k = 0, Ia = 0, Kd = ρ/π, Km = 0: `discrete` equals `direct` to
/// float precision per pixel (both use the same jittered positions: the jitter is
/// the first 2D sample of every pixel sample). Tolerance: 1e-5 relative (f32
/// rounding of a handful of products and sums) plus 1e-7 absolute.
#[test]
fn discrete_equals_direct_for_point_lights() {
    for name in [
        "lecture-point.gltf",
        "cornell-box-point.gltf",
        "sphere-inside-point.gltf",
    ] {
        let scene = load(name);
        let base = RenderSettings {
            width: Some(32),
            height: Some(24),
            spp: 2,
            seed: 3,
            ..Default::default()
        };
        let d = render(
            &scene,
            &RenderSettings {
                integrator: IntegratorKind::Discrete,
                ..base.clone()
            },
        );
        let i = render(
            &scene,
            &RenderSettings {
                integrator: IntegratorKind::Direct,
                ..base.clone()
            },
        );
        let (a, b) = (d.film.layer("").unwrap(), i.film.layer("").unwrap());
        let mut worst = 0.0f32;
        for (x, y) in a.data.iter().zip(&b.data) {
            let tol = 1e-5 * x.abs().max(y.abs()) + 1e-7;
            worst = worst.max((x - y).abs() / (x.abs().max(y.abs()) + 1e-7));
            assert!((x - y).abs() <= tol, "{name}: discrete {x} vs direct {y}");
        }
        eprintln!("{name}: discrete vs direct worst relative difference {worst:.2e}");
    }
}

/// Hemisphere sampling (uniform, cosine, BRDF) converges to `direct` on the
/// area-lit Cornell box: the image means agree within Z·σ̂ (σ̂ from both
/// renders), and the RMSE against a `direct` reference falls as N^(−1/2): the MSE
/// at N and 4N, minus the reference's own variance (known from its variance
/// layer), have the ratio 4 within Z standard errors of that ratio (the s.e. of
/// each MSE is sd(e²)/√P over the P pixels, measured).
#[test]
fn hemisphere_converges_to_direct() {
    let scene = load("cornell-box.gltf");
    let base = RenderSettings {
        width: Some(24),
        height: Some(24),
        seed: 11,
        sampler: SamplerKind::Independent,
        ..Default::default()
    };
    let reference = render(
        &scene,
        &RenderSettings {
            integrator: IntegratorKind::Direct,
            spp: 1024,
            ..base.clone()
        },
    );
    let (mr, ser, _) = region_mean(&reference.film, 0, |_, _| true);
    let ref_px = pixels(&reference.film, 0);
    for strategy in [Strategy::Uniform, Strategy::Cosine, Strategy::Brdf] {
        let mut mse = Vec::new();
        for (k, spp) in [(0u64, 256u32), (1, 1024)] {
            let s = RenderSettings {
                integrator: IntegratorKind::Hemisphere,
                strategy,
                spp,
                seed: 100 + k,
                ..base.clone()
            };
            let out = render(&scene, &s);
            let (m, se, _) = region_mean(&out.film, 0, |_, _| true);
            eprintln!(
                "hemisphere {strategy:?} {spp} spp: mean {m:.5} ± {se:.1e}; direct {mr:.5} ± {ser:.1e}"
            );
            assert!(
                (m - mr).abs() <= Z * (se * se + ser * ser).sqrt(),
                "{strategy:?} {spp}: {m} vs {mr}"
            );
            let px = pixels(&out.film, 0);
            let p = px.len() as f64;
            let e2: Vec<f64> = px
                .iter()
                .zip(&ref_px)
                .map(|(a, r)| (a.0 - r.0).powi(2) - r.1)
                .collect();
            let mean = e2.iter().sum::<f64>() / p;
            let sd = (e2.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (p - 1.0)).sqrt();
            mse.push((mean, sd / p.sqrt()));
        }
        let ratio = mse[0].0 / mse[1].0;
        let se_ratio =
            ratio * ((mse[0].1 / mse[0].0).powi(2) + (mse[1].1 / mse[1].0).powi(2)).sqrt();
        eprintln!(
            "hemisphere {strategy:?}: MSE(256)/MSE(1024) = {ratio:.3} ± {se_ratio:.3} (expect 4)"
        );
        assert!(
            (ratio - 4.0).abs() <= Z * se_ratio,
            "{strategy:?}: MSE ratio {ratio} ± {se_ratio}"
        );
    }
}
