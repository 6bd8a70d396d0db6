//! The packet queries (`Scene::intersect_packet`, `Scene::occluded_packet`)
//! against one ray at a time (`Scene::intersect`, `Scene::occluded`), in
//! packets of 8, on the rays a path tracer that runs 8 paths in lockstep
//! lanes traces: incoherent packets (paths at different depths, origins all
//! over the scene, cosine-distributed directions; shadow rays from scattered
//! points to random points on the lights), and, for comparison, coherent
//! camera rays of 8 neighbouring pixels. Cornell box (32 triangles) and the
//! Stanford bunny (skipped when the assets are absent).
//!
//!     cargo bench -p bvh-scene --bench packet
//!     cargo bench -p bvh-scene --bench packet -- 'cornell/bounce'
//!
//! For instruction counts, `PACKET_BENCH=scene/set/query` (e.g.
//! `cornell/bounce/closest-packet`) and `PACKET_REPS=k` trace that set k times
//! and exit, without criterion: the difference of two runs under
//! `valgrind --tool=callgrind` with different k, divided by the rays, is the
//! cost per ray.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Duration;

use bvh_scene::{LoadOptions, PACKET_LANES, Ray, Scene, ShadowRay, offset_ray_origin};
use criterion::{BenchmarkId, Criterion, Throughput};
use glam::{Vec3, Vec3A};

// The tests' helpers: the SplitMix64 RNG (fixed seeds) and the asset lookup.
#[path = "../tests/common/mod.rs"]
mod common;
use common::Rng;

/// Samples whose paths make the ray sets (each path gives up to 3 bounce
/// rays and a shadow ray per vertex).
const SAMPLES: usize = 1 << 15;

/// Fisher–Yates (Knuth, TAOCP vol. 2, §3.4.2, algorithm P).
fn shuffle<T>(rng: &mut Rng, v: &mut [T]) {
    for i in (1..v.len()).rev() {
        v.swap(i, rng.below(i + 1));
    }
}

/// The ray sets of one scene.
struct Sets {
    /// Camera rays, row-major: 8 consecutive are neighbouring pixels.
    primary: Vec<Ray>,
    /// Diffuse bounces of paths of random pixels, depths 1–3, shuffled.
    bounce: Vec<Ray>,
    /// Shadow rays from the path vertices to random points on the lights
    /// (the emissive triangles; a quad above the scene when there are none),
    /// shuffled.
    shadow: Vec<ShadowRay>,
}

fn ray(o: Vec3, d: Vec3) -> Ray {
    Ray::new(Vec3A::from(o), Vec3A::from(d), 0.0, f32::INFINITY)
}

/// A uniform point on the triangle `[a, b, c]` (Shirley & Chiu's square-root
/// parametrisation: Pharr, Jakob, Humphreys, PBRT 3rd ed., §13.6.5).
fn on_triangle([a, b, c]: [Vec3; 3], rng: &mut Rng) -> Vec3 {
    let su = rng.f32().sqrt();
    let (u, v) = (1.0 - su, rng.f32() * su);
    a * u + b * v + c * (1.0 - u - v)
}

