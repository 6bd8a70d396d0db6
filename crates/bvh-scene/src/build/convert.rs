//! BVH2 → wide BVH conversion: the dynamic program of Ylitie et al. 2017 (§4.1,
//! "Wide BVH construction"; cost model as in obvhs' `Bvh2Converter`, after J.
//! van Bergen's GPU-Raytracer), then the emission of the wide layout of
//! `bvh.rs` ([`WideNode`]s, leaves, slot numbering) straight from the BVH2 and
//! the program's decisions.
//!
//! The bottom-up pass keeps the per-node cost table on the stack of its
//! recursion and only the 7 decisions (kind + split, one byte each) per BVH2
//! node (8 bytes instead of obvhs' 56: 16 MB instead of 117 MB of fresh pages
//! for 10⁶ triangles). It also counts what each choice would emit (wide nodes,
//! one-triangle leaves, packets), so the emission knows, before it writes a
//! subtree, where in the final arrays that subtree goes: the top levels fork
//! (rayon) into disjoint parts of arrays allocated once at their final sizes,
//! and every node, leaf and slot is written once, in place. The layout is
//! obvhs' depth-first one (a node's internal children contiguous, allocated when
//! the node is emitted), whatever the thread count.
//!
//! The emission is a depth-first walk of a BVH2 in PLOC's merge order, not in
//! depth-first order: each wide node waits for its chain of distributed splits
//! and its leaf children's primitives, one cache miss after the other. Below
//! the forks it loads the next levels breadth first ([`Emitter::prefetch_below`],
//! as the cost pass's first sweep does). Measured on the 10⁶-triangle sphere
//! (`render info`, alternating rounds, best/median, on a loaded machine: load
//! average 4–6, another helper compiling; wall ms and process CPU ms of the
//! phase): 1 thread, emission wall 74.6/77.6 → 59.3/66.0 (8 rounds), CPU
//! 61.5/70.2 → 55.3/56.6 and 84.9/91.5 → 71.5/79.0 in earlier rounds; 2
//! threads, CPU 63.2/67.2 → 52.5/55.0, 73.5/83.7 → 64.7/67.2, wall 73.0/95.2
//! → 62.2/87.1 (12 rounds). It costs instructions: the emission 271 M → 307 M
//! (callgrind, 1 thread). 512 pairs every 2 wide levels, 8192 every 4, and a
//! second pass prefetching the leaves' triangles measured the same within the
//! noise.
//!
//! Tried and lost (cost pass, same decisions): the seven split searches as
//! SSE lanes (lane d the best split of d + 2 slots, strict `<` in ascending k:
//! the same first minimum, NaN never winning) ran 55.0/58.5 → 67.2/73.5 ms on
//! 1 thread: LLVM already compiles the scalar loops to branch-free `minss` and
//! `cmova` (≈ 380 instructions per inner node), and the shuffles and the 16-
//! lane padded copy of the right child's costs made it 71 M instructions more.
//! One push per node kind in `cost_serial` (instead of one after the three,
//! which copies each 160-byte table from the stack, ≈ 50 instructions a node)
//! gave +2.8 M instructions: LLVM merged the pushes again.
//!
//! The tests check the emission against `convert/cwbvh.rs` (test-only), the
//! emission into obvhs'
//! `CwBvh` format, which itself reproduces obvhs' `bvh2_to_cwbvh` bit for bit.

use std::sync::{
    Mutex, PoisonError,
    atomic::{AtomicU64, Ordering},
};

use glam::Vec3A;
use obvhs::{aabb::Aabb, triangle::Triangle};
use rayon::iter::{IntoParallelIterator, ParallelExtend, ParallelIterator};

use super::MAX_LEAF;
use super::tree::{Node, Tree};
use crate::{
    bvh::{WideNode, advise_huge_pages, prefetch},
    triangle::{Single, SoaTriangle, Tri4},
};

#[cfg(test)]
pub(super) mod cwbvh;

/// Starts loading the pair of nodes at `first`, `first + 1`: one 64-byte
/// line (`tree.rs`). With obvhs' 48-byte nodes the pair took two or three
/// lines and a prefetch of each (measured on the sphere then, 2 threads, 8
/// alternating rounds: the cost pass median 45.2 → 41.1 ms with the second
/// and third prefetch, the emission −2.4 ms).
#[inline(always)]
fn prefetch_pair(nodes: &[Node], first: usize) {
    prefetch(&nodes[first]);
}

const LEAF: u8 = 0;
const INTERNAL: u8 = 1;
const DISTRIBUTE: u8 = 2;
/// "No split found" (obvhs' `INVALID`), stored in 3 bits.
const NONE: u8 = 7;
/// BVH2 depth above which the bottom-up pass forks (2¹⁰ tasks) and records what
/// each subtree emits; the emission forks where those records reach (the top
/// three or so wide levels, up to a few hundred subtrees): enough for work
/// stealing on any core count here, few enough that forking costs nothing
/// measurable.
const PAR_DEPTH: u32 = 10;
/// The emission's breadth-first prefetch ([`Emitter::prefetch_below`]): at
/// most this many BVH2 sibling pairs, 13 levels of a balanced tree, ≈ 400 KB of
/// lines (pairs, their decisions, primitive indices; the cores' L2 is 1 MB)…
const PREFETCH_PAIRS: usize = 2048;
/// … started again this many wide levels below the last one (a wide level
/// spans about three BVH2 levels).
const PREFETCH_LEVELS: u32 = 3;

