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

// ---- calib pose: the key triangle (issue 4 item 5) -----------------------

/// The key triangle with sides 0.35 (shoulders), 0.25, 0.25 m in its object
/// frame (X left, Y up, centroid at the origin), computed by hand:
/// b = √(0.25² − 0.175²) is the chest's depth below the shoulder line.
fn key_triangle() -> [glam::DVec3; 3] {
    let b = (0.25f64 * 0.25 - 0.175 * 0.175).sqrt();
    [
        glam::DVec3::new(0.175, b / 3.0, 0.0),
        glam::DVec3::new(-0.175, b / 3.0, 0.0),
        glam::DVec3::new(0.0, -2.0 * b / 3.0, 0.0),
    ]
}

/// A camera 3.2 m away, the subject facing it and turned 20° and tilted 10°.
fn true_pose() -> (glam::DMat3, glam::DVec3) {
    let face = glam::DMat3::from_diagonal(glam::DVec3::new(1.0, -1.0, -1.0));
    let turn = glam::DMat3::from_rotation_y(20f64.to_radians())
        * glam::DMat3::from_rotation_x(-10f64.to_radians());
    (face * turn, glam::DVec3::new(0.1, -0.05, 3.2))
}

fn key_pixels(r: glam::DMat3, t: glam::DVec3) -> [[f64; 2]; 3] {
    key_triangle().map(|p| {
        let c = r * p + t;
        [800.0 * c.x / c.z + 319.5, 800.0 * c.y / c.z + 239.5]
    })
}

#[test]
fn calib_pose_recovers_a_synthetic_key_triangle_exactly() {
    let dir = scratch();
    let out = dir.path().join("pose.json");
    let (r, t) = true_pose();
    let px = key_pixels(r, t);
    let arg = px
        .iter()
        .flatten()
        .map(|v| format!("{v:.17}"))
        .collect::<Vec<_>>()
        .join(",");
    let run = vbhas()
        .args([
            "calib",
            "pose",
            "--sides",
            "0.35,0.25,0.25",
            "--focal",
            "800",
        ])
        .args(["--size", "640x480", "--json", "-o"])
        .arg(&out)
        .arg(format!("--pixels={arg}"))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(&stdout_of(&run)).unwrap();
    assert_eq!(report["facing"], true);
    let sols = report["solutions"].as_array().unwrap();
    assert!((1..=4).contains(&sols.len()), "{}", sols.len());
    // The true pose is one of the solutions, to 1e-9 relative.
    let hit = sols.iter().any(|s| {
        let rr: Vec<f64> = s["R"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|row| {
                row.as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect();
        let tt: Vec<f64> = s["t"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let r_ok = (0..3).all(|i| (0..3).all(|j| (rr[3 * i + j] - r.row(i)[j]).abs() < 1e-9));
        let t_ok = (glam::DVec3::new(tt[0], tt[1], tt[2]) - t).length() < 1e-9 * t.length();
        r_ok && t_ok
    });
    assert!(hit, "{report:#}");
    for s in sols {
        assert!(s["residual_px"].as_f64().unwrap() < 1e-6);
    }
    // The written camera is solution 0 and reprojects the three pixels.
    let doc = CameraDocument::from_json(&std::fs::read(&out).unwrap()).unwrap();
    // (The document's R goes through the camera's rotation vector, so it
    // matches to rounding, not bit for bit.)
    for (i, row) in doc.r.iter().enumerate() {
        for (j, got) in row.iter().enumerate() {
            let want = sols[0]["R"][i][j].as_f64().unwrap();
            assert!((got - want).abs() < 1e-12, "R[{i}][{j}]");
        }
    }
    assert!(doc.rms_px.unwrap() < 1e-6);
    assert_eq!(doc.k[0][2], 319.5);
}

#[test]
fn calib_pose_reads_a_track_frame_and_refuses_bad_ones() {
    use predicates::prelude::*;
    use vbhas_motion::{CameraTrack, JointState, Track2d, Track2dFrame};
    let dir = scratch();
    let (r, t) = true_pose();
    let px = key_pixels(r, t);
    let frame = |p: [[f64; 2]; 3]| Track2dFrame {
        px: vec![Some([320.0, 300.0]), Some(p[0]), Some(p[1]), Some(p[2])],
        reliability: vec![1.0; 4],
        state: vec![JointState::Ok; 4],
    };
    let mut track = Track2d {
        fps: 30.0,
        first_frame: 10,
        joints: ["Root", "L_Shoulder", "R_Shoulder", "Chest"]
            .map(String::from)
            .to_vec(),
        cameras: vec![CameraTrack {
            name: "cam0".into(),
            image_size: Some([640, 480]),
            frames: vec![frame([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]), frame(px)],
        }],
    };
    let path = dir.path().join("t.track2d.json");
    std::fs::write(&path, track.to_json().unwrap()).unwrap();
    let out = dir.path().join("pose.json");
    let pose = |frame: &str, out: &Path| {
        let mut cmd = vbhas();
        cmd.args([
            "calib",
            "pose",
            "--sides",
            "0.35,0.25,0.25",
            "--focal",
            "800",
        ])
        .args(["--frame", frame, "-o"])
        .arg(out)
        .arg(&path);
        cmd
    };
    // Frame 11 holds the key triangle; the principal point comes from the
    // track's image size.
    pose("11", &out).assert().success();
    let doc = CameraDocument::from_json(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(doc.image_size, Some([640, 480]));
    assert!(doc.rms_px.unwrap() < 1e-6);
    // Frame 10's pixels are collinear: exit 1, a clear message, no file.
    let bad = dir.path().join("bad.json");
    pose("10", &bad).assert().code(1).stderr(
        predicates::str::contains("degenerate input").and(predicates::str::contains("collinear")),
    );
    assert!(!bad.exists());
    pose("12", &bad)
        .assert()
        .code(1)
        .stderr(predicates::str::contains(
            "frame 12 is outside its frames 10:12",
        ));
    // A lost key joint, and a track without one.
    track.cameras[0].frames[1].px[3] = None;
    track.cameras[0].frames[1].state[3] = JointState::Lost;
    track.cameras[0].frames[1].reliability[3] = 0.0;
    std::fs::write(&path, track.to_json().unwrap()).unwrap();
    pose("11", &bad)
        .assert()
        .code(1)
        .stderr(predicates::str::contains(
            "frame 11, camera 'cam0': Chest is lost",
        ));
    track.joints[3] = "Spine".into();
    std::fs::write(&path, track.to_json().unwrap()).unwrap();
    pose("11", &bad)
        .assert()
        .code(1)
        .stderr(predicates::str::contains("no key joint Chest"));
    assert!(!bad.exists());
}
