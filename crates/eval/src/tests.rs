//! Exact checks of every number on real fixture motions: a truth against
//! itself is 0, and known perturbations give the numbers computed by hand.

use crate::*;
use glam::DVec3;
use nalgebra::{Matrix3, Vector3};
use vbhas_motion::camera::{rotation_from_vector, Camera, Distortion, Intrinsics, Pose};
use vbhas_motion::{
    read_bvh, BvhReadOptions, JointState, Motion, Points3d, Points3dFrame, Track2d,
};

fn fixture(rel: &str) -> Motion {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel);
    read_bvh(&path, BvhReadOptions::default()).expect("fixture reads")
}

/// A camera at `eye` looking at `target`, world Y up, OpenCV axes.
fn look_at(eye: DVec3, target: DVec3, f: f64) -> Camera {
    let z = (target - eye).normalize();
    let x = z.cross(DVec3::Y).normalize();
    let y = z.cross(x);
    let r = Matrix3::new(x.x, x.y, x.z, y.x, y.y, y.z, z.x, z.y, z.z);
    let e = Vector3::new(eye.x, eye.y, eye.z);
    Camera {
        intrinsics: Intrinsics {
            fx: f,
            fy: f,
            cx: 320.0,
            cy: 240.0,
            skew: 0.0,
        },
        distortion: Distortion::NONE,
        pose: Pose::from_rotation(&r, -(r * e)),
    }
}

/// walk01 (101 frames, walking along +Z) seen from the front, 10 m out.
fn walk() -> (Joints3d, Points3d, Camera) {
    let j = Joints3d::from_motion(&fixture("fk-oracle/walk01.bvh"), None).unwrap();
    let mut p = Points3d::new(j.fps, j.names.clone(), j.parents.clone());
    p.frames = j
        .frames
        .iter()
        .map(|f| Points3dFrame {
            positions: f.clone(),
            confidence: vec![1.0; f.len()],
        })
        .collect();
    let cam = look_at(
        DVec3::new(0.1, 1.2, 10.0),
        DVec3::new(0.1, 1.0, 2.75),
        800.0,
    );
    (j, p, cam)
}

fn truth_track() -> Track2d {
    let (_, p, cam) = walk();
    let t = track2d_from_points3d(&p, "cam0", &cam, Some([640, 480]));
    t.validate().unwrap();
    t
}

#[test]
fn track_against_itself_is_exactly_zero() {
    let t = truth_track();
    assert_eq!(t.frame_count(), 101);
    let r = eval_2d(&t, &t, &Eval2dParams::default()).unwrap();
    let s = &r.summary;
    assert_eq!(s.pairs, 16 * 101);
    assert_eq!(
        (s.mean_px, s.median_px, s.max_px),
        (Some(0.0), Some(0.0), Some(0.0))
    );
    assert_eq!((s.pck5, s.pck10), (1.0, 1.0));
    assert_eq!(
        (s.swaps, s.lost, r.lost_frames, r.all_lost_frames),
        (0, 0, 0, 0)
    );
    assert_eq!(r.joints.len(), 16);
    assert!(r.joints.iter().all(|j| j.stats.mean_px == Some(0.0)));
}

