//! `vbhas recon` end to end (issue 7 items 3, 6, 8): the exact 2D of a real
//! clip through a known camera lifted back to 3D, stdin chaining, the
//! decision log, and bad input refused with exit 1 and no output.

#[allow(dead_code)] // Helpers other end-to-end tests use.
mod util;

use std::path::Path;
use util::{bone_length_spread_m, fixture, max_joint_gap_m, motion, scratch, vbhas};
use vbhas_eval::{eval_3d, Joints3d};
use vbhas_motion::camera::CameraDocument;
use vbhas_motion::{Points3d, Track2d};
use vbhas_recon::synth::scene;

/// Writes the exact track and the camera of 120 frames of 131_01 (30 fps,
/// camera 4 m in front) into `dir`; returns the truth world positions.
fn setup(dir: &Path) -> Vec<[glam::DVec3; 16]> {
    let m = motion("cmu-misc/131_01.bvh")
        .resample(30.0)
        .unwrap()
        .slice(0, 120)
        .unwrap();
    let sc = scene(&m, 4.0, 0.0, 50.0).unwrap();
    std::fs::write(dir.join("t.json"), sc.track.to_json().unwrap()).unwrap();
    let doc = CameraDocument::from_camera(&sc.view.camera, sc.view.image_size);
    std::fs::write(dir.join("cam.json"), doc.to_json().unwrap()).unwrap();
    sc.truth
}

/// MPJPE after root alignment (`vbhas_eval::eval_3d`), mm.
fn mpjpe_mm(truth: &[[glam::DVec3; 16]], p: &Points3d) -> f64 {
    let t = Joints3d {
        fps: p.fps,
        names: p.joints.clone(),
        parents: p.parents.clone(),
        frames: truth
            .iter()
            .map(|f| f.iter().map(|&x| Some(x)).collect())
            .collect(),
    };
    eval_3d(&t, &Joints3d::from_points3d(p), None)
        .unwrap()
        .mpjpe_mm
        .unwrap()
}

