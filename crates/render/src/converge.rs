//! Convergence study: error against a known answer as the sample count grows.
//!
//! For every [`Method`] (an integrator, and for `hemisphere` its sampling
//! strategy) the scene is rendered with [`render()`] at `spp = 1, 2, 4, … N`
//! (N itself last when it is not a power of two). Every level uses its own seed,
//! `seed + level`, so the levels are independent randomisations — for the
//! independent sampler independent streams, for Sobol independent Owen
//! scramblings — and their errors are uncorrelated, which is what the
//! least-squares fit below assumes. (The Sobol prefix property, one render read
//! at every power of two, is *not* used: the renderer's film keeps only the
//! final mean.)
//!
//! Errors are over the beauty's colour channels of the pixels the [`Target`]
//! covers, against the reference value `a` of each pixel:
//! `RMSE = sqrt(mean((b − a)²))`, `relMSE = mean((b − a)² / (a² + ε))` with the
//! ε of [`crate::metrics::REL_MSE_EPSILON`] (Rousselle et al. 2011).
//!
//! The fitted slope is the ordinary least-squares slope of `ln RMSE` against
//! `ln spp` (and against `ln seconds`): for an unbiased Monte-Carlo estimator
//! `RMSE ∝ spp^(−1/2)`, slope −0.5; a bias shows as a slope that flattens at the
//! high-spp end.
//!
//! A study that is stopped (the render control's cancel flag, e.g. Ctrl-C in
//! `render converge`) keeps the levels completed before the stop: the level
//! that was running is left out, the fits use the levels before it, the
//! methods after it are skipped, and [`ConvergeReport::stopped`] says where.

use std::path::{Path, PathBuf};

use bvh_scene::Scene;
use glam::{Vec2, Vec3};

use crate::camera::{CameraModel, resolve_resolution};
use crate::film::Film;
use crate::metrics::REL_MSE_EPSILON;
use crate::output::{OutputError, read_exr, write_file_atomically};
use crate::plot::{PlotError, Series, write_loglog_png};
use crate::renderer::{RenderControl, RenderError, RenderStatus, render};
use crate::settings::{IntegratorKind, RenderSettings, SamplerKind, SettingsError, Strategy};

/// One estimator of the study: an integrator and, for `hemisphere`, its strategy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Method {
    pub integrator: IntegratorKind,
    /// Only read by [`IntegratorKind::Hemisphere`].
    pub strategy: Strategy,
}

impl Method {
    /// The methods of `render converge` without `--integrators`.
    pub const DEFAULT: [Method; 5] = [
        Method::new(IntegratorKind::Direct, Strategy::Cosine),
        Method::new(IntegratorKind::Path, Strategy::Cosine),
        Method::new(IntegratorKind::Hemisphere, Strategy::Uniform),
        Method::new(IntegratorKind::Hemisphere, Strategy::Cosine),
        Method::new(IntegratorKind::Hemisphere, Strategy::Brdf),
    ];

    pub const fn new(integrator: IntegratorKind, strategy: Strategy) -> Method {
        Method {
            integrator,
            strategy,
        }
    }

    /// `direct`, `path`, `hemisphere:cosine`, …
    pub fn name(&self) -> String {
        match self.integrator {
            IntegratorKind::Hemisphere => format!("hemisphere:{}", self.strategy.name()),
            k => k.name().to_string(),
        }
    }

    /// Parses [`Method::name`]'s form; `hemisphere` alone means `hemisphere:cosine`.
    pub fn parse(text: &str) -> Result<Method, ConvergeError> {
        let bad = || ConvergeError::BadMethod(text.to_string());
        let (head, strategy) = match text.split_once(':') {
            Some((h, s)) => (h, Some(s)),
            None => (text, None),
        };
        let integrator = IntegratorKind::ALL
            .into_iter()
            .find(|k| k.name() == head)
            .ok_or_else(bad)?;
        let strategy = match (integrator, strategy) {
            (_, None) => Strategy::default(),
            (IntegratorKind::Hemisphere, Some(s)) => {
                [Strategy::Uniform, Strategy::Cosine, Strategy::Brdf]
                    .into_iter()
                    .find(|k| k.name() == s)
                    .ok_or_else(bad)?
            }
            (_, Some(_)) => return Err(bad()),
        };
        Ok(Method::new(integrator, strategy))
    }

