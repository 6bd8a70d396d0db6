//! PLOC, "Parallel Locally-Ordered Clustering" (D. Meister and J. Bittner,
//! "Parallel Locally-Ordered Clustering for Bounding Volume Hierarchy
//! Construction", IEEE TVCG 24(3), 2018; the CPU variant of A. Pérard-Gayot,
//! <https://madmann91.github.io/2021/05/05/ploc-revisited.html>), with every
//! pass parallel. obvhs' `PlocBuilder` runs the same algorithm but merges and
//! compacts the clusters of each pass in one serial loop (~60 % of its time on
//! 10⁶ triangles, 2 threads); here that step is a chunked prefix scan.
//!
//! The output is the tree obvhs' `PlocBuilder::build` makes from the same boxes
//! with identity indices, node for node (the test `matches_obvhs_ploc` checks
//! it), in the 32-byte nodes of [`super::tree`] (a sibling pair per cache
//! line) that the reinsertion and the wide conversion read:
//! `2n − 1` nodes, the root at 0, the two children of an inner node adjacent at
//! `first_index` and `first_index + 1` after their parent (pairs allocated from
//! the end of the array down, in merge order), leaves of one primitive whose
//! `first_index` is the primitive's index, `primitive_indices` the identity.
//!
//! Determinism: every pass is a pure function of the previous pass's cluster
//! list (each cluster's nearest neighbour, then output positions from exact
//! integer prefix sums), and the Morton sort is rayon's deterministic pattern-
//! defeating quicksort, so the tree is the same for any thread count.
//!
//! Memory (2026-12-24): on this VM a page the process has not touched yet
//! costs ≈ 3.3 µs to fault in (`perf stat` on `render info` of the
//! 10⁶-triangle sphere: 85.7 k page faults, 0.28 s of system time), so every
//! fresh megabyte costs ≈ 0.85 ms of CPU, and the merges, which write the
//! 96 MB node array and the second 32 MB cluster buffer, take most of the
//! build's faults (the cluster buffers are gone since: "the node array as
//! scratch", below). The boxes are dropped once they are in the clusters, before
//! the second buffer is allocated, so that it takes their (already faulted)
//! memory: 85.7 k → 80.9 k faults (3 runs each, ±10). And, when asked, the
//! merges write the parent links (`Bvh2::parents`, obvhs' `compute_parents`
//! exactly, tested) as they write each pair, instead of the reinsertion
//! computing them from scratch: an 8 MB serial fill and a parallel pass over
//! the 96 MB of nodes (11–15 ms on the sphere, `reinsert.rs`) become two stores
//! per merge into lines the merge passes touch in Morton order.
//!
//! 2026-12-25: the nodes are 32 bytes ([`super::tree`]: the node array is
//! 64 MB instead of 96 MB for 10⁶ triangles, 80.9 k → 72.7 k page faults a
//! `render info` of the sphere), and the production build reads the boxes
//! from the triangles as it needs them ([`PaddedTriangles`]) instead of a
//! 32 MB array of padded boxes written first (the same bits; the tests that
//! compare with obvhs' builder pass it the stored boxes).
//!
//! 2026-12-25, the node array as scratch: until the merges fill it, the
//! node array's free slots hold what PLOC writes before them. Before a pass
//! over `count` clusters the pairs fill `[2 count − 1, 2n − 1)` (each merge
//! takes two slots and one cluster), so `[0, 2 count − 1)` is free: the
//! Morton codes (16 bytes each) go to slots `[n, n + ⌈n/2⌉)`, the leaves to
//! `[0, n)`, and the passes alternate between slots `[0, count)` and one
//! `spare` buffer of the first pass's survivors (`n − merges`, 0.61 n on the
//! sphere). A pass reading the spare writes its survivors to `[0, count −
//! merges)`, below its pairs since `merges + 1 ≤ count`; a pass reading the
//! node array writes them to the spare, its pairs starting at `2 count − 1 −
//! 2 merges ≥ count` unless all clusters pair up (the last pass; boxes in
//! equal pairs, tested), when the clusters are copied to the spare first.
//! One ≈ 20 MB buffer instead of the 16 MB Morton array and the two 32 MB
//! cluster buffers for 10⁶ triangles; the same records sorted by the same
//! sort, the same values, so the same tree (tests; `render rays` hit files
//! of the sphere and the bunny byte-identical). Measured on the sphere
//! (minor faults from `/proc/self/stat` around each step, deterministic to
//! ±5): PLOC 33,068 → 19,228 faults (codes 277 → 4,102: node-array pages
//! the merges faulted before; leaves 8,194 → 8,191; the filled `next`
//! 8,194 → 0; the merge passes 16,385 → 6,913), but the conversion after it
//! 1.3–3.1 k → 2.3–4.8 k (less freed memory for mimalloc to hand it again);
//! the whole `render info` (`/usr/bin/time`, 2 × 20 runs) median 73.7 k →
//! 61.6–62.7 k faults, maximum RSS 343 → 310 MB, system time (12 runs)
//! median 0.18 → 0.16 s, user 0.415 → 0.39 s. Time (old and new binaries
//! alternated 20 rounds, `nice -n 10`, load 1–2, best / median): PLOC
//! 85.4 / 100.0 → 77.5 / 87.2 ms (faster in 19 of 20 pairs, median paired
//! difference −10.7 ms); `build_seconds` 213.0 / 277.1 → 210.7 / 259.7 ms
//! (11 of 20, −5.3 ms), again 205.0 / 249.9 → 202.1 / 261.0 ms (11 of 20,
//! −2.1 ms), cold (each build after a process wrote and freed 1.2 GB, 10
//! rounds) 220.5 / 283.0 → 200.0 / 274.4 ms (6 of 10, −9.9 ms): the PLOC
//! gain, less the conversion's new faults, within the shared machine's noise.
//! The bunny (3 runs each): PLOC 2,670 → 1,658 faults, 7.8–9.6 → 6.8–7.6 ms;
//! the whole `render info` 8.2 k → 7.3 k faults.
//!
//! Huge pages (2026-12-25, later; tried, not kept): every PLOC buffer of
//! 4 MiB or more (the node array, the primitive indices, the parent links,
//! the Morton codes and both cluster buffers: ≈ 140 MB for 10⁶ triangles)
//! advised to transparent huge pages before first written
//! (`crate::bvh::advise_huge_pages`), as Embree 4.4 advises its build memory
//! (`strace` of `embree_rays.py run` on the sphere: `madvise(…,
//! MADV_HUGEPAGE)` on 43 blocks up to its 128 MB arena, after a failed
//! `MAP_HUGETLB`). On this VM a fresh 4 KiB page costs 2.0–2.9 µs however it
//! is touched (a C probe, 64 MB: touched, `MADV_POPULATE_WRITE`, after
//! another process freed 1.2 GB), a 2 MiB page 0.06–0.5 ms when the guest has
//! huge pages at hand (≈ 10× less per byte) but 3–5 ms when they must be
//! backed anew (≈ 2–4× more; the VM's `kdamond` hands idle memory back).
//! PLOC's page faults (`getrusage` around it, the sphere): 33.1 k → 1.9 k,
//! the whole `render info` 73.7 k → 42.5 k; PLOC back to back (blocks of 5,
//! load ≈ 3, best / median) 116.8 / 128.4 → 78.5 / 82.6 ms. But whole
//! builds (`tools/peers/build_vs_embree.py`, quiet host, the final code of
//! the day with and without the advice, best / median s): warm 0.176 /
//! 0.212 and 0.218 / 0.232 against 0.233 / 0.246 and 0.214 / 0.258, cold
//! 0.273 / 0.293 against 0.207 / 0.273 (with an earlier binary 0.343 / 0.381
//! against 0.229 / 0.296): ≈ 12 % faster warm, ≈ 30–40 % slower cold, where a
//! build in a fresh process after other work usually is. Not kept. Also
//! tried: advising the node array, timing the fault of one huge page 2 MiB
//! into it, and keeping small pages for everything if that took more than
//! the 1.3 ms the small pages of 2 MiB cost: the probe took 69–84 µs in every
//! state, including builds that then ran 0.39–0.53 s (cold) instead of
//! 0.23–0.24 s: the guest has a few huge pages at hand even when it must
//! have the rest backed anew, so one fault does not predict the others.
//!
//! Search (2026-12-25): with AVX (detected at run time, `bvh.rs`' `Isa`;
//! its AVX2 tier runs the same AVX search: only float lanes are needed) the
//! nearest-neighbour searches run eight clusters at a time in vector lanes
//! (`avx`), each lane the portable search's float operations on the same
//! operands in the same order, so the same costs bit for bit and the same
//! offsets (the test `search_tiers_agree` checks every tier this CPU runs
//! against the definition, on random boxes with ties, NaN, ±∞, −0 and
//! inverted boxes). Callgrind, `render info` of the 10⁶-triangle sphere,
//! Medium preset (distance 1 for 5 passes, then 6), `RAYON_NUM_THREADS=1`:
//! the distance-6 search 234.6 M → 17.4 M instructions, the distance-1 search
//! 93.1 M → 37.5 M (the portable tier, i.e. the former code, measured in the
//! same build with the detection switched off), `ploc::build` 1 029 M →
//! 748 M inclusive, the whole run 3 266 M → 2 990 M (−8.4 %). `perf record`
//! (1 thread, 3 runs each): the two searches 3.8–4.3 % of the run's samples →
//! 0.9–1.3 % (the distance-1 search, which streams the most clusters, took
//! more time than its instruction count says). Wall time, `build_seconds` of
//! `render info --json`, 2 threads, old and new binaries alternated 12 times on
//! the shared machine: best 188.4 → 181.2 ms, median 198.3 → 188.7 ms (new
//! faster in 9 of 12 pairs, median paired difference −10.8 ms); a second set
//! best 246.9 → 220.1 ms, median 274.4 → 290.8 ms (6 of 12, −3.7 ms); a
//! third best 202.7 → 189.8 ms, median 230.4 → 219.3 ms (10 of 12, −20.8 ms);
//! one build with the detection switched off, then on: best 202.6 →
//! 183.3 ms, median 226.1 → 211.5 ms (7 of 12, −10.2 ms). A gain of the order
//! that the samples predict (≈ 3 % of a thread's time, ≈ 10 ms), at the edge
//! of the noise of the shared machine. `render rays` hit files byte-identical (sphere
//! and bunny, random rays).

