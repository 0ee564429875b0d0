//! Motion accuracy (issue 3 item 3, "motions"): per-joint rotation error in
//! degrees, and foot sliding per contact, of a result motion against a
//! truth motion (both BVH).
//!
//! # Definitions
//! - **angle error** of a joint at a frame: the geodesic angle between
//!   `q_truth` and `q_result`, the joint's local rotations (the angle of
//!   `q_truth⁻¹ · q_result`, computed as [`quat_angle`] does). When the two skeletons share joint names, every shared
//!   joint (end sites have no rotation) is compared as it is
//!   (`mapping: "names"`); otherwise both are retargeted onto `vbhas16`
//!   ([`retarget_vbhas16`]) and its 16 joints are compared
//!   (`mapping: "vbhas16"`), which is meaningful when both sources share a
//!   rest-pose convention. `angle_err_deg` is the mean over frames and
//!   joints.
//! - **contact**: from the *truth*, per foot (the `vbhas16` `L_Ankle` and
//!   `R_Ankle` nodes of [`vbhas_motion::JointMap`]): a frame where the ankle is at most
//!   [`ContactParams::height_m`] above the lowest ankle height of either foot
//!   over the compared frames, and its horizontal (XZ) speed, by central
//!   differences (one-sided at the ends), is at most
//!   [`ContactParams::speed_m_s`]; a contact is a run of at least
//!   [`ContactParams::min_frames`] such consecutive frames.
//! - **foot sliding** of a contact, `slide_cm`: the horizontal path length,
//!   over the contact's frames, of the result ankle's offset from the truth
//!   ankle, `Σ |xz((r − t)ₖ₊₁ − (r − t)ₖ)|` in cm: how far the result's foot
//!   moves while the truth's is planted, beyond what the truth's own foot
//!   moves (`truth_path_cm`, the truth ankle's path length, is reported
//!   beside it). `foot_slide_cm` is the mean over contacts (`null` with
//!   none). A result equal to the truth slides 0; a result whose planted
//!   foot is dragged by `d` in one direction slides `d`.

use crate::error::{resolve_range, EvalError, Result};
use crate::points::Joints3d;
use glam::{DQuat, DVec3};
use serde::Serialize;
use vbhas_motion::{retarget_vbhas16, Motion, VBHAS16_JOINTS};

/// How contacts are found in the truth (`[O]`: common values for walking
/// motions sampled at 24–120 fps).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactParams {
    /// Largest height of the ankle above its lowest height, metres `[O]`: 5 cm.
    pub height_m: f64,
    /// Largest horizontal ankle speed, m/s `[O]`: 0.25 m/s.
    pub speed_m_s: f64,
    /// Fewest frames of a contact `[O]`: 3.
    pub min_frames: usize,
}

impl Default for ContactParams {
    fn default() -> Self {
        ContactParams {
            height_m: 0.05,
            speed_m_s: 0.25,
            min_frames: 3,
        }
    }
}

/// The rotation error of one joint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointAngle {
    /// Joint name (the truth's, or the vbhas16 name).
    pub name: String,
    /// Mean angle error, degrees.
    pub angle_err_deg: f64,
    /// Largest angle error, degrees.
    pub max_deg: f64,
}

/// One contact of a truth foot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Contact {
    /// `L_Ankle` or `R_Ankle`.
    pub foot: &'static str,
    /// Frames `[start, end)`.
    pub frames: [usize; 2],
    /// Foot sliding of the result, cm.
    pub slide_cm: f64,
    /// Path length of the truth's own ankle, cm.
    pub truth_path_cm: f64,
}

/// What [`eval_motion`] finds. Field names are an interface (`--json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MotionReport {
    /// Frames compared, `[start, end)`.
    pub frames: [usize; 2],
    /// `names` or `vbhas16` (see the module doc).
    pub mapping: &'static str,
    /// Mean angle error over frames and joints, degrees.
    pub angle_err_deg: Option<f64>,
    /// Per joint.
    pub joint_angles: Vec<JointAngle>,
    /// Mean foot sliding over contacts, cm.
    pub foot_slide_cm: Option<f64>,
    /// Largest foot sliding of a contact, cm.
    pub max_foot_slide_cm: Option<f64>,
    /// The truth's contacts with the result's sliding.
    pub contacts: Vec<Contact>,
}

/// Geodesic angle between two rotations, radians in `[0, π]`:
/// `4·atan2(|a − b|, |a + b|)` with `b`'s sign chosen nearer `a`, which is
/// exact for equal rotations and keeps its precision near 0 and π (unit
/// quaternions `θ` apart are `2·sin(θ/4)` apart).
pub fn quat_angle(a: DQuat, b: DQuat) -> f64 {
    let b = if a.dot(b) < 0.0 { -b } else { b };
    4.0 * (a - b).length().atan2((a + b).length())
}

