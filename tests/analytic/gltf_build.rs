//! Small glTF scenes written by the tests themselves (into a temp dir): quads,
//! Lambert/emissive materials (optionally with an emissive PNG texture), one
//! camera, scene extras. Plus the two file writers the scenes need: an
//! uncompressed PNG (stored deflate blocks) and a float lat-long EXR.

use std::path::{Path, PathBuf};

use glam::{Mat3, Quat, Vec3};
use serde_json::{Value, json};

/// A material: Lambert `base` (metallic 0, roughness 1), emission
/// `emissive × strength`, optionally × an sRGB PNG texture (NEAREST, CLAMP).
#[derive(Clone, Debug)]
pub struct Mat {
    pub base: Vec3,
    pub emissive: Vec3,
    pub strength: f32,
    /// `(width, height, RGB bytes row-major, row 0 = top = uv v 0)`.
    pub emissive_texture: Option<(u32, u32, Vec<u8>)>,
}

impl Mat {
    pub fn lambert(rho: f32) -> Mat {
        Mat {
            base: Vec3::splat(rho),
            emissive: Vec3::ZERO,
            strength: 1.0,
            emissive_texture: None,
        }
    }
}

/// A quad `a, b, c, d` (counter-clockwise seen from its front) with uv
/// `(0,0), (1,0), (1,1), (0,1)` at the corners.
#[derive(Clone, Debug)]
pub struct Quad {
    pub corners: [Vec3; 4],
    pub material: usize,
}

/// A perspective camera at `position` looking along `forward` with `up`.
#[derive(Clone, Copy, Debug)]
pub struct Cam {
    pub position: Vec3,
    pub forward: Vec3,
    pub up: Vec3,
    pub yfov: f32,
}

/// The rotation taking the camera's local −Z to `forward` and +Y to (the
/// orthogonalised) `up`.
pub fn look_rotation(forward: Vec3, up: Vec3) -> Quat {
    let f = forward.normalize();
    let r = f.cross(up).normalize();
    let u = r.cross(f);
    Quat::from_mat3(&Mat3::from_cols(r, u, -f)).normalize()
}

