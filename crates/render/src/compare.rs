//! `render compare`: the lecture's discrete model and an integral form of the
//! same scene, same camera, same samples, in one film.
//!
//! Layers: the integral's beauty and its AOVs (`albedo`, `N`, `Z`, `variance`,
//! `samples`) as in a normal render, plus `discrete.{R,G,B,A}`,
//! `integral.{R,G,B,A}` and `diff.{R,G,B}` = integral − discrete.
//! Metrics rows: `discrete` and `integral` against zero (mean = the layer's mean,
//! RMSE = its RMS value, max abs = its largest value, relMSE 0), and `diff` =
//! integral against the discrete reference (see [`crate::metrics`]).

use std::time::{Duration, Instant};

use bvh_scene::Scene;

use crate::film::{Film, Layer};
use crate::metrics::{LayerMetrics, layer_metrics};
use crate::renderer::{
    Progress, RenderControl, RenderError, RenderStats, RenderStatus, prepare, progress_of,
    render_prepared,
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

/// The time limits of `compare`'s two passes under one limit `total`: the
/// discrete pass (first, and usually much the faster) gets at most half,
/// the integral pass what is left once the discrete one took `discrete_took`.
/// So the two together stay within `total`, and a discrete pass that would
/// run long (many samples) cannot leave the integral nothing.
pub fn pass_limits(total: Duration, discrete_took: Duration) -> (Duration, Duration) {
    (total / 2, total.saturating_sub(discrete_took))
}

/// Renders `discrete` and `against` (an integral form) and assembles the
/// layers. A time limit bounds both passes together ([`pass_limits`]).
pub fn compare(
    scene: &Scene,
    settings: &RenderSettings,
    against: IntegratorKind,
    control: &RenderControl,
) -> Result<CompareOutput, RenderError> {
    let prepared = prepare(scene, settings)?;
    let limited = |limit: Duration| RenderSettings {
        time_limit: Some(limit),
        ..settings.clone()
    };
    // One progress for both renders: the first fills the bar's first half.
    let report = progress_of(control);
    let first = |done: u64, all: u64| {
        if let Some(p) = report {
            p(done, 2 * all);
        }
    };
    let second = |done: u64, all: u64| {
        if let Some(p) = report {
            p(all + done, 2 * all);
        }
    };
    let (first, second): (Progress, Progress) = (Some(&first), Some(&second));
    let cancel = &control.cancel;
    let start = Instant::now();
    let discrete_settings = settings
        .time_limit
        .map(|total| limited(pass_limits(total, Duration::ZERO).0));
    let discrete = render_prepared(
        &prepared,
        discrete_settings.as_ref().unwrap_or(settings),
        IntegratorKind::Discrete,
        cancel,
        first,
    )?;
    let integral_settings = settings
        .time_limit
        .map(|total| limited(pass_limits(total, start.elapsed()).1));
    let integral = render_prepared(
        &prepared,
        integral_settings.as_ref().unwrap_or(settings),
        against,
        cancel,
        second,
    )?;
    let d = &discrete.film.layers[0];
    let i = &integral.film.layers[0];
    let mut film = integral.film.clone();
    let rename = |l: &Layer, name: &str| Layer {
        name: name.to_string(),
        channels: l.channels.clone(),
        data: l.data.clone(),
    };
    let n = d.data.len() / 4;
    let mut diff = Layer::zeros("diff", &["R", "G", "B"], n);
    for p in 0..n {
        for c in 0..3 {
            diff.data[p * 3 + c] = i.data[p * 4 + c] - d.data[p * 4 + c];
        }
    }
    film.layers.push(rename(d, "discrete"));
    film.layers.push(rename(i, "integral"));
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
    use super::*;

    /// Half the limit for the discrete pass, the rest (never negative) for
    /// the integral one: together at most the limit.
    #[test]
    fn the_two_passes_share_one_time_limit() {
        let s = Duration::from_secs;
        assert_eq!(pass_limits(s(10), Duration::ZERO).0, s(5));
        assert_eq!(pass_limits(s(10), s(1)).1, s(9));
        assert_eq!(pass_limits(s(10), s(5)).1, s(5));
        assert_eq!(pass_limits(s(10), s(12)).1, Duration::ZERO);
        for took in [0, 1, 3, 5] {
            let (d, i) = pass_limits(s(10), s(took));
            assert!(s(took).min(d) + i <= s(10));
        }
    }
}