#[test]
fn recon_lifts_exact_2d_back_to_the_truth() {
    let dir = scratch();
    let d = dir.path();
    let truth = setup(d);
    let out = d.join("out.points3d.json");
    let log = d.join("log.json");
    // The exact track through the true camera and skeleton, to `-o`.
    let recon_to = |output: &Path| {
        let mut cmd = vbhas();
        cmd.arg("recon")
            .arg(d.join("t.json"))
            .arg("--camera")
            .arg(d.join("cam.json"))
            .arg("--skeleton")
            .arg(fixture("cmu-misc/131_01.bvh"))
            .arg("-o")
            .arg(output);
        cmd
    };
    recon_to(&out).arg("--log").arg(&log).assert().success();
    let p = Points3d::from_json(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(p.frames.len(), 120);
    let e = mpjpe_mm(&truth, &p);
    // 8.6 mm since this scene's camera is level as meant (2026-12-23);
    // issue 7's 5 mm waits in crates/recon/tests/accuracy.rs
    // (`exact_2d_131_01_reaches_the_target`, ignored).
    assert!(e < 10.0, "sequence solver, exact 2D: {e:.2} mm");
    // BVH out: the fitted skeleton's FK is the result.
    let bvh = d.join("out.bvh");
    recon_to(&bvh).assert().success();
    let m = vbhas_motion::read_bvh(&bvh, vbhas_motion::BvhReadOptions::default()).unwrap();
    assert_eq!(m.frames(), 120);
    // The rigid stage: the points are a pose of the skeleton, so its BVH
    // reproduces them (no alignment) and every bone keeps its length.
    let fk = Joints3d::from_motion(&m, None).unwrap();
    let written = Joints3d::from_points3d(&p);
    let gap = max_joint_gap_m(&written, &fk);
    assert!(gap < 1e-3, "BVH fit {:.3} mm", gap * 1e3);
    let spread = bone_length_spread_m(&written);
    assert!(spread <= 1e-6, "bone lengths vary by {spread:.2e} m");
    let log: serde_json::Value = serde_json::from_slice(&std::fs::read(&log).unwrap()).unwrap();
    assert_eq!(log["vbhas"], "recon_log");
    assert_eq!(log["solver"], "sequence");
    assert_eq!(log["key_frames"].as_array().unwrap().len(), 120);

    // The book's solver through stdin, as `vbhas track … | vbhas recon -`.
    let out = vbhas()
        .args([
            "recon", "-", "--solver", "book", "--points", "-", "--camera",
        ])
        .arg(d.join("cam.json"))
        .arg("--skeleton")
        .arg(fixture("cmu-misc/131_01.bvh"))
        .pipe_stdin(d.join("t.json"))
        .unwrap()
        .output()
        .unwrap();
    assert!(out.status.success());
    let p = Points3d::from_json(&out.stdout).unwrap();
    let book = mpjpe_mm(&truth, &p);
    eprintln!("book solver, exact 2D, 120 frames: {book:.1} mm");
    assert!(
        book.is_finite() && book > e,
        "book {book:.1} mm, sequence {e:.1} mm"
    );
}

#[test]
fn recon_without_a_skeleton_fits_the_proportions_into_the_bvh() {
    // No --skeleton: the default skeleton's proportions are fitted from
    // the clip (`fit_lengths`), and the BVH is written on the fitted ones,
    // so it reproduces the points with constant bones; `"fit_lengths":
    // false` keeps the default's.
    let dir = scratch();
    let d = dir.path();
    setup(d);
    let run = |params: Option<&Path>, tag: &str| {
        let (bvh, pts) = (d.join(format!("{tag}.bvh")), d.join(format!("{tag}.json")));
        let mut cmd = vbhas();
        cmd.arg("recon")
            .arg(d.join("t.json"))
            .arg("--camera")
            .arg(d.join("cam.json"))
            .arg("-o")
            .arg(&bvh)
            .arg("--points")
            .arg(&pts);
        if let Some(p) = params {
            cmd.arg("--params").arg(p);
        }
        cmd.assert().success();
        let m = vbhas_motion::read_bvh(&bvh, vbhas_motion::BvhReadOptions::default()).unwrap();
        let p = Points3d::from_json(&std::fs::read(&pts).unwrap()).unwrap();
        (m, p)
    };
    let (m, p) = run(None, "fit");
    let fk = Joints3d::from_motion(&m, None).unwrap();
    let written = Joints3d::from_points3d(&p);
    let gap = max_joint_gap_m(&written, &fk);
    assert!(gap < 1e-3, "BVH fit {:.3} mm", gap * 1e3);
    assert!(bone_length_spread_m(&written) <= 1e-6);
    let off = d.join("off.json");
    std::fs::write(&off, r#"{"fit_lengths": false}"#).unwrap();
    let (default, _) = run(Some(&off), "default");
    let offsets = |m: &vbhas_motion::Motion| -> Vec<glam::DVec3> {
        m.skeleton.joints.iter().map(|j| j.offset).collect()
    };
    assert_ne!(
        offsets(&m),
        offsets(&default),
        "the fitted skeleton is the default's"
    );
}

#[test]
fn recon_marks_lost_joints_unconfident() {
    let dir = scratch();
    let d = dir.path();
    setup(d);
    let mut t = Track2d::from_json(&std::fs::read(d.join("t.json")).unwrap()).unwrap();
    let wrist = t.joint_index("L_Wrist").unwrap();
    for f in &mut t.cameras[0].frames[20..30] {
        f.px[wrist] = None;
        f.reliability[wrist] = 0.0;
        f.state[wrist] = vbhas_motion::JointState::Lost;
    }
    std::fs::write(d.join("lost.json"), t.to_json().unwrap()).unwrap();
    for solver in ["book", "sequence"] {
        let out = vbhas()
            .arg("recon")
            .arg(d.join("lost.json"))
            .args(["--solver", solver, "--points", "-", "--camera"])
            .arg(d.join("cam.json"))
            .arg("--skeleton")
            .arg(fixture("cmu-misc/131_01.bvh"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let p = Points3d::from_json(&out.stdout).unwrap();
        let j = p.joints.iter().position(|n| n == "L_Wrist").unwrap();
        assert_eq!(p.frames[25].confidence[j], 0.0, "{solver}");
        assert_eq!(p.frames[10].confidence[j], 1.0, "{solver}");
        assert!(p.frames[25].positions[j].is_some());
    }
}

/// Runs recon with `args` after the track; expects exit 1, `want` in the
/// message, and no output file.
fn refused(d: &Path, track: &Path, args: &[&str], want: &str) {
    let out_path = d.join("never.json");
    let out = vbhas()
        .arg("recon")
        .arg(track)
        .args(args)
        .arg("-o")
        .arg(&out_path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    assert!(err.contains(want), "{args:?}: expected '{want}' in: {err}");
    assert!(!out_path.exists(), "a failed run leaves no file");
}

#[test]
fn recon_refuses_bad_input() {
    let dir = scratch();
    let d = dir.path();
    setup(d);
    let text = std::fs::read_to_string(d.join("t.json")).unwrap();
    let cam = d.join("cam.json");
    let cam = cam.to_str().unwrap();
    let write = |name: &str, body: String| {
        let p = d.join(name);
        std::fs::write(&p, body).unwrap();
        p
    };
    // Key pixels no triangle projects to (collinear in frame 0): the book
    // needs frame 0's pose (the sequence solver starts from another frame).
    let mut t = Track2d::from_json(text.as_bytes()).unwrap();
    let f0 = &mut t.cameras[0].frames[0];
    let (l, r) = (f0.px[7].unwrap(), f0.px[8].unwrap());
    f0.px[3] = Some([(l[0] + r[0]) / 2.0, (l[1] + r[1]) / 2.0]);
    let p = write("flat.json", t.to_json().unwrap());
    refused(
        d,
        &p,
        &["--camera", cam, "--solver", "book"],
        "frame 0: no key-triangle pose",
    );
    // A focal length that is no length is bad usage (exit 2).
    let out = vbhas()
        .arg("recon")
        .arg(d.join("t.json"))
        .arg("--focal=0")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--focal must be a positive"));
    // A joint missing from the track.
    let mut t = Track2d::from_json(text.as_bytes()).unwrap();
    t.joints[12] = "Elbow?".into();
    let p = write("missing.json", t.to_json().unwrap());
    refused(
        d,
        &p,
        &["--camera", cam],
        "lacks the vbhas16 joints L_Elbow",
    );
    // NaN is not JSON.
    let p = write(
        "nan.json",
        text.replacen("\"px\": [\n", "\"px\": [\n NaN,", 1),
    );
    refused(d, &p, &["--camera", cam], "nan.json");
    // Frames of another size than the camera's.
    let mut t = Track2d::from_json(text.as_bytes()).unwrap();
    t.cameras[0].image_size = Some([320, 240]);
    let p = write("size.json", t.to_json().unwrap());
    refused(
        d,
        &p,
        &["--camera", cam],
        "320x240 px but the camera's images are 640x480",
    );
    // Parameters the solvers cannot use (a zero spread would turn costs
    // into NaN), named with their file.
    let bad = write(
        "params.json",
        r#"{"lift_grid": 5, "lift_grid_sigma": 0}"#.into(),
    );
    refused(
        d,
        &d.join("t.json"),
        &["--camera", cam, "--params", bad.to_str().unwrap()],
        "params.json: lift_grid_sigma must be a positive number, not 0",
    );
    // An empty track.
    let mut t = Track2d::from_json(text.as_bytes()).unwrap();
    t.cameras[0].frames.clear();
    let p = write("empty.json", t.to_json().unwrap());
    refused(d, &p, &["--camera", cam], "no frames");
    // A skeleton that maps onto no vbhas16 naming.
    let skel = fixture("cmu-misc/sinusoidal.bvh");
    refused(
        d,
        &d.join("t.json"),
        &["--camera", cam, "--skeleton", skel.to_str().unwrap()],
        "L_Hip",
    );
    // A BVH path in a folder that does not exist: the points and the log,
    // written before it, must not be left behind either.
    let (points, log) = (d.join("p.points3d.json"), d.join("log.json"));
    let out = vbhas()
        .arg("recon")
        .arg(d.join("t.json"))
        .args(["--camera", cam, "--points"])
        .arg(&points)
        .arg("--log")
        .arg(&log)
        .arg("-o")
        .arg(d.join("no-such-folder/out.bvh"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no-such-folder/out.bvh"), "{err}");
    assert!(!points.exists() && !log.exists(), "nothing is left: {err}");
}
