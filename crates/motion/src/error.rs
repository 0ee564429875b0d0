//! The crate's one error type.

use std::path::PathBuf;

/// Result with [`MotionError`].
pub type Result<T, E = MotionError> = std::result::Result<T, E>;

/// Everything that can go wrong reading, checking or converting a motion.
///
/// Messages are short, lower-case and say what was expected. The location is
/// attached by the layer that knows it: a parser gives line and column, a
/// reader of a named file wraps the error in [`MotionError::WithPath`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MotionError {
    /// A text file does not follow its format.
    #[error("line {line}, column {column}: {message}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// 1-based column (in bytes).
        column: usize,
        /// What was found and what was expected.
        message: String,
    },
    /// A frame of motion is wrong (NaN, out of range…).
    #[error("frame {frame}: {message}")]
    Frame {
        /// 0-based frame index.
        frame: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A document, skeleton or argument is inconsistent.
    #[error("{message}")]
    Invalid {
        /// What is wrong.
        message: String,
    },
    /// A skeleton cannot be mapped onto another one by joint names.
    #[error(
        "cannot map skeleton onto {target}: no joint found for {}; known namings: \
         vbhas16, CMU ASF, MotionBuilder (CMU BVH), Mixamo, 3ds Max, Unity; \
         a joint_map document covers any other",
        missing.join(", ")
    )]
    Unmappable {
        /// The target skeleton's name (e.g. `vbhas16`).
        target: String,
        /// The target joints that have no source joint.
        missing: Vec<String>,
    },
    /// An iterative method failed to converge or produced non-finite numbers.
    #[error("{method} did not converge: {message}")]
    Diverged {
        /// The method.
        method: &'static str,
        /// What happened.
        message: String,
    },
    /// Reading or writing a file failed.
    // The field is not called `source`: thiserror would make it the error's
    // source too, and anyhow's `{:#}` would print the reason twice.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        error: std::io::Error,
    },
    /// An error inside a named file.
    // Not `#[source]`: the message already carries the inner error, and anyhow's
    // `{:#}` would print it twice.
    #[error("{}: {inner}", path.display())]
    WithPath {
        /// The file the error is in.
        path: PathBuf,
        /// The error.
        inner: Box<MotionError>,
    },
}

impl MotionError {
    /// An [`MotionError::Invalid`] with this message.
    pub fn invalid(message: impl Into<String>) -> Self {
        MotionError::Invalid {
            message: message.into(),
        }
    }

    /// Attaches the file this error happened in.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        match self {
            e @ (MotionError::Io { .. } | MotionError::WithPath { .. }) => e,
            e => MotionError::WithPath {
                path: path.into(),
                inner: Box::new(e),
            },
        }
    }
}

/// Reads a whole file, naming it in the error.
pub(crate) fn read_file(path: &std::path::Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|error| MotionError::Io {
        path: path.to_path_buf(),
        error,
    })
}

/// A syntax error at byte `offset`, with 1-based line and column.
pub(crate) fn syntax_error(text: &[u8], offset: usize, message: String) -> MotionError {
    let offset = offset.min(text.len());
    let line_start = memchr::memrchr(b'\n', &text[..offset]).map_or(0, |i| i + 1);
    MotionError::Syntax {
        line: memchr::memchr_iter(b'\n', &text[..offset]).count() + 1,
        column: offset - line_start + 1,
        message,
    }
}