    /// Path segments the method follows (Mitsuba's count, `None` = unbounded):
    /// `direct` and `hemisphere` are emission plus one bounce, i.e. depth 2.
    pub fn depth(&self, max_depth: Option<u32>) -> Option<u32> {
        match self.integrator {
            IntegratorKind::Path => max_depth,
            _ => Some(max_depth.map_or(2, |d| d.min(2))),
        }
    }
}

/// Which pixels enter the error (`--mask`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Mask {
    /// Every pixel the reference defines (silhouette pixels of a hit/background
    /// answer are always excluded).
    #[default]
    All,
    /// Only pixels whose whole footprint sees geometry.
    Hit,
    /// Only pixels whose whole footprint sees nothing (the environment).
    Background,
}

impl Mask {
    pub fn name(self) -> &'static str {
        match self {
            Mask::All => "all",
            Mask::Hit => "hit",
            Mask::Background => "background",
        }
    }
}

/// What the renders are compared against.
#[derive(Clone, Debug)]
pub enum Reference {
    /// Every pixel has this radiance.
    Constant(Vec3),
    /// A per-pixel reference image (its beauty); non-finite pixels are excluded.
    Image(Box<Film>),
    /// The scene's analytic answer (from `scenes/expected.json`), resolved per method.
    Known(KnownScene),
}

impl Reference {
    /// Reads a reference EXR.
    pub fn from_exr(path: &Path) -> Result<Reference, ConvergeError> {
        Ok(Reference::Image(Box::new(read_exr(path)?)))
    }

    /// The answer for `method`, or why the method has none.
    pub fn target(&self, method: Method, max_depth: Option<u32>) -> Result<Target, String> {
        match self {
            Reference::Constant(c) => Ok(Target::Uniform(*c)),
            Reference::Image(f) => Ok(Target::Image(f.clone())),
            Reference::Known(k) => k.answer(method, max_depth),
        }
    }
}

/// A method's reference, pixel by pixel.
#[derive(Clone, Debug)]
pub enum Target {
    Uniform(Vec3),
    /// Pixels that see geometry read `hit`, the others `background`; pixels
    /// whose footprint sees both are excluded.
    HitMiss {
        hit: Vec3,
        background: Vec3,
    },
    /// One pixel, at `image_uv = (x/width, y/height)`.
    Probe {
        uv: Vec2,
        value: Vec3,
    },
    Image(Box<Film>),
}

/// A scene of `scenes/expected.json` whose radiance is known in closed form.
#[derive(Clone, Debug, PartialEq)]
pub enum KnownScene {
    /// `box-emissive`: closed box, walls of albedo ρ emitting Le: every pixel reads
    /// `Le·Σ_{k<d} ρᵏ` for depth d, `Le/(1−ρ)` unbounded.
    EmissiveBox { emitted: f64, albedo: f64 },
    /// `furnace*`: convex Lambert sphere of albedo ρ in a uniform environment E:
    /// sphere pixels `ρ·E` (depth ≥ 2; 0 at depth 1), background `E`.
    Furnace { sphere: f64, background: f64 },
    /// `sphere-inside-point`: point light at the centre of a closed Lambert sphere
    /// of albedo ρ: direct `L₁ = (ρ/π)·I/R²` everywhere, depth d `L₁·Σ_{k<d−1} ρᵏ`.
    PointInSphere { direct: f64, albedo: f64 },
    /// A probe pixel whose `direct` (and `discrete`) radiance is known.
    Probe { uv: Vec2, direct: Vec3 },
}

fn num(v: &serde_json::Value, keys: &[&str]) -> Option<f64> {
    keys.iter().try_fold(v, |v, k| v.get(k))?.as_f64()
}

fn vec2(v: &serde_json::Value) -> Option<Vec2> {
    let a = v.as_array()?;
    Some(Vec2::new(
        a.first()?.as_f64()? as f32,
        a.get(1)?.as_f64()? as f32,
    ))
}

fn vec3(v: &serde_json::Value) -> Option<Vec3> {
    let a = v.as_array()?;
    Some(Vec3::new(
        a.first()?.as_f64()? as f32,
        a.get(1)?.as_f64()? as f32,
        a.get(2)?.as_f64()? as f32,
    ))
}