fn pack(kind: u8, left: u8, right: u8) -> u8 {
    kind | (left.min(NONE) << 2) | (right.min(NONE) << 5)
}
fn kind(d: u8) -> u8 {
    d & 3
}
fn left(d: u8) -> usize {
    ((d >> 2) & 7) as usize
}
fn right(d: u8) -> usize {
    (d >> 5) as usize
}
/// The slot count index a split gives a child: NONE (no finite split: never for
/// finite boxes) falls back to 0.
fn slot(s: usize) -> usize {
    if s >= 7 { 0 } else { s }
}

/// The SAH cost of a leaf of `n` primitives per unit of box half-area,
/// relative to the cost of an 8-wide node visit (1).
#[derive(Clone, Copy, Debug)]
pub(crate) enum LeafCost {
    /// `c` per primitive: obvhs' model (c = 0.3), what its converter optimizes.
    #[cfg(test)]
    PerPrimitive(f32),
    /// `single` for one triangle (the scalar test), `packet` per 4-wide
    /// test of up to 4 triangles (the `Tri4` leaves of `bvh.rs`).
    Packets { single: f32, packet: f32 },
}

impl LeafCost {
    /// The traversal of `bvh.rs`, measured with callgrind on the bunny's
    /// rays: a node visit (AVX test, ordering, stack) ≈ 90 instructions, a
    /// scalar leaf ≈ 45, a packet leaf ≈ 65. Against obvhs' 0.3 per
    /// primitive it cut the bunny's nodes 7,126 → 6,640 and its traversal
    /// instructions by 1 % (primary and random rays); (0.6, 0.65) gave the
    /// same: the tree is not sensitive to these weights. (Rechecked with
    /// leaves of 4 under load 3: (0.5, 0.5), (0.5, 0.6), (0.5, 0.9),
    /// (0.3, 0.6) and (0.7, 0.72) moved the node count by < 3 % and the
    /// rays/s within the machine's noise.)
    pub(crate) const PACKET: LeafCost = LeafCost::Packets {
        single: 0.5,
        packet: 0.72,
    };

    fn of(self, n: u32) -> f32 {
        match self {
            #[cfg(test)]
            LeafCost::PerPrimitive(c) => n as f32 * c,
            LeafCost::Packets { single, packet } => match n {
                0 => 0.0,
                1 => single,
                n => packet * n.div_ceil(4) as f32,
            },
        }
    }
}

/// A child of a wide node, as the emission hands it to [`WideNode::new`]:
/// indices into the arrays of [`Wide`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Child {
    Empty,
    Node(u32),
    Single(u32),
    Packet(u32),
}

/// The wide BVH's arrays.
pub(crate) struct Wide {
    /// The root at 0.
    pub(crate) nodes: Vec<WideNode>,
    /// One-triangle leaves, in emission order (hence by slot).
    pub(crate) singles: Vec<Single>,
    /// Leaves of 2–4 triangles, in emission order (hence by first slot).
    pub(crate) packets: Vec<Tri4>,
    /// The input triangle of each slot (obvhs' `primitive_indices`). The
    /// leaves hold the slots' triangles; there is no separate slot array.
    pub(crate) prims: Vec<u32>,
    /// Levels of wide nodes (1 for a root without inner children).
    pub(crate) depth: usize,
}

/// What part of the wide BVH a BVH2 subtree becomes: its wide nodes,
/// one-triangle leaves and packets, in 32-bit lanes of one integer, so that
/// the bottom-up pass adds all three with one addition. No lane carries into
/// the next: each count is at most the subtree's primitive count, a `u32`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Counts(u128);

impl Counts {
    const NODE: Counts = Counts(1);
    const SINGLE: Counts = Counts(1 << 32);
    const PACKET: Counts = Counts(1 << 64);

    fn nodes(self) -> usize {
        self.0 as u32 as usize
    }

    fn singles(self) -> usize {
        (self.0 >> 32) as u32 as usize
    }

    fn packets(self) -> usize {
        (self.0 >> 64) as u32 as usize
    }
}

impl std::ops::Add for Counts {
    type Output = Counts;
    fn add(self, o: Counts) -> Counts {
        Counts(self.0 + o.0)
    }
}

/// What the bottom-up pass adds up per node and slot count: [`Counts`], or
/// [`NarrowCounts`] when every count fits in 21 bits. The pass keeps seven
/// of them per node ([`Cost`]), so their width is most of the bytes it
/// writes and reads back.
trait Lanes: Copy + std::ops::Add<Output = Self> {
    const NODE: Self;
    const SINGLE: Self;
    const PACKET: Self;

