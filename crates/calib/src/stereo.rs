//! Two calibrated cameras (book 4.3.3, eqs. 4-33…4-38, and the epipolar
//! constraint of 4.2.1.5, eqs. 4-9, 4-10; spec 03-04 §5.5, §6.3; Bouguet's
//! Camera Calibration Toolbox, `go_calib_stereo.m` and `rectify_stereo_pair.m`).
//!
//! - [`relative_pose_from_views`]: Bouguet's initial estimate of the right
//!   camera's pose relative to the left from per-view board poses: per view
//!   `R_i = R_r·R_lᵀ`, `T_i = t_r − R_i·t_l`, then the median of the
//!   rotation vectors and of `T`, component by component.
//! - [`calibrate_stereo`]: that estimate, then Levenberg–Marquardt on the
//!   relative pose, one board pose per view pair (the right camera sees
//!   the board through the relative pose) and, as Bouguet's
//!   `go_calib_stereo.m` does, both cameras' intrinsics and distortion
//!   (the terms each camera's own calibration estimated), on the pixel
//!   reprojection error of both cameras; [`StereoOptions::fix_intrinsics`]
//!   holds the intrinsics at their own calibrations instead (`[O]`).
//! - [`essential_matrix`], [`fundamental_matrix`], [`epipolar_line`],
//!   [`epipolar_distance`]: the epipolar geometry of undistorted pixels.
//! - [`rectify`] and [`rectification_map`]: Bouguet's rectification (each
//!   camera turned by half the relative rotation, then both so that the
//!   baseline is the x axis), one common `K`, and per-pixel source maps as
//!   OpenCV's `initUndistortRectifyMap`; [`rectify_pair`] for two cameras
//!   of one world (the rectified cameras too) and [`remap_into`] to
//!   resample an image through a map.
//! - [`triangulate_linear`] (eqs. 4-35, 4-36: the 2N×3 least squares on
//!   the projection matrices of N ≥ 2 cameras, by SVD) and [`triangulate`]
//!   (then eq. 4-37 by Levenberg–Marquardt with the analytic Jacobian, on
//!   the observed, distorted pixels of every camera).
//!
//! Frames: `right_from_left` maps left-camera coordinates to right-camera
//! ones, `X_r = R·X_l + T`, in the unit of the target.

use crate::lm::{self, LmOptions};
use crate::zhang::{check_view_points, pose_from_homography, Layout};
use crate::{
    d_rotate_d_vector, homography, rotation_from_vector, skew_matrix, vector_from_rotation,
    CalibError, Camera, CameraDocument, Distortion, Intrinsics, Pose, Result,
};
use image::RgbImage;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix3x4, Vector3};

/// Bouguet's initial relative pose: the per-component median of the
/// per-view relative rotation vectors and translations.
///
/// `left[i]` and `right[i]` are the board→camera poses of view pair `i`.
///
/// # Errors
/// [`CalibError::TooFewViews`] without views,
/// [`CalibError::PointCountMismatch`] (views as points) when the counts
/// differ, [`CalibError::NotFinite`] for a non-finite pose.
pub fn relative_pose_from_views(left: &[Pose], right: &[Pose]) -> Result<Pose> {
    if left.is_empty() {
        return Err(CalibError::TooFewViews {
            method: "stereo calibration",
            need: 1,
            found: 0,
        });
    }
    if left.len() != right.len() {
        return Err(CalibError::invalid(format!(
            "stereo calibration: {} left views but {} right views",
            left.len(),
            right.len()
        )));
    }
    let mut oms = Vec::with_capacity(left.len());
    let mut ts = Vec::with_capacity(left.len());
    for (i, (l, r)) in left.iter().zip(right).enumerate() {
        if !l
            .rvec
            .iter()
            .chain(&l.t)
            .chain(&r.rvec)
            .chain(&r.t)
            .all(|v| v.is_finite())
        {
            return Err(CalibError::NotFinite {
                what: "view pose".into(),
                index: i,
            });
        }
        let rel = r.rotation() * l.rotation().transpose();
        ts.push(r.t - rel * l.t);
        oms.push(vector_from_rotation(&rel));
    }
    let median = |vals: &mut Vec<f64>| {
        vals.sort_by(f64::total_cmp);
        let n = vals.len();
        if n % 2 == 1 {
            vals[n / 2]
        } else {
            0.5 * (vals[n / 2 - 1] + vals[n / 2])
        }
    };
    let med = |vs: &[Vector3<f64>]| {
        Vector3::from_fn(|k, _| median(&mut vs.iter().map(|v| v[k]).collect()))
    };
    Ok(Pose {
        rvec: med(&oms),
        t: med(&ts),
    })
}

/// The board→camera poses of a `camera` document's calibration views
/// (`views`, as Zhang's calibration records them; t in metres).
pub fn view_poses(doc: &CameraDocument) -> Vec<Pose> {
    doc.views
        .iter()
        .map(|v| Pose::from_rotation(&Matrix3::from_fn(|i, j| v.r[i][j]), Vector3::from(v.t)))
        .collect()
}

/// One view pair of the target: its points in the left and in the right
/// image, pixels, in the model's order.
pub type ViewPair = (Vec<[f64; 2]>, Vec<[f64; 2]>);

/// Stereo calibration settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoOptions {
    /// Stopping rules of the joint refinement.
    pub lm: LmOptions,
    /// Hold both cameras' intrinsics and distortion at their own
    /// calibrations and refine only the relative pose and the board poses
    /// (`[O]`, this crate's behaviour before the joint refinement). False,
    /// the default, refines them too, as Bouguet's toolbox does.
    pub fix_intrinsics: bool,
}

impl Default for StereoOptions {
    fn default() -> Self {
        StereoOptions {
            lm: LmOptions {
                max_iterations: 200,
                ..LmOptions::default()
            },
            fix_intrinsics: false,
        }
    }
}

