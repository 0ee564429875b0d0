//! The `planar_views` document: point correspondences of a planar target
//! (Zhang's text files as JSON; `docs/formats.md`).

use crate::Result;
use serde::{Deserialize, Serialize};

/// The `planar_views` document kind: point correspondences of a planar
/// target, the JSON form of Zhang's text files.
pub const PLANAR_VIEWS_KIND: &str = "planar_views";
/// The `planar_views` version.
pub const PLANAR_VIEWS_VERSION: u32 = 1;

/// The serde body of a `planar_views` document: the target's points
/// `(X, Y)` on Z = 0 (any one unit), and per view the same points in the
/// image, pixels, in the same order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "PlanarViewsIn")]
pub struct PlanarViews {
    /// Target points `(X, Y)`.
    pub model: Vec<[f64; 2]>,
    /// Image points `(u, v)` per view.
    pub views: Vec<Vec<[f64; 2]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanarViewsIn {
    #[serde(default, rename = "vbhas")]
    _kind: Option<serde::de::IgnoredAny>,
    #[serde(default, rename = "version")]
    _version: Option<serde::de::IgnoredAny>,
    model: Vec<[f64; 2]>,
    views: Vec<Vec<[f64; 2]>>,
}

impl From<PlanarViewsIn> for PlanarViews {
    fn from(d: PlanarViewsIn) -> Self {
        PlanarViews {
            model: d.model,
            views: d.views,
        }
    }
}

impl PlanarViews {
    /// The document as JSON, header first.
    pub fn to_json(&self) -> Result<String> {
        Ok(vbhas_motion::write_document(
            self,
            PLANAR_VIEWS_KIND,
            PLANAR_VIEWS_VERSION,
        )?)
    }

    /// Parses a `planar_views` document (the point counts are checked by
    /// [`crate::calibrate_plane`]).
    pub fn from_json(text: &[u8]) -> Result<PlanarViews> {
        Ok(vbhas_motion::read_document(
            text,
            PLANAR_VIEWS_KIND,
            PLANAR_VIEWS_VERSION,
        )?)
    }
}

#[cfg(test)]
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planar_views_round_trip() {
        let doc = PlanarViews {
            model: vec![[0.0, 0.0], [1.0, 0.5]],
            views: vec![vec![[10.0, 20.0], [30.5, 40.25]]],
        };
        let json = doc.to_json().unwrap();
        assert!(json.starts_with("{\n  \"vbhas\": \"planar_views\","));
        assert_eq!(PlanarViews::from_json(json.as_bytes()).unwrap(), doc);
        let bad = json.replace("\"model\"", "\"modle\"");
        assert!(PlanarViews::from_json(bad.as_bytes()).is_err());
    }
}
