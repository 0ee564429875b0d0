//! The render crate's error.

use std::path::PathBuf;

/// What can go wrong while rendering or drawing.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// A motion, document or skeleton error from `vbhas-motion`.
    #[error(transparent)]
    Motion(#[from] vbhas_motion::MotionError),
    /// An argument or input that does not fit (a size, a range, a camera).
    #[error("{message}")]
    Invalid {
        /// What is wrong.
        message: String,
    },
    /// An image file could not be read, decoded, encoded or written.
    #[error("{}: {message}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl RenderError {
    /// An [`RenderError::Invalid`] with this message.
    pub fn invalid(message: impl Into<String>) -> RenderError {
        RenderError::Invalid {
            message: message.into(),
        }
    }

    /// An [`RenderError::Image`] for `path`.
    pub fn image(path: impl Into<PathBuf>, message: impl std::fmt::Display) -> RenderError {
        RenderError::Image {
            path: path.into(),
            message: message.to_string(),
        }
    }
}

/// The render crate's result.
pub type Result<T, E = RenderError> = std::result::Result<T, E>;
