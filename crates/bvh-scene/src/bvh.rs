//! BVH layouts and traversal dispatch (the builders are in [`crate::build`]).

use std::time::{Duration, Instant};

use std::mem::MaybeUninit;

use glam::{Vec2, Vec4};
use obvhs::{
    bvh2::Bvh2,
    ray::{Ray, RayHit},
    triangle::Triangle,
};

use rayon::iter::{IntoParallelRefIterator, ParallelIterator};

#[cfg(target_arch = "x86_64")]
mod packet;

#[cfg(target_arch = "x86_64")]
pub(crate) use packet::PacketJob;

use crate::{
    BuildPreset, build,
    triangle::{BaryTerms, Single, SoaTriangle, Tri4},
};

/// The BVH layout used for traversal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum BvhLayout {
    /// Compressed 8-wide BVH (Ylitie et al. 2017), SIMD node tests; the default
    /// (faster traversal here, see the crate docs for numbers).
    #[default]
    Cwbvh,
    /// Binary BVH with collapsed leaves of up to 8 triangles.
    Bvh2,
}

impl BvhLayout {
    pub const ALL: [BvhLayout; 2] = [BvhLayout::Cwbvh, BvhLayout::Bvh2];
}

/// One 8-wide node: the exact f32 boxes of its children (a CWBVH node's, taken
/// from the BVH2 before quantization), plane-major (`planes[2a][c]` = min,
/// `planes[2a + 1][c]` = max along axis `a` of child `c`), so the node test is plain SIMD arithmetic (obvhs' own test
/// spends most of its time converting the 48 quantized bytes to floats, its
/// comment says, and clamps the entry distance to 10⁻⁴), and the eight children
/// as [`ChildRef`]s. 224 bytes against obvhs' 80; aligned for 8-wide loads.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(crate) struct WideNode {
    planes: [[f32; 8]; 6],
    children: [ChildRef; 8],
}

/// A child of a [`WideNode`]: an inner node's index, or (top bit set) a leaf:
/// the index of its [`Single`] (bit 30 set) or of its [`Tri4`] packet. An empty
/// child has an inverted box and is never entered.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(transparent)]
pub(crate) struct ChildRef(u32);

impl ChildRef {
    const LEAF: u32 = 1 << 31;
    const SINGLE: u32 = 1 << 30;
    /// Leaves of each kind a reference can address.
    pub(crate) const MAX_LEAVES: usize = 1 << 30;

    fn node(index: u32) -> Self {
        ChildRef(index)
    }

    fn packet(index: u32) -> Self {
        debug_assert!((index as usize) < Self::MAX_LEAVES);
        ChildRef(Self::LEAF | index)
    }

    fn single(index: u32) -> Self {
        debug_assert!((index as usize) < Self::MAX_LEAVES);
        ChildRef(Self::LEAF | Self::SINGLE | index)
    }

    #[inline(always)]
    fn is_leaf(self) -> bool {
        self.0 & Self::LEAF != 0
    }

    /// For a leaf: `true` for a [`Single`], `false` for a packet.
    #[inline(always)]
    fn is_single(self) -> bool {
        self.0 & Self::SINGLE != 0
    }

    /// The index of a leaf reference in its array.
    #[inline(always)]
    fn leaf_index(self) -> usize {
        (self.0 & !(Self::LEAF | Self::SINGLE)) as usize
    }
}

/// The primitive tests a traversal calls: per BVH slot (the binary layout) or
/// per leaf packet (the wide layout).
pub(crate) trait Primitives {
    /// Distance to the slot's primitive within `[tmin, tmax]`, or ∞.
    fn slot(&mut self, tmax: f32, slot: usize) -> f32;
    /// The closest (slot, t) of the packet within `[tmin, tmax]`, the lowest
    /// slot among equal distances, with its barycentric terms.
    fn packet(&mut self, tmax: f32, leaf: &Tri4) -> Option<(usize, f32, BaryTerms)>;
    /// Distance to a one-triangle leaf within `[tmin, tmax]`, or ∞.
    fn single(&mut self, tmax: f32, leaf: &Single) -> f32;
    /// The barycentric terms of the ray's crossing of `tri` (for a hit on a
    /// one-triangle leaf, asked once, after the traversal).
    fn terms(&self, tri: &SoaTriangle) -> BaryTerms;
}

impl WideNode {
    /// The node with children `children`, child `c` in box `boxes[c]` (the
    /// exact box of the BVH2 node it came from, not a CWBVH's 8-bit quantized
    /// one: those are up to two grid steps wider per side, and every extra ray
    /// they let in costs a node or leaf visit); the boxes of empty children are
    /// not read.
    pub(crate) fn new(boxes: &[obvhs::aabb::Aabb; 8], children: &[build::Child; 8]) -> Self {
        let empty = |c: usize| children[c] == build::Child::Empty;
        // Row 2a: the minima along axis a, row 2a + 1 the maxima.
        let planes = std::array::from_fn(|row| {
            let (a, max) = (row / 2, row % 2 == 1);
            std::array::from_fn(|c| match (empty(c), max) {
                // Empty slot: an inverted box, never entered.
                (true, false) => f32::INFINITY,
                (true, true) => f32::NEG_INFINITY,
                (false, false) => boxes[c].min[a],
                (false, true) => boxes[c].max[a],
            })
        });
        let children = children.map(|c| match c {
            build::Child::Empty => ChildRef::default(),
            build::Child::Node(i) => ChildRef::node(i),
            build::Child::Single(i) => ChildRef::single(i),
            build::Child::Packet(i) => ChildRef::packet(i),
        });
        WideNode { planes, children }
    }

    /// Child `c`: its box (min, max; inverted when empty) and what it is, as
    /// given to [`WideNode::new`].
    #[cfg(test)]
    pub(crate) fn child(&self, c: usize) -> ([f32; 3], [f32; 3], build::Child) {
        let p = &self.planes;
        let r = self.children[c];
        let child = if r == ChildRef::default() && p[0][c] > p[1][c] {
            build::Child::Empty
        } else if !r.is_leaf() {
            build::Child::Node(r.0)
        } else if r.is_single() {
            build::Child::Single(r.leaf_index() as u32)
        } else {
            build::Child::Packet(r.leaf_index() as u32)
        };
        (
            [p[0][c], p[2][c], p[4][c]],
            [p[1][c], p[3][c], p[5][c]],
            child,
        )
    }
}

/// Per-ray constants of the node test.
#[derive(Clone, Copy)]
pub(crate) struct NodeRay {
    inv: [f32; 3],
    /// o·(1/d) per axis.
    o_inv: [f32; 3],
    /// Index (in a node's `planes`) of the near plane per axis: 2a, or 2a + 1 when d_a < 0.
    near: [usize; 3],
    tmin: f32,
}

impl NodeRay {
    pub(crate) fn new(ray: &Ray) -> Self {
        let (o, inv) = (ray.origin.to_array(), ray.inv_direction.to_array());
        // Bit a: (1/d)_a < 0, from one lane-wise comparison (three scalar ones
        // with flag moves cost 9 instructions per ray). The sign of the
        // inverse the slabs are scaled by, not of d: they differ for d_a =
        // −0.0, whose inverse is −2²³ (`finite_ray`, obvhs' `safe_inverse`),
        // and the test `d < 0` then picked the far plane as the near one and
        // inverted that axis' slab (the ray missed every box around its
        // origin: `signed_zero_directions_hit`).
        let neg = ray.inv_direction.cmplt(glam::Vec3A::ZERO).bitmask() as usize;
        NodeRay {
            inv,
            o_inv: [o[0] * inv[0], o[1] * inv[1], o[2] * inv[2]],
            near: [neg & 1, 2 + (neg >> 1 & 1), 4 + (neg >> 2 & 1)],
            tmin: ray.tmin,
        }
    }
}

