//! `render compare`: the lecture's discrete model and an integral form of the
//! same scene, same camera, same samples, in one film.
//!
//! Layers: the integral's beauty and its AOVs (`albedo`, `N`, `Z`, `variance`,
//! `samples`) as in a normal render, plus `discrete.{R,G,B,A,samples}`,
//! `integral.{R,G,B,A,samples}` (each render's own sample counts) and
//! `diff.{R,G,B}` = integral − discrete.
//! Metrics rows: `discrete` and `integral` against zero (mean = the layer's mean,
//! RMSE = its RMS value, max abs = its largest value, relMSE 0), and `diff` =
//! integral against the discrete reference (see [`crate::metrics`]).

use std::time::Instant;

use bvh_scene::Scene;

use crate::film::{Film, Layer};
use crate::metrics::{LayerMetrics, layer_metrics};
use crate::renderer::{
    Pass, RenderControl, RenderError, RenderOutput, RenderStats, RenderStatus, SampleCount,
    prepare, progress_of, stop_test, thread_pool, waves,
};
use crate::settings::{IntegratorKind, RenderSettings};

/// The compare film, its metrics and the statistics of both renders.
#[derive(Clone, Debug)]
pub struct CompareOutput {
    pub film: Film,
    pub metrics: Vec<LayerMetrics>,
    /// Summed over both renders (status partial if either was).
    pub stats: RenderStats,
    pub discrete_stats: RenderStats,
    pub integral_stats: RenderStats,
}