impl KnownScene {
    /// The known answer of `scene_file` (a file name such as `furnace.gltf`) in the
    /// text of `scenes/expected.json`; `Ok(None)` when it lists none for that scene.
    pub fn from_expected(
        json: &str,
        scene_file: &str,
    ) -> Result<Option<KnownScene>, ConvergeError> {
        let root: serde_json::Value =
            serde_json::from_str(json).map_err(|e| ConvergeError::Expected(e.to_string()))?;
        let Some(e) = root.get(scene_file) else {
            return Ok(None);
        };
        if let (Some(emitted), Some(albedo)) = (num(e, &["emitted_radiance"]), num(e, &["albedo"]))
        {
            return Ok(Some(KnownScene::EmissiveBox { emitted, albedo }));
        }
        if let (Some(sphere), Some(background)) = (
            num(e, &["expected", "sphere"]),
            num(e, &["expected", "background"]),
        ) {
            return Ok(Some(KnownScene::Furnace { sphere, background }));
        }
        if let (Some(direct), Some(albedo)) =
            (num(e, &["exact_sphere", "direct"]), num(e, &["albedo"]))
        {
            return Ok(Some(KnownScene::PointInSphere { direct, albedo }));
        }
        for (probe, value) in [
            ("probe_light_quad_centre", "direct_radiance"),
            ("floor_probe", "radiance"),
        ] {
            if let Some(p) = e.get(probe) {
                let uv = p.get("image_uv").and_then(vec2);
                let direct = p.get(value).and_then(vec3);
                if let (Some(uv), Some(direct)) = (uv, direct) {
                    return Ok(Some(KnownScene::Probe { uv, direct }));
                }
            }
        }
        Ok(None)
    }

    /// The answer `method` converges to, or why it has no closed form here.
    pub fn answer(&self, method: Method, max_depth: Option<u32>) -> Result<Target, String> {
        let depth = method.depth(max_depth);
        let grey = |v: f64| Vec3::splat(v as f32);
        if method.integrator == IntegratorKind::Albedo {
            return Err("the albedo preview has no analytic answer".into());
        }
        match *self {
            KnownScene::EmissiveBox { emitted, albedo } => {
                let discrete = method.integrator == IntegratorKind::Discrete;
                if discrete {
                    return Err("the discrete model ignores emissive light".into());
                }
                // Le·Σ_{k<d} ρᵏ = Le·(1 − ρᵈ)/(1 − ρ) (scenes/README.md, box-emissive).
                let v = match depth {
                    Some(d) => emitted * (1.0 - albedo.powi(d as i32)) / (1.0 - albedo),
                    None => emitted / (1.0 - albedo),
                };
                Ok(Target::Uniform(grey(v)))
            }
            KnownScene::Furnace { sphere, background } => {
                // A convex body never sees itself: one bounce of the environment is all.
                let s = if depth == Some(1) && method.integrator != IntegratorKind::Discrete {
                    0.0
                } else {
                    sphere
                };
                Ok(Target::HitMiss {
                    hit: grey(s),
                    background: grey(background),
                })
            }
            KnownScene::PointInSphere { direct, albedo } => match method.integrator {
                IntegratorKind::Hemisphere => {
                    Err("the hemisphere integrator cannot see a point light".into())
                }
                IntegratorKind::Discrete => Ok(Target::Uniform(grey(direct))),
                _ => {
                    // L₁·Σ_{k<d−1} ρᵏ; unbounded L₁/(1 − ρ) (scenes/README.md).
                    let v = match depth {
                        Some(1) => 0.0,
                        Some(d) => direct * (1.0 - albedo.powi(d as i32 - 1)) / (1.0 - albedo),
                        None => direct / (1.0 - albedo),
                    };
                    Ok(Target::Uniform(grey(v)))
                }
            },
            KnownScene::Probe { uv, direct } => match method.integrator {
                IntegratorKind::Direct | IntegratorKind::Discrete => {
                    Ok(Target::Probe { uv, value: direct })
                }
                IntegratorKind::Hemisphere => {
                    Err("the hemisphere integrator cannot see a point light".into())
                }
                _ => Err("only the direct radiance of the probe is known".into()),
            },
        }
    }
}

/// The default place of the known-answer table: `scenes/expected.json` beside the scene.
pub fn expected_json_beside(scene: &Path) -> PathBuf {
    scene
        .parent()
        .unwrap_or_else(|| Path::new("."))
        .join("expected.json")
}

