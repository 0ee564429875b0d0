//! The vocabulary every vbhas stage shares: skeletons, motions, rotations,
//! forward kinematics, units, and the motion file formats.
//!
//! A [`Motion`] is plain, editable data: a [`Skeleton`] (joint tree, rest
//! offsets, channels in file order, end sites) and frames of channel values
//! kept exactly as the file gave them, so a BVH read and written again comes
//! back number for number. Algorithms look at it through SI views: local
//! transforms ([`Motion::local_transforms`]) and world transforms
//! ([`fk_all`]), in metres and [`glam::DQuat`] rotations.
//!
//! # Book
//! - §6.1.2.1, §6.3.1: the 16-joint skeleton; spec 06 §0.2, spec 02 §1.3.
//! - eq. (6-3): forward kinematics; spec 06 §0.3.
//! - joint positions → BVH rotations: spec 02 §3.12 (ours; the book stops at
//!   joint coordinates).
//!
//! # Entry points
//! - [`read_bvh`] / [`parse_bvh`] and [`write_bvh`]: BVH files.
//! - [`read_asf_amc`] / [`parse_asf`] + [`parse_amc`]: CMU's ASF/AMC files,
//!   as a [`Motion`] whose FK is the ASF's own.
//! - [`gltf_bytes`]: glTF 2.0 export (`.glb` or self-contained `.gltf`) of
//!   a skinned skeleton with its animation.
//! - [`fk_all`], [`fk_into`]: world transforms of every joint and end site.
//! - [`continuous_expmaps`]: rotation tracks as continuous exponential maps.
//! - [`Points3d`]: the `points3d` document (world positions per frame), from
//!   a motion ([`Points3d::from_motion`]), to and from JSON, to CSV.
//! - [`camera`]: the pinhole camera with Brown–Conrady distortion, its
//!   projection with Jacobians, and the `camera` and `rig` documents.
//! - [`fit_vbhas16`]: world joint positions → the vbhas16 rotations whose
//!   FK reproduces them (spec 02 §3.12), for writing captures as BVH.
//! - [`Track2d`]: the `track2d` document (joint pixels per frame and
//!   camera, with reliability and state).
//! - [`Labels`] and [`Corrections`]: the `labels` and `corrections`
//!   documents (joint pixels a user gives a tracker).
//! - [`read_document`] / [`write_document`]: the `{"vbhas": kind, "version"}`
//!   envelope every JSON document shares (DESIGN §4).
//!
//! # Conventions
//! Right-handed, Y up; lengths in the skeleton's [`Unit`] in files, metres
//! everywhere else; degrees in files, radians inside. BVH position channels
//! replace the joint's offset (DESIGN §2). Euler channels compose as
//! `R(first) · R(second) · R(third)`.
//!
//! ```
//! use vbhas_motion::{parse_bvh, fk_all, BvhReadOptions};
//! let bvh = b"HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n \
//!             End Site\n {\n  OFFSET 0 10 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.5\n1 2 3\n";
//! let motion = parse_bvh(bvh, BvhReadOptions { unit: Some(vbhas_motion::Unit::Cm) }).unwrap();
//! let world = fk_all(&motion);
//! // The end site sits 10 cm above the root, which frame 0 placed at (1, 2, 3) cm.
//! assert!((world[1].position - glam::DVec3::new(0.01, 0.12, 0.03)).length() < 1e-12);
//! ```
#![deny(missing_docs)]

mod asf;
mod bvh;
pub mod camera;
mod document;
mod error;
mod fk;
mod gltf;
mod labels;
mod motion;
mod number;
mod points3d;
mod pose_fit;
mod rotation;
mod skeleton;
mod track2d;
mod unit;
mod vbhas16;

pub use asf::{
    parse_amc, parse_asf, read_asf, read_asf_amc, AngleUnit, Asf, AsfBone, AsfReadOptions, AsfRoot,
    AsfUnits, Dof, AMC_DEFAULT_FPS,
};
pub use bvh::{bvh_bytes, parse_bvh, read_bvh, write_bvh, BvhReadOptions};
pub use document::{check_document_header, read_document, write_document};
pub use error::{MotionError, Result};
pub use fk::{fk, fk_all, fk_into, world_from_local_into, world_positions, WorldTransform};
pub use gltf::{gltf_bytes, GltfFormat};
pub use labels::{
    pixel_in_image, Correction, Corrections, DepthHint, Labels, CORRECTIONS_KIND,
    CORRECTIONS_VERSION, LABELS_KIND, LABELS_VERSION,
};
pub use motion::{LocalTransform, Motion};
pub use number::format_f64;
pub use points3d::{Points3d, Points3dFrame, POINTS3D_KIND, POINTS3D_VERSION};
pub use pose_fit::{fit_vbhas16, fit_vbhas16_report, Vbhas16Fit};
pub use rotation::{
    continuous_expmaps, euler_from_quat, expmap_from_quat, make_continuous, quat_from_euler,
    quat_from_expmap, Axis,
};
pub use skeleton::{Channel, Joint, Skeleton};
pub use track2d::{CameraTrack, JointState, Track2d, Track2dFrame, TRACK2D_KIND, TRACK2D_VERSION};
pub use unit::Unit;
pub use vbhas16::{
    find_vbhas16, retarget_vbhas16, v16, vbhas16_skeleton, JointMap, VBHAS16_JOINTS,
    VBHAS16_PARENTS,
};
