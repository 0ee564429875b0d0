//! End-to-end tests of `vbhas calib` (issue 4): Zhang's planar calibration
//! on his 1998 data, the camera document it writes, and how it fails;
//! chessboard detection on Bouguet's images.

// Each test binary uses its own part of the shared helpers.
#[allow(dead_code)]
mod util;

use std::path::{Path, PathBuf};
use util::{fixture, scratch, stdout_of, vbhas};
use vbhas_calib::{CameraDocument, PlanarViews};

fn zhang(name: &str) -> PathBuf {
    fixture(&format!("calib/zhang1998/{name}"))
}

fn views() -> Vec<PathBuf> {
    (1..=5).map(|i| zhang(&format!("data{i}.txt"))).collect()
}

fn plane_cmd(views: &[PathBuf], out: &Path) -> assert_cmd::Command {
    let mut cmd = vbhas();
    cmd.args([
        "calib", "plane", "--unit", "in", "--size", "640x480", "--model",
    ])
    .arg(zhang("Model.txt"))
    .arg("--views")
    .args(views)
    .arg("-o")
    .arg(out);
    cmd
}

#[test]
fn calib_plane_on_zhang_data_writes_a_camera() {
    let dir = scratch();
    let out = dir.path().join("camera.json");
    let run = plane_cmd(&views(), &out).arg("--json").output().unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    // The summary on stderr names every parameter and view.
    for want in [
        "fx 832.2",
        "fy 832.2",
        "cx 304.0",
        "cy 206.3",
        "k1 -0.2285",
        "rms 0.33",
    ] {
        assert!(stderr.contains(want), "{want} not in {stderr}");
    }
    assert!(stderr.contains("data5.txt: "), "{stderr}");
    // The report on stdout.
    let report: serde_json::Value = serde_json::from_str(&stdout_of(&run)).unwrap();
    assert!(report["rms_px"].as_f64().unwrap() <= 0.337);
    assert_eq!(report["view_rms_px"].as_array().unwrap().len(), 5);
    assert_eq!(report["skew"].as_f64(), Some(0.0));
    // The camera document.
    let doc = CameraDocument::from_json(&std::fs::read(&out).unwrap()).unwrap();
    let cam = doc.camera().unwrap();
    assert_eq!(doc.image_size, Some([640, 480]));
    assert!((cam.intrinsics.fx - 832.5).abs() / 832.5 < 1e-3);
    assert!((cam.intrinsics.cy - 206.585).abs() < 1.0);
    assert!(doc.rms_px.unwrap() <= 0.337);
    assert_eq!(doc.views.len(), 5);
    // t in metres: Zhang's image 1 is at t = (−3.84019, 3.65164, 12.791) in.
    let t_in: Vec<f64> = doc.t.iter().map(|v| v / 0.0254).collect();
    for (got, want) in t_in.iter().zip([-3.84019, 3.65164, 12.791]) {
        assert!((got - want).abs() < 0.05, "t {t_in:?}");
    }
    assert_eq!(doc.t, doc.views[0].t);
}

#[test]
fn calib_plane_with_skew_and_from_json_points() {
    let dir = scratch();
    let read = |p: &Path| vbhas_calib::parse_points(&std::fs::read_to_string(p).unwrap()).unwrap();
    let doc = PlanarViews {
        model: read(&zhang("Model.txt")),
        views: views().iter().map(|p| read(p)).collect(),
    };
    let points = dir.path().join("views.json");
    std::fs::write(&points, doc.to_json().unwrap()).unwrap();
    let out = dir.path().join("camera.json");
    let run = vbhas()
        .args([
            "calib", "plane", "--skew", "--unit", "in", "--json", "--points",
        ])
        .arg(&points)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(&stdout_of(&run)).unwrap();
    // Zhang's published full-model answer: α 832.5, γ 0.204494.
    assert!(
        (report["fx"].as_f64().unwrap() - 832.5).abs() < 0.01,
        "{report}"
    );
    assert!(
        (report["skew"].as_f64().unwrap() - 0.204494).abs() < 0.005,
        "{report}"
    );
}

