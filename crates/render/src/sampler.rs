//! The render loop's Sobol sampler: [`brdf::SobolSampler`]'s numbers, bit for
//! bit, at a fraction of the cost.
//!
//! `brdf::SobolSampler` derives three scramble seeds per dimension from
//! `hash(seed, pixel.x, pixel.y, dimension)` (9 SplitMix64 rounds) on every
//! draw, and its second Sobol dimension loops over all 32 bits of the
//! shuffled index. Both are pure functions of (seed, pixel, dimension) and of
//! the index, so this sampler computes the same values from:
//! - the hash state after `(seed, x, y)`, once per pixel (the hash is a left
//!   fold, `brdf::sampler::hash_words`), so a dimension's seeds cost the
//!   fold's last step, whose first half (`mix64(d + offset)`, a function of
//!   the dimension `d` alone) is tabulated;
//! - a per-pixel cache of those seeds, one slot per dimension stamped with
//!   the pixel it holds, filled by the pixel's first draw of the dimension
//!   and reused by its other samples (the render loop draws a pixel's
//!   samples one after the other). Stamps, not a prefix: a skipped
//!   dimension costs one increment, nothing is hashed for it;
//! - the index bit-reversed once per sample, and the two linear maps (over
//!   GF(2)) a draw applies to the dimension's permuted index `j` — the bit
//!   reversal that gives the shuffled index `i = reverse(j)`, and the second
//!   dimension's generator matrix applied to `i`, bit-reversed — as one set of
//!   four 256-entry byte tables of `u64` pairs (a linear map is the XOR of the
//!   columns of the set bits, so four lookups give both): a 2D draw reverses
//!   bits once (x86-64 has no bit-reverse instruction) instead of 5 times;
//! - [`SkipSampler`]: a dimension whose value the estimator would not use
//!   (no emissive triangles, a black environment) is skipped, not computed;
//! - blocks of [`LANES`] samples: the render loop draws a pixel's samples in
//!   index order, and a dimension's value is the same function of the index
//!   for every sample of the pixel, so the first sample of an aligned block of
//!   8 indices that draws a dimension computes it for all 8, in SIMD lanes
//!   (the integer steps are lane-wise, so the compiler vectorizes them), and
//!   the block's other samples read it. Only blocks that lie inside
//!   `0 .. samples_per_pixel` are computed so; the last, partial one is drawn
//!   sample by sample. A block computes each dimension any of its samples
//!   draws, for all 8 (13 dimensions a block on the Cornell box), at 89
//!   instructions (AVX2) against ≈ 75 for
//!   one sample's scalar 2D draw: the Cornell box's `path` render (64²,
//!   16 spp, callgrind) went from 411.7 to 400.6 M instructions, with the
//!   same image. A dimension's block values live in the same slot as its
//!   seeds (one bounds check, one stamp compare, ≈ 16 instructions a draw
//!   from a computed block), are written in place, and a block's reversed
//!   indices are `reverse(base) | reverse(lane)` (one reversal, not 8): with
//!   the stamped seed cache and the tabulated dimension words, the same
//!   render went from 390.6 to 381.2 M instructions (the sampler from ≈ 516
//!   to ≈ 430 a sample).
//!
//! Determinism is unchanged: every value is still a function of
//! (seed, pixel, sample index, dimension) only; the cache holds only such
//! functions. Tests check equality with `brdf::SobolSampler` draw for draw.

use brdf::Sampler;
use brdf::sampler::{hash_words, nested_uniform_scramble};
use glam::{UVec2, Vec2};

/// Dimensions with a [`DimSlot`] (seed cache and block values); deeper
/// dimensions of an unusually long path are hashed on every draw and drawn
/// sample by sample.
const MAX_CACHED_DIMENSIONS: usize = 1024;

/// Slots allocated up front (≈ 6 KiB): paths deeper than this grow the slots
/// in a cold path.
const INITIAL_SLOTS: usize = 64;

