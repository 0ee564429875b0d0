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
        // How well 26 points determine f: a standard error, not a guess.
        let (f, sd_f) = (
            report["f_mm"].as_f64().unwrap(),
            report["std_errors"]["f_mm"].as_f64().unwrap(),
        );
        eprintln!(
            "{side}: f {f:.4} ± {sd_f:.4} mm, std_errors {}",
            report["std_errors"]
        );
        assert!(sd_f > 0.0 && sd_f < 0.05 * f, "{side}: σ_f {sd_f} of f {f}");
        assert!(stderr.contains("standard errors: f "), "{stderr}");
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

/// Two Bouguet-like cameras, the right 100 mm to the side and turned 3°,
/// and 8 views of a 9×6 board of 30 mm squares: planar_views documents
/// (mm) and camera documents with identity poses.
fn stereo_fixture(dir: &Path) -> [PathBuf; 4] {
    use vbhas_calib::{Camera, Distortion, Intrinsics, Pose};
    let cam = |fx: f64, cx: f64, k1: f64| Camera {
        intrinsics: Intrinsics {
            fx,
            fy: fx,
            cx,
            cy: 240.0,
            skew: 0.0,
        },
        distortion: Distortion {
            k1,
            ..Distortion::NONE
        },
        pose: Pose::identity(),
    };
    let (left, right) = (cam(533.0, 341.6, -0.2), cam(537.0, 326.5, -0.25));
    let rel = Pose {
        rvec: [0.01, -0.05, 0.004].into(),
        t: [-99.8, 1.1, 0.5].into(),
    };
    let model: Vec<[f64; 2]> = (0..6)
        .flat_map(|j| (0..9).map(move |i| [30.0 * i as f64 - 120.0, 30.0 * j as f64 - 75.0]))
        .collect();
    let (mut vl, mut vr) = (Vec::new(), Vec::new());
    for v in 0..8 {
        let a = v as f64;
        let board = Pose {
            rvec: [
                0.4 * (0.9 * a).sin(),
                0.35 * (1.3 * a + 0.5).cos(),
                0.2 * a.sin(),
            ]
            .into(),
            t: [50.0 + 25.0 * (1.1 * a).sin(), 15.0 * (0.8 * a).cos(), 600.0].into(),
        };
        let r_right = rel.rotation() * board.rotation();
        let right_pose = Pose::from_rotation(&r_right, rel.rotation() * board.t + rel.t);
        let see = |c: &Camera, pose: Pose| -> Vec<[f64; 2]> {
            let c = Camera { pose, ..*c };
            model
                .iter()
                .map(|p| c.project(&[p[0], p[1], 0.0].into()).unwrap())
                .collect()
        };
        vl.push(see(&left, board));
        vr.push(see(&right, right_pose));
    }
    let paths = ["left.json", "right.json", "lv.json", "rv.json"].map(|n| dir.join(n));
    for (path, cam) in paths[..2].iter().zip([left, right]) {
        let doc = CameraDocument::from_camera(&cam, Some([640, 480]));
        std::fs::write(path, doc.to_json().unwrap()).unwrap();
    }
    for (path, views) in paths[2..].iter().zip([vl, vr]) {
        let doc = PlanarViews {
            model: model.clone(),
            views,
        };
        std::fs::write(path, doc.to_json().unwrap()).unwrap();
    }
    paths
}

/// `vbhas calib stereo --unit mm` on the camera documents and planar views
/// `[left, right, points-left, points-right]`, the rig to `out`.
fn stereo_cmd([l, r, lv, rv]: [&Path; 4], out: &Path) -> assert_cmd::Command {
    let mut cmd = vbhas();
    cmd.args(["calib", "stereo", "--unit", "mm", "--left"])
        .arg(l)
        .arg("--right")
        .arg(r)
        .arg("--points-left")
        .arg(lv)
        .arg("--points-right")
        .arg(rv)
        .arg("-o")
        .arg(out);
    cmd
}

