//! Reinsertion optimizer: D. Meister and J. Bittner, "Parallel Reinsertion for
//! Bounding Volume Hierarchy Optimization", Computer Graphics Forum 37(2)
//! (Eurographics 2018), <https://meistdan.github.io/publications/prbvh/paper.pdf>,
//! as obvhs 0.4 runs it (`bvh2::reinsertion::ReinsertionOptimizer::run(bvh,
//! ratio, None)`, after A. Pérard-Gayot's `bvh` v2 `reinsertion_optimizer.h`):
//! each pass takes the largest nodes by half area among the first `2k` nodes of
//! the array as candidates, finds for each in parallel the move (remove the
//! node and its parent, reinsert it as the sibling of another node) that
//! decreases the tree's total half area the most, then applies the moves in
//! order of decreasing gain, skipping any that touches a node an earlier move
//! of the pass touched (§3.3, "conflicts"). The passes shrink the batch by the
//! ratios 1, 1/3, 1/5 … 1/31 of `ratio · nodes`, as obvhs does.
//!
//! The output is obvhs' tree, node for node (the tests compare every node's
//! bits, the primitive indices and the parent links): the same candidates in
//! the same order (the same `rdst` radix sort of the same keys: its order of
//! equal keys is its own, not a stable one, and decides the batch and, through
//! the order of the moves, which of two equal-gain conflicting moves wins; a
//! stable sort of either changes the tree, tested), the same float operations
//! in the same order, the same sort of the moves. What differs is the work
//! around the algorithm:
//! - obvhs' search stack (`fast_stack!`, 2 · `max_depth` entries: 192 for our
//!   trees) is a fresh array zero-filled (1.5 KB) for each of the
//!   ≈ 2.4 · ratio · nodes searches; here each rayon worker reuses one
//!   (`for_each_init`), with the same bounded-stack behaviour (see [`Stack`]);
//! - obvhs clears the whole `touched` array (one flag per node) before each of
//!   the 16 passes; here only the flags the last pass set are cleared;
//! - the candidates' half areas are computed in parallel;
//! - the search ([`find_reinsertion_fast`]) visits obvhs' nodes in obvhs'
//!   order with obvhs' comparisons, but does not push the children that
//!   obvhs' pop would prune anyway (the pruning test already holds at the
//!   push, and the best gain only grows), and visits the second child
//!   directly instead of pushing and popping it; where obvhs' bounded stack
//!   could overflow it defers to the exact port ([`find_reinsertion_exact`]);
//!   a visited node's two half areas (with and without `A`) are computed in
//!   two SIMD lanes at once ([`merged_and_own`]).
//!
//! 2026-12-25 (helper-30), the fast search: callgrind, sphere-1m Medium, 1
//! thread: the 248,308 searches 700.6 M → 481.3 M instructions (2,822 →
//! 1,938 per search; of obvhs' 13.0 M pops, 8.2 M were pruned at once, and
//! 4.8 M nodes are evaluated), the whole `optimize` 795.7 M → 576.4 M, the
//! whole `render info` 2,886.9 M → 2,703.8 M. Timed (temporary `Instant`s,
//! 10 alternating rounds, load 5–7 from other builds and benchmarks: noisy),
//! the searches best / median 67.6 / 98.0 → 59.8 / 79.8 ms on 1 thread,
//! 57.6 / 98.4 → 47.1 / 82.2 ms on 2. Then the two lanes: searches
//! 481.3 M → 463.2 M instructions (1,865 per search; `optimize` 558.3 M,
//! `render info` 2,685.7 M); 12 alternating rounds of the first binary, the
//! previous and this: best / median 68.0 / 83.0, 61.3 / 69.7, 53.5 /
//! 68.2 ms on 1 thread (a slow state of the machine), 30.3 / 36.2, 26.2 /
//! 29.9, 24.3 / 29.6 ms on 2 (a fast one); the whole reinsertion 38.0 /
//! 44.1 → 31.5 / 37.6 ms on 2. Also tried: at most 256 searches per rayon job
//! (`with_max_len`, against the end-of-pass idling of rayon's ≈ 4 pieces per
//! pass on 2 threads): faster in 10 of 20 alternating rounds, dropped.
//! `render info` build_seconds (2 threads, 12 alternating rounds, load ~2):
//! best / median 222.1 / 284.9 → 205.7 / 258.6 ms, faster in 8 of 12.
//! Tried and dropped on the way: computing
//! each pushed pair's four half areas at the push in SSE lanes, as ideas go:
//! it evaluates every pushed node, pruned or not (2.6× the evaluations),
//! 971 M instructions. The trees are obvhs' (the tests) and the `render
//! rays` hit files byte-identical (sphere, bunny, random rays).
//!
//! Measured (sphere-1m, 2 threads, load ~5): parent links 15 ms (obvhs'
//! parallel `init_parents`; since 2026-12-24 our PLOC writes them during its
//! merges, and `init_parents_if_uninit` finds them there), candidates 9 ms
//! (most of it `rdst`), searches 63–72 ms, sort of the moves 1 ms, applying
//! them 2 ms (serial). Tried and dropped then: running the passes on a 32-byte
//! copy of the nodes with each pair of siblings in one cache line (the search
//! is a tree walk). Copying the
//! nodes in and out cost 70 + 30 ms at load 5 (fresh pages), more than the
//! searches gained. Since 2026-12-25 PLOC writes that layout itself
//! ([`super::tree`]: no copy), and the passes run on it. On the way: with the primitive count and first index as
//! raw bits in the boxes' w lanes (as `ploc.rs`' clusters, where the same
//! flip measured no faster: its cost arithmetic does not hit it), the searches ran
//! 3.4× slower — the compiler computes the diagonals and half areas in all
//! four SIMD lanes, the small integers are denormal floats, and each
//! operation on them takes a microcode assist (`perf`: two thirds of the
//! samples on one `mulps` and one `addps`; zeroing the lanes first does not
//! help, the compiler drops it as dead). Flipping bit 30 of the stored words
//! (normal floats) removed it.

