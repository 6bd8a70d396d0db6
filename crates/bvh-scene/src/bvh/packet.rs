//! Packet traversal: up to [`LANES`] rays through the wide BVH at once, with
//! AVX, for callers that have many rays in hand (the path tracer traces the
//! paths of one pixel together: [`crate::Scene::intersect_packet`]).
//!
//! The packet shares one stack and one walk of the tree (Wald, Slusallek,
//! Benthin, Wagner 2001, "Interactive rendering with coherent ray tracing";
//! Wald, Benthin, Boulos 2008, "Getting rid of packets", §2, for the masked
//! form): an entry carries the mask of the rays that entered its box and the
//! nearest of their entry distances. Each inner node is tested ray by ray with
//! the single-ray test ([`avx_node_lanes`]: the ray's 8 children in one
//! register); each leaf triangle is tested against all rays of the packet at
//! once, one ray per lane, with the watertight test of [`crate::triangle`]
//! (Woop, Benthin, Wald 2013), whose per-ray axis permutation becomes two
//! blends per coordinate. On a scene of a few dozen triangles (the Cornell
//! box), where every ray tests most leaves, that is the difference: one
//! triangle's 9 loads and ~60 operations serve 8 rays instead of one.
//!
//! Results equal the single-ray traversal's, bit for bit: every lane performs
//! the scalar test's IEEE operations in the same order (the operand order of
//! the single-ray packet test [`crate::triangle::ShearedRay::intersect4`]), a
//! ray with an edge function that rounds to zero takes the scalar test (and
//! its double-precision recomputation) for that triangle, and both traversals
//! return the least (t, slot) hit, which does not depend on the order in which
//! leaves are visited. Entries are culled by the packet's nearest entry
//! distance, a superset of what each ray alone would visit; primitive boxes
//! are padded (`build::box_padding`), so no ray's culling drops a box holding
//! its hit in either traversal.

use std::arch::x86_64::*;
use std::mem::MaybeUninit;

use glam::Vec2;
use obvhs::ray::Ray;

use super::{Avx, AvxRay, ChildRef, Isa, NodeRay, NodeTest, Query, STACK, WideBvh, avx_node_lanes};
use crate::triangle::{BaryTerms, ShearedRay, SoaTriangle};

/// Rays in a packet: the lanes of an AVX register.
pub(crate) const LANES: usize = 8;

/// A closest hit found by the packet traversal, in the BVH frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PacketHit {
    pub(crate) slot: usize,
    pub(crate) t: f32,
    /// Barycentrics of v1, v2 (as the single-ray traversal's `Found::bary`).
    pub(crate) bary: Vec2,
}

/// A packet query generic over nothing but the BVH, run by
/// [`WideBvh::run_packet`] inside one AVX-compiled function (so the caller's
/// per-lane work, e.g. the hits' shading data, is compiled with it).
pub(crate) trait PacketJob {
    type Output;
    fn run(self, bvh: &WideBvh) -> Self::Output;
}

/// [`PacketJob::run`] compiled with AVX enabled.
///
/// # Safety
/// The CPU must support AVX.
#[target_feature(enable = "avx")]
unsafe fn run_packet_avx<J: PacketJob>(bvh: &WideBvh, job: J) -> J::Output {
    job.run(bvh)
}

/// `LANE_MASKS[m]`: lane `l` all ones when bit `l` of `m` is set (the blend
/// mask of a ray mask).
#[repr(C, align(32))]
struct LaneMasks([[u32; LANES]; 256]);

static LANE_MASKS: LaneMasks = LaneMasks({
    let mut t = [[0u32; LANES]; 256];
    let mut m = 0;
    while m < 256 {
        let mut l = 0;
        while l < LANES {
            if m & (1 << l) != 0 {
                t[m][l] = u32::MAX;
            }
            l += 1;
        }
        m += 1;
    }
    t
});

/// The blend mask of ray mask `m` (bits above [`LANES`] ignored).
#[target_feature(enable = "avx")]
#[inline]
fn lane_mask(m: u32) -> __m256 {
    // SAFETY: the table row is 32 bytes, 32-byte aligned.
    unsafe { _mm256_load_ps(LANE_MASKS.0[(m & 0xff) as usize].as_ptr().cast::<f32>()) }
}