/// `hash_words`' per-word offset (brdf::sampler, the fold's step).
const HASH_WORD_OFFSET: u64 = 0x632b_e59b_d9b4_e019;

/// SplitMix64 finalizer (Steele, Lea, Flood 2014), as brdf::sampler's `mix64`.
const fn mix64(mut x: u64) -> u64 {
    x ^= x >> 30;
    x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x ^= x >> 27;
    x = x.wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// `mix64(d + HASH_WORD_OFFSET)`: the dimension word's half of the hash's last
/// fold step, a function of `d` alone.
const fn dimension_word(d: u32) -> u64 {
    mix64((d as u64).wrapping_add(HASH_WORD_OFFSET))
}

/// [`dimension_word`] of the cached dimensions, tabulated (8 KiB).
static DIMENSION_WORDS: [u64; MAX_CACHED_DIMENSIONS] = {
    let mut t = [0u64; MAX_CACHED_DIMENSIONS];
    let mut d = 0;
    while d < MAX_CACHED_DIMENSIONS {
        t[d] = dimension_word(d as u32);
        d += 1;
    }
    t
};

/// `[0, 1)` from the high 24 bits, as brdf::sampler's `to_unit_f32`.
fn to_unit_f32(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// The Laine–Karras permutation of brdf::sampler (private there):
/// `nested_uniform_scramble(x, s) = reverse(lk(reverse(x), s))`, so
/// `lk(x, s) = reverse(nested_uniform_scramble(reverse(x), s))`; the compiler
/// folds the double reversals away (`bitreverse(bitreverse(x)) = x`).
#[inline(always)]
fn laine_karras(x: u32, seed: u32) -> u32 {
    nested_uniform_scramble(x.reverse_bits(), seed).reverse_bits()
}

/// Direction numbers of the second Sobol dimension (Joe & Kuo 2008, dimension
/// 2: `v₀ = 2³¹`, `vⱼ = vⱼ₋₁ ⊕ (vⱼ₋₁ >> 1)`), as brdf::sampler's `SOBOL_DIM1`.
const fn sobol_dim1_directions() -> [u32; 32] {
    let mut v = [0u32; 32];
    v[0] = 1 << 31;
    let mut j = 1;
    while j < 32 {
        v[j] = v[j - 1] ^ (v[j - 1] >> 1);
        j += 1;
    }
    v
}

/// `SHUFFLE_BYTES[k][b]`: for the index `j` with only byte `k` set, to `b`,
/// `reverse(j)` in the low half and `sobol_dim1(reverse(j)).reverse_bits()`
/// in the high half. Both are linear over GF(2) (a bit permutation, and the
/// generator matrix between two bit permutations), so for any `j` the XOR of
/// the entries of its four bytes is the pair for `j` ([`shuffled_pair`]).
const SHUFFLE_BYTES: [[u64; 256]; 4] = {
    let v = sobol_dim1_directions();
    let mut t = [[0u64; 256]; 4];
    let mut k = 0;
    while k < 4 {
        let mut b = 0;
        while b < 256 {
            let j = (b as u32) << (8 * k);
            let i = j.reverse_bits();
            // sobol_dim1(i): the XOR of the direction numbers of i's set bits.
            let mut y = 0u32;
            let mut bit = 0;
            while bit < 32 {
                if i & (1 << bit) != 0 {
                    y ^= v[bit];
                }
                bit += 1;
            }
            t[k][b] = (y.reverse_bits() as u64) << 32 | i as u64;
            b += 1;
        }
        k += 1;
    }
    t
};

/// `(reverse(j), sobol_dim1(reverse(j)).reverse_bits())` packed low/high, from
/// [`SHUFFLE_BYTES`].
#[inline(always)]
fn shuffled_pair(j: u32) -> u64 {
    let [b0, b1, b2, b3] = j.to_le_bytes();
    let t = &SHUFFLE_BYTES;
    t[0][b0 as usize] ^ t[1][b1 as usize] ^ t[2][b2 as usize] ^ t[3][b3 as usize]
}

/// A [`Sampler`] that can pass over a dimension without computing its value.
/// After `skip_1d` / `skip_2d` the sampler is in the state `next_1d` /
/// `next_2d` would leave it in, so later dimensions keep their values.
pub(crate) trait SkipSampler: Sampler {
    fn skip_1d(&mut self) {
        let _ = self.next_1d();
    }
    fn skip_2d(&mut self) {
        let _ = self.next_2d();
    }
}

/// A PCG stream advances by the draws; skipping is drawing.
impl SkipSampler for brdf::PcgSampler {}

/// [`PixelSobol::block_stamp`] outside a lane-wise block: `block_id` counts
/// blocks from 1 and never reaches it, and zeroed slots hold 0.
const NO_BLOCK: u64 = u64::MAX;

/// Samples whose values of a dimension are computed together (module docs).
pub(crate) const LANES: usize = 8;

/// What the sampler keeps of one dimension: its values for the [`LANES`]
/// samples of a block (`x`, a 1D draw's value, and `y`), valid when `block`
/// is the current block's id, and its scramble seeds, valid when `pixel` is
/// the current pixel's id. Ids start at 1, so a zeroed slot holds nothing.
#[derive(Clone, Copy, Debug, Default)]
struct DimSlot {
    x: [f32; LANES],
    y: [f32; LANES],
    block: u64,
    pixel: u64,
    seeds: [u32; 3],
}

/// `brdf::SobolSampler` with the per-pixel hash prefix, seed cache and sample
/// blocks of the module docs. One per tile (or per thread): the caches belong
/// to the pixel of the last `start_pixel_sample`.
#[derive(Clone, Debug)]
pub(crate) struct PixelSobol {
    seed: u64,
    /// Samples the caller draws per pixel: indices `0 .. samples_per_pixel`,
    /// the range whose full blocks are computed lane-wise.
    samples_per_pixel: u32,
    /// The pixel `pixel_hash` and `pixel_id` belong to; `None` before the first sample.
    cached_pixel: Option<UVec2>,
    /// `hash_words(&[seed, x, y])`: the hash state before the dimension word.
    pixel_hash: u64,
    /// Identifies the current pixel in the slots' `pixel` stamps.
    pixel_id: u64,
    /// The current sample's index, bit-reversed.
    index_reversed: u32,
    /// `index - block_base`, below [`LANES`].
    lane: u32,
    dimension: u32,
    /// `true` when blocks are computed lane-wise on this CPU ([`blocks_pay`]).
    lanes: bool,
    /// First index of the current block (a multiple of [`LANES`]).
    block_base: u32,
    /// Identifies the current (pixel, block) in the slots' `block` stamps.
    block_id: u64,
    /// What a slot's `block` stamp must equal for a draw to read its values:
    /// `block_id` when the current sample's block is computed lane-wise,
    /// else [`NO_BLOCK`], which no slot holds (so it also says which:
    /// [`PixelSobol::in_block`]). One compare then tests both (the block and
    /// the stamp): −12.9 instructions a sample (callgrind,
    /// Cornell box `path`, 128², 16 spp).
    block_stamp: u64,
    /// The block's indices, bit-reversed.
    block_reversed: [u32; LANES],
    /// Dimension `d`'s seeds and block values (`slots.len() ≤ MAX_CACHED_DIMENSIONS`).
    slots: Vec<DimSlot>,
}

/// `reverse(k)` for the lanes `k < LANES`: the block of base `b` (a multiple of
/// `LANES`) has indices `b | k`, so reversed `reverse(b) | reverse(k)`.
const LANE_REVERSED: [u32; LANES] = {
    let mut t = [0u32; LANES];
    let mut k = 0;
    while k < LANES {
        t[k] = (k as u32).reverse_bits();
        k += 1;
    }
    t
};

impl PixelSobol {
    /// A sampler for pixels drawn at indices `0 .. samples_per_pixel` (any
    /// other index is drawn correctly too, sample by sample).
    pub fn new(seed: u64, samples_per_pixel: u32) -> PixelSobol {
        PixelSobol {
            seed,
            samples_per_pixel,
            cached_pixel: None,
            pixel_hash: 0,
            pixel_id: 0,
            index_reversed: 0,
            lane: 0,
            dimension: 0,
            lanes: blocks_pay(),
            block_base: 0,
            block_id: 0,
            block_stamp: NO_BLOCK,
            block_reversed: [0; LANES],
            slots: vec![DimSlot::default(); INITIAL_SLOTS],
        }
    }

    /// `brdf::SobolSampler::dimension_seeds` of dimension `d`: index shuffle, x and y scramble.
    #[inline(always)]
    fn hash_seeds(&self, d: u32) -> [u32; 3] {
        // The fold step of `hash_words` for the last word, `d`.
        let word = match DIMENSION_WORDS.get(d as usize) {
            Some(&w) => w,
            None => dimension_word(d),
        };
        let h = mix64(self.pixel_hash ^ word);
        let h2 = mix64(h);
        [h as u32, (h >> 32) as u32, h2 as u32]
    }

    /// The seeds of the current dimension; advances the dimension.
    #[inline(always)]
    fn dimension_seeds(&mut self) -> [u32; 3] {
        let d = self.dimension;
        self.dimension = d.wrapping_add(1);
        if let Some(slot) = self.slots.get(d as usize)
            && slot.pixel == self.pixel_id
        {
            return slot.seeds;
        }
        self.uncached_seeds(d)
    }

    /// [`Self::dimension_seeds`] of a dimension whose seeds are not cached for
    /// this pixel (its first draw in the pixel, or past [`MAX_CACHED_DIMENSIONS`]).
    #[cold]
    #[inline(never)]
    fn uncached_seeds(&mut self, d: u32) -> [u32; 3] {
        let s = self.hash_seeds(d);
        if self.grow_slots(d as usize) {
            let slot = &mut self.slots[d as usize];
            slot.seeds = s;
            slot.pixel = self.pixel_id;
        }
        s
    }

    /// Makes `slots[d]` exist if `d < MAX_CACHED_DIMENSIONS`; `true` if it does.
    #[inline(always)]
    fn grow_slots(&mut self, d: usize) -> bool {
        d < self.slots.len() || self.grow_slots_cold(d)
    }

    /// [`Self::grow_slots`] past the slots allocated so far.
    #[cold]
    #[inline(never)]
    fn grow_slots_cold(&mut self, d: usize) -> bool {
        if d >= MAX_CACHED_DIMENSIONS {
            return false;
        }
        let len = (d + 1).next_power_of_two().min(MAX_CACHED_DIMENSIONS);
        self.slots.resize(len, DimSlot::default());
        true
    }

    /// Starts the block of indices `base .. base + LANES` (of the current
    /// pixel): no dimension's values are computed for it yet.
    fn new_block(&mut self, base: u32) {
        self.block_base = base;
        self.block_id += 1;
        let in_block = self.lanes
            && base
                .checked_add(LANES as u32)
                .is_some_and(|end| end <= self.samples_per_pixel);
        self.block_stamp = if in_block { self.block_id } else { NO_BLOCK };
        let r = base.reverse_bits();
        for (b, &k) in self.block_reversed.iter_mut().zip(&LANE_REVERSED) {
            *b = r | k;
        }
    }

    /// The current dimension's `(x, y)` for the current sample, from the
    /// block's values (computing them for the whole block first if this is
    /// the block's first sample to draw the dimension); advances the
    /// dimension. `None` (not advanced) when the sample's block is not
    /// computed lane-wise, or past [`MAX_CACHED_DIMENSIONS`].
    #[inline(always)]
    fn block_draw(&mut self) -> Option<(f32, f32)> {
        let d = self.dimension as usize;
        // `lane < LANES` (start_pixel_sample); the mask lets the compiler see it.
        let lane = self.lane as usize & (LANES - 1);
        if let Some(slot) = self.slots.get(d)
            && slot.block == self.block_stamp
        {
            self.dimension += 1;
            return Some((slot.x[lane], slot.y[lane]));
        }
        if !self.in_block() {
            return None;
        }
        self.fill_block(d)
    }

    /// Whether the current sample's block is computed lane-wise.
    #[inline(always)]
    fn in_block(&self) -> bool {
        self.block_stamp != NO_BLOCK
    }

    /// Computes dimension `d` (the current one) for the block, stores it and
    /// returns the current sample's value; advances the dimension. `None`
    /// past [`MAX_CACHED_DIMENSIONS`] (not advanced).
    #[inline(never)]
    fn fill_block(&mut self, d: usize) -> Option<(f32, f32)> {
        if !self.grow_slots(d) {
            return None;
        }
        self.dimension += 1;
        let (pixel_id, block_id) = (self.pixel_id, self.block_id);
        let lane = self.lane as usize & (LANES - 1);
        let seeds = match self.slots[d] {
            DimSlot { pixel, seeds, .. } if pixel == pixel_id => seeds,
            _ => self.hash_seeds(d as u32),
        };
        let slot = &mut self.slots[d];
        slot.seeds = seeds;
        slot.pixel = pixel_id;
        slot.block = block_id;
        // SAFETY: `in_block()` (the only caller's condition) requires
        // `self.lanes`, which `blocks_pay` set only on a CPU with AVX2.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            block_values_avx2(&self.block_reversed, seeds, &mut slot.x, &mut slot.y)
        };
        #[cfg(not(target_arch = "x86_64"))]
        block_values(&self.block_reversed, seeds, &mut slot.x, &mut slot.y);
        Some((slot.x[lane], slot.y[lane]))
    }
}

/// The Sobol generator matrix of the second dimension between bit reversals:
/// `superset_xor(i) = sobol_dim1(i).reverse_bits()`, which [`SHUFFLE_BYTES`]
/// tabulates. The direction numbers `vⱼ = vⱼ₋₁ ⊕ (vⱼ₋₁ >> 1)`, `v₀ = 2³¹`
/// are the rows of Pascal's triangle mod 2: `vⱼ` has bit `31 − r` set iff
/// `C(j, r)` is odd, iff `r ⊆ j` bitwise (Lucas' theorem). So bit `r` of the
/// reversed result is the XOR of the bits `j ⊇ r` of `i`: the superset
/// transform over the 5-bit bit positions, one step per position bit (bit `r`
/// takes bit `r + 2ᵏ` where bit `k` of `r` is 0), 15 lane-wise operations
/// instead of four table lookups.
#[inline(always)]
fn superset_xor(mut z: u32) -> u32 {
    z ^= (z >> 1) & 0x5555_5555;
    z ^= (z >> 2) & 0x3333_3333;
    z ^= (z >> 4) & 0x0f0f_0f0f;
    z ^= (z >> 8) & 0x00ff_00ff;
    z ^= z >> 16;
    z
}

/// The [`Sampler`] draws' values of one dimension for a block's samples
/// (their indices bit-reversed in `reversed`), lane by lane the operations of
/// [`PixelSobol::next_2d`] (whose first coordinate is also `next_1d`'s value),
/// with [`superset_xor`] for the table lookups. Every step is lane-wise
/// integer arithmetic (32-bit multiplies, shifts, masks, bit reversals), so
/// the compiler computes each over the lanes in a few SIMD instructions
/// where the CPU has 32-bit lane multiplies ([`block_values_avx2`]).
#[inline(always)]
fn block_values(
    reversed: &[u32; LANES],
    [s_index, s_x, s_y]: [u32; 3],
    xs: &mut [f32; LANES],
    ys: &mut [f32; LANES],
) {
    for ((&r, vx), vy) in reversed.iter().zip(xs).zip(ys) {
        // i = reverse(lk(reverse(index), s_index)) = nested_uniform_scramble(index, s_index).
        let i = laine_karras(r, s_index).reverse_bits();
        let x = laine_karras(i, s_x);
        let y = laine_karras(superset_xor(i), s_y);
        *vx = to_unit_f32(x.reverse_bits());
        *vy = to_unit_f32(y.reverse_bits());
    }
}

/// [`block_values`] compiled for AVX2 (8 lanes a register). Without AVX2
/// (SSE2 has no 32-bit lane multiply) the compiler keeps the lanes scalar,
/// which is no faster than drawing sample by sample, so blocks are then not
/// used ([`blocks_pay`]).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn block_values_avx2(
    reversed: &[u32; LANES],
    seeds: [u32; 3],
    xs: &mut [f32; LANES],
    ys: &mut [f32; LANES],
) {
    block_values(reversed, seeds, xs, ys)
}

