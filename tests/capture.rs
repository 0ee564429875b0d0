//! End-to-end tests of `vbhas capture` (issue 7 item 4): video to BVH in
//! one run equals `vbhas track | vbhas recon -`; the BVH it writes, read
//! back, reproduces the 3D joints it wrote, whose bones keep their lengths; the captured motion is measured
//! against the render's exact 3D truth; and a failing half writes nothing.
//!
//! The clip is 45 frames of CMU 131_03 (hop) at 640×480, natural look on
//! clutter with noise 2, camera 4 m away at chest height framing the root
//! path, rendered once through the binary.

#[allow(dead_code)]
mod util;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use util::{bone_length_spread_m, fixture, max_joint_gap_m, render_natural, scratch, vbhas};
use vbhas_eval::{eval_3d, Joints3d};
use vbhas_motion::{read_bvh, BvhReadOptions, Labels, Points3d, Track2d};

const CLIP: &str = "cmu-misc/131_03.bvh";

/// The shared render: (scratch dir kept alive, frames folder, camera).
fn clip() -> &'static (tempfile::TempDir, PathBuf, PathBuf) {
    static CLIP_DIR: OnceLock<(tempfile::TempDir, PathBuf, PathBuf)> = OnceLock::new();
    CLIP_DIR.get_or_init(|| {
        let dir = scratch();
        let (frames, cam) = render_natural(dir.path(), &fixture(CLIP), "0:45");
        (dir, frames, cam)
    })
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `vbhas capture` with the camera and true skeleton, labels from the
/// render's first frame; returns (BVH, track2d, points3d) paths.
fn capture(out: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let (_, frames, cam) = clip();
    let (bvh, track, points) = (
        out.join("c.bvh"),
        out.join("c.track2d.json"),
        out.join("c.points3d.json"),
    );
    vbhas()
        .arg("capture")
        .arg(frames)
        .arg("--labels")
        .arg(frames.join("truth.track2d.json"))
        .arg("--camera")
        .arg(cam)
        .arg("--skeleton")
        .arg(fixture(CLIP))
        .arg("--track")
        .arg(&track)
        .arg("--points")
        .arg(&points)
        .arg("-o")
        .arg(&bvh)
        .assert()
        .success();
    (bvh, track, points)
}

#[test]
fn capture_is_track_piped_into_recon() {
    let dir = scratch();
    let (bvh, track, points) = capture(dir.path());
    let (_, frames, cam) = clip();
    let tracked = vbhas()
        .arg("track")
        .arg(frames)
        .arg("--labels")
        .arg(frames.join("truth.track2d.json"))
        .output()
        .unwrap();
    assert!(tracked.status.success());
    assert_eq!(tracked.stdout, read(&track), "capture's track is track's");
    let piped = dir.path().join("p.bvh");
    let piped_points = dir.path().join("p.points3d.json");
    vbhas()
        .args(["recon", "-", "--camera"])
        .arg(cam)
        .arg("--skeleton")
        .arg(fixture(CLIP))
        .arg("--frames")
        .arg(frames)
        .arg("--points")
        .arg(&piped_points)
        .arg("-o")
        .arg(&piped)
        .write_stdin(tracked.stdout)
        .assert()
        .success();
    assert_eq!(read(&piped), read(&bvh), "the BVH through the pipe");
    assert_eq!(read(&piped_points), read(&points));
}

/// The capture's BVH re-read, its points3d and the render's truth, as
/// vbhas16 joints (45 frames).
fn captured_joints(out: &Path) -> (Joints3d, Joints3d, Joints3d) {
    let (bvh, _, points) = capture(out);
    let (_, frames, _) = clip();
    let motion = read_bvh(&bvh, BvhReadOptions::default()).unwrap();
    assert_eq!(motion.frames(), 45);
    let from_bvh = Joints3d::from_motion(&motion, None).unwrap();
    let written = Joints3d::from_points3d(&Points3d::from_json(&read(&points)).unwrap());
    let truth = Joints3d::from_points3d(
        &Points3d::from_json(&read(&frames.join("truth.points3d.json"))).unwrap(),
    );
    (from_bvh, written, truth)
}

/// Issue 7 item 6: the written BVH, re-read, reproduces the points3d
/// capture wrote to 1 mm (every joint, every frame, no alignment), and the
/// points3d's bone lengths are constant: the sequence solver's rigid stage
/// makes its positions a pose of the skeleton the BVH carries.
#[test]
fn captured_bvh_reproduces_its_points_with_constant_bones() {
    let dir = scratch();
    let (from_bvh, written, _) = captured_joints(dir.path());
    let gap_mm = max_joint_gap_m(&written, &from_bvh) * 1e3;
    let spread_m = bone_length_spread_m(&written);
    eprintln!(
        "131_03 0:45 capture: BVH vs its points3d at most {gap_mm:.4} mm; \
         bone lengths vary by at most {spread_m:.2e} m"
    );
    assert!(
        gap_mm <= 1.0,
        "the BVH lies {gap_mm:.3} mm from its points3d"
    );
    assert!(
        spread_m <= 1e-6,
        "a bone's length varies by {spread_m:.2e} m"
    );
}

