//! Tsai's calibration from one view of a 3D (non-coplanar) or planar
//! (coplanar) target (Tsai 1987; book 4.3.1–4.3.2, eqs. 4-25…4-32; spec
//! 03-04 §6.1–§6.2 with the corrections of §9, Willson's staging of §10.1).
//!
//! Stages, each starting from the one before:
//! 1. `linear`: sensor coordinates with the nominal image centre and
//!    `s_x = 1`; the 7-column (non-coplanar, eq. 4-27 with `s_x` in
//!    `A1..A4`, E4.26) or 5-column (coplanar, spec §3.1) least squares;
//!    `|T_y|` and its sign from the point farthest from the centre;
//!    `s_x = (A1² + A2² + A3²)^(+1/2)·|T_y|` (E4.27); `T_x = A4·T_y/s_x`
//!    (E4.28; [`TsaiOptions::willson_compat`] keeps the book's `A4·T_y`);
//!    the rotation made orthonormal by SVD (spec's default, not Willson's
//!    RPY round trip); then `f, T_z` by the 2-column least squares of
//!    eq. 4-28, flipping `r3, r6, r7, r8` when `f < 0`.
//! 2. `ftz`: Levenberg–Marquardt on `f, T_z, κ1` from `κ1 = 0`.
//! 3. `nic`: all but the principal point (no `s_x` for a coplanar target,
//!    which cannot separate it, as Willson's `cc_nic_optimization`).
//! 4. `full`: all 11 (coplanar: 10) parameters.
//!
//! The residual is Willson's (spec §6.2 `[X]`): per point, the difference in
//! undistorted sensor coordinates (mm) between `f·(x_c, y_c)/z_c` and the
//! undistorted measurement; [`TsaiObjective::Pixel`] adds a last stage on
//! the true (distorted) reprojection error in pixels.
//!
//! Departures, each for a reason: the Jacobian is by central differences
//! (MINPACK's `lmdif` uses forward differences) and the solver is
//! [`crate::lm::minimise`] on parameters scaled to order one, so that its
//! step rule treats `κ1` (≈ 1e-4 mm⁻²) and `T` (≈ 1e3 mm) alike. When
//! `|T_y| < 0.05·|T|` after `linear` (the book's "world origin in the view
//! plane", E4.32) the target is shifted by ±2 extents along the world axes
//! and the best run kept, `T = T′ + R·Δ` (spec §6.2 `[D]`).

use crate::lm::{self, LmOptions};
use crate::{
    nearest_rotation, rotation_from_vector, vector_from_rotation, CalibError, Pose, Result,
    TsaiCamera, TsaiSensor,
};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Thickness / extent below which [`Planarity::Auto`] takes a target as
/// planar `[O]`: a 3D target is ~10 % thick or more, a measured plane carries
/// only its measurement noise (Willson's 0.04 mm on a 200 mm grid: 3e-4).
const NEARLY_PLANAR: f64 = 1e-2;
/// Below this the 7-column system is singular and the 3D method is refused.
const EXACTLY_PLANAR: f64 = 1e-9;

/// The longest focal length a stage may return, in sensor widths `[O]`
/// (a 1000× telephoto); beyond it the fit is running to the orthographic
/// limit.
const MAX_F_SENSOR_WIDTHS: f64 = 1000.0;

/// Whether the target is planar.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Planarity {
    /// Decide from the points: coplanar when their thickness is below 1 %
    /// of their extent.
    #[default]
    Auto,
    /// All points on one plane up to noise (thickness below 1 % of the
    /// extent; ≥ 5 points; `s_x` is fixed at 1).
    Coplanar,
    /// A 3D target (≥ 7 points); exactly coplanar points are refused.
    NonCoplanar,
}

/// What the nonlinear stages minimise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TsaiObjective {
    /// Willson's undistorted sensor-plane error, mm (spec §6.2 `[X]`, the
    /// default of spec §11.2).
    #[default]
    Sensor,
    /// Then one more `full` stage on the distorted reprojection error, px.
    Pixel,
}

/// Tsai calibration settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TsaiOptions {
    /// The camera's sensor constants.
    pub sensor: TsaiSensor,
    /// Nominal principal point `(C_x, C_y)`, px: the start of `linear`
    /// (take the image centre).
    pub image_centre: [f64; 2],
    /// Coplanar or not.
    pub planarity: Planarity,
    /// The nonlinear objective.
    pub objective: TsaiObjective,
    /// `T_x = A4·T_y` as the book and Willson (E4.28), instead of `A4·T_y/s_x`.
    pub willson_compat: bool,
    /// Stopping rules of every nonlinear stage.
    pub lm: LmOptions,
}

impl TsaiOptions {
    /// Defaults for `sensor` with nominal principal point `image_centre`.
    pub fn new(sensor: TsaiSensor, image_centre: [f64; 2]) -> TsaiOptions {
        TsaiOptions {
            sensor,
            image_centre,
            planarity: Planarity::Auto,
            objective: TsaiObjective::Sensor,
            willson_compat: false,
            lm: LmOptions {
                max_iterations: 500,
                ..LmOptions::default()
            },
        }
    }
}

