//! Shared test helpers: a deterministic RNG, temp dirs, asset lookup, and a tiny
//! glTF writer for crafted files.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use glam::Vec3;
use serde_json::{Value, json};

/// SplitMix64 (Steele, Lea, Flood 2014): fixed seeds, no dependency.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    /// Uniform direction on the unit sphere.
    pub fn direction(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f32::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A fresh directory under the system temp dir.
pub fn temp_dir(name: &str) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir =
        std::env::temp_dir().join(format!("bvh-scene-test-{}-{name}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

/// `$RENDER_ASSETS`, else `<repo>/../shared/assets`; `None` (with a printed reason) when absent.
pub fn assets() -> Option<PathBuf> {
    let dir = std::env::var_os("RENDER_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/assets"));
    if dir.join("gltf").is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "skipping: assets not found at {} (set RENDER_ASSETS)",
            dir.display()
        );
        None
    }
}

/// Every .gltf/.glb under `dir`, sorted.
pub fn gltf_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if matches!(p.extension().and_then(|e| e.to_str()), Some("gltf" | "glb")) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Standard base64 (RFC 4648), for `data:` URIs.
pub fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(T[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Builds a glTF JSON document with one binary buffer.
pub struct GltfBuilder {
    pub bin: Vec<u8>,
    pub views: Vec<Value>,
    pub accessors: Vec<Value>,
    pub meshes: Vec<Value>,
    pub nodes: Vec<Value>,
    pub materials: Vec<Value>,
    /// Extra top-level keys (cameras, extensions, textures, …).
    pub extra: serde_json::Map<String, Value>,
    pub scene_nodes: Option<Vec<usize>>,
}

impl Default for GltfBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl GltfBuilder {
    pub fn new() -> Self {
        GltfBuilder {
            bin: Vec::new(),
            views: Vec::new(),
            accessors: Vec::new(),
            meshes: Vec::new(),
            nodes: Vec::new(),
            materials: Vec::new(),
            extra: serde_json::Map::new(),
            scene_nodes: None,
        }
    }

    fn view(&mut self, bytes: &[u8]) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.views
            .push(json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()}));
        self.views.len() - 1
    }

    /// f32 accessor of `kind` ("VEC3", "VEC2", …); min/max set for VEC3.
    pub fn floats(&mut self, data: &[f32], kind: &str) -> usize {
        let n = match kind {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            _ => 4,
        };
        let bytes: Vec<u8> = data.iter().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.view(&bytes);
        let mut acc = json!({"bufferView": view, "componentType": 5126, "count": data.len() / n, "type": kind});
        if n == 3 {
            let mut min = [f32::INFINITY; 3];
            let mut max = [f32::NEG_INFINITY; 3];
            for c in data.chunks(3) {
                for k in 0..3 {
                    min[k] = min[k].min(c[k]);
                    max[k] = max[k].max(c[k]);
                }
            }
            acc["min"] = json!(min);
            acc["max"] = json!(max);
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    /// Index accessor with component type 5121 (u8), 5123 (u16) or 5125 (u32).
    pub fn indices(&mut self, data: &[u32], component_type: u32) -> usize {
        let bytes: Vec<u8> = match component_type {
            5121 => data.iter().map(|&i| i as u8).collect(),
            5123 => data
                .iter()
                .flat_map(|&i| (i as u16).to_le_bytes())
                .collect(),
            _ => data.iter().flat_map(|&i| i.to_le_bytes()).collect(),
        };
        let view = self.view(&bytes);
        self.accessors.push(json!({"bufferView": view, "componentType": component_type, "count": data.len(), "type": "SCALAR"}));
        self.accessors.len() - 1
    }

    /// Raw bytes as a buffer view; returns the view index.
    pub fn raw_view(&mut self, bytes: &[u8]) -> usize {
        self.view(bytes)
    }

    /// A mesh with one primitive; returns the mesh index.
    pub fn mesh(
        &mut self,
        attributes: Value,
        indices: Option<usize>,
        mode: u32,
        material: Option<usize>,
    ) -> usize {
        let mut prim = json!({"attributes": attributes, "mode": mode});
        if let Some(i) = indices {
            prim["indices"] = json!(i);
        }
        if let Some(m) = material {
            prim["material"] = json!(m);
        }
        self.meshes.push(json!({"primitives": [prim]}));
        self.meshes.len() - 1
    }

    pub fn node(&mut self, node: Value) -> usize {
        self.nodes.push(node);
        self.nodes.len() - 1
    }

    pub fn material(&mut self, m: Value) -> usize {
        self.materials.push(m);
        self.materials.len() - 1
    }

    pub fn document(&self, buffer_uri: &str) -> Value {
        let roots: Vec<usize> = self
            .scene_nodes
            .clone()
            .unwrap_or_else(|| (0..self.nodes.len()).collect());
        let mut doc = json!({
            "asset": {"version": "2.0"},
            "scene": 0,
            "scenes": [{"nodes": roots}],
            "nodes": self.nodes,
            "meshes": self.meshes,
            "accessors": self.accessors,
            "bufferViews": self.views,
            "buffers": [{"uri": buffer_uri, "byteLength": self.bin.len()}],
        });
        if !self.materials.is_empty() {
            doc["materials"] = json!(self.materials);
        }
        for (k, v) in &self.extra {
            doc[k] = v.clone();
        }
        doc
    }

    /// Writes `<dir>/<name>.gltf` with an external `<name>.bin`.
    pub fn write(&self, dir: &Path, name: &str) -> PathBuf {
        let bin_name = format!("{name}.bin");
        std::fs::write(dir.join(&bin_name), &self.bin).expect("write bin");
        let path = dir.join(format!("{name}.gltf"));
        std::fs::write(
            &path,
            serde_json::to_string_pretty(&self.document(&bin_name)).expect("json"),
        )
        .expect("write gltf");
        path
    }

    /// Writes `<dir>/<name>.gltf` with the buffer as a `data:` URI.
    pub fn write_embedded(&self, dir: &Path, name: &str) -> PathBuf {
        let uri = format!("data:application/octet-stream;base64,{}", base64(&self.bin));
        let path = dir.join(format!("{name}.gltf"));
        std::fs::write(
            &path,
            serde_json::to_string(&self.document(&uri)).expect("json"),
        )
        .expect("write gltf");
        path
    }

    /// Writes `<dir>/<name>.glb`.
    pub fn write_glb(&self, dir: &Path, name: &str) -> PathBuf {
        let mut doc = self.document("");
        doc["buffers"] = json!([{"byteLength": self.bin.len()}]);
        let mut js = serde_json::to_vec(&doc).expect("json");
        while !js.len().is_multiple_of(4) {
            js.push(b' ');
        }
        let mut bin = self.bin.clone();
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let total = 12 + 8 + js.len() + 8 + bin.len();
        let mut out = Vec::new();
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(js.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&js);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
        let path = dir.join(format!("{name}.glb"));
        std::fs::write(&path, out).expect("write glb");
        path
    }
}

/// A unit quad in the z = 0 plane, [0,1]², facing +Z, with UVs: (positions, normals, uvs, indices).
pub fn quad() -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<u32>) {
    (
        vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0],
        vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        vec![0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        vec![0, 1, 2, 0, 2, 3],
    )
}

/// A builder holding one quad mesh (mesh 0) with POSITION/NORMAL/TEXCOORD_0, material optional.
pub fn quad_builder(material: Option<usize>) -> GltfBuilder {
    let mut b = GltfBuilder::new();
    let (p, n, uv, idx) = quad();
    let pa = b.floats(&p, "VEC3");
    let na = b.floats(&n, "VEC3");
    let ta = b.floats(&uv, "VEC2");
    let ia = b.indices(&idx, 5123);
    b.mesh(
        json!({"POSITION": pa, "NORMAL": na, "TEXCOORD_0": ta}),
        Some(ia),
        4,
        material,
    );
    b
}
