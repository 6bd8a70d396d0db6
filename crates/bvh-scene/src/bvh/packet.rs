//! Packet traversal: up to [`LANES`] rays through the wide BVH at once, with
//! AVX, for callers that have many coherent rays in hand
//! ([`crate::Scene::intersect_packet`], [`crate::Scene::intersect_primitive_packet`]:
//! `render rays` traces a ray file's camera rays so; [`crate::Scene::occluded_packet`]).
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
//! blends per coordinate: one triangle's 9 loads and ≈ 90 operations serve 8
//! rays. Leaves that only one or two of the rays reach are tested ray by ray
//! instead ([`PER_RAY_UP_TO`]).
//!
//! Measured (criterion `traversal` bench, Cornell box, 1 thread, packets of 8
//! consecutive rays): camera rays of neighbouring pixels 14.0 → 24.5 M rays/s
//! closest-hit, 16.4 → 37.2 occlusion; diffuse bounces off neighbouring
//! points (directions spread over the hemisphere) 9.2 → 8.0 closest-hit, 10.6
//! → 14.4 occlusion: a packet of diverging rays walks the union of their
//! paths, and its rays then use 30 % of the lanes of a leaf test (counted: 2.5
//! rays per leaf visit). Use it for coherent rays.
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

use obvhs::ray::Ray;

use super::{
    Avx, AvxRay, ChildRef, Isa, NodeRay, NodeTest, PacketHit, Query, STACK, StackEntry, WideBvh,
    avx_node_lanes,
};
use crate::triangle::{BaryTerms, ShearedRay, Single, SoaTriangle, Tri4};