/// One stage's camera and cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TsaiStage {
    /// `linear`, `ftz`, `nic`, `full` or `pixel`.
    pub name: &'static str,
    /// The camera at the end of the stage.
    pub camera: TsaiCamera,
    /// Sum of squared residuals at the end (mm² for the sensor objective, px² for `pixel`).
    pub cost: f64,
    /// Levenberg–Marquardt iterations (0 for `linear`).
    pub iterations: usize,
    /// Standard errors of the stage's estimates; `None` for `linear` and
    /// where the data do not determine the free parameters.
    pub std_errors: Option<TsaiStdErrors>,
}

/// Standard errors of a nonlinear stage's estimates: `σ̂²·(JᵀJ)⁻¹` at its
/// minimum (σ̂² from the residuals, so target and image noise both count),
/// propagated to these parameters. A parameter the stage held fixed has
/// none. They tell a user how well the points determine the camera: one
/// plane seen from afar leaves `f` and `T_z` nearly interchangeable, and
/// no estimator does better than these figures on such data.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TsaiStdErrors {
    /// Of `f`, mm.
    pub f: Option<f64>,
    /// Of `κ1`, mm⁻².
    pub kappa1: Option<f64>,
    /// Of `C_x`, px.
    pub cx: Option<f64>,
    /// Of `C_y`, px.
    pub cy: Option<f64>,
    /// Of `s_x`.
    pub sx: Option<f64>,
    /// Of `R_x`, `R_y`, `R_z`, radians.
    pub rpy: [Option<f64>; 3],
    /// Of `T_x`, `T_y`, `T_z`, mm (in the target's frame as given).
    pub t: [Option<f64>; 3],
}

/// Willson's error statistics (spec §10.1, `cal_eval.c`) of a camera on
/// its calibration points.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TsaiErrors {
    /// Mean distorted image-plane error (model projection vs measurement), px.
    pub mean_px: f64,
    /// RMS of the same, px.
    pub rms_px: f64,
    /// Largest of the same, px.
    pub max_px: f64,
    /// Mean undistorted image-plane error, px.
    pub undistorted_mean_px: f64,
    /// Mean object-space error: closest approach of the back-projected
    /// ray of each measurement to its 3D point, mm (target units).
    pub object_mean_mm: f64,
    /// Normalised calibration error (Weng, Cohen, Herniou 1992), mean.
    pub normalised: f64,
}

/// A finished Tsai calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct TsaiResult {
    /// The calibrated camera (world = the target's frame, as given).
    pub camera: TsaiCamera,
    /// True when the coplanar method ran.
    pub coplanar: bool,
    /// Every stage in order, `linear` first.
    pub stages: Vec<TsaiStage>,
    /// World shift Δ used by the offset rule (zero when not needed).
    pub world_offset: Vector3<f64>,
    /// Error statistics of [`TsaiResult::camera`].
    pub errors: TsaiErrors,
    /// Standard errors of [`TsaiResult::camera`]'s parameters (those of
    /// the last stage).
    pub std_errors: Option<TsaiStdErrors>,
    /// Distorted reprojection error of each point, px.
    pub residuals_px: Vec<f64>,
    /// Iterations of all nonlinear stages together.
    pub iterations: usize,
    /// True when every nonlinear stage met a stopping rule before its limit.
    pub converged: bool,
}

/// One view of a calibration target: target points and their pixels.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TsaiPoints {
    /// Target points (X, Y, Z), in the file's unit.
    pub world: Vec<Vector3<f64>>,
    /// Observed pixels (u, v), same order.
    pub image: Vec<[f64; 2]>,
}

/// Reads a Tsai point file: a CSV header naming the columns `X,Y,Z,u,v`
/// (in that order, any case), then one point per line (target X, Y, Z in
/// its unit, then the pixel u, v). Blank lines and lines starting with `#`
/// are skipped.
///
/// # Errors
/// [`CalibError::Syntax`] with line and column for a wrong header, a wrong
/// number of fields or a field that is not a finite number.
pub fn parse_tsai_points(text: &str) -> Result<TsaiPoints> {
    let mut world = Vec::new();
    let mut image = Vec::new();
    let mut header = false;
    for (li, line) in text.lines().enumerate() {
        let trimmed = line.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        if !header {
            let names: Vec<String> = fields.iter().map(|f| f.trim().to_lowercase()).collect();
            if names != ["x", "y", "z", "u", "v"] {
                return Err(CalibError::Syntax {
                    line: li + 1,
                    column: 1,
                    message: format!("expected the header X,Y,Z,u,v, found '{trimmed}'"),
                });
            }
            header = true;
            continue;
        }
        if fields.len() != 5 {
            return Err(CalibError::Syntax {
                line: li + 1,
                column: 1,
                message: format!("expected 5 fields X,Y,Z,u,v, found {}", fields.len()),
            });
        }
        let mut values = [0.0; 5];
        let mut column = 1;
        for (k, field) in fields.iter().enumerate() {
            let v: f64 = field
                .trim()
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| CalibError::Syntax {
                    line: li + 1,
                    column,
                    message: format!("expected a finite number, found '{}'", field.trim()),
                })?;
            values[k] = v;
            column += field.chars().count() + 1;
        }
        world.push(Vector3::new(values[0], values[1], values[2]));
        image.push([values[3], values[4]]);
    }
    if !header {
        return Err(CalibError::Syntax {
            line: 1,
            column: 1,
            message: "expected the header X,Y,Z,u,v, found an empty file".into(),
        });
    }
    Ok(TsaiPoints { world, image })
}

