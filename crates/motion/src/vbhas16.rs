//! The canonical 16-joint `vbhas16` skeleton (spec 02 §1.3, spec 06 §0.2) and
//! retargeting of other skeletons onto it by joint names.
//!
//! Mapping presets cover the conventions users bring (DESIGN §2): CMU ASF
//! bones, both CMU BVH conversions (MotionBuilder style `LeftUpLeg`… and 3ds
//! Max style `LeftHip`…), Mixamo (`mixamorig:` prefix) and Unity-humanoid
//! names. vbhas16's `Head` is the top of the head (spec 02 §1.3), so it maps
//! to the source head's end site.
//!
//! Retargeting goes beyond the book's fold of skipped joints
//! (`R_local(j) = R_world(parent(j))⁻¹ · R_world(map(j))`), which leaves every
//! joint below a skipped, rotating joint (a bending spine, a shrugging
//! clavicle) in the wrong place. Here each vbhas16 joint's world orientation
//! is that of its source joint, corrected by the smallest rotation that
//! points its bone at the source child (one child), or replaced by the frame
//! its children span (Root: hips and chest; Chest: shoulders and neck), so
//! the retargeted joints lie on the source's bone directions.

use crate::fk::fk_all;
use crate::motion::{LocalTransform, Motion};
use crate::rotation::Axis;
use crate::skeleton::{Channel, Joint, Skeleton};
use crate::unit::Unit;
use crate::{MotionError, Result};
use glam::{DMat3, DQuat, DVec3};

/// The 16 joints in spec 06's index order (a joint's parent comes first).
pub const VBHAS16_JOINTS: [&str; 16] = [
    "Root",
    "L_Hip",
    "R_Hip",
    "Chest",
    "L_Knee",
    "R_Knee",
    "Neck",
    "L_Shoulder",
    "R_Shoulder",
    "L_Ankle",
    "R_Ankle",
    "Head",
    "L_Elbow",
    "R_Elbow",
    "L_Wrist",
    "R_Wrist",
];

/// The index of each joint in [`VBHAS16_JOINTS`], by name, for code that
/// addresses joints of a `[_; 16]` array.
pub mod v16 {
    #![allow(missing_docs)] // Each constant is the joint it names.
    pub const ROOT: usize = 0;
    pub const L_HIP: usize = 1;
    pub const R_HIP: usize = 2;
    pub const CHEST: usize = 3;
    pub const L_KNEE: usize = 4;
    pub const R_KNEE: usize = 5;
    pub const NECK: usize = 6;
    pub const L_SHOULDER: usize = 7;
    pub const R_SHOULDER: usize = 8;
    pub const L_ANKLE: usize = 9;
    pub const R_ANKLE: usize = 10;
    pub const HEAD: usize = 11;
    pub const L_ELBOW: usize = 12;
    pub const R_ELBOW: usize = 13;
    pub const L_WRIST: usize = 14;
    pub const R_WRIST: usize = 15;
}

/// Parent of each joint of [`VBHAS16_JOINTS`], by index (spec 06 §0.2).
pub const VBHAS16_PARENTS: [Option<usize>; 16] = [
    None,
    Some(0),
    Some(0),
    Some(0),
    Some(1),
    Some(2),
    Some(3),
    Some(3),
    Some(3),
    Some(4),
    Some(5),
    Some(6),
    Some(7),
    Some(8),
    Some(12),
    Some(13),
];

/// The one child of each single-child joint (limbs and neck); `None` for
/// leaves and the two branching joints, Root and Chest.
pub(crate) const CHILD: [Option<usize>; 16] = [
    None,
    Some(4),
    Some(5),
    None,
    Some(9),
    Some(10),
    Some(11),
    Some(12),
    Some(13),
    None,
    None,
    None,
    Some(14),
    Some(15),
    None,
    None,
];

/// Order in which the joints are written (depth first, as a BVH nests them).
const WRITE_ORDER: [usize; 16] = [0, 1, 4, 9, 2, 5, 10, 3, 6, 11, 7, 12, 14, 8, 13, 15];

