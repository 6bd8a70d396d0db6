//! The standard benchmark suite of `render bench`: one in-process run that
//! measures every figure of the README's performance table.
//!
//! Figures: BVH build seconds and triangles/s per builder preset on the Stanford
//! bunny (when the assets are present) and on generated meshes; closest-hit and
//! occlusion Mrays/s for primary (coherent camera) and random (origins uniform in
//! the bounds, directions uniform on the sphere) rays, with one thread and with
//! all (closest-hit twice: with the shading data, one ray at a time, and as
//! `render rays` traces, `RayWalk::Auto`); BRDF `eval` / `sample` ns/op; the Cornell box end to end (256×256,
//! `direct` and `path`): samples/s, Mrays/s and the parallel efficiency
//! `rate(T threads) / (T · rate(1 thread))`.
//!
//! Timing: `std::time::Instant`, one warm-up run, then the best of
//! [`BenchConfig::repeats`] runs (the minimum is the least disturbed by other
//! processes); the Cornell box renders alternate their thread counts within
//! each round, so that the parallel efficiency compares runs of the same
//! minutes. This is a user command; tests only check that every row is there.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use brdf::{Bsdf, Lambert, LectureMaterial, LobeForm, Material, PcgSampler, Sampler, warp};
use bvh_scene::{BuildPreset, LoadOptions, Ray, RayWalk, Scene, SceneError};
use glam::{UVec2, Vec2, Vec3, Vec3A};
use rayon::prelude::{IntoParallelRefIterator, ParallelIterator};

use crate::camera::{CameraModel, resolve_resolution};
use crate::renderer::{RenderControl, RenderError, RenderStatus, render};
use crate::settings::{IntegratorKind, RenderSettings};

/// How much the suite measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SuiteSize {
    /// `render bench`: generated meshes up to 4·10⁶ triangles, every preset on each.
    Full,
    /// `render bench --quick`: up to 10⁶ triangles, fewer rays and samples (< 60 s on 2 cores).
    Quick,
    /// Tests: tiny meshes and images; every row still present.
    Tiny,
}

/// What to measure and where the inputs are.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    pub size: SuiteSize,
    /// `gltf/stanford/bunny.glb` is looked for here; `None` skips the bunny with a note.
    pub assets_dir: Option<PathBuf>,
    /// `cornell-box.gltf` is looked for here.
    pub scenes_dir: PathBuf,
    /// Where generated meshes are written (as `.glb`, removed afterwards).
    pub temp_dir: PathBuf,
    /// Triangle counts of the generated meshes.
    pub generated: Vec<usize>,
    /// Presets built on every mesh; on meshes above `all_presets_limit` triangles
    /// only `Fastest` and `Medium`.
    pub presets: Vec<BuildPreset>,
    pub all_presets_limit: usize,
    /// Rays per traversal measurement.
    pub rays: usize,
    /// BRDF operations per measurement.
    pub brdf_ops: usize,
    /// Cornell box image side and samples per pixel per integrator.
    pub cornell_side: u32,
    pub cornell_spp_direct: u32,
    pub cornell_spp_path: u32,
    /// Timed runs after the warm-up; the best is reported.
    pub repeats: u32,
    /// "All threads".
    pub threads: usize,
}

