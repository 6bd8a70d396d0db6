//! Chi-square tests of every warp, every model's `sample`, the distributions and the
//! samplers, plus proof that the harness can fail.
use crate::chi2::{ALPHA, SAMPLES, chi2_directions, chi2_from_counts, sidak};
use crate::util::{dir, models};
use brdf::{Bsdf, Distribution1D, Distribution2D, PcgSampler, Sampler, SobolSampler, warp};
use glam::{UVec2, Vec2, Vec3};
use std::f64::consts::{FRAC_PI_2, PI};

/// Run one group of tests (the `wo`s of one model, or one warp) with the Šidák
/// correction over the group; report every p-value.
fn group(name: &str, results: Vec<Result<crate::chi2::Chi2, String>>) {
    let level = sidak(results.len());
    for (k, r) in results.iter().enumerate() {
        match r {
            Ok(c) => {
                eprintln!(
                    "chi2 {name} #{k}: stat {:.1} dof {} p = {:.4} (level {level:.2e}) pooled {} none {}/{:.1}",
                    c.statistic, c.dof, c.p_value, c.pooled_cells, c.none_observed, c.none_expected
                );
                assert!(
                    c.p_value >= level,
                    "{name} #{k}: rejected, p = {:.3e} < {level:.3e}",
                    c.p_value
                );
            }
            Err(e) => panic!("{name} #{k}: {e}"),
        }
    }
}

/// The `wo` of pbrt-v4's test are random; ours are fixed: normal, moderate, grazing.
fn chi2_wos() -> [Vec3; 3] {
    [dir(0.0, 0.0), dir(0.7, 1.3), dir(1.35, 4.0)]
}

#[test]
fn every_model_samples_its_pdf() {
    for (name, m) in models() {
        let rs = chi2_wos()
            .iter()
            .enumerate()
            .map(|(k, &wo)| {
                chi2_directions(
                    FRAC_PI_2,
                    100 + k as u64,
                    |uc, u| m.sample(wo, uc, u).map(|s| s.wi),
                    |wi| f64::from(m.pdf(wo, wi)),
                )
            })
            .collect();
        group(&name, rs);
    }
}

#[test]
fn warps_sample_their_pdfs() {
    group(
        "uniform hemisphere",
        vec![chi2_directions(
            FRAC_PI_2,
            1,
            |_, u| Some(warp::sample_uniform_hemisphere(u)),
            |w| {
                if w.z >= 0.0 {
                    f64::from(warp::uniform_hemisphere_pdf())
                } else {
                    0.0
                }
            },
        )],
    );
    group(
        "cosine hemisphere",
        vec![chi2_directions(
            FRAC_PI_2,
            2,
            |_, u| Some(warp::sample_cosine_hemisphere(u)),
            |w| f64::from(warp::cosine_hemisphere_pdf(w.z)),
        )],
    );
    group(
        "uniform sphere",
        vec![chi2_directions(
            PI,
            3,
            |_, u| Some(warp::sample_uniform_sphere(u)),
            |_| f64::from(warp::uniform_sphere_pdf()),
        )],
    );
    // The cone's rim is the cap's edge, so no cell straddles the discontinuity.
    let cone: Vec<_> = [0.05f32, 0.6, 2.5]
        .iter()
        .enumerate()
        .map(|(k, &delta)| {
            let cm = delta.cos();
            chi2_directions(
                f64::from(delta),
                4 + k as u64,
                |_, u| Some(warp::sample_uniform_cone(cm, u)),
                |w| f64::from(warp::uniform_cone_pdf(w.z, cm)),
            )
        })
        .collect();
    group("uniform cone", cone);
    let phong: Vec<_> = [0.0f32, 1.0, 20.0, 500.0]
        .iter()
        .enumerate()
        .map(|(k, &s)| {
            chi2_directions(
                FRAC_PI_2,
                8 + k as u64,
                |_, u| Some(warp::sample_phong_lobe(s, u)),
                |w| f64::from(warp::phong_lobe_pdf(w.z, s)),
            )
        })
        .collect();
    group("phong lobe about z", phong);
    let blinn: Vec<_> = chi2_wos()
        .iter()
        .enumerate()
        .map(|(k, &wo)| {
            chi2_directions(
                FRAC_PI_2,
                12 + k as u64,
                |_, u| warp::sample_blinn_half_vector(wo, 30.0, u),
                |wi| f64::from(warp::blinn_half_vector_pdf(wo, wi, 30.0)),
            )
        })
        .collect();
    group("blinn half-vector lobe", blinn);
}