/// One standard deviation of the refined parameters, from the
/// Gauss–Newton covariance `σ̂²·(JᵀJ)⁻¹` at the minimum with `σ̂²` the
/// residual variance `|r|²/(m − n)` (Bouguet's toolbox prints three times
/// these). Zero for a parameter that was held fixed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoUncertainty {
    /// Of the relative rotation vector, rad.
    pub rvec: Vector3<f64>,
    /// Of the relative translation, target units.
    pub t: Vector3<f64>,
    /// Of each camera's (left, right) `[fx, fy, cx, cy, skew]`, px.
    pub k: [[f64; 5]; 2],
    /// Of each camera's `[k1, k2, p1, p2, k3]`.
    pub dist: [[f64; 5]; 2],
}

/// A calibrated stereo pair.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoResult {
    /// The left camera, refined (its intrinsics and distortion as given
    /// with [`StereoOptions::fix_intrinsics`]), at the origin of the rig.
    pub left: Camera,
    /// The right camera, refined likewise, its pose `right_from_left`.
    pub right: Camera,
    /// True when the intrinsics and distortion were refined.
    pub intrinsics_refined: bool,
    /// Right camera from left camera, `X_r = R·X_l + T`, target units.
    pub right_from_left: Pose,
    /// Bouguet's initial estimate, before the joint refinement.
    pub initial: Pose,
    /// Board→left-camera pose of each view pair, refined.
    pub board_poses: Vec<Pose>,
    /// Essential matrix `[T]×·R` (target units).
    pub essential: Matrix3<f64>,
    /// Fundamental matrix on undistorted pixels, `x_rᵀ·F·x_l = 0`, unit
    /// Frobenius norm.
    pub fundamental: Matrix3<f64>,
    /// RMS reprojection error over both cameras, px.
    pub rms_px: f64,
    /// RMS of the left camera alone, px.
    pub rms_left_px: f64,
    /// RMS of the right camera alone, px.
    pub rms_right_px: f64,
    /// Mean distance of the right undistorted pixels from the epipolar
    /// lines of the left ones, px.
    pub epipolar_mean_px: f64,
    /// Largest such distance, px.
    pub epipolar_max_px: f64,
    /// RMS distance between each board point triangulated from its two
    /// pixels ([`triangulate`]) and the point placed by its refined board
    /// pose, target units.
    pub triangulation_rms: f64,
    /// Standard deviations of the refined parameters; `None` when the
    /// problem has no more residuals than parameters or `JᵀJ` is singular.
    pub std: Option<StereoUncertainty>,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// True when the refinement met a stopping rule before its limit.
    pub converged: bool,
}

impl StereoResult {
    /// The baseline `|T|`, target units.
    pub fn baseline(&self) -> f64 {
        self.right_from_left.t.norm()
    }
}

/// How the 2D points spread: `None` when they all coincide, `Some(true)`
/// when they lie on one line (to 1e-6 of their spread), else `Some(false)`.
pub(crate) fn collinear(points: &[[f64; 2]]) -> Option<bool> {
    let m = points.len().max(1) as f64;
    let c = points
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0] / m, a[1] + p[1] / m]);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let tr = sxx + syy;
    if tr.is_nan() || tr <= 0.0 {
        return None;
    }
    Some(sxx * syy - sxy * sxy <= 1e-12 * tr * tr)
}