fn sets(scene: &Scene) -> Sets {
    let (lo, hi) = (Vec3::from(scene.bounds.min), Vec3::from(scene.bounds.max));
    let centre = 0.5 * (lo + hi);
    let eye = centre + Vec3::new(0.0, 0.0, 1.2 * (hi - lo).length());
    let th = 20.0f32.to_radians().tan();
    let side = 256;
    let pixel = |x: f32, y: f32| {
        let px = (2.0 * x / side as f32 - 1.0) * th;
        let py = (1.0 - 2.0 * y / side as f32) * th;
        ray(eye, Vec3::new(px, py, -1.0).normalize())
    };
    let primary: Vec<Ray> = (0..side * side)
        .map(|k| pixel((k % side) as f32 + 0.5, (k / side) as f32 + 0.5))
        .collect();
    let lights: Vec<[Vec3; 3]> = if scene.area_lights.is_empty() {
        // A quad over the top of the bounds, half its width.
        let (q0, q1) = (lo + 0.25 * (hi - lo), lo + 0.75 * (hi - lo));
        let y = hi.y + 0.1 * (hi - lo).y;
        let p = |x: f32, z: f32| Vec3::new(x, y, z);
        vec![
            [p(q0.x, q0.z), p(q1.x, q0.z), p(q1.x, q1.z)],
            [p(q0.x, q0.z), p(q1.x, q1.z), p(q0.x, q1.z)],
        ]
    } else {
        scene
            .area_lights
            .iter()
            .map(|l| scene.triangle(l.primitive))
            .collect()
    };
    let mut rng = Rng::new(0x5eed);
    let (mut bounce, mut shadow) = (Vec::new(), Vec::new());
    for _ in 0..SAMPLES {
        let mut r = pixel(rng.f32() * side as f32, rng.f32() * side as f32);
        for _depth in 0..3 {
            let Some(hit) = scene.intersect(&r) else {
                break;
            };
            let n = Vec3::from(if hit.front_face {
                hit.geometric_normal
            } else {
                -hit.geometric_normal
            });
            let o = offset_ray_origin(hit.point.into(), n);
            let target = on_triangle(lights[rng.below(lights.len())], &mut rng);
            let to = target - o;
            let dist = to.length();
            if dist > 0.0 {
                shadow.push(ShadowRay {
                    origin: o,
                    direction: to / dist,
                    t_max: dist * (1.0 - 1e-3),
                });
            }
            // Cosine-weighted hemisphere (Malley's method: PBRT 3rd ed., §13.6.3).
            let (u1, u2) = (rng.f32(), rng.f32());
            let (rad, phi) = (u1.sqrt(), std::f32::consts::TAU * u2);
            let local = Vec3::new(rad * phi.cos(), rad * phi.sin(), (1.0 - u1).max(0.0).sqrt());
            let (t, b) = n.any_orthonormal_pair();
            r = ray(o, (local.x * t + local.y * b + local.z * n).normalize());
            bounce.push(r);
        }
    }
    shuffle(&mut rng, &mut bounce);
    shuffle(&mut rng, &mut shadow);
    Sets {
        primary,
        bounce,
        shadow,
    }
}

#[derive(Clone, Copy, Debug)]
enum Query {
    Closest,
    ClosestPacket,
    Occluded,
    OccludedPacket,
}

impl Query {
    const ALL: [Query; 4] = [
        Query::Closest,
        Query::ClosestPacket,
        Query::Occluded,
        Query::OccludedPacket,
    ];

    fn name(self) -> &'static str {
        match self {
            Query::Closest => "closest",
            Query::ClosestPacket => "closest-packet",
            Query::Occluded => "occluded",
            Query::OccludedPacket => "occluded-packet",
        }
    }
}

/// The shadow queries of `rays` (closest-hit sets traced as occlusion:
/// unbounded).
fn as_shadows(rays: &[Ray]) -> Vec<ShadowRay> {
    rays.iter()
        .map(|r| ShadowRay {
            origin: r.origin.into(),
            direction: r.direction.into(),
            t_max: r.tmax,
        })
        .collect()
}

fn as_rays(q: &[ShadowRay]) -> Vec<Ray> {
    q.iter()
        .map(|q| {
            Ray::new(
                Vec3A::from(q.origin),
                Vec3A::from(q.direction),
                0.0,
                q.t_max,
            )
        })
        .collect()
}

