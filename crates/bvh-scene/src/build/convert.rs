//! BVH2 → CWBVH conversion: the dynamic program and the child ordering of
//! Ylitie et al. 2017 (§4.1, "Wide BVH construction"; cost model and greedy
//! octant assignment as in obvhs' `Bvh2Converter`, after J. van Bergen's
//! GPU-Raytracer), producing the same nodes, bit for bit, as obvhs'
//! `bvh2_to_cwbvh` (the test `matches_obvhs_converter` checks it). Differences:
//! the per-node cost table lives on the stack of the bottom-up recursion and only
//! the 7 decisions (kind + split, one byte each) are kept per BVH2 node (8 bytes
//! instead of obvhs' 56: 16 MB instead of 117 MB of fresh pages for 10⁶
//! triangles); the bottom-up pass and the top levels of the top-down emission run
//! in parallel (rayon), each subtree emitted into its own arrays and spliced.

use std::sync::atomic::{AtomicU64, Ordering};

#[cfg(test)]
use glam::UVec3;
use glam::Vec3A;
use obvhs::{
    aabb::Aabb,
    bvh2::{Bvh2, node::Bvh2Node},
    cwbvh::{CwBvh, node::CwBvhNode},
};
use rayon::iter::{IntoParallelRefIterator, ParallelIterator};

/// Cost of a primitive relative to a node, as in obvhs.
#[cfg(test)]
pub(crate) const PRIM_COST: f32 = 0.3;
/// 1/255: 8-bit child box quantization.
#[cfg(test)]
const DENOM: f32 = 1.0 / 255.0;
const LEAF: u8 = 0;
const INTERNAL: u8 = 1;
const DISTRIBUTE: u8 = 2;
/// "No split found" (obvhs' `INVALID`), stored in 3 bits.
const NONE: u8 = 7;
/// Recursion depths below which the two passes fork (2¹⁰ tasks bottom-up, up to
/// 8² subtrees top-down): enough for work stealing on any core count here,
/// few enough that the fork/splice overhead stays negligible.
const PAR_DEPTH_COST: u32 = 10;
const PAR_DEPTH_EMIT: u32 = 2;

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

struct Converter<'a> {
    nodes: &'a [Bvh2Node],
    primitive_indices: &'a [u32],
    /// 7 decisions per BVH2 node, one byte each. Atomics only so that the
    /// parallel recursion can write disjoint entries safely (relaxed: the
    /// fork/join orders them).
    decisions: Vec<AtomicU64>,
    max_prims: u32,
    leaf_cost: LeafCost,
    emission: Emission,
}

#[derive(Default)]
struct Out {
    nodes: Vec<CwBvhNode>,
    children: Vec<Children>,
    prims: Vec<u32>,
}

/// What the CWBVH's 80-byte node leaves out about its eight children.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Children {
    /// The exact child boxes (the CWBVH's 8-bit boxes are conservative but
    /// up to 2/255 of the node's extent wider per side); empty slots hold
    /// [`Aabb::empty`].
    pub(crate) boxes: [Aabb; 8],
    /// For a leaf child: (offset from the node's `primitive_base_idx`,
    /// primitive count); (0, 0) for an inner or empty one. Leaves of 4 do
    /// not fit the CWBVH's 3-bit unary count.
    pub(crate) leaves: [(u8, u8); 8],
}

impl Default for Children {
    fn default() -> Self {
        Children {
            boxes: [Aabb::empty(); 8],
            leaves: [(0, 0); 8],
        }
    }
}

