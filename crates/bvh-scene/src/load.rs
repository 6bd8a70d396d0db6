//! glTF document → flat world-space geometry, materials, lights and cameras.
//! The BVH is built from this in `scene.rs`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};

use crate::accessor::{AccessorFault, read_floats, read_indices};
use crate::extras;
use crate::texture::{ColorSpace, texels_from_image, texture_transform, wrap_mode};
use crate::{
    AlphaMode, Camera, Light, LoadOptions, Material, Projection, SceneError, SceneLecture, Texture,
    TextureRef,
};

/// Extensions that may appear in `extensionsRequired`: the ones this crate implements.
/// `KHR_mesh_quantization` is implemented by `accessor.rs` (every component type,
/// normalized or not, for every attribute).
pub const SUPPORTED_REQUIRED_EXTENSIONS: [&str; 4] = [
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_texture_transform",
    "KHR_mesh_quantization",
];

/// One triangle's shading record: world-space vertex indices and material.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TriRecord {
    pub vertices: [u32; 3],
    pub material: u32,
}

/// World-space vertex attributes. `uvs`/`colors` are empty when no primitive of the
/// scene has them (then uv = 0, colour = 1 everywhere, at no memory cost).
#[derive(Default)]
pub(crate) struct Geometry {
    pub positions: Vec<Vec3>,
    /// Unit shading normals; zero for primitives without `NORMAL` (flat shading).
    pub normals: Vec<Vec3>,
    pub uvs: Vec<Vec2>,
    pub colors: Vec<Vec4>,
    pub triangles: Vec<TriRecord>,
    /// Per entry of `triangles`: its index in the source order (see [`source_order`]).
    pub sources: Vec<u32>,
}

pub(crate) struct Loaded {
    pub geometry: Geometry,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    pub lights: Vec<Light>,
    pub cameras: Vec<Camera>,
    pub lecture: SceneLecture,
    pub unique_triangles: usize,
    pub degenerate_triangles: usize,
    pub meshes: usize,
    pub instances: usize,
    pub skipped_primitives: usize,
    pub warnings: Vec<String>,
}

/// A primitive decoded in object space (shared by all instances of its mesh).
struct ObjectPrimitive {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    uvs: Option<Vec<Vec2>>,
    colors: Option<Vec<Vec4>>,
    triangles: Vec<[u32; 3]>,
    /// `TRIANGLE_FAN` (numbered last in the source order).
    fan: bool,
}

/// The triangles of one primitive of one node, in the loader's traversal.
struct SourceBlock {
    node: usize,
    /// Position among the mesh's triangle primitives.
    primitive: usize,
    /// Triangles of the primitive, degenerate ones included.
    triangles: usize,
    fan: bool,
}

/// First source index of every block: the numbering of the reference engines'
/// triangle soup (`../shared/peers/embree_rays.py`, which flattens the file with
/// trimesh, `process=False`):
///
/// * nodes in the order of trimesh's glTF traversal: a stack seeded with the
///   scene's root nodes in file order, popping the *last* entry and pushing the
///   popped node's children in file order — a depth-first pre-order that visits
///   the last root first and, below every node, the last child first;
/// * within a node, its mesh's triangle primitives in file order (points and
///   lines have no triangles and take no numbers);
/// * within a primitive, triangles in index order, **degenerate ones included**:
///   the loader drops zero-area triangles, but they keep their numbers, so the
///   ids of the others still match a soup that kept them;
/// * `TRIANGLE_FAN` primitives, which trimesh does not load, are numbered after
///   all other triangles (in this same node order).
///
/// Not replicated: trimesh skips the mesh of the first node that also carries a
/// camera; such a node's triangles are numbered as if it did not.
fn source_offsets(scene: &gltf::Scene<'_>, blocks: &[SourceBlock]) -> Vec<u32> {
    let mut rank: HashMap<usize, usize> = HashMap::new();
    let mut stack: Vec<gltf::Node<'_>> = scene.nodes().collect();
    while let Some(node) = stack.pop() {
        // A node reached twice (a malformed graph: shared child or cycle) keeps its
        // first rank and is expanded once, so the walk ends.
        if rank.contains_key(&node.index()) {
            continue;
        }
        rank.insert(node.index(), rank.len());
        stack.extend(node.children());
    }
    let mut order: Vec<usize> = (0..blocks.len()).collect();
    // Stable: blocks of one node instance stay in the loader's order.
    order.sort_by_key(|&b| {
        let k = &blocks[b];
        (
            k.fan,
            rank.get(&k.node).copied().unwrap_or(usize::MAX),
            k.primitive,
        )
    });
    let mut offsets = vec![0u32; blocks.len()];
    let mut next = 0u32;
    for b in order {
        offsets[b] = next;
        next += blocks[b].triangles as u32;
    }
    offsets
}

