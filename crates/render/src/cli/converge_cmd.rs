//! `render converge SCENE …`: error against a known answer as spp grows, per
//! integrator and strategy (the library's `converge` module does the work).
//! Writes converge.{md,csv,json,png} and converge-seconds.png into --out-dir and
//! prints the Markdown table (or the JSON with --json). Ctrl-C or SIGTERM stop
//! it at the next tile row: what was measured until then is written and
//! printed (marked partial), and the exit status is 130 or 143.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, anyhow};
use clap::{Args, ValueEnum};
use render::converge::{ConvergeConfig, KnownScene, Mask, Method, Reference, expected_json_beside};
use render::{RenderControl, RenderSettings, SamplerKind};

use super::args::{LoadArgs, SamplerArg};
use super::exit::{Exit, Failure, require_readable};
use super::signals::Interrupts;

#[derive(Debug, Args)]
pub struct ConvergeArgs {
    /// glTF 2.0 scene with a known answer (.gltf or .glb).
    #[arg(value_name = "SCENE")]
    pub scene: PathBuf,
    /// Comma-separated methods: direct, path, discrete, hemisphere:uniform|cosine|brdf.
    #[arg(
        long,
        value_name = "LIST",
        default_value = "direct,path,hemisphere:uniform,hemisphere:cosine,hemisphere:brdf"
    )]
    pub integrators: String,
    /// Largest samples per pixel; levels are 1, 2, 4, … and this.
    #[arg(long, value_name = "N", default_value_t = 256,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub spp_max: u32,
    /// The answer: a constant (`1` or `r,g,b`), a reference EXR (non-finite pixels
    /// excluded), or `known` — the scene's entry in expected.json [default: known].
    #[arg(long, value_name = "CONST|r,g,b|FILE.exr|known")]
    pub reference: Option<String>,
    /// The known-answer table [default: expected.json beside the scene].
    #[arg(long, value_name = "FILE")]
    pub expected: Option<PathBuf>,
    /// Which pixels enter the error; silhouette pixels of a sphere/background
    /// answer are always left out.
    #[arg(long, value_enum, default_value_t = MaskArg::All)]
    pub mask: MaskArg,
    /// Output folder [default: converge-<scene stem>].
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Print the report as JSON instead of Markdown.
    #[arg(long)]
    pub json: bool,
    /// Image width [default: from the camera's aspect and the height].
    #[arg(long, value_name = "W", value_parser = clap::value_parser!(u32).range(1..))]
    pub width: Option<u32>,
    /// Image height.
    #[arg(long, value_name = "H", default_value_t = 64,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub height: u32,
    /// Sample generator.
    #[arg(long, value_enum, default_value_t = SamplerArg::Independent)]
    pub sampler: SamplerArg,
    /// Base seed; level i uses seed + i (independent renders).
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// Maximum path segments of `path` (1 = emitters only) [default: unbounded].
    #[arg(long, value_name = "D", value_parser = clap::value_parser!(u32).range(1..))]
    pub max_depth: Option<u32>,
    /// Worker threads [default: all cores].
    #[arg(long, value_name = "T", value_parser = clap::value_parser!(u32).range(1..))]
    pub threads: Option<u32>,
    #[command(flatten)]
    pub load: LoadArgs,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MaskArg {
    All,
    Hit,
    Background,
}

fn reference(args: &ConvergeArgs) -> Result<Reference, Failure> {
    let text = args.reference.as_deref().unwrap_or("known");
    if text == "known" {
        let table = args
            .expected
            .clone()
            .unwrap_or_else(|| expected_json_beside(&args.scene));
        require_readable(&table, "known-answer table")?;
        let json = std::fs::read_to_string(&table)
            .with_context(|| format!("{}: cannot read", table.display()))?;
        let name = args
            .scene
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        return match KnownScene::from_expected(&json, &name)? {
            Some(k) => Ok(Reference::Known(k)),
            None => Err(Failure::usage(anyhow!(
                "{}: lists no known answer for {name}; pass --reference CONST|r,g,b|FILE.exr",
                table.display()
            ))),
        };
    }
    if let Ok(c) = super::parse::rgb(text) {
        return Ok(Reference::Constant(c));
    }
    let path = Path::new(text);
    require_readable(path, "reference EXR")?;
    Ok(Reference::from_exr(path)?)
}

pub fn run(args: &ConvergeArgs) -> Result<Exit, Failure> {
    let methods = args
        .integrators
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| Method::parse(s.trim()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(Failure::usage)?;
    if methods.is_empty() {
        return Err(Failure::usage(anyhow!("--integrators: no method given")));
    }
    let reference = reference(args)?;
    let scene = super::scene::load(&args.scene, &args.load)?;
    super::scene::print_warnings(&scene.stats.warnings);
    let settings = RenderSettings {
        width: args.width,
        height: Some(args.height),
        sampler: match args.sampler {
            SamplerArg::Independent => SamplerKind::Independent,
            SamplerArg::Sobol => SamplerKind::Sobol,
        },
        seed: args.seed,
        max_depth: args.max_depth,
        threads: args.threads.map(|t| t as usize),
        ..RenderSettings::default()
    };
    settings.validate().map_err(Failure::usage)?;
    let config = ConvergeConfig {
        settings,
        methods,
        spp_max: args.spp_max,
        mask: match args.mask {
            MaskArg::All => Mask::All,
            MaskArg::Hit => Mask::Hit,
            MaskArg::Background => Mask::Background,
        },
    };
    let stem = args
        .scene
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    let dir = args
        .out_dir
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("converge-{stem}")));
    let interrupts = Interrupts::install()?;
    let control = RenderControl {
        cancel: interrupts.cancel.clone(),
        progress: None,
    };
    eprintln!(
        "converging {} at spp 1 … {} ({}) -> {}",
        args.scene.display(),
        config.spp_max,
        args.integrators,
        dir.display()
    );
    let name = args.scene.display().to_string();
    let report = render::run_convergence(&scene, &name, &config, &reference, &control)?;
    // Stopped by a signal: the levels completed so far are written all the
    // same (the report says where it stopped), then the signal's exit status.
    let files = report.write_all(&dir)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.to_markdown());
        for f in &files {
            eprintln!("wrote {}", f.display());
        }
    }
    if let Some(at) = &report.stopped {
        eprintln!(
            "partial: stopped during {} at {} spp (the levels before it are reported)",
            at.method, at.spp
        );
    }
    Ok(interrupts.received().unwrap_or(Exit::Success))
}