/// Rest offsets as fractions of the subject's height (spec 02 §1.3 [O]),
/// I-pose, for each joint of [`VBHAS16_JOINTS`]; Root's is its height.
const REST_FRACTIONS: [[f64; 3]; 16] = [
    [0.0, 0.55, 0.0],
    [0.055, -0.030, 0.0],
    [-0.055, -0.030, 0.0],
    [0.0, 0.170, 0.0],
    [0.0, -0.240, 0.0],
    [0.0, -0.240, 0.0],
    [0.0, 0.120, 0.0],
    [0.100, 0.100, 0.0],
    [-0.100, 0.100, 0.0],
    [0.0, -0.245, 0.0],
    [0.0, -0.245, 0.0],
    [0.0, 0.160, 0.0],
    [0.0, -0.186, 0.0],
    [0.0, -0.186, 0.0],
    [0.0, -0.146, 0.0],
    [0.0, -0.146, 0.0],
];

/// End-site offsets (fractions of height) of the leaf joints: head top, hand
/// tips, toes (spec 02 §1.3).
fn end_fraction(joint: usize) -> Option<[f64; 3]> {
    match VBHAS16_JOINTS[joint] {
        "Head" => Some([0.0, 0.02, 0.0]),
        "L_Wrist" | "R_Wrist" => Some([0.0, -0.10, 0.0]),
        "L_Ankle" | "R_Ankle" => Some([0.0, -0.035, 0.11]),
        _ => None,
    }
}

fn channels_for(joint: usize) -> Vec<Channel> {
    let rot = [
        Channel::Rotation(Axis::Z),
        Channel::Rotation(Axis::X),
        Channel::Rotation(Axis::Y),
    ];
    if joint == 0 {
        let mut c = vec![
            Channel::Position(Axis::X),
            Channel::Position(Axis::Y),
            Channel::Position(Axis::Z),
        ];
        c.extend(rot);
        c
    } else {
        rot.to_vec()
    }
}

/// Builds a vbhas16 skeleton from per-joint offsets and leaf end sites (file
/// units), in [`WRITE_ORDER`]. Returns it with the node index of each of the
/// 16 joints.
fn build_skeleton(
    offsets: &[DVec3; 16],
    ends: &[Option<DVec3>; 16],
    unit: Unit,
) -> Result<(Skeleton, [usize; 16])> {
    let mut nodes = Vec::new();
    let mut node_of = [0usize; 16];
    for &j in &WRITE_ORDER {
        node_of[j] = nodes.len();
        nodes.push(Joint {
            name: VBHAS16_JOINTS[j].to_string(),
            parent: VBHAS16_PARENTS[j].map(|p| node_of[p]),
            offset: offsets[j],
            channels: channels_for(j),
            first_channel: 0,
            end_site: false,
        });
        if let Some(e) = ends[j] {
            nodes.push(Joint {
                name: format!("{}_End", VBHAS16_JOINTS[j]),
                parent: Some(node_of[j]),
                offset: e,
                channels: Vec::new(),
                first_channel: 0,
                end_site: true,
            });
        }
    }
    Ok((Skeleton::new(nodes, unit)?, node_of))
}

/// The default vbhas16 skeleton of a subject `height_m` tall, in `unit`: the
/// anthropometric I-pose of spec 02 §1.3 (root at 0.55 of the height, head
/// top at 1.0).
pub fn vbhas16_skeleton(height_m: f64, unit: Unit) -> Result<Skeleton> {
    if !(height_m.is_finite() && height_m > 0.0) {
        return Err(MotionError::invalid(format!(
            "subject height must be positive, found {height_m} m"
        )));
    }
    let s = height_m / unit.metres();
    let offsets = REST_FRACTIONS.map(|f| DVec3::from_array(f) * s);
    let ends: [Option<DVec3>; 16] =
        std::array::from_fn(|j| end_fraction(j).map(|f| DVec3::from_array(f) * s));
    Ok(build_skeleton(&offsets, &ends, unit)?.0)
}

/// Source joint names for each vbhas16 joint, in [`VBHAS16_JOINTS`] order.
type Preset = (&'static str, [&'static str; 16]);