/// The board→camera pose of one view: homography on undistorted normalised
/// points (Zhang §3.1), then Levenberg–Marquardt on its reprojection error.
fn view_pose(
    camera: &Camera,
    model: &[[f64; 2]],
    pixels: &[[f64; 2]],
    view: usize,
) -> Result<Pose> {
    let normalised = pixels
        .iter()
        .map(|p| {
            let [xd, yd] = camera.intrinsics.to_normalised(p[0], p[1]);
            camera.distortion.undistort(xd, yd).map_err(|e| {
                CalibError::degenerate(format!("view {view}: a pixel cannot be undistorted: {e}"))
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let h = homography(model, &normalised, view)?;
    let unit = Intrinsics {
        fx: 1.0,
        fy: 1.0,
        cx: 0.0,
        cy: 0.0,
        skew: 0.0,
    };
    let start = pose_from_homography(&unit, &h).ok_or_else(|| {
        CalibError::degenerate(format!("view {view}: no pose fits its homography"))
    })?;
    let model3: Vec<Vector3<f64>> = model
        .iter()
        .map(|p| Vector3::new(p[0], p[1], 0.0))
        .collect();
    let p0 = DVector::from_iterator(6, start.rvec.iter().chain(&start.t).copied());
    let (p, _) = lm::minimise(
        p0,
        |p| {
            let cam = Camera {
                pose: Pose {
                    rvec: Vector3::new(p[0], p[1], p[2]),
                    t: Vector3::new(p[3], p[4], p[5]),
                },
                ..*camera
            };
            let rot = cam.pose.rotation();
            let mut r = DVector::zeros(2 * model3.len());
            let mut j = DMatrix::zeros(2 * model3.len(), 6);
            for (k, (x, obs)) in model3.iter().zip(pixels).enumerate() {
                let pr = cam.project_with_rotation(&rot, x)?;
                for a in 0..2 {
                    r[2 * k + a] = pr.pixel[a] - obs[a];
                    for c in 0..3 {
                        j[(2 * k + a, c)] = pr.d_rvec[a][c];
                        j[(2 * k + a, 3 + c)] = pr.d_t[a][c];
                    }
                }
            }
            Some((r, j))
        },
        LmOptions::default(),
    )
    .ok_or_else(|| {
        CalibError::degenerate(format!("view {view}: the board lies behind the camera"))
    })?;
    Ok(Pose {
        rvec: Vector3::new(p[0], p[1], p[2]),
        t: Vector3::new(p[3], p[4], p[5]),
    })
}

/// The parameters each camera's own calibration estimated, read from its
/// values: Zhang's calibration always estimates `k1, k2` and leaves every
/// term it did not estimate at exactly zero (OpenCV's flags do the same),
/// so a zero skew, zero `p1, p2` or zero `k3` stays fixed at zero.
fn free_parameters(camera: &Camera) -> Layout {
    let d = &camera.distortion;
    Layout {
        skew: camera.intrinsics.skew != 0.0,
        tangential: d.p1 != 0.0 || d.p2 != 0.0,
        k3: d.k3 != 0.0,
    }
}

/// The joint problem: `p = [rel rvec, rel t, left camera…, right camera…,
/// (rvec_i, t_i)…]`, the camera blocks present only when the intrinsics
/// move (`free`; each laid out as [`Layout::pack_camera`]).
///
/// Parameters mix pixels, radians, target units and unitless lens terms
/// without rescaling: [`lm::minimise`] damps with Marquardt's `diag(JᵀJ)`,
/// which makes its steps independent of each parameter's unit, and the
/// f64 normal equations of ~100 parameters keep their precision (the
/// noise-free tests recover every intrinsic to 1e-12 relative).
struct Joint<'a> {
    left: &'a Camera,
    right: &'a Camera,
    free: Option<[Layout; 2]>,
    model: &'a [Vector3<f64>],
    views: &'a [ViewPair],
}

impl Joint<'_> {
    /// Columns of the left camera block, the right camera block and the
    /// first board pose.
    fn columns(&self) -> [usize; 3] {
        let [nl, nr] = self
            .free
            .map_or([0, 0], |f| [f[0].n_camera(), f[1].n_camera()]);
        [6, 6 + nl, 6 + nl + nr]
    }

    fn pack(&self, rel: &Pose, boards: &[Pose]) -> DVector<f64> {
        let mut p = Vec::with_capacity(self.columns()[2] + 6 * boards.len());
        p.extend(rel.rvec.iter().chain(&rel.t));
        if let Some([fl, fr]) = &self.free {
            for (f, c) in [(fl, self.left), (fr, self.right)] {
                f.pack_camera(&c.intrinsics, &c.distortion, &mut p);
            }
        }
        for pose in boards {
            p.extend(pose.rvec.iter().chain(&pose.t));
        }
        DVector::from_vec(p)
    }

    /// The left camera at the origin and the right one at the relative
    /// pose, with the intrinsics of `p` (or the fixed ones).
    fn cameras(&self, p: &DVector<f64>) -> [Camera; 2] {
        let [cl, cr, cb] = self.columns();
        let mut left = Camera {
            pose: Pose::identity(),
            ..*self.left
        };
        let mut right = Camera {
            pose: Pose {
                rvec: Vector3::new(p[0], p[1], p[2]),
                t: Vector3::new(p[3], p[4], p[5]),
            },
            ..*self.right
        };
        if let Some([fl, fr]) = &self.free {
            (left.intrinsics, left.distortion) = fl.unpack_camera(&p.as_slice()[cl..cr]);
            (right.intrinsics, right.distortion) = fr.unpack_camera(&p.as_slice()[cr..cb]);
        }
        [left, right]
    }

    fn board(&self, p: &DVector<f64>, v: usize) -> Pose {
        let o = self.columns()[2] + 6 * v;
        Pose {
            rvec: Vector3::new(p[o], p[o + 1], p[o + 2]),
            t: Vector3::new(p[o + 3], p[o + 4], p[o + 5]),
        }
    }

    /// The standard deviations at the minimum `p` whose residuals and
    /// Jacobian are `r`, `j`.
    fn uncertainty(&self, r: &DVector<f64>, j: &DMatrix<f64>) -> Option<StereoUncertainty> {
        let (m, n) = j.shape();
        if m <= n {
            return None;
        }
        let cov = j.tr_mul(j).cholesky()?.inverse() * (r.norm_squared() / (m - n) as f64);
        let sd = |i: usize| cov[(i, i)].max(0.0).sqrt();
        let mut out = StereoUncertainty {
            rvec: Vector3::new(sd(0), sd(1), sd(2)),
            t: Vector3::new(sd(3), sd(4), sd(5)),
            k: [[0.0; 5]; 2],
            dist: [[0.0; 5]; 2],
        };
        if let Some(free) = &self.free {
            let cols = self.columns();
            for (c, f) in free.iter().enumerate() {
                for (q, (intrinsic, i)) in f.slots().into_iter().enumerate() {
                    let v = sd(cols[c] + q);
                    if intrinsic {
                        out.k[c][i] = v;
                    } else {
                        out.dist[c][i] = v;
                    }
                }
            }
        }
        Some(out)
    }

    /// Residuals (left u v, right u v per point, view by view) and their
    /// Jacobian.
    fn residuals(&self, p: &DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let m = 4 * self.model.len() * self.views.len();
        let mut r = DVector::zeros(m);
        let mut j = DMatrix::zeros(m, p.len());
        let [left, rel] = self.cameras(p);
        let [cl, cr, _] = self.columns();
        let rel_rot = rel.pose.rotation();
        let mut row = 0;
        for (v, (pl, pr)) in self.views.iter().enumerate() {
            let o = self.columns()[2] + 6 * v;
            let board = self.board(p, v);
            let cam_l = Camera {
                pose: board,
                ..left
            };
            let rot = board.rotation();
            for (k, x) in self.model.iter().enumerate() {
                let a = cam_l.project_with_rotation(&rot, x)?;
                for c in 0..2 {
                    r[row + c] = a.pixel[c] - pl[k][c];
                    for q in 0..3 {
                        j[(row + c, o + q)] = a.d_rvec[c][q];
                        j[(row + c, o + 3 + q)] = a.d_t[c][q];
                    }
                }
                // The right camera sees X_l = R_i·X + t_i through the relative pose.
                let xl = rot * x + board.t;
                let b = rel.project_with_rotation(&rel_rot, &xl)?;
                // ∂u/∂X_l = (∂u/∂X_r)·R_rel; ∂X_l/∂rvec_i, ∂X_l/∂t_i = I.
                let du_dxr = nalgebra::Matrix2x3::from_fn(|a, c| b.d_t[a][c]);
                let du_dxl = du_dxr * rel_rot;
                let du_drv = du_dxl * d_rotate_d_vector(&board.rvec, &rot, x);
                for c in 0..2 {
                    let rr = row + 2 + c;
                    r[rr] = b.pixel[c] - pr[k][c];
                    for q in 0..3 {
                        j[(rr, q)] = b.d_rvec[c][q];
                        j[(rr, 3 + q)] = b.d_t[c][q];
                        j[(rr, o + q)] = du_drv[(c, q)];
                        j[(rr, o + 3 + q)] = du_dxl[(c, q)];
                    }
                }
                if let Some([fl, fr]) = &self.free {
                    fl.fill_jacobian(&a, &mut j, row, cl);
                    fr.fill_jacobian(&b, &mut j, row + 2, cr);
                }
                row += 4;
            }
        }
        Some((r, j))
    }
}

/// Calibrates a stereo pair from view pairs of a planar target `model`
/// (`(X, Y)` on `Z = 0`): `views[i]` holds the model's points in the left
/// and the right image, pixels. `left` and `right` are each camera's own
/// calibration (their poses are ignored); they give each view's board
/// pose and Bouguet's initial relative pose, then Levenberg–Marquardt
/// refines the relative pose, one board pose per pair and, unless
/// [`StereoOptions::fix_intrinsics`], both cameras' intrinsics and
/// distortion (Bouguet's `go_calib_stereo.m`): `fx, fy, cx, cy, k1, k2`
/// always, and the skew, `p1, p2` or `k3` of a camera where they are
/// non-zero (its own calibration estimated them; a zero term stays zero).
///
/// # Errors
/// [`CalibError::TooFewViews`] without views; [`CalibError::TooFewPoints`]
/// below 4 model points; [`CalibError::PointCountMismatch`] when a view
/// does not have one pixel per model point in each image;
/// [`CalibError::NotFinite`]; [`CalibError::Degenerate`] for a collinear
/// model, an edge-on view or a board behind a camera;
/// [`CalibError::Diverged`] when the refinement fails or does not converge
/// or leaves a focal length that is not positive.
pub fn calibrate_stereo(
    left: &Camera,
    right: &Camera,
    model: &[[f64; 2]],
    views: &[ViewPair],
    options: &StereoOptions,
) -> Result<StereoResult> {
    if views.is_empty() {
        return Err(CalibError::TooFewViews {
            method: "stereo calibration",
            need: 1,
            found: 0,
        });
    }
    if model.len() < 4 {
        return Err(CalibError::TooFewPoints {
            view: 0,
            need: 4,
            found: model.len(),
        });
    }
    if let Some(i) = model
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(CalibError::NotFinite {
            what: "model point".into(),
            index: i,
        });
    }
    for (v, (pl, pr)) in views.iter().enumerate() {
        for (side, pts) in [("left", pl), ("right", pr)] {
            check_view_points(pts, model.len(), v, || format!("view {v} {side} point"))?;
        }
    }
    let mut lp = Vec::with_capacity(views.len());
    let mut rp = Vec::with_capacity(views.len());
    for (v, (pl, pr)) in views.iter().enumerate() {
        for (side, pts) in [("left", pl), ("right", pr)] {
            match collinear(pts) {
                None => {
                    return Err(CalibError::degenerate(format!(
                        "view {v}: all {side} image points coincide"
                    )))
                }
                Some(true) => {
                    return Err(CalibError::degenerate(format!(
                        "view {v}: the {side} image points are collinear: the board is seen edge-on"
                    )))
                }
                Some(false) => {}
            }
        }
        lp.push(view_pose(left, model, pl, v)?);
        rp.push(view_pose(right, model, pr, v)?);
    }
    let initial = relative_pose_from_views(&lp, &rp)?;
    let model3: Vec<Vector3<f64>> = model
        .iter()
        .map(|p| Vector3::new(p[0], p[1], 0.0))
        .collect();
    let joint = Joint {
        left,
        right,
        free: (!options.fix_intrinsics).then(|| [free_parameters(left), free_parameters(right)]),
        model: &model3,
        views,
    };
    let diverged = |message: String| CalibError::Diverged {
        method: "stereo refinement",
        message,
    };
    let (p, report) = lm::minimise(
        joint.pack(&initial, &lp),
        |p| joint.residuals(p),
        options.lm,
    )
    .ok_or_else(|| diverged("the initial poses put the board behind a camera".into()))?;
    if !report.converged || p.iter().any(|v| !v.is_finite()) {
        return Err(diverged(format!(
            "{} iterations without meeting a stopping rule",
            report.iterations
        )));
    }
    let [left_cam, right_cam] = joint.cameras(&p);
    for (side, c) in [("left", &left_cam), ("right", &right_cam)] {
        let k = &c.intrinsics;
        if !(k.fx > 0.0 && k.fy > 0.0) {
            return Err(diverged(format!(
                "the refined {side} focal lengths are not positive (fx {}, fy {})",
                k.fx, k.fy
            )));
        }
    }
    let (r, j) = joint
        .residuals(&p)
        .ok_or_else(|| diverged("the refined poses put the board behind a camera".into()))?;
    let std = joint.uncertainty(&r, &j);
    let (mut sl, mut sr) = (0.0, 0.0);
    for chunk in r.as_slice().chunks(4) {
        sl += chunk[0] * chunk[0] + chunk[1] * chunk[1];
        sr += chunk[2] * chunk[2] + chunk[3] * chunk[3];
    }
    let npts = (model.len() * views.len()) as f64;
    let right_from_left = right_cam.pose;
    if right_from_left.t.norm() == 0.0 {
        return Err(CalibError::degenerate(
            "the two cameras coincide (zero baseline)",
        ));
    }
    let board_poses: Vec<Pose> = (0..views.len()).map(|v| joint.board(&p, v)).collect();
    let essential = essential_matrix(&right_from_left);
    let fundamental = fundamental_matrix(
        &left_cam.intrinsics,
        &right_cam.intrinsics,
        &right_from_left,
    )?;
    // Diagnostics: epipolar distances of the undistorted pairs, and the
    // board points triangulated against where the refined poses put them.
    let ideal = |c: &Camera, p: &[f64; 2]| -> Result<[f64; 2]> {
        let [xd, yd] = c.intrinsics.to_normalised(p[0], p[1]);
        let [x, y] = c
            .distortion
            .undistort(xd, yd)
            .map_err(|e| diverged(format!("a refined pixel cannot be undistorted: {e}")))?;
        Ok(c.intrinsics.to_pixel(x, y))
    };
    let (mut epi_sum, mut epi_max, mut tri_sse) = (0.0, 0.0f64, 0.0);
    for ((pl, pr), board) in views.iter().zip(board_poses.iter()) {
        for ((a, b), x) in pl.iter().zip(pr).zip(&model3) {
            let d = epipolar_distance(&fundamental, ideal(&left_cam, a)?, ideal(&right_cam, b)?);
            epi_sum += d;
            epi_max = epi_max.max(d);
            let t = triangulate(&[left_cam, right_cam], &[*a, *b])?;
            tri_sse += (t.point - board.transform(x)).norm_squared();
        }
    }
    Ok(StereoResult {
        left: left_cam,
        right: right_cam,
        intrinsics_refined: joint.free.is_some(),
        right_from_left,
        initial,
        board_poses,
        essential,
        fundamental,
        rms_px: ((sl + sr) / (2.0 * npts)).sqrt(),
        rms_left_px: (sl / npts).sqrt(),
        rms_right_px: (sr / npts).sqrt(),
        epipolar_mean_px: epi_sum / npts,
        epipolar_max_px: epi_max,
        triangulation_rms: (tri_sse / npts).sqrt(),
        std,
        iterations: report.iterations,
        converged: report.converged,
    })
}

/// `E = [T]×·R` of `right_from_left`: `x_rᵀ·E·x_l = 0` for normalised
/// ideal points.
pub fn essential_matrix(right_from_left: &Pose) -> Matrix3<f64> {
    skew_matrix(&right_from_left.t) * right_from_left.rotation()
}

/// `F = K_r⁻ᵀ·E·K_l⁻¹`, scaled to unit Frobenius norm: `x_rᵀ·F·x_l = 0`
/// for undistorted pixels (book eq. 4-9).
///
/// # Errors
/// [`CalibError::Invalid`] for a singular `K` or a zero baseline.
pub fn fundamental_matrix(
    left: &Intrinsics,
    right: &Intrinsics,
    right_from_left: &Pose,
) -> Result<Matrix3<f64>> {
    let kl = left
        .k()
        .try_inverse()
        .ok_or_else(|| CalibError::invalid("the left K is singular"))?;
    let kr = right
        .k()
        .try_inverse()
        .ok_or_else(|| CalibError::invalid("the right K is singular"))?;
    let f = kr.transpose() * essential_matrix(right_from_left) * kl;
    let n = f.norm();
    if !(n > 0.0 && n.is_finite()) {
        return Err(CalibError::invalid(
            "no epipolar geometry without a baseline",
        ));
    }
    Ok(f / n)
}

/// The epipolar line `(a, b, c)`, `a² + b² = 1`, in the right image of the
/// left undistorted pixel `p` (`F·p`; for the left line of a right pixel
/// pass `Fᵀ`). `a·u + b·v + c` is then a signed distance in pixels.
pub fn epipolar_line(f: &Matrix3<f64>, p: [f64; 2]) -> [f64; 3] {
    let l = f * Vector3::new(p[0], p[1], 1.0);
    let n = l.x.hypot(l.y);
    if n > 0.0 {
        [l.x / n, l.y / n, l.z / n]
    } else {
        [0.0, 0.0, 0.0]
    }
}

/// Distance, px, of the right undistorted pixel `q` from the epipolar line
/// of the left undistorted pixel `p` (book eq. 4-10).
pub fn epipolar_distance(f: &Matrix3<f64>, p: [f64; 2], q: [f64; 2]) -> f64 {
    let [a, b, c] = epipolar_line(f, p);
    (a * q[0] + b * q[1] + c).abs()
}

/// Bouguet's rectification of a stereo pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rectification {
    /// Rotation from the left camera frame to the rectified left frame.
    pub r_left: Matrix3<f64>,
    /// Rotation from the right camera frame to the rectified right frame.
    pub r_right: Matrix3<f64>,
    /// The common intrinsics of both rectified images (zero skew).
    pub k: Intrinsics,
    /// Left projection matrix in the rectified left frame, `K·[I | 0]`.
    pub p_left: Matrix3x4<f64>,
    /// Right projection matrix, `K·[I | (B, 0, 0)]` with `B` the signed
    /// baseline along the rectified x axis.
    pub p_right: Matrix3x4<f64>,
}