use std::{
    mem,
    sync::atomic::{AtomicU32, Ordering},
};

use super::tree::{Node, Tree};
use crate::bvh::{Isa, prefetch};
use bytemuck::{Pod, Zeroable};
use glam::{DVec3, Vec3A, Vec4};
use obvhs::{
    aabb::Aabb,
    bvh2::DEFAULT_MAX_STACK_DEPTH,
    ploc::{PlocSearchDistance, morton::morton_encode_u64_unorm},
    triangle::Triangle,
};
use rayon::{
    iter::{
        IndexedParallelIterator, IntoParallelIterator, IntoParallelRefMutIterator, ParallelIterator,
    },
    slice::ParallelSliceMut,
};

/// Clusters per parallel task in the search and merge passes: large enough that
/// the task overhead (~1 µs) is < 1 % of a chunk's work (~50 ns per cluster),
/// small enough for work stealing to balance 2–16 threads on 10⁵–10⁷ clusters.
/// (The result does not depend on it.)
const CHUNK: usize = 1 << 14;

/// A cluster of the current pass: the `Bvh2Node` it becomes in 32 bytes instead
/// of 48 (the passes stream ~3 n clusters through memory twice each), its box
/// in the x, y, z lanes and its primitive count and first index in the w lanes'
/// bits, so that the box reads as a `Vec3A` for free (a 3-float layout cost
/// the search ~25 % more instructions to assemble the vectors).
#[derive(Clone, Copy, Default, Pod, Zeroable)]
#[repr(C)]
struct Cluster {
    min: Vec4,
    max: Vec4,
}

impl Cluster {
    #[inline(always)]
    fn aabb(&self) -> Aabb {
        Aabb::new(Vec3A::from_vec4(self.min), Vec3A::from_vec4(self.max))
    }

    /// A leaf of one primitive.
    #[inline(always)]
    fn leaf(aabb: &Aabb, index: u32) -> Self {
        Self::with_words(aabb, 1, index)
    }

    /// The parent of `left` and `right`, its children at `first`, `first + 1`.
    #[inline(always)]
    fn parent(left: &Cluster, right: &Cluster, first: u32) -> Self {
        let height = left.height().max(right.height()).saturating_add(1);
        let aabb = left.aabb().union(&right.aabb());
        Self::with_words(&aabb, (height as u32) << HEIGHT_SHIFT, first)
    }

    #[inline(always)]
    fn with_words(aabb: &Aabb, count_word: u32, first_index: u32) -> Self {
        Cluster {
            min: aabb.min.extend(f32::from_bits(count_word)),
            max: aabb.max.extend(f32::from_bits(first_index)),
        }
    }

    /// The first of the two children of an inner node; `None` for a leaf.
    #[inline(always)]
    fn children(&self) -> Option<usize> {
        (self.min.w.to_bits() & PRIM_COUNT_MASK == 0).then_some(self.max.w.to_bits() as usize)
    }

    /// The edges on the longest path down to a leaf, saturated at 255.
    #[inline(always)]
    fn height(&self) -> u8 {
        (self.min.w.to_bits() >> HEIGHT_SHIFT) as u8
    }

    /// The node (the height dropped from the count word).
    #[inline(always)]
    fn node(&self) -> Node {
        Node::new(
            &self.aabb(),
            self.min.w.to_bits() & PRIM_COUNT_MASK,
            self.max.w.to_bits(),
        )
    }
}

/// The count word of a cluster carries its [`Cluster::height`] in its top
/// byte: a PLOC leaf holds one primitive and an inner node none, so the
/// primitive count needs only the low bits.
const HEIGHT_SHIFT: u32 = 24;
const PRIM_COUNT_MASK: u32 = (1 << HEIGHT_SHIFT) - 1;

