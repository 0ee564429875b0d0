//! Zhang's planar calibration (Zhang 1998, MSR-TR-98-71; book 3.2.1):
//! intrinsics, lens distortion and one pose per view from N ≥ 3 views of a
//! planar target.
//!
//! 1. A homography per view by the normalised DLT (Hartley), SVD by nalgebra.
//! 2. Closed-form intrinsics from `B = K⁻ᵀK⁻¹` (Zhang §3.1 and appendix B),
//!    with zero skew imposed exactly unless [`ZhangOptions::estimate_skew`].
//! 3. Extrinsics per view from `K⁻¹H` (§3.1), made a rotation by SVD.
//! 4. Radial distortion `k1, k2` by linear least squares (§3.3).
//! 5. Levenberg–Marquardt on all parameters, reprojection error in pixels
//!    ([`crate::lm`], analytic Jacobians of [`Camera`]).
//!
//! The default matches OpenCV's `calibrateCamera` flags for a plain call
//! that fixes `k3` and the tangential terms: zero skew, `k1, k2` only.

use crate::lm::{self, LmOptions};
use crate::{CalibError, Camera, Distortion, Intrinsics, Pose, Projection, Result};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// What to estimate; the default is OpenCV's (zero skew, `k1, k2`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ZhangOptions {
    /// Estimate the skew γ (Zhang's full model); zero when false (OpenCV).
    pub estimate_skew: bool,
    /// Estimate the tangential terms `p1, p2`.
    pub estimate_tangential: bool,
    /// Estimate the radial `k3` term.
    pub estimate_k3: bool,
    /// Levenberg–Marquardt stopping rules.
    pub lm: LmOptions,
}

/// A finished calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct ZhangResult {
    /// Refined intrinsics.
    pub intrinsics: Intrinsics,
    /// Refined distortion (fixed terms are zero).
    pub distortion: Distortion,
    /// Target→camera pose of each view, translation in model units.
    pub poses: Vec<Pose>,
    /// Closed-form intrinsics before refinement (step 2).
    pub initial_intrinsics: Intrinsics,
    /// Overall RMS reprojection error, px: `sqrt(Σ|e|² / points)` (OpenCV's).
    pub rms_px: f64,
    /// RMS reprojection error of each view, px.
    pub view_rms_px: Vec<f64>,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// True when the refinement met a stopping rule before its iteration limit.
    pub converged: bool,
}

impl ZhangResult {
    /// The camera of view `i` (its target as the world).
    pub fn camera(&self, i: usize) -> Option<Camera> {
        self.poses.get(i).map(|&pose| Camera {
            intrinsics: self.intrinsics,
            distortion: self.distortion,
            pose,
        })
    }
}

/// Reads whitespace-separated numbers, consecutive pairs as points (Zhang's
/// `Model.txt` and `dataN.txt`: `X Y` in the model, `u v` in each view).
///
/// # Errors
/// [`CalibError::Syntax`] with line and column for a token that is not a
/// finite number, or at the end for an odd count.
pub fn parse_points(text: &str) -> Result<Vec<[f64; 2]>> {
    let mut values = Vec::new();
    let (mut last_line, mut last_col) = (1, 1);
    for (li, line) in text.lines().enumerate() {
        let mut col = 0;
        for token in line.split(|c: char| c.is_whitespace()) {
            let start = col;
            col += token.chars().count() + 1;
            if token.is_empty() {
                continue;
            }
            let here = |message: String| CalibError::Syntax {
                line: li + 1,
                column: start + 1,
                message,
            };
            let v: f64 = token
                .parse()
                .map_err(|_| here(format!("expected a number, found '{token}'")))?;
            if !v.is_finite() {
                return Err(here(format!("expected a finite number, found '{token}'")));
            }
            values.push(v);
        }
        last_line = li + 1;
        last_col = line.chars().count() + 1;
    }
    if values.len() % 2 == 1 {
        return Err(CalibError::Syntax {
            line: last_line,
            column: last_col,
            message: format!(
                "odd number of values ({}): expected pairs of coordinates",
                values.len()
            ),
        });
    }
    Ok(values.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// Hartley's normalisation: centroid to the origin, mean distance √2.
fn normaliser(points: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0] / n, b + p[1] / n));
    let d = points
        .iter()
        .map(|p| (p[0] - mx).hypot(p[1] - my))
        .sum::<f64>()
        / n;
    if !(d > 0.0 && d.is_finite()) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / d;
    Some(Matrix3::new(
        s,
        0.0,
        -s * mx,
        0.0,
        s,
        -s * my,
        0.0,
        0.0,
        1.0,
    ))
}

