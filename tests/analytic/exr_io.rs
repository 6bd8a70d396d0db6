//! EXR written as a compositor expects it, read back with the `exr` crate.

use render::{Compression, CropWindow, ExrMetadata, IntegratorKind, RenderSettings, RenderStatus};

use crate::common::{load, render, temp_dir};

#[test]
fn exr_round_trip_channels_attributes_window() {
    let scene = load("cornell-box.gltf");
    let s = RenderSettings {
        width: Some(20),
        height: Some(16),
        spp: 2,
        integrator: IntegratorKind::Direct,
        crop: CropWindow {
            x0: 0.25,
            x1: 1.0,
            y0: 0.0,
            y1: 0.5,
        },
        ..Default::default()
    };
    let out = render(&scene, &s);
    let dir = temp_dir("exr");
    let meta = ExrMetadata {
        integrator: "direct".into(),
        spp: 2,
        seed: 0,
        render_seconds: out.stats.seconds,
        scene_file: "cornell-box.gltf".into(),
        status: RenderStatus::Complete,
        extra: vec![],
    };
    for (compression, half) in [
        (Compression::Zip, false),
        (Compression::Piz, true),
        (Compression::None, false),
    ] {
        let path = dir.join(format!("{compression:?}-{half}.exr"));
        render::write_exr(&path, &out.film, compression, half, &meta).expect("write");
        // Nothing but the file itself is left in the directory (temp name renamed).
        let back = render::read_exr(&path).expect("read");
        assert_eq!((back.full_width, back.full_height), (20, 16));
        assert_eq!(back.data_window, out.film.data_window);
        assert_eq!(
            (
                back.data_window.x0,
                back.data_window.x1,
                back.data_window.y0,
                back.data_window.y1
            ),
            (5, 20, 0, 8)
        );
        for l in &out.film.layers {
            let label = if l.name.is_empty() && l.channels.len() == 1 {
                l.channels[0].as_str()
            } else {
                l.name.as_str()
            };
            let b = back
                .layer(label)
                .unwrap_or_else(|| panic!("layer {label:?} missing"));
            assert_eq!(b.channels, l.channels);
            for (x, y) in l.data.iter().zip(&b.data) {
                // f16 keeps 11 significant bits: relative error ≤ 2⁻¹¹.
                let tol = if half && label != "samples" {
                    x.abs() * 4.9e-4 + 6.2e-5
                } else {
                    0.0
                };
                assert!((x - y).abs() <= tol, "{label}: {x} vs {y}");
            }
        }
        // Straight from the exr crate: the header as written.
        let meta_read = exr::meta::MetaData::read_from_file(&path, false).expect("meta");
        assert_eq!(meta_read.headers.len(), 1);
        let h = &meta_read.headers[0];
        let names: Vec<String> = h.channels.list.iter().map(|c| c.name.to_string()).collect();
        for want in [
            "A",
            "B",
            "G",
            "R",
            "N.X",
            "N.Y",
            "N.Z",
            "Z",
            "albedo.B",
            "albedo.G",
            "albedo.R",
            "samples",
            "variance.B",
            "variance.G",
            "variance.R",
        ] {
            assert!(
                names.iter().any(|n| n == want),
                "channel {want} missing from {names:?}"
            );
        }
        assert_eq!(h.line_order, exr::meta::attribute::LineOrder::Increasing);
        assert!(matches!(h.blocks, exr::meta::BlockDescription::ScanLines));
        let attrs = render::read_exr_attributes(&path).expect("attributes");
        let get = |k: &str| {
            attrs
                .iter()
                .find(|a| a.0 == k)
                .map(|a| a.1.clone())
                .unwrap_or_else(|| panic!("attribute {k} missing: {attrs:?}"))
        };
        assert_eq!(get("integrator"), "direct");
        assert_eq!(get("spp"), "2");
        assert_eq!(get("seed"), "0");
        assert_eq!(get("renderStatus"), "complete");
        assert_eq!(get("sceneFile"), "cornell-box.gltf");
        assert!(get("software").starts_with("render "));
        assert_eq!(
            get("chromaticities"),
            "0.64 0.33 0.3 0.6 0.15 0.06 0.3127 0.329"
        );
        assert_eq!(get("dataWindow"), "5 0 19 7");
        let _ = get("renderTime");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left behind");
    let png = dir.join("preview.png");
    render::write_png_preview(&png, &out.film, "", 0.0, render::ToneMap::Aces).expect("png");
    assert!(std::fs::metadata(&png).expect("png written").len() > 0);
    let _ = std::fs::remove_dir_all(&dir);
}
