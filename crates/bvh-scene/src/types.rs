//! Plain data of a loaded scene: what `render` reads. The mapping of these
//! materials to BRDFs belongs to `render`, not here.

use glam::{Mat4, Vec2, Vec3, Vec3A, Vec4};

/// Which obvhs builder preset builds the BVH.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum BuildPreset {
    Fastest,
    VeryFast,
    Fast,
    #[default]
    Medium,
    Slow,
    VerySlow,
}

impl BuildPreset {
    pub const ALL: [BuildPreset; 6] = [
        BuildPreset::Fastest,
        BuildPreset::VeryFast,
        BuildPreset::Fast,
        BuildPreset::Medium,
        BuildPreset::Slow,
        BuildPreset::VerySlow,
    ];
}

/// How a scene is loaded.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Index of the glTF scene to load; `None` = the default scene (or scene 0).
    pub scene: Option<usize>,
    /// BVH builder preset.
    pub preset: BuildPreset,
}

/// A closest hit: everything shading needs, in world space.
///
/// The vectors are `Vec3A` (16 bytes, aligned): the query writes each with
/// one 16-byte store and shading reads it with one 16-byte load, which the
/// CPU forwards from the store. As `Vec3` (written as 8 + 4 bytes, read as
/// 16) every read waited for the stores to reach the cache: a
/// store-forwarding stall per vector and hit, ≈ 4 % of the path tracer's
/// time on the Cornell box (perf profile of `li`).
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// World-space hit point.
    pub point: Vec3A,
    /// Unit geometric normal, oriented by the triangle's (world-space) winding:
    /// counter-clockwise front faces, as glTF says.
    pub geometric_normal: Vec3A,
    /// Unit interpolated shading normal (the geometric one for flat shading),
    /// on the same side as `geometric_normal`. Not flipped towards the ray.
    pub shading_normal: Vec3A,
    /// Ray parameter of the hit (distance when the direction is unit length).
    pub t: f32,
    /// `true` when the ray arrived on the front face (`dot(dir, geometric_normal) < 0`).
    pub front_face: bool,
    /// `TEXCOORD_0` at the hit (zero when absent).
    pub uv: Vec2,
    /// Barycentrics `(b1, b2)` of vertices 1 and 2; `b0 = 1 − b1 − b2`.
    pub barycentrics: Vec2,
    /// Index into [`Scene::materials`](crate::Scene::materials).
    pub material: u32,
    /// Index of the triangle in the scene's (BVH-ordered) triangle list.
    pub primitive: u32,
}

/// A closest hit without shading data: what a ray query returns (Embree's
/// `rtcIntersect1` fills the same: distance, barycentrics, primitive id).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrimitiveHit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Barycentrics `(b1, b2)` of vertices 1 and 2; `b0 = 1 − b1 − b2`.
    pub barycentrics: Vec2,
    /// Index of the triangle in the scene's (BVH-ordered) triangle list.
    pub primitive: u32,
}

/// How [`crate::Scene::intersect_primitives_by`] walks the BVH for a batch of
/// rays; the hits are the same in every mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RayWalk {
    /// Packets for coherent batches (mean cosine of consecutive directions
    /// ≥ 0.9: camera rays), interleaved walks for incoherent ones in scenes
    /// of ≥ 4 MiB (where rays wait on memory), one ray at a time otherwise.
    #[default]
    Auto,
    /// One ray at a time ([`crate::Scene::intersect_primitive`]).
    Single,
    /// Interleaved walks ([`crate::Scene::intersect_primitives`]).
    Interleaved,
    /// Packets of 8 ([`crate::Scene::intersect_primitive_packet`]).
    Packet,
}

/// A shadow-ray query for [`crate::Scene::occluded_packet`]: the segment from
/// `origin` (already offset with [`crate::offset_ray_origin`]) along unit
/// `direction` over `[0, t_max)`, as [`crate::Scene::occluded`] takes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadowRay {
    pub origin: Vec3,
    pub direction: Vec3,
    pub t_max: f32,
}

/// glTF `alphaMode`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum AlphaMode {
    #[default]
    Opaque,
    /// Fragments with alpha below the cutoff are cut out of the geometry
    /// (ray queries pass through them).
    Mask { cutoff: f32 },
    /// Treated as opaque for ray queries (blending is not modelled).
    Blend,
}

/// The form of the lecture's specular lobe.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LobeForm {
    /// `cosˢ α`, `α = acos<H,N>` (Blinn; the lecture's definition).
    #[default]
    HalfVector,
    /// `cosˢ α_r`, `α_r` the angle between `V'` and the mirror of `V` (classic Phong).
    Mirror,
}

/// The lecture's material parameters (`../shared/LECTURE.md`), read from the
/// material's glTF `extras` (schema in the README).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LectureParams {
    /// Ambient coefficient `Ka` (RGB).
    pub ka: Vec3,
    /// Diffuse coefficient `Kd` (RGB).
    pub kd: Vec3,
    /// Specular coefficient `Km` (RGB).
    pub km: Vec3,
    /// Shininess exponent `s`.
    pub shininess: f32,
    /// Lobe form.
    pub lobe: LobeForm,
}

