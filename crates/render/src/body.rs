//! The mannequin: the vbhas16 body as capsules, posed from any skeleton that
//! maps onto vbhas16 (spec 03-04 §8.1 "Body"; spec 02 §6.1 "Rasteriser").
//!
//! Joint positions are the exact forward kinematics of the source skeleton's
//! mapped joints ([`JointMap`]), so the truth the renderer writes is the
//! source motion's own, not a retargeted approximation. The volumes around
//! them (radii, head, hands, feet) follow spec 03-04 §8.1's sizes for a
//! 1.75 m subject, scaled by the subject's height [O].

use crate::{RenderError, Result};
use glam::{DQuat, DVec3};
use vbhas_motion::{fk_into, JointMap, LocalTransform, Motion, WorldTransform};

/// Indices into [`VBHAS16_JOINTS`].
pub(crate) use vbhas_motion::v16 as j;

/// The height the part sizes below are given for (spec 02 §1.3's default
/// subject), metres.
const REFERENCE_HEIGHT_M: f64 = 1.75;

/// What a body part is made of; the look turns it into colour and texture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Material {
    /// Shirt: torso and arms.
    Shirt,
    /// Trousers: pelvis and legs.
    Trousers,
    /// Bare skin: neck and hands.
    Skin,
    /// The head (skin with hair in the natural look).
    Head,
    /// Shoes.
    Shoe,
}

/// Where one end of a part sits.
#[derive(Debug, Clone, Copy)]
enum End {
    /// A vbhas16 joint.
    Joint(usize),
    /// The shoulders' midpoint, moved a little towards the chest.
    ShoulderMid,
    /// The head's lower and upper centre (the head is a short capsule whose
    /// top touches the `Head` joint, the vertex).
    HeadLow,
    /// See [`End::HeadLow`].
    HeadHigh,
    /// The hand tip (fingers) on side 0 (left) or 1 (right).
    HandTip(usize),
    /// The toe on side 0 (left) or 1 (right).
    Toe(usize),
}

/// One capsule of the body: a segment between two ends, swept by a sphere.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PartSpec {
    /// A short name (for tests and debugging).
    #[cfg_attr(not(test), allow(dead_code))]
    pub name: &'static str,
    a: End,
    b: End,
    /// Radius for a 1.75 m subject, metres.
    radius_m: f64,
    /// What it is made of.
    pub material: Material,
    /// The joints this part belongs to: a joint whose pixel shows one of
    /// these parts is not hidden by it (its own limb always covers it).
    pub attached: &'static [usize],
    /// The joint whose world orientation carries the part's texture.
    pub frame_joint: usize,
}

use j::*;