use glam::Vec4;
use obvhs::{aabb::Aabb, bvh2::node::Bvh2Node};
use rayon::{
    iter::{
        IndexedParallelIterator, IntoParallelRefIterator, IntoParallelRefMutIterator,
        ParallelIterator,
    },
    slice::ParallelSliceMut,
};
use rdst::{RadixKey, RadixSort};

use super::tree::{Node, Tree};

/// Reinsertion of `bvh` with batch ratio `batch_size_ratio` (the fraction of
/// the nodes that are candidates in the first pass), obvhs'
/// `ReinsertionOptimizer::default().run(bvh, batch_size_ratio, None)`.
pub(crate) fn optimize(bvh: &mut Tree, batch_size_ratio: f32) {
    if bvh.nodes().is_empty() || bvh.nodes()[0].is_leaf() || batch_size_ratio <= 0.0 {
        return;
    }
    bvh.init_parents_if_uninit();
    let mut state = Passes {
        candidates: Vec::new(),
        reinsertions: Vec::new(),
        touched: vec![false; bvh.nodes().len()],
        touched_ids: Vec::new(),
    };
    // obvhs' default ratio sequence: 1/1, 1/3, … 1/31 of the first batch,
    // "focusing more reinsertion time at the top of the bvh".
    for n in (1..32).step_by(2) {
        let ratio = 1.0 / n as f32;
        let batch_size = (((bvh.nodes().len() as f32 * batch_size_ratio) * ratio) as usize).max(1);
        let node_count = bvh.nodes().len().min(batch_size + 1);
        state.find_candidates(bvh, node_count);
        state.optimize_candidates(bvh, node_count - 1);
    }
}

/// The buffers of the passes, reused from pass to pass.
struct Passes {
    candidates: Vec<Candidate>,
    reinsertions: Vec<Reinsertion>,
    /// Per node: touched by a move applied in this pass.
    touched: Vec<bool>,
    /// The nodes whose `touched` flag is set.
    touched_ids: Vec<u32>,
}

impl Passes {
    /// The `node_count · 2 − 1` nodes after the root, largest half area first
    /// (obvhs: "takes the first node_count*2 nodes in the bvh and sorts them by
    /// their half area", instead of the paper's selection over all nodes).
    fn find_candidates(&mut self, bvh: &Tree, node_count: usize) {
        let end = bvh.nodes().len().min(node_count * 2);
        bvh.nodes()[1..end]
            .par_iter()
            .enumerate()
            .map(|(i, node)| Candidate {
                node_id: i as u32 + 1,
                cost: node.aabb().half_area(),
            })
            .collect_into_vec(&mut self.candidates);
        self.candidates.radix_sort_unstable();
    }