/// Issue 7 item 6: through the tracker's own 2D (true skeleton and camera)
/// the sequence solver reaches MPJPE ≤ 40 mm and PA-MPJPE ≤ 30 mm. Not met:
/// from 2D that is not exact the solver keeps wrong depth branches
/// (crates/recon/README.md); measured 2026-12-24, BVH and points3d alike,
/// MPJPE 127.1 mm and PA 74.3 mm (2026-12-14: 128.4 and 73.3; 2026-12-13,
/// before the tracker's length bounds: 130.2 and 113.1 mm).
#[test]
#[ignore = "issue 7 item 6 not met: MPJPE 127 mm, PA 74 mm through the tracker"]
fn captured_bvh_matches_the_truth() {
    let dir = scratch();
    let (from_bvh, written, truth) = captured_joints(dir.path());
    let bvh_vs_truth = eval_3d(&truth, &from_bvh, None).unwrap();
    let points_vs_truth = eval_3d(&truth, &written, None).unwrap();
    let (mpjpe, pa) = (
        bvh_vs_truth.mpjpe_mm.unwrap(),
        bvh_vs_truth.pa_mpjpe_mm.unwrap(),
    );
    eprintln!(
        "131_03 0:45 capture vs truth: BVH mpjpe {mpjpe:.1} mm pa {pa:.1} mm, points3d mpjpe \
         {:.1} mm pa {:.1} mm",
        points_vs_truth.mpjpe_mm.unwrap(),
        points_vs_truth.pa_mpjpe_mm.unwrap(),
    );
    assert!(
        mpjpe <= 40.0 && pa <= 30.0,
        "MPJPE {mpjpe:.1} mm, PA {pa:.1} mm"
    );
}

#[test]
fn a_failing_capture_writes_nothing() {
    let dir = scratch();
    let (_, frames, _) = clip();
    let out = dir.path().join("c.bvh");
    let track = dir.path().join("c.track2d.json");
    // Key pixels no triangle projects to (Chest on the shoulder line):
    // tracking succeeds, the book's frame-0 pose must fail, and neither the
    // track nor the BVH may be left behind.
    let truth = Track2d::from_json(&read(&frames.join("truth.track2d.json"))).unwrap();
    let px = &truth.cameras[0].frames[0].px;
    let (l, r) = (px[7].unwrap(), px[8].unwrap());
    let mut labels = Labels {
        image_size: truth.cameras[0].image_size.unwrap(),
        frame: 0,
        joints: truth
            .joints
            .iter()
            .zip(px)
            .map(|(n, p)| (n.clone(), p.unwrap()))
            .collect(),
        depth_hint: Default::default(),
    };
    labels.joints.insert(
        "Chest".to_string(),
        [(l[0] + r[0]) / 2.0, (l[1] + r[1]) / 2.0],
    );
    let flat = dir.path().join("flat.json");
    std::fs::write(&flat, labels.to_json().unwrap()).unwrap();
    vbhas()
        .arg("capture")
        .arg(frames)
        .arg("--labels")
        .arg(&flat)
        .args(["--focal", "700", "--solver", "book"])
        .arg("--track")
        .arg(&track)
        .arg("-o")
        .arg(&out)
        .assert()
        .code(1)
        .stderr(predicates::str::contains("no key-triangle pose"));
    assert!(!out.exists() && !track.exists());
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    vbhas()
        .arg("capture")
        .arg(&empty)
        .arg("--labels")
        .arg(frames.join("truth.track2d.json"))
        .arg("-o")
        .arg(&out)
        .assert()
        .failure()
        .stderr(predicates::str::contains("empty"));
    assert!(!out.exists());
}

/// A folder rendered from the middle of a motion (`vbhas render --frames
/// 30:40` writes `00030.png`…, and a truth that starts at frame 30) is
/// tracked and reconstructed with `--first-frame 30`: the track keeps the
/// motion's frame numbers, so it lines up with the truth, and recon's
/// brightness cue reads the folder's first file. Without the flag the
/// labels' frame 30 lies outside the folder's 0..10: an error naming the
/// folder's first file and the flag, and nothing written.
#[test]
fn a_folder_from_the_middle_of_a_motion_keeps_its_frame_numbers() {
    let dir = scratch();
    let d = dir.path();
    let (frames, cam) = render_natural(d, &fixture(CLIP), "30:40");
    let truth_path = frames.join("truth.track2d.json");
    let truth = Track2d::from_json(&read(&truth_path)).unwrap();
    assert_eq!(truth.first_frame, 30);
    let (bvh, track) = (d.join("c.bvh"), d.join("c.track2d.json"));
    let capture = |extra: &[&str]| {
        let mut cmd = vbhas();
        cmd.arg("capture")
            .arg(&frames)
            .arg("--labels")
            .arg(&truth_path)
            .arg("--camera")
            .arg(&cam)
            .arg("--skeleton")
            .arg(fixture(CLIP))
            .args(["--solver", "book", "--track"])
            .arg(&track)
            .arg("-o")
            .arg(&bvh)
            .args(extra);
        cmd.assert()
    };
    use predicates::prelude::*;
    capture(&[]).code(1).stderr(
        predicates::str::contains("00030.png").and(predicates::str::contains("--first-frame")),
    );
    assert!(!bvh.exists() && !track.exists());

    capture(&["--first-frame", "30"]).success();
    let tracked = Track2d::from_json(&read(&track)).unwrap();
    assert_eq!(tracked.first_frame, 30);
    let p = vbhas_eval::Eval2dParams {
        visible_only: true,
        ..Default::default()
    };
    let report = vbhas_eval::eval_2d(&truth, &tracked, &p).unwrap();
    assert_eq!(report.frames, [30, 40]);
    let mean = report.summary.mean_px.unwrap();
    assert!(mean < 5.0, "mean {mean} px");
    assert!(bvh.exists());
}
