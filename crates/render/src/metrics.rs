//! Image-difference metrics between two films, per common layer.
//!
//! Layers correspond by name (the beauty `""` with any of `R, G, B, A`;
//! unnamed single-channel layers such as `Z` by their channel), and within a
//! pair only the channels both have are compared, matched by channel name: a
//! Mitsuba EXR (`R, G, B`) against one of ours (`R, G, B, A` + layers) compares
//! the beauty's `R, G, B`. The colour channels `c` of a pair are its common
//! channels in the reference's order, alpha `A` excluded, at most 3.
//!
//! For a reference `a` and a test `b` over the pixels `i` and colour channels
//! `c` of a layer pair:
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
    /// The channels compared (common to both layers, alpha excluded, at most 3).
    pub channels: Vec<String>,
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

/// The row label: the layer's name, `""` for the beauty, the channel names of
/// an unnamed single-channel layer (`Z`, `samples`).
fn layer_label(l: &Layer) -> String {
    match layer_key(l) {
        LayerKey::Beauty => String::new(),
        LayerKey::Unnamed(channels) => channels.join(","),
        LayerKey::Named(name) => name.to_string(),
    }
}

/// The channel that is not a colour: alpha (of the beauty or any layer).
const ALPHA: &str = "A";

/// How many colour channels a metrics row holds (`mean`'s length).
const MAX_COLOUR_CHANNELS: usize = 3;

/// The colour channels both layers have, as (index in `reference`, index in
/// `test`), in the reference's order, alpha excluded, at most 3.
fn common_colour_channels(reference: &Layer, test: &Layer) -> Vec<(usize, usize)> {
    reference
        .channels
        .iter()
        .enumerate()
        .filter(|(_, c)| c.as_str() != ALPHA)
        .filter_map(|(i, c)| test.channels.iter().position(|t| t == c).map(|j| (i, j)))
        .take(MAX_COLOUR_CHANNELS)
        .collect()
}

