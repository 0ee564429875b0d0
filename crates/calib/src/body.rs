//! Two-step camera calibration from the body (book §3.2.1, eqs. 3-21…3-24;
//! spec 03-04 §3.1): on the first frame the subject stands in the idle
//! pose, and six trunk joints (Chest, Root, both shoulders, both hips) are
//! taken as points of one plane whose coordinates match the subject's
//! proportions. Step 1 is Tsai's coplanar linear system on them (5 unknowns),
//! step 2 the least squares for `f, T_z` (eq. 3-24) — Tsai's coplanar
//! method in pixel units (`d_x = d_y = 1`, `s_x = 1`, principal point at the
//! image centre), so it shares [`crate::calibrate_tsai`]'s step functions.
//!
//! Robustness, after the spec's `[D]`: when `f` and `T_z` cannot be told
//! apart, `f` is fixed to a prior and `T_z` solved alone; a
//! Levenberg–Marquardt refinement on the reprojection error follows, over
//! `f` and the pose (`[O]`: the spec refines only `f, T_z`, but the linear
//! rotation carries the larger error on noisy pixels). "Cannot be told
//! apart" is judged from the data `[O]`: the refined `f`'s standard error
//! above 5 % sends it to the prior, and without `f` the plane's tilt is
//! ambiguous in depth, so both mirror poses are refined and the better kept.
//! Six trunk points at 3–5 m carry about 1 px of perspective: with 0.3 px
//! of noise `f` always goes to the prior (test
//! `noisy_pixels_leave_f_to_the_prior`).

use crate::lm::{self, LmOptions};
use crate::tsai_calibration::{coplanar_step1, f_and_tz};
use crate::{
    nearest_rotation, rotation_from_vector, vector_from_rotation, CalibError, Camera, Distortion,
    Intrinsics, Pose, Result,
};
use nalgebra::{DMatrix, DVector, Vector3};

/// The six joints the body calibration uses, in the order of
/// [`BODY_CALIB_MODEL_M`] and of the pixels [`calibrate_body`] takes.
pub const BODY_CALIB_JOINTS: [&str; 6] = [
    "Chest",
    "Root",
    "L_Shoulder",
    "R_Shoulder",
    "L_Hip",
    "R_Hip",
];

/// The idle-pose plane coordinates of [`BODY_CALIB_JOINTS`] for an average
/// adult, metres (spec 03-04 §1.3 `body_calib_points_mm`): x to the
/// subject's left (the image's right when facing the camera), y up, origin
/// at the chest. Only their proportions matter to the rotation; their scale
/// sets the translation's.
pub const BODY_CALIB_MODEL_M: [[f64; 2]; 6] = [
    [0.0, 0.0],
    [0.0, -0.30],
    [0.18, 0.05],
    [-0.18, 0.05],
    [0.10, -0.36],
    [-0.10, -0.36],
];

/// Condition number of the column-scaled normal matrix of step 2 above
/// which `f` and `T_z` are taken as inseparable. The spec's `[D]` says 1e6;
/// exact pixels of a body 3–5 m away reach 2e7 and still give `f` exactly,
/// so this catches only true degeneracy `[O]`, and noise is judged by the
/// standard error of `f` instead ([`MAX_F_REL_STD`]).
const WEAK_PERSPECTIVE_CONDITION: f64 = 1e12;

/// Relative standard error of `f` above which the data are taken not to
/// determine it and the prior is used `[O]`. Six trunk points 3–5 m away
/// carry about 1 px of perspective, so with 0.3 px of noise `f` is
/// typically this uncertain or worse.
const MAX_F_REL_STD: f64 = 0.05;

/// Settings of [`calibrate_body`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyCalibOptions {
    /// Principal point `(c_x, c_y)`, px (take the image centre).
    pub principal: [f64; 2],
    /// The focal length used when the view is weak-perspective, px (spec:
    /// the image width, ≈ 53° horizontal field of view).
    pub f_prior_px: f64,
    /// Refine `f` and the pose on the reprojection error after the linear
    /// steps.
    pub refine: bool,
}

impl BodyCalibOptions {
    /// Defaults for an image of `[width, height]` pixels: principal point
    /// at its centre, `f` prior = width, refinement on.
    pub fn for_image(size: [u32; 2]) -> BodyCalibOptions {
        BodyCalibOptions {
            principal: [
                (f64::from(size[0]) - 1.0) / 2.0,
                (f64::from(size[1]) - 1.0) / 2.0,
            ],
            f_prior_px: f64::from(size[0]),
            refine: true,
        }
    }
}

