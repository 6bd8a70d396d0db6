//! The binary tree the build passes along (PLOC → reinsertion → wide
//! conversion): obvhs' `Bvh2` layout, node for node, in 32-byte nodes instead
//! of obvhs' 48-byte `Bvh2Node`, stored so that the two children of every
//! inner node share one 64-byte cache line.
//!
//! Layout (obvhs' `Bvh2`, which PLOC builds and the reinsertion keeps): `2n − 1`
//! nodes, the root at 0, the children of an inner node adjacent at
//! `first_index` (odd) and `first_index + 1`; a leaf's `first_index` indexes
//! `primitive_indices`. Node `i` is stored at position `i + 1` of an array of
//! 64-byte-aligned pairs, so the pair `(2k − 1, 2k)` is exactly line `k`.
//!
//! Why (issue 5, "build no slower than Embree"): on the 10⁶-triangle sphere
//! the BVH2 has 2.1 M nodes, 100 MB in obvhs' layout against 67 MB here; on
//! this VM every page touched for the first time costs ≈ 2.5 µs, and PLOC's
//! merges took ≈ 41 k page faults. And the reinsertion's searches and the
//! conversion's two walks read sibling pairs in random order: one line per
//! pair here, two or three in obvhs' layout. Measurements: `build.rs`.
//!
//! Each box keeps its `Vec3A` lanes; the primitive count and first index
//! ride in the w lanes as bits, with bit 30 flipped so that small integers are
//! normal floats, not denormals: the searches compute their half areas in all
//! four lanes, and a denormal operand costs a microcode assist (`reinsert.rs`
//! measured 3.4× slower searches with the raw bits).

use bytemuck::{Pod, Zeroable};
use glam::{Vec3A, Vec4};
use obvhs::{
    aabb::Aabb,
    bvh2::{Bvh2, node::Bvh2Node},
};

/// Flipped in both stored words (module doc).
const FLIP: u32 = 1 << 30;

/// One BVH2 node: its box, primitive count (0: inner node) and first index.
#[derive(Clone, Copy, Default, Pod, Zeroable)]
#[repr(C, align(32))]
pub(crate) struct Node {
    min: Vec4,
    max: Vec4,
}

impl Node {
    #[inline(always)]
    pub(crate) fn new(aabb: &Aabb, prim_count: u32, first_index: u32) -> Self {
        Node {
            min: aabb.min.extend(f32::from_bits(prim_count ^ FLIP)),
            max: aabb.max.extend(f32::from_bits(first_index ^ FLIP)),
        }
    }

    /// The box (its w lanes hold the words: arithmetic on them is harmless,
    /// they are normal floats, and `Aabb`'s comparisons read x, y, z only).
    #[inline(always)]
    pub(crate) fn aabb(&self) -> Aabb {
        Aabb::new(Vec3A::from_vec4(self.min), Vec3A::from_vec4(self.max))
    }

    #[inline(always)]
    pub(crate) fn prim_count(&self) -> u32 {
        self.min.w.to_bits() ^ FLIP
    }

    #[inline(always)]
    pub(crate) fn first_index(&self) -> u32 {
        self.max.w.to_bits() ^ FLIP
    }

    #[inline(always)]
    pub(crate) fn is_leaf(&self) -> bool {
        self.prim_count() != 0
    }

    /// Keeps the words, replaces the box.
    #[inline(always)]
    pub(crate) fn set_aabb(&mut self, aabb: &Aabb) {
        *self = Node::new(aabb, self.prim_count(), self.first_index());
    }

    /// An inner node with children at `first`, `first + 1`, its box kept.
    #[inline(always)]
    pub(crate) fn make_inner(&mut self, first: u32) {
        *self = Node::new(&self.aabb(), 0, first);
    }

    /// The same node in obvhs' layout.
    pub(crate) fn to_obvhs(self) -> Bvh2Node {
        let a = self.aabb();
        let aabb = Aabb::new(
            Vec3A::new(a.min.x, a.min.y, a.min.z),
            Vec3A::new(a.max.x, a.max.y, a.max.z),
        );
        Bvh2Node::new(aabb, self.prim_count(), self.first_index())
    }

    pub(crate) fn from_obvhs(n: &Bvh2Node) -> Self {
        Node::new(n.aabb(), n.prim_count, n.first_index)
    }

    /// The other child of `id`'s parent (obvhs' `Bvh2Node::get_sibling_id`).
    #[inline(always)]
    pub(crate) fn sibling(id: usize) -> usize {
        Bvh2Node::get_sibling_id(id)
    }
}

/// Two nodes, one cache line.
#[derive(Clone, Copy, Default, Pod, Zeroable)]
#[repr(C, align(64))]
struct Pair([Node; 2]);

/// The BVH2 of the build (module doc).
#[derive(Clone)]
pub(crate) struct Tree {
    /// Node `i` at position `i + 1`.
    pairs: Vec<Pair>,
    len: usize,
    pub(crate) primitive_indices: Vec<u32>,
    /// Each node's parent (the root's: 0); empty until someone needs them.
    pub(crate) parents: Vec<u32>,
    /// obvhs' `Bvh2::max_depth`: a bound on the tree's depth for search stacks.
    pub(crate) max_depth: usize,
}