/// Identity of a primitive's geometry: files share accessors between meshes
/// (MetalRoughSpheresNoTextures: 102 meshes over 26 accessors), so geometry is
/// decoded, and counted as unique, once per distinct key.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
struct GeometryKey {
    mode: u32,
    indices: Option<usize>,
    position: Option<usize>,
    normal: Option<usize>,
    uv: Option<usize>,
    color: Option<usize>,
}

fn geometry_key(prim: &gltf::Primitive<'_>) -> GeometryKey {
    let acc = |s: gltf::Semantic| prim.get(&s).map(|a| a.index());
    GeometryKey {
        mode: prim.mode().as_gl_enum(),
        indices: prim.indices().map(|a| a.index()),
        position: acc(gltf::Semantic::Positions),
        normal: acc(gltf::Semantic::Normals),
        uv: acc(gltf::Semantic::TexCoords(0)),
        color: acc(gltf::Semantic::Colors(0)),
    }
}

fn glb_error(path: &Path, message: String) -> SceneError {
    SceneError::Glb {
        path: path.to_path_buf(),
        message,
    }
}

fn invalid(path: &Path, element: impl Into<String>, message: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        path: path.to_path_buf(),
        element: element.into(),
        message: message.into(),
    }
}

/// Reads and validates the document, checks required extensions, loads buffers.
fn open(path: &Path) -> Result<(gltf::Document, Vec<gltf::buffer::Data>), SceneError> {
    let bytes = std::fs::read(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let gltf = gltf::Gltf::from_slice_without_validation(&bytes).map_err(|e| match e {
        gltf::Error::Binary(e) => glb_error(path, e.to_string()),
        other => SceneError::Parse {
            path: path.to_path_buf(),
            message: other.to_string(),
        },
    })?;
    let gltf::Gltf { document, mut blob } = gltf;
    let mut json = document.into_json();
    if let Some(ext) = json
        .extensions_required
        .iter()
        .find(|e| !SUPPORTED_REQUIRED_EXTENSIONS.contains(&e.as_str()))
    {
        return Err(SceneError::UnsupportedExtension {
            path: path.to_path_buf(),
            extension: ext.clone(),
        });
    }
    // The gltf crate rejects required extensions it has no feature for (e.g.
    // KHR_mesh_quantization, which we implement ourselves): validate without the list.
    json.extensions_required.clear();
    let document = gltf::Document::from_json(json).map_err(|e| SceneError::Parse {
        path: path.to_path_buf(),
        message: match e {
            gltf::Error::Validation(list) => list
                .iter()
                .map(|(p, err)| format!("{p}: {err}"))
                .collect::<Vec<_>>()
                .join("; "),
            other => other.to_string(),
        },
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let data = gltf::buffer::Data::from_source_and_blob(buffer.source(), Some(base), &mut blob)
            .map_err(|e| SceneError::Buffer {
                path: path.to_path_buf(),
                index: buffer.index(),
                message: match buffer.source() {
                    gltf::buffer::Source::Uri(uri) if !uri.starts_with("data:") => {
                        format!("cannot load `{uri}`: {e}")
                    }
                    _ => e.to_string(),
                },
            })?;
        if data.0.len() < buffer.length() {
            return Err(SceneError::Buffer {
                path: path.to_path_buf(),
                index: buffer.index(),
                message: format!(
                    "declares {} bytes but holds {}",
                    buffer.length(),
                    data.0.len()
                ),
            });
        }
        buffers.push(data);
    }
    Ok((document, buffers))
}

/// Decodes and caches textures per (glTF texture, colour space).
struct TextureCache<'a> {
    path: &'a Path,
    base: PathBuf,
    buffers: &'a [gltf::buffer::Data],
    cache: HashMap<(usize, ColorSpace), u32>,
    textures: Vec<Texture>,
    warnings: Vec<String>,
}

impl TextureCache<'_> {
    fn get(
        &mut self,
        info: &gltf::texture::Info<'_>,
        space: ColorSpace,
        what: &str,
        material: usize,
    ) -> Result<TextureRef, SceneError> {
        let texture = info.texture();
        let key = (texture.index(), space);
        let index = match self.cache.get(&key) {
            Some(&i) => i,
            None => {
                let image = texture.source();
                let image_index = image.index();
                let source = image.source();
                if let gltf::image::Source::View { view, .. } = &source {
                    let ok = self
                        .buffers
                        .get(view.buffer().index())
                        .is_some_and(|b| view.offset() + view.length() <= b.0.len());
                    if !ok {
                        return Err(SceneError::Image {
                            path: self.path.to_path_buf(),
                            index: image_index,
                            message: format!("bufferView {} is out of range", view.index()),
                        });
                    }
                }
                let data = gltf::image::Data::from_source(source, Some(&self.base), self.buffers)
                    .map_err(|e| SceneError::Image {
                    path: self.path.to_path_buf(),
                    index: image_index,
                    message: match image.source() {
                        gltf::image::Source::Uri { uri, .. } if !uri.starts_with("data:") => {
                            format!("cannot load `{uri}`: {e}")
                        }
                        _ => e.to_string(),
                    },
                })?;
                let sampler = texture.sampler();
                let t = Texture {
                    width: data.width,
                    height: data.height,
                    texels: texels_from_image(&data, space),
                    wrap_s: wrap_mode(sampler.wrap_s()),
                    wrap_t: wrap_mode(sampler.wrap_t()),
                    bilinear: !matches!(
                        sampler.mag_filter(),
                        Some(gltf::texture::MagFilter::Nearest)
                    ),
                };
                let i = self.textures.len() as u32;
                self.textures.push(t);
                self.cache.insert(key, i);
                i
            }
        };
        let (transform, tex_coord) = match info.texture_transform() {
            Some(tt) => (
                texture_transform(tt.offset(), tt.rotation(), tt.scale()),
                tt.tex_coord().unwrap_or(info.tex_coord()),
            ),
            None => (Mat3::IDENTITY, info.tex_coord()),
        };
        if tex_coord != 0 {
            self.warnings.push(format!(
                "material {material}: {what} uses TEXCOORD_{tex_coord}; only TEXCOORD_0 is loaded, it is used instead"
            ));
        }
        Ok(TextureRef {
            texture: index,
            tex_coord,
            transform,
        })
    }
}