/// What [`calibrate_body`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyCalibration {
    /// The camera: `fx = fy = f`, the given principal point, no distortion,
    /// world→camera pose in the body plane's frame (translation in the
    /// model's unit).
    pub camera: Camera,
    /// The camera of the two linear steps, before refinement.
    pub linear: Camera,
    /// True when `f` was fixed to the prior (weak perspective).
    pub weak_perspective: bool,
    /// Condition number of step 2's column-scaled normal matrix.
    pub condition: f64,
    /// Reprojection error of each point, px.
    pub residuals_px: Vec<f64>,
    /// RMS of [`BodyCalibration::residuals_px`].
    pub rms_px: f64,
    /// Refinement iterations (0 without refinement).
    pub iterations: usize,
    /// Standard error of the freely refined `f`, relative to `f`, from the
    /// fit's own residuals (`None` when `f` was not refined freely).
    pub f_rel_std: Option<f64>,
}

/// `T_z` alone for a known `f` from `f·y_i = Y_d,i·(w_i + T_z)` (the second
/// row of eq. 3-24 with `f` fixed), least squares.
fn tz_for_focal(
    r: &nalgebra::Matrix3<f64>,
    ty: f64,
    f: f64,
    xd: &[[f64; 2]],
    world: &[Vector3<f64>],
) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (x, d) in world.iter().zip(xd) {
        let y = r.row(1).dot(&x.transpose()) + ty;
        let w = r.row(2).dot(&x.transpose());
        num += d[1] * (f * y - d[1] * w);
        den += d[1] * d[1];
    }
    num / den
}

/// Levenberg–Marquardt on the reprojection error from `start` over the pose
/// and, when `free_f`, `f`. Returns the camera, the solver's report and the
/// relative standard error of `f` (`σ̂²·(JᵀJ)⁻¹` with `σ̂²` the residual
/// variance; 0 when `f` is fixed); `None` when a point leaves the view.
fn refine(
    start: &Camera,
    free_f: bool,
    world: &[Vector3<f64>],
    pixels: &[[f64; 2]],
) -> Option<(Camera, lm::LmReport, f64)> {
    let f0 = start.intrinsics.fx;
    let o = usize::from(free_f);
    let unpack = |p: &DVector<f64>| {
        let f = if free_f { p[0] } else { f0 };
        Camera {
            intrinsics: Intrinsics {
                fx: f,
                fy: f,
                ..start.intrinsics
            },
            distortion: Distortion::NONE,
            pose: Pose {
                rvec: Vector3::new(p[o], p[o + 1], p[o + 2]),
                t: Vector3::new(p[o + 3], p[o + 4], p[o + 5]),
            },
        }
    };
    let mut p0: Vec<f64> = Vec::with_capacity(7);
    if free_f {
        p0.push(f0);
    }
    p0.extend(start.pose.rvec.iter());
    p0.extend(start.pose.t.iter());
    let scale = start.pose.t.norm().max(1e-12);
    let steps: Vec<f64> = (0..p0.len())
        .map(|i| {
            if free_f && i == 0 {
                1e-6 * f0
            } else if i < o + 3 {
                1e-7
            } else {
                1e-7 * scale
            }
        })
        .collect();
    let m = 2 * world.len();
    let residuals = |p: &DVector<f64>, out: &mut [f64]| {
        let cam = unpack(p);
        for (i, (x, px)) in world.iter().zip(pixels).enumerate() {
            let Some([u, v]) = cam.project(x) else {
                return false;
            };
            out[2 * i] = u - px[0];
            out[2 * i + 1] = v - px[1];
        }
        true
    };
    let eval = |p: &DVector<f64>| {
        let mut r = vec![0.0; m];
        if !residuals(p, &mut r) {
            return None;
        }
        let j: DMatrix<f64> = lm::central_jacobian(p, &steps, m, residuals)?;
        Some((DVector::from_vec(r), j))
    };
    let (p, report) = lm::minimise(DVector::from_vec(p0), eval, LmOptions::default())?;
    let mut f_rel_std = 0.0;
    if free_f {
        let (_, j) = eval(&p)?;
        f_rel_std = lm::covariance(&j, report.cost).map_or(f64::INFINITY, |cov| {
            cov[(0, 0)].max(0.0).sqrt() / p[0].abs()
        });
    }
    Some((unpack(&p), report, f_rel_std))
}

