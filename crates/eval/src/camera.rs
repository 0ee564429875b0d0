//! Camera accuracy (DESIGN §6: "reprojection RMS (px)"; issue 3 item 3):
//! the reprojection error of a truth's 3D joints through a calibrated
//! camera against the truth's pixels, and the parameter errors of a camera
//! against a truth camera.

use crate::error::{resolve_range, some_names, EvalError, Result};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use vbhas_motion::camera::Camera;
use vbhas_motion::{CameraTrack, JointState, Points3d, Track2d, Track2dFrame};

/// Parameter errors of a camera against the truth: result − truth, so the
/// sign says which way it is off.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraErrors {
    /// `fx` error, px.
    pub fx_err_px: f64,
    /// `fy` error, px.
    pub fy_err_px: f64,
    /// `fx` error relative to the truth's `fx`.
    pub fx_rel: f64,
    /// Principal point `cx` error, px.
    pub cx_err_px: f64,
    /// Principal point `cy` error, px.
    pub cy_err_px: f64,
    /// Skew error, px.
    pub skew_err_px: f64,
    /// Distortion `[k1, k2, p1, p2, k3]` errors.
    pub dist_err: [f64; 5],
    /// Angle of the rotation `R_result · R_truthᵀ`, degrees.
    pub rotation_err_deg: f64,
    /// Distance between the camera centres `C = −Rᵀ·t`, metres.
    pub centre_err_m: f64,
    /// `centre_err_m` relative to the truth centre's distance from the world
    /// origin (the subject's place in a rendered scene).
    pub centre_rel: f64,
}

/// The camera centre `C = −Rᵀ·t`.
pub fn camera_centre(camera: &Camera) -> Vector3<f64> {
    -(camera.pose.rotation().transpose() * camera.pose.t)
}

/// The angle of rotation `a · bᵀ`, radians in `[0, π]`.
pub fn rotation_angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let d = a * b.transpose();
    // atan2 of the skew part's norm and the trace keeps precision near 0
    // and π, where acos((tr − 1)/2) loses half the digits.
    let s = Vector3::new(
        d[(2, 1)] - d[(1, 2)],
        d[(0, 2)] - d[(2, 0)],
        d[(1, 0)] - d[(0, 1)],
    )
    .norm();
    s.atan2(d.trace() - 1.0)
}

/// `result`'s parameter errors against `truth`.
pub fn camera_errors(truth: &Camera, result: &Camera) -> CameraErrors {
    let (t, r) = (&truth.intrinsics, &result.intrinsics);
    let (dt, dr) = (truth.distortion.to_array(), result.distortion.to_array());
    let ct = camera_centre(truth);
    let centre = (camera_centre(result) - ct).norm();
    CameraErrors {
        fx_err_px: r.fx - t.fx,
        fy_err_px: r.fy - t.fy,
        fx_rel: (r.fx - t.fx) / t.fx,
        cx_err_px: r.cx - t.cx,
        cy_err_px: r.cy - t.cy,
        skew_err_px: r.skew - t.skew,
        dist_err: std::array::from_fn(|i| dr[i] - dt[i]),
        rotation_err_deg: rotation_angle_between(&result.pose.rotation(), &truth.pose.rotation())
            .to_degrees(),
        centre_err_m: centre,
        centre_rel: if ct.norm() > 0.0 {
            centre / ct.norm()
        } else {
            f64::INFINITY
        },
    }
}

/// What [`reprojection`] finds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reprojection {
    /// The truth camera track compared.
    pub camera: String,
    /// Frames compared, `[start, end)` (source frame numbers).
    pub frames: [usize; 2],
    /// (frame, joint) pairs with a 3D point in front of the camera and a
    /// truth pixel.
    pub points: usize,
    /// Pairs skipped: behind the camera.
    pub behind: usize,
    /// RMS reprojection error, px.
    pub rms_px: Option<f64>,
    /// Largest reprojection error, px.
    pub max_px: Option<f64>,
}

