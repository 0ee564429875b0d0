//! Joint positions → vbhas16 joint rotations → a motion (spec 02 §3.12 [O];
//! the book's capture methods output joint coordinates only).
//!
//! Each frame is fitted parents first, in world space:
//! - Root and Chest, the joints with three children, take the Kabsch
//!   rotation that best maps their children's rest offsets onto the observed
//!   child vectors. Their twist is therefore observed: it comes from the
//!   trunk's triangles (hips and chest; neck and shoulders).
//! - A joint with one child takes the smallest swing that turns its
//!   parent-propagated rest bone onto the observed bone, composed with the
//!   parent's rotation. Twist about a single bone cannot be seen in
//!   positions, so it is zero relative to the parent.
//! - Leaves inherit their parent's rotation.
//!
//! Local rotations (`parent⁻¹ · joint`) become the skeleton's Euler channels,
//! each frame's angles chosen nearest the previous frame's, so no channel
//! jumps by ±180° or 360° between frames. The root's position channels carry
//! the observed Root path in world space.
//!
//! Offsets are the skeleton's: when the observed bone lengths differ from
//! them (a noisy reconstruction), every bone keeps its observed direction and
//! its rest length, and [`fit_vbhas16_report`] says how far the fitted joints
//! then lie from the given positions.

use crate::fk::fk_all;
use crate::motion::{LocalTransform, Motion};
use crate::skeleton::{Channel, Skeleton};
use crate::vbhas16::{find_vbhas16, kabsch, swing_towards, CHILD, VBHAS16_JOINTS, VBHAS16_PARENTS};
use crate::{MotionError, Result};
use glam::{DQuat, DVec3};

/// A fitted motion and how closely its forward kinematics reproduces the
/// positions it was fitted to.
#[derive(Debug, Clone, PartialEq)]
pub struct Vbhas16Fit {
    /// The motion on the given skeleton.
    pub motion: Motion,
    /// Mean distance (metres) between each of the 16 joints' FK position and
    /// its given position, over all joints and frames.
    pub mean_error_m: f64,
    /// The largest such distance (metres).
    pub max_error_m: f64,
    /// The 0-based frame of the largest distance.
    pub worst_frame: usize,
    /// The joint of the largest distance (a [`VBHAS16_JOINTS`] name).
    pub worst_joint: &'static str,
}

/// Fits the rotations of a vbhas16 `skeleton` to world joint positions
/// (metres, Y up, one array per frame in [`VBHAS16_JOINTS`] order), so that
/// its forward kinematics reproduces them; see the module doc for the method
/// (spec 02 §3.12). The skeleton may be in any unit, e.g. from
/// [`crate::vbhas16_skeleton`] or [`crate::retarget_vbhas16`].
///
/// # Errors
/// No frames; a frame time that is not finite and positive; a position that
/// is not finite (naming the frame and joint); a skeleton that is not
/// vbhas16 (naming the joints it lacks, or the joint whose parent or
/// channels do not fit).
pub fn fit_vbhas16(
    skeleton: &Skeleton,
    positions: &[[DVec3; 16]],
    frame_time: f64,
) -> Result<Motion> {
    Ok(fit_vbhas16_report(skeleton, positions, frame_time)?.motion)
}