    /// One leaf of `prims` primitives.
    #[inline(always)]
    fn leaf(prims: u32) -> Self {
        if prims == 1 {
            Self::SINGLE
        } else {
            Self::PACKET
        }
    }

    /// The same counts as [`Counts`].
    fn wide(self) -> Counts;
}

impl Lanes for Counts {
    const NODE: Counts = Counts::NODE;
    const SINGLE: Counts = Counts::SINGLE;
    const PACKET: Counts = Counts::PACKET;

    fn wide(self) -> Counts {
        self
    }
}

/// [`Counts`] in 21-bit lanes of a `u64`, for BVHs of fewer than
/// [`NarrowCounts::MAX_PRIMS`] primitives, where no count can carry into the
/// next lane: each count is at most the subtree's primitive count (leaves
/// hold at least one primitive each, and a wide node has at least two
/// children, so there are fewer wide nodes than leaves, but for a one-leaf
/// root: one node, one leaf, one primitive). [`Cost`] is then
/// 96 bytes instead of 160. Measured on the 10⁶-triangle sphere (callgrind,
/// `render info`, 2026-12-25): the cost pass 501 → 451 M instructions, its L1
/// misses 8.16 M → 6.27 M (reads 4.26 → 3.63 M, writes 3.90 → 2.63 M); its
/// time 37.9 / 47.2 → 36.1 / 40.3 ms best / median (10 alternating rounds).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct NarrowCounts(u64);

impl NarrowCounts {
    /// Primitives below which every count fits its lane.
    const MAX_PRIMS: usize = 1 << 21;
    const MASK: u64 = (1 << 21) - 1;
}

impl std::ops::Add for NarrowCounts {
    type Output = NarrowCounts;
    fn add(self, o: NarrowCounts) -> NarrowCounts {
        NarrowCounts(self.0 + o.0)
    }
}

impl Lanes for NarrowCounts {
    const NODE: NarrowCounts = NarrowCounts(1);
    const SINGLE: NarrowCounts = NarrowCounts(1 << 21);
    const PACKET: NarrowCounts = NarrowCounts(1 << 42);

    fn wide(self) -> Counts {
        let lane = |k: u32| ((self.0 >> (21 * k)) & NarrowCounts::MASK) as u128;
        Counts(lane(0) | lane(1) << 32 | lane(2) << 64)
    }
}

/// A BVH2 subtree emitted as a wide node: its counts (the node included) and
/// its primitives.
#[derive(Clone, Copy, Debug)]
struct Subtree {
    counts: Counts,
    prims: u32,
}

/// What the bottom-up pass returns for a BVH2 node: for index i = i + 1 wide
/// slots given to the node, the subtree's cost and what it emits; its
/// primitive count.
struct Cost<C> {
    costs: [f32; 7],
    counts: [C; 7],
    /// What the node emits as a wide node.
    as_node: C,
    prims: u32,
}

struct Converter<'a> {
    nodes: &'a [Node],
    primitive_indices: &'a [u32],
    /// 7 decisions per BVH2 node, one byte each. Atomics only so that the
    /// parallel recursion can write disjoint entries safely (relaxed: the
    /// fork/join orders them).
    decisions: Vec<AtomicU64>,
    /// The BVH2 nodes above [`PAR_DEPTH`] as wide nodes (for the emission's
    /// forks), in no particular order.
    top: Mutex<Vec<(u32, Subtree)>>,
    max_prims: u32,
    leaf_cost: LeafCost,
}

impl<'a> Converter<'a> {
    fn new(bvh2: &'a Tree, max_prims: u32, leaf_cost: LeafCost) -> Self {
        Converter {
            nodes: bvh2.nodes(),
            primitive_indices: &bvh2.primitive_indices,
            // In parallel: 16 MB for 10⁶ triangles, 4–6 ms on one thread.
            decisions: (0..bvh2.nodes().len())
                .into_par_iter()
                .map(|_| AtomicU64::new(0))
                .collect(),
            top: Mutex::new(Vec::new()),
            max_prims,
            leaf_cost,
        }
    }

    fn decision(&self, node: usize, i: usize) -> u8 {
        (self.decisions[node].load(Ordering::Relaxed) >> (8 * i)) as u8
    }

    #[inline(always)]
    fn record<C: Lanes>(&self, id: usize, depth: u32, counts: C, prims: u32) {
        if depth < PAR_DEPTH {
            let subtree = Subtree {
                counts: counts.wide(),
                prims,
            };
            // A panic elsewhere cannot leave the list half-written: push is
            // the only operation under the lock.
            let mut top = self.top.lock().unwrap_or_else(PoisonError::into_inner);
            top.push((id as u32, subtree));
        }
    }

