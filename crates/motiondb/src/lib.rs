//! Motion data management (book ch 6): automatic segmentation of long
//! captures into actions, key-frame extraction, and the motion library with
//! content-based retrieval.
//!
//! # Book
//! - §6.1: segmentation (coarse + ISOMAP/k-means; PCA, PPCA, GMM baselines); spec 06 §1.
//! - §6.2: key-frames by layered curve simplification; spec 06 §2.
//! - §6.3: level features, ACE key-frames (6-10), elastic match (6-11),
//!   NN-rule clustering (6-6…6-9), the motion index tree; spec 06 §3.
//!
//! # Entry points
//! - [`p45`]: the 45-D per-frame features of §6.1 ([`Features`]).
//! - [`segment()`]: cuts of a motion's features by a [`SegmentMethod`] with
//!   [`SegmentParams`], as a [`Segmentation`], which is also the `segments`
//!   JSON document ([`Segmentation::to_json`], [`Segmentation::from_json`]).
//! - [`concat_crossfade`]: single-action clips joined with aligned 0.5 s
//!   cross-fades, whose fade intervals are the truth of a segmentation
//!   (spec 06 §1.9's synthetic sequences; [`Concatenation`], whose
//!   [`Concatenation::truth`] is their `segtruth` document).
//! - [`score_cuts`]: cuts against a [`SegTruth`] (the `segtruth` document
//!   of known transitions), matched one to one, as a [`SegScore`]: per
//!   transition the matched cut and its frame error, false cuts,
//!   precision, recall, F ([`SegSummary`], also pooled over motions).
//! - [`extract_keyframes`]: a motion's key-frames by LCS on its eight bone
//!   angles, for a count, a compression ratio or a fixed δ, as a
//!   [`Keyframes`] document.
//! - [`reconstruct`]: the motion rebuilt from key-frames;
//!   [`reconstruction_error`] compares it with the original.
//! - [`lcs`], [`candidates`], [`bone_angles`], [`adaptive_delta`],
//!   [`uniform_keyframes`]: the steps, for experiments.
//! - [`Library`]: the SQLite motion library ([`Library::add`],
//!   [`Library::query`], [`Library::merge`]); clips enter as
//!   [`ClipFeatures::from_motion`] → [`ClipFeatures::keys`] → [`NewClip`].
//! - [`elastic_match`], [`nearest_centre`], [`nearest_neighbour`] (the
//!   [`Matcher`]s), [`nn_rule_clusters`], [`Tree`]: the steps of §6.3.
//!
//! ```
//! use vbhas_motiondb::{adaptive_delta, AdaptiveParams};
//! // Table 6.2 row 3: three loops down from δ = 1 reach the one δ band
//! // that gives 7 key-frames.
//! let p = AdaptiveParams { delta_init: 1.0, inc_init: 0.9, dec_init: 0.01, ..Default::default() };
//! let a = adaptive_delta(7, &p, |d| if d < 0.4145 { 8 } else if d > 0.4153 { 6 } else { 7 });
//! assert_eq!((a.loops, a.oscillations), (4, 0));
//! assert!((a.delta - 0.4149).abs() < 5e-5);
//! ```
#![deny(missing_docs)]

mod baselines;
mod error;
pub mod features;
mod isomap;
mod keyframe;
pub mod library;
mod linalg;
mod nnrule;
mod refine;
pub mod retrieval;
pub mod segeval;
pub mod segment;
pub mod synth;
pub mod tree;

pub use error::{MotionDbError, Result};
pub use features::{p45, Features, P45_DIM};
pub use keyframe::{
    adaptive_delta, bone_angles, candidates, check_keyframes, extract_keyframes, frame_errors, lcs,
    line_distance, rate_down, rate_up, reconstruct, reconstruction_error, uniform_keyframes,
    Adaptive, AdaptiveParams, AdaptiveStep, BoneAngles, Interp, KeyframeMethod, KeyframeParams,
    KeyframeSource, Keyframes, LcsMode, ReconstructionError, RefineParams, Target, BONES,
    CENTRAL_BONE, KEYFRAMES_KIND, KEYFRAMES_VERSION, MIN_FRAMES,
};
pub use library::{
    content_hash, AddReport, ClipInfo, Hit, Library, NewClip, QueryOptions, QueryResult,
    APPLICATION_ID, SCHEMA_VERSION,
};
pub use nnrule::nn_rule_clusters;
pub use refine::{pose_curve, refine, PoseCurve, ANGLE_WEIGHT};
pub use retrieval::{
    elastic_match, nearest_centre, nearest_neighbour, ClipFeatures, ClipKeys, KeySet, Level,
    Matcher, ANALYSIS_FPS, MIN_CLIP_FRAMES,
};
pub use segeval::{
    score_cuts, SegScore, SegSummary, SegTruth, Transition, TransitionScore, SEGTRUTH_KIND,
    SEGTRUTH_VERSION,
};
pub use segment::{
    segment, CoarseCurve, Cut, SegmentMethod, SegmentParams, SegmentRange, Segmentation,
    SEGMENTS_KIND, SEGMENTS_VERSION,
};
pub use synth::{concat_crossfade, Concatenation};
pub use tree::Tree;