impl BenchConfig {
    pub fn new(size: SuiteSize, scenes_dir: PathBuf, assets_dir: Option<PathBuf>) -> BenchConfig {
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let base = BenchConfig {
            size,
            assets_dir,
            scenes_dir,
            temp_dir: std::env::temp_dir(),
            generated: vec![10_000, 100_000, 1_000_000, 4_000_000],
            presets: BuildPreset::ALL.to_vec(),
            all_presets_limit: 1_000_000,
            rays: 1 << 20,
            brdf_ops: 1 << 24,
            cornell_side: 256,
            // ≈ 2 s per 1-thread run of either here, long enough for the
            // parallel efficiency to rise above the host's noise: at 32 spp
            // `direct` ran 0.3–0.5 s, and two full runs a minute apart gave
            // 85 % and 94 % (2026-12-15); 1/2-thread pairs at 128 spp gave
            // 97.5 %.
            cornell_spp_direct: 128,
            cornell_spp_path: 64,
            repeats: 3,
            threads,
        };
        match size {
            SuiteSize::Full => base,
            SuiteSize::Quick => BenchConfig {
                generated: vec![10_000, 100_000, 1_000_000],
                all_presets_limit: 100_000,
                rays: 1 << 17,
                brdf_ops: 1 << 22,
                cornell_spp_direct: 8,
                cornell_spp_path: 4,
                ..base
            },
            SuiteSize::Tiny => BenchConfig {
                generated: vec![2_000],
                presets: vec![BuildPreset::Fastest, BuildPreset::Medium],
                rays: 1 << 10,
                brdf_ops: 1 << 10,
                cornell_side: 16,
                cornell_spp_direct: 1,
                cornell_spp_path: 1,
                repeats: 1,
                ..base
            },
        }
    }

    /// The bunny's path under `assets_dir`, when it exists.
    pub fn bunny(&self) -> Option<PathBuf> {
        let p = self.assets_dir.as_ref()?.join("gltf/stanford/bunny.glb");
        p.is_file().then_some(p)
    }
}

/// The assets folder: `$RENDER_ASSETS` if given, else `<repo>/../shared/assets`.
pub fn default_assets_dir(repo_root: &Path, render_assets_env: Option<&str>) -> PathBuf {
    match render_assets_env {
        Some(s) if !s.is_empty() => PathBuf::from(s),
        _ => repo_root.join("../shared/assets"),
    }
}

/// The machine the figures were measured on.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Machine {
    /// `model name` of /proc/cpuinfo (or "unknown").
    pub cpu: String,
    /// `std::thread::available_parallelism`.
    pub cores: usize,
    pub os: String,
}

impl Machine {
    pub fn detect() -> Machine {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        Machine {
            cpu,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            os: format!("{}-{}", std::env::consts::OS, std::env::consts::ARCH),
        }
    }
}

/// One measured figure.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Figure {
    /// "BVH build", "Traversal", "BRDF", "Cornell box".
    pub group: String,
    /// What was measured, e.g. "bunny (69451 tris), medium".
    pub subject: String,
    /// Threads used (`None` where not applicable).
    pub threads: Option<usize>,
    /// e.g. "build s", "tris/s", "closest-hit Mrays/s".
    pub metric: String,
    pub value: f64,
}

/// The suite's result.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BenchReport {
    pub machine: Machine,
    pub size: String,
    pub figures: Vec<Figure>,
    /// Skipped parts and how things were measured.
    pub notes: Vec<String>,
    pub seconds: f64,
    /// The suite was stopped (its cancel flag) before the end: the figures
    /// are those measured before the stop (a measurement the stop cut short
    /// is left out).
    pub stopped: bool,
}

/// Why the suite could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    #[error("{path}: cannot write the generated mesh: {message}")]
    Write { path: PathBuf, message: String },
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Render(#[from] RenderError),
}

/// Best (smallest) seconds of `repeats` runs after one warm-up.
fn best_of<T>(repeats: u32, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut last = f();
    let mut best = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        last = f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    (best, last)
}

fn preset_name(p: BuildPreset) -> &'static str {
    match p {
        BuildPreset::Fastest => "fastest",
        BuildPreset::VeryFast => "very-fast",
        BuildPreset::Fast => "fast",
        BuildPreset::Medium => "medium",
        BuildPreset::Slow => "slow",
        BuildPreset::VerySlow => "very-slow",
    }
}

