//! Chessboard detection (issue 4, item 4): Bouguet's real images, synthetic
//! views through a distorted camera with exact corners, and how detection
//! fails.

use nalgebra::{Matrix3, Vector3};
use std::path::PathBuf;
use vbhas_calib::{
    calibrate_plane, detect_chessboard, homography, read_gray, rotation_from_vector, BoardSize,
    CalibError, Camera, DetectParams, Distortion, GrayImage32, Intrinsics, Pose, ZhangOptions,
};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/calib/bouguet")
        .join(name)
}

const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };

/// RMS distance, px, between the corners and the model mapped by the
/// homography fitted to them.
fn homography_rms_px(model: &[[f64; 2]], corners: &[[f64; 2]]) -> f64 {
    let h = homography(model, corners, 0).unwrap();
    let sum: f64 = model
        .iter()
        .zip(corners)
        .map(|(m, c)| {
            let p = h * Vector3::new(m[0], m[1], 1.0);
            (p.x / p.z - c[0]).powi(2) + (p.y / p.z - c[1]).powi(2)
        })
        .sum();
    (sum / model.len() as f64).sqrt()
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

#[test]
fn bouguet_images_give_54_corners_in_a_consistent_order() {
    let model = BOARD.model_points(1.0);
    for name in ["left01.jpg", "left02.jpg", "right02.jpg"] {
        let img = read_gray(&fixture(name)).unwrap();
        let found = detect_chessboard(&img, BOARD, &DetectParams::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let c = &found.corners;
        assert_eq!(c.len(), 54, "{name}");
        // Every step along a row goes the way of the board's x axis, every
        // step down a column the way of its y axis; x × y > 0 (u right, v
        // down) and x points towards the lower right rather than the upper
        // left.
        let (mut x, mut y) = ([0.0; 2], [0.0; 2]);
        for r in 0..BOARD.rows {
            let d = sub(c[r * BOARD.cols + BOARD.cols - 1], c[r * BOARD.cols]);
            x = [x[0] + d[0], x[1] + d[1]];
        }
        for k in 0..BOARD.cols {
            let d = sub(c[(BOARD.rows - 1) * BOARD.cols + k], c[k]);
            y = [y[0] + d[0], y[1] + d[1]];
        }
        assert!(x[0] * y[1] - x[1] * y[0] > 0.0, "{name}: x {x:?} y {y:?}");
        assert!(x[0] + x[1] > 0.0, "{name}: x {x:?} points up-left");
        for r in 0..BOARD.rows {
            for k in 0..BOARD.cols {
                let p = c[r * BOARD.cols + k];
                if k + 1 < BOARD.cols {
                    let d = sub(c[r * BOARD.cols + k + 1], p);
                    let along = d[0] * x[0] + d[1] * x[1];
                    assert!(
                        along > 0.8 * norm(d) * norm(x),
                        "{name}: row {r} step {k}: {d:?}"
                    );
                }
                if r + 1 < BOARD.rows {
                    let d = sub(c[(r + 1) * BOARD.cols + k], p);
                    let along = d[0] * y[0] + d[1] * y[1];
                    assert!(
                        along > 0.8 * norm(d) * norm(y),
                        "{name}: column {k} step {r}: {d:?}"
                    );
                }
            }
        }
        // A plane seen through Bouguet's barrel-distorted lenses: a
        // homography explains the corners to 0.9 to 1.7 px; a swapped or
        // misplaced corner would cost tens.
        let rms = homography_rms_px(&model, c);
        eprintln!(
            "{name}: {} corners, homography rms {rms:.3} px, {} candidates, window {}",
            c.len(),
            found.candidates,
            found.subpix_half_window_px
        );
        assert!(rms < 3.0, "{name}: homography rms {rms:.3} px");
    }
}

#[test]
fn a_wrong_board_size_is_not_found_and_says_what_was() {
    let img = read_gray(&fixture("left01.jpg")).unwrap();
    let small = BoardSize { cols: 8, rows: 6 };
    let e = detect_chessboard(&img, small, &DetectParams::default()).unwrap_err();
    assert!(matches!(e, CalibError::BoardNotFound { .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains("no 8x6 chessboard found"), "{msg}");
    assert!(msg.contains("9x6"), "{msg}");
}

#[test]
fn unreadable_and_undecodable_files_name_the_file() {
    let e = read_gray(&fixture("no-such.jpg")).unwrap_err().to_string();
    assert!(e.contains("no-such.jpg"), "{e}");
    let e = read_gray(&fixture("README.txt")).unwrap_err().to_string();
    assert!(
        e.contains("README.txt") && e.contains("cannot decode"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------
// Synthetic views: a 9x6 board rendered through a distorted camera.

/// Deterministic noise: splitmix64 and Box–Muller.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

const W: u32 = 640;
const H: u32 = 480;
/// Square side, m.
const SQUARE: f64 = 0.03;
/// Supersampling per axis for pixels an edge crosses.
const SUPERSAMPLE: usize = 8;
/// Image noise σ, grey levels of [0, 1].
const NOISE: f64 = 0.01;

fn true_camera() -> (Intrinsics, Distortion) {
    (
        Intrinsics {
            fx: 455.0,
            fy: 452.0,
            cx: 322.5,
            cy: 236.8,
            skew: 0.0,
        },
        Distortion {
            k1: -0.26,
            k2: 0.09,
            ..Distortion::NONE
        },
    )
}

/// Board albedo at board point (X, Y), m: 10x7 squares around the inner
/// corners, a white margin, then a darker background.
fn albedo(x: f64, y: f64) -> f64 {
    let (i, j) = ((x / SQUARE).floor() + 1.0, (y / SQUARE).floor() + 1.0);
    let inside = (0.0..10.0).contains(&i) && (0.0..7.0).contains(&j);
    let margin =
        (-1.5 * SQUARE..9.5 * SQUARE).contains(&x) && (-1.5 * SQUARE..6.5 * SQUARE).contains(&y);
    if inside {
        if (i + j) as i64 % 2 == 0 {
            0.08
        } else {
            0.92
        }
    } else if margin {
        0.92
    } else {
        0.35
    }
}

/// One rendered view and its exact corners.
fn render(camera: &Camera, noise: f64, seed: u64) -> (GrayImage32, Vec<[f64; 2]>) {
    render_lit(camera, noise, seed, 0.4)
}

/// [`render`] with the light falling to `dimmest` (of the brightest) at the
/// top left.
fn render_lit(
    camera: &Camera,
    noise: f64,
    seed: u64,
    dimmest: f64,
) -> (GrayImage32, Vec<[f64; 2]>) {
    let k = camera.intrinsics;
    let rot = camera.pose.rotation();
    let rt = rot.transpose();
    let t = camera.pose.t;
    let rt_t = rt * t;
    // The board point seen at pixel (u, v).
    let board_at = |u: f64, v: f64| -> [f64; 2] {
        let [xd, yd] = k.to_normalised(u, v);
        let [x, y] = camera.distortion.undistort(xd, yd).unwrap();
        let d = rt * Vector3::new(x, y, 1.0);
        let lambda = rt_t.z / d.z;
        let p = lambda * d - rt_t;
        [p.x, p.y]
    };
    let (w, h) = (W as usize, H as usize);
    // Board points at pixel centres, with a one-pixel border for the
    // central differences that map sub-pixel offsets.
    let (mw, mh) = (w + 2, h + 2);
    let mut map = vec![[0.0; 2]; mw * mh];
    for y in 0..mh {
        for x in 0..mw {
            map[y * mw + x] = board_at(x as f64 - 1.0, y as f64 - 1.0);
        }
    }
    let mut rng = Rng(seed);
    let mut img = GrayImage32::new(W, H);
    for y in 0..h {
        for x in 0..w {
            let at = |dx: usize, dy: usize| map[(y + dy) * mw + x + dx];
            let c = at(1, 1);
            let du = [
                (at(2, 1)[0] - at(0, 1)[0]) / 2.0,
                (at(2, 1)[1] - at(0, 1)[1]) / 2.0,
            ];
            let dv = [
                (at(1, 2)[0] - at(1, 0)[0]) / 2.0,
                (at(1, 2)[1] - at(1, 0)[1]) / 2.0,
            ];
            let sample =
                |a: f64, b: f64| albedo(c[0] + a * du[0] + b * dv[0], c[1] + a * du[1] + b * dv[1]);
            let corners = [
                sample(-0.5, -0.5),
                sample(0.5, -0.5),
                sample(-0.5, 0.5),
                sample(0.5, 0.5),
                sample(0.0, 0.0),
            ];
            let a = if corners.iter().all(|&v| v == corners[0]) {
                corners[0]
            } else {
                let n = SUPERSAMPLE;
                let mut s = 0.0;
                // A sheared lattice: n² samples with n² distinct x and
                // distinct y offsets, so an edge near the pixel axes is not
                // quantised to 1/n of a pixel as a square lattice would.
                let nn = (n * n) as f64;
                for i in 0..n {
                    for j in 0..n {
                        let a = ((i * n + j) as f64 + 0.5) / nn - 0.5;
                        let b = ((j * n + i) as f64 + 0.5) / nn - 0.5;
                        s += sample(a, b);
                    }
                }
                s / (n * n) as f64
            };
            // Light falls off from the bottom right to the top left.
            let light = dimmest
                + (1.0 - dimmest) * (x as f64 + 0.5 * y as f64) / (w as f64 + 0.5 * h as f64);
            let v = (a * light + noise * rng.gauss()).clamp(0.0, 1.0);
            // 8-bit, as a camera gives.
            img.put_pixel(
                x as u32,
                y as u32,
                image::Luma([((v * 255.0).round() / 255.0) as f32]),
            );
        }
    }
    let truth = BOARD
        .model_points(SQUARE)
        .iter()
        .map(|m| camera.project(&Vector3::new(m[0], m[1], 0.0)).unwrap())
        .collect();
    (img, truth)
}

/// Ten poses of the board: tilted up to about 35° about varied axes, turned
/// in the image plane, and placed over the whole image.
fn poses() -> Vec<Pose> {
    let centre = Vector3::new(4.0 * SQUARE, 2.5 * SQUARE, 0.0);
    // (tilt axis angle in the image, tilt, in-plane turn, x, y, z of centre)
    let spec: [(f64, f64, f64, f64, f64, f64); 10] = [
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.42),
        (0.0, 30.0, 5.0, -0.09, -0.06, 0.40),
        (90.0, 30.0, -8.0, 0.09, 0.06, 0.40),
        (45.0, 35.0, 10.0, -0.10, 0.07, 0.42),
        (135.0, 30.0, -12.0, 0.10, -0.07, 0.40),
        (180.0, 25.0, 3.0, 0.12, 0.0, 0.42),
        (270.0, 25.0, -4.0, 0.0, -0.09, 0.42),
        (20.0, 20.0, 15.0, -0.12, 0.08, 0.45),
        (200.0, 35.0, -15.0, 0.10, 0.08, 0.40),
        (300.0, 20.0, 20.0, -0.11, -0.08, 0.44),
    ];
    spec.iter()
        .map(|&(axis_deg, tilt_deg, turn_deg, x, y, z)| {
            let a = axis_deg.to_radians();
            let tilt = rotation_from_vector(
                &(Vector3::new(a.cos(), a.sin(), 0.0) * tilt_deg.to_radians()),
            );
            let turn = rotation_from_vector(&Vector3::new(0.0, 0.0, turn_deg.to_radians()));
            let r: Matrix3<f64> = tilt * turn;
            let t = Vector3::new(x, y, z) - r * centre;
            Pose::from_rotation(&r, t)
        })
        .collect()
}

/// What the ten synthetic views give: corner RMS against the truth, px,
/// and the relative error of each parameter of Zhang's calibration from
/// the detected corners.
struct SyntheticRun {
    corner_rms_px: f64,
    errors: [(&'static str, f64); 6],
    /// Largest error of the radial displacement over the image, relative
    /// to the largest displacement (the lens as a whole).
    lens_rel: f64,
}

fn synthetic_run(noise: f64, params: &DetectParams) -> SyntheticRun {
    let (intrinsics, distortion) = true_camera();
    let mut views = Vec::new();
    let mut sq = 0.0;
    let mut n = 0usize;
    for (i, pose) in poses().into_iter().enumerate() {
        let camera = Camera {
            intrinsics,
            distortion,
            pose,
        };
        let (img, truth) = render(&camera, noise, 1000 + i as u64);
        let found =
            detect_chessboard(&img, BOARD, params).unwrap_or_else(|e| panic!("view {i}: {e}"));
        let mut view_sq = 0.0;
        let mut worst: f64 = 0.0;
        for (c, t) in found.corners.iter().zip(&truth) {
            let e2 = (c[0] - t[0]).powi(2) + (c[1] - t[1]).powi(2);
            view_sq += e2;
            worst = worst.max(e2.sqrt());
        }
        eprintln!(
            "noise {noise}: view {i}: rms {:.4} px, max {worst:.4} px, window {}",
            (view_sq / truth.len() as f64).sqrt(),
            found.subpix_half_window_px
        );
        // Same order as the truth: the model's x runs right in every view.
        assert!(
            worst < 0.5,
            "view {i}: worst corner {worst:.3} px from truth"
        );
        sq += view_sq;
        n += truth.len();
        views.push(found.corners);
    }
    let corner_rms_px = (sq / n as f64).sqrt();
    let result = calibrate_plane(
        &BOARD.model_points(SQUARE),
        &views,
        &ZhangOptions::default(),
    )
    .unwrap();
    let k = result.intrinsics;
    let d = result.distortion;
    let rel = |got: f64, want: f64| (got - want).abs() / want.abs();
    let errors = [
        ("fx", rel(k.fx, intrinsics.fx)),
        ("fy", rel(k.fy, intrinsics.fy)),
        ("cx", rel(k.cx, intrinsics.cx)),
        ("cy", rel(k.cy, intrinsics.cy)),
        ("k1", rel(d.k1, distortion.k1)),
        ("k2", rel(d.k2, distortion.k2)),
    ];
    let r_max = {
        let [x, y] = intrinsics.to_normalised(0.0, 0.0);
        x.hypot(y)
    };
    let disp = |k1: f64, k2: f64, r: f64| r * (k1 * r * r + k2 * r.powi(4));
    let lens_err = (0..=100)
        .map(|i| {
            let r = r_max * i as f64 / 100.0;
            (disp(d.k1, d.k2, r) - disp(distortion.k1, distortion.k2, r)).abs()
        })
        .fold(0.0, f64::max);
    let lens_rel = lens_err / disp(distortion.k1, distortion.k2, r_max).abs();
    eprintln!(
        "noise {noise}: corner rms {corner_rms_px:.4} px; zhang rms {:.4} px; relative errors \
         {:?}; lens displacement {:.4} %",
        result.rms_px,
        errors.map(|(n, e)| format!("{n} {:.4} %", 100.0 * e)),
        100.0 * lens_rel
    );
    SyntheticRun {
        corner_rms_px,
        errors,
        lens_rel,
    }
}

#[test]
fn synthetic_views_give_exact_corners_and_a_zhang_calibration() {
    // With image noise σ = 0.01 (2.6 grey levels): the 0.05 px and
    // 0.2 % hold for the corners, K and k1. k2 is the term the ten views
    // determine least: its error is mostly the noise draw (0.10 % to
    // 0.65 % over seeds 1000…5000, 0.42 % with this one), so it is held
    // to 1 % here and to the 0.2 % without noise below.
    let run = synthetic_run(NOISE, &DetectParams::default());
    assert!(
        run.corner_rms_px < 0.05,
        "corner rms {:.4} px",
        run.corner_rms_px
    );
    for (name, e) in run.errors {
        let limit = if name == "k2" { 1e-2 } else { 2e-3 };
        assert!(e < limit, "{name}: relative error {:.4} %", 100.0 * e);
    }
    assert!(run.lens_rel < 2e-3, "lens {:.4} %", 100.0 * run.lens_rel);
}

#[test]
fn noise_free_synthetic_views_give_every_parameter_within_0_2_percent() {
    // Anti-aliased, distorted and unevenly lit as above, without noise:
    // what is left is the detector's own bias.
    let run = synthetic_run(0.0, &DetectParams::default());
    assert!(
        run.corner_rms_px < 0.03,
        "corner rms {:.4} px",
        run.corner_rms_px
    );
    for (name, e) in run.errors {
        assert!(e < 2e-3, "{name}: relative error {:.4} %", 100.0 * e);
    }
    // The same views refined exactly as OpenCV's cornerSubPix does (no
    // smoothing, squared weights, no light correction): why the defaults
    // depart from it.
    let opencv = DetectParams {
        subpix_sigma_px: 0.0,
        subpix_squared_weights: true,
        subpix_light_correction: false,
        ..DetectParams::default()
    };
    let like = synthetic_run(0.0, &opencv);
    assert!(
        like.corner_rms_px > 1.5 * run.corner_rms_px,
        "OpenCV-like {:.4} px, ours {:.4} px",
        like.corner_rms_px,
        run.corner_rms_px
    );
}

#[test]
fn bouguet_stereo_pair_is_ordered_alike() {
    // left02.jpg and right02.jpg see one board from cameras 100 mm apart
    // side by side (Bouguet: T = (−99.8, 1.1, 0.05) mm, nearly parallel):
    // corner k of one image is corner k of the other when their rows (v)
    // agree to a few pixels. The board stands on end, where a "most to the
    // right" rule gave the two images opposite orders.
    let detect = |name: &str| {
        detect_chessboard(
            &read_gray(&fixture(name)).unwrap(),
            BOARD,
            &DetectParams::default(),
        )
        .unwrap()
        .corners
    };
    let (l, r) = (detect("left02.jpg"), detect("right02.jpg"));
    let dv = |rr: &[[f64; 2]]| {
        l.iter()
            .zip(rr)
            .map(|(a, b)| (a[1] - b[1]).abs())
            .sum::<f64>()
            / l.len() as f64
    };
    let reversed: Vec<[f64; 2]> = r.iter().rev().copied().collect();
    let (same, flipped) = (dv(&r), dv(&reversed));
    eprintln!("left02/right02: mean |Δv| {same:.1} px as ordered, {flipped:.1} px reversed");
    assert!(
        same < 0.25 * flipped,
        "|Δv| {same:.1} px, reversed {flipped:.1} px"
    );
}

#[test]
fn turned_boards_in_steep_light_keep_their_order() {
    let (intrinsics, distortion) = true_camera();
    let centre = Vector3::new(4.0 * SQUARE, 2.5 * SQUARE, 0.0);
    // Turned in the image, tilted 30°, lit from 12 % to 100 %. The model's x
    // runs at about the turn angle; the order is the truth's own while that
    // points towards the lower right (cos + sin > 0), else reversed.
    for (turn_deg, seed) in [(60.0f64, 21), (-30.0, 22), (-60.0, 23), (100.0, 24)] {
        let turn = rotation_from_vector(&Vector3::new(0.0, 0.0, turn_deg.to_radians()));
        let tilt = rotation_from_vector(&Vector3::new(30f64.to_radians(), 0.0, 0.0));
        let r = tilt * turn;
        let t = Vector3::new(0.0, 0.0, 0.45) - r * centre;
        let camera = Camera {
            intrinsics,
            distortion,
            pose: Pose::from_rotation(&r, t),
        };
        let (img, mut truth) = render_lit(&camera, NOISE, seed, 0.12);
        let a = turn_deg.to_radians();
        if a.cos() + a.sin() < 0.0 {
            truth.reverse();
        }
        let found = detect_chessboard(&img, BOARD, &DetectParams::default())
            .unwrap_or_else(|e| panic!("turn {turn_deg}°: {e}"));
        let worst = found
            .corners
            .iter()
            .zip(&truth)
            .map(|(c, t)| norm(sub(*c, *t)))
            .fold(0.0, f64::max);
        assert!(worst < 0.2, "turn {turn_deg}°: worst corner {worst:.3} px");
    }
}

#[test]
fn an_image_without_a_board_is_not_found() {
    let (intrinsics, distortion) = true_camera();
    // Turned away until the board leaves the image: background and noise.
    let pose = Pose::from_rotation(&Matrix3::identity(), Vector3::new(2.0, 0.0, 0.5));
    let camera = Camera {
        intrinsics,
        distortion: Distortion::NONE,
        pose,
    };
    let _ = distortion;
    let (img, _) = render(&camera, NOISE, 7);
    let e = detect_chessboard(&img, BOARD, &DetectParams::default()).unwrap_err();
    assert!(matches!(e, CalibError::BoardNotFound { .. }), "{e}");
    assert!(e.to_string().contains("no 9x6 chessboard found"), "{e}");
}

#[test]
fn a_partly_hidden_board_is_not_found() {
    let (intrinsics, distortion) = true_camera();
    let camera = Camera {
        intrinsics,
        distortion,
        pose: poses()[0],
    };
    let (mut img, truth) = render(&camera, NOISE, 11);
    // Cover the last column of corners.
    let x0 = truth[BOARD.cols - 2][0] + 10.0;
    for (x, _, p) in img.enumerate_pixels_mut() {
        if x as f64 > x0 {
            p.0[0] = 0.5;
        }
    }
    let e = detect_chessboard(&img, BOARD, &DetectParams::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("largest corner grid found is 8x6, expected 9x6"),
        "{e}"
    );
}
