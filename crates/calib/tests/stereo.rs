//! Stereo (issue 4 item 7): relative pose from view pairs of a board seen
//! by two known cameras, the joint refinement of both cameras' intrinsics
//! (Bouguet's) against each camera's own Zhang calibration, Bouguet's
//! initial estimate from his 14 per-view poses, epipolar geometry,
//! rectification, triangulation and bad input.

use nalgebra::{Matrix3, Vector3};
use std::path::PathBuf;
use vbhas_calib::{
    calibrate_stereo, epipolar_distance, rectification_map, rectify, rectify_pair, rectify_point,
    relative_pose_from_views, remap_into, triangulate, CalibError, Camera, Distortion, Intrinsics,
    Pose, StereoOptions,
};

mod common;

use common::gauss;
use common::stereo_rig::{board_views, rig, zhang_cameras};

fn rotation_error_deg(a: &Pose, b: &Pose) -> f64 {
    let d = a.rotation() * b.rotation().transpose();
    (((d.trace() - 1.0) / 2.0).clamp(-1.0, 1.0))
        .acos()
        .to_degrees()
}

#[test]
fn synthetic_rig_relative_pose() {
    // Two cameras whose intrinsics are known exactly: held fixed, only the
    // poses are refined (with the intrinsics free see below).
    let (left, right, rel) = rig();
    let known = StereoOptions {
        fix_intrinsics: true,
        ..StereoOptions::default()
    };
    for noise in [0.0, 0.2] {
        let (model, views, _) = board_views(&left, &right, &rel, noise, 0);
        let r = calibrate_stereo(&left, &right, &model, &views, &known).unwrap();
        let rot_deg = rotation_error_deg(&r.right_from_left, &rel);
        let base_rel = (r.baseline() - rel.t.norm()).abs() / rel.t.norm();
        let init_deg = rotation_error_deg(&r.initial, &rel);
        eprintln!(
            "noise {noise} px: rotation error {rot_deg:.2e}° (initial {init_deg:.2e}°), \
             baseline {:.4} mm vs {:.4} ({:.2e} relative), T error {:.2e} mm, rms {:.4} px \
             (left {:.6}, right {:.6}), {} iterations",
            r.baseline(),
            rel.t.norm(),
            base_rel,
            (r.right_from_left.t - rel.t).norm(),
            r.rms_px,
            r.rms_left_px,
            r.rms_right_px,
            r.iterations
        );
        eprintln!(
            "  epipolar mean {:.4} px, max {:.4} px; triangulated board RMS {:.4} mm",
            r.epipolar_mean_px, r.epipolar_max_px, r.triangulation_rms
        );
        assert!(rot_deg < 0.05, "rotation error {rot_deg}°");
        assert!(base_rel < 1e-3, "baseline error {base_rel}");
        if noise == 0.0 {
            assert!(rot_deg < 1e-7 && base_rel < 1e-9, "{rot_deg} {base_rel}");
            assert!(r.rms_px < 1e-8, "rms {}", r.rms_px);
        }
    }
}

/// The 14 board→camera poses of one camera in Bouguet's summary (4×4
/// matrices after `extrinsics:`).
fn bouguet_poses(side: &str) -> Vec<Pose> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/calib/bouguet")
        .join(format!("{side}_summary.txt"));
    let text = std::fs::read_to_string(path).unwrap();
    let body = text.split("extrinsics:").nth(1).unwrap();
    body.split("i=")
        .skip(1)
        .map(|block| {
            let nums: Vec<f64> = block
                .split(|c: char| c.is_whitespace() || c == '[' || c == ']')
                .skip(2) // the view index
                .filter(|s| !s.is_empty())
                .map(|s| s.parse().unwrap())
                .collect();
            assert_eq!(nums.len(), 16, "{block}");
            let r = Matrix3::from_fn(|i, j| nums[4 * i + j]);
            Pose::from_rotation(&r, Vector3::new(nums[3], nums[7], nums[11]))
        })
        .collect()
}

