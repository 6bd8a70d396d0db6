use std::path::PathBuf;

/// Everything that can go wrong while loading a scene. Every variant names the
/// file and, where there is one, the glTF element (mesh, primitive, accessor,
/// image, extension) at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    #[error("{path}: cannot read file: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a valid glTF 2.0 file: {message}")]
    Parse { path: PathBuf, message: String },
    /// A `.glb` whose header or chunks are truncated or corrupt.
    #[error("{path}: corrupt or truncated GLB: {message}")]
    Glb { path: PathBuf, message: String },
    #[error("{path}: extension `{extension}` is required by the file but not supported")]
    UnsupportedExtension { path: PathBuf, extension: String },
    #[error("{path}: buffer {index}: {message}")]
    Buffer {
        path: PathBuf,
        index: usize,
        message: String,
    },
    #[error("{path}: image {index}: {message}")]
    Image {
        path: PathBuf,
        index: usize,
        message: String,
    },
    #[error("{path}: mesh {mesh} primitive {primitive}: accessor {accessor}: {message}")]
    Accessor {
        path: PathBuf,
        mesh: usize,
        primitive: usize,
        accessor: usize,
        message: String,
    },
    #[error("{path}: mesh {mesh} primitive {primitive}: {message}")]
    Primitive {
        path: PathBuf,
        mesh: usize,
        primitive: usize,
        message: String,
    },
    #[error("{path}: scene {scene} does not exist (the file has {count})")]
    NoSuchScene {
        path: PathBuf,
        scene: usize,
        count: usize,
    },
    #[error("{path}: no camera {selector} (the scene has {count})")]
    NoSuchCamera {
        path: PathBuf,
        selector: String,
        count: usize,
    },
    #[error("{path}: the scene has no triangles")]
    NoTriangles { path: PathBuf },
    #[error("{path}: {element}: {message}")]
    Invalid {
        path: PathBuf,
        element: String,
        message: String,
    },
}
