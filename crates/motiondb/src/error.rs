//! The crate's error type.

use vbhas_motion::MotionError;

/// What can go wrong processing motion data.
///
/// Messages are short, lower-case and say what was expected; the file a
/// motion came from is attached by the caller that knows it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MotionDbError {
    /// The motion core refused the motion (unmappable skeleton, bad frame…).
    #[error(transparent)]
    Motion(#[from] MotionError),
    /// A motion too short for the algorithm (or its window).
    #[error("motion of {frames} frames is shorter than {what} needs: at least {needed}")]
    TooShort {
        /// Frames the motion has.
        frames: usize,
        /// Frames the algorithm needs.
        needed: usize,
        /// The algorithm, or the window and its length in seconds.
        what: String,
    },
    /// The motion library file refused or failed an operation.
    #[error("{}: {message}", path.display())]
    Library {
        /// The library file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// One clip of several that an operation joins is wrong (its 0-based
    /// index in the caller's list, so the caller can name its file).
    #[error("clip {index}: {inner}")]
    Clip {
        /// The clip's index.
        index: usize,
        /// What is wrong with it.
        inner: Box<MotionDbError>,
    },
    /// An argument or document does not fit the motion.
    #[error("{message}")]
    Invalid {
        /// What is wrong.
        message: String,
    },
}

impl MotionDbError {
    /// An [`MotionDbError::Invalid`] with this message.
    pub fn invalid(message: impl Into<String>) -> Self {
        MotionDbError::Invalid {
            message: message.into(),
        }
    }
}

/// Result with [`MotionDbError`].
pub type Result<T, E = MotionDbError> = std::result::Result<T, E>;