    /// Finds the best move of each of the first `count` candidates (in
    /// parallel) and applies them, best first, skipping conflicts.
    fn optimize_candidates(&mut self, bvh: &mut Tree, count: usize) {
        for &id in &self.touched_ids {
            self.touched[id as usize] = false;
        }
        self.touched_ids.clear();

        let capacity = stack_capacity(bvh.max_depth * 2);
        let candidates = &self.candidates[..count];
        self.reinsertions.resize(count, Reinsertion::default());
        let (nodes, parents) = (bvh.nodes(), &bvh.parents[..]);
        self.reinsertions
            .par_iter_mut()
            .zip(candidates.par_iter())
            .for_each_init(
                || Search::new(capacity),
                |search, (reinsertion, candidate)| {
                    *reinsertion =
                        find_reinsertion(nodes, parents, candidate.node_id as usize, search)
                },
            );
        // The same sort as obvhs (rayon's pdqsort; its order of equal gains
        // is part of the result). `area_diff` is never NaN (it starts at 0 and
        // only takes values that compare greater), so the comparison is total.
        self.reinsertions.par_sort_unstable_by(|a, b| {
            b.area_diff
                .partial_cmp(&a.area_diff)
                .unwrap_or(std::cmp::Ordering::Equal)
        });

        for reinsertion in &self.reinsertions {
            // Sorted by decreasing gain: the rest gain nothing.
            if reinsertion.area_diff <= 0.0 {
                break;
            }
            let (from, to) = (reinsertion.from as usize, reinsertion.to as usize);
            let conflicts = [
                to,
                from,
                Node::sibling(from),
                bvh.parents[to] as usize,
                bvh.parents[from] as usize,
            ];
            if conflicts.iter().any(|&i| self.touched[i]) {
                continue;
            }
            for &i in &conflicts {
                if !std::mem::replace(&mut self.touched[i], true) {
                    self.touched_ids.push(i as u32);
                }
            }
            reinsert_node(bvh, from, to);
        }
    }
}

/// A move: node `from` becomes the sibling of node `to`, decreasing the sum
/// of the inner nodes' half areas by `area_diff`.
#[derive(Default, Clone, Copy)]
struct Reinsertion {
    from: u32,
    to: u32,
    area_diff: f32,
}

/// A candidate node and its half area, laid out and keyed as obvhs' so that
/// the radix sort orders them, ties included, the same way.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    node_id: u32,
    cost: f32,
}

impl RadixKey for Candidate {
    const LEVELS: usize = 4;

    /// Decreasing cost: the key is `-cost`.
    #[inline]
    fn get_level(&self, level: usize) -> u8 {
        (-self.cost).get_level(level)
    }
}

/// The capacity of obvhs' search stack for `size = 2 · max_depth` entries:
/// `fast_stack!((f32, u32), (96, 192), size, …)` takes an array of 96 or 192
/// entries, the first that holds `size`, or else a `Vec` of `size`.
fn stack_capacity(size: usize) -> Capacity {
    match size {
        s if s <= 96 => Capacity::Saturating(96),
        s if s <= 192 => Capacity::Saturating(192),
        s => Capacity::Growing(s),
    }
}

/// How a full search stack behaves.
#[derive(Clone, Copy)]
enum Capacity {
    /// obvhs' array stack: `push` stops advancing at the last slot and
    /// overwrites it (`index = min(index + 1, N − 1)`). Never reached on a tree
    /// of depth below `N − 1`; reproduced so the result is the same even then.
    Saturating(usize),
    /// obvhs' heap stack of this capacity panics when full; this one grows.
    Growing(usize),
}

/// The depth-first search stack of [`find_reinsertion`]: (area decrease so
/// far, node id), reused across searches.
struct Stack {
    data: Vec<(f32, u32)>,
    len: usize,
    /// For `Saturating(n)`: `n − 1`; for `Growing`: unbounded.
    last: usize,
}

impl Stack {
    fn new(capacity: Capacity) -> Self {
        let (n, last) = match capacity {
            Capacity::Saturating(n) => (n, n - 1),
            Capacity::Growing(n) => (n, usize::MAX),
        };
        Stack {
            data: vec![(0.0, 0); n],
            len: 0,
            last,
        }
    }

