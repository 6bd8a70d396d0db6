//! `render info SCENE [--json]`: the scene's statistics.

use bvh_scene::{Projection, Scene};
use serde_json::json;

use super::args::InfoArgs;
use super::exit::{Exit, Failure};

pub fn run(args: &InfoArgs) -> Result<Exit, Failure> {
    let scene = super::scene::load(&args.scene, &args.load)?;
    let info = to_json(&scene, &args.scene.display().to_string());
    if args.json {
        println!("{info}");
    } else {
        super::scene::print_warnings(&scene.stats.warnings);
        print_table(&info);
    }
    Ok(Exit::Success)
}

fn to_json(scene: &Scene, file: &str) -> serde_json::Value {
    let s = &scene.stats;
    let cameras = scene
        .cameras
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let projection = match c.projection {
                Projection::Perspective { yfov, .. } => {
                    json!({"perspective": {"yfov_degrees": yfov.to_degrees()}})
                }
                Projection::Orthographic { xmag, ymag, .. } => {
                    json!({"orthographic": {"xmag": xmag, "ymag": ymag}})
                }
            };
            json!({"index": i, "name": c.name, "projection": projection})
        })
        .collect::<Vec<_>>();
    json!({
        "file": file,
        "triangles": s.triangles,
        "unique_triangles": s.unique_triangles,
        "degenerate_triangles": s.degenerate_triangles,
        "meshes": s.meshes,
        "instances": s.instances,
        "materials": s.materials,
        "textures": s.textures,
        "lights": {
            "point": s.point_lights,
            "spot": s.spot_lights,
            "directional": s.directional_lights,
            "area": s.area_lights,
        },
        "cameras": s.cameras,
        "camera_list": cameras,
        "bounds": {
            "min": scene.bounds.min.to_array(),
            "max": scene.bounds.max.to_array(),
        },
        "bvh_nodes": s.bvh_nodes,
        "memory_bytes": s.memory_bytes,
        "load_seconds": s.load_seconds,
        "build_seconds": s.build_seconds,
        "skipped_primitives": s.skipped_primitives,
        "warnings": s.warnings,
    })
}

/// A two-column table of the same facts as the JSON.
fn print_table(info: &serde_json::Value) {
    let row = |k: &str, v: String| println!("{k:<22} {v}");
    let num = |k: &str| info[k].to_string();
    row("file", info["file"].as_str().unwrap_or_default().to_owned());
    row("triangles", num("triangles"));
    row("unique triangles", num("unique_triangles"));
    row("degenerate (dropped)", num("degenerate_triangles"));
    row("meshes", num("meshes"));
    row("instances", num("instances"));
    row("materials", num("materials"));
    row("textures", num("textures"));
    let l = &info["lights"];
    row(
        "lights",
        format!(
            "{} point, {} spot, {} directional, {} emissive triangles",
            l["point"], l["spot"], l["directional"], l["area"]
        ),
    );
    row("cameras", num("cameras"));
    for c in info["camera_list"].as_array().into_iter().flatten() {
        let name = c["name"].as_str().unwrap_or("(unnamed)");
        row(
            &format!("  camera {}", c["index"]),
            format!("{name} {}", c["projection"]),
        );
    }
    let b = &info["bounds"];
    row("bounds", format!("{} .. {}", b["min"], b["max"]));
    row("BVH nodes", num("bvh_nodes"));
    let mib = info["memory_bytes"].as_f64().unwrap_or(0.0) / (1024.0 * 1024.0);
    row(
        "memory",
        format!("{} bytes ({mib:.2} MiB)", info["memory_bytes"]),
    );
    let secs = |k: &str| format!("{:.3} s", info[k].as_f64().unwrap_or(0.0));
    row("load time", secs("load_seconds"));
    row("BVH build time", secs("build_seconds"));
    row("skipped primitives", num("skipped_primitives"));
}
