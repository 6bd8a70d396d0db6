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

use glam::{Vec2, Vec3A, Vec3Swizzles, Vec4};

use crate::Ray;

/// A triangle's vertices by coordinate: `p[a]` holds coordinate `a` of v0, v1, v2
/// (lanes x, y, z). 48 bytes; the ray's axis permutation is an index into `p`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SoaTriangle {
    p: [Vec3A; 3],
}

impl SoaTriangle {
    /// Coordinate `a` of vertex `v`: `coord(a)[v]`.
    pub(crate) fn coord(&self, a: usize) -> Vec3A {
        self.p[a]
    }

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
    k: [Axis; 3],
    /// Origin in permuted order.
    o: [f32; 3],
    s: [f32; 3],
    pub(crate) tmin: f32,
}

/// A coordinate axis, the type of [`ShearedRay`]'s permutation: indexing a
/// triangle's three coordinate rows by `axis as usize` needs no bounds check
/// (the compiler knows the value is below 3), where a `usize` index cost a
/// compare and a branch per row and test (six instructions per packet leaf
/// visit, ≈ 0.5 % of a path-traced Cornell-box sample's instructions).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
enum Axis {
    X = 0,
    Y = 1,
    Z = 2,
}

/// `PERMUTATION[kz]`: `[kx, ky, kz]`, kx and ky the axes after kz cyclically.
const PERMUTATION: [[Axis; 3]; 3] = [
    [Axis::Y, Axis::Z, Axis::X],
    [Axis::Z, Axis::X, Axis::Y],
    [Axis::X, Axis::Y, Axis::Z],
];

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
        // As selects (the larger of x and y, then against z), which compile
        // to conditional moves: nested `if`s became a three-way branch on
        // the direction, unpredictable for bounce rays.
        let (m, i) = if a.x > a.y { (a.x, 0) } else { (a.y, 1) };
        let kz = if m > a.z { i } else { 2 };
        let k = PERMUTATION[kz];
        let (d, o) = (d.to_array(), ray.origin.to_array());
        let (kx, ky) = (k[0] as usize, k[1] as usize);
        // One division: S = (dx, dy, 1)·(1/dz). (Rounded differently from dx/dz,
        // but the same for every triangle of the ray, which is what watertightness needs.)
        let inv_dz = 1.0 / d[kz];
        ShearedRay {
            k,
            o: [o[kx], o[ky], o[kz]],
            s: [d[kx] * inv_dz, d[ky] * inv_dz, inv_dz],
            tmin: ray.tmin,
        }
    }

    /// The axis permutation `(kx, ky, kz)`, the origin in permuted order and
    /// the shear `(dx/dz, dy/dz, 1/dz)` (for the packet test, which keeps
    /// them in lanes).
    pub(crate) fn parts(&self) -> ([usize; 3], [f32; 3], [f32; 3]) {
        let (kx, ky, kz) = self.axes();
        ([kx, ky, kz], self.o, self.s)
    }

    /// `(kx, ky, kz)` as indices, each read from its own field: the
    /// compiler then knows each is below 3 (the range of [`Axis`]), and
    /// indexing a triangle's rows by them needs no bounds check. Through
    /// `self.k.map(..)` the three bytes were copied as one 24-bit value, the
    /// range was lost, and every packet leaf visit decoded the axes again
    /// with three bounds checks. Measured with callgrind (Cornell box, `path`,
    /// 128², 16 spp, one thread): a closest-hit query 621.6 → 598.4
    /// instructions, a shadow ray 326.4 → 306.2; the run 1,506.3 M →
    /// 1,475.5 M (bunny random rays, `render rays`: 540.4 M → 534.6 M).
    #[inline(always)]
    fn axes(&self) -> (usize, usize, usize) {
        (self.k[0] as usize, self.k[1] as usize, self.k[2] as usize)
    }

    /// Sheared 2-D vertex coordinates and the z coordinates (before the 1/dz scale).
    #[inline(always)]
    fn transform(&self, tri: &SoaTriangle) -> (Vec3A, Vec3A, Vec3A) {
        let (kx, ky, kz) = self.axes();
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
        self.bary_terms(tri).barycentrics()
    }

    /// [`BaryTerms`] of the ray's crossing of `tri`'s plane, in single
    /// precision (Woop et al. eq. 6, the operations of [`ShearedRay::edges`]
    /// before its double-precision fallback).
    pub(crate) fn bary_terms(&self, tri: &SoaTriangle) -> BaryTerms {
        let (x, y, _) = self.transform(tri);
        let uvw = x.zxy() * y.yzx() - y.zxy() * x.yzx();
        BaryTerms {
            v: uvw.y,
            w: uvw.z,
            det: uvw.x + uvw.y + uvw.z,
        }
    }
}