/// Known naming conventions. Names compare case-insensitively after any
/// namespace prefix (`mixamorig:`) is dropped.
const PRESETS: [Preset; 6] = [
    ("vbhas16", VBHAS16_JOINTS),
    (
        "cmu-asf",
        [
            "root",
            "lfemur",
            "rfemur",
            "thorax",
            "ltibia",
            "rtibia",
            "lowerneck",
            "lhumerus",
            "rhumerus",
            "lfoot",
            "rfoot",
            "head_End",
            "lradius",
            "rradius",
            "lwrist",
            "rwrist",
        ],
    ),
    (
        // CMU cgspeed MotionBuilder-style BVH, bvh-toolbox, and Mixamo once
        // its prefix is dropped.
        "motionbuilder",
        [
            "Hips",
            "LeftUpLeg",
            "RightUpLeg",
            "Spine1",
            "LeftLeg",
            "RightLeg",
            "Neck",
            "LeftArm",
            "RightArm",
            "LeftFoot",
            "RightFoot",
            "Head_End",
            "LeftForeArm",
            "RightForeArm",
            "LeftHand",
            "RightHand",
        ],
    ),
    (
        "mixamo",
        [
            "Hips",
            "LeftUpLeg",
            "RightUpLeg",
            "Spine2",
            "LeftLeg",
            "RightLeg",
            "Neck",
            "LeftArm",
            "RightArm",
            "LeftFoot",
            "RightFoot",
            "HeadTop_End",
            "LeftForeArm",
            "RightForeArm",
            "LeftHand",
            "RightHand",
        ],
    ),
    (
        // CMU cgspeed 3ds Max-style BVH (the bvh11 project's 131_0x).
        "3dsmax",
        [
            "Hips",
            "LeftHip",
            "RightHip",
            "Chest2",
            "LeftKnee",
            "RightKnee",
            "lowerneck",
            "LeftShoulder",
            "RightShoulder",
            "LeftAnkle",
            "RightAnkle",
            "Head_End",
            "LeftElbow",
            "RightElbow",
            "LeftWrist",
            "RightWrist",
        ],
    ),
    (
        "unity",
        [
            "Hips",
            "UpperLeg_L",
            "UpperLeg_R",
            "Chest",
            "LowerLeg_L",
            "LowerLeg_R",
            "Neck",
            "UpperArm_L",
            "UpperArm_R",
            "Foot_L",
            "Foot_R",
            "Head_End",
            "LowerArm_L",
            "LowerArm_R",
            "Hand_L",
            "Hand_R",
        ],
    ),
];

fn bare(name: &str) -> &str {
    name.rsplit(':').next().unwrap_or(name)
}

/// Which source node plays each vbhas16 joint.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointMap {
    /// The preset that matched (`cmu-asf`, `motionbuilder`…), or `custom`.
    pub preset: String,
    /// Source node index for each joint of [`VBHAS16_JOINTS`].
    pub nodes: [usize; 16],
}

impl JointMap {
    /// Finds the preset whose 16 names the skeleton has. The error lists the
    /// joints missing from the closest preset.
    pub fn detect(skeleton: &Skeleton) -> Result<JointMap> {
        let find = |name: &str| {
            skeleton
                .joints
                .iter()
                .position(|j| bare(&j.name).eq_ignore_ascii_case(name))
        };
        let mut best: Option<(usize, &Preset)> = None;
        for preset in &PRESETS {
            let found: Vec<Option<usize>> = preset.1.iter().map(|n| find(n)).collect();
            if found.iter().all(Option::is_some) {
                return Ok(JointMap {
                    preset: preset.0.to_string(),
                    nodes: std::array::from_fn(|i| found[i].unwrap_or(0)),
                });
            }
            let hits = found.iter().filter(|f| f.is_some()).count();
            if best.is_none_or(|(h, _)| hits > h) {
                best = Some((hits, preset));
            }
        }
        // Name the joints the closest naming lacks; with no naming close at
        // all, the target joints alone say more than a list of guesses.
        let missing = match best {
            Some((hits, p)) if hits > 0 => VBHAS16_JOINTS
                .iter()
                .zip(p.1)
                .filter(|(_, n)| find(n).is_none())
                .map(|(j, n)| format!("{j} (as '{n}' in the {} naming)", p.0))
                .collect(),
            _ => VBHAS16_JOINTS.iter().map(|j| j.to_string()).collect(),
        };
        Err(MotionError::Unmappable {
            target: "vbhas16".into(),
            missing,
        })
    }