/// How the study renders.
#[derive(Clone, Debug)]
pub struct ConvergeConfig {
    /// Base settings: size, sampler, depth, threads, …; `spp`, `seed`,
    /// `integrator` and `strategy` are set per level.
    pub settings: RenderSettings,
    pub methods: Vec<Method>,
    /// Largest spp (levels 1, 2, 4, … and `spp_max` itself).
    pub spp_max: u32,
    pub mask: Mask,
}

/// The sample counts of the levels: powers of two below `spp_max`, then `spp_max`.
pub fn spp_levels(spp_max: u32) -> Vec<u32> {
    let mut v = Vec::new();
    let mut s = 1u32;
    while s < spp_max {
        v.push(s);
        s = s.saturating_mul(2);
    }
    v.push(spp_max.max(1));
    v
}

/// One render of the study.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Level {
    pub spp: u32,
    pub seed: u64,
    pub seconds: f64,
    pub samples: u64,
    pub rays: u64,
    pub rmse: f64,
    pub rel_mse: f64,
}

/// A least-squares line `y = intercept + slope·x` with the slope's standard error.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Fit {
    pub slope: f64,
    pub intercept: f64,
    /// `sqrt(s²/Σ(x − x̄)²)`, `s²` the residual variance (n − 2 degrees of freedom);
    /// 0 with two points.
    pub slope_std_error: f64,
    pub points: usize,
}

/// Ordinary least squares; `None` with fewer than two points or equal `x`.
pub fn fit_line(points: &[(f64, f64)]) -> Option<Fit> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = points.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    // Also rejects a NaN Sxx (non-finite input).
    if sxx.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let se = if n > 2 {
        let rss: f64 = points
            .iter()
            .map(|p| (p.1 - intercept - slope * p.0).powi(2))
            .sum();
        (rss / (nf - 2.0) / sxx).sqrt()
    } else {
        0.0
    };
    Some(Fit {
        slope,
        intercept,
        slope_std_error: se,
        points: n,
    })
}

/// Log–log fit of `error` against `x` over the levels where both are positive.
pub fn loglog_fit(points: impl IntoIterator<Item = (f64, f64)>) -> Option<Fit> {
    let p: Vec<(f64, f64)> = points
        .into_iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    fit_line(&p)
}

/// The study of one method.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MethodResult {
    pub method: String,
    /// Why the method was not run (no known answer), else `None`.
    pub skipped: Option<String>,
    /// Pixels that entered the error.
    pub pixels: usize,
    pub levels: Vec<Level>,
    /// `ln RMSE` against `ln spp`.
    pub fit_spp: Option<Fit>,
    /// `ln RMSE` against `ln seconds`.
    pub fit_seconds: Option<Fit>,
    pub warnings: Vec<String>,
    /// The estimator is exact here: every level's RMSE is at float round-off
    /// (≤ [`ROUND_OFF`] × the reference's RMS); no slope is fitted.
    pub zero_variance: bool,
}

/// Relative RMSE below which an error is float round-off, not Monte-Carlo noise:
/// f32 radiance carries a relative error of ~6e-8 per operation (2⁻²⁴), a path of
/// a few dozen operations stays far below 1e-5, while Monte-Carlo noise at any
/// practical spp in these scenes is ≥ 1e-4.
pub const ROUND_OFF: f64 = 1.0e-5;

/// Everything `render converge` prints and writes.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ConvergeReport {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub sampler: String,
    pub seeds: String,
    pub mask: String,
    pub reference: String,
    pub methods: Vec<MethodResult>,
    /// Set when the study was stopped (cancelled, or a render's time limit):
    /// the level that was running. Only the levels completed before it are
    /// reported; the methods after it are skipped.
    pub stopped: Option<StoppedAt>,
}

/// Where a stopped study stopped: the method and the spp of the level whose
/// render did not complete (it is left out of the report).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StoppedAt {
    pub method: String,
    pub spp: u32,
}

