//! The render loop: tiles on the library's own rayon pool, deterministic per
//! (seed, pixel, sample index).
//!
//! Determinism: a pixel's samples are drawn and accumulated in sample-index
//! order by one thread at a time, with random numbers that depend only on
//! (seed, pixel, sample index, dimension); tiles and waves only group pixels
//! and samples. So the film is bit-identical for any thread count and any
//! crop split.
//!
//! Waves (as pbrt-v4's `RayIntegrator` renders): the samples are taken in
//! waves over the whole image, [`waves`]: the first 8 of every pixel, then
//! 8, 16, 32 and 64 more at a time, each pixel keeping its running
//! statistics between waves. A render stopped early (cancelled, or out of
//! time) is then the whole image at fewer samples, not some tiles at all of
//! them and black elsewhere; a complete one is the same image as one wave of
//! `spp` samples would be, bit for bit (the same samples, added in the same
//! order).
//!
//! Per pixel the film holds the mean of the finite samples (beauty, alpha,
//! albedo, normal), the mean camera distance of the samples that hit (`Z`, 0
//! when none did), the variance of the mean `s²/n` per channel (`variance`, the
//! squared standard error; `s²` the unbiased sample variance, 0 when `n < 2`),
//! and `n` (`samples`). A sample with a non-finite radiance is dropped and
//! counted; it never reaches a pixel.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use bvh_scene::Scene;
use glam::{UVec2, Vec2, Vec3, Vec3A};
use rayon::prelude::{
    IndexedParallelIterator, IntoParallelRefIterator, IntoParallelRefMutIterator, ParallelIterator,
};

use crate::camera::{CameraModel, resolve_resolution};
use crate::environment::{Environment, EnvironmentError};
use crate::film::{Film, PixelRect};
use crate::integrator::{Counters, Integrator, SampleResult, SceneContext, Shadows};
use crate::lights::LightSet;
use crate::material::MaterialTable;
use crate::sampler::{PixelSobol, SkipSampler};
use crate::settings::{
    CropWindow, EnvironmentSpec, IntegratorKind, PixelFilter, RenderSettings, SamplerKind,
    SettingsError,
};
use brdf::{PcgSampler, Sampler};

/// Side of a square render tile, pixels.
pub const TILE_SIZE: u32 = 16;

/// Whether every pixel was rendered.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum RenderStatus {
    #[default]
    Complete,
    /// Cancelled or out of time: some pixels have fewer than `spp` samples
    /// (their `samples` channel says how many; 0 only if the first wave did
    /// not reach them).
    Partial,
}

/// The sample-index ranges of the waves of a render of `spp` samples a
/// pixel: 8 samples, then waves doubling up to 64 (pbrt-v4 caps them there
/// too), the last one cut at `spp`. Every boundary is a multiple of 8, the
/// blocks the Sobol sampler computes in SIMD lanes ([`crate::sampler`]), so
/// no block is split between waves. Each wave costs a pixel its sampler's
/// per-pixel setup again (the pixel hash and the seeds of the dimensions it
/// draws): measured with callgrind (Cornell box `path`, 64², 64 spp, 1
/// thread), 1,303.6 → 1,311.9 M instructions against one pass, ≈ 680 a
/// pixel and wave, 32 a sample.
pub fn waves(spp: u32) -> impl Iterator<Item = std::ops::Range<u32>> {
    let mut size = 8u32;
    std::iter::successors(Some(0..spp.min(8)), move |last| {
        if last.end >= 16 {
            size = (2 * size).min(64);
        }
        (last.end < spp).then(|| last.end..last.end.saturating_add(size).min(spp))
    })
    .filter(|r| !r.is_empty())
}

impl RenderStatus {
    pub fn name(self) -> &'static str {
        match self {
            RenderStatus::Complete => "complete",
            RenderStatus::Partial => "partial",
        }
    }
}

/// Progress callback: `(units done, units total)`.
pub type ProgressFn = Box<dyn Fn(u64, u64) + Send + Sync>;

/// Cancellation and progress, owned by the caller (no globals).
#[derive(Default)]
pub struct RenderControl {
    /// Set to `true` to stop at the next tile row (see [`waves`]).
    pub cancel: Arc<AtomicBool>,
    /// Called after each tile's part of a wave (units are samples: pixels × spp in all).
    pub progress: Option<ProgressFn>,
}

/// What the render did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderStats {
    pub seconds: f64,
    /// Camera samples taken (including dropped ones).
    pub samples: u64,
    /// Rays traced (closest-hit and shadow).
    pub rays: u64,
    pub nonfinite_dropped: u64,
    pub status: RenderStatus,
    pub spp: u32,
    pub width: u32,
    pub height: u32,
    pub warnings: Vec<String>,
}

/// The film and the statistics of a render.
#[derive(Clone, Debug)]
pub struct RenderOutput {
    pub film: Film,
    pub stats: RenderStats,
}

