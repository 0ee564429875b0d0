//! 2D → 3D reconstruction of a joint track: for one camera, the book's
//! ray–sphere lifting with key-triangle depths and a whole-sequence solver
//! that goes beyond it; for a rig of cameras, triangulation.
//!
//! The input is a `track2d` (16 vbhas16 joints per frame), a camera (K,
//! lens, and the world frame to write in) and the subject's bone lengths;
//! the output is camera- and world-frame joint positions with confidences
//! ([`Reconstruction`], written as a `points3d`) and a log of every
//! decision ([`ReconLog`]).
//!
//! # Book
//! - §2.1.3.1, eqs. 2-15 … 2-21: the key triangle's pose in frame 0, by
//!   `vbhas_calib::key_triangle_pose` (every P3P solution kept; the book
//!   solver takes the one under which the body's rays meet their bones
//!   best).
//! - §2.1.3.2, eq. 2-22: each joint on its ray at a bone's length from a
//!   known neighbour ([`ray_sphere`]), "centre to margin"
//!   ([`SOLVE_ORDER`]); two roots decided by anatomy rules (optionally the
//!   trunk's rigid distances too, `ReconParams::rigid_cue`), then HLS
//!   brightness; a ray that misses its sphere adjusts the bone (spec 02
//!   §3.10).
//! - §2.1.3.3, eqs. 2-23, 2-24: later frames' key depths from the key
//!   distances ([`key_depths`], LM from the previous frame), other joints
//!   by continuity (spec 02 §3.11).
//! - Beyond the book ([`reconstruct_sequence`]): the root nearest the
//!   previous frame fails where a bone crosses the plane perpendicular to
//!   its ray (the two roots meet, and both continuations are smooth). The
//!   sequence solver picks the roots of the whole clip by dynamic
//!   programming on a second-order smoothness cost, then refines all
//!   frames at once (reprojection, rigid distances, acceleration and,
//!   when asked, the knees' and elbows' joint limits) by Gauss–Newton on
//!   block-banded normal equations, and ends with a rigid stage that
//!   refines the clip as poses of the skeleton (root position, joint
//!   rotations), so bone lengths are exact and a BVH reproduces the
//!   positions. A pose prior learned from motion capture ([`prior`]) tells
//!   a pose from its depth mirrors in the opt-in basin search and, opt-in
//!   too (`prior_lift`), in the root choices.
//!
//! - §4.3.3, eqs. 4-35 … 4-37: with a rig of two or more calibrated
//!   cameras, each joint triangulated from every camera that sees it
//!   ([`triangulate_track`], through `vbhas_calib::triangulate`).
//!
//! # Entry points
//! - [`triangulate_track`]: a multi-camera `track2d` and a `rig` → world
//!   joint positions with confidences ([`Multiview::to_points3d`]).
//! - [`observations`]: a `track2d` and a [`View`] → rays per frame.
//! - [`BodyModel::from_skeleton`]: bone lengths of a vbhas16 skeleton.
//! - [`reconstruct_book`], [`reconstruct_sequence`], or [`reconstruct`]
//!   with a [`Solver`].
//! - [`Reconstruction::to_points3d`]: the `points3d` document.
//! - [`prior::PosePrior::shipped`]: the learned pose prior;
//!   [`prior::pose_features`], [`prior::PosePrior::fit`] to learn another.
//! - [`synth`]: exact and noisy views of a real motion, for tests.
//!
//! # Conventions
//! Camera frame as OpenCV (x right, y down, z forward); rays are
//! `(x, y, 1)` of ideal normalised image points, so `P = Z·ray`. World
//! positions are the camera's pose inverted (`View::world_from_cam`).
//! Metres throughout.
//!
//! ```
//! use vbhas_recon::{ray_sphere, Roots};
//! use glam::DVec3;
//! // A ray straight ahead, a neighbour 4 m away and 0.3 m to the side, a
//! // 0.5 m bone: two roots, 0.4 m either side of the foot at z = 4.
//! match ray_sphere(DVec3::Z, DVec3::new(0.3, 0.0, 4.0), 0.5, 1e-3) {
//!     Roots::Two { near, far } => {
//!         assert!((near.z - 3.6).abs() < 1e-12 && (far.z - 4.4).abs() < 1e-12);
//!     }
//!     other => panic!("{other:?}"),
//! }
//! ```
#![deny(missing_docs)]

mod anatomy;
mod banded;
mod error;
mod key_depths;
mod lengths;
mod model;
mod multiview;
mod observe;
pub mod prior;
mod ray_sphere;
mod rigid;
mod sequence;
mod solve;
pub mod synth;

pub use anatomy::{lightness, violates};
pub use error::{ReconError, Result};
pub use key_depths::{key_depths, KeyDepths};
pub use model::{BodyModel, KEY_JOINTS, RIGID_PAIRS, SOLVE_ORDER};
pub use multiview::{
    triangulate_track, triangulation_log_json, FrameLog, Multiview, MultiviewLog, MultiviewParams,
    TRIANGULATION_LOG_KIND,
};
pub use observe::{observations, Observations, View};
pub use ray_sphere::{ray_sphere, Roots};
pub use sequence::reconstruct_sequence;
pub use solve::{
    reconstruct_book, Choice, Continuity, Cue, Decision, KeyFrame, ReconLog, ReconParams,
    Reconstruction, Solver,
};

/// The document kind of a [`ReconLog`].
pub const RECON_LOG_KIND: &str = "recon_log";

/// The [`ReconLog`] as a `{"vbhas": "recon_log", "version": 1, …}` document.
///
/// # Errors
/// [`ReconError::Motion`] when serialisation fails.
pub fn log_json(log: &ReconLog) -> Result<String> {
    Ok(vbhas_motion::write_document(log, RECON_LOG_KIND, 1)?)
}

/// Runs `solver` (`frame0`: the first frame's image, for the book's
/// brightness cue).
///
/// # Errors
/// As [`ReconParams::validate`], [`reconstruct_book`] and
/// [`reconstruct_sequence`].
pub fn reconstruct(
    solver: Solver,
    obs: &Observations,
    view: &View,
    model: &BodyModel,
    frame0: Option<&image::RgbImage>,
    params: &ReconParams,
) -> Result<Reconstruction> {
    params.validate()?;
    match solver {
        Solver::Book => reconstruct_book(obs, view, model, frame0, params),
        Solver::Sequence => reconstruct_sequence(obs, view, model, params),
    }
}
