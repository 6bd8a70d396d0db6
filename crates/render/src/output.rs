//! Writing and reading images: OpenEXR for compositing, a tone-mapped sRGB PNG
//! for people.
//!
//! EXR layout (one part, scan lines, increasing Y): the beauty as `R, G, B, A`,
//! the other layers as `layer.channel` (`albedo.R`, `N.X`, `variance.R` …),
//! single-channel layers by their channel name (`Z`, `samples`). Display window =
//! the full frame `(0,0)–(W−1,H−1)`, data window = the crop. Header: Rec.709/D65
//! `chromaticities`, `software`, and the custom attributes `integrator` (string),
//! `spp` (int), `seed` (string: a u64 does not fit an EXR int), `renderTime`
//! (double, seconds), `sceneFile` (string), `renderStatus` (`complete` | `partial`),
//! plus any [`ExrMetadata::extra`] strings.
//!
//! Files are written to a temporary name in the destination directory and then
//! renamed over the destination, so an existing output is never left half-written.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use exr::meta::attribute::Chromaticities;
use exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Blocks, Encoding, FlatSamples, Image, ImageAttributes,
    IntegerBounds, LayerAttributes, LineOrder, ReadChannels, ReadLayers, Text, Vec2 as ExrVec2,
    WritableImage, f16,
};
use smallvec_shim::SmallVecChannels;

use crate::film::{Film, Layer, PixelRect};
use crate::renderer::RenderStatus;

/// EXR compression (`--compression`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Compression {
    None,
    /// ZIP over blocks of 16 scan lines.
    #[default]
    Zip,
    /// ZIP over single scan lines.
    Zips,
    Piz,
    Dwaa,
    Dwab,
}

impl Compression {
    fn to_exr(self) -> exr::prelude::Compression {
        use exr::prelude::Compression as C;
        match self {
            Compression::None => C::Uncompressed,
            Compression::Zip => C::ZIP16,
            Compression::Zips => C::ZIP1,
            Compression::Piz => C::PIZ,
            Compression::Dwaa => C::DWAA(None),
            Compression::Dwab => C::DWAB(None),
        }
    }
}

/// What the header says about the render.
#[derive(Clone, Debug, PartialEq)]
pub struct ExrMetadata {
    pub integrator: String,
    pub spp: u32,
    pub seed: u64,
    pub render_seconds: f64,
    pub scene_file: String,
    pub status: RenderStatus,
    /// Further string attributes (name, value).
    pub extra: Vec<(String, String)>,
}

/// Everything that can go wrong writing or reading an image.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    #[error("{path}: cannot write: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: EXR error: {message}")]
    Exr { path: PathBuf, message: String },
    #[error("{path}: PNG error: {message}")]
    Png { path: PathBuf, message: String },
    #[error("{path}: layer `{layer}` not in the image")]
    NoSuchLayer { path: PathBuf, layer: String },
    #[error("{path}: the image has no pixels")]
    Empty { path: PathBuf },
}

/// Names in EXR headers are Latin-1; other characters become `?`.
fn text(s: &str) -> Text {
    let latin1: String = s
        .chars()
        .map(|c| if (c as u32) < 256 { c } else { '?' })
        .collect();
    Text::new_or_none(&latin1).unwrap_or_default()
}

/// `dir/.name.tmp-<pid>` beside `path`.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_string());
    let tmp = format!(".{name}.tmp-{}", std::process::id());
    match path.parent() {
        Some(dir) => dir.join(tmp),
        None => PathBuf::from(tmp),
    }
}

/// Writes `bytes` to `path` under a temporary name beside it, then renames
/// it into place: an existing file is replaced whole or not at all (for the
/// text and binary outputs: hits files, JSON, CSV, Markdown).
pub fn write_file_atomically(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let tmp = temp_path(path);
    if let Err(source) = std::fs::write(&tmp, bytes) {
        let _ = std::fs::remove_file(&tmp);
        return Err(OutputError::Io {
            path: path.to_path_buf(),
            source,
        });
    }
    rename_into_place(&tmp, path)
}

