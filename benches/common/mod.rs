//! Shared helpers of the top-level benches: where the assets are, a generated
//! large mesh, and deterministic ray sets.
//!
//! Each bench includes this file with `mod common;`; not every bench uses every
//! item.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use bvh_scene::{Ray, Scene};
use glam::{Vec3, Vec3A};

/// `$RENDER_ASSETS`, else `<repo>/../shared/assets`; `None` (with the reason
/// printed) when the folder is absent.
pub fn assets_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("RENDER_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets"));
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "skipping asset benches: {} is absent (set RENDER_ASSETS)",
            dir.display()
        );
        None
    }
}

/// An asset file, or `None` with the reason printed.
pub fn asset(relative: &str) -> Option<PathBuf> {
    let path = assets_dir()?.join(relative);
    if path.is_file() {
        Some(path)
    } else {
        eprintln!("skipping: asset {} is absent", path.display());
        None
    }
}

/// Radius of the displaced sphere at polar angle `theta`, azimuth `phi`: the
/// formula of `tools/peers/make_mesh.py` (same triangles, same order).
fn radius(theta: f64, phi: f64) -> f64 {
    1.0 + 0.08 * (7.0 * theta).sin() * (5.0 * phi).cos() + 0.03 * (23.0 * theta + 2.0 * phi).sin()
}

/// Positions and triangle indices of the displaced UV sphere with `lat` rings
/// of `lon` vertices: `2 · lat · lon` triangles, counter-clockwise from outside.
pub fn displaced_sphere(lat: u32, lon: u32) -> (Vec<[f32; 3]>, Vec<u32>) {
    use std::f64::consts::PI;
    let mut pos = Vec::with_capacity((lat * lon + 2) as usize);
    pos.push([0.0, radius(0.0, 0.0) as f32, 0.0]);
    for i in 0..lat {
        let theta = PI * f64::from(i + 1) / f64::from(lat + 1);
        let (st, ct) = theta.sin_cos();
        for j in 0..lon {
            let phi = 2.0 * PI * f64::from(j) / f64::from(lon);
            let r = radius(theta, phi);
            pos.push([
                (r * st * phi.cos()) as f32,
                (r * ct) as f32,
                (-r * st * phi.sin()) as f32,
            ]);
        }
    }
    pos.push([0.0, -radius(PI, 0.0) as f32, 0.0]);
    let south = 1 + lat * lon;
    let v = |i: u32, j: u32| 1 + i * lon + j % lon;
    let mut idx = Vec::with_capacity(6 * (lat * lon) as usize);
    for j in 0..lon {
        idx.extend([0, v(0, j), v(0, j + 1)]);
    }
    for i in 0..lat.saturating_sub(1) {
        for j in 0..lon {
            let (a, b, c, d) = (v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1));
            idx.extend([a, b, c, a, c, d]);
        }
    }
    for j in 0..lon {
        idx.extend([v(lat - 1, j), south, v(lat - 1, j + 1)]);
    }
    (pos, idx)
}

/// Writes a one-mesh `.glb` (POSITION + u32 indices, the loader's default
/// material): `render bench`'s writer, to a temporary name then renamed.
pub fn write_glb(path: &Path, pos: &[[f32; 3]], idx: &[u32]) -> std::io::Result<()> {
    let positions: Vec<Vec3> = pos.iter().map(|p| Vec3::from_array(*p)).collect();
    let tmp = path.with_extension("glb.tmp");
    std::fs::write(&tmp, render::bench_suite::glb_bytes(&positions, idx))?;
    std::fs::rename(tmp, path)
}

/// The displaced sphere as a `.glb` in the cargo target's temporary folder
/// (written once per size).
pub fn generated_sphere(lat: u32, lon: u32) -> std::io::Result<PathBuf> {
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("sphere-{lat}x{lon}.glb"));
    if !path.is_file() {
        let (pos, idx) = displaced_sphere(lat, lon);
        write_glb(&path, &pos, &idx)?;
    }
    Ok(path)
}

/// SplitMix64 (Steele, Lea & Flood, "Fast splittable pseudorandom number
/// generators", OOPSLA 2014): tiny, seeded, good enough for ray sets.
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1): the top 24 bits as an f32 mantissa.
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }
}

/// Uniform direction on the unit sphere (z = 1 − 2u, φ = 2πv).
fn uniform_sphere(rng: &mut SplitMix64) -> Vec3 {
    let z = 1.0 - 2.0 * rng.next_f32();
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = std::f32::consts::TAU * rng.next_f32();
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

fn ray(o: Vec3, d: Vec3) -> Ray {
    Ray::new(Vec3A::from(o), Vec3A::from(d), 0.0, f32::INFINITY)
}

/// Coherent camera rays framed like `../shared/peers/embree_rays.py run`: the
/// bounds' centre seen from +Z at 1.2 × the diagonal, 40° vertical fov, one ray
/// through each pixel centre, row-major from the top-left.
pub fn primary_rays(scene: &Scene, width: u32, height: u32) -> Vec<Ray> {
    let (lo, hi) = (Vec3::from(scene.bounds.min), Vec3::from(scene.bounds.max));
    let centre = 0.5 * (lo + hi);
    let eye = centre + Vec3::new(0.0, 0.0, 1.2 * (hi - lo).length());
    let th = (20.0f32).to_radians().tan();
    let aspect = width as f32 / height as f32;
    let mut rays = Vec::with_capacity((width * height) as usize);
    for y in 0..height {
        for x in 0..width {
            let px = (2.0 * (x as f32 + 0.5) / width as f32 - 1.0) * th * aspect;
            let py = (1.0 - 2.0 * (y as f32 + 0.5) / height as f32) * th;
            rays.push(ray(eye, Vec3::new(px, py, -1.0).normalize()));
        }
    }
    rays
}

/// Incoherent rays: origins uniform in the bounds, directions uniform on the sphere.
pub fn random_rays(scene: &Scene, n: usize, seed: u64) -> Vec<Ray> {
    let (lo, hi) = (Vec3::from(scene.bounds.min), Vec3::from(scene.bounds.max));
    let mut rng = SplitMix64(seed);
    (0..n)
        .map(|_| {
            let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            ray(lo + u * (hi - lo), uniform_sphere(&mut rng))
        })
        .collect()
}

/// Diffuse-bounce rays: at each hit of `primary`, a cosine-weighted direction
/// about the geometric normal turned towards the incoming ray, leaving from the
/// offset hit point (what a path tracer's second segment traces).
pub fn bounce_rays(scene: &Scene, primary: &[Ray], seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix64(seed);
    primary
        .iter()
        .filter_map(|r| {
            let hit = scene.intersect(r)?;
            let n = Vec3::from(if hit.front_face {
                hit.geometric_normal
            } else {
                -hit.geometric_normal
            });
            // Cosine-weighted hemisphere (Malley's method): a uniform disk point lifted.
            let (u1, u2) = (rng.next_f32(), rng.next_f32());
            let (rad, phi) = (u1.sqrt(), std::f32::consts::TAU * u2);
            let local = Vec3::new(rad * phi.cos(), rad * phi.sin(), (1.0 - u1).max(0.0).sqrt());
            let (t, b) = n.any_orthonormal_pair();
            let d = (local.x * t + local.y * b + local.z * n).normalize();
            Some(ray(bvh_scene::offset_ray_origin(hit.point.into(), n), d))
        })
        .collect()
}