/// Why a render could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error(transparent)]
    Environment(#[from] EnvironmentError),
    #[error("cannot start the render threads: {0}")]
    ThreadPool(String),
}

/// The pixel rectangle of `crop` in a `w × h` frame (pbrt: `⌈W·x0⌉ … ⌈W·x1⌉`).
pub fn crop_to_rect(crop: &CropWindow, w: u32, h: u32) -> Result<PixelRect, SettingsError> {
    let r = PixelRect {
        x0: (w as f32 * crop.x0).ceil() as u32,
        x1: ((w as f32 * crop.x1).ceil() as u32).min(w),
        y0: (h as f32 * crop.y0).ceil() as u32,
        y1: ((h as f32 * crop.y1).ceil() as u32).min(h),
    };
    if r.x0 >= r.x1 || r.y0 >= r.y1 {
        return Err(SettingsError::EmptyCrop {
            x0: crop.x0,
            x1: crop.x1,
            y0: crop.y0,
            y1: crop.y1,
            width: w,
            height: h,
        });
    }
    Ok(r)
}

/// The environment the settings and the scene call for.
pub fn resolve_environment(
    scene: &Scene,
    spec: &EnvironmentSpec,
) -> Result<Environment, EnvironmentError> {
    match spec {
        EnvironmentSpec::None => Ok(Environment::uniform(
            scene.lecture.env_radiance.unwrap_or(Vec3::ZERO),
        )),
        EnvironmentSpec::Uniform(l) => Ok(Environment::uniform(*l)),
        EnvironmentSpec::Map(path) => Environment::load_map(path),
    }
}

/// A render prepared once and reusable for several integrators (`compare`).
pub(crate) struct Prepared<'a> {
    pub ctx: SceneContext<'a>,
    pub camera: CameraModel,
    pub window: PixelRect,
    pub warnings: Vec<String>,
}

pub(crate) fn prepare<'a>(
    scene: &'a Scene,
    settings: &RenderSettings,
) -> Result<Prepared<'a>, RenderError> {
    settings.validate()?;
    let cam = scene
        .camera(&settings.camera)
        .map_err(|e| SettingsError::UnknownCamera {
            selector: format!("{:?}: {e}", settings.camera),
        })?;
    let (w, h) = resolve_resolution(&cam, settings.width, settings.height);
    let window = crop_to_rect(&settings.crop, w, h)?;
    let camera = CameraModel::new(&cam, w, h);
    let environment = resolve_environment(scene, &settings.environment)?;
    let warnings = Vec::new();
    // bvh-scene adds its default light to every scene without lights; a scene
    // lit by an environment (e.g. the furnace) must not get it (scenes/README.md).
    let only_default_light = scene.lights == [bvh_scene::default_light()]
        && scene
            .stats
            .warnings
            .iter()
            .any(|w| w.contains("default directional light"));
    let drop_default = only_default_light && !environment.is_black();
    let ctx = SceneContext {
        scene,
        lights: LightSet::new(scene, drop_default),
        materials: MaterialTable::new(scene),
        environment,
        ambient: settings
            .ambient
            .or(scene.lecture.ambient)
            .unwrap_or(Vec3::ZERO),
        attenuation_k: settings
            .attenuation_k
            .or(scene.lecture.attenuation_k)
            .unwrap_or(0.0)
            .max(0.0),
        shadows: if settings.shadows {
            Shadows::On
        } else {
            Shadows::Off
        },
    };
    Ok(Prepared {
        ctx,
        camera,
        window,
        warnings,
    })
}

/// Warnings that depend on the integrator.
pub(crate) fn integrator_warnings(kind: IntegratorKind, ctx: &SceneContext) -> Vec<String> {
    let mut w = Vec::new();
    if kind == IntegratorKind::Hemisphere && !ctx.lights.punctual.is_empty() {
        w.push(format!(
            "the hemisphere integrator cannot see the scene's {} punctual (delta) light(s): they contribute nothing",
            ctx.lights.punctual.len()
        ));
    }
    if kind == IntegratorKind::Discrete && ctx.lights.has_area() {
        w.push(format!(
            "the discrete model ignores the light of the scene's {} emissive triangle(s) (they only show their emission)",
            ctx.lights.area.len()
        ));
    }
    w
}

/// Renders `scene` as `settings` say, in [`waves`] of samples over the whole
/// image. Deterministic (module docs); cancellation or the time limit stop at
/// the next tile row and give [`RenderStatus::Partial`]: every pixel has the
/// samples of the waves that reached it.
pub fn render(
    scene: &Scene,
    settings: &RenderSettings,
    control: &RenderControl,
) -> Result<RenderOutput, RenderError> {
    let prepared = prepare(scene, settings)?;
    let mut out = render_prepared(
        &prepared,
        settings,
        settings.integrator,
        &control.cancel,
        progress_of(control),
    )?;
    out.stats
        .warnings
        .splice(0..0, prepared.warnings.iter().cloned());
    Ok(out)
}