/// Why a study could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConvergeError {
    #[error(
        "unknown method {0:?} (expected direct, path, discrete, hemisphere[:uniform|cosine|brdf])"
    )]
    BadMethod(String),
    #[error("no methods to run")]
    NoMethods,
    #[error("--spp-max must be at least 1")]
    ZeroSpp,
    #[error("expected.json: {0}")]
    Expected(String),
    #[error("the reference image is {ref_w}×{ref_h}, the render {w}×{h}")]
    ReferenceSize {
        ref_w: u32,
        ref_h: u32,
        w: u32,
        h: u32,
    },
    #[error("the reference image has no beauty (R, G, B) layer")]
    ReferenceLayer,
    #[error("the probe at image_uv {u},{v} lies outside the rendered window")]
    ProbeOutside { u: f32, v: f32 },
    #[error("no pixel is left to measure (mask {mask})")]
    EmptyMask { mask: &'static str },
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error("{path}: {message}")]
    Write { path: PathBuf, message: String },
}

/// What a pixel's footprint sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coverage {
    Hit,
    Background,
    /// Both: a silhouette pixel, excluded from hit/background answers.
    Mixed,
}

/// Side of the grid of rays traced per pixel to classify its footprint.
const COVERAGE_GRID: u32 = 5;

/// Classifies every pixel of a `w × h` frame by tracing a 5×5 grid of rays over
/// the square `[x − ½, x + 1½] × [y − ½, y + 1½]` (the pixel and half of each
/// neighbour): scenes/README.md asks to exclude pixels whose centre direction is
/// within ±1 pixel of a silhouette. Row-major, `y` down.
pub fn classify_pixels(
    scene: &Scene,
    settings: &RenderSettings,
) -> Result<(u32, u32, Vec<Coverage>), ConvergeError> {
    let cam = scene
        .camera(&settings.camera)
        .map_err(|e| SettingsError::UnknownCamera {
            selector: format!("{:?}: {e}", settings.camera),
        })?;
    let (w, h) = resolve_resolution(&cam, settings.width, settings.height);
    let model = CameraModel::new(&cam, w, h);
    let step = 2.0 / (COVERAGE_GRID - 1) as f32;
    let mut out = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            let (mut hit, mut miss) = (false, false);
            for j in 0..COVERAGE_GRID {
                for i in 0..COVERAGE_GRID {
                    let raster = Vec2::new(
                        x as f32 - 0.5 + step * i as f32,
                        y as f32 - 0.5 + step * j as f32,
                    );
                    match scene.intersect(&model.generate_ray(raster)) {
                        Some(_) => hit = true,
                        None => miss = true,
                    }
                }
            }
            out.push(match (hit, miss) {
                (true, false) => Coverage::Hit,
                (false, true) => Coverage::Background,
                _ => Coverage::Mixed,
            });
        }
    }
    Ok((w, h, out))
}

/// Per pixel of the window (row-major): the reference RGB, or `None` when excluded.
fn reference_pixels(
    target: &Target,
    mask: Mask,
    film: &Film,
    coverage: Option<&[Coverage]>,
) -> Result<Vec<Option<Vec3>>, ConvergeError> {
    let (w, h) = film.window_size();
    let n = (w * h) as usize;
    let mut refs: Vec<Option<Vec3>> = match target {
        Target::Uniform(c) => vec![Some(*c); n],
        Target::HitMiss { hit, background } => match coverage {
            Some(cov) => cov
                .iter()
                .map(|c| match c {
                    Coverage::Hit => Some(*hit),
                    Coverage::Background => Some(*background),
                    Coverage::Mixed => None,
                })
                .collect(),
            None => vec![None; n],
        },
        Target::Probe { uv, value } => {
            let px = (uv.x * film.full_width as f32).floor() as i64;
            let py = (uv.y * film.full_height as f32).floor() as i64;
            let r = film.data_window;
            let inside = px >= i64::from(r.x0)
                && px < i64::from(r.x1)
                && py >= i64::from(r.y0)
                && py < i64::from(r.y1);
            if !inside {
                return Err(ConvergeError::ProbeOutside { u: uv.x, v: uv.y });
            }
            let mut v = vec![None; n];
            let i = (py as u32 - r.y0) * w + (px as u32 - r.x0);
            v[i as usize] = Some(*value);
            v
        }
        Target::Image(reference) => {
            let (rw, rh) = reference.window_size();
            if (rw, rh) != (w, h) {
                return Err(ConvergeError::ReferenceSize {
                    ref_w: rw,
                    ref_h: rh,
                    w,
                    h,
                });
            }
            let beauty = reference
                .layer("")
                .filter(|l| l.stride() >= 3)
                .ok_or(ConvergeError::ReferenceLayer)?;
            (0..n)
                .map(|i| {
                    let p = beauty.pixel(i);
                    let v = Vec3::new(p[0], p[1], p[2]);
                    v.is_finite().then_some(v)
                })
                .collect()
        }
    };
    if let Some(cov) = coverage {
        for (r, c) in refs.iter_mut().zip(cov) {
            let keep = match mask {
                Mask::All => true,
                Mask::Hit => *c == Coverage::Hit,
                Mask::Background => *c == Coverage::Background,
            };
            if !keep {
                *r = None;
            }
        }
    }
    Ok(refs)
}

