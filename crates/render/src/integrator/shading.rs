//! The local geometry of a shading point, shared by the estimators.

use bvh_scene::Hit;
use glam::Vec3;

use brdf::Frame;

/// A hit seen from the ray that found it: normals turned to the viewer's side
/// (every surface reflects on both sides; emission keeps its own sidedness,
/// decided by [`bvh_scene::Scene::emission`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShadingPoint {
    pub p: Vec3,
    /// Geometric normal on the viewer's side.
    pub ng: Vec3,
    /// Shading frame, `z` = shading normal on the viewer's side.
    pub frame: Frame,
    /// Unit direction to the viewer, world space.
    pub wo: Vec3,
}

impl ShadingPoint {
    pub fn new(hit: &Hit, ray_dir: Vec3) -> ShadingPoint {
        let wo = -ray_dir;
        let flip = hit.geometric_normal.dot(wo) < 0.0;
        let ng = if flip {
            -hit.geometric_normal
        } else {
            hit.geometric_normal
        };
        let mut ns = if flip {
            -hit.shading_normal
        } else {
            hit.shading_normal
        };
        // A shading normal can face away from the viewer where interpolation bends it
        // past the silhouette; fall back to the geometric normal there.
        if ns.dot(wo) <= 0.0 {
            ns = ng;
        }
        ShadingPoint {
            p: hit.point,
            ng,
            frame: Frame::from_normal(ns),
            wo,
        }
    }

    /// `wo` in the shading frame.
    pub fn wo_local(&self) -> Vec3 {
        self.frame.to_local(self.wo)
    }

    /// `true` when world direction `wi` leaves on the viewer's side of both normals
    /// (light arriving from behind the geometric surface would leak through it).
    pub fn same_side(&self, wi: Vec3) -> bool {
        wi.dot(self.ng) > 0.0 && wi.dot(self.frame.n) > 0.0
    }
}
