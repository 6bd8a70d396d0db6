//! The command line, as clap derive types. Only parsing lives here: turning the
//! parsed values into library settings is `settings.rs`' job.
//!
//! Two shapes coexist: `render SCENE [options]` (no subcommand) and
//! `render <info|compare|diff|rays> …`. clap's `args_conflicts_with_subcommands`
//! makes the first word decide: a known subcommand name starts a subcommand,
//! anything else is the scene. A scene file literally named like a subcommand
//! (`info`, `compare`, `diff`, `rays`, `help`) is reached as `./info` or after `--`.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use super::parse;

/// Exit-code table shown at the end of `--help`.
const EXIT_CODES: &str = "\
Exit status:
  0    success (also when --time-limit stopped the render: the EXR says renderStatus = partial)
  1    runtime error: the scene or an input file is invalid, a render or a write failed
  2    usage error: bad option or value, zero --spp, bad --cropwindow, unknown --camera,
       an input file (scene, EXR, env map, rays) that does not exist or cannot be opened
  130  interrupted by SIGINT (Ctrl-C): what was rendered is written, marked partial
  143  terminated by SIGTERM: likewise";

/// Renders a glTF 2.0 scene to a linear HDR OpenEXR, with the lecture's discrete
/// lighting model or Monte-Carlo estimates of the rendering integral.
///
/// `render SCENE` writes `<scene stem>.exr` into the current directory.
#[derive(Debug, Parser)]
#[command(
    name = "render",
    version,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    after_help = EXIT_CODES,
    after_long_help = EXIT_CODES
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,

    /// glTF 2.0 scene (.gltf or .glb) to render.
    #[arg(required = true, value_name = "SCENE")]
    pub scene: Option<PathBuf>,

    #[command(flatten)]
    pub render: RenderOptions,

    #[command(flatten)]
    pub output: OutputOptions,

    #[command(flatten)]
    pub load: LoadArgs,

    #[command(flatten)]
    pub report: ReportArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Prints the scene's statistics (triangles, materials, lights, cameras, BVH).
    Info(InfoArgs),
    /// Renders `discrete` and an integral form with the same camera and samples;
    /// writes one EXR with the layers discrete.*, integral.* and diff.*
    /// (integral − discrete) and prints per-layer metrics.
    Compare(CompareArgs),
    /// Prints mean, RMSE, relMSE and max |difference| per common layer of two EXRs
    /// (B − A).
    Diff(DiffArgs),
    /// Traces a ray file (32-byte rays in, 8-byte hits out; format of
    /// ../shared/peers/README.md) and prints one JSON line {rays, seconds, rays_per_s}.
    Rays(RaysArgs),
    /// Renders a scene with a known answer at spp = 1, 2, 4 … N per integrator and
    /// strategy; writes error vs spp and vs seconds (Markdown, CSV, JSON), the fitted
    /// log-log slopes and log-log plots (PNG).
    Converge(super::converge_cmd::ConvergeArgs),
    /// Runs the standard benchmark suite in process and prints the Markdown table
    /// (machine, cores, BVH build, traversal, BRDF, Cornell box).
    Bench(super::bench_cmd::BenchArgs),
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// glTF 2.0 scene (.gltf or .glb).
    #[arg(value_name = "SCENE")]
    pub scene: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub load: LoadArgs,
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// glTF 2.0 scene (.gltf or .glb).
    #[arg(value_name = "SCENE")]
    pub scene: PathBuf,
    /// The integral form compared with `discrete`.
    #[arg(long, value_enum, default_value_t = AgainstArg::Direct)]
    pub against: AgainstArg,
    /// Print the metrics as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub render: RenderOptions,
    #[command(flatten)]
    pub output: OutputOptions,
    #[command(flatten)]
    pub load: LoadArgs,
    #[command(flatten)]
    pub report: ReportArgs,
}