/// A heightfield of `≥ triangles` triangles over `[−1, 1]²` (y up), a sum of
/// sines plus a hashed jitter so that the BVH sees no regular grid.
pub fn generated_mesh(triangles: usize) -> (Vec<Vec3>, Vec<u32>) {
    // 2·n² triangles on an n×n grid of cells.
    let n = ((triangles as f64 / 2.0).sqrt().ceil() as u32).max(1);
    let mut rng = PcgSampler::new(0x6d65_7368);
    let mut positions = Vec::with_capacity(((n + 1) * (n + 1)) as usize);
    for j in 0..=n {
        for i in 0..=n {
            rng.start_pixel_sample(UVec2::new(i, j), 0);
            let jitter = rng.next_2d() - Vec2::splat(0.5);
            let u = -1.0 + 2.0 * (i as f32 + 0.3 * jitter.x) / n as f32;
            let v = -1.0 + 2.0 * (j as f32 + 0.3 * jitter.y) / n as f32;
            let y = 0.15 * (5.0 * u).sin() * (4.0 * v).cos() + 0.05 * (17.0 * (u + v)).sin();
            positions.push(Vec3::new(u, y, v));
        }
    }
    let mut indices = Vec::with_capacity(6 * (n * n) as usize);
    let at = |i: u32, j: u32| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            // Counter-clockwise seen from +y.
            indices.extend_from_slice(&[at(i, j), at(i, j + 1), at(i + 1, j)]);
            indices.extend_from_slice(&[at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)]);
        }
    }
    (positions, indices)
}