/// The slab test of a node's eight children against a ray on `[tmin, tmax]`
/// (Williams et al. 2005, "An efficient and robust ray–box intersection
/// algorithm": t = plane·(1/d) − o·(1/d), near and far planes chosen by the sign
/// of d, here by indexing): the mask of children hit (bit c for child c) and
/// their entry distances. Every implementation performs the same IEEE
/// operations in the same order (no FMA), so all give bit-identical results and
/// the image does not depend on the CPU's vector width.
pub(crate) trait NodeTest {
    /// The ray's constants in this implementation's registers (broadcast once
    /// per ray, not per node).
    type Ray: Copy;
    /// `true` when [`NodeTest::order`] is the branch-free child ordering the
    /// closest-hit traversal should take (instead of its per-count branches
    /// and insertion sort over [`NodeTest::test`]'s result).
    ///
    /// Taken only by interleaved walks ([`Job::INTERLEAVED`]), where it pays;
    /// single walks keep the branches. Measured against those branches (callgrind
    /// `--branch-sim=yes`, one thread; bunny random rays with `--walk
    /// single`, 262,144 rays; Cornell box path tracing, 16 spp at 64², 65,536
    /// samples): the ordering removes the mispredicts of the child count
    /// (`rest == 0`, the 2-child test, the insertion sort: 0.77 M on bunny),
    /// but the prefetch of each child pushed is still a loop over the mask,
    /// whose exit mispredicts as the count did (0.62 M + 0.2 M in
    /// `prefetch`'s kind test). Totals: bunny 3.24 → 2.98 M mispredicts,
    /// 429 → 494 M instructions; Cornell 1.74 → 1.48 M, 380 → 397 M.
    /// Without the prefetch, 1.88 M mispredicts on bunny, but 13 % slower on
    /// the 10⁶-triangle sphere (1.33 → 1.15 M random rays/s, medians) and
    /// slower on bunny; a branch-free prefetch of all eight children (their
    /// addresses by kind in AVX2 lanes, four lines each) 564 M instructions
    /// and slower; of the two nearest only, no faster. Any-hit queries
    /// keep the branches: ordered, Cornell had 1.77 M mispredicts and 409 M
    /// instructions. Wall clock against the branches (alternating binaries,
    /// medians of 4–7 pairs on a 2-core machine shared with other builds;
    /// the packet walk, unchanged, varied by up to ±20 % between rounds):
    /// - interleaved walks (`auto`'s choice for incoherent rays in scenes of
    ///   ≥ 4 MiB) gain: bunny random rays 4.49 → 5.28 M rays/s, sphere
    ///   random 1.94 → 2.27 (1 thread), 2.15 → 2.82 (`auto`, 2 threads):
    ///   alternating four walks, the branches' history no longer predicts
    ///   them; bunny random with `auto`: 2.90 → 3.70, 3.23 → 3.71 (1
    ///   thread), 6.56 → 7.96, 3.36 → 4.96 (2);
    /// - single walks of random rays: sphere 1.24 → 1.34, 1.13 → 1.21,
    ///   1.23 → 1.24, 1.10 → 1.22; bunny 3.53 → 3.53, 3.28 → 3.03;
    /// - single walks of camera rays lose, 4 rounds of 4 (bunny 9.69 →
    ///   8.71, 9.64 → 8.69; 2 threads 18.05 → 17.38, 10.12 → 8.87; sphere
    ///   9.17 → 6.93): there the branches predict well and the ordering's
    ///   ~50 instructions per node are pure cost (`auto` sends such rays to
    ///   the packet walk);
    /// - Cornell path tracing (64 spp, 256², 2 threads): 2.31 → 2.31 and
    ///   1.43 → 1.38 M samples/s.
    const ORDERS: bool = false;
    fn prepare(ray: &NodeRay) -> Self::Ray;
    fn test(node: &WideNode, ray: &Self::Ray, tmax: f32) -> (u32, [f32; 8]);

    /// [`NodeTest::test`], then the children hit written to `block` nearest
    /// last: `block[..n]` (n = the mask's popcount) in decreasing
    /// [`order_key`], the rest unspecified; returns the mask and the child of
    /// `block[n - 1]` (the nearest; meaningless when the mask is 0). This
    /// scalar version is the reference the vector ones are tested against.
    #[inline(always)]
    fn order(
        node: &WideNode,
        ray: &Self::Ray,
        tmax: f32,
        block: &mut [MaybeUninit<Entry>; 8],
    ) -> (u32, ChildRef) {
        order_scalar::<Self>(node, ray, tmax, block)
    }
}

/// [`NodeTest::order`] over [`NodeTest::test`]'s result, in scalar code (the
/// reference of the vector versions).
#[inline(always)]
fn order_scalar<T: NodeTest + ?Sized>(
    node: &WideNode,
    ray: &T::Ray,
    tmax: f32,
    block: &mut [MaybeUninit<Entry>; 8],
) -> (u32, ChildRef) {
    let (mask, near) = T::test(node, ray, tmax);
    let mut keys = [0u32; 8];
    for (c, k) in keys.iter_mut().enumerate() {
        if mask & (1 << c) != 0 {
            *k = order_key(near[c], c);
        }
    }
    keys.sort_unstable_by(|a, b| b.cmp(a));
    for (b, &k) in block.iter_mut().zip(&keys) {
        let c = k as usize & 7;
        b.write(Entry {
            child: node.children[c],
            t: near[c],
        });
    }
    let n = mask.count_ones() as usize;
    (mask, node.children[keys[n.max(1) - 1] as usize & 7])
}

/// The sort key of child `c` entered at distance `t`: the bits of `t` (for
/// t ≥ 0 they order as the floats do) with the child's index in the low three
/// (Embree's `traverseClosestHitAVX512VL8`, kernels/bvh/bvh_traverser1.h:
/// `(asInt(tNear) & 0xfffffff8) | step`). Distances within 8 ulps order by
/// child index, negative ones (a ray with tmin < 0) as farthest: the visit
/// order only, the stack entries keep the exact distance, and the closest hit
/// is the least (t, slot) whatever the order.
#[inline(always)]
fn order_key(t: f32, c: usize) -> u32 {
    (t.to_bits() & !7) | c as u32
}

/// Two 4-wide halves with glam's `Vec4` (SSE2 on x86-64, NEON on aarch64).
struct Portable;

impl NodeTest for Portable {
    type Ray = NodeRay;

    #[inline(always)]
    fn prepare(ray: &NodeRay) -> NodeRay {
        *ray
    }

    #[inline(always)]
    fn test(node: &WideNode, ray: &NodeRay, tmax: f32) -> (u32, [f32; 8]) {
        let (tmin4, tmax4) = (Vec4::splat(ray.tmin), Vec4::splat(tmax));
        let [nx, ny, nz] = ray.near;
        let inv = ray.inv.map(Vec4::splat);
        let o_inv = ray.o_inv.map(Vec4::splat);
        let p = &node.planes;
        let mut mask = 0u32;
        let mut near = [0.0f32; 8];
        for g in 0..2 {
            let lanes = |plane: &[f32; 8]| Vec4::from_slice(&plane[4 * g..4 * g + 4]);
            let tx0 = lanes(&p[nx]) * inv[0] - o_inv[0];
            let tx1 = lanes(&p[nx ^ 1]) * inv[0] - o_inv[0];
            let ty0 = lanes(&p[ny]) * inv[1] - o_inv[1];
            let ty1 = lanes(&p[ny ^ 1]) * inv[1] - o_inv[1];
            let tz0 = lanes(&p[nz]) * inv[2] - o_inv[2];
            let tz1 = lanes(&p[nz ^ 1]) * inv[2] - o_inv[2];
            let t0 = tx0.max(ty0).max(tz0.max(tmin4));
            let t1 = tx1.min(ty1).min(tz1.min(tmax4));
            mask |= t0.cmple(t1).bitmask() << (4 * g);
            t0.write_to_slice(&mut near[4 * g..4 * g + 4]);
        }
        (mask, near)
    }
}