fn apply(h: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
    let q = h * Vector3::new(p[0], p[1], 1.0);
    [q.x / q.z, q.y / q.z]
}

/// The singular vector of the smallest singular value of `a` and the
/// ratio of the two smallest singular values to the largest.
fn null_vector(a: DMatrix<f64>) -> Option<(DVector<f64>, f64, f64)> {
    let n = a.ncols();
    let svd = a.svd(false, true);
    let v_t = svd.v_t?;
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
    if order.len() < n {
        return None; // fewer rows than unknowns
    }
    let s = &svd.singular_values;
    let max = s[order[0]];
    let smallest = order[n - 1];
    let second = order[n - 2];
    Some((
        v_t.row(smallest).transpose(),
        s[smallest] / max,
        s[second] / max,
    ))
}

/// The homography `H` with `image ∝ H·(X, Y, 1)` by the normalised DLT.
///
/// # Errors
/// [`CalibError::TooFewPoints`] below 4 points, [`CalibError::Degenerate`]
/// when the points are collinear or coincident (in the model or the image)
/// or the target is seen edge-on.
pub fn homography(model: &[[f64; 2]], image: &[[f64; 2]], view: usize) -> Result<Matrix3<f64>> {
    if model.len() < 4 || image.len() != model.len() {
        return Err(CalibError::TooFewPoints {
            view,
            need: 4,
            found: model.len().min(image.len()),
        });
    }
    let collinear = || {
        CalibError::degenerate(format!(
            "view {view}: the points are collinear or coincident (in the model, or in the \
             image when the target is seen edge-on); a homography needs four points in \
             general position"
        ))
    };
    let tm = normaliser(model).ok_or_else(collinear)?;
    let ti = normaliser(image).ok_or_else(collinear)?;
    let mut a = DMatrix::zeros(2 * model.len(), 9);
    for (k, (&m, &i)) in model.iter().zip(image).enumerate() {
        let [x, y] = apply(&tm, m);
        let [u, v] = apply(&ti, i);
        let r = 2 * k;
        for (c, val) in [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u]
            .into_iter()
            .enumerate()
        {
            a[(r, c)] = val;
        }
        for (c, val) in [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v]
            .into_iter()
            .enumerate()
        {
            a[(r + 1, c)] = val;
        }
    }
    let (h, _, second) = null_vector(a).ok_or_else(collinear)?;
    if second < 1e-10 {
        return Err(collinear());
    }
    let hn = Matrix3::from_row_slice(h.as_slice());
    let sv = hn.singular_values();
    if sv.min() < 1e-8 * sv.max() {
        return Err(CalibError::degenerate(format!(
            "view {view}: the target is seen edge-on (its plane passes through the camera centre)"
        )));
    }
    let ti_inv = ti.try_inverse().ok_or_else(collinear)?;
    let mut hm = ti_inv * hn * tm;
    hm /= hm[(2, 2)].abs().max(hm.norm() * 1e-300);
    Ok(hm)
}