/// True when the points lie on one line (or one point), to 1e-9 of their
/// spread: the smaller principal axis of their scatter vanishes.
fn collinear(points: &[[f64; 2]]) -> bool {
    let n = points.len() as f64;
    let [mx, my] = points
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points {
        let (x, y) = (p[0] - mx, p[1] - my);
        sxx += x * x;
        syy += y * y;
        sxy += x * y;
    }
    let tr = sxx + syy;
    let det = sxx * syy - sxy * sxy;
    let small = tr / 2.0 - ((tr / 2.0).powi(2) - det).max(0.0).sqrt();
    tr == 0.0 || small <= 1e-18 * tr
}

fn reprojection(camera: &Camera, world: &[Vector3<f64>], image: &[[f64; 2]]) -> Option<Vec<f64>> {
    world
        .iter()
        .zip(image)
        .map(|(x, p)| camera.project(x).map(|[u, v]| (u - p[0]).hypot(v - p[1])))
        .collect()
}

/// Calibrates a camera from the body plane: `model` holds the plane
/// coordinates of the points (at least 5, e.g. [`BODY_CALIB_MODEL_M`]),
/// `pixels` where they are seen, in the same order.
///
/// # Errors
/// [`CalibError::PointCountMismatch`], [`CalibError::TooFewPoints`] (5),
/// [`CalibError::NotFinite`], [`CalibError::Invalid`] for a bad prior;
/// [`CalibError::Degenerate`] for collinear points, an edge-on plane or a
/// handedness problem; [`CalibError::Diverged`] when the refinement does
/// not give a camera that sees every point.
pub fn calibrate_body(
    model: &[[f64; 2]],
    pixels: &[[f64; 2]],
    options: &BodyCalibOptions,
) -> Result<BodyCalibration> {
    if model.len() != pixels.len() {
        return Err(CalibError::PointCountMismatch {
            view: 0,
            found: pixels.len(),
            expected: model.len(),
        });
    }
    if model.len() < 5 {
        return Err(CalibError::TooFewPoints {
            view: 0,
            need: 5,
            found: model.len(),
        });
    }
    for (what, list) in [("model point", model), ("pixel", pixels)] {
        if let Some(i) = list
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(CalibError::NotFinite {
                what: what.into(),
                index: i,
            });
        }
    }
    let [cx, cy] = options.principal;
    if !(options.f_prior_px.is_finite()
        && options.f_prior_px > 0.0
        && cx.is_finite()
        && cy.is_finite())
    {
        return Err(CalibError::invalid(
            "the focal-length prior must be positive and the principal point finite",
        ));
    }
    for (what, list) in [("model points", model), ("pixels", pixels)] {
        if collinear(list) {
            return Err(CalibError::degenerate(format!(
                "the body calibration's {what} are collinear or coincident"
            )));
        }
    }
    let world: Vec<Vector3<f64>> = model
        .iter()
        .map(|p| Vector3::new(p[0], p[1], 0.0))
        .collect();

    // Step 1 (eq. 3-23, coplanar) in pixel units relative to the principal
    // point: d_x = d_y = 1, s_x = 1.
    let xd: Vec<[f64; 2]> = pixels.iter().map(|p| [p[0] - cx, p[1] - cy]).collect();
    let (r, tx, ty) = coplanar_step1(&world, &xd).ok_or_else(|| {
        CalibError::degenerate(
            "the body points are collinear in the image or their plane is seen edge-on",
        )
    })?;
    let r = nearest_rotation(&r);
    if !(r.iter().all(|v| v.is_finite()) && tx.is_finite() && ty.is_finite()) {
        return Err(CalibError::degenerate(
            "the body points are collinear in the image or their plane is seen edge-on",
        ));
    }
    // Step 2 (eq. 3-24). Its columns (y_i, −Y_d,i) scaled to unit norm have
    // the normal matrix [[1, ρ], [ρ, 1]], condition (1 + |ρ|)/(1 − |ρ|).
    let (mut yy, mut dd, mut yd) = (0.0, 0.0, 0.0);
    for (x, d) in world.iter().zip(&xd) {
        let y = r.row(1).dot(&x.transpose()) + ty;
        yy += y * y;
        dd += d[1] * d[1];
        yd -= y * d[1];
    }
    let rho = (yd / (yy * dd).sqrt()).abs().min(1.0);
    let condition = if rho < 1.0 {
        (1.0 + rho) / (1.0 - rho)
    } else {
        f64::INFINITY
    };
    let mut weak_perspective = condition > WEAK_PERSPECTIVE_CONDITION;
    let mut solved = None;
    if !weak_perspective {
        match f_and_tz(r, ty, &xd, &world) {
            Ok(s) => solved = Some(s),
            // Columns dependent to rounding: weak perspective after all.
            Err(CalibError::Degenerate { .. }) if rho > 1.0 - 1e-9 => weak_perspective = true,
            Err(e) => return Err(e),
        }
    }
    let camera_for = |r: &nalgebra::Matrix3<f64>, f: f64, tz: f64| Camera {
        intrinsics: Intrinsics {
            fx: f,
            fy: f,
            cx,
            cy,
            skew: 0.0,
        },
        distortion: Distortion::NONE,
        pose: Pose::from_rotation(r, Vector3::new(tx, ty, tz)),
    };
    let with_prior = || {
        let f = options.f_prior_px;
        camera_for(&r, f, tz_for_focal(&r, ty, f, &xd, &world))
    };
    let linear = match solved {
        Some((r, f, tz)) => camera_for(&r, f, tz),
        None => with_prior(),
    };
    let mut camera = linear;
    let mut iterations = 0;
    let mut f_rel_std = None;
    if options.refine {
        let mut refined = None;
        if !weak_perspective {
            if let Some((c, report, std)) = refine(&linear, true, &world, pixels) {
                f_rel_std = Some(std);
                if std <= MAX_F_REL_STD && c.intrinsics.fx > 0.0 {
                    refined = Some((c, report));
                }
            }
            // [O] f is not determined by these points (its standard error
            // from the fit's own residuals exceeds MAX_F_REL_STD): the
            // prior is the better guess, as for weak perspective.
            weak_perspective = refined.is_none();
        }
        if weak_perspective {
            // The plane's tilt is ambiguous without perspective (the two
            // poses mirror each other in depth): refine from both, keep the
            // better fit.
            let start = with_prior();
            let mut mirrored = start.pose.rotation();
            for (i, j) in [(0, 2), (1, 2), (2, 0), (2, 1)] {
                mirrored[(i, j)] = -mirrored[(i, j)];
            }
            let mirror = Camera {
                pose: Pose::from_rotation(&mirrored, start.pose.t),
                ..start
            };
            refined = [start, mirror]
                .iter()
                .filter_map(|c| refine(c, false, &world, pixels))
                .min_by(|a, b| a.1.cost.total_cmp(&b.1.cost))
                .map(|(c, r, _)| (c, r));
        }
        let Some((c, report)) = refined else {
            return Err(CalibError::Diverged {
                method: "body calibration",
                message: "the linear camera does not see every point".into(),
            });
        };
        camera = c;
        iterations = report.iterations;
    }
    // A rotation vector read back from a rotation keeps the pose canonical.
    camera.pose.rvec = vector_from_rotation(&rotation_from_vector(&camera.pose.rvec));
    let residuals_px =
        reprojection(&camera, &world, pixels).ok_or_else(|| CalibError::Diverged {
            method: "body calibration",
            message: "a body point lies behind the calibrated camera".into(),
        })?;
    let rms_px =
        (residuals_px.iter().map(|e| e * e).sum::<f64>() / residuals_px.len() as f64).sqrt();
    Ok(BodyCalibration {
        camera,
        linear,
        weak_perspective,
        condition,
        residuals_px,
        rms_px,
        iterations,
        f_rel_std,
    })
}