/// Root mean square of the reference over the included pixels and channels.
fn reference_rms(refs: &[Option<Vec3>]) -> f64 {
    let (sum, n) = refs.iter().flatten().fold((0.0f64, 0usize), |(s, n), v| {
        (s + f64::from(v.length_squared()), n + 3)
    });
    (sum / n.max(1) as f64).sqrt()
}

/// RMSE and relMSE of the beauty of `film` against `refs` (module docs).
pub fn errors(film: &Film, refs: &[Option<Vec3>]) -> (f64, f64) {
    let Some(beauty) = film.layer("") else {
        return (f64::NAN, f64::NAN);
    };
    let (mut se, mut rel, mut count) = (0.0f64, 0.0f64, 0usize);
    for (i, r) in refs.iter().enumerate() {
        let Some(a) = r else { continue };
        let b = beauty.pixel(i);
        for c in 0..3 {
            let x = f64::from(a[c]);
            let d = f64::from(b[c]) - x;
            se += d * d;
            rel += d * d / (x * x + REL_MSE_EPSILON);
            count += 1;
        }
    }
    let n = count.max(1) as f64;
    ((se / n).sqrt(), rel / n)
}

/// Runs the study (module docs). `scene_name` only labels the report.
pub fn run_convergence(
    scene: &Scene,
    scene_name: &str,
    config: &ConvergeConfig,
    reference: &Reference,
    control: &RenderControl,
) -> Result<ConvergeReport, ConvergeError> {
    if config.methods.is_empty() {
        return Err(ConvergeError::NoMethods);
    }
    if config.spp_max == 0 {
        return Err(ConvergeError::ZeroSpp);
    }
    config.settings.validate()?;
    let needs_coverage = config.mask != Mask::All
        || config.methods.iter().any(|m| {
            matches!(
                reference.target(*m, config.settings.max_depth),
                Ok(Target::HitMiss { .. })
            )
        });
    let coverage = if needs_coverage {
        let (_, _, cov) = classify_pixels(scene, &config.settings)?;
        Some(cov)
    } else {
        None
    };
    let mut report = ConvergeReport {
        scene: scene_name.to_string(),
        width: 0,
        height: 0,
        sampler: match config.settings.sampler {
            SamplerKind::Independent => "independent".into(),
            SamplerKind::Sobol => "sobol".into(),
        },
        seeds: format!(
            "independent per level: seed {} + level index",
            config.settings.seed
        ),
        mask: config.mask.name().into(),
        reference: match reference {
            Reference::Constant(c) => format!("constant {},{},{}", c.x, c.y, c.z),
            Reference::Image(_) => "reference image".into(),
            Reference::Known(k) => format!("known answer {k:?}"),
        },
        methods: Vec::new(),
        stopped: None,
    };
    for method in &config.methods {
        let mut result = MethodResult {
            method: method.name(),
            skipped: None,
            pixels: 0,
            levels: Vec::new(),
            fit_spp: None,
            fit_seconds: None,
            warnings: Vec::new(),
            zero_variance: false,
        };
        if let Some(at) = &report.stopped {
            result.skipped = Some(format!("the study stopped at {} {} spp", at.method, at.spp));
            report.methods.push(result);
            continue;
        }
        let target = match reference.target(*method, config.settings.max_depth) {
            Ok(t) => t,
            Err(reason) => {
                result.skipped = Some(reason);
                report.methods.push(result);
                continue;
            }
        };
        let mut refs: Option<Vec<Option<Vec3>>> = None;
        for (li, spp) in spp_levels(config.spp_max).into_iter().enumerate() {
            let seed = config.settings.seed.wrapping_add(li as u64);
            let settings = RenderSettings {
                spp,
                seed,
                integrator: method.integrator,
                strategy: method.strategy,
                ..config.settings.clone()
            };
            let out = render(scene, &settings, control)?;
            if out.stats.status == RenderStatus::Partial {
                // Stopped: this level is left out, the ones before it stay.
                report.stopped = Some(StoppedAt {
                    method: method.name(),
                    spp,
                });
                break;
            }
            report.width = out.stats.width;
            report.height = out.stats.height;
            for w in &out.stats.warnings {
                if !result.warnings.contains(w) {
                    result.warnings.push(w.clone());
                }
            }
            if refs.is_none() {
                let r = reference_pixels(&target, config.mask, &out.film, coverage.as_deref())?;
                result.pixels = r.iter().filter(|p| p.is_some()).count();
                if result.pixels == 0 {
                    return Err(ConvergeError::EmptyMask {
                        mask: config.mask.name(),
                    });
                }
                refs = Some(r);
            }
            let (rmse, rel_mse) = errors(&out.film, refs.as_deref().unwrap_or(&[]));
            result.levels.push(Level {
                spp,
                seed,
                seconds: out.stats.seconds,
                samples: out.stats.samples,
                rays: out.stats.rays,
                rmse,
                rel_mse,
            });
        }
        if result.levels.is_empty() {
            result.skipped = Some("stopped during its first level".into());
            report.methods.push(result);
            continue;
        }
        let scale = refs.as_deref().map_or(0.0, reference_rms);
        result.zero_variance = result.levels.iter().all(|l| l.rmse <= ROUND_OFF * scale);
        if !result.zero_variance {
            result.fit_spp = loglog_fit(result.levels.iter().map(|l| (f64::from(l.spp), l.rmse)));
            result.fit_seconds = loglog_fit(result.levels.iter().map(|l| (l.seconds, l.rmse)));
        }
        report.methods.push(result);
    }
    Ok(report)
}