/// The packet's per-ray constants of the watertight test, ray `l` in lane `l`.
struct Shear {
    /// The origin, by world axis (not permuted).
    o: [__m256; 3],
    /// The shear `(dx/dz, dy/dz, 1/dz)` of each ray's permuted frame.
    s: [__m256; 3],
    /// Per role (x, y, z of the sheared frame): the lanes whose axis for that
    /// role is 0, and those whose axis is 1 (the others' is 2).
    k: [[__m256; 2]; 3],
    tmin: __m256,
}

impl Shear {
    /// Lanes past `rays.len()` repeat ray 0 (they are never active).
    #[target_feature(enable = "avx")]
    #[inline]
    fn new(rays: &[ShearedRay]) -> Shear {
        let mut o = [[0.0f32; LANES]; 3];
        let mut s = [[0.0f32; LANES]; 3];
        let mut k = [[[0u32; LANES]; 2]; 3];
        let mut tmin = [0.0f32; LANES];
        for l in 0..LANES {
            let r = &rays[if l < rays.len() { l } else { 0 }];
            let (axes, po, ps) = r.parts();
            for role in 0..3 {
                // The permuted origin's role-th coordinate is world axis axes[role].
                o[axes[role]][l] = po[role];
                s[role][l] = ps[role];
                for (bit, axis) in [(0usize, 0usize), (1, 1)] {
                    if axes[role] == axis {
                        k[role][bit][l] = u32::MAX;
                    }
                }
            }
            tmin[l] = r.tmin;
        }
        // SAFETY: unaligned loads of local arrays of 8 lanes.
        unsafe {
            let load = |a: &[f32; LANES]| _mm256_loadu_ps(a.as_ptr());
            let load_mask = |a: &[u32; LANES]| _mm256_loadu_ps(a.as_ptr().cast::<f32>());
            Shear {
                o: o.each_ref().map(load),
                s: s.each_ref().map(load),
                k: k.each_ref().map(|r| r.each_ref().map(load_mask)),
                tmin: load(&tmin),
            }
        }
    }
}

/// One triangle against every lane: distances, barycentric terms, the lanes
/// hit within `[tmin, tmax]` (all-ones) and the lanes with an edge function
/// rounded to zero (these need the scalar test).
struct TriLanes {
    t: __m256,
    v: __m256,
    w: __m256,
    det: __m256,
    ok: __m256,
    zero: u32,
}

/// `x[axis]` per lane, the axis chosen by the role masks `k` (see [`Shear::k`]).
#[target_feature(enable = "avx")]
#[inline]
fn select(k: &[__m256; 2], x: &[__m256; 3]) -> __m256 {
    _mm256_blendv_ps(_mm256_blendv_ps(x[2], x[1], k[1]), x[0], k[0])
}

