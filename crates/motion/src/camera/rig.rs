//! The `rig` document (DESIGN §4; `docs/formats.md`): several named cameras
//! sharing one world frame, such as the two-camera capture of book ch 4.

use super::{Camera, CameraDocument};
use crate::{MotionError, Result};
use serde::{Deserialize, Serialize};

/// The document kind.
pub const RIG_KIND: &str = "rig";
/// The document version.
pub const RIG_VERSION: u32 = 1;

/// One camera of a rig: a name unique in the rig and its `camera` body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NamedCamera {
    /// Name, unique within the rig (used for output folders and `track2d`
    /// camera fields).
    pub name: String,
    /// The camera, world→camera, translation in metres.
    pub camera: CameraDocument,
}

/// The serde body of a `rig` document: cameras in one world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "RigDocumentIn")]
pub struct RigDocument {
    /// The cameras, in the rig's order.
    pub cameras: Vec<NamedCamera>,
}

/// [`RigDocument`]'s fields plus the header, which [`RigDocument::from_json`]
/// has checked already, so that `deny_unknown_fields` still catches a
/// misspelt field.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RigDocumentIn {
    #[serde(default, rename = "vbhas")]
    _kind: Option<serde::de::IgnoredAny>,
    #[serde(default, rename = "version")]
    _version: Option<serde::de::IgnoredAny>,
    cameras: Vec<NamedCamera>,
}

impl From<RigDocumentIn> for RigDocument {
    fn from(d: RigDocumentIn) -> Self {
        RigDocument { cameras: d.cameras }
    }
}

impl RigDocument {
    /// The checked cameras with their names, in the rig's order.
    ///
    /// # Errors
    /// [`MotionError::Invalid`] for an empty rig, an empty or repeated name,
    /// or a camera that [`CameraDocument::camera`] refuses (named in the
    /// message).
    pub fn cameras(&self) -> Result<Vec<(&str, Camera)>> {
        if self.cameras.is_empty() {
            return Err(MotionError::invalid("rig: has no cameras"));
        }
        let mut out = Vec::with_capacity(self.cameras.len());
        for (i, named) in self.cameras.iter().enumerate() {
            if named.name.is_empty() {
                return Err(MotionError::invalid(format!("rig: camera {i} has no name")));
            }
            if self.cameras[..i].iter().any(|c| c.name == named.name) {
                return Err(MotionError::invalid(format!(
                    "rig: camera name {:?} is used twice",
                    named.name
                )));
            }
            let camera = named
                .camera
                .camera()
                .map_err(|e| MotionError::invalid(format!("rig: camera {:?}: {e}", named.name)))?;
            out.push((named.name.as_str(), camera));
        }
        Ok(out)
    }

    /// The document as JSON, header first.
    pub fn to_json(&self) -> Result<String> {
        crate::write_document(self, RIG_KIND, RIG_VERSION)
    }

    /// Parses and checks a `rig` document.
    ///
    /// # Errors
    /// The header and syntax errors of [`crate::read_document`], and those
    /// of [`RigDocument::cameras`].
    pub fn from_json(text: &[u8]) -> Result<RigDocument> {
        let doc: RigDocument = crate::read_document(text, RIG_KIND, RIG_VERSION)?;
        doc.cameras()?;
        Ok(doc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Distortion, Intrinsics, Pose};
    use nalgebra::Vector3;

    fn camera(x: f64) -> CameraDocument {
        CameraDocument::from_camera(
            &Camera {
                intrinsics: Intrinsics {
                    fx: 700.0,
                    fy: 700.0,
                    cx: 320.0,
                    cy: 240.0,
                    skew: 0.0,
                },
                distortion: Distortion::NONE,
                pose: Pose {
                    rvec: Vector3::new(0.0, 0.1, 0.0),
                    t: Vector3::new(x, 0.0, 4.0),
                },
            },
            Some([640, 480]),
        )
    }

    #[test]
    fn rig_round_trips() {
        let rig = RigDocument {
            cameras: vec![
                NamedCamera {
                    name: "left".into(),
                    camera: camera(0.0),
                },
                NamedCamera {
                    name: "right".into(),
                    camera: camera(-0.1),
                },
            ],
        };
        let json = rig.to_json().unwrap();
        assert!(json.starts_with("{\n  \"vbhas\": \"rig\",\n  \"version\": 1,"));
        let back = RigDocument::from_json(json.as_bytes()).unwrap();
        assert_eq!(back, rig);
        let cams = back.cameras().unwrap();
        assert_eq!(cams[1].0, "right");
        assert_eq!(cams[1].1.pose.t, Vector3::new(-0.1, 0.0, 4.0));
    }

    #[test]
    fn rig_refuses_bad_content() {
        let twice = RigDocument {
            cameras: vec![
                NamedCamera {
                    name: "a".into(),
                    camera: camera(0.0),
                },
                NamedCamera {
                    name: "a".into(),
                    camera: camera(1.0),
                },
            ],
        };
        let e = RigDocument::from_json(twice.to_json().unwrap().as_bytes()).unwrap_err();
        assert!(e.to_string().contains("used twice"), "{e}");
        let empty = RigDocument { cameras: vec![] };
        let e = RigDocument::from_json(empty.to_json().unwrap().as_bytes()).unwrap_err();
        assert!(e.to_string().contains("no cameras"), "{e}");
        let mut bad = twice.clone();
        bad.cameras[1].name = "b".into();
        bad.cameras[1].camera.r[0][0] = 3.0;
        let e = RigDocument::from_json(bad.to_json().unwrap().as_bytes()).unwrap_err();
        assert!(e.to_string().contains("camera \"b\""), "{e}");
        let typo = bad
            .to_json()
            .unwrap()
            .replace("\"cameras\"", "\"camera_list\"");
        assert!(RigDocument::from_json(typo.as_bytes()).is_err());
    }
}
