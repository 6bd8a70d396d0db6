//! Loader features on crafted files, the Khronos models' counts, and the
//! self-intersection offset far from the origin.

mod common;

use bvh_scene::{
    AlphaMode, CameraSelector, Light, LoadOptions, Projection, Ray, Scene, offset_ray_origin,
    srgb_to_linear,
};
use common::{GltfBuilder, quad_builder};
use glam::{Vec2, Vec3, Vec3A};
use serde_json::json;

fn load(p: &std::path::Path) -> Scene {
    Scene::load(p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn down(o: Vec3) -> Ray {
    Ray::new(
        Vec3A::from(o),
        Vec3A::new(0.0, 0.0, -1.0),
        0.0,
        f32::INFINITY,
    )
}

#[test]
fn khronos_models_counts() {
    let Some(assets) = common::assets() else {
        return;
    };
    // (file, triangles in scene, unique, punctual lights, cameras), per MANIFEST.md.
    let cases = [
        ("gltf/khronos/Box/glTF/Box.gltf", 12, 12, 0, 0),
        ("gltf/khronos/Box/glTF-Binary/Box.glb", 12, 12, 0, 0),
        (
            "gltf/khronos/BoxTextured/glTF/BoxTextured.gltf",
            12,
            12,
            0,
            0,
        ),
        (
            "gltf/khronos/BoxTextured/glTF-Binary/BoxTextured.glb",
            12,
            12,
            0,
            0,
        ),
        ("gltf/khronos/Suzanne/glTF/Suzanne.gltf", 3936, 3936, 0, 0),
        ("gltf/khronos/Cameras/glTF/Cameras.gltf", 2, 2, 0, 2),
        (
            "gltf/khronos/LightsPunctualLamp/glTF/LightsPunctualLamp.gltf",
            6000,
            6000,
            5,
            0,
        ),
        (
            "gltf/khronos/EmissiveStrengthTest/glTF/EmissiveStrengthTest.gltf",
            90,
            90,
            0,
            0,
        ),
        (
            "gltf/cornell/CornellBox-Original/CornellBox-Original.gltf",
            32,
            32,
            0,
            0,
        ),
        ("gltf/stanford/bunny.glb", 69451, 69451, 0, 0),
    ];
    for (file, tris, unique, lights, cameras) in cases {
        let s = load(&assets.join(file));
        assert_eq!(
            s.stats.triangles + s.stats.degenerate_triangles,
            tris,
            "{file}"
        );
        assert_eq!(s.stats.unique_triangles, unique, "{file}");
        assert_eq!(
            s.stats.point_lights + s.stats.spot_lights + s.stats.directional_lights,
            lights,
            "{file}"
        );
        assert_eq!(s.stats.cameras, cameras, "{file}");
    }
    let s = load(
        &assets
            .join("gltf/khronos/MetalRoughSpheresNoTextures/glTF/MetalRoughSpheresNoTextures.gltf"),
    );
    assert_eq!(s.stats.triangles + s.stats.degenerate_triangles, 1_040_409);
    assert_eq!(s.stats.unique_triangles, 12_209);
    // Emitters: the Cornell light quad (2 triangles); EmissiveStrengthTest's emitters.
    let c = load(&assets.join("gltf/cornell/CornellBox-Original/CornellBox-Original.gltf"));
    assert_eq!(c.stats.area_lights, 2);
    let cams = load(&assets.join("gltf/khronos/Cameras/glTF/Cameras.gltf"));
    assert!(
        cams.cameras
            .iter()
            .any(|c| matches!(c.projection, Projection::Perspective { .. }))
    );
    assert!(cams.cameras.iter().any(|c| matches!(c.projection, Projection::Orthographic { xmag, ymag, .. } if xmag == 1.0 && ymag == 1.0)));
}

#[test]
fn instancing_negative_scale_and_formats() {
    let dir = common::temp_dir("inst");
    let mut b = quad_builder(None);
    b.node(json!({"mesh": 0}));
    b.node(json!({"mesh": 0, "translation": [5.0, 0.0, 0.0]}));
    // Mirrored in x: winding flips so the front face still faces +Z.
    b.node(json!({"mesh": 0, "matrix": [-1.0,0.0,0.0,0.0, 0.0,1.0,0.0,0.0, 0.0,0.0,1.0,0.0, -5.0,0.0,0.0,1.0]}));
    for (path, name) in [
        (b.write(&dir, "inst"), "external bin"),
        (b.write_embedded(&dir, "inst_data"), "data uri"),
        (b.write_glb(&dir, "inst_glb"), "glb"),
    ] {
        let s = load(&path);
        assert_eq!(s.stats.triangles, 6, "{name}");
        assert_eq!(s.stats.unique_triangles, 2, "{name}");
        for x in [0.5f32, 5.5, -5.5] {
            let h = s.intersect(&down(Vec3::new(x, 0.5, 1.0))).expect("hit");
            assert!((h.t - 1.0).abs() < 1e-6);
            assert!(h.front_face, "{name} x={x}");
            assert!(Vec3::from(h.geometric_normal).abs_diff_eq(Vec3::Z, 1e-6));
            assert!(Vec3::from(h.shading_normal).abs_diff_eq(Vec3::Z, 1e-6));
        }
    }
}

#[test]
fn strips_fans_u8_indices_sparse_and_flat_normals() {
    let dir = common::temp_dir("topo");
    let mut b = GltfBuilder::new();
    // The unit quad as a 4-vertex strip (0,1,3,2 order) and as a fan.
    let p = [
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0f32,
    ];
    let pa = b.floats(&p, "VEC3");
    let strip = b.indices(&[0, 1, 3, 2], 5121);
    let fan = b.indices(&[0, 1, 2, 3], 5125);
    b.mesh(json!({"POSITION": pa}), Some(strip), 5, None);
    b.mesh(json!({"POSITION": pa}), Some(fan), 6, None);
    // Sparse: base quad at z = 0, vertex 2 moved to z = 1 by a sparse substitution.
    let sp = b.floats(&p, "VEC3");
    let idx_view = b.raw_view(&[2u8]);
    let val_view = b.raw_view(
        &[1.0f32, 1.0, 1.0]
            .iter()
            .flat_map(|f| f.to_le_bytes())
            .collect::<Vec<_>>(),
    );
    b.accessors[sp]["sparse"] = json!({"count": 1, "indices": {"bufferView": idx_view, "componentType": 5121}, "values": {"bufferView": val_view}});
    b.accessors[sp]["max"] = json!([1.0, 1.0, 1.0]);
    let tri = b.indices(&[0, 1, 2], 5123);
    b.mesh(json!({"POSITION": sp}), Some(tri), 4, None);
    b.node(json!({"mesh": 0}));
    b.node(json!({"mesh": 1, "translation": [2.0, 0.0, 0.0]}));
    b.node(json!({"mesh": 2, "translation": [4.0, 0.0, 0.0]}));
    b.node(json!({"mesh": 0, "translation": [6.0, 0.0, 0.0]}));
    let s = load(&b.write(&dir, "topo"));
    assert_eq!(s.stats.triangles, 2 + 2 + 1 + 2);
    for x in [0.25f32, 0.75, 2.25, 2.75] {
        for y in [0.25f32, 0.75] {
            let h = s.intersect(&down(Vec3::new(x, y, 2.0))).expect("hit");
            assert!(h.front_face && (h.t - 2.0).abs() < 1e-6, "x={x} y={y}");
            // No NORMAL: flat shading.
            assert_eq!(h.shading_normal, h.geometric_normal);
        }
    }
    // Sparse vertex (1,1,1): the ray at (4.9, 0.5) hits the tilted triangle above z = 0.
    let h = s.intersect(&down(Vec3::new(4.9, 0.5, 2.0))).expect("hit");
    assert!(h.point.z > 0.3, "{:?}", h.point);
}

#[test]
fn alpha_mask_cuts_intersect_and_occluded() {
    let dir = common::temp_dir("mask");
    let mut b = quad_builder(Some(0));
    b.material(json!({"alphaMode": "MASK", "alphaCutoff": 0.5, "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 0.4]}}));
    b.node(json!({"mesh": 0}));
    let s = load(&b.write(&dir, "mask"));
    assert_eq!(s.materials[0].alpha_mode, AlphaMode::Mask { cutoff: 0.5 });
    assert!(s.intersect(&down(Vec3::new(0.5, 0.5, 1.0))).is_none());
    assert!(!s.occluded(Vec3::new(0.5, 0.5, 1.0), -Vec3::Z, 10.0));
}

#[test]
fn lights_cameras_texture_transform_and_srgb() {
    let dir = common::temp_dir("lights");
    let mut b = quad_builder(Some(0));
    b.material(json!({"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform": {"offset": [0.0, 1.0], "rotation": std::f32::consts::FRAC_PI_2, "scale": [0.5, 0.5]}}}},
                      "extras": {"lecture": {"Kd": [0.5, 0.25, 0.125], "s": 16.0, "lobe": "mirror"}}}));
    // 2×2 RGBA PNG would need an encoder; a 1×1 grey via data URI PNG (value 188 ≈ 0.5 linear).
    let png = {
        let mut out = Vec::new();
        let img = image_png(188);
        out.extend_from_slice(&img);
        out
    };
    b.extra.insert("textures".into(), json!([{"source": 0}]));
    b.extra.insert(
        "images".into(),
        json!([{"uri": format!("data:image/png;base64,{}", common::base64(&png))}]),
    );
    b.node(json!({"mesh": 0}));
    b.node(json!({"extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [0.0, 0.0, 3.0]}));
    let h = std::f32::consts::FRAC_1_SQRT_2;
    b.node(
        json!({"extensions": {"KHR_lights_punctual": {"light": 1}}, "rotation": [-h, 0.0, 0.0, h]}),
    );
    b.node(json!({"extensions": {"KHR_lights_punctual": {"light": 2}}}));
    b.node(json!({"camera": 0, "translation": [0.0, 0.0, 5.0], "name": "persp"}));
    b.node(json!({"camera": 1, "translation": [0.0, 0.0, 6.0]}));
    b.extra.insert(
        "extensionsUsed".into(),
        json!(["KHR_lights_punctual", "KHR_texture_transform"]),
    );
    b.extra.insert("extensions".into(), json!({"KHR_lights_punctual": {"lights": [
        {"type": "point", "color": [1.0, 0.5, 0.25], "intensity": 4.0, "range": 10.0},
        {"type": "directional", "intensity": 2.0},
        {"type": "spot", "intensity": 3.0, "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.5}}
    ]}}));
    b.extra.insert("cameras".into(), json!([
        {"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1, "aspectRatio": 1.5}, "name": "persp"},
        {"type": "orthographic", "orthographic": {"xmag": 2.0, "ymag": 1.0, "znear": 0.1, "zfar": 100.0}}
    ]));
    let s = load(&b.write(&dir, "lights"));
    assert_eq!(s.stats.point_lights, 1);
    assert_eq!(s.stats.directional_lights, 1);
    assert_eq!(s.stats.spot_lights, 1);
    match s.lights[0] {
        Light::Point {
            position,
            intensity,
            range,
        } => {
            assert!(position.abs_diff_eq(Vec3::new(0.0, 0.0, 3.0), 1e-6));
            assert_eq!(intensity, Vec3::new(4.0, 2.0, 1.0));
            assert_eq!(range, Some(10.0));
        }
        l => panic!("{l:?}"),
    }
    // −90° about X turns the light's −Z into −Y: shining straight down.
    match s.lights[1] {
        Light::Directional {
            direction,
            irradiance,
        } => {
            assert!(direction.abs_diff_eq(-Vec3::Y, 1e-5), "{direction}");
            assert_eq!(irradiance, Vec3::splat(2.0));
        }
        l => panic!("{l:?}"),
    }
    assert!(matches!(
        s.lights[2],
        Light::Spot {
            inner_cone_angle: 0.1,
            outer_cone_angle: 0.5,
            ..
        }
    ));
    let cam = s
        .camera(&CameraSelector::Name("persp".into()))
        .expect("camera");
    assert!(matches!(
        cam.projection,
        Projection::Perspective {
            yfov: 0.7,
            aspect_ratio: Some(1.5),
            ..
        }
    ));
    let ortho = s.camera(&CameraSelector::Index(1)).expect("camera");
    assert!(matches!(
        ortho.projection,
        Projection::Orthographic {
            xmag: 2.0,
            ymag: 1.0,
            ..
        }
    ));
    assert!(s.camera(&CameraSelector::Index(7)).is_err());
    // Texture transform: the extension's example maps (0,0) → (0,1), (1,0) → (0,0.5), (0,1) → (0.5,1).
    let tr = s.materials[0].base_color_texture.expect("texture");
    assert!(
        tr.apply(Vec2::new(0.0, 0.0))
            .abs_diff_eq(Vec2::new(0.0, 1.0), 1e-6)
    );
    assert!(
        tr.apply(Vec2::new(1.0, 0.0))
            .abs_diff_eq(Vec2::new(0.0, 0.5), 1e-6)
    );
    assert!(
        tr.apply(Vec2::new(0.0, 1.0))
            .abs_diff_eq(Vec2::new(0.5, 1.0), 1e-6)
    );
    // sRGB decode: 188/255 → IEC 61966-2-1 value.
    let h = s.intersect(&down(Vec3::new(0.3, 0.6, 1.0))).expect("hit");
    let c = s.base_color(&h);
    let want = srgb_to_linear(188.0 / 255.0);
    assert!(
        (c.x - want).abs() < 1e-6 && (want - 0.5029).abs() < 1e-3,
        "{c} {want}"
    );
    let lec = s.materials[0].lecture.expect("lecture");
    assert_eq!(lec.kd, Vec3::new(0.5, 0.25, 0.125));
    assert_eq!(lec.shininess, 16.0);
    assert_eq!(lec.ka, Vec3::ZERO);
}

/// A 1×1 greyscale PNG of value `v`, written with the `image` crate's encoder.
fn image_png(v: u8) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    image::GrayImage::from_pixel(1, 1, image::Luma([v]))
        .write_to(&mut out, image::ImageFormat::Png)
        .expect("png");
    out.into_inner()
}

/// Wächter–Binder offset on a scene translated to ~10⁴: shadow rays leaving the
/// surface in random upper-hemisphere directions never hit their own (or a
/// coplanar neighbour's) triangle; without the offset, many do.
#[test]
fn no_self_shadowing_far_from_origin() {
    let dir = common::temp_dir("far");
    let mut b = GltfBuilder::new();
    // A 20×20 grid of 0.37-unit triangles in a tilted plane, at 10⁴.
    let mut p = Vec::new();
    let mut idx = Vec::new();
    for j in 0..=20 {
        for i in 0..=20 {
            p.extend_from_slice(&[i as f32 * 0.37, j as f32 * 0.37, 0.0]);
        }
    }
    for j in 0..20u32 {
        for i in 0..20u32 {
            let a = j * 21 + i;
            idx.extend_from_slice(&[a, a + 1, a + 22, a, a + 22, a + 21]);
        }
    }
    let pa = b.floats(&p, "VEC3");
    let ia = b.indices(&idx, 5125);
    b.mesh(json!({"POSITION": pa}), Some(ia), 4, None);
    b.node(json!({"mesh": 0, "translation": [10000.0, 12345.0, -10000.0], "rotation": [0.2, 0.3, 0.1, 0.9273618]}));
    let s = load(&b.write(&dir, "far"));
    let mut rng = common::Rng::new(11);
    let (mut self_hits_raw, mut self_hits_offset, mut hits) = (0, 0, 0);
    for _ in 0..20_000 {
        let o = Vec3::new(10003.5, 12348.5, -9995.0);
        let target = s.triangle(rng.below(s.triangle_count()) as u32);
        let aim = (target[0] + target[1] + target[2]) / 3.0 + rng.direction() * 0.1;
        let Some(h) = s.intersect(&Ray::new(
            Vec3A::from(o),
            Vec3A::from((aim - o).normalize()),
            0.0,
            f32::INFINITY,
        )) else {
            continue;
        };
        hits += 1;
        let n = Vec3::from(if h.front_face {
            h.geometric_normal
        } else {
            -h.geometric_normal
        });
        let point = Vec3::from(h.point);
        let mut d = rng.direction();
        if d.dot(n) < 0.0 {
            d = -d;
        }
        if s.occluded(point, d, 1e3) {
            self_hits_raw += 1;
        }
        if s.occluded(offset_ray_origin(point, n), d, 1e3) {
            self_hits_offset += 1;
        }
    }
    eprintln!(
        "far scene: {hits} hits, self-shadowed without offset {self_hits_raw}, with offset {self_hits_offset}"
    );
    assert!(hits > 10_000);
    assert_eq!(self_hits_offset, 0);
    assert!(self_hits_raw > 0, "the test must be able to fail");
}

/// `Scene::source_triangle` numbers triangles as the peers' trimesh soup does:
/// nodes popped from a stack seeded with the roots (last root first, then the
/// last child first), primitives in mesh order, triangles in index order with
/// dropped degenerate ones keeping their numbers, fans last. The expected soup
/// below is written out by hand from that rule (and was checked once against
/// `embree_rays.py`'s `load_mesh_file` on this very file).
#[test]
fn source_triangle_follows_the_peers_soup_order() {
    let mut b = GltfBuilder::new();
    // Mesh 0 (A): a quad, two triangles.
    let qa = b.floats(&[0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.], "VEC3");
    let qi = b.indices(&[0, 1, 2, 0, 2, 3], 5123);
    b.mesh(json!({"POSITION": qa}), Some(qi), 4, None);
    // Mesh 1 (B): two primitives; the first has a degenerate middle triangle.
    let pa = b.floats(
        &[0., 0., 0., 1., 0., 0., 0., 1., 0., 2., 0., 0., 0., 0., 1.],
        "VEC3",
    );
    let p0 = b.indices(&[0, 1, 2, 0, 1, 3, 0, 2, 4], 5123);
    let p1 = b.indices(&[1, 2, 4], 5123);
    b.meshes.push(json!({"primitives": [
        {"attributes": {"POSITION": pa}, "indices": p0, "mode": 4},
        {"attributes": {"POSITION": pa}, "indices": p1, "mode": 4},
    ]}));
    // Mesh 2 (C): a fan of two triangles (absent from trimesh's soup: numbered last).
    let fi = b.indices(&[0, 1, 2, 3], 5123);
    b.mesh(json!({"POSITION": qa}), Some(fi), 6, None);
    let at = |x: f32| json!([x, 0.0, 0.0]);
    b.node(json!({"mesh": 0, "translation": at(0.0), "children": [1, 2]}));
    b.node(json!({"mesh": 1, "translation": at(10.0)}));
    b.node(json!({"mesh": 0, "translation": at(20.0), "children": [3]}));
    b.node(json!({"mesh": 2, "translation": at(30.0)}));
    b.node(json!({"mesh": 1, "translation": at(40.0)}));
    b.scene_nodes = Some(vec![0, 4]);
    let dir = common::temp_dir("source-order");
    let path = b.write(&dir, "order");
    let scene = load(&path);

    let quad = [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]].map(Vec3::from_array);
    let b_pos = [
        [0., 0., 0.],
        [1., 0., 0.],
        [0., 1., 0.],
        [2., 0., 0.],
        [0., 0., 1.],
    ]
    .map(Vec3::from_array);
    let tri = |pos: &[Vec3], x: f32, i: [usize; 3]| i.map(|k| pos[k] + Vec3::new(x, 0.0, 0.0));
    let mesh_b = |x: f32| {
        vec![
            Some(tri(&b_pos, x, [0, 1, 2])),
            None, // (0, 1, 3) is collinear: dropped, but numbered
            Some(tri(&b_pos, x, [0, 2, 4])),
            Some(tri(&b_pos, x, [1, 2, 4])),
        ]
    };
    let mesh_a = |x: f32| {
        vec![
            Some(tri(&quad, x, [0, 1, 2])),
            Some(tri(&quad, x, [0, 2, 3])),
        ]
    };
    // Stack [0, 4]: pop 4 (B at 40); pop 0 (A at 0), push 1, 2; pop 2 (A at 20),
    // push 3; pop 3 (the fan: deferred); pop 1 (B at 10); then the fan (C at 50).
    let mut expected = Vec::new();
    expected.extend(mesh_b(40.0));
    expected.extend(mesh_a(0.0));
    expected.extend(mesh_a(20.0));
    expected.extend(mesh_b(10.0));
    // glTF fan triangle i = (p_{i+1}, p_{i+2}, p_0).
    // (node 3's translation composes with its parent's: world x = 20 + 30)
    expected.push(Some(tri(&quad, 50.0, [1, 2, 0])));
    expected.push(Some(tri(&quad, 50.0, [2, 3, 0])));

    assert_eq!(scene.stats.degenerate_triangles, 2);
    assert_eq!(scene.triangle_count(), 12);
    let mut seen = vec![false; expected.len()];
    for p in 0..scene.triangle_count() as u32 {
        let s = scene.source_triangle(p) as usize;
        assert!(s < expected.len(), "triangle {p}: source {s} out of range");
        assert!(!seen[s], "source {s} given twice");
        seen[s] = true;
        assert_eq!(
            Some(scene.triangle(p)),
            expected[s],
            "triangle {p} has source {s}"
        );
    }
    let unnumbered: Vec<usize> = (0..seen.len()).filter(|&s| !seen[s]).collect();
    assert_eq!(unnumbered, [1, 9], "only the degenerate ids are unused");
}