/// Closed-form intrinsics from homographies (Zhang 1998 §3.1, appendix B).
/// `norm` maps pixels to a well-conditioned frame; `B` is estimated there.
fn closed_form_intrinsics(
    homographies: &[Matrix3<f64>],
    norm: &Matrix3<f64>,
    estimate_skew: bool,
) -> Result<Intrinsics> {
    let v = |h: &Matrix3<f64>, i: usize, j: usize| -> [f64; 6] {
        let (hi, hj) = (h.column(i), h.column(j));
        [
            hi[0] * hj[0],
            hi[0] * hj[1] + hi[1] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ]
    };
    // With zero skew, B12 = 0 exactly: drop its column.
    let cols: Vec<usize> = if estimate_skew {
        (0..6).collect()
    } else {
        vec![0, 2, 3, 4, 5]
    };
    let mut a = DMatrix::zeros(2 * homographies.len(), cols.len());
    for (k, h) in homographies.iter().enumerate() {
        let mut hn = norm * h;
        hn /= hn.norm();
        let v12 = v(&hn, 0, 1);
        let v11 = v(&hn, 0, 0);
        let v22 = v(&hn, 1, 1);
        for (c, &col) in cols.iter().enumerate() {
            a[(2 * k, c)] = v12[col];
            a[(2 * k + 1, c)] = v11[col] - v22[col];
        }
    }
    let parallel = || {
        CalibError::degenerate(
            "the views do not constrain the intrinsics: the target has (nearly) the same \
             orientation in every view; tilt it differently between views",
        )
    };
    let (b, _, second) = null_vector(a).ok_or_else(parallel)?;
    if second < 1e-9 {
        return Err(parallel());
    }
    let mut full = [0.0; 6];
    for (c, &col) in cols.iter().enumerate() {
        full[col] = b[c];
    }
    let [b11, b12, b22, b13, b23, b33] = full;
    let den = b11 * b22 - b12 * b12;
    if den.is_nan() || den <= 0.0 || b11 == 0.0 {
        return Err(parallel());
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha2 = lambda / b11;
    let beta2 = lambda * b11 / den;
    if !(alpha2 > 0.0 && beta2 > 0.0) {
        return Err(parallel());
    }
    let (alpha, beta) = (alpha2.sqrt(), beta2.sqrt());
    let gamma = -b12 * alpha2 * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha2 / lambda;
    // K' = norm·K, so K = norm⁻¹·K'.
    let kp = Matrix3::new(alpha, gamma, u0, 0.0, beta, v0, 0.0, 0.0, 1.0);
    let k = norm.try_inverse().ok_or_else(parallel)? * kp;
    let k = k / k[(2, 2)];
    let mut intrinsics = Intrinsics {
        fx: k[(0, 0)],
        fy: k[(1, 1)],
        cx: k[(0, 2)],
        cy: k[(1, 2)],
        skew: k[(0, 1)],
    };
    if !estimate_skew {
        intrinsics.skew = 0.0;
    }
    if [intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy]
        .iter()
        .any(|v| !v.is_finite())
    {
        return Err(parallel());
    }
    Ok(intrinsics)
}

/// The pose of a view from its homography (Zhang 1998 §3.1).
pub(crate) fn pose_from_homography(k: &Intrinsics, h: &Matrix3<f64>) -> Option<Pose> {
    let k_inv = k.k().try_inverse()?;
    let m = k_inv * h;
    let (c1, c2, c3) = (m.column(0), m.column(1), m.column(2));
    let mut s = 1.0 / c1.norm();
    if c3.z * s < 0.0 {
        s = -s; // the target is in front of the camera
    }
    let r1 = c1 * s;
    let r2 = c2 * s;
    let r3 = r1.cross(&r2);
    let r = Matrix3::from_columns(&[r1, r2, r3]);
    let t = c3 * s;
    if r.iter().chain(t.iter()).any(|v| !v.is_finite()) {
        return None;
    }
    Some(Pose::from_rotation(&r, t))
}

/// Which camera-wide parameters a refinement moves: `fx, fy, cx, cy`,
/// `k1, k2` always, skew, `p1, p2` and `k3` when set (fixed ones stay at
/// zero). Shared with the joint stereo refinement ([`crate::stereo`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Layout {
    pub(crate) skew: bool,
    pub(crate) tangential: bool,
    pub(crate) k3: bool,
}

impl Layout {
    /// How many camera-wide parameters move.
    pub(crate) fn n_camera(&self) -> usize {
        4 + usize::from(self.skew) + 2 + 2 * usize::from(self.tangential) + usize::from(self.k3)
    }

    /// Appends the moving camera parameters to `p`.
    pub(crate) fn pack_camera(&self, k: &Intrinsics, d: &Distortion, p: &mut Vec<f64>) {
        p.extend([k.fx, k.fy, k.cx, k.cy]);
        if self.skew {
            p.push(k.skew);
        }
        p.extend([d.k1, d.k2]);
        if self.tangential {
            p.extend([d.p1, d.p2]);
        }
        if self.k3 {
            p.push(d.k3);
        }
    }

    /// The camera of the first [`Layout::n_camera`] values of `p`.
    pub(crate) fn unpack_camera(&self, p: &[f64]) -> (Intrinsics, Distortion) {
        let mut it = p.iter().copied();
        let mut next = || it.next().unwrap_or(0.0);
        let (fx, fy, cx, cy) = (next(), next(), next(), next());
        let skew = if self.skew { next() } else { 0.0 };
        let (k1, k2) = (next(), next());
        let (p1, p2) = if self.tangential {
            (next(), next())
        } else {
            (0.0, 0.0)
        };
        let k3 = if self.k3 { next() } else { 0.0 };
        (
            Intrinsics {
                fx,
                fy,
                cx,
                cy,
                skew,
            },
            Distortion { k1, k2, p1, p2, k3 },
        )
    }

