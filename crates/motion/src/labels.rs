//! The `labels` and `corrections` documents (DESIGN §4; spec 02 §3.1,
//! §7.3): joint pixels a user gives a tracker. `labels` holds the joints of
//! one frame, where a track starts; `corrections` holds single joints on any
//! frames, where a tracker is re-anchored.
//!
//! ```json
//! {"vbhas": "labels", "version": 1, "image_size": [640, 480], "frame": 0,
//!  "joints": {"Head": [320.0, 80.5], "Neck": [321.0, 130.0]},
//!  "depth_hint": {"L_Elbow": "near"}}
//! {"vbhas": "corrections", "version": 1,
//!  "corrections": [{"frame": 42, "joint": "L_Wrist", "x": 210.5, "y": 300.0}]}
//! ```
//!
//! Pixels follow DESIGN §2: origin at the centre of the top-left pixel,
//! x right, y down.

use crate::document::{read_document, write_document};
use crate::{MotionError, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The kind of a [`Labels`] document.
pub const LABELS_KIND: &str = "labels";
/// The one version of [`Labels`] this crate reads and writes.
pub const LABELS_VERSION: u32 = 1;
/// The kind of a [`Corrections`] document.
pub const CORRECTIONS_KIND: &str = "corrections";
/// The one version of [`Corrections`] this crate reads and writes.
pub const CORRECTIONS_VERSION: u32 = 1;

/// Which of the two depths a joint takes relative to its parent (spec 02
/// §3.10: the two roots of the ray–sphere intersection).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DepthHint {
    /// Nearer the camera than the parent joint.
    Near,
    /// Farther from the camera than the parent joint.
    Far,
}

/// Joint pixels on one frame: the body of a `labels` document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "LabelsIn")]
pub struct Labels {
    /// Image `[width, height]` in pixels of the labelled frame.
    pub image_size: [u32; 2],
    /// The 0-based frame the pixels are on.
    pub frame: usize,
    /// Pixel `[x, y]` of each labelled joint, by name.
    pub joints: BTreeMap<String, [f64; 2]>,
    /// Optional depth hints, by joint name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub depth_hint: BTreeMap<String, DepthHint>,
}

/// [`Labels`] plus the header (checked already by [`Labels::from_json`]),
/// so that `deny_unknown_fields` catches a misspelt field.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LabelsIn {
    #[serde(default, rename = "vbhas")]
    _kind: Option<serde::de::IgnoredAny>,
    #[serde(default, rename = "version")]
    _version: Option<serde::de::IgnoredAny>,
    image_size: [u32; 2],
    frame: usize,
    joints: BTreeMap<String, [f64; 2]>,
    #[serde(default)]
    depth_hint: BTreeMap<String, DepthHint>,
}

impl From<LabelsIn> for Labels {
    fn from(l: LabelsIn) -> Self {
        Labels {
            image_size: l.image_size,
            frame: l.frame,
            joints: l.joints,
            depth_hint: l.depth_hint,
        }
    }
}

/// Whether pixel `p` lies on an image of `size` (pixel centres at integer
/// coordinates, so the image spans `[-0.5, w − 0.5] × [-0.5, h − 0.5]`).
pub fn pixel_in_image(p: [f64; 2], size: [u32; 2]) -> bool {
    p[0] >= -0.5 && p[1] >= -0.5 && p[0] <= size[0] as f64 - 0.5 && p[1] <= size[1] as f64 - 0.5
}

impl Labels {
    /// Checks what every reader may rely on:
    /// 1. the image size is positive;
    /// 2. joint names are non-empty and every pixel is finite and on the
    ///    image (errors name the joints that are not);
    /// 3. every depth hint names a labelled joint.
    pub fn validate(&self) -> Result<()> {
        let [w, h] = self.image_size;
        if w == 0 || h == 0 {
            return Err(MotionError::invalid(format!(
                "image_size must be positive, found {w}x{h}"
            )));
        }
        if self.joints.keys().any(|n| n.is_empty()) {
            return Err(MotionError::invalid("a joint name is empty"));
        }
        let outside: Vec<String> = self
            .joints
            .iter()
            .filter(|(_, p)| !(p[0].is_finite() && p[1].is_finite() && pixel_in_image(**p, [w, h])))
            .map(|(n, p)| format!("{n} at ({}, {})", p[0], p[1]))
            .collect();
        if !outside.is_empty() {
            return Err(MotionError::Frame {
                frame: self.frame,
                message: format!("labels outside the {w}x{h} image: {}", outside.join(", ")),
            });
        }
        if let Some(n) = self
            .depth_hint
            .keys()
            .find(|n| !self.joints.contains_key(*n))
        {
            return Err(MotionError::invalid(format!(
                "depth_hint names '{n}', which has no label"
            )));
        }
        Ok(())
    }

    /// The document as JSON text, `{"vbhas": "labels", "version": 1, …}`.
    pub fn to_json(&self) -> Result<String> {
        self.validate()?;
        write_document(self, LABELS_KIND, LABELS_VERSION)
    }

    /// Reads a `labels` document, refusing another kind or version before
    /// looking at the body, then checking [`Labels::validate`].
    pub fn from_json(text: &[u8]) -> Result<Labels> {
        let l: Labels = read_document(text, LABELS_KIND, LABELS_VERSION)?;
        l.validate()?;
        Ok(l)
    }
}

/// One corrected joint pixel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Correction {
    /// The 0-based frame.
    pub frame: usize,
    /// The joint's name.
    pub joint: String,
    /// Pixel x.
    pub x: f64,
    /// Pixel y.
    pub y: f64,
}