fn rename_into_place(tmp: &Path, path: &Path) -> Result<(), OutputError> {
    std::fs::rename(tmp, path).map_err(|source| {
        let _ = std::fs::remove_file(tmp);
        OutputError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// Rec.709 primaries with the D65 white point (ITU-R BT.709-6, table 1).
pub fn rec709_chromaticities() -> Chromaticities {
    Chromaticities {
        red: ExrVec2(0.64, 0.33),
        green: ExrVec2(0.30, 0.60),
        blue: ExrVec2(0.15, 0.06),
        white: ExrVec2(0.3127, 0.3290),
    }
}

/// Writes `film` as described in the module docs.
pub fn write_exr(
    path: &Path,
    film: &Film,
    compression: Compression,
    half: bool,
    meta: &ExrMetadata,
) -> Result<(), OutputError> {
    let w = film.data_window.width() as usize;
    let h = film.data_window.height() as usize;
    if w == 0 || h == 0 {
        return Err(OutputError::Empty {
            path: path.to_path_buf(),
        });
    }
    let mut list = Vec::new();
    for (name, values) in film.channels() {
        // `samples` is a count: kept in f32 even with `--half` (f16 is exact only to 2048).
        let data = if half && name != "samples" {
            FlatSamples::F16(values.iter().map(|&v| f16::from_f32(v)).collect())
        } else {
            FlatSamples::F32(values)
        };
        list.push(AnyChannel::new(text(&name), data));
    }
    let channels = AnyChannels::sort(SmallVecChannels::from_vec(list));

    let software = text(&format!(
        "{} {}",
        env!("CARGO_PKG_NAME"),
        env!("CARGO_PKG_VERSION")
    ));
    let mut other: HashMap<Text, AttributeValue> = HashMap::new();
    other.insert(
        text("integrator"),
        AttributeValue::Text(text(&meta.integrator)),
    );
    other.insert(
        text("spp"),
        AttributeValue::I32(i32::try_from(meta.spp).unwrap_or(i32::MAX)),
    );
    other.insert(
        text("seed"),
        AttributeValue::Text(text(&meta.seed.to_string())),
    );
    other.insert(text("renderTime"), AttributeValue::F64(meta.render_seconds));
    other.insert(
        text("sceneFile"),
        AttributeValue::Text(text(&meta.scene_file)),
    );
    other.insert(
        text("renderStatus"),
        AttributeValue::Text(text(meta.status.name())),
    );
    for (k, v) in &meta.extra {
        other.insert(text(k), AttributeValue::Text(text(v)));
    }
    let attrs = LayerAttributes {
        layer_position: ExrVec2(film.data_window.x0 as i32, film.data_window.y0 as i32),
        software_name: Some(software),
        other,
        ..LayerAttributes::default()
    };

    let encoding = Encoding {
        compression: compression.to_exr(),
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = exr::prelude::Layer::new((w, h), attrs, encoding, channels);
    let mut image = Image::from_layer(layer);
    image.attributes = ImageAttributes {
        display_window: IntegerBounds::new(
            (0, 0),
            (film.full_width as usize, film.full_height as usize),
        ),
        pixel_aspect: 1.0,
        chromaticities: Some(rec709_chromaticities()),
        time_code: None,
        other: HashMap::new(),
    };

    let tmp = temp_path(path);
    if let Err(e) = image.write().to_file(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(OutputError::Exr {
            path: path.to_path_buf(),
            message: e.to_string(),
        });
    }
    rename_into_place(&tmp, path)
}

/// The header attributes of an EXR file as `(name, value)` strings (custom
/// attributes, `software`, `chromaticities`, windows, compression), for tests and `diff`.
pub fn read_exr_attributes(path: &Path) -> Result<Vec<(String, String)>, OutputError> {
    let meta = exr::meta::MetaData::read_from_file(path, false).map_err(|e| OutputError::Exr {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let mut out = Vec::new();
    for header in meta.headers.iter() {
        let a = &header.shared_attributes;
        out.push(("displayWindow".into(), format!("{:?}", a.display_window)));
        if let Some(c) = a.chromaticities {
            out.push((
                "chromaticities".into(),
                format!(
                    "{} {} {} {} {} {} {} {}",
                    c.red.0,
                    c.red.1,
                    c.green.0,
                    c.green.1,
                    c.blue.0,
                    c.blue.1,
                    c.white.0,
                    c.white.1
                ),
            ));
        }
        let l = &header.own_attributes;
        out.push((
            "dataWindow".into(),
            format!(
                "{} {} {} {}",
                l.layer_position.0,
                l.layer_position.1,
                l.layer_position.0 + header.layer_size.0 as i32 - 1,
                l.layer_position.1 + header.layer_size.1 as i32 - 1
            ),
        ));
        out.push(("compression".into(), format!("{}", header.compression)));
        out.push(("lineOrder".into(), format!("{:?}", header.line_order)));
        out.push((
            "tiled".into(),
            format!(
                "{}",
                header.blocks != exr::meta::BlockDescription::ScanLines
            ),
        ));
        if let Some(s) = &l.software_name {
            out.push(("software".into(), s.to_string()));
        }
        let mut custom: Vec<(String, String)> = l
            .other
            .iter()
            .map(|(k, v)| {
                let value = match v {
                    AttributeValue::Text(t) => t.to_string(),
                    AttributeValue::I32(i) => i.to_string(),
                    AttributeValue::F32(f) => f.to_string(),
                    AttributeValue::F64(f) => f.to_string(),
                    other => format!("{other:?}"),
                };
                (k.to_string(), value)
            })
            .collect();
        custom.sort();
        out.extend(custom);
    }
    Ok(out)
}

/// Reads the first layer of an EXR into a [`Film`]. Channels `a.b` go to layer
/// `a`; dot-less `R, G, B, A` form the beauty; other dot-less channels are
/// single-channel layers named by the channel (`Z`, `samples`).
pub fn read_exr(path: &Path) -> Result<Film, OutputError> {
    let err = |e: exr::error::Error| OutputError::Exr {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(err)?;
    let dw = image.attributes.display_window;
    let layer = &image.layer_data;
    let (w, h) = (layer.size.0, layer.size.1);
    let pos = layer.attributes.layer_position;
    let rel_x = (pos.0 - dw.position.0).max(0) as u32;
    let rel_y = (pos.1 - dw.position.1).max(0) as u32;
    let window = PixelRect {
        x0: rel_x,
        y0: rel_y,
        x1: rel_x + w as u32,
        y1: rel_y + h as u32,
    };
    let n = w * h;
    // Group channels by layer, preserving a canonical beauty order.
    // (layer name, its channels as (name, values)).
    type Group = (String, Vec<(String, Vec<f32>)>);
    let mut groups: Vec<Group> = Vec::new();
    for ch in &layer.channel_data.list {
        let full = ch.name.to_string();
        let values: Vec<f32> = ch.sample_data.values_as_f32().collect();
        let (lname, cname) = match full.rfind('.') {
            Some(i) => (full[..i].to_string(), full[i + 1..].to_string()),
            None if ["R", "G", "B", "A"].contains(&full.as_str()) => (String::new(), full.clone()),
            // Single-channel layer stored under "" with its own name (see Film::layer).
            None => (format!("\u{0}{full}"), full.clone()),
        };
        match groups.iter_mut().find(|g| g.0 == lname) {
            Some(g) => g.1.push((cname, values)),
            None => groups.push((lname, vec![(cname, values)])),
        }
    }
    let order = |c: &str| match c {
        "R" | "X" => 0,
        "G" | "Y" => 1,
        "B" | "Z" => 2,
        "A" => 3,
        _ => 4,
    };
    let mut layers = Vec::new();
    for (lname, mut chans) in groups {
        chans.sort_by(|a, b| order(&a.0).cmp(&order(&b.0)).then(a.0.cmp(&b.0)));
        let name = if lname.starts_with('\u{0}') {
            String::new()
        } else {
            lname
        };
        let stride = chans.len();
        let mut data = vec![0.0f32; n * stride];
        for (c, (_, values)) in chans.iter().enumerate() {
            for (i, v) in values.iter().enumerate().take(n) {
                data[i * stride + c] = *v;
            }
        }
        layers.push(Layer {
            name,
            channels: chans.into_iter().map(|c| c.0).collect(),
            data,
        });
    }
    // Beauty first.
    layers.sort_by_key(|l| !(l.name.is_empty() && l.channels.len() > 1));
    Ok(Film {
        full_width: dw.size.0 as u32,
        full_height: dw.size.1 as u32,
        data_window: window,
        layers,
    })
}

/// Tone map of the PNG preview (applied after the exposure, before sRGB encoding).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ToneMap {
    /// `min(x, 1)`.
    Clamp,
    /// `x/(1+x)` (Reinhard et al. 2002, eq. 3).
    Reinhard,
    /// Narkowicz's 2015 fit of the ACES filmic curve:
    /// `x(2.51x+0.03) / (x(2.43x+0.59)+0.14)`.
    #[default]
    Aces,
}

impl ToneMap {
    pub fn apply(self, x: f32) -> f32 {
        let x = if x.is_finite() { x.max(0.0) } else { 0.0 };
        match self {
            ToneMap::Clamp => x.min(1.0),
            ToneMap::Reinhard => x / (1.0 + x),
            ToneMap::Aces => {
                ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0)
            }
        }
    }
}

/// The sRGB transfer function (IEC 61966-2-1), linear `[0,1]` → encoded `[0,1]`.
pub fn srgb_encode(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Writes the data window of `layer` (`""` = beauty; its first three channels,
/// or one channel as grey) as an 8-bit sRGB PNG: `srgb(tonemap(2^EV · x))`.
pub fn write_png_preview(
    path: &Path,
    film: &Film,
    layer: &str,
    exposure_ev: f32,
    tonemap: ToneMap,
) -> Result<(), OutputError> {
    let l = film.layer(layer).ok_or_else(|| OutputError::NoSuchLayer {
        path: path.to_path_buf(),
        layer: layer.to_string(),
    })?;
    let (w, h) = film.window_size();
    if w == 0 || h == 0 {
        return Err(OutputError::Empty {
            path: path.to_path_buf(),
        });
    }
    let scale = exposure_ev.exp2();
    let s = l.stride();
    let mut img = image::RgbImage::new(w, h);
    for (i, px) in img.pixels_mut().enumerate() {
        let p = l.pixel(i);
        let rgb = if s >= 3 {
            [p[0], p[1], p[2]]
        } else {
            [p[0]; 3]
        };
        let enc = |v: f32| (srgb_encode(tonemap.apply(v * scale)) * 255.0 + 0.5) as u8;
        *px = image::Rgb([enc(rgb[0]), enc(rgb[1]), enc(rgb[2])]);
    }
    let tmp = temp_path(path);
    if let Err(e) = img.save_with_format(&tmp, image::ImageFormat::Png) {
        let _ = std::fs::remove_file(&tmp);
        return Err(OutputError::Png {
            path: path.to_path_buf(),
            message: e.to_string(),
        });
    }
    rename_into_place(&tmp, path)
}

/// `exr` takes its channel list as a `SmallVec`; this keeps the `smallvec` crate
/// out of our dependency list by going through the re-export.
mod smallvec_shim {
    use exr::prelude::AnyChannel;
    use exr::prelude::FlatSamples;

    pub type Channels = exr::prelude::SmallVec<[AnyChannel<FlatSamples>; 4]>;

    pub struct SmallVecChannels;
    impl SmallVecChannels {
        pub fn from_vec(v: Vec<AnyChannel<FlatSamples>>) -> Channels {
            Channels::from_vec(v)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_whole_files_and_leave_no_temporaries() {
        let dir = std::env::temp_dir().join(format!("render-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("out.json");
        write_file_atomically(&path, b"first, longer contents").expect("first write");
        write_file_atomically(&path, b"second").expect("second write");
        assert_eq!(std::fs::read(&path).expect("read"), b"second");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, ["out.json"], "only the output remains");
        let missing = dir.join("no-such-dir/out.json");
        let err = write_file_atomically(&missing, b"x").expect_err("missing directory");
        assert!(err.to_string().contains("no-such-dir/out.json"), "{err}");
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn tone_maps_are_monotone_and_bounded() {
        for tm in [ToneMap::Clamp, ToneMap::Reinhard, ToneMap::Aces] {
            let mut last = -1.0;
            for i in 0..100 {
                let v = tm.apply(i as f32 * 0.1);
                assert!((0.0..=1.0).contains(&v));
                assert!(v >= last);
                last = v;
            }
            assert_eq!(tm.apply(f32::NAN), 0.0);
        }
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_encode(0.5) - 0.7354).abs() < 1e-3);
    }
}
