//! The crate's one error type.

use vbhas_motion::MotionError;

/// Result with [`EvalError`].
pub type Result<T, E = EvalError> = std::result::Result<T, E>;

/// Why two documents cannot be compared.
///
/// The library does not know file names; the caller (the CLI) names the
/// truth and the result around these messages.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// The two sides share no joint name.
    #[error("no common joints: the truth has {truth}, the result has {result}")]
    NoCommonJoints {
        /// A few of the truth's joint names.
        truth: String,
        /// A few of the result's joint names.
        result: String,
    },
    /// The two sides do not cover the same frames.
    #[error("different frames: the truth has {truth}, the result has {result}")]
    FrameMismatch {
        /// The truth's frames, in words.
        truth: String,
        /// The result's frames, in words.
        result: String,
    },
    /// A camera of the result (or the one asked for) is not in the truth.
    #[error("camera '{name}' is not in the {side} (it has {available})")]
    NoSuchCamera {
        /// The camera's name.
        name: String,
        /// Which document lacks it ("truth", "result").
        side: &'static str,
        /// The cameras that document has.
        available: String,
    },
    /// A frame range outside the documents, or empty.
    #[error("frame range {start}:{end} is empty or outside frames {first}:{last}")]
    BadRange {
        /// First frame asked for.
        start: usize,
        /// End of the range asked for (half-open).
        end: usize,
        /// First frame the documents have.
        first: usize,
        /// End of the frames the documents have.
        last: usize,
    },
    /// Something else that makes the comparison meaningless.
    #[error("{message}")]
    Invalid {
        /// What is wrong.
        message: String,
    },
    /// A motion could not be turned into joint positions or rotations.
    #[error(transparent)]
    Motion(#[from] MotionError),
}

impl EvalError {
    /// An [`EvalError::Invalid`] with this message.
    pub fn invalid(message: impl Into<String>) -> Self {
        EvalError::Invalid {
            message: message.into(),
        }
    }
}

/// Up to five names, then "and N more".
pub(crate) fn some_names<S: AsRef<str>>(names: &[S]) -> String {
    if names.is_empty() {
        return "none".into();
    }
    let shown: Vec<&str> = names.iter().take(5).map(AsRef::as_ref).collect();
    let mut s = shown.join(", ");
    if names.len() > 5 {
        s.push_str(&format!(" and {} more", names.len() - 5));
    }
    s
}

/// Resolves an optional half-open range within `[first, first + n)`.
pub(crate) fn resolve_range(
    range: Option<(usize, usize)>,
    first: usize,
    n: usize,
) -> Result<(usize, usize)> {
    let (a, b) = range.unwrap_or((first, first + n));
    if a >= b || a < first || b > first + n {
        return Err(EvalError::BadRange {
            start: a,
            end: b,
            first,
            last: first + n,
        });
    }
    Ok((a, b))
}