/// A CWBVH and what its nodes leave out (index-aligned with `cwbvh.nodes`).
pub(crate) struct Converted {
    pub(crate) cwbvh: CwBvh,
    pub(crate) children: Vec<Children>,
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

/// What the emission writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Emission {
    /// obvhs' CWBVH exactly: each child in the slot of the octant its
    /// centroid lies in (greedy assignment; obvhs' ordered traversal relies
    /// on it) and 8-bit child boxes.
    #[cfg(test)]
    Cwbvh,
    /// What `bvh.rs` reads (the children, their exact boxes and leaves),
    /// children as the BVH2 yields them and no quantized boxes: its
    /// traversal orders children by entry distance per ray and tests the
    /// exact boxes, so neither would buy it anything. The octant
    /// assignment (an 8×8 cost table per node) alone was ~30 of the
    /// 100 ms of emission on 10⁶ triangles.
    Wide,
}

pub(super) fn bvh2_to_cwbvh(
    bvh2: &Bvh2,
    max_prims_per_leaf: u32,
    leaf_cost: LeafCost,
    emission: Emission,
) -> Converted {
    if bvh2.nodes.is_empty() {
        return Converted {
            cwbvh: CwBvh::default(),
            children: Vec::new(),
        };
    }
    let conv = Converter {
        nodes: &bvh2.nodes,
        primitive_indices: &bvh2.primitive_indices,
        decisions: (0..bvh2.nodes.len()).map(|_| AtomicU64::new(0)).collect(),
        max_prims: max_prims_per_leaf,
        leaf_cost,
        emission,
    };
    conv.cost(0, 0);
    let out = conv.subtree(0, 0);
    Converted {
        cwbvh: CwBvh {
            nodes: out.nodes,
            primitive_indices: out.prims,
            total_aabb: *bvh2.nodes[0].aabb(),
            exact_node_aabbs: None,
            uses_spatial_splits: bvh2.uses_spatial_splits,
        },
        children: out.children,
    }
}