    /// Bottom-up pass: the cost of the subtree at `id` as the root of a wide
    /// node split into 1…7 slots (index i = i + 1 slots), what it then
    /// emits, and its primitive count.
    fn cost<C: Lanes + Send>(&self, id: usize, depth: u32) -> Cost<C> {
        if depth >= PAR_DEPTH {
            return self.cost_serial(id);
        }
        let node = &self.nodes[id];
        let half_area = node.aabb().half_area();
        if node.is_leaf() {
            return self.leaf_cost(id, depth, node, half_area);
        }
        let l = node.first_index() as usize;
        let (a, b) = (&self.nodes[l], &self.nodes[l + 1]);
        if a.is_leaf() && b.is_leaf() && depth + 1 >= PAR_DEPTH {
            return self.cost_of_leaf_pair(id, depth, half_area, a, b);
        }
        for c in &self.nodes[l..l + 2] {
            if !c.is_leaf() {
                prefetch_pair(self.nodes, c.first_index() as usize);
            }
        }
        let (lc, rc) = rayon::join(
            || self.cost::<C>(l, depth + 1),
            || self.cost::<C>(l + 1, depth + 1),
        );
        self.combine(id, depth, half_area, &lc, &rc)
    }

    /// [`Self::cost`] of a subtree below [`PAR_DEPTH`], on one thread, in two
    /// sweeps instead of a depth-first recursion. A depth-first walk of the
    /// BVH2 waits at every level for the next pair of children (the tree is
    /// in PLOC's merge order, not in depth-first order; a prefetch can only
    /// run one level ahead), about one cache miss per inner node, in series.
    /// Here the first sweep lists the subtree breadth first, prefetching the
    /// children of each node as it is listed, so that a whole level's misses
    /// are in flight together; the second computes the costs in the reverse
    /// of that order (children before parents), each node's from its
    /// children's, exactly as the recursion does (same decisions, same
    /// costs: `matches_obvhs_converter`).
    fn cost_serial<C: Lanes>(&self, root: usize) -> Cost<C> {
        // (node, position of its first child in `order`: 0 for none). Below
        // PAR_DEPTH a node of two leaves is costed in closed form: its
        // children are not listed.
        let mut order: Vec<(u32, u32)> = vec![(root as u32, 0)];
        let mut i = 0;
        while i < order.len() {
            let node = &self.nodes[order[i].0 as usize];
            if !node.is_leaf() {
                let l = node.first_index() as usize;
                let (a, b) = (&self.nodes[l], &self.nodes[l + 1]);
                if !(a.is_leaf() && b.is_leaf()) {
                    order[i].1 = order.len() as u32;
                    order.push((l as u32, 0));
                    order.push((l as u32 + 1, 0));
                    for c in [a, b] {
                        if !c.is_leaf() {
                            prefetch_pair(self.nodes, c.first_index() as usize);
                        }
                    }
                }
            }
            i += 1;
        }
        // The costs, pushed in reverse order: entry `k` of `order` at `n − 1 − k`.
        let n = order.len();
        let mut costs: Vec<Cost<C>> = Vec::with_capacity(n);
        for (k, &(id, first)) in order.iter().enumerate().rev() {
            // The node four entries on, into L1 (the first sweep brought the
            // subtree's lines into L2). Measured on the sphere, 1 thread, 10–16
            // alternating rounds, three times: the cost pass 54.3/57.6 →
            // 52.3/54.0, 53.2/56.3 → 50.8/53.3, 49.8/53.5 → 48.4/52.3 ms
            // (best/median), though 28 M instructions more (callgrind, the
            // conversion 810 M → 838 M); 2, 8 and 16 entries on measured no
            // better.
            if k >= 4 {
                prefetch(&self.nodes[order[k - 4].0 as usize]);
            }
            let id = id as usize;
            let node = &self.nodes[id];
            let half_area = node.aabb().half_area();
            let cost = if node.is_leaf() {
                self.leaf_cost(id, PAR_DEPTH, node, half_area)
            } else if first == 0 {
                let l = node.first_index() as usize;
                let (a, b) = (&self.nodes[l], &self.nodes[l + 1]);
                self.cost_of_leaf_pair(id, PAR_DEPTH, half_area, a, b)
            } else {
                let first = first as usize;
                let (lc, rc) = (&costs[n - 1 - first], &costs[n - 2 - first]);
                self.combine(id, PAR_DEPTH, half_area, lc, rc)
            };
            costs.push(cost);
        }
        costs.swap_remove(n - 1)
    }

    /// [`Self::cost`] of a leaf.
    #[inline(always)]
    fn leaf_cost<C: Lanes>(&self, id: usize, depth: u32, node: &Node, half_area: f32) -> Cost<C> {
        // All seven decisions LEAF (= 0): the stored zero already says so.
        self.decisions[id].store(0, Ordering::Relaxed);
        let leaf = C::leaf(node.prim_count());
        let as_node = C::NODE + leaf;
        self.record(id, depth, as_node, node.prim_count());
        Cost {
            costs: [half_area * self.leaf_cost.of(node.prim_count()); 7],
            counts: [leaf; 7],
            as_node,
            prims: node.prim_count(),
        }
    }