/// The estimate of the radiance arriving at `origin` from along `direction`
/// (the radiance [`render`] would average over a pixel, for one exact ray).
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeOutput {
    /// Mean over the finite samples.
    pub radiance: Vec3,
    /// Variance of that mean, `s²/n`, per channel.
    pub variance: Vec3,
    /// Finite samples used.
    pub samples: u32,
    /// Non-finite samples dropped.
    pub nonfinite_dropped: u32,
    pub warnings: Vec<String>,
}

/// Shades one world-space ray `spp` times with integrator `kind`, using the
/// scene context `settings` describe (environment, ambient, `k`, shadows,
/// strategy, depth, sampler, seed), and no camera: the probe of a known
/// surface point without a pixel footprint. Sample `i` uses the random numbers
/// of pixel (0, 0), sample `i` (its first 2D sample, the pixel jitter, is
/// skipped), so probes are deterministic.
pub fn probe_ray(
    scene: &Scene,
    settings: &RenderSettings,
    kind: IntegratorKind,
    origin: Vec3,
    direction: Vec3,
) -> Result<ProbeOutput, RenderError> {
    let prepared = prepare(scene, settings)?;
    let integrator = Integrator::new(kind, settings.strategy, settings.max_depth);
    let ray = bvh_scene::Ray::new(
        glam::Vec3A::from(origin),
        glam::Vec3A::from(direction.normalize_or_zero()),
        0.0,
        f32::INFINITY,
    );
    let mut counters = Counters::default();
    let mut acc = PixelAccumulator::default();
    let mut run = |sampler: &mut dyn FnMut(u32) -> SampleResult| {
        for i in 0..settings.spp {
            acc.add(&sampler(i));
        }
    };
    match settings.sampler {
        SamplerKind::Independent => {
            let mut s = PcgSampler::new(settings.seed);
            run(&mut |i| {
                s.start_pixel_sample(UVec2::ZERO, i);
                let _jitter = s.next_2d();
                integrator.li(&prepared.ctx, &ray, &mut s, &mut counters)
            });
        }
        SamplerKind::Sobol => {
            let mut s = PixelSobol::new(settings.seed, settings.spp);
            run(&mut |i| {
                s.start_pixel_sample(UVec2::ZERO, i);
                let _jitter = s.next_2d();
                integrator.li(&prepared.ctx, &ray, &mut s, &mut counters)
            });
        }
    }
    let (radiance, variance) = acc.mean_and_variance();
    let mut warnings = prepared.warnings.clone();
    warnings.extend(integrator_warnings(kind, &prepared.ctx));
    Ok(ProbeOutput {
        radiance,
        variance,
        samples: acc.taken - acc.dropped,
        nonfinite_dropped: acc.dropped,
        warnings,
    })
}

/// What one tile's part of a wave did.
#[derive(Default)]
struct TileWave {
    samples: u64,
    rays: u64,
    nonfinite: u64,
}

#[derive(Clone, Copy, Default)]
struct PixelValue {
    rgb: Vec3,
    alpha: f32,
    albedo: Vec3,
    normal: Vec3,
    depth: f32,
    variance: Vec3,
    n: u32,
}

/// A render's progress callback, borrowed: `(samples done, samples in all)`.
pub(crate) type Progress<'a> = Option<&'a (dyn Fn(u64, u64) + Sync)>;

/// [`RenderControl::progress`] as a [`Progress`].
pub(crate) fn progress_of(control: &RenderControl) -> Progress<'_> {
    control
        .progress
        .as_deref()
        .map(|p| p as &(dyn Fn(u64, u64) + Sync))
}

/// A stop test: `true` once the render is cancelled or out of time.
pub(crate) type Stopped<'a> = &'a (dyn Fn(Instant) -> bool + Sync);

/// The stop test of a render: `cancel` set, or `deadline` passed.
pub(crate) fn stop_test(
    cancel: &AtomicBool,
    deadline: Option<Instant>,
) -> impl Fn(Instant) -> bool + Sync + '_ {
    move |now| cancel.load(Ordering::Relaxed) || deadline.is_some_and(|d| now >= d)
}

/// Samples taken so far (by every tile, of one render or of several),
/// reported to `progress` as `(done, total)` after each tile.
pub(crate) struct SampleCount<'a> {
    done: AtomicU64,
    total: u64,
    progress: Progress<'a>,
}

impl<'a> SampleCount<'a> {
    pub(crate) fn new(progress: Progress<'a>, total: u64) -> Self {
        SampleCount {
            done: AtomicU64::new(0),
            total,
            progress,
        }
    }

    /// Adds a tile's `samples` and tells the progress.
    pub(crate) fn add(&self, samples: u64) {
        let d = self.done.fetch_add(samples, Ordering::Relaxed) + samples;
        if let Some(p) = self.progress {
            p(d, self.total);
        }
    }
}

/// The render threads: a pool of `threads` (0 or `None`: one per core).
pub(crate) fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool, RenderError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| RenderError::ThreadPool(e.to_string()))
}

