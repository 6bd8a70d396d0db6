//! The image being rendered: named layers of named channels over a data window
//! inside the full frame.
//!
//! Layout: each [`Layer`] stores its channels pixel-interleaved, data-window
//! sized, row 0 = the window's top row. The beauty layer is named `""` with
//! channels `R, G, B, A`; the others are written to EXR as `layer.channel`.

/// Name of the beauty layer.
pub const BEAUTY: &str = "";
/// Standard layers written by [`crate::render`], in this order.
pub const ALBEDO: &str = "albedo";
pub const NORMAL: &str = "N";
pub const DEPTH: &str = "Z";
pub const VARIANCE: &str = "variance";
pub const SAMPLES: &str = "samples";

/// Half-open pixel rectangle `[x0, x1) × [y0, y1)` in full-frame pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PixelRect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl PixelRect {
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }
    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }
    pub fn area(&self) -> usize {
        self.width() as usize * self.height() as usize
    }
    pub fn is_empty(&self) -> bool {
        self.area() == 0
    }
    pub fn contains(&self, x: u32, y: u32) -> bool {
        (self.x0..self.x1).contains(&x) && (self.y0..self.y1).contains(&y)
    }
    pub fn intersect(&self, o: &PixelRect) -> PixelRect {
        let r = PixelRect {
            x0: self.x0.max(o.x0),
            y0: self.y0.max(o.y0),
            x1: self.x1.min(o.x1),
            y1: self.y1.min(o.y1),
        };
        if r.x0 >= r.x1 || r.y0 >= r.y1 {
            PixelRect {
                x0: r.x0,
                y0: r.y0,
                x1: r.x0,
                y1: r.y0,
            }
        } else {
            r
        }
    }
}

/// One layer: a name and its channels' values, pixel-interleaved.
#[derive(Clone, Debug, PartialEq)]
pub struct Layer {
    /// `""` = beauty.
    pub name: String,
    pub channels: Vec<String>,
    /// `channels.len()` values per pixel, data-window sized, row 0 = top.
    pub data: Vec<f32>,
}

impl Layer {
    /// A zero-filled layer for `pixels` pixels.
    pub fn zeros(name: &str, channels: &[&str], pixels: usize) -> Layer {
        Layer {
            name: name.to_string(),
            channels: channels.iter().map(|c| c.to_string()).collect(),
            data: vec![0.0; pixels * channels.len()],
        }
    }

    pub fn stride(&self) -> usize {
        self.channels.len()
    }

    /// Full EXR channel name of channel `i`: `layer.channel`, or `channel` for the beauty.
    pub fn full_channel_name(&self, i: usize) -> String {
        if self.name.is_empty() {
            self.channels[i].clone()
        } else {
            format!("{}.{}", self.name, self.channels[i])
        }
    }

    /// The values of pixel `index` (row-major within the data window).
    pub fn pixel(&self, index: usize) -> &[f32] {
        let s = self.stride();
        &self.data[index * s..(index + 1) * s]
    }

    pub fn pixel_mut(&mut self, index: usize) -> &mut [f32] {
        let s = self.stride();
        &mut self.data[index * s..(index + 1) * s]
    }
}

/// An image: the full frame's size, the rendered data window and its layers.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    pub full_width: u32,
    pub full_height: u32,
    pub data_window: PixelRect,
    pub layers: Vec<Layer>,
}

impl Film {
    /// A film with the standard layers (beauty, albedo, N, Z, variance, samples), zeroed.
    pub fn with_standard_layers(full_width: u32, full_height: u32, window: PixelRect) -> Film {
        let n = window.area();
        Film {
            full_width,
            full_height,
            data_window: window,
            layers: vec![
                Layer::zeros(BEAUTY, &["R", "G", "B", "A"], n),
                Layer::zeros(ALBEDO, &["R", "G", "B"], n),
                Layer::zeros(NORMAL, &["X", "Y", "Z"], n),
                // A single-channel layer named by its channel: written as plain `Z`.
                Layer::zeros("", &["Z"], n),
                Layer::zeros(VARIANCE, &["R", "G", "B"], n),
                Layer::zeros("", &["samples"], n),
            ],
        }
    }

