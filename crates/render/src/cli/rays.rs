//! `render rays SCENE --rays FILE.rays --hits OUT.hits`: traces a ray file with
//! the project's BVH, for timing against Embree on identical rays
//! (`../shared/peers/README.md`). Only the tracing is timed, after the build:
//! the clock covers the closest-hit query of every ray (the query Embree's
//! `rtcIntersect1` answers: distance and primitive, in the engine's own
//! numbering; `--walk` chooses packets, interleaved walks or one ray at a
//! time, with the same hits), and stops before the hits are renumbered to the soup's
//! triangle order of the file format (`Scene::source_triangle`, one table
//! read per hit: ≈ 4 % of the time of the 10⁶-triangle sphere's random rays,
//! whose reads of the 4 MiB table miss the cache) and written.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context as _, anyhow};
use bvh_scene::{Ray, RayWalk, Scene};
use glam::Vec3A;
use rayon::prelude::*;

use super::args::{RaysArgs, WalkArg};
use super::exit::{Exit, Failure, require_readable};

/// float32 [8] per ray: origin xyz, direction xyz, tnear, tfar.
const RAY_BYTES: usize = 32;
/// Embree's "no hit" primitive id.
const MISS: u32 = u32::MAX;

pub fn run(args: &RaysArgs) -> Result<Exit, Failure> {
    require_readable(&args.rays, "ray file")?;
    super::scene::check_output_dir(&args.hits)?;
    let scene = super::scene::load(&args.scene, &args.load)?;
    let bytes = std::fs::read(&args.rays)
        .with_context(|| format!("{}: cannot read the ray file", args.rays.display()))?;
    let rays = parse_rays(&bytes).with_context(|| args.rays.display().to_string())?;

    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = args.threads {
        pool = pool.num_threads(t as usize);
    }
    let pool = pool.build().context("cannot start the worker threads")?;
    let threads = pool.current_num_threads();
    let cpu_start = process_cpu_ns();
    let start = Instant::now();
    let hits: Vec<(f32, u32)> = pool.install(|| {
        let mut hits = vec![(f32::INFINITY, MISS); rays.len()];
        rays.par_chunks(CHUNK)
            .zip(hits.par_chunks_mut(CHUNK))
            .for_each(|(r, h)| trace(&scene, args.walk, r, h));
        hits
    });
    let seconds = start.elapsed().as_secs_f64();
    let cpu_seconds = cpu_start
        .zip(process_cpu_ns())
        .map(|(a, b)| b.saturating_sub(a) as f64 * 1e-9);
    let hits: Vec<(f32, u32)> = pool.install(|| {
        hits.par_iter()
            .map(|&(t, id)| (t, source_primitive(&scene, id)))
            .collect()
    });

    let mut out = Vec::with_capacity(hits.len() * 8);
    for (t, id) in &hits {
        out.extend_from_slice(&t.to_le_bytes());
        out.extend_from_slice(&id.to_le_bytes());
    }
    write_atomically(&args.hits, &out)?;
    let rays_per_s = if seconds > 0.0 {
        rays.len() as f64 / seconds
    } else {
        0.0
    };
    println!(
        "{}",
        serde_json::json!({
            "rays": rays.len(),
            "seconds": seconds,
            "rays_per_s": rays_per_s,
            "threads": threads,
            "hits": hits.iter().filter(|h| h.1 != MISS).count(),
            // CPU time of all threads while tracing: on a shared machine, wall
            // time includes waiting for a core; this does not (null off Linux).
            "cpu_seconds": cpu_seconds,
            "rays_per_cpu_s": cpu_seconds.filter(|c| *c > 0.0).map(|c| rays.len() as f64 / c),
        })
    );
    Ok(Exit::Success)
}

