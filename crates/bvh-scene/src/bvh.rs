//! BVH layouts and traversal dispatch (the builders are in [`crate::build`]).

use std::time::{Duration, Instant};

use glam::{UVec2, Vec4};
use obvhs::{
    bvh2::Bvh2,
    cwbvh::{CwBvh, Traversal, node::CwBvhNode},
    ray::{Ray, RayHit},
    triangle::Triangle,
};

use crate::{BuildPreset, build};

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

/// One CWBVH node with its eight child boxes decompressed to f32, coordinate-major
/// (`planes[g][2a]` = min, `planes[g][2a + 1]` = max along axis `a` of children
/// `4g … 4g + 3`), so the node test is plain SIMD arithmetic: obvhs' test spends
/// most of its time converting the 48 quantized bytes to floats (its own comment:
/// "get_q is the most expensive part"), and clamps the entry distance to 10⁻⁴.
/// 208 bytes against obvhs' 80: +128 B per node, ≈ 8 B per triangle.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WideNode {
    planes: [[Vec4; 6]; 2],
    /// obvhs' `child_meta` bytes (child kind, slot/offset, leaf primitive count).
    meta: u64,
    // The three fields below are the ones obvhs' `traverse!` macro reads.
    child_base_idx: u32,
    primitive_base_idx: u32,
    imask: u8,
}

/// Rounds the exact (f64) plane `x` outward to f32: down for a minimum, up for a maximum.
fn round_out(x: f64, up: bool) -> f32 {
    let f = x as f32;
    let step = |f: f32, up: bool| {
        // Next float towards ±∞ (f is finite here: planes are within the scene).
        let bits = f.to_bits();
        let toward_larger_magnitude = (f >= 0.0) == up;
        if f == 0.0 {
            if up {
                f32::from_bits(1)
            } else {
                -f32::from_bits(1)
            }
        } else if toward_larger_magnitude {
            f32::from_bits(bits + 1)
        } else {
            f32::from_bits(bits - 1)
        }
    };
    if up && (f as f64) < x || !up && (f as f64) > x {
        step(f, up)
    } else {
        f
    }
}

impl WideNode {
    fn from_cwbvh(n: &CwBvhNode) -> Self {
        let e = n.compute_extent();
        let (p, e) = (n.p.to_array(), e.to_array());
        let q = [
            [&n.child_min_x, &n.child_max_x],
            [&n.child_min_y, &n.child_max_y],
            [&n.child_min_z, &n.child_max_z],
        ];
        let mut planes = [[Vec4::ZERO; 6]; 2];
        for (g, group) in planes.iter_mut().enumerate() {
            for a in 0..3 {
                for side in 0..2 {
                    let mut lanes = [0.0f32; 4];
                    for (j, lane) in lanes.iter_mut().enumerate() {
                        let c = 4 * g + j;
                        *lane = if n.child_meta[c] == 0 {
                            // Empty slot: an inverted box, never entered.
                            if side == 0 {
                                f32::INFINITY
                            } else {
                                f32::NEG_INFINITY
                            }
                        } else {
                            // p + e·q is exact in f64 (e is a power of two, q ≤ 255),
                            // then rounded outward: the box stays conservative.
                            let exact = p[a] as f64 + e[a] as f64 * q[a][side][c] as f64;
                            round_out(exact, side == 1)
                        };
                    }
                    group[2 * a + side] = Vec4::from_array(lanes);
                }
            }
        }
        WideNode {
            planes,
            meta: u64::from_le_bytes(n.child_meta),
            child_base_idx: n.child_base_idx,
            primitive_base_idx: n.primitive_base_idx,
            imask: n.imask,
        }
    }

    /// obvhs' `CwBvhNode::get_child_and_index_bits`: per child byte, the bits to
    /// set in the hit mask (1 for an inner node, the unary primitive count for a
    /// leaf) and where (traversal priority + 24, or the leaf's primitive offset).
    #[inline(always)]
    fn child_and_index_bits(&self, oct_inv4: u32) -> (u64, u64) {
        let mut oct_inv8 = oct_inv4 as u64;
        oct_inv8 |= oct_inv8 << 32;
        let meta8 = self.meta;
        let inner_mask = 0x1010_1010_1010_1010u64;
        let is_inner8 = (meta8 & (meta8 << 1)) & inner_mask;
        let inner_mask8 = (is_inner8 >> 4) * 0xff;
        let bit_index8 = (meta8 ^ (oct_inv8 & inner_mask8)) & 0x1f1f_1f1f_1f1f_1f1f;
        let child_bits8 = (meta8 >> 5) & 0x0707_0707_0707_0707;
        (child_bits8, bit_index8)
    }