/// One integrator's render of a prepared scene, taken a wave at a time
/// ([`Pass::wave`]), so that `compare` can alternate the waves of its two
/// renders: each pixel's running statistics are kept from wave to wave.
pub(crate) struct Pass<'p, 'a> {
    prepared: &'p Prepared<'a>,
    settings: &'p RenderSettings,
    integrator: Integrator,
    tiles: Vec<PixelRect>,
    /// Each tile's pixels' running statistics, row-major within the tile.
    accumulators: Vec<Vec<PixelAccumulator>>,
    stats: RenderStats,
    /// Time spent in this pass's waves.
    busy: std::time::Duration,
}

impl<'p, 'a> Pass<'p, 'a> {
    pub(crate) fn new(
        prepared: &'p Prepared<'a>,
        settings: &'p RenderSettings,
        kind: IntegratorKind,
    ) -> Self {
        let window = prepared.window;
        let mut tiles = Vec::new();
        let mut y = window.y0;
        while y < window.y1 {
            let mut x = window.x0;
            while x < window.x1 {
                tiles.push(PixelRect {
                    x0: x,
                    y0: y,
                    x1: (x + TILE_SIZE).min(window.x1),
                    y1: (y + TILE_SIZE).min(window.y1),
                });
                x += TILE_SIZE;
            }
            y += TILE_SIZE;
        }
        let accumulators = tiles
            .iter()
            .map(|r| vec![PixelAccumulator::default(); r.area()])
            .collect();
        Pass {
            prepared,
            settings,
            integrator: Integrator::new(kind, settings.strategy, settings.max_depth),
            tiles,
            accumulators,
            stats: RenderStats {
                spp: settings.spp,
                width: prepared.camera.width(),
                height: prepared.camera.height(),
                warnings: integrator_warnings(kind, &prepared.ctx),
                ..Default::default()
            },
            busy: std::time::Duration::ZERO,
        }
    }

    /// Samples of a complete render: pixels × spp.
    pub(crate) fn total(&self) -> u64 {
        self.prepared.window.area() as u64 * u64::from(self.settings.spp)
    }

    /// Takes the samples `wave` (one of [`waves`]) of every pixel on `pool`,
    /// tile by tile; `tile_done(samples)` after each tile. Tiles not started
    /// once `stopped` says so are skipped, a started one stops at its next row.
    pub(crate) fn wave(
        &mut self,
        pool: &rayon::ThreadPool,
        wave: std::ops::Range<u32>,
        stopped: Stopped<'_>,
        tile_done: &(dyn Fn(u64) + Sync),
    ) {
        let start = Instant::now();
        let (prepared, settings, integrator) = (self.prepared, self.settings, &self.integrator);
        let results: Vec<TileWave> = pool.install(|| {
            self.tiles
                .par_iter()
                .zip(self.accumulators.par_iter_mut())
                .map(|(rect, acc)| {
                    if stopped(Instant::now()) {
                        return TileWave::default();
                    }
                    let t = render_tile(
                        prepared,
                        integrator,
                        settings,
                        *rect,
                        wave.clone(),
                        acc,
                        stopped,
                    );
                    tile_done(t.samples);
                    t
                })
                .collect()
        });
        for t in &results {
            self.stats.samples += t.samples;
            self.stats.rays += t.rays;
            self.stats.nonfinite_dropped += t.nonfinite;
        }
        self.busy += start.elapsed();
    }

    /// The film of the samples taken, [`RenderStatus::Partial`] unless every
    /// pixel has all `spp`; `seconds` is the time spent in the waves.
    pub(crate) fn finish(self) -> RenderOutput {
        let Pass {
            prepared,
            settings,
            tiles,
            accumulators,
            mut stats,
            busy,
            ..
        } = self;
        let mut film = Film::with_standard_layers(
            prepared.camera.width(),
            prepared.camera.height(),
            prepared.window,
        );
        let mut complete = true;
        for (rect, acc) in tiles.iter().zip(&accumulators) {
            complete &= acc.iter().all(|a| a.taken == settings.spp);
            write_tile(&mut film, rect, acc);
        }
        stats.status = if complete {
            RenderStatus::Complete
        } else {
            RenderStatus::Partial
        };
        if stats.nonfinite_dropped > 0 {
            stats.warnings.push(format!(
                "{} non-finite sample(s) were dropped",
                stats.nonfinite_dropped
            ));
        }
        stats.seconds = busy.as_secs_f64();
        RenderOutput { film, stats }
    }
}

