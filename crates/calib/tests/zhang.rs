//! Zhang's planar calibration on his own data (MSR-TR-98-71, in
//! `fixtures/calib/zhang1998`) against his published answer and OpenCV's,
//! and on synthetic views with exact answers.

use nalgebra::{Matrix3, Vector3};
use std::path::PathBuf;
use vbhas_calib::{
    calibrate_plane, nearest_rotation, parse_points, CalibError, Camera, Distortion, Intrinsics,
    Pose, ZhangOptions,
};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/calib/zhang1998")
        .join(name)
}

fn read_points(name: &str) -> Vec<[f64; 2]> {
    let text = std::fs::read_to_string(fixture(name)).expect("fixture");
    parse_points(&text).expect("parses")
}

fn zhang_data() -> (Vec<[f64; 2]>, Vec<Vec<[f64; 2]>>) {
    let model = read_points("Model.txt");
    let views = (1..=5)
        .map(|i| read_points(&format!("data{i}.txt")))
        .collect();
    (model, views)
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Angle between two rotations, degrees.
fn angle_deg(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let c = ((a.transpose() * b).trace() - 1.0) / 2.0;
    c.clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn zhang_fixture_format() {
    let (model, views) = zhang_data();
    assert_eq!(model.len(), 256);
    for v in &views {
        assert_eq!(v.len(), 256);
    }
    // First line of Model.txt: the corners of the first square, inches.
    assert_eq!(model[0], [0.0, -0.5]);
    assert_eq!(model[1], [0.5, -0.5]);
    assert_eq!(model[2], [0.5, 0.0]);
    assert_eq!(model[3], [0.0, 0.0]);
}

/// Issue 4 item 2: zero skew, k1 k2 (OpenCV's default model).
#[test]
fn zhang_data_matches_published_answer() {
    let (model, views) = zhang_data();
    let r = calibrate_plane(&model, &views, &ZhangOptions::default()).unwrap();
    let k = r.intrinsics;
    let d = r.distortion;
    eprintln!(
        "fx {:.4} fy {:.4} cx {:.4} cy {:.4} skew {} k1 {:.6} k2 {:.6} rms {:.5} px, \
         views {:?}, {} iterations, converged {}",
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        k.skew,
        d.k1,
        d.k2,
        r.rms_px,
        r.view_rms_px,
        r.iterations,
        r.converged
    );
    assert!(r.converged);
    // OpenCV 5 gets 0.3369 px on the same model.
    assert!(r.rms_px <= 0.337, "rms {}", r.rms_px);
    assert!(r.rms_px > 0.3, "rms {} suspiciously low", r.rms_px);
    assert_eq!(k.skew, 0.0);
    // Zhang's published answer.
    assert!(rel(k.fx, 832.5) < 1e-3, "fx {}", k.fx);
    assert!(rel(k.fy, 832.53) < 1e-3, "fy {}", k.fy);
    assert!((k.cx - 303.959).abs() < 1.0, "cx {}", k.cx);
    assert!((k.cy - 206.585).abs() < 1.0, "cy {}", k.cy);
    assert!(rel(d.k1, -0.228601) < 0.02, "k1 {}", d.k1);
    assert!(rel(d.k2, 0.190353) < 0.02, "k2 {}", d.k2);
    // OpenCV's numbers: fx 832.207, fy 832.243, cx 304.068, cy 206.372.
    assert!((k.fx - 832.207).abs() < 0.05 && (k.fy - 832.243).abs() < 0.05);
    assert!((k.cx - 304.068).abs() < 0.05 && (k.cy - 206.372).abs() < 0.05);
    assert!((d.k1 + 0.22853).abs() < 2e-4 && (d.k2 - 0.19101).abs() < 2e-3);
    // Pose of image 1.
    let published = nearest_rotation(&Matrix3::new(
        0.992759, -0.026319, 0.117201, 0.0139247, 0.994339, 0.105341, -0.11931, -0.102947, 0.987505,
    ));
    let pose = r.poses[0];
    let angle = angle_deg(&pose.rotation(), &published);
    let dt = (pose.t - Vector3::new(-3.84019, 3.65164, 12.791)).norm();
    eprintln!(
        "image 1: rotation off by {angle:.4} deg, t off by {dt:.4} in; t = [{:.5}, {:.5}, {:.5}]",
        pose.t.x, pose.t.y, pose.t.z
    );
    assert!(angle < 0.5, "rotation of image 1 off by {angle} deg");
    assert!(dt < 0.05, "translation of image 1 off by {dt} in");
}

/// Zhang's full model with skew γ reproduces his published numbers to the
/// digits he gave.
#[test]
fn zhang_data_with_skew() {
    let (model, views) = zhang_data();
    let options = ZhangOptions {
        estimate_skew: true,
        ..ZhangOptions::default()
    };
    let r = calibrate_plane(&model, &views, &options).unwrap();
    let k = r.intrinsics;
    eprintln!(
        "skew model: fx {:.4} fy {:.4} cx {:.4} cy {:.4} skew {:.4} k1 {:.6} k2 {:.6} rms {:.5}",
        k.fx, k.fy, k.cx, k.cy, k.skew, r.distortion.k1, r.distortion.k2, r.rms_px
    );
    assert!(r.converged);
    assert!(r.rms_px <= 0.337);
    assert!((k.fx - 832.5).abs() < 0.01 && (k.fy - 832.53).abs() < 0.01);
    assert!((k.cx - 303.959).abs() < 0.01 && (k.cy - 206.585).abs() < 0.01);
    assert!((k.skew - 0.204494).abs() < 0.005, "skew {}", k.skew);
    assert!(
        (r.distortion.k1 + 0.228601).abs() < 2e-5,
        "k1 {}",
        r.distortion.k1
    );
    assert!(
        (r.distortion.k2 - 0.190353).abs() < 1e-4,
        "k2 {}",
        r.distortion.k2
    );
}

// ---- synthetic -----------------------------------------------------------

fn truth(skew: f64) -> (Intrinsics, Distortion) {
    (
        Intrinsics {
            fx: 812.0,
            fy: 798.0,
            cx: 331.0,
            cy: 236.5,
            skew,
        },
        Distortion {
            k1: -0.21,
            k2: 0.12,
            ..Distortion::NONE
        },
    )
}

/// A 9×7 grid of unit squares, centred, seen from 10 tilted poses.
fn synthetic(k: Intrinsics, d: Distortion, noise_px: f64) -> (Vec<[f64; 2]>, Vec<Vec<[f64; 2]>>) {
    let model: Vec<[f64; 2]> = (0..7)
        .flat_map(|j| (0..9).map(move |i| [i as f64 - 4.0, j as f64 - 3.0]))
        .collect();
    // Deterministic Gaussian noise (xorshift + Box–Muller).
    let mut state = 0x9E37_79B9_7F4A_7C15_u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut gauss = move || {
        let (a, b) = (uniform(), uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    let views = (0..10)
        .map(|v| {
            let a = v as f64;
            let pose = Pose {
                rvec: Vector3::new(
                    0.45 * (0.9 * a).sin(),
                    0.4 * (1.3 * a + 0.5).cos(),
                    0.3 * (0.7 * a).sin(),
                ),
                t: Vector3::new(0.6 * (a * 1.1).sin(), 0.4 * (a * 0.8).cos(), 13.0 + a * 0.4),
            };
            let cam = Camera {
                intrinsics: k,
                distortion: d,
                pose,
            };
            model
                .iter()
                .map(|p| {
                    let [u, v] = cam.project(&Vector3::new(p[0], p[1], 0.0)).unwrap();
                    [u + noise_px * gauss(), v + noise_px * gauss()]
                })
                .collect()
        })
        .collect();
    (model, views)
}

#[test]
fn synthetic_views_recover_the_camera_exactly() {
    for (skew, estimate_skew) in [(0.0, false), (1.5, true)] {
        let (k, d) = truth(skew);
        let (model, views) = synthetic(k, d, 0.0);
        let options = ZhangOptions {
            estimate_skew,
            ..ZhangOptions::default()
        };
        let r = calibrate_plane(&model, &views, &options).unwrap();
        let e = r.intrinsics;
        assert!(r.converged);
        assert!(r.rms_px < 1e-8, "rms {}", r.rms_px);
        for (got, want) in [
            (e.fx, k.fx),
            (e.fy, k.fy),
            (e.cx, k.cx),
            (e.cy, k.cy),
            (r.distortion.k1, d.k1),
            (r.distortion.k2, d.k2),
        ] {
            assert!(rel(got, want) < 1e-6, "{got} vs {want}");
        }
        assert!((e.skew - skew).abs() < 1e-6 * k.fx, "skew {}", e.skew);
    }
}

#[test]
fn synthetic_views_with_noise_stay_close() {
    let (k, d) = truth(0.0);
    let (model, views) = synthetic(k, d, 0.1);
    let r = calibrate_plane(&model, &views, &ZhangOptions::default()).unwrap();
    let e = r.intrinsics;
    assert!(r.converged);
    // σ per coordinate, so the expected RMS of the 2D error is about √2·σ.
    assert!(r.rms_px > 0.12 && r.rms_px < 0.16, "rms {}", r.rms_px);
    assert!(rel(e.fx, k.fx) < 2e-3 && rel(e.fy, k.fy) < 2e-3, "{e:?}");
    assert!(
        (e.cx - k.cx).abs() < 1.0 && (e.cy - k.cy).abs() < 1.0,
        "{e:?}"
    );
    assert!(rel(r.distortion.k1, d.k1) < 0.02, "k1 {}", r.distortion.k1);
    assert!(rel(r.distortion.k2, d.k2) < 0.1, "k2 {}", r.distortion.k2);
}

// ---- bad input -----------------------------------------------------------

#[test]
fn too_few_views_is_a_clear_error() {
    let (model, views) = zhang_data();
    let e = calibrate_plane(&model, &views[..2], &ZhangOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            CalibError::TooFewViews {
                found: 2,
                need: 3,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(
        e.to_string(),
        "Zhang calibration needs at least 3 views, found 2"
    );
}

#[test]
fn mismatched_point_counts_name_the_view() {
    let (model, mut views) = zhang_data();
    views[3].pop();
    let e = calibrate_plane(&model, &views, &ZhangOptions::default()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "view 3: 255 image points, but the model has 256"
    );
}

#[test]
fn parallel_views_are_degenerate_not_nan() {
    let (k, d) = truth(0.0);
    let model: Vec<[f64; 2]> = (0..6)
        .flat_map(|j| (0..8).map(move |i| [i as f64, j as f64]))
        .collect();
    let views: Vec<Vec<[f64; 2]>> = (0..4)
        .map(|v| {
            let cam = Camera {
                intrinsics: k,
                distortion: d,
                pose: Pose {
                    rvec: Vector3::new(0.2, -0.1, 0.05),
                    t: Vector3::new(-3.0 + v as f64, -2.0, 14.0 + 2.0 * v as f64),
                },
            };
            model
                .iter()
                .map(|p| cam.project(&Vector3::new(p[0], p[1], 0.0)).unwrap())
                .collect()
        })
        .collect();
    let e = calibrate_plane(&model, &views, &ZhangOptions::default()).unwrap_err();
    assert!(matches!(e, CalibError::Degenerate { .. }), "{e}");
    assert!(e.to_string().contains("same orientation"), "{e}");
}

#[test]
fn collinear_model_is_degenerate() {
    let model: Vec<[f64; 2]> = (0..10).map(|i| [i as f64, 2.0 * i as f64]).collect();
    let views = vec![model.clone(), model.clone(), model.clone()];
    let e = calibrate_plane(&model, &views, &ZhangOptions::default()).unwrap_err();
    assert!(e.to_string().contains("collinear"), "{e}");
}

#[test]
fn non_numeric_text_names_line_and_column() {
    let e = parse_points("1 2 3 4\n5 6 x7 8\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "line 2, column 5: expected a number, found 'x7'"
    );
    let e = parse_points("1 2\r\n3\r\n").unwrap_err();
    assert!(e.to_string().contains("odd number of values (3)"), "{e}");
    let e = parse_points("1 NaN\n").unwrap_err();
    assert!(e.to_string().contains("line 1, column 3"), "{e}");
}

#[test]
fn edge_on_view_and_nan_are_named() {
    let (model, mut views) = zhang_data();
    // Every image point of view 2 on one line: the target seen edge-on.
    for (i, p) in views[2].iter_mut().enumerate() {
        *p = [100.0 + i as f64, 200.0 + 0.5 * i as f64];
    }
    let e = calibrate_plane(&model, &views, &ZhangOptions::default()).unwrap_err();
    assert!(matches!(e, CalibError::Degenerate { .. }), "{e}");
    assert!(
        e.to_string().contains("view 2") && e.to_string().contains("edge-on"),
        "{e}"
    );
    let (model, mut views) = zhang_data();
    views[4][17][1] = f64::NAN;
    let e = calibrate_plane(&model, &views, &ZhangOptions::default()).unwrap_err();
    assert_eq!(e.to_string(), "view 4 point 17: coordinate is not finite");
}
