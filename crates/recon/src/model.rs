//! The body the reconstruction lifts: vbhas16 bone lengths, the rigid
//! distances of the two trunk bodies, and the order in which the book
//! solves the joints (spec 02 §3.10).

use crate::{ReconError, Result};
use glam::DVec3;
use vbhas_motion::{find_vbhas16, Skeleton, VBHAS16_JOINTS, VBHAS16_PARENTS};

/// Joint indices, by name.
pub(crate) use vbhas_motion::v16 as j;

/// The key joints `[L_Shoulder, R_Shoulder, Chest]` (book §2.1.3.1), in the
/// order `vbhas_calib::key_triangle_pose` takes them.
pub const KEY_JOINTS: [usize; 3] = [j::L_SHOULDER, j::R_SHOULDER, j::CHEST];

/// Each non-key joint with the known neighbour it is lifted from, "centre
/// to margin" (spec 02 §3.10; the exact order is ours): neck and head, the
/// arms, the root from the chest, the hips from the root, the legs.
pub const SOLVE_ORDER: [(usize, usize); 13] = [
    (j::NECK, j::CHEST),
    (j::HEAD, j::NECK),
    (j::L_ELBOW, j::L_SHOULDER),
    (j::R_ELBOW, j::R_SHOULDER),
    (j::L_WRIST, j::L_ELBOW),
    (j::R_WRIST, j::R_ELBOW),
    (j::ROOT, j::CHEST),
    (j::L_HIP, j::ROOT),
    (j::R_HIP, j::ROOT),
    (j::L_KNEE, j::L_HIP),
    (j::R_KNEE, j::R_HIP),
    (j::L_ANKLE, j::L_KNEE),
    (j::R_ANKLE, j::R_KNEE),
];

/// Pairs of joints held at a fixed distance by the skeleton: the 15 bones,
/// then the distances inside the two rigid trunk bodies (the chest carries
/// neck and shoulders, the root carries hips and chest), which a vbhas16
/// pose cannot change.
pub const RIGID_PAIRS: [(usize, usize); 21] = [
    (j::L_HIP, j::ROOT),
    (j::R_HIP, j::ROOT),
    (j::CHEST, j::ROOT),
    (j::L_KNEE, j::L_HIP),
    (j::R_KNEE, j::R_HIP),
    (j::NECK, j::CHEST),
    (j::L_SHOULDER, j::CHEST),
    (j::R_SHOULDER, j::CHEST),
    (j::L_ANKLE, j::L_KNEE),
    (j::R_ANKLE, j::R_KNEE),
    (j::HEAD, j::NECK),
    (j::L_ELBOW, j::L_SHOULDER),
    (j::R_ELBOW, j::R_SHOULDER),
    (j::L_WRIST, j::L_ELBOW),
    (j::R_WRIST, j::R_ELBOW),
    (j::L_SHOULDER, j::R_SHOULDER),
    (j::NECK, j::L_SHOULDER),
    (j::NECK, j::R_SHOULDER),
    (j::L_HIP, j::R_HIP),
    (j::CHEST, j::L_HIP),
    (j::CHEST, j::R_HIP),
];

/// The subject as reconstruction sees it: rest offsets and the distances
/// they fix, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyModel {
    /// Rest offset of each vbhas16 joint from its parent (Root: zero).
    pub offsets: [DVec3; 16],
    /// Length of the bone from each joint to its parent (Root: 0).
    pub bone: [f64; 16],
    /// Distance of each pair of [`RIGID_PAIRS`].
    pub rigid: [f64; 21],
}

/// The node of each vbhas16 joint in `skeleton`, every parent as in
/// vbhas16.
///
/// # Errors
/// [`ReconError::Invalid`] naming the missing joints, or the first joint
/// that hangs from another parent.
fn vbhas16_nodes(skeleton: &Skeleton) -> Result<[usize; 16]> {
    let nodes = find_vbhas16(|name| skeleton.index_of(name)).map_err(|missing| {
        ReconError::invalid(format!(
            "the skeleton is not vbhas16: it lacks {}",
            missing.join(", ")
        ))
    })?;
    for (k, &node) in nodes.iter().enumerate() {
        if skeleton.joints[node].parent != VBHAS16_PARENTS[k].map(|p| nodes[p]) {
            return Err(ReconError::invalid(format!(
                "joint {} of the skeleton hangs from another parent than in vbhas16",
                VBHAS16_JOINTS[k]
            )));
        }
    }
    Ok(nodes)
}

