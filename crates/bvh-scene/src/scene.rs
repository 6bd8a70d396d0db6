//! The loaded scene and its ray queries.
//!
//! STUB: the signatures are the contract with `render`; bodies are being written.

use std::path::Path;

use glam::{Vec2, Vec3, Vec4};

use crate::{
    Aabb, AreaLight, Camera, CameraSelector, Hit, Light, LoadOptions, Material, Ray, SceneError,
    SceneLecture, SceneStats, Texture,
};

/// A glTF scene flattened to world-space triangles in a BVH.
pub struct Scene {
    /// Materials; [`Hit::material`] indexes this. A default material is appended
    /// for primitives that name none.
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    /// Punctual lights (or the documented default light when the file has none
    /// and no emissive triangles).
    pub lights: Vec<Light>,
    /// Emissive triangles.
    pub area_lights: Vec<AreaLight>,
    /// Cameras in node order (instances of glTF cameras).
    pub cameras: Vec<Camera>,
    /// Scene-level lecture parameters from `extras`.
    pub lecture: SceneLecture,
    pub stats: SceneStats,
    /// World-space bounds of all triangles.
    pub bounds: Aabb,
    // private: BVH, triangles and shading data in BVH order
}

impl Scene {
    /// Loads a `.gltf` or `.glb` file.
    pub fn load(path: &Path, options: &LoadOptions) -> Result<Scene, SceneError> {
        let _ = (path, options);
        unimplemented!()
    }

    /// Closest hit along `ray` within `[ray.tmin, ray.tmax]`; alpha-masked
    /// fragments are skipped.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let _ = ray;
        unimplemented!()
    }

    /// `true` when anything blocks the segment from `origin` along unit `direction`
    /// within `(0, t_max)`. Pass an origin already offset with [`offset_ray_origin`].
    pub fn occluded(&self, origin: Vec3, direction: Vec3, t_max: f32) -> bool {
        let _ = (origin, direction, t_max);
        unimplemented!()
    }

    /// The camera chosen by `selector`, or the default camera framing the bounds
    /// when the scene has none and `selector` is `Default`.
    pub fn camera(&self, selector: &CameraSelector) -> Result<Camera, SceneError> {
        let _ = selector;
        unimplemented!()
    }

    /// Base colour at a hit: factor × texture (linear) × `COLOR_0`.
    pub fn base_color(&self, hit: &Hit) -> Vec4 {
        let _ = hit;
        unimplemented!()
    }

    /// (metallic, roughness) at a hit: factors × texture.
    pub fn metallic_roughness(&self, hit: &Hit) -> Vec2 {
        let _ = hit;
        unimplemented!()
    }

    /// Emitted radiance leaving the hit towards the ray's origin
    /// (zero on the back face unless double-sided).
    pub fn emission(&self, hit: &Hit) -> Vec3 {
        let _ = hit;
        unimplemented!()
    }

    /// Number of triangles (BVH order).
    pub fn triangle_count(&self) -> usize {
        unimplemented!()
    }

    /// World-space vertices of triangle `primitive` (BVH order).
    pub fn triangle(&self, primitive: u32) -> [Vec3; 3] {
        let _ = primitive;
        unimplemented!()
    }

    /// Unit geometric normal of triangle `primitive` (winding-oriented).
    pub fn triangle_normal(&self, primitive: u32) -> Vec3 {
        let _ = primitive;
        unimplemented!()
    }

    /// Closest hit by testing every triangle: the oracle for BVH tests.
    pub fn intersect_brute_force(&self, ray: &Ray) -> Option<Hit> {
        let _ = ray;
        unimplemented!()
    }
}

/// Offsets a hit point along the geometric normal `n` (towards the side the new
/// ray leaves from) so that the new ray cannot hit its own surface, scale-aware
/// (Wächter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection",
/// Ray Tracing Gems, ch. 6). Pass `n` flipped to the side of the outgoing ray.
pub fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
    let _ = (p, n);
    unimplemented!()
}
