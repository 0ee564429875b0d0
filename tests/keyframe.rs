//! End-to-end tests of `vbhas keyframe` and `vbhas interp` (issue 5 items
//! 5 and 8): the document they pass, the rebuilt BVH, and how they fail.

// Helpers other test files use too.
#[allow(dead_code)]
mod util;

use predicates::prelude::*;
use util::{fixture, motion, scratch, vbhas};
use vbhas_motion::{parse_bvh, BvhReadOptions};
use vbhas_motiondb::Keyframes;

const CLIP: &str = "style-xia/angry_13_000.bvh";

/// Both methods, end to end: `vbhas keyframe --method M` then `vbhas
/// interp`. The default is refine.
#[test]
fn keyframe_then_interp_round_trip() {
    for method in ["refine", "lcs", "default"] {
        round_trip(method);
    }
}

fn round_trip(method: &str) {
    let dir = scratch();
    let kf = dir.path().join("kf.json");
    let out = dir.path().join("out.bvh");
    let mut cmd = vbhas();
    cmd.args([
        "keyframe",
        fixture(CLIP).to_str().unwrap(),
        "--count",
        "14",
        "-o",
    ])
    .arg(&kf);
    if method != "default" {
        cmd.args(["--method", method]);
    }
    cmd.assert().success();
    let text = std::fs::read(&kf).unwrap();
    assert!(String::from_utf8_lossy(&text)
        .starts_with("{\n  \"vbhas\": \"keyframes\",\n  \"version\": 1"));
    let doc = Keyframes::from_json(&text).unwrap();
    let m = motion(CLIP);
    assert_eq!(doc.source.frames, m.frames());
    assert_eq!(doc.keyframes.first(), Some(&0));
    assert_eq!(doc.keyframes.last(), Some(&(m.frames() - 1)));
    if method == "lcs" {
        assert_eq!(doc.method, "lcs");
        let a = doc.adaptive.as_ref().unwrap();
        assert!(a.count.abs_diff(14) <= 1, "{} key-frames", a.count);
        assert_eq!(doc.mode.map(|m| m.name()), Some("strict"));
        assert_eq!(doc.feature, "bone_angles_8");
    } else {
        assert_eq!(doc.method, "refine");
        assert_eq!(doc.keyframes.len(), 14);
        assert!(doc.mode.is_none() && doc.delta.is_none() && doc.adaptive.is_none());
        assert_eq!(doc.feature, "pose_expmaps");
        assert!(doc.candidates.is_empty());
        assert_eq!(doc.error.len(), m.frames());
        let text = String::from_utf8_lossy(&text);
        assert!(!text.contains("\"mode\"") && !text.contains("\"delta\""));
    }
    vbhas()
        .args(["-v", "interp", fixture(CLIP).to_str().unwrap()])
        .arg(&kf)
        .arg("-o")
        .arg(&out)
        .assert()
        .success()
        .stderr(predicate::str::contains("mean joint position error"));
    let rebuilt = parse_bvh(&std::fs::read(&out).unwrap(), BvhReadOptions::default()).unwrap();
    assert_eq!(rebuilt.frames(), m.frames());
    assert_eq!(rebuilt.skeleton.joints.len(), m.skeleton.joints.len());
    // Key-frames come back as they were read.
    let n = m.skeleton.channel_count();
    for &k in &doc.keyframes {
        for c in 0..n {
            assert!(
                (rebuilt.frame(k)[c] - m.frame(k)[c]).abs() < 1e-6,
                "frame {k}"
            );
        }
    }
}

