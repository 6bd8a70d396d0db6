//! The emission into obvhs' `CwBvh` format, from the same dynamic program:
//! with [`Emission::Cwbvh`] the same nodes, bit for bit, as obvhs'
//! `bvh2_to_cwbvh` (the test `matches_obvhs_converter` checks it); with
//! [`Emission::Wide`] the tree [`super::bvh2_to_wide`] writes, in CWBVH form
//! (the tests compare the two). Tests only: the renderer reads the wide
//! layout.

use glam::{UVec3, Vec3A};
use obvhs::{
    aabb::Aabb,
    cwbvh::{CwBvh, node::CwBvhNode},
};
use rayon::iter::{IntoParallelRefIterator, ParallelIterator};

use super::{Converter, Counts, INTERNAL, LeafCost, Tree, kind};

/// Cost of a primitive relative to a node, as in obvhs.
pub(crate) const PRIM_COST: f32 = 0.3;
/// 1/255: 8-bit child box quantization.
const DENOM: f32 = 1.0 / 255.0;
/// Wide depth above which the emission forks (up to 8² subtrees), each
/// subtree emitted into its own arrays and spliced.
const PAR_DEPTH_EMIT: u32 = 2;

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

/// What the emission writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Emission {
    /// obvhs' CWBVH exactly: each child in the slot of the octant its
    /// centroid lies in (greedy assignment; obvhs' ordered traversal relies
    /// on it) and 8-bit child boxes.
    Cwbvh,
    /// The children as the BVH2 yields them and no quantized boxes, as
    /// [`super::bvh2_to_wide`]: the traversal of `bvh.rs` orders children by
    /// entry distance per ray and tests the exact boxes, so neither would buy
    /// it anything. (The octant assignment, an 8×8 cost table per node, alone
    /// was ~30 of the 100 ms of emission on 10⁶ triangles.)
    Wide,
}

pub(crate) fn bvh2_to_cwbvh(
    bvh2: &Tree,
    max_prims_per_leaf: u32,
    leaf_cost: LeafCost,
    emission: Emission,
) -> Converted {
    if bvh2.nodes().is_empty() {
        return Converted {
            cwbvh: CwBvh::default(),
            children: Vec::new(),
        };
    }
    let conv = Converter::new(bvh2, max_prims_per_leaf, leaf_cost);
    conv.cost::<Counts>(0, 0);
    let out = Emitter {
        conv: &conv,
        emission,
    }
    .subtree(0, 0);
    Converted {
        cwbvh: CwBvh {
            nodes: out.nodes,
            primitive_indices: out.prims,
            total_aabb: *bvh2.nodes()[0].to_obvhs().aabb(),
            exact_node_aabbs: None,
            uses_spatial_splits: false,
        },
        children: out.children,
    }
}

struct Emitter<'a> {
    conv: &'a Converter<'a>,
    emission: Emission,
}

impl Emitter<'_> {
    /// Children in the octant order of their centroids (greedy assignment).
    fn order_children(&self, id: usize, children: &mut [u32; 8], count: usize) {
        let nodes = self.conv.nodes;
        let p = nodes[id].aabb().center();
        let directions: [Vec3A; 8] = std::array::from_fn(|s| {
            let sign = |bit: usize| if s & bit != 0 { -1.0 } else { 1.0 };
            Vec3A::new(sign(0b100), sign(0b010), sign(0b001))
        });
        let mut cost = [[f32::MAX; 8]; 8];
        for (s, d) in directions.iter().enumerate() {
            for c in 0..count {
                let v = nodes[children[c] as usize].aabb().center() - p;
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
        let conv = self.conv;
        let aabb = conv.nodes[id].aabb();
        let mut node = out.nodes[slot];
        let mut children = [u32::MAX; 8];
        let mut count = 0;
        conv.children(id, &mut children, &mut count, 0);
        // The reciprocal of the quantization grid's step, when quantizing.
        let rcp_e: Option<Vec3A> = match self.emission {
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
            let child_aabb = conv.nodes[child as usize].aabb();
            out.children[slot].boxes[i] = child_aabb;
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
            if kind(conv.decision(child as usize, 0)) == INTERNAL {
                node.imask |= 1 << i;
                node.child_meta[i] = (24 + i as u8) | 0b0010_0000;
                internal += 1;
            } else {
                let before = out.prims.len();
                conv.primitives(child as usize, &mut |p| out.prims.push(p));
                let n = (out.prims.len() - before) as u32;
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
