//! Deterministic random numbers: every value is a function of
//! (seed, pixel, sample index, dimension) only, so images are reproducible and any
//! split of the samples (over threads, tiles, passes) gives the same result.
//!
//! A *dimension* is the position of a request after [`Sampler::start_pixel_sample`]:
//! the k-th call of `next_1d`/`next_2d` is dimension k (a `next_2d` counts once).
//! All `f32` outputs are in `[0, 1)`, strictly below 1.
use glam::{UVec2, Vec2};

/// A source of sample values for one pixel sample at a time.
pub trait Sampler {
    /// Start (or restart) sample `index` of `pixel`; resets the dimension to 0.
    fn start_pixel_sample(&mut self, pixel: UVec2, index: u32);
    /// The next dimension, a number in `[0, 1)`.
    fn next_1d(&mut self) -> f32;
    /// The next dimension, a point in `[0, 1)²`.
    fn next_2d(&mut self) -> Vec2;
}

/// `[0, 1)` from the high 24 bits: exactly representable, at most `1 − 2⁻²⁴`.
fn to_unit_f32(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// SplitMix64 finalizer (Steele, Lea, Flood 2014, "Fast splittable pseudorandom number
/// generators"), a bijective 64-bit mixer.
fn mix64(mut x: u64) -> u64 {
    x ^= x >> 30;
    x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x ^= x >> 27;
    x = x.wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// Hash of a few words: each is mixed into the state through `mix64`.
pub fn hash_words(words: &[u64]) -> u64 {
    words.iter().fold(0x9e37_79b9_7f4a_7c15, |h, &w| {
        mix64(h ^ mix64(w.wrapping_add(0x632b_e59b_d9b4_e019)))
    })
}

// ---------------------------------------------------------------- PCG32

/// PCG32 (O'Neill 2014, "PCG: A Family of Simple Fast Space-Efficient Statistically Good
/// Algorithms for Random Number Generation", `pcg32_random_r` / XSH RR), with the
/// logarithmic-time jump of Brown 1994 ("Random number generation with arbitrary strides").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

const PCG_MULT: u64 = 0x5851_f42d_4c95_7f2d;

impl Pcg32 {
    /// `pcg32_srandom_r(seed, sequence)`.
    pub fn new(sequence: u64, seed: u64) -> Pcg32 {
        let mut r = Pcg32 {
            state: 0,
            inc: (sequence << 1) | 1,
        };
        r.next_u32();
        r.state = r.state.wrapping_add(seed);
        r.next_u32();
        r
    }

    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        xorshifted.rotate_right((old >> 59) as u32)
    }

    /// Skip `delta` outputs: the LCG step composed `delta` times by squaring.
    pub fn advance(&mut self, mut delta: u64) {
        let (mut cur_mult, mut cur_plus) = (PCG_MULT, self.inc);
        let (mut acc_mult, mut acc_plus) = (1u64, 0u64);
        while delta > 0 {
            // Branch-free select on the low bit (the bits of a sample index are random).
            let mask = 0u64.wrapping_sub(delta & 1);
            acc_mult = (acc_mult.wrapping_mul(cur_mult) & mask) | (acc_mult & !mask);
            acc_plus = (acc_plus.wrapping_mul(cur_mult).wrapping_add(cur_plus) & mask)
                | (acc_plus & !mask);
            cur_plus = cur_mult.wrapping_add(1).wrapping_mul(cur_plus);
            cur_mult = cur_mult.wrapping_mul(cur_mult);
            delta >>= 1;
        }
        self.state = acc_mult.wrapping_mul(self.state).wrapping_add(acc_plus);
    }

    pub fn next_f32(&mut self) -> f32 {
        to_unit_f32(self.next_u32())
    }
}

/// Independent uniform samples (pbrt-v4 `IndependentSampler`): one PCG32 stream per
/// pixel (sequence = hash(pixel, seed)), sample `i` starting at output `i · 2¹⁶`.
/// A pixel sample may use up to 2¹⁶ `u32` draws (a `next_2d` takes two) before it
/// overlaps the next sample's; far more than a path needs.
#[derive(Clone, Copy, Debug)]
pub struct PcgSampler {
    seed: u64,
    rng: Pcg32,
}

/// Outputs reserved per pixel sample in the PCG stream.
const PCG_SAMPLE_STRIDE: u64 = 1 << 16;

impl PcgSampler {
    pub fn new(seed: u64) -> PcgSampler {
        PcgSampler {
            seed,
            rng: Pcg32::new(hash_words(&[seed]), seed),
        }
    }
}

impl Sampler for PcgSampler {
    fn start_pixel_sample(&mut self, pixel: UVec2, index: u32) {
        let seq = hash_words(&[u64::from(pixel.x), u64::from(pixel.y), self.seed]);
        self.rng = Pcg32::new(seq, mix64(self.seed));
        self.rng.advance(u64::from(index) * PCG_SAMPLE_STRIDE);
    }

    fn next_1d(&mut self) -> f32 {
        self.rng.next_f32()
    }

    fn next_2d(&mut self) -> Vec2 {
        let x = self.rng.next_f32();
        Vec2::new(x, self.rng.next_f32())
    }
}

// ---------------------------------------------------------------- Owen-scrambled Sobol

/// Direction numbers of the second Sobol dimension: the Pascal matrix mod 2,
/// `v₀ = 2³¹`, `vⱼ = vⱼ₋₁ ⊕ (vⱼ₋₁ >> 1)` (Joe & Kuo 2008, dimension 2). The first
/// dimension is the van der Corput sequence, `reverse_bits(index)`.
const SOBOL_DIM1: [u32; 32] = {
    let mut v = [0u32; 32];
    v[0] = 1 << 31;
    let mut j = 1;
    while j < 32 {
        v[j] = v[j - 1] ^ (v[j - 1] >> 1);
        j += 1;
    }
    v
};

/// Second Sobol dimension of `index` (32-bit fraction).
pub fn sobol_dim1(index: u32) -> u32 {
    let mut x = 0u32;
    let mut i = index;
    let mut j = 0;
    while i != 0 {
        // Branch-free: XOR the direction number where the index bit is set.
        x ^= SOBOL_DIM1[j] & 0u32.wrapping_sub(i & 1);
        i >>= 1;
        j += 1;
    }
    x
}

/// Laine & Karras 2011 style permutation with Burley's 2020 constants ("Practical
/// Hash-based Owen Scrambling", JCGT 9(4), listing 3): each bit is flipped by a
/// function of the *less* significant bits and the seed.
fn laine_karras_permutation(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Nested uniform (Owen) scramble of a 32-bit fraction (Burley 2020, listing 4): bit
/// reversal turns "flip by less significant bits" into "flip by more significant bits",
/// which is Owen's nested scrambling. Applied to a sample *index*, it shuffles the
/// sequence while mapping every aligned block of 2ᵏ indices onto an aligned block,
/// so every power-of-two prefix is still a (0, k, 2)-net.
pub fn nested_uniform_scramble(x: u32, seed: u32) -> u32 {
    laine_karras_permutation(x.reverse_bits(), seed).reverse_bits()
}

/// Owen-scrambled Sobol points, padded: each dimension (a `next_1d` or a `next_2d`) is
/// its own 1D or 2D Sobol sequence with its own index shuffle and scramble seeds
/// derived from (seed, pixel, dimension) (Burley 2020, §4 "Shuffling" and §5
/// "Padding"). A pixel's first 2ᵏ samples of any dimension form a stratified
/// (0, k, 2)-net; different pixels and dimensions are decorrelated by their seeds.
#[derive(Clone, Copy, Debug)]
pub struct SobolSampler {
    seed: u64,
    pixel: UVec2,
    index: u32,
    dimension: u32,
}

impl SobolSampler {
    pub fn new(seed: u64) -> SobolSampler {
        SobolSampler {
            seed,
            pixel: UVec2::ZERO,
            index: 0,
            dimension: 0,
        }
    }

    /// Three 32-bit seeds for the current dimension: index shuffle, x and y scramble.
    fn dimension_seeds(&mut self) -> [u32; 3] {
        let h = hash_words(&[
            self.seed,
            u64::from(self.pixel.x),
            u64::from(self.pixel.y),
            u64::from(self.dimension),
        ]);
        self.dimension = self.dimension.wrapping_add(1);
        let h2 = mix64(h);
        [h as u32, (h >> 32) as u32, h2 as u32]
    }
}

impl Sampler for SobolSampler {
    fn start_pixel_sample(&mut self, pixel: UVec2, index: u32) {
        self.pixel = pixel;
        self.index = index;
        self.dimension = 0;
    }

    fn next_1d(&mut self) -> f32 {
        let [s_index, s_x, _] = self.dimension_seeds();
        let i = nested_uniform_scramble(self.index, s_index);
        to_unit_f32(nested_uniform_scramble(i.reverse_bits(), s_x))
    }

    fn next_2d(&mut self) -> Vec2 {
        let [s_index, s_x, s_y] = self.dimension_seeds();
        let i = nested_uniform_scramble(self.index, s_index);
        Vec2::new(
            to_unit_f32(nested_uniform_scramble(i.reverse_bits(), s_x)),
            to_unit_f32(nested_uniform_scramble(sobol_dim1(i), s_y)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pcg_matches_reference_and_advance_skips() {
        // pcg32-global demo reference (O'Neill's pcg-c-basic, `pcg32-demo -r`):
        // seed 42, sequence 54 → 0xa15c02b7 0x7b47f409 0xba1d3330 ...
        let mut r = Pcg32::new(54, 42);
        assert_eq!(
            [r.next_u32(), r.next_u32(), r.next_u32()],
            [0xa15c_02b7, 0x7b47_f409, 0xba1d_3330]
        );
        let mut a = Pcg32::new(7, 9);
        let mut b = a;
        for _ in 0..1000 {
            a.next_u32();
        }
        b.advance(1000);
        assert_eq!(a, b);
    }

    #[test]
    fn outputs_are_below_one() {
        assert!(to_unit_f32(u32::MAX) < 1.0);
        assert_eq!(to_unit_f32(0), 0.0);
    }

    fn draw<S: Sampler>(s: &mut S, pixel: UVec2, index: u32) -> [f32; 5] {
        s.start_pixel_sample(pixel, index);
        let a = s.next_2d();
        let b = s.next_1d();
        let c = s.next_2d();
        [a.x, a.y, b, c.x, c.y]
    }

    /// The value at (pixel, index, dimension) does not depend on what was drawn before.
    fn order_independent<S: Sampler>(mut make: impl FnMut() -> S) {
        let mut s1 = make();
        let forward: Vec<[f32; 5]> = (0..64)
            .map(|i| draw(&mut s1, UVec2::new(3, 5), i))
            .collect();
        let mut s2 = make();
        for i in (0..64).rev() {
            draw(&mut s2, UVec2::new(9, 1), i * 3);
            assert_eq!(draw(&mut s2, UVec2::new(3, 5), i), forward[i as usize]);
        }
        for v in forward.iter().flatten() {
            assert!((0.0..1.0).contains(v));
        }
    }

    #[test]
    fn deterministic_and_order_independent() {
        order_independent(|| PcgSampler::new(17));
        order_independent(|| SobolSampler::new(17));
        // Different seeds or pixels give different numbers.
        let mut a = SobolSampler::new(1);
        let mut b = SobolSampler::new(2);
        assert_ne!(draw(&mut a, UVec2::ZERO, 0), draw(&mut b, UVec2::ZERO, 0));
        assert_ne!(draw(&mut a, UVec2::ZERO, 0), draw(&mut a, UVec2::X, 0));
    }

    /// Every power-of-two prefix of every 2D dimension is a (0, k, 2)-net: each of the
    /// elementary intervals `2^-a × 2^-(k−a)` holds exactly one of the first 2ᵏ points.
    #[test]
    fn sobol_prefixes_are_nets() {
        let mut s = SobolSampler::new(5);
        for pixel in [UVec2::ZERO, UVec2::new(7, 11)] {
            for k in 0..=10u32 {
                let n = 1u32 << k;
                for dim in 0..3 {
                    let pts: Vec<Vec2> = (0..n)
                        .map(|i| {
                            s.start_pixel_sample(pixel, i);
                            for _ in 0..dim {
                                s.next_2d();
                            }
                            s.next_2d()
                        })
                        .collect();
                    for a in 0..=k {
                        let (nx, ny) = (1u32 << a, 1u32 << (k - a));
                        let mut seen = vec![false; n as usize];
                        for p in &pts {
                            let cell =
                                ((p.y * ny as f32) as u32 * nx + (p.x * nx as f32) as u32) as usize;
                            assert!(
                                !seen[cell],
                                "k={k} a={a} dim={dim} pixel={pixel}: two points in one cell"
                            );
                            seen[cell] = true;
                        }
                    }
                }
                // 1D dimensions: the prefix is stratified into 2ᵏ intervals.
                let mut seen = vec![false; n as usize];
                for i in 0..n {
                    s.start_pixel_sample(pixel, i);
                    let x = s.next_1d();
                    let cell = (x * n as f32) as usize;
                    assert!(!seen[cell], "1D k={k}");
                    seen[cell] = true;
                }
            }
        }
    }
}
