//! Camera pose from the body's key triangle (book §2.1.3.1, eqs. 2-15 …
//! 2-21; spec 02 §3.9): the rotation and translation of a camera of known
//! intrinsics relative to an object frame on the subject's upper trunk, from
//! the pixels of the three key joints `L_Shoulder`, `R_Shoulder` and `Chest`.
//!
//! # Method
//! 1. **Lowe's Newton iteration on the three key lines** `[B]`, with the
//!    book's eq. 2-18 as corrected by spec 02 §5 item 14:
//!    `(u, v) = (f·X'/(Z' + Dz) + Dx, f·Y'/(Z' + Dz) + Dy)`, `P' = R·P`,
//!    parameters `p = [Dx, Dy, Dz, ωx, ωy, ωz]`, the rotation increment
//!    composed as `R ← exp([Δω]×)·R` (§5 item 12). Each key line (L–R, C–L,
//!    C–R) gives two residuals, the signed distances (eq. 2-20 in unit-normal
//!    form, §5 item 16) of its two image endpoints from the projected model
//!    line: 6 equations for 6 unknowns, solved by LU, falling back to
//!    Levenberg–Marquardt (`λ0 = 1e-3`) when a step does not reduce the
//!    residual. It stops when every residual is below 1e-3 px, or fails after
//!    50 iterations.
//! 2. **Exact model** `[O, spec 02 §3.9 step 7]`: eq. 2-19 at the reference
//!    depth `Z = 0` (the triangle's centroid) gives `t_c = (Dx·Dz/f, Dy·Dz/f,
//!    Dz)`, then Gauss–Newton on the exact pinhole (2-15)/(2-16) with the
//!    three point residuals, so the pose agrees with true perspective.
//! 3. **Several starts, all P3P solutions** `[O, step 8]`: the start `R0`
//!    chosen from which shoulder is on the image's right (facing the camera
//!    or not), and `R0` turned by ±30° of yaw and ±20° of pitch. Three points
//!    leave up to four poses, and Newton from five starts need not find them
//!    all, so the closed-form solutions of Grunert's P3P system (by
//!    elimination to a quartic, whose roots are the eigenvalues of its
//!    companion matrix) are polished by step 2 too. Every distinct pose whose
//!    exact residual is below 0.01 px is kept, closest to `R0` first, so
//!    that reconstruction can choose among them by continuity over frames.
//!
//! A start that does not converge is reported as such ([`StartReport`]) and
//! never becomes a solution; when no pose at all reaches the residual bound,
//! [`key_triangle_pose`] fails with [`CalibError::Diverged`].
//!
//! # Conventions
//! Object frame `[B: "specified by our system"; values spec 02 §3.9]`: X the
//! body's left, Y up, Z forward; `L = (+a, b, 0)`, `R = (−a, b, 0)`,
//! `C = (c, 0, 0)` (`c = 0` for the isosceles triangle), moved so that the
//! centroid is the origin. Image coordinates `(u, v)` are relative to the
//! principal point, in pixels of focal length `f = fx`; pixels are first
//! undistorted with the camera's lens model. The pose is object→camera,
//! `X_c = R·X + t_c`, lengths in metres.

use crate::{CalibError, Result};
use nalgebra::{Matrix3, Matrix4, Matrix6, Vector3, Vector6};
use vbhas_motion::camera::{rotation_from_vector, skew_matrix, vector_from_rotation};
use vbhas_motion::camera::{Distortion, Intrinsics};

/// The three key joints in the object frame, metres: `[L_Shoulder,
/// R_Shoulder, Chest]`, centroid at the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyTriangle {
    /// `L_Shoulder`, `R_Shoulder`, `Chest`.
    pub points: [Vector3<f64>; 3],
}

impl KeyTriangle {
    /// The triangle with these side lengths (metres): between the shoulders,
    /// chest to left shoulder, chest to right shoulder. The shoulders lie on
    /// the X axis' parallel at `y = b`, the chest at `y = 0`.
    ///
    /// # Errors
    /// [`CalibError::Invalid`] for a length that is not finite and positive,
    /// [`CalibError::Degenerate`] when the lengths break the strict triangle
    /// inequality (a flat triangle fixes no pose).
    pub fn from_sides(shoulders_m: f64, chest_left_m: f64, chest_right_m: f64) -> Result<Self> {
        let sides = [shoulders_m, chest_left_m, chest_right_m];
        if sides.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(CalibError::invalid(format!(
                "key-triangle sides must be positive lengths, found {sides:?} m"
            )));
        }
        let a = shoulders_m / 2.0;
        // |C − L|² = (c − a)² + b², |C − R|² = (c + a)² + b².
        let c = (chest_right_m.powi(2) - chest_left_m.powi(2)) / (4.0 * a);
        let b2 = chest_left_m.powi(2) - (c - a).powi(2);
        let longest = sides.iter().copied().fold(0.0, f64::max);
        if !positive(b2 - 1e-12 * longest * longest) {
            return Err(CalibError::degenerate(format!(
                "key-triangle sides {shoulders_m}, {chest_left_m}, {chest_right_m} m make no \
                 triangle (each side must be shorter than the other two together)"
            )));
        }
        let b = b2.sqrt();
        let raw = [
            Vector3::new(a, b, 0.0),
            Vector3::new(-a, b, 0.0),
            Vector3::new(c, 0.0, 0.0),
        ];
        let centroid = (raw[0] + raw[1] + raw[2]) / 3.0;
        Ok(KeyTriangle {
            points: raw.map(|p| p - centroid),
        })
    }

    /// The vbhas16 triangle of a subject `height_m` tall (spec 02 §1.3):
    /// shoulders `0.20·Hs` apart, the chest `0.10·Hs` below their line.
    ///
    /// # Errors
    /// [`CalibError::Invalid`] for a height that is not finite and positive.
    pub fn from_height(height_m: f64) -> Result<Self> {
        if !(height_m.is_finite() && height_m > 0.0) {
            return Err(CalibError::invalid(format!(
                "subject height must be positive, found {height_m} m"
            )));
        }
        let leg = 0.10 * height_m * std::f64::consts::SQRT_2;
        Self::from_sides(0.20 * height_m, leg, leg)
    }
}