    #[inline(always)]
    fn push(&mut self, v: (f32, u32)) {
        if self.len == self.data.len() {
            self.data.push(v);
        } else {
            self.data[self.len] = v;
        }
        self.len = (self.len + 1).min(self.last);
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<(f32, u32)> {
        self.len = self.len.checked_sub(1)?;
        Some(self.data[self.len])
    }
}

/// The search state of one rayon worker, reused across searches.
struct Search {
    /// [`find_reinsertion_fast`]'s stack.
    stack: Vec<Pending>,
    /// The deepest level below a search's starting node at which obvhs'
    /// stack cannot overflow (see [`find_reinsertion_fast`]).
    depth_limit: u32,
    /// obvhs' stack, for [`find_reinsertion_exact`].
    exact: Stack,
}

impl Search {
    fn new(capacity: Capacity) -> Self {
        let (n, depth_limit) = match capacity {
            Capacity::Saturating(n) => (n, n.saturating_sub(3) as u32),
            Capacity::Growing(n) => (n, u32::MAX),
        };
        Search {
            stack: Vec::with_capacity(n),
            depth_limit,
            exact: Stack::new(capacity),
        }
    }
}

/// A node [`find_reinsertion_fast`] will visit: obvhs' stack entry (decrease
/// so far, node id) and the node's depth below the search's starting node.
#[derive(Clone, Copy)]
struct Pending {
    area_diff: f32,
    id: u32,
    depth: u32,
}

/// `(SA(node ∪ A), SA(node))` for the box `A` in `a_min`, `a_max`: obvhs'
/// `node.union(A).half_area()` and `node.half_area()`, the same operations
/// on the same operands (`minps`/`maxps` with the node first, as glam's;
/// `(dx + dy)·dz + dx·dy`, no FMA), in two lanes at once.
#[inline(always)]
fn merged_and_own(node: &Node, a_min: Vec4, a_max: Vec4) -> (f32, f32) {
    let [min, max]: [Vec4; 2] = bytemuck::cast(*node);
    let du = max.max(a_max) - min.min(a_min);
    let dn = max - min;
    let dx = Vec4::new(du.x, dn.x, 0.0, 0.0);
    let dy = Vec4::new(du.y, dn.y, 0.0, 0.0);
    let dz = Vec4::new(du.z, dn.z, 0.0, 0.0);
    let half_area = (dx + dy) * dz + dx * dy;
    (half_area.x, half_area.y)
}

/// The best move of node `node_id`: [`find_reinsertion_exact`]'s result,
/// found with less work, or the exact search's when the fast one cannot
/// vouch for it.
fn find_reinsertion(
    nodes: &[Node],
    parents: &[u32],
    node_id: usize,
    search: &mut Search,
) -> Reinsertion {
    find_reinsertion_fast(nodes, parents, node_id, search)
        .unwrap_or_else(|| find_reinsertion_exact(nodes, parents, node_id, &mut search.exact))
}

/// [`find_reinsertion_exact`]'s walk without the stack traffic that cannot
/// change its result:
/// - obvhs pushes both children of every inner node it visits, with the same
///   decrease `child_area`, and its pop skips an entry if
///   `child_area − SA(A) <= best` (the best decrease so far). `best` never
///   decreases, so when the test holds already at the push, both pops will
///   skip: the children are not pushed (the same test, same operands, so NaN
///   behaves as in obvhs: not pruned);
/// - the second child, which obvhs pops right after pushing it, is visited
///   directly, without its pop test (it just passed it with the same `best`).
///
/// The nodes visited, their order and the comparisons on them are obvhs'.
/// What obvhs' bounded stack would do differently is lose pushes when full;
/// it holds at most `D + 2` entries while the deepest pushed node is `D`
/// levels below the start (one pending sibling per level, two at the top),
/// so `None` (let the exact search decide) if a visited inner node's
/// children lie deeper than `depth_limit` (`capacity − 3`; never on our
/// trees, whose depth is far below obvhs' 96-level bound).
fn find_reinsertion_fast(
    nodes: &[Node],
    parents: &[u32],
    node_id: usize,
    search: &mut Search,
) -> Option<Reinsertion> {
    let (stack, depth_limit) = (&mut search.stack, search.depth_limit);
    let mut best = Reinsertion {
        from: node_id as u32,
        to: 0,
        area_diff: 0.0,
    };
    let aabb = nodes[node_id].aabb();
    let [a_min, a_max]: [Vec4; 2] = bytemuck::cast(nodes[node_id]);
    let node_area = aabb.half_area();
    let mut up = Ancestors::new(nodes, parents, node_id);
    stack.clear();
    loop {
        let mut next = Some(Pending {
            area_diff: up.area_diff,
            id: up.sibling_id as u32,
            depth: 0,
        });
        // Whether `next` still has its pop test to pass.
        let mut test = true;
        while let Some(top) = next {
            if test && top.area_diff - node_area <= best.area_diff {
                next = stack.pop();
                continue;
            }
            let dst = &nodes[top.id as usize];
            let (merged_area, own_area) = merged_and_own(dst, a_min, a_max);
            let reinsert_area = top.area_diff - merged_area;
            if reinsert_area > best.area_diff {
                best.to = top.id;
                best.area_diff = reinsert_area;
            }
            if !dst.is_leaf() {
                let depth = top.depth + 1;
                if depth > depth_limit {
                    return None;
                }
                let child_area = reinsert_area + own_area;
                // obvhs' pop test, as written (NaN: not pruned).
                let pruned = child_area - node_area <= best.area_diff;
                if !pruned {
                    let first = dst.first_index();
                    stack.push(Pending {
                        area_diff: child_area,
                        id: first,
                        depth,
                    });
                    next = Some(Pending {
                        area_diff: child_area,
                        id: first + 1,
                        depth,
                    });
                    test = false;
                    continue;
                }
            }
            next = stack.pop();
            test = true;
        }
        if !up.step(nodes, parents) {
            break;
        }
    }
    Some(unless_in_place(best, parents))
}

/// The climb of a search from its node `A` to the root (obvhs'
/// `find_reinsertion`'s outer loop): at each ancestor `P_i`, the subtree of
/// its other child is searched with the decrease `area_diff` so far (see
/// [`find_reinsertion_exact`]).
struct Ancestors {
    parent_id: usize,
    pivot_id: usize,
    /// The root of the subtree to search next.
    sibling_id: usize,
    pivot_bbox: Aabb,
    area_diff: f32,
}

impl Ancestors {
    #[inline(always)]
    fn new(nodes: &[Node], parents: &[u32], node_id: usize) -> Self {
        let parent_id = parents[node_id] as usize;
        let sibling_id = Node::sibling(node_id);
        Ancestors {
            parent_id,
            pivot_id: parent_id,
            sibling_id,
            pivot_bbox: nodes[sibling_id].aabb(),
            area_diff: nodes[parent_id].aabb().half_area(),
        }
    }

