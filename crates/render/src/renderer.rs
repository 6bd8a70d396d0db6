//! The render loop: tiles on the library's own rayon pool, deterministic per
//! (seed, pixel, sample index).
//!
//! Determinism: a pixel's samples are drawn and accumulated in sample-index
//! order by one thread, with random numbers that depend only on
//! (seed, pixel, sample index, dimension); tiles only group pixels. So the film
//! is bit-identical for any thread count and any crop split.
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
use glam::{UVec2, Vec2, Vec3};
use rayon::prelude::{IntoParallelRefIterator, ParallelIterator};

use crate::camera::{CameraModel, resolve_resolution};
use crate::environment::{Environment, EnvironmentError};
use crate::film::{Film, PixelRect};
use crate::integrator::{Counters, Integrator, SceneContext, Shadows};
use crate::lights::LightSet;
use crate::settings::{
    CropWindow, EnvironmentSpec, IntegratorKind, PixelFilter, RenderSettings, SamplerKind,
    SettingsError,
};
use brdf::{PcgSampler, Sampler, SobolSampler};

/// Side of a square render tile, pixels.
pub const TILE_SIZE: u32 = 16;

/// Whether every pixel was rendered.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum RenderStatus {
    #[default]
    Complete,
    /// Cancelled or out of time: some pixels have `samples = 0`.
    Partial,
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
    /// Set to `true` to stop at the next tile boundary.
    pub cancel: Arc<AtomicBool>,
    /// Called after every finished tile (units are pixels).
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

/// Renders `scene` as `settings` say. Deterministic (module docs); cancellation
/// or the time limit stop at a tile boundary and give [`RenderStatus::Partial`].
pub fn render(
    scene: &Scene,
    settings: &RenderSettings,
    control: &RenderControl,
) -> Result<RenderOutput, RenderError> {
    let prepared = prepare(scene, settings)?;
    let mut out = render_prepared(&prepared, settings, settings.integrator, control)?;
    out.stats
        .warnings
        .splice(0..0, prepared.warnings.iter().cloned());
    Ok(out)
}