/// The parts. Radii follow spec 03-04 §8.1 (arms 45 mm, legs 65 mm, torso
/// 150 mm, head 100 mm) with tapering towards the hands and feet [O]; the
/// torso is two capsules and a shoulder bar so that the chest is wider
/// than deep, as a person's is.
pub(crate) const PARTS: [PartSpec; 18] = [
    PartSpec {
        name: "pelvis",
        a: End::Joint(L_HIP),
        b: End::Joint(R_HIP),
        radius_m: 0.09,
        material: Material::Trousers,
        attached: &[ROOT, L_HIP, R_HIP],
        frame_joint: ROOT,
    },
    PartSpec {
        name: "abdomen",
        a: End::Joint(ROOT),
        b: End::Joint(CHEST),
        radius_m: 0.115,
        material: Material::Shirt,
        attached: &[ROOT, CHEST, L_HIP, R_HIP],
        frame_joint: ROOT,
    },
    PartSpec {
        name: "chest",
        a: End::Joint(CHEST),
        b: End::ShoulderMid,
        radius_m: 0.125,
        material: Material::Shirt,
        attached: &[CHEST, NECK, L_SHOULDER, R_SHOULDER],
        frame_joint: CHEST,
    },
    PartSpec {
        name: "shoulders",
        a: End::Joint(L_SHOULDER),
        b: End::Joint(R_SHOULDER),
        radius_m: 0.06,
        material: Material::Shirt,
        attached: &[CHEST, NECK, L_SHOULDER, R_SHOULDER],
        frame_joint: CHEST,
    },
    PartSpec {
        name: "neck",
        a: End::Joint(NECK),
        b: End::HeadLow,
        radius_m: 0.05,
        material: Material::Skin,
        attached: &[NECK, HEAD, CHEST],
        frame_joint: NECK,
    },
    PartSpec {
        name: "head",
        a: End::HeadLow,
        b: End::HeadHigh,
        radius_m: 0.1,
        material: Material::Head,
        attached: &[HEAD, NECK],
        frame_joint: NECK,
    },
    PartSpec {
        name: "l_upper_arm",
        a: End::Joint(L_SHOULDER),
        b: End::Joint(L_ELBOW),
        radius_m: 0.05,
        material: Material::Shirt,
        attached: &[L_SHOULDER, L_ELBOW],
        frame_joint: L_SHOULDER,
    },
    PartSpec {
        name: "r_upper_arm",
        a: End::Joint(R_SHOULDER),
        b: End::Joint(R_ELBOW),
        radius_m: 0.05,
        material: Material::Shirt,
        attached: &[R_SHOULDER, R_ELBOW],
        frame_joint: R_SHOULDER,
    },
    PartSpec {
        name: "l_forearm",
        a: End::Joint(L_ELBOW),
        b: End::Joint(L_WRIST),
        radius_m: 0.04,
        material: Material::Shirt,
        attached: &[L_ELBOW, L_WRIST],
        frame_joint: L_ELBOW,
    },
    PartSpec {
        name: "r_forearm",
        a: End::Joint(R_ELBOW),
        b: End::Joint(R_WRIST),
        radius_m: 0.04,
        material: Material::Shirt,
        attached: &[R_ELBOW, R_WRIST],
        frame_joint: R_ELBOW,
    },
    PartSpec {
        name: "l_hand",
        a: End::Joint(L_WRIST),
        b: End::HandTip(0),
        radius_m: 0.038,
        material: Material::Skin,
        attached: &[L_WRIST],
        frame_joint: L_WRIST,
    },
    PartSpec {
        name: "r_hand",
        a: End::Joint(R_WRIST),
        b: End::HandTip(1),
        radius_m: 0.038,
        material: Material::Skin,
        attached: &[R_WRIST],
        frame_joint: R_WRIST,
    },
    PartSpec {
        name: "l_thigh",
        a: End::Joint(L_HIP),
        b: End::Joint(L_KNEE),
        radius_m: 0.07,
        material: Material::Trousers,
        attached: &[L_HIP, L_KNEE, ROOT],
        frame_joint: L_HIP,
    },
    PartSpec {
        name: "r_thigh",
        a: End::Joint(R_HIP),
        b: End::Joint(R_KNEE),
        radius_m: 0.07,
        material: Material::Trousers,
        attached: &[R_HIP, R_KNEE, ROOT],
        frame_joint: R_HIP,
    },
    PartSpec {
        name: "l_shin",
        a: End::Joint(L_KNEE),
        b: End::Joint(L_ANKLE),
        radius_m: 0.052,
        material: Material::Trousers,
        attached: &[L_KNEE, L_ANKLE],
        frame_joint: L_KNEE,
    },
    PartSpec {
        name: "r_shin",
        a: End::Joint(R_KNEE),
        b: End::Joint(R_ANKLE),
        radius_m: 0.052,
        material: Material::Trousers,
        attached: &[R_KNEE, R_ANKLE],
        frame_joint: R_KNEE,
    },
    PartSpec {
        name: "l_foot",
        a: End::Joint(L_ANKLE),
        b: End::Toe(0),
        radius_m: 0.045,
        material: Material::Shoe,
        attached: &[L_ANKLE],
        frame_joint: L_ANKLE,
    },
    PartSpec {
        name: "r_foot",
        a: End::Joint(R_ANKLE),
        b: End::Toe(1),
        radius_m: 0.045,
        material: Material::Shoe,
        attached: &[R_ANKLE],
        frame_joint: R_ANKLE,
    },
];

/// Number of body parts.
pub(crate) const PART_COUNT: usize = PARTS.len();

/// Every part, in a fixed order (the part id in the id buffer).
pub(crate) fn all_parts() -> [PartSpec; PART_COUNT] {
    PARTS
}

/// The body at one instant: the 16 joints (exact FK of the mapped source
/// joints) and what the volumes need beyond them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    /// World position of each joint of [`vbhas_motion::VBHAS16_JOINTS`], metres.
    pub joints: [DVec3; 16],
    /// World orientation of each joint's source node (texture frames).
    pub rotations: [DQuat; 16],
    /// Left and right hand tips.
    pub hand_tips: [DVec3; 2],
    /// Left and right toes.
    pub toes: [DVec3; 2],
    /// Subject height over the reference 1.75 m.
    pub scale: f64,
}