#[test]
fn bouguet_initial_relative_pose_from_his_views() {
    let (l, r) = (bouguet_poses("left"), bouguet_poses("right"));
    assert_eq!((l.len(), r.len()), (14, 14));
    let rel = relative_pose_from_views(&l, &r).unwrap();
    // His go_calib_stereo.m: om = 0.00611, 0.00489, −0.00359; T = −99.84929, 0.82221, 0.43647.
    let want = Vector3::new(-99.84929, 0.82221, 0.43647);
    let d = rel.t - want;
    eprintln!(
        "Bouguet initial: T {:?} mm, Δ {:?} (|Δ| {:.2e} mm); om {:?}",
        rel.t.as_slice(),
        d.as_slice(),
        d.norm(),
        rel.rvec.as_slice()
    );
    assert!(d.amax() < 0.01, "ΔT {d:?} mm");
    assert!((rel.rvec.x - 0.00611).abs() < 1e-4 && (rel.rvec.z + 0.00359).abs() < 1e-4);
}

#[test]
fn epipolar_geometry_rectification_and_triangulation() {
    let (left, right, rel) = rig();
    let (model, views, boards) = board_views(&left, &right, &rel, 0.0, 0);
    let r = calibrate_stereo(&left, &right, &model, &views, &StereoOptions::default()).unwrap();
    let rect = rectify(&left.intrinsics, &right.intrinsics, &r.right_from_left).unwrap();
    let ideal = |c: &Camera, p: [f64; 2]| {
        let [xd, yd] = c.intrinsics.to_normalised(p[0], p[1]);
        let [x, y] = c.distortion.undistort(xd, yd).unwrap();
        c.intrinsics.to_pixel(x, y)
    };
    let right_cam = Camera {
        pose: r.right_from_left,
        ..right
    };
    let (mut worst_epi, mut worst_row, mut worst_3d, mut worst_res) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (v, (pl, pr)) in views.iter().enumerate() {
        for (k, (a, b)) in pl.iter().zip(pr).enumerate() {
            // Epipolar distance on undistorted pixels.
            worst_epi = worst_epi.max(epipolar_distance(
                &r.fundamental,
                ideal(&left, *a),
                ideal(&right, *b),
            ));
            // Rectified rows agree.
            let ra = rectify_point(&left, &rect.r_left, &rect.k, *a).unwrap();
            let rb = rectify_point(&right, &rect.r_right, &rect.k, *b).unwrap();
            worst_row = worst_row.max((ra[1] - rb[1]).abs());
            // Triangulation in the left camera's frame.
            let t = triangulate(&[left, right_cam], &[*a, *b]).unwrap();
            let truth = boards[v].transform(&Vector3::new(model[k][0], model[k][1], 0.0));
            worst_3d = worst_3d.max((t.point - truth).norm());
            worst_res = worst_res.max(t.residual_px[0].max(t.residual_px[1]));
        }
    }
    eprintln!(
        "noise-free: epipolar {worst_epi:.2e} px, rectified rows {worst_row:.2e} px, \
         3D {worst_3d:.2e} mm, reprojection {worst_res:.2e} px"
    );
    assert!(
        worst_epi < 1e-6 && worst_row < 1e-6,
        "{worst_epi} {worst_row}"
    );
    assert!(
        worst_3d < 1e-6 && worst_res < 1e-9,
        "{worst_3d} {worst_res}"
    );
    // The rectification map sends rectified pixels to where rectify_point
    // sends them back from.
    let map = rectification_map(&left, &rect.r_left, &rect.k, [640, 480]);
    assert_eq!(map.map_x.len(), 640 * 480);
    let (u, v) = (400usize, 200usize);
    let src = [
        f64::from(map.map_x[v * 640 + u]),
        f64::from(map.map_y[v * 640 + u]),
    ];
    let back = rectify_point(&left, &rect.r_left, &rect.k, src).unwrap();
    assert!(
        (back[0] - u as f64).hypot(back[1] - v as f64) < 1e-3,
        "{back:?}"
    );
    // Both rectified projection matrices share K; the right one is offset along x.
    assert!(rect.p_right[(1, 3)].abs() < 1e-9 && rect.p_right[(0, 3)].abs() > 1.0);

    // With 0.5 px noise the refined point reprojects no worse than the linear one.
    let mut noise = gauss(7);
    let mut better = 0;
    let mut n = 0;
    for (pl, pr) in &views {
        for (a, b) in pl.iter().zip(pr) {
            let a = [a[0] + 0.5 * noise(), a[1] + 0.5 * noise()];
            let b = [b[0] + 0.5 * noise(), b[1] + 0.5 * noise()];
            let t = triangulate(&[left, right_cam], &[a, b]).unwrap();
            let refined = t.residual_px[0].powi(2) + t.residual_px[1].powi(2);
            let linear = t.linear_residual_px[0].powi(2) + t.linear_residual_px[1].powi(2);
            better += usize::from(refined <= linear + 1e-12);
            n += 1;
        }
    }
    assert_eq!(better, n, "refined ≤ linear for {better} of {n} points");
}

