//! `render bench [--quick] [--json FILE]`: the standard benchmark suite, in
//! process (the library's `bench_suite`); prints the Markdown table. Ctrl-C
//! or SIGTERM stop it at the next measurement: the figures measured so far
//! are printed (and written with --json), marked partial, and the exit status
//! is 130 or 143.

use std::path::{Path, PathBuf};

use clap::Args;
use render::bench_suite::{BenchConfig, SuiteSize, default_assets_dir, run_suite};

use super::exit::{Exit, Failure};
use super::signals::Interrupts;

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Smaller suite (generated meshes up to 10⁶ triangles, fewer rays and samples):
    /// under a minute on 2 cores.
    #[arg(long)]
    pub quick: bool,
    /// Also write the figures as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Repository root (holds scenes/cornell-box.gltf) [default: the current
    /// directory or the first parent that has scenes/].
    #[arg(long, value_name = "DIR")]
    pub repo: Option<PathBuf>,
}

/// The current directory or its first ancestor with `scenes/cornell-box.gltf`.
fn find_repo() -> PathBuf {
    let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
    cwd.ancestors()
        .find(|d| d.join("scenes/cornell-box.gltf").is_file())
        .map(Path::to_path_buf)
        .unwrap_or(cwd)
}

pub fn run(args: &BenchArgs) -> Result<Exit, Failure> {
    // Checked before the suite (81 s in full), not after it.
    if let Some(path) = &args.json {
        super::scene::check_output_dir(path)?;
    }
    let repo = args.repo.clone().unwrap_or_else(find_repo);
    let env = std::env::var("RENDER_ASSETS").ok();
    let assets = default_assets_dir(&repo, env.as_deref());
    let size = if args.quick {
        SuiteSize::Quick
    } else {
        SuiteSize::Full
    };
    let config = BenchConfig::new(size, repo.join("scenes"), Some(assets));
    let interrupts = Interrupts::install()?;
    let report = run_suite(
        &config,
        &|what| eprintln!("bench: {what}"),
        &interrupts.cancel,
    )?;
    print!("{}", report.to_markdown());
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)?;
        render::output::write_file_atomically(path, text.as_bytes())?;
    }
    if report.stopped {
        eprintln!("partial: the suite was stopped; the figures above are those measured before it");
    }
    Ok(interrupts.received().unwrap_or(Exit::Success))
}