// Parameter layout of the nonlinear stages.
const F: usize = 0;
const K1: usize = 1;
const CX: usize = 2;
const CY: usize = 3;
const SX: usize = 4;
const R0: usize = 5;
const T0: usize = 8;
const NPARAM: usize = 11;

fn pack(c: &TsaiCamera) -> [f64; NPARAM] {
    let r = c.pose.rvec;
    let t = c.pose.t;
    [
        c.f, c.kappa1, c.cx, c.cy, c.sx, r.x, r.y, r.z, t.x, t.y, t.z,
    ]
}

fn unpack(p: &[f64], sensor: TsaiSensor) -> TsaiCamera {
    TsaiCamera {
        sensor,
        f: p[F],
        kappa1: p[K1],
        sx: p[SX],
        cx: p[CX],
        cy: p[CY],
        pose: Pose {
            rvec: Vector3::new(p[R0], p[R0 + 1], p[R0 + 2]),
            t: Vector3::new(p[T0], p[T0 + 1], p[T0 + 2]),
        },
    }
}

/// Willson's residuals: undistorted sensor coordinates, mm, two per point.
fn sensor_residuals(
    c: &TsaiCamera,
    world: &[Vector3<f64>],
    image: &[[f64; 2]],
    out: &mut [f64],
) -> bool {
    let rot = c.pose.rotation();
    let dpx = c.sensor.dpx();
    for (i, (x, uv)) in world.iter().zip(image).enumerate() {
        let xc = rot * x + c.pose.t;
        if xc.z <= 0.0 {
            return false;
        }
        let xd = dpx * (uv[0] - c.cx) / c.sx;
        let yd = c.sensor.dy * (uv[1] - c.cy);
        let g = 1.0 + c.kappa1 * (xd * xd + yd * yd);
        out[2 * i] = c.f * xc.x / xc.z - xd * g;
        out[2 * i + 1] = c.f * xc.y / xc.z - yd * g;
    }
    out.iter().all(|v| v.is_finite())
}

/// Distorted reprojection residuals, px, two per point.
fn pixel_residuals(
    c: &TsaiCamera,
    world: &[Vector3<f64>],
    image: &[[f64; 2]],
    out: &mut [f64],
) -> bool {
    for (i, (x, uv)) in world.iter().zip(image).enumerate() {
        let Ok(Some([u, v])) = c.project(x) else {
            return false;
        };
        out[2 * i] = u - uv[0];
        out[2 * i + 1] = v - uv[1];
    }
    out.iter().all(|v| v.is_finite())
}

/// One Levenberg–Marquardt stage over the parameters `free`, the others
/// held at `start`'s values.
#[allow(clippy::too_many_arguments)]
fn stage(
    name: &'static str,
    start: &TsaiCamera,
    free: &[usize],
    pixel: bool,
    world: &[Vector3<f64>],
    image: &[[f64; 2]],
    scales: &[f64; NPARAM],
    delta: Vector3<f64>,
    options: &LmOptions,
) -> Result<(TsaiStage, bool)> {
    let base = pack(start);
    let sensor = start.sensor;
    let m = 2 * world.len();
    let full = |x: &DVector<f64>| {
        let mut p = base;
        for (k, &i) in free.iter().enumerate() {
            p[i] = x[k] * scales[i];
        }
        unpack(&p, sensor)
    };
    let residual = |x: &DVector<f64>, out: &mut [f64]| {
        let c = full(x);
        if !(c.f > 0.0 && c.sx > 0.0) {
            return false;
        }
        if pixel {
            pixel_residuals(&c, world, image, out)
        } else {
            sensor_residuals(&c, world, image, out)
        }
    };
    let x0 = DVector::from_iterator(free.len(), free.iter().map(|&i| base[i] / scales[i]));
    let steps: Vec<f64> = x0.iter().map(|v| 1e-6 * v.abs().max(1.0)).collect();
    let diverged = |message: String| CalibError::Diverged {
        method: "Tsai calibration",
        message,
    };
    let (x, report) = lm::minimise(
        x0,
        |x| {
            let mut r = vec![0.0; m];
            if !residual(x, &mut r) {
                return None;
            }
            let j = lm::central_jacobian(x, &steps, m, residual)?;
            Some((DVector::from_vec(r), j))
        },
        *options,
    )
    .ok_or_else(|| {
        diverged(format!(
            "stage {name}: its start puts target points behind the camera"
        ))
    })?;
    let camera = full(&x);
    if !(camera.f > 0.0 && camera.sx > 0.0) || x.iter().any(|v| !v.is_finite()) {
        return Err(diverged(format!(
            "stage {name}: f = {} mm, s_x = {}",
            camera.f, camera.sx
        )));
    }
    // [O] A camera that runs off to infinity (f and T_z growing together
    // towards the orthographic limit) lowers the cost without bound on
    // data it cannot fit, such as a mirrored target: refuse it.
    let width = sensor.nfx * sensor.dpx();
    if camera.f > MAX_F_SENSOR_WIDTHS * width {
        return Err(diverged(format!(
            "stage {name}: f ran off to {:.4e} mm ({:.0} sensor widths); the target \
             coordinates may be left-handed or the points mismatched",
            camera.f,
            camera.f / width
        )));
    }
    // The reported parameters as functions of the free ones, with the
    // offset undone (T = T′ + R·Δ), so the covariance carries over through
    // this map's Jacobian.
    let reported = |x: &DVector<f64>, out: &mut [f64]| {
        let c = full(x);
        let t = c.pose.t + c.pose.rotation() * delta;
        let [rx, ry, rz] = c.rpy();
        out.copy_from_slice(&[c.f, c.kappa1, c.cx, c.cy, c.sx, rx, ry, rz, t.x, t.y, t.z]);
        true
    };
    let std_errors = lm::central_jacobian(&x, &steps, m, residual)
        .and_then(|j| lm::covariance(&j, report.cost))
        .and_then(|cov| {
            let g = lm::central_jacobian(&x, &steps, NPARAM, reported)?;
            let var = (&g * cov * g.transpose()).diagonal();
            let sd = |i: usize| (var[i] > 0.0).then(|| var[i].sqrt());
            Some(TsaiStdErrors {
                f: sd(0),
                kappa1: sd(1),
                cx: sd(2),
                cy: sd(3),
                sx: sd(4),
                rpy: [sd(5), sd(6), sd(7)],
                t: [sd(8), sd(9), sd(10)],
            })
        });
    Ok((
        TsaiStage {
            name,
            camera,
            cost: report.cost,
            iterations: report.iterations,
            std_errors,
        },
        report.converged,
    ))
}