/// CPU time consumed so far by all threads of this process, in ns: the sum of
/// the first field (time on a CPU) of `/proc/self/task/*/schedstat` (Linux).
/// `None` where that is unavailable.
fn process_cpu_ns() -> Option<u64> {
    let mut total = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        total += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

/// Rays per parallel work item.
const CHUNK: usize = 1024;

/// Closest hits of `rays` into `out` as (t, primitive id in the BVH's
/// order), or Embree's miss.
fn trace(scene: &Scene, walk: WalkArg, rays: &[Ray], out: &mut [(f32, u32)]) {
    let mut hits = [None; CHUNK];
    let hits = &mut hits[..rays.len().min(CHUNK)];
    let walk = match walk {
        WalkArg::Auto => RayWalk::Auto,
        WalkArg::Single => RayWalk::Single,
        WalkArg::Interleaved => RayWalk::Interleaved,
        WalkArg::Packet => RayWalk::Packet,
    };
    scene.intersect_primitives_by(rays, hits, walk);
    for (o, h) in out.iter_mut().zip(hits.iter()) {
        *o = h.map_or((f32::INFINITY, MISS), |h| (h.t, h.primitive));
    }
}

/// The BVH-ordered triangle index mapped back to the order of the flattened
/// glTF triangles (the peers' `.tris` order, Embree's primitive ids): see
/// `Scene::source_triangle` for the order and the numbering of dropped
/// degenerate triangles. A miss (`MISS`: no scene has 2³² − 1 triangles)
/// stays a miss.
fn source_primitive(scene: &Scene, bvh_primitive: u32) -> u32 {
    if bvh_primitive == MISS {
        return MISS;
    }
    scene.source_triangle(bvh_primitive)
}

fn parse_rays(bytes: &[u8]) -> anyhow::Result<Vec<Ray>> {
    let chunks = bytes.chunks_exact(RAY_BYTES);
    if !chunks.remainder().is_empty() {
        return Err(anyhow!(
            "{} bytes is not a whole number of {RAY_BYTES}-byte rays",
            bytes.len()
        ));
    }
    chunks
        .enumerate()
        .map(|(i, chunk)| {
            let f = |k: usize| {
                let mut b = [0u8; 4];
                b.copy_from_slice(&chunk[4 * k..4 * k + 4]);
                f32::from_le_bytes(b)
            };
            let origin = Vec3A::new(f(0), f(1), f(2));
            let direction = Vec3A::new(f(3), f(4), f(5));
            let (tnear, tfar) = (f(6), f(7));
            // tfar may be +inf; everything else must be finite for the BVH traversal.
            if !origin.is_finite() || !direction.is_finite() || !tnear.is_finite() || tfar.is_nan()
            {
                return Err(anyhow!("ray {i}: non-finite origin, direction or tnear"));
            }
            if direction == Vec3A::ZERO {
                return Err(anyhow!("ray {i}: zero direction"));
            }
            Ok(Ray::new(origin, direction, tnear, tfar))
        })
        .collect()
}

/// Temporary name + rename, so an existing hits file is never left half-written.
fn write_atomically(path: &Path, data: &[u8]) -> Result<(), Failure> {
    render::output::write_file_atomically(path, data).context("cannot write the hits file")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray_bytes(v: [f32; 8]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    #[test]
    fn parses_rays_and_rejects_bad_ones() {
        let mut b = ray_bytes([1.0, 2.0, 3.0, 0.0, 0.0, -1.0, 0.0, f32::INFINITY]);
        b.extend(ray_bytes([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.5, 10.0]));
        let rays = parse_rays(&b).unwrap();
        assert_eq!(rays.len(), 2);
        assert_eq!(rays[0].origin, Vec3A::new(1.0, 2.0, 3.0));
        assert_eq!(rays[0].tmax, f32::INFINITY);
        assert_eq!((rays[1].tmin, rays[1].tmax), (0.5, 10.0));

        assert!(parse_rays(&b[..31]).is_err(), "truncated");
        let nan = ray_bytes([f32::NAN, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        assert!(parse_rays(&nan).is_err());
        let zero = ray_bytes([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        assert!(parse_rays(&zero).is_err());
    }
}
