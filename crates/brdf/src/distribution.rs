//! Piecewise-constant distributions on `[0,1)` and `[0,1)²` (pbrt-v4 §A.4.1
//! `PiecewiseConstant1D`, §A.4.2 `PiecewiseConstant2D`): picking lights by power and
//! importance sampling an equirectangular environment map.

/// The largest `f32` below 1: results of the continuous samplers are clamped to it so
/// that they stay in `[0, 1)` when `u` rounds up at the last bin.
const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON * 0.5;

/// Up to this many bins [`Distribution1D`] finds a bin by counting instead
/// of a binary search (the same index, see `find_interval`).
const LINEAR_SEARCH_MAX_BINS: usize = 16;

/// Piecewise-constant density on `[0, 1)` with `n` equal bins of value `func[i]`,
/// equivalently a discrete distribution with `pmf(i) = func[i] / Σ func`.
///
/// Negative and NaN values are taken as 0. If every value is 0 (or there are none)
/// the distribution is uniform, so `sample` always returns something with `pdf > 0`.
#[derive(Clone, Debug, PartialEq)]
pub struct Distribution1D {
    func: Vec<f32>,
    /// `cdf[0] = 0 ≤ … ≤ cdf[n] = 1`, summed in f64.
    cdf: Vec<f32>,
    /// `∫₀¹ func = Σ func / n`.
    integral: f64,
}

/// A discrete choice made by [`Distribution1D::sample_discrete`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscreteSample {
    pub index: usize,
    /// Probability of `index`, `> 0`.
    pub pmf: f32,
    /// `u` rescaled to `[0, 1)` within the chosen bin, reusable as a fresh uniform number.
    pub u_remapped: f32,
}

/// A point drawn by [`Distribution1D::sample_continuous`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContinuousSample {
    /// In `[0, 1)`.
    pub x: f32,
    /// Density at `x` w.r.t. `[0, 1)`, `> 0`.
    pub pdf: f32,
    pub index: usize,
}

impl Distribution1D {
    pub fn new(values: &[f32]) -> Distribution1D {
        let mut func: Vec<f32> = values
            .iter()
            .map(|&v| if v > 0.0 && v.is_finite() { v } else { 0.0 })
            .collect();
        let mut total: f64 = func.iter().map(|&v| f64::from(v)).sum();
        if func.is_empty() || total <= 0.0 {
            // Nothing to prefer: uniform over the bins (at least one).
            func = vec![1.0; func.len().max(1)];
            total = func.len() as f64;
        }
        let n = func.len();
        let mut cdf = Vec::with_capacity(n + 1);
        let mut acc = 0.0f64;
        cdf.push(0.0);
        for &v in &func {
            acc += f64::from(v);
            cdf.push((acc / total) as f32);
        }
        cdf[n] = 1.0;
        Distribution1D {
            func,
            cdf,
            integral: total / n as f64,
        }
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.func.len()
    }