fn convert_material(
    m: &gltf::Material<'_>,
    index: usize,
    textures: &mut TextureCache<'_>,
    path: &Path,
) -> Result<Material, SceneError> {
    let pbr = m.pbr_metallic_roughness();
    let base_color_texture = pbr
        .base_color_texture()
        .map(|t| textures.get(&t, ColorSpace::Srgb, "baseColorTexture", index))
        .transpose()?;
    let metallic_roughness_texture = pbr
        .metallic_roughness_texture()
        .map(|t| textures.get(&t, ColorSpace::Linear, "metallicRoughnessTexture", index))
        .transpose()?;
    let emissive_texture = m
        .emissive_texture()
        .map(|t| textures.get(&t, ColorSpace::Srgb, "emissiveTexture", index))
        .transpose()?;
    let strength = m.emissive_strength().unwrap_or(1.0);
    let extras_value = extras::parse_raw(m.extras())
        .map_err(|msg| invalid(path, format!("material {index} extras"), msg))?;
    let lecture = extras::material_lecture(extras_value.as_ref())
        .map_err(|msg| invalid(path, format!("material {index} extras.lecture"), msg))?;
    let alpha_mode = match m.alpha_mode() {
        gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
        gltf::material::AlphaMode::Mask => AlphaMode::Mask {
            cutoff: m.alpha_cutoff().unwrap_or(0.5),
        },
        gltf::material::AlphaMode::Blend => AlphaMode::Blend,
    };
    Ok(Material {
        name: m.name().map(str::to_owned),
        base_color: Vec4::from_array(pbr.base_color_factor()),
        base_color_texture,
        metallic: pbr.metallic_factor(),
        roughness: pbr.roughness_factor(),
        metallic_roughness_texture,
        emissive: Vec3::from_array(m.emissive_factor()) * strength,
        emissive_texture,
        double_sided: m.double_sided(),
        alpha_mode,
        lecture,
    })
}