/// Bouguet's rectification (`rectify_stereo_pair.m`, as OpenCV's
/// `stereoRectify` with zero disparity): each camera turned by half the
/// relative rotation, then both so that the baseline lies along x; one
/// focal length (the smaller `fy` of the two) and one principal point (the
/// mean of the two cameras' principal points mapped into the rectified
/// frame), so corresponding points share their row.
///
/// # Errors
/// [`CalibError::Invalid`] for a zero baseline.
pub fn rectify(
    left: &Intrinsics,
    right: &Intrinsics,
    right_from_left: &Pose,
) -> Result<Rectification> {
    let t = right_from_left.t;
    if t.norm().is_nan() || t.norm() <= 0.0 {
        return Err(CalibError::invalid(
            "rectification needs a non-zero baseline",
        ));
    }
    let r_half = rotation_from_vector(&(-0.5 * right_from_left.rvec));
    let th = r_half * t;
    let uu = Vector3::new(if th.x > 0.0 { 1.0 } else { -1.0 }, 0.0, 0.0);
    let ww = th.cross(&uu);
    let nw = ww.norm();
    let w_rot = if nw > 0.0 {
        rotation_from_vector(&(ww * ((th.x.abs() / th.norm()).clamp(-1.0, 1.0).acos() / nw)))
    } else {
        Matrix3::identity()
    };
    let r_left = w_rot * r_half.transpose();
    let r_right = w_rot * r_half;
    let f = left.fy.min(right.fy);
    // Each camera's principal ray lands, in the rectified image, where its
    // principal point was, on average over the two cameras.
    let centre = |k: &Intrinsics, r: &Matrix3<f64>| {
        let d = r * Vector3::new(0.0, 0.0, 1.0);
        [k.cx - f * d.x / d.z, k.cy - f * d.y / d.z]
    };
    let (cl, cr) = (centre(left, &r_left), centre(right, &r_right));
    let k = Intrinsics {
        fx: f,
        fy: f,
        cx: 0.5 * (cl[0] + cr[0]),
        cy: 0.5 * (cl[1] + cr[1]),
        skew: 0.0,
    };
    let km = k.k();
    let mut p_left = Matrix3x4::zeros();
    p_left.fixed_view_mut::<3, 3>(0, 0).copy_from(&km);
    let b = r_right * t;
    let mut p_right = p_left;
    p_right.set_column(3, &(km * Vector3::new(b.x, 0.0, 0.0)));
    Ok(Rectification {
        r_left,
        r_right,
        k,
        p_left,
        p_right,
    })
}

