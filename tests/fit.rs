//! End-to-end tests of `vbhas convert` on points3d input: vbhas16 joint
//! positions fitted into a motion (spec 02 §3.12), and how it fails.

#[allow(dead_code)] // Helpers other end-to-end tests use.
mod util;

use glam::DVec3;
use predicates::prelude::*;
use std::path::Path;
use util::{fixture, scratch, stdout_of, vbhas};
use vbhas_motion::{
    bvh_bytes, parse_bvh, retarget_vbhas16, world_positions, BvhReadOptions, Motion, Points3d,
    Unit, VBHAS16_JOINTS, VBHAS16_PARENTS,
};

fn path_str(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// 131_01's first 150 frames retargeted onto vbhas16, written as BVH, and
/// their FK positions written as a points3d document.
fn retargeted_131(dir: &Path) -> (Motion, std::path::PathBuf, std::path::PathBuf) {
    let src = util::motion("cmu-misc/131_01.bvh").slice(0, 150).unwrap();
    let r16 = retarget_vbhas16(&src, None).unwrap();
    let bvh = dir.join("r16.bvh");
    std::fs::write(&bvh, bvh_bytes(&r16)).unwrap();
    let pts = dir.join("walk.points3d.json");
    std::fs::write(&pts, Points3d::from_motion(&r16).to_json().unwrap()).unwrap();
    (r16, bvh, pts)
}

/// The 16 joint positions of a BVH text, per frame.
fn joints16(bvh: &[u8]) -> (Motion, Vec<[DVec3; 16]>) {
    let m = parse_bvh(bvh, BvhReadOptions::default()).unwrap();
    let n = m.skeleton.joints.len();
    let node = VBHAS16_JOINTS.map(|j| m.skeleton.index_of(j).unwrap());
    let p = world_positions(&m);
    let rows = p.chunks_exact(n).map(|r| node.map(|i| r[i])).collect();
    (m, rows)
}

fn worst(a: &[[DVec3; 16]], b: &[[DVec3; 16]]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (*p - *q).length()))
        .fold(0.0, f64::max)
}

#[test]
fn points3d_fits_onto_the_skeleton_of_a_bvh() {
    let dir = scratch();
    let (r16, bvh, pts) = retargeted_131(dir.path());
    let out = dir.path().join("fit.bvh");
    vbhas()
        .args([
            "-v",
            "convert",
            path_str(&pts),
            "--skeleton-from",
            path_str(&bvh),
        ])
        .args(["-o", path_str(&out)])
        .assert()
        .success()
        .stderr(predicate::str::contains("fitted 150 frames; FK error"));
    let (fit, got) = joints16(&std::fs::read(&out).unwrap());
    let want = Points3d::from_motion(&r16).vbhas16_positions().unwrap();
    let e = worst(&want, &got);
    assert!(e < 1e-6, "FK of the written BVH is {e} m from the input");
    // The skeleton is the given one, in its unit, at the document's rate.
    assert_eq!(fit.skeleton.joints.len(), r16.skeleton.joints.len());
    assert_eq!(fit.skeleton.unit, r16.skeleton.unit);
    assert!((fit.frame_time - r16.frame_time).abs() < 1e-12);

    // From stdin to stdout, with the other convert steps after the fit.
    let text = std::fs::read(&pts).unwrap();
    let o = vbhas()
        .args(["convert", "-", "--skeleton-from", path_str(&bvh)])
        .args(["--frames", "10:20", "--to", "bvh", "--out-unit", "m"])
        .write_stdin(text)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (m, got) = joints16(stdout_of(&o).as_bytes());
    assert_eq!(m.skeleton.unit, Unit::M);
    let e = worst(&want[10..20], &got);
    assert!(e < 1e-6, "frames 10:20 are {e} m from the input");
}