/// The proof that the harness can fail: two subtly wrong pdfs must be rejected.
#[test]
fn harness_rejects_wrong_pdfs() {
    // Cosine samples judged against the (normalized) cos^1.1 density.
    let wrong_exponent = chi2_directions(
        FRAC_PI_2,
        20,
        |_, u| Some(warp::sample_cosine_hemisphere(u)),
        |w| {
            let c = f64::from(w.z.max(0.0));
            2.1 / (2.0 * PI) * c.powf(1.1)
        },
    );
    // Half-vector samples judged against p_H without the 1/(4 wo·h) Jacobian.
    let wo = dir(0.9, 0.4);
    let no_jacobian = chi2_directions(
        FRAC_PI_2,
        21,
        |_, u| warp::sample_blinn_half_vector(wo, 30.0, u),
        |wi| {
            let h = (wo + wi).normalize();
            f64::from(warp::phong_lobe_pdf(h.z, 30.0))
        },
    );
    for (name, r) in [("cos^1.1", wrong_exponent), ("no Jacobian", no_jacobian)] {
        match r {
            Ok(c) => {
                eprintln!(
                    "chi2 wrong pdf {name}: stat {:.1} dof {} p = {:.3e}",
                    c.statistic, c.dof, c.p_value
                );
                assert!(
                    c.p_value < ALPHA,
                    "{name}: a wrong pdf was accepted, p = {}",
                    c.p_value
                );
            }
            Err(e) => eprintln!("chi2 wrong pdf {name}: rejected outright: {e}"),
        }
    }
    // A sample where the pdf is zero fails outright.
    let zero_cell = chi2_directions(
        FRAC_PI_2,
        22,
        |_, u| Some(warp::sample_uniform_hemisphere(u)),
        |w| {
            if w.x > 0.0 {
                f64::from(2.0 * warp::uniform_hemisphere_pdf())
            } else {
                0.0
            }
        },
    );
    assert!(
        zero_cell.is_err(),
        "samples in zero-pdf cells went unnoticed"
    );
}

#[test]
fn triangle_samples_are_uniform() {
    // Barycentrics (b1, b2) of the unit right triangle on an n×n grid: cells below the
    // diagonal hold area 1/n², the n diagonal cells exactly half that; the triangle has
    // area 1/2.
    let n = 41usize;
    let mut obs = vec![0u64; n * n];
    let mut rng = PcgSampler::new(30);
    for k in 0..SAMPLES {
        rng.start_pixel_sample(UVec2::ZERO, k);
        let b = warp::sample_uniform_triangle(rng.next_2d());
        let (i, j) = (
            ((b.y * n as f32) as usize).min(n - 1),
            ((b.z * n as f32) as usize).min(n - 1),
        );
        obs[i * n + j] += 1;
    }
    let cells: Vec<(f64, u64)> = (0..n * n)
        .map(|c| {
            let (i, j) = (c / n, c % n);
            let area = match (i + j).cmp(&(n - 1)) {
                std::cmp::Ordering::Less => 1.0,
                std::cmp::Ordering::Equal => 0.5,
                std::cmp::Ordering::Greater => 0.0,
            } / (n * n) as f64;
            (f64::from(SAMPLES) * area * 2.0, obs[c])
        })
        .collect();
    let (stat, dof, p, _) = chi2_from_counts(&cells).unwrap();
    eprintln!("chi2 triangle: stat {stat:.1} dof {dof} p = {p:.4}");
    assert!(p >= ALPHA);
    for &(e, o) in &cells {
        assert!(e > 0.0 || o == 0, "a sample outside the triangle");
    }
}