/// [`fit_vbhas16`], with the FK error of the fit: below a micrometre for
/// positions that a rigid vbhas16 skeleton can reach, and the size of the
/// bone-length mismatch otherwise.
pub fn fit_vbhas16_report(
    skeleton: &Skeleton,
    positions: &[[DVec3; 16]],
    frame_time: f64,
) -> Result<Vbhas16Fit> {
    let node_of = vbhas16_nodes(skeleton)?;
    if positions.is_empty() {
        return Err(MotionError::invalid("no frames of joint positions to fit"));
    }
    if !(frame_time.is_finite() && frame_time > 0.0) {
        return Err(MotionError::invalid(format!(
            "frame time must be positive and finite, found {frame_time}"
        )));
    }
    for (k, frame) in positions.iter().enumerate() {
        if let Some(j) = frame.iter().position(|p| !p.is_finite()) {
            return Err(MotionError::Frame {
                frame: k,
                message: format!("position of '{}' is not finite", VBHAS16_JOINTS[j]),
            });
        }
    }

    let scale = skeleton.unit.metres();
    let offset = |j: usize| skeleton.joints[node_of[j]].offset * scale;
    let mut motion = Motion::zeros(skeleton.clone(), frame_time, positions.len());
    // Nodes other than the 16 (end sites) keep their rest transform.
    let mut pose: Vec<LocalTransform> = skeleton
        .joints
        .iter()
        .map(|j| LocalTransform {
            translation: j.offset * scale,
            rotation: DQuat::IDENTITY,
        })
        .collect();
    let mut world = [DQuat::IDENTITY; 16];
    for (k, p) in positions.iter().enumerate() {
        let previous = world;
        for j in 0..16 {
            let parent = VBHAS16_PARENTS[j].map_or(DQuat::IDENTITY, |q| world[q]);
            let mut r = match (j, CHILD[j]) {
                (0 | 3, _) => {
                    let pairs: Vec<(DVec3, DVec3, f64)> = (0..16)
                        .filter(|&c| VBHAS16_PARENTS[c] == Some(j))
                        .map(|c| (offset(c), p[c] - p[j], 1.0))
                        .collect();
                    // Collinear or coincident children fix no rotation; keep
                    // the last frame's (or the parent's on the first frame)
                    // rather than inventing one.
                    kabsch(&pairs).unwrap_or(if k > 0 { previous[j] } else { parent })
                }
                (_, Some(c)) => swing_towards(parent, offset(c), p[c] - p[j]),
                (_, None) => parent,
            };
            // Quaternion hemisphere continuity over time (DESIGN §2).
            if k > 0 && r.dot(previous[j]) < 0.0 {
                r = -r;
            }
            world[j] = r;
            pose[node_of[j]] = LocalTransform {
                translation: if j == 0 { p[0] } else { offset(j) },
                rotation: parent.inverse() * r,
            };
        }
        motion.set_local_transforms(k, &pose, k.checked_sub(1))?;
    }

    // The error of what was written, Euler channels and all.
    let n = skeleton.joints.len();
    let fk = fk_all(&motion);
    let (mut sum, mut max, mut worst) = (0.0, 0.0, (0, 0));
    for (k, p) in positions.iter().enumerate() {
        for j in 0..16 {
            let e = (fk[k * n + node_of[j]].position - p[j]).length();
            sum += e;
            if e > max {
                max = e;
                worst = (k, j);
            }
        }
    }
    Ok(Vbhas16Fit {
        motion,
        mean_error_m: sum / (16 * positions.len()) as f64,
        max_error_m: max,
        worst_frame: worst.0,
        worst_joint: VBHAS16_JOINTS[worst.1],
    })
}

/// The node of each vbhas16 joint in `skeleton`, after checking that the
/// tree is vbhas16's and that the channels can carry the fit: position
/// channels on the root, three rotation axes on every joint that is not a
/// leaf.
fn vbhas16_nodes(skeleton: &Skeleton) -> Result<[usize; 16]> {
    let node_of = find_vbhas16(|name| skeleton.index_of(name)).map_err(|missing| {
        MotionError::invalid(format!(
            "not a vbhas16 skeleton: no joint named {} (retarget the skeleton onto vbhas16 first)",
            missing.join(", ")
        ))
    })?;
    let joints = &skeleton.joints;
    for j in 0..16 {
        let joint = &joints[node_of[j]];
        let want = VBHAS16_PARENTS[j].map(|p| node_of[p]);
        if joint.parent != want {
            let name = |n: Option<usize>| n.map_or("nothing (a root)", |i| joints[i].name.as_str());
            return Err(MotionError::invalid(format!(
                "not a vbhas16 skeleton: '{}' hangs from {}, expected {}",
                joint.name,
                name(joint.parent),
                name(want)
            )));
        }
        let has = |c: Channel| joint.channels.contains(&c);
        use crate::rotation::Axis::{X, Y, Z};
        let rotations = [X, Y, Z].iter().all(|&a| has(Channel::Rotation(a)));
        let positions = [X, Y, Z].iter().all(|&a| has(Channel::Position(a)));
        let leaf = VBHAS16_PARENTS.iter().all(|&p| p != Some(j));
        if !leaf && !rotations {
            return Err(MotionError::invalid(format!(
                "joint '{}' needs X, Y and Z rotation channels to carry a fitted rotation",
                joint.name
            )));
        }
        if j == 0 && !positions {
            return Err(MotionError::invalid(format!(
                "root '{}' needs X, Y and Z position channels to carry the root path",
                joint.name
            )));
        }
    }
    Ok(node_of)
}