/// A primitive's Morton code and index, laid out as obvhs' `Morton64` so that
/// the same sort on the same input yields the same order (ties included).
#[derive(Clone, Copy, Pod, Zeroable)]
#[repr(C)]
struct Morton {
    code: u64,
    index: u64,
}

/// The PLOC BVH2 of `aabbs` (primitive `i` has box `aabbs[i]`): distance-1
/// search for the first `threshold` passes, then `distance`, as obvhs'
/// `PlocBuilder::build(distance, aabbs, identity, SortPrecision::U64, threshold)`;
/// with `parents`, also its parent links (`Bvh2::parents`, for the
/// reinsertion; left empty otherwise, as obvhs' builder leaves them, so that
/// the leaf collapser of the presets without reinsertion does not maintain
/// them). The boxes are freed as soon as the clusters hold them.
pub(crate) fn build<B: Boxes + ?Sized>(
    aabbs: &B,
    distance: PlocSearchDistance,
    threshold: usize,
    parents: bool,
) -> Tree {
    match distance {
        PlocSearchDistance::Minimum => build_with::<1, B>(aabbs, threshold, parents),
        PlocSearchDistance::VeryLow => build_with::<2, B>(aabbs, threshold, parents),
        PlocSearchDistance::Low => build_with::<6, B>(aabbs, threshold, parents),
        PlocSearchDistance::Medium => build_with::<14, B>(aabbs, threshold, parents),
        PlocSearchDistance::High => build_with::<24, B>(aabbs, threshold, parents),
        PlocSearchDistance::VeryHigh => build_with::<32, B>(aabbs, threshold, parents),
    }
}

/// The primitives' boxes as PLOC reads them: all of them once for the
/// Morton codes, then once more in Morton order for the leaf clusters.
pub(crate) trait Boxes: Sync {
    fn len(&self) -> usize;
    fn get(&self, i: usize) -> Aabb;
    /// The union of all boxes (of `len() > 0` boxes).
    fn bounds(&self) -> Aabb {
        (0..self.len())
            .into_par_iter()
            .map(|i| self.get(i))
            .reduce(Aabb::empty, |a, b| a.union(&b))
    }
    /// Starts loading what [`Boxes::get`] of `i` reads.
    #[inline(always)]
    fn prefetch(&self, _i: usize) {}
}

/// How far ahead (in Morton order) the leaf clusters' gather prefetches.
const GATHER_AHEAD: usize = 16;

impl Boxes for [Aabb] {
    fn len(&self) -> usize {
        <[Aabb]>::len(self)
    }

    #[inline(always)]
    fn get(&self, i: usize) -> Aabb {
        self[i]
    }
}

/// `b` grown by `pad` on every side: how every primitive box is padded
/// (`build.rs`' `box_padding` says why).
#[inline(always)]
pub(crate) fn padded(b: &Aabb, pad: f32) -> Aabb {
    Aabb::new(b.min - pad, b.max + pad)
}

/// The boxes of `triangles`, each [`padded`] by `pad`, computed when read
/// rather than stored: for 10⁶ triangles a 32 MB array less to fault in,
/// write and read (the triangles, 48 MB, are in memory anyway). The same
/// bits as the stored boxes (`Triangle::aabb`, then [`padded`]).
pub(crate) struct PaddedTriangles<'a> {
    triangles: &'a [Triangle],
    pub(crate) pad: f32,
    /// The union of the padded boxes: [`Boxes::bounds`].
    bounds: Aabb,
}

impl<'a> PaddedTriangles<'a> {
    /// `triangles`, whose union (of their unpadded boxes) is `bounds`, padded
    /// by `pad`. The union of the padded boxes is `bounds` padded, bit for
    /// bit, for finite coordinates (`x − pad` rounds monotonically in `x`, so
    /// the least padded minimum is the padded least minimum; the same for the
    /// maxima): no pass over the triangles for it. (The pass it replaces took
    /// ≈ 1.2 ms on the 10⁶-triangle sphere, 2 threads.)
    pub(crate) fn new(triangles: &'a [Triangle], bounds: &Aabb, pad: f32) -> Self {
        PaddedTriangles {
            triangles,
            pad,
            bounds: padded(bounds, pad),
        }
    }
}

impl Boxes for PaddedTriangles<'_> {
    fn len(&self) -> usize {
        self.triangles.len()
    }

    #[inline(always)]
    fn prefetch(&self, i: usize) {
        // 48 bytes at a 16-byte alignment: one or two lines.
        if let Some(t) = self.triangles.get(i) {
            prefetch(&t.v0);
            prefetch(&t.v2);
        }
    }

    #[inline(always)]
    fn get(&self, i: usize) -> Aabb {
        padded(&self.triangles[i].aabb(), self.pad)
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }
}