    /// Moves up one ancestor; `false` once the root's subtree was searched.
    #[inline(always)]
    fn step(&mut self, nodes: &[Node], parents: &[u32]) -> bool {
        if self.pivot_id != self.parent_id {
            self.pivot_bbox = self.pivot_bbox.union(&nodes[self.sibling_id].aabb());
            self.area_diff += nodes[self.pivot_id].aabb().half_area() - self.pivot_bbox.half_area();
        }
        if self.pivot_id == 0 {
            return false;
        }
        self.sibling_id = Node::sibling(self.pivot_id);
        self.pivot_id = parents[self.pivot_id] as usize;
        true
    }
}

/// `best`, or no move when it would put the node beside its own sibling or
/// parent, where it already is.
fn unless_in_place(best: Reinsertion, parents: &[u32]) -> Reinsertion {
    if best.to == Bvh2Node::get_sibling_id32(best.from) || best.to == parents[best.from as usize] {
        Reinsertion::default()
    } else {
        best
    }
}

/// The best move of node `node_id` (§3.1 of the paper, obvhs'
/// `find_reinsertion`): a branch-and-bound walk over the tree that, for each
/// ancestor `P_i` of the node, descends into the subtree of `P_i`'s other
/// child. Removing the node `A` and its parent `P1` (replaced by `A`'s sibling
/// `B`) and placing `A` beside `C` changes the summed half areas `SA` by
///
/// ```text
///   SA(P1)                                   P1 is removed
/// + Σ_{i≥2} SA(P_i) − SA(B ∪ sibling(P2) ∪ … ∪ sibling(P_{i−1}))
/// + Σ_{Q on the path down to C} SA(Q) − SA(Q ∪ A)
/// − SA(A ∪ C)                                the new parent of A and C
/// ```
///
/// (the decrease; the root is unchanged). A subtree is pruned when the
/// decrease so far, minus `SA(A)` (a lower bound of what any node below still
/// costs), cannot beat the best found.
fn find_reinsertion_exact(
    nodes: &[Node],
    parents: &[u32],
    node_id: usize,
    stack: &mut Stack,
) -> Reinsertion {
    let mut best = Reinsertion {
        from: node_id as u32,
        to: 0,
        area_diff: 0.0,
    };
    let aabb = nodes[node_id].aabb();
    let node_area = aabb.half_area();
    let mut up = Ancestors::new(nodes, parents, node_id);
    stack.len = 0;
    loop {
        stack.push((up.area_diff, up.sibling_id as u32));
        while let Some((top_area_diff, top_sibling_id)) = stack.pop() {
            if top_area_diff - node_area <= best.area_diff {
                continue;
            }
            let dst = &nodes[top_sibling_id as usize];
            let merged_area = dst.aabb().union(&aabb).half_area();
            let reinsert_area = top_area_diff - merged_area;
            if reinsert_area > best.area_diff {
                best.to = top_sibling_id;
                best.area_diff = reinsert_area;
            }
            if !dst.is_leaf() {
                let child_area = reinsert_area + dst.aabb().half_area();
                stack.push((child_area, dst.first_index()));
                stack.push((child_area, dst.first_index() + 1));
            }
        }
        if !up.step(nodes, parents) {
            break;
        }
    }
    unless_in_place(best, parents)
}

/// Applies the move `from` → beside `to` (obvhs' `reinsert_node`): `from`'s
/// sibling takes its parent's slot, `to` moves into the sibling's slot, and
/// `to`'s slot becomes the new parent of the pair (`from`, old `to`); then the
/// boxes are refitted up from both changed places.
fn reinsert_node(bvh: &mut Tree, from: usize, to: usize) {
    let sibling_id = Node::sibling(from);
    let (nodes, parents) = bvh.split_mut();
    let parent_id = parents[from] as usize;
    let sibling_node = nodes[sibling_id];
    let dst_node = nodes[to];

    nodes[to].make_inner(Bvh2Node::get_left_sibling_id(from) as u32);
    nodes[sibling_id] = dst_node;
    nodes[parent_id] = sibling_node;

    // The children of the two moved nodes learn where they went (obvhs'
    // `relink_node`; our trees keep no primitive → node links for leaves).
    for (node, id) in [(&dst_node, sibling_id), (&sibling_node, parent_id)] {
        if !node.is_leaf() {
            let first = node.first_index() as usize;
            parents[first] = id as u32;
            parents[first + 1] = id as u32;
        }
    }

    parents[sibling_id] = to as u32;
    parents[from] = to as u32;
    refit_from(nodes, parents, to);
    refit_from(nodes, parents, parent_id);
}

/// Recomputes the boxes of `index` and its ancestors from their children,
/// stopping at the second inner node whose box did not change (obvhs'
/// `refit_from_fast` as built without debug assertions).
fn refit_from(nodes: &mut [Node], parents: &[u32], mut index: usize) {
    let mut same_count = 0;
    loop {
        let node = nodes[index];
        if !node.is_leaf() {
            let first = node.first_index() as usize;
            let new_aabb = nodes[first].aabb().union(&nodes[first + 1].aabb());
            if node.aabb() == new_aabb {
                same_count += 1;
                if same_count == 2 {
                    return;
                }
            }
            nodes[index].set_aabb(&new_aabb);
        }
        if index == 0 {
            break;
        }
        index = parents[index] as usize;
    }
}

#[cfg(test)]
mod tests {
    use obvhs::{
        bvh2::{Bvh2, reinsertion::ReinsertionOptimizer},
        triangle::Triangle,
    };