/// Whether blocks are computed lane-wise on this CPU ([`block_values_avx2`]).
#[cfg(target_arch = "x86_64")]
fn blocks_pay() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

#[cfg(not(target_arch = "x86_64"))]
fn blocks_pay() -> bool {
    false
}

impl Sampler for PixelSobol {
    fn start_pixel_sample(&mut self, pixel: UVec2, index: u32) {
        let base = index - index % LANES as u32;
        if self.cached_pixel != Some(pixel) {
            self.cached_pixel = Some(pixel);
            self.pixel_hash = hash_words(&[self.seed, u64::from(pixel.x), u64::from(pixel.y)]);
            self.pixel_id += 1;
            self.new_block(base);
        } else if base != self.block_base {
            self.new_block(base);
        }
        let lane = index - base;
        self.lane = lane;
        // reverse(base | lane) (`LANE_REVERSED`); block_reversed[0] = reverse(base).
        self.index_reversed = self.block_reversed[0] | LANE_REVERSED[lane as usize & (LANES - 1)];
        self.dimension = 0;
    }

    // brdf: x = nested_uniform_scramble(i.reverse_bits(), s_x) = reverse(lk(i, s_x)).
    #[inline(always)]
    fn next_1d(&mut self) -> f32 {
        if let Some((x, _)) = self.block_draw() {
            return x;
        }
        let [s_index, s_x, _] = self.dimension_seeds();
        // i = nested_uniform_scramble(index, s_index) = reverse(lk(reverse(index), s_index)).
        let i = shuffled_pair(laine_karras(self.index_reversed, s_index)) as u32;
        to_unit_f32(laine_karras(i, s_x).reverse_bits())
    }