#[test]
fn stereo_bad_input_is_refused() {
    let (left, right, rel) = rig();
    let (model, views, _) = board_views(&left, &right, &rel, 0.0, 0);
    let o = StereoOptions::default();
    let e = calibrate_stereo(&left, &right, &model, &[], &o).unwrap_err();
    assert!(matches!(e, CalibError::TooFewViews { .. }), "{e}");
    let mut short = views.clone();
    short[3].1.pop();
    let e = calibrate_stereo(&left, &right, &model, &short, &o).unwrap_err();
    assert_eq!(
        e.to_string(),
        "view 3: 53 image points, but the model has 54"
    );
    let mut nan = views.clone();
    nan[2].0[5][0] = f64::NAN;
    let e = calibrate_stereo(&left, &right, &model, &nan, &o).unwrap_err();
    assert!(e.to_string().contains("view 2 left point 5"), "{e}");
    let e = calibrate_stereo(&left, &right, &model[..3], &views, &o).unwrap_err();
    assert!(matches!(e, CalibError::TooFewPoints { .. }), "{e}");
    // A collinear model.
    let line: Vec<[f64; 2]> = (0..54).map(|i| [i as f64, 0.0]).collect();
    let e = calibrate_stereo(&left, &right, &line, &views, &o).unwrap_err();
    assert!(matches!(e, CalibError::Degenerate { .. }), "{e}");
    // A view seen edge-on: its image points all on one line.
    let mut edge = views.clone();
    edge[0].0 = (0..54).map(|i| [100.0 + i as f64, 240.0]).collect();
    let e = calibrate_stereo(&left, &right, &model, &edge, &o).unwrap_err();
    assert!(
        e.to_string()
            .contains("view 0: the left image points are collinear"),
        "{e}"
    );
    // Mismatched pose lists, and a refinement that cannot converge in its budget.
    let e = relative_pose_from_views(&[Pose::identity()], &[]).unwrap_err();
    assert!(
        e.to_string().contains("1 left views but 0 right views"),
        "{e}"
    );
    let tight = StereoOptions {
        lm: vbhas_calib::lm::LmOptions {
            max_iterations: 1,
            ..Default::default()
        },
        ..StereoOptions::default()
    };
    let (_, noisy, _) = board_views(&left, &right, &rel, 0.3, 0);
    let e = calibrate_stereo(&left, &right, &model, &noisy, &tight).unwrap_err();
    assert!(matches!(e, CalibError::Diverged { .. }), "{e}");
    // Triangulating parallel rays.
    let e = triangulate(&[left, left], &[[300.0, 200.0], [300.0, 200.0]]).unwrap_err();
    assert!(matches!(e, CalibError::Degenerate { .. }), "{e}");
}