/// A minimal GLB (glTF 2.0 binary): one mesh of `positions` and u32 `indices`.
pub fn glb_bytes(positions: &[Vec3], indices: &[u32]) -> Vec<u8> {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for p in positions {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let pos_bytes = positions.len() * 12;
    let idx_bytes = indices.len() * 4;
    let json = serde_json::json!({
        "asset": {"version": "2.0", "generator": "render bench"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": pos_bytes + idx_bytes}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": pos_bytes, "target": 34962},
            {"buffer": 0, "byteOffset": pos_bytes, "byteLength": idx_bytes, "target": 34963}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": positions.len(), "type": "VEC3",
             "min": [lo.x, lo.y, lo.z], "max": [hi.x, hi.y, hi.z]},
            {"bufferView": 1, "componentType": 5125, "count": indices.len(), "type": "SCALAR"}
        ]
    })
    .to_string();
    // Chunks are 4-byte aligned: JSON padded with spaces, BIN with zeros (glTF 2.0 §4.4).
    let mut json = json.into_bytes();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = Vec::with_capacity(pos_bytes + idx_bytes);
    for p in positions {
        for c in p.to_array() {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in indices {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

/// A scene to trace, kept from the build measurements (medium preset).
struct Traced {
    label: String,
    scene: Scene,
}

/// A new folder `render-bench-<pid>-<k>` in `base` (the first `k` whose
/// folder could be created: creation is atomic, so no other run has it),
/// removed with what is in it when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(base: &Path) -> Result<TempDir, BenchError> {
        let mut k = 0u32;
        loop {
            let dir = base.join(format!("render-bench-{}-{k}", std::process::id()));
            match std::fs::create_dir(&dir) {
                Ok(()) => return Ok(TempDir(dir)),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && k < 10_000 => k += 1,
                Err(e) => {
                    return Err(BenchError::Write {
                        path: dir,
                        message: e.to_string(),
                    });
                }
            }
        }
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Why a part of the suite ended early: stopped, or failed.
enum Halt {
    Stopped,
    Failed(BenchError),
}

impl From<BenchError> for Halt {
    fn from(e: BenchError) -> Self {
        Halt::Failed(e)
    }
}

impl From<SceneError> for Halt {
    fn from(e: SceneError) -> Self {
        Halt::Failed(e.into())
    }
}

impl From<RenderError> for Halt {
    fn from(e: RenderError) -> Self {
        Halt::Failed(e.into())
    }
}

/// Tells `progress` what is measured next, unless the suite is stopped.
type Step<'a> = &'a dyn Fn(&str) -> Result<(), Halt>;

/// Runs the suite; `progress` is told what is being measured. Setting
/// `cancel` stops it at the next measurement (a Cornell render at its next
/// tile row): the report then has the figures measured so far and
/// [`BenchReport::stopped`] set.
pub fn run_suite(
    config: &BenchConfig,
    progress: &dyn Fn(&str),
    cancel: &Arc<AtomicBool>,
) -> Result<BenchReport, BenchError> {
    let start = Instant::now();
    let mut report = BenchReport {
        machine: Machine::detect(),
        size: format!("{:?}", config.size).to_lowercase(),
        figures: Vec::new(),
        notes: vec![format!(
            "timing: std::time::Instant, 1 warm-up + best of {}",
            config.repeats
        )],
        seconds: 0.0,
        stopped: false,
    };
    let step = |what: &str| {
        if cancel.load(Ordering::Relaxed) {
            return Err(Halt::Stopped);
        }
        progress(what);
        Ok(())
    };
    match run_parts(config, &step, cancel, &mut report) {
        Ok(()) => {}
        Err(Halt::Stopped) => {
            report.stopped = true;
            report.notes.push(
                "stopped before the end: the figures are those measured before the stop".into(),
            );
        }
        Err(Halt::Failed(e)) => return Err(e),
    }
    report.seconds = start.elapsed().as_secs_f64();
    Ok(report)
}

fn run_parts(
    config: &BenchConfig,
    step: Step<'_>,
    cancel: &Arc<AtomicBool>,
    report: &mut BenchReport,
) -> Result<(), Halt> {
    let mut traced = Vec::new();

    // BVH build.
    // (label, file, traced afterwards, about how many triangles)
    let mut meshes: Vec<(String, PathBuf, bool, usize)> = Vec::new();
    match config.bunny() {
        Some(p) => meshes.push(("bunny".into(), p, true, 0)),
        None => report.notes.push(format!(
            "bunny skipped: gltf/stanford/bunny.glb not found under {} (set RENDER_ASSETS)",
            config
                .assets_dir
                .as_ref()
                .map_or("<no assets dir>".into(), |d| d.display().to_string())
        )),
    }
    let largest_generated = config.generated.iter().copied().max();
    // A folder of this run's own: two suites at once (in one process or
    // two) never share a file.
    let scratch = TempDir::new(&config.temp_dir)?;
    for &n in &config.generated {
        let (p, i) = generated_mesh(n);
        let path = scratch.0.join(format!("generated-{n}.glb"));
        std::fs::write(&path, glb_bytes(&p, &i)).map_err(|e| BenchError::Write {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let trace = Some(n) == largest_generated;
        meshes.push(("generated".into(), path, trace, n));
    }
    for (name, path, trace, approx_tris) in &meshes {
        for &preset in &config.presets {
            let options = LoadOptions {
                preset,
                ..LoadOptions::default()
            };
            let big = *approx_tris > config.all_presets_limit;
            if big && !matches!(preset, BuildPreset::Fastest | BuildPreset::Medium) {
                continue;
            }
            step(&format!("BVH build: {name}, {}", preset_name(preset)))?;
            // Builds are timed by bvh-scene itself (`stats.build_seconds`, the build
            // only, not the glTF parsing). One warm-up load, then the best of
            // `repeats`; a ≥ 10⁶-triangle mesh outside the full suite is built once
            // (its build takes seconds: warm-up effects are negligible there).
            let single = config.size != SuiteSize::Full && *approx_tris >= 1_000_000;
            let runs = if single { 1 } else { 1 + config.repeats.max(1) };
            let mut best = f64::INFINITY;
            let mut scene = Scene::load(path, &options)?;
            if single {
                best = scene.stats.build_seconds;
            }
            for _ in 1..runs {
                scene = Scene::load(path, &options)?;
                best = best.min(scene.stats.build_seconds);
            }
            let tris = scene.stats.triangles;
            let subject = format!("{name} ({tris} tris), {}", preset_name(preset));
            report.figures.push(Figure {
                group: "BVH build".into(),
                subject: subject.clone(),
                threads: Some(config.threads),
                metric: "build s".into(),
                value: best,
            });
            report.figures.push(Figure {
                group: "BVH build".into(),
                subject: subject.clone(),
                threads: Some(config.threads),
                metric: "Mtris/s".into(),
                value: tris as f64 / best.max(f64::MIN_POSITIVE) / 1e6,
            });
            report.figures.push(Figure {
                group: "BVH build".into(),
                subject,
                threads: None,
                metric: "bytes/tri".into(),
                value: scene.stats.memory_bytes as f64 / tris.max(1) as f64,
            });
            if *trace && preset == BuildPreset::Medium {
                traced.push(Traced {
                    label: format!("{name} ({tris} tris)"),
                    scene,
                });
            }
        }
    }
    // The generated meshes' files go once they are built (up to 4·10⁶ triangles).
    drop(scratch);

    // Traversal.
    for t in &traced {
        traversal(config, t, report, step)?;
    }
    drop(traced);

    // BRDF.
    step("BRDF eval/sample")?;
    brdf_figures(config, report);

    // Cornell box.
    let cornell = config.scenes_dir.join("cornell-box.gltf");
    if cornell.is_file() {
        cornell_figures(config, &cornell, report, step, cancel)?;
    } else {
        report.notes.push(format!(
            "Cornell box skipped: {} not found",
            cornell.display()
        ));
    }
    Ok(())
}

/// Primary rays: one through each pixel centre of a square image, row by row.
fn primary_rays(scene: &Scene, count: usize) -> Vec<Ray> {
    let side = (count as f64).sqrt().ceil() as u32;
    let Ok(cam) = scene.camera(&bvh_scene::CameraSelector::Default) else {
        return Vec::new();
    };
    let (w, h) = resolve_resolution(&cam, Some(side), Some(side));
    let model = CameraModel::new(&cam, w, h);
    let mut rays = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            rays.push(model.generate_ray(Vec2::new(x as f32 + 0.5, y as f32 + 0.5)));
        }
    }
    rays
}

/// Random rays: origins uniform in the bounds, directions uniform on the sphere.
fn random_rays(scene: &Scene, count: usize) -> Vec<Ray> {
    let lo = Vec3::from(scene.bounds.min);
    let hi = Vec3::from(scene.bounds.max);
    let mut rng = PcgSampler::new(0x7261_7973);
    (0..count)
        .map(|i| {
            rng.start_pixel_sample(UVec2::new(i as u32, 0), 0);
            let a = rng.next_2d();
            let b = rng.next_1d();
            let o = lo + (hi - lo) * Vec3::new(a.x, a.y, b);
            let d = warp::sample_uniform_sphere(rng.next_2d());
            Ray::new(Vec3A::from(o), Vec3A::from(d), 0.0, f32::INFINITY)
        })
        .collect()
}

/// Which query a traversal figure times.
#[derive(Clone, Copy)]
enum Query {
    ClosestHit,
    Occlusion,
    /// Closest hits without shading data, in batches of 1024 with
    /// [`RayWalk::Auto`] (packets for the camera rays, interleaved walks for
    /// random rays into large scenes): what `render rays` does.
    ClosestAuto,
}

fn trace_all(scene: &Scene, rays: &[Ray], query: Query, t_max: f32) -> usize {
    if let Query::ClosestAuto = query {
        let mut hits = [None; 1024];
        return rays
            .chunks(hits.len())
            .map(|c| {
                let hits = &mut hits[..c.len()];
                scene.intersect_primitives_by(c, hits, RayWalk::Auto);
                hits.iter().filter(|h| h.is_some()).count()
            })
            .sum();
    }
    let one = |r: &Ray| match query {
        Query::ClosestHit => scene.intersect(r).is_some() as usize,
        Query::Occlusion | Query::ClosestAuto => {
            scene.occluded(Vec3::from(r.origin), Vec3::from(r.direction), t_max) as usize
        }
    };
    rays.iter().map(one).sum()
}

fn traversal(
    config: &BenchConfig,
    t: &Traced,
    report: &mut BenchReport,
    step: Step<'_>,
) -> Result<(), Halt> {
    let diag = (Vec3::from(t.scene.bounds.max) - Vec3::from(t.scene.bounds.min)).length();
    // Occlusion segments reach across the whole scene from anywhere inside or at the camera.
    let t_max = 4.0 * diag + 1.0;
    let sets = [
        ("primary", primary_rays(&t.scene, config.rays)),
        ("random", random_rays(&t.scene, config.rays)),
    ];
    let mut thread_counts = vec![1];
    if config.threads > 1 {
        thread_counts.push(config.threads);
    }
    for (kind, rays) in &sets {
        for (qname, query) in [
            ("closest-hit", Query::ClosestHit),
            ("occlusion", Query::Occlusion),
            ("closest-hit (auto walk, no shading)", Query::ClosestAuto),
        ] {
            for &threads in &thread_counts {
                step(&format!(
                    "traversal: {} {kind} {qname}, {threads} thread(s)",
                    t.label
                ))?;
                let pool = crate::renderer::thread_pool(Some(threads))?;
                let chunk = 4096;
                let (secs, _) = best_of(config.repeats, || {
                    pool.install(|| {
                        let chunks: Vec<&[Ray]> = rays.chunks(chunk).collect();
                        chunks
                            .par_iter()
                            .map(|c| trace_all(&t.scene, c, query, t_max))
                            .sum::<usize>()
                    })
                });
                report.figures.push(Figure {
                    group: "Traversal".into(),
                    subject: format!("{}, {kind} rays", t.label),
                    threads: Some(threads),
                    metric: format!("{qname} Mrays/s"),
                    value: rays.len() as f64 / secs.max(f64::MIN_POSITIVE) / 1e6,
                });
            }
        }
    }
    Ok(())
}

fn brdf_figures(config: &BenchConfig, report: &mut BenchReport) {
    const N: usize = 1024;
    let mut rng = PcgSampler::new(1);
    let mut wo = Vec::with_capacity(N);
    let mut wi = Vec::with_capacity(N);
    let mut u = Vec::with_capacity(N);
    for i in 0..N as u32 {
        rng.start_pixel_sample(UVec2::ZERO, i);
        wo.push(warp::sample_cosine_hemisphere(rng.next_2d()));
        wi.push(warp::sample_uniform_hemisphere(rng.next_2d()));
        u.push((rng.next_1d(), rng.next_2d()));
    }
    let c = Vec3::new(0.7, 0.5, 0.3);
    let models: [(&str, Material); 2] = [
        ("lambert", Lambert::new(c).into()),
        (
            "lecture phong s=20 (mirror lobe)",
            LectureMaterial::new(Vec3::ZERO, c * 0.5, c * 0.5, 20.0, LobeForm::Mirror)
                .physical()
                .material(),
        ),
    ];
    let ops = config.brdf_ops.max(N);
    for (name, m) in &models {
        let (secs, _) = best_of(config.repeats, || {
            let mut acc = Vec3::ZERO;
            for k in 0..ops {
                let j = k % N;
                acc += m.eval(black_box(wo[j]), black_box(wi[j]));
            }
            black_box(acc)
        });
        report.figures.push(Figure {
            group: "BRDF".into(),
            subject: (*name).into(),
            threads: Some(1),
            metric: "eval ns/op".into(),
            value: secs / ops as f64 * 1e9,
        });
        let (secs, _) = best_of(config.repeats, || {
            let mut acc = 0.0f32;
            for k in 0..ops {
                let j = k % N;
                if let Some(s) = m.sample(black_box(wo[j]), u[j].0, u[j].1) {
                    acc += s.pdf;
                }
            }
            black_box(acc)
        });
        report.figures.push(Figure {
            group: "BRDF".into(),
            subject: (*name).into(),
            threads: Some(1),
            metric: "sample ns/op".into(),
            value: secs / ops as f64 * 1e9,
        });
    }
}

fn cornell_figures(
    config: &BenchConfig,
    path: &Path,
    report: &mut BenchReport,
    step: Step<'_>,
    cancel: &Arc<AtomicBool>,
) -> Result<(), Halt> {
    let scene = Scene::load(path, &LoadOptions::default())?;
    let control = RenderControl {
        cancel: Arc::clone(cancel),
        progress: None,
    };
    // A render the stop cut short is no measurement.
    let timed = |settings: &RenderSettings| -> Result<crate::RenderOutput, Halt> {
        let out = render(&scene, settings, &control)?;
        if out.stats.status == RenderStatus::Partial {
            return Err(Halt::Stopped);
        }
        Ok(out)
    };
    let side = config.cornell_side;
    for (kind, spp) in [
        (IntegratorKind::Direct, config.cornell_spp_direct),
        (IntegratorKind::Path, config.cornell_spp_path),
    ] {
        let subject = format!("cornell-box {side}×{side}, {} {spp} spp", kind.name());
        let mut thread_counts = vec![1];
        if config.threads > 1 {
            thread_counts.push(config.threads);
        }
        let settings = |threads: usize| RenderSettings {
            width: Some(side),
            height: Some(side),
            spp,
            integrator: kind,
            threads: Some(threads),
            ..RenderSettings::default()
        };
        // The thread counts alternate within each round, so that both see the
        // same minutes of a shared host (run one after the other, the second
        // vCPU's other tenants moved the efficiency by ±25 %); the best
        // (fastest) run of each count is kept.
        let mut best: Vec<Option<(f64, u64, u64)>> = vec![None; thread_counts.len()];
        for &threads in &thread_counts {
            step(&format!(
                "Cornell box: {} warm-up, {threads} thread(s)",
                kind.name()
            ))?;
            timed(&settings(threads))?;
        }
        for round in 0..config.repeats.max(1) {
            for (b, &threads) in best.iter_mut().zip(&thread_counts) {
                step(&format!(
                    "Cornell box: {} {threads} thread(s), run {}",
                    kind.name(),
                    round + 1
                ))?;
                let out = timed(&settings(threads))?;
                let s = &out.stats;
                if b.is_none_or(|b| s.seconds < b.0) {
                    *b = Some((s.seconds, s.samples, s.rays));
                }
            }
        }
        let mut rate_one = None;
        for (b, &threads) in best.iter().zip(&thread_counts) {
            let Some((secs, samples, rays)) = *b else {
                continue;
            };
            let secs = secs.max(f64::MIN_POSITIVE);
            let samples_per_s = samples as f64 / secs;
            report.figures.push(Figure {
                group: "Cornell box".into(),
                subject: subject.clone(),
                threads: Some(threads),
                metric: "Msamples/s".into(),
                value: samples_per_s / 1e6,
            });
            report.figures.push(Figure {
                group: "Cornell box".into(),
                subject: subject.clone(),
                threads: Some(threads),
                metric: "Mrays/s".into(),
                value: rays as f64 / secs / 1e6,
            });
            match rate_one {
                None => rate_one = Some(samples_per_s),
                Some(one) => report.figures.push(Figure {
                    group: "Cornell box".into(),
                    subject: subject.clone(),
                    threads: Some(threads),
                    metric: "parallel efficiency %".into(),
                    value: 100.0 * samples_per_s / (threads as f64 * one),
                }),
            }
        }
    }
    Ok(())
}

fn fmt_value(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        format!("{v}")
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.4}")
    }
}

impl BenchReport {
    /// The README's performance table: machine, then one row per figure, then notes.
    pub fn to_markdown(&self) -> String {
        let mut s = format!(
            "Machine: {} — {} cores ({}), suite {}, {:.1} s\n\n",
            self.machine.cpu, self.machine.cores, self.machine.os, self.size, self.seconds
        );
        if self.stopped {
            s.push_str("**Partial**: the suite was stopped before the end; these are the figures measured before the stop.\n\n");
        }
        s.push_str("| group | subject | threads | figure | value |\n|---|---|---:|---|---:|\n");
        for f in &self.figures {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} |\n",
                f.group,
                f.subject,
                f.threads.map_or("–".into(), |t| t.to_string()),
                f.metric,
                fmt_value(f.value)
            ));
        }
        if !self.notes.is_empty() {
            s.push('\n');
            for n in &self.notes {
                s.push_str(&format!("- {n}\n"));
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_mesh_has_the_requested_size_and_valid_indices() {
        let (p, i) = generated_mesh(10_000);
        let tris = i.len() / 3;
        assert!((10_000..10_300).contains(&tris));
        assert!(i.iter().all(|&k| (k as usize) < p.len()));
        let glb = glb_bytes(&p, &i);
        assert_eq!(&glb[0..4], b"glTF");
        assert_eq!(
            u32::from_le_bytes([glb[8], glb[9], glb[10], glb[11]]) as usize,
            glb.len()
        );
        assert_eq!(glb.len() % 4, 0);
    }
}