    /// `map` if given, else the one [`JointMap::detect`] finds.
    pub fn given_or_detected<'a>(
        skeleton: &Skeleton,
        map: Option<&'a JointMap>,
    ) -> Result<std::borrow::Cow<'a, JointMap>> {
        match map {
            Some(m) => Ok(std::borrow::Cow::Borrowed(m)),
            None => Ok(std::borrow::Cow::Owned(JointMap::detect(skeleton)?)),
        }
    }

    /// A map read from a `joint_map` document (docs/formats.md):
    /// `{"vbhas": "joint_map", "version": 1, "joints": {"Root": "pelvis", …}}`,
    /// one source node name for each of the 16 joints.
    pub fn from_document(skeleton: &Skeleton, text: &[u8]) -> Result<JointMap> {
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Doc {
            // The header, checked by `read_document` before the body is read.
            #[serde(rename = "vbhas")]
            _kind: serde::de::IgnoredAny,
            #[serde(rename = "version")]
            _version: serde::de::IgnoredAny,
            joints: std::collections::BTreeMap<String, String>,
        }
        let doc: Doc = crate::document::read_document(text, "joint_map", 1)?;
        if let Some(extra) = doc
            .joints
            .keys()
            .find(|k| !VBHAS16_JOINTS.contains(&k.as_str()))
        {
            return Err(MotionError::invalid(format!(
                "joint map names '{extra}', which is not a vbhas16 joint ({})",
                VBHAS16_JOINTS.join(", ")
            )));
        }
        Self::from_names(skeleton, &doc.joints)
    }

    /// [`JointMap::from_document`] of a file, naming it in any error.
    pub fn read(skeleton: &Skeleton, path: &std::path::Path) -> Result<JointMap> {
        let text = crate::error::read_file(path)?;
        Self::from_document(skeleton, &text).map_err(|e| e.in_file(path))
    }

    /// A map from explicit source names, one per vbhas16 joint name.
    pub fn from_names(
        skeleton: &Skeleton,
        names: &std::collections::BTreeMap<String, String>,
    ) -> Result<JointMap> {
        let mut nodes = [0usize; 16];
        let mut missing = Vec::new();
        for (i, j) in VBHAS16_JOINTS.iter().enumerate() {
            match names.get(*j).and_then(|n| skeleton.index_of(n)) {
                Some(n) => nodes[i] = n,
                None => missing.push(format!(
                    "{j} ({})",
                    names.get(*j).map_or("not in the map", String::as_str)
                )),
            }
        }
        if !missing.is_empty() {
            return Err(MotionError::Unmappable {
                target: "vbhas16".into(),
                missing,
            });
        }
        Ok(JointMap {
            preset: "custom".into(),
            nodes,
        })
    }
}

/// The index `find` gives each of the 16 joint names, or the names it finds
/// nothing for (a track's, a skeleton's or a document's joints by name).
pub fn find_vbhas16(
    find: impl Fn(&str) -> Option<usize>,
) -> std::result::Result<[usize; 16], Vec<&'static str>> {
    let found = VBHAS16_JOINTS.map(find);
    let missing: Vec<&str> = VBHAS16_JOINTS
        .iter()
        .zip(&found)
        .filter(|(_, f)| f.is_none())
        .map(|(n, _)| *n)
        .collect();
    if missing.is_empty() {
        Ok(found.map(|f| f.unwrap_or(0)))
    } else {
        Err(missing)
    }
}

/// `orientation` turned by the smallest rotation that takes the rest vector
/// `rest` (in its frame) onto the observed world vector `want`.
pub(crate) fn swing_towards(orientation: DQuat, rest: DVec3, want: DVec3) -> DQuat {
    match ((orientation * rest).try_normalize(), want.try_normalize()) {
        (Some(h), Some(w)) => (DQuat::from_rotation_arc(h, w) * orientation).normalize(),
        _ => orientation,
    }
}