impl BodyModel {
    /// The model of a vbhas16 skeleton (the default one, or a motion
    /// retargeted by `retarget_vbhas16`).
    ///
    /// # Errors
    /// [`ReconError::Invalid`] when a vbhas16 joint is missing (naming
    /// them), a parent differs from vbhas16's, or a bone has no length.
    pub fn from_skeleton(skeleton: &Skeleton) -> Result<BodyModel> {
        let nodes = vbhas16_nodes(skeleton)?;
        let metres = skeleton.unit.metres();
        let mut offsets = [DVec3::ZERO; 16];
        for (k, &node) in nodes.iter().enumerate().skip(1) {
            offsets[k] = skeleton.joints[node].offset * metres;
        }
        Self::from_offsets(offsets)
    }

    /// The model of these rest offsets (metres, vbhas16 order).
    ///
    /// A bone may have no length (CMU's 3ds Max BVH puts the neck's base
    /// on the chest joint): the joint then sits on its neighbour.
    ///
    /// # Errors
    /// [`ReconError::Invalid`] for a non-finite offset.
    pub fn from_offsets(offsets: [DVec3; 16]) -> Result<BodyModel> {
        let mut rest = [DVec3::ZERO; 16];
        for k in 1..16 {
            let Some(p) = VBHAS16_PARENTS[k] else {
                continue;
            };
            if !offsets[k].is_finite() {
                return Err(ReconError::invalid(format!(
                    "bone {} -> {} has a non-finite offset",
                    VBHAS16_JOINTS[p], VBHAS16_JOINTS[k]
                )));
            }
            rest[k] = rest[p] + offsets[k];
        }
        let bone = std::array::from_fn(|k| offsets[k].length());
        let rigid = RIGID_PAIRS.map(|(a, b)| (rest[a] - rest[b]).length());
        Ok(BodyModel {
            offsets,
            bone,
            rigid,
        })
    }

    /// `skeleton` (a vbhas16 skeleton, as [`BodyModel::from_skeleton`]
    /// takes) with this model's rest offsets: the skeleton of fitted bone
    /// lengths (`ReconParams::fit_lengths`) that a BVH is written on.
    ///
    /// # Errors
    /// As [`BodyModel::from_skeleton`].
    pub fn apply_to(&self, skeleton: &Skeleton) -> Result<Skeleton> {
        let nodes = vbhas16_nodes(skeleton)?;
        let mut out = skeleton.clone();
        let metres = skeleton.unit.metres();
        for (k, &node) in nodes.iter().enumerate().skip(1) {
            out.joints[node].offset = self.offsets[k] / metres;
        }
        Ok(out)
    }

    /// The key triangle's sides: shoulder to shoulder, chest to left
    /// shoulder, chest to right shoulder (the order of
    /// `vbhas_calib::KeyTriangle::from_sides`).
    pub fn key_sides(&self) -> [f64; 3] {
        [
            self.rigid[15],
            self.bone[j::L_SHOULDER],
            self.bone[j::R_SHOULDER],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vbhas_motion::{vbhas16_skeleton, Unit};

    #[test]
    fn default_skeleton_has_the_spec_proportions() -> Result<()> {
        let m = BodyModel::from_skeleton(&vbhas16_skeleton(1.75, Unit::Cm)?)?;
        // Spec 02 §1.3: shoulders 0.20·Hs apart, chest legs 0.141·Hs.
        let [lr, cl, cr] = m.key_sides();
        assert!((lr - 0.35).abs() < 1e-12, "{lr}");
        assert!((cl - 0.1 * 1.75 * 2f64.sqrt()).abs() < 1e-12 && cl == cr);
        assert!((m.bone[j::L_KNEE] - 0.42).abs() < 1e-12);
        for (k, &(child, parent)) in SOLVE_ORDER.iter().enumerate() {
            // Each joint is lifted from one already known.
            let known =
                KEY_JOINTS.contains(&parent) || SOLVE_ORDER[..k].iter().any(|&(c, _)| c == parent);
            assert!(
                known,
                "{} before {}",
                VBHAS16_JOINTS[child], VBHAS16_JOINTS[parent]
            );
        }
        Ok(())
    }
}