/// One 8-wide AVX pass, chosen at run time when the CPU has AVX (the binary
/// stays portable).
#[cfg(target_arch = "x86_64")]
struct Avx;

/// [`NodeRay`] broadcast to AVX registers.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct AvxRay {
    inv: [std::arch::x86_64::__m256; 3],
    o_inv: [std::arch::x86_64::__m256; 3],
    tmin: std::arch::x86_64::__m256,
    near: [usize; 3],
}

#[cfg(target_arch = "x86_64")]
impl NodeTest for Avx {
    type Ray = AvxRay;

    #[inline(always)]
    fn prepare(ray: &NodeRay) -> AvxRay {
        use std::arch::x86_64::_mm256_set1_ps;
        // SAFETY: as in `test`, only reached on CPUs with AVX; set1 has no
        // memory operands.
        unsafe {
            AvxRay {
                inv: ray.inv.map(|x| _mm256_set1_ps(x)),
                o_inv: ray.o_inv.map(|x| _mm256_set1_ps(x)),
                tmin: _mm256_set1_ps(ray.tmin),
                near: ray.near,
            }
        }
    }

    #[inline(always)]
    fn test(node: &WideNode, ray: &AvxRay, tmax: f32) -> (u32, [f32; 8]) {
        // SAFETY: `Avx` is only used by `traverse_avx`, which is only called
        // after `is_x86_feature_detected!("avx")` (see `Isa::detect`).
        unsafe { avx_node_test(node, ray, tmax) }
    }
}

/// [`Avx`] with the children ordered branch-free ([`NodeTest::order`]) in
/// AVX2's integer lanes, chosen at run time when the CPU has AVX2.
#[cfg(target_arch = "x86_64")]
struct Avx2;

#[cfg(target_arch = "x86_64")]
impl NodeTest for Avx2 {
    type Ray = AvxRay;
    const ORDERS: bool = true;

    #[inline(always)]
    fn prepare(ray: &NodeRay) -> AvxRay {
        Avx::prepare(ray)
    }

    #[inline(always)]
    fn test(node: &WideNode, ray: &AvxRay, tmax: f32) -> (u32, [f32; 8]) {
        Avx::test(node, ray, tmax)
    }

    #[inline(always)]
    fn order(
        node: &WideNode,
        ray: &AvxRay,
        tmax: f32,
        block: &mut [MaybeUninit<Entry>; 8],
    ) -> (u32, ChildRef) {
        // SAFETY: `Avx2` is only used by `run_avx2`, which is only called
        // after `is_x86_feature_detected!("avx2")` (see `Isa::detect`).
        unsafe { avx2_order(node, ray, tmax, block) }
    }
}

/// Sorts the eight u32 lanes of `v` in decreasing order: Batcher's bitonic
/// sorting network (Batcher 1968, "Sorting networks and their
/// applications"), in its form without direction changes (each merge first
/// compares lane i with lane 2^k − 1 − i of its block, then half-cleans): 6
/// layers of one shuffle, a min, a max and a blend, 24 instructions and no
/// branch; only the full reversal of layer 4 crosses the 128-bit halves.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn sort8_desc(v: std::arch::x86_64::__m256i) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    // One layer: lane i and its partner p(i) (`partner`); the lower lane
    // of each pair keeps the larger key, the upper one (bits of `UPPER`) the
    // smaller.
    macro_rules! layer {
        ($v:expr, $partner:expr, $upper:literal) => {{
            let (v, p) = ($v, $partner);
            _mm256_blend_epi32::<$upper>(_mm256_max_epu32(v, p), _mm256_min_epu32(v, p))
        }};
    }
    let swap1 = |v| _mm256_shuffle_epi32::<0b10_11_00_01>(v);
    let v = layer!(v, swap1(v), 0b1010_1010);
    let v = layer!(v, _mm256_shuffle_epi32::<0b00_01_10_11>(v), 0b1100_1100);
    let v = layer!(v, swap1(v), 0b1010_1010);
    let reverse = _mm256_setr_epi32(7, 6, 5, 4, 3, 2, 1, 0);
    let v = layer!(v, _mm256_permutevar8x32_epi32(v, reverse), 0b1111_0000);
    let v = layer!(v, _mm256_shuffle_epi32::<0b01_00_11_10>(v), 0b1100_1100);
    layer!(v, swap1(v), 0b1010_1010)
}

/// [`NodeTest::order`] in AVX2 registers: the keys of [`order_key`] (0 for
/// the children missed, below every key hit but a child 0 at t = +0, whose
/// key is the same 0 and decodes to the same entry), sorted by
/// [`sort8_desc`]; the entries are gathered by the keys' low three bits with
/// two lane permutes and written as one 64-byte block. The nearest child
/// comes from a separate three-step horizontal minimum (the missed children
/// as u32::MAX), not from the sorted block, so that the next node's load
/// waits on 3 layers rather than on 6 and a store-to-load forward.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn avx2_order(
    node: &WideNode,
    ray: &AvxRay,
    tmax: f32,
    block: &mut [MaybeUninit<Entry>; 8],
) -> (u32, ChildRef) {
    use std::arch::x86_64::*;
    const { assert!(size_of::<Entry>() == 8 && align_of::<WideNode>() >= 32) };
    // SAFETY: AVX2 is available (the caller's contract); the load reads the
    // 32 bytes of `node.children` (at offset 192 of a 32-byte-aligned node),
    // the two stores the 64 bytes of `block` (eight 8-byte entries, `child`
    // then `t`, `repr(C)`).
    unsafe {
        let (hit, t0) = avx_node_lanes(node, ray, tmax);
        let mask = _mm256_movemask_ps(hit) as u32;
        let hit = _mm256_castps_si256(hit);
        let index = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let key = _mm256_or_si256(
            _mm256_and_si256(_mm256_castps_si256(t0), _mm256_set1_epi32(!7)),
            index,
        );
        // The nearest: the least key, the missed children's lanes all ones.
        let m = _mm256_or_si256(key, _mm256_xor_si256(hit, _mm256_set1_epi32(-1)));
        let m = _mm256_min_epu32(m, _mm256_shuffle_epi32::<0b10_11_00_01>(m));
        let m = _mm256_min_epu32(m, _mm256_shuffle_epi32::<0b01_00_11_10>(m));
        let m = _mm256_min_epu32(m, _mm256_permute2x128_si256::<1>(m, m));
        let nearest = node.children[_mm256_cvtsi256_si32(m) as usize & 7];
        let sorted = sort8_desc(_mm256_and_si256(key, hit));
        let from = _mm256_and_si256(sorted, _mm256_set1_epi32(7));
        let children = _mm256_load_si256(node.children.as_ptr().cast::<__m256i>());
        let c = _mm256_permutevar8x32_epi32(children, from);
        let t = _mm256_castps_si256(_mm256_permutevar8x32_ps(t0, from));
        // (child, t) pairs: entries 0, 1, 4, 5 and 2, 3, 6, 7.
        let (lo, hi) = (_mm256_unpacklo_epi32(c, t), _mm256_unpackhi_epi32(c, t));
        let out = block.as_mut_ptr().cast::<__m256i>();
        _mm256_storeu_si256(out, _mm256_permute2x128_si256::<0x20>(lo, hi));
        _mm256_storeu_si256(out.add(1), _mm256_permute2x128_si256::<0x31>(lo, hi));
        (mask, nearest)
    }
}