    fn pack(&self, k: &Intrinsics, d: &Distortion, poses: &[Pose]) -> DVector<f64> {
        let mut p = Vec::with_capacity(self.n_camera() + 6 * poses.len());
        self.pack_camera(k, d, &mut p);
        for pose in poses {
            p.extend(pose.rvec.iter());
            p.extend(pose.t.iter());
        }
        DVector::from_vec(p)
    }

    fn unpack(&self, p: &DVector<f64>, views: usize) -> (Intrinsics, Distortion, Vec<Pose>) {
        let nc = self.n_camera();
        let (k, d) = self.unpack_camera(&p.as_slice()[..nc]);
        let poses = (0..views)
            .map(|v| {
                let o = nc + 6 * v;
                Pose {
                    rvec: Vector3::new(p[o], p[o + 1], p[o + 2]),
                    t: Vector3::new(p[o + 3], p[o + 4], p[o + 5]),
                }
            })
            .collect();
        (k, d, poses)
    }

    /// Where each moving camera parameter sits, in packing order: `(true,
    /// i)` is `[fx, fy, cx, cy, skew][i]`, `(false, i)` is `[k1, k2, p1,
    /// p2, k3][i]` (the order of [`Projection`]'s Jacobian rows).
    pub(crate) fn slots(&self) -> Vec<(bool, usize)> {
        let mut c = vec![(true, 0), (true, 1), (true, 2), (true, 3)];
        if self.skew {
            c.push((true, 4));
        }
        c.extend([(false, 0), (false, 1)]);
        if self.tangential {
            c.extend([(false, 2), (false, 3)]);
        }
        if self.k3 {
            c.push((false, 4));
        }
        c
    }

    /// Writes `∂(u, v)` of `pr` w.r.t. the moving camera parameters into
    /// rows `row`, `row + 1` of `j` from column `col`.
    pub(crate) fn fill_jacobian(
        &self,
        pr: &Projection,
        j: &mut DMatrix<f64>,
        row: usize,
        col: usize,
    ) {
        for (c, (intrinsic, i)) in self.slots().into_iter().enumerate() {
            for a in 0..2 {
                j[(row + a, col + c)] = if intrinsic {
                    pr.d_intrinsics[a][i]
                } else {
                    pr.d_distortion[a][i]
                };
            }
        }
    }
}

/// Residuals (projected − observed, px) and their Jacobian.
fn residuals(
    layout: &Layout,
    p: &DVector<f64>,
    model: &[Vector3<f64>],
    views: &[Vec<[f64; 2]>],
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let (k, d, poses) = layout.unpack(p, views.len());
    let nc = layout.n_camera();
    let rows = 2 * model.len() * views.len();
    let mut r = DVector::zeros(rows);
    let mut j = DMatrix::zeros(rows, p.len());
    let mut row = 0;
    for (vi, (pose, image)) in poses.iter().zip(views).enumerate() {
        let cam = Camera {
            intrinsics: k,
            distortion: d,
            pose: *pose,
        };
        let rot = pose.rotation();
        let base = nc + 6 * vi;
        for (x, obs) in model.iter().zip(image) {
            let pr = cam.project_with_rotation(&rot, x)?;
            layout.fill_jacobian(&pr, &mut j, row, 0);
            for a in 0..2 {
                r[row + a] = pr.pixel[a] - obs[a];
                for c in 0..3 {
                    j[(row + a, base + c)] = pr.d_rvec[a][c];
                    j[(row + a, base + 3 + c)] = pr.d_t[a][c];
                }
            }
            row += 2;
        }
    }
    Some((r, j))
}

/// One view's image points: one per model point (`expected`), all finite;
/// `what` names a point in the error (`view 2 point`).
pub(crate) fn check_view_points(
    points: &[[f64; 2]],
    expected: usize,
    view: usize,
    what: impl FnOnce() -> String,
) -> Result<()> {
    if points.len() != expected {
        return Err(CalibError::PointCountMismatch {
            view,
            found: points.len(),
            expected,
        });
    }
    if let Some(i) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(CalibError::NotFinite {
            what: what(),
            index: i,
        });
    }
    Ok(())
}