/// A hit's barycentric weights before the division: the edge functions `V`,
/// `W` of v1, v2 and `det = (U + V) + W` (Woop et al. eq. 6–7), so that a
/// traversal keeps them from the packet test that found the hit, and divides
/// once, at the end.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct BaryTerms {
    v: f32,
    w: f32,
    det: f32,
}

impl BaryTerms {
    pub(crate) fn new(v: f32, w: f32, det: f32) -> Self {
        BaryTerms { v, w, det }
    }

    /// `(V, W, det)`.
    pub(crate) fn parts(self) -> (f32, f32, f32) {
        (self.v, self.w, self.det)
    }

    /// `(V, W) / det`: the weights of v1 and v2 (zero for an edge-on triangle).
    ///
    /// In `Vec4` lanes, the zero chosen by a lane mask: the same quotients
    /// (IEEE division lane by lane) and the same `+0.0` where `det` is ±0,
    /// in fewer instructions than the scalar test, whose flag the compiler
    /// turned into a lane mask by moves and shifts. Measured with callgrind
    /// (Cornell box, `path`, 128², 16 spp, one thread): a closest-hit query
    /// 594.5 → 589.5 instructions, the run 1,459.6 M → 1,455.1 M.
    #[inline(always)]
    pub(crate) fn barycentrics(self) -> Vec2 {
        let det = Vec4::splat(self.det);
        let q = Vec4::new(self.v, self.w, 0.0, 0.0) / det;
        let q = Vec4::select(det.cmpeq(Vec4::ZERO), Vec4::ZERO, q);
        Vec2::new(q.x, q.y)
    }
}

/// A leaf of one triangle: its slot and the triangle, one cache line.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct Single {
    /// The BVH slot of the triangle.
    pub(crate) first: u32,
    pub(crate) tri: SoaTriangle,
}

/// Four triangles in SIMD lanes, for one BVH leaf of 2–4: `p[a][v]` holds coordinate `a` of vertex `v`
/// of the four triangles. Lanes `count..4` repeat lane 0 and are masked off.
/// 160 bytes at a 32-byte boundary, so always within three cache lines (as at
/// 64-byte alignment, which padded it to 192 B: the leaves took 17 % more).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(crate) struct Tri4 {
    /// The BVH slot of lane 0; lane `l` is slot `first + l`.
    pub(crate) first: u32,
    /// Triangles in the packet, 1–4.
    pub(crate) count: u32,
    /// The lane mask of lanes `0..count`, in the 8 bytes of padding before
    /// `p` (the size stays 160): one load per packet test instead of a table
    /// lookup of `count` (4 instructions), measured with callgrind on the
    /// path-traced Cornell box (128², 16 spp, one thread): a closest-hit
    /// query 598.4 → 594.5 instructions, a shadow ray 284.0 → 282.0, the run
    /// 1,464.1 M → 1,459.6 M.
    valid: u32,
    p: [[Vec4; 3]; 3],
}

const _: () = assert!(size_of::<Tri4>() == 160);

impl Tri4 {
    /// The packet of `tris` (1 to 4 triangles), the first at slot `first`.
    pub(crate) fn new(tris: &[SoaTriangle], first: u32) -> Self {
        debug_assert!((1..=4).contains(&tris.len()));
        let lane = |l: usize| &tris[if l < tris.len() { l } else { 0 }];
        let p = std::array::from_fn(|a| {
            std::array::from_fn(|v| {
                Vec4::from_array(std::array::from_fn(|l| lane(l).p[a].to_array()[v]))
            })
        });
        Tri4 {
            first,
            count: tris.len() as u32,
            valid: LANES_BELOW[tris.len() & 7],
            p,
        }
    }

    /// Coordinate `a` of vertex `v` of the packet's lanes: `coords()[a][v]`.
    pub(crate) fn coords(&self) -> &[[Vec4; 3]; 3] {
        &self.p
    }

    /// Lane `l` as a single triangle.
    pub(crate) fn lane(&self, l: usize) -> SoaTriangle {
        SoaTriangle {
            p: self
                .p
                .map(|v| Vec3A::new(v[0].to_array()[l], v[1].to_array()[l], v[2].to_array()[l])),
        }
    }
}

