//! `render SCENE [options]`: render one image, write the EXR (and a PNG preview).

use std::path::Path;

use render::{
    EnvironmentSpec, ExrMetadata, Film, RenderControl, RenderSettings, RenderStats, RenderStatus,
};

use super::args::{OutputOptions, RenderOptions, ReportArgs};
use super::exit::{Exit, Failure, require_readable};
use super::progress::{Progress, rate, si};
use super::scene::{check_camera, check_output_dir, default_output, print_warnings};
use super::settings::{compression, integrator_name, render_settings, tonemap};
use super::signals::Interrupts;

/// Settings from the options, validated: rejected values are usage errors.
pub fn checked_settings(opts: &RenderOptions) -> Result<RenderSettings, Failure> {
    let settings = render_settings(opts);
    settings.validate().map_err(Failure::usage)?;
    if let EnvironmentSpec::Map(path) = &settings.environment {
        require_readable(path, "environment map")?;
    }
    Ok(settings)
}

/// A setting the library rejects once it knows the scene (an empty crop, an
/// unknown camera) is a usage error; anything else a runtime error.
pub fn render_failure(e: render::RenderError) -> Failure {
    match e {
        render::RenderError::Settings(s) => Failure::usage(s),
        other => Failure::from(other),
    }
}

/// Output paths must be writable before any work is done.
pub fn checked_outputs(out: &OutputOptions, exr: &Path) -> Result<(), Failure> {
    check_output_dir(exr)?;
    if let Some(png) = &out.preview {
        check_output_dir(png)?;
    }
    Ok(())
}

pub fn run(
    scene_path: &Path,
    opts: &RenderOptions,
    out: &OutputOptions,
    load: &super::args::LoadArgs,
    report: &ReportArgs,
) -> Result<Exit, Failure> {
    let settings = checked_settings(opts)?;
    let exr = out
        .output
        .clone()
        .unwrap_or_else(|| default_output(scene_path, ".exr"));
    checked_outputs(out, &exr)?;
    let scene = super::scene::load(scene_path, load)?;
    print_warnings(&scene.stats.warnings);
    check_camera(&scene, &settings.camera)?;

    let interrupts = Interrupts::install()?;
    let progress = Progress::new(report.quiet);
    if !report.quiet {
        eprintln!(
            "rendering {} with {}, {} spp -> {}",
            scene_path.display(),
            integrator_name(settings.integrator),
            settings.spp,
            exr.display()
        );
    }
    let control = RenderControl {
        cancel: interrupts.cancel.clone(),
        progress: progress.callback(),
    };
    let result = render::render(&scene, &settings, &control);
    progress.finish();
    let output = result.map_err(render_failure)?;
    print_warnings(&output.stats.warnings);

    let name = integrator_name(settings.integrator);
    write_images(
        &output.film,
        "",
        &output.stats,
        &settings,
        name,
        scene_path,
        out,
        &exr,
    )?;
    let stopped = interrupts.received();
    if !report.quiet {
        summary(&output.film, &output.stats, stopped, &exr);
    }
    Ok(stopped.unwrap_or(Exit::Success))
}

/// The EXR (temporary name + rename, in the library) and the optional preview
/// of `preview_layer` (`""` = the beauty).
#[allow(clippy::too_many_arguments)]
pub fn write_images(
    film: &Film,
    preview_layer: &str,
    stats: &RenderStats,
    settings: &RenderSettings,
    integrator: &str,
    scene_path: &Path,
    out: &OutputOptions,
    exr: &Path,
) -> Result<(), Failure> {
    let meta = ExrMetadata {
        integrator: integrator.to_owned(),
        spp: stats.spp,
        seed: settings.seed,
        render_seconds: stats.seconds,
        scene_file: scene_path.display().to_string(),
        status: stats.status,
        extra: vec![("commandLine".to_owned(), command_line())],
    };
    render::write_exr(exr, film, compression(out.compression), out.half, &meta)?;
    if let Some(png) = &out.preview {
        render::write_png_preview(png, film, preview_layer, out.exposure, tonemap(out.tonemap))?;
    }
    Ok(())
}

/// The invocation, for the EXR header (reproducibility).
fn command_line() -> String {
    std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join(" ")
}

/// The final line on stderr: time, throughput, dropped samples, where it went.
pub fn summary(film: &Film, stats: &RenderStats, stopped: Option<Exit>, exr: &Path) {
    let status = match (stats.status, stopped) {
        (_, Some(Exit::Terminated)) => "partial: SIGTERM",
        (_, Some(_)) => "partial: interrupted",
        (RenderStatus::Partial, None) => "partial: time limit",
        (RenderStatus::Complete, None) => "complete",
    };
    eprintln!(
        "{}x{} px, {} spp in {:.2} s ({status}): {}samples/s, {}rays/s, {} non-finite samples dropped -> {}",
        film.full_width,
        film.full_height,
        stats.spp,
        stats.seconds,
        si(rate(stats.samples, stats.seconds)),
        si(rate(stats.rays, stats.seconds)),
        stats.nonfinite_dropped,
        exr.display()
    );
}
