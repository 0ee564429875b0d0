//! The crate's one error type.

use std::path::{Path, PathBuf};

/// Result with [`TrackError`].
pub type Result<T, E = TrackError> = std::result::Result<T, E>;

/// Everything that can go wrong reading frames, seeding or running a track.
///
/// Messages are short, lower-case and say what was expected; each variant
/// carries its place (a file, a frame, the joints concerned).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrackError {
    /// A frame file or folder cannot be read, decoded or used.
    #[error("{}: {message}", path.display())]
    Image {
        /// The file or folder.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The seed (labels, a track2d's first frame) lacks joints.
    #[error("the labels lack {}; expected all 16 vbhas16 joints", missing.join(", "))]
    MissingJoints {
        /// The joints with no pixel.
        missing: Vec<String>,
    },
    /// Something about one frame is wrong (a label off the image, a
    /// correction past the end).
    #[error("frame {frame}: {message}")]
    Frame {
        /// 0-based frame index.
        frame: usize,
        /// What is wrong with it.
        message: String,
    },
    /// Parameters or inputs that do not fit together.
    #[error("{message}")]
    Invalid {
        /// What is wrong.
        message: String,
    },
}

impl TrackError {
    /// A [`TrackError::Image`] for `path`.
    pub fn image(path: &Path, message: impl std::fmt::Display) -> Self {
        TrackError::Image {
            path: path.to_path_buf(),
            message: message.to_string(),
        }
    }

    /// A [`TrackError::Invalid`] with this message.
    pub fn invalid(message: impl Into<String>) -> Self {
        TrackError::Invalid {
            message: message.into(),
        }
    }
}