#[cfg(test)]
mod tests_support {
    use super::*;
    use nalgebra::{Matrix3, Rotation3};

    /// A camera `distance` m in front of the body plane (looking along −z
    /// of the plane's frame), turned by yaw/pitch/roll (radians).
    pub(super) fn truth(distance: f64, ypr: [f64; 3], f: f64) -> Camera {
        // Facing the subject: camera x = plane x, camera y = −plane y,
        // camera z = −plane z.
        let facing = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let turn = Rotation3::from_euler_angles(ypr[1], ypr[0], ypr[2]).into_inner();
        let r = turn * facing;
        // The chest 0.1 m right and 0.2 m below the optical axis.
        let t = Vector3::new(0.1, 0.2, distance);
        Camera {
            intrinsics: Intrinsics {
                fx: f,
                fy: f,
                cx: 319.5,
                cy: 239.5,
                skew: 0.0,
            },
            distortion: Distortion::NONE,
            pose: Pose::from_rotation(&r, t),
        }
    }

    pub(super) fn pixels(cam: &Camera) -> Vec<[f64; 2]> {
        BODY_CALIB_MODEL_M
            .iter()
            .map(|p| cam.project(&Vector3::new(p[0], p[1], 0.0)).unwrap())
            .collect()
    }

    pub(super) fn angle_deg(a: &Camera, b: &Camera) -> f64 {
        let d = a.pose.rotation().transpose() * b.pose.rotation();
        ((d.trace() - 1.0) / 2.0)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    }

