//! The local geometry of a shading point, shared by the estimators.
//!
//! Held in `Vec3A` lanes (one SIMD register per vector): every lane's products
//! and sums are those of the `Vec3` formulas in the same order (`dot` adds
//! `x`, `y`, then `z`), so the results are the same bit for bit, in fewer
//! instructions.

use bvh_scene::Hit;
use glam::{Vec3, Vec3A};

use brdf::Frame;

/// [`brdf::Frame`] in `Vec3A` lanes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LocalFrame {
    pub t: Vec3A,
    pub b: Vec3A,
    pub n: Vec3A,
    /// The basis by coordinate: `by_axis[a]` = (t[a], b[a], n[a]), for
    /// [`LocalFrame::to_local`].
    by_axis: [Vec3A; 3],
}

impl LocalFrame {
    /// `brdf::Frame::from_normal(n)` (Duff et al. 2017, listing 3).
    #[inline(always)]
    pub fn from_normal(n: Vec3A) -> LocalFrame {
        let f = Frame::from_normal(n.into());
        let (t, b) = (Vec3A::from(f.t), Vec3A::from(f.b));
        LocalFrame {
            t,
            b,
            n,
            by_axis: [0, 1, 2].map(|a| Vec3A::new(t[a], b[a], n[a])),
        }
    }

    /// World → local (components along `t`, `b`, `n`), as `Frame::to_local`.
    #[inline(always)]
    ///
    /// Three lane-wise products and two sums over the transposed basis: lane
    /// by lane `(v.x·t.x + v.y·t.y) + v.z·t.z`, the products and the order of
    /// `Vec3A::dot`, so bit for bit its result, without three horizontal sums
    /// and the repacking of three scalars (≈ 20 → 8 instructions a call, two
    /// calls per path vertex; callgrind, Cornell box).
    pub fn to_local(self, v: Vec3A) -> Vec3 {
        let [x, y, z] = self.by_axis;
        Vec3::from(x * v.x + y * v.y + z * v.z)
    }

    /// Local → world, as `Frame::to_world`.
    #[inline(always)]
    pub fn to_world(self, v: Vec3) -> Vec3A {
        self.t * v.x + self.b * v.y + self.n * v.z
    }
}

/// A hit seen from the ray that found it: normals turned to the viewer's side
/// (every surface reflects on both sides; emission keeps its own sidedness,
/// decided by [`bvh_scene::Scene::emission`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShadingPoint {
    pub p: Vec3A,
    /// Geometric normal on the viewer's side.
    pub ng: Vec3A,
    /// Shading frame, `z` = shading normal on the viewer's side.
    pub frame: LocalFrame,
    /// Unit direction to the viewer, world space.
    pub wo: Vec3A,
}

impl ShadingPoint {
    #[inline(always)]
    pub fn new(hit: &Hit, ray_dir: Vec3A) -> ShadingPoint {
        let wo = -ray_dir;
        let ng = hit.geometric_normal;
        let ns = hit.shading_normal;
        let flip = ng.dot(wo) < 0.0;
        let (ng, mut ns) = if flip { (-ng, -ns) } else { (ng, ns) };
        // A shading normal can face away from the viewer where interpolation bends it
        // past the silhouette; fall back to the geometric normal there.
        if ns.dot(wo) <= 0.0 {
            ns = ng;
        }
        ShadingPoint {
            p: hit.point,
            ng,
            frame: LocalFrame::from_normal(ns),
            wo,
        }
    }

    /// `wo` in the shading frame.
    #[inline(always)]
    pub fn wo_local(&self) -> Vec3 {
        self.frame.to_local(self.wo)
    }

    /// `true` when world direction `wi` leaves on the viewer's side of both normals
    /// (light arriving from behind the geometric surface would leak through it).
    #[inline(always)]
    pub fn same_side(&self, wi: Vec3A) -> bool {
        wi.dot(self.ng) > 0.0 && wi.dot(self.frame.n) > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`LocalFrame::to_local`] equals the three `Vec3A::dot`s bit for bit,
    /// for frames around the poles, the axes and random normals, and vectors
    /// of mixed magnitudes.
    #[test]
    fn to_local_equals_dots() {
        let mut state = 0x9e37_79b9_u32;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            (state >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
        };
        let mut normals = vec![Vec3A::Z, -Vec3A::Z, Vec3A::X, -Vec3A::Y];
        let mut vectors = vec![Vec3A::ZERO, Vec3A::X, Vec3A::new(1e-30, -3e20, 0.5)];
        for _ in 0..2000 {
            let n = Vec3A::new(next(), next(), next()).normalize_or(Vec3A::Z);
            normals.push(n);
            vectors.push(Vec3A::new(next(), next() * 1e3, next() * 1e-3));
        }
        for (i, &n) in normals.iter().enumerate() {
            let f = LocalFrame::from_normal(n);
            for &v in &vectors[i % 7..(i % 7) + 20] {
                let dots = [v.dot(f.t), v.dot(f.b), v.dot(f.n)];
                assert_eq!(
                    f.to_local(v).to_array().map(f32::to_bits),
                    dots.map(f32::to_bits),
                    "n {n} v {v}"
                );
            }
        }
    }
}