/// The glTF default material (spec §3.9.6): white, metallic 1, roughness 1, opaque.
pub(crate) fn default_material() -> Material {
    Material {
        name: Some("default".to_owned()),
        base_color: Vec4::ONE,
        base_color_texture: None,
        metallic: 1.0,
        roughness: 1.0,
        metallic_roughness_texture: None,
        emissive: Vec3::ZERO,
        emissive_texture: None,
        double_sided: false,
        alpha_mode: AlphaMode::Opaque,
        lecture: None,
    }
}

fn mesh_name(mesh: &gltf::Mesh<'_>) -> String {
    match mesh.name() {
        Some(n) => format!("mesh {} (`{n}`)", mesh.index()),
        None => format!("mesh {}", mesh.index()),
    }
}

/// Reads one primitive in object space; `Ok(None)` for non-triangle modes.
fn read_primitive(
    path: &Path,
    mesh: &gltf::Mesh<'_>,
    prim: &gltf::Primitive<'_>,
    buffers: &[gltf::buffer::Data],
) -> Result<Option<ObjectPrimitive>, SceneError> {
    use gltf::mesh::Mode;
    let (m, p) = (mesh.index(), prim.index());
    let acc_err = |f: AccessorFault| SceneError::Accessor {
        path: path.to_path_buf(),
        mesh: m,
        primitive: p,
        accessor: f.accessor,
        message: f.message,
    };
    let mode = prim.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        return Ok(None);
    }
    let pos_acc = prim
        .get(&gltf::Semantic::Positions)
        .ok_or_else(|| SceneError::Primitive {
            path: path.to_path_buf(),
            mesh: m,
            primitive: p,
            message: "no POSITION attribute".into(),
        })?;
    let positions: Vec<Vec3> = read_floats::<3>(&pos_acc, buffers)
        .map_err(acc_err)?
        .into_iter()
        .map(Vec3::from_array)
        .collect();
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(acc_err(AccessorFault {
            accessor: pos_acc.index(),
            message: format!("non-finite position {} at vertex {i}", positions[i]),
        }));
    }
    let n = positions.len();
    let check_len = |acc: &gltf::Accessor<'_>, len: usize, what: &str| {
        if len == n {
            Ok(())
        } else {
            Err(acc_err(AccessorFault {
                accessor: acc.index(),
                message: format!("{what} has {len} elements, POSITION has {n}"),
            }))
        }
    };
    let normals = match prim.get(&gltf::Semantic::Normals) {
        Some(acc) => {
            let v: Vec<Vec3> = read_floats::<3>(&acc, buffers)
                .map_err(acc_err)?
                .into_iter()
                .map(Vec3::from_array)
                .collect();
            check_len(&acc, v.len(), "NORMAL")?;
            Some(v)
        }
        None => None,
    };
    let uvs = match prim.get(&gltf::Semantic::TexCoords(0)) {
        Some(acc) => {
            let v: Vec<Vec2> = read_floats::<2>(&acc, buffers)
                .map_err(acc_err)?
                .into_iter()
                .map(Vec2::from_array)
                .collect();
            check_len(&acc, v.len(), "TEXCOORD_0")?;
            Some(v)
        }
        None => None,
    };
    let colors = match prim.get(&gltf::Semantic::Colors(0)) {
        Some(acc) => {
            let v: Vec<Vec4> = match acc.dimensions() {
                gltf::accessor::Dimensions::Vec3 => read_floats::<3>(&acc, buffers)
                    .map_err(acc_err)?
                    .into_iter()
                    .map(|c| Vec3::from_array(c).extend(1.0))
                    .collect(),
                _ => read_floats::<4>(&acc, buffers)
                    .map_err(acc_err)?
                    .into_iter()
                    .map(Vec4::from_array)
                    .collect(),
            };
            check_len(&acc, v.len(), "COLOR_0")?;
            Some(v)
        }
        None => None,
    };
    let indices: Vec<u32> = match prim.indices() {
        Some(acc) => read_indices(&acc, buffers, n).map_err(acc_err)?,
        None => (0..n as u32).collect(),
    };
    // glTF 2.0 §3.7.2.1 (primitive topologies): strip triangle i = (pᵢ, pᵢ₊₁₊ᵢ﹪₂, pᵢ₊₂₋ᵢ﹪₂),
    // fan triangle i = (pᵢ₊₁, pᵢ₊₂, p₀).
    let triangles: Vec<[u32; 3]> = match mode {
        Mode::Triangles => indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
        Mode::TriangleStrip => (0..indices.len().saturating_sub(2))
            .map(|i| {
                let odd = i % 2;
                [indices[i], indices[i + 1 + odd], indices[i + 2 - odd]]
            })
            .collect(),
        _ => (0..indices.len().saturating_sub(2))
            .map(|i| [indices[i + 1], indices[i + 2], indices[0]])
            .collect(),
    };
    Ok(Some(ObjectPrimitive {
        positions,
        normals,
        uvs,
        colors,
        triangles,
        fan: mode == Mode::TriangleFan,
    }))
}