    /// [`Self::cost`] of an inner node from its children's.
    #[inline(always)]
    fn combine<C: Lanes>(
        &self,
        id: usize,
        depth: u32,
        half_area: f32,
        lc: &Cost<C>,
        rc: &Cost<C>,
    ) -> Cost<C> {
        let n = lc.prims + rc.prims;
        let mut costs = [0.0f32; 7];
        let mut decisions = [0u8; 7];
        let cost_leaf = if n <= self.max_prims {
            half_area * self.leaf_cost.of(n)
        } else {
            f32::INFINITY
        };
        let (mut best, mut dl, mut dr) = (f32::INFINITY, NONE, NONE);
        for k in 0..7 {
            let c = lc.costs[k] + rc.costs[6 - k];
            if c < best {
                (best, dl, dr) = (c, k as u8, 6 - k as u8);
            }
        }
        let cost_internal = best + half_area;
        (costs[0], decisions[0]) = if cost_leaf < cost_internal {
            (cost_leaf, pack(LEAF, dl, dr))
        } else {
            (cost_internal, pack(INTERNAL, dl, dr))
        };
        // What `children` and the emission make of each decision: a split
        // hands the two children their slots; a child not split further is
        // one wide child, an inner node or a leaf as its decision 0 says.
        let as_node = C::NODE + lc.counts[slot(dl as usize)] + rc.counts[slot(dr as usize)];
        let mut counts = [if kind(decisions[0]) == INTERNAL {
            as_node
        } else {
            C::leaf(n)
        }; 7];
        for i in 1..7 {
            let (mut best, mut dl, mut dr) = (costs[i - 1], NONE, NONE);
            for k in 0..i {
                let c = lc.costs[k] + rc.costs[i - k - 1];
                if c < best {
                    (best, dl, dr) = (c, k as u8, (i - k - 1) as u8);
                }
            }
            (costs[i], decisions[i], counts[i]) = if dl != NONE {
                let split = lc.counts[dl as usize] + rc.counts[dr as usize];
                (best, pack(DISTRIBUTE, dl, dr), split)
            } else {
                (costs[i - 1], decisions[i - 1], counts[i - 1])
            };
        }
        let mut word = 0u64;
        for (i, d) in decisions.iter().enumerate() {
            word |= (*d as u64) << (8 * i);
        }
        self.decisions[id].store(word, Ordering::Relaxed);

        self.finish(id, depth, costs, counts, as_node, n)
    }

    /// [`Self::cost`] of an inner node whose two children are leaves (below
    /// [`PAR_DEPTH`], so nothing is recorded for them): the program above with
    /// both children's tables constant (a leaf costs the same, and emits the
    /// same, whatever slots it is given), in closed form. Every split then
    /// costs `c = cost(left) + cost(right)`: the first loop keeps its first
    /// candidate `(0, 6)` (if `c` is finite: `c < ∞` is its only success), and
    /// the distributions into 3…7 slots find `c` again, never strictly below
    /// the 2-slot one, so they repeat it; the 2-slot distribution `(0, 0)`
    /// wins over 1 slot iff `c < costs[0]`. Same comparisons on the same bits
    /// as the general loops, hence the same decisions, NaN included (the test
    /// `matches_obvhs_converter` compares with obvhs' converter). The leaves'
    /// decision words stay the zero they were created with (all LEAF).
    ///
    /// About half of a PLOC tree's inner nodes have two leaf children (one
    /// triangle per leaf). Measured on the 10⁶-triangle sphere (callgrind,
    /// 1 thread, `render info`): the cost pass fell from 561 M to 384 M
    /// instructions (its calls from 2.1 M to 1.2 M).
    #[inline(always)]
    fn cost_of_leaf_pair<C: Lanes>(
        &self,
        id: usize,
        depth: u32,
        half_area: f32,
        a: &Node,
        b: &Node,
    ) -> Cost<C> {
        let (kl, kr) = (C::leaf(a.prim_count()), C::leaf(b.prim_count()));
        let c = a.aabb().half_area() * self.leaf_cost.of(a.prim_count())
            + b.aabb().half_area() * self.leaf_cost.of(b.prim_count());
        let n = a.prim_count() + b.prim_count();
        let cost_leaf = if n <= self.max_prims {
            half_area * self.leaf_cost.of(n)
        } else {
            f32::INFINITY
        };
        let (best, dl, dr) = if c < f32::INFINITY {
            (c, 0, 6)
        } else {
            (f32::INFINITY, NONE, NONE)
        };
        let cost_internal = best + half_area;
        let as_node = C::NODE + kl + kr;
        let (cost0, decision0, counts0) = if cost_leaf < cost_internal {
            (cost_leaf, pack(LEAF, dl, dr), C::leaf(n))
        } else {
            (cost_internal, pack(INTERNAL, dl, dr), as_node)
        };
        let (cost1, decision1, counts1) = if c < cost0 {
            (c, pack(DISTRIBUTE, 0, 0), kl + kr)
        } else {
            (cost0, decision0, counts0)
        };
        let mut costs = [cost1; 7];
        costs[0] = cost0;
        let mut counts = [counts1; 7];
        counts[0] = counts0;
        let word = decision0 as u64 | (decision1 as u64 * 0x0001_0101_0101_0100);
        self.decisions[id].store(word, Ordering::Relaxed);
        self.finish(id, depth, costs, counts, as_node, n)
    }

