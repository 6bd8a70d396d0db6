//! The `render` binary's command line: clap definitions (`args`), value
//! parsers, the subcommands, and the mapping of failures to exit statuses.
//! Thin glue: all rendering, reading and writing is the library's.

mod args;
mod bench_cmd;
mod compare_cmd;
mod converge_cmd;
mod diff;
mod exit;
mod info;
mod metrics;
mod parse;
mod progress;
mod rays;
mod render_cmd;
mod scene;
mod settings;
mod signals;

use std::process::ExitCode;

use clap::Parser as _;

use args::{Cli, Command};
use exit::{Exit, Failure};

/// Parses the command line, runs it, prints a failure as one `error:` line.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap's own usage errors exit 2; --help and --version exit 0.
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() {
                Exit::Usage.code()
            } else {
                0
            });
        }
    };
    match run(&cli) {
        Ok(exit) => exit.into(),
        Err(failure) => {
            eprintln!("error: {}", failure.message());
            failure.exit().into()
        }
    }
}

fn run(cli: &Cli) -> Result<Exit, Failure> {
    match &cli.command {
        Some(Command::Info(a)) => info::run(a),
        Some(Command::Compare(a)) => compare_cmd::run(a),
        Some(Command::Diff(a)) => diff::run(a),
        Some(Command::Rays(a)) => rays::run(a),
        Some(Command::Converge(a)) => converge_cmd::run(a),
        Some(Command::Bench(a)) => bench_cmd::run(a),
        None => match &cli.scene {
            Some(scene) => render_cmd::run(scene, &cli.render, &cli.output, &cli.load, &cli.report),
            // clap requires SCENE when there is no subcommand; kept total anyway.
            None => Err(Failure::usage(anyhow::anyhow!(
                "a scene is required (see render --help)"
            ))),
        },
    }
}