/// The rectified pixel of an observed (distorted) pixel of `camera`
/// turned by `r_rect` into the frame with intrinsics `k`.
///
/// # Errors
/// [`CalibError::Degenerate`] when the pixel cannot be undistorted or its
/// ray points away from the rectified image.
pub fn rectify_point(
    camera: &Camera,
    r_rect: &Matrix3<f64>,
    k: &Intrinsics,
    pixel: [f64; 2],
) -> Result<[f64; 2]> {
    let [xd, yd] = camera.intrinsics.to_normalised(pixel[0], pixel[1]);
    let [x, y] = camera
        .distortion
        .undistort(xd, yd)
        .map_err(|e| CalibError::degenerate(format!("cannot undistort {pixel:?}: {e}")))?;
    let d = r_rect * Vector3::new(x, y, 1.0);
    if d.z <= 0.0 {
        return Err(CalibError::degenerate(format!(
            "the ray of {pixel:?} points away from the rectified image"
        )));
    }
    Ok(k.to_pixel(d.x / d.z, d.y / d.z))
}

/// Per-pixel source coordinates of a rectified image: `map_x[v·w + u]`,
/// `map_y[v·w + u]` is the observed pixel of `camera` that rectified pixel
/// `(u, v)` shows (NaN where its ray is behind the camera), for resampling
/// as OpenCV's `remap`.
#[derive(Debug, Clone, PartialEq)]
pub struct RectificationMap {
    /// Width of the rectified image, px.
    pub width: u32,
    /// Height of the rectified image, px.
    pub height: u32,
    /// Source u per rectified pixel, row-major.
    pub map_x: Vec<f32>,
    /// Source v per rectified pixel, row-major.
    pub map_y: Vec<f32>,
}

