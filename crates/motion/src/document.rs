//! The envelope every JSON document between stages shares (DESIGN §4):
//! `{"vbhas": "<kind>", "version": N, ...body}`.
//!
//! Readers look at the header first and refuse a wrong kind or an unknown
//! version before they parse the body, so a `track2d` handed to a stage that
//! wants `points3d` says so instead of failing on a missing field.

use crate::{MotionError, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The `vbhas` and `version` fields of a document, and nothing else.
#[derive(Deserialize)]
struct Header {
    vbhas: Option<String>,
    version: Option<u64>,
}

/// Body fields after the two header fields, in the body's own order.
#[derive(Serialize)]
struct Tagged<'a, T> {
    vbhas: &'a str,
    version: u32,
    #[serde(flatten)]
    body: &'a T,
}

/// Checks that `text` is a JSON object whose header says `kind`, `version`.
///
/// # Errors
/// [`MotionError::Syntax`] when the text is not JSON (with line and column),
/// [`MotionError::Invalid`] for a missing or different kind or version:
/// "expected points3d v1, found track2d v1".
pub fn check_document_header(text: &[u8], kind: &str, version: u32) -> Result<()> {
    let h: Header = serde_json::from_slice(text).map_err(json_error)?;
    match (h.vbhas.as_deref(), h.version) {
        (Some(k), Some(v)) if k == kind && v == u64::from(version) => Ok(()),
        (None, _) => Err(MotionError::invalid(format!(
            "not a vbhas document: no \"vbhas\" field (expected {kind} v{version})"
        ))),
        (Some(k), None) => Err(MotionError::invalid(format!(
            "expected {kind} v{version}, found {k} with no \"version\" field"
        ))),
        (Some(k), Some(v)) if k == kind => Err(MotionError::invalid(format!(
            "expected {kind} v{version}, found {k} v{v}: unsupported version"
        ))),
        (Some(k), Some(v)) => Err(MotionError::invalid(format!(
            "expected {kind} v{version}, found {k} v{v}"
        ))),
    }
}

/// Parses a document of `kind`, `version`: the header is checked first
/// ([`check_document_header`]), then the body is read into `T` (which
/// ignores the two header fields).
pub fn read_document<T: DeserializeOwned>(text: &[u8], kind: &str, version: u32) -> Result<T> {
    check_document_header(text, kind, version)?;
    serde_json::from_slice(text).map_err(json_error)
}

/// `body` as a pretty-printed document of `kind`, `version`, header first.
pub fn write_document<T: Serialize>(body: &T, kind: &str, version: u32) -> Result<String> {
    let tagged = Tagged {
        vbhas: kind,
        version,
        body,
    };
    let mut s = serde_json::to_string_pretty(&tagged)
        .map_err(|e| MotionError::invalid(format!("cannot write {kind} document: {e}")))?;
    s.push('\n');
    Ok(s)
}

/// serde_json's error with its place as a [`MotionError::Syntax`] (data
/// errors, such as a missing field, also carry the place they were found).
fn json_error(e: serde_json::Error) -> MotionError {
    if e.line() == 0 {
        return MotionError::invalid(e.to_string());
    }
    // serde_json appends " at line L column C"; the variant prints its own.
    let full = e.to_string();
    let message = match full.rfind(" at line ") {
        Some(i) => full[..i].to_string(),
        None => full,
    };
    MotionError::Syntax {
        line: e.line(),
        column: e.column(),
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Toy {
        a: i32,
    }

    #[test]
    fn header_comes_first_and_round_trips() {
        let s = write_document(&Toy { a: 3 }, "toy", 1).unwrap();
        assert!(
            s.starts_with("{\n  \"vbhas\": \"toy\",\n  \"version\": 1,"),
            "{s}"
        );
        assert_eq!(
            read_document::<Toy>(s.as_bytes(), "toy", 1).unwrap(),
            Toy { a: 3 }
        );
    }

    #[test]
    fn refuses_other_kinds_versions_and_non_documents() {
        let cases = [
            (
                r#"{"vbhas": "track2d", "version": 1, "a": 1}"#,
                "expected toy v1, found track2d v1",
            ),
            (
                r#"{"vbhas": "toy", "version": 2, "a": 1}"#,
                "unsupported version",
            ),
            (r#"{"vbhas": "toy", "a": 1}"#, "no \"version\" field"),
            (r#"{"a": 1}"#, "not a vbhas document"),
            ("[1, 2]", "line 1, column"),
            ("{\"vbhas\": ", "line 1, column"),
        ];
        for (text, want) in cases {
            let e = read_document::<Toy>(text.as_bytes(), "toy", 1)
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