/// Writes `dir/name.gltf` (+ `.bin` and textures) and returns its path.
pub fn write_scene(
    dir: &Path,
    name: &str,
    quads: &[Quad],
    mats: &[Mat],
    cam: Cam,
    scene_extras: Value,
) -> PathBuf {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    let push_f32 = |bin: &mut Vec<u8>, vals: &[f32]| {
        for v in vals {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    };
    for q in quads {
        let n = (q.corners[1] - q.corners[0])
            .cross(q.corners[2] - q.corners[0])
            .normalize();
        let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for c in q.corners {
            lo = lo.min(c);
            hi = hi.max(c);
        }
        let base = accessors.len();
        let mut add = |bin: &mut Vec<u8>, data: &[f32], ty: &str, extra: Value| {
            let off = bin.len();
            push_f32(bin, data);
            views.push(json!({"buffer": 0, "byteOffset": off, "byteLength": data.len() * 4}));
            let comps = if ty == "VEC3" { 3 } else { 2 };
            let mut acc = json!({"bufferView": views.len() - 1, "componentType": 5126,
                "count": data.len() / comps, "type": ty});
            if let (Value::Object(a), Value::Object(e)) = (&mut acc, extra) {
                a.extend(e);
            }
            accessors.push(acc);
        };
        let pos: Vec<f32> = q.corners.iter().flat_map(|c| c.to_array()).collect();
        add(
            &mut bin,
            &pos,
            "VEC3",
            json!({"min": lo.to_array(), "max": hi.to_array()}),
        );
        let nrm: Vec<f32> = (0..4).flat_map(|_| n.to_array()).collect();
        add(&mut bin, &nrm, "VEC3", json!({}));
        add(
            &mut bin,
            &[0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0],
            "VEC2",
            json!({}),
        );
        let off = bin.len();
        for i in [0u16, 1, 2, 0, 2, 3] {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": off, "byteLength": 12}));
        accessors.push(json!({"bufferView": views.len() - 1, "componentType": 5123,
            "count": 6, "type": "SCALAR"}));
        meshes.push(json!({"primitives": [{"attributes": {"POSITION": base,
            "NORMAL": base + 1, "TEXCOORD_0": base + 2}, "indices": base + 3,
            "material": q.material}]}));
        nodes.push(json!({"mesh": meshes.len() - 1}));
    }
    let rot = look_rotation(cam.forward, cam.up);
    nodes.push(json!({"camera": 0, "translation": cam.position.to_array(),
        "rotation": rot.to_array()}));
    let mut textures = Vec::new();
    let mut images = Vec::new();
    let materials: Vec<Value> = mats
        .iter()
        .map(|m| {
            let mut v = json!({
                "pbrMetallicRoughness": {"baseColorFactor": [m.base.x, m.base.y, m.base.z, 1.0],
                    "metallicFactor": 0.0, "roughnessFactor": 1.0},
                "emissiveFactor": m.emissive.to_array(),
                "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": m.strength}}
            });
            if let Some((w, h, rgb)) = &m.emissive_texture {
                let file = format!("{name}-emissive{}.png", images.len());
                write_png(&dir.join(&file), *w, *h, rgb);
                images.push(json!({"uri": file}));
                textures.push(json!({"source": images.len() - 1, "sampler": 0}));
                v["emissiveTexture"] = json!({"index": textures.len() - 1});
            }
            v
        })
        .collect();
    let bin_name = format!("{name}.bin");
    std::fs::write(dir.join(&bin_name), &bin).expect("write bin");
    let node_ids: Vec<usize> = (0..nodes.len()).collect();
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_materials_emissive_strength"],
        "scene": 0,
        "scenes": [{"nodes": node_ids, "extras": scene_extras}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "cameras": [{"type": "perspective", "perspective": {"yfov": cam.yfov,
            "aspectRatio": 1.0, "znear": 0.001}}],
        "buffers": [{"uri": bin_name, "byteLength": bin.len()}],
        "bufferViews": views,
        "accessors": accessors,
    });
    if !images.is_empty() {
        doc["images"] = Value::Array(images);
        doc["textures"] = Value::Array(textures);
        // NEAREST / NEAREST, CLAMP_TO_EDGE.
        doc["samplers"] = json!([{"magFilter": 9728, "minFilter": 9728,
            "wrapS": 33071, "wrapT": 33071}]);
    }
    let path = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, serde_json::to_string_pretty(&doc).expect("json")).expect("write gltf");
    path
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// An 8-bit RGB PNG with uncompressed (stored) deflate blocks (RFC 1950/1951).
pub fn write_png(path: &Path, w: u32, h: u32, rgb: &[u8]) {
    let mut raw = Vec::new();
    for y in 0..h as usize {
        raw.push(0u8); // filter: none
        raw.extend_from_slice(&rgb[y * w as usize * 3..(y + 1) * w as usize * 3]);
    }
    let mut z = vec![0x78u8, 0x01];
    let chunks: Vec<&[u8]> = raw.chunks(65535).collect();
    for (k, c) in chunks.iter().enumerate() {
        z.push(u8::from(k + 1 == chunks.len()));
        let len = c.len() as u16;
        z.extend_from_slice(&len.to_le_bytes());
        z.extend_from_slice(&(!len).to_le_bytes());
        z.extend_from_slice(c);
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &x in &raw {
        a = (a + u32::from(x)) % 65521;
        b = (b + a) % 65521;
    }
    z.extend_from_slice(&((b << 16) | a).to_be_bytes());
    let mut png = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    let mut chunk = |ty: &[u8; 4], data: &[u8]| {
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut td = ty.to_vec();
        td.extend_from_slice(data);
        png.extend_from_slice(&td);
        png.extend_from_slice(&crc32(&td).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &z);
    chunk(b"IEND", &[]);
    std::fs::write(path, png).expect("write png");
}

/// A float32 RGB EXR of `w × h` texels, `texel(x, y)` with row 0 at the top.
pub fn write_latlong_exr(
    path: &Path,
    w: usize,
    h: usize,
    texel: impl Fn(usize, usize) -> Vec3 + Sync,
) {
    exr::prelude::write_rgb_file(path, w, h, |x, y| {
        let t = texel(x, y);
        (t.x, t.y, t.z)
    })
    .expect("write exr");
}

/// Adds a white `KHR_lights_punctual` point light of `intensity` W/sr at
/// `position` to the scene file at `path`.
pub fn add_point_light(path: &Path, position: Vec3, intensity: f32) {
    let mut doc: Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("json");
    doc["extensionsUsed"]
        .as_array_mut()
        .expect("array")
        .push(json!("KHR_lights_punctual"));
    doc["extensions"] = json!({"KHR_lights_punctual": {"lights": [
        {"type": "point", "color": [1.0, 1.0, 1.0], "intensity": intensity}]}});
    let nodes = doc["nodes"].as_array_mut().expect("nodes");
    nodes.push(json!({"translation": position.to_array(),
        "extensions": {"KHR_lights_punctual": {"light": 0}}}));
    let n = nodes.len() - 1;
    doc["scenes"][0]["nodes"]
        .as_array_mut()
        .expect("scene nodes")
        .push(json!(n));
    std::fs::write(path, serde_json::to_string_pretty(&doc).expect("json")).expect("write");
}