/// The rotation that best takes each rest vector onto its observed one, in
/// the weighted least-squares sense (Kabsch), with the reflection case
/// excluded. `None` when the vectors do not determine a rotation.
pub(crate) fn kabsch(pairs: &[(DVec3, DVec3, f64)]) -> Option<DQuat> {
    let mut h = nalgebra::Matrix3::<f64>::zeros();
    for (rest, obs, w) in pairs {
        let a = nalgebra::Vector3::new(rest.x, rest.y, rest.z);
        let b = nalgebra::Vector3::new(obs.x, obs.y, obs.z);
        h += b * a.transpose() * *w;
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    if svd.singular_values[1] < 1e-12 * svd.singular_values[0].max(1e-300) {
        return None;
    }
    let d = (u * vt).determinant().signum();
    let r = u * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, d)) * vt;
    // nalgebra stores column-major, the order from_cols_slice reads.
    let m = DMat3::from_cols_slice(r.as_slice());
    Some(DQuat::from_mat3(&m).normalize())
}

/// Retargets a motion onto vbhas16 by joint names (`map`, or the detected
/// preset). Offsets are the source's rest distances between mapped joints,
/// in the source unit; rotations as the module header explains.
pub fn retarget_vbhas16(motion: &Motion, map: Option<&JointMap>) -> Result<Motion> {
    let map = &*JointMap::given_or_detected(&motion.skeleton, map)?;
    let src = &motion.skeleton;
    let rest = src.rest_positions();
    let n_src = src.joints.len();
    let offsets: [DVec3; 16] = std::array::from_fn(|j| match VBHAS16_PARENTS[j] {
        None => rest[map.nodes[0]],
        Some(p) => rest[map.nodes[j]] - rest[map.nodes[p]],
    });
    // A leaf's end site: the first end site below its source joint, or a
    // small step along the bone for a head that already is an end site.
    let ends: [Option<DVec3>; 16] = std::array::from_fn(|j| {
        end_fraction(j)?;
        let s = map.nodes[j];
        let below = (s + 1..n_src).find(|&d| src.joints[d].end_site && is_descendant(src, d, s));
        Some(match below {
            Some(e) => rest[e] - rest[s],
            None => offsets[j] * 0.1,
        })
    });
    let (skeleton, node_of) = build_skeleton(&offsets, &ends, src.unit)?;
    let frames = motion.frames();
    let mut out = Motion::zeros(skeleton, motion.frame_time, frames);
    let world = fk_all(motion);
    let scale = src.unit.metres();
    let mut pose = vec![LocalTransform::default(); out.skeleton.joints.len()];
    let mut world16 = [DQuat::IDENTITY; 16];
    let mut root16 = DVec3::ZERO;
    for k in 0..frames {
        let w = &world[k * n_src..(k + 1) * n_src];
        let pos = |j: usize| w[map.nodes[j]].position;
        for j in 0..16 {
            let source = w[map.nodes[j]].rotation;
            let r = match j {
                // Root and Chest each carry three children whose rest layout
                // the source need not keep (its spine and clavicles bend):
                // the best rigid fit, each child weighted by the vbhas16
                // joints hanging from it. Root's translation is free too, so
                // its fit includes the root itself and moves it.
                0 | 3 => {
                    let kids: &[(usize, f64)] = if j == 0 {
                        &[(0, 1.0), (1, 3.0), (2, 3.0), (3, 9.0)]
                    } else {
                        &[(6, 2.0), (7, 3.0), (8, 3.0)]
                    };
                    let base = if j == 0 {
                        pos(0)
                    } else {
                        root16 + world16[0] * offsets[3] * scale
                    };
                    let rest_of = |c: usize| {
                        if c == 0 {
                            DVec3::ZERO
                        } else {
                            offsets[c] * scale
                        }
                    };
                    let mut pairs: Vec<(DVec3, DVec3, f64)> = kids
                        .iter()
                        .map(|&(c, wt)| (rest_of(c), pos(c) - base, wt))
                        .collect();
                    if j == 0 {
                        // Procrustes with translation: centre both sets.
                        let wsum: f64 = pairs.iter().map(|p| p.2).sum();
                        let ca = pairs.iter().map(|p| p.0 * p.2).sum::<DVec3>() / wsum;
                        let cb = pairs.iter().map(|p| p.1 * p.2).sum::<DVec3>() / wsum;
                        for p in &mut pairs {
                            p.0 -= ca;
                            p.1 -= cb;
                        }
                        let r = kabsch(&pairs).unwrap_or(source);
                        root16 = base + cb - r * ca;
                        r
                    } else {
                        kabsch(&pairs).unwrap_or(source)
                    }
                }
                // A single-child joint points its bone at the child.
                _ => match CHILD[j] {
                    Some(c) => swing_towards(source, offsets[c], pos(c) - pos(j)),
                    None => source,
                },
            };
            world16[j] = r;
            let local_rot = match VBHAS16_PARENTS[j] {
                None => r,
                Some(p) => world16[p].inverse() * r,
            };
            pose[node_of[j]] = LocalTransform {
                translation: if j == 0 { root16 } else { offsets[j] * scale },
                rotation: local_rot,
            };
        }
        out.set_local_transforms(k, &pose, k.checked_sub(1))?;
    }
    Ok(out)
}