/// [`NodeTest`] in AVX registers.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn avx_node_test(node: &WideNode, ray: &AvxRay, tmax: f32) -> (u32, [f32; 8]) {
    use std::arch::x86_64::*;
    // SAFETY: AVX is available (the caller's contract); the store writes a
    // local array.
    unsafe {
        let (hit, t0) = avx_node_lanes(node, ray, tmax);
        let mask = _mm256_movemask_ps(hit) as u32;
        let mut near = [0.0f32; 8];
        _mm256_storeu_ps(near.as_mut_ptr(), t0);
        (mask, near)
    }
}

/// [`avx_node_test`] in registers: the all-ones lanes of the children hit,
/// and every child's entry distance.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub(crate) unsafe fn avx_node_lanes(
    node: &WideNode,
    ray: &AvxRay,
    tmax: f32,
) -> (std::arch::x86_64::__m256, std::arch::x86_64::__m256) {
    use std::arch::x86_64::*;
    // SAFETY: AVX is available (the caller's contract); the loads read the
    // 32-byte-aligned rows of `node.planes`.
    unsafe {
        let [nx, ny, nz] = ray.near;
        let p = &node.planes;
        let load = |i: usize| _mm256_load_ps(p[i].as_ptr());
        let (inv, o_inv) = (ray.inv, ray.o_inv);
        let slab = |i: usize, a: usize| _mm256_sub_ps(_mm256_mul_ps(load(i), inv[a]), o_inv[a]);
        let (tx0, tx1) = (slab(nx, 0), slab(nx ^ 1, 0));
        let (ty0, ty1) = (slab(ny, 1), slab(ny ^ 1, 1));
        let (tz0, tz1) = (slab(nz, 2), slab(nz ^ 1, 2));
        // The same operand order as `Portable` (glam's max/min are maxps/minps
        // with the same argument order), so NaN and ±0 resolve identically.
        let t0 = _mm256_max_ps(_mm256_max_ps(tx0, ty0), _mm256_max_ps(tz0, ray.tmin));
        let t1 = _mm256_min_ps(
            _mm256_min_ps(tx1, ty1),
            _mm256_min_ps(tz1, _mm256_set1_ps(tmax)),
        );
        (_mm256_cmp_ps::<_CMP_LE_OQ>(t0, t1), t0)
    }
}

/// The node-test implementation a BVH traverses with, detected once at build
/// (also the tiers of PLOC's search, `build/ploc.rs`, where `Avx2` runs the
/// AVX search).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Isa {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx,
    /// [`Avx`]'s node test, the children ordered branch-free ([`Avx2`]).
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Isa {
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
            if std::arch::is_x86_feature_detected!("avx") {
                return Isa::Avx;
            }
        }
        Isa::Portable
    }

    /// The tiers this CPU runs (for the tests).
    #[cfg(test)]
    pub(crate) fn supported() -> Vec<Isa> {
        let mut isas = vec![Isa::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx") {
                isas.push(Isa::Avx);
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                isas.push(Isa::Avx2);
            }
        }
        isas
    }
}

/// A closest hit found by the packet traversal, in the BVH frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PacketHit {
    pub(crate) slot: usize,
    pub(crate) t: f32,
    /// Barycentrics of v1, v2 (as the single-ray traversal's `Found::bary`).
    pub(crate) bary: Vec2,
}

/// A hit found by a traversal.
pub(crate) struct Found {
    /// The BVH slot of the primitive.
    pub(crate) slot: usize,
    /// Its distance (in the BVH frame).
    pub(crate) t: f32,
    /// Its barycentrics (of v1, v2), from the leaf test that found it, when
    /// the layout has leaves (the wide one): the caller need not read and test
    /// its triangle again.
    pub(crate) bary: Option<Vec2>,
}

/// A wide BVH's leaves: single triangles (one cache line each) and packets of
/// 2–4 (160 bytes, within three lines).
#[derive(Default)]
struct Leaves {
    singles: Vec<Single>,
    packets: Vec<Tri4>,
}