/// Renders `prepared` with integrator `kind`, stopping when `cancel` is set
/// (or at the time limit), telling `progress` after each tile's part of a
/// wave.
pub(crate) fn render_prepared(
    prepared: &Prepared,
    settings: &RenderSettings,
    kind: IntegratorKind,
    cancel: &AtomicBool,
    progress: Progress<'_>,
) -> Result<RenderOutput, RenderError> {
    let start = Instant::now();
    let deadline = settings.time_limit.map(|d| start + d);
    let pool = thread_pool(settings.threads)?;
    let stopped = stop_test(cancel, deadline);
    let mut pass = Pass::new(prepared, settings, kind);
    let count = SampleCount::new(progress, pass.total());
    for wave in waves(settings.spp) {
        if stopped(Instant::now()) {
            break;
        }
        pass.wave(&pool, wave, &stopped, &|samples| count.add(samples));
    }
    let mut out = pass.finish();
    out.stats.seconds = start.elapsed().as_secs_f64();
    Ok(out)
}

fn write_tile(film: &mut Film, rect: &PixelRect, acc: &[PixelAccumulator]) {
    let w = rect.width();
    for (k, a) in acc.iter().enumerate() {
        let p = a.finish();
        let x = rect.x0 + k as u32 % w;
        let y = rect.y0 + k as u32 / w;
        let Some(i) = film.index_of(x, y) else {
            continue;
        };
        let put = |film: &mut Film, layer: usize, v: &[f32]| {
            film.layers[layer].pixel_mut(i).copy_from_slice(v)
        };
        put(film, 0, &[p.rgb.x, p.rgb.y, p.rgb.z, p.alpha]);
        put(film, 1, &p.albedo.to_array());
        put(film, 2, &p.normal.to_array());
        put(film, 3, &[p.depth]);
        put(film, 4, &p.variance.to_array());
        put(film, 5, &[p.n as f32]);
    }
}

/// Raster position of a sample in pixel `(x, y)` for the filter.
fn filter_sample(filter: PixelFilter, pixel: UVec2, u: Vec2) -> Vec2 {
    let centre = pixel.as_vec2() + Vec2::splat(0.5);
    match filter {
        // Uniform over the pixel square: the box filter.
        PixelFilter::Box => pixel.as_vec2() + u,
        PixelFilter::Gaussian { radius } => {
            // Radial Gaussian (σ = radius/2) truncated at `radius`, drawn by inverting
            // its radial CDF F(r) = (1 − e^{−r²/2σ²}) / (1 − e^{−R²/2σ²}).
            let sigma = 0.5 * radius;
            let tail = 1.0 - (-(radius * radius) / (2.0 * sigma * sigma)).exp();
            let r = sigma * (-2.0 * (1.0 - u.x * tail).max(f32::MIN_POSITIVE).ln()).sqrt();
            let phi = 2.0 * std::f32::consts::PI * u.y;
            centre + r * Vec2::new(phi.cos(), phi.sin())
        }
    }
}

/// `v.is_finite()` as one lane-wise comparison: `|x| < ∞` is false exactly for
/// ±∞ and NaN.
#[inline(always)]
fn all_finite(v: Vec3A) -> bool {
    v.abs().cmplt(Vec3A::INFINITY).all()
}

/// One pixel's running statistics, fed one camera sample at a time in
/// sample-index order (which keeps the result bit-identical for any tiling).
///
/// A sample whose radiance has a NaN or infinite component is **dropped**: it
/// is counted in `dropped` and contributes to nothing (not to the mean, the
/// variance, the AOVs or `n`). Mean and variance use Welford's running update
/// in f64; the variance of the mean is `s²/n` with the unbiased `s²` (0 for
/// `n < 2`).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PixelAccumulator {
    /// Samples offered (finite or not).
    pub taken: u32,
    /// Non-finite samples dropped.
    pub dropped: u32,
    n: u32,
    mean: [f64; 3],
    m2: [f64; 3],
    alpha: f64,
    /// The AOV sums in `Vec3A` lanes: one load, add and store each a sample,
    /// where a `Vec3` field took a pair and a single lane (the same sums lane
    /// by lane, so the same bits): −6.2 instructions a sample (callgrind,
    /// Cornell box `path`, 128², 16 spp).
    albedo: Vec3A,
    normal: Vec3A,
    depth_sum: f64,
    depth_n: u32,
}

impl PixelAccumulator {
    /// Adds one sample; returns `false` (and counts it) when it was dropped.
    pub fn add(&mut self, r: &SampleResult) -> bool {
        self.taken += 1;
        let (albedo, normal) = (r.albedo, r.normal);
        // One test for the common case, all three vectors finite: `x·0` is ±0
        // for a finite `x` and NaN for ±∞ or NaN, so the sum of the three
        // products is 0 lane by lane only then: −4.9 instructions a sample
        // (callgrind, Cornell box `path`, 128², 16 spp).
        let all_ok = (r.radiance * 0.0 + albedo * 0.0 + normal * 0.0)
            .cmpeq(Vec3A::ZERO)
            .all();
        if !all_ok && !all_finite(r.radiance) {
            self.dropped += 1;
            return false;
        }
        self.n += 1;
        let v = [
            f64::from(r.radiance.x),
            f64::from(r.radiance.y),
            f64::from(r.radiance.z),
        ];
        for (c, &vc) in v.iter().enumerate() {
            let d = vc - self.mean[c];
            self.mean[c] += d / f64::from(self.n);
            self.m2[c] += d * (vc - self.mean[c]);
        }
        self.alpha += f64::from(r.alpha);
        // AOVs of a finite sample are finite unless the geometry is broken; guard anyway.
        if all_ok {
            self.albedo += albedo;
            self.normal += normal;
        } else {
            if all_finite(albedo) {
                self.albedo += albedo;
            }
            if all_finite(normal) {
                self.normal += normal;
            }
        }
        if r.depth.is_finite() {
            self.depth_sum += f64::from(r.depth);
            self.depth_n += 1;
        }
        true
    }