    use super::*;
    use crate::BuildPreset;
    use crate::build::{Ploc, Reinsert, bvh2_with, params, ploc_only, tests::mesh};

    /// Every field of a node, as bits: PLOC's test comparison
    /// (`ploc::tests::bits`, boxes and links) and the `meta` words, which
    /// reinsertion moves with the nodes.
    fn bits(n: &Bvh2Node) -> [u32; 10] {
        let mut all = [0; 10];
        all[..8].copy_from_slice(&crate::build::ploc::tests::bits(n));
        all[8..].copy_from_slice(&[n.meta1, n.meta2]);
        all
    }

    /// `ours` is `theirs`: every node's bits, the primitive indices, the
    /// parent links and the bookkeeping fields.
    fn same(ours: &Bvh2, theirs: &Bvh2, what: &str) {
        assert_eq!(ours.nodes.len(), theirs.nodes.len(), "{what}: node count");
        for (k, (a, b)) in ours.nodes.iter().zip(&theirs.nodes).enumerate() {
            assert_eq!(bits(a), bits(b), "{what}: node {k}");
        }
        assert_eq!(ours.primitive_indices, theirs.primitive_indices, "{what}");
        assert_eq!(ours.parents, theirs.parents, "{what}: parents");
        assert_eq!(
            ours.primitives_to_nodes, theirs.primitives_to_nodes,
            "{what}"
        );
        assert_eq!(ours.max_depth, theirs.max_depth, "{what}");
        assert_eq!(
            ours.children_are_ordered_after_parents, theirs.children_are_ordered_after_parents,
            "{what}"
        );
    }