fn build_with<const R: usize, B: Boxes + ?Sized>(
    aabbs: &B,
    threshold: usize,
    with_parents: bool,
) -> Tree {
    let n = aabbs.len();
    let mut bvh = Tree::zeroed(n);
    if n == 0 {
        return bvh;
    }
    bvh.primitive_indices = (0..n as u32).into_par_iter().collect();
    if n == 1 {
        // The root is the leaf (no Morton code, no pass).
        bvh.nodes_mut()[0] = Cluster::leaf(&aabbs.get(0), 0).node();
        if with_parents {
            bvh.parents = vec![0];
        }
        bvh.max_depth = max_depth(0, 0);
        return bvh;
    }

    // Until the merges fill it, the node array (`2n − 1` slots of 32 bytes,
    // filled from the end down) holds the Morton codes and then the clusters
    // (module doc, "Memory"): the leaves in slots `[0, n)`, the codes (16
    // bytes each) in slots `[n, n + ⌈n/2⌉)`.
    let (leaves, rest) = bvh.nodes_mut().split_at_mut(n);
    let leaves: &mut [Cluster] = bytemuck::cast_slice_mut(leaves);
    let mortons: &mut [Morton] =
        &mut bytemuck::cast_slice_mut::<Node, Morton>(&mut rest[..n.div_ceil(2)])[..n];

    // Morton codes of the box centres in the unit cube of the scene's box
    // (obvhs' mapping, in f64), sorted.
    let total = aabbs.bounds();
    let scale = 1.0 / total.diagonal().as_dvec3();
    let offset = -total.min.as_dvec3() * scale;
    mortons.par_iter_mut().enumerate().for_each(|(index, m)| {
        let centre: DVec3 = aabbs.get(index).center().as_dvec3() * scale + offset;
        *m = Morton {
            code: morton_encode_u64_unorm(centre),
            index: index as u64,
        };
    });
    // rayon's sort, as obvhs (the order of equal codes is its own: 10,184
    // pairs of them on the 10⁶-triangle sphere). `rdst`'s parallel radix
    // sort of the same 16-byte records was slower here: 70–109 ms against
    // 40–47 ms, 5 alternating builds on a loaded machine (2026-12-25).
    mortons.par_sort_unstable_by_key(|m| m.code);

    // In Morton order the primitives are read at random: each one's box
    // is requested `GATHER_AHEAD` records before it is needed. (PLOC on the
    // sphere, back-to-back builds, 3 blocks of 4 per binary, load ≈ 3,
    // best / median ms: 94.2 / 119.5 → 87.9 / 102.9, then 90.4 / 98.5 →
    // 78.8 / 95.5.)
    let mortons: &[Morton] = mortons;
    leaves.par_iter_mut().enumerate().for_each(|(i, leaf)| {
        if let Some(ahead) = mortons.get(i + GATHER_AHEAD) {
            aabbs.prefetch(ahead.index as usize);
        }
        let m = mortons[i];
        *leaf = Cluster::leaf(&aabbs.get(m.index as usize), m.index as u32);
    });
    let mut best = vec![0i8; n];
    // Written by the merges (each node's parent link when the parent is
    // written), the reinsertion's `init_parents_if_uninit` then has nothing to
    // do.
    let parents: Vec<AtomicU32> = if with_parents {
        (0..bvh.nodes().len())
            .into_par_iter()
            .map(|_| AtomicU32::new(0))
            .collect()
    } else {
        Vec::new()
    };

    // The passes alternate between two cluster lists: the node array's free
    // slots `[0, count)` and `spare`, sized when the first pass has counted
    // its survivors (module doc, "Memory").
    let mut spare: Vec<Cluster> = Vec::new();
    let mut in_nodes = true;
    let mut count = n;
    // The pairs of children are allocated from the end down: the next pair
    // goes to `insert − 2`, `insert − 1`; the slots below `insert` are free
    // (`insert = 2 count − 1`).
    let mut insert = bvh.nodes().len();
    let mut depth = 0;
    let isa = Isa::detect();
    while count > 1 {
        let clusters: &[Cluster] = if in_nodes {
            bytemuck::cast_slice(&bvh.nodes()[..count])
        } else {
            &spare[..count]
        };
        if R == 1 || depth < threshold {
            search_1(clusters, &mut best[..count], isa);
        } else {
            search::<R>(clusters, &mut best[..count], isa);
        }
        let mut chunks = tally(&best[..count]);
        let mut merges: usize = chunks.iter().map(|c| c.1).sum();
        if merges == 0 {
            // No mutual pair: only possible with NaN costs (non-finite boxes),
            // whose clusters pick no neighbour. Pair the clusters in order so
            // that the build still terminates with every primitive in the tree.
            for (i, b) in best[..count].iter_mut().enumerate() {
                *b = if i % 2 == 0 && i + 1 < count { 1 } else { -1 };
            }
            chunks = tally(&best[..count]);
            merges = chunks.iter().map(|c| c.1).sum();
        }
        let survivors = count - merges;
        let base = insert - 2 * merges;
        if in_nodes && count > base {
            // The pass's pairs would overwrite its clusters (`2 merges + 1 >
            // count`: all of them pair up): move the clusters out first.
            if spare.len() < count {
                spare = bytemuck::zeroed_vec(count);
            }
            spare[..count].copy_from_slice(bytemuck::cast_slice(&bvh.nodes()[..count]));
            in_nodes = false;
        }
        let (low, pairs) = bvh.nodes_mut()[..insert].split_at_mut(base);
        if in_nodes {
            if spare.len() < survivors {
                spare = bytemuck::zeroed_vec(survivors);
            }
            let clusters: &[Cluster] = bytemuck::cast_slice(&low[..count]);
            let next = &mut spare[..survivors];
            merge(
                clusters,
                &best[..count],
                &chunks,
                next,
                pairs,
                base,
                &parents,
            );
        } else {
            // `count − merges ≤ base`: `merges + 1 ≤ count`.
            let next: &mut [Cluster] = bytemuck::cast_slice_mut(&mut low[..survivors]);
            merge(
                &spare[..count],
                &best[..count],
                &chunks,
                next,
                pairs,
                base,
                &parents,
            );
        }
        in_nodes = !in_nodes;
        insert = base;
        count = survivors;
        depth += 1;
    }
    debug_assert_eq!(insert, 1);
    let root: Cluster = if in_nodes {
        bytemuck::cast(bvh.nodes()[0])
    } else {
        spare[0]
    };
    drop(spare);
    bvh.nodes_mut()[0] = root.node();
    if with_parents {
        bvh.parents = parents.into_iter().map(AtomicU32::into_inner).collect();
    }
    bvh.max_depth = max_depth(root.height(), depth);
    bvh
}

/// `Bvh2::max_depth` ("the maximum depth of the tree", the size of obvhs'
/// traversal stacks) of a tree of `height` edges built in `passes` merge
/// passes, at least obvhs' default as obvhs' builders set it. obvhs' PLOC
/// takes `passes + 1`, an upper bound (a pass deepens the tree by at most one
/// level); the height is the exact depth, and the bound only if the height
/// saturated. It matters for the reinsertion that follows: its search stack
/// holds `2 · max_depth` entries, on the thread's stack up to 192 and in a
/// fresh zero-filled `Vec` beyond. The 10⁶-triangle sphere takes 99 passes
/// for a tree of height 54: with `passes + 1` each of the reinsertion's
/// ≈ 248 k searches allocated and zeroed 1.6 KB (callgrind, 1 thread: 124 M
/// instructions in the system allocator's malloc and free; with mimalloc,
/// `find_reinsertion` fell from 666 to 615 M instructions).
fn max_depth(height: u8, passes: usize) -> usize {
    let depth = if height == u8::MAX {
        passes + 1
    } else {
        height as usize + 1
    };
    DEFAULT_MAX_STACK_DEPTH.max(depth)
}

/// The half area of the union of clusters `lo < hi`, always computed in that
/// order so that both clusters (and any chunking) see the same bits.
#[inline(always)]
fn cost(clusters: &[Cluster], lo: usize, hi: usize) -> f32 {
    clusters[lo].aabb().union(&clusters[hi].aabb()).half_area()
}