impl Converter<'_> {
    fn decision(&self, node: usize, i: usize) -> u8 {
        (self.decisions[node].load(Ordering::Relaxed) >> (8 * i)) as u8
    }

    /// Bottom-up pass: the cost of the subtree at `id` as the root of a wide
    /// node split into 1…7 slots (index i = i + 1 slots), and its primitive count.
    fn cost(&self, id: usize, depth: u32) -> ([f32; 7], u32) {
        let node = &self.nodes[id];
        let half_area = node.aabb().half_area();
        if node.is_leaf() {
            // All seven decisions LEAF (= 0): the stored zero already says so.
            self.decisions[id].store(0, Ordering::Relaxed);
            return (
                [half_area * self.leaf_cost.of(node.prim_count); 7],
                node.prim_count,
            );
        }
        let l = node.first_index as usize;
        // The grandchildren: the right pair is needed only after the whole
        // left subtree, by which time it has arrived.
        for c in &self.nodes[l..l + 2] {
            if !c.is_leaf() {
                crate::bvh::prefetch(&self.nodes[c.first_index as usize]);
            }
        }
        let ((lc, ln), (rc, rn)) = if depth < PAR_DEPTH_COST {
            rayon::join(|| self.cost(l, depth + 1), || self.cost(l + 1, depth + 1))
        } else {
            (self.cost(l, depth + 1), self.cost(l + 1, depth + 1))
        };
        let n = ln + rn;
        let mut costs = [0.0f32; 7];
        let mut decisions = [0u8; 7];
        let cost_leaf = if n <= self.max_prims {
            half_area * self.leaf_cost.of(n)
        } else {
            f32::INFINITY
        };
        let (mut best, mut dl, mut dr) = (f32::INFINITY, NONE, NONE);
        for k in 0..7 {
            let c = lc[k] + rc[6 - k];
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
        for i in 1..7 {
            let (mut best, mut dl, mut dr) = (costs[i - 1], NONE, NONE);
            for k in 0..i {
                let c = lc[k] + rc[i - k - 1];
                if c < best {
                    (best, dl, dr) = (c, k as u8, (i - k - 1) as u8);
                }
            }
            (costs[i], decisions[i]) = if dl != NONE {
                (best, pack(DISTRIBUTE, dl, dr))
            } else {
                (costs[i - 1], decisions[i - 1])
            };
        }
        let mut word = 0u64;
        for (i, d) in decisions.iter().enumerate() {
            word |= (*d as u64) << (8 * i);
        }
        self.decisions[id].store(word, Ordering::Relaxed);
        (costs, n)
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
            (node.first_index as usize, left(d)),
            (node.first_index as usize + 1, right(d)),
        ] {
            // NONE (no finite split: never for finite boxes) falls back to slot 0.
            let slot = if slot >= 7 { 0 } else { slot };
            if kind(self.decision(child, slot)) == DISTRIBUTE {
                self.children(child, children, count, slot);
            } else {
                children[*count] = child as u32;
                *count += 1;
            }
        }
    }

    /// Children in the octant order of their centroids (greedy assignment).
    #[cfg(test)]
    fn order_children(&self, id: usize, children: &mut [u32; 8], count: usize) {
        let p = self.nodes[id].aabb().center();
        let directions: [Vec3A; 8] = std::array::from_fn(|s| {
            let sign = |bit: usize| if s & bit != 0 { -1.0 } else { 1.0 };
            Vec3A::new(sign(0b100), sign(0b010), sign(0b001))
        });
        let mut cost = [[f32::MAX; 8]; 8];
        for (s, d) in directions.iter().enumerate() {
            for c in 0..count {
                let v = self.nodes[children[c] as usize].aabb().center() - p;
                cost[c][s] = d.dot(v);
            }
        }
        let mut assignment = [usize::MAX; 8];
        let mut slot_filled = [false; 8];
        loop {
            let (mut min_cost, mut min_slot, mut min_index) = (f32::MAX, usize::MAX, usize::MAX);
            for c in 0..count {
                if assignment[c] == usize::MAX {
                    for (s, filled) in slot_filled.iter().enumerate() {
                        if !filled && cost[c][s] < min_cost {
                            (min_cost, min_slot, min_index) = (cost[c][s], s, c);
                        }
                    }
                }
            }
            if min_slot == usize::MAX {
                break;
            }
            slot_filled[min_slot] = true;
            assignment[min_index] = min_slot;
        }
        let original = std::mem::replace(children, [u32::MAX; 8]);
        for c in 0..count {
            children[assignment[c]] = original[c];
        }
    }

    fn push_primitives(&self, id: usize, prims: &mut Vec<u32>) -> u32 {
        let node = &self.nodes[id];
        if node.is_leaf() {
            let first = node.first_index as usize;
            prims.extend_from_slice(
                &self.primitive_indices[first..first + node.prim_count as usize],
            );
            return node.prim_count;
        }
        self.push_primitives(node.first_index as usize, prims)
            + self.push_primitives(node.first_index as usize + 1, prims)
    }

    /// The wide subtree rooted at BVH2 node `id`, emitted on its own: root at
    /// 0, then the depth-first layout of obvhs (a node's internal children
    /// contiguous, allocated when the node is emitted).
    fn subtree(&self, id: usize, depth: u32) -> Out {
        let mut out = Out::default();
        out.nodes.push(CwBvhNode::default());
        out.children.push(Children::default());
        self.emit(&mut out, 0, id, depth);
        out
    }

    fn emit(&self, out: &mut Out, slot: usize, id: usize, depth: u32) {
        let aabb = self.nodes[id].aabb();
        let mut node = out.nodes[slot];
        let mut children = [u32::MAX; 8];
        let mut count = 0;
        self.children(id, &mut children, &mut count, 0);
        // The reciprocal of the quantization grid's step, when quantizing.
        let rcp_e: Option<Vec3A> = match self.emission {
            #[cfg(test)]
            Emission::Cwbvh => {
                self.order_children(id, &mut children, count);
                node.p = aabb.min.into();
                let e = ((aabb.max - aabb.min).max(Vec3A::splat(1e-20)) * DENOM)
                    .log2()
                    .ceil()
                    .exp2();
                let eb: UVec3 = UVec3::new(e.x.to_bits(), e.y.to_bits(), e.z.to_bits()) >> 23;
                node.e = [eb.x as u8, eb.y as u8, eb.z as u8];
                Some(1.0 / e)
            }
            Emission::Wide => None,
        };

        node.imask = 0;
        node.primitive_base_idx = out.prims.len() as u32;
        node.child_base_idx = out.nodes.len() as u32;
        let mut internal = 0;
        let mut num_primitives = 0u32;
        for (i, &child) in children.iter().enumerate() {
            if child == u32::MAX {
                continue;
            }
            let child_aabb = self.nodes[child as usize].aabb();
            out.children[slot].boxes[i] = *child_aabb;
            if let Some(rcp_e) = rcp_e {
                let lo = ((child_aabb.min - aabb.min) * rcp_e)
                    .floor()
                    .clamp(Vec3A::ZERO, Vec3A::splat(255.0));
                let hi = ((child_aabb.max - aabb.min) * rcp_e)
                    .ceil()
                    .clamp(Vec3A::ZERO, Vec3A::splat(255.0));
                node.child_min_x[i] = lo.x as u8;
                node.child_min_y[i] = lo.y as u8;
                node.child_min_z[i] = lo.z as u8;
                node.child_max_x[i] = hi.x as u8;
                node.child_max_y[i] = hi.y as u8;
                node.child_max_z[i] = hi.z as u8;
            }
            if kind(self.decision(child as usize, 0)) == INTERNAL {
                node.imask |= 1 << i;
                node.child_meta[i] = (24 + i as u8) | 0b0010_0000;
                internal += 1;
            } else {
                let n = self.push_primitives(child as usize, &mut out.prims);
                debug_assert!((1..=4).contains(&n), "leaf of {n} primitives");
                out.children[slot].leaves[i] = (num_primitives as u8, n as u8);
                // Unary primitive count in the top 3 bits, offset below.
                node.child_meta[i] = num_primitives as u8 | ((((1u32 << n.min(3)) - 1) << 5) as u8);
                num_primitives += n;
            }
        }
        let base = out.nodes.len();
        out.nodes.resize(base + internal, CwBvhNode::default());
        out.children.resize(base + internal, Children::default());
        out.nodes[slot] = node;

        let inner = children
            .iter()
            .enumerate()
            .filter(|&(i, _)| node.imask & (1 << i) != 0)
            .map(|(_, &c)| c as usize);
        if depth < PAR_DEPTH_EMIT {
            let ids: Vec<usize> = inner.collect();
            let subs: Vec<Out> = ids
                .par_iter()
                .map(|&c| self.subtree(c, depth + 1))
                .collect();
            for (k, sub) in subs.into_iter().enumerate() {
                splice(out, base + k, sub);
            }
        } else {
            // Each inner child's children and their decisions, read when
            // that child is emitted: after its elder siblings' subtrees.
            for c in inner.clone() {
                let first = self.nodes[c].first_index as usize;
                crate::bvh::prefetch(&self.nodes[first]);
                crate::bvh::prefetch(&self.decisions[first]);
            }
            for (k, c) in inner.enumerate() {
                self.emit(out, base + k, c, depth + 1);
            }
        }
    }
}

/// Appends a separately emitted subtree as if it had been emitted in place:
/// its root goes to `slot`, its other nodes (local index l ≥ 1) to
/// `len + l − 1`, its primitives after the current ones.
fn splice(out: &mut Out, slot: usize, sub: Out) {
    let node_base = out.nodes.len() as u32;
    let prim_base = out.prims.len() as u32;
    let fix = |mut n: CwBvhNode| {
        n.child_base_idx = node_base + n.child_base_idx - 1;
        n.primitive_base_idx += prim_base;
        n
    };
    out.nodes[slot] = fix(sub.nodes[0]);
    out.nodes.extend(sub.nodes[1..].iter().map(|&n| fix(n)));
    out.children[slot] = sub.children[0];
    out.children.extend_from_slice(&sub.children[1..]);
    out.prims.extend_from_slice(&sub.prims);
}
