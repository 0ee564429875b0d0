//! 3D accuracy of joint positions (DESIGN §6: "MPJPE (mm)"; issue 3 item 3):
//! MPJPE after root alignment, PA-MPJPE after a per-frame similarity
//! Procrustes fit, per joint, and bone-length variation over time.
//!
//! Either side is a [`Joints3d`]: a `points3d` document as it is
//! ([`Joints3d::from_points3d`]), or a motion's `vbhas16` joint positions
//! ([`Joints3d::from_motion`], through [`JointMap`]), so any mappable
//! skeleton compares with a `points3d` of vbhas16 names. Joints are matched
//! by name.
//!
//! # Definitions
//! - **root**: `Root` when both sides have it, else the truth's first joint
//!   (a root, as parents come first) when the result has it too.
//! - **`mpjpe_mm`**: the mean over frames and compared joints (the root
//!   included, whose error is then 0) of `|(r_j − r_root) − (t_j − t_root)|`,
//!   in mm. A frame where either root is unknown is skipped
//!   (`frames_skipped`); an unknown joint in a frame is skipped and counted in
//!   `missing`.
//! - **`pa_mpjpe_mm`**: per frame, the similarity `s·R·x + c` that best maps
//!   the result's known compared joints onto the truth's (Umeyama 1991, via
//!   nalgebra's SVD, reflections excluded), then the mean error as above. A
//!   frame with fewer than 3 common known joints, or whose truth joints are
//!   collinear, is skipped (`pa_frames_skipped`).
//! - **`bone_cv`**: for each bone of the result (a joint and its parent, both
//!   known in at least 2 frames), the coefficient of variation of its length
//!   over the frames (population standard deviation / mean), then the mean
//!   over bones. `truth_bone_cv` is the same number for the truth. A rigid
//!   skeleton gives 0.

use crate::error::{resolve_range, some_names, EvalError, Result};
use glam::DVec3;
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use vbhas_motion::{fk_all, JointMap, Motion, Points3d, VBHAS16_JOINTS, VBHAS16_PARENTS};

/// Named joint positions over time, metres, world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Joints3d {
    /// Frames per second.
    pub fps: f64,
    /// Joint names.
    pub names: Vec<String>,
    /// Parent of each joint (index into `names`), `None` for a root.
    pub parents: Vec<Option<usize>>,
    /// `frames[k][j]`: position of joint `j` at frame `k`, if known.
    pub frames: Vec<Vec<Option<DVec3>>>,
}

impl Joints3d {
    /// The joints of a `points3d` document, as they are.
    pub fn from_points3d(p: &Points3d) -> Joints3d {
        Joints3d {
            fps: p.fps,
            names: p.joints.clone(),
            parents: p.parents.clone(),
            frames: p.frames.iter().map(|f| f.positions.clone()).collect(),
        }
    }

    /// The 16 `vbhas16` joints of a motion: the world positions ([`fk_all`])
    /// of the nodes `map` (or [`JointMap::detect`]) assigns them, under the
    /// vbhas16 names and parents.
    ///
    /// # Errors
    /// [`EvalError::Motion`] when the skeleton does not map onto vbhas16
    /// (the message lists the joints it lacks).
    pub fn from_motion(motion: &Motion, map: Option<&JointMap>) -> Result<Joints3d> {
        let map = JointMap::given_or_detected(&motion.skeleton, map)?;
        let n = motion.skeleton.joints.len();
        let world = fk_all(motion);
        Ok(Joints3d {
            fps: motion.fps(),
            names: VBHAS16_JOINTS.iter().map(|s| s.to_string()).collect(),
            parents: VBHAS16_PARENTS.to_vec(),
            frames: world
                .chunks_exact(n.max(1))
                .map(|row| map.nodes.iter().map(|&i| Some(row[i].position)).collect())
                .collect(),
        })
    }

    /// The index of joint `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
}

/// The numbers of one joint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointReport3d {
    /// Joint name.
    pub name: String,
    /// Frames where both sides know it (and the roots).
    pub pairs: usize,
    /// Mean root-aligned error, mm.
    pub mpjpe_mm: Option<f64>,
    /// Mean error after the per-frame Procrustes fit, mm.
    pub pa_mpjpe_mm: Option<f64>,
    /// Largest root-aligned error, mm.
    pub max_mm: Option<f64>,
}