/// One tile's pixels, in row-major order within the tile.
struct TileResult {
    rect: PixelRect,
    pixels: Vec<PixelValue>,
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

pub(crate) fn render_prepared(
    prepared: &Prepared,
    settings: &RenderSettings,
    kind: IntegratorKind,
    control: &RenderControl,
) -> Result<RenderOutput, RenderError> {
    let start = Instant::now();
    let deadline = settings.time_limit.map(|d| start + d);
    let integrator = Integrator::new(kind, settings.strategy, settings.max_depth);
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
    let total = window.area() as u64;
    let done = AtomicU64::new(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads.unwrap_or(0))
        .build()
        .map_err(|e| RenderError::ThreadPool(e.to_string()))?;
    let stopped =
        |now: Instant| control.cancel.load(Ordering::Relaxed) || deadline.is_some_and(|d| now >= d);
    let results: Vec<Option<TileResult>> = pool.install(|| {
        tiles
            .par_iter()
            .map(|rect| {
                if stopped(Instant::now()) {
                    return None;
                }
                let r = render_tile(prepared, &integrator, settings, *rect, &stopped);
                if let Some(t) = &r {
                    let d = done.fetch_add(t.rect.area() as u64, Ordering::Relaxed)
                        + t.rect.area() as u64;
                    if let Some(p) = &control.progress {
                        p(d, total);
                    }
                }
                r
            })
            .collect()
    });

    let mut film =
        Film::with_standard_layers(prepared.camera.width(), prepared.camera.height(), window);
    let mut stats = RenderStats {
        spp: settings.spp,
        width: prepared.camera.width(),
        height: prepared.camera.height(),
        warnings: integrator_warnings(kind, &prepared.ctx),
        ..Default::default()
    };
    let mut complete = true;
    for t in &results {
        let Some(t) = t else {
            complete = false;
            continue;
        };
        stats.samples += t.samples;
        stats.rays += t.rays;
        stats.nonfinite_dropped += t.nonfinite;
        write_tile(&mut film, t);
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
    stats.seconds = start.elapsed().as_secs_f64();
    Ok(RenderOutput { film, stats })
}

fn write_tile(film: &mut Film, t: &TileResult) {
    let w = t.rect.width();
    for (k, p) in t.pixels.iter().enumerate() {
        let x = t.rect.x0 + k as u32 % w;
        let y = t.rect.y0 + k as u32 / w;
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

fn render_tile(
    prepared: &Prepared,
    integrator: &Integrator,
    settings: &RenderSettings,
    rect: PixelRect,
    stopped: &(dyn Fn(Instant) -> bool + Sync),
) -> Option<TileResult> {
    match settings.sampler {
        SamplerKind::Independent => render_tile_with(
            prepared,
            integrator,
            settings,
            rect,
            stopped,
            PcgSampler::new(settings.seed),
        ),
        SamplerKind::Sobol => render_tile_with(
            prepared,
            integrator,
            settings,
            rect,
            stopped,
            SobolSampler::new(settings.seed),
        ),
    }
}

fn render_tile_with<S: Sampler>(
    prepared: &Prepared,
    integrator: &Integrator,
    settings: &RenderSettings,
    rect: PixelRect,
    stopped: &(dyn Fn(Instant) -> bool + Sync),
    mut sampler: S,
) -> Option<TileResult> {
    let mut counters = Counters::default();
    let mut pixels = Vec::with_capacity(rect.area());
    let mut samples = 0u64;
    let mut nonfinite = 0u64;
    for y in rect.y0..rect.y1 {
        // Cancellation within a tile (rows are cheap to check); the tile is discarded.
        if y > rect.y0 && stopped(Instant::now()) {
            return None;
        }
        for x in rect.x0..rect.x1 {
            let pixel = UVec2::new(x, y);
            let mut n = 0u32;
            // Welford's running mean and sum of squared deviations, in f64.
            let mut mean = [0.0f64; 3];
            let mut m2 = [0.0f64; 3];
            let mut alpha = 0.0f64;
            let mut albedo = Vec3::ZERO;
            let mut normal = Vec3::ZERO;
            let mut depth_sum = 0.0f64;
            let mut depth_n = 0u32;
            for index in 0..settings.spp {
                sampler.start_pixel_sample(pixel, index);
                let raster = filter_sample(settings.filter, pixel, sampler.next_2d());
                let ray = prepared.camera.generate_ray(raster);
                let r = integrator.li(&prepared.ctx, &ray, &mut sampler, &mut counters);
                samples += 1;
                if !r.radiance.is_finite() {
                    nonfinite += 1;
                    continue;
                }
                n += 1;
                let v = [
                    f64::from(r.radiance.x),
                    f64::from(r.radiance.y),
                    f64::from(r.radiance.z),
                ];
                for c in 0..3 {
                    let d = v[c] - mean[c];
                    mean[c] += d / f64::from(n);
                    m2[c] += d * (v[c] - mean[c]);
                }
                alpha += f64::from(r.alpha);
                albedo += r.albedo;
                normal += r.normal;
                if let Some(t) = r.depth.filter(|t| t.is_finite()) {
                    depth_sum += f64::from(t);
                    depth_n += 1;
                }
            }
            let nf = f64::from(n.max(1));
            let var_of_mean = |c: usize| {
                if n >= 2 {
                    (m2[c] / (f64::from(n) - 1.0) / f64::from(n)) as f32
                } else {
                    0.0
                }
            };
            pixels.push(PixelValue {
                rgb: Vec3::new(mean[0] as f32, mean[1] as f32, mean[2] as f32),
                alpha: (alpha / nf) as f32,
                albedo: albedo / nf as f32,
                normal: normal.normalize_or_zero(),
                depth: if depth_n > 0 {
                    (depth_sum / f64::from(depth_n)) as f32
                } else {
                    0.0
                },
                variance: Vec3::new(var_of_mean(0), var_of_mean(1), var_of_mean(2)),
                n,
            });
        }
    }
    Some(TileResult {
        rect,
        pixels,
        samples,
        rays: counters.rays,
        nonfinite,
    })
}

/// Elapsed-time helper for callers that print rates.
pub fn rate(count: u64, seconds: f64) -> f64 {
    if seconds > 0.0 {
        count as f64 / seconds
    } else {
        0.0
    }
}