/// Each cluster's nearest neighbour within `R` positions by the half area of
/// their union (PLOC's "nearest neighbour search", Meister & Bittner §4.2), as
/// an offset. Ties go to the later candidate in index order (obvhs' `<=`).
/// The same offsets on every tier ([`search_portable`], [`avx::search`]):
/// the same float operations on the same operands in the same order, and the
/// same comparisons in the same order.
fn search<const R: usize>(clusters: &[Cluster], best: &mut [i8], isa: Isa) {
    best.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(chunk, best)| match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx` and `Isa::Avx2` are only detected on CPUs
            // with AVX (`Isa::detect`, `Isa::supported`).
            Isa::Avx | Isa::Avx2 => unsafe { avx::search::<R>(clusters, chunk * CHUNK, best) },
            Isa::Portable => search_portable::<R>(clusters, chunk * CHUNK, best),
        });
}

/// [`search`] of the chunk of clusters from `start` (one offset per entry of
/// `best`), one pair at a time.
///
/// Within the chunk, the cost of `(j, i)` for `j < i` was computed when `j`
/// looked forward; it is kept in an `R × R` ring (obvhs' `SearchCache`, after
/// Pérard-Gayot), so each pair is evaluated once except across chunk starts.
#[inline(never)]
fn search_portable<const R: usize>(clusters: &[Cluster], start: usize, best: &mut [i8]) {
    let count = clusters.len();
    // ring[j % R][i % R] = cost(j, i) for j < i ≤ j + R, j ≥ start.
    let mut ring = [[0.0f32; R]; R];
    for (local, best) in best.iter_mut().enumerate() {
        let i = start + local;
        let (mut best_j, mut best_cost) = (i, f32::INFINITY);
        for j in i.saturating_sub(R)..i {
            let c = if j >= start {
                ring[j % R][i % R]
            } else {
                cost(clusters, j, i)
            };
            if c <= best_cost {
                (best_j, best_cost) = (j, c);
            }
        }
        for j in i + 1..(i + R + 1).min(count) {
            let c = cost(clusters, i, j);
            ring[i % R][j % R] = c;
            if c <= best_cost {
                (best_j, best_cost) = (j, c);
            }
        }
        *best = (best_j as isize - i as isize) as i8;
    }
}

/// `search` in AVX lanes, eight clusters at a time, by tiles of `TILE`
/// clusters: (1) the boxes of the tile and of `R` clusters either side, in
/// six rows (structure of arrays: min x, y, z, max x, y, z; eight boxes per
/// 8 × 8 transpose); (2) the `R` forward costs `cost(p, p + k)` of every
/// position, one row per distance `k`, eight positions per instruction, each
/// lane the portable path's operations (union by `minps`/`maxps` with the
/// lower position first, as glam's `Vec3A::min`/`max`, so that a NaN
/// coordinate resolves the same way; then `(dx + dy)·dz + dx·dy`, obvhs'
/// `Aabb::half_area`, no FMA), so the same bits; the pairs that do not exist (a
/// position before 0 or past the end) NaN, which no comparison takes, as the
/// portable path skips them; (3) each cluster's selection over its `2R`
/// candidates in index order, the backward costs `cost(i − k, i)` read from
/// row `k` at `i − k`, by a compare (`<=`, ordered: false on NaN) and two
/// blends per candidate, as the portable path's `if c <= best_cost`.
///
/// Measured (2026-12-25, callgrind, the sphere's Medium build, 1 thread):
/// 17.4 M instructions for the distance-6 passes, ≈ 31 per cluster of the
/// 0.56 M they see (by the assembly: ≈ 4.5 for the transpose, ≈ 11 for the
/// six costs, ≈ 8 for the twelve candidates, the rest per tile), and 37.5 M
/// for the distance-1 passes; the portable search 234.6 M and 93.1 M.
/// A first version that computed each distance's row in its own loop
/// (reloading the boxes at `q`) took 22.6 M for distance 6; one whose
/// selection loop over `1..=R` was left rolled by LLVM, with bounds checks,
/// 32.0 M.
#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    use super::Cluster;

    /// Clusters per tile: the rows (6 × 328 and `R` × 296 floats, on the
    /// stack: 15 KB for `R = 6`, 46 KB for `R = 32`) stay in L1 or L2; the
    /// `R` clusters either side are transposed again by the next tile (≈ 5 %
    /// more for `R = 6`).
    pub(super) const TILE: usize = 256;
    /// The largest search distance (obvhs' `VeryHigh`).
    const MAX_R: usize = 32;
    /// The box rows: positions `a − R` to `a + TILE + R + 8`, rounded up.
    const SOA: usize = TILE + 2 * MAX_R + 8;
    /// The cost rows: positions `a − R` to `a + TILE + 8`, rounded up.
    const FWD: usize = TILE + MAX_R + 8;

    #[inline(always)]
    fn load(row: &[f32], q: usize) -> __m256 {
        let lanes: [f32; 8] = row[q..q + 8].try_into().expect("8 lanes");
        bytemuck::cast(lanes)
    }

    #[inline(always)]
    fn store(row: &mut [f32], q: usize, v: __m256) {
        row[q..q + 8].copy_from_slice(&bytemuck::cast::<__m256, [f32; 8]>(v));
    }

    /// [`super::search_portable`]'s offsets for the chunk of clusters from
    /// `start`, in AVX lanes (see the module doc).
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[target_feature(enable = "avx")]
    #[inline(never)]
    pub(super) fn search<const R: usize>(clusters: &[Cluster], start: usize, best: &mut [i8]) {
        const { assert!(R >= 1 && R <= MAX_R) };
        let count = clusters.len();
        let mut soa = [[0.0f32; SOA]; 6];
        let mut fwd = [[0.0f32; FWD]; R];
        for (tile, best) in best.chunks_mut(TILE).enumerate() {
            // Row index q is position a + q − R.
            let a = start + tile * TILE;
            let len = best.len();
            // The costs read: positions up to a + len (rounded up to 8) + R.
            let nq = (len.next_multiple_of(8) + R).next_multiple_of(8);
            boxes::<R>(clusters, a, nq + R, &mut soa);
            costs(&soa, nq, &mut fwd);
            for (k, row) in (1..=R).zip(fwd.iter_mut()) {
                // cost(p, p + k) exists for 0 ≤ p and p + k < count, i.e.
                // R − a ≤ q < count + R − a − k.
                let lo = R.saturating_sub(a).min(nq);
                row[..lo].fill(f32::NAN);
                let hi = (count + R).saturating_sub(a + k).min(nq);
                row[hi..nq].fill(f32::NAN);
            }
            select::<R>(&fwd, best);
        }
    }

    /// Rows 0–5 of `soa` from position `a − R`, for `n` positions rounded up
    /// to 8; zeros for positions outside the clusters (their costs are
    /// replaced by NaN).
    #[target_feature(enable = "avx")]
    #[inline]
    fn boxes<const R: usize>(clusters: &[Cluster], a: usize, n: usize, soa: &mut [[f32; SOA]; 6]) {
        for q in (0..n).step_by(8) {
            let first = (a + q).wrapping_sub(R);
            if a + q >= R && first + 8 <= clusters.len() {
                let block: [Cluster; 8] =
                    clusters[first..first + 8].try_into().expect("8 clusters");
                // One cluster per register: min x, y, z, w, max x, y, z, w.
                let r: [__m256; 8] = bytemuck::cast(block);
                // The 8 × 8 transpose (w rows skipped).
                let t0 = _mm256_unpacklo_ps(r[0], r[1]);
                let t1 = _mm256_unpackhi_ps(r[0], r[1]);
                let t2 = _mm256_unpacklo_ps(r[2], r[3]);
                let t3 = _mm256_unpackhi_ps(r[2], r[3]);
                let t4 = _mm256_unpacklo_ps(r[4], r[5]);
                let t5 = _mm256_unpackhi_ps(r[4], r[5]);
                let t6 = _mm256_unpacklo_ps(r[6], r[7]);
                let t7 = _mm256_unpackhi_ps(r[6], r[7]);
                // Element 0 (4 in the upper half) of clusters 0–3 and 4–7.
                let s0 = _mm256_shuffle_ps::<0x44>(t0, t2);
                let s4 = _mm256_shuffle_ps::<0x44>(t4, t6);
                let s1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
                let s5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
                let s2 = _mm256_shuffle_ps::<0x44>(t1, t3);
                let s6 = _mm256_shuffle_ps::<0x44>(t5, t7);
                store(&mut soa[0], q, _mm256_permute2f128_ps::<0x20>(s0, s4));
                store(&mut soa[3], q, _mm256_permute2f128_ps::<0x31>(s0, s4));
                store(&mut soa[1], q, _mm256_permute2f128_ps::<0x20>(s1, s5));
                store(&mut soa[4], q, _mm256_permute2f128_ps::<0x31>(s1, s5));
                store(&mut soa[2], q, _mm256_permute2f128_ps::<0x20>(s2, s6));
                store(&mut soa[5], q, _mm256_permute2f128_ps::<0x31>(s2, s6));
            } else {
                for l in q..q + 8 {
                    let p = (a + l).wrapping_sub(R);
                    let (min, max) = match clusters.get(p) {
                        Some(c) if a + l >= R => (c.min.to_array(), c.max.to_array()),
                        _ => ([0.0; 4], [0.0; 4]),
                    };
                    for (row, &v) in soa.iter_mut().zip(min[..3].iter().chain(&max[..3])) {
                        row[l] = v;
                    }
                }
            }
        }
    }

    /// `fwd[k − 1][q]` = the half area of the union of the boxes at row
    /// positions `q` and `q + k`, for `q < n` (a multiple of 8) and `k` from 1
    /// to `R`: [`super::cost`] lane for lane. The boxes at `q` stay in
    /// registers for the `R` distances.
    #[target_feature(enable = "avx")]
    #[inline]
    fn costs<const R: usize>(soa: &[[f32; SOA]; 6], n: usize, fwd: &mut [[f32; FWD]; R]) {
        assert!(n <= FWD && n + R + 8 <= SOA);
        for block in 0..n / 8 {
            let q = 8 * block;
            let lo: [__m256; 6] = std::array::from_fn(|row| load(&soa[row], q));
            for (k, out) in fwd.iter_mut().enumerate() {
                let hi = |row: usize| load(&soa[row], q + k + 1);
                let dx = _mm256_sub_ps(_mm256_max_ps(lo[3], hi(3)), _mm256_min_ps(lo[0], hi(0)));
                let dy = _mm256_sub_ps(_mm256_max_ps(lo[4], hi(4)), _mm256_min_ps(lo[1], hi(1)));
                let dz = _mm256_sub_ps(_mm256_max_ps(lo[5], hi(5)), _mm256_min_ps(lo[2], hi(2)));
                let half_area = _mm256_add_ps(
                    _mm256_mul_ps(_mm256_add_ps(dx, dy), dz),
                    _mm256_mul_ps(dx, dy),
                );
                store(out, q, half_area);
            }
        }
    }

    /// Each cluster's offset from the cost rows (see the module doc).
    #[target_feature(enable = "avx")]
    #[inline]
    fn select<const R: usize>(fwd: &[[f32; FWD]; R], best: &mut [i8]) {
        for (block, out) in best.chunks_mut(8).enumerate() {
            let t = 8 * block;
            let mut best_cost = _mm256_set1_ps(f32::INFINITY);
            let mut best_offset = _mm256_setzero_ps();
            let mut consider = |c: __m256, offset: f32| {
                let take = _mm256_cmp_ps::<_CMP_LE_OQ>(c, best_cost);
                best_cost = _mm256_blendv_ps(best_cost, c, take);
                best_offset = _mm256_blendv_ps(best_offset, _mm256_set1_ps(offset), take);
            };
            assert!(t + R + 8 <= FWD);
            // Distance k + 1: backward from row position t + R − (k + 1),
            // forward from t + R.
            for k in (0..R).rev() {
                consider(load(&fwd[k], t + R - 1 - k), -((k + 1) as f32));
            }
            for (k, row) in fwd.iter().enumerate() {
                consider(load(row, t + R), (k + 1) as f32);
            }
            let offsets: [i32; 8] = bytemuck::cast(_mm256_cvttps_epi32(best_offset));
            for (o, &offset) in out.iter_mut().zip(&offsets) {
                *o = offset as i8;
            }
        }
    }
}

/// [`search`] for `R = 1`, each pair's cost computed once and carried to the
/// next cluster (as obvhs' distance-1 path): the first passes, which see most
/// of the clusters, spend ~4× fewer instructions per cluster. Same result, NaN
/// costs included: the same comparisons in the same order. With AVX, the
/// kernel of [`search`] for `R = 1` (the same candidates in the same order):
/// 93.1 M → 37.5 M instructions on the sphere (2026-12-25, module doc).
fn search_1(clusters: &[Cluster], best: &mut [i8], isa: Isa) {
    best.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(chunk, best)| match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx` and `Isa::Avx2` are only detected on CPUs
            // with AVX (`Isa::detect`, `Isa::supported`).
            Isa::Avx | Isa::Avx2 => unsafe { avx::search::<1>(clusters, chunk * CHUNK, best) },
            Isa::Portable => search_1_portable(clusters, chunk * CHUNK, best),
        });
}