/// Renders `discrete` and `against` (an integral form) and assembles the
/// layers. The two renders alternate wave by wave ([`crate::renderer::waves`]:
/// the discrete form's first 8 samples of every pixel, the integral's, then
/// the next wave of each), so a cancelled or timed-out compare has both
/// images over the whole frame, at the same samples but for the wave that was
/// running; a time limit bounds both together.
pub fn compare(
    scene: &Scene,
    settings: &RenderSettings,
    against: IntegratorKind,
    control: &RenderControl,
) -> Result<CompareOutput, RenderError> {
    let prepared = prepare(scene, settings)?;
    let start = Instant::now();
    let deadline = settings.time_limit.map(|d| start + d);
    let stopped = stop_test(&control.cancel, deadline);
    let pool = thread_pool(settings.threads)?;
    let mut discrete = Pass::new(&prepared, settings, IntegratorKind::Discrete);
    let mut integral = Pass::new(&prepared, settings, against);
    // One progress for both renders: samples of either over both totals.
    let count = SampleCount::new(progress_of(control), discrete.total() + integral.total());
    'waves: for wave in waves(settings.spp) {
        for pass in [&mut discrete, &mut integral] {
            if stopped(Instant::now()) {
                break 'waves;
            }
            pass.wave(&pool, wave.clone(), &stopped, &|samples| count.add(samples));
        }
    }
    let (discrete, integral) = (discrete.finish(), integral.finish());
    let d = &discrete.film.layers[0];
    let i = &integral.film.layers[0];
    let mut film = integral.film.clone();
    // A render's beauty (R, G, B, A) under `name`, with its pixels' sample
    // counts (after a stop the discrete form may be a wave ahead).
    let with_samples = |out: &RenderOutput, name: &str| {
        let rgba = &out.film.layers[0];
        let counts = out.film.layer("samples").map(|l| l.data.as_slice());
        let mut l = Layer::zeros(name, &["R", "G", "B", "A", "samples"], rgba.data.len() / 4);
        for (p, px) in l.data.chunks_exact_mut(5).enumerate() {
            px[..4].copy_from_slice(rgba.pixel(p));
            px[4] = counts.and_then(|c| c.get(p).copied()).unwrap_or(0.0);
        }
        l
    };
    let n = d.data.len() / 4;
    let mut diff = Layer::zeros("diff", &["R", "G", "B"], n);
    for p in 0..n {
        for c in 0..3 {
            diff.data[p * 3 + c] = i.data[p * 4 + c] - d.data[p * 4 + c];
        }
    }
    film.layers.push(with_samples(&discrete, "discrete"));
    film.layers.push(with_samples(&integral, "integral"));
    film.layers.push(diff);
    let zero = Layer::zeros("", &["R", "G", "B", "A"], n);
    let mut m_d = layer_metrics("discrete", &zero, d);
    let mut m_i = layer_metrics("integral", &zero, i);
    m_d.rel_mse = 0.0;
    m_i.rel_mse = 0.0;
    let m_diff = layer_metrics("diff", d, i);
    let mut stats = integral.stats.clone();
    stats.seconds += discrete.stats.seconds;
    stats.samples += discrete.stats.samples;
    stats.rays += discrete.stats.rays;
    stats.nonfinite_dropped += discrete.stats.nonfinite_dropped;
    if discrete.stats.status == RenderStatus::Partial {
        stats.status = RenderStatus::Partial;
    }
    let mut warnings = prepared.warnings.clone();
    warnings.extend(discrete.stats.warnings.iter().cloned());
    warnings.extend(integral.stats.warnings.iter().cloned());
    stats.warnings = warnings;
    Ok(CompareOutput {
        film,
        metrics: vec![m_d, m_i, m_diff],
        stats,
        discrete_stats: discrete.stats,
        integral_stats: integral.stats,
    })
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    use super::*;
    use crate::film::Film;

    /// The two renders alternate wave by wave: a compare cancelled (from its
    /// progress callback) once the discrete form's second wave is done, the
    /// integral's second not started (8 + 8 + 8 samples of every pixel), has
    /// the discrete layer of a complete 16-spp compare and the integral
    /// layers of a complete 8-spp one, bit for bit, and is marked partial.
    /// It fails if the renders run one after the other (the integral layer
    /// would be empty) or if a wave is split between them.
    #[test]
    fn the_two_renders_alternate_wave_by_wave() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenes/lecture-point.gltf");
        let scene = Scene::load(&path, &bvh_scene::LoadOptions::default()).expect("scene");
        let settings = RenderSettings {
            width: Some(40),
            height: Some(24),
            spp: 1000,
            threads: Some(2),
            ..RenderSettings::default()
        };
        let area = 40 * 24;
        let cancel = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&cancel);
        let control = RenderControl {
            cancel,
            progress: Some(Box::new(move |done, _| {
                if done >= 3 * 8 * area {
                    flag.store(true, Ordering::Relaxed);
                }
            })),
        };
        let against = IntegratorKind::Path;
        let stopped = compare(&scene, &settings, against, &control).expect("compare");
        let at = |spp: u32| {
            let s = RenderSettings {
                spp,
                ..settings.clone()
            };
            compare(&scene, &s, against, &RenderControl::default()).expect("compare")
        };
        let (eight, sixteen) = (at(8), at(16));
        assert_eq!(stopped.stats.status, RenderStatus::Partial);
        assert_eq!(stopped.discrete_stats.samples, 16 * area);
        assert_eq!(stopped.integral_stats.samples, 8 * area);
        let bits = |f: &Film, name: &str| -> Vec<u32> {
            let l = f.layer(name).unwrap_or_else(|| panic!("layer {name}"));
            l.data.iter().map(|v| v.to_bits()).collect()
        };
        assert!(bits(&stopped.film, "discrete") == bits(&sixteen.film, "discrete"));
        // Each layer carries its render's own counts.
        let counts = |name: &str| -> Vec<f32> {
            let l = stopped.film.layer(name).expect("layer");
            l.data.chunks_exact(5).map(|px| px[4]).collect()
        };
        assert!(counts("discrete").iter().all(|&n| n == 16.0));
        assert!(counts("integral").iter().all(|&n| n == 8.0));
        for layer in ["integral", "", "samples", "variance"] {
            assert!(
                bits(&stopped.film, layer) == bits(&eight.film, layer),
                "layer {layer:?}"
            );
        }
    }
}
