//! Forward kinematics (spec 06 eq. 6-3): world position and orientation of
//! every joint and end site.

use crate::motion::{LocalTransform, Motion};
use crate::{MotionError, Result};
use glam::{DQuat, DVec3};
use rayon::prelude::*;

/// A node's pose in the world (metres), at one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldTransform {
    /// Position of the node's origin.
    pub position: DVec3,
    /// Orientation of the node's frame (what its children are rotated by).
    pub rotation: DQuat,
}

impl Default for WorldTransform {
    fn default() -> Self {
        WorldTransform {
            position: DVec3::ZERO,
            rotation: DQuat::IDENTITY,
        }
    }
}

/// Composes local transforms (parents-first, as [`crate::Skeleton`] keeps
/// them) into world transforms. `out` must have one entry per node.
pub fn world_from_local_into(
    parents: impl IntoIterator<Item = Option<usize>>,
    local: &[LocalTransform],
    out: &mut [WorldTransform],
) -> Result<()> {
    if local.len() != out.len() {
        return Err(MotionError::invalid(format!(
            "{} local transforms for {} outputs",
            local.len(),
            out.len()
        )));
    }
    for (i, (parent, l)) in parents.into_iter().zip(local).enumerate() {
        out[i] = match parent {
            None => WorldTransform {
                position: l.translation,
                rotation: l.rotation,
            },
            Some(p) => {
                let pw = out[p];
                WorldTransform {
                    position: pw.position + pw.rotation * l.translation,
                    rotation: pw.rotation * l.rotation,
                }
            }
        };
    }
    Ok(())
}

/// World transforms of every node at frame `k`, into caller-owned buffers
/// (`scratch` and `out` each one entry per node), so a loop allocates once.
pub fn fk_into(
    motion: &Motion,
    k: usize,
    scratch: &mut [LocalTransform],
    out: &mut [WorldTransform],
) -> Result<()> {
    motion.local_transforms_into(k, scratch)?;
    world_from_local_into(
        motion.skeleton.joints.iter().map(|j| j.parent),
        scratch,
        out,
    )
}

/// World transforms of every node at frame `k`.
pub fn fk(motion: &Motion, k: usize) -> Result<Vec<WorldTransform>> {
    let n = motion.skeleton.joints.len();
    let mut scratch = vec![LocalTransform::default(); n];
    let mut out = vec![WorldTransform::default(); n];
    fk_into(motion, k, &mut scratch, &mut out)?;
    Ok(out)
}

/// World transforms of every node in every frame, `frames × nodes`
/// row-major, computed in parallel over frames.
pub fn fk_all(motion: &Motion) -> Vec<WorldTransform> {
    let n = motion.skeleton.joints.len();
    let mut out = vec![WorldTransform::default(); n * motion.frames()];
    if n == 0 {
        return out;
    }
    out.par_chunks_mut(n).enumerate().for_each_init(
        || vec![LocalTransform::default(); n],
        |scratch, (k, row)| {
            // Sizes match by construction and k < frames, so this cannot fail.
            let _ = fk_into(motion, k, scratch, row);
        },
    );
    out
}

/// World positions of every node in every frame, `frames × nodes`.
pub fn world_positions(motion: &Motion) -> Vec<DVec3> {
    fk_all(motion).into_iter().map(|w| w.position).collect()
}