/// The horizontal field of view assumed when the focal length is not
/// known, degrees (spec 02 §3.9 `[O]`, book erratum 13: the book never
/// estimates it): a normal lens.
pub const FALLBACK_HFOV_DEG: f64 = 50.0;

/// Options of [`key_triangle_pose`]; defaults from spec 02 §3.9 and §7.4.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseParams {
    /// Newton iterations per start `[O]`: 50.
    pub max_iterations: usize,
    /// Newton stops when every line residual is below this, px `[O]`: 1e-3.
    pub tolerance_px: f64,
    /// First Levenberg–Marquardt damping `[O]`: 1e-3.
    pub lambda0: f64,
    /// Gauss–Newton iterations of the exact model `[O]`: 10.
    pub exact_iterations: usize,
    /// A pose is a solution when its exact RMS point residual is below
    /// this, px `[O]`: 0.01.
    pub accept_px: f64,
    /// Yaw of the extra starts, ± degrees `[O]`: 30.
    pub yaw_deg: f64,
    /// Pitch of the extra starts, ± degrees `[O]`: 20.
    pub pitch_deg: f64,
    /// Also polish the closed-form P3P solutions, so that every pose is
    /// found `[O]`: true.
    pub closed_form: bool,
}

impl Default for PoseParams {
    fn default() -> Self {
        PoseParams {
            max_iterations: 50,
            tolerance_px: 1e-3,
            lambda0: 1e-3,
            exact_iterations: 10,
            accept_px: 0.01,
            yaw_deg: 30.0,
            pitch_deg: 20.0,
            closed_form: true,
        }
    }
}

/// The Lowe parameters of a Newton start's end point (eq. 2-18).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoweParams {
    /// Image-plane offset u, px.
    pub dx: f64,
    /// Image-plane offset v, px.
    pub dy: f64,
    /// Depth of the reference point, metres.
    pub dz: f64,
    /// Rotation vector `W` of `R`.
    pub w: Vector3<f64>,
}

/// One pose of the camera relative to the object frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseSolution {
    /// Object→camera rotation.
    pub rotation: Matrix3<f64>,
    /// Object→camera translation `t_c`, metres.
    pub t: Vector3<f64>,
    /// RMS reprojection error of the three key joints through the exact
    /// model (with the lens distortion), px.
    pub residual_px: f64,
    /// Angle between this rotation and the start `R0`, degrees.
    pub angle_from_r0_deg: f64,
    /// Which starts reached this pose (`R0`, `yaw+30`, …, `p3p`).
    pub found_by: Vec<String>,
    /// The Lowe parameters, when a Newton start reached it.
    pub lowe: Option<LoweParams>,
}

/// What happened to one start.
#[derive(Debug, Clone, PartialEq)]
pub struct StartReport {
    /// `R0`, `yaw+30`, `yaw-30`, `pitch+20`, `pitch-20`, or `p3p k`.
    pub label: String,
    /// Whether it ended at a solution.
    pub converged: bool,
    /// Newton (or, for P3P starts, exact) iterations used.
    pub iterations: usize,
    /// Its final RMS residual, px, when finite.
    pub residual_px: Option<f64>,
    /// Index of the solution it reached.
    pub solution: Option<usize>,
    /// Why it failed.
    pub failure: Option<String>,
}

/// What [`key_triangle_pose`] finds.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyTrianglePose {
    /// Every distinct pose, closest to `R0` first.
    pub solutions: Vec<PoseSolution>,
    /// Every start, in order.
    pub starts: Vec<StartReport>,
    /// The start rotation chosen from the image (facing or not).
    pub r0: Matrix3<f64>,
    /// Whether the subject was taken to face the camera.
    pub facing: bool,
}

/// A pose some start reached: rotation, translation, the start's label and
/// its Lowe parameters.
type Found = (Matrix3<f64>, Vector3<f64>, String, Option<LoweParams>);

/// `x > 0`, false for NaN: the form every positivity check here needs.
fn positive(x: f64) -> bool {
    x > 0.0
}

/// The three key lines as (start, end) indices into `[L, R, C]`.
const LINES: [(usize, usize); 3] = [(0, 1), (2, 0), (2, 1)];
const NAMES: [&str; 3] = ["L_Shoulder", "R_Shoulder", "Chest"];

fn rx(deg: f64) -> Matrix3<f64> {
    rotation_from_vector(&Vector3::new(deg.to_radians(), 0.0, 0.0))
}

fn ry(deg: f64) -> Matrix3<f64> {
    rotation_from_vector(&Vector3::new(0.0, deg.to_radians(), 0.0))
}

/// Angle between two rotations, radians: of `D = A·Bᵀ`, `atan2(|axis|, cos)`
/// with `2·sin θ·axis` the skew part of `D` and `1 + 2·cos θ` its trace
/// (closed form: nalgebra's `from_matrix` iterates, and this runs for every
/// pair of poses found).
fn angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let d = a * b.transpose();
    let skew = Vector3::new(
        d[(2, 1)] - d[(1, 2)],
        d[(0, 2)] - d[(2, 0)],
        d[(1, 0)] - d[(0, 1)],
    );
    (0.5 * skew.norm()).atan2(0.5 * (d.trace() - 1.0))
}