#[test]
fn calib_plane_takes_views_as_positional_arguments() {
    let dir = scratch();
    let out = dir.path().join("camera.json");
    let run = vbhas()
        .args(["-q", "calib", "plane", "--unit", "in", "--model"])
        .arg(zhang("Model.txt"))
        .args(views())
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(run.stderr.is_empty(), "-q prints nothing");
    let doc = CameraDocument::from_json(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(doc.views.len(), 5);
    assert!(doc.rms_px.unwrap() <= 0.337);
    // No views at all is bad usage.
    let run = vbhas()
        .args(["calib", "plane", "--model"])
        .arg(zhang("Model.txt"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
}

fn fails_with(cmd: &mut assert_cmd::Command, want: &str) {
    let run = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains(want), "{want:?} not in {stderr}");
}

#[test]
fn calib_plane_refuses_bad_input() {
    let dir = scratch();
    let out = dir.path().join("camera.json");
    // Fewer than 3 views.
    fails_with(
        &mut plane_cmd(&views()[..2], &out),
        "Zhang calibration needs at least 3 views, found 2",
    );
    // A view with a point missing, named by its file.
    let short = dir.path().join("short.txt");
    let text = std::fs::read_to_string(zhang("data2.txt")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.pop();
    std::fs::write(&short, lines.join("\n")).unwrap();
    let mut v = views();
    v[1] = short.clone();
    fails_with(
        &mut plane_cmd(&v, &out),
        "short.txt: view 1: 252 image points, but the model has 256",
    );
    // Non-numeric text: file, line and column.
    let bad = dir.path().join("bad.txt");
    let mut broken: Vec<String> = text.lines().map(str::to_string).collect();
    broken[1] = broken[1].replacen(|c: char| c.is_ascii_digit(), "o", 1);
    let token = broken[1].split_whitespace().next().unwrap().to_string();
    std::fs::write(&bad, broken.join("\n")).unwrap();
    v[1] = bad;
    fails_with(
        &mut plane_cmd(&v, &out),
        &format!("bad.txt: line 2, column 1: expected a number, found '{token}'"),
    );
    // The same view three times: parallel views, an error, not NaN.
    let same = vec![zhang("data1.txt"); 3];
    fails_with(&mut plane_cmd(&same, &out), "degenerate input");
    assert!(!out.exists(), "a failed run leaves no file");
}

fn bouguet(name: &str) -> PathBuf {
    fixture(&format!("calib/bouguet/{name}"))
}

/// A grey PNG of the given size with nothing on it.
fn blank_png(path: &Path, w: u32, h: u32) {
    image::GrayImage::from_pixel(w, h, image::Luma([128]))
        .save(path)
        .unwrap();
}

#[test]
fn calib_detect_finds_bouguet_boards_and_carries_on_past_bad_images() {
    let dir = scratch();
    let blank = dir.path().join("blank.png");
    blank_png(&blank, 640, 480);
    let out = dir.path().join("views.json");
    let images = [
        bouguet("left01.jpg"),
        blank.clone(),
        bouguet("left02.jpg"),
        bouguet("README.txt"),
        bouguet("right02.jpg"),
    ];
    let run = vbhas()
        .args([
            "calib", "detect", "--board", "9x6", "--square", "30", "--unit", "mm",
        ])
        .args(&images)
        .arg("-o")
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    for want in [
        "left01.jpg: 54 corners",
        "blank.png: no 9x6 chessboard found",
        "README.txt: cannot decode the image",
        "the 9x6 board in 3 of 5 images",
    ] {
        assert!(stderr.contains(want), "{want:?} not in {stderr}");
    }
    // The report: one entry per image, in order.
    let report: serde_json::Value = serde_json::from_str(&stdout_of(&run)).unwrap();
    assert_eq!(report["found"], 3);
    let entries = report["images"].as_array().unwrap();
    assert_eq!(entries.len(), 5);
    for (entry, found) in entries.iter().zip([true, false, true, false, true]) {
        assert_eq!(entry["found"], found, "{entry}");
        let corners = entry["corners"].as_array().map_or(0, Vec::len);
        assert_eq!(corners, if found { 54 } else { 0 }, "{entry}");
    }
    assert!(entries[1]["error"].as_str().unwrap().contains("blank.png"));
    // The planar_views document: model in metres, one view per board found,
    // row-major from the top-left corner (left01's board stands level).
    let doc = PlanarViews::from_json(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(doc.views.len(), 3);
    assert_eq!(doc.model.len(), 54);
    assert!((doc.model[1][0] - 0.03).abs() < 1e-12 && doc.model[9] == [0.0, 0.03]);
    let v = &doc.views[0];
    assert!(v[1][0] > v[0][0] && v[9][1] > v[0][1], "{:?}", &v[..10]);
    // And `calib plane` reads it. (Two left views and one right one: the
    // chain works; this is no calibration of either camera.)
    let cam = dir.path().join("camera.json");
    let run = vbhas()
        .args(["-q", "calib", "plane", "--points"])
        .arg(&out)
        .arg("-o")
        .arg(&cam)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(CameraDocument::from_json(&std::fs::read(&cam).unwrap()).is_ok());
}

#[test]
fn calib_detect_refuses_bad_input() {
    let dir = scratch();
    let out = dir.path().join("views.json");
    // No image with the board: exit 1, nothing written.
    let blank = dir.path().join("blank.png");
    blank_png(&blank, 640, 480);
    fails_with(
        vbhas()
            .args(["calib", "detect", "--board", "9x6"])
            .arg(&blank)
            .arg(bouguet("no-such.jpg"))
            .arg("-o")
            .arg(&out),
        "no image shows the whole 9x6 board; nothing is written",
    );
    // A board of another size is not found, and the message says what was.
    fails_with(
        vbhas()
            .args(["calib", "detect", "--board", "8x6"])
            .arg(bouguet("left01.jpg"))
            .arg("-o")
            .arg(&out),
        "left01.jpg: no 8x6 chessboard found: the largest corner grid found is 9x6",
    );
    // Images of different sizes.
    let small = dir.path().join("small.png");
    blank_png(&small, 320, 240);
    fails_with(
        vbhas()
            .args(["calib", "detect", "--board", "9x6"])
            .arg(bouguet("left01.jpg"))
            .arg(&small)
            .arg("-o")
            .arg(&out),
        "small.png: the image is 320x240 px, but",
    );
    assert!(!out.exists(), "a failed run leaves no file");
    // Detector parameters: unknown fields and bad values are refused.
    let params = dir.path().join("params.json");
    std::fs::write(&params, r#"{"sigma": 1.0}"#).unwrap();
    fails_with(
        vbhas()
            .args(["calib", "detect", "--board", "9x6", "--params"])
            .arg(&params)
            .arg(bouguet("left01.jpg")),
        "params.json: not detector parameters: unknown field `sigma`",
    );
    std::fs::write(&params, r#"{"subpix_half_window_px": 0}"#).unwrap();
    fails_with(
        vbhas()
            .args(["calib", "detect", "--board", "9x6", "--params"])
            .arg(&params)
            .arg(bouguet("left01.jpg")),
        "detector parameter subpix_half_window_px must be at least 1",
    );
    // --print-params gives a file --params reads.
    let run = vbhas()
        .args(["calib", "detect", "--print-params"])
        .output()
        .unwrap();
    assert!(run.status.success());
    std::fs::write(&params, &run.stdout).unwrap();
    let run = vbhas()
        .args([
            "-q", "calib", "detect", "--board", "9x6", "--json", "--params",
        ])
        .arg(&params)
        .arg(bouguet("left01.jpg"))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // A malformed board size or square is bad usage.
    let run = vbhas()
        .args(["calib", "detect", "--board", "9x6", "--square", "0"])
        .arg(bouguet("left01.jpg"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("--square must be a positive length"));
    let run = vbhas()
        .args(["calib", "detect", "--board", "9by6"])
        .arg(bouguet("left01.jpg"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("COLSxROWS"));
}