    /// An inner node's [`Cost`], recorded for the emission if it is near the top.
    #[inline(always)]
    fn finish<C: Lanes>(
        &self,
        id: usize,
        depth: u32,
        costs: [f32; 7],
        counts: [C; 7],
        as_node: C,
        prims: u32,
    ) -> Cost<C> {
        self.record(id, depth, as_node, prims);
        Cost {
            costs,
            counts,
            as_node,
            prims,
        }
    }

    /// The BVH2 nodes that become the children of the wide node at `id`.
    fn children(&self, id: usize, children: &mut [u32; 8], count: &mut usize, i: usize) {
        let node = &self.nodes[id];
        if node.is_leaf() {
            children[*count] = id as u32;
            *count += 1;
            return;
        }
        let d = self.decision(id, i);
        for (child, slot) in [
            (node.first_index() as usize, slot(left(d))),
            (node.first_index() as usize + 1, slot(right(d))),
        ] {
            if kind(self.decision(child, slot)) == DISTRIBUTE {
                self.children(child, children, count, slot);
            } else {
                children[*count] = child as u32;
                *count += 1;
            }
        }
    }

    /// Calls `f` with the primitives under `id`, left to right.
    fn primitives(&self, id: usize, f: &mut impl FnMut(u32)) {
        let node = &self.nodes[id];
        if node.is_leaf() {
            let first = node.first_index() as usize;
            for &p in &self.primitive_indices[first..first + node.prim_count() as usize] {
                f(p);
            }
        } else {
            self.primitives(node.first_index() as usize, f);
            self.primitives(node.first_index() as usize + 1, f);
        }
    }

    /// Whether the BVH2 node `id`, as a child of a wide node, is an inner one.
    fn is_inner(&self, id: u32) -> bool {
        kind(self.decision(id as usize, 0)) == INTERNAL
    }
}

/// The wide BVH of `bvh2` over `triangles` (indexed by its primitives), leaves
/// of at most `max_prims` (≤ [`MAX_LEAF`]) triangles.
pub(super) fn bvh2_to_wide(
    bvh2: &Tree,
    triangles: &[Triangle],
    max_prims: u32,
    leaf_cost: LeafCost,
) -> Wide {
    debug_assert!((1..=MAX_LEAF).contains(&max_prims));
    if bvh2.nodes().is_empty() {
        return Wide {
            nodes: Vec::new(),
            singles: Vec::new(),
            packets: Vec::new(),
            prims: Vec::new(),
            depth: 1,
        };
    }
    let narrow = bvh2.primitive_indices.len() < NarrowCounts::MAX_PRIMS;
    convert_with(bvh2, triangles, max_prims, leaf_cost, narrow)
}

/// [`bvh2_to_wide`], the bottom-up pass counting in [`NarrowCounts`] if
/// `narrow` (only valid below [`NarrowCounts::MAX_PRIMS`] primitives), else in
/// [`Counts`] (the tests compare the two).
pub(super) fn convert_with(
    bvh2: &Tree,
    triangles: &[Triangle],
    max_prims: u32,
    leaf_cost: LeafCost,
    narrow: bool,
) -> Wide {
    let mut conv = Converter::new(bvh2, max_prims, leaf_cost);
    let root = if narrow {
        debug_assert!(bvh2.primitive_indices.len() < NarrowCounts::MAX_PRIMS);
        let cost = conv.cost::<NarrowCounts>(0, 0);
        Subtree {
            counts: cost.as_node.wide(),
            prims: cost.prims,
        }
    } else {
        let cost = conv.cost::<Counts>(0, 0);
        Subtree {
            counts: cost.as_node,
            prims: cost.prims,
        }
    };
    let mut top = std::mem::take(conv.top.get_mut().unwrap_or_else(PoisonError::into_inner));
    top.sort_unstable_by_key(|&(id, _)| id);
    let emitter = Emitter {
        conv: &conv,
        triangles,
        top,
    };

    // Allocated at their final sizes; the traversal's arrays advised before they
    // are written (in parallel, in place), so that their pages are faulted in huge.
    let tri = SoaTriangle::new([Vec3A::ZERO; 3]);
    let mut nodes = filled(
        root.counts.nodes(),
        WideNode::new(&[Aabb::empty(); 8], &[Child::Empty; 8]),
    );
    let mut singles = filled(root.counts.singles(), Single { first: 0, tri });
    let mut packets = filled(root.counts.packets(), Tri4::new(&[tri], 0));
    let mut prims = vec![0u32; root.prims as usize];

    // The root counts itself: `nodes` is not empty.
    let (root_node, descendants) = nodes.split_at_mut(1);
    let mut dest = Dest {
        nodes: Region::new(descendants, 1),
        prims: Region::new(&mut prims, 0),
        singles: Region::new(&mut singles, 0),
        packets: Region::new(&mut packets, 0),
    };
    let depth;
    (root_node[0], depth) = emitter.node(0, &mut dest, true, PREFETCH_LEVELS);
    debug_assert!(dest.is_empty(), "the counts disagree with the emission");
    Wide {
        nodes,
        singles,
        packets,
        prims,
        depth,
    }
}