#[test]
fn ten_pixels_on_one_joint_gives_the_hand_computed_numbers() {
    let t = truth_track();
    let head = t.joint_index("Head").unwrap();
    let mut r = t.clone();
    for f in &mut r.cameras[0].frames {
        let p = f.px[head].as_mut().unwrap();
        // In [256, 512), x + 10 and (x + 10) − x are exact in f64, so the
        // error is exactly 10 px.
        assert!((256.0..500.0).contains(&p[0]), "head at x {}", p[0]);
        p[0] += 10.0;
    }
    let rep = eval_2d(&t, &r, &Eval2dParams::default()).unwrap();
    let s = &rep.summary;
    // 101 frames × 16 joints, one joint 10 px off: mean 10/16, median 0,
    // PCK5 15/16 (10 > 5), PCK10 1 (10 ≤ 10).
    assert_eq!(s.mean_px, Some(10.0 / 16.0));
    assert_eq!(s.median_px, Some(0.0));
    assert_eq!(s.max_px, Some(10.0));
    assert_eq!(s.pck5, 15.0 / 16.0);
    assert_eq!(s.pck10, 1.0);
    // The head is ≥ 15 px from every other joint here, so no swap.
    assert_eq!(s.swaps, 0);
    let h = &rep.joints[head].stats;
    assert_eq!((h.mean_px, h.pck5, h.pck10), (Some(10.0), 0.0, 1.0));
    // A frame range: frames 10..20 only.
    let p = Eval2dParams {
        frames: Some((10, 20)),
        ..Eval2dParams::default()
    };
    let rep = eval_2d(&t, &r, &p).unwrap();
    assert_eq!((rep.frames, rep.summary.pairs), ([10, 20], 160));
    assert_eq!(rep.summary.mean_px, Some(10.0 / 16.0));
}

#[test]
fn swapped_wrists_are_identity_swaps() {
    let t = truth_track();
    let (l, rj) = (
        t.joint_index("L_Wrist").unwrap(),
        t.joint_index("R_Wrist").unwrap(),
    );
    let mut r = t.clone();
    let mut expected = 0;
    for (k, f) in r.cameras[0].frames.iter_mut().enumerate() {
        f.px.swap(l, rj);
        let (a, b) = (
            t.cameras[0].frames[k].px[l].unwrap(),
            t.cameras[0].frames[k].px[rj].unwrap(),
        );
        // Each wrist now lies on the other's truth (distance 0) and D from
        // its own: a swap when 0 + 5 < D, counted once per wrist.
        if (a[0] - b[0]).hypot(a[1] - b[1]) > 5.0 {
            expected += 2;
        }
    }
    assert!(
        expected > 150,
        "wrists far apart in most frames: {expected}"
    );
    let rep = eval_2d(&t, &r, &Eval2dParams::default()).unwrap();
    assert_eq!(rep.summary.swaps, expected);
    assert_eq!(rep.summary.lr_swaps, expected);
    assert_eq!(rep.joints[l].stats.swaps, expected / 2);
}

#[test]
fn lost_joints_fail_pck_and_count_as_lost_frames() {
    let t = truth_track();
    let knee = t.joint_index("R_Knee").unwrap();
    let mut r = t.clone();
    for f in &mut r.cameras[0].frames[..10] {
        f.px[knee] = None;
        f.state[knee] = JointState::Lost;
        f.reliability[knee] = 0.0;
    }
    r.cameras[0].frames[50] = vbhas_motion::Track2dFrame::lost(16);
    let rep = eval_2d(&t, &r, &Eval2dParams::default()).unwrap();
    let s = &rep.summary;
    assert_eq!(s.lost, 10 + 16);
    assert_eq!((rep.lost_frames, rep.all_lost_frames), (11, 1));
    assert_eq!(s.pck5, (1616.0 - 26.0) / 1616.0);
    assert_eq!(s.mean_px, Some(0.0));
    assert_eq!(rep.joints[knee].stats.lost, 11);
}

#[test]
fn visible_only_leaves_out_occluded_truth_joints() {
    let mut t = truth_track();
    let head = t.joint_index("Head").unwrap();
    for f in &mut t.cameras[0].frames[..20] {
        f.state[head] = JointState::Occluded;
    }
    let mut r = t.clone();
    for f in &mut r.cameras[0].frames {
        f.px[head].as_mut().unwrap()[0] += 10.0;
    }
    let all = eval_2d(&t, &r, &Eval2dParams::default()).unwrap();
    assert_eq!(all.summary.pairs, 1616);
    let p = Eval2dParams {
        visible_only: true,
        ..Eval2dParams::default()
    };
    let vis = eval_2d(&t, &r, &p).unwrap();
    // 20 head pairs fewer, each of them 10 px off.
    assert_eq!(vis.summary.pairs, 1596);
    assert_eq!(vis.summary.mean_px, Some(81.0 * 10.0 / 1596.0));
    assert_eq!(vis.joints[head].stats.pairs, 81);
}

