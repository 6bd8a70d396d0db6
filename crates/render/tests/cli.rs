//! End-to-end tests of the `render` binary: every case runs the real executable
//! and checks its exit status, its messages and the files it writes (opened
//! with the `exr` crate, as a user's tool would).
//!
//! The binary is the package's own, so Cargo builds it before this test and
//! hands over its path in `CARGO_BIN_EXE_render`.
//!
//! Scenes are the project's own (`scenes/`); outputs go to
//! `CARGO_TARGET_TMPDIR/cli/<test>`. No timing is asserted: the signal tests
//! wait for the binary's "rendering …" line (printed after the handlers are
//! installed) before sending the signal.

use std::io::{BufRead as _, BufReader, Read as _};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// The repository root, where the tests find `scenes/`.
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn scene(name: &str) -> PathBuf {
    Path::new(ROOT).join("scenes").join(name)
}

/// The `render` executable (built by Cargo for this integration test).
fn binary() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_render"))
}

/// A fresh, empty directory for one test's outputs.
fn tmp(test: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("cli")
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create the test directory");
    dir
}

fn render(args: &[&str]) -> Output {
    Command::new(binary())
        .args(args)
        .output()
        .expect("run render")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Exit status `code`, an `error:` message containing every one of `needles`,
/// and never a panic.
fn assert_fails(o: &Output, code: i32, needles: &[&str], case: &str) {
    let err = stderr(o);
    assert_eq!(
        o.status.code(),
        Some(code),
        "{case}: status; stderr:\n{err}"
    );
    assert!(!err.contains("panicked"), "{case}: panicked:\n{err}");
    assert!(err.contains("error:"), "{case}: no `error:` line:\n{err}");
    for n in needles {
        assert!(err.contains(n), "{case}: message lacks `{n}`:\n{err}");
    }
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("UTF-8 test path")
}

/// The header of a one-part EXR: channel names and the text attributes.
struct ExrHeader {
    channels: Vec<String>,
    attributes: Vec<(String, String)>,
    display: (usize, usize),
}

fn exr_header(path: &Path) -> ExrHeader {
    use exr::meta::attribute::AttributeValue;
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .unwrap_or_else(|e| panic!("{}: not a valid EXR: {e}", path.display()));
    assert_eq!(meta.headers.len(), 1, "one part");
    let h = &meta.headers[0];
    let channels = h.channels.list.iter().map(|c| c.name.to_string()).collect();
    let attributes = h
        .own_attributes
        .other
        .iter()
        .chain(&h.shared_attributes.other)
        .filter_map(|(k, v)| match v {
            AttributeValue::Text(t) => Some((k.to_string(), t.to_string())),
            _ => None,
        })
        .collect();
    let size = h.shared_attributes.display_window.size;
    ExrHeader {
        channels,
        attributes,
        display: (size.width(), size.height()),
    }
}

impl ExrHeader {
    fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    fn has_channels(&self, names: &[&str]) -> bool {
        names.iter().all(|n| self.channels.iter().any(|c| c == n))
    }
}

/// Every sample of every channel, read as f32: the pixels decode and are finite.
fn assert_pixels_finite(path: &Path) {
    use exr::prelude::*;
    let image = read_all_flat_layers_from_file(path)
        .unwrap_or_else(|e| panic!("{}: pixels unreadable: {e}", path.display()));
    for layer in &image.layer_data {
        for ch in &layer.channel_data.list {
            let n = ch.sample_data.len();
            for i in 0..n {
                let v = ch.sample_data.value_by_flat_index(i).to_f32();
                assert!(
                    v.is_finite(),
                    "{}: channel {} not finite",
                    path.display(),
                    ch.name
                );
            }
        }
    }
}

#[test]
fn help_lists_exit_codes_and_exits_zero() {
    let o = render(&["--help"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    for needle in [
        "info",
        "compare",
        "diff",
        "rays",
        "--cropwindow",
        "130",
        "143",
    ] {
        assert!(out.contains(needle), "--help lacks `{needle}`");
    }
}

#[test]
fn usage_errors_exit_2_with_a_message() {
    let cornell = scene("cornell-box.gltf");
    let cornell = path_str(&cornell);
    let dir = tmp("usage");
    let out = dir.join("never.exr");
    let out = path_str(&out);
    let missing = dir.join("missing.gltf");
    let missing = path_str(&missing);
    let cases: &[(&str, Vec<&str>, &[&str])] = &[
        ("no scene", vec![], &["SCENE"]),
        ("unknown option", vec![cornell, "--bogus"], &["--bogus"]),
        (
            "bad integrator",
            vec![cornell, "--integrator", "magic"],
            &["magic"],
        ),
        (
            "zero spp",
            vec![cornell, "--spp", "0", "-o", out],
            &["samples per pixel"],
        ),
        (
            "bad crop order",
            vec![cornell, "--cropwindow", "0.6,0.5,0,1"],
            &["crop"],
        ),
        (
            "bad crop arity",
            vec![cornell, "--cropwindow", "0,1,0"],
            &["cropwindow"],
        ),
        (
            "crop outside",
            vec![cornell, "--cropwindow", "0,1.5,0,1"],
            &["crop"],
        ),
        ("bad rgb", vec![cornell, "--ambient", "1,2"], &["ambient"]),
        ("zero width", vec![cornell, "--width", "0"], &["width"]),
        (
            "unknown camera name",
            vec![cornell, "--camera", "nosuch", "-o", out],
            &["camera", "nosuch"],
        ),
        (
            "camera index out of range",
            vec![cornell, "--camera", "99", "-o", out],
            &["camera"],
        ),
        (
            "missing scene",
            vec![missing, "-o", out],
            &["missing.gltf", "cannot read scene"],
        ),
        (
            "scene is a directory",
            vec![path_str(&dir), "-o", out],
            &["cannot read scene"],
        ),
        (
            "missing env map",
            vec![cornell, "--env", "/nonexistent/env.exr", "-o", out],
            &["env.exr"],
        ),
        (
            "info of a missing scene",
            vec!["info", missing],
            &["cannot read scene"],
        ),
        (
            "diff of a missing file",
            vec!["diff", missing, missing],
            &["cannot read EXR"],
        ),
        (
            "compare with --integrator",
            vec!["compare", cornell, "--integrator", "path"],
            &["--against"],
        ),
        (
            "options before a subcommand",
            vec!["--spp", "4", "info", cornell],
            &[],
        ),
    ];
    for (case, args, needles) in cases {
        let o = render(args);
        assert_fails(&o, 2, needles, case);
    }
    assert!(
        !Path::new(out).exists(),
        "no output is written on a usage error"
    );
}

#[test]
fn runtime_errors_exit_1_with_one_message() {
    let dir = tmp("runtime");
    let garbage = dir.join("garbage.gltf");
    std::fs::write(&garbage, b"{ this is not json").expect("write");
    let o = render(&[path_str(&garbage), "-o", path_str(&dir.join("x.exr"))]);
    assert_fails(&o, 1, &["garbage.gltf"], "invalid glTF");
    assert_eq!(stderr(&o).matches("error:").count(), 1, "one message");

    let o = render(&["info", path_str(&garbage)]);
    assert_fails(&o, 1, &["garbage.gltf"], "info of an invalid glTF");

    let not_exr = dir.join("not.exr");
    std::fs::write(&not_exr, b"plain text").expect("write");
    let o = render(&["diff", path_str(&not_exr), path_str(&not_exr)]);
    assert_fails(&o, 1, &["not.exr"], "diff of a non-EXR");

    let cornell = scene("cornell-box.gltf");
    let o = render(&[path_str(&cornell), "-o", "/nonexistent-dir/out.exr"]);
    assert_fails(&o, 1, &["/nonexistent-dir"], "output directory missing");

    // Checked before the suite runs: no table, no progress lines.
    let o = render(&["bench", "--quick", "--json", "/nonexistent-dir/bench.json"]);
    assert_fails(&o, 1, &["/nonexistent-dir"], "bench JSON directory missing");
    assert!(
        stdout(&o).is_empty(),
        "bench ran before failing: {}",
        stdout(&o)
    );
    assert!(!stderr(&o).contains("bench:"), "bench ran: {}", stderr(&o));
}

/// The small render every output test starts from.
fn tiny_render(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let exr = dir.join(name);
    let cornell = scene("cornell-box.gltf");
    let mut args = vec![
        path_str(&cornell),
        "--spp",
        "2",
        "--width",
        "24",
        "--height",
        "16",
        "-o",
        path_str(&exr),
    ];
    args.extend_from_slice(extra);
    let o = render(&args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "tiny render failed:\n{}",
        stderr(&o)
    );
    exr
}

#[test]
fn tiny_render_writes_a_complete_exr_and_a_summary() {
    let dir = tmp("tiny");
    let png = dir.join("preview.png");
    let exr = tiny_render(&dir, "tiny.exr", &["--preview", path_str(&png)]);
    let h = exr_header(&exr);
    assert!(
        h.has_channels(&["R", "G", "B", "A"]),
        "channels {:?}",
        h.channels
    );
    assert_eq!(h.display, (24, 16));
    assert_eq!(
        h.attribute("renderStatus"),
        Some("complete"),
        "{:?}",
        h.attributes
    );
    assert_pixels_finite(&exr);
    assert!(png.is_file(), "preview written");
    // No temporary file is left next to the output.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .expect("list")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(names.len(), 2, "only the EXR and the PNG: {names:?}");
}

#[test]
fn summary_line_reports_time_rates_and_dropped_samples() {
    let dir = tmp("summary");
    let cornell = scene("cornell-box.gltf");
    let exr = dir.join("s.exr");
    let o = render(&[
        path_str(&cornell),
        "--spp",
        "1",
        "--width",
        "8",
        "--height",
        "8",
        "-o",
        path_str(&exr),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    for needle in [
        "samples/s",
        "rays/s",
        "non-finite samples dropped",
        "complete",
    ] {
        assert!(err.contains(needle), "summary lacks `{needle}`:\n{err}");
    }
    // --quiet: nothing on stderr for a clean render.
    let o = render(&[
        path_str(&cornell),
        "--spp",
        "1",
        "--width",
        "8",
        "--height",
        "8",
        "-o",
        path_str(&exr),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(stderr(&o), "", "--quiet prints nothing");
}

#[test]
fn default_output_is_the_scene_stem_in_the_current_directory() {
    let dir = tmp("default-output");
    let cornell = scene("cornell-box.gltf");
    let o = Command::new(binary())
        .current_dir(&dir)
        .args([
            path_str(&cornell),
            "--spp",
            "1",
            "--width",
            "8",
            "--height",
            "8",
            "--quiet",
        ])
        .output()
        .expect("run render");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(dir.join("cornell-box.exr").is_file());
}

#[test]
fn diff_of_a_file_with_itself_is_zero() {
    let dir = tmp("diff-self");
    let exr = tiny_render(&dir, "a.exr", &[]);
    let o = render(&["diff", path_str(&exr), path_str(&exr), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(stdout(&o).trim()).expect("diff --json is JSON");
    let layers = v.as_array().expect("an array of layers");
    assert!(!layers.is_empty());
    assert!(
        layers.iter().any(|l| l["layer"] == ""),
        "beauty compared: {v}"
    );
    for l in layers {
        for key in ["rmse", "rel_mse", "max_abs"] {
            assert_eq!(l[key].as_f64(), Some(0.0), "{key} of {}", l["layer"]);
        }
        for m in l["mean"].as_array().expect("mean per channel") {
            assert_eq!(m.as_f64(), Some(0.0));
        }
    }
    // The table form too.
    let o = render(&["diff", path_str(&exr), path_str(&exr)]);
    assert_eq!(o.status.code(), Some(0));
    assert!(stdout(&o).contains("RMSE"));
}

#[test]
fn same_seed_same_pixels_for_any_thread_count_and_options_are_honoured() {
    let dir = tmp("threads");
    let one = tiny_render(&dir, "t1.exr", &["--threads", "1", "--seed", "7"]);
    let two = tiny_render(&dir, "t2.exr", &["--threads", "2", "--seed", "7"]);
    let o = render(&["diff", path_str(&one), path_str(&two), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(stdout(&o).trim()).expect("JSON");
    for l in v.as_array().expect("layers") {
        assert_eq!(l["max_abs"].as_f64(), Some(0.0), "layer {}", l["layer"]);
    }
    // Half floats, another compression, a crop: still a valid EXR with the
    // full frame as display window.
    let half = tiny_render(
        &dir,
        "half.exr",
        &[
            "--half",
            "--compression",
            "piz",
            "--cropwindow",
            "0,0.5,0.25,1",
        ],
    );
    let h = exr_header(&half);
    assert!(h.has_channels(&["R", "G", "B", "A"]));
    assert_eq!(h.display, (24, 16));
    assert_pixels_finite(&half);
}

#[test]
fn info_json_parses_and_counts_the_cornell_box() {
    let cornell = scene("cornell-box.gltf");
    let o = render(&["info", path_str(&cornell), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(stdout(&o).trim()).expect("info --json is JSON");
    assert!(v["triangles"].as_u64().is_some_and(|t| t > 0), "{v}");
    assert!(
        v["lights"]["area"].as_u64().is_some_and(|a| a > 0),
        "ceiling light: {v}"
    );
    for key in [
        "materials",
        "cameras",
        "bvh_nodes",
        "memory_bytes",
        "build_seconds",
        "bounds",
    ] {
        assert!(!v[key].is_null(), "info lacks `{key}`");
    }
    let o = render(&["info", path_str(&cornell)]);
    assert_eq!(o.status.code(), Some(0));
    assert!(stdout(&o).contains("triangles"));
}

#[test]
fn compare_writes_the_three_layer_groups_and_metrics() {
    let dir = tmp("compare");
    let exr = dir.join("cmp.exr");
    let png = dir.join("cmp.png");
    let cornell = scene("cornell-box-point.gltf");
    let o = render(&[
        "compare",
        path_str(&cornell),
        "--spp",
        "2",
        "--width",
        "16",
        "--height",
        "16",
        "--json",
        "-o",
        path_str(&exr),
        "--preview",
        path_str(&png),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(png.is_file(), "compare preview written");
    let v: serde_json::Value =
        serde_json::from_str(stdout(&o).trim()).expect("compare --json is JSON");
    assert!(v.as_array().is_some_and(|a| !a.is_empty()), "{v}");
    let h = exr_header(&exr);
    for prefix in ["discrete.", "integral.", "diff."] {
        assert!(
            h.channels.iter().any(|c| c.starts_with(prefix)),
            "no {prefix}* channels in {:?}",
            h.channels
        );
    }
    assert_pixels_finite(&exr);
}

#[test]
fn rays_traces_a_ray_file_into_hits() {
    let dir = tmp("rays");
    let cornell = scene("cornell-box.gltf");
    let info = render(&["info", path_str(&cornell), "--json"]);
    let v: serde_json::Value = serde_json::from_str(stdout(&info).trim()).expect("info JSON");
    let lo: Vec<f32> = serde_json::from_value(v["bounds"]["min"].clone()).expect("bounds.min");
    let hi: Vec<f32> = serde_json::from_value(v["bounds"]["max"].clone()).expect("bounds.max");
    let centre: Vec<f32> = (0..3).map(|i| 0.5 * (lo[i] + hi[i])).collect();
    // From the centre of the box along +x: hits a wall (the box is closed on the
    // sides). From far outside pointing away: misses.
    let far = hi[0] + 10.0 * (hi[0] - lo[0]) + 1.0;
    let rays: [[f32; 8]; 2] = [
        [
            centre[0],
            centre[1],
            centre[2],
            1.0,
            0.0,
            0.0,
            0.0,
            f32::INFINITY,
        ],
        [far, centre[1], centre[2], 1.0, 0.0, 0.0, 0.0, f32::INFINITY],
    ];
    let bytes: Vec<u8> = rays
        .iter()
        .flatten()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let rays_path = dir.join("two.rays");
    std::fs::write(&rays_path, bytes).expect("write rays");
    let hits_path = dir.join("two.hits");
    let o = render(&[
        "rays",
        path_str(&cornell),
        "--rays",
        path_str(&rays_path),
        "--hits",
        path_str(&hits_path),
        "--threads",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let line: serde_json::Value = serde_json::from_str(stdout(&o).trim()).expect("one JSON line");
    assert_eq!(line["rays"], 2);
    assert!(line["seconds"].as_f64().is_some() && line["rays_per_s"].as_f64().is_some());

    let hits = std::fs::read(&hits_path).expect("hits written");
    assert_eq!(hits.len(), 16, "8 bytes per ray");
    let t = |i: usize| f32::from_le_bytes(hits[8 * i..8 * i + 4].try_into().expect("4 bytes"));
    let id = |i: usize| u32::from_le_bytes(hits[8 * i + 4..8 * i + 8].try_into().expect("4 bytes"));
    let half_width = 0.5 * (hi[0] - lo[0]);
    assert!(
        t(0) > 0.0 && t(0) <= half_width * 1.0001,
        "hit inside the box: t = {}",
        t(0)
    );
    // The id is the triangle's number in the flattened glTF (the peers'
    // order), as the brute-force oracle of the library finds it.
    let scene =
        bvh_scene::Scene::load(&cornell, &bvh_scene::LoadOptions::default()).expect("scene");
    let ray = bvh_scene::Ray::new(
        glam::Vec3A::new(centre[0], centre[1], centre[2]),
        glam::Vec3A::X,
        0.0,
        f32::INFINITY,
    );
    let oracle = scene
        .intersect_brute_force(&ray)
        .expect("the box is closed");
    assert_eq!(
        id(0),
        scene.source_triangle(oracle.primitive),
        "source numbering"
    );
    assert_eq!((t(1), id(1)), (f32::INFINITY, u32::MAX), "miss encoding");

    // Every walk mode writes the same hits.
    for walk in ["single", "interleaved", "packet", "auto"] {
        let out = dir.join(format!("two-{walk}.hits"));
        let o = render(&[
            "rays",
            path_str(&cornell),
            "--rays",
            path_str(&rays_path),
            "--hits",
            path_str(&out),
            "--walk",
            walk,
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert_eq!(std::fs::read(&out).expect("hits"), hits, "--walk {walk}");
    }

    // A truncated ray file is a runtime error.
    std::fs::write(&rays_path, [0u8; 31]).expect("write");
    let o = render(&[
        "rays",
        path_str(&cornell),
        "--rays",
        path_str(&rays_path),
        "--hits",
        path_str(&hits_path),
    ]);
    assert_fails(&o, 1, &["32-byte"], "truncated ray file");
}

/// Starts a render that would take far longer than the test, waits for its
/// "rendering" line, sends `signal` with kill(1), and returns the output.
fn interrupted_render(dir: &Path, signal: &str) -> (Output, PathBuf) {
    let exr = dir.join("partial.exr");
    let cornell = scene("cornell-box.gltf");
    // 64×64 × 10⁵ spp is minutes of work; the library checks the cancel flag
    // between tile rows, so it stops within a fraction of a second. The time
    // limit only bounds a broken run (it would exit 0 and fail the test).
    let mut cmd = Command::new(binary());
    cmd.args([
        path_str(&cornell),
        "--spp",
        "100000",
        "--width",
        "64",
        "--height",
        "64",
        "--threads",
        "1",
        "--time-limit",
        "300",
        "-o",
        path_str(&exr),
    ]);
    (signal_after_line(cmd, "rendering ", signal), exr)
}

/// Starts `cmd`, waits for its stderr line starting with `marker` (printed
/// once its signal handlers are installed), sends `signal` with kill(1), and
/// returns the output, stderr whole.
fn signal_after_line(mut cmd: Command, marker: &str, signal: &str) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the command");
    let mut err = BufReader::new(child.stderr.take().expect("stderr"));
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        let n = err.read_line(&mut line).expect("read stderr");
        seen.push_str(&line);
        assert!(n > 0, "ended before its {marker:?} line:\n{seen}");
        if line.starts_with(marker) {
            break;
        }
    }
    let pid = child.id().to_string();
    let killed = Command::new("kill")
        .args([signal, &pid])
        .status()
        .expect("run kill");
    assert!(killed.success());
    let mut rest = String::new();
    err.read_to_string(&mut rest).expect("read stderr");
    seen.push_str(&rest);
    let mut output = child.wait_with_output().expect("wait for the command");
    output.stderr = seen.into_bytes();
    output
}

fn assert_partial_exr(exr: &Path) {
    let h = exr_header(exr);
    assert!(h.has_channels(&["R", "G", "B", "A"]), "{:?}", h.channels);
    assert_eq!(
        h.attribute("renderStatus"),
        Some("partial"),
        "{:?}",
        h.attributes
    );
    assert_eq!(h.display, (64, 64));
    assert_pixels_finite(exr);
}

#[test]
fn sigint_writes_a_partial_exr_and_exits_130() {
    let dir = tmp("sigint");
    let (o, exr) = interrupted_render(&dir, "-INT");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(stderr(&o).contains("partial"), "{}", stderr(&o));
    assert_partial_exr(&exr);
}

#[test]
fn sigterm_writes_a_partial_exr_and_exits_143() {
    let dir = tmp("sigterm");
    let (o, exr) = interrupted_render(&dir, "-TERM");
    assert_eq!(o.status.code(), Some(143), "{}", stderr(&o));
    assert_partial_exr(&exr);
}

/// `render converge` stopped by SIGINT writes and prints what it measured
/// until then, marked partial, and exits 130 (before, it exited 130 and wrote
/// nothing). The signal is sent once its "converging" line is out; whether
/// any level is complete by then does not matter to what is asserted.
#[test]
fn sigint_stops_converge_and_keeps_what_was_measured() {
    let dir = tmp("converge-sigint");
    let out_dir = dir.join("study");
    let mut cmd = Command::new(binary());
    cmd.args([
        "converge",
        path_str(&scene("box-emissive.gltf")),
        "--integrators",
        "direct,path",
        "--spp-max",
        "1000000",
        "--threads",
        "1",
        "--out-dir",
        path_str(&out_dir),
    ]);
    let o = signal_after_line(cmd, "converging ", "-INT");
    let seen = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{seen}");
    assert!(seen.contains("partial: stopped during direct"), "{seen}");
    let md = std::fs::read_to_string(out_dir.join("converge.md")).expect("converge.md");
    assert!(md.contains("**Partial**"), "{md}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("**Partial**"));
    let json = std::fs::read_to_string(out_dir.join("converge.json")).expect("converge.json");
    let v: serde_json::Value = serde_json::from_str(&json).expect("converge.json parses");
    assert_eq!(v["stopped"]["method"], "direct", "{json}");
    assert!(out_dir.join("converge.csv").exists());
}

/// `render bench` stopped by SIGTERM prints and writes (`--json`) the
/// figures measured until then, marked partial, and exits 143 (before, the
/// signal ended it with nothing printed).
#[test]
fn sigterm_stops_bench_and_keeps_what_was_measured() {
    let dir = tmp("bench-sigterm");
    let json = dir.join("bench.json");
    let mut cmd = Command::new(binary());
    cmd.args(["bench", "--quick", "--json", path_str(&json)]);
    let o = signal_after_line(cmd, "bench: ", "-TERM");
    assert_eq!(o.status.code(), Some(143), "{}", stderr(&o));
    assert!(stderr(&o).contains("partial: the suite was stopped"));
    assert!(String::from_utf8_lossy(&o.stdout).contains("**Partial**"));
    let text = std::fs::read_to_string(&json).expect("bench.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("bench.json parses");
    assert_eq!(v["stopped"], true, "{text}");
}