/// The watertight test of the triangle with coordinates `c[a][v]` (axis `a`
/// of vertex `v`) against the packet, lane by lane the operations of
/// `ShearedRay::intersect4` on one lane: sheared vertices
/// `x = (p[kx] − o[kx]) − sx·z`, `z = p[kz] − o[kz]`, edge functions
/// `U = Cx·By − Cy·Bx`, `V = Ax·Cy − Ay·Cx`, `W = Bx·Ay − By·Ax`,
/// `det = (U + V) + W`, `t = ((U·Az' + V·Bz') + W·Cz') / det` with `z' = z·sz`
/// (Woop et al. 2013, eq. 6–7).
#[target_feature(enable = "avx")]
#[inline]
fn triangle(sh: &Shear, c: &[[f32; 3]; 3], tmax: __m256) -> TriLanes {
    {
        let zero = _mm256_setzero_ps();
        let mut x = [zero; 3];
        let mut y = [zero; 3];
        let mut z = [zero; 3];
        for v in 0..3 {
            let d = [0, 1, 2].map(|a| _mm256_sub_ps(_mm256_set1_ps(c[a][v]), sh.o[a]));
            z[v] = select(&sh.k[2], &d);
            x[v] = _mm256_sub_ps(select(&sh.k[0], &d), _mm256_mul_ps(sh.s[0], z[v]));
            y[v] = _mm256_sub_ps(select(&sh.k[1], &d), _mm256_mul_ps(sh.s[1], z[v]));
        }
        let u = _mm256_sub_ps(_mm256_mul_ps(x[2], y[1]), _mm256_mul_ps(y[2], x[1]));
        let v = _mm256_sub_ps(_mm256_mul_ps(x[0], y[2]), _mm256_mul_ps(y[0], x[2]));
        let w = _mm256_sub_ps(_mm256_mul_ps(x[1], y[0]), _mm256_mul_ps(y[1], x[0]));
        let eq0 = |a| _mm256_cmp_ps::<_CMP_EQ_OQ>(a, zero);
        let lt0 = |a| _mm256_cmp_ps::<_CMP_LT_OQ>(a, zero);
        let gt0 = |a| _mm256_cmp_ps::<_CMP_GT_OQ>(a, zero);
        let any_zero = _mm256_or_ps(_mm256_or_ps(eq0(u), eq0(v)), eq0(w));
        let neg = _mm256_or_ps(_mm256_or_ps(lt0(u), lt0(v)), lt0(w));
        let pos = _mm256_or_ps(_mm256_or_ps(gt0(u), gt0(v)), gt0(w));
        let det = _mm256_add_ps(_mm256_add_ps(u, v), w);
        let sz = sh.s[2];
        let num = _mm256_add_ps(
            _mm256_add_ps(
                _mm256_mul_ps(u, _mm256_mul_ps(z[0], sz)),
                _mm256_mul_ps(v, _mm256_mul_ps(z[1], sz)),
            ),
            _mm256_mul_ps(w, _mm256_mul_ps(z[2], sz)),
        );
        let t = _mm256_div_ps(num, det);
        // Outside (edge functions of both signs), edge-on (det = 0) or a zero
        // edge function (scalar path): not a hit here.
        let out = _mm256_or_ps(_mm256_or_ps(_mm256_and_ps(neg, pos), eq0(det)), any_zero);
        let in_range = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(t, sh.tmin),
            _mm256_cmp_ps::<_CMP_LE_OQ>(t, tmax),
        );
        TriLanes {
            t,
            v,
            w,
            det,
            ok: _mm256_andnot_ps(out, in_range),
            zero: _mm256_movemask_ps(any_zero) as u32,
        }
    }
}

/// The closest hit so far of every lane: the least (t, slot); `t` starts at
/// the ray's `tmax` (a hit exactly there is not taken, as in the single-ray
/// traversal) and `slot` holds `u32` bits.
struct Best {
    t: __m256,
    slot: __m256,
    v: __m256,
    w: __m256,
    det: __m256,
    /// Lanes with a hit.
    hit: u32,
}

/// Lane arrays of [`Best`], for the rare per-lane updates.
struct BestLanes {
    t: [f32; LANES],
    slot: [u32; LANES],
    v: [f32; LANES],
    w: [f32; LANES],
    det: [f32; LANES],
}

impl Best {
    #[target_feature(enable = "avx")]
    #[inline]
    fn lanes(&self) -> BestLanes {
        let store = |x: __m256| {
            let mut a = [0.0f32; LANES];
            // SAFETY: an unaligned store to a local array of 8 lanes.
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), x) };
            a
        };
        BestLanes {
            t: store(self.t),
            slot: store(self.slot).map(f32::to_bits),
            v: store(self.v),
            w: store(self.w),
            det: store(self.det),
        }
    }

    #[target_feature(enable = "avx")]
    #[inline]
    fn set_lanes(&mut self, b: &BestLanes) {
        // SAFETY: unaligned loads of local arrays of 8 lanes.
        unsafe {
            let load = |a: &[f32; LANES]| _mm256_loadu_ps(a.as_ptr());
            self.t = load(&b.t);
            self.slot = _mm256_loadu_ps(b.slot.as_ptr().cast::<f32>());
            self.v = load(&b.v);
            self.w = load(&b.w);
            self.det = load(&b.det);
        }
    }
}

/// The scalar test of `tri` for the lanes `lanes` (edge function rounded to
/// zero: the double-precision recomputation), merged into `best` by the least
/// (t, slot) rule.
#[cold]
#[inline(never)]
#[target_feature(enable = "avx")]
fn closest_by_lane(best: &mut Best, rays: &[ShearedRay], lanes: u32, tri: &SoaTriangle, slot: u32) {
    let mut b = best.lanes();
    let mut m = lanes;
    while m != 0 {
        let l = m.trailing_zeros() as usize;
        m &= m - 1;
        let t = rays[l].intersect(tri, b.t[l]);
        let had = best.hit & (1 << l) != 0;
        if t.is_finite() && (t < b.t[l] || (had && t == b.t[l] && slot < b.slot[l])) {
            let terms = rays[l].bary_terms(tri);
            (b.t[l], b.slot[l]) = (t, slot);
            (b.v[l], b.w[l], b.det[l]) = terms.parts();
            best.hit |= 1 << l;
        }
    }
    best.set_lanes(&b);
}