/// Traces the set and folds the answers into a number the optimiser keeps.
fn trace(scene: &Scene, rays: &[Ray], shadows: &[ShadowRay], query: Query) -> u64 {
    match query {
        Query::Closest => rays
            .iter()
            .map(|r| scene.intersect(r).map_or(0, |h| u64::from(h.primitive)))
            .sum(),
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
        Query::Occluded => shadows
            .iter()
            .filter(|q| scene.occluded(q.origin, q.direction, q.t_max))
            .count() as u64,
        Query::OccludedPacket => {
            let mut out = [false; PACKET_LANES];
            shadows
                .chunks(PACKET_LANES)
                .map(|p| {
                    scene.occluded_packet(p, &mut out);
                    out[..p.len()].iter().filter(|&&o| o).count() as u64
                })
                .sum()
        }
    }
}

fn scenes() -> Vec<(&'static str, PathBuf)> {
    let mut v = vec![(
        "cornell",
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell-box.gltf"),
    )];
    if let Some(bunny) = common::assets()
        .map(|a| a.join("gltf/stanford/bunny.glb"))
        .filter(|b| b.exists())
    {
        v.push(("bunny", bunny));
    }
    v
}

/// The (rays, shadow queries) of set `name`: the camera and bounce rays as
/// closest-hit rays and as unbounded shadow rays; the shadow set both ways.
fn set(s: &Sets, name: &str) -> Option<(Vec<Ray>, Vec<ShadowRay>)> {
    Some(match name {
        "primary" => (s.primary.clone(), as_shadows(&s.primary)),
        "bounce" => (s.bounce.clone(), as_shadows(&s.bounce)),
        "shadow" => (as_rays(&s.shadow), s.shadow.clone()),
        _ => return None,
    })
}

const SETS: [&str; 3] = ["primary", "bounce", "shadow"];

fn main() {
    if let Ok(which) = std::env::var("PACKET_BENCH") {
        // Fixed work for callgrind: scene/set/query, PACKET_REPS times.
        let reps: usize = std::env::var("PACKET_REPS")
            .ok()
            .and_then(|r| r.parse().ok())
            .unwrap_or(1);
        let parts: Vec<&str> = which.split('/').collect();
        let [scene_name, set_name, query_name] = parts[..] else {
            panic!("PACKET_BENCH=scene/set/query");
        };
        let Some((_, path)) = scenes().into_iter().find(|(n, _)| *n == scene_name) else {
            panic!("no scene {scene_name}");
        };
        let scene = Scene::load(&path, &LoadOptions::default()).expect("load");
        let s = sets(&scene);
        let (rays, shadows) = set(&s, set_name).expect("set: primary, bounce or shadow");
        let Some(query) = Query::ALL.into_iter().find(|q| q.name() == query_name) else {
            panic!("no query {query_name}");
        };
        let mut sum = 0;
        let start = std::time::Instant::now();
        for _ in 0..reps {
            sum += trace(&scene, &rays, &shadows, query);
        }
        let seconds = start.elapsed().as_secs_f64();
        let n = match query {
            Query::Closest | Query::ClosestPacket => rays.len(),
            _ => shadows.len(),
        };
        println!(
            "{which}: {n} rays x {reps}, checksum {sum}, {:.2} M rays/s",
            (n * reps) as f64 / seconds / 1e6
        );
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    for (name, path) in scenes() {
        let scene = match Scene::load(&path, &LoadOptions::default()) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("skipping {name}: {e}");
                continue;
            }
        };
        let s = sets(&scene);
        let mut g = c.benchmark_group(format!("packet/{name}"));
        g.sample_size(10);
        g.warm_up_time(Duration::from_millis(300));
        g.measurement_time(Duration::from_secs(2));
        for set_name in SETS {
            let Some((rays, shadows)) = set(&s, set_name) else {
                continue;
            };
            for query in Query::ALL {
                let n = match query {
                    Query::Closest | Query::ClosestPacket => rays.len(),
                    _ => shadows.len(),
                };
                g.throughput(Throughput::Elements(n as u64));
                g.bench_function(BenchmarkId::new(set_name, query.name()), |b| {
                    b.iter(|| black_box(trace(&scene, &rays, &shadows, query)))
                });
            }
        }
        g.finish();
    }
    c.final_summary();
}
