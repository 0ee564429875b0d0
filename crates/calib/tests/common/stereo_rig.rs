//! A synthetic stereo rig shaped like Bouguet's pair and view pairs of a
//! 9×6 board, shared by the stereo tests and the stereo benchmark.

use super::gauss;
use nalgebra::Vector3;
use vbhas_calib::{calibrate_plane, Camera, Distortion, Intrinsics, Pose, ViewPair, ZhangOptions};

/// Two cameras shaped like Bouguet's pair (640×480, f ≈ 535 px, some
/// barrel distortion), the right one 100 mm to the side and turned 3°.
pub fn rig() -> (Camera, Camera, Pose) {
    let left = Camera {
        intrinsics: Intrinsics {
            fx: 533.0,
            fy: 533.2,
            cx: 341.6,
            cy: 234.3,
            skew: 0.0,
        },
        distortion: Distortion {
            k1: -0.29,
            k2: 0.11,
            ..Distortion::NONE
        },
        pose: Pose::identity(),
    };
    let right = Camera {
        intrinsics: Intrinsics {
            fx: 537.0,
            fy: 536.6,
            cx: 326.5,
            cy: 249.3,
            skew: 0.0,
        },
        distortion: Distortion {
            k1: -0.28,
            k2: 0.09,
            ..Distortion::NONE
        },
        pose: Pose::identity(),
    };
    let rel = Pose {
        rvec: Vector3::new(0.01, -0.05, 0.004),
        t: Vector3::new(-99.8, 1.1, 0.5),
    };
    (left, right, rel)
}

/// A 9×6 board of 30 mm squares seen in 12 poses, 450–650 mm away, with
/// Gaussian pixel noise of σ `noise_px` drawn from `seed`.
#[allow(clippy::type_complexity)]
pub fn board_views(
    left: &Camera,
    right: &Camera,
    rel: &Pose,
    noise_px: f64,
    seed: u64,
) -> (
    Vec<[f64; 2]>,
    Vec<(Vec<[f64; 2]>, Vec<[f64; 2]>)>,
    Vec<Pose>,
) {
    let model: Vec<[f64; 2]> = (0..6)
        .flat_map(|j| (0..9).map(move |i| [30.0 * i as f64 - 120.0, 30.0 * j as f64 - 75.0]))
        .collect();
    let mut noise = gauss(0x57E2_E0C0_FFEE_0001 ^ seed.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let mut views = Vec::new();
    let mut poses = Vec::new();
    for v in 0..12 {
        let a = v as f64;
        let board = Pose {
            rvec: Vector3::new(
                0.4 * (0.9 * a).sin(),
                0.35 * (1.3 * a + 0.5).cos(),
                0.2 * (0.7 * a).sin(),
            ),
            t: Vector3::new(
                50.0 + 25.0 * (1.1 * a).sin(),
                15.0 * (0.8 * a).cos(),
                550.0 + 100.0 * (0.6 * a).sin(),
            ),
        };
        let r_right = rel.rotation() * board.rotation();
        let right_pose = Pose::from_rotation(&r_right, rel.rotation() * board.t + rel.t);
        let mut see = |cam: &Camera, pose: Pose| -> Vec<[f64; 2]> {
            let c = Camera { pose, ..*cam };
            model
                .iter()
                .map(|p| {
                    let [u, v] = c.project(&Vector3::new(p[0], p[1], 0.0)).unwrap();
                    assert!(
                        (0.0..640.0).contains(&u) && (0.0..480.0).contains(&v),
                        "{u} {v}"
                    );
                    [u + noise_px * noise(), v + noise_px * noise()]
                })
                .collect()
        };
        let pl = see(left, board);
        let pr = see(right, right_pose);
        views.push((pl, pr));
        poses.push(board);
    }
    (model, views, poses)
}

/// Each camera calibrated by Zhang on its own views (as `vbhas calib
/// plane` does: zero skew, k1 k2).
pub fn zhang_cameras(model: &[[f64; 2]], views: &[ViewPair]) -> [Camera; 2] {
    let side = |right: bool| {
        let v: Vec<Vec<[f64; 2]>> = views
            .iter()
            .map(|(l, r)| if right { r.clone() } else { l.clone() })
            .collect();
        let z = calibrate_plane(model, &v, &ZhangOptions::default()).unwrap();
        Camera {
            intrinsics: z.intrinsics,
            distortion: z.distortion,
            pose: Pose::identity(),
        }
    };
    [side(false), side(true)]
}
