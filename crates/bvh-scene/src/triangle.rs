//! Watertight ray–triangle intersection (Woop, Benthin, Wald 2013, "Watertight
//! Ray/Triangle Intersection", JCGT 2(1)), on triangles stored coordinate-major.
//!
//! The ray is sheared once into a frame where it runs along +z from the origin
//! ([`ShearedRay`]); every vertex is transformed by the same operations whatever
//! triangle it belongs to, and the edge functions of a shared edge are then the
//! same products with opposite signs, so a ray through an edge or a vertex hits
//! at least one of the triangles that share it. Embree's robust mode (the
//! reference of `../shared/peers`) uses this test; the Möller–Trumbore test of
//! obvhs leaked through edges of closed meshes (PERF.md: 3 rays per 10⁶ on a
//! 1 M-triangle sphere).

use glam::{Vec2, Vec3A, Vec3Swizzles};

use crate::Ray;

/// A triangle's vertices by coordinate: `p[a]` holds coordinate `a` of v0, v1, v2
/// (lanes x, y, z). 48 bytes; the ray's axis permutation is an index into `p`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SoaTriangle {
    p: [Vec3A; 3],
}

impl SoaTriangle {
    pub(crate) fn new(v: [Vec3A; 3]) -> Self {
        SoaTriangle {
            p: [
                Vec3A::new(v[0].x, v[1].x, v[2].x),
                Vec3A::new(v[0].y, v[1].y, v[2].y),
                Vec3A::new(v[0].z, v[1].z, v[2].z),
            ],
        }
    }
}

/// Per-ray constants of the watertight test: the axis permutation (kz = the
/// dominant axis of the direction) and the shear `S = (dx/dz, dy/dz, 1/dz)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShearedRay {
    k: [usize; 3],
    /// Origin in permuted order.
    o: [f32; 3],
    s: [f32; 3],
    pub(crate) tmin: f32,
}

/// Edge functions, determinant and scaled distance of one ray–triangle pair.
struct Edges {
    /// (U, V, W): the barycentric weights of v0, v1, v2 times `det`.
    uvw: Vec3A,
    det: f32,
}

impl ShearedRay {
    pub(crate) fn new(ray: &Ray) -> Self {
        let d = ray.direction;
        let a = d.abs();
        // Woop et al. §3: kz = the largest |d| component, kx and ky the next ones
        // cyclically. (Their swap of kx and ky for dz < 0 only keeps the winding
        // of the 2-D test; both windings are accepted here.)
        let kz = if a.x > a.y {
            if a.x > a.z { 0 } else { 2 }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let kx = (kz + 1) % 3;
        let ky = (kx + 1) % 3;
        let (d, o) = (d.to_array(), ray.origin.to_array());
        // One division: S = (dx, dy, 1)·(1/dz). (Rounded differently from dx/dz,
        // but the same for every triangle of the ray, which is what watertightness needs.)
        let inv_dz = 1.0 / d[kz];
        ShearedRay {
            k: [kx, ky, kz],
            o: [o[kx], o[ky], o[kz]],
            s: [d[kx] * inv_dz, d[ky] * inv_dz, inv_dz],
            tmin: ray.tmin,
        }
    }

    /// Sheared 2-D vertex coordinates and the z coordinates (before the 1/dz scale).
    #[inline(always)]
    fn transform(&self, tri: &SoaTriangle) -> (Vec3A, Vec3A, Vec3A) {
        let [kx, ky, kz] = self.k;
        let z = tri.p[kz] - Vec3A::splat(self.o[2]);
        let x = tri.p[kx] - Vec3A::splat(self.o[0]) - self.s[0] * z;
        let y = tri.p[ky] - Vec3A::splat(self.o[1]) - self.s[1] * z;
        (x, y, z)
    }

    /// The edge functions, or `None` when the ray passes outside the triangle
    /// (or the triangle is edge-on).
    #[inline(always)]
    fn edges(&self, x: Vec3A, y: Vec3A) -> Option<Edges> {
        // Lanes: x = (Ax, Bx, Cx), y = (Ay, By, Cy).
        // U = Cx·By − Cy·Bx, V = Ax·Cy − Ay·Cx, W = Bx·Ay − By·Ax (Woop et al. eq. 6).
        let mut uvw = x.zxy() * y.yzx() - y.zxy() * x.yzx();
        if uvw.cmpeq(Vec3A::ZERO).any() {
            // An edge function rounded to zero: recompute all three in double
            // precision (Woop et al. §3.3), so that the sign is exact for these
            // f32 inputs and still consistent between the triangles of an edge.
            let (x, y) = (x.as_dvec3(), y.as_dvec3());
            let e = x.zxy() * y.yzx() - y.zxy() * x.yzx();
            uvw = e.as_vec3a();
        }
        let neg = uvw.cmplt(Vec3A::ZERO).any();
        let pos = uvw.cmpgt(Vec3A::ZERO).any();
        if neg && pos {
            return None;
        }
        let det = uvw.x + uvw.y + uvw.z;
        if det == 0.0 {
            return None;
        }
        Some(Edges { uvw, det })
    }

    /// Distance to `tri` within `[tmin, tmax]`, or ∞.
    #[inline(always)]
    pub(crate) fn intersect(&self, tri: &SoaTriangle, tmax: f32) -> f32 {
        let (x, y, z) = self.transform(tri);
        let Some(e) = self.edges(x, y) else {
            return f32::INFINITY;
        };
        // T = U·Az + V·Bz + W·Cz with z scaled by 1/dz; t = T/det.
        let t = e.uvw.dot(z * self.s[2]) / e.det;
        if t >= self.tmin && t <= tmax {
            t
        } else {
            f32::INFINITY
        }
    }

    /// Barycentric weights (of v1, v2) of the ray's crossing of `tri`'s plane.
    pub(crate) fn barycentrics(&self, tri: &SoaTriangle) -> Vec2 {
        let (x, y, _) = self.transform(tri);
        let uvw = x.zxy() * y.yzx() - y.zxy() * x.yzx();
        let det = uvw.x + uvw.y + uvw.z;
        if det == 0.0 {
            return Vec2::ZERO;
        }
        Vec2::new(uvw.y, uvw.z) / det
    }
}