/// `len` copies of `value`, written in parallel (the emission overwrites
/// them; the fill is where the fresh pages are faulted in, on every thread),
/// huge pages advised first ([`advise_huge_pages`]): the traversal reads
/// these arrays.
fn filled<T: Clone + Send + Sync>(len: usize, value: T) -> Vec<T> {
    let mut v = Vec::with_capacity(len);
    advise_huge_pages(&v);
    v.par_extend(rayon::iter::repeat_n(value, len));
    v
}

/// The part of an output array not yet handed out: `items[0]` is element
/// `base` of the array.
struct Region<'a, T> {
    items: &'a mut [T],
    base: usize,
}

impl<'a, T> Region<'a, T> {
    fn new(items: &'a mut [T], base: usize) -> Self {
        Region { items, base }
    }

    /// The next `len` elements.
    fn take(&mut self, len: usize) -> Region<'a, T> {
        let (head, tail) = std::mem::take(&mut self.items).split_at_mut(len);
        let taken = Region::new(head, self.base);
        (self.items, self.base) = (tail, self.base + len);
        taken
    }

    /// Writes `value` to the next element; its index in the array.
    fn push(&mut self, value: T) -> u32 {
        let next = self.take(1);
        next.items[0] = value;
        next.base as u32
    }
}

/// Where the emission writes: the unwritten parts of the output arrays, each
/// from the emission's current position on.
struct Dest<'a> {
    nodes: Region<'a, WideNode>,
    prims: Region<'a, u32>,
    singles: Region<'a, Single>,
    packets: Region<'a, Tri4>,
}

impl<'a> Dest<'a> {
    /// The parts of the arrays the wide subtree `s` writes, whose root is
    /// already allocated.
    fn take(&mut self, s: &Subtree) -> Dest<'a> {
        Dest {
            nodes: self.nodes.take(s.counts.nodes() - 1),
            prims: self.prims.take(s.prims as usize),
            singles: self.singles.take(s.counts.singles()),
            packets: self.packets.take(s.counts.packets()),
        }
    }

    fn is_empty(&self) -> bool {
        self.nodes.items.is_empty()
            && self.prims.items.is_empty()
            && self.singles.items.is_empty()
            && self.packets.items.is_empty()
    }
}

/// The primitives of one leaf child, in order.
#[derive(Clone, Copy, Default)]
struct Prims {
    ids: [u32; MAX_LEAF as usize],
    n: usize,
}

/// The top-down pass.
struct Emitter<'a> {
    conv: &'a Converter<'a>,
    triangles: &'a [Triangle],
    /// [`Converter::top`], sorted by BVH2 node.
    top: Vec<(u32, Subtree)>,
}

