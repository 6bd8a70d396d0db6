//! Primary rays from a glTF camera (perspective or orthographic).
//!
//! Raster convention: pixel `(0, 0)` is the top-left pixel, `x` right, `y` down;
//! the raster position `(x + jx, y + jy)` with jitter `j ∈ [0,1)²` covers the
//! pixel square (box filter). The camera looks down its local −Z with +Y up
//! (glTF 2.0 §3.10). Overriding the resolution keeps the vertical field of view
//! (perspective `yfov`, orthographic `ymag`); the horizontal one follows the
//! image aspect.

use bvh_scene::{Camera, Projection, Ray};
use glam::{Mat4, Vec2, Vec3, Vec3A};

/// Image height when neither `--width` nor `--height` is given.
pub const DEFAULT_HEIGHT: u32 = 512;

/// A camera bound to an image resolution.
#[derive(Clone, Debug)]
pub struct CameraModel {
    world_from_camera: Mat4,
    /// `world_from_camera.transform_point3(Vec3::ZERO)`, the projection centre
    /// (every perspective ray's origin), computed once.
    position: Vec3,
    width: u32,
    height: u32,
    kind: CameraKind,
}

#[derive(Clone, Copy, Debug)]
enum CameraKind {
    /// `tan(yfov/2)` and the image aspect `W/H`.
    Perspective {
        tan_half: f32,
        aspect: f32,
        znear: f32,
    },
    /// Half extents of the view in metres.
    Orthographic {
        half_w: f32,
        half_h: f32,
        znear: f32,
    },
}

/// The camera's own aspect ratio (width/height), if it has one.
pub fn camera_aspect(camera: &Camera) -> Option<f32> {
    match camera.projection {
        Projection::Perspective { aspect_ratio, .. } => aspect_ratio,
        Projection::Orthographic { xmag, ymag, .. } => {
            let a = xmag.abs() / ymag.abs();
            a.is_finite().then_some(a)
        }
    }
    .filter(|a| a.is_finite() && *a > 0.0)
}

/// Output resolution: both given → as given; one given → the other from the
/// camera's aspect (1 when it has none); none → [`DEFAULT_HEIGHT`] tall.
pub fn resolve_resolution(camera: &Camera, width: Option<u32>, height: Option<u32>) -> (u32, u32) {
    let aspect = camera_aspect(camera).unwrap_or(1.0);
    let from_h = |h: u32| ((h as f32 * aspect).round() as u32).max(1);
    let from_w = |w: u32| ((w as f32 / aspect).round() as u32).max(1);
    match (width, height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, from_w(w)),
        (None, Some(h)) => (from_h(h), h),
        (None, None) => (from_h(DEFAULT_HEIGHT), DEFAULT_HEIGHT),
    }
}

impl CameraModel {
    pub fn new(camera: &Camera, width: u32, height: u32) -> CameraModel {
        let aspect = width as f32 / height as f32;
        let kind = match camera.projection {
            Projection::Perspective { yfov, znear, .. } => CameraKind::Perspective {
                tan_half: (0.5 * yfov).tan(),
                aspect,
                znear: znear.max(0.0),
            },
            Projection::Orthographic { ymag, znear, .. } => CameraKind::Orthographic {
                half_w: ymag.abs() * aspect,
                half_h: ymag.abs(),
                znear: znear.max(0.0),
            },
        };
        CameraModel {
            world_from_camera: camera.world_from_camera,
            position: camera.world_from_camera.transform_point3(Vec3::ZERO),
            width,
            height,
            kind,
        }
    }

    pub fn width(&self) -> u32 {
        self.width
    }
    pub fn height(&self) -> u32 {
        self.height
    }

    /// World-space camera position (the projection centre for perspective).
    pub fn position(&self) -> Vec3 {
        self.position
    }

    /// The unit-direction ray through raster point `raster` (pixel units, `y` down).
    /// `t` along it is the distance from the camera (origin) in metres.
    pub fn generate_ray(&self, raster: Vec2) -> Ray {
        // NDC in [-1, 1], +y up.
        let nx = 2.0 * raster.x / self.width as f32 - 1.0;
        let ny = 1.0 - 2.0 * raster.y / self.height as f32;
        // In `Vec3A` lanes: each lane's products and sums are those of the
        // `Vec3` formulas (`normalize`, `transform_vector3`,
        // `normalize_or_zero`) in the same order, so the ray is the same bit
        // for bit, without repacking three scalars per vector.
        let (o, d_cam, znear) = match self.kind {
            CameraKind::Perspective {
                tan_half,
                aspect,
                znear,
            } => {
                let d = Vec3A::new(nx * tan_half * aspect, ny * tan_half, -1.0);
                let d = d * (1.0 / d.dot(d).sqrt());
                // The near plane z = −znear is reached at t = znear / |d.z|.
                (Vec3A::from(self.position), d, znear / -d.z)
            }
            CameraKind::Orthographic {
                half_w,
                half_h,
                znear,
            } => (
                Vec3A::from(self.world_from_camera.transform_point3(Vec3::new(
                    nx * half_w,
                    ny * half_h,
                    0.0,
                ))),
                Vec3A::NEG_Z,
                znear,
            ),
        };
        let d = self.world_from_camera.transform_vector3a(d_cam);
        // `normalize_or_zero`: `rcp.is_finite() && rcp > 0` as two float
        // comparisons (both false for NaN), not integer tests on the bits,
        // and lane-wise, as a mask on `d · rcp` (the compiler made the scalar
        // condition a branch on the bits and a spill: −8.4 instructions a
        // sample, callgrind, Cornell box `path`, 128², 16 spp).
        let rcp = Vec3A::splat(1.0 / d.dot(d).sqrt());
        let usable = rcp.cmpgt(Vec3A::ZERO) & rcp.cmplt(Vec3A::INFINITY);
        let d = Vec3A::select(usable, d * rcp, Vec3A::ZERO);
        // `Ray::new` bit for bit, its inverse direction in lanes (`d` is unit
        // or zero, so finite).
        bvh_scene::finite_ray(o, d, znear, f32::INFINITY)
    }

