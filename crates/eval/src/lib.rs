//! The quality numbers of DESIGN §6, computed from documents: how far a
//! result (a track, joint positions, a camera, a motion) is from the exact
//! truth of a synthetic scene. `vbhas eval` prints them, and tests and
//! scripts gate on them.
//!
//! Every comparison matches by name (joints, cameras), refuses documents
//! that do not cover the same frames, and takes an optional half-open frame
//! range. Each module's doc defines its numbers precisely; the field names
//! of the reports are an interface (`vbhas eval --json`, `docs/formats.md`).
//!
//! # Book
//! No book section: this is the measuring side of every capture chapter
//! (ch 2–4), as issue 3 item 3 and DESIGN §6 ask.
//!
//! # Entry points
//! - [`eval_2d`]: `track2d` against `track2d`: `mean_px`, `median_px`,
//!   `pck5`, `pck10`, identity `swaps`, `lost_frames`, per joint
//!   ([`Report2d`]).
//! - [`eval_3d`]: joint positions ([`Joints3d`], from a `points3d` or a
//!   motion) against joint positions: `mpjpe_mm` after root alignment,
//!   `pa_mpjpe_mm`, `bone_cv`, per joint ([`Report3d`]).
//! - [`reprojection`]: `rms_px` of a truth's 3D points through a camera
//!   against the truth's pixels; [`camera_errors`]: focal length, principal
//!   point, rotation and centre errors against a truth camera.
//! - [`eval_motion`]: motion against motion: per-joint rotation error in
//!   degrees and foot sliding per contact ([`MotionReport`]).
//! - [`track2d_from_points3d`]: a perfect tracker's view of 3D points, to
//!   make a 2D truth from a motion.
//!
//! # Conventions
//! Positions in metres inside, errors in the unit their name says (`_px`,
//! `_mm`, `_cm`, `_deg`). A number that has nothing to average is `None`
//! (`null` in JSON), never NaN.
//!
//! ```
//! use vbhas_eval::{eval_3d, Joints3d};
//! use glam::DVec3;
//! let truth = Joints3d {
//!     fps: 30.0,
//!     names: vec!["Root".into(), "Head".into()],
//!     parents: vec![None, Some(0)],
//!     frames: vec![vec![Some(DVec3::ZERO), Some(DVec3::new(0.0, 0.7, 0.0))]],
//! };
//! let mut result = truth.clone();
//! // The whole body 1 m off, and the head 20 mm further: root alignment
//! // removes the metre, and the mean over 2 joints is 10 mm.
//! result.frames[0][0] = Some(DVec3::new(1.0, 0.0, 0.0));
//! result.frames[0][1] = Some(DVec3::new(1.02, 0.7, 0.0));
//! let r = eval_3d(&truth, &result, None).unwrap();
//! assert!((r.mpjpe_mm.unwrap() - 10.0).abs() < 1e-9);
//! ```
#![deny(missing_docs)]

mod camera;
mod error;
mod motion;
mod pixels;
mod points;

pub use camera::{
    camera_centre, camera_errors, reprojection, rotation_angle_between, track2d_from_points3d,
    CameraErrors, Reprojection,
};
pub use error::{EvalError, Result};
pub use motion::{eval_motion, quat_angle, Contact, ContactParams, JointAngle, MotionReport};
pub use pixels::{eval_2d, mirror_name, Eval2dParams, JointReport2d, Report2d, Stats2d, PCK_PX};
pub use points::{eval_3d, similarity_procrustes, BoneReport, JointReport3d, Joints3d, Report3d};

#[cfg(test)]
mod tests;