/// `M⁻ᵀ` for normals, computed as the cofactor matrix `[c₁×c₂, c₂×c₀, c₀×c₁]` (= det·M⁻ᵀ)
/// times sign(det): no division, defined even for singular M (whose triangles are
/// all degenerate and dropped anyway). Normals are renormalized after.
fn normal_matrix(m: Mat3) -> Mat3 {
    let (c0, c1, c2) = (m.x_axis, m.y_axis, m.z_axis);
    let cof = Mat3::from_cols(c1.cross(c2), c2.cross(c0), c0.cross(c1));
    if m.determinant() < 0.0 { -cof } else { cof }
}

/// Rigid part of a world transform, camera axes kept: −Z (view) first, then +Y (up).
fn rigid(m: Mat4) -> Mat4 {
    let z = m.z_axis.truncate().try_normalize().unwrap_or(Vec3::Z);
    let y0 = m.y_axis.truncate();
    let x = y0
        .cross(z)
        .try_normalize()
        .unwrap_or_else(|| z.any_orthonormal_vector());
    let y = z.cross(x);
    Mat4::from_cols(
        x.extend(0.0),
        y.extend(0.0),
        z.extend(0.0),
        m.w_axis.truncate().extend(1.0),
    )
}

pub(crate) fn load(path: &Path, options: &LoadOptions) -> Result<Loaded, SceneError> {
    let (document, buffers) = open(path)?;
    let scene_count = document.scenes().len();
    let scene_index = options
        .scene
        .or_else(|| document.default_scene().map(|s| s.index()))
        .unwrap_or(0);
    let scene = document
        .scenes()
        .nth(scene_index)
        .ok_or_else(|| SceneError::NoSuchScene {
            path: path.to_path_buf(),
            scene: scene_index,
            count: scene_count,
        })?;

    let mut warnings = Vec::new();
    let mut cache = TextureCache {
        path,
        base: path.parent().unwrap_or(Path::new(".")).to_path_buf(),
        buffers: &buffers,
        cache: HashMap::new(),
        textures: Vec::new(),
        warnings: Vec::new(),
    };
    let mut materials = Vec::new();
    for m in document.materials() {
        let index = m.index().unwrap_or(materials.len());
        materials.push(convert_material(&m, index, &mut cache, path)?);
    }
    let default_index = materials.len() as u32;
    materials.push(default_material());

    let scene_extras = extras::parse_raw(scene.extras())
        .map_err(|m| invalid(path, format!("scene {scene_index} extras"), m))?;
    let asset_extras = extras::parse_raw(&document.as_json().asset.extras)
        .map_err(|m| invalid(path, "asset extras", m))?;
    let lecture = extras::scene_lecture(scene_extras.as_ref(), asset_extras.as_ref()).map_err(
        |(who, m)| {
            let element = if who == "scene" {
                format!("scene {scene_index} extras")
            } else {
                "asset extras".to_owned()
            };
            invalid(path, element, m)
        },
    )?;

    let any_uv = document.meshes().any(|m| {
        m.primitives()
            .any(|p| p.get(&gltf::Semantic::TexCoords(0)).is_some())
    });
    let any_color = document.meshes().any(|m| {
        m.primitives()
            .any(|p| p.get(&gltf::Semantic::Colors(0)).is_some())
    });

    let mut geometry = Geometry::default();
    // mesh → [(geometry, material)]; geometry decoded once per key.
    let mut mesh_cache: HashMap<usize, Vec<(usize, u32)>> = HashMap::new();
    let mut geometry_cache: HashMap<GeometryKey, usize> = HashMap::new();
    let mut decoded: Vec<ObjectPrimitive> = Vec::new();
    let mut lights = Vec::new();
    let mut cameras = Vec::new();
    let mut unique_triangles = 0usize;
    let mut degenerate = 0usize;
    let mut instances = 0usize;
    let mut skipped = 0usize;
    // One block per (node, primitive) instance, for the source order; per kept
    // triangle (block, index within the primitive counting dropped ones).
    let mut blocks: Vec<SourceBlock> = Vec::new();
    let mut tri_block: Vec<(u32, u32)> = Vec::new();

    let node_count = document.nodes().len();
    // Depth-first, pre-order, children in file order; (node, parent world, depth).
    let mut stack: Vec<(gltf::Node<'_>, Mat4, usize)> = scene
        .nodes()
        .map(|n| (n, Mat4::IDENTITY, 0))
        .collect::<Vec<_>>();
    stack.reverse();
    while let Some((node, parent, depth)) = stack.pop() {
        if depth > node_count {
            return Err(invalid(
                path,
                format!("node {}", node.index()),
                "the node hierarchy has a cycle",
            ));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if !world.is_finite() {
            return Err(invalid(
                path,
                format!("node {}", node.index()),
                "non-finite world transform",
            ));
        }
        let mut children: Vec<_> = node.children().map(|c| (c, world, depth + 1)).collect();
        children.reverse();
        stack.extend(children);

        if let Some(mesh) = node.mesh() {
            instances += 1;
            if let std::collections::hash_map::Entry::Vacant(e) = mesh_cache.entry(mesh.index()) {
                let mut prims = Vec::new();
                for prim in mesh.primitives() {
                    let material = prim.material().index().map_or(default_index, |i| i as u32);
                    let key = geometry_key(&prim);
                    if let Some(&g) = geometry_cache.get(&key) {
                        prims.push((g, material));
                        continue;
                    }
                    match read_primitive(path, &mesh, &prim, &buffers)? {
                        Some(p) => {
                            unique_triangles += p.triangles.len();
                            geometry_cache.insert(key, decoded.len());
                            prims.push((decoded.len(), material));
                            decoded.push(p);
                        }
                        None => {
                            skipped += 1;
                            warnings.push(format!(
                                "{} primitive {}: mode {:?} is not triangles; skipped",
                                mesh_name(&mesh),
                                prim.index(),
                                prim.mode()
                            ));
                        }
                    }
                }
                e.insert(prims);
            }
            let prims = &mesh_cache[&mesh.index()];
            let m3 = Mat3::from_mat4(world);
            let nm = normal_matrix(m3);
            let flip = m3.determinant() < 0.0;
            for (prim_pos, &(g, material)) in prims.iter().enumerate() {
                let prim = &decoded[g];
                let block = blocks.len() as u32;
                blocks.push(SourceBlock {
                    node: node.index(),
                    primitive: prim_pos,
                    triangles: prim.triangles.len(),
                    fan: prim.fan,
                });
                let base = geometry.positions.len() as u32;
                for (i, p) in prim.positions.iter().enumerate() {
                    let wp = world.transform_point3(*p);
                    if !wp.is_finite() {
                        return Err(invalid(
                            path,
                            format!("node {} {}", node.index(), mesh_name(&mesh)),
                            format!("vertex {i} is non-finite in world space"),
                        ));
                    }
                    geometry.positions.push(wp);
                    let n = prim
                        .normals
                        .as_ref()
                        .map_or(Vec3::ZERO, |ns| (nm * ns[i]).normalize_or_zero());
                    geometry.normals.push(n);
                    if any_uv {
                        geometry
                            .uvs
                            .push(prim.uvs.as_ref().map_or(Vec2::ZERO, |u| u[i]));
                    }
                    if any_color {
                        geometry
                            .colors
                            .push(prim.colors.as_ref().map_or(Vec4::ONE, |c| c[i]));
                    }
                }
                for (local, t) in prim.triangles.iter().enumerate() {
                    // A negative-determinant transform mirrors the triangle: swapping two
                    // vertices keeps counter-clockwise = front (glTF 2.0 §3.5.3).
                    let t = if flip { [t[0], t[2], t[1]] } else { *t };
                    let [a, b, c] = t.map(|i| geometry.positions[(base + i) as usize]);
                    // Exactly zero area (coincident or collinear vertices in f32) can never
                    // be hit (the intersection determinant is 0); slivers are kept.
                    let ng = (b - a).cross(c - a);
                    if ng == Vec3::ZERO || !ng.is_finite() {
                        degenerate += 1;
                        continue;
                    }
                    geometry.triangles.push(TriRecord {
                        vertices: t.map(|i| base + i),
                        material,
                    });
                    tri_block.push((block, local as u32));
                }
            }
        }
        if let Some(light) = node.light() {
            let position = world.transform_point3(Vec3::ZERO);
            let direction = world
                .transform_vector3(-Vec3::Z)
                .try_normalize()
                .unwrap_or(-Vec3::Z);
            // KHR_lights_punctual: color × intensity; 1 cd ≙ 1 W/sr, 1 lx ≙ 1 W/m².
            let value = Vec3::from_array(light.color()) * light.intensity();
            let range = light.range().filter(|r| *r > 0.0);
            lights.push(match light.kind() {
                gltf::khr_lights_punctual::Kind::Point => Light::Point {
                    position,
                    intensity: value,
                    range,
                },
                gltf::khr_lights_punctual::Kind::Spot {
                    inner_cone_angle,
                    outer_cone_angle,
                } => Light::Spot {
                    position,
                    direction,
                    intensity: value,
                    inner_cone_angle,
                    outer_cone_angle,
                    range,
                },
                gltf::khr_lights_punctual::Kind::Directional => Light::Directional {
                    direction,
                    irradiance: value,
                },
            });
        }
        if let Some(camera) = node.camera() {
            let json = &document.as_json().cameras[camera.index()];
            let projection = match (&json.perspective, &json.orthographic) {
                (Some(p), _) => Projection::Perspective {
                    yfov: p.yfov,
                    aspect_ratio: p.aspect_ratio,
                    znear: p.znear,
                },
                (None, Some(o)) => Projection::Orthographic {
                    xmag: o.xmag,
                    ymag: o.ymag,
                    znear: o.znear,
                },
                (None, None) => {
                    return Err(invalid(
                        path,
                        format!("camera {}", camera.index()),
                        "neither perspective nor orthographic",
                    ));
                }
            };
            cameras.push(Camera {
                name: camera.name().map(str::to_owned),
                world_from_camera: rigid(world),
                projection,
            });
        }
    }
    warnings.append(&mut cache.warnings);
    let offsets = source_offsets(&scene, &blocks);
    geometry.sources = tri_block
        .iter()
        .map(|&(b, local)| offsets[b as usize] + local)
        .collect();
    Ok(Loaded {
        geometry,
        materials,
        textures: cache.textures,
        lights,
        cameras,
        lecture,
        unique_triangles,
        degenerate_triangles: degenerate,
        meshes: mesh_cache.len(),
        instances,
        skipped_primitives: skipped,
        warnings,
    })
}