/// The map of `camera` for rectification `r_rect` (one of
/// [`Rectification::r_left`], [`Rectification::r_right`]) and common
/// intrinsics `k`, `size = [width, height]` (OpenCV's
/// `initUndistortRectifyMap`).
pub fn rectification_map(
    camera: &Camera,
    r_rect: &Matrix3<f64>,
    k: &Intrinsics,
    size: [u32; 2],
) -> RectificationMap {
    let [w, h] = size;
    let n = w as usize * h as usize;
    let mut map_x = Vec::with_capacity(n);
    let mut map_y = Vec::with_capacity(n);
    let back = r_rect.transpose();
    let cam = Camera {
        pose: Pose::identity(),
        ..*camera
    };
    for v in 0..h {
        for u in 0..w {
            let [x, y] = k.to_normalised(f64::from(u), f64::from(v));
            let ray = back * Vector3::new(x, y, 1.0);
            match cam.project(&ray) {
                Some([su, sv]) => {
                    map_x.push(su as f32);
                    map_y.push(sv as f32);
                }
                None => {
                    map_x.push(f32::NAN);
                    map_y.push(f32::NAN);
                }
            }
        }
    }
    RectificationMap {
        width: w,
        height: h,
        map_x,
        map_y,
    }
}

/// Writes into `dst` the image `src` resampled through `map` (bilinear,
/// pixel centres at integer coordinates; black where the map points
/// outside `src` or is NaN), as OpenCV's `remap` with `INTER_LINEAR` and a
/// constant border.
///
/// # Errors
/// [`CalibError::Invalid`] when `dst` is not the map's size.
pub fn remap_into(src: &RgbImage, map: &RectificationMap, dst: &mut RgbImage) -> Result<()> {
    if dst.dimensions() != (map.width, map.height) {
        return Err(CalibError::invalid(format!(
            "remap: the map is {}x{} px but the destination {}x{}",
            map.width,
            map.height,
            dst.width(),
            dst.height()
        )));
    }
    let (w, h) = src.dimensions();
    let (wmax, hmax) = ((w as f32) - 1.0, (h as f32) - 1.0);
    for (i, px) in dst.pixels_mut().enumerate() {
        let (x, y) = (map.map_x[i], map.map_y[i]);
        // `!(a && b)` also catches NaN.
        if !(x >= 0.0 && y >= 0.0 && x <= wmax && y <= hmax) {
            *px = image::Rgb([0, 0, 0]);
            continue;
        }
        let (x0, y0) = (x as u32, y as u32);
        let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let (a, b) = (src.get_pixel(x0, y0).0, src.get_pixel(x1, y0).0);
        let (c, d) = (src.get_pixel(x0, y1).0, src.get_pixel(x1, y1).0);
        *px = image::Rgb(std::array::from_fn(|k| {
            let top = f32::from(a[k]) + fx * (f32::from(b[k]) - f32::from(a[k]));
            let bottom = f32::from(c[k]) + fx * (f32::from(d[k]) - f32::from(c[k]));
            (top + fy * (bottom - top)).round().clamp(0.0, 255.0) as u8
        }));
    }
    Ok(())
}

/// Two cameras of one world rectified ([`rectify_pair`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RectifiedPair {
    /// The rectification of the pair.
    pub rectification: Rectification,
    /// The rectified left camera: common `K`, no distortion, turned by
    /// `r_left`, in the same world.
    pub left: Camera,
    /// The rectified right camera.
    pub right: Camera,
}