    /// Slab test of the eight children against `ray` on `[tmin, tmax]`; the hit
    /// mask in obvhs' CWBVH encoding (inner children in the high byte, leaf
    /// primitives in the low 24 bits).
    #[inline(always)]
    fn intersect(&self, ray: &NodeRay, tmax: f32, oct_inv4: u32) -> u32 {
        let (tmin4, tmax4) = (Vec4::splat(ray.tmin), Vec4::splat(tmax));
        let [nx, ny, nz] = ray.near;
        let mut mask = 0u32;
        for (g, p) in self.planes.iter().enumerate() {
            // t = (plane − o)·(1/d); near/far planes chosen by the sign of d
            // (indexing measured fewer instructions than selecting by branches).
            let tx0 = (p[nx] - ray.o[0]) * ray.inv[0];
            let tx1 = (p[nx ^ 1] - ray.o[0]) * ray.inv[0];
            let ty0 = (p[ny] - ray.o[1]) * ray.inv[1];
            let ty1 = (p[ny ^ 1] - ray.o[1]) * ray.inv[1];
            let tz0 = (p[nz] - ray.o[2]) * ray.inv[2];
            let tz1 = (p[nz ^ 1] - ray.o[2]) * ray.inv[2];
            let t0 = tx0.max(ty0).max(tz0.max(tmin4));
            let t1 = tx1.min(ty1).min(tz1.min(tmax4));
            mask |= t0.cmple(t1).bitmask() << (4 * g);
        }
        if mask == 0 {
            return 0;
        }
        let (child_bits8, bit_index8) = self.child_and_index_bits(oct_inv4);
        let mut hit_mask = 0u32;
        while mask != 0 {
            let c = mask.trailing_zeros();
            mask &= mask - 1;
            let child_bits = ((child_bits8 >> (8 * c)) & 0xff) as u32;
            let bit_index = ((bit_index8 >> (8 * c)) & 0xff) as u32;
            hit_mask |= child_bits << bit_index;
        }
        hit_mask
    }
}

/// Per-ray constants of the node test.
pub(crate) struct NodeRay {
    o: [Vec4; 3],
    inv: [Vec4; 3],
    /// Index (in a node's `planes`) of the near plane per axis: 2a, or 2a + 1 when d_a < 0.
    near: [usize; 3],
    tmin: f32,
}

impl NodeRay {
    pub(crate) fn new(ray: &Ray) -> Self {
        let (o, inv) = (ray.origin.to_array(), ray.inv_direction.to_array());
        let d = ray.direction.to_array();
        NodeRay {
            o: o.map(Vec4::splat),
            inv: inv.map(Vec4::splat),
            near: [0, 1, 2].map(|a| 2 * a + usize::from(d[a] < 0.0)),
            tmin: ray.tmin,
        }
    }
}

/// Fresh traversal state at the root (obvhs' `CwBvh::new_traversal`, whose
/// octant helper is private): children are visited nearest-first for the ray's
/// octant through `oct_inv4`.
#[inline(always)]
fn traversal(ray: &Ray) -> Traversal {
    let d = ray.direction;
    let oct_inv4 = (if d.x < 0.0 { 0 } else { 0x0404_0404 })
        | (if d.y < 0.0 { 0 } else { 0x0202_0202 })
        | (if d.z < 0.0 { 0 } else { 0x0101_0101 });
    Traversal {
        stack: Default::default(),
        current_group: UVec2::new(0, 0x8000_0000),
        primitive_group: UVec2::ZERO,
        oct_inv4,
        traversal_direction: d,
        primitive_id: 0,
        hitmask: 0,
    }
}

/// The CWBVH of obvhs with decompressed nodes, traversed by obvhs' `traverse!`
/// macro (its stack, child ordering and leaf encoding) and our node test.
pub(crate) struct WideBvh {
    nodes: Vec<WideNode>,
}

impl WideBvh {
    fn from_cwbvh(bvh: &CwBvh) -> Self {
        WideBvh {
            nodes: bvh.nodes.iter().map(WideNode::from_cwbvh).collect(),
        }
    }

