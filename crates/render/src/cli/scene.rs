//! Loading the scene named on the command line, and choosing its camera.

use std::path::Path;

use bvh_scene::{CameraSelector, LoadOptions, Scene};

use super::args::LoadArgs;
use super::exit::{Failure, require_readable};
use super::settings::preset;

/// Loads `path`. A file that cannot be opened is a usage error (exit 2); a file
/// that opens but does not load (invalid glTF, missing buffer …) a runtime error.
pub fn load(path: &Path, load: &LoadArgs) -> Result<Scene, Failure> {
    require_readable(path, "scene")?;
    let options = LoadOptions {
        preset: preset(load.preset),
        ..LoadOptions::default()
    };
    Ok(Scene::load(path, &options)?)
}

/// Loading warnings, one `warning:` line each.
pub fn print_warnings(warnings: &[String]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

/// The camera must exist; else a usage error that lists the scene's cameras.
pub fn check_camera(scene: &Scene, selector: &CameraSelector) -> Result<(), Failure> {
    let Err(e) = scene.camera(selector) else {
        return Ok(());
    };
    let list = if scene.cameras.is_empty() {
        "the scene has no cameras (only the default one, without --camera)".to_owned()
    } else {
        let names = scene
            .cameras
            .iter()
            .enumerate()
            .map(|(i, c)| match &c.name {
                Some(n) => format!("{i} \"{n}\""),
                None => format!("{i} (unnamed)"),
            })
            .collect::<Vec<_>>();
        format!("the scene's cameras are: {}", names.join(", "))
    };
    Err(Failure::usage(anyhow::anyhow!("--camera: {e}; {list}")))
}

/// `<stem><suffix>` in the current directory, e.g. `cornell-box.exr`.
pub fn default_output(scene: &Path, suffix: &str) -> std::path::PathBuf {
    let mut name = scene
        .file_stem()
        .map(|s| s.to_os_string())
        .unwrap_or_else(|| "render".into());
    name.push(suffix);
    std::path::PathBuf::from(name)
}

/// The directory an output goes into must exist: checked before a long render
/// rather than after it (a write failure, exit 1).
pub fn check_output_dir(path: &Path) -> Result<(), Failure> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if dir.is_dir() {
        Ok(())
    } else {
        Err(Failure::Runtime(anyhow::anyhow!(
            "{}: cannot write: directory {} does not exist",
            path.display(),
            dir.display()
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_output_keeps_inner_dots() {
        assert_eq!(
            default_output(Path::new("scenes/cornell-box.gltf"), ".exr"),
            Path::new("cornell-box.exr")
        );
        assert_eq!(
            default_output(Path::new("a.b.glb"), ".compare.exr"),
            Path::new("a.b.compare.exr")
        );
    }
}