/// [`search_1`] of the chunk of clusters from `start`, one pair at a time.
#[inline(never)]
fn search_1_portable(clusters: &[Cluster], start: usize, best: &mut [i8]) {
    let count = clusters.len();
    let mut back = if start > 0 {
        cost(clusters, start - 1, start)
    } else {
        f32::NAN
    };
    for (local, best) in best.iter_mut().enumerate() {
        let i = start + local;
        let (mut offset, mut best_cost) = (0i8, f32::INFINITY);
        if i > 0 && back <= best_cost {
            (offset, best_cost) = (-1, back);
        }
        if i + 1 < count {
            let front = cost(clusters, i, i + 1);
            if front <= best_cost {
                offset = 1;
            }
            back = front;
        }
        *best = offset;
    }
}

/// Whether cluster `i` is emitted into the next pass (kept, or as the parent of
/// a mutual pair, emitted at the pair's later position as obvhs does), and
/// whether it merges.
#[inline(always)]
fn fate(best: &[i8], i: usize) -> (bool, bool) {
    let j = (i as isize + best[i] as isize) as usize;
    // A cluster that found no neighbour (offset 0: NaN costs) is kept.
    let mutual = j != i && (j as isize + best[j] as isize) as usize == i;
    (!mutual || j < i, mutual && j < i)
}

/// Each chunk's (survivors, merges) of the pass ([`fate`] of its clusters),
/// in chunk order.
fn tally(best: &[i8]) -> Vec<(usize, usize)> {
    let count = best.len();
    (0..count.div_ceil(CHUNK))
        .into_par_iter()
        .map(|chunk| {
            let (mut survivors, mut merges) = (0, 0);
            for i in chunk * CHUNK..((chunk + 1) * CHUNK).min(count) {
                let (emitted, merged) = fate(best, i);
                survivors += emitted as usize;
                merges += merged as usize;
            }
            (survivors, merges)
        })
        .collect()
}