/// Least squares `a·x = b` by SVD on unit-norm columns; `None` when the
/// columns are dependent (relative singular value below `1e-10`).
fn least_squares(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<DVector<f64>> {
    let norms: Vec<f64> = a.column_iter().map(|c| c.norm()).collect();
    if norms.iter().any(|&n| n.is_nan() || n <= 0.0) {
        return None;
    }
    let mut scaled = a.clone();
    for (j, &n) in norms.iter().enumerate() {
        scaled.column_mut(j).scale_mut(1.0 / n);
    }
    let svd = scaled.svd(true, true);
    let s = &svd.singular_values;
    if s.min() < 1e-10 * s.max() {
        return None;
    }
    let y = svd.solve(b, 0.0).ok()?;
    Some(DVector::from_iterator(
        y.len(),
        y.iter().zip(&norms).map(|(v, n)| v / n),
    ))
}

/// Step 1's sensor coordinates `(X_d, Y_d)` with `s_x = 1`, mm.
fn sensor_points(image: &[[f64; 2]], options: &TsaiOptions) -> Vec<[f64; 2]> {
    let [cx, cy] = options.image_centre;
    image
        .iter()
        .map(|p| {
            [
                options.sensor.dpx() * (p[0] - cx),
                options.sensor.dy * (p[1] - cy),
            ]
        })
        .collect()
}

/// The sign of `T_y` (spec §6.1 step 3): with `T_y > 0`, the point farthest
/// from the centre must land in the quadrant it was seen in.
fn ty_sign(
    xd: &[[f64; 2]],
    world: &[Vector3<f64>],
    row1: impl Fn(f64, &Vector3<f64>) -> f64,
    row2: impl Fn(f64, &Vector3<f64>) -> f64,
    ty_abs: f64,
) -> f64 {
    let far = (0..xd.len())
        .max_by(|&a, &b| {
            let ra = xd[a][0].hypot(xd[a][1]);
            let rb = xd[b][0].hypot(xd[b][1]);
            ra.total_cmp(&rb)
        })
        .unwrap_or(0);
    let x = row1(ty_abs, &world[far]);
    let y = row2(ty_abs, &world[far]);
    if x.signum() == xd[far][0].signum() && y.signum() == xd[far][1].signum() {
        1.0
    } else {
        -1.0
    }
}

/// Step 2 (eq. 4-28): `f, T_z` by least squares from the rotation and `T_y`,
/// flipping the third column/row signs once when `f < 0` (Willson).
pub(crate) fn f_and_tz(
    mut r: Matrix3<f64>,
    ty: f64,
    xd: &[[f64; 2]],
    world: &[Vector3<f64>],
) -> Result<(Matrix3<f64>, f64, f64)> {
    for attempt in 0..2 {
        let n = world.len();
        let mut a = DMatrix::zeros(n, 2);
        let mut b = DVector::zeros(n);
        for (i, (x, d)) in world.iter().zip(xd).enumerate() {
            let y = r.row(1).dot(&x.transpose()) + ty;
            let w = r.row(2).dot(&x.transpose());
            a[(i, 0)] = y;
            a[(i, 1)] = -d[1];
            b[i] = w * d[1];
        }
        let s = least_squares(&a, &b).ok_or_else(|| {
            CalibError::degenerate("f and T_z are not determined (the image rows do not vary)")
        })?;
        if s[0] > 0.0 {
            return Ok((r, s[0], s[1]));
        }
        if attempt == 0 {
            // Willson: negate r3, r6, r7, r8 (the other handedness).
            r[(0, 2)] = -r[(0, 2)];
            r[(1, 2)] = -r[(1, 2)];
            r[(2, 0)] = -r[(2, 0)];
            r[(2, 1)] = -r[(2, 1)];
        }
    }
    Err(CalibError::degenerate(
        "f < 0 with either handedness: a possible handedness problem in the target coordinates",
    ))
}

/// Step 1 of the coplanar method (spec §3.1; eq. 3-23 with `z_w = 0`):
/// `R` (not yet orthonormalised), `T_x`, `T_y` from sensor points `xd`
/// relative to the principal point; `None` when the system is singular.
pub(crate) fn coplanar_step1(
    world: &[Vector3<f64>],
    xd: &[[f64; 2]],
) -> Option<(Matrix3<f64>, f64, f64)> {
    let n = world.len();
    let mut a = DMatrix::zeros(n, 5);
    let mut b = DVector::zeros(n);
    for (i, (x, d)) in world.iter().zip(xd).enumerate() {
        let row = [d[1] * x.x, d[1] * x.y, d[1], -d[0] * x.x, -d[0] * x.y];
        for (k, v) in row.iter().enumerate() {
            a[(i, k)] = *v;
        }
        b[i] = d[0];
    }
    let u = least_squares(&a, &b)?;
    let (u1, u2, u3, u4, u5) = (u[0], u[1], u[2], u[3], u[4]);
    let sr = u1 * u1 + u2 * u2 + u4 * u4 + u5 * u5;
    let det = u1 * u5 - u4 * u2;
    let ty2 = if det.abs() > 1e-8 * sr {
        (sr - (sr * sr - 4.0 * det * det).max(0.0).sqrt()) / (2.0 * det * det)
    } else if (u1 * u1 + u2 * u2) > (u4 * u4 + u5 * u5) {
        1.0 / (u1 * u1 + u2 * u2)
    } else {
        1.0 / (u4 * u4 + u5 * u5)
    };
    let ty_abs = ty2.sqrt();
    let sign = ty_sign(
        xd,
        world,
        |ty, x| u1 * ty * x.x + u2 * ty * x.y + u3 * ty,
        |ty, x| u4 * ty * x.x + u5 * ty * x.y + ty,
        ty_abs,
    );
    let ty = sign * ty_abs;
    let (r1, r2, tx, r4, r5) = (u1 * ty, u2 * ty, u3 * ty, u4 * ty, u5 * ty);
    let r3 = (1.0 - r1 * r1 - r2 * r2).max(0.0).sqrt();
    let mut r6 = (1.0 - r4 * r4 - r5 * r5).max(0.0).sqrt();
    if r1 * r4 + r2 * r5 > 0.0 {
        r6 = -r6;
    }
    let a = Vector3::new(r1, r2, r3);
    let b = Vector3::new(r4, r5, r6);
    let c = a.cross(&b);
    Some((
        Matrix3::from_rows(&[a.transpose(), b.transpose(), c.transpose()]),
        tx,
        ty,
    ))
}

/// Tsai's linear stage (spec §6.1; the coplanar form of spec §3.1).
fn linear(
    world: &[Vector3<f64>],
    image: &[[f64; 2]],
    coplanar: bool,
    options: &TsaiOptions,
) -> Result<TsaiCamera> {
    let xd = sensor_points(image, options);
    let n = world.len();
    let collinear = || {
        CalibError::degenerate(
            "the linear system of Tsai's step 1 is singular: image or target points are \
             collinear, or the target is seen edge-on",
        )
    };
    let (r, tx, ty, sx) = if coplanar {
        let (r, tx, ty) = coplanar_step1(world, &xd).ok_or_else(collinear)?;
        (r, tx, ty, 1.0)
    } else {
        let mut a = DMatrix::zeros(n, 7);
        let mut b = DVector::zeros(n);
        for (i, (x, d)) in world.iter().zip(&xd).enumerate() {
            let row = [
                d[1] * x.x,
                d[1] * x.y,
                d[1] * x.z,
                d[1],
                -d[0] * x.x,
                -d[0] * x.y,
                -d[0] * x.z,
            ];
            for (k, v) in row.iter().enumerate() {
                a[(i, k)] = *v;
            }
            b[i] = d[0];
        }
        let u = least_squares(&a, &b).ok_or_else(collinear)?;
        let ty_abs = 1.0 / (u[4] * u[4] + u[5] * u[5] + u[6] * u[6]).sqrt();
        let sign = ty_sign(
            &xd,
            world,
            |ty, x| (u[0] * x.x + u[1] * x.y + u[2] * x.z + u[3]) * ty,
            |ty, x| (u[4] * x.x + u[5] * x.y + u[6] * x.z) * ty + ty,
            ty_abs,
        );
        let ty = sign * ty_abs;
        let sx = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt() * ty_abs;
        let a = Vector3::new(u[0], u[1], u[2]) * ty / sx;
        let b = Vector3::new(u[4], u[5], u[6]) * ty;
        let tx = if options.willson_compat {
            u[3] * ty
        } else {
            u[3] * ty / sx
        };
        let c = a.cross(&b);
        (
            Matrix3::from_rows(&[a.transpose(), b.transpose(), c.transpose()]),
            tx,
            ty,
            sx,
        )
    };
    if !(r.iter().all(|v| v.is_finite()) && tx.is_finite() && ty.is_finite() && sx > 0.0) {
        return Err(collinear());
    }
    let r = nearest_rotation(&r);
    // Step 2 with the sensor x scaled by the s_x just found.
    let xd_scaled: Vec<[f64; 2]> = xd.iter().map(|d| [d[0] / sx, d[1]]).collect();
    let (r, mut f, mut tz) = f_and_tz(r, ty, &xd_scaled, world)?;
    let behind = world.iter().filter(|x| (r * *x).z + tz <= 0.0).count();
    if 2 * behind > world.len() {
        return Err(CalibError::degenerate(format!(
            "{behind} of {} target points fall behind the camera: the target coordinates \
             may be left-handed (mirror one axis)",
            world.len()
        )));
    }
    if behind > 0 {
        // [O] Strong distortion (κ1·R² ≈ 0.5 on the tsai-bailus lens) can
        // bias eq. 4-28 until part of the target lies behind the camera,
        // where the nonlinear stages cannot start. Move the camera back
        // until the whole target is in front by one target depth, and refit
        // f alone for that T_z.
        let w: Vec<f64> = world.iter().map(|x| (r * x).z).collect();
        let (lo, hi) = w
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        tz = -lo + (hi - lo).max(1e-9);
        let (mut num, mut den) = (0.0, 0.0);
        for ((x, d), wi) in world.iter().zip(&xd_scaled).zip(&w) {
            let y = r.row(1).dot(&x.transpose()) + ty;
            num += y * d[1] * (wi + tz);
            den += y * y;
        }
        f = num / den;
        if f.is_nan() || f <= 0.0 {
            return Err(CalibError::degenerate(
                "no positive focal length fits the target in front of the camera",
            ));
        }
    }
    Ok(TsaiCamera {
        sensor: options.sensor,
        f,
        kappa1: 0.0,
        sx,
        cx: options.image_centre[0],
        cy: options.image_centre[1],
        pose: Pose {
            rvec: vector_from_rotation(&r),
            t: Vector3::new(tx, ty, tz),
        },
    })
}

/// Checks counts and numbers; returns the target's extent (RMS radius
/// along its main axis) and its thickness relative to that.
fn check_input(
    world: &[Vector3<f64>],
    image: &[[f64; 2]],
    options: &TsaiOptions,
) -> Result<(f64, f64)> {
    if world.len() != image.len() {
        return Err(CalibError::PointCountMismatch {
            view: 0,
            found: image.len(),
            expected: world.len(),
        });
    }
    if let Some(i) = world.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(CalibError::NotFinite {
            what: "target point".into(),
            index: i,
        });
    }
    if let Some(i) = image
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(CalibError::NotFinite {
            what: "image point".into(),
            index: i,
        });
    }
    let s = options.sensor;
    let [cx, cy] = options.image_centre;
    let sensor_ok = s.dx > 0.0
        && s.dy > 0.0
        && s.ncx > 0.0
        && s.nfx > 0.0
        && [s.dx, s.dy, s.ncx, s.nfx, cx, cy]
            .iter()
            .all(|v| v.is_finite());
    if !sensor_ok {
        return Err(CalibError::invalid(
            "Tsai calibration needs positive, finite sensor constants and a finite image centre",
        ));
    }
    if world.len() < 5 {
        return Err(CalibError::TooFewPoints {
            view: 0,
            need: 5,
            found: world.len(),
        });
    }
    let n = world.len() as f64;
    let mean = world.iter().sum::<Vector3<f64>>() / n;
    let cov = world
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum::<Matrix3<f64>>()
        / n;
    let mut eig: Vec<f64> = cov
        .symmetric_eigenvalues()
        .iter()
        .map(|v| v.max(0.0))
        .collect();
    eig.sort_by(|a, b| b.total_cmp(a));
    let extent = eig[0].sqrt();
    if extent.is_nan() || extent <= 0.0 {
        return Err(CalibError::degenerate("all target points coincide"));
    }
    if eig[1].sqrt() < 1e-9 * extent {
        return Err(CalibError::degenerate("the target points are collinear"));
    }
    let thickness = eig[2].sqrt() / extent;
    // Image points on one line: an edge-on plane, or points that coincide.
    match crate::stereo::collinear(image) {
        None => return Err(CalibError::degenerate("all image points coincide")),
        Some(true) => {
            return Err(CalibError::degenerate(
                "the image points are collinear: the target is seen edge-on",
            ))
        }
        Some(false) => {}
    }
    Ok((extent, thickness))
}