/// The camera pose from the key joints' pixels `[L_Shoulder, R_Shoulder,
/// Chest]`, as the module doc describes.
///
/// # Errors
/// [`CalibError::NotFinite`] for a NaN or infinite pixel;
/// [`CalibError::Invalid`] for a focal length that is not positive, or a
/// pixel the lens model cannot undistort; [`CalibError::Degenerate`] for
/// coincident or collinear pixels; [`CalibError::Diverged`] when no start
/// reaches a pose within [`PoseParams::accept_px`].
pub fn key_triangle_pose(
    pixels: &[[f64; 2]; 3],
    intrinsics: &Intrinsics,
    distortion: &Distortion,
    model: &KeyTriangle,
    params: &PoseParams,
) -> Result<KeyTrianglePose> {
    for (i, p) in pixels.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(CalibError::NotFinite {
                what: format!("key-triangle pixel ({})", NAMES[i]),
                index: i,
            });
        }
    }
    let f = intrinsics.fx;
    if !(f.is_finite() && f > 0.0 && intrinsics.fy.is_finite() && intrinsics.fy > 0.0) {
        return Err(CalibError::invalid(format!(
            "focal length must be positive, found fx {} fy {}",
            intrinsics.fx, intrinsics.fy
        )));
    }
    // Ideal image points in pixels of focal length f, about the principal point.
    let mut q = [[0.0; 2]; 3];
    for (i, p) in pixels.iter().enumerate() {
        let [xd, yd] = intrinsics.to_normalised(p[0], p[1]);
        let [x, y] = distortion
            .undistort(xd, yd)
            .map_err(|e| CalibError::invalid(format!("{} pixel {p:?}: {e}", NAMES[i])))?;
        q[i] = [f * x, f * y];
    }
    let side = |i: usize, j: usize| (q[i][0] - q[j][0]).hypot(q[i][1] - q[j][1]);
    let longest = side(0, 1).max(side(0, 2)).max(side(1, 2));
    let cross =
        (q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[1][1] - q[0][1]) * (q[2][0] - q[0][0]);
    if !positive(longest) || cross.abs() <= 1e-9 * longest * longest {
        return Err(CalibError::degenerate(format!(
            "the key-triangle pixels L_Shoulder {:?}, R_Shoulder {:?}, Chest {:?} are {}",
            pixels[0],
            pixels[1],
            pixels[2],
            if longest > 0.0 {
                "collinear"
            } else {
                "one point"
            }
        )));
    }
    let facing = pixels[0][0] > pixels[1][0];
    let r0 = if facing {
        Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
    } else {
        Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0))
    };
    let problem = Problem {
        q,
        f,
        x: model.points,
        intrinsics: *intrinsics,
        distortion: *distortion,
        pixels: *pixels,
    };

    let mut starts: Vec<StartReport> = Vec::new();
    let mut found: Vec<Found> = Vec::new();
    let (yaw, pitch) = (params.yaw_deg, params.pitch_deg);
    let newton_starts = [
        ("R0".to_string(), r0),
        (format!("yaw+{yaw}"), r0 * ry(yaw)),
        (format!("yaw-{yaw}"), r0 * ry(-yaw)),
        (format!("pitch+{pitch}"), r0 * rx(pitch)),
        (format!("pitch-{pitch}"), r0 * rx(-pitch)),
    ];
    let image_shoulders = side(0, 1);
    let model_shoulders = (model.points[0] - model.points[1]).norm();
    let dz0 = f * model_shoulders
        / if image_shoulders > 0.0 {
            image_shoulders
        } else {
            longest
        };
    let (dx0, dy0) = (
        (q[0][0] + q[1][0] + q[2][0]) / 3.0,
        (q[0][1] + q[1][1] + q[2][1]) / 3.0,
    );
    for (label, r) in newton_starts {
        let lowe = problem.newton(r, [dx0, dy0, dz0], params);
        match lowe {
            Ok((r, d, iterations)) => {
                let t = Vector3::new(d[0] * d[2] / f, d[1] * d[2] / f, d[2]);
                let (r, t, _) = problem.exact(r, t, params.exact_iterations);
                let res = problem.rms_px(&r, &t);
                let ok = res.is_some_and(|e| e < params.accept_px);
                starts.push(StartReport {
                    label: label.clone(),
                    converged: ok,
                    iterations,
                    residual_px: res,
                    solution: None,
                    failure: (!ok).then(|| {
                        "the exact model's residual stays above the acceptance bound".to_string()
                    }),
                });
                if ok {
                    let w = vector_from_rotation(&r);
                    found.push((
                        r,
                        t,
                        label,
                        Some(LoweParams {
                            dx: d[0],
                            dy: d[1],
                            dz: d[2],
                            w,
                        }),
                    ));
                }
            }
            Err((iterations, residual, why)) => starts.push(StartReport {
                label,
                converged: false,
                iterations,
                residual_px: residual,
                solution: None,
                failure: Some(why),
            }),
        }
    }
    if params.closed_form {
        for (k, (r, t)) in problem.p3p().into_iter().enumerate() {
            let label = format!("p3p {k}");
            let (r, t, iterations) = problem.exact(r, t, params.exact_iterations);
            let res = problem.rms_px(&r, &t);
            let ok = res.is_some_and(|e| e < params.accept_px);
            starts.push(StartReport {
                label: label.clone(),
                converged: ok,
                iterations,
                residual_px: res,
                solution: None,
                failure: (!ok).then(|| "the polished P3P root does not fit".to_string()),
            });
            if ok {
                found.push((r, t, label, None));
            }
        }
    }
    // Distinct poses, closest to R0 first.
    let mut solutions: Vec<PoseSolution> = Vec::new();
    let mut owner: Vec<usize> = Vec::new();
    for (r, t, label, lowe) in found {
        let same = solutions.iter().position(|s| {
            angle_between(&s.rotation, &r) < 1e-6 && (s.t - t).norm() <= 1e-6 * t.norm().max(1e-9)
        });
        match same {
            Some(i) => {
                solutions[i].found_by.push(label);
                if solutions[i].lowe.is_none() {
                    solutions[i].lowe = lowe;
                }
                owner.push(i);
            }
            None => {
                owner.push(solutions.len());
                solutions.push(PoseSolution {
                    rotation: r,
                    t,
                    residual_px: problem.rms_px(&r, &t).unwrap_or(f64::INFINITY),
                    angle_from_r0_deg: angle_between(&r, &r0).to_degrees(),
                    found_by: vec![label],
                    lowe,
                });
            }
        }
    }
    if solutions.is_empty() {
        let best = starts
            .iter()
            .filter_map(|s| s.residual_px)
            .fold(f64::INFINITY, f64::min);
        return Err(CalibError::Diverged {
            method: "key-triangle pose",
            message: format!(
                "none of {} starts reached a pose within {} px (best {}); the pixels may not \
                 fit this triangle and focal length",
                starts.len(),
                params.accept_px,
                if best.is_finite() {
                    format!("{best:.3} px")
                } else {
                    "none finite".into()
                }
            ),
        });
    }
    let mut order: Vec<usize> = (0..solutions.len()).collect();
    order.sort_by(|&a, &b| {
        solutions[a]
            .angle_from_r0_deg
            .total_cmp(&solutions[b].angle_from_r0_deg)
    });
    let rank: Vec<usize> = {
        let mut rank = vec![0; order.len()];
        for (new, &old) in order.iter().enumerate() {
            rank[old] = new;
        }
        rank
    };
    let mut o = owner.into_iter();
    for s in starts.iter_mut().filter(|s| s.converged) {
        s.solution = o.next().map(|i| rank[i]);
    }
    let solutions = order.into_iter().map(|i| solutions[i].clone()).collect();
    Ok(KeyTrianglePose {
        solutions,
        starts,
        r0,
        facing,
    })
}

