//! `render compare SCENE`: discrete vs an integral form, one EXR, per-layer metrics.

use anyhow::anyhow;
use render::RenderControl;

use super::args::CompareArgs;
use super::exit::{Exit, Failure};
use super::progress::Progress;
use super::render_cmd::{checked_outputs, checked_settings, render_failure, summary, write_images};
use super::scene::{check_camera, default_output, print_warnings};
use super::settings::{against, integrator_name};
use super::signals::Interrupts;

pub fn run(args: &CompareArgs) -> Result<Exit, Failure> {
    if args.render.integrator.is_some() {
        return Err(Failure::usage(anyhow!(
            "compare renders `discrete` and the integral form named by --against; --integrator does not apply"
        )));
    }
    let settings = checked_settings(&args.render)?;
    let exr = args
        .output
        .output
        .clone()
        .unwrap_or_else(|| default_output(&args.scene, ".compare.exr"));
    checked_outputs(&args.output, &exr)?;
    let scene = super::scene::load(&args.scene, &args.load)?;
    print_warnings(&scene.stats.warnings);
    check_camera(&scene, &settings.camera)?;

    let integral = against(args.against);
    let interrupts = Interrupts::install()?;
    let progress = Progress::new(args.report.quiet);
    if !args.report.quiet {
        eprintln!(
            "comparing discrete with {} on {}, {} spp -> {}",
            integrator_name(integral),
            args.scene.display(),
            settings.spp,
            exr.display()
        );
    }
    let control = RenderControl {
        cancel: interrupts.cancel.clone(),
        progress: progress.callback(),
    };
    let result = render::compare(&scene, &settings, integral, &control);
    progress.finish();
    let output = result.map_err(render_failure)?;
    print_warnings(&output.stats.warnings);

    let name = format!("compare: discrete vs {}", integrator_name(integral));
    write_images(
        &output.film,
        // The preview shows the integral image.
        "integral",
        &output.stats,
        &settings,
        &name,
        &args.scene,
        &args.output,
        &exr,
    )?;
    super::metrics::print(&output.metrics, args.json);
    let stopped = interrupts.received();
    if !args.report.quiet {
        summary(&output.film, &output.stats, stopped, &exr);
    }
    Ok(stopped.unwrap_or(Exit::Success))
}
