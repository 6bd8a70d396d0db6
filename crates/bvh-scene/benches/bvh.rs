//! BVH build per preset and closest-hit / occlusion traversal (primary and random
//! rays, Mrays/s via Throughput::Elements), per layout, on the Stanford bunny and on
//! a procedurally generated ≥ 1 M-triangle mesh.
//!
//! `cargo bench -p bvh-scene --bench bvh`

use std::path::{Path, PathBuf};

use bvh_scene::{BuildPreset, BvhLayout, LoadOptions, Ray, Scene};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::{Vec3, Vec3A};

const RAYS: usize = 100_000;

fn next(state: &mut u64) -> f32 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 40) as f32 / (1u64 << 24) as f32
}

/// A displaced sphere of 2·n² triangles written as a glTF (via a temp file).
fn procedural_mesh(n: usize) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bvh-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut pos = Vec::with_capacity((n + 1) * (n + 1) * 3);
    for j in 0..=n {
        for i in 0..=n {
            let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
            let (th, ph) = (v * std::f32::consts::PI, u * std::f32::consts::TAU);
            let r = 1.0 + 0.05 * (13.0 * th).sin() * (17.0 * ph).cos();
            pos.extend_from_slice(&[
                r * th.sin() * ph.cos(),
                r * th.cos(),
                r * th.sin() * ph.sin(),
            ]);
        }
    }
    let mut idx: Vec<u32> = Vec::with_capacity(n * n * 6);
    for j in 0..n as u32 {
        for i in 0..n as u32 {
            let a = j * (n as u32 + 1) + i;
            let b = a + n as u32 + 1;
            idx.extend_from_slice(&[a, b, a + 1, a + 1, b, b + 1]);
        }
    }
    let mut bin: Vec<u8> = pos.iter().flat_map(|f| f.to_le_bytes()).collect();
    let plen = bin.len();
    bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join("mesh.bin"), &bin).expect("bin");
    let doc = serde_json::json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": pos.len() / 3, "type": "VEC3", "min": [-1.1, -1.1, -1.1], "max": [1.1, 1.1, 1.1]},
            {"bufferView": 1, "componentType": 5125, "count": idx.len(), "type": "SCALAR"}],
        "bufferViews": [{"buffer": 0, "byteLength": plen}, {"buffer": 0, "byteOffset": plen, "byteLength": idx.len() * 4}],
        "buffers": [{"uri": "mesh.bin", "byteLength": bin.len()}]
    });
    let path = dir.join("mesh.gltf");
    std::fs::write(&path, doc.to_string()).expect("gltf");
    path
}

/// Primary rays: a 316×316 pinhole grid from the default camera; random rays:
/// origins in the bounds, uniform directions.
fn rays(scene: &Scene) -> (Vec<Ray>, Vec<Ray>) {
    let cam = scene
        .camera(&bvh_scene::CameraSelector::Default)
        .expect("camera");
    let eye = cam.world_from_camera.w_axis.truncate();
    let side = (RAYS as f32).sqrt() as usize;
    let tan = (0.5 * bvh_scene::DEFAULT_CAMERA_YFOV).tan();
    let primary = (0..side * side)
        .map(|k| {
            let (x, y) = (
                (k % side) as f32 / side as f32 * 2.0 - 1.0,
                (k / side) as f32 / side as f32 * 2.0 - 1.0,
            );
            let d = cam
                .world_from_camera
                .transform_vector3(Vec3::new(x * tan, -y * tan, -1.0))
                .normalize();
            Ray::new(Vec3A::from(eye), Vec3A::from(d), 0.0, f32::INFINITY)
        })
        .collect();
    let (lo, hi) = (Vec3::from(scene.bounds.min), Vec3::from(scene.bounds.max));
    let mut s = 1u64;
    let random = (0..RAYS)
        .map(|_| {
            let o = lo + (hi - lo) * Vec3::new(next(&mut s), next(&mut s), next(&mut s));
            let d = (Vec3::new(next(&mut s), next(&mut s), next(&mut s)) * 2.0 - 1.0)
                .normalize_or(Vec3::Y);
            Ray::new(Vec3A::from(o), Vec3A::from(d), 0.0, f32::INFINITY)
        })
        .collect();
    (primary, random)
}

fn bench_scene(c: &mut Criterion, name: &str, path: &Path, presets: &[BuildPreset]) {
    let mut g = c.benchmark_group(format!("build/{name}"));
    g.sample_size(10);
    for &preset in presets {
        for layout in BvhLayout::ALL {
            g.bench_function(
                BenchmarkId::new(format!("{layout:?}"), format!("{preset:?}")),
                |b| {
                    b.iter(|| {
                        Scene::load_with_layout(
                            path,
                            &LoadOptions {
                                scene: None,
                                preset,
                            },
                            layout,
                        )
                        .expect("load")
                    })
                },
            );
        }
    }
    g.finish();
    for layout in BvhLayout::ALL {
        let scene = Scene::load_with_layout(path, &LoadOptions::default(), layout).expect("load");
        eprintln!(
            "{name} {layout:?}: {} tris, load {:.3} s, build {:.3} s, {} nodes, {:.1} bytes/triangle",
            scene.triangle_count(),
            scene.stats.load_seconds,
            scene.stats.build_seconds,
            scene.stats.bvh_nodes,
            scene.stats.memory_bytes as f64 / scene.triangle_count() as f64
        );
        let (primary, random) = rays(&scene);
        let mut g = c.benchmark_group(format!("traverse/{name}/{layout:?}"));
        g.sample_size(10);
        for (kind, set) in [("primary", &primary), ("random", &random)] {
            g.throughput(Throughput::Elements(set.len() as u64));
            g.bench_function(format!("closest/{kind}"), |b| {
                b.iter(|| set.iter().filter(|r| scene.intersect(r).is_some()).count())
            });
            g.bench_function(format!("occluded/{kind}"), |b| {
                b.iter(|| {
                    set.iter()
                        .filter(|r| scene.occluded(r.origin.into(), r.direction.into(), 1e30))
                        .count()
                })
            });
        }
        g.finish();
    }
}

fn benches(c: &mut Criterion) {
    let assets = std::env::var_os("RENDER_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/assets"));
    let bunny = assets.join("gltf/stanford/bunny.glb");
    if bunny.exists() {
        bench_scene(c, "bunny", &bunny, &BuildPreset::ALL);
    } else {
        eprintln!("skipping the bunny: {} not found", bunny.display());
    }
    let mesh = procedural_mesh(708); // 2·708² = 1,002,528 triangles
    bench_scene(
        c,
        "sphere1M",
        &mesh,
        &[BuildPreset::Fastest, BuildPreset::Medium],
    );
}

criterion_group!(bvh, benches);
criterion_main!(bvh);