/// Rays in a packet: the lanes of an AVX register.
pub(crate) const LANES: usize = 8;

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
    /// `rays[l]` is the ray `sheared[l]` was made from.
    #[target_feature(enable = "avx")]
    #[inline]
    fn new(rays: &[Ray], sheared: &[ShearedRay]) -> Shear {
        #[repr(C, align(32))]
        struct Lanes([[f32; LANES]; 10]);
        // Rows 0–2: origin, 3–5: shear, 6–8: the axis of each role (as a
        // float, compared below), 9: tmin.
        let mut a = Lanes([[0.0; LANES]; 10]);
        for l in 0..LANES {
            let i = if l < rays.len() { l } else { 0 };
            let (axes, _, shear) = sheared[i].parts();
            let o = rays[i].origin.to_array();
            for r in 0..3 {
                a.0[r][l] = o[r];
                a.0[3 + r][l] = shear[r];
                a.0[6 + r][l] = axes[r] as f32;
            }
            a.0[9][l] = sheared[i].tmin;
        }
        // SAFETY: aligned loads of the rows of a local 32-byte-aligned array.
        let row = |r: usize| unsafe { _mm256_load_ps(a.0[r].as_ptr()) };
        let is = |r: usize, axis: f32| _mm256_cmp_ps::<_CMP_EQ_OQ>(row(r), _mm256_set1_ps(axis));
        Shear {
            o: [row(0), row(1), row(2)],
            s: [row(3), row(4), row(5)],
            k: [6, 7, 8].map(|r| [is(r, 0.0), is(r, 1.0)]),
            tmin: row(9),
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

/// The closest hit so far of every lane: the least (t, slot), lane `l` in
/// element `l`; `t` starts at the ray's `tmax` (a hit exactly there is not
/// taken, as in the single-ray traversal). Kept in memory, loaded into
/// registers by the 8-lane leaf test and updated in place by the per-ray one.
#[repr(C, align(32))]
struct Best {
    t: [f32; LANES],
    v: [f32; LANES],
    w: [f32; LANES],
    det: [f32; LANES],
    slot: [u32; LANES],
    /// Lanes with a hit.
    hit: u32,
}

impl Best {
    /// Offers lane `l` the hit (t, slot) by the least (t, slot) rule;
    /// `terms` are computed only if it is taken.
    #[inline(always)]
    fn offer(&mut self, l: usize, t: f32, slot: u32, terms: impl FnOnce() -> BaryTerms) {
        let had = self.hit & (1 << l) != 0;
        if t < self.t[l] || (had && t == self.t[l] && slot < self.slot[l]) {
            (self.t[l], self.slot[l]) = (t, slot);
            (self.v[l], self.w[l], self.det[l]) = terms().parts();
            self.hit |= 1 << l;
        }
    }
}

/// [`Best`] in registers, for the 8-lane leaf test.
struct BestRegs {
    t: __m256,
    v: __m256,
    w: __m256,
    det: __m256,
    slot: __m256,
}

impl BestRegs {
    #[target_feature(enable = "avx")]
    #[inline]
    fn load(b: &Best) -> BestRegs {
        // SAFETY: aligned loads of the 32-byte-aligned lane arrays of `b`.
        unsafe {
            BestRegs {
                t: _mm256_load_ps(b.t.as_ptr()),
                v: _mm256_load_ps(b.v.as_ptr()),
                w: _mm256_load_ps(b.w.as_ptr()),
                det: _mm256_load_ps(b.det.as_ptr()),
                slot: _mm256_load_ps(b.slot.as_ptr().cast::<f32>()),
            }
        }
    }

    #[target_feature(enable = "avx")]
    #[inline]
    fn store(&self, b: &mut Best) {
        // SAFETY: aligned stores to the 32-byte-aligned lane arrays of `b`.
        unsafe {
            _mm256_store_ps(b.t.as_mut_ptr(), self.t);
            _mm256_store_ps(b.v.as_mut_ptr(), self.v);
            _mm256_store_ps(b.w.as_mut_ptr(), self.w);
            _mm256_store_ps(b.det.as_mut_ptr(), self.det);
            _mm256_store_ps(b.slot.as_mut_ptr().cast::<f32>(), self.slot);
        }
    }
}

/// A stack entry: a child, the rays that entered its box, and the nearest of
/// their entry distances.
#[derive(Clone, Copy)]
struct Entry {
    child: ChildRef,
    lanes: u32,
    near: f32,
}

impl StackEntry for Entry {
    #[inline(always)]
    fn child(&self) -> ChildRef {
        self.child
    }

    #[inline(always)]
    fn dist(&self) -> f32 {
        self.near
    }
}

impl WideBvh {
    /// `true` when this BVH traces packets (the CPU has AVX); otherwise the
    /// callers trace ray by ray.
    pub(crate) fn has_packets(&self) -> bool {
        matches!(self.isa, Isa::Avx | Isa::Avx2)
    }

    /// Runs `job` compiled with AVX, or returns `None` when the CPU has no AVX.
    pub(crate) fn run_packet<J: PacketJob>(&self, job: J) -> Option<J::Output> {
        if !self.has_packets() {
            return None;
        }
        // SAFETY: `Isa::Avx` and `Isa::Avx2` are only detected on CPUs with AVX.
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
        let b = self.packet(Query::Closest, &rays[..n], &sheared[..n]);
        for (l, o) in out[..n].iter_mut().enumerate() {
            *o = (b.hit & (1 << l) != 0).then(|| PacketHit {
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
        let ray_tmax: [f32; LANES] = std::array::from_fn(|l| rays[lane(l)].tmax);
        let mut best = Best {
            t: ray_tmax,
            v: [0.0; LANES],
            w: [0.0; LANES],
            det: [0.0; LANES],
            slot: [0; LANES],
            hit: 0,
        };
        let leaf = Leaf {
            query,
            sh: Shear::new(rays, sheared),
            sheared,
            ray_tmax,
        };
        let inf = _mm256_set1_ps(f32::INFINITY);
        let mut sp = 0usize;
        let mut current = ChildRef::node(0);
        let mut lanes = all;
        loop {
            if !current.is_leaf() {
                let node = &self.nodes[current.0 as usize];
                let zero = _mm256_setzero_ps();
                let (mut any, mut acc, mut near) = (zero, zero, inf);
                // The node tests use each ray's closest hit so far (its tmax for `Any`).
                let tmax = match query {
                    Query::Closest => &best.t,
                    Query::Any => &ray_tmax,
                };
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
                    near = _mm256_min_ps(near, _mm256_blendv_ps(inf, t0, hit));
                }
                let mask = _mm256_movemask_ps(any) as u32;
                if mask != 0 {
                    #[repr(C, align(32))]
                    struct Row<T>([T; LANES]);
                    let (mut who, mut dist) = (Row([0u32; LANES]), Row([0.0f32; LANES]));
                    // SAFETY: aligned stores to local 32-byte-aligned arrays.
                    unsafe {
                        _mm256_store_ps(who.0.as_mut_ptr().cast::<f32>(), acc);
                        _mm256_store_ps(dist.0.as_mut_ptr(), near);
                    }
                    let (who, dist) = (who.0, dist.0);
                    let first = mask.trailing_zeros() as usize & 7;
                    if mask & (mask - 1) == 0 {
                        // One child entered: descend without the stack.
                        current = node.children[first];
                        lanes = who[first];
                        continue;
                    }
                    sp = self.push_children(query, stack, sp, mask, |c| Entry {
                        child: node.children[c],
                        lanes: who[c],
                        near: dist[c],
                    });
                }
            } else {
                let i = current.leaf_index();
                if current.is_single() {
                    leaf.single(&mut best, lanes, &self.leaves.singles[i]);
                } else {
                    leaf.packet(&mut best, lanes, &self.leaves.packets[i]);
                }
                if query == Query::Any && best.hit == all {
                    return best;
                }
            }
            // Pop the nearest entry that some ray still needs.
            // SAFETY: an aligned load of `best.t`.
            let best_t = unsafe { _mm256_load_ps(best.t.as_ptr()) };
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
                        best_t,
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

/// What a leaf's test needs besides the leaf.
struct Leaf<'a> {
    query: Query,
    sh: Shear,
    sheared: &'a [ShearedRay],
    ray_tmax: [f32; LANES],
}

/// Rays at or below which a leaf of `count` triangles is tested ray by ray
/// (each ray's whole leaf in the single-ray test's lanes, [`ShearedRay::intersect4`],
/// or one scalar test for a one-triangle leaf) rather than triangle by
/// triangle across the packet's lanes. Chosen by operation counts (not
/// tuned): the 8-lane test of one triangle (≈ 90 operations: 9 broadcasts,
/// 18 blends for the rays' axis permutations, the test itself) costs about as
/// much as one ray's 4-lane test of a whole packet, or two scalar tests.
const PER_RAY_UP_TO: [u32; 5] = [0, 2, 2, 3, 4];

impl Leaf<'_> {
    /// The rays of `lanes` that still need this leaf: all for
    /// [`Query::Closest`]; the unblocked ones for [`Query::Any`].
    #[inline(always)]
    fn needing(&self, best: &Best, lanes: u32) -> u32 {
        match self.query {
            Query::Closest => lanes,
            Query::Any => lanes & !best.hit,
        }
    }

    /// A one-triangle leaf against the rays `lanes`.
    #[target_feature(enable = "avx")]
    #[inline]
    fn single(&self, best: &mut Best, lanes: u32, leaf: &Single) {
        let lanes = self.needing(best, lanes);
        if lanes.count_ones() <= PER_RAY_UP_TO[1] {
            let mut m = lanes;
            while m != 0 {
                let l = m.trailing_zeros() as usize & 7;
                m &= m - 1;
                let ray = &self.sheared[l];
                self.offer_scalar(
                    best,
                    l,
                    ray.intersect(&leaf.tri, self.tmax(best, l)),
                    leaf.first,
                    &leaf.tri,
                );
            }
            return;
        }
        let c = [0, 1, 2].map(|a| leaf.tri.coord(a).to_array());
        self.triangles(best, lanes, &[(c, leaf.first)], |_| leaf.tri);
    }

    /// A leaf packet of 2–4 triangles against the rays `lanes`.
    #[target_feature(enable = "avx")]
    #[inline]
    fn packet(&self, best: &mut Best, lanes: u32, leaf: &Tri4) {
        let lanes = self.needing(best, lanes);
        let count = (leaf.count as usize).min(4);
        if lanes.count_ones() <= PER_RAY_UP_TO[count] {
            let mut m = lanes;
            while m != 0 {
                let l = m.trailing_zeros() as usize & 7;
                m &= m - 1;
                if let Some((slot, t, terms)) = self.sheared[l].intersect4(leaf, self.tmax(best, l))
                {
                    self.offer(best, l, t, slot as u32, || terms);
                }
            }
            return;
        }
        let p = leaf.coords();
        let mut tris = [([[0.0f32; 3]; 3], 0u32); 4];
        for (j, t) in tris[..count].iter_mut().enumerate() {
            *t = (
                [0, 1, 2].map(|a| [0, 1, 2].map(|v| p[a][v].as_ref()[j])),
                leaf.first + j as u32,
            );
        }
        self.triangles(best, lanes, &tris[..count], |j| leaf.lane(j));
    }

    /// The distance limit of ray `l`'s tests.
    #[inline(always)]
    fn tmax(&self, best: &Best, l: usize) -> f32 {
        match self.query {
            Query::Closest => best.t[l],
            Query::Any => self.ray_tmax[l],
        }
    }

    /// Ray `l`'s hit `t` (∞: none) of a leaf's triangle `tri` at `slot`.
    #[inline(always)]
    fn offer_scalar(&self, best: &mut Best, l: usize, t: f32, slot: u32, tri: &SoaTriangle) {
        if t.is_finite() {
            self.offer(best, l, t, slot, || self.sheared[l].bary_terms(tri));
        }
    }

    /// Ray `l`'s hit (t within its limit, at `slot`): merged by the least
    /// (t, slot) rule, or, for `Any`, a block when below its tmax.
    #[inline(always)]
    fn offer(
        &self,
        best: &mut Best,
        l: usize,
        t: f32,
        slot: u32,
        terms: impl FnOnce() -> BaryTerms,
    ) {
        match self.query {
            Query::Closest => best.offer(l, t, slot, terms),
            Query::Any => {
                if t < self.ray_tmax[l] {
                    best.hit |= 1 << l;
                }
            }
        }
    }

    /// Each of `tris` (coordinates `c[a][v]`, slot; `tri(j)` builds the
    /// `j`-th for the scalar path) against all rays `lanes` at once.
    #[target_feature(enable = "avx")]
    #[inline]
    fn triangles(
        &self,
        best: &mut Best,
        lanes: u32,
        tris: &[([[f32; 3]; 3], u32)],
        tri: impl Fn(usize) -> SoaTriangle,
    ) {
        let active = lane_mask(lanes);
        match self.query {
            Query::Closest => {
                let mut r = BestRegs::load(best);
                for (j, &(c, slot)) in tris.iter().enumerate() {
                    let h = triangle(&self.sh, &c, r.t);
                    let ok = _mm256_and_ps(h.ok, active);
                    let mut better = _mm256_movemask_ps(_mm256_and_ps(
                        ok,
                        _mm256_cmp_ps::<_CMP_LT_OQ>(h.t, r.t),
                    )) as u32;
                    let tie = _mm256_movemask_ps(_mm256_and_ps(
                        ok,
                        _mm256_cmp_ps::<_CMP_EQ_OQ>(h.t, r.t),
                    )) as u32
                        & best.hit;
                    if tie != 0 {
                        // Equal distance: the lower slot wins (rare: a ray
                        // through an edge or vertex shared by two leaves).
                        r.store(best);
                        let mut m = tie;
                        while m != 0 {
                            let l = m.trailing_zeros() as usize & 7;
                            m &= m - 1;
                            if slot < best.slot[l] {
                                better |= 1 << l;
                            }
                        }
                    }
                    if better != 0 {
                        let mask = lane_mask(better);
                        let s = _mm256_castsi256_ps(_mm256_set1_epi32(slot as i32));
                        r.t = _mm256_blendv_ps(r.t, h.t, mask);
                        r.slot = _mm256_blendv_ps(r.slot, s, mask);
                        r.v = _mm256_blendv_ps(r.v, h.v, mask);
                        r.w = _mm256_blendv_ps(r.w, h.w, mask);
                        r.det = _mm256_blendv_ps(r.det, h.det, mask);
                        best.hit |= better;
                    }
                    let zero = h.zero & lanes;
                    if zero != 0 {
                        // An edge function rounded to zero: the scalar test
                        // (its double-precision recomputation) for those rays.
                        r.store(best);
                        let t = tri(j);
                        let mut m = zero;
                        while m != 0 {
                            let l = m.trailing_zeros() as usize & 7;
                            m &= m - 1;
                            let th = self.sheared[l].intersect(&t, best.t[l]);
                            self.offer_scalar(best, l, th, slot, &t);
                        }
                        r = BestRegs::load(best);
                    }
                }
                r.store(best);
            }
            Query::Any => {
                // SAFETY: an unaligned load of a lane array.
                let tmax = unsafe { _mm256_loadu_ps(self.ray_tmax.as_ptr()) };
                for (j, &(c, _)) in tris.iter().enumerate() {
                    let lanes = lanes & !best.hit;
                    if lanes == 0 {
                        return;
                    }
                    let h = triangle(&self.sh, &c, tmax);
                    let ok = _mm256_and_ps(h.ok, lane_mask(lanes));
                    // Below tmax, strictly (as the single-ray traversal).
                    best.hit |= _mm256_movemask_ps(_mm256_and_ps(
                        ok,
                        _mm256_cmp_ps::<_CMP_LT_OQ>(h.t, tmax),
                    )) as u32;
                    let zero = h.zero & lanes;
                    if zero != 0 {
                        let t = tri(j);
                        let mut m = zero;
                        while m != 0 {
                            let l = m.trailing_zeros() as usize & 7;
                            m &= m - 1;
                            if self.sheared[l].intersect(&t, self.ray_tmax[l]) < self.ray_tmax[l] {
                                best.hit |= 1 << l;
                            }
                        }
                    }
                }
            }
        }
    }
}