/// Length statistics of one bone.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoneReport {
    /// The child joint.
    pub joint: String,
    /// Its parent.
    pub parent: String,
    /// Mean length, metres.
    pub mean_m: f64,
    /// Coefficient of variation of the length.
    pub cv: f64,
}

/// What [`eval_3d`] finds. Field names are an interface (`--json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report3d {
    /// Frames compared, `[start, end)`.
    pub frames: [usize; 2],
    /// The joint both sides are aligned at.
    pub root: String,
    /// (frame, joint) pairs in MPJPE.
    pub pairs: usize,
    /// (frame, joint) pairs skipped because a position is unknown.
    pub missing: usize,
    /// Frames skipped because a root is unknown.
    pub frames_skipped: usize,
    /// Frames left out of PA-MPJPE (too few or collinear joints).
    pub pa_frames_skipped: usize,
    /// MPJPE after root alignment, mm.
    pub mpjpe_mm: Option<f64>,
    /// PA-MPJPE, mm.
    pub pa_mpjpe_mm: Option<f64>,
    /// Mean coefficient of variation of the result's bone lengths.
    pub bone_cv: Option<f64>,
    /// The same for the truth.
    pub truth_bone_cv: Option<f64>,
    /// Per compared joint, in the truth's order.
    pub joints: Vec<JointReport3d>,
    /// Per bone of the result.
    pub bones: Vec<BoneReport>,
}

/// The similarity `(s, R, c)` with `s·R·x_i + c ≈ y_i` in least squares
/// (Umeyama 1991, eqs. 40–42), reflections excluded; `None` when `y` is
/// degenerate (fewer than 3 points, or collinear) or `x` is a single point.
pub fn similarity_procrustes(x: &[DVec3], y: &[DVec3]) -> Option<(f64, Matrix3<f64>, DVec3)> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return None;
    }
    let mx = x.iter().copied().sum::<DVec3>() / n as f64;
    let my = y.iter().copied().sum::<DVec3>() / n as f64;
    let v = |d: DVec3| Vector3::new(d.x, d.y, d.z);
    let mut cov = Matrix3::<f64>::zeros();
    let (mut var_x, mut var_y) = (0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (a, b) = (*a - mx, *b - my);
        cov += v(b) * v(a).transpose();
        var_x += a.length_squared();
        var_y += b.length_squared();
    }
    cov /= n as f64;
    var_x /= n as f64;
    var_y /= n as f64;
    let svd = cov.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let sv = svd.singular_values;
    // Collinear truth: the second singular value of the cross-covariance
    // vanishes and the rotation about the line is undetermined.
    let mut order = [sv[0], sv[1], sv[2]];
    order.sort_by(|a, b| b.total_cmp(a));
    if var_x <= 0.0 || var_y <= 0.0 || order[1] <= 1e-12 * order[0].max(f64::MIN_POSITIVE) {
        return None;
    }
    let mut s_diag = Vector3::new(1.0, 1.0, 1.0);
    if u.determinant() * vt.determinant() < 0.0 {
        // Flip the axis of the smallest singular value.
        let imin = (0..3).min_by(|&i, &j| sv[i].total_cmp(&sv[j])).unwrap_or(2);
        s_diag[imin] = -1.0;
    }
    let r = u * Matrix3::from_diagonal(&s_diag) * vt;
    let scale = (0..3).map(|i| sv[i] * s_diag[i]).sum::<f64>() / var_x;
    let rmx = r * v(mx);
    let c = my - DVec3::new(rmx.x, rmx.y, rmx.z) * scale;
    Some((scale, r, c))
}

fn apply(s: f64, r: &Matrix3<f64>, c: DVec3, p: DVec3) -> DVec3 {
    let q = r * Vector3::new(p.x, p.y, p.z);
    DVec3::new(q.x, q.y, q.z) * s + c
}

/// Mean bone-length CV of `j` over frames `[a, b)`, with the bones.
fn bone_stats(j: &Joints3d, a: usize, b: usize) -> (Option<f64>, Vec<BoneReport>) {
    let mut bones = Vec::new();
    for (c, parent) in j.parents.iter().enumerate() {
        let Some(p) = *parent else { continue };
        let lengths: Vec<f64> = j.frames[a..b]
            .iter()
            .filter_map(|f| Some((f[c]? - f[p]?).length()))
            .collect();
        if lengths.len() < 2 {
            continue;
        }
        let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
        if mean <= 0.0 {
            continue;
        }
        let var = lengths.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / lengths.len() as f64;
        bones.push(BoneReport {
            joint: j.names[c].clone(),
            parent: j.names[p].clone(),
            mean_m: mean,
            cv: var.sqrt() / mean,
        });
    }
    let cv =
        (!bones.is_empty()).then(|| bones.iter().map(|b| b.cv).sum::<f64>() / bones.len() as f64);
    (cv, bones)
}