#[test]
fn book_mode_and_fixed_delta_and_amc() {
    let out = vbhas()
        .args([
            "keyframe",
            fixture(CLIP).to_str().unwrap(),
            "--method",
            "lcs",
            "--mode",
            "book",
            "--delta",
            "0.3",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let doc = Keyframes::from_json(&out.stdout).unwrap();
    assert_eq!(doc.mode.map(|m| m.name()), Some("book"));
    assert_eq!(doc.delta, Some(0.3));
    assert!(doc.adaptive.is_none());
    let out = vbhas()
        .args([
            "keyframe",
            fixture("cmu-misc/11_01.amc").to_str().unwrap(),
            "--asf",
        ])
        .arg(fixture("cmu-misc/11.asf"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc = Keyframes::from_json(&out.stdout).unwrap();
    assert_eq!(doc.source.joint_map, "cmu-asf");
    assert!(doc.compression_ratio > 8.0 && doc.compression_ratio < 12.0);
}

#[test]
fn delta_is_for_lcs_only() {
    vbhas()
        .args([
            "keyframe",
            fixture(CLIP).to_str().unwrap(),
            "--delta",
            "0.2",
        ])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--method lcs"));
}

#[test]
fn count_above_frames_is_an_error() {
    vbhas()
        .args([
            "keyframe",
            fixture(CLIP).to_str().unwrap(),
            "--count",
            "100000",
        ])
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "more than the motion's 140 frames",
        ));
}

#[test]
fn unmappable_skeleton_lists_joints() {
    vbhas()
        .args([
            "keyframe",
            fixture("cmu-misc/sinusoidal.bvh").to_str().unwrap(),
        ])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("L_Elbow"));
}

#[test]
fn short_and_constant_motions() {
    let dir = scratch();
    let m = motion(CLIP);
    let two = dir.path().join("two.bvh");
    std::fs::write(&two, vbhas_motion::bvh_bytes(&m.slice(0, 2).unwrap())).unwrap();
    vbhas()
        .arg("keyframe")
        .arg(&two)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("needs: at least 3"));
    // Constant: frame 0 repeated; two key-frames, not converged, no error.
    let mut c = m.slice(0, 50).unwrap();
    let n = c.skeleton.channel_count();
    let first = c.frame(0).to_vec();
    for row in c.values.chunks_exact_mut(n) {
        row.copy_from_slice(&first);
    }
    let constant = dir.path().join("constant.bvh");
    std::fs::write(&constant, vbhas_motion::bvh_bytes(&c)).unwrap();
    // refine: the count asked for, evenly spread (nothing to improve).
    let out = vbhas()
        .arg("keyframe")
        .arg(&constant)
        .args(["--count", "5"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc = Keyframes::from_json(&out.stdout).unwrap();
    assert_eq!(doc.keyframes, [0, 12, 25, 37, 49]);
    assert!(doc.error.iter().all(|&e| e < 1e-9), "{:?}", doc.error);
    let out = vbhas()
        .arg("keyframe")
        .arg(&constant)
        .args(["--count", "5", "--method", "lcs"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc = Keyframes::from_json(&out.stdout).unwrap();
    assert_eq!(doc.keyframes, [0, 49]);
    assert!(!doc.adaptive.unwrap().converged);
    assert!(String::from_utf8_lossy(&out.stderr).contains("no δ gives 5"));
}

#[test]
fn keyframes_of_another_motion_are_refused() {
    let dir = scratch();
    let kf = dir.path().join("kf.json");
    vbhas()
        .args(["keyframe", fixture(CLIP).to_str().unwrap(), "-o"])
        .arg(&kf)
        .assert()
        .success();
    let out = dir.path().join("out.bvh");
    vbhas()
        .args([
            "interp",
            fixture("style-xia/old_13_000.bvh").to_str().unwrap(),
        ])
        .arg(&kf)
        .arg("-o")
        .arg(&out)
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "made for a motion of 140 frames, this one has 189",
        ));
    assert!(!out.exists());
    // A points3d document is not a keyframes one.
    let p3 = dir.path().join("p.json");
    vbhas()
        .args(["fk", "--json", fixture(CLIP).to_str().unwrap(), "-o"])
        .arg(&p3)
        .assert()
        .success();
    vbhas()
        .args(["interp", fixture(CLIP).to_str().unwrap()])
        .arg(&p3)
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "expected keyframes v1, found points3d v1",
        ));
}