/// A stack entry: a child, the rays that entered its box, and the nearest of
/// their entry distances.
#[derive(Clone, Copy)]
struct Entry {
    child: ChildRef,
    lanes: u32,
    near: f32,
}

impl WideBvh {
    /// `true` when this BVH traces packets (the CPU has AVX); otherwise the
    /// callers trace ray by ray.
    pub(crate) fn has_packets(&self) -> bool {
        matches!(self.isa, Isa::Avx)
    }

    /// Runs `job` compiled with AVX, or returns `None` when the CPU has no AVX.
    pub(crate) fn run_packet<J: PacketJob>(&self, job: J) -> Option<J::Output> {
        if !self.has_packets() {
            return None;
        }
        // SAFETY: `Isa::Avx` is only detected on CPUs with AVX.
        Some(unsafe { run_packet_avx(self, job) })
    }

    /// The closest hit of each of `rays` (1 to [`LANES`], in the BVH frame;
    /// `sheared[l]` is `ShearedRay::new(&rays[l])`) into `out[l]`.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(crate) fn closest_packet(
        &self,
        rays: &[Ray],
        sheared: &[ShearedRay],
        out: &mut [Option<PacketHit>],
    ) {
        let n = rays.len().min(sheared.len()).min(out.len()).min(LANES);
        if n == 0 {
            return;
        }
        let best = self.packet(Query::Closest, &rays[..n], &sheared[..n]);
        let b = best.lanes();
        for (l, o) in out[..n].iter_mut().enumerate() {
            *o = (best.hit & (1 << l) != 0).then(|| PacketHit {
                slot: b.slot[l] as usize,
                t: b.t[l],
                bary: BaryTerms::new(b.v[l], b.w[l], b.det[l]).barycentrics(),
            });
        }
    }

    /// The mask of `rays` (as in [`WideBvh::closest_packet`]) that hit
    /// anything below their `tmax`.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(crate) fn any_packet(&self, rays: &[Ray], sheared: &[ShearedRay]) -> u32 {
        let n = rays.len().min(sheared.len()).min(LANES);
        if n == 0 {
            return 0;
        }
        self.packet(Query::Any, &rays[..n], &sheared[..n]).hit
    }

    /// The traversal, with a stack of at least `self.stack_len` entries.
    #[target_feature(enable = "avx")]
    #[inline]
    fn packet(&self, query: Query, rays: &[Ray], sheared: &[ShearedRay]) -> Best {
        if self.stack_len <= STACK {
            let mut stack = [const { MaybeUninit::<Entry>::uninit() }; STACK];
            self.packet_with(query, rays, sheared, &mut stack)
        } else {
            let mut stack = vec![MaybeUninit::<Entry>::uninit(); self.stack_len];
            self.packet_with(query, rays, sheared, &mut stack)
        }
    }

    /// Per lane the closest hit ([`Query::Closest`]), or in [`Best::hit`] the
    /// rays that hit anything ([`Query::Any`]).
    #[target_feature(enable = "avx")]
    #[inline]
    fn packet_with(
        &self,
        query: Query,
        rays: &[Ray],
        sheared: &[ShearedRay],
        stack: &mut [MaybeUninit<Entry>],
    ) -> Best {
        let n = rays.len();
        let all = (1u32 << n) - 1;
        let lane = |l: usize| if l < n { l } else { 0 };
        let node_rays: [AvxRay; LANES] =
            std::array::from_fn(|l| Avx::prepare(&NodeRay::new(&rays[lane(l)])));
        let sh = Shear::new(sheared);
        let ray_tmax_lanes: [f32; LANES] = std::array::from_fn(|l| rays[lane(l)].tmax);
        // Per lane the closest distance so far, for the node tests (the ray's
        // tmax until a hit; fixed for `Any`).
        let mut tmax = ray_tmax_lanes;
        // SAFETY: an unaligned load of a local array of 8 lanes.
        let ray_tmax = unsafe { _mm256_loadu_ps(ray_tmax_lanes.as_ptr()) };
        let zero = _mm256_setzero_ps();
        let mut best = Best {
            t: ray_tmax,
            slot: zero,
            v: zero,
            w: zero,
            det: zero,
            hit: 0,
        };
        let mut sp = 0usize;
        let mut current = ChildRef::node(0);
        let mut lanes = all;
        loop {
            if !current.is_leaf() {
                let node = &self.nodes[current.0 as usize];
                let (mut any, mut acc) = (zero, zero);
                let mut near = _mm256_set1_ps(f32::INFINITY);
                let mut m = lanes;
                while m != 0 {
                    let l = m.trailing_zeros() as usize & 7;
                    m &= m - 1;
                    // SAFETY: AVX is enabled here.
                    let (hit, t0) = unsafe { avx_node_lanes(node, &node_rays[l], tmax[l]) };
                    any = _mm256_or_ps(any, hit);
                    // Bit l in the lanes of the children ray l entered.
                    let bit = _mm256_castsi256_ps(_mm256_set1_epi32(1 << l));
                    acc = _mm256_or_ps(acc, _mm256_and_ps(hit, bit));
                    near = _mm256_min_ps(
                        near,
                        _mm256_blendv_ps(_mm256_set1_ps(f32::INFINITY), t0, hit),
                    );
                }
                let mask = _mm256_movemask_ps(any) as u32;
                if mask != 0 {
                    let mut who = [0u32; LANES];
                    let mut dist = [0.0f32; LANES];
                    // SAFETY: unaligned stores to local arrays of 8 lanes.
                    unsafe {
                        _mm256_storeu_ps(who.as_mut_ptr().cast::<f32>(), acc);
                        _mm256_storeu_ps(dist.as_mut_ptr(), near);
                    }
                    let first = mask.trailing_zeros() as usize & 7;
                    if mask & (mask - 1) == 0 {
                        // One child entered: descend without the stack.
                        current = node.children[first];
                        lanes = who[first];
                        continue;
                    }
                    let base = sp;
                    let mut m = mask;
                    while m != 0 {
                        let c = m.trailing_zeros() as usize & 7;
                        m &= m - 1;
                        let e = Entry {
                            child: node.children[c],
                            lanes: who[c],
                            near: dist[c],
                        };
                        self.prefetch(e.child);
                        stack[sp].write(e);
                        sp += 1;
                    }
                    if query == Query::Closest {
                        // Farthest first, so the nearest is popped first.
                        for i in base + 1..sp {
                            // SAFETY: entries base..sp were written just above.
                            let e = unsafe { stack[i].assume_init() };
                            let mut j = i;
                            while j > base
                                && unsafe { stack[j - 1].assume_init_ref() }.near < e.near
                            {
                                stack[j] = stack[j - 1];
                                j -= 1;
                            }
                            stack[j].write(e);
                        }
                    }
                }
            } else {
                let i = current.leaf_index();
                let leaf = Leaf {
                    query,
                    sh: &sh,
                    sheared,
                    ray_tmax,
                    ray_tmax_lanes: &ray_tmax_lanes,
                };
                if current.is_single() {
                    let s = &self.leaves.singles[i];
                    let c = [0, 1, 2].map(|a| s.tri.coord(a).to_array());
                    leaf.triangle(&mut best, lanes, &c, s.first, || s.tri);
                } else {
                    let packet = &self.leaves.packets[i];
                    let p = packet.coords();
                    for j in 0..(packet.count as usize).min(4) {
                        let c = [0, 1, 2].map(|a| [0, 1, 2].map(|v| p[a][v][j]));
                        let slot = packet.first + j as u32;
                        leaf.triangle(&mut best, lanes, &c, slot, || packet.lane(j));
                    }
                }
                match query {
                    // SAFETY: an unaligned store to a local array of 8 lanes.
                    Query::Closest => unsafe { _mm256_storeu_ps(tmax.as_mut_ptr(), best.t) },
                    Query::Any if best.hit == all => return best,
                    Query::Any => {}
                }
            }
            // Pop the nearest entry that some ray still needs.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                // SAFETY: every entry below sp was written by a push and not popped.
                let e = unsafe { stack[sp].assume_init() };
                let live = match query {
                    // Rays whose closest hit so far is not nearer than the box.
                    Query::Closest => _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(
                        best.t,
                        _mm256_set1_ps(e.near),
                    )) as u32,
                    // Rays not yet blocked.
                    Query::Any => !best.hit,
                };
                if e.lanes & live != 0 {
                    current = e.child;
                    lanes = e.lanes & live;
                    break;
                }
            }
        }
    }
}