    fn finish(&self) -> PixelValue {
        let n = self.n;
        let nf = f64::from(n.max(1));
        // s²/n of finite f32 samples is finite in f64 but may exceed f32's range
        // (samples near f32::MAX): saturate at f32::MAX so no ∞ reaches the film.
        let var_of_mean = |c: usize| {
            if n >= 2 {
                ((self.m2[c] / (f64::from(n) - 1.0) / f64::from(n)) as f32).min(f32::MAX)
            } else {
                0.0
            }
        };
        PixelValue {
            rgb: Vec3::new(
                self.mean[0] as f32,
                self.mean[1] as f32,
                self.mean[2] as f32,
            ),
            alpha: (self.alpha / nf) as f32,
            albedo: Vec3::from(self.albedo) / nf as f32,
            normal: Vec3::from(self.normal).normalize_or_zero(),
            depth: if self.depth_n > 0 {
                (self.depth_sum / f64::from(self.depth_n)) as f32
            } else {
                0.0
            },
            variance: Vec3::new(var_of_mean(0), var_of_mean(1), var_of_mean(2)),
            n,
        }
    }

    /// Mean radiance of the kept samples and its variance of the mean, per channel.
    pub fn mean_and_variance(&self) -> (Vec3, Vec3) {
        let p = self.finish();
        (p.rgb, p.variance)
    }
}

fn render_tile(
    prepared: &Prepared,
    integrator: &Integrator,
    settings: &RenderSettings,
    rect: PixelRect,
    wave: std::ops::Range<u32>,
    acc: &mut [PixelAccumulator],
    stopped: Stopped<'_>,
) -> TileWave {
    match settings.sampler {
        SamplerKind::Independent => render_tile_with(
            prepared,
            integrator,
            settings,
            rect,
            wave,
            acc,
            stopped,
            PcgSampler::new(settings.seed),
        ),
        SamplerKind::Sobol => render_tile_with(
            prepared,
            integrator,
            settings,
            rect,
            wave,
            acc,
            stopped,
            PixelSobol::new(settings.seed, settings.spp),
        ),
    }
}

/// One wave's samples (indices `wave`) of one tile's pixels, added to their
/// running statistics `acc` (row-major within the tile).
///
/// Kept out of line (one call per tile and wave): as a function of its own,
/// its `prepared` is a shared reference for the whole call, so the compiler
/// loads the scene constants the inlined `path::li` reads (≈ 25 slice
/// pointers, lengths and flags of the context) once per call. Inlined into
/// the tile closure, it loaded them and spilled them to the stack at every
/// sample: −37.6 instructions a sample (callgrind, Cornell box `path`, 128²,
/// 16 spp: 1,483.39 → 1,473.54 M), the image bit-identical.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn render_tile_with<S: SkipSampler>(
    prepared: &Prepared,
    integrator: &Integrator,
    settings: &RenderSettings,
    rect: PixelRect,
    wave: std::ops::Range<u32>,
    acc: &mut [PixelAccumulator],
    stopped: Stopped<'_>,
    mut sampler: S,
) -> TileWave {
    let mut counters = Counters::default();
    let mut out = TileWave::default();
    let w = rect.width() as usize;
    for (row, y) in (rect.y0..rect.y1).enumerate() {
        // Cancellation within a tile (rows are cheap to check): the rows done
        // keep this wave's samples, the others stay a wave behind.
        if y > rect.y0 && stopped(Instant::now()) {
            break;
        }
        for (x, slot) in (rect.x0..rect.x1).zip(&mut acc[row * w..(row + 1) * w]) {
            let pixel = UVec2::new(x, y);
            // A local copy through the wave, stored back after it, as the
            // one-pass loop kept it: updated through the reference, a
            // 1-thread Cornell `path` render ran 3.5 % slower (3 alternating
            // rounds, 1.81–1.87 against 1.86–1.94 M samples/s), with the
            // copy 1.2 % (4 rounds).
            let mut a = *slot;
            for index in wave.clone() {
                sampler.start_pixel_sample(pixel, index);
                let raster = filter_sample(settings.filter, pixel, sampler.next_2d());
                let ray = prepared.camera.generate_ray(raster);
                let r = integrator.li(&prepared.ctx, &ray, &mut sampler, &mut counters);
                a.add(&r);
            }
            out.samples += u64::from(a.taken - slot.taken);
            out.nonfinite += u64::from(a.dropped - slot.dropped);
            *slot = a;
        }
    }
    out.rays = counters.rays;
    out
}