    /// The layer named `name`. Single-channel layers such as `Z` and `samples`
    /// are found by their channel name as well.
    pub fn layer(&self, name: &str) -> Option<&Layer> {
        self.layer_index(name).map(|i| &self.layers[i])
    }

    pub fn layer_mut(&mut self, name: &str) -> Option<&mut Layer> {
        self.layer_index(name).map(move |i| &mut self.layers[i])
    }

    fn layer_index(&self, name: &str) -> Option<usize> {
        self.layers
            .iter()
            .position(|l| l.name == name && (l.channels.len() != 1 || !name.is_empty()))
            .or_else(|| {
                self.layers.iter().position(|l| {
                    l.name.is_empty() && l.channels.len() == 1 && l.channels[0] == name
                })
            })
    }

    /// Width and height of the data window.
    pub fn window_size(&self) -> (u32, u32) {
        (self.data_window.width(), self.data_window.height())
    }

    /// Index of full-frame pixel `(x, y)` within the data window.
    pub fn index_of(&self, x: u32, y: u32) -> Option<usize> {
        if !self.data_window.contains(x, y) {
            return None;
        }
        Some(
            ((y - self.data_window.y0) * self.data_window.width() + (x - self.data_window.x0))
                as usize,
        )
    }

    /// Every channel as `(full name, values)` with one value per pixel.
    pub fn channels(&self) -> Vec<(String, Vec<f32>)> {
        let mut out = Vec::new();
        for l in &self.layers {
            let s = l.stride();
            for c in 0..s {
                out.push((
                    l.full_channel_name(c),
                    l.data.iter().skip(c).step_by(s).copied().collect(),
                ));
            }
        }
        out
    }

    /// Copies the pixels of `other` (same full frame) into this film where the
    /// data windows overlap; layers are matched by name and channel list.
    pub fn paste(&mut self, other: &Film) {
        let overlap = self.data_window.intersect(&other.data_window);
        for src in &other.layers {
            let Some(dst) = self
                .layers
                .iter_mut()
                .find(|l| l.name == src.name && l.channels == src.channels)
            else {
                continue;
            };
            let s = src.stride();
            for y in overlap.y0..overlap.y1 {
                for x in overlap.x0..overlap.x1 {
                    let si = ((y - other.data_window.y0) * other.data_window.width()
                        + (x - other.data_window.x0)) as usize;
                    let di = ((y - self.data_window.y0) * self.data_window.width()
                        + (x - self.data_window.x0)) as usize;
                    dst.data[di * s..(di + 1) * s].copy_from_slice(&src.data[si * s..(si + 1) * s]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_layers_and_lookup() {
        let f = Film::with_standard_layers(
            4,
            3,
            PixelRect {
                x0: 1,
                y0: 0,
                x1: 3,
                y1: 2,
            },
        );
        assert_eq!(f.layer("").map(|l| l.channels.len()), Some(4));
        assert_eq!(f.layer("Z").map(|l| l.channels[0].as_str()), Some("Z"));
        assert_eq!(f.layer("samples").map(|l| l.data.len()), Some(4));
        assert!(f.layer("N").is_some());
        assert_eq!(f.index_of(2, 1), Some(3));
        assert_eq!(f.index_of(0, 0), None);
        let names: Vec<String> = f.channels().into_iter().map(|c| c.0).collect();
        assert!(names.contains(&"albedo.R".to_string()));
        assert!(names.contains(&"samples".to_string()));
    }

    #[test]
    fn paste_copies_overlap() {
        let mut full = Film::with_standard_layers(
            4,
            4,
            PixelRect {
                x0: 0,
                y0: 0,
                x1: 4,
                y1: 4,
            },
        );
        let mut part = Film::with_standard_layers(
            4,
            4,
            PixelRect {
                x0: 2,
                y0: 2,
                x1: 4,
                y1: 4,
            },
        );
        part.layers[0].data.fill(1.0);
        full.paste(&part);
        assert_eq!(full.layers[0].pixel(full.index_of(3, 3).unwrap())[0], 1.0);
        assert_eq!(full.layers[0].pixel(full.index_of(1, 1).unwrap())[0], 0.0);
    }
}