/// The per-joint rotation errors over frames `[a, b)` and the mapping used;
/// the motions are retargeted onto vbhas16 when they share no joint name.
fn angle_errors(
    truth: &Motion,
    result: &Motion,
    a: usize,
    b: usize,
) -> Result<(&'static str, Vec<JointAngle>)> {
    let shared: Vec<(String, usize, usize)> = truth
        .skeleton
        .joints
        .iter()
        .enumerate()
        .filter(|(_, j)| !j.end_site)
        .filter_map(|(t, j)| {
            let r = result.skeleton.index_of(&j.name)?;
            (!result.skeleton.joints[r].end_site).then(|| (j.name.clone(), t, r))
        })
        .collect();
    let (mapping, tm, rm, joints);
    let (rt, rr);
    if shared.is_empty() {
        rt = retarget_vbhas16(truth, None)?;
        rr = retarget_vbhas16(result, None)?;
        joints = VBHAS16_JOINTS
            .iter()
            .filter_map(|n| {
                Some((
                    n.to_string(),
                    rt.skeleton.index_of(n)?,
                    rr.skeleton.index_of(n)?,
                ))
            })
            .collect::<Vec<_>>();
        mapping = "vbhas16";
        tm = &rt;
        rm = &rr;
    } else {
        joints = shared;
        mapping = "names";
        tm = truth;
        rm = result;
    }
    let mut sum = vec![0.0; joints.len()];
    let mut max = vec![0.0f64; joints.len()];
    for k in a..b {
        let (lt, lr) = (tm.local_transforms(k)?, rm.local_transforms(k)?);
        for (c, (_, t, r)) in joints.iter().enumerate() {
            let e = quat_angle(lt[*t].rotation, lr[*r].rotation).to_degrees();
            sum[c] += e;
            max[c] = max[c].max(e);
        }
    }
    let n = (b - a) as f64;
    Ok((
        mapping,
        joints
            .iter()
            .enumerate()
            .map(|(c, (name, _, _))| JointAngle {
                name: name.clone(),
                angle_err_deg: sum[c] / n,
                max_deg: max[c],
            })
            .collect(),
    ))
}

/// The truth's contacts of one foot's ankle track (frames `a..b`).
fn contacts_of(track: &[DVec3], ground: f64, fps: f64, params: &ContactParams) -> Vec<[usize; 2]> {
    let n = track.len();
    let xz = |p: DVec3| DVec3::new(p.x, 0.0, p.z);
    let planted = |k: usize| {
        if track[k].y - ground > params.height_m || n < 2 {
            return false;
        }
        let (lo, hi) = (k.saturating_sub(1), (k + 1).min(n - 1));
        let speed = (xz(track[hi]) - xz(track[lo])).length() * fps / (hi - lo) as f64;
        speed <= params.speed_m_s
    };
    let mut out = Vec::new();
    let mut start = None;
    for k in 0..=n {
        match (k < n && planted(k), start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                if k - s >= params.min_frames.max(1) {
                    out.push([s, k]);
                }
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// Compares two motions as the module doc defines; `frames` is a half-open
/// range of frame indices (all frames when `None`).
///
/// # Errors
/// [`EvalError::FrameMismatch`] for different frame counts,
/// [`EvalError::BadRange`], and [`EvalError::Motion`] when a skeleton does not
/// map onto vbhas16.
pub fn eval_motion(
    truth: &Motion,
    result: &Motion,
    params: &ContactParams,
    frames: Option<(usize, usize)>,
) -> Result<MotionReport> {
    let (tn, rn) = (truth.frames(), result.frames());
    if tn != rn {
        return Err(EvalError::FrameMismatch {
            truth: format!("{tn} frames"),
            result: format!("{rn} frames"),
        });
    }
    let (a, b) = resolve_range(frames, 0, tn)?;
    let (mapping, joint_angles) = angle_errors(truth, result, a, b)?;
    let total: f64 = joint_angles.iter().map(|j| j.angle_err_deg).sum();
    let angle_err_deg = (!joint_angles.is_empty()).then(|| total / joint_angles.len() as f64);

    let jt = Joints3d::from_motion(truth, None)?;
    let jr = Joints3d::from_motion(result, None)?;
    let feet = ["L_Ankle", "R_Ankle"];
    let tracks = |j: &Joints3d, name: &str| -> Vec<DVec3> {
        let i = j.index(name).unwrap_or(0);
        j.frames[a..b]
            .iter()
            .map(|f| f[i].unwrap_or(DVec3::ZERO))
            .collect()
    };
    let truth_feet = feet.map(|f| tracks(&jt, f));
    let result_feet = feet.map(|f| tracks(&jr, f));
    let ground = truth_feet
        .iter()
        .flatten()
        .map(|p| p.y)
        .fold(f64::INFINITY, f64::min);
    let xz = |p: DVec3| DVec3::new(p.x, 0.0, p.z);
    let mut contacts = Vec::new();
    for (f, foot) in feet.iter().enumerate() {
        let (t, r) = (&truth_feet[f], &result_feet[f]);
        for [s, e] in contacts_of(t, ground, truth.fps(), params) {
            let (mut slide, mut path) = (0.0, 0.0);
            for k in s..e - 1 {
                let d0 = r[k] - t[k];
                let d1 = r[k + 1] - t[k + 1];
                slide += xz(d1 - d0).length();
                path += xz(t[k + 1] - t[k]).length();
            }
            contacts.push(Contact {
                foot,
                frames: [a + s, a + e],
                slide_cm: slide * 100.0,
                truth_path_cm: path * 100.0,
            });
        }
    }
    contacts.sort_by_key(|c| (c.frames[0], c.foot));
    let foot_slide_cm = (!contacts.is_empty())
        .then(|| contacts.iter().map(|c| c.slide_cm).sum::<f64>() / contacts.len() as f64);
    let max_foot_slide_cm = contacts.iter().map(|c| c.slide_cm).max_by(f64::total_cmp);
    Ok(MotionReport {
        frames: [a, b],
        mapping,
        angle_err_deg,
        joint_angles,
        foot_slide_cm,
        max_foot_slide_cm,
        contacts,
    })
}
