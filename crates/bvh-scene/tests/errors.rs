//! Bad input: a typed error naming the file, never a panic.

mod common;

use std::path::Path;

use bvh_scene::{LoadOptions, Scene, SceneError};
use common::quad_builder;
use serde_json::json;

fn load(path: &Path) -> Result<Scene, SceneError> {
    let r = std::panic::catch_unwind(|| Scene::load(path, &LoadOptions::default()));
    match r {
        Ok(r) => r,
        Err(_) => panic!("loading {} panicked", path.display()),
    }
}

fn error(path: &Path) -> SceneError {
    match load(path) {
        Ok(_) => panic!("{} loaded but should fail", path.display()),
        Err(e) => {
            assert!(
                e.to_string().contains(&path.display().to_string()),
                "{e} names the file"
            );
            e
        }
    }
}

#[test]
fn missing_file() {
    let dir = common::temp_dir("missing");
    assert!(matches!(
        error(&dir.join("nope.gltf")),
        SceneError::Io { .. }
    ));
}

#[test]
fn invalid_json() {
    let dir = common::temp_dir("json");
    let p = dir.join("bad.gltf");
    std::fs::write(&p, "{ \"asset\": {\"version\": \"2.0\"}, ").unwrap();
    assert!(matches!(error(&p), SceneError::Parse { .. }));
}

#[test]
fn truncated_and_corrupt_glb() {
    let dir = common::temp_dir("glb");
    let mut b = quad_builder(None);
    b.node(json!({"mesh": 0}));
    let good = b.write_glb(&dir, "good");
    assert!(load(&good).is_ok());
    let bytes = std::fs::read(&good).unwrap();
    for cut in [8, 20, bytes.len() / 2, bytes.len() - 4] {
        let p = dir.join(format!("cut{cut}.glb"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let e = error(&p);
        assert!(
            matches!(e, SceneError::Glb { .. } | SceneError::Parse { .. }),
            "{e}"
        );
    }
    let mut corrupt = bytes.clone();
    corrupt[16..20].copy_from_slice(b"XXXX"); // first chunk type
    let p = dir.join("corrupt.glb");
    std::fs::write(&p, &corrupt).unwrap();
    assert!(matches!(error(&p), SceneError::Glb { .. }));
}

#[test]
fn missing_buffer_and_image() {
    let dir = common::temp_dir("missingbuf");
    let b = quad_builder(None);
    let p = dir.join("nobin.gltf");
    std::fs::write(
        &p,
        serde_json::to_string(&b.document("absent.bin")).unwrap(),
    )
    .unwrap();
    assert!(matches!(error(&p), SceneError::Buffer { index: 0, .. }));

    let mut b = quad_builder(Some(0));
    b.material(json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}));
    b.extra.insert("textures".into(), json!([{"source": 0}]));
    b.extra
        .insert("images".into(), json!([{"uri": "absent.png"}]));
    let p = b.write(&dir, "noimage");
    assert!(matches!(error(&p), SceneError::Image { index: 0, .. }));
}

#[test]
fn accessor_and_index_out_of_range() {
    let dir = common::temp_dir("range");
    let mut b = quad_builder(None);
    b.node(json!({"mesh": 0}));
    b.accessors[0]["count"] = json!(1000); // POSITION overruns its view
    let p = b.write(&dir, "overrun");
    assert!(matches!(
        error(&p),
        SceneError::Accessor {
            mesh: 0,
            primitive: 0,
            ..
        }
    ));

    let mut b = common::GltfBuilder::new();
    let (pos, _, _, _) = common::quad();
    let pa = b.floats(&pos, "VEC3");
    let ia = b.indices(&[0, 1, 9], 5121);
    b.mesh(json!({"POSITION": pa}), Some(ia), 4, None);
    b.node(json!({"mesh": 0}));
    let p = b.write(&dir, "badindex");
    let e = error(&p);
    assert!(
        matches!(e, SceneError::Accessor { .. }) && e.to_string().contains('9'),
        "{e}"
    );

    let mut b = quad_builder(None);
    b.node(json!({"mesh": 0}));
    b.views[0]["byteLength"] = json!(100_000); // view beyond the buffer
    let p = b.write(&dir, "badview");
    assert!(matches!(
        error(&p),
        SceneError::Accessor { .. } | SceneError::Parse { .. }
    ));
}