    /// The batch ratios of the presets (obvhs' 0.01 … 1.0; 0.1 and 0.4 are
    /// Medium's and Slow's after the collapse) and 0.03.
    const RATIOS: [f32; 8] = [0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.4, 1.0];

    /// Our reinsertion of the PLOC tree of `tris` (Medium's; VerySlow's with
    /// its spatial pre-splits) is obvhs' for every ratio, and so is the whole
    /// `bvh2()` path (reinsertion, leaf collapse, reinsertion again) of the
    /// presets that reinsert. Returns how many nodes the reinsertions changed.
    fn matches_obvhs(tris: &[Triangle], ratios: &[f32], what: &str) -> usize {
        let mut moved = 0;
        for preset in [BuildPreset::Medium, BuildPreset::VerySlow] {
            let tree = ploc_only(tris, &params(preset), Ploc::Ours);
            let before = tree.to_obvhs();
            for &ratio in ratios {
                let (mut ours, mut theirs) = (tree.clone(), tree.to_obvhs());
                optimize(&mut ours, ratio);
                ReinsertionOptimizer::default().run(&mut theirs, ratio, None);
                let ours = ours.to_obvhs();
                same(
                    &ours,
                    &theirs,
                    &format!("{what}, {preset:?} tree, ratio {ratio}"),
                );
                moved += ours
                    .nodes
                    .iter()
                    .zip(&before.nodes)
                    .filter(|(a, b)| bits(a) != bits(b))
                    .count();
            }
        }
        for preset in [
            BuildPreset::VeryFast,
            BuildPreset::Medium,
            BuildPreset::Slow,
        ] {
            let ours = bvh2_with(tris, preset, Reinsert::Ours);
            let theirs = bvh2_with(tris, preset, Reinsert::Obvhs);
            same(&ours, &theirs, &format!("{what}, bvh2() of {preset:?}"));
        }
        moved
    }

    /// A generated mesh of 55 k triangles (a bumpy grid, many equal box areas
    /// and so equal keys, plus random clutter): several parallel chunks.
    #[test]
    fn matches_obvhs_on_a_generated_mesh() {
        let moved = matches_obvhs(&mesh(160, 4000), &RATIOS, "mesh(160, 4000)");
        // The comparison saw the optimizer at work, not two untouched trees.
        assert!(moved > 10_000, "only {moved} nodes changed");
    }

    /// Where obvhs' radix sort is not stable: `rdst` sorts inputs of
    /// ≤ 150 k keys by LSD passes (stable; a stable sort of the candidates then
    /// gives the same tree, as on the meshes above) but 200–350 k by MSD
    /// "ska sort", in place, which reorders equal keys. The medium preset's
    /// first pass on 10⁶ triangles sorts 210 k candidates; here ratio 1 on
    /// 108 k triangles sorts 216 k.
    #[test]
    fn matches_obvhs_where_its_radix_sort_is_unstable() {
        let tris = mesh(230, 2000);
        let tree = ploc_only(&tris, &params(BuildPreset::Medium), Ploc::Ours);
        assert!(tree.nodes().len() > 200_001);
        let (mut ours, mut theirs) = (tree.clone(), tree.to_obvhs());
        optimize(&mut ours, 1.0);
        ReinsertionOptimizer::default().run(&mut theirs, 1.0, None);
        same(&ours.to_obvhs(), &theirs, "mesh(230, 2000), ratio 1");
    }