    /// Deterministic uniform numbers in [0, 1) (splitmix64).
    pub(super) fn uniform(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    pub(super) fn gaussian(state: &mut u64) -> f64 {
        let (a, b) = (uniform(state).max(1e-300), uniform(state));
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }

    pub(super) fn options() -> BodyCalibOptions {
        BodyCalibOptions::for_image([640, 480])
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::*;
    use super::*;
    use crate::{key_triangle_pose, KeyTriangle, PoseParams};

    #[test]
    fn exact_without_noise() {
        // Spec T3.1 noise-free: < 1e-6 relative, for poses within ±20°.
        let mut s = 7;
        for _ in 0..20 {
            let ypr = [0, 1, 2].map(|_| (uniform(&mut s) * 40.0 - 20.0).to_radians());
            let cam = truth(3.0 + 2.0 * uniform(&mut s), ypr, 800.0);
            let got = calibrate_body(&BODY_CALIB_MODEL_M, &pixels(&cam), &options()).unwrap();
            assert!(!got.weak_perspective, "condition {}", got.condition);
            let c = &got.camera;
            assert!(
                (c.intrinsics.fx / 800.0 - 1.0).abs() < 1e-6,
                "{ypr:?}: {c:?}"
            );
            assert!((c.pose.t - cam.pose.t).norm() / cam.pose.t.norm() < 1e-6);
            assert!(angle_deg(c, &cam) < 1e-5, "{}", angle_deg(c, &cam));
            assert!(got.rms_px < 1e-6);
            // The linear steps alone are exact on exact data too.
            let l = &got.linear;
            assert!((l.intrinsics.fx / 800.0 - 1.0).abs() < 1e-6, "{l:?}");
            assert!((l.pose.t - cam.pose.t).norm() / cam.pose.t.norm() < 1e-6);
        }
    }

    #[test]
    fn agrees_with_the_key_triangle_pose() {
        // Spec T3.2: an independent pose from known f (our P3P on three of
        // the six points) gives the same extrinsics, noise-free.
        let cam = truth(4.0, [0.2, -0.1, 0.05], 800.0);
        let px = pixels(&cam);
        let body = calibrate_body(&BODY_CALIB_MODEL_M, &px, &options()).unwrap();
        // The key triangle in its own object frame: L_Shoulder, R_Shoulder,
        // Chest with sides from the model.
        let [c, _, l, r, _, _] = BODY_CALIB_MODEL_M.map(|p| Vector3::new(p[0], p[1], 0.0));
        let tri = KeyTriangle::from_sides((l - r).norm(), (c - l).norm(), (c - r).norm()).unwrap();
        let pose = key_triangle_pose(
            &[px[2], px[3], px[0]],
            &cam.intrinsics,
            &Distortion::NONE,
            &tri,
            &PoseParams::default(),
        )
        .unwrap();
        // Compare camera-frame positions of the three joints.
        let body_cam = |x: &Vector3<f64>| body.camera.pose.transform(x);
        let best = pose
            .solutions
            .iter()
            .map(|s| {
                tri.points
                    .iter()
                    .zip([l, r, c])
                    .map(|(o, w)| {
                        let o = Vector3::new(o.x, o.y, o.z);
                        (s.rotation * o + s.t - body_cam(&w)).norm()
                    })
                    .fold(0.0, f64::max)
            })
            .fold(f64::INFINITY, f64::min);
        assert!(best < 1e-6, "{best} m");
    }

    #[test]
    fn noisy_pixels_leave_f_to_the_prior() {
        // Spec T3.1's scene: σ = 0.3 px, subject 3–5 m, rotation within
        // ±20°, f = 800 px. Six trunk points there carry about 1 px of
        // perspective, so f is not determined by them (its standard error
        // exceeds 5 % on every trial) and the prior is used; the spec's
        // bounds (rotation < 1°, |ΔT|/|T| < 2 %, |Δf|/f < 3 %) are not
        // reachable from these points. With the true f as the prior the
        // distance is within 2 %; the plane's tilt stays uncertain by a
        // few degrees (measured worst of 50: 4.1°).
        for (prior, max_rot, max_t) in [(800.0, 5.0, 0.02), (640.0, 6.0, 0.25)] {
            let mut s = 11;
            let (mut worst_r, mut worst_t, mut weak) = (0.0f64, 0.0f64, 0);
            for _ in 0..50 {
                let ypr = [0, 1, 2].map(|_| (uniform(&mut s) * 40.0 - 20.0).to_radians());
                let cam = truth(3.0 + 2.0 * uniform(&mut s), ypr, 800.0);
                let px: Vec<[f64; 2]> = pixels(&cam)
                    .iter()
                    .map(|p| [p[0] + 0.3 * gaussian(&mut s), p[1] + 0.3 * gaussian(&mut s)])
                    .collect();
                let mut opts = options();
                opts.f_prior_px = prior;
                let got = calibrate_body(&BODY_CALIB_MODEL_M, &px, &opts).unwrap();
                weak += usize::from(got.weak_perspective);
                worst_r = worst_r.max(angle_deg(&got.camera, &cam));
                worst_t = worst_t.max((got.camera.pose.t - cam.pose.t).norm() / cam.pose.t.norm());
            }
            println!(
                "body calibration, 50 trials, σ 0.3 px, f prior {prior} px (true 800): \
                 f from the prior in {weak}, worst rotation {worst_r:.2}°, |ΔT|/|T| {:.2} %",
                100.0 * worst_t
            );
            assert_eq!(weak, 50);
            assert!(worst_r < max_rot && worst_t < max_t, "{worst_r} {worst_t}");
        }
    }

    #[test]
    fn weak_perspective_falls_back_to_the_prior() {
        // 400 m away with a long lens the plane's perspective is gone: f is
        // the prior and the distance follows from it.
        let cam = truth(400.0, [0.0, 0.0, 0.0], 80_000.0);
        let mut opts = options();
        opts.f_prior_px = 80_000.0;
        let got = calibrate_body(&BODY_CALIB_MODEL_M, &pixels(&cam), &opts).unwrap();
        assert!(got.weak_perspective, "condition {}", got.condition);
        assert_eq!(got.camera.intrinsics.fx, 80_000.0);
        assert!(
            (got.camera.pose.t.z / 400.0 - 1.0).abs() < 1e-3,
            "{:?}",
            got.camera.pose.t
        );
    }

    #[test]
    fn refuses_bad_input() {
        let cam = truth(4.0, [0.1, 0.0, 0.0], 800.0);
        let px = pixels(&cam);
        let e = calibrate_body(&BODY_CALIB_MODEL_M, &px[..5], &options()).unwrap_err();
        assert!(matches!(e, CalibError::PointCountMismatch { .. }), "{e}");
        let e = calibrate_body(&BODY_CALIB_MODEL_M[..4], &px[..4], &options()).unwrap_err();
        assert!(matches!(e, CalibError::TooFewPoints { need: 5, .. }), "{e}");
        let mut nan = px.clone();
        nan[3][1] = f64::NAN;
        let e = calibrate_body(&BODY_CALIB_MODEL_M, &nan, &options()).unwrap_err();
        assert!(matches!(e, CalibError::NotFinite { index: 3, .. }), "{e}");
        // All six points on one image line: step 1 is singular.
        let line: Vec<[f64; 2]> = (0..6).map(|i| [100.0 + 20.0 * i as f64, 200.0]).collect();
        let e = calibrate_body(&BODY_CALIB_MODEL_M, &line, &options()).unwrap_err();
        assert!(matches!(e, CalibError::Degenerate { .. }), "{e}");
    }
}