    /// Never empty (see the type docs); here for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        self.func.is_empty()
    }

    /// `∫₀¹ func`.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// The bin whose cdf interval `[cdf[i], cdf[i+1])` contains `u`: the largest `i`
    /// with `cdf[i] ≤ u` (skips empty bins, whose interval has zero width).
    fn find_interval(&self, u: f32) -> usize {
        let n = self.func.len();
        let cdf = &self.cdf[..n];
        // The cdf is sorted, so `c ≤ u` holds on a prefix, and the partition
        // point is the number of entries where it holds: counted branch-free
        // for a few bins (a scene's emitters), where the binary search's loop
        // cost ≈ 25 instructions per draw for 2 emitters (callgrind, Cornell
        // box path tracing: −1 % of all instructions, same indices).
        let below = if n <= LINEAR_SEARCH_MAX_BINS {
            cdf.iter().map(|&c| usize::from(c <= u)).sum()
        } else {
            cdf.partition_point(|&c| c <= u)
        };
        below.saturating_sub(1).min(n - 1)
    }

    /// Probability of bin `i` (0 out of range).
    pub fn pmf(&self, i: usize) -> f32 {
        self.func.get(i).map_or(0.0, |&f| {
            (f64::from(f) / (self.integral * self.len() as f64)) as f32
        })
    }

    /// Density at `x ∈ [0, 1)` (0 outside).
    pub fn pdf(&self, x: f32) -> f32 {
        if !(0.0..1.0).contains(&x) {
            return 0.0;
        }
        let i = ((x * self.len() as f32) as usize).min(self.len() - 1);
        (f64::from(self.func[i]) / self.integral) as f32
    }

    /// Pick a bin with probability `pmf`.
    pub fn sample_discrete(&self, u: f32) -> DiscreteSample {
        let (index, u_remapped) = self.sample_index(u);
        DiscreteSample {
            index,
            pmf: self.pmf(index),
            u_remapped,
        }
    }

    /// [`sample_discrete`](Self::sample_discrete)'s `(index, u_remapped)` without
    /// the pmf, for callers that keep their own table of per-bin constants.
    #[inline]
    pub fn sample_index(&self, u: f32) -> (usize, f32) {
        let i = self.find_interval(u);
        let width = self.cdf[i + 1] - self.cdf[i];
        let u_remapped = if width > 0.0 {
            ((u - self.cdf[i]) / width).clamp(0.0, ONE_MINUS_EPSILON)
        } else {
            0.0
        };
        (i, u_remapped)
    }

    /// Draw `x ∈ [0, 1)` with density `pdf(x)` (inverse of the piecewise-linear cdf).
    pub fn sample_continuous(&self, u: f32) -> ContinuousSample {
        let d = self.sample_discrete(u);
        let x = ((d.index as f32 + d.u_remapped) / self.len() as f32).min(ONE_MINUS_EPSILON);
        ContinuousSample {
            x,
            pdf: (f64::from(self.func[d.index]) / self.integral) as f32,
            index: d.index,
        }
    }

    /// Inverse of [`sample_continuous`](Self::sample_continuous): the cdf at `x`.
    pub fn invert(&self, x: f32) -> f32 {
        let n = self.len() as f32;
        let i = ((x * n) as usize).min(self.len() - 1);
        let t = x * n - i as f32;
        (self.cdf[i] + t * (self.cdf[i + 1] - self.cdf[i])).clamp(0.0, ONE_MINUS_EPSILON)
    }
}

/// Piecewise-constant density on `[0,1)²` over a `width × height` grid of values given
/// row by row (`values[y * width + x]`, row `y` covering `v ∈ [y/h, (y+1)/h)`), sampled
/// as marginal in `v` times conditional in `u`.
///
/// For an equirectangular environment map (`u = φ/2π`, `v = θ/π`), weight each pixel
/// by its luminance times `sin θ`; the density per solid angle is then
/// `pdf(u, v) / (2π² sin θ)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Distribution2D {
    conditional: Vec<Distribution1D>,
    marginal: Distribution1D,
}

/// A point drawn by [`Distribution2D::sample`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample2D {
    /// In `[0, 1)²`.
    pub uv: glam::Vec2,
    /// Density w.r.t. the unit square, `> 0`.
    pub pdf: f32,
    /// Grid cell `(x, y)`.
    pub cell: (usize, usize),
}

impl Distribution2D {
    /// `values` shorter than `width × height` is padded with zeros; zero sizes become 1.
    pub fn new(values: &[f32], width: usize, height: usize) -> Distribution2D {
        let (w, h) = (width.max(1), height.max(1));
        let row = |y: usize| -> Vec<f32> {
            (0..w)
                .map(|x| values.get(y * w + x).copied().unwrap_or(0.0))
                .collect()
        };
        let conditional: Vec<Distribution1D> =
            (0..h).map(|y| Distribution1D::new(&row(y))).collect();
        // A row of zeros is made uniform by Distribution1D, but its marginal weight stays 0.
        let row_integrals: Vec<f32> = (0..h)
            .map(|y| {
                (row(y)
                    .iter()
                    .map(|&v| {
                        if v > 0.0 && v.is_finite() {
                            f64::from(v)
                        } else {
                            0.0
                        }
                    })
                    .sum::<f64>()
                    / w as f64) as f32
            })
            .collect();
        Distribution2D {
            conditional,
            marginal: Distribution1D::new(&row_integrals),
        }
    }

    pub fn width(&self) -> usize {
        self.conditional[0].len()
    }

    pub fn height(&self) -> usize {
        self.conditional.len()
    }

    pub fn sample(&self, u: glam::Vec2) -> Sample2D {
        let v = self.marginal.sample_continuous(u.y);
        let c = self.conditional[v.index].sample_continuous(u.x);
        Sample2D {
            uv: glam::Vec2::new(c.x, v.x),
            pdf: v.pdf * c.pdf,
            cell: (c.index, v.index),
        }
    }