    /// The raster position (pixel units, `y` down) whose ray passes through the
    /// world point `p`: the inverse of [`Self::generate_ray`]. `None` when `p`
    /// is not in front of the camera (perspective: `z ≥ 0` in camera space).
    pub fn project(&self, p: Vec3) -> Option<Vec2> {
        let q = self.world_from_camera.inverse().transform_point3(p);
        let (nx, ny) = match self.kind {
            CameraKind::Perspective {
                tan_half, aspect, ..
            } => {
                if q.z >= 0.0 {
                    return None;
                }
                (q.x / (-q.z * tan_half * aspect), q.y / (-q.z * tan_half))
            }
            CameraKind::Orthographic { half_w, half_h, .. } => (q.x / half_w, q.y / half_h),
        };
        let r = Vec2::new(
            0.5 * (nx + 1.0) * self.width as f32,
            0.5 * (1.0 - ny) * self.height as f32,
        );
        r.is_finite().then_some(r)
    }

    /// The camera's viewing direction (−Z) in world space.
    pub fn forward(&self) -> Vec3 {
        self.world_from_camera
            .transform_vector3(Vec3::NEG_Z)
            .normalize_or_zero()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn persp(yfov: f32, aspect: Option<f32>) -> Camera {
        Camera {
            name: None,
            world_from_camera: Mat4::IDENTITY,
            projection: Projection::Perspective {
                yfov,
                aspect_ratio: aspect,
                znear: 0.0,
            },
        }
    }

    #[test]
    fn resolution_keeps_aspect() {
        let c = persp(1.0, Some(2.0));
        assert_eq!(resolve_resolution(&c, None, None), (1024, 512));
        assert_eq!(resolve_resolution(&c, Some(100), None), (100, 50));
        assert_eq!(resolve_resolution(&c, None, Some(10)), (20, 10));
        assert_eq!(resolve_resolution(&c, Some(7), Some(9)), (7, 9));
    }

    #[test]
    fn perspective_corners_and_centre() {
        let yfov = 1.0f32;
        let cam = CameraModel::new(&persp(yfov, None), 200, 100);
        let centre = cam.generate_ray(Vec2::new(100.0, 50.0));
        assert!((Vec3::from(centre.direction) - Vec3::NEG_Z).length() < 1e-6);
        // Top edge (y = 0) looks up by yfov/2; the vertical fov is kept.
        let top = Vec3::from(cam.generate_ray(Vec2::new(100.0, 0.0)).direction);
        assert!((top.y.atan2(-top.z) - 0.5 * yfov).abs() < 1e-5);
        // Left edge: x negative; horizontal half-angle tan = aspect·tan(yfov/2).
        let left = Vec3::from(cam.generate_ray(Vec2::new(0.0, 50.0)).direction);
        assert!(((-left.x / -left.z) - 2.0 * (0.5 * yfov).tan()).abs() < 1e-5);
    }

    /// `project` inverts `generate_ray`: the ray through `project(p)` passes through `p`.
    #[test]
    fn project_inverts_generate_ray() {
        let c = Camera {
            name: None,
            world_from_camera: Mat4::from_rotation_translation(
                glam::Quat::from_rotation_y(0.4) * glam::Quat::from_rotation_x(-0.3),
                Vec3::new(0.5, 1.6, 4.0),
            ),
            projection: Projection::Perspective {
                yfov: 0.7,
                aspect_ratio: None,
                znear: 0.0,
            },
        };
        let cam = CameraModel::new(&c, 64, 48);
        for raster in [
            Vec2::new(3.25, 40.5),
            Vec2::new(32.0, 24.0),
            Vec2::new(60.0, 1.0),
        ] {
            let r = cam.generate_ray(raster);
            let p = Vec3::from(r.origin) + 3.7 * Vec3::from(r.direction);
            let back = cam.project(p).expect("in front");
            assert!((back - raster).length() < 1e-3, "{raster} → {back}");
        }
        assert!(cam.project(cam.position() - 2.0 * cam.forward()).is_none());
    }

    #[test]
    fn orthographic_is_parallel() {
        let c = Camera {
            name: None,
            world_from_camera: Mat4::from_translation(Vec3::new(0.0, 0.0, 5.0)),
            projection: Projection::Orthographic {
                xmag: 2.0,
                ymag: 1.0,
                znear: 0.1,
            },
        };
        let cam = CameraModel::new(&c, 40, 20);
        let r = cam.generate_ray(Vec2::new(0.0, 0.0));
        assert!((Vec3::from(r.origin) - Vec3::new(-2.0, 1.0, 5.0)).length() < 1e-6);
        assert_eq!(Vec3::from(r.direction), Vec3::NEG_Z);
        assert_eq!(r.tmin, 0.1);
    }
}