#[derive(Debug, Args)]
pub struct DiffArgs {
    /// Reference EXR.
    pub a: PathBuf,
    /// EXR compared with A (differences are B − A).
    pub b: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct RaysArgs {
    /// glTF 2.0 scene (.gltf or .glb).
    #[arg(value_name = "SCENE")]
    pub scene: PathBuf,
    /// Input rays: little-endian float32 [N][8] (origin, direction, tnear, tfar).
    #[arg(long, value_name = "FILE.rays")]
    pub rays: PathBuf,
    /// Output hits: [N] × {float32 t, uint32 primitive id}; miss = (+inf, 0xFFFFFFFF).
    #[arg(long, value_name = "OUT.hits")]
    pub hits: PathBuf,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u32).range(1..))]
    pub threads: Option<u32>,
    /// How each thread walks the BVH: `single` traces one ray at a time
    /// (`Scene::intersect_primitive`, as Embree's `rtcIntersect1`);
    /// `interleaved` alternates ten rays' traversals step by step
    /// (`Scene::intersect_primitives`: one ray's cache misses overlap with the
    /// others' work; +25–40 % on incoherent rays into a 10⁶-triangle mesh,
    /// −20 % on coherent ones or in a scene that fits in cache); `packet`
    /// traces 8 consecutive rays as one packet (`Scene::intersect_primitive_packet`:
    /// +5–15 % on camera rays, slower on diverging ones); `auto` picks per
    /// chunk of 1024 rays: packets when consecutive directions agree (mean
    /// cosine ≥ 0.9: camera rays, shadow rays toward one light), else
    /// interleaved in scenes of ≥ 4 MiB and single below. Same hits in every mode.
    #[arg(long, value_enum, value_name = "MODE", default_value_t = WalkArg::Auto)]
    pub walk: WalkArg,
    #[command(flatten)]
    pub load: LoadArgs,
}

/// `render rays --walk`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum WalkArg {
    Auto,
    Interleaved,
    Single,
    Packet,
}

/// How the scene is loaded.
#[derive(Debug, Args)]
pub struct LoadArgs {
    /// BVH builder preset.
    #[arg(long, value_enum, value_name = "BVH-PRESET", default_value_t = PresetArg::Medium)]
    pub preset: PresetArg,
}

/// Terminal output.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// No progress bar and no summary line (warnings and errors are still printed).
    #[arg(long, short)]
    pub quiet: bool,
}

/// What and how to render: everything that goes into the library's `RenderSettings`.
/// Unset values keep the library's defaults.
#[derive(Debug, Args)]
pub struct RenderOptions {
    /// Lighting model / estimator [default: direct].
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorArg>,
    /// Hemisphere sampling strategy of `--integrator hemisphere` [default: cosine].
    #[arg(long, value_enum)]
    pub strategy: Option<StrategyArg>,
    /// Sample generator [default: sobol].
    #[arg(long, value_enum)]
    pub sampler: Option<SamplerArg>,
    /// Samples per pixel (at least 1) [default: 16].
    #[arg(long, value_name = "N")]
    pub spp: Option<u32>,
    /// Image width in pixels [default: from the camera's aspect ratio].
    #[arg(long, value_name = "W", value_parser = clap::value_parser!(u32).range(1..))]
    pub width: Option<u32>,
    /// Image height in pixels; the vertical field of view is kept [default: 512 or from --width].
    #[arg(long, value_name = "H", value_parser = clap::value_parser!(u32).range(1..))]
    pub height: Option<u32>,
    /// Camera by glTF name or by index in node order (all digits = index).
    #[arg(long, value_name = "NAME|INDEX", value_parser = parse::camera)]
    pub camera: Option<bvh_scene::CameraSelector>,
    /// Random seed: same seed, same bits, for any --threads and any crop [default: 0].
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u32).range(1..))]
    pub threads: Option<u32>,
    /// Maximum path segments, as Mitsuba counts them: 1 = emitters only, 2 = direct
    /// lighting [default: unbounded].
    #[arg(long, value_name = "D", value_parser = clap::value_parser!(u32).range(1..))]
    pub max_depth: Option<u32>,
    /// Shadow rays of `--integrator discrete` [default: on].
    #[arg(long, value_enum, value_name = "on|off")]
    pub shadows: Option<Switch>,
    /// Ambient intensity Ia of the discrete model, overriding the scene's extras
    /// (one value for grey).
    #[arg(long, value_name = "r,g,b", value_parser = parse::rgb)]
    pub ambient: Option<glam::Vec3>,
    /// Attenuation constant k of 1/(D² + k), overriding the scene's extras.
    #[arg(long, value_name = "K", value_parser = parse::non_negative)]
    pub attenuation_k: Option<f32>,
    /// Equirectangular environment map (.exr or .hdr, OpenEXR lat-long orientation).
    #[arg(long, value_name = "FILE", conflicts_with = "env_radiance")]
    pub env: Option<PathBuf>,
    /// Uniform environment radiance, overriding the scene's extras (one value for grey).
    #[arg(long, value_name = "r,g,b", value_parser = parse::rgb)]
    pub env_radiance: Option<glam::Vec3>,
    /// Render only this part of the frame, as fractions (pbrt's Film "cropwindow"):
    /// 0 ≤ x0 < x1 ≤ 1, 0 ≤ y0 < y1 ≤ 1, y down.
    #[arg(long, value_name = "x0,x1,y0,y1", value_parser = parse::crop)]
    pub cropwindow: Option<parse::CropArg>,
    /// Pixel filter: `box` (the mean over the pixel square) or `gaussian[:RADIUS]`
    /// (truncated Gaussian, standard deviation RADIUS/2 pixels; RADIUS 1.5 if
    /// omitted) [default: box].
    #[arg(long, value_name = "box|gaussian[:R]", value_parser = parse::filter)]
    pub filter: Option<render::PixelFilter>,
    /// Stop after this many seconds (at the next tile row): the whole image at the
    /// samples of the waves done (8, 16, 32, 64, then 64 more at a time), the EXR
    /// marked partial; the exit status stays 0. For `compare`, both renders
    /// together: their waves alternate, so both images cover the frame.
    #[arg(long, value_name = "SECONDS", value_parser = parse::seconds)]
    pub time_limit: Option<std::time::Duration>,
}