#[test]
fn non_finite_positions() {
    let dir = common::temp_dir("nan");
    let mut b = common::GltfBuilder::new();
    let pa = b.floats(&[0.0, 0.0, 0.0, 1.0, f32::NAN, 0.0, 0.0, 1.0, 0.0], "VEC3");
    b.accessors[pa]["min"] = json!([0.0, 0.0, 0.0]);
    b.accessors[pa]["max"] = json!([1.0, 1.0, 0.0]);
    b.mesh(json!({"POSITION": pa}), None, 4, None);
    b.node(json!({"mesh": 0}));
    let p = b.write(&dir, "nan");
    let e = error(&p);
    assert!(
        matches!(e, SceneError::Accessor { .. }) && e.to_string().contains("non-finite"),
        "{e}"
    );
}

#[test]
fn unsupported_required_extension() {
    let dir = common::temp_dir("ext");
    let mut b = quad_builder(None);
    b.node(json!({"mesh": 0}));
    b.extra
        .insert("extensionsUsed".into(), json!(["EXT_made_up"]));
    b.extra
        .insert("extensionsRequired".into(), json!(["EXT_made_up"]));
    let p = b.write(&dir, "ext");
    match error(&p) {
        SceneError::UnsupportedExtension { extension, .. } => assert_eq!(extension, "EXT_made_up"),
        e => panic!("{e}"),
    }
    // A supported one loads.
    let mut b = quad_builder(None);
    b.node(json!({"mesh": 0}));
    b.extra
        .insert("extensionsUsed".into(), json!(["KHR_mesh_quantization"]));
    b.extra.insert(
        "extensionsRequired".into(),
        json!(["KHR_mesh_quantization"]),
    );
    assert!(load(&b.write(&dir, "ok")).is_ok());
}

#[test]
fn no_triangles() {
    let dir = common::temp_dir("empty");
    let mut b = quad_builder(None);
    b.meshes[0]["primitives"][0]["mode"] = json!(1); // LINES only
    b.node(json!({"mesh": 0}));
    assert!(matches!(
        error(&b.write(&dir, "lines")),
        SceneError::NoTriangles { .. }
    ));
    let b = quad_builder(None); // mesh but no node
    assert!(matches!(
        error(&b.write(&dir, "nonode")),
        SceneError::NoTriangles { .. }
    ));
}

#[test]
fn malformed_lecture_extras() {
    let dir = common::temp_dir("extras");
    let mut b = quad_builder(Some(0));
    b.material(json!({"extras": {"lecture": {"Kd": [0.5, 0.5]}}}));
    b.node(json!({"mesh": 0}));
    match error(&b.write(&dir, "mat")) {
        SceneError::Invalid { element, .. } => assert!(element.contains("material 0"), "{element}"),
        e => panic!("{e}"),
    }
    let mut b = quad_builder(None);
    b.node(json!({"mesh": 0}));
    let mut doc = b.document("s.bin");
    doc["scenes"][0]["extras"] = json!({"lecture": {"k": "big"}});
    std::fs::write(dir.join("s.bin"), &b.bin).unwrap();
    let p = dir.join("s.gltf");
    std::fs::write(&p, doc.to_string()).unwrap();
    match error(&p) {
        SceneError::Invalid { element, .. } => assert!(element.contains("scene 0"), "{element}"),
        e => panic!("{e}"),
    }
}

#[test]
fn no_such_scene() {
    let dir = common::temp_dir("scene");
    let mut b = quad_builder(None);
    b.node(json!({"mesh": 0}));
    let p = b.write(&dir, "one");
    let r = Scene::load(
        &p,
        &LoadOptions {
            scene: Some(3),
            ..Default::default()
        },
    );
    assert!(matches!(
        r,
        Err(SceneError::NoSuchScene {
            scene: 3,
            count: 1,
            ..
        })
    ));
}
