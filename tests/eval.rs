//! End-to-end tests of `vbhas eval` (issue 3 items 3 and 6): truths made
//! from real fixture motions (walk01's vbhas16 joints projected through a
//! camera, as the renderer's truth will be), the exact numbers of known
//! perturbations, the JSON field names scripts gate on, and how mismatched
//! documents fail.

// Each test binary uses its own part of the shared helpers.
#[allow(dead_code)]
mod util;

use glam::{DMat3, DVec3};
use predicates::prelude::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use util::{eval_json, fixture, motion, scratch, vbhas};
use vbhas_eval::{track2d_from_points3d, Joints3d};
use vbhas_motion::camera::CameraDocument;
use vbhas_motion::{bvh_bytes, Points3d, Points3dFrame, Track2d};

const WALK: &str = "fk-oracle/walk01.bvh";

/// A camera at `eye` looking at `target` (world Y up, OpenCV axes), 640×480.
fn look_at(eye: DVec3, target: DVec3, f: f64) -> CameraDocument {
    let z = (target - eye).normalize();
    let x = z.cross(DVec3::Y).normalize();
    let y = z.cross(x);
    let r = DMat3::from_cols(x, y, z).transpose();
    let t = -(r * eye);
    CameraDocument {
        image_size: Some([640, 480]),
        k: [[f, 0.0, 320.0], [0.0, f, 240.0], [0.0, 0.0, 1.0]],
        dist: [0.0; 5],
        r: [
            r.row(0).to_array(),
            r.row(1).to_array(),
            r.row(2).to_array(),
        ],
        t: t.to_array(),
        rms_px: None,
        views: Vec::new(),
    }
}

struct Scene {
    points: Points3d,
    track: Track2d,
    camera: CameraDocument,
    points_path: PathBuf,
    track_path: PathBuf,
    camera_path: PathBuf,
}

