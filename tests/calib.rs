//! End-to-end tests of `vbhas calib` (issue 4): Zhang's planar calibration
//! on his 1998 data, the camera document it writes, and how it fails.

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

fn tsai_cmd(side: &str, out: &Path) -> assert_cmd::Command {
    let mut cmd = vbhas();
    cmd.args(["calib", "tsai", "--points"])
        .arg(fixture(&format!("calib/tsai-bailus/{side}.csv")))
        .args([
            "--size",
            "3000x3000",
            "--pixel-mm",
            "0.001096,0.001096",
            "-o",
        ])
        .arg(out);
    cmd
}

#[test]
fn calib_tsai_on_the_bailus_target_beats_the_peer() {
    let dir = scratch();
    let mut centres = Vec::new();
    for (side, peer_px) in [("left", 2.51), ("right", 3.58)] {
        let out = dir.path().join(format!("{side}.json"));
        let run = tsai_cmd(side, &out)
            .args(["--flip-z", "--json"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(run.status.success(), "{stderr}");
        assert!(stderr.contains("26 points, non-coplanar"), "{stderr}");
        let report: serde_json::Value = serde_json::from_str(&stdout_of(&run)).unwrap();
        let mean = report["mean_px"].as_f64().unwrap();
        assert!(mean <= peer_px, "{side}: mean {mean} px > peer {peer_px}");
        assert!(report["rms_px"].as_f64().unwrap() < 2.0, "{report}");
        let stages: Vec<&str> = report["stages"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["name"].as_str().unwrap())
            .collect();
        assert_eq!(stages, ["linear", "ftz", "nic", "full"]);
        let doc = CameraDocument::from_json(&std::fs::read(&out).unwrap()).unwrap();
        assert_eq!(doc.image_size, Some([3000, 3000]));
        let cam = doc.camera().unwrap();
        centres.push(-(cam.pose.rotation().transpose() * cam.pose.t));
    }
    // Camera centres in metres: a baseline of a few centimetres.
    let baseline_mm = (centres[0] - centres[1]).norm() * 1000.0;
    assert!(baseline_mm > 20.0 && baseline_mm < 30.0, "{baseline_mm} mm");
}

#[test]
fn calib_tsai_refuses_bad_input() {
    let dir = scratch();
    let out = dir.path().join("camera.json");
    // The target as given is left-handed: refused, not a wild camera.
    fails_with(&mut tsai_cmd("left", &out), "left-handed");
    // No sensor is bad usage.
    let run = vbhas()
        .args(["calib", "tsai", "--size", "640x480", "--points"])
        .arg(fixture("calib/tsai-bailus/left.csv"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    // The peer's header-less file: named, with line and column.
    let mut cmd = vbhas();
    cmd.args([
        "calib", "tsai", "--sensor", "star-i", "--size", "576x576", "--points",
    ])
    .arg(fixture("calib/tsai-bailus/points.csv"))
    .arg("-o")
    .arg(&out);
    fails_with(
        &mut cmd,
        "points.csv: line 1, column 1: expected the header X,Y,Z,u,v",
    );
    // Too few points.
    let few = dir.path().join("few.csv");
    let text = std::fs::read_to_string(fixture("calib/tsai-bailus/left.csv")).unwrap();
    // Three points of each plane, so the auto-detection sees a 3D target.
    let lines: Vec<&str> = text.lines().collect();
    let picked: Vec<&str> = [0, 1, 2, 3, 24, 25, 26].iter().map(|&i| lines[i]).collect();
    std::fs::write(&few, picked.join("\n")).unwrap();
    let mut cmd = vbhas();
    cmd.args([
        "calib", "tsai", "--sensor", "star-i", "--size", "576x576", "--points",
    ])
    .arg(&few)
    .arg("-o")
    .arg(&out);
    fails_with(&mut cmd, "needs at least 7 points, found 6");
    // A NaN.
    let nan = dir.path().join("nan.csv");
    std::fs::write(&nan, text.replacen("655", "NaN", 1)).unwrap();
    let mut cmd = vbhas();
    cmd.args([
        "calib", "tsai", "--sensor", "star-i", "--size", "576x576", "--points",
    ])
    .arg(&nan)
    .arg("-o")
    .arg(&out);
    fails_with(
        &mut cmd,
        "nan.csv: line 2, column 10: expected a finite number, found 'NaN'",
    );
    assert!(!out.exists(), "a failed run leaves no file");
}