/// Compares `result` with `truth` as the module doc defines; `frames` is a
/// half-open range of frame indices (all frames when `None`).
///
/// # Errors
/// [`EvalError::NoCommonJoints`], [`EvalError::FrameMismatch`] (different
/// frame counts), [`EvalError::BadRange`], and [`EvalError::Invalid`] when
/// no root joint is shared.
pub fn eval_3d(
    truth: &Joints3d,
    result: &Joints3d,
    frames: Option<(usize, usize)>,
) -> Result<Report3d> {
    let common: Vec<(usize, usize)> = truth
        .names
        .iter()
        .enumerate()
        .filter_map(|(t, name)| result.index(name).map(|r| (t, r)))
        .collect();
    if common.is_empty() {
        return Err(EvalError::NoCommonJoints {
            truth: some_names(&truth.names),
            result: some_names(&result.names),
        });
    }
    let (tn, rn) = (truth.frames.len(), result.frames.len());
    if tn != rn {
        return Err(EvalError::FrameMismatch {
            truth: format!("{tn} frames"),
            result: format!("{rn} frames"),
        });
    }
    let (a, b) = resolve_range(frames, 0, tn)?;
    let root = common
        .iter()
        .position(|&(t, _)| truth.names[t] == "Root")
        .or_else(|| common.iter().position(|&(t, _)| t == 0))
        .ok_or_else(|| {
            let first = truth.names.first().map_or("", String::as_str);
            EvalError::invalid(if first == "Root" || truth.index("Root").is_some() {
                "no root joint to align at: 'Root' is not in the result".to_string()
            } else {
                format!(
                    "no root joint to align at: neither 'Root' nor the truth's first joint \
                     '{first}' is in both"
                )
            })
        })?;
    let (troot, rroot) = common[root];

    let m = common.len();
    let mut err: Vec<Vec<f64>> = vec![Vec::new(); m];
    let mut pa_err: Vec<Vec<f64>> = vec![Vec::new(); m];
    let (mut missing, mut skipped, mut pa_skipped) = (0, 0, 0);
    for k in a..b {
        let (tf, rf) = (&truth.frames[k], &result.frames[k]);
        let (Some(t0), Some(r0)) = (tf[troot], rf[rroot]) else {
            skipped += 1;
            continue;
        };
        let mut known = Vec::with_capacity(m);
        for (c, &(tj, rj)) in common.iter().enumerate() {
            match (tf[tj], rf[rj]) {
                (Some(t), Some(r)) => {
                    err[c].push(((r - r0) - (t - t0)).length() * 1e3);
                    known.push((c, t, r));
                }
                _ => missing += 1,
            }
        }
        let xs: Vec<DVec3> = known.iter().map(|k| k.2).collect();
        let ys: Vec<DVec3> = known.iter().map(|k| k.1).collect();
        match similarity_procrustes(&xs, &ys) {
            Some((s, rot, c)) => {
                for &(j, t, r) in &known {
                    pa_err[j].push((apply(s, &rot, c, r) - t).length() * 1e3);
                }
            }
            None => pa_skipped += 1,
        }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let all: Vec<f64> = err.iter().flatten().copied().collect();
    let pa_all: Vec<f64> = pa_err.iter().flatten().copied().collect();
    let (bone_cv, bones) = bone_stats(result, a, b);
    let (truth_bone_cv, _) = bone_stats(truth, a, b);
    Ok(Report3d {
        frames: [a, b],
        root: truth.names[troot].clone(),
        pairs: all.len(),
        missing,
        frames_skipped: skipped,
        pa_frames_skipped: pa_skipped,
        mpjpe_mm: mean(&all),
        pa_mpjpe_mm: mean(&pa_all),
        bone_cv,
        truth_bone_cv,
        joints: common
            .iter()
            .enumerate()
            .map(|(c, &(tj, _))| JointReport3d {
                name: truth.names[tj].clone(),
                pairs: err[c].len(),
                mpjpe_mm: mean(&err[c]),
                pa_mpjpe_mm: mean(&pa_err[c]),
                max_mm: err[c].iter().copied().max_by(f64::total_cmp),
            })
            .collect(),
        bones,
    })
}
