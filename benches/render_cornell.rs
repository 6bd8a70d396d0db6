//! End-to-end render of the measured Cornell box (`scenes/cornell-box.gltf`,
//! ceiling light) at 256×256 through the library API `render::render`, with the
//! `direct` and the `path` (unbounded depth) integrators, all threads.
//! Throughput = camera samples (width × height × spp), so criterion's
//! "elements/s" is samples/s, the figure compared with Mitsuba 3 in the
//! README's "Path tracing against Mitsuba 3".
//!
//!     cargo bench -p suite --bench render_cornell

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use bvh_scene::{LoadOptions, Scene};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use render::{IntegratorKind, RenderControl, RenderSettings};

const SIZE: u32 = 256;

fn render_cornell(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.gltf");
    if !path.is_file() {
        eprintln!("skipping render_cornell: {} is absent", path.display());
        return;
    }
    let scene = match Scene::load(&path, &LoadOptions::default()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!(
                "skipping render_cornell: cannot load {}: {e}",
                path.display()
            );
            return;
        }
    };
    let control = RenderControl {
        cancel: Arc::new(AtomicBool::new(false)),
        progress: None,
    };

    let mut group = c.benchmark_group("render_cornell/256x256");
    group.sample_size(10);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(5));
    for (name, integrator, spp) in [
        ("direct", IntegratorKind::Direct, 4),
        ("path", IntegratorKind::Path, 4),
    ] {
        let settings = RenderSettings {
            width: Some(SIZE),
            height: Some(SIZE),
            spp,
            integrator,
            max_depth: None,
            ..RenderSettings::default()
        };
        group.throughput(Throughput::Elements(u64::from(SIZE * SIZE * spp)));
        group.bench_function(BenchmarkId::new(name, format!("{spp}spp")), |b| {
            b.iter(|| match render::render(&scene, &settings, &control) {
                Ok(out) => black_box(out.stats.samples),
                Err(e) => panic!("render failed: {e}"),
            })
        });
    }
    group.finish();
}

criterion_group!(benches, render_cornell);
criterion_main!(benches);