/// walk01's vbhas16 joints, seen from 10 m in front of its path.
fn scene(dir: &Path) -> Scene {
    let j = Joints3d::from_motion(&motion(WALK), None).unwrap();
    let mut points = Points3d::new(j.fps, j.names.clone(), j.parents.clone());
    points.frames = j
        .frames
        .iter()
        .map(|f| Points3dFrame {
            positions: f.clone(),
            confidence: vec![1.0; f.len()],
        })
        .collect();
    let camera = look_at(
        DVec3::new(0.1, 1.2, 10.0),
        DVec3::new(0.1, 1.0, 2.75),
        800.0,
    );
    let track = track2d_from_points3d(
        &points,
        "cam0",
        &camera.camera().unwrap(),
        camera.image_size,
    );
    let s = Scene {
        points_path: dir.join("truth.points3d.json"),
        track_path: dir.join("truth.track2d.json"),
        camera_path: dir.join("cam0.json"),
        points,
        track,
        camera,
    };
    std::fs::write(&s.points_path, s.points.to_json().unwrap()).unwrap();
    std::fs::write(&s.track_path, s.track.to_json().unwrap()).unwrap();
    std::fs::write(&s.camera_path, s.camera.to_json().unwrap()).unwrap();
    s
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

#[test]
fn eval_2d_of_a_truth_against_itself_is_zero() {
    let dir = scratch();
    let s = scene(dir.path());
    let v = eval_json(&[&s.track_path], &s.track_path, &[]);
    assert_eq!(v["eval"], "2d");
    for key in ["mean_px", "median_px", "swaps", "lost_frames"] {
        assert_eq!(f(&v, key), 0.0, "{key}");
    }
    assert_eq!((f(&v, "pck5"), f(&v, "pck10")), (1.0, 1.0));
    assert_eq!(v["joints"].as_array().unwrap().len(), 16);
    assert_eq!(v["frames"], serde_json::json!([0, 101]));
}

#[test]
fn eval_2d_of_ten_pixels_on_the_head() {
    let dir = scratch();
    let s = scene(dir.path());
    let head = s.track.joint_index("Head").unwrap();
    let mut r = s.track.clone();
    for fr in &mut r.cameras[0].frames {
        let p = fr.px[head].as_mut().unwrap();
        // In [256, 512) adding 10 is exact, so every head error is exactly 10.
        assert!((256.0..500.0).contains(&p[0]));
        p[0] += 10.0;
    }
    let path = dir.path().join("result.track2d.json");
    std::fs::write(&path, r.to_json().unwrap()).unwrap();
    let v = eval_json(&[&s.track_path], &path, &[]);
    assert_eq!(f(&v, "mean_px"), 10.0 / 16.0);
    assert_eq!(f(&v, "median_px"), 0.0);
    assert_eq!(f(&v, "pck5"), 15.0 / 16.0);
    assert_eq!(f(&v, "pck10"), 1.0);
    assert_eq!(f(&v, "swaps"), 0.0);
    let joint = &v["joints"][head];
    assert_eq!(
        (joint["name"].as_str(), f(joint, "mean_px")),
        (Some("Head"), 10.0)
    );
    // The table names the same numbers.
    vbhas()
        .arg("eval")
        .arg("--truth")
        .arg(&s.track_path)
        .arg(&path)
        .args(["--frames", "20:30"])
        .assert()
        .success()
        .stdout(predicate::str::contains("frames 20:30"))
        .stdout(
            predicate::str::is_match(r"all +160 +0 +0\.625 +0\.000 +10\.000 +0\.9375 +1\.0000 +0")
                .unwrap(),
        );
}

#[test]
fn eval_3d_of_fifty_mm_on_a_wrist() {
    let dir = scratch();
    let s = scene(dir.path());
    let w = s.points.joints.iter().position(|n| n == "L_Wrist").unwrap();
    let mut r = s.points.clone();
    for fr in &mut r.frames {
        fr.positions[w] = fr.positions[w].map(|p| p + DVec3::new(0.0, -0.05, 0.0));
    }
    let path = dir.path().join("result.points3d.json");
    std::fs::write(&path, r.to_json().unwrap()).unwrap();
    let v = eval_json(&[&s.points_path], &path, &[]);
    assert_eq!(v["eval"], "3d");
    assert!(
        (f(&v, "mpjpe_mm") - 50.0 / 16.0).abs() < 1e-9,
        "{}",
        v["mpjpe_mm"]
    );
    // Procrustes spreads the one joint's error over all 16 (it minimises
    // squares, not the mean distance), so PA-MPJPE is positive and below
    // the 50 mm of the moved joint.
    let pa = f(&v, "pa_mpjpe_mm");
    assert!(pa > 0.0 && pa < 50.0, "{pa}");
    assert!(v["bone_cv"].as_f64().is_some());
    // The truth against itself, and the BVH it came from against it: zero.
    let v = eval_json(&[&s.points_path], &s.points_path, &[]);
    assert_eq!(f(&v, "mpjpe_mm"), 0.0);
    let v = eval_json(&[&fixture(WALK)], &s.points_path, &[]);
    assert_eq!(f(&v, "mpjpe_mm"), 0.0);
    assert!(f(&v, "pa_mpjpe_mm") < 1e-9);
}

#[test]
fn eval_of_a_motion_against_itself_and_dragged() {
    let dir = scratch();
    let m = motion("cmu-misc/131_01.bvh");
    let path = fixture("cmu-misc/131_01.bvh");
    let v = eval_json(&[&path], &path, &[]);
    assert_eq!(v["eval"], "motion");
    for key in ["mpjpe_mm", "angle_err_deg", "foot_slide_cm"] {
        assert_eq!(f(&v, key), 0.0, "{key}");
    }
    assert!(f(&v, "pa_mpjpe_mm") < 1e-9);
    let contacts = v["contacts"].as_array().unwrap();
    assert!(!contacts.is_empty());
    // Drag the body along X by 4 file units over the first contact's
    // frames, linearly: that contact slides exactly 4 units (cm × the
    // file's scale), and the rotations are untouched.
    let [a, b] = [0, 1].map(|i| contacts[0]["frames"][i].as_u64().unwrap() as usize);
    let nc = m.skeleton.channel_count();
    let mut r = m.clone();
    let d = 4.0;
    for k in 0..m.frames() {
        let u = ((k as f64 - a as f64) / (b - 1 - a) as f64).clamp(0.0, 1.0);
        r.values[k * nc] += d * u;
    }
    let out = dir.path().join("dragged.bvh");
    std::fs::write(&out, bvh_bytes(&r)).unwrap();
    let v = eval_json(&[&path], &out, &[]);
    let want_cm = d * m.skeleton.unit.metres() * 100.0;
    let first = &v["contacts"][0];
    assert_eq!(first["frames"], contacts[0]["frames"]);
    assert!(
        (f(first, "slide_cm") - want_cm).abs() < 1e-6,
        "{first} vs {want_cm}"
    );
    assert_eq!(f(&v, "angle_err_deg"), 0.0);
}

#[test]
fn eval_of_cameras() {
    let dir = scratch();
    let s = scene(dir.path());
    let mut c = s.camera.clone();
    c.k[0][0] += 8.0;
    c.k[1][2] -= 1.5;
    let path = dir.path().join("calibrated.json");
    std::fs::write(&path, c.to_json().unwrap()).unwrap();
    let v = eval_json(&[&s.camera_path], &path, &[]);
    assert_eq!(v["eval"], "camera");
    assert_eq!((f(&v, "fx_err_px"), f(&v, "cy_err_px")), (8.0, -1.5));
    assert_eq!(
        (f(&v, "rotation_err_deg"), f(&v, "centre_err_m")),
        (0.0, 0.0)
    );
    assert!(v.get("rms_px").is_none());
    // Reprojection of the truth's points: the truth camera gives 0 and a
    // principal point 1.5 px off gives 1.5 px RMS (every pixel moves 1.5 px in v).
    let v = eval_json(&[&s.points_path, &s.track_path], &s.camera_path, &[]);
    assert_eq!(f(&v, "rms_px"), 0.0);
    let mut c = s.camera.clone();
    c.k[1][2] -= 1.5;
    std::fs::write(&path, c.to_json().unwrap()).unwrap();
    let v = eval_json(
        &[&s.camera_path, &s.points_path, &s.track_path],
        &path,
        &["--camera", "cam0"],
    );
    assert!((f(&v, "rms_px") - 1.5).abs() < 1e-9, "{}", v["rms_px"]);
    assert_eq!(f(&v, "cy_err_px"), -1.5);
}

#[test]
fn eval_refuses_mismatched_documents() {
    let dir = scratch();
    let s = scene(dir.path());
    let fails = |truth: &Path, result: &Path, want: &str| {
        vbhas()
            .arg("eval")
            .arg("--truth")
            .arg(truth)
            .arg(result)
            .assert()
            .code(1)
            .stdout("")
            .stderr(predicate::str::contains(want));
    };
    // Fewer frames.
    let mut r = s.track.clone();
    r.cameras[0].frames.truncate(50);
    let short = dir.path().join("short.track2d.json");
    std::fs::write(&short, r.to_json().unwrap()).unwrap();
    fails(
        &s.track_path,
        &short,
        &format!(
            "{} against the truth {}: different frames: the truth has 101 frames from frame 0, \
             the result has 50 frames from frame 0",
            short.display(),
            s.track_path.display()
        ),
    );
    // Another camera.
    let mut r = s.track.clone();
    r.cameras[0].name = "left".into();
    let other = dir.path().join("other.track2d.json");
    std::fs::write(&other, r.to_json().unwrap()).unwrap();
    fails(
        &s.track_path,
        &other,
        "camera 'left' is not in the truth (it has cam0)",
    );
    // No common joints.
    let mut p = s.points.clone();
    p.joints = (0..16).map(|i| format!("joint{i}")).collect();
    let renamed = dir.path().join("renamed.points3d.json");
    std::fs::write(&renamed, p.to_json().unwrap()).unwrap();
    fails(
        &s.points_path,
        &renamed,
        "no common joints: the truth has Root, L_Hip, R_Hip, Chest, L_Knee and 11 more, \
         the result has joint0, joint1",
    );
    // walk01's own joint names share only Neck with vbhas16, and no root.
    let bvh_points = dir.path().join("walk.points3d.json");
    std::fs::write(
        &bvh_points,
        Points3d::from_motion(&motion(WALK)).to_json().unwrap(),
    )
    .unwrap();
    fails(
        &s.points_path,
        &bvh_points,
        "no root joint to align at: 'Root' is not in the result",
    );
    // A track2d result needs a track2d truth.
    fails(
        &s.points_path,
        &s.track_path,
        "a track2d result needs a track2d truth; given",
    );
    // Not something eval reads.
    let junk = dir.path().join("junk.json");
    std::fs::write(&junk, r#"{"vbhas": "keyframes", "version": 1}"#).unwrap();
    fails(&s.track_path, &junk, "cannot evaluate a keyframes document");
    fails(
        &s.track_path,
        &dir.path().join("missing.json"),
        "missing.json",
    );
    // --frames outside the documents.
    vbhas()
        .args(["eval", "--frames", "90:200", "--truth"])
        .arg(&s.track_path)
        .arg(&s.track_path)
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "frame range 90:200 is empty or outside frames 0:101",
        ));
}