struct Problem {
    /// Ideal image points, px of focal length `f`, about the principal point.
    q: [[f64; 2]; 3],
    f: f64,
    /// Model points, object frame.
    x: [Vector3<f64>; 3],
    intrinsics: Intrinsics,
    distortion: Distortion,
    pixels: [[f64; 2]; 3],
}

type Failure = (usize, Option<f64>, String);

impl Problem {
    /// Lowe's projection (2-18) of model point `i` and its derivatives with
    /// respect to `[Dx, Dy, Dz, ωx, ωy, ωz]`; `None` behind the reference.
    fn lowe_project(
        &self,
        r: &Matrix3<f64>,
        d: [f64; 3],
        i: usize,
    ) -> Option<([f64; 2], [[f64; 6]; 2])> {
        let p = r * self.x[i];
        let z = p.z + d[2];
        if !positive(z) {
            return None;
        }
        let c = 1.0 / z;
        let f = self.f;
        let uv = [f * p.x * c + d[0], f * p.y * c + d[1]];
        // ∂(u, v)/∂P' and ∂P'/∂ω = −[P']×.
        let du = Vector3::new(f * c, 0.0, -f * p.x * c * c);
        let dv = Vector3::new(0.0, f * c, -f * p.y * c * c);
        let dp_dw = -skew_matrix(&p);
        let wu = dp_dw.transpose() * du;
        let wv = dp_dw.transpose() * dv;
        Some((
            uv,
            [
                [1.0, 0.0, du.z, wu.x, wu.y, wu.z],
                [0.0, 1.0, dv.z, wv.x, wv.y, wv.z],
            ],
        ))
    }

    /// The six line residuals (eq. 2-20 in unit-normal form) and their
    /// Jacobian rows (the normals held fixed, as Lowe does).
    fn line_system(&self, r: &Matrix3<f64>, d: [f64; 3]) -> Option<(Vector6<f64>, Matrix6<f64>)> {
        let proj = [
            self.lowe_project(r, d, 0)?,
            self.lowe_project(r, d, 1)?,
            self.lowe_project(r, d, 2)?,
        ];
        let mut e = Vector6::zeros();
        let mut j = Matrix6::zeros();
        for (l, &(a, b)) in LINES.iter().enumerate() {
            let (pa, pb) = (proj[a].0, proj[b].0);
            let dir = [pb[0] - pa[0], pb[1] - pa[1]];
            let len = dir[0].hypot(dir[1]);
            if !positive(len) {
                return None;
            }
            let n = [-dir[1] / len, dir[0] / len];
            for (k, &end) in [a, b].iter().enumerate() {
                let row = 2 * l + k;
                let (p, dp) = &proj[end];
                e[row] = n[0] * (self.q[end][0] - p[0]) + n[1] * (self.q[end][1] - p[1]);
                for c in 0..6 {
                    j[(row, c)] = n[0] * dp[0][c] + n[1] * dp[1][c];
                }
            }
        }
        Some((e, j))
    }

