//! Image-difference metrics between two films, per common layer.
//!
//! For a reference `a` and a test `b` over the pixels `i` and colour channels
//! `c` of a layer (the beauty's `A` excluded):
//! - `mean`: per channel `mean(b − a)`; `mean_reference`, `mean_test`: the layers' means;
//! - `rmse = sqrt(mean((b − a)²))`;
//! - `rel_mse = mean((b − a)² / (a² + ε))`, `ε = 10⁻²` (Rousselle et al. 2011:
//!   the ε keeps black reference pixels from dominating);
//! - `max_abs = max |b − a|`.

use crate::film::{Film, Layer};

/// `ε` of the relative MSE (module docs).
pub const REL_MSE_EPSILON: f64 = 1.0e-2;

/// Metrics of one layer.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LayerMetrics {
    /// Layer name (`""` for the beauty; `"Z"`, `"samples"` for single channels).
    pub layer: String,
    /// Per channel mean of `b − a` (up to 3 channels; missing ones are 0).
    pub mean: [f64; 3],
    pub mean_reference: [f64; 3],
    pub mean_test: [f64; 3],
    pub rmse: f64,
    pub rel_mse: f64,
    pub max_abs: f64,
}

/// Why two films cannot be compared.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum MetricsError {
    #[error("the images differ in size: {a_w}×{a_h} (window) vs {b_w}×{b_h}")]
    SizeMismatch {
        a_w: u32,
        a_h: u32,
        b_w: u32,
        b_h: u32,
    },
    #[error("the images have no layer in common")]
    NoCommonLayer,
}

fn layer_label(l: &Layer) -> String {
    if l.name.is_empty() && l.channels.len() == 1 {
        l.channels[0].clone()
    } else {
        l.name.clone()
    }
}

/// Metrics of `test − reference` for two equally sized layers with the same channels.
pub fn layer_metrics(label: &str, reference: &Layer, test: &Layer) -> LayerMetrics {
    let s = reference.stride().min(test.stride());
    // Colour channels: at most 3 (the beauty's alpha is not a colour).
    let nc = s.min(3);
    let pixels = (reference.data.len() / reference.stride().max(1))
        .min(test.data.len() / test.stride().max(1));
    let mut sum_d = [0.0f64; 3];
    let mut sum_a = [0.0f64; 3];
    let mut sum_b = [0.0f64; 3];
    let (mut se, mut rel, mut max_abs) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..pixels {
        let a = reference.pixel(i);
        let b = test.pixel(i);
        for c in 0..nc {
            let (x, y) = (f64::from(a[c]), f64::from(b[c]));
            let d = y - x;
            sum_d[c] += d;
            sum_a[c] += x;
            sum_b[c] += y;
            se += d * d;
            rel += d * d / (x * x + REL_MSE_EPSILON);
            max_abs = max_abs.max(d.abs());
        }
    }
    let np = pixels.max(1) as f64;
    let nv = (pixels * nc).max(1) as f64;
    LayerMetrics {
        layer: label.to_string(),
        mean: sum_d.map(|v| v / np),
        mean_reference: sum_a.map(|v| v / np),
        mean_test: sum_b.map(|v| v / np),
        rmse: (se / nv).sqrt(),
        rel_mse: rel / nv,
        max_abs,
    }
}

/// Metrics of `b − a` for every layer present in both (matched by name and channels).
pub fn diff_films(a: &Film, b: &Film) -> Result<Vec<LayerMetrics>, MetricsError> {
    let (aw, ah) = a.window_size();
    let (bw, bh) = b.window_size();
    if (aw, ah) != (bw, bh) {
        return Err(MetricsError::SizeMismatch {
            a_w: aw,
            a_h: ah,
            b_w: bw,
            b_h: bh,
        });
    }
    let mut out = Vec::new();
    for la in &a.layers {
        if let Some(lb) = b
            .layers
            .iter()
            .find(|l| l.name == la.name && l.channels == la.channels)
        {
            out.push(layer_metrics(&layer_label(la), la, lb));
        }
    }
    if out.is_empty() {
        return Err(MetricsError::NoCommonLayer);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::PixelRect;

    #[test]
    fn metrics_of_a_known_difference() {
        let rect = PixelRect {
            x0: 0,
            y0: 0,
            x1: 2,
            y1: 1,
        };
        let mut a = Film::with_standard_layers(2, 1, rect);
        let mut b = a.clone();
        a.layers[0].data = vec![1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        b.layers[0].data = vec![2.0, 1.0, 1.0, 1.0, 0.0, 0.0, 3.0, 1.0];
        let m = diff_films(&a, &b).unwrap();
        let beauty = &m[0];
        assert_eq!(beauty.layer, "");
        assert_eq!(beauty.mean, [0.5, 0.0, 1.5]);
        assert!((beauty.rmse - (10.0f64 / 6.0).sqrt()).abs() < 1e-12);
        assert_eq!(beauty.max_abs, 3.0);
        let rel = 1.0 / 1.01 + 9.0 / 0.01;
        assert!((beauty.rel_mse - rel / 6.0).abs() < 1e-9);
        let mut c = Film::with_standard_layers(
            3,
            1,
            PixelRect {
                x0: 0,
                y0: 0,
                x1: 3,
                y1: 1,
            },
        );
        c.layers.truncate(1);
        assert!(matches!(
            diff_films(&a, &c),
            Err(MetricsError::SizeMismatch { .. })
        ));
    }
}