impl Default for Tree {
    fn default() -> Self {
        Tree::with_len(0)
    }
}

impl Tree {
    /// `2n − 1` zeroed nodes (none for `n = 0`).
    pub(crate) fn zeroed(prims: usize) -> Self {
        Self::with_len((2 * prims).saturating_sub(1))
    }

    /// `len` zeroed nodes, from zeroed memory (fresh pages are not written
    /// twice).
    fn with_len(len: usize) -> Self {
        Tree {
            pairs: bytemuck::zeroed_vec((len + 1).div_ceil(2).max(1)),
            len,
            primitive_indices: Vec::new(),
            parents: Vec::new(),
            max_depth: obvhs::bvh2::DEFAULT_MAX_STACK_DEPTH,
        }
    }

    #[inline(always)]
    pub(crate) fn nodes(&self) -> &[Node] {
        &bytemuck::cast_slice::<Pair, Node>(&self.pairs)[1..1 + self.len]
    }

    #[inline(always)]
    pub(crate) fn nodes_mut(&mut self) -> &mut [Node] {
        self.split_mut().0
    }

    /// The nodes and the parent links, both writable.
    #[inline(always)]
    pub(crate) fn split_mut(&mut self) -> (&mut [Node], &mut [u32]) {
        let nodes = &mut bytemuck::cast_slice_mut::<Pair, Node>(&mut self.pairs)[1..1 + self.len];
        (nodes, &mut self.parents)
    }

    /// The parent links from the nodes (obvhs' `Bvh2::compute_parents`) if
    /// there are none (obvhs' `init_parents_if_uninit`).
    pub(crate) fn init_parents_if_uninit(&mut self) {
        if !self.parents.is_empty() {
            return;
        }
        let mut parents = vec![0u32; self.len];
        for (i, n) in self.nodes().iter().enumerate() {
            if !n.is_leaf() {
                let first = n.first_index() as usize;
                parents[first] = i as u32;
                parents[first + 1] = i as u32;
            }
        }
        self.parents = parents;
    }

    /// obvhs' `Bvh2` with the same nodes, primitive indices, parent links
    /// and depth bound.
    pub(crate) fn to_obvhs(&self) -> Bvh2 {
        Bvh2 {
            nodes: self.nodes().iter().map(|n| n.to_obvhs()).collect(),
            primitive_indices: self.primitive_indices.clone(),
            parents: self.parents.clone(),
            max_depth: self.max_depth,
            ..Bvh2::default()
        }
    }

    /// The tree of obvhs' `bvh` (the presets that build with obvhs' PLOC).
    pub(crate) fn from_obvhs(bvh: &Bvh2) -> Self {
        let mut tree = Tree::with_len(bvh.nodes.len());
        for (d, s) in tree.nodes_mut().iter_mut().zip(&bvh.nodes) {
            *d = Node::from_obvhs(s);
        }
        tree.primitive_indices = bvh.primitive_indices.clone();
        tree.parents = bvh.parents.clone();
        tree.max_depth = bvh.max_depth;
        tree
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Words and boxes survive the encoding, including the values that would
    /// be denormal or special without the flip.
    #[test]
    fn node_round_trip() {
        let aabb = Aabb::new(Vec3A::new(-1.0, 0.0, 2.5), Vec3A::new(3.0, 0.5, 7.0));
        for (count, first) in [(0, 0), (1, 0), (4, 7), (0, u32::MAX), (u32::MAX, 1 << 30)] {
            let n = Node::new(&aabb, count, first);
            assert_eq!((n.prim_count(), n.first_index()), (count, first));
            assert_eq!(n.is_leaf(), count != 0);
            assert_eq!(n.aabb(), aabb);
            let o = n.to_obvhs();
            assert_eq!((o.prim_count, o.first_index), (count, first));
            assert_eq!(o.aabb(), &aabb);
            let back = Node::from_obvhs(&o);
            assert_eq!(bytemuck::bytes_of(&back), bytemuck::bytes_of(&n));
        }
        // Small words are normal floats in the lanes.
        let n = Node::new(&aabb, 3, 5);
        assert!(n.min.w.is_normal() && n.max.w.is_normal());
    }

    /// Every sibling pair `(2k − 1, 2k)` sits in one 64-byte line.
    #[test]
    fn pairs_share_a_line() {
        for prims in [1, 2, 3, 10, 1000] {
            let tree = Tree::zeroed(prims);
            let nodes = tree.nodes();
            assert_eq!(nodes.len(), 2 * prims - 1);
            for first in (1..nodes.len()).step_by(2) {
                let a = &nodes[first] as *const Node as usize;
                assert_eq!(a % 64, 0, "{prims} primitives, pair at {first}");
            }
        }
        assert!(Tree::zeroed(0).nodes().is_empty());
    }
}
