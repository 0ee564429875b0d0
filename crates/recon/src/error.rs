//! The crate's one error type.

/// Result with [`ReconError`].
pub type Result<T, E = ReconError> = std::result::Result<T, E>;

/// Everything that can stop a reconstruction. Messages are short,
/// lower-case, and name the frame and joint they concern.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReconError {
    /// An input does not fit (a missing joint, an empty track, a skeleton
    /// that is not vbhas16, a size mismatch).
    #[error("{0}")]
    Invalid(String),
    /// Something is wrong in one frame of the track.
    #[error("frame {frame}: {message}")]
    Frame {
        /// Source frame index (the track's `first_frame` added).
        frame: usize,
        /// What is wrong.
        message: String,
    },
    /// The key triangle admits no camera pose (an impossible focal length,
    /// pixels that no triangle of these sides can project to).
    #[error("frame {frame}: no key-triangle pose: {source}")]
    KeyTriangle {
        /// Source frame index.
        frame: usize,
        /// Why calibration failed.
        #[source]
        source: vbhas_calib::CalibError,
    },
    /// A motion or document error (skeleton mapping, camera document).
    #[error(transparent)]
    Motion(#[from] vbhas_motion::MotionError),
}

impl ReconError {
    /// An [`ReconError::Invalid`] with this message.
    pub fn invalid(message: impl Into<String>) -> Self {
        ReconError::Invalid(message.into())
    }

    /// A [`ReconError::Frame`] at `frame`.
    pub fn frame(frame: usize, message: impl Into<String>) -> Self {
        ReconError::Frame {
            frame,
            message: message.into(),
        }
    }
}