#[test]
fn mismatched_tracks_are_refused() {
    let t = truth_track();
    let mut r = t.clone();
    r.cameras[0].frames.pop();
    let e = eval_2d(&t, &r, &Eval2dParams::default())
        .unwrap_err()
        .to_string();
    assert_eq!(e, "different frames: the truth has 101 frames from frame 0, the result has 100 frames from frame 0");
    let mut r = t.clone();
    r.cameras[0].name = "left".into();
    let e = eval_2d(&t, &r, &Eval2dParams::default())
        .unwrap_err()
        .to_string();
    assert_eq!(e, "camera 'left' is not in the truth (it has cam0)");
    let mut r = t.clone();
    r.joints = (0..16).map(|i| format!("j{i}")).collect();
    let e = eval_2d(&t, &r, &Eval2dParams::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("no common joints: the truth has Root, L_Hip"),
        "{e}"
    );
    let p = Eval2dParams {
        frames: Some((90, 120)),
        ..Eval2dParams::default()
    };
    let e = eval_2d(&t, &t, &p).unwrap_err().to_string();
    assert_eq!(e, "frame range 90:120 is empty or outside frames 0:101");
}

#[test]
fn positions_against_themselves_are_exactly_zero() {
    let (j, _, _) = walk();
    let r = eval_3d(&j, &j, None).unwrap();
    assert_eq!(r.mpjpe_mm, Some(0.0));
    assert_eq!(r.pairs, 16 * 101);
    assert!(r.pa_mpjpe_mm.unwrap() < 1e-9, "{:?}", r.pa_mpjpe_mm);
    assert_eq!(r.truth_bone_cv, r.bone_cv);
    assert_eq!(r.bones.len(), 15);
    // vbhas16 bones that span one BVH bone are rigid; those spanning a
    // bending chain (Root–Chest over Spine, Chest–L_Shoulder over the
    // clavicle) are not.
    let cv = |name: &str| r.bones.iter().find(|b| b.joint == name).unwrap().cv;
    for rigid in ["L_Knee", "L_Ankle", "R_Elbow", "R_Wrist"] {
        assert!(cv(rigid) < 1e-12, "{rigid}: {}", cv(rigid));
    }
    assert!(cv("Chest") > 1e-6, "{}", cv("Chest"));
}

#[test]
fn fifty_mm_on_one_joint_gives_mpjpe_50_over_16() {
    let (t, _, _) = walk();
    let w = t.index("L_Wrist").unwrap();
    let mut r = t.clone();
    for f in &mut r.frames {
        f[w] = f[w].map(|p| p + DVec3::new(0.05, 0.0, 0.0));
    }
    let rep = eval_3d(&t, &r, None).unwrap();
    assert_eq!(rep.root, "Root");
    assert!(
        (rep.mpjpe_mm.unwrap() - 50.0 / 16.0).abs() < 1e-9,
        "{:?}",
        rep.mpjpe_mm
    );
    assert!((rep.joints[w].mpjpe_mm.unwrap() - 50.0).abs() < 1e-9);
    assert_eq!(rep.joints[0].mpjpe_mm, Some(0.0));
    // Moving the root instead moves every other joint by 50 mm relative to it.
    let mut r = t.clone();
    for f in &mut r.frames {
        f[0] = f[0].map(|p| p + DVec3::new(0.0, 0.0, 0.05));
    }
    let rep = eval_3d(&t, &r, None).unwrap();
    assert!((rep.mpjpe_mm.unwrap() - 50.0 * 15.0 / 16.0).abs() < 1e-9);
}