#[test]
fn calib_stereo_writes_the_rig_of_a_synthetic_pair() {
    let dir = scratch();
    let [l, r, lv, rv] = stereo_fixture(dir.path());
    let out = dir.path().join("rig.json");
    let run = stereo_cmd([&l, &r, &lv, &rv], &out)
        .arg("--json")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(stderr.contains("stereo: 8 view pairs"), "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout_of(&run)).unwrap();
    assert_eq!(report["refined"], true);
    assert!(report["rms_px"].as_f64().unwrap() < 1e-6, "{report}");
    let t: Vec<f64> = report["t"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (got, want) in t.iter().zip([-99.8, 1.1, 0.5]) {
        assert!((got - want).abs() < 1e-6, "t {t:?} mm");
    }
    assert!((report["baseline_m"].as_f64().unwrap() - 0.0998073).abs() < 1e-6);
    let rig = vbhas_calib::RigDocument::from_json(&std::fs::read(&out).unwrap()).unwrap();
    let cams = rig.cameras().unwrap();
    assert_eq!((cams[0].0, cams[1].0), ("left", "right"));
    assert_eq!(cams[0].1.pose.t.norm(), 0.0);
    assert!(
        (cams[1].1.pose.t.x + 0.0998).abs() < 1e-9,
        "{:?}",
        cams[1].1.pose.t
    );
    assert!((cams[1].1.pose.rvec.y + 0.05).abs() < 1e-9);
}

#[test]
fn calib_stereo_refines_both_cameras_intrinsics_into_the_rig() {
    let dir = scratch();
    let [l, r, lv, rv] = stereo_fixture(dir.path());
    // Camera documents off the truth: fx +1 %, cx +3 px, cy −2 px, k1 ×0.9.
    let mut truth = Vec::new();
    for path in [&l, &r] {
        let mut doc = CameraDocument::from_json(&std::fs::read(path).unwrap()).unwrap();
        truth.push(doc.clone());
        doc.k[0][0] *= 1.01;
        doc.k[0][2] += 3.0;
        doc.k[1][2] -= 2.0;
        doc.dist[0] *= 0.9;
        std::fs::write(path, doc.to_json().unwrap()).unwrap();
    }
    let out = dir.path().join("rig.json");
    let run = |extra: &[&str]| {
        let run = stereo_cmd([&l, &r, &lv, &rv], &out)
            .arg("--json")
            .args(extra)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
        assert!(run.status.success(), "{stderr}");
        let report: serde_json::Value = serde_json::from_str(&stdout_of(&run)).unwrap();
        let rig = vbhas_calib::RigDocument::from_json(&std::fs::read(&out).unwrap()).unwrap();
        (report, rig, stderr)
    };
    // The default refines the intrinsics: the rig and the report carry the truth.
    let (report, rig, stderr) = run(&[]);
    assert!(stderr.contains("intrinsics refined"), "{stderr}");
    assert_eq!(report["intrinsics_refined"], true);
    assert!(report["rms_px"].as_f64().unwrap() < 1e-6, "{report}");
    for (c, want) in truth.iter().enumerate() {
        let got = &rig.cameras[c].camera;
        for (g, w) in got.k.iter().flatten().zip(want.k.iter().flatten()) {
            assert!(
                (g - w).abs() < 1e-6,
                "camera {c}: K {:?} vs {:?}",
                got.k,
                want.k
            );
        }
        for (g, w) in got.dist.iter().zip(&want.dist) {
            assert!((g - w).abs() < 1e-9, "camera {c}: dist {:?}", got.dist);
        }
        let cam = &report["cameras"][c];
        assert_eq!(cam["name"], ["left", "right"][c]);
        let k = |key: &str| cam[key][0].as_f64().unwrap();
        assert!((k("k") - want.k[0][0]).abs() < 1e-6, "{cam}");
        assert!((k("initial_k") - 1.01 * want.k[0][0]).abs() < 1e-9, "{cam}");
        assert!(
            (k("initial_dist") - 0.9 * want.dist[0]).abs() < 1e-12,
            "{cam}"
        );
        // Noise-free: the reported standard deviations vanish.
        let sd = k("k_std");
        assert!((0.0..1e-6).contains(&sd), "{cam}");
    }
    assert_eq!(report["om_std"].as_array().unwrap().len(), 3);
    // --fix-intrinsics keeps the documents' values, and the fit shows it.
    let (report, rig, stderr) = run(&["--fix-intrinsics"]);
    assert!(stderr.contains("intrinsics fixed"), "{stderr}");
    assert_eq!(report["intrinsics_refined"], false);
    assert!(report["rms_px"].as_f64().unwrap() > 0.1, "{report}");
    let got = &rig.cameras[0].camera;
    assert_eq!(got.k[0][0], 1.01 * truth[0].k[0][0]);
    assert_eq!(got.dist[0], 0.9 * truth[0].dist[0]);
    assert_eq!(
        report["cameras"][1]["k_std"],
        serde_json::json!([0.0, 0.0, 0.0, 0.0, 0.0])
    );
    assert!(report["om_std"][0].as_f64().unwrap() > 0.0, "{report}");
}

/// Bouguet's 14 per-view poses of each camera, as camera documents whose
/// `views` hold them (t in metres; K from his summary, no distortion).
fn bouguet_camera(side: &str, dir: &Path) -> PathBuf {
    let text =
        std::fs::read_to_string(fixture(&format!("calib/bouguet/{side}_summary.txt"))).unwrap();
    let nums = |s: &str| -> Vec<f64> {
        s.split(|c: char| c.is_whitespace() || c == '[' || c == ']')
            .filter_map(|t| t.parse().ok())
            .collect()
    };
    let (head, body) = text.split_once("extrinsics:").unwrap();
    let k = nums(head.split("intrinsics:").nth(1).unwrap());
    let views: Vec<vbhas_calib::ViewReport> = body
        .split("i=")
        .skip(1)
        .map(|b| {
            let n = nums(b);
            let m = &n[1..];
            vbhas_calib::ViewReport {
                rms_px: 0.0,
                points: 54,
                r: [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[4 * i + j])),
                t: [m[3] / 1000.0, m[7] / 1000.0, m[11] / 1000.0],
            }
        })
        .collect();
    let json = serde_json::json!({
        "vbhas": "camera", "version": 1, "image_size": [640, 480],
        "k": [[k[0], k[1], k[2]], [k[3], k[4], k[5]], [k[6], k[7], k[8]]],
        "dist": [0.0, 0.0, 0.0, 0.0, 0.0],
        "R": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "t": [0.0, 0.0, 0.0],
        "views": views,
    });
    let path = dir.join(format!("{side}.json"));
    std::fs::write(&path, serde_json::to_string(&json).unwrap()).unwrap();
    path
}

#[test]
fn calib_stereo_from_bouguet_views_reproduces_his_initial_estimate() {
    let dir = scratch();
    let (l, r) = (
        bouguet_camera("left", dir.path()),
        bouguet_camera("right", dir.path()),
    );
    let out = dir.path().join("rig.json");
    let run = vbhas()
        .args(["calib", "stereo", "--json", "--left"])
        .arg(&l)
        .arg("--right")
        .arg(&r)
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
    assert_eq!(report["refined"], false);
    assert_eq!(report["views"], 14);
    assert!(report["rms_px"].is_null(), "{report}");
    assert!(report["om_std"].is_null() && report["cameras"][0]["k_std"].is_null());
    let t_mm: Vec<f64> = report["t_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap() * 1000.0)
        .collect();
    for (got, want) in t_mm.iter().zip([-99.84929, 0.82221, 0.43647]) {
        assert!((got - want).abs() < 0.01, "T {t_mm:?} mm");
    }
}

#[test]
fn calib_stereo_refuses_bad_input() {
    let dir = scratch();
    let [l, r, lv, rv] = stereo_fixture(dir.path());
    let out = dir.path().join("rig.json");
    let cmd = |lv: &Path, rv: &Path| stereo_cmd([&l, &r, lv, rv], &out);
    // Different numbers of views.
    let mut doc = PlanarViews::from_json(&std::fs::read(&rv).unwrap()).unwrap();
    doc.views.pop();
    let fewer = dir.path().join("fewer.json");
    std::fs::write(&fewer, doc.to_json().unwrap()).unwrap();
    fails_with(&mut cmd(&lv, &fewer), "has 8 views but");
    // A view with a point missing.
    let mut doc = PlanarViews::from_json(&std::fs::read(&rv).unwrap()).unwrap();
    doc.views[2].pop();
    let short = dir.path().join("short.json");
    std::fs::write(&short, doc.to_json().unwrap()).unwrap();
    fails_with(
        &mut cmd(&lv, &short),
        "view 2: 53 image points, but the model has 54",
    );
    // An edge-on view.
    let mut doc = PlanarViews::from_json(&std::fs::read(&lv).unwrap()).unwrap();
    doc.views[1] = (0..54).map(|i| [100.0 + i as f64, 200.0]).collect();
    let edge = dir.path().join("edge.json");
    std::fs::write(&edge, doc.to_json().unwrap()).unwrap();
    fails_with(
        &mut cmd(&edge, &rv),
        "view 1: the left image points are collinear",
    );
    // Poses-only mode without per-view poses is bad usage, and so is
    // --fix-intrinsics without the points of a joint refinement.
    for (extra, says) in [
        (None, "per-view poses"),
        (Some("--fix-intrinsics"), "--points-left"),
    ] {
        let run = vbhas()
            .args(["calib", "stereo", "--left"])
            .arg(&l)
            .arg("--right")
            .arg(&r)
            .args(extra)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(says), "{stderr}");
        assert!(!out.exists(), "a failed run leaves no file");
    }
}

#[test]
fn calib_tsai_on_a_synthetic_star_i_target() {
    use vbhas_calib::{Pose, TsaiCamera, TsaiSensor};
    // Willson's camera with its pose as a rotation vector: 300 points on
    // three planes, written in metres to exercise --unit.
    let cam = TsaiCamera {
        sensor: TsaiSensor::STAR_I,
        f: 70.0,
        kappa1: -6e-4,
        sx: 1.0,
        cx: 292.0,
        cy: 296.0,
        pose: Pose {
            rvec: [0.52, 0.02, 0.03].into(),
            t: [-100.0, -85.0, 2000.0].into(),
        },
    };
    let mut csv = String::from("X,Y,Z,u,v\n");
    for z in [0.0, 150.0, 300.0] {
        for j in 0..10 {
            for i in 0..10 {
                let x = [10.0 + 20.0 * i as f64, 10.0 + 20.0 * j as f64, z];
                let [u, v] = cam.project(&x.into()).unwrap().unwrap();
                csv.push_str(&format!(
                    "{},{},{},{u},{v}\n",
                    x[0] / 1000.0,
                    x[1] / 1000.0,
                    x[2] / 1000.0
                ));
            }
        }
    }
    let dir = scratch();
    let points = dir.path().join("ncc.csv");
    std::fs::write(&points, csv).unwrap();
    let out = dir.path().join("camera.json");
    let run = vbhas()
        .args([
            "calib", "tsai", "--sensor", "star-i", "--size", "576x576", "--unit", "m",
        ])
        .args(["--objective", "pixel", "--json", "--points"])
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
    assert_eq!(report["coplanar"], false);
    assert_eq!(
        report["stages"].as_array().unwrap().len(),
        5,
        "pixel adds a stage"
    );
    for (key, want) in [
        ("f_mm", 70.0),
        ("kappa1", -6e-4),
        ("cx", 292.0),
        ("cy", 296.0),
    ] {
        let got = report[key].as_f64().unwrap();
        assert!(((got - want) / want).abs() < 1e-6, "{key} {got}");
    }
    assert!(report["rms_px"].as_f64().unwrap() < 1e-6, "{report}");
    // The camera document: t in metres, fy = f/d_y.
    let doc = CameraDocument::from_json(&std::fs::read(&out).unwrap()).unwrap();
    let c = doc.camera().unwrap();
    assert!((c.pose.t.z - 2.0).abs() < 1e-9, "{:?}", c.pose.t);
    assert!((c.intrinsics.fy - 70.0 / 0.023).abs() < 1e-6);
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
        .stderr(predicates::str::contains("no joint Chest"));
    assert!(!bad.exists());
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

/// A track2d of one frame: the body calibration's six joints (and Head)
/// seen by `camera` from the built-in trunk model scaled to `height`.
fn body_track(camera: &vbhas_calib::Camera, height: f64, joints: &[&str]) -> vbhas_motion::Track2d {
    let scale = height / 1.75;
    let mut px = Vec::new();
    for j in joints {
        let p = match vbhas_calib::BODY_CALIB_JOINTS.iter().position(|b| b == j) {
            Some(i) => vbhas_calib::BODY_CALIB_MODEL_M[i],
            None => [0.0, 0.25],
        };
        let x = nalgebra::Vector3::new(p[0] * scale, p[1] * scale, 0.0);
        px.push(Some(camera.project(&x).unwrap()));
    }
    let n = joints.len();
    vbhas_motion::Track2d {
        fps: 30.0,
        first_frame: 0,
        joints: joints.iter().map(|j| j.to_string()).collect(),
        cameras: vec![vbhas_motion::CameraTrack {
            name: "cam0".into(),
            image_size: Some([640, 480]),
            frames: vec![vbhas_motion::Track2dFrame {
                px,
                reliability: vec![1.0; n],
                state: vec![vbhas_motion::JointState::Ok; n],
            }],
        }],
    }
}

#[test]
fn calib_body_recovers_the_camera_of_a_standing_subject() {
    // f 800 px, 4.2 m in front of the subject, turned 15° about the
    // vertical: exact pixels determine f, so the prior is not used.
    let facing = nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    let turn = nalgebra::Rotation3::from_euler_angles(0.05, 0.26, 0.0).into_inner();
    let truth = vbhas_calib::Camera {
        intrinsics: vbhas_calib::Intrinsics {
            fx: 800.0,
            fy: 800.0,
            cx: 319.5,
            cy: 239.5,
            skew: 0.0,
        },
        distortion: vbhas_calib::Distortion::NONE,
        pose: vbhas_calib::Pose::from_rotation(
            &(turn * facing),
            nalgebra::Vector3::new(0.1, 0.3, 4.2),
        ),
    };
    let dir = scratch();
    let track = dir.path().join("first.track2d.json");
    let mut joints = vbhas_calib::BODY_CALIB_JOINTS.to_vec();
    joints.push("Head");
    std::fs::write(&track, body_track(&truth, 1.82, &joints).to_json().unwrap()).unwrap();
    let out = dir.path().join("camera.json");
    let run = vbhas()
        .args(["calib", "body", "--height", "1.82", "--json", "-o"])
        .arg(&out)
        .arg(&track)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(&stdout_of(&run)).unwrap();
    assert_eq!(report["f_from_prior"], false, "{report}");
    assert!(report["rms_px"].as_f64().unwrap() < 1e-6, "{report}");
    let cam = CameraDocument::from_json(&std::fs::read(&out).unwrap())
        .unwrap()
        .camera()
        .unwrap();
    assert!((cam.intrinsics.fx / 800.0 - 1.0).abs() < 1e-6, "{cam:?}");
    assert!((cam.pose.t - truth.pose.t).norm() < 1e-6 * 4.2, "{cam:?}");
    let d = cam.pose.rotation().transpose() * truth.pose.rotation();
    assert!(((d.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos() < 1e-7);

    // A track without R_Hip names it; no camera is written.
    let short = dir.path().join("short.track2d.json");
    std::fs::write(
        &short,
        body_track(&truth, 1.82, &joints[..5]).to_json().unwrap(),
    )
    .unwrap();
    let out2 = dir.path().join("none.json");
    fails_with(
        vbhas().args(["calib", "body", "-o"]).arg(&out2).arg(&short),
        "no joint R_Hip",
    );
    assert!(!out2.exists());
    // Pixels all on one line are degenerate.
    fails_with(
        vbhas().args([
            "calib",
            "body",
            "--size",
            "640x480",
            "--pixels",
            "100,200,120,200,140,200,160,200,180,200,200,200",
        ]),
        "collinear",
    );
}

/// Camera-frame positions of the key joints (L_Shoulder, R_Shoulder,
/// Chest) for one `calib pose` solution of its `--json` report.
fn key_points_in_camera(
    report: &serde_json::Value,
    solution: usize,
) -> [nalgebra::Vector3<f64>; 3] {
    let s = &report["solutions"][solution];
    let num = |v: &serde_json::Value| v.as_f64().unwrap();
    let r = nalgebra::Matrix3::from_fn(|i, j| num(&s["R"][i][j]));
    let t = nalgebra::Vector3::from_fn(|i, _| num(&s["t"][i]));
    std::array::from_fn(|k| {
        let p = &report["triangle_m"][k];
        r * nalgebra::Vector3::new(num(&p[0]), num(&p[1]), num(&p[2])) + t
    })
}

/// A frame of the triangle's three points: x from right to left shoulder,
/// z the triangle's normal.
fn triangle_frame(p: &[nalgebra::Vector3<f64>; 3]) -> nalgebra::Matrix3<f64> {
    let x = (p[0] - p[1]).normalize();
    let z = x.cross(&(p[2] - p[1])).normalize();
    nalgebra::Matrix3::from_columns(&[x, z.cross(&x), z])
}

#[test]
fn calib_pose_on_rendered_frames_recovers_the_camera() {
    // Issue 4 item 5: render 131_01 through a known camera, take the key
    // joints' pixels from the render's truth and the triangle's sides from
    // its world points; the written pose (the one closest to upright) puts
    // the triangle where the truth camera sees it, within 1° and 2 % of the
    // distance (exact pixels: to rounding).
    let dir = scratch();
    let bvh = fixture("cmu-misc/131_01.bvh");
    let (frames, _) =
        util::render_following(dir.path(), &bvh, "0.8,1.4,3.8", "0,1.0,0", &["--fps", "1"]);
    let truth_cam = CameraDocument::from_json(&std::fs::read(frames.join("camera.json")).unwrap())
        .unwrap()
        .camera()
        .unwrap();
    let points = vbhas_motion::Points3d::from_json(
        &std::fs::read(frames.join("truth.points3d.json")).unwrap(),
    )
    .unwrap();
    let track = frames.join("truth.track2d.json");
    let idx = |name: &str| points.joints.iter().position(|j| j == name).unwrap();
    let first = vbhas_motion::Track2d::from_json(&std::fs::read(&track).unwrap())
        .unwrap()
        .first_frame;
    let mut written_is_true = 0;
    for k in 0..points.frames.len() {
        let world = ["L_Shoulder", "R_Shoulder", "Chest"]
            .map(|j| points.position(k, idx(j)).unwrap())
            .map(|p| nalgebra::Vector3::new(p.x, p.y, p.z));
        let sides = format!(
            "{},{},{}",
            (world[0] - world[1]).norm(),
            (world[2] - world[0]).norm(),
            (world[2] - world[1]).norm()
        );
        let out = dir.path().join(format!("pose{k}.json"));
        let run = vbhas()
            .args(["calib", "pose", "--frame"])
            .arg((first + k).to_string())
            .args(["--sides", &sides, "--intrinsics"])
            .arg(frames.join("camera.json"))
            .arg("--json")
            .arg("-o")
            .arg(&out)
            .arg(&track)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let report: serde_json::Value = serde_json::from_str(&stdout_of(&run)).unwrap();
        let truth = world.map(|w| truth_cam.pose.transform(&w));
        let distance = ((truth[0] + truth[1] + truth[2]) / 3.0).norm();
        // The solution that matches the truth (reconstruction picks it by
        // continuity); every solution reprojects the three pixels exactly.
        let n = report["solutions"].as_array().unwrap().len();
        let (best, err, angle) = (0..n)
            .map(|i| {
                let got = key_points_in_camera(&report, i);
                let err = (0..3)
                    .map(|j| (got[j] - truth[j]).norm())
                    .fold(0.0, f64::max);
                let d = triangle_frame(&got).transpose() * triangle_frame(&truth);
                let angle = ((d.trace() - 1.0) / 2.0)
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees();
                (i, err, angle)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        println!(
            "frame {}: {n} solutions, #{best} matches: key triangle {err:.2e} m, {angle:.2e}° \
             off at {distance:.2} m",
            first + k
        );
        assert!(
            err < 0.02 * distance && angle < 1.0,
            "frame {k}: {err} m, {angle}°"
        );
        written_is_true += usize::from(best == 0);
    }
    println!(
        "the written solution (closest to upright) is the true one in {written_is_true} of {}",
        points.frames.len()
    );
}