/// Calibrates one camera from target points `world` (mm, or any unit the
/// sensor constants do not care about: f and κ1 are in the sensor's mm)
/// and their observed pixels `image`.
///
/// A coplanar target need not lie on `z = 0`: its points are expressed in
/// a frame of their plane for the coplanar method and the pose mapped back.
///
/// # Errors
/// [`CalibError::PointCountMismatch`], [`CalibError::NotFinite`],
/// [`CalibError::Invalid`] (sensor), [`CalibError::TooFewPoints`] (coplanar
/// needs 5, non-coplanar 7), [`CalibError::Degenerate`] for coincident or
/// collinear points, coplanar points given as non-coplanar, an edge-on
/// view or a handedness problem; [`CalibError::Diverged`] when a stage
/// leaves the model's domain (f ≤ 0, points behind the camera, a lens that
/// folds the image) or fails to converge.
pub fn calibrate_tsai(
    world: &[Vector3<f64>],
    image: &[[f64; 2]],
    options: &TsaiOptions,
) -> Result<TsaiResult> {
    let (extent, thickness) = check_input(world, image, options)?;
    let exactly_planar = thickness < EXACTLY_PLANAR;
    let planar = thickness < NEARLY_PLANAR;
    let coplanar = match options.planarity {
        Planarity::Auto => planar,
        Planarity::Coplanar if !planar => {
            return Err(CalibError::degenerate(
                "the target points are not coplanar; calibrate them as a 3D target",
            ))
        }
        Planarity::Coplanar => true,
        Planarity::NonCoplanar if exactly_planar => {
            return Err(CalibError::degenerate(
                "the target points are (possibly) coplanar; use the coplanar method",
            ))
        }
        Planarity::NonCoplanar => false,
    };
    if !coplanar && world.len() < 7 {
        return Err(CalibError::TooFewPoints {
            view: 0,
            need: 7,
            found: world.len(),
        });
    }
    // The coplanar method needs z = 0: move the points into a frame of
    // their plane, X_p = Q·(X − o), and map the pose back at the end.
    let (q, o) = if coplanar {
        plane_frame(world)
    } else {
        (Matrix3::identity(), Vector3::zeros())
    };
    let local: Vec<Vector3<f64>> = world.iter().map(|x| q * (x - o)).collect();
    let mut best = run(&local, image, coplanar, Vector3::zeros(), options)?;
    let (ty, t_norm) = (
        best.stages[0].camera.pose.t.y,
        best.stages[0].camera.pose.t.norm(),
    );
    if ty.abs() < 0.05 * t_norm {
        let axes: &[usize] = if coplanar { &[0, 1] } else { &[0, 1, 2] };
        for &axis in axes {
            for sign in [-1.0, 1.0] {
                let mut delta = Vector3::zeros();
                delta[axis] = sign * 2.0 * extent;
                let shifted: Vec<Vector3<f64>> = local.iter().map(|x| x + delta).collect();
                if let Ok(r) = run(&shifted, image, coplanar, delta, options) {
                    if r.stages.last().map(|s| s.cost) < best.stages.last().map(|s| s.cost) {
                        best = r;
                    }
                }
            }
        }
    }
    // Back to the caller's world: X_c = R·X_p + T = R·Q·X + (T − R·Q·o).
    let map_back = |c: &mut TsaiCamera| {
        let r = c.pose.rotation();
        let t = c.pose.t;
        *c = TsaiCamera {
            pose: Pose::from_rotation(&(r * q), t - r * q * o),
            ..*c
        };
    };
    for s in &mut best.stages {
        map_back(&mut s.camera);
    }
    map_back(&mut best.camera);
    best.world_offset = q.transpose() * best.world_offset;
    let (errors, residuals_px) = tsai_errors(&best.camera, world, image)?;
    best.errors = errors;
    best.residuals_px = residuals_px;
    Ok(best)
}