/// Merges the mutual nearest neighbours (Meister & Bittner §4.3) and compacts
/// the survivors into `next` in order. Chunked and parallel: each chunk's
/// survivors and merges are counted first ([`tally`], `counts`), an exclusive
/// scan over the chunks gives each its output ranges, then each chunk writes
/// its own disjoint slices of `next` and of `pairs`, the nodes from `base` up
/// that the pass's pairs fill (its pairs below the pairs of earlier chunks:
/// the `k`-th merge of the pass takes nodes `top − 2k − 2`, `top − 2k − 1`,
/// `top = base + pairs.len()`, the order of obvhs' serial loop).
fn merge(
    clusters: &[Cluster],
    best: &[i8],
    counts: &[(usize, usize)],
    next: &mut [Cluster],
    pairs: &mut [Node],
    base: usize,
    parents: &[AtomicU32],
) {
    let count = clusters.len();
    debug_assert_eq!(counts.iter().map(|c| c.0).sum::<usize>(), next.len());
    debug_assert_eq!(counts.iter().map(|c| 2 * c.1).sum::<usize>(), pairs.len());

    // Split the outputs into the chunks' disjoint ranges.
    let mut next_rest = next;
    let mut pairs_rest = pairs;
    let mut tasks = Vec::with_capacity(counts.len());
    let mut pair_end = base + pairs_rest.len();
    for (chunk, &(s, m)) in counts.iter().enumerate() {
        let (out, rest) = mem::take(&mut next_rest).split_at_mut(s);
        next_rest = rest;
        let len = pairs_rest.len();
        let (rest, pairs) = mem::take(&mut pairs_rest).split_at_mut(len - 2 * m);
        pairs_rest = rest;
        tasks.push((chunk, out, pairs, pair_end));
        pair_end -= 2 * m;
    }
    tasks
        .into_par_iter()
        .for_each(|(chunk, out, pairs, pair_end)| {
            let (mut o, mut p) = (0, pairs.len());
            for i in chunk * CHUNK..((chunk + 1) * CHUNK).min(count) {
                let (emitted, merged) = fate(best, i);
                if merged {
                    let j = (i as isize + best[i] as isize) as usize;
                    // As obvhs: the later cluster is the first child.
                    let (left, right) = (clusters[i], clusters[j]);
                    p -= 2;
                    pairs[p] = left.node();
                    pairs[p + 1] = right.node();
                    let first = pair_end - pairs.len() + p;
                    for (id, child) in [(first, &left), (first + 1, &right)] {
                        if !parents.is_empty()
                            && let Some(c) = child.children()
                        {
                            parents[c].store(id as u32, Ordering::Relaxed);
                            parents[c + 1].store(id as u32, Ordering::Relaxed);
                        }
                    }
                    out[o] = Cluster::parent(&left, &right, first as u32);
                    o += 1;
                } else if emitted {
                    out[o] = clusters[i];
                    o += 1;
                }
            }
            debug_assert!(o == out.len() && p == 0);
        });
}

#[cfg(test)]
pub(super) mod tests {
    use obvhs::ploc::{PlocBuilder, SortPrecision};
    use rayon::iter::{IntoParallelRefIterator, ParallelIterator};

    use obvhs::bvh2::{Bvh2, node::Bvh2Node};

    use super::*;
    use crate::build::tests::mesh;

    /// The levels of `bvh`'s tree (1 for a root leaf), by traversal.
    fn levels(bvh: &Bvh2) -> usize {
        let mut stack = vec![(0usize, 1usize)];
        let mut deepest = 0;
        while let Some((id, level)) = stack.pop() {
            deepest = deepest.max(level);
            let node = &bvh.nodes[id];
            if !node.is_leaf() {
                let first = node.first_index as usize;
                stack.extend([(first, level + 1), (first + 1, level + 1)]);
            }
        }
        deepest
    }

    /// [`max_depth`]: obvhs' default below it, the exact depth above, the pass
    /// count when the height saturated.
    #[test]
    fn max_depth_is_the_tree_depth() {
        assert_eq!(max_depth(3, 500), DEFAULT_MAX_STACK_DEPTH);
        assert_eq!(max_depth(120, 500), 121);
        assert_eq!(max_depth(u8::MAX, 500), 501);
    }

    /// A node's bits, for exact comparison (`Bvh2Node` has no `PartialEq`).
    pub(crate) fn bits(n: &Bvh2Node) -> [u32; 8] {
        let (a, b) = (n.aabb().min, n.aabb().max);
        [
            a.x.to_bits(),
            a.y.to_bits(),
            a.z.to_bits(),
            b.x.to_bits(),
            b.y.to_bits(),
            b.z.to_bits(),
            n.prim_count,
            n.first_index,
        ]
    }

    fn boxes(n: usize, soup: usize) -> Vec<Aabb> {
        mesh(n, soup).par_iter().map(|t| t.aabb()).collect()
    }

    /// The tree is obvhs' `PlocBuilder`'s, node for node (so its SAH is
    /// obvhs' exactly: no tolerance needed, and a future change that orders
    /// Morton ties differently must replace this by an SAH comparison), for each search
    /// distance and threshold the presets use, on meshes that take several
    /// chunks (180 k, 220 k boxes: the parallel paths of both builders) and on
    /// the degenerate sizes 1–4, and on boxes in equal pairs along a line, all
    /// of which pair up in the first pass (the clusters then leave the node
    /// array before the pairs are written: `build_with`).
    #[test]
    fn matches_obvhs_ploc() {
        let paired: Vec<Aabb> = (0..80_000)
            .map(|i| {
                let min = Vec3A::new((i / 2) as f32 * 4.0, (i / 2 % 7) as f32, 0.0);
                Aabb::new(min, min + Vec3A::ONE)
            })
            .collect();
        for aabbs in [
            boxes(300, 0),
            boxes(300, 40_000),
            boxes(1, 1),
            boxes(0, 1),
            boxes(0, 2),
            boxes(0, 3),
            boxes(0, 4),
            paired,
        ] {
            for (distance, threshold) in [
                (PlocSearchDistance::Minimum, 0),
                (PlocSearchDistance::Low, 2),
                (PlocSearchDistance::Low, 5),
                (PlocSearchDistance::Medium, 3),
            ] {
                let ours = build(&aabbs[..], distance, threshold, true).to_obvhs();
                let indices = (0..aabbs.len() as u32).collect();
                let theirs = PlocBuilder::with_capacity(aabbs.len()).build(
                    distance,
                    &aabbs,
                    indices,
                    SortPrecision::U64,
                    threshold,
                );
                let what = format!("{} boxes, {distance:?}, threshold {threshold}", aabbs.len());
                assert_eq!(ours.nodes.len(), theirs.nodes.len(), "{what}");
                for (k, (a, b)) in ours.nodes.iter().zip(&theirs.nodes).enumerate() {
                    assert_eq!(bits(a), bits(b), "{what}: node {k}");
                }
                assert_eq!(ours.primitive_indices, theirs.primitive_indices, "{what}");
                // The parent links are obvhs' own, computed from the nodes.
                let mut parents = Vec::new();
                Bvh2::compute_parents(&theirs.nodes, &mut parents);
                assert_eq!(ours.parents, parents, "{what}");
                // obvhs' bound (passes + 1) or the exact depth, both at least
                // its default.
                assert!(ours.max_depth <= theirs.max_depth, "{what}");
                assert_eq!(
                    ours.max_depth,
                    DEFAULT_MAX_STACK_DEPTH.max(levels(&ours)),
                    "{what}"
                );
            }
        }
        assert!(
            build(&[][..], PlocSearchDistance::Low, 5, true)
                .nodes()
                .is_empty()
        );
    }

