//! Texture decoding (to linear RGBA f32) and sampling.

use glam::{Mat3, Vec2, Vec4, vec2};

use crate::{Texture, TextureRef, WrapMode};

/// How an image's RGB channels are encoded; alpha is always linear (glTF 2.0 §3.9.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum ColorSpace {
    /// baseColorTexture, emissiveTexture.
    Srgb,
    /// metallicRoughnessTexture and other data textures.
    Linear,
}

/// sRGB transfer function, decoded: IEC 61966-2-1:1999, §5.2.
/// `c ≤ 0.04045 → c/12.92`, else `((c + 0.055)/1.055)^2.4`.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Converts decoded image data into linear RGBA texels.
pub(crate) fn texels_from_image(data: &gltf::image::Data, space: ColorSpace) -> Vec<Vec4> {
    use gltf::image::Format;
    let (channels, bytes_per_channel) = match data.format {
        Format::R8 => (1, 1),
        Format::R8G8 => (2, 1),
        Format::R8G8B8 => (3, 1),
        Format::R8G8B8A8 => (4, 1),
        Format::R16 => (1, 2),
        Format::R16G16 => (2, 2),
        Format::R16G16B16 => (3, 2),
        Format::R16G16B16A16 => (4, 2),
        Format::R32G32B32FLOAT => (3, 4),
        Format::R32G32B32A32FLOAT => (4, 4),
    };
    // 8-bit channels go through a 256-entry table: one powf per code, not per texel.
    let lut: Vec<f32> = (0..256)
        .map(|c| {
            let x = c as f32 / 255.0;
            match space {
                ColorSpace::Srgb => srgb_to_linear(x),
                ColorSpace::Linear => x,
            }
        })
        .collect();
    let channel = |px: &[u8], c: usize| -> f32 {
        let b = &px[c * bytes_per_channel..];
        match bytes_per_channel {
            1 => b[0] as f32 / 255.0,
            2 => u16::from_le_bytes([b[0], b[1]]) as f32 / 65535.0,
            _ => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        }
    };
    let colour = |px: &[u8], c: usize| -> f32 {
        if bytes_per_channel == 1 {
            lut[px[c] as usize]
        } else {
            let x = channel(px, c);
            match space {
                // Float images are linear already (glTF allows only PNG/JPEG, so this is moot).
                ColorSpace::Srgb if bytes_per_channel == 2 => srgb_to_linear(x),
                _ => x,
            }
        }
    };
    let pixel_size = channels * bytes_per_channel;
    let count = (data.width as usize) * (data.height as usize);
    data.pixels
        .chunks_exact(pixel_size)
        .take(count)
        .map(|px| match channels {
            // Grey (+ alpha): luminance replicated to RGB.
            1 => {
                let g = colour(px, 0);
                Vec4::new(g, g, g, 1.0)
            }
            2 => {
                let g = colour(px, 0);
                Vec4::new(g, g, g, channel(px, 1))
            }
            3 => Vec4::new(colour(px, 0), colour(px, 1), colour(px, 2), 1.0),
            _ => Vec4::new(colour(px, 0), colour(px, 1), colour(px, 2), channel(px, 3)),
        })
        .collect()
}

pub(crate) fn wrap_mode(mode: gltf::texture::WrappingMode) -> WrapMode {
    match mode {
        gltf::texture::WrappingMode::ClampToEdge => WrapMode::ClampToEdge,
        gltf::texture::WrappingMode::MirroredRepeat => WrapMode::MirroredRepeat,
        gltf::texture::WrappingMode::Repeat => WrapMode::Repeat,
    }
}

/// `KHR_texture_transform`: `uv' = T · R · S · (u, v, 1)` with
/// `R = [[cos, sin], [−sin, cos]]` as rows (ratified extension text; the draft's
/// GLSL had the sign of `sin` swapped). Check: the extension's example
/// (offset (0, 1), rotation π/2, scale ½) maps the unit square onto the lower-left
/// quadrant [0, ½] × [½, 1], rotated — tested in `tests/loader.rs`.
pub(crate) fn texture_transform(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> Mat3 {
    let (s, c) = rotation.sin_cos();
    Mat3::from_cols(
        glam::Vec3::new(c * scale[0], -s * scale[0], 0.0),
        glam::Vec3::new(s * scale[1], c * scale[1], 0.0),
        glam::Vec3::new(offset[0], offset[1], 1.0),
    )
}

/// Texel coordinate `i` for wrap mode on an axis of `n` texels.
fn wrap(i: i64, n: i64, mode: WrapMode) -> usize {
    let r = match mode {
        WrapMode::Repeat => i.rem_euclid(n),
        WrapMode::ClampToEdge => i.clamp(0, n - 1),
        WrapMode::MirroredRepeat => {
            let period = 2 * n;
            let k = i.rem_euclid(period);
            if k < n { k } else { period - 1 - k }
        }
    };
    r as usize
}

impl Texture {
    fn texel(&self, x: i64, y: i64) -> Vec4 {
        let w = self.width as i64;
        let h = self.height as i64;
        let xi = wrap(x, w, self.wrap_s);
        let yi = wrap(y, h, self.wrap_t);
        self.texels
            .get(yi * self.width as usize + xi)
            .copied()
            .unwrap_or(Vec4::ONE)
    }

    /// Samples at texture coordinate `uv` (glTF: (0, 0) = top-left of the image),
    /// bilinear or nearest per the sampler, with the sampler's wrap modes. No mip-mapping.
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        if self.width == 0 || self.height == 0 || !uv.is_finite() {
            return Vec4::ONE;
        }
        // Texel centres sit at half-integers: x = u·W − ½.
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        if !self.bilinear {
            return self.texel(x.round() as i64, y.round() as i64);
        }
        let x0 = x.floor();
        let y0 = y.floor();
        let fx = x - x0;
        let fy = y - y0;
        let (x0, y0) = (x0 as i64, y0 as i64);
        let a = self.texel(x0, y0).lerp(self.texel(x0 + 1, y0), fx);
        let b = self.texel(x0, y0 + 1).lerp(self.texel(x0 + 1, y0 + 1), fx);
        a.lerp(b, fy)
    }
}

impl TextureRef {
    /// The transformed texture coordinate.
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let p = self.transform * glam::Vec3::new(uv.x, uv.y, 1.0);
        vec2(p.x, p.y)
    }
}
