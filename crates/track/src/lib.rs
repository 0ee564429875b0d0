//! 2D tracking of the 16 `vbhas16` joints through natural video, as the
//! book's VBHAS V1.0 does it: the user labels the joints on one frame, and
//! a rectangle per bone (a *morph-block*) is followed from the head down.
//!
//! The head block moves freely: a Kalman filter predicts where its anchor
//! (the top of the head) goes, a ring-shaped search path looks round the
//! prediction, and the head's length follows the decoupled height
//! prediction. Every other block hangs from its parent's joint as tracked
//! in the same frame, so only its angle and length are searched, round the
//! angle predicted from the last two frames. Blocks are compared with
//! their colour models by a weighted sub-pixel similarity, and the models
//! adapt (a λ blend) on reliable frames. The similarity's dissimilarity `D`
//! doubles as reliability: runs of frames where a block matched badly are
//! filled in between reliable frames and marked `interpolated`, and runs
//! that cannot be filled are left for the user, who can re-anchor the
//! tracker with corrections.
//!
//! Ours, beyond the book (each documented on its `TrackParams` field): a
//! block's length is bounded by its bone's at the seed's scale, searched
//! back to its seed length and pulled towards it; the head's predicted
//! step is bounded; a comparison stops once it cannot beat the best so far
//! (exact), and the coarse pass of the search runs at half resolution. A
//! static camera's background (the per-pixel median of frames sampled over
//! the clip, [`Background`]) makes a trunk or limb candidate that lies on
//! it cost more; a moving camera leaves that cue off, with a warning in
//! [`Tracked::warnings`]. Each leg's thigh and shank are chosen together
//! (the chain search, `TrackParams::chain_k`: the thigh's best distinct
//! candidates, the shank searched from each, the pair of least summed
//! cost), and the arms' too on request (`chain_arms`).
//!
//! # Book
//! - §2.1.2 and spec 02 §3.1–3.8: labels and corrections (§3.1), the 2D
//!   model (§3.2), the head's Kalman filter (eqs. 2-1…2-9, §3.3), the
//!   weighted morph-block similarity (2-10…2-12, §3.4), the search path and
//!   head-height prediction (2-13, 2-14, §3.5), limb angle prediction
//!   (§3.6), reliability and interpolation (§3.7). The spec's errata
//!   (§5 items 1–11) are followed; each module names its own.
//!
//! # Entry points
//! - [`track_files`]: a folder's frame files ([`frame_paths`]) from a
//!   [`Seed`] (a `labels` document or a `track2d`'s first frame) with user
//!   [`Fix`]es, decoding ahead in parallel; returns [`Tracked`] (the
//!   `track2d` document, every block, the runs left for the user).
//! - [`track_frames`]: the same on frames in memory ([`Frame`]).
//! - [`doubtful_frames`]: the frames to look at, most doubtful first.
//! - [`flow_checked`] / [`lk`] on [`Pyramid`]s: sparse pyramidal
//!   Lucas–Kanade flow with a forward–backward check, the motion
//!   cue of limb blocks (`TrackParams::flow_weight`).
//! - [`Background`]: the static camera's background model and its
//!   foreground evidence, from frames [`background_sample`] spreads over a
//!   clip.
//!
//! # Conventions
//! Pixels as DESIGN §2 (origin at the centre of the top-left pixel, y
//! down); block angles are radians from +x, clockwise on screen. Colour is
//! f32 sRGB in `[0, 1]`. A joint's reliability is `min(1, D_ref/D)` over
//! its block and the blocks it hangs from; below `1/κ` it is low.
//!
//! ```
//! use glam::DVec2;
//! use image::{Rgb, RgbImage};
//! use vbhas_track::{track_frames, Frame, Seed, TrackParams};
//! // A figure of 16 joints drawn as dots on a textured ground, moving
//! // 1 px right per frame: the tracker follows the head.
//! let joints: [DVec2; 16] = std::array::from_fn(|i| {
//!     DVec2::new(40.0 + (i % 4) as f64 * 6.0, 20.0 + (i / 4) as f64 * 10.0)
//! });
//! let frames: Vec<Frame> = (0..3)
//!     .map(|t| {
//!         Frame::from_rgb8(&RgbImage::from_fn(120, 90, |x, y| {
//!             let x = (x as i64 - t).rem_euclid(1000);
//!             Rgb([(x * 7 % 251) as u8, (y as i64 * 13 % 241) as u8, ((x * y as i64) % 239) as u8])
//!         }))
//!     })
//!     .collect();
//! let seed = Seed { frame: 0, joints, image_size: Some([120, 90]) };
//! let tracked = track_frames(&frames, &seed, &[], &TrackParams::default()).unwrap();
//! let head = tracked.track2d.cameras[0].frames[2].px[11].unwrap();
//! assert!((head[0] - (joints[11].x + 2.0)).abs() < 0.6 && (head[1] - joints[11].y).abs() < 0.6);
//! ```
#![deny(missing_docs)]

mod background;
mod error;
mod flow;
mod frames;
mod kalman;
mod morph_block;
mod reliability;
mod report;
mod search;
mod tracker;

pub use background::{background_sample, Background};
pub use error::{Result, TrackError};
pub use flow::{flow_checked, lk, FlowParams, Pyramid};
pub use frames::{
    check_frame_sizes, for_each_frame, frame_paths, frame_size, read_frame, Frame, FRAME_EXTENSIONS,
};
pub use kalman::{HeadKalman, KalmanParams};
pub use morph_block::{
    compare, compare_within, grid_size, in_centre, resample_patch, sample_block, similarity, Block,
    Patch, Reference, Score, SimilarityForm, SimilarityParams,
};
pub use reliability::{chain, OcclusionInterp};
pub use report::{doubtful_frames, DoubtfulFrame, DoubtfulJoint};
pub use search::{
    angle_diff, predict_angle, predict_head_height, ring, ring_search, LimbPredictor, RingResult,
};
pub use tracker::{
    bone_lengths_of, bone_of, fixes_from, track_files, track_frames, BlockRecord, Bone, BoneKind,
    Fix, FlaggedRun, Seed, TrackParams, Tracked, BONES,
};