/// Rectifies two cameras posed in one world (as a `rig` holds them):
/// their relative pose, [`rectify`], and the two rectified pinhole
/// cameras, world→rectified `R = r·R_cam`, `t = r·t_cam`, so that points
/// of the world project to the same row in both.
///
/// # Errors
/// Those of [`rectify`].
pub fn rectify_pair(left: &Camera, right: &Camera) -> Result<RectifiedPair> {
    let (rl, rr) = (left.pose.rotation(), right.pose.rotation());
    let rel_r = rr * rl.transpose();
    let rel = Pose::from_rotation(&rel_r, right.pose.t - rel_r * left.pose.t);
    let rect = rectify(&left.intrinsics, &right.intrinsics, &rel)?;
    let turned = |c: &Camera, r: &Matrix3<f64>| Camera {
        intrinsics: rect.k,
        distortion: Distortion::NONE,
        pose: Pose::from_rotation(&(r * c.pose.rotation()), r * c.pose.t),
    };
    Ok(RectifiedPair {
        rectification: rect,
        left: turned(left, &rect.r_left),
        right: turned(right, &rect.r_right),
    })
}

/// The projection matrix `K·[R | t]` of a camera (no distortion).
pub fn projection_matrix(camera: &Camera) -> Matrix3x4<f64> {
    let mut rt = Matrix3x4::zeros();
    rt.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&camera.pose.rotation());
    rt.set_column(3, &camera.pose.t);
    camera.intrinsics.k() * rt
}

/// The linear triangulation of eqs. 4-35, 4-36, for any number of views:
/// each camera `c` with projection matrix `M^c` and undistorted pixel
/// `(u_c, v_c)` gives two rows `(u_c·M^c_3 − M^c_1)·X = M^c_14 −
/// u_c·M^c_34` (and with `v`); the 2N×3 system is solved by SVD (an
/// algebraic, not a geometric, least squares: E4.34). The book writes it
/// for two cameras; more rows change nothing in the method.
///
/// # Errors
/// [`CalibError::TooFewViews`] for fewer than two views,
/// [`CalibError::Invalid`] when the slices differ in length,
/// [`CalibError::Degenerate`] when the rays are parallel (the system is
/// singular), [`CalibError::NotFinite`] for a non-finite pixel (indexed
/// by view).
pub fn triangulate_linear(
    projections: &[Matrix3x4<f64>],
    pixels: &[[f64; 2]],
) -> Result<Vector3<f64>> {
    check_views(projections.len(), pixels)?;
    let n = pixels.len();
    let mut a = DMatrix::zeros(2 * n, 3);
    let mut b = DVector::zeros(2 * n);
    for (c, (m, p)) in projections.iter().zip(pixels).enumerate() {
        for (k, coord) in p.iter().enumerate() {
            let row = 2 * c + k;
            for j in 0..3 {
                a[(row, j)] = coord * m[(2, j)] - m[(k, j)];
            }
            b[row] = m[(k, 3)] - coord * m[(2, 3)];
        }
    }
    let svd = a.svd(true, true);
    let s = &svd.singular_values;
    if s.min().is_nan() || s.min() <= 1e-12 * s.max() {
        return Err(CalibError::degenerate("the rays are parallel"));
    }
    let x = svd
        .solve(&b, 0.0)
        .map_err(|_| CalibError::degenerate("the rays are parallel"))?;
    Ok(Vector3::new(x[0], x[1], x[2]))
}

/// At least two views, one pixel per camera, all finite.
fn check_views(cameras: usize, pixels: &[[f64; 2]]) -> Result<()> {
    if cameras != pixels.len() {
        return Err(CalibError::invalid(format!(
            "triangulation: {cameras} cameras but {} pixels",
            pixels.len()
        )));
    }
    if cameras < 2 {
        return Err(CalibError::TooFewViews {
            method: "triangulation",
            need: 2,
            found: cameras,
        });
    }
    if let Some(c) = pixels
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(CalibError::NotFinite {
            what: "triangulation pixel of view".into(),
            index: c,
        });
    }
    Ok(())
}

/// A triangulated point.
#[derive(Debug, Clone, PartialEq)]
pub struct Triangulated {
    /// The point in the cameras' world frame.
    pub point: Vector3<f64>,
    /// The linear (eq. 4-36) point it started from.
    pub linear: Vector3<f64>,
    /// Reprojection error in each camera, px (observed pixels).
    pub residual_px: Vec<f64>,
    /// The same for the linear point.
    pub linear_residual_px: Vec<f64>,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
}

impl Triangulated {
    /// RMS over the cameras of [`Triangulated::residual_px`], px.
    pub fn rms_px(&self) -> f64 {
        let n = self.residual_px.len().max(1) as f64;
        (self.residual_px.iter().map(|e| e * e).sum::<f64>() / n).sqrt()
    }
}

fn reprojection(cams: &[Camera], x: &Vector3<f64>, obs: &[[f64; 2]]) -> Option<Vec<f64>> {
    cams.iter()
        .zip(obs)
        .map(|(c, o)| {
            let p = c.project(x)?;
            Some((p[0] - o[0]).hypot(p[1] - o[1]))
        })
        .collect()
}

