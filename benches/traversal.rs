//! Ray traversal throughput (rays/s): closest hit (`Scene::intersect`) and
//! occlusion (`Scene::occluded`) on primary (coherent), random (incoherent) and
//! diffuse-bounce rays, with 1 thread and with all threads, ray by ray and in
//! packets of 8 consecutive rays (`Scene::intersect_packet`,
//! `Scene::occluded_packet`), on the Cornell box (32 triangles), the Stanford
//! bunny (69k triangles, skipped when the assets are absent) and a generated
//! 1,048,576-triangle displaced sphere (the mesh of `tools/peers/make_mesh.py`).
//!
//!     cargo bench -p suite --bench traversal
//!     cargo bench -p suite --bench traversal -- 'bunny/primary'    # a subset
//!
//! The same rays as Embree's are traced by `render rays` (README, "`render rays`");
//! this bench measures the library calls without file IO.

mod common;

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use bvh_scene::{LoadOptions, PACKET_LANES, Ray, Scene, ShadowRay};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::Vec3;
use rayon::prelude::*;

/// Rays per parallel work item: large enough to amortise rayon's scheduling,
/// small enough to balance 2 cores.
const CHUNK: usize = 4096;

#[derive(Clone, Copy)]
enum Query {
    Closest,
    Occluded,
    /// `Closest` in packets of [`PACKET_LANES`] consecutive rays.
    ClosestPacket,
    /// `Occluded` in packets of [`PACKET_LANES`] consecutive rays.
    OccludedPacket,
}

impl Query {
    const ALL: [Query; 4] = [
        Query::Closest,
        Query::Occluded,
        Query::ClosestPacket,
        Query::OccludedPacket,
    ];

    fn name(self) -> &'static str {
        match self {
            Query::Closest => "closest",
            Query::Occluded => "occluded",
            Query::ClosestPacket => "closest-packet",
            Query::OccludedPacket => "occluded-packet",
        }
    }
}

/// Traces `rays` and folds the answers into a number the optimiser cannot drop.
fn trace(scene: &Scene, rays: &[Ray], query: Query) -> u64 {
    match query {
        Query::Closest => rays
            .iter()
            .map(|r| scene.intersect(r).map_or(0, |h| u64::from(h.primitive)))
            .sum(),
        Query::Occluded => rays
            .iter()
            .filter(|r| scene.occluded(Vec3::from(r.origin), Vec3::from(r.direction), r.tmax))
            .count() as u64,
        Query::ClosestPacket => {
            let mut hits = [None; PACKET_LANES];
            rays.chunks(PACKET_LANES)
                .map(|p| {
                    scene.intersect_packet(p, &mut hits);
                    hits[..p.len()]
                        .iter()
                        .map(|h| h.map_or(0, |h| u64::from(h.primitive)))
                        .sum::<u64>()
                })
                .sum()
        }
        Query::OccludedPacket => {
            let mut out = [false; PACKET_LANES];
            rays.chunks(PACKET_LANES)
                .map(|p| {
                    let q: [ShadowRay; PACKET_LANES] = std::array::from_fn(|l| {
                        let r = &p[l.min(p.len() - 1)];
                        ShadowRay {
                            origin: r.origin.into(),
                            direction: r.direction.into(),
                            t_max: r.tmax,
                        }
                    });
                    scene.occluded_packet(&q[..p.len()], &mut out);
                    out[..p.len()].iter().filter(|&&o| o).count() as u64
                })
                .sum()
        }
    }
}

fn trace_parallel(pool: &rayon::ThreadPool, scene: &Scene, rays: &[Ray], query: Query) -> u64 {
    pool.install(|| {
        rays.par_chunks(CHUNK)
            .map(|chunk| trace(scene, chunk, query))
            .sum()
    })
}

fn bench_scene(c: &mut Criterion, name: &str, path: &Path) {
    let scene = match Scene::load(path, &LoadOptions::default()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("skipping {name}: cannot load {}: {e}", path.display());
            return;
        }
    };
    let primary = common::primary_rays(&scene, 512, 512);
    let random = common::random_rays(&scene, 1 << 18, 1);
    let bounce = common::bounce_rays(&scene, &primary, 2);
    let all_threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pool = match rayon::ThreadPoolBuilder::new()
        .num_threads(all_threads)
        .build()
    {
        Ok(p) => p,
        Err(e) => {
            eprintln!("skipping {name}: no thread pool: {e}");
            return;
        }
    };
    eprintln!(
        "{name}: {} triangles, rays: primary {}, random {}, bounce {}; {all_threads} threads",
        scene.triangle_count(),
        primary.len(),
        random.len(),
        bounce.len()
    );

    let mut group = c.benchmark_group(format!("traversal/{name}"));
    group.sample_size(10);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(3));
    for (set, rays) in [
        ("primary", &primary),
        ("random", &random),
        ("bounce", &bounce),
    ] {
        group.throughput(Throughput::Elements(rays.len() as u64));
        for query in Query::ALL {
            let id = format!("{set}/{}", query.name());
            group.bench_with_input(BenchmarkId::new(id.clone(), "1thread"), rays, |b, rays| {
                b.iter(|| black_box(trace(&scene, rays, query)))
            });
            group.bench_with_input(
                BenchmarkId::new(id, format!("{all_threads}threads")),
                rays,
                |b, rays| b.iter(|| black_box(trace_parallel(&pool, &scene, rays, query))),
            );
        }
    }
    group.finish();
}

fn traversal(c: &mut Criterion) {
    let cornell = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.gltf");
    bench_scene(c, "cornell", &cornell);
    if let Some(bunny) = common::asset("gltf/stanford/bunny.glb") {
        bench_scene(c, "bunny", &bunny);
    }
    match common::generated_sphere(512, 1024) {
        Ok(sphere) => bench_scene(c, "sphere-1m", &sphere),
        Err(e) => eprintln!("skipping sphere-1m: cannot write the generated mesh: {e}"),
    }
}

criterion_group!(benches, traversal);
criterion_main!(benches);