fn is_descendant(s: &Skeleton, node: usize, ancestor: usize) -> bool {
    let mut p = s.joints[node].parent;
    while let Some(i) = p {
        if i == ancestor {
            return true;
        }
        p = s.joints[i].parent;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk::world_positions;

    #[test]
    fn v16_indices_name_their_joints() {
        use super::v16;
        for (i, name) in [
            (v16::ROOT, "Root"),
            (v16::CHEST, "Chest"),
            (v16::L_SHOULDER, "L_Shoulder"),
            (v16::HEAD, "Head"),
            (v16::R_WRIST, "R_Wrist"),
            (v16::L_ANKLE, "L_Ankle"),
        ] {
            assert_eq!(VBHAS16_JOINTS[i], name);
        }
    }

    #[test]
    fn default_skeleton_has_the_spec_proportions() {
        let s = vbhas16_skeleton(1.75, Unit::M).unwrap();
        assert_eq!(s.joint_indices().count(), 16);
        let rest = s.rest_positions();
        let at = |n: &str| rest[s.index_of(n).unwrap()];
        assert!((at("Root").y - 0.55 * 1.75).abs() < 1e-12);
        assert!((at("Head").y - 1.75).abs() < 1e-12);
        // Key triangle: base 0.20·Hs, legs 0.141·Hs (spec 02 §1.3).
        let base = (at("L_Shoulder") - at("R_Shoulder")).length();
        let leg = (at("L_Shoulder") - at("Chest")).length();
        assert!((base - 0.20 * 1.75).abs() < 1e-12);
        assert!((leg / 1.75 - 0.1414).abs() < 1e-3);
        assert!(at("L_Hip").x > 0.0, "left is +x");
    }

    #[test]
    fn hip_flexion_moves_the_knee_forward() {
        // Spec 02 §1.3: "+30° anatomical hip flexion" moves the knee to +Z. In
        // BVH's right-handed frame a rotation of −30° about X swings a bone
        // hanging along −Y towards +Z.
        let s = vbhas16_skeleton(1.75, Unit::M).unwrap();
        let mut m = Motion::zeros(s, 1.0 / 30.0, 1);
        let hip = m.skeleton.index_of("L_Hip").unwrap();
        let x_channel = m.skeleton.joints[hip].first_channel + 1;
        m.values[x_channel] = -30.0;
        let p = world_positions(&m);
        let knee = m.skeleton.index_of("L_Knee").unwrap();
        assert!(p[knee].z > 0.1, "knee z = {}", p[knee].z);
    }

    #[test]
    fn unmappable_skeleton_lists_missing_joints() {
        let s = Skeleton::new(
            vec![Joint {
                name: "pelvis".into(),
                parent: None,
                offset: DVec3::ZERO,
                channels: vec![Channel::Rotation(Axis::X)],
                first_channel: 0,
                end_site: false,
            }],
            Unit::M,
        )
        .unwrap();
        let e = JointMap::detect(&s).unwrap_err().to_string();
        assert!(e.contains("L_Knee"), "{e}");
    }
}