    /// 1, 2, 3 triangles, and 64 identical triangles (all boxes equal: every
    /// key ties, every gain is equal).
    #[test]
    fn matches_obvhs_on_tiny_and_degenerate_meshes() {
        let tri = mesh(0, 1)[0];
        for (tris, what) in [
            (mesh(0, 1), "1 triangle"),
            (mesh(0, 2), "2 triangles"),
            (mesh(1, 1), "3 triangles"),
            (vec![tri; 64], "64 identical triangles"),
            (mesh(4, 7), "39 triangles"),
        ] {
            matches_obvhs(&tris, &RATIOS, what);
        }
    }

    /// The Stanford bunny (69 k triangles), if the assets exist.
    #[test]
    fn matches_obvhs_on_the_bunny() {
        let Some(tris) = crate::build::tests::bunny() else {
            return;
        };
        let moved = matches_obvhs(&tris, &[0.02, 0.05, 0.1, 0.2], "bunny");
        assert!(moved > 10_000, "only {moved} nodes changed");
    }

    /// The fast search finds the exact search's move for every node of a
    /// reinserted tree wherever it vouches for it, also with stacks small
    /// enough that obvhs' would overflow (there it defers, and the exact
    /// search's result differs from the unbounded one's).
    #[test]
    fn fast_search_is_exact_search() {
        let mut tree = ploc_only(&mesh(160, 4000), &params(BuildPreset::Medium), Ploc::Ours);
        optimize(&mut tree, 0.05);
        let (nodes, parents) = (tree.nodes(), &tree.parents[..]);
        let key = |r: Reinsertion| (r.from, r.to, r.area_diff.to_bits());
        let unbounded: Vec<_> = {
            let mut exact = Stack::new(Capacity::Growing(1));
            (1..nodes.len())
                .map(|id| key(find_reinsertion_exact(nodes, parents, id, &mut exact)))
                .collect()
        };
        for (capacity, deferrals) in [
            (Capacity::Saturating(4), true),
            (Capacity::Saturating(8), true),
            (Capacity::Saturating(96), false),
            (Capacity::Growing(1), false),
        ] {
            let mut search = Search::new(capacity);
            let mut exact = Stack::new(capacity);
            let (mut deferred, mut differs) = (0, 0);
            for id in 1..nodes.len() {
                let theirs = key(find_reinsertion_exact(nodes, parents, id, &mut exact));
                differs += usize::from(theirs != unbounded[id - 1]);
                match find_reinsertion_fast(nodes, parents, id, &mut search) {
                    Some(ours) => assert_eq!(key(ours), theirs, "node {id}"),
                    None => deferred += 1,
                }
                assert_eq!(
                    key(find_reinsertion(nodes, parents, id, &mut search)),
                    theirs
                );
            }
            // Measured: 68 k and 13 k of the 110 k searches deferred, 894 and
            // 65 of obvhs' results changed by its overflows.
            assert_eq!(deferred > 0, deferrals, "{deferred} deferred");
            assert!(deferred < nodes.len() - 1);
            assert_eq!(differs > 0, deferrals, "{differs} overflows");
        }
    }

    /// The array stack behaves as obvhs' `StackStack` (what `fast_stack!`
    /// takes for our trees) also when full: its index stops at `N − 1`, so a
    /// push beyond `N − 1` entries overwrites a slot that is never read.
    #[test]
    fn saturating_stack_is_obvhs_stack() {
        use obvhs::faststack::{FastStack, StackStack};
        let mut ours = Stack::new(Capacity::Saturating(4));
        let mut theirs = StackStack::<(f32, u32), 4>::default();
        // Pushes (true) and pops (false), past the capacity and back.
        let ops = [
            true, true, true, true, true, false, true, false, false, false, true,
        ];
        for (k, &push) in ops.iter().enumerate() {
            if push {
                ours.push((k as f32, k as u32));
                theirs.push((k as f32, k as u32));
            } else {
                assert_eq!(ours.pop(), theirs.pop(), "op {k}");
            }
            assert_eq!(ours.len, theirs.len(), "op {k}");
        }
        while let Some(v) = theirs.pop() {
            assert_eq!(ours.pop(), Some(v));
        }
        assert_eq!(ours.pop(), None);
        let mut grows = Stack::new(Capacity::Growing(1));
        for v in 1..=4 {
            grows.push((v as f32, v));
        }
        assert_eq!((grows.len, grows.pop()), (4, Some((4.0, 4))));
    }
}
