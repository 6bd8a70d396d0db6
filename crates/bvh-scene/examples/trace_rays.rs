//! Traces a peers ray file (`../shared/peers/README.md`) with `Scene::intersect`
//! on one thread, the same query `render rays` times, without building `render`:
//!
//!     cargo run --release -p bvh-scene --example trace_rays -- SCENE RAYS HITS [TRIS] [REPEAT]
//!
//! Writes HITS (t, source-order primitive id; miss = (+inf, 0xFFFFFFFF)) and prints
//! one JSON-like line with the best-of-REPEAT time. With TRIS (the peers' `.tris`
//! soup) it also checks that `Scene::source_triangle` maps every triangle onto the
//! soup triangle with the same vertices (to 1e-5 of the scene size).
use std::path::Path;
use std::time::Instant;

use bvh_scene::{LoadOptions, Ray, Scene};
use glam::{Vec3, Vec3A};

fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        eprintln!("usage: trace_rays SCENE RAYS HITS [TRIS|-] [REPEAT]");
        std::process::exit(2);
    }
    let scene = match Scene::load(Path::new(&args[1]), &LoadOptions::default()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let raw = f32s(&std::fs::read(&args[2]).expect("read rays"));
    let rays: Vec<Ray> = raw
        .chunks_exact(8)
        .map(|r| {
            Ray::new(
                Vec3A::new(r[0], r[1], r[2]),
                Vec3A::new(r[3], r[4], r[5]),
                r[6],
                r[7],
            )
        })
        .collect();
    if let Some(tris) = args.get(4).filter(|t| t.as_str() != "-") {
        let soup = f32s(&std::fs::read(tris).expect("read tris"));
        let size = Vec3::from(scene.bounds.diagonal()).length();
        let mut bad = 0usize;
        for p in 0..scene.triangle_count() as u32 {
            let s = scene.source_triangle(p) as usize;
            let ours = scene.triangle(p);
            let ok = soup.len() >= 9 * (s + 1)
                && (0..3).all(|k| {
                    let v = Vec3::from_slice(&soup[9 * s + 3 * k..]);
                    (v - ours[k]).length() <= 1e-5 * size
                });
            if !ok {
                if bad < 5 {
                    eprintln!("triangle {p} -> source {s}: {ours:?} differs");
                }
                bad += 1;
            }
        }
        println!(
            "source order: {bad} of {} triangles differ from {tris} ({} in the soup)",
            scene.triangle_count(),
            soup.len() / 9
        );
    }
    let repeat: usize = args.get(5).and_then(|r| r.parse().ok()).unwrap_or(3);
    let mut hits = vec![(f32::INFINITY, u32::MAX); rays.len()];
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        let start = Instant::now();
        for (h, ray) in hits.iter_mut().zip(&rays) {
            *h = match scene.intersect(ray) {
                Some(hit) => (hit.t, scene.source_triangle(hit.primitive)),
                None => (f32::INFINITY, u32::MAX),
            };
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    let mut out = Vec::with_capacity(8 * hits.len());
    for (t, id) in &hits {
        out.extend_from_slice(&t.to_le_bytes());
        out.extend_from_slice(&id.to_le_bytes());
    }
    std::fs::write(&args[3], out).expect("write hits");
    println!(
        "{{\"rays\": {}, \"seconds\": {best:.4}, \"mrays_per_s\": {:.3}, \"hits\": {}}}",
        rays.len(),
        rays.len() as f64 / best / 1e6,
        hits.iter().filter(|h| h.1 != u32::MAX).count()
    );
}