/// User corrections of single joints on any frames: the body of a
/// `corrections` document (spec 02 §3.1, §7.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "CorrectionsIn")]
pub struct Corrections {
    /// The corrections, in any order.
    pub corrections: Vec<Correction>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CorrectionsIn {
    #[serde(default, rename = "vbhas")]
    _kind: Option<serde::de::IgnoredAny>,
    #[serde(default, rename = "version")]
    _version: Option<serde::de::IgnoredAny>,
    corrections: Vec<Correction>,
}

impl From<CorrectionsIn> for Corrections {
    fn from(c: CorrectionsIn) -> Self {
        Corrections {
            corrections: c.corrections,
        }
    }
}

impl Corrections {
    /// Checks that joint names are non-empty, pixels finite, and no joint
    /// is corrected twice on one frame.
    pub fn validate(&self) -> Result<()> {
        let mut seen = std::collections::HashSet::new();
        for (i, c) in self.corrections.iter().enumerate() {
            let bad = |message: String| MotionError::Frame {
                frame: c.frame,
                message: format!("correction {i}: {message}"),
            };
            if c.joint.is_empty() {
                return Err(bad("the joint name is empty".into()));
            }
            if !(c.x.is_finite() && c.y.is_finite()) {
                return Err(bad(format!("pixel of '{}' is not finite", c.joint)));
            }
            if !seen.insert((c.frame, c.joint.as_str())) {
                return Err(bad(format!(
                    "'{}' is corrected twice on this frame",
                    c.joint
                )));
            }
        }
        Ok(())
    }

    /// The document as JSON text, `{"vbhas": "corrections", "version": 1, …}`.
    pub fn to_json(&self) -> Result<String> {
        self.validate()?;
        write_document(self, CORRECTIONS_KIND, CORRECTIONS_VERSION)
    }

    /// Reads a `corrections` document (header first, then
    /// [`Corrections::validate`]).
    pub fn from_json(text: &[u8]) -> Result<Corrections> {
        let c: Corrections = read_document(text, CORRECTIONS_KIND, CORRECTIONS_VERSION)?;
        c.validate()?;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Labels {
        Labels {
            image_size: [640, 480],
            frame: 3,
            joints: [
                ("Head".to_string(), [320.25, 80.0]),
                ("Neck".into(), [0.1 + 0.2, 479.5]),
            ]
            .into_iter()
            .collect(),
            depth_hint: [("Neck".to_string(), DepthHint::Far)].into_iter().collect(),
        }
    }

    #[test]
    fn labels_round_trip_exactly() -> Result<()> {
        let l = sample();
        let json = l.to_json()?;
        assert!(json.starts_with("{\n  \"vbhas\": \"labels\",\n  \"version\": 1,"));
        assert!(json.contains("\"far\""));
        assert_eq!(Labels::from_json(json.as_bytes())?, l);
        let mut bare = l.clone();
        bare.depth_hint.clear();
        let json = bare.to_json()?;
        assert!(!json.contains("depth_hint"));
        assert_eq!(Labels::from_json(json.as_bytes())?, bare);
        Ok(())
    }

    #[test]
    fn labels_refuse_bad_documents() {
        let mut l = sample();
        l.joints.insert("L_Wrist".into(), [640.0, 10.0]);
        l.joints.insert("R_Wrist".into(), [5.0, -3.0]);
        let e = l.to_json().unwrap_err().to_string();
        assert!(
            e.contains("frame 3") && e.contains("L_Wrist at (640, 10)") && e.contains("R_Wrist"),
            "{e}"
        );
        let mut l = sample();
        l.depth_hint.insert("L_Knee".into(), DepthHint::Near);
        assert!(l.to_json().unwrap_err().to_string().contains("'L_Knee'"));
        let mut l = sample();
        l.image_size = [0, 480];
        assert!(l.to_json().unwrap_err().to_string().contains("positive"));

        let good = sample().to_json().unwrap();
        for (from, to, want) in [
            ("\"joints\"", "\"joint\"", "unknown field"),
            ("\"far\"", "\"behind\"", "unknown variant"),
            ("\"version\": 1", "\"version\": 2", "unsupported version"),
            (
                "\"labels\"",
                "\"track2d\"",
                "expected labels v1, found track2d",
            ),
        ] {
            let e = Labels::from_json(good.replace(from, to).as_bytes())
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{from}->{to}: {e}");
        }
    }

    #[test]
    fn corrections_round_trip_and_refuse_duplicates() -> Result<()> {
        let c = Corrections {
            corrections: vec![
                Correction {
                    frame: 42,
                    joint: "L_Wrist".into(),
                    x: 210.5,
                    y: 1.0 / 3.0,
                },
                Correction {
                    frame: 7,
                    joint: "Head".into(),
                    x: 0.0,
                    y: 0.0,
                },
            ],
        };
        let json = c.to_json()?;
        assert!(json.starts_with("{\n  \"vbhas\": \"corrections\","));
        assert_eq!(Corrections::from_json(json.as_bytes())?, c);
        let mut twice = c.clone();
        twice.corrections.push(c.corrections[0].clone());
        let e = twice.to_json().unwrap_err().to_string();
        assert!(e.contains("frame 42") && e.contains("twice"), "{e}");
        let e = Corrections::from_json(json.replace("\"x\"", "\"u\"").as_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field"), "{e}");
        Ok(())
    }
}
