//! Helpers: scene paths, rendering with fixed settings, region statistics.

use std::path::PathBuf;

use bvh_scene::{LoadOptions, Scene};
use render::{Film, RenderControl, RenderOutput, RenderSettings};

/// `Z` of the module docs in `main.rs`.
pub const Z: f64 = 5.0;

pub fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

pub fn load(name: &str) -> Scene {
    Scene::load(&scene_path(name), &LoadOptions::default())
        .unwrap_or_else(|e| panic!("cannot load {name}: {e}"))
}

pub fn render(scene: &Scene, settings: &RenderSettings) -> RenderOutput {
    render::render(scene, settings, &RenderControl::default()).expect("render")
}

/// Mean of channel `c` over the pixels selected by `keep(x, y)` (full-frame
/// coordinates) and its standard error `sqrt(Σ varᵢ)/P`.
pub fn region_mean(film: &Film, c: usize, keep: impl Fn(u32, u32) -> bool) -> (f64, f64, usize) {
    let beauty = film.layer("").expect("beauty");
    let var = film.layer("variance").expect("variance");
    let w = film.data_window;
    let (mut s, mut v, mut n) = (0.0f64, 0.0f64, 0usize);
    for y in w.y0..w.y1 {
        for x in w.x0..w.x1 {
            if !keep(x, y) {
                continue;
            }
            let i = film.index_of(x, y).expect("inside");
            s += f64::from(beauty.pixel(i)[c]);
            v += f64::from(var.pixel(i)[c]);
            n += 1;
        }
    }
    assert!(n > 0, "empty region");
    (s / n as f64, v.sqrt() / n as f64, n)
}

/// Per-pixel values of channel `c` of the beauty and their variance of the mean.
pub fn pixels(film: &Film, c: usize) -> Vec<(f64, f64)> {
    let beauty = film.layer("").expect("beauty");
    let var = film.layer("variance").expect("variance");
    (0..film.data_window.area())
        .map(|i| (f64::from(beauty.pixel(i)[c]), f64::from(var.pixel(i)[c])))
        .collect()
}

pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("render-analytic-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}