/// The reprojection error of `points` (3D truth) through `camera` against
/// the truth pixels of camera `name` in `track` (its only camera when
/// `None`). Joints are matched by name. Both must have the same number of
/// frames, frame `k` of `points` being source frame `track.first_frame + k`;
/// `frames` narrows to source frames `[start, end)` of the track.
///
/// # Errors
/// [`EvalError::NoSuchCamera`], [`EvalError::NoCommonJoints`],
/// [`EvalError::FrameMismatch`], [`EvalError::BadRange`].
pub fn reprojection(
    points: &Points3d,
    track: &Track2d,
    name: Option<&str>,
    camera: &Camera,
    frames: Option<(usize, usize)>,
) -> Result<Reprojection> {
    let cam = pick_track(track, name)?;
    let common: Vec<(usize, usize)> = points
        .joints
        .iter()
        .enumerate()
        .filter_map(|(p, n)| track.joint_index(n).map(|t| (p, t)))
        .collect();
    if common.is_empty() {
        return Err(EvalError::NoCommonJoints {
            truth: some_names(&track.joints),
            result: some_names(&points.joints),
        });
    }
    if points.frames.len() != cam.frames.len() {
        return Err(EvalError::FrameMismatch {
            truth: format!("{} frames of pixels", cam.frames.len()),
            result: format!("{} frames of 3D points", points.frames.len()),
        });
    }
    let (a, b) = resolve_range(frames, track.first_frame, cam.frames.len())?;
    let (mut n, mut behind, mut sum2, mut max) = (0usize, 0usize, 0.0, None::<f64>);
    for k in (a - track.first_frame)..(b - track.first_frame) {
        for &(pj, tj) in &common {
            let (Some(x), Some(t)) = (points.frames[k].positions[pj], cam.frames[k].px[tj]) else {
                continue;
            };
            let Some(p) = camera.project(&Vector3::new(x.x, x.y, x.z)) else {
                behind += 1;
                continue;
            };
            let e2 = (p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2);
            sum2 += e2;
            n += 1;
            max = Some(max.map_or(e2.sqrt(), |m: f64| m.max(e2.sqrt())));
        }
    }
    Ok(Reprojection {
        camera: cam.name.clone(),
        frames: [a, b],
        points: n,
        behind,
        rms_px: (n > 0).then(|| (sum2 / n as f64).sqrt()),
        max_px: max,
    })
}

/// The camera track `name`, or the only one.
fn pick_track<'a>(track: &'a Track2d, name: Option<&str>) -> Result<&'a CameraTrack> {
    let names = || some_names(&track.cameras.iter().map(|c| &c.name).collect::<Vec<_>>());
    match name {
        Some(n) => track.camera(n).ok_or_else(|| EvalError::NoSuchCamera {
            name: n.to_string(),
            side: "truth",
            available: names(),
        }),
        None if track.cameras.len() == 1 => Ok(&track.cameras[0]),
        None => Err(EvalError::invalid(format!(
            "the truth track has {} cameras ({}); say which with a camera name",
            track.cameras.len(),
            names()
        ))),
    }
}

/// What a perfect tracker would report: every joint of `points` projected
/// through `camera`, state `ok` and reliability 1, or `lost` behind the
/// camera. There is no occlusion test (the renderer's truth has one).
pub fn track2d_from_points3d(
    points: &Points3d,
    name: &str,
    camera: &Camera,
    image_size: Option<[u32; 2]>,
) -> Track2d {
    let frames = points
        .frames
        .iter()
        .map(|f| {
            let px: Vec<Option<[f64; 2]>> = f
                .positions
                .iter()
                .map(|p| p.and_then(|x| camera.project(&Vector3::new(x.x, x.y, x.z))))
                .collect();
            Track2dFrame {
                reliability: px
                    .iter()
                    .map(|p| if p.is_some() { 1.0 } else { 0.0 })
                    .collect(),
                state: px
                    .iter()
                    .map(|p| {
                        if p.is_some() {
                            JointState::Ok
                        } else {
                            JointState::Lost
                        }
                    })
                    .collect(),
                px,
            }
        })
        .collect();
    Track2d {
        fps: points.fps,
        first_frame: 0,
        joints: points.joints.clone(),
        cameras: vec![CameraTrack {
            name: name.to_string(),
            image_size,
            frames,
        }],
    }
}