/// Metrics of `test − reference` for two equally sized layers over the colour
/// channels they share by name (module docs); all zero when they share none.
pub fn layer_metrics(label: &str, reference: &Layer, test: &Layer) -> LayerMetrics {
    let pairs = common_colour_channels(reference, test);
    let nc = pairs.len();
    let pixels = (reference.data.len() / reference.stride().max(1))
        .min(test.data.len() / test.stride().max(1));
    let mut sum_d = [0.0f64; 3];
    let mut sum_a = [0.0f64; 3];
    let mut sum_b = [0.0f64; 3];
    let (mut se, mut rel, mut max_abs) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..pixels {
        let a = reference.pixel(i);
        let b = test.pixel(i);
        for (c, &(ia, ib)) in pairs.iter().enumerate() {
            let (x, y) = (f64::from(a[ia]), f64::from(b[ib]));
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
        channels: pairs
            .iter()
            .map(|&(ia, _)| reference.channels[ia].clone())
            .collect(),
        mean: sum_d.map(|v| v / np),
        mean_reference: sum_a.map(|v| v / np),
        mean_test: sum_b.map(|v| v / np),
        rmse: (se / nv).sqrt(),
        rel_mse: rel / nv,
        max_abs,
    }
}

/// Which layer of the other film a layer corresponds to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum LayerKey<'a> {
    /// The unnamed layer of colour channels (`R, G, B` and/or `A`).
    Beauty,
    /// An unnamed layer of other channels (`Z`, `samples`): matched by its channels.
    Unnamed(&'a [String]),
    Named(&'a str),
}

fn layer_key(l: &Layer) -> LayerKey<'_> {
    if !l.name.is_empty() {
        LayerKey::Named(&l.name)
    } else if l
        .channels
        .iter()
        .all(|c| ["R", "G", "B", ALPHA].contains(&c.as_str()))
    {
        LayerKey::Beauty
    } else {
        LayerKey::Unnamed(&l.channels)
    }
}

/// Metrics of `b − a` for every layer present in both (matched as the module
/// docs say), over the channels both have; a pair without a common colour
/// channel is left out.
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
        let key = layer_key(la);
        let Some(lb) = b.layers.iter().find(|l| layer_key(l) == key) else {
            continue;
        };
        if common_colour_channels(la, lb).is_empty() {
            continue;
        }
        out.push(layer_metrics(&layer_label(la), la, lb));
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

    fn rect(w: u32, h: u32) -> PixelRect {
        PixelRect {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        }
    }

    /// A Mitsuba-like film (beauty `B, G, R` only, in another channel order)
    /// against one of ours (`R, G, B, A` + layers): the beauty's R, G, B are
    /// compared by name, the rest is left out; the figures equal those of the
    /// same pixels written as two RGB films.
    #[test]
    fn films_with_different_channel_sets_compare_common_channels() {
        let (w, h) = (3, 2);
        let n = (w * h) as usize;
        let mut ours = Film::with_standard_layers(w, h, rect(w, h));
        let rgb: Vec<[f32; 3]> = (0..n)
            .map(|i| [0.1 * i as f32, 0.5 + 0.05 * i as f32, 2.0 - 0.3 * i as f32])
            .collect();
        for (i, p) in rgb.iter().enumerate() {
            // Alpha differs wildly from anything in the other film: it must not count.
            ours.layers[0]
                .pixel_mut(i)
                .copy_from_slice(&[p[0], p[1], p[2], 7.0]);
            ours.layers[3].pixel_mut(i)[0] = 100.0;
        }
        let theirs_rgb: Vec<[f32; 3]> = rgb
            .iter()
            .enumerate()
            .map(|(i, p)| [p[0] + 0.25, p[1] - 0.125 * i as f32, p[2] * 0.5])
            .collect();
        let theirs = Film {
            full_width: w,
            full_height: h,
            data_window: rect(w, h),
            layers: vec![Layer {
                name: String::new(),
                channels: vec!["B".into(), "G".into(), "R".into()],
                data: theirs_rgb.iter().flat_map(|p| [p[2], p[1], p[0]]).collect(),
            }],
        };
        let m = diff_films(&theirs, &ours).expect("the beauty is common");
        assert_eq!(m.len(), 1, "only the beauty is in both: {m:?}");
        assert_eq!(m[0].layer, "");
        assert_eq!(m[0].channels, ["B", "G", "R"]);

        // The same comparison between two plain RGB films, in R, G, B order.
        let plain = |px: &[[f32; 3]]| Film {
            full_width: w,
            full_height: h,
            data_window: rect(w, h),
            layers: vec![Layer {
                name: String::new(),
                channels: vec!["R".into(), "G".into(), "B".into()],
                data: px.iter().flatten().copied().collect(),
            }],
        };
        let e = diff_films(&plain(&theirs_rgb), &plain(&rgb)).expect("same layers");
        assert_eq!(e[0].channels, ["R", "G", "B"]);
        assert_eq!(
            (m[0].rmse, m[0].rel_mse, m[0].max_abs),
            (e[0].rmse, e[0].rel_mse, e[0].max_abs)
        );
        // Means are per channel in the reference's order: B, G, R against R, G, B.
        assert_eq!(m[0].mean, [e[0].mean[2], e[0].mean[1], e[0].mean[0]]);
        // Red: ours − theirs = −0.25 on every pixel.
        assert!((e[0].mean[0] + 0.25).abs() < 1e-6);

        // Either order of the arguments works; ours as the reference keeps R, G, B.
        let r = diff_films(&ours, &theirs).expect("the beauty is common");
        assert_eq!(
            (r.len(), r[0].channels.clone()),
            (1, vec!["R".to_string(), "G".into(), "B".into()])
        );
        assert_eq!((r[0].rmse, r[0].max_abs), (e[0].rmse, e[0].max_abs));

        // Layers with the same name but no common channel are not comparable.
        let other = Film {
            layers: vec![Layer::zeros("albedo", &["U", "V"], n)],
            ..theirs.clone()
        };
        assert_eq!(diff_films(&ours, &other), Err(MetricsError::NoCommonLayer));
        // The unnamed `Z` layer is matched by its channel, not taken for a beauty.
        let depth = Film {
            layers: vec![Layer::zeros("", &["Z"], n)],
            ..theirs
        };
        let z = diff_films(&ours, &depth).expect("Z is common");
        assert_eq!((z.len(), z[0].layer.as_str()), (1, "Z"));
        assert_eq!(z[0].mean[0], -100.0);
    }
}