    /// Density at `uv` w.r.t. the unit square (0 outside).
    pub fn pdf(&self, uv: glam::Vec2) -> f32 {
        if !(0.0..1.0).contains(&uv.y) {
            return 0.0;
        }
        let y = ((uv.y * self.height() as f32) as usize).min(self.height() - 1);
        self.marginal.pdf(uv.y) * self.conditional[y].pdf(uv.x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The counting search equals the binary search (`partition_point`) on
    /// every bin count around the switch, with empty bins (equal cdf
    /// entries), at and next to every cdf entry, at 0, 1 and for NaN.
    #[test]
    fn counted_interval_equals_binary_search() {
        let mut state = 0x2545_f491_u32;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state
        };
        for n in 1..=LINEAR_SEARCH_MAX_BINS + 3 {
            for round in 0..20 {
                // Every third bin empty in odd rounds.
                let values: Vec<f32> = (0..n)
                    .map(|i| {
                        if round % 2 == 1 && i % 3 == 1 {
                            0.0
                        } else {
                            (next() % 1000) as f32 + 1.0
                        }
                    })
                    .collect();
                let d = Distribution1D::new(&values);
                let mut us = vec![0.0, -0.0, 1.0, ONE_MINUS_EPSILON, f32::NAN, -1.0, 2.0];
                for &c in &d.cdf {
                    us.extend([
                        c,
                        f32::from_bits(c.to_bits().saturating_sub(1)),
                        f32::from_bits(c.to_bits() + 1),
                    ]);
                }
                us.extend((0..50).map(|_| (next() >> 8) as f32 / (1u32 << 24) as f32));
                for u in us {
                    let binary = d.cdf[..n]
                        .partition_point(|&c| c <= u)
                        .saturating_sub(1)
                        .min(n - 1);
                    assert_eq!(d.find_interval(u), binary, "n {n} u {u} cdf {:?}", d.cdf);
                }
            }
        }
    }

    #[test]
    fn pmf_is_exactly_proportional_and_skips_zero_bins() {
        let d = Distribution1D::new(&[1.0, 0.0, 3.0, f32::NAN, -2.0, 4.0]);
        let expect = [0.125, 0.0, 0.375, 0.0, 0.0, 0.5];
        for (i, e) in expect.iter().enumerate() {
            assert_eq!(d.pmf(i), *e, "bin {i}");
        }
        // Every u lands in a bin with pmf > 0, and the cdf boundaries are exact.
        for k in 0..1000 {
            let s = d.sample_discrete(k as f32 / 1000.0);
            assert!(
                s.pmf > 0.0 && (0.0..1.0).contains(&s.u_remapped),
                "u = {k}/1000 -> {s:?}"
            );
        }
        assert_eq!(d.sample_discrete(0.124).index, 0);
        assert_eq!(d.sample_discrete(0.125).index, 2);
        assert_eq!(d.sample_discrete(0.5).index, 5);
        assert_eq!(d.sample_discrete(ONE_MINUS_EPSILON).index, 5);
    }

    #[test]
    fn all_zero_is_uniform() {
        let d = Distribution1D::new(&[0.0, 0.0]);
        assert_eq!(d.pmf(0), 0.5);
        assert_eq!(Distribution1D::new(&[]).len(), 1);
    }

    #[test]
    fn continuous_inverts_and_pdf_matches() {
        let d = Distribution1D::new(&[0.5, 2.0, 0.0, 1.5]);
        for k in 0..997 {
            let u = k as f32 / 997.0;
            let s = d.sample_continuous(u);
            assert!((0.0..1.0).contains(&s.x));
            assert_eq!(s.pdf, d.pdf(s.x));
            assert!(
                (d.invert(s.x) - u).abs() < 1e-5,
                "{u} -> {} -> {}",
                s.x,
                d.invert(s.x)
            );
        }
    }

    #[test]
    fn two_d_pdf_matches_sample_and_integrates_to_one() {
        let vals = [1.0, 2.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 3.0, 1.0, 1.0, 1.0];
        let d = Distribution2D::new(&vals, 4, 3);
        let total: f32 = vals.iter().sum();
        // Density of cell (x, y) is value / (Σ values / (w h)).
        for (i, &v) in vals.iter().enumerate() {
            let uv = glam::Vec2::new(((i % 4) as f32 + 0.5) / 4.0, ((i / 4) as f32 + 0.5) / 3.0);
            assert!((d.pdf(uv) - v * 12.0 / total).abs() < 1e-5, "cell {i}");
        }
        for k in 0..64 {
            let s = d.sample(glam::Vec2::new(
                (k % 8) as f32 / 8.0 + 0.01,
                (k / 8) as f32 / 8.0 + 0.02,
            ));
            assert!(s.pdf > 0.0 && (s.pdf - d.pdf(s.uv)).abs() < 1e-5 * s.pdf);
            assert!(s.uv.cmpge(glam::Vec2::ZERO).all() && s.uv.cmplt(glam::Vec2::ONE).all());
        }
    }
}