#[test]
fn eval_of_a_camera_against_a_truth_rig() {
    use vbhas_motion::camera::{NamedCamera, RigDocument};
    let dir = scratch();
    let s = scene(dir.path());
    let side = look_at(
        DVec3::new(6.0, 1.5, 2.75),
        DVec3::new(0.1, 1.0, 2.75),
        900.0,
    );
    let rig = RigDocument {
        cameras: vec![
            NamedCamera {
                name: "front".into(),
                camera: s.camera.clone(),
            },
            NamedCamera {
                name: "side".into(),
                camera: side.clone(),
            },
        ],
    };
    let rig_path = dir.path().join("rig.json");
    std::fs::write(&rig_path, rig.to_json().unwrap()).unwrap();
    let side_path = dir.path().join("side.json");
    std::fs::write(&side_path, side.to_json().unwrap()).unwrap();
    // The side camera against the rig's side camera: zero; against the
    // front one: 100 px of focal length apart, and the two centres
    // |(6, 1.5, 2.75) − (0.1, 1.2, 10)| apart.
    let v = eval_json(&[&rig_path], &side_path, &["--camera", "side"]);
    assert_eq!((f(&v, "fx_err_px"), f(&v, "centre_err_m")), (0.0, 0.0));
    let v = eval_json(&[&rig_path], &side_path, &["--camera", "front"]);
    assert_eq!(f(&v, "fx_err_px"), 100.0);
    let d = (DVec3::new(6.0, 1.5, 2.75) - DVec3::new(0.1, 1.2, 10.0)).length();
    assert!(
        (f(&v, "centre_err_m") - d).abs() < 1e-12,
        "{} vs {d}",
        v["centre_err_m"]
    );
    // Without --camera the rig is ambiguous.
    vbhas()
        .arg("eval")
        .arg("--truth")
        .arg(&rig_path)
        .arg(&side_path)
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "the truth rig has 2 cameras (front, side); say which with --camera",
        ));
}