/// What a leaf triangle's test needs besides the triangle.
struct Leaf<'a> {
    query: Query,
    sh: &'a Shear,
    sheared: &'a [ShearedRay],
    ray_tmax: __m256,
    ray_tmax_lanes: &'a [f32; LANES],
}

impl Leaf<'_> {
    /// One leaf triangle (`c`, at `slot`; `tri` builds it for the scalar
    /// path) against the rays `lanes`: merged into `best` (closest), or
    /// marking in `best.hit` the rays it blocks (any).
    #[target_feature(enable = "avx")]
    #[inline]
    fn triangle(
        &self,
        best: &mut Best,
        lanes: u32,
        c: &[[f32; 3]; 3],
        slot: u32,
        tri: impl Fn() -> SoaTriangle,
    ) {
        match self.query {
            Query::Closest => {
                let r = triangle(self.sh, c, best.t);
                let ok = _mm256_and_ps(r.ok, lane_mask(lanes));
                let mut better =
                    _mm256_movemask_ps(_mm256_and_ps(ok, _mm256_cmp_ps::<_CMP_LT_OQ>(r.t, best.t)))
                        as u32;
                let tie =
                    _mm256_movemask_ps(_mm256_and_ps(ok, _mm256_cmp_ps::<_CMP_EQ_OQ>(r.t, best.t)))
                        as u32
                        & best.hit;
                if tie != 0 {
                    // Equal distance: the lower slot wins (rare: a ray through
                    // an edge or vertex shared by two leaves).
                    let b = best.lanes();
                    let mut m = tie;
                    while m != 0 {
                        let l = m.trailing_zeros() as usize;
                        m &= m - 1;
                        if slot < b.slot[l] {
                            better |= 1 << l;
                        }
                    }
                }
                if better != 0 {
                    let mask = lane_mask(better);
                    let s = _mm256_castsi256_ps(_mm256_set1_epi32(slot as i32));
                    best.t = _mm256_blendv_ps(best.t, r.t, mask);
                    best.slot = _mm256_blendv_ps(best.slot, s, mask);
                    best.v = _mm256_blendv_ps(best.v, r.v, mask);
                    best.w = _mm256_blendv_ps(best.w, r.w, mask);
                    best.det = _mm256_blendv_ps(best.det, r.det, mask);
                    best.hit |= better;
                }
                let zero = r.zero & lanes;
                if zero != 0 {
                    closest_by_lane(best, self.sheared, zero, &tri(), slot);
                }
            }
            Query::Any => {
                let lanes = lanes & !best.hit;
                if lanes == 0 {
                    return;
                }
                let r = triangle(self.sh, c, self.ray_tmax);
                let ok = _mm256_and_ps(r.ok, lane_mask(lanes));
                // Below tmax, strictly (as the single-ray traversal).
                best.hit |= _mm256_movemask_ps(_mm256_and_ps(
                    ok,
                    _mm256_cmp_ps::<_CMP_LT_OQ>(r.t, self.ray_tmax),
                )) as u32;
                let zero = r.zero & lanes;
                if zero != 0 {
                    best.hit |= any_by_lane(self.sheared, self.ray_tmax_lanes, zero, &tri());
                }
            }
        }
    }
}

/// The scalar any-hit test of `tri` for the lanes `lanes` (see
/// [`closest_by_lane`]): the lanes it blocks below their `tmax`.
#[cold]
#[inline(never)]
fn any_by_lane(rays: &[ShearedRay], tmax: &[f32; LANES], lanes: u32, tri: &SoaTriangle) -> u32 {
    let mut hit = 0;
    let mut m = lanes;
    while m != 0 {
        let l = m.trailing_zeros() as usize;
        m &= m - 1;
        if rays[l].intersect(tri, tmax[l]) < tmax[l] {
            hit |= 1 << l;
        }
    }
    hit
}