fn fmt_fit(f: &Option<Fit>) -> String {
    match f {
        Some(f) => format!("{:.3} ± {:.3}", f.slope, f.slope_std_error),
        None => "–".into(),
    }
}

impl ConvergeReport {
    /// Markdown: a header, the slopes per method, then error vs spp and seconds.
    pub fn to_markdown(&self) -> String {
        let mut s = format!(
            "Convergence of `{}` ({}×{}, sampler {}, seeds {}, mask {}, reference: {})\n\n",
            self.scene,
            self.width,
            self.height,
            self.sampler,
            self.seeds,
            self.mask,
            self.reference
        );
        if let Some(at) = &self.stopped {
            s.push_str(&format!(
                "**Partial**: stopped during {} at {} spp; only the levels completed before it are reported.\n\n",
                at.method, at.spp
            ));
        }
        s.push_str("| method | pixels | slope ln RMSE / ln spp | slope ln RMSE / ln s |\n|---|---:|---:|---:|\n");
        for m in &self.methods {
            match &m.skipped {
                Some(why) => s.push_str(&format!("| {} | – | skipped: {why} | |\n", m.method)),
                None if m.zero_variance => s.push_str(&format!(
                    "| {} | {} | error at float round-off at every level (zero-variance estimator) | |\n",
                    m.method, m.pixels
                )),
                None if m.fit_spp.is_none() => s.push_str(&format!(
                    "| {} | {} | no fit: fewer than 2 levels with a positive error | |\n",
                    m.method, m.pixels
                )),
                None => s.push_str(&format!(
                    "| {} | {} | {} | {} |\n",
                    m.method,
                    m.pixels,
                    fmt_fit(&m.fit_spp),
                    fmt_fit(&m.fit_seconds)
                )),
            }
        }
        s.push_str("\n| method | spp | seconds | RMSE | relMSE |\n|---|---:|---:|---:|---:|\n");
        for m in &self.methods {
            for l in &m.levels {
                s.push_str(&format!(
                    "| {} | {} | {:.4} | {:.4e} | {:.4e} |\n",
                    m.method, l.spp, l.seconds, l.rmse, l.rel_mse
                ));
            }
        }
        s
    }