/// Asks Linux to back the buffer of `v` (its capacity) with transparent huge
/// pages (2 MiB), as Embree does for its BVH: incoherent rays into a large mesh
/// touch a new 4 KiB page at almost every node and leaf, and the page walks cost
/// as much as the cache misses. Measured before this was built in (`render
/// rays`, one thread, back to back; with glibc's `glibc.malloc.hugetlb=1`
/// tunable, which advises every large allocation the same way): 10⁶-triangle
/// sphere random rays 1.26–1.27 → 1.49–1.52 M per CPU-second, primary 8.4–8.8
/// → 8.9–9.0; bunny random 3.8–4.1 → 4.0–4.5. Only advice: nothing changes if
/// the kernel ignores it (THP disabled, `never`), and buffers below 4 MiB are
/// left alone. Call before the buffer is written, so its pages are faulted in
/// huge. (Advising the build's own temporaries as well was measured and not
/// kept: `build/ploc.rs`, "Huge pages".)
pub(crate) fn advise_huge_pages<T>(v: &Vec<T>) {
    #[cfg(target_os = "linux")]
    {
        let bytes = v.capacity() * size_of::<T>();
        if bytes < 4 << 20 {
            return;
        }
        // SAFETY: sysconf has no memory effects.
        let page = match unsafe { libc::sysconf(libc::_SC_PAGESIZE) } {
            p if p > 0 => p as usize,
            _ => return,
        };
        let start = v.as_ptr() as usize;
        let (lo, hi) = (start.next_multiple_of(page), (start + bytes) / page * page);
        if hi > lo {
            // SAFETY: [lo, hi) lies within `v`'s allocation, and MADV_HUGEPAGE
            // only changes how its pages are backed, never their contents or
            // their validity. The result is ignored: the advice is optional.
            unsafe {
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = v;
}

/// Starts loading the cache line holding `x`: a hint with no effect on any
/// result, for the builder's tree walks (latency-bound: the reinserted BVH2 is
/// not laid out in the order they visit it).
#[inline(always)]
pub(crate) fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults, and `x` is a valid reference; SSE is
    // part of x86-64.
    unsafe {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// A traversal stack entry: a child and its entry distance (`repr(C)`: the
/// AVX2 ordering writes eight as one 64-byte block, child then distance).
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct Entry {
    child: ChildRef,
    t: f32,
}

/// Entries of the on-stack traversal stack. Each inner node visited pushes at
/// most 7 entries more than it pops, so a tree of depth D needs at most 7·D + 1
/// (also for [`NodeTest::order`]'s 8-entry block: at a node of level d the
/// stack holds at most 7 entries per ancestor, 7·(d − 1), and the block ends
/// at 7·d + 1);
/// deeper trees (depth > 26: never seen from the builder) use a heap stack.
pub(crate) const STACK: usize = 184;

/// What a traversal looks for.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Query {
    /// The closest hit: children are visited nearest-first and culled by the
    /// closest distance so far.
    Closest,
    /// Any hit: the first one found ends the traversal.
    Any,
}

/// The 8-wide BVH: obvhs' CWBVH with exact f32 child boxes and explicit child
/// references, traversed with a stack of (child, entry distance), nearest child
/// first (Wald et al. 2008, "Getting rid of packets"; Embree's single-ray
/// traversal: Wald et al. 2014, "Embree: a kernel framework for efficient CPU
/// ray tracing", §4).
pub(crate) struct WideBvh {
    nodes: Vec<WideNode>,
    /// The leaves, in the order the conversion meets them.
    leaves: Leaves,
    /// The stack a traversal needs: 7·depth + 1.
    stack_len: usize,
    isa: Isa,
}

impl WideBvh {
    /// Closest hit with the detected node test (the tests switch `isa`).
    #[cfg(test)]
    fn closest<P: Primitives>(&self, ray: &Ray, p: &mut P) -> Option<(usize, f32)> {
        let found = match self.isa {
            // SAFETY: `Isa::Avx` is only detected on CPUs with AVX.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx => unsafe { self.run_avx(Query::Closest, ray, p) },
            // SAFETY: `Isa::Avx2` is only detected on CPUs with AVX2.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { self.run_avx2(Query::Closest, ray, p) },
            Isa::Portable => self.run::<Portable, P>(Query::Closest, ray, p),
        };
        found.map(|f| (f.slot, f.t))
    }

    /// Any hit with the detected node test (the tests switch `isa`).
    #[cfg(test)]
    fn any<P: Primitives>(&self, ray: &Ray, p: &mut P) -> bool {
        match self.isa {
            // SAFETY: `Isa::Avx` is only detected on CPUs with AVX.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx => unsafe { self.run_avx(Query::Any, ray, p) }.is_some(),
            // SAFETY: `Isa::Avx2` is only detected on CPUs with AVX2.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { self.run_avx2(Query::Any, ray, p) }.is_some(),
            Isa::Portable => self.run::<Portable, P>(Query::Any, ray, p).is_some(),
        }
    }

    /// # Safety
    /// The CPU must support AVX.
    #[cfg(all(test, target_arch = "x86_64"))]
    #[target_feature(enable = "avx")]
    unsafe fn run_avx<P: Primitives>(&self, query: Query, ray: &Ray, p: &mut P) -> Option<Found> {
        self.run::<Avx, P>(query, ray, p)
    }

    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(all(test, target_arch = "x86_64"))]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2<P: Primitives>(&self, query: Query, ray: &Ray, p: &mut P) -> Option<Found> {
        self.run::<Avx2, P>(query, ray, p)
    }

    /// A traversal with node test `T`: the closest hit, or the first hit found
    /// for [`Query::Any`] (without its triangle).
    #[inline(always)]
    fn run<T: NodeTest, P: Primitives>(&self, query: Query, ray: &Ray, p: &mut P) -> Option<Found> {
        if self.nodes.is_empty() {
            return None;
        }
        if self.stack_len <= STACK {
            let mut stack = [const { MaybeUninit::<Entry>::uninit() }; STACK];
            self.traverse::<T, P>(query, ray, p, &mut stack)
        } else {
            let mut stack = vec![MaybeUninit::<Entry>::uninit(); self.stack_len];
            self.traverse::<T, P>(query, ray, p, &mut stack)
        }
    }

    /// Starts loading a child pushed on the stack (a node's 4 cache lines, a
    /// packet's 3, a single triangle's 1), so that it is in cache when popped: incoherent rays wait on
    /// memory at every level otherwise.
    #[inline(always)]
    fn prefetch(&self, child: ChildRef) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            // SAFETY (all three): a prefetch never faults, whatever the address
            // (and these are within the arrays); SSE is part of x86-64.
            let line = |p: *const i8, k: usize| unsafe {
                _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(64 * k));
            };
            if !child.is_leaf() {
                // 224 bytes at a 32-byte boundary: within 4 lines.
                let p = self
                    .nodes
                    .as_ptr()
                    .wrapping_add(child.0 as usize)
                    .cast::<i8>();
                (0..4).for_each(|k| line(p, k));
            } else if child.is_single() {
                let p = self
                    .leaves
                    .singles
                    .as_ptr()
                    .wrapping_add(child.leaf_index());
                line(p.cast::<i8>(), 0);
            } else {
                let p = self
                    .leaves
                    .packets
                    .as_ptr()
                    .wrapping_add(child.leaf_index());
                (0..3).for_each(|k| line(p.cast::<i8>(), k));
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = child;
    }

    /// The traversal loop over a stack of at least `self.stack_len` entries.
    #[inline(always)]
    fn traverse<T: NodeTest, P: Primitives>(
        &self,
        query: Query,
        ray: &Ray,
        f: &mut P,
        stack: &mut [MaybeUninit<Entry>],
    ) -> Option<Found> {
        let node_ray = T::prepare(&NodeRay::new(ray));
        let mut w = Walk::new(ray);
        while self.step::<T, P>(query, &mut w, &node_ray, f, stack) {}
        self.finish(query, &w, f)
    }

    /// One step of walk `w`: a visit of its current node or leaf, then, if
    /// that does not name the next one, the pop of the nearest entry not
    /// beyond the closest hit so far. `false` when the walk is over (the
    /// stack is empty, or [`Query::Any`] found a hit): [`WideBvh::finish`]
    /// then gives its answer. Whole traversals ([`WideBvh::traverse`]) loop
    /// on it; interleaved ones ([`crate::Scene::intersect_primitives`])
    /// alternate it between rays, so that one ray's cache misses overlap
    /// with the other's work.
    #[inline(always)]
    pub(crate) fn step<T: NodeTest, P: Primitives>(
        &self,
        query: Query,
        w: &mut Walk,
        node_ray: &T::Ray,
        f: &mut P,
        stack: &mut [MaybeUninit<Entry>],
    ) -> bool {
        if !w.current.is_leaf() && T::ORDERS && query == Query::Closest {
            let node = &self.nodes[w.current.0 as usize];
            let Some(block) = stack[w.sp..].first_chunk_mut::<8>() else {
                unreachable!("stack_len = 7·depth + 1 leaves room for a block");
            };
            let (mask, nearest) = T::order(node, node_ray, w.tmax, block);
            if mask != 0 {
                // Each child hit prefetched (the nearest too: it is found
                // while the block is sorted). A loop over the mask, so this
                // is where the child count still costs mispredicts;
                // branch-free alternatives measured slower (see
                // `NodeTest::ORDERS`).
                let mut m = mask;
                while m != 0 {
                    let c = m.trailing_zeros() as usize & 7;
                    m &= m - 1;
                    self.prefetch(node.children[c]);
                }
                w.sp += mask.count_ones() as usize - 1;
                w.current = nearest;
                return true;
            }
        } else if !w.current.is_leaf() {
            let node = &self.nodes[w.current.0 as usize];
            let (mask, near) = T::test(node, node_ray, w.tmax);
            if mask != 0 {
                // Child indices are below 8 (`& 7`: no bounds checks).
                let first = mask.trailing_zeros() as usize & 7;
                let rest = mask & (mask - 1);
                if rest == 0 {
                    // One child hit: descend without touching the stack.
                    w.current = node.children[first];
                    return true;
                }
                if rest & (rest - 1) == 0 {
                    // Two: descend into the nearer, push the other.
                    let second = rest.trailing_zeros() as usize & 7;
                    let (a, b) = if query == Query::Closest && near[second] < near[first] {
                        (second, first)
                    } else {
                        (first, second)
                    };
                    self.prefetch(node.children[b]);
                    stack[w.sp].write(Entry {
                        child: node.children[b],
                        t: near[b],
                    });
                    w.sp += 1;
                    w.current = node.children[a];
                    return true;
                }
                let mut sp = self.push_children(query, stack, w.sp, mask, |c| Entry {
                    child: node.children[c],
                    t: near[c],
                });
                sp -= 1;
                // SAFETY: entry sp < the old sp was written (pushes above).
                w.current = unsafe { stack[sp].assume_init() }.child;
                w.sp = sp;
                return true;
            }
        } else {
            let i = w.current.leaf_index();
            // A single's terms are asked for after the traversal, if it
            // holds the closest hit (default terms until then).
            let hit = if w.current.is_single() {
                let leaf = &self.leaves.singles[i];
                Some((
                    leaf.first as usize,
                    f.single(w.tmax, leaf),
                    BaryTerms::default(),
                ))
            } else {
                f.packet(w.tmax, &self.leaves.packets[i])
            };
            // The closest hit is the least (t, slot): among equal
            // distances the lowest slot, whatever order the leaves are
            // visited in (as the brute-force oracle and the packet
            // traversal find it).
            if let Some((slot, t, terms)) = hit
                && (t < w.tmax || (t == w.tmax && w.best.is_some_and(|b| slot < b.0)))
            {
                w.tmax = t;
                w.best = Some((slot, t, terms));
                w.best_leaf = w.current;
                if query == Query::Any {
                    return false;
                }
            }
        }
        // Pop the nearest entry not beyond the closest hit so far.
        loop {
            if w.sp == 0 {
                return false;
            }
            w.sp -= 1;
            // SAFETY: every entry below sp was written by a push and not popped.
            let e = unsafe { stack[w.sp].assume_init() };
            if e.t <= w.tmax {
                w.current = e.child;
                return true;
            }
        }
    }

    /// The answer of a walk that [`WideBvh::step`] ended: the closest hit
    /// (with its barycentrics), or the hit that ended a [`Query::Any`] walk
    /// (without them).
    #[inline(always)]
    pub(crate) fn finish<P: Primitives>(&self, query: Query, w: &Walk, f: &P) -> Option<Found> {
        let (slot, t, terms) = w.best?;
        if query == Query::Any {
            return Some(Found {
                slot,
                t,
                bary: None,
            });
        }
        let terms = if w.best_leaf.is_single() {
            f.terms(&self.leaves.singles[w.best_leaf.leaf_index()].tri)
        } else {
            terms
        };
        Some(Found {
            slot,
            t,
            bary: Some(terms.barycentrics()),
        })
    }

    /// Entries a traversal stack needs (on-stack traversals take [`STACK`]).
    pub(crate) fn stack_len(&self) -> usize {
        self.stack_len
    }

    /// `false` for a BVH without nodes (no triangles): no walk starts.
    pub(crate) fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}

/// A traversal stack entry: its child and the distance it is sorted by.
pub(crate) trait StackEntry: Copy {
    fn child(&self) -> ChildRef;
    fn dist(&self) -> f32;
}

impl StackEntry for Entry {
    #[inline(always)]
    fn child(&self) -> ChildRef {
        self.child
    }

    #[inline(always)]
    fn dist(&self) -> f32 {
        self.t
    }
}

impl WideBvh {
    /// Pushes `entry(c)` for each child `c` of `mask` (in child order, each
    /// child prefetched) above `sp`, sorted farthest first for
    /// [`Query::Closest`] so that the nearest is popped first; returns the
    /// new stack height.
    #[inline(always)]
    pub(crate) fn push_children<E: StackEntry>(
        &self,
        query: Query,
        stack: &mut [MaybeUninit<E>],
        base: usize,
        mask: u32,
        entry: impl Fn(usize) -> E,
    ) -> usize {
        let mut sp = base;
        let mut m = mask;
        while m != 0 {
            let c = m.trailing_zeros() as usize & 7;
            m &= m - 1;
            let e = entry(c);
            self.prefetch(e.child());
            stack[sp].write(e);
            sp += 1;
        }
        if query == Query::Closest {
            // Insertion sort of the new entries (3–8), largest distance first.
            for i in base + 1..sp {
                // SAFETY: entries base..sp were written just above.
                let e = unsafe { stack[i].assume_init() };
                let mut j = i;
                while j > base && unsafe { stack[j - 1].assume_init_ref() }.dist() < e.dist() {
                    stack[j] = stack[j - 1];
                    j -= 1;
                }
                stack[j].write(e);
            }
        }
        sp
    }
}

/// One ray's traversal in progress (see [`WideBvh::step`]).
#[derive(Clone, Copy)]
pub(crate) struct Walk {
    current: ChildRef,
    sp: usize,
    tmax: f32,
    best: Option<(usize, f32, BaryTerms)>,
    best_leaf: ChildRef,
}

impl Walk {
    /// A walk of `ray` from the root.
    #[inline(always)]
    pub(crate) fn new(ray: &Ray) -> Self {
        Walk {
            current: ChildRef::node(0),
            sp: 0,
            tmax: ray.tmax,
            best: None,
            best_leaf: ChildRef::default(),
        }
    }
}

pub(crate) enum Accel {
    Wide(WideBvh),
    Bin(Bvh2),
}

impl Accel {
    /// Builds over `triangles` (see [`crate::build`]); returns the BVH, the
    /// slot → triangle mapping, each slot's triangle (the binary layout only:
    /// the wide one keeps its triangles in its leaves) and the core build time.
    pub(crate) fn build(
        triangles: &[Triangle],
        preset: BuildPreset,
        layout: BvhLayout,
    ) -> (Accel, Vec<u32>, Vec<SoaTriangle>, Duration) {
        let start = Instant::now();
        // On a worker of the current pool (injected once if the caller is
        // not one): the build's ~100–400 parallel passes then fork from a
        // worker, each without a hand-off to the pool and a wake-up of the
        // blocked caller. (Alternating binaries, best / median of 40 bunny
        // and 10 sphere builds: 15.8 / 17.3 → 15.6 / 17.0 ms and 211 / 228 →
        // 212 / 217 ms; within the noise, kept for the fewer hand-offs.)
        let (accel, indices, slots) = rayon::scope(|_| match layout {
            // Leaf references address 2³⁰ leaves of each kind: beyond that, the
            // binary layout.
            BvhLayout::Cwbvh if triangles.len() < ChildRef::MAX_LEAVES / 2 => {
                let build::Wide {
                    nodes,
                    singles,
                    packets,
                    prims,
                    depth,
                } = build::wide(triangles, preset);
                let wide = WideBvh {
                    nodes,
                    leaves: Leaves { singles, packets },
                    stack_len: 7 * depth + 1,
                    isa: Isa::detect(),
                };
                // The leaves hold the triangles: no slot array.
                (Accel::Wide(wide), prims, Vec::new())
            }
            BvhLayout::Cwbvh | BvhLayout::Bvh2 => {
                let mut bvh2 = build::bvh2(triangles, preset);
                // Traversal passes slots (indices into primitive_indices): the
                // caller lays its primitives out in this order, the mapping goes.
                let indices = std::mem::take(&mut bvh2.primitive_indices);
                let slots = indices
                    .par_iter()
                    .map(|&i| {
                        let t = &triangles[i as usize];
                        SoaTriangle::new([t.v0, t.v1, t.v2])
                    })
                    .collect();
                (Accel::Bin(bvh2), indices, slots)
            }
        });
        (accel, indices, slots, start.elapsed())
    }

    /// The wide BVH when it traces packets ([`packet`]: the CPU has AVX).
    #[cfg(target_arch = "x86_64")]
    pub(crate) fn packet_bvh(&self) -> Option<&WideBvh> {
        match self {
            Accel::Wide(b) if b.has_packets() => Some(b),
            _ => None,
        }
    }

    /// The wide BVH, if this is one.
    pub(crate) fn wide(&self) -> Option<&WideBvh> {
        match self {
            Accel::Wide(b) => Some(b),
            Accel::Bin(_) => None,
        }
    }

    pub(crate) fn node_count(&self) -> usize {
        match self {
            Accel::Wide(b) => b.nodes.len(),
            Accel::Bin(b) => b.nodes.len(),
        }
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        match self {
            Accel::Wide(b) => {
                b.nodes.capacity() * size_of::<WideNode>()
                    + b.leaves.singles.capacity() * size_of::<Single>()
                    + b.leaves.packets.capacity() * size_of::<Tri4>()
            }
            Accel::Bin(b) => b.nodes.capacity() * size_of::<obvhs::bvh2::node::Bvh2Node>(),
        }
    }

    /// Runs `job` with the node test this CPU supports compiled into it: the
    /// whole query (ray setup, traversal, primitive tests, hit data) is one
    /// function, so the vector-width choice costs one branch per query.
    #[inline(always)]
    pub(crate) fn dispatch<J: Job>(&self, job: J) -> J::Output {
        match self {
            // SAFETY: `Isa::Avx2` is only detected on CPUs with AVX2.
            #[cfg(target_arch = "x86_64")]
            Accel::Wide(b) if b.isa == Isa::Avx2 && J::INTERLEAVED => unsafe {
                run_avx2(self, job)
            },
            // SAFETY: `Isa::Avx` and `Isa::Avx2` are only detected on CPUs
            // with AVX.
            #[cfg(target_arch = "x86_64")]
            Accel::Wide(b) if matches!(b.isa, Isa::Avx | Isa::Avx2) => unsafe {
                run_avx(self, job)
            },
            _ => run_portable(self, job),
        }
    }

    /// Closest hit below `ray.tmax` with node test `T`.
    #[inline(always)]
    pub(crate) fn closest<T: NodeTest, P: Primitives>(
        &self,
        ray: &Ray,
        p: &mut P,
    ) -> Option<Found> {
        match self {
            Accel::Wide(b) => b.run::<T, P>(Query::Closest, ray, p),
            Accel::Bin(b) => {
                let mut hit = RayHit::none();
                b.ray_traverse(*ray, &mut hit, |r, slot| p.slot(r.tmax, slot))
                    .then_some(Found {
                        slot: hit.primitive_id as usize,
                        t: hit.t,
                        bary: None,
                    })
            }
        }
    }

    /// `true` when some primitive is hit below `ray.tmax` (early out), with node test `T`.
    #[inline(always)]
    pub(crate) fn any<T: NodeTest, P: Primitives>(&self, ray: &Ray, p: &mut P) -> bool {
        match self {
            Accel::Wide(b) => b.run::<T, P>(Query::Any, ray, p).is_some(),
            Accel::Bin(b) => !b.ray_traverse_miss(*ray, |r, slot| p.slot(r.tmax, slot)),
        }
    }
}

/// A ray query generic over the node test, for [`Accel::dispatch`].
pub(crate) trait Job {
    type Output;
    /// `true` for a job that alternates several walks step by step
    /// ([`crate::Scene::intersect_primitives`]): on CPUs with AVX2 it runs with
    /// [`Avx2`]'s branch-free child ordering, which pays there (bunny random
    /// rays +15–28 %, the 10⁶-triangle sphere's +17–31 %, see
    /// [`NodeTest::ORDERS`]) and not in one walk at a time, whose branches
    /// the predictor learns (camera rays −1 to −12 %, path tracing even).
    const INTERLEAVED: bool = false;
    fn run<T: NodeTest>(self, accel: &Accel) -> Self::Output;
}

/// [`Job::run`] with the portable node test, out of line: inlined, its
/// traversal (a 2 KiB stack frame, six register saves) was compiled into every
/// query's caller although AVX machines never take it (≈ 160 instructions per
/// path-traced sample on the Cornell box, callgrind).
#[inline(never)]
fn run_portable<J: Job>(accel: &Accel, job: J) -> J::Output {
    job.run::<Portable>(accel)
}

/// [`Job::run`] compiled with AVX enabled.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn run_avx<J: Job>(accel: &Accel, job: J) -> J::Output {
    job.run::<Avx>(accel)
}