impl Emitter<'_> {
    fn subtree(&self, id: usize) -> Option<Subtree> {
        let i = self.top.binary_search_by_key(&(id as u32), |e| e.0).ok()?;
        Some(self.top[i].1)
    }

    /// Emits the wide node of BVH2 node `id` and its subtree into `dest`;
    /// returns the node (its slot is its parent's to write) and the subtree's
    /// depth. `recorded`: `id` is among the recorded top nodes (otherwise so
    /// are none of its descendants), so its children's subtrees may be.
    /// `since`: wide levels since the last [`Self::prefetch_below`] above `id`
    /// ([`PREFETCH_LEVELS`] if none).
    fn node(
        &self,
        id: usize,
        dest: &mut Dest<'_>,
        recorded: bool,
        since: u32,
    ) -> (WideNode, usize) {
        let conv = self.conv;
        let mut children = [u32::MAX; 8];
        let mut count = 0;
        conv.children(id, &mut children, &mut count, 0);
        let children = &children[..count];
        let inner_count = children.iter().filter(|&&c| conv.is_inner(c)).count();
        // The leaf children's subtrees are walked one after the other for
        // their primitives: start loading all their first levels now.
        for &c in children {
            let node = &conv.nodes[c as usize];
            if !node.is_leaf() && !conv.is_inner(c) {
                prefetch_pair(conv.nodes, node.first_index() as usize);
            }
        }
        // The leaf children's primitives, all of them before any leaf is
        // written, each triangle prefetched as its index is found: the soup
        // is in the input's order, not the tree's, so these are up to 32
        // cache misses, now in flight together.
        let mut leaves = [Prims::default(); 8];
        for (leaf, &c) in leaves.iter_mut().zip(children) {
            if !conv.is_inner(c) {
                conv.primitives(c as usize, &mut |p| {
                    let t = &self.triangles[p as usize];
                    prefetch(&t.v0);
                    prefetch(&t.v2);
                    leaf.ids[leaf.n] = p;
                    leaf.n += 1;
                });
            }
        }
        // The inner children, contiguous, then their subtrees.
        let block = dest.nodes.take(inner_count);
        let mut boxes = [Aabb::empty(); 8];
        let mut refs = [Child::Empty; 8];
        let mut inner = [0usize; 8];
        let mut k = 0;
        for (i, &c) in children.iter().enumerate() {
            boxes[i] = conv.nodes[c as usize].aabb();
            refs[i] = if conv.is_inner(c) {
                inner[k] = c as usize;
                k += 1;
                Child::Node((block.base + k - 1) as u32)
            } else {
                self.leaf(&leaves[i], dest)
            };
        }
        let node = WideNode::new(&boxes, &refs);
        let inner = &inner[..k];

        let subtrees: Option<Vec<Subtree>> = if recorded && k > 1 {
            inner.iter().map(|&c| self.subtree(c)).collect()
        } else {
            None
        };
        let depth = if let Some(subtrees) = subtrees {
            // Each subtree into its own part of the arrays, in parallel.
            let tasks: Vec<_> = inner
                .iter()
                .zip(&subtrees)
                .zip(block.items.iter_mut())
                .map(|((&c, s), slot)| (c, dest.take(s), slot))
                .collect();
            tasks
                .into_par_iter()
                .map(|(c, mut sub, slot)| {
                    let depth;
                    (*slot, depth) = self.node(c, &mut sub, true, PREFETCH_LEVELS);
                    debug_assert!(sub.is_empty(), "the counts disagree with the emission");
                    depth
                })
                .max()
        } else {
            // The inner children's subtrees, breadth first, or at least each
            // one's children and their decisions, read when that child is
            // emitted: after its elder siblings' subtrees.
            let since = if since + 1 >= PREFETCH_LEVELS {
                self.prefetch_below(inner);
                0
            } else {
                for &c in inner {
                    let first = conv.nodes[c].first_index() as usize;
                    prefetch_pair(conv.nodes, first);
                    prefetch(&conv.decisions[first]);
                }
                since + 1
            };
            inner
                .iter()
                .zip(block.items.iter_mut())
                .map(|(&c, slot)| {
                    let depth;
                    (*slot, depth) = self.node(c, dest, recorded, since);
                    depth
                })
                .max()
        };
        (node, depth.unwrap_or(0) + 1)
    }

    /// Starts loading the BVH2 below the inner nodes `roots`, breadth first,
    /// at most [`PREFETCH_PAIRS`] sibling pairs: each pair, its decisions, and
    /// a leaf's primitive indices, so that the serial emission below finds
    /// them cached. The emission's own walk is depth first through a BVH2 in
    /// PLOC's merge order: each wide node waits for its `children` chain (a
    /// BVH2 level per distributed split) and its leaf children's
    /// `primitives` chains, one cache miss after the other, a prefetch only
    /// one level ahead; this walk has a whole level's misses in flight
    /// together, as [`Converter::cost_serial`]'s first sweep does. Only a
    /// hint: nothing is written.
    fn prefetch_below(&self, roots: &[usize]) {
        let conv = self.conv;
        let mut queue: Vec<u32> = Vec::with_capacity(PREFETCH_PAIRS);
        for &r in roots {
            let first = conv.nodes[r].first_index();
            prefetch_pair(conv.nodes, first as usize);
            prefetch(&conv.decisions[first as usize]);
            queue.push(first);
        }
        let mut i = 0;
        while i < queue.len() && queue.len() + 2 <= PREFETCH_PAIRS {
            let l = queue[i] as usize;
            i += 1;
            for node in &conv.nodes[l..l + 2] {
                let first = node.first_index();
                if node.is_leaf() {
                    prefetch(&conv.primitive_indices[first as usize]);
                } else {
                    prefetch_pair(conv.nodes, first as usize);
                    prefetch(&conv.decisions[first as usize]);
                    queue.push(first);
                }
            }
        }
    }

    /// Emits `prims` (the primitives under one BVH2 node) as one leaf: their
    /// slots, and a [`Single`] or a packet.
    fn leaf(&self, prims: &Prims, dest: &mut Dest<'_>) -> Child {
        let n = prims.n;
        let prims = &prims.ids[..n];
        let slots = dest.prims.take(n);
        slots.items.copy_from_slice(prims);
        let mut tris = [SoaTriangle::new([Vec3A::ZERO; 3]); MAX_LEAF as usize];
        for (tri, &p) in tris.iter_mut().zip(prims) {
            let t = &self.triangles[p as usize];
            *tri = SoaTriangle::new([t.v0, t.v1, t.v2]);
        }
        let first = slots.base as u32;
        if n == 1 {
            Child::Single(dest.singles.push(Single {
                first,
                tri: tris[0],
            }))
        } else {
            Child::Packet(dest.packets.push(Tri4::new(&tris[..n], first)))
        }
    }
}