#[test]
fn distributions_sample_their_pmf_and_pdf() {
    // 1D discrete: multinomial counts against pmf exactly (zero bins must stay empty).
    let f = [0.5f32, 0.0, 3.0, 1.0, 0.0, 0.25, 7.0, 2.0, 0.0, 1.5, 0.1];
    let d = Distribution1D::new(&f);
    let mut obs = vec![0u64; f.len()];
    let mut rng = PcgSampler::new(40);
    for k in 0..SAMPLES {
        rng.start_pixel_sample(UVec2::ZERO, k);
        let s = d.sample_discrete(rng.next_1d());
        assert!(s.pmf > 0.0 && (0.0..1.0).contains(&s.u_remapped));
        obs[s.index] += 1;
    }
    let cells: Vec<(f64, u64)> = (0..f.len())
        .map(|i| (f64::from(SAMPLES) * f64::from(d.pmf(i)), obs[i]))
        .collect();
    let (stat, dof, p1, _) = chi2_from_counts(&cells).unwrap();
    eprintln!("chi2 Distribution1D: stat {stat:.2} dof {dof} p = {p1:.4}");
    for (i, &fi) in f.iter().enumerate() {
        assert!(fi > 0.0 || obs[i] == 0, "zero bin {i} sampled");
    }

    // 2D: a 7×5 "environment map" with a hot spot and empty cells, histogram on a grid
    // 3× finer (odd, aligned with the distribution's cells): expected = pdf × cell area.
    let (w, h) = (7usize, 5usize);
    let vals: Vec<f32> = (0..w * h)
        .map(|i| {
            if i % 6 == 0 {
                0.0
            } else {
                1.0 + (i * 37 % 11) as f32
            }
        })
        .collect();
    let mut vals = vals;
    vals[17] = 80.0;
    let d2 = Distribution2D::new(&vals, w, h);
    let (gw, gh) = (3 * w, 3 * h);
    let mut obs = vec![0u64; gw * gh];
    for k in 0..SAMPLES {
        rng.start_pixel_sample(UVec2::ONE, k);
        let s = d2.sample(rng.next_2d());
        assert!(s.pdf > 0.0 && s.uv.cmplt(Vec2::ONE).all() && s.uv.cmpge(Vec2::ZERO).all());
        let (i, j) = ((s.uv.x * gw as f32) as usize, (s.uv.y * gh as f32) as usize);
        obs[j.min(gh - 1) * gw + i.min(gw - 1)] += 1;
    }
    let cells: Vec<(f64, u64)> = (0..gw * gh)
        .map(|c| {
            let centre = Vec2::new(
                ((c % gw) as f32 + 0.5) / gw as f32,
                ((c / gw) as f32 + 0.5) / gh as f32,
            );
            (
                f64::from(SAMPLES) * f64::from(d2.pdf(centre)) / (gw * gh) as f64,
                obs[c],
            )
        })
        .collect();
    let (stat, dof, p2, _) = chi2_from_counts(&cells).unwrap();
    eprintln!("chi2 Distribution2D: stat {stat:.1} dof {dof} p = {p2:.4}");
    for &(e, o) in &cells {
        assert!(e > 0.0 || o == 0, "zero-pdf cell sampled");
    }
    let level = sidak(2);
    assert!(p1 >= level && p2 >= level, "p1 = {p1}, p2 = {p2}");
}

#[test]
fn samplers_are_uniform() {
    // 2D outputs of both samplers on a 31×31 grid (several dimensions, many pixels).
    // Sobol points are *more* uniform than random: their statistic is far below the
    // dof, which the upper-tail test accepts.
    let n = 31usize;
    let mut ps = Vec::new();
    for (name, mut s) in [
        ("pcg", Box::new(PcgSampler::new(50)) as Box<dyn Sampler>),
        ("sobol", Box::new(SobolSampler::new(50)) as Box<dyn Sampler>),
    ] {
        let mut obs = vec![0u64; n * n];
        let mut total = 0u32;
        for pixel in 0..16u32 {
            for i in 0..(SAMPLES / 64) {
                s.start_pixel_sample(UVec2::new(pixel, 3), i);
                for _ in 0..2 {
                    let u = s.next_2d();
                    assert!(u.cmplt(Vec2::ONE).all() && u.cmpge(Vec2::ZERO).all());
                    obs[(u.y * n as f32) as usize * n + (u.x * n as f32) as usize] += 1;
                }
                let x = s.next_1d();
                assert!((0.0..1.0).contains(&x));
                total += 2;
            }
        }
        let cells: Vec<(f64, u64)> = obs
            .iter()
            .map(|&o| (f64::from(total) / (n * n) as f64, o))
            .collect();
        let (stat, dof, p, _) = chi2_from_counts(&cells).unwrap();
        eprintln!("chi2 sampler {name}: stat {stat:.1} dof {dof} p = {p:.4}");
        ps.push(p);
    }
    assert!(ps.iter().all(|&p| p >= sidak(2)), "{ps:?}");
}