impl ShearedRay {
    /// [`ShearedRay::intersect`] of the four lanes at once: the closest lane
    /// within `[tmin, tmax]` (the lowest among equal distances, as the scalar
    /// test in slot order finds) as (slot, t, its [`ShearedRay::bary_terms`]:
    /// the same lane values, so the hit's barycentrics need no second test
    /// of its triangle). Every lane performs the scalar
    /// test's operations in the same order (sheared vertices, edge functions
    /// `(U, V, W)`, `det = (U + V) + W`, `T = (U·Az + V·Bz) + W·Cz` with z scaled
    /// by 1/dz), so the distances are bit-identical to it; a packet in which an
    /// edge function rounds to zero takes the scalar path, lane by lane, for
    /// its double-precision recomputation (Woop et al. §3.3).
    #[inline(always)]
    pub(crate) fn intersect4(&self, tri: &Tri4, tmax: f32) -> Option<(usize, f32, BaryTerms)> {
        let (kx, ky, kz) = self.axes();
        let o = self.o.map(Vec4::splat);
        let s = self.s.map(Vec4::splat);
        let (px, py, pz) = (&tri.p[kx], &tri.p[ky], &tri.p[kz]);
        let z = [pz[0] - o[2], pz[1] - o[2], pz[2] - o[2]];
        let x: [Vec4; 3] = std::array::from_fn(|v| px[v] - o[0] - s[0] * z[v]);
        let y: [Vec4; 3] = std::array::from_fn(|v| py[v] - o[1] - s[1] * z[v]);
        // U = Cx·By − Cy·Bx, V = Ax·Cy − Ay·Cx, W = Bx·Ay − By·Ax (Woop et al. eq. 6).
        let u = x[2] * y[1] - y[2] * x[1];
        let v = x[0] * y[2] - y[0] * x[2];
        let w = x[1] * y[0] - y[1] * x[0];
        let valid = tri.valid;
        let zero = Vec4::ZERO;
        let any_zero = u.cmpeq(zero) | v.cmpeq(zero) | w.cmpeq(zero);
        if (any_zero.bitmask() & valid) != 0 {
            return self.intersect4_by_lane(tri, tmax);
        }
        let neg = u.cmplt(zero) | v.cmplt(zero) | w.cmplt(zero);
        let pos = u.cmpgt(zero) | v.cmpgt(zero) | w.cmpgt(zero);
        let det = (u + v) + w;
        let inside = !(neg.bitmask() & pos.bitmask()) & !det.cmpeq(zero).bitmask() & valid;
        if inside == 0 {
            return None;
        }
        let t = ((u * (z[0] * s[2]) + v * (z[1] * s[2])) + w * (z[2] * s[2])) / det;
        let ok = inside
            & t.cmpge(Vec4::splat(self.tmin)).bitmask()
            & t.cmple(Vec4::splat(tmax)).bitmask();
        if ok == 0 {
            return None;
        }
        let ts = t.to_array();
        let mut best = ok.trailing_zeros() as usize;
        let mut rest = ok & (ok - 1);
        while rest != 0 {
            let l = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if ts[l] < ts[best] {
                best = l;
            }
        }
        // No edge function of a valid lane is zero here, so the scalar test
        // would not have recomputed them: these are `bary_terms`' values.
        let terms = BaryTerms {
            v: v.to_array()[best],
            w: w.to_array()[best],
            det: det.to_array()[best],
        };
        Some((tri.first as usize + best, ts[best], terms))
    }

    /// The scalar test on each lane in order, keeping the first smallest distance.
    #[cold]
    fn intersect4_by_lane(&self, tri: &Tri4, tmax: f32) -> Option<(usize, f32, BaryTerms)> {
        let first = tri.first as usize;
        let (slot, t) = closest_in_order(first..first + tri.count as usize, tmax, |slot, tmax| {
            self.intersect(&tri.lane(slot - first), tmax)
        })?;
        Some((slot, t, self.bary_terms(&tri.lane(slot - first))))
    }
}

/// The first smallest distance over `slots` in order, as (slot, t):
/// `test(slot, tmax)` returns t ≤ tmax or ∞, so the first slot hit is taken,
/// then strictly closer ones (the scalar order the packet test reproduces).
pub(crate) fn closest_in_order(
    slots: std::ops::Range<usize>,
    tmax: f32,
    mut test: impl FnMut(usize, f32) -> f32,
) -> Option<(usize, f32)> {
    let (mut tmax, mut best) = (tmax, None);
    for slot in slots {
        let t = test(slot, tmax);
        if t.is_finite() && (best.is_none() || t < tmax) {
            tmax = t;
            best = Some((slot, t));
        }
    }
    best
}

/// `LANES_BELOW[n]`: the lane mask of lanes `0..n` (`n` ≤ 4; larger entries unused).
const LANES_BELOW: [u32; 8] = [0b0000, 0b0001, 0b0011, 0b0111, 0b1111, 0, 0, 0];