impl BodyPose {
    /// `self` moved a fraction `w` of the way to `other` (positions
    /// linearly, orientations by slerp): the sub-frame poses of motion blur.
    pub fn lerp(&self, other: &BodyPose, w: f64) -> BodyPose {
        BodyPose {
            joints: std::array::from_fn(|i| self.joints[i].lerp(other.joints[i], w)),
            rotations: std::array::from_fn(|i| self.rotations[i].slerp(other.rotations[i], w)),
            hand_tips: std::array::from_fn(|i| self.hand_tips[i].lerp(other.hand_tips[i], w)),
            toes: std::array::from_fn(|i| self.toes[i].lerp(other.toes[i], w)),
            scale: self.scale,
        }
    }

    /// The body's forward direction (unit, world): the hips' left-to-right
    /// line crossed with the trunk's up, as vbhas16's rest pose faces +Z
    /// with its left side at +X.
    pub fn forward(&self) -> DVec3 {
        let left = self.joints[L_HIP] - self.joints[R_HIP];
        let up = self.joints[CHEST] - self.joints[ROOT];
        let f = left.cross(up);
        if f.length_squared() > 1e-18 {
            f.normalize()
        } else {
            DVec3::Z
        }
    }

    fn end(&self, end: End) -> DVec3 {
        let s = self.scale;
        let head_dir = || {
            let d = self.joints[HEAD] - self.joints[NECK];
            if d.length_squared() > 1e-18 {
                d.normalize()
            } else {
                DVec3::Y
            }
        };
        match end {
            End::Joint(i) => self.joints[i],
            End::ShoulderMid => {
                let mid = 0.5 * (self.joints[L_SHOULDER] + self.joints[R_SHOULDER]);
                let down = self.joints[CHEST] - mid;
                // Stop short of the shoulder line so that the chest does not
                // poke out above the shoulders.
                mid + down.clamp_length_max(0.05 * s)
            }
            End::HeadHigh => self.joints[HEAD] - head_dir() * (0.1 * s),
            End::HeadLow => self.joints[HEAD] - head_dir() * (0.16 * s),
            End::HandTip(side) => self.hand_tips[side],
            End::Toe(side) => self.toes[side],
        }
    }

    /// The parts' segments and radii in the world.
    pub(crate) fn capsules(&self) -> [(DVec3, DVec3, f64); PART_COUNT] {
        let parts = all_parts();
        std::array::from_fn(|i| {
            let p = &parts[i];
            (self.end(p.a), self.end(p.b), p.radius_m * self.scale)
        })
    }
}

/// A motion ready to pose the mannequin: the source nodes of the 16 joints
/// and of the hand tips and toes.
#[derive(Debug, Clone)]
pub struct Mannequin {
    nodes: [usize; 16],
    hand_tip_nodes: [Option<usize>; 2],
    toe_nodes: [Option<usize>; 2],
    scale: f64,
}

/// The end of the first-child chain below `node`, at most `depth` steps down.
fn chain_end(motion: &Motion, node: usize, depth: usize) -> Option<usize> {
    let mut at = node;
    for _ in 0..depth {
        match motion.skeleton.children(at).next() {
            Some(c) => at = c,
            None => break,
        }
    }
    (at != node).then_some(at)
}

impl Mannequin {
    /// Prepares `motion` under `map`.
    ///
    /// # Errors
    /// [`RenderError::Motion`] when the motion has no frames.
    pub fn new(motion: &Motion, map: &JointMap) -> Result<Mannequin> {
        if motion.frames() == 0 {
            return Err(RenderError::invalid("the motion has no frames"));
        }
        let nodes = map.nodes;
        let hand_tip_nodes = [L_WRIST, R_WRIST].map(|w| chain_end(motion, nodes[w], 3));
        let toe_nodes = [L_ANKLE, R_ANKLE].map(|a| chain_end(motion, nodes[a], 2));
        // Height from bone lengths, so that any pose of frame 0 gives it:
        // leg, trunk to the vertex, and the ankle's height over the sole.
        let world = vbhas_motion::fk(motion, 0)?;
        let p = |i: usize| world[nodes[i]].position;
        let len = |a: usize, b: usize| (p(a) - p(b)).length();
        let leg = 0.5
            * (len(L_HIP, L_KNEE)
                + len(L_KNEE, L_ANKLE)
                + len(R_HIP, R_KNEE)
                + len(R_KNEE, R_ANKLE));
        let trunk = len(ROOT, CHEST) + len(CHEST, NECK) + len(NECK, HEAD);
        let height = leg + trunk + 0.06 * REFERENCE_HEIGHT_M;
        let scale = if height.is_finite() && height > 0.0 {
            (height / REFERENCE_HEIGHT_M).clamp(0.2, 5.0)
        } else {
            1.0
        };
        Ok(Mannequin {
            nodes,
            hand_tip_nodes,
            toe_nodes,
            scale,
        })
    }