#[test]
fn similarity_copy_has_zero_pa_mpjpe() {
    let (t, _, _) = walk();
    let rot = rotation_from_vector(&Vector3::new(0.3, -1.1, 0.7));
    let mut r = t.clone();
    for f in &mut r.frames {
        for p in f.iter_mut() {
            let q = rot * Vector3::new(p.unwrap().x, p.unwrap().y, p.unwrap().z) * 1.7;
            *p = Some(DVec3::new(q.x + 2.0, q.y - 0.5, q.z + 3.0));
        }
    }
    let rep = eval_3d(&t, &r, None).unwrap();
    assert!(rep.pa_mpjpe_mm.unwrap() < 1e-9, "{:?}", rep.pa_mpjpe_mm);
    assert!(rep.mpjpe_mm.unwrap() > 100.0);
    assert_eq!(rep.pa_frames_skipped, 0);
    // Scaling keeps the CV of each bone.
    assert!((rep.bone_cv.unwrap() - rep.truth_bone_cv.unwrap()).abs() < 1e-12);
}

#[test]
fn bone_cv_of_a_stretching_forearm() {
    let (t, _, _) = walk();
    let (e, w) = (t.index("L_Elbow").unwrap(), t.index("L_Wrist").unwrap());
    let mut r = t.clone();
    for (k, f) in r.frames.iter_mut().enumerate() {
        let s = if k % 2 == 0 { 1.1 } else { 0.9 };
        f[w] = Some(f[e].unwrap() + (f[w].unwrap() - f[e].unwrap()) * s);
    }
    let base = eval_3d(&t, &t, None).unwrap();
    let rep = eval_3d(&t, &r, None).unwrap();
    // 51 frames at 1.1 L and 50 at 0.9 L: mean m = (51·1.1 + 50·0.9)/101 L,
    // variance (51·(1.1 − m)² + 50·(0.9 − m)²)/101 L²; one bone of 15 moves.
    let m: f64 = (51.0 * 1.1 + 50.0 * 0.9) / 101.0;
    let cv = ((51.0 * (1.1 - m) * (1.1 - m) + 50.0 * (0.9 - m) * (0.9 - m)) / 101.0).sqrt() / m;
    let bone = rep.bones.iter().find(|b| b.joint == "L_Wrist").unwrap();
    assert!((bone.cv - cv).abs() < 1e-12, "{} vs {cv}", bone.cv);
    // The forearm is rigid in the truth (one BVH bone), so the mean over the
    // 15 bones grows by cv / 15.
    let was = base.bones.iter().find(|b| b.joint == "L_Wrist").unwrap().cv;
    assert!(was < 1e-12);
    let grew = rep.bone_cv.unwrap() - base.bone_cv.unwrap();
    assert!((grew - (cv - was) / 15.0).abs() < 1e-12, "{grew}");
}

#[test]
fn mismatched_positions_are_refused() {
    let (t, _, _) = walk();
    let mut r = t.clone();
    r.frames.pop();
    let e = eval_3d(&t, &r, None).unwrap_err().to_string();
    assert_eq!(
        e,
        "different frames: the truth has 101 frames, the result has 100 frames"
    );
    let mut r = t.clone();
    r.names = (0..16).map(|i| format!("j{i}")).collect();
    assert!(eval_3d(&t, &r, None)
        .unwrap_err()
        .to_string()
        .starts_with("no common joints"));
}

#[test]
fn reprojection_is_zero_through_the_truth_camera_and_2_px_off_centre() {
    let (_, p, cam) = walk();
    let t = truth_track();
    let rep = reprojection(&p, &t, None, &cam, None).unwrap();
    assert_eq!((rep.rms_px, rep.points, rep.behind), (Some(0.0), 1616, 0));
    let mut off = cam;
    off.intrinsics.cx += 2.0;
    let rep = reprojection(&p, &t, Some("cam0"), &off, None).unwrap();
    assert!((rep.rms_px.unwrap() - 2.0).abs() < 1e-9, "{:?}", rep.rms_px);
    let e = reprojection(&p, &t, Some("cam1"), &off, None)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "camera 'cam1' is not in the truth (it has cam0)");
}