/// Three cameras (one with a lens): exact pixels triangulate to the point
/// to 1e-9 m, noisy ones reproject no worse than the linear point, and
/// the two-camera answer is the N-camera function's two-camera case.
#[test]
fn triangulation_of_three_views() {
    let (left, right, rel) = rig();
    let third = Camera {
        pose: Pose {
            rvec: Vector3::new(0.05, -0.4, 0.02),
            t: Vector3::new(600.0, -20.0, 150.0),
        },
        distortion: Distortion::NONE,
        ..left
    };
    let cams = [left, Camera { pose: rel, ..right }, third];
    let mut noise = gauss(3);
    let (mut worst, mut worse_than_linear) = (0.0f64, 0);
    for i in 0..50 {
        let x = Vector3::new(
            -300.0 + 12.0 * i as f64,
            -200.0 + 8.0 * (i % 7) as f64,
            1500.0 + 20.0 * (i % 5) as f64,
        );
        let px: Vec<[f64; 2]> = cams.iter().map(|c| c.project(&x).unwrap()).collect();
        let t = triangulate(&cams, &px).unwrap();
        worst = worst.max((t.point - x).norm());
        assert_eq!(t.residual_px.len(), 3);
        let noisy: Vec<[f64; 2]> = px
            .iter()
            .map(|p| [p[0] + 0.5 * noise(), p[1] + 0.5 * noise()])
            .collect();
        let t = triangulate(&cams, &noisy).unwrap();
        let sq = |v: &[f64]| v.iter().map(|e| e * e).sum::<f64>();
        worse_than_linear += usize::from(sq(&t.residual_px) > sq(&t.linear_residual_px) + 1e-12);
        // The first two cameras alone: the two-view case of the same function.
        let two = triangulate(&cams[..2], &px[..2]).unwrap();
        assert!((two.point - x).norm() < 1e-6, "{:?}", two.point - x);
    }
    assert!(worst < 1e-6, "3-view exact: {worst:e} mm");
    assert_eq!(worse_than_linear, 0);
    // One view, mismatched lists and NaN are refused.
    let e = triangulate(&cams[..1], &[[1.0, 2.0]]).unwrap_err();
    assert!(matches!(e, CalibError::TooFewViews { found: 1, .. }), "{e}");
    let e = triangulate(&cams, &[[1.0, 2.0]; 2]).unwrap_err();
    assert!(e.to_string().contains("3 cameras but 2 pixels"), "{e}");
    let e = triangulate(&cams, &[[1.0, 2.0], [f64::NAN, 0.0], [3.0, 3.0]]).unwrap_err();
    assert!(e.to_string().contains("view 1"), "{e}");
}

/// Two cameras posed in one world: the rectified cameras put every world
/// point on one row, where `rectify_point` sends the observed pixels, and
/// `remap_into` resamples through the map (bilinear, black outside).
#[test]
fn rectified_pair_of_posed_cameras() {
    let (left, right, rel) = rig();
    // Both cameras moved by one world pose: rectification is unchanged.
    let world = Pose {
        rvec: Vector3::new(0.1, 0.4, -0.05),
        t: Vector3::new(30.0, -50.0, 400.0),
    };
    let compose = |a: &Pose, b: &Pose| {
        Pose::from_rotation(&(a.rotation() * b.rotation()), a.rotation() * b.t + a.t)
    };
    let l = Camera {
        pose: world,
        ..left
    };
    let r = Camera {
        pose: compose(&rel, &world),
        ..right
    };
    let pair = rectify_pair(&l, &r).unwrap();
    let rect = &pair.rectification;
    let wi = world.rotation().transpose();
    let mut worst = 0.0f64;
    for i in 0..40 {
        let xl = Vector3::new(
            -400.0 + 20.0 * i as f64,
            -150.0 + 7.0 * (i % 9) as f64,
            1800.0,
        );
        let x = wi * (xl - world.t);
        let (pl, pr) = (l.project(&x).unwrap(), r.project(&x).unwrap());
        let (ql, qr) = (
            pair.left.project(&x).unwrap(),
            pair.right.project(&x).unwrap(),
        );
        let ql2 = rectify_point(&l, &rect.r_left, &rect.k, pl).unwrap();
        let qr2 = rectify_point(&r, &rect.r_right, &rect.k, pr).unwrap();
        worst = worst
            .max((ql[1] - qr[1]).abs())
            .max((ql[0] - ql2[0]).hypot(ql[1] - ql2[1]))
            .max((qr[0] - qr2[0]).hypot(qr[1] - qr2[1]));
    }
    assert!(worst < 1e-8, "{worst:e} px");
    assert_eq!(pair.left.distortion, Distortion::NONE);
    // A ramp image: the remapped value at a rectified pixel is the ramp at
    // its source pixel.
    let src = image::RgbImage::from_fn(640, 480, |u, v| {
        image::Rgb([(u / 3) as u8, (v / 2) as u8, 7])
    });
    let map = rectification_map(&l, &rect.r_left, &rect.k, [640, 480]);
    let mut dst = image::RgbImage::new(640, 480);
    remap_into(&src, &map, &mut dst).unwrap();
    let (u, v) = (320u32, 240u32);
    let i = (v * 640 + u) as usize;
    let want = f64::from(map.map_x[i]) / 3.0;
    let got = f64::from(dst.get_pixel(u, v)[0]);
    assert!((got - want).abs() <= 1.0, "{got} vs {want}");
    assert_eq!(dst.get_pixel(u, v)[2], 7);
    let mut small = image::RgbImage::new(10, 10);
    let e = remap_into(&src, &map, &mut small).unwrap_err();
    assert!(
        e.to_string()
            .contains("640x480 px but the destination 10x10"),
        "{e}"
    );
}