/// Elapsed-time helper for callers that print rates.
pub fn rate(count: u64, seconds: f64) -> f64 {
    if seconds > 0.0 {
        count as f64 / seconds
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Waves cover `0..spp` in order, without gaps, each boundary but the
    /// last a multiple of 8 (no Sobol block split), none longer than 64.
    #[test]
    fn waves_tile_the_samples_in_blocks_of_8() {
        for spp in (1..=400).chain([1000, 4096, 100_000, 1 << 24]) {
            let w: Vec<_> = waves(spp).collect();
            assert_eq!(w.first().map(|r| r.start), Some(0), "spp {spp}");
            assert_eq!(w.last().map(|r| r.end), Some(spp), "spp {spp}");
            for pair in w.windows(2) {
                assert_eq!(pair[0].end, pair[1].start, "spp {spp}: {w:?}");
            }
            for r in &w {
                assert!(r.start < r.end && r.end - r.start <= 64, "spp {spp}: {r:?}");
                assert!(r.end == spp || r.end % 8 == 0, "spp {spp}: {r:?}");
            }
        }
        assert_eq!(waves(64).collect::<Vec<_>>(), [0..8, 8..16, 16..32, 32..64]);
        assert_eq!(
            waves(5).map(|r| (r.start, r.end)).collect::<Vec<_>>(),
            [(0, 5)]
        );
    }

    /// A complete render in waves (100 spp: 8, 8, 16, 32 and 36 samples)
    /// equals pixels accumulated in one pass over all their samples, bit for
    /// bit: the accumulator carries over between waves.
    #[test]
    fn waves_equal_one_pass_over_all_samples() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell-box.gltf");
        let scene = Scene::load(&path, &bvh_scene::LoadOptions::default()).expect("Cornell box");
        let settings = RenderSettings {
            width: Some(24),
            height: Some(20),
            spp: 100,
            integrator: IntegratorKind::Path,
            threads: Some(2),
            ..RenderSettings::default()
        };
        assert_eq!(waves(settings.spp).count(), 5);
        let out = render(&scene, &settings, &RenderControl::default()).expect("render");
        let prepared = prepare(&scene, &settings).expect("prepare");
        let integrator = Integrator::new(settings.integrator, settings.strategy, None);
        let mut sampler = PixelSobol::new(settings.seed, settings.spp);
        let mut counters = Counters::default();
        let beauty = &out.film.layers[0];
        for (x, y) in [(0, 0), (13, 7), (23, 19), (5, 18)] {
            let pixel = UVec2::new(x, y);
            let mut acc = PixelAccumulator::default();
            for index in 0..settings.spp {
                sampler.start_pixel_sample(pixel, index);
                let raster = filter_sample(settings.filter, pixel, sampler.next_2d());
                let ray = prepared.camera.generate_ray(raster);
                acc.add(&integrator.li(&prepared.ctx, &ray, &mut sampler, &mut counters));
            }
            let p = acc.finish();
            let i = out.film.index_of(x, y).expect("pixel in the film");
            let want = [p.rgb.x, p.rgb.y, p.rgb.z, p.alpha].map(f32::to_bits);
            let got: Vec<u32> = beauty.pixel(i).iter().map(|v| v.to_bits()).collect();
            assert_eq!(got, want, "pixel ({x}, {y})");
        }
    }

    /// A render stopped after its first wave (the cancel flag set by the
    /// progress callback once every pixel has 8 samples) is the whole image
    /// at 8 samples, marked partial: bit for bit the complete 8-spp render,
    /// since a sample's value depends on its index, not on `spp`. Both
    /// samplers, 1 and 3 threads, a crop window and the Gaussian filter.
    #[test]
    fn a_render_stopped_after_a_wave_is_the_image_at_fewer_samples() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell-box.gltf");
        let scene = Scene::load(&path, &bvh_scene::LoadOptions::default()).expect("Cornell box");
        for (sampler, threads, crop, filter) in [
            (
                SamplerKind::Sobol,
                1,
                CropWindow::default(),
                PixelFilter::Box,
            ),
            (
                SamplerKind::Independent,
                3,
                CropWindow {
                    x0: 0.1,
                    x1: 0.8,
                    y0: 0.25,
                    y1: 0.9,
                },
                PixelFilter::Gaussian { radius: 1.5 },
            ),
        ] {
            let settings = RenderSettings {
                width: Some(40),
                height: Some(36),
                spp: 1000,
                integrator: IntegratorKind::Path,
                sampler,
                crop,
                filter,
                threads: Some(threads),
                ..RenderSettings::default()
            };
            let cancel = Arc::new(AtomicBool::new(false));
            let flag = cancel.clone();
            let area = prepare(&scene, &settings).expect("prepare").window.area() as u64;
            let control = RenderControl {
                cancel,
                progress: Some(Box::new(move |done, _| {
                    if done >= 8 * area {
                        flag.store(true, Ordering::Relaxed);
                    }
                })),
            };
            let stopped = render(&scene, &settings, &control).expect("render");
            let eight = RenderSettings {
                spp: 8,
                ..settings.clone()
            };
            let full = render(&scene, &eight, &RenderControl::default()).expect("render");
            let what = format!("{sampler:?}, {threads} threads");
            assert_eq!(stopped.stats.status, RenderStatus::Partial, "{what}");
            assert_eq!(full.stats.status, RenderStatus::Complete, "{what}");
            assert_eq!(stopped.stats.samples, 8 * area, "{what}");
            let samples = stopped.film.layer("samples").expect("samples layer");
            assert!(samples.data.iter().all(|&n| n == 8.0), "{what}");
            let bits = |f: &Film| -> Vec<u32> {
                f.layers
                    .iter()
                    .flat_map(|l| l.data.iter().map(|v| v.to_bits()))
                    .collect()
            };
            assert!(
                bits(&stopped.film) == bits(&full.film),
                "{what}: not the 8-spp image"
            );
        }
    }

    fn sample(radiance: Vec3) -> SampleResult {
        SampleResult {
            radiance: radiance.into(),
            alpha: 1.0,
            albedo: Vec3A::splat(0.5),
            normal: Vec3A::Y,
            depth: 2.0,
        }
    }

    /// A finite sample with a non-finite AOV keeps its radiance and its other
    /// AOV; only that AOV's sum skips it.
    #[test]
    fn non_finite_aov_skips_only_that_aov() {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut acc = PixelAccumulator::default();
            let mut r = sample(Vec3::splat(0.25));
            r.albedo = Vec3A::new(0.5, bad, 0.5);
            assert!(acc.add(&r));
            let mut r = sample(Vec3::splat(0.75));
            r.normal = Vec3A::new(0.0, 0.0, bad);
            assert!(acc.add(&r));
            assert_eq!((acc.n, acc.dropped), (2, 0));
            assert_eq!(Vec3::from(acc.albedo), Vec3::splat(0.5));
            assert_eq!(Vec3::from(acc.normal), Vec3::Y);
            assert_eq!(acc.mean_and_variance().0, Vec3::splat(0.5));
        }
    }

    /// NaN and ±∞ samples are counted and dropped: the pixel equals the one
    /// accumulated from the finite samples alone, bit for bit.
    #[test]
    fn all_finite_is_vec3_is_finite() {
        let specials = [
            0.0,
            -0.0,
            1.0,
            -3.5,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
            1.0e-45,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        for &x in &specials {
            for &y in &specials {
                for v in [
                    Vec3::new(x, y, 1.0),
                    Vec3::new(1.0, x, y),
                    Vec3::new(y, 2.0, x),
                ] {
                    assert_eq!(all_finite(v.into()), v.is_finite(), "{v}");
                }
            }
        }
    }

    #[test]
    fn non_finite_samples_are_dropped_and_counted() {
        let finite = [
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(0.5, 0.25, 4.0),
            Vec3::ONE,
        ];
        let bad = [
            Vec3::new(f32::NAN, 0.0, 0.0),
            Vec3::new(0.0, f32::INFINITY, 1.0),
            Vec3::new(1.0, 1.0, f32::NEG_INFINITY),
        ];
        let mut clean = PixelAccumulator::default();
        for v in finite {
            assert!(clean.add(&sample(v)));
        }
        let mut mixed = PixelAccumulator::default();
        for (k, v) in finite.iter().enumerate() {
            assert!(!mixed.add(&sample(bad[k])));
            assert!(mixed.add(&sample(*v)));
        }
        assert_eq!((mixed.taken, mixed.dropped, mixed.n), (6, 3, 3));
        let (a, b) = (clean.finish(), mixed.finish());
        assert_eq!(
            a.rgb.to_array().map(f32::to_bits),
            b.rgb.to_array().map(f32::to_bits)
        );
        assert_eq!(a.variance, b.variance);
        assert_eq!(
            (a.alpha, a.albedo, a.depth, a.n),
            (b.alpha, b.albedo, b.depth, b.n)
        );
        assert!(b.rgb.is_finite() && b.variance.is_finite());
        // The red mean of the finite samples is (1 + 0.5 + 1)/3.
        assert!((f64::from(b.rgb.x) - 2.5 / 3.0).abs() < 1e-7);
        // Only non-finite samples: the pixel stays 0 with n = 0 (never NaN).
        let mut none = PixelAccumulator::default();
        none.add(&sample(Vec3::NAN));
        let p = none.finish();
        assert_eq!((p.rgb, p.n, p.variance), (Vec3::ZERO, 0, Vec3::ZERO));
    }
}