/// A rotation `Q` and origin `o` with `Q·(X − o)` on `z = 0` for planar
/// points: the identity when they already are on `z = 0`, else the plane's
/// principal axes with `o` the foot of the world origin on the plane (so
/// the origin stays where the user put it, away from the centroid).
fn plane_frame(world: &[Vector3<f64>]) -> (Matrix3<f64>, Vector3<f64>) {
    let n = world.len() as f64;
    let mean = world.iter().sum::<Vector3<f64>>() / n;
    let extent = world.iter().map(|p| (p - mean).norm()).fold(0.0, f64::max);
    if world.iter().all(|p| p.z.abs() <= 1e-12 * extent) {
        return (Matrix3::identity(), Vector3::zeros());
    }
    let cov = world
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum::<Matrix3<f64>>();
    let eig = cov.symmetric_eigen();
    let mut idx = [0, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let e1: Vector3<f64> = eig.eigenvectors.column(idx[0]).into();
    let e2: Vector3<f64> = eig.eigenvectors.column(idx[1]).into();
    let e3 = e1.cross(&e2);
    let q = Matrix3::from_rows(&[e1.transpose(), e2.transpose(), e3.transpose()]);
    let o = e3 * e3.dot(&mean);
    (q, o)
}

/// The four (five) stages on points already in the method's frame.
fn run(
    world: &[Vector3<f64>],
    image: &[[f64; 2]],
    coplanar: bool,
    delta: Vector3<f64>,
    options: &TsaiOptions,
) -> Result<TsaiResult> {
    let lin = linear(world, image, coplanar, options)?;
    let mut stages = vec![TsaiStage {
        name: "linear",
        camera: lin,
        cost: {
            let mut r = vec![0.0; 2 * world.len()];
            sensor_residuals(&lin, world, image, &mut r);
            r.iter().map(|v| v * v).sum()
        },
        iterations: 0,
        std_errors: None,
    }];
    let r_max = sensor_points(image, options)
        .iter()
        .map(|d| d[0].hypot(d[1]))
        .fold(0.0, f64::max)
        .max(1e-9);
    let t_scale = lin.pose.t.norm().max(1e-9);
    let scales = [
        lin.f,
        1.0 / (r_max * r_max),
        1.0,
        1.0,
        1.0,
        1.0,
        1.0,
        1.0,
        t_scale,
        t_scale,
        t_scale,
    ];
    let pose_free = [R0, R0 + 1, R0 + 2, T0, T0 + 1, T0 + 2];
    let mut nic: Vec<usize> = pose_free.to_vec();
    nic.extend([K1, F]);
    if !coplanar {
        nic.push(SX);
    }
    let mut full = nic.clone();
    full.extend([CX, CY]);
    let plan: [(&'static str, &[usize], bool); 3] = [
        ("ftz", &[F, T0 + 2, K1], false),
        ("nic", &nic, false),
        ("full", &full, false),
    ];
    let mut converged = true;
    let mut iterations = 0;
    let mut camera = lin;
    let pixel_stage = [("pixel", full.as_slice(), true)];
    let extra: &[(&'static str, &[usize], bool)] = match options.objective {
        TsaiObjective::Sensor => &[],
        TsaiObjective::Pixel => &pixel_stage,
    };
    for &(name, free, pixel) in plan.iter().chain(extra) {
        let (s, ok) = stage(
            name,
            &camera,
            free,
            pixel,
            world,
            image,
            &scales,
            delta,
            &options.lm,
        )?;
        converged &= ok;
        iterations += s.iterations;
        camera = s.camera;
        stages.push(s);
    }
    if !converged {
        return Err(CalibError::Diverged {
            method: "Tsai calibration",
            message: format!(
                "a stage ran {} iterations without meeting a stopping rule",
                options.lm.max_iterations
            ),
        });
    }
    // Undo the offset: X_c = R·(X + Δ) + T′, so T = T′ + R·Δ.
    for s in &mut stages {
        s.camera.pose.t += s.camera.pose.rotation() * delta;
    }
    camera.pose.t += camera.pose.rotation() * delta;
    let std_errors = stages.last().and_then(|s| s.std_errors);
    Ok(TsaiResult {
        camera,
        coplanar,
        stages,
        world_offset: delta,
        errors: TsaiErrors::default(),
        std_errors,
        residuals_px: Vec::new(),
        iterations,
        converged,
    })
}

/// Willson's error statistics of `camera` on `world`/`image` (spec §10.1).
///
/// # Errors
/// [`CalibError::Diverged`] when a point projects behind the camera or
/// beyond what the lens can image.
pub fn tsai_errors(
    camera: &TsaiCamera,
    world: &[Vector3<f64>],
    image: &[[f64; 2]],
) -> Result<(TsaiErrors, Vec<f64>)> {
    let n = world.len().max(1) as f64;
    let rot = rotation_from_vector(&camera.pose.rvec);
    let dpx = camera.sensor.dpx();
    let dy = camera.sensor.dy;
    let fu = camera.sx * camera.f / dpx;
    let fv = camera.f / dy;
    let mut e = TsaiErrors::default();
    let mut residuals = Vec::with_capacity(world.len());
    let mut sse = 0.0;
    for (x, uv) in world.iter().zip(image) {
        let [u, v] = camera.project(x)?.ok_or_else(|| CalibError::Diverged {
            method: "Tsai calibration",
            message: "the calibrated camera has target points behind it".into(),
        })?;
        let d = (u - uv[0]).hypot(v - uv[1]);
        residuals.push(d);
        sse += d * d;
        e.mean_px += d / n;
        e.max_px = e.max_px.max(d);
        // Undistorted: the ideal pixel of the measurement vs the pinhole one.
        let [ui, vi] = camera.undistort_pixel(uv[0], uv[1]);
        let xc = rot * x + camera.pose.t;
        let (pu, pv) = (fu * xc.x / xc.z + camera.cx, fv * xc.y / xc.z + camera.cy);
        e.undistorted_mean_px += (ui - pu).hypot(vi - pv) / n;
        // Object space: the ray through the undistorted sensor point.
        let xu = (ui - camera.cx) * dpx / camera.sx;
        let yu = (vi - camera.cy) * dy;
        let ray = Vector3::new(xu, yu, camera.f).normalize();
        e.object_mean_mm += (xc - ray * ray.dot(&xc)).norm() / n;
        // Weng et al.: camera-frame error at the point's depth.
        let (ex, ey) = (xc.x - xu * xc.z / camera.f, xc.y - yu * xc.z / camera.f);
        let denom = xc.z * xc.z * (1.0 / (fu * fu) + 1.0 / (fv * fv)) / 12.0;
        e.normalised += ((ex * ex + ey * ey) / denom).sqrt() / n;
    }
    e.rms_px = (sse / n).sqrt();
    Ok((e, residuals))
}
