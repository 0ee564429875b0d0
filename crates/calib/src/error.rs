//! The crate's one error type.

use std::path::PathBuf;

/// Result with [`CalibError`].
pub type Result<T, E = CalibError> = std::result::Result<T, E>;

/// Everything that can go wrong reading correspondences, checking a camera
/// or calibrating.
///
/// Messages are short, lower-case and say what was expected; a parser gives
/// line and column, a reader of a named file wraps the error in
/// [`CalibError::WithPath`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibError {
    /// A text file does not follow its format.
    #[error("line {line}, column {column}: {message}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// 1-based column (in characters).
        column: usize,
        /// What was found and what was expected.
        message: String,
    },
    /// A method was given fewer views than it needs.
    #[error("{method} needs at least {need} views, found {found}")]
    TooFewViews {
        /// The method (e.g. "Zhang calibration").
        method: &'static str,
        /// The minimum number of views.
        need: usize,
        /// The number given.
        found: usize,
    },
    /// A view has too few points for the method.
    #[error("view {view}: needs at least {need} points, found {found}")]
    TooFewPoints {
        /// 0-based view index.
        view: usize,
        /// The minimum number of points.
        need: usize,
        /// The number given.
        found: usize,
    },
    /// A view does not have one image point per model point.
    #[error("view {view}: {found} image points, but the model has {expected}")]
    PointCountMismatch {
        /// 0-based view index.
        view: usize,
        /// Image points in the view.
        found: usize,
        /// Model points.
        expected: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("{what} {index}: coordinate is not finite")]
    NotFinite {
        /// Which list ("model point", "view 2 point").
        what: String,
        /// 0-based index in that list.
        index: usize,
    },
    /// The data do not determine the answer (collinear points, parallel views…).
    #[error("degenerate input: {message}")]
    Degenerate {
        /// What is degenerate.
        message: String,
    },
    /// An iterative method failed to converge or produced non-finite numbers.
    #[error("{method} did not converge: {message}")]
    Diverged {
        /// The method.
        method: &'static str,
        /// What happened.
        message: String,
    },
    /// A camera or argument is inconsistent.
    #[error("{message}")]
    Invalid {
        /// What is wrong.
        message: String,
    },
    /// A chessboard was not found in an image.
    #[error("no {board} chessboard found: {reason}")]
    BoardNotFound {
        /// The board looked for, `COLSxROWS` inner corners.
        board: String,
        /// Why: what was found instead.
        reason: String,
    },
    /// Reading or writing a document failed in the shared document layer.
    #[error(transparent)]
    Document(#[from] vbhas_motion::MotionError),
    /// Reading a file failed.
    // Not `source`: anyhow's `{:#}` would print the reason twice.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        error: std::io::Error,
    },
    /// An error inside a named file.
    #[error("{}: {inner}", path.display())]
    WithPath {
        /// The file the error is in.
        path: PathBuf,
        /// The error.
        inner: Box<CalibError>,
    },
}

impl CalibError {
    /// A [`CalibError::Invalid`] with this message.
    pub fn invalid(message: impl Into<String>) -> Self {
        CalibError::Invalid {
            message: message.into(),
        }
    }

    /// A [`CalibError::Degenerate`] with this message.
    pub fn degenerate(message: impl Into<String>) -> Self {
        CalibError::Degenerate {
            message: message.into(),
        }
    }

    /// Attaches the file this error happened in.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        match self {
            e @ (CalibError::Io { .. } | CalibError::WithPath { .. }) => e,
            e => CalibError::WithPath {
                path: path.into(),
                inner: Box::new(e),
            },
        }
    }
}