    /// The subject's height over the reference 1.75 m.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Source node index of each vbhas16 joint.
    pub fn nodes(&self) -> &[usize; 16] {
        &self.nodes
    }

    /// The pose from the source's world transforms of one frame.
    pub fn pose(&self, world: &[WorldTransform]) -> BodyPose {
        let s = self.scale;
        let joints: [DVec3; 16] = std::array::from_fn(|i| world[self.nodes[i]].position);
        let rotations: [DQuat; 16] = std::array::from_fn(|i| world[self.nodes[i]].rotation);
        let hand_tips = [(0, L_ELBOW, L_WRIST), (1, R_ELBOW, R_WRIST)].map(|(side, e, w)| {
            let forearm = joints[w] - joints[e];
            let fallback = joints[w] + forearm.normalize_or(DVec3::NEG_Y) * (0.09 * s);
            match self.hand_tip_nodes[side] {
                Some(n) => {
                    let d = world[n].position - joints[w];
                    let l = d.length();
                    if l > 0.03 * s {
                        joints[w] + d * (l.clamp(0.07 * s, 0.12 * s) / l)
                    } else {
                        fallback
                    }
                }
                None => fallback,
            }
        });
        let pose0 = BodyPose {
            joints,
            rotations,
            hand_tips,
            toes: [DVec3::ZERO; 2],
            scale: s,
        };
        let forward = pose0.forward();
        let toes = [(0, L_ANKLE), (1, R_ANKLE)].map(|(side, a)| {
            let fallback = joints[a] + forward * (0.13 * s);
            match self.toe_nodes[side] {
                Some(n) => {
                    let d = world[n].position - joints[a];
                    let l = d.length();
                    if l > 0.04 * s {
                        joints[a] + d * (l.clamp(0.1 * s, 0.2 * s) / l)
                    } else {
                        fallback
                    }
                }
                None => fallback,
            }
        });
        BodyPose { toes, ..pose0 }
    }

    /// The pose of every frame of `motion` (the motion this mannequin was
    /// made for).
    ///
    /// # Errors
    /// [`RenderError::Motion`] when a frame cannot be evaluated.
    pub fn poses(&self, motion: &Motion) -> Result<Vec<BodyPose>> {
        let n = motion.skeleton.joints.len();
        let mut scratch = vec![LocalTransform::default(); n];
        let mut world = vec![WorldTransform::default(); n];
        (0..motion.frames())
            .map(|k| {
                fk_into(motion, k, &mut scratch, &mut world)?;
                Ok(self.pose(&world))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vbhas_motion::{parse_bvh, vbhas16_skeleton, BvhReadOptions, Unit};

    #[test]
    fn parts_are_named_once_and_attached_to_their_ends() {
        let parts = all_parts();
        for (i, p) in parts.iter().enumerate() {
            assert!(parts[..i].iter().all(|q| q.name != p.name), "{}", p.name);
            for end in [p.a, p.b] {
                if let End::Joint(jt) = end {
                    assert!(
                        p.attached.contains(&jt),
                        "{} not attached to joint {jt}",
                        p.name
                    );
                }
            }
        }
    }

    /// The default vbhas16 subject is 1.75 m tall by construction; the
    /// mannequin's scale reads it back from bone lengths.
    #[test]
    fn scale_of_the_default_subject_is_one() {
        let motion = vbhas_motion::Motion::zeros(vbhas16_skeleton(1.75, Unit::M).unwrap(), 0.1, 1);
        let motion = parse_bvh(
            &vbhas_motion::bvh_bytes(&motion),
            BvhReadOptions {
                unit: Some(Unit::M),
            },
        )
        .unwrap();
        let map = JointMap::detect(&motion.skeleton).unwrap();
        let m = Mannequin::new(&motion, &map).unwrap();
        assert!((m.scale() - 1.0).abs() < 0.05, "scale {}", m.scale());
        let pose = m.poses(&motion).unwrap()[0];
        // Standing in the I-pose facing +Z; toes in front of the ankles.
        assert!((pose.forward() - DVec3::Z).length() < 1e-9);
        assert!(pose.toes[0].z > pose.joints[L_ANKLE].z);
        assert!(pose.hand_tips[1].y < pose.joints[R_WRIST].y);
    }
}
