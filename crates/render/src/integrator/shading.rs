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
}

impl LocalFrame {
    /// `brdf::Frame::from_normal(n)` (Duff et al. 2017, listing 3).
    #[inline(always)]
    pub fn from_normal(n: Vec3A) -> LocalFrame {
        let f = Frame::from_normal(n.into());
        LocalFrame {
            t: f.t.into(),
            b: f.b.into(),
            n,
        }
    }

    /// World → local (components along `t`, `b`, `n`), as `Frame::to_local`.
    #[inline(always)]
    pub fn to_local(self, v: Vec3A) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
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