    /// Newton (LU, with an LM fallback) from rotation `r`, offsets `d`.
    /// Returns the rotation, `[Dx, Dy, Dz]` and the iterations, or why it
    /// failed.
    fn newton(
        &self,
        mut r: Matrix3<f64>,
        mut d: [f64; 3],
        params: &PoseParams,
    ) -> std::result::Result<(Matrix3<f64>, [f64; 3], usize), Failure> {
        let rms = |e: &Vector6<f64>| (e.norm_squared() / 6.0).sqrt();
        let Some((mut e, mut j)) = self.line_system(&r, d) else {
            return Err((
                0,
                None,
                "the start puts the triangle behind the camera".into(),
            ));
        };
        let mut lambda = params.lambda0;
        for it in 0..params.max_iterations {
            if e.amax() < params.tolerance_px {
                return Ok((r, d, it));
            }
            let step = |h: &Vector6<f64>| {
                let r2 = rotation_from_vector(&Vector3::new(h[3], h[4], h[5])) * r;
                let d2 = [d[0] + h[0], d[1] + h[1], d[2] + h[2]];
                (r2, d2)
            };
            let mut accepted = None;
            // The plain Newton step first (6 equations, 6 unknowns)…
            if let Some(h) = j.lu().solve(&e) {
                let (r2, d2) = step(&h);
                if let Some((e2, j2)) = self.line_system(&r2, d2) {
                    if e2.iter().all(|v| v.is_finite()) && rms(&e2) < rms(&e) {
                        accepted = Some((r2, d2, e2, j2));
                    }
                }
            }
            // …then Levenberg–Marquardt with growing damping.
            let (jtj, jte) = if accepted.is_none() {
                (j.transpose() * j, j.transpose() * e)
            } else {
                (Matrix6::zeros(), Vector6::zeros())
            };
            let mut tries = 0;
            while accepted.is_none() && tries < 12 {
                let damped = jtj + Matrix6::from_diagonal(&jtj.diagonal()) * lambda;
                if let Some(h) = damped.lu().solve(&jte) {
                    let (r2, d2) = step(&h);
                    if let Some((e2, j2)) = self.line_system(&r2, d2) {
                        if e2.iter().all(|v| v.is_finite()) && rms(&e2) < rms(&e) {
                            accepted = Some((r2, d2, e2, j2));
                            lambda = (lambda / 10.0).max(1e-12);
                            break;
                        }
                    }
                }
                lambda *= 10.0;
                tries += 1;
            }
            match accepted {
                Some((r2, d2, e2, j2)) => {
                    (r, d, e, j) = (r2, d2, e2, j2);
                }
                None => {
                    return Err((
                        it,
                        Some(rms(&e)),
                        format!("no step reduces the line residual ({:.3e} px)", rms(&e)),
                    ))
                }
            }
        }
        if e.amax() < params.tolerance_px {
            return Ok((r, d, params.max_iterations));
        }
        Err((
            params.max_iterations,
            Some(rms(&e)),
            format!(
                "{} iterations leave a line residual of {:.3e} px",
                params.max_iterations,
                e.amax()
            ),
        ))
    }

    /// Gauss–Newton on the exact pinhole (2-15)/(2-16), point residuals in
    /// ideal pixels, steps halved until the residual does not grow; returns
    /// the pose and the iterations used.
    fn exact(
        &self,
        mut r: Matrix3<f64>,
        mut t: Vector3<f64>,
        iterations: usize,
    ) -> (Matrix3<f64>, Vector3<f64>, usize) {
        let system = |r: &Matrix3<f64>, t: &Vector3<f64>| -> Option<(Vector6<f64>, Matrix6<f64>)> {
            let mut e = Vector6::zeros();
            let mut j = Matrix6::zeros();
            for i in 0..3 {
                let rp = r * self.x[i];
                let pc = rp + t;
                if !positive(pc.z) {
                    return None;
                }
                let iz = 1.0 / pc.z;
                let f = self.f;
                let du = Vector3::new(f * iz, 0.0, -f * pc.x * iz * iz);
                let dv = Vector3::new(0.0, f * iz, -f * pc.y * iz * iz);
                let dw = -skew_matrix(&rp);
                let (wu, wv) = (dw.transpose() * du, dw.transpose() * dv);
                e[2 * i] = self.q[i][0] - f * pc.x * iz;
                e[2 * i + 1] = self.q[i][1] - f * pc.y * iz;
                for c in 0..3 {
                    j[(2 * i, c)] = du[c];
                    j[(2 * i + 1, c)] = dv[c];
                    j[(2 * i, 3 + c)] = wu[c];
                    j[(2 * i + 1, 3 + c)] = wv[c];
                }
            }
            Some((e, j))
        };
        let Some((mut e, mut j)) = system(&r, &t) else {
            return (r, t, 0);
        };
        let mut used = 0;
        'outer: for _ in 0..iterations {
            used += 1;
            let Some(h) = j.lu().solve(&e) else { break };
            // The Gauss–Newton step, halved until it does not increase the
            // residual (far from a solution the full step can overshoot).
            let mut scale = 1.0;
            for _ in 0..20 {
                let hs = h * scale;
                let r2 = rotation_from_vector(&Vector3::new(hs[3], hs[4], hs[5])) * r;
                let t2 = t + Vector3::new(hs[0], hs[1], hs[2]);
                if let Some((e2, j2)) = system(&r2, &t2) {
                    if e2.norm() <= e.norm() {
                        let done = e2.norm() == e.norm() || hs.norm() <= 1e-15 * (1.0 + t.norm());
                        (r, t, e, j) = (r2, t2, e2, j2);
                        if done {
                            break 'outer;
                        }
                        continue 'outer;
                    }
                }
                scale *= 0.5;
            }
            break;
        }
        (r, t, used)
    }

    /// RMS distance, px, between the key joints' pixels and the model's
    /// projection through the full camera (lens included).
    fn rms_px(&self, r: &Matrix3<f64>, t: &Vector3<f64>) -> Option<f64> {
        let mut s = 0.0;
        for i in 0..3 {
            let pc = r * self.x[i] + t;
            if !positive(pc.z) {
                return None;
            }
            let [xd, yd] = self.distortion.apply(pc.x / pc.z, pc.y / pc.z);
            let [u, v] = self.intrinsics.to_pixel(xd, yd);
            s += (u - self.pixels[i][0]).powi(2) + (v - self.pixels[i][1]).powi(2);
        }
        let rms = (s / 3.0).sqrt();
        rms.is_finite().then_some(rms)
    }

    /// Closed-form P3P (Grunert 1841; Haralick et al. 1994 §2): with the
    /// distances `s2 = u·s1`, `s3 = v·s1` along the rays, the law of cosines
    /// for the three sides reduces to a quartic in `v`. Returns each pose
    /// (object→camera) whose distances are all positive.
    fn p3p(&self) -> Vec<(Matrix3<f64>, Vector3<f64>)> {
        let j: [Vector3<f64>; 3] =
            std::array::from_fn(|i| Vector3::new(self.q[i][0], self.q[i][1], self.f).normalize());
        // Points 1, 2, 3 = L, R, C; a, b, c the sides opposite them.
        let a2 = (self.x[1] - self.x[2]).norm_squared();
        let b2 = (self.x[0] - self.x[2]).norm_squared();
        let c2 = (self.x[0] - self.x[1]).norm_squared();
        let (ca, cb, cg) = (j[1].dot(&j[2]), j[0].dot(&j[2]), j[0].dot(&j[1]));
        let k = (a2 - c2) / b2;
        // u = N(v) / D(v).
        let n = [1.0 + k, -2.0 * k * cb, k - 1.0];
        let d = [2.0 * cg, -2.0 * ca];
        let q = [1.0, -2.0 * cb, 1.0];
        // D² + N² − 2·cγ·N·D − (c²/b²)·Q·D² = 0.
        let dd = poly_mul(&d, &d);
        let mut quartic = [0.0; 5];
        let terms = [
            (poly_mul(&dd, &[1.0]), 1.0),
            (poly_mul(&n, &n), 1.0),
            (poly_mul(&n, &d), -2.0 * cg),
            (poly_mul(&q, &dd), -c2 / b2),
        ];
        for (p, w) in terms {
            for (i, c) in p.iter().enumerate() {
                quartic[i] += w * c;
            }
        }
        let mut out = Vec::new();
        for v in real_roots(&quartic) {
            let den = d[0] + d[1] * v;
            if den.abs() < 1e-12 {
                continue;
            }
            let u = (n[0] + n[1] * v + n[2] * v * v) / den;
            let rad = 1.0 + u * u - 2.0 * u * cg;
            if !(rad > 0.0 && u > 0.0 && v > 0.0) {
                continue;
            }
            let s1 = (c2 / rad).sqrt();
            let pc = [j[0] * s1, j[1] * (u * s1), j[2] * (v * s1)];
            if let Some((r, t)) = rigid_fit(&self.x, &pc) {
                out.push((r, t));
            }
        }
        out
    }
}

