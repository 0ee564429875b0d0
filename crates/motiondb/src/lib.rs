//! Motion data management (book ch 6): automatic segmentation of long
//! captures into actions and key-frame extraction.
//!
//! # Book
//! - §6.1: segmentation (coarse + ISOMAP/k-means; PCA, PPCA, GMM baselines); spec 06 §1.
//! - §6.2: key-frames by layered curve simplification; spec 06 §2.
//!
//! # Entry points
//! - [`p45`]: the 45-D per-frame features of §6.1 ([`Features`]).
//! - [`segment`]: cuts of a motion's features by a [`Method`] with
//!   [`SegmentParams`], as a [`Segmentation`], which is also the `segments`
//!   JSON document ([`Segmentation::to_json`], [`Segmentation::from_json`]).
#![deny(missing_docs)]

mod baselines;
mod error;
pub mod features;
mod isomap;
mod linalg;
pub mod segment;

pub use error::{Result, SegmentError};
pub use features::{p45, Features, P45_DIM};
pub use segment::{
    segment, CoarseCurve, Cut, Method, SegmentParams, SegmentRange, Segmentation, SEGMENTS_KIND,
    SEGMENTS_VERSION,
};