fn check_input(model: &[[f64; 2]], views: &[Vec<[f64; 2]>]) -> Result<()> {
    if views.len() < 3 {
        return Err(CalibError::TooFewViews {
            method: "Zhang calibration",
            need: 3,
            found: views.len(),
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
    for (vi, view) in views.iter().enumerate() {
        check_view_points(view, model.len(), vi, || format!("view {vi} point"))?;
    }
    if model.len() < 4 {
        return Err(CalibError::TooFewPoints {
            view: 0,
            need: 4,
            found: model.len(),
        });
    }
    Ok(())
}

/// Calibrates from N ≥ 3 views of a planar target: `model` are the target
/// points (X, Y) on Z = 0, `views[i]` the same points in image `i`, pixels.
///
/// # Errors
/// [`CalibError::TooFewViews`], [`CalibError::PointCountMismatch`],
/// [`CalibError::NotFinite`], [`CalibError::TooFewPoints`] for bad input;
/// [`CalibError::Degenerate`] when the views do not determine the camera
/// (collinear points, edge-on or mutually parallel views);
/// [`CalibError::Diverged`] when the refinement produces no usable camera.
pub fn calibrate_plane(
    model: &[[f64; 2]],
    views: &[Vec<[f64; 2]>],
    options: &ZhangOptions,
) -> Result<ZhangResult> {
    check_input(model, views)?;
    let homographies = views
        .iter()
        .enumerate()
        .map(|(i, v)| homography(model, v, i))
        .collect::<Result<Vec<_>>>()?;
    let all: Vec<[f64; 2]> = views.iter().flatten().copied().collect();
    let norm =
        normaliser(&all).ok_or_else(|| CalibError::degenerate("all image points coincide"))?;
    let initial = closed_form_intrinsics(&homographies, &norm, options.estimate_skew)?;
    let poses = homographies
        .iter()
        .enumerate()
        .map(|(i, h)| {
            pose_from_homography(&initial, h).ok_or_else(|| {
                CalibError::degenerate(format!("view {i}: no pose fits its homography"))
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let model3: Vec<Vector3<f64>> = model
        .iter()
        .map(|p| Vector3::new(p[0], p[1], 0.0))
        .collect();

    // Radial distortion by linear least squares (Zhang §3.3).
    let mut ata = nalgebra::Matrix2::<f64>::zeros();
    let mut atb = nalgebra::Vector2::<f64>::zeros();
    for (pose, image) in poses.iter().zip(views) {
        let rot = pose.rotation();
        for (x, obs) in model3.iter().zip(image) {
            let xc = rot * x + pose.t;
            let (xn, yn) = (xc.x / xc.z, xc.y / xc.z);
            let r2 = xn * xn + yn * yn;
            let [u, v] = initial.to_pixel(xn, yn);
            for (d, o) in [(u - initial.cx, obs[0] - u), (v - initial.cy, obs[1] - v)] {
                let row = nalgebra::Vector2::new(d * r2, d * r2 * r2);
                ata += row * row.transpose();
                atb += row * o;
            }
        }
    }
    let k12 = ata
        .try_inverse()
        .map(|inv| inv * atb)
        .filter(|k| k.iter().all(|v| v.is_finite()))
        .unwrap_or_default();
    let distortion = Distortion {
        k1: k12[0],
        k2: k12[1],
        ..Distortion::NONE
    };

    let layout = Layout {
        skew: options.estimate_skew,
        tangential: options.estimate_tangential,
        k3: options.estimate_k3,
    };
    let p0 = layout.pack(&initial, &distortion, &poses);
    let diverged = |message: String| CalibError::Diverged {
        method: "Zhang refinement",
        message,
    };
    let (p, report) = lm::minimise(p0, |p| residuals(&layout, p, &model3, views), options.lm)
        .ok_or_else(|| {
            diverged("the closed-form start puts target points behind the camera".into())
        })?;
    let (intrinsics, distortion, poses) = layout.unpack(&p, views.len());
    if !(intrinsics.fx > 0.0 && intrinsics.fy > 0.0) || p.iter().any(|v| !v.is_finite()) {
        return Err(diverged(format!(
            "the refined focal lengths are not positive (fx {}, fy {})",
            intrinsics.fx, intrinsics.fy
        )));
    }
    let (r, _) = residuals(&layout, &p, &model3, views)
        .ok_or_else(|| diverged("refined poses put target points behind the camera".into()))?;
    let per_view = 2 * model.len();
    let view_rms_px = r
        .as_slice()
        .chunks(per_view)
        .map(|c| (c.iter().map(|e| e * e).sum::<f64>() / model.len() as f64).sqrt())
        .collect();
    let rms_px = (r.norm_squared() / (model.len() * views.len()) as f64).sqrt();
    Ok(ZhangResult {
        intrinsics,
        distortion,
        poses,
        initial_intrinsics: initial,
        rms_px,
        view_rms_px,
        iterations: report.iterations,
        converged: report.converged,
    })
}