/// Coefficients `[c0, c1, …]` of the product of two polynomials.
fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// The real roots of `c0 + c1·v + … + c4·v⁴` (eigenvalues of the companion
/// matrix with a small imaginary part, each polished by Newton's method).
fn real_roots(c: &[f64; 5]) -> Vec<f64> {
    let scale = c.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !positive(scale) || !scale.is_finite() {
        return Vec::new();
    }
    let mut deg = 4;
    while deg > 0 && c[deg].abs() <= 1e-14 * scale {
        deg -= 1;
    }
    let eval = |v: f64| {
        let (mut p, mut dp) = (0.0, 0.0);
        for i in (0..=deg).rev() {
            dp = dp * v + p;
            p = p * v + c[i];
        }
        (p, dp)
    };
    let candidates: Vec<f64> = match deg {
        0 => Vec::new(),
        1 => vec![-c[0] / c[1]],
        _ => {
            let mut m = Matrix4::<f64>::zeros();
            for i in 0..deg {
                m[(0, i)] = -c[deg - 1 - i] / c[deg];
            }
            for i in 1..deg {
                m[(i, i - 1)] = 1.0;
            }
            let sub = m.view((0, 0), (deg, deg)).clone_owned();
            sub.complex_eigenvalues()
                .iter()
                .filter(|z| z.im.abs() <= 1e-6 * (1.0 + z.re.abs()))
                .map(|z| z.re)
                .collect()
        }
    };
    candidates
        .into_iter()
        .map(|mut v| {
            for _ in 0..8 {
                let (p, dp) = eval(v);
                if dp == 0.0 {
                    break;
                }
                v -= p / dp;
            }
            v
        })
        .filter(|v| v.is_finite())
        .collect()
}