    /// A valid tree on its own terms (not by comparison): `2n − 1` nodes, each
    /// reached exactly once from the root, children after their parent, every
    /// primitive in exactly one leaf whose box is the primitive's, and each inner
    /// box exactly the union of its children's (so it contains them).
    #[test]
    fn valid_tree() {
        for (aabbs, distance, threshold) in [
            (boxes(300, 40_000), PlocSearchDistance::Low, 5),
            (boxes(40, 500), PlocSearchDistance::Medium, 3),
            (boxes(0, 2), PlocSearchDistance::Minimum, 0),
        ] {
            let bvh = build(&aabbs[..], distance, threshold, false).to_obvhs();
            let n = aabbs.len();
            assert_eq!(bvh.nodes.len(), 2 * n - 1);
            assert!(bvh.primitive_indices.iter().copied().eq(0..n as u32));
            let (mut node_seen, mut prim_seen) = (vec![false; bvh.nodes.len()], vec![false; n]);
            let mut stack = vec![0usize];
            while let Some(id) = stack.pop() {
                assert!(
                    !std::mem::replace(&mut node_seen[id], true),
                    "node {id} twice"
                );
                let node = &bvh.nodes[id];
                if node.is_leaf() {
                    assert_eq!(node.prim_count, 1);
                    let p = node.first_index as usize;
                    assert!(
                        !std::mem::replace(&mut prim_seen[p], true),
                        "primitive {p} twice"
                    );
                    assert_eq!(bits(node)[..6], bits(&Bvh2Node::new(aabbs[p], 1, 0))[..6]);
                    continue;
                }
                let l = node.first_index as usize;
                assert!(l > id && l + 1 < bvh.nodes.len());
                let union = bvh.nodes[l].aabb().union(bvh.nodes[l + 1].aabb());
                assert_eq!(bits(node)[..6], bits(&Bvh2Node::new(union, 0, 0))[..6]);
                stack.extend([l, l + 1]);
            }
            assert!(node_seen.iter().all(|&s| s), "unreachable nodes");
            assert!(prim_seen.iter().all(|&s| s), "primitives missing");
        }
    }

    /// Every search tier this CPU runs gives the offsets of the definition
    /// (each candidate within `R` in index order, `<=`), on random boxes whose
    /// coordinates come from a few values (equal costs: ties), with NaN, ±∞,
    /// −0 and inverted boxes mixed in, on sizes around the tile, the chunk and
    /// the vector width, for every search distance of the presets.
    #[test]
    fn search_tiers_agree() {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 33) as u32
        };
        let values = [
            0.0,
            -0.0,
            1.0,
            2.0,
            0.5,
            3.0,
            -1.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        let coordinate = |r: u32, special: bool| {
            if special && r.is_multiple_of(16) {
                values[(r / 16) as usize % values.len()]
            } else if r.is_multiple_of(3) {
                values[(r / 3) as usize % 6]
            } else {
                (r % 1000) as f32 / 64.0
            }
        };
        fn check<const R: usize>(clusters: &[Cluster]) {
            let n = clusters.len();
            let expected: Vec<i8> = (0..n)
                .map(|i| {
                    let (mut best_j, mut best_cost) = (i, f32::INFINITY);
                    for j in i.saturating_sub(R)..(i + R + 1).min(n) {
                        let c = match j.cmp(&i) {
                            std::cmp::Ordering::Less => cost(clusters, j, i),
                            std::cmp::Ordering::Equal => continue,
                            std::cmp::Ordering::Greater => cost(clusters, i, j),
                        };
                        if c <= best_cost {
                            (best_j, best_cost) = (j, c);
                        }
                    }
                    (best_j as isize - i as isize) as i8
                })
                .collect();
            for isa in Isa::supported() {
                let mut best = vec![99i8; n];
                search::<R>(clusters, &mut best, isa);
                assert!(best == expected, "{isa:?}, R = {R}, {n} clusters");
                if R == 1 {
                    best.fill(99);
                    search_1(clusters, &mut best, isa);
                    assert!(best == expected, "{isa:?}, search_1, {n} clusters");
                }
            }
        }
        #[cfg(target_arch = "x86_64")]
        let tile = avx::TILE;
        #[cfg(not(target_arch = "x86_64"))]
        let tile = 256;
        for (n, special) in [
            (1, true),
            (2, true),
            (3, false),
            (7, true),
            (8, false),
            (9, true),
            (17, true),
            (40, false),
            (tile - 1, true),
            (tile + 5, true),
            (3 * tile + 33, false),
            (CHUNK + tile + 13, true),
            (2 * CHUNK + 77, false),
        ] {
            let clusters: Vec<Cluster> = (0..n)
                .map(|i| {
                    let a = Vec3A::from_array([(); 3].map(|_| coordinate(next(), special)));
                    let b = Vec3A::from_array([(); 3].map(|_| coordinate(next(), special)));
                    // Mostly proper boxes, some inverted.
                    let (min, max) = if next().is_multiple_of(8) {
                        (a, b)
                    } else {
                        (a.min(b), a.max(b))
                    };
                    Cluster::leaf(&Aabb::new(min, max), i as u32)
                })
                .collect();
            check::<1>(&clusters);
            check::<2>(&clusters);
            check::<6>(&clusters);
            check::<14>(&clusters);
            check::<24>(&clusters);
            check::<32>(&clusters);
        }
        // Ties everywhere: equal boxes, the last candidate wins.
        let clusters = vec![Cluster::leaf(&Aabb::new(Vec3A::ZERO, Vec3A::ONE), 0); 300];
        check::<6>(&clusters);
    }

    /// Non-finite boxes (NaN costs: no cluster finds a neighbour) still give a
    /// tree of every primitive instead of a build that never ends.
    #[test]
    fn nan_boxes_terminate() {
        let nan = Aabb::new(Vec3A::splat(f32::NAN), Vec3A::splat(f32::NAN));
        let bvh = build(&[nan; 5][..], PlocSearchDistance::Low, 0, true).to_obvhs();
        assert_eq!(bvh.nodes.len(), 9);
        let mut leaves: Vec<u32> = bvh
            .nodes
            .iter()
            .filter(|n| n.is_leaf())
            .map(|n| n.first_index)
            .collect();
        leaves.sort_unstable();
        assert_eq!(leaves, [0, 1, 2, 3, 4]);
    }
}