/// Where and how the images are written.
#[derive(Debug, Args)]
pub struct OutputOptions {
    /// Output EXR [default: `<scene stem>.exr` in the current directory; compare:
    /// `<scene stem>.compare.exr`].
    #[arg(short, long, value_name = "OUT.exr")]
    pub output: Option<PathBuf>,
    /// EXR compression.
    #[arg(long, value_enum, default_value_t = CompressionArg::Zip)]
    pub compression: CompressionArg,
    /// Write 16-bit half floats instead of 32-bit floats.
    #[arg(long)]
    pub half: bool,
    /// Also write a tone-mapped sRGB PNG of the beauty image.
    #[arg(long, value_name = "OUT.png")]
    pub preview: Option<PathBuf>,
    /// Exposure of the preview in stops (multiplies radiance by 2^EV).
    #[arg(long, value_name = "EV", default_value_t = 0.0, allow_negative_numbers = true,
          value_parser = parse::finite)]
    pub exposure: f32,
    /// Tone map of the preview.
    #[arg(long, value_enum, default_value_t = ToneMapArg::Aces)]
    pub tonemap: ToneMapArg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum IntegratorArg {
    /// The lecture's model: Ia·Ka + Σ Iᵢ/(Dᵢ²+k)·[Kd cos θ' + Km cosˢ α], shadow rays.
    Discrete,
    /// One bounce of the rendering equation, light + BRDF sampling with MIS.
    Direct,
    /// One bounce, hemisphere sampling only (cannot see point lights).
    Hemisphere,
    /// Multi-bounce path tracing with next-event estimation and MIS.
    Path,
    /// Quick preview: base colour × |cos| to the camera.
    Albedo,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AgainstArg {
    Direct,
    Path,
    Hemisphere,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum StrategyArg {
    Uniform,
    Cosine,
    Brdf,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SamplerArg {
    Sobol,
    Independent,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    On,
    Off,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CompressionArg {
    None,
    Zip,
    Zips,
    Piz,
    Dwaa,
    Dwab,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ToneMapArg {
    Clamp,
    Reinhard,
    Aces,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    Fastest,
    VeryFast,
    Fast,
    Medium,
    Slow,
    VerySlow,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    /// The `[default: …]` texts above restate the library's defaults; this
    /// catches them drifting apart.
    #[test]
    fn help_defaults_are_the_library_defaults() {
        let d = render::RenderSettings::default();
        assert_eq!(d.integrator, render::IntegratorKind::Direct);
        assert_eq!(d.strategy, render::Strategy::Cosine);
        assert_eq!(d.sampler, render::SamplerKind::Sobol);
        assert_eq!((d.spp, d.seed, d.shadows), (16, 0, true));
        assert_eq!((d.max_depth, d.threads), (None, None));
        assert_eq!(d.filter, render::PixelFilter::Box);
        assert_eq!((d.width, d.height), (None, None));
        assert_eq!(render::camera::DEFAULT_HEIGHT, 512);
    }

    #[test]
    fn clap_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn positional_scene_and_subcommands_coexist() {
        let cli = Cli::try_parse_from(["render", "box.gltf", "--spp", "4"]).unwrap();
        assert!(cli.command.is_none());
        assert_eq!(cli.scene, Some(PathBuf::from("box.gltf")));
        assert_eq!(cli.render.spp, Some(4));

        let cli = Cli::try_parse_from(["render", "info", "box.gltf", "--json"]).unwrap();
        assert!(matches!(
            cli.command,
            Some(Command::Info(InfoArgs { json: true, .. }))
        ));

        // A scene file named like a subcommand, reached through a path.
        let cli = Cli::try_parse_from(["render", "./info"]).unwrap();
        assert!(cli.command.is_none());
        assert_eq!(cli.scene, Some(PathBuf::from("./info")));

        // No scene and no subcommand is a usage error.
        assert!(Cli::try_parse_from(["render"]).is_err());
        // Render options before a subcommand are rejected, not silently dropped.
        assert!(Cli::try_parse_from(["render", "--spp", "4", "info", "x.gltf"]).is_err());
    }
}