#[test]
fn height_fits_the_default_skeleton_and_warns_of_its_error() {
    // 131_01's actor is not the default skeleton: the fit keeps the default
    // bone lengths and directions, and says how far that leaves the joints.
    let dir = scratch();
    let (_, _, pts) = retargeted_131(dir.path());
    let out = dir.path().join("fit.bvh");
    vbhas()
        .args([
            "convert",
            path_str(&pts),
            "--height",
            "1.70",
            "-o",
            path_str(&out),
        ])
        .assert()
        .success()
        .stderr(predicate::str::contains("bone lengths differ"));
    let (fit, got) = joints16(&std::fs::read(&out).unwrap());
    assert_eq!(fit.skeleton.unit, Unit::Cm);
    let default = vbhas_motion::vbhas16_skeleton(1.70, Unit::Cm).unwrap();
    let node = VBHAS16_JOINTS.map(|j| default.index_of(j).unwrap());
    for f in &got {
        for (j, p) in VBHAS16_PARENTS.iter().enumerate() {
            let Some(p) = *p else { continue };
            let rest = default.joints[node[j]].offset.length() / 100.0;
            let d = (f[j] - f[p]).length();
            assert!(
                (d - rest).abs() < 1e-9,
                "{}: {d} m, rest {rest} m",
                VBHAS16_JOINTS[j]
            );
        }
    }
    // Root follows the input's Root exactly (the root path is world space).
    let want = Points3d::from_json(&std::fs::read(&pts).unwrap())
        .unwrap()
        .vbhas16_positions()
        .unwrap();
    for (w, g) in want.iter().zip(&got) {
        assert!((w[0] - g[0]).length() < 1e-9);
    }
}

#[test]
fn bad_points3d_input_fails_and_writes_nothing() {
    let dir = scratch();
    let out = dir.path().join("x.bvh");
    // A points3d of a skeleton that is not vbhas16 (walk01's own joints).
    let walk = dir.path().join("walk.json");
    let m = util::motion("fk-oracle/walk01.bvh");
    std::fs::write(&walk, Points3d::from_motion(&m).to_json().unwrap()).unwrap();
    vbhas()
        .args([
            "convert",
            path_str(&walk),
            "--height",
            "1.8",
            "-o",
            path_str(&out),
        ])
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "walk.json: points3d has no vbhas16 joint Root",
        ));
    // A joint unseen in one frame.
    let (_, bvh, pts) = retargeted_131(dir.path());
    let mut doc = Points3d::from_json(&std::fs::read(&pts).unwrap()).unwrap();
    let knee = doc.joints.iter().position(|j| j == "R_Knee").unwrap();
    doc.frames[7].positions[knee] = None;
    doc.frames[7].confidence[knee] = 0.0;
    let holey = dir.path().join("holey.json");
    std::fs::write(&holey, doc.to_json().unwrap()).unwrap();
    vbhas()
        .args([
            "convert",
            path_str(&holey),
            "--skeleton-from",
            path_str(&bvh),
        ])
        .args(["-o", path_str(&out)])
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "holey.json: frame 7: 'R_Knee' has no finite position",
        ));
    // A skeleton file that maps onto no vbhas16 joints.
    vbhas()
        .args(["convert", path_str(&pts), "--skeleton-from"])
        .arg(fixture("cmu-misc/sinusoidal.bvh"))
        .args(["-o", path_str(&out)])
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "sinusoidal.bvh: cannot map skeleton onto vbhas16",
        ));
    assert!(!out.exists());
    // Bad usage: no skeleton to fit, both, a bad height, --asf.
    for args in [
        vec!["convert", path_str(&pts), "-o", path_str(&out)],
        vec![
            "convert",
            path_str(&pts),
            "--height",
            "1.7",
            "--skeleton-from",
            path_str(&bvh),
        ],
        vec![
            "convert",
            path_str(&pts),
            "--height",
            "-1",
            "-o",
            path_str(&out),
        ],
        vec![
            "convert",
            path_str(&pts),
            "--height",
            "1.7",
            "--asf",
            "x.asf",
            "-o",
            path_str(&out),
        ],
    ] {
        vbhas().args(&args).assert().code(2);
    }
    assert!(!out.exists());
}
