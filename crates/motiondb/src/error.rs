//! The crate's error type.

use vbhas_motion::MotionError;

/// Result with [`SegmentError`].
pub type Result<T, E = SegmentError> = std::result::Result<T, E>;

/// Everything that can go wrong in motion data management.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SegmentError {
    /// Reading, checking or retargeting the motion failed (an unmappable
    /// skeleton lists the joints it lacks).
    #[error(transparent)]
    Motion(#[from] MotionError),
    /// The motion is shorter than the method's window.
    #[error(
        "motion of {frames} frames ({seconds:.2} s) is shorter than the {needed}-frame \
         ({needed_s:.2} s) window {what} needs"
    )]
    TooShort {
        /// Frames in the motion.
        frames: usize,
        /// Its duration in seconds.
        seconds: f64,
        /// Frames the window needs.
        needed: usize,
        /// The window in seconds.
        needed_s: f64,
        /// Which method or parameter.
        what: String,
    },
    /// A parameter or document is inconsistent.
    #[error("{0}")]
    Invalid(String),
}