/// Per-scene lecture parameters, from the scene's (or the asset's) `extras`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneLecture {
    /// Ambient intensity `Ia` (RGB); `None` when the scene does not set it.
    pub ambient: Option<Vec3>,
    /// Attenuation constant `k` of `1/(D² + k)`; `None` when unset.
    pub attenuation_k: Option<f32>,
    /// Uniform environment radiance; `None` when unset.
    pub env_radiance: Option<Vec3>,
}

/// Index into [`Scene::textures`](crate::Scene::textures) plus the texture-coordinate transform of
/// `KHR_texture_transform` (identity when absent) and the set index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureRef {
    pub texture: u32,
    pub tex_coord: u32,
    /// `uv' = transform * (u, v, 1)` (3×3 matrix, column-major, glam's `Mat3` layout).
    pub transform: glam::Mat3,
}

/// Sampler wrap mode (glTF `wrapS`/`wrapT`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WrapMode {
    #[default]
    Repeat,
    MirroredRepeat,
    ClampToEdge,
}

/// A decoded texture: linear RGBA f32 texels (sRGB-encoded images are decoded to
/// linear when used as colour), row 0 at the top (glTF's `v = 0`).
#[derive(Clone, Debug)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec4>,
    pub wrap_s: WrapMode,
    pub wrap_t: WrapMode,
    /// `true` for bilinear magnification (glTF `LINEAR` or unset), `false` for `NEAREST`.
    pub bilinear: bool,
}

/// A glTF metallic-roughness material, as plain data.
#[derive(Clone, Debug)]
pub struct Material {
    pub name: Option<String>,
    /// Linear RGBA `baseColorFactor`.
    pub base_color: Vec4,
    pub base_color_texture: Option<TextureRef>,
    pub metallic: f32,
    pub roughness: f32,
    /// Metallic in B, roughness in G (glTF).
    pub metallic_roughness_texture: Option<TextureRef>,
    /// `emissiveFactor × KHR_materials_emissive_strength`: radiance.
    pub emissive: Vec3,
    pub emissive_texture: Option<TextureRef>,
    pub double_sided: bool,
    pub alpha_mode: AlphaMode,
    /// The lecture's parameters when the material's extras set them.
    pub lecture: Option<LectureParams>,
}

/// A `KHR_lights_punctual` light, in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// Radiant intensity `color × intensity` (1 cd taken as 1 W/sr).
    Point {
        position: Vec3,
        intensity: Vec3,
        range: Option<f32>,
    },
    /// Like `Point`, within a cone with the extension's smooth falloff.
    Spot {
        position: Vec3,
        /// Unit direction the spot points to (the node's −Z).
        direction: Vec3,
        intensity: Vec3,
        inner_cone_angle: f32,
        outer_cone_angle: f32,
        range: Option<f32>,
    },
    /// Irradiance `color × intensity` (1 lux taken as 1 W/m²) on a surface facing it.
    Directional {
        /// Unit direction the light travels in (the node's −Z).
        direction: Vec3,
        irradiance: Vec3,
    },
}

/// An emissive triangle: an area light of constant radiance (times the
/// emissive texture, if any).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AreaLight {
    /// Index of the triangle in the scene's triangle list.
    pub primitive: u32,
    /// Emitted radiance (`emissiveFactor × strength`).
    pub radiance: Vec3,
    /// Triangle area in m².
    pub area: f32,
    /// Emitted power `π · A · L` (× 2 when double-sided), per channel.
    pub power: Vec3,
    /// Emits from both faces (the material is double-sided).
    pub double_sided: bool,
}

/// Camera projection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    Perspective {
        /// Vertical field of view, radians.
        yfov: f32,
        /// Width / height; `None` = the output image's aspect.
        aspect_ratio: Option<f32>,
        znear: f32,
    },
    Orthographic {
        /// Half the width of the view, metres.
        xmag: f32,
        /// Half the height of the view, metres.
        ymag: f32,
        znear: f32,
    },
}

/// A camera in world space.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub name: Option<String>,
    /// Rigid world-from-camera transform (scale removed); the camera looks down −Z, +Y up.
    pub world_from_camera: Mat4,
    pub projection: Projection,
}

/// Which camera to use.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraSelector {
    /// The first camera in node order, or the default framing camera.
    Default,
    Index(usize),
    Name(String),
}

/// Counts and sizes, for `render info`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneStats {
    /// Triangles in the glTF meshes, each counted once.
    pub unique_triangles: usize,
    /// Triangles in the scene (instances counted per instance) after dropping degenerate ones.
    pub triangles: usize,
    pub degenerate_triangles: usize,
    pub meshes: usize,
    pub instances: usize,
    pub materials: usize,
    pub textures: usize,
    pub point_lights: usize,
    pub spot_lights: usize,
    pub directional_lights: usize,
    pub area_lights: usize,
    pub cameras: usize,
    pub bvh_nodes: usize,
    /// BVH + triangles + shading data + textures, bytes.
    pub memory_bytes: usize,
    pub build_seconds: f64,
    pub load_seconds: f64,
    /// Primitives of other modes (points, lines) that were skipped.
    pub skipped_primitives: usize,
    /// Warnings met while loading (skipped primitives, default camera/light …).
    pub warnings: Vec<String>,
}