#[test]
fn camera_errors_are_as_constructed() {
    let (_, _, truth) = walk();
    let mut r = truth;
    r.intrinsics.fx += 5.0;
    r.intrinsics.fy -= 4.0;
    r.intrinsics.cx += 3.0;
    r.intrinsics.cy -= 2.0;
    r.distortion.k1 = -0.1;
    // Turn by 2° about a skew axis and move the centre by 0.1 m.
    let axis = Vector3::new(1.0, 2.0, -2.0) / 3.0;
    let rot = rotation_from_vector(&(axis * 2f64.to_radians())) * truth.pose.rotation();
    let c = camera_centre(&truth) + Vector3::new(0.0, 0.06, 0.08);
    r.pose = Pose::from_rotation(&rot, -(rot * c));
    let e = camera_errors(&truth, &r);
    assert!((e.fx_err_px - 5.0).abs() < 1e-12 && (e.fy_err_px + 4.0).abs() < 1e-12);
    assert!((e.cx_err_px - 3.0).abs() < 1e-12 && (e.cy_err_px + 2.0).abs() < 1e-12);
    assert!((e.fx_rel - 5.0 / 800.0).abs() < 1e-15);
    assert_eq!(e.dist_err, [-0.1, 0.0, 0.0, 0.0, 0.0]);
    assert!(
        (e.rotation_err_deg - 2.0).abs() < 1e-9,
        "{}",
        e.rotation_err_deg
    );
    assert!((e.centre_err_m - 0.1).abs() < 1e-12, "{}", e.centre_err_m);
    let z = camera_errors(&truth, &truth);
    assert_eq!(
        (z.rotation_err_deg, z.centre_err_m, z.fx_err_px),
        (0.0, 0.0, 0.0)
    );
}

#[test]
fn motion_against_itself_is_exactly_zero() {
    let m = fixture("fk-oracle/walk01.bvh");
    let r = eval_motion(&m, &m, &ContactParams::default(), None).unwrap();
    assert_eq!(r.mapping, "names");
    assert_eq!(r.angle_err_deg, Some(0.0));
    assert_eq!(r.joint_angles.len(), 19);
    assert!(r.contacts.len() >= 4, "{:?}", r.contacts);
    assert!(r.contacts.iter().all(|c| c.slide_cm == 0.0));
    assert_eq!(r.foot_slide_cm, Some(0.0));
}

#[test]
fn dragging_a_planted_foot_slides_it_by_the_drag() {
    let truth = fixture("fk-oracle/walk01.bvh");
    let base = eval_motion(&truth, &truth, &ContactParams::default(), None).unwrap();
    let [a, b] = base.contacts[1].frames;
    // Drag the whole body along X over the contact's frames: 0 before a,
    // rising linearly to d at frame b − 1, d after. The root's Xposition is
    // channel 0, in the file's unit (cm here).
    assert_eq!(truth.skeleton.unit, vbhas_motion::Unit::Cm);
    let d = 7.5;
    let mut result = truth.clone();
    let nc = truth.skeleton.channel_count();
    for k in 0..truth.frames() {
        let u = ((k as f64 - a as f64) / (b - 1 - a) as f64).clamp(0.0, 1.0);
        result.values[k * nc] += d * u;
    }
    let r = eval_motion(&truth, &result, &ContactParams::default(), None).unwrap();
    assert_eq!(r.contacts.len(), base.contacts.len());
    assert_eq!(r.angle_err_deg, Some(0.0));
    for c in &r.contacts {
        // Steps of the ramp inside the contact [s, e): of the b − 1 − a
        // steps from a to b − 1, those between s and e − 1.
        let [s, e] = c.frames;
        let lo = s.max(a);
        let hi = (e - 1).min(b - 1);
        let steps = hi.saturating_sub(lo) as f64;
        let want = d * steps / (b - 1 - a) as f64;
        assert!((c.slide_cm - want).abs() < 1e-9, "{c:?}: want {want}");
    }
    let dragged = &r.contacts[1];
    assert_eq!(dragged.frames, [a, b]);
    assert!((dragged.slide_cm - d).abs() < 1e-9, "{dragged:?}");
}