    /// CSV, one row per level: `method,spp,seed,seconds,samples,rays,rmse,rel_mse`.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("method,spp,seed,seconds,samples,rays,rmse,rel_mse\n");
        for m in &self.methods {
            for l in &m.levels {
                s.push_str(&format!(
                    "{},{},{},{},{},{},{},{}\n",
                    m.method, l.spp, l.seed, l.seconds, l.samples, l.rays, l.rmse, l.rel_mse
                ));
            }
        }
        s
    }

    /// Log–log series of RMSE against spp (one per method that ran and is not exact).
    pub fn series_spp(&self) -> Vec<Series> {
        self.methods
            .iter()
            .filter(|m| m.skipped.is_none() && !m.zero_variance)
            .map(|m| Series {
                name: m.method.clone(),
                points: m
                    .levels
                    .iter()
                    .map(|l| (f64::from(l.spp), l.rmse))
                    .collect(),
            })
            .collect()
    }

    /// Writes `converge.md`, `converge.csv`, `converge.json` and `converge.png`
    /// (RMSE vs spp) and `converge-seconds.png` (RMSE vs seconds) into `dir`
    /// (the plots only when some error is positive); returns the files written.
    pub fn write_all(&self, dir: &Path) -> Result<Vec<PathBuf>, ConvergeError> {
        let write_err = |path: &Path, e: &dyn std::fmt::Display| ConvergeError::Write {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        std::fs::create_dir_all(dir).map_err(|e| write_err(dir, &e))?;
        let json = serde_json::to_string_pretty(self).map_err(|e| write_err(dir, &e))?;
        let mut written = Vec::new();
        for (name, text) in [
            ("converge.md", self.to_markdown()),
            ("converge.csv", self.to_csv()),
            ("converge.json", json),
        ] {
            let p = dir.join(name);
            write_file_atomically(&p, text.as_bytes()).map_err(|e| write_err(&p, &e))?;
            written.push(p);
        }
        let mut plot = |name: &str, series: &[Series], title: &str, x: &str| {
            let p = dir.join(name);
            match write_loglog_png(&p, series, title, x, "RMSE") {
                Ok(()) => {
                    written.push(p);
                    Ok(())
                }
                // Every error is 0 (zero-variance estimators): no log-log curve to draw.
                Err(PlotError::NoData) => Ok(()),
                Err(e) => Err(ConvergeError::Plot(e)),
            }
        };
        plot("converge.png", &self.series_spp(), "RMSE VS SPP", "SPP")?;
        let by_time: Vec<Series> = self
            .methods
            .iter()
            .filter(|m| m.skipped.is_none() && !m.zero_variance)
            .map(|m| Series {
                name: m.method.clone(),
                points: m.levels.iter().map(|l| (l.seconds, l.rmse)).collect(),
            })
            .collect();
        plot("converge-seconds.png", &by_time, "RMSE VS TIME", "SECONDS")?;
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_are_powers_of_two_then_the_maximum() {
        assert_eq!(spp_levels(1), vec![1]);
        assert_eq!(spp_levels(8), vec![1, 2, 4, 8]);
        assert_eq!(spp_levels(10), vec![1, 2, 4, 8, 10]);
    }

    #[test]
    fn least_squares_recovers_an_exact_line() {
        let pts: Vec<(f64, f64)> = (1..=6)
            .map(|i| (f64::from(i), 3.0 - 0.5 * f64::from(i)))
            .collect();
        let f = fit_line(&pts).unwrap();
        assert!((f.slope + 0.5).abs() < 1e-12 && (f.intercept - 3.0).abs() < 1e-12);
        assert!(f.slope_std_error < 1e-12);
        assert!(fit_line(&pts[..1]).is_none());
        let ll = loglog_fit([(1.0, 1.0), (4.0, 0.5), (16.0, 0.25)]).unwrap();
        assert!((ll.slope + 0.5).abs() < 1e-12);
    }

    #[test]
    fn methods_parse_and_print() {
        for m in Method::DEFAULT {
            assert_eq!(Method::parse(&m.name()).unwrap(), m);
        }
        assert_eq!(
            Method::parse("hemisphere").unwrap(),
            Method::new(IntegratorKind::Hemisphere, Strategy::Cosine)
        );
        assert!(Method::parse("path:cosine").is_err());
        assert!(Method::parse("hemisphere:foo").is_err());
        assert!(Method::parse("bogus").is_err());
    }
}