/// The rotation and translation with `R·x_i + t = y_i` for three
/// non-collinear pairs (Kabsch on centred points, reflection excluded).
fn rigid_fit(x: &[Vector3<f64>; 3], y: &[Vector3<f64>; 3]) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let mx = (x[0] + x[1] + x[2]) / 3.0;
    let my = (y[0] + y[1] + y[2]) / 3.0;
    let mut h = Matrix3::zeros();
    for i in 0..3 {
        h += (y[i] - my) * (x[i] - mx).transpose();
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut s = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        let imin = (0..3)
            .min_by(|&a, &b| svd.singular_values[a].total_cmp(&svd.singular_values[b]))
            .unwrap_or(2);
        s[(imin, imin)] = -1.0;
    }
    let r = u * s * vt;
    Some((r, my - r * mx))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_field_of_view_gives_its_focal_length() {
        use vbhas_motion::camera::focal_for_hfov;
        // 90° sees half the width at unit depth per side: f = W/2; the
        // fallback on 640 px is the 686.2 px `vbhas recon` warns of.
        assert!((focal_for_hfov(90.0, 640.0) - 320.0).abs() < 1e-9);
        assert!((focal_for_hfov(FALLBACK_HFOV_DEG, 640.0) - 686.24).abs() < 0.01);
    }

    fn intrinsics() -> Intrinsics {
        Intrinsics {
            fx: 800.0,
            fy: 800.0,
            cx: 319.5,
            cy: 239.5,
            skew: 0.0,
        }
    }

    /// Object→camera pose of a camera `dist` metres from the triangle,
    /// looking at it from yaw/pitch (degrees) about the body, rolled.
    fn pose(yaw: f64, pitch: f64, roll: f64, dist: f64) -> (Matrix3<f64>, Vector3<f64>) {
        // Facing the camera (R0) turned by yaw and pitch, rolled about the
        // optical axis, then placed off-centre.
        let r0 = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
        let roll_m = rotation_from_vector(&Vector3::new(0.0, 0.0, roll.to_radians()));
        let r = roll_m * r0 * ry(yaw) * rx(pitch);
        (r, Vector3::new(0.12, -0.08, dist))
    }

    fn project(
        r: &Matrix3<f64>,
        t: &Vector3<f64>,
        model: &KeyTriangle,
        k: &Intrinsics,
        d: &Distortion,
    ) -> [[f64; 2]; 3] {
        model.points.map(|p| {
            let pc = r * p + t;
            let [xd, yd] = d.apply(pc.x / pc.z, pc.y / pc.z);
            k.to_pixel(xd, yd)
        })
    }

    fn check_exact(sol: &KeyTrianglePose, r: &Matrix3<f64>, t: &Vector3<f64>) {
        let hit = sol
            .solutions
            .iter()
            .find(|s| (s.rotation - r).amax() < 1e-9 && (s.t - t).norm() < 1e-9 * t.norm());
        assert!(
            hit.is_some(),
            "true pose not among {} solutions: {:#?}",
            sol.solutions.len(),
            sol.solutions
        );
        assert!((1..=4).contains(&sol.solutions.len()));
        for s in &sol.solutions {
            assert!(s.residual_px < 1e-6, "{s:?}");
        }
    }

    #[test]
    fn exact_on_noise_free_triangles() -> Result<()> {
        let model = KeyTriangle::from_height(1.75)?;
        let k = intrinsics();
        let mut several = 0;
        for &(yaw, pitch, roll, dist) in &[
            (0.0, 0.0, 0.0, 4.0),
            (25.0, -10.0, 3.0, 3.0),
            (-40.0, 15.0, -5.0, 5.5),
            (70.0, 5.0, 10.0, 2.5),
            (160.0, -5.0, 0.0, 4.0),
            (-120.0, 30.0, 8.0, 6.0),
        ] {
            let (r, t) = pose(yaw, pitch, roll, dist);
            let px = project(&r, &t, &model, &k, &Distortion::NONE);
            let sol =
                key_triangle_pose(&px, &k, &Distortion::NONE, &model, &PoseParams::default())?;
            check_exact(&sol, &r, &t);
            if sol.solutions.len() > 1 {
                several += 1;
            }
            // Every solution reprojects the three pixels and is a rotation.
            for s in &sol.solutions {
                assert!((s.rotation.determinant() - 1.0).abs() < 1e-12);
                let back = project(&s.rotation, &s.t, &model, &k, &Distortion::NONE);
                for (a, b) in back.iter().zip(&px) {
                    assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 1e-6);
                }
            }
        }
        assert!(several > 0, "P3P ambiguity never seen");
        Ok(())
    }

    #[test]
    fn newton_alone_finds_a_near_frontal_pose_and_keeps_the_facing() -> Result<()> {
        let model = KeyTriangle::from_sides(0.36, 0.25, 0.26)?;
        let k = intrinsics();
        let (r, t) = pose(15.0, -8.0, 2.0, 3.5);
        let px = project(&r, &t, &model, &k, &Distortion::NONE);
        let params = PoseParams {
            closed_form: false,
            ..PoseParams::default()
        };
        let sol = key_triangle_pose(&px, &k, &Distortion::NONE, &model, &params)?;
        assert!(sol.facing);
        assert_eq!(sol.starts.len(), 5);
        assert!(sol.starts[0].converged, "{:?}", sol.starts[0]);
        let best = &sol.solutions[0];
        assert!((best.rotation - r).amax() < 1e-9 && (best.t - t).norm() < 1e-9 * t.norm());
        let lowe = best.lowe.expect("a Newton start found it");
        // Dz is the reference point's depth; (Dx, Dy) its image offsets.
        assert!((lowe.dz - t.z).abs() < 1e-3 * t.z, "{lowe:?}");
        assert!(best.found_by.contains(&"R0".to_string()));
        Ok(())
    }

    #[test]
    fn exact_through_a_distorting_lens() -> Result<()> {
        let model = KeyTriangle::from_height(1.6)?;
        let k = intrinsics();
        let d = Distortion {
            k1: -0.25,
            k2: 0.08,
            p1: 0.001,
            p2: -0.0005,
            k3: 0.0,
        };
        let (r, t) = pose(-30.0, 10.0, -4.0, 2.2);
        let px = project(&r, &t, &model, &k, &d);
        let sol = key_triangle_pose(&px, &k, &d, &model, &PoseParams::default())?;
        check_exact(&sol, &r, &t);
        Ok(())
    }

    #[test]
    fn degenerate_and_bad_inputs_are_refused() {
        let model = KeyTriangle::from_height(1.75).unwrap();
        let k = intrinsics();
        let d = Distortion::NONE;
        let p = PoseParams::default();
        let e = key_triangle_pose(
            &[[100.0, 100.0], [200.0, 110.0], [300.0, 120.0]],
            &k,
            &d,
            &model,
            &p,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("degenerate input") && e.contains("collinear"),
            "{e}"
        );
        let e = key_triangle_pose(&[[1.0, 1.0]; 3], &k, &d, &model, &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("one point"), "{e}");
        let e = key_triangle_pose(
            &[[f64::NAN, 1.0], [2.0, 3.0], [4.0, 9.0]],
            &k,
            &d,
            &model,
            &p,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("L_Shoulder") && e.contains("not finite"), "{e}");
        let e = KeyTriangle::from_sides(0.4, 0.1, 0.1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("make no triangle"), "{e}");
        assert!(KeyTriangle::from_sides(0.4, f64::NAN, 0.3).is_err());
        let mut k0 = k;
        k0.fx = 0.0;
        assert!(key_triangle_pose(
            &[[1.0, 1.0], [50.0, 2.0], [20.0, 40.0]],
            &k0,
            &d,
            &model,
            &p
        )
        .is_err());
    }

    #[test]
    fn no_pose_is_missing_from_the_solutions() -> Result<()> {
        // Exact Gauss–Newton from 300 scattered starts: every pose it
        // reaches must already be in the list (so the list is complete).
        let model = KeyTriangle::from_height(1.75)?;
        let k = intrinsics();
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for &(yaw, pitch, roll, dist) in &[
            (0.0, 0.0, 0.0, 4.0),
            (35.0, 10.0, 5.0, 3.0),
            (100.0, -20.0, 0.0, 5.0),
        ] {
            let (r, t) = pose(yaw, pitch, roll, dist);
            let px = project(&r, &t, &model, &k, &Distortion::NONE);
            let sol =
                key_triangle_pose(&px, &k, &Distortion::NONE, &model, &PoseParams::default())?;
            let problem = Problem {
                q: px.map(|p| [p[0] - k.cx, p[1] - k.cy]),
                f: k.fx,
                x: model.points,
                intrinsics: k,
                distortion: Distortion::NONE,
                pixels: px,
            };
            let mut reached = 0;
            for _ in 0..300 {
                let w = Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5)
                    * 2.0
                    * std::f64::consts::PI;
                let start_t = Vector3::new(0.0, 0.0, dist * (0.5 + next()));
                let (r2, t2, _) = problem.exact(rotation_from_vector(&w), start_t, 100);
                if problem.rms_px(&r2, &t2).is_some_and(|e| e < 1e-9) {
                    reached += 1;
                    assert!(
                        sol.solutions
                            .iter()
                            .any(|s| angle_between(&s.rotation, &r2) < 1e-6
                                && (s.t - t2).norm() < 1e-6 * t2.norm()),
                        "yaw {yaw}: a pose outside the {} solutions: {r2} {t2}",
                        sol.solutions.len()
                    );
                }
            }
            assert!(
                reached > 10,
                "yaw {yaw}: only {reached} random starts converged"
            );
        }
        Ok(())
    }

    #[test]
    fn lowe_jacobian_matches_central_differences() -> Result<()> {
        // Spec 02 §6.3 U-CAL-1: the derivatives of the fixed eq. 2-18 with
        // respect to [Dx, Dy, Dz, ω] against central differences.
        let model = KeyTriangle::from_sides(0.34, 0.22, 0.27)?;
        let problem = Problem {
            q: [[0.0; 2]; 3],
            f: 750.0,
            x: model.points,
            intrinsics: intrinsics(),
            distortion: Distortion::NONE,
            pixels: [[0.0; 2]; 3],
        };
        let r = rotation_from_vector(&Vector3::new(0.4, -2.2, 0.3));
        let d = [12.0, -7.5, 3.1];
        for i in 0..3 {
            let (_, jac) = problem.lowe_project(&r, d, i).expect("in front");
            for c in 0..6 {
                let h = 1e-6;
                let at = |s: f64| {
                    let mut dd = d;
                    let mut w = Vector3::zeros();
                    if c < 3 {
                        dd[c] += s;
                    } else {
                        w[c - 3] = s;
                    }
                    problem
                        .lowe_project(&(rotation_from_vector(&w) * r), dd, i)
                        .unwrap()
                        .0
                };
                let (p, m) = (at(h), at(-h));
                for row in 0..2 {
                    let fd = (p[row] - m[row]) / (2.0 * h);
                    let an = jac[row][c];
                    assert!(
                        (fd - an).abs() <= 1e-5 * (1.0 + an.abs()),
                        "point {i}, row {row}, parameter {c}: analytic {an}, numeric {fd}"
                    );
                }
            }
        }
        Ok(())
    }

    #[test]
    fn angle_between_rotations_is_the_turn_from_one_to_the_other() {
        let axis = Vector3::new(0.3, -0.8, 0.5).normalize();
        let base = rotation_from_vector(&Vector3::new(0.4, 1.1, -0.7));
        for angle in [0.0, 1e-7, 0.3, 2.0, std::f64::consts::PI - 1e-3] {
            let turned = rotation_from_vector(&(axis * angle)) * base;
            let got = angle_between(&turned, &base);
            assert!((got - angle).abs() < 1e-12, "{angle}: {got}");
            assert!((angle_between(&base, &turned) - angle).abs() < 1e-12);
        }
    }

    #[test]
    fn divergence_is_reported_not_returned() {
        let model = KeyTriangle::from_height(1.75).unwrap();
        let k = intrinsics();
        let (r, t) = pose(50.0, 20.0, 0.0, 3.0);
        let px = project(&r, &t, &model, &k, &Distortion::NONE);
        // One Newton iteration from each start, no closed form: nothing
        // converges, and the caller gets an error, not a pose.
        let params = PoseParams {
            max_iterations: 1,
            closed_form: false,
            ..PoseParams::default()
        };
        let e = key_triangle_pose(&px, &k, &Distortion::NONE, &model, &params)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("key-triangle pose did not converge: none of 5 starts"),
            "{e}"
        );
    }
}