    // brdf: y = nested_uniform_scramble(sobol_dim1(i), s_y) = reverse(lk(reverse(sobol_dim1(i)), s_y)).
    #[inline(always)]
    fn next_2d(&mut self) -> Vec2 {
        if let Some((x, y)) = self.block_draw() {
            return Vec2::new(x, y);
        }
        let [s_index, s_x, s_y] = self.dimension_seeds();
        // i = reverse(j) (`shuffled_index`) and the reversed second
        // coordinate from the same four table lookups.
        let pair = shuffled_pair(laine_karras(self.index_reversed, s_index));
        // Both coordinates' reversals in one 64-bit reversal: reversing
        // `hi << 32 | lo` gives `reverse(lo) << 32 | reverse(hi)`.
        let x = laine_karras(pair as u32, s_x);
        let y = laine_karras((pair >> 32) as u32, s_y);
        let r = (u64::from(y) << 32 | u64::from(x)).reverse_bits();
        Vec2::new(to_unit_f32((r >> 32) as u32), to_unit_f32(r as u32))
    }
}

/// A skipped dimension needs nothing computed: the slots are stamped, not a
/// prefix, so a later dimension's seeds and values do not depend on it.
impl SkipSampler for PixelSobol {
    #[inline(always)]
    fn skip_1d(&mut self) {
        self.dimension = self.dimension.wrapping_add(1);
    }
    #[inline(always)]
    fn skip_2d(&mut self) {
        self.dimension = self.dimension.wrapping_add(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use brdf::SobolSampler;

    /// SplitMix64 (Steele et al. 2014) as a test-input generator.
    fn splitmix(state: &mut u64) -> u64 {
        *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix64(*state)
    }

    #[test]
    fn shuffle_tables_equal_the_bit_loops() {
        assert_eq!(
            laine_karras(0x1234_5678, 99).reverse_bits(),
            nested_uniform_scramble(0x1e6a_2c48, 99)
        );
        let mut st = 7u64;
        let edge = [0, 1, 2, 3, 255, 256, 65535, 1 << 31, u32::MAX];
        let random = (0..10_000).map(|_| splitmix(&mut st) as u32);
        for j in edge
            .into_iter()
            .chain((0..4096).map(|i| i as u32))
            .chain(random)
        {
            let pair = shuffled_pair(j);
            let i = j.reverse_bits();
            assert_eq!(pair as u32, i, "j {j:#x}");
            assert_eq!(
                (pair >> 32) as u32,
                brdf::sampler::sobol_dim1(i).reverse_bits(),
                "j {j:#x}"
            );
            assert_eq!(superset_xor(i), (pair >> 32) as u32, "j {j:#x}");
        }
    }

    /// Draw for draw equal to `brdf::SobolSampler`: pixels revisited out of
    /// order, indices in any order, paths of random length (some past the
    /// cached dimensions), 1D and 2D draws mixed.
    /// With blocks (`samples_per_pixel` 64: indices below it are drawn from
    /// blocks, the others one by one; `u32::MAX`: almost all from blocks) and
    /// without (1, fewer than a block).
    #[test]
    fn equals_brdf_sobol_bit_for_bit() {
        for (seed, spp) in [(0u64, 64), (1, u32::MAX), (0xdead_beef_cafe, 1), (5, 64)] {
            let mut fast = PixelSobol::new(seed, spp);
            let mut reference = SobolSampler::new(seed);
            let mut st = seed ^ 0x1234;
            let pixels = [
                UVec2::ZERO,
                UVec2::new(1, 0),
                UVec2::new(255, 17),
                UVec2::new(3, 3),
            ];
            for round in 0..400 {
                let pixel = pixels[(splitmix(&mut st) % 4) as usize];
                let samples = 1 + splitmix(&mut st) % 20;
                let start = (splitmix(&mut st) % 64) as u32;
                for k in 0..samples as u32 {
                    // Random indices, and runs of consecutive ones (a block's
                    // later samples read what its first computed).
                    let index = match round % 3 {
                        0 => splitmix(&mut st) as u32,
                        1 => start + k,
                        _ => (splitmix(&mut st) % 64) as u32,
                    };
                    fast.start_pixel_sample(pixel, index);
                    reference.start_pixel_sample(pixel, index);
                    let dims = if round == 7 {
                        MAX_CACHED_DIMENSIONS as u64 + 50
                    } else {
                        splitmix(&mut st) % 40
                    };
                    for d in 0..dims {
                        let r = splitmix(&mut st);
                        if r.is_multiple_of(7) {
                            // Skipping keeps every later dimension's value.
                            if r & 8 == 0 {
                                fast.skip_1d();
                                reference.next_1d();
                            } else {
                                fast.skip_2d();
                                reference.next_2d();
                            }
                        } else if r & 1 == 0 {
                            let (a, b) = (fast.next_1d(), reference.next_1d());
                            assert_eq!(
                                a.to_bits(),
                                b.to_bits(),
                                "1d seed {seed} spp {spp} {pixel} {index} dim {d}"
                            );
                        } else {
                            let (a, b) = (fast.next_2d(), reference.next_2d());
                            assert_eq!(
                                (a.x.to_bits(), a.y.to_bits()),
                                (b.x.to_bits(), b.y.to_bits()),
                                "2d seed {seed} spp {spp} {pixel} {index} dim {d}"
                            );
                        }
                    }
                }
            }
        }
    }
}