/// [`Job::run`] compiled with AVX2 enabled.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<J: Job>(accel: &Accel, job: J) -> J::Output {
    job.run::<Avx2>(accel)
}

#[cfg(test)]
mod tests {
    use glam::{Vec3A, vec3a};

    use super::*;
    use crate::triangle::{ShearedRay, SoaTriangle, closest_in_order};

    /// xorshift64*: a fixed-seed stream of uniform floats in [0, 1).
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32) / (1u64 << 24) as f32
        }

        fn point(&mut self) -> Vec3A {
            vec3a(self.next(), self.next(), self.next()) * 2.0 - 1.0
        }
    }

    /// The scalar test per slot, also for packets (the reference of `intersect4`).
    struct Scalar<'a>(&'a ShearedRay, &'a [SoaTriangle]);

    impl Primitives for Scalar<'_> {
        fn slot(&mut self, tmax: f32, slot: usize) -> f32 {
            self.0.intersect(&self.1[slot], tmax)
        }

        fn packet(&mut self, tmax: f32, leaf: &Tri4) -> Option<(usize, f32, BaryTerms)> {
            let packet = self.0.intersect4(leaf, tmax);
            // The packet test equals the scalar one lane by lane, bit for bit,
            // and so do its barycentrics.
            let first = leaf.first as usize;
            let best = closest_in_order(first..first + leaf.count as usize, tmax, |slot, tmax| {
                self.slot(tmax, slot)
            });
            let bits = |b: Vec2| b.to_array().map(f32::to_bits);
            assert_eq!(
                packet.map(|(s, t, terms)| (s, t.to_bits(), bits(terms.barycentrics()))),
                best.map(|(s, t)| (s, t.to_bits(), bits(self.0.barycentrics(&self.1[s]))))
            );
            packet
        }

        fn single(&mut self, tmax: f32, leaf: &Single) -> f32 {
            self.0.intersect(&leaf.tri, tmax)
        }

        fn terms(&self, tri: &SoaTriangle) -> BaryTerms {
            self.0.bary_terms(tri)
        }
    }

    /// A random soup plus a grid of quads (shared edges and vertices, where the
    /// order of equal-distance candidates matters).
    fn triangles() -> Vec<Triangle> {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut tris = Vec::new();
        for _ in 0..3000 {
            let c = rng.point();
            let (a, b) = (rng.point() * 0.1, rng.point() * 0.1);
            tris.push(Triangle {
                v0: c,
                v1: c + a,
                v2: c + b,
            });
        }
        let n = 24;
        for i in 0..n {
            for j in 0..n {
                let p = |i: usize, j: usize| {
                    vec3a(
                        i as f32 / n as f32 * 2.0 - 1.0,
                        j as f32 / n as f32 * 2.0 - 1.0,
                        0.3,
                    )
                };
                tris.push(Triangle {
                    v0: p(i, j),
                    v1: p(i + 1, j),
                    v2: p(i + 1, j + 1),
                });
                tris.push(Triangle {
                    v0: p(i, j),
                    v1: p(i + 1, j + 1),
                    v2: p(i, j + 1),
                });
            }
        }
        tris
    }

    /// The bitonic network sorts every 0/1 vector (so, by the 0–1 principle,
    /// every vector: Knuth, TAOCP vol. 3, §5.3.4) and random ones with ties.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sort8_desc_sorts() {
        use std::arch::x86_64::{__m256i, _mm256_loadu_si256, _mm256_storeu_si256};
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let sort = |v: [u32; 8]| {
            let mut out = [0u32; 8];
            // SAFETY: AVX2 was detected; unaligned loads and stores of local arrays.
            unsafe {
                let s = sort8_desc(_mm256_loadu_si256(v.as_ptr().cast::<__m256i>()));
                _mm256_storeu_si256(out.as_mut_ptr().cast::<__m256i>(), s);
            }
            out
        };
        let mut rng = Rng(3);
        let vectors = (0..256u32)
            .map(|bits| std::array::from_fn(|i| bits >> i & 1))
            .chain((0..10_000).map(|k| {
                // Few distinct values every other vector: ties.
                let range = if k % 2 == 0 { 4.0 } else { 4e9 };
                std::array::from_fn(|_| (rng.next() * range) as u32)
            }));
        for v in vectors {
            let mut expected = v;
            expected.sort_unstable_by(|a, b| b.cmp(a));
            assert_eq!(sort(v), expected, "{v:?}");
        }
    }

    /// `Avx2::order` writes the same block (children and distances, bit for
    /// bit) and names the same nearest child as the scalar reference, on
    /// every node of a BVH against random rays.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_order_matches_scalar() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let (bvh, ..) = fixture();
        let mut rng = Rng(11);
        let (mut counts, mut entries) = ([0usize; 9], 0);
        for k in 0..500 {
            let o = rng.point() * 1.5;
            let Some(d) = (rng.point() - o).try_normalize() else {
                continue;
            };
            // Some rays start at t = 0 inside boxes: entry distance +0.
            let tmin = if k % 5 == 0 { 0.0 } else { rng.next() * 0.1 };
            let ray = Ray::new(o, d, tmin, f32::INFINITY);
            let r = Avx2::prepare(&NodeRay::new(&ray));
            let tmax = if k % 3 == 0 { 0.8 } else { f32::INFINITY };
            for node in &bvh.nodes {
                let mut a = [const { MaybeUninit::<Entry>::uninit() }; 8];
                let mut b = [const { MaybeUninit::<Entry>::uninit() }; 8];
                let (mask, nearest) = Avx2::order(node, &r, tmax, &mut a);
                let (mask_ref, nearest_ref) = order_scalar::<Avx2>(node, &r, tmax, &mut b);
                assert_eq!(mask, mask_ref);
                let n = mask.count_ones() as usize;
                counts[n] += 1;
                if n == 0 {
                    continue;
                }
                assert_eq!(nearest, nearest_ref);
                // SAFETY: both wrote all eight entries.
                let bits = |e: &MaybeUninit<Entry>| {
                    let e = unsafe { e.assume_init() };
                    (e.child, e.t.to_bits())
                };
                let (a, b): (Vec<_>, Vec<_>) = (
                    a[..n].iter().map(bits).collect(),
                    b[..n].iter().map(bits).collect(),
                );
                assert_eq!(a, b);
                // The nearest is the block's last entry, and every entry
                // is a child hit.
                assert_eq!(a[n - 1].0, nearest);
                assert!(
                    a.iter()
                        .all(|e| (0..8).any(|c| mask & (1 << c) != 0 && node.children[c] == e.0))
                );
                entries += n;
            }
        }
        // Every child count occurs.
        assert!(
            counts.iter().all(|&c| c > 0),
            "{counts:?}, {entries} entries"
        );
    }

    /// The wide BVH of [`triangles`], each slot's triangle from the input (the
    /// oracle's own copy), and the node tests this CPU can run.
    fn fixture() -> (WideBvh, Vec<SoaTriangle>, Vec<Isa>) {
        let tris = triangles();
        let (Accel::Wide(bvh), prims, _, _) =
            Accel::build(&tris, BuildPreset::Medium, BvhLayout::Cwbvh)
        else {
            panic!("the CWBVH layout builds a wide BVH");
        };
        let slots = prims
            .iter()
            .map(|&p| {
                let t = &tris[p as usize];
                SoaTriangle::new([t.v0, t.v1, t.v2])
            })
            .collect();
        (bvh, slots, Isa::supported())
    }

    /// Every node-test implementation gives bit-identical closest hits and
    /// any-hit answers (the image must not depend on the CPU's vector width),
    /// and the wide traversal agrees with a scan of all slots.
    #[test]
    fn node_tests_agree_bit_for_bit() {
        let (mut bvh, slots, isas) = fixture();
        // Leaves of 4 (a full packet) are among those traversed.
        assert!(bvh.leaves.packets.iter().any(|p| p.count == 4));
        let mut rng = Rng(7);
        let (mut hits, mut tested) = (0, 0);
        for k in 0..20_000 {
            let o = rng.point() * 1.5;
            // Every 4th ray through a grid vertex or edge: ties between the
            // triangles of the grid.
            let target = if k % 4 == 0 {
                let g = |x: f32| (x * 12.0).round() / 12.0;
                vec3a(g(rng.next() * 2.0 - 1.0), rng.next() * 2.0 - 1.0, 0.3)
            } else {
                rng.point()
            };
            let Some(d) = (target - o).try_normalize() else {
                continue;
            };
            let ray = Ray::new(o, d, 0.0, if k % 3 == 0 { 0.7 } else { f32::INFINITY });
            let sheared = ShearedRay::new(&ray);
            let test = |tmax: f32, slot: usize| sheared.intersect(&slots[slot], tmax);
            // The oracle: the smallest t over all slots, the first slot among equals.
            let mut scan = None;
            for s in 0..slots.len() {
                let t = test(ray.tmax, s);
                if t.is_finite() && scan.is_none_or(|(_, best)| t < best) {
                    scan = Some((s, t));
                }
            }
            let mut results = Vec::new();
            for &isa in &isas {
                bvh.isa = isa;
                let mut p = Scalar(&sheared, &slots);
                let closest = bvh.closest(&ray, &mut p);
                let any = bvh.any(&ray, &mut p);
                assert_eq!(
                    closest.map(|(_, t)| t.to_bits()),
                    scan.map(|(_, t)| t.to_bits()),
                    "ray {k}: {isa:?} closest t differs from the scan"
                );
                assert_eq!(
                    any,
                    closest.is_some(),
                    "ray {k}: {isa:?} any-hit differs from closest-hit"
                );
                results.push((closest.map(|(s, t)| (s, t.to_bits())), any));
            }
            assert!(
                results.windows(2).all(|w| w[0] == w[1]),
                "ray {k}: {results:?} differ between {isas:?}"
            );
            hits += usize::from(results[0].1);
            tested += 1;
        }
        // The test means something only if both outcomes occur often.
        assert!(
            hits > tested / 10 && hits < tested * 9 / 10,
            "{hits} hits of {tested}"
        );
    }

    /// Axis-parallel rays whose zero components are `+0.0` or `-0.0`: the near
    /// plane of each axis must follow the sign of the inverse direction the
    /// slab test multiplies by (`finite_ray`/obvhs give `1/(-0.0)` as
    /// `-2²³`), else the slab of a zero axis is inverted and the ray misses
    /// every box around its origin (e.g. a shadow ray toward a light straight
    /// overhead, `-(0, -1, 0)` = `(-0, 1, -0)`). Every ray here starts above
    /// the grid of quads at z = 0.3 and points straight down or up at it.
    #[test]
    fn signed_zero_directions_hit() {
        let (mut bvh, slots, isas) = fixture();
        let mut rng = Rng(11);
        for k in 0..400 {
            // Off the grid lines (no ties), within the grid.
            let (x, y) = (rng.next() * 1.8 - 0.9, rng.next() * 1.8 - 0.9);
            let (sx, sy) = (
                if k & 1 == 0 { 0.0 } else { -0.0 },
                if k & 2 == 0 { 0.0 } else { -0.0 },
            );
            let (z, dz) = if k & 4 == 0 { (1.7, -1.0) } else { (-1.7, 1.0) };
            let ray = Ray::new(vec3a(x, y, z), vec3a(sx, sy, dz), 0.0, f32::INFINITY);
            let sheared = ShearedRay::new(&ray);
            let scan = (0..slots.len())
                .map(|s| sheared.intersect(&slots[s], ray.tmax))
                .filter(|t| t.is_finite())
                .fold(f32::INFINITY, f32::min);
            // The grid is 1.4 (down) or 2.0 (up) in front of every ray; the
            // soup may be nearer.
            assert!(scan <= 2.01, "ray {k}: the scan found no hit ({scan})");
            for &isa in &isas {
                bvh.isa = isa;
                let mut p = Scalar(&sheared, &slots);
                let closest = bvh.closest(&ray, &mut p).map(|(_, t)| t.to_bits());
                assert_eq!(
                    closest,
                    Some(scan.to_bits()),
                    "ray {k} ({:?}): {isa:?} closest-hit",
                    ray.direction
                );
                assert!(bvh.any(&ray, &mut p), "ray {k}: {isa:?} any-hit");
            }
        }
    }
}