    /// Closest hit: `f(tmax, slot)` returns the distance to the slot's primitive
    /// or ∞; returns (slot, t) of the closest below `ray.tmax`.
    #[inline(always)]
    fn closest<F: FnMut(f32, usize) -> f32>(&self, ray: &Ray, mut f: F) -> Option<(usize, f32)> {
        if self.nodes.is_empty() {
            return None;
        }
        let node_ray = NodeRay::new(ray);
        let mut state = traversal(ray);
        let mut tmax = ray.tmax;
        let mut best = None;
        let mut node: &WideNode;
        obvhs::traverse!(
            self,
            node,
            state,
            node.intersect(&node_ray, tmax, state.oct_inv4),
            {
                let t = f(tmax, state.primitive_id as usize);
                if t < tmax {
                    tmax = t;
                    best = Some(state.primitive_id as usize);
                }
            }
        );
        best.map(|slot| (slot, tmax))
    }

    /// Any hit: `true` as soon as `f` returns a distance below `ray.tmax`.
    #[inline(always)]
    fn any<F: FnMut(f32, usize) -> f32>(&self, ray: &Ray, mut f: F) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        let node_ray = NodeRay::new(ray);
        let mut state = traversal(ray);
        let tmax = ray.tmax;
        let mut node: &WideNode;
        let mut hit = false;
        'outer: {
            obvhs::traverse!(
                self,
                node,
                state,
                node.intersect(&node_ray, tmax, state.oct_inv4),
                {
                    if f(tmax, state.primitive_id as usize) < tmax {
                        hit = true;
                        break 'outer;
                    }
                }
            );
        }
        hit
    }
}

pub(crate) enum Accel {
    Wide(WideBvh),
    Bin(Bvh2),
}

impl Accel {
    /// Builds over `triangles` (see [`crate::build`]); returns the BVH, the
    /// slot → triangle mapping and the core build time.
    pub(crate) fn build(
        triangles: &[Triangle],
        preset: BuildPreset,
        layout: BvhLayout,
    ) -> (Accel, Vec<u32>, Duration) {
        let start = Instant::now();
        let (accel, indices) = match layout {
            BvhLayout::Cwbvh => {
                let cw = build::cwbvh(triangles, preset);
                (Accel::Wide(WideBvh::from_cwbvh(&cw)), cw.primitive_indices)
            }
            BvhLayout::Bvh2 => {
                let mut bvh2 = build::bvh2(triangles, preset);
                // Traversal passes slots (indices into primitive_indices): the
                // caller lays its primitives out in this order, the mapping goes.
                let indices = std::mem::take(&mut bvh2.primitive_indices);
                (Accel::Bin(bvh2), indices)
            }
        };
        (accel, indices, start.elapsed())
    }

    pub(crate) fn node_count(&self) -> usize {
        match self {
            Accel::Wide(b) => b.nodes.len(),
            Accel::Bin(b) => b.nodes.len(),
        }
    }

    pub(crate) fn memory_bytes(&self) -> usize {
        match self {
            Accel::Wide(b) => b.nodes.capacity() * size_of::<WideNode>(),
            Accel::Bin(b) => b.nodes.capacity() * size_of::<obvhs::bvh2::node::Bvh2Node>(),
        }
    }

    /// Closest hit below `ray.tmax`: `f(tmax, slot)` is the distance to the slot's
    /// primitive (∞ for none) given the current closest distance; (slot, t).
    #[inline]
    pub(crate) fn closest<F: FnMut(f32, usize) -> f32>(
        &self,
        ray: &Ray,
        mut f: F,
    ) -> Option<(usize, f32)> {
        match self {
            Accel::Wide(b) => b.closest(ray, f),
            Accel::Bin(b) => {
                let mut hit = RayHit::none();
                b.ray_traverse(*ray, &mut hit, |r, slot| f(r.tmax, slot))
                    .then_some((hit.primitive_id as usize, hit.t))
            }
        }
    }

    /// `true` when some `f(tmax, slot)` is below `ray.tmax` (early out).
    #[inline]
    pub(crate) fn any<F: FnMut(f32, usize) -> f32>(&self, ray: &Ray, mut f: F) -> bool {
        match self {
            Accel::Wide(b) => b.any(ray, f),
            Accel::Bin(b) => !b.ray_traverse_miss(*ray, |r, slot| f(r.tmax, slot)),
        }
    }
}