/// Errors of one camera's intrinsics against the truth: fx, fy, cx, cy in
/// px, k1, k2 (unitless).
fn intrinsic_errors(got: &Camera, truth: &Camera) -> [f64; 6] {
    let (a, b) = (&got.intrinsics, &truth.intrinsics);
    let (c, d) = (&got.distortion, &truth.distortion);
    [
        a.fx - b.fx,
        a.fy - b.fy,
        a.cx - b.cx,
        a.cy - b.cy,
        c.k1 - d.k1,
        c.k2 - d.k2,
    ]
}

/// Zhang per camera on its own views, then the stereo refinement with and
/// without the intrinsics, at σ `noise_px` over `seeds`: per camera and
/// parameter (fx, fy, cx, cy px, k1, k2) the RMS error over seeds of
/// Zhang's and of the joint estimate, and the worst joint rotation (°) and
/// relative baseline errors, and the RMS of the joint errors in units of
/// their reported standard deviations.
fn separate_vs_joint(noise_px: f64, seeds: u64) -> ([[[f64; 6]; 2]; 2], f64, f64, f64) {
    let (left, right, rel) = rig();
    let truth = [left, right];
    // [separate, joint][camera][parameter]: sums of squared errors.
    let mut sse = [[[0.0f64; 6]; 2]; 2];
    let (mut worst_rot, mut worst_base) = (0.0f64, 0.0f64);
    let (mut z, mut sigma_rot_deg) = (Vec::new(), 0.0);
    for seed in 0..seeds {
        let (model, views, _) = board_views(&left, &right, &rel, noise_px, seed);
        let [zl, zr] = zhang_cameras(&model, &views);
        let r = calibrate_stereo(&zl, &zr, &model, &views, &StereoOptions::default()).unwrap();
        let fixed = StereoOptions {
            fix_intrinsics: true,
            ..StereoOptions::default()
        };
        let f = calibrate_stereo(&zl, &zr, &model, &views, &fixed).unwrap();
        assert!(r.intrinsics_refined && !f.intrinsics_refined);
        assert_eq!(
            (f.left.intrinsics, f.right.distortion),
            (zl.intrinsics, zr.distortion)
        );
        // The joint optimum fits at least as well as the one with fixed intrinsics.
        assert!(r.rms_px <= f.rms_px + 1e-12, "{} {}", r.rms_px, f.rms_px);
        let rot_deg = rotation_error_deg(&r.right_from_left, &rel);
        let base_rel = (r.baseline() - rel.t.norm()).abs() / rel.t.norm();
        eprintln!(
            "σ {noise_px} px seed {seed}: joint rotation {rot_deg:.4}°, baseline {base_rel:.2e}, \
             rms {:.4} px, {} iterations; Zhang's intrinsics fixed: rotation {:.4}°, baseline \
             {:.2e}",
            r.rms_px,
            r.iterations,
            rotation_error_deg(&f.right_from_left, &rel),
            (f.baseline() - rel.t.norm()).abs() / rel.t.norm()
        );
        worst_rot = worst_rot.max(rot_deg);
        worst_base = worst_base.max(base_rel);
        // Errors in units of the reported standard deviations.
        let sd = r.std.unwrap();
        let dr = r.right_from_left.rvec - rel.rvec;
        let dt = r.right_from_left.t - rel.t;
        for i in 0..3 {
            z.push(dr[i] / sd.rvec[i]);
            z.push(dt[i] / sd.t[i]);
        }
        for (c, cam) in [r.left, r.right].iter().enumerate() {
            let e = intrinsic_errors(cam, &truth[c]);
            let s = [
                sd.k[c][0],
                sd.k[c][1],
                sd.k[c][2],
                sd.k[c][3],
                sd.dist[c][0],
                sd.dist[c][1],
            ];
            z.extend(e.iter().zip(s).map(|(e, s)| e / s));
        }
        sigma_rot_deg += sd.rvec.norm().to_degrees() / seeds as f64;
        for (c, (z, j)) in [(zl, r.left), (zr, r.right)].iter().enumerate() {
            for (s, cam) in [z, j].into_iter().enumerate() {
                for (k, e) in intrinsic_errors(cam, &truth[c]).iter().enumerate() {
                    sse[s][c][k] += e * e;
                }
            }
        }
    }
    let rms = sse.map(|s| s.map(|c| c.map(|v| (v / seeds as f64).sqrt())));
    let z_rms = (z.iter().map(|v| v * v).sum::<f64>() / z.len() as f64).sqrt();
    eprintln!(
        "σ {noise_px} px: reported σ of the rotation {sigma_rot_deg:.4}° (mean); errors over \
         reported σ (pose, fx fy cx cy k1 k2): RMS {z_rms:.3} of {}",
        z.len()
    );
    let names = ["fx", "fy", "cx", "cy", "k1", "k2"];
    for (c, side) in ["left", "right"].iter().enumerate() {
        let row: Vec<String> = (0..6)
            .map(|k| format!("{} {:.3e} → {:.3e}", names[k], rms[0][c][k], rms[1][c][k]))
            .collect();
        eprintln!(
            "σ {noise_px} px, {side} RMS error, Zhang → joint: {}",
            row.join(", ")
        );
    }
    (rms, worst_rot, worst_base, z_rms)
}