/// Triangulates the observed (distorted) pixels `pixels[c]` of cameras
/// `cameras[c]` (two or more, one world frame): linear from the undistorted
/// pixels (eq. 4-36), then eq. 4-37's image distance, summed over the
/// cameras, minimised by Levenberg–Marquardt with the analytic 2N×3
/// Jacobian (the book's Newton on eq. 4-38, E4.35) on the observed pixels
/// through each camera's distortion. The book's two-camera case is
/// `triangulate(&[left, right], &[p_l, p_r])`.
///
/// # Errors
/// Those of [`triangulate_linear`]; [`CalibError::Degenerate`] when a
/// pixel cannot be undistorted or the point is behind a camera.
pub fn triangulate(cameras: &[Camera], pixels: &[[f64; 2]]) -> Result<Triangulated> {
    check_views(cameras.len(), pixels)?;
    let ideal = |c: &Camera, p: &[f64; 2]| -> Result<[f64; 2]> {
        let [xd, yd] = c.intrinsics.to_normalised(p[0], p[1]);
        let [x, y] = c
            .distortion
            .undistort(xd, yd)
            .map_err(|e| CalibError::degenerate(format!("cannot undistort {p:?}: {e}")))?;
        Ok(c.intrinsics.to_pixel(x, y))
    };
    let projections: Vec<Matrix3x4<f64>> = cameras.iter().map(projection_matrix).collect();
    let ideals = cameras
        .iter()
        .zip(pixels)
        .map(|(c, p)| ideal(c, p))
        .collect::<Result<Vec<_>>>()?;
    let linear = triangulate_linear(&projections, &ideals)?;
    let behind = || CalibError::degenerate("the triangulated point is behind a camera");
    let linear_residual_px = reprojection(cameras, &linear, pixels).ok_or_else(behind)?;
    let rots: Vec<Matrix3<f64>> = cameras.iter().map(|c| c.pose.rotation()).collect();
    let n = cameras.len();
    let (x, report) = lm::minimise(
        DVector::from_column_slice(linear.as_slice()),
        |p| {
            let x = Vector3::new(p[0], p[1], p[2]);
            let mut r = DVector::zeros(2 * n);
            let mut j = DMatrix::zeros(2 * n, 3);
            for (c, cam) in cameras.iter().enumerate() {
                let pr = cam.project_with_rotation(&rots[c], &x)?;
                let d = nalgebra::Matrix2x3::from_fn(|a, k| pr.d_t[a][k]) * rots[c];
                for a in 0..2 {
                    r[2 * c + a] = pr.pixel[a] - pixels[c][a];
                    for k in 0..3 {
                        j[(2 * c + a, k)] = d[(a, k)];
                    }
                }
            }
            Some((r, j))
        },
        LmOptions {
            max_iterations: 20,
            ..LmOptions::default()
        },
    )
    .ok_or_else(behind)?;
    let point = Vector3::new(x[0], x[1], x[2]);
    let residual_px = reprojection(cameras, &point, pixels).ok_or_else(behind)?;
    Ok(Triangulated {
        point,
        linear,
        residual_px,
        linear_residual_px,
        iterations: report.iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Distortion;

    /// The analytic Jacobian of the joint problem, every camera term free
    /// (skew, tangential, k3), against central differences.
    #[test]
    fn joint_jacobian_matches_finite_differences() {
        let cam = |fx: f64, cx: f64, skew: f64, k1: f64| Camera {
            intrinsics: Intrinsics {
                fx,
                fy: fx + 0.7,
                cx,
                cy: 241.0,
                skew,
            },
            distortion: Distortion {
                k1,
                k2: 0.08,
                p1: 1e-3,
                p2: -7e-4,
                k3: -0.02,
            },
            pose: Pose::identity(),
        };
        let (left, right) = (cam(530.0, 330.0, 0.4, -0.25), cam(541.0, 318.0, -0.2, -0.3));
        let model: Vec<Vector3<f64>> = (0..3)
            .flat_map(|j| (0..4).map(move |i| Vector3::new(40.0 * i as f64, 30.0 * j as f64, 0.0)))
            .collect();
        // Residuals only need the point counts of the views here.
        let views: Vec<ViewPair> = (0..2)
            .map(|_| (vec![[300.0, 200.0]; 12], vec![[310.0, 205.0]; 12]))
            .collect();
        let layout = free_parameters(&left);
        assert_eq!(
            (layout.skew, layout.tangential, layout.k3),
            (true, true, true)
        );
        let joint = Joint {
            left: &left,
            right: &right,
            free: Some([free_parameters(&left), free_parameters(&right)]),
            model: &model,
            views: &views,
        };
        let rel = Pose {
            rvec: Vector3::new(0.02, -0.06, 0.01),
            t: Vector3::new(-100.0, 2.0, 1.0),
        };
        let boards = [
            Pose {
                rvec: Vector3::new(0.3, -0.2, 0.1),
                t: Vector3::new(-40.0, -20.0, 500.0),
            },
            Pose {
                rvec: Vector3::new(-0.25, 0.35, -0.05),
                t: Vector3::new(10.0, -30.0, 620.0),
            },
        ];
        let p = joint.pack(&rel, &boards);
        assert_eq!(p.len(), 6 + 2 * 10 + 12);
        let (r, j) = joint.residuals(&p).unwrap();
        // Pose steps relative to their size (rad, mm). Pixels are linear
        // in the intrinsics and the distortion terms, so central
        // differences are exact there but for rounding: large steps keep
        // that small beside the tiny derivatives of k3 (r⁶).
        let steps: Vec<f64> = p
            .iter()
            .enumerate()
            .map(|(i, v)| {
                if (6..26).contains(&i) {
                    0.1
                } else {
                    1e-5 * v.abs().max(0.1)
                }
            })
            .collect();
        let fd = lm::central_jacobian(&p, &steps, r.len(), |q, out| {
            joint.residuals(q).is_some_and(|(rq, _)| {
                out.copy_from_slice(rq.as_slice());
                true
            })
        })
        .unwrap();
        let mut worst = 0.0f64;
        for c in 0..p.len() {
            let scale = fd.column(c).amax().max(1e-9);
            let err = (j.column(c) - fd.column(c)).amax() / scale;
            worst = worst.max(err);
            assert!(err < 1e-6, "column {c}: relative error {err:.2e}");
        }
        eprintln!("joint Jacobian: worst column {worst:.2e} relative to central differences");
        // Fixed intrinsics drop both camera blocks and nothing else moves.
        let fixed = Joint {
            free: None,
            ..joint
        };
        let q = fixed.pack(&rel, &boards);
        let (rf, jf) = fixed.residuals(&q).unwrap();
        assert!((rf - &r).amax() < 1e-12);
        assert!((jf.columns(0, 6) - j.columns(0, 6)).amax() < 1e-12);
        assert!((jf.columns(6, 12) - j.columns(26, 12)).amax() < 1e-12);
    }
}
