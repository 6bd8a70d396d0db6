//! glTF 2.0 scenes flattened into world-space triangles inside an obvhs BVH,
//! with closest-hit ([`Scene::intersect`]) and shadow ([`Scene::occluded`]) queries.
//!
//! This is the only crate of the workspace that names `obvhs` or `gltf`; the ray
//! type is re-exported as [`Ray`] so that callers never do.
//!
//! Conventions (glTF's): right-handed world, +Y up, metres, radians, linear
//! Rec.709 colour. Cameras look down their local −Z with +Y up.
//!
//! THE PUBLIC API BELOW IS THE CONTRACT WITH `render`: add to it freely, but do
//! not rename or remove items without updating every caller.

mod accessor;
mod bvh;
mod error;
mod extras;
mod load;
mod scene;
mod texture;
mod types;

pub use bvh::BvhLayout;
pub use error::SceneError;
pub use load::SUPPORTED_REQUIRED_EXTENSIONS;
pub use scene::{DEFAULT_CAMERA_YFOV, Scene, default_camera, default_light, offset_ray_origin};
pub use texture::srgb_to_linear;
pub use types::{
    AlphaMode, AreaLight, BuildPreset, Camera, CameraSelector, Hit, LectureParams, Light,
    LoadOptions, LobeForm, Material, Projection, SceneLecture, SceneStats, Texture, TextureRef,
    WrapMode,
};

/// The ray type of the BVH (origin, direction, inverse direction, `tmin`, `tmax`).
pub use obvhs::ray::Ray;

/// Axis-aligned bounding box.
pub use obvhs::aabb::Aabb;