#[test]
fn joint_refinement_of_both_cameras_intrinsics() {
    let (left, right, _) = rig();
    // (b) At σ 0.2 px the joint estimate of both cameras' intrinsics is
    // nearer the truth than each camera's own Zhang calibration: the right
    // camera's board poses come from the left's through one rigid pose.
    let (rms, rot_deg, base_rel, z_rms) = separate_vs_joint(0.2, 8);
    let agg = |s: usize, ks: std::ops::Range<usize>, scale: [[f64; 6]; 2]| {
        (0..2)
            .flat_map(|c| ks.clone().map(move |k| (c, k)))
            .map(|(c, k)| (rms[s][c][k] / scale[c][k]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let px = [[1.0; 6]; 2];
    let rel_to = |c: &Camera| {
        [
            1.0,
            1.0,
            1.0,
            1.0,
            c.distortion.k1.abs(),
            c.distortion.k2.abs(),
        ]
    };
    let dist = [rel_to(&left), rel_to(&right)];
    let (k_sep, k_joint) = (agg(0, 0..4, px), agg(1, 0..4, px));
    let (d_sep, d_joint) = (agg(0, 4..6, dist), agg(1, 4..6, dist));
    eprintln!(
        "σ 0.2 px: fx fy cx cy aggregate RMS {k_sep:.3} → {k_joint:.3} px ({:.2}×), k1 k2 \
         relative {d_sep:.4} → {d_joint:.4} ({:.2}×); worst joint rotation {rot_deg:.3}°, \
         baseline {base_rel:.2e}",
        k_joint / k_sep,
        d_joint / d_sep
    );
    assert!(
        k_joint < 0.85 * k_sep,
        "fx fy cx cy: {k_sep} → {k_joint} px"
    );
    assert!(d_joint < 0.98 * d_sep, "k1 k2: {d_sep} → {d_joint}");
    // The reported standard deviations describe those errors (0.92
    // measured over 144 values; 1 for exact ones).
    assert!((0.7..1.3).contains(&z_rms), "errors / σ: RMS {z_rms}");
    // (a) The bounds. With the intrinsics free, the relative rotation
    // is only as good as the principal points (1 px ≈ 0.1° at f 533 px):
    // at σ 0.2 px on these 12 views its reported σ is 0.29° and it is off by
    // up to 0.4° (above), as in Bouguet's own stereo result (±0.17° at 3σ);
    // the bounds hold at σ 0.02 px.
    let (_, rot_deg, base_rel, _) = separate_vs_joint(0.02, 4);
    assert!(rot_deg < 0.05, "rotation error {rot_deg}°");
    assert!(base_rel < 1e-3, "baseline error {base_rel}");
}

#[test]
fn joint_refinement_is_exact_without_noise() {
    let (left, right, rel) = rig();
    let (model, views, _) = board_views(&left, &right, &rel, 0.0, 0);
    // From Zhang's calibrations, and from cameras set well off the truth.
    let [zl, zr] = zhang_cameras(&model, &views);
    let off = |c: &Camera| Camera {
        intrinsics: Intrinsics {
            fx: c.intrinsics.fx * 1.01,
            fy: c.intrinsics.fy * 0.99,
            cx: c.intrinsics.cx + 4.0,
            cy: c.intrinsics.cy - 3.0,
            skew: 0.0,
        },
        distortion: Distortion {
            k1: c.distortion.k1 * 0.9,
            k2: c.distortion.k2 * 1.2,
            ..Distortion::NONE
        },
        pose: Pose::identity(),
    };
    for (start, [l0, r0]) in [
        ("Zhang", [zl, zr]),
        ("perturbed", [off(&left), off(&right)]),
    ] {
        let r = calibrate_stereo(&l0, &r0, &model, &views, &StereoOptions::default()).unwrap();
        let mut worst = 0.0f64;
        for (got, want) in [(&r.left, &left), (&r.right, &right)] {
            let e = intrinsic_errors(got, want);
            let scale = [
                want.intrinsics.fx,
                want.intrinsics.fy,
                want.intrinsics.cx,
                want.intrinsics.cy,
                want.distortion.k1,
                want.distortion.k2,
            ];
            for (e, s) in e.iter().zip(scale) {
                worst = worst.max((e / s).abs());
            }
        }
        let rot_deg = rotation_error_deg(&r.right_from_left, &rel);
        let t_rel = (r.right_from_left.t - rel.t).norm() / rel.t.norm();
        eprintln!(
            "noise-free from {start}: intrinsics {worst:.2e} relative, rotation {rot_deg:.2e}°, \
             T {t_rel:.2e} relative, rms {:.2e} px, {} iterations",
            r.rms_px, r.iterations
        );
        assert!(worst < 1e-9, "{start}: intrinsics {worst}");
        assert!(
            rot_deg < 1e-7 && t_rel < 1e-9,
            "{start}: {rot_deg}° {t_rel}"
        );
        assert!(r.rms_px < 1e-8, "{start}: rms {}", r.rms_px);
        // The fixed-intrinsics refinement cannot absorb a wrong start.
        if start == "perturbed" {
            let fixed = StereoOptions {
                fix_intrinsics: true,
                ..StereoOptions::default()
            };
            let f = calibrate_stereo(&l0, &r0, &model, &views, &fixed).unwrap();
            assert!(f.rms_px > 0.1, "fixed intrinsics rms {}", f.rms_px); // 0.56 px measured
        }
    }
}
