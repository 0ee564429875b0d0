//! The `track2d` document (DESIGN §4): image positions of named joints,
//! frame by frame and camera by camera, with a reliability and a state each.
//! The tracker writes it, the renderer writes it as ground truth, and
//! reconstruction and the evaluator read it.
//!
//! ```json
//! {"vbhas": "track2d", "version": 1, "fps": 30.0, "first_frame": 0,
//!  "joints": ["Root", "Chest", "Head"],
//!  "cameras": [{"name": "cam0", "image_size": [640, 480],
//!    "frames": [{"px": [[320.5, 240.0], [321.0, 200.2], null],
//!                "reliability": [1.0, 0.8, 0.0],
//!                "state": ["ok", "occluded", "lost"]}]}]}
//! ```
//!
//! Pixels follow DESIGN §2: origin at the centre of the top-left pixel,
//! x right, y down. `null` (state `lost`) marks a joint with no position.

use crate::document::{read_document, write_document};
use crate::{MotionError, Result};
use serde::{Deserialize, Serialize};

/// The document kind in the `vbhas` field.
pub const TRACK2D_KIND: &str = "track2d";
/// The one version this crate reads and writes.
pub const TRACK2D_VERSION: u32 = 1;

/// What is known of one joint in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JointState {
    /// Seen and located.
    Ok,
    /// Located, but hidden behind the body or something else (a renderer's
    /// depth test, or a tracker's occlusion reasoning).
    Occluded,
    /// Filled in between reliable frames, not observed.
    Interpolated,
    /// No position.
    Lost,
}

/// Joint pixels over time for several cameras: the body of a `track2d`
/// document (the header is added and checked by [`Track2d::to_json`] and
/// [`Track2d::from_json`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "Track2dIn")]
pub struct Track2d {
    /// Frames per second.
    pub fps: f64,
    /// The source frame index of `frames[0]` (for a track of a range).
    #[serde(default)]
    pub first_frame: usize,
    /// Joint names, in the order of every per-joint array.
    pub joints: Vec<String>,
    /// One track per camera, all with the same number of frames.
    pub cameras: Vec<CameraTrack>,
}

/// What [`Track2d`] reads: its fields plus the header, which
/// [`Track2d::from_json`] has checked already, so that
/// `deny_unknown_fields` still catches a misspelt field.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Track2dIn {
    #[serde(default, rename = "vbhas")]
    _kind: Option<serde::de::IgnoredAny>,
    #[serde(default, rename = "version")]
    _version: Option<serde::de::IgnoredAny>,
    fps: f64,
    #[serde(default)]
    first_frame: usize,
    joints: Vec<String>,
    cameras: Vec<CameraTrack>,
}

impl From<Track2dIn> for Track2d {
    fn from(t: Track2dIn) -> Self {
        Track2d {
            fps: t.fps,
            first_frame: t.first_frame,
            joints: t.joints,
            cameras: t.cameras,
        }
    }
}

/// The track of one camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraTrack {
    /// The camera's name (as in a `rig`; `cam0` for a lone camera).
    pub name: String,
    /// Image `[width, height]` in pixels, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_size: Option<[u32; 2]>,
    /// One entry per frame.
    pub frames: Vec<Track2dFrame>,
}

/// One frame of one camera: per joint a pixel, a reliability and a state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Track2dFrame {
    /// Pixel `[x, y]` of each joint, `None` where it is lost.
    pub px: Vec<Option<[f64; 2]>>,
    /// Reliability of each position, in `[0, 1]`.
    pub reliability: Vec<f64>,
    /// State of each joint.
    pub state: Vec<JointState>,
}

impl Track2dFrame {
    /// A frame of `n` lost joints.
    pub fn lost(n: usize) -> Self {
        Track2dFrame {
            px: vec![None; n],
            reliability: vec![0.0; n],
            state: vec![JointState::Lost; n],
        }
    }
}

impl Track2d {
    /// Checks what every reader may rely on:
    /// 1. `fps` is finite and positive; joint names are unique and non-empty;
    /// 2. there is at least one camera, names unique and non-empty, all with
    ///    the same number of frames;
    /// 3. every frame has one pixel, reliability and state per joint;
    /// 4. pixels are finite, reliabilities lie in `[0, 1]`, and a pixel is
    ///    `null` exactly where the state is `lost`.
    pub fn validate(&self) -> Result<()> {
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(MotionError::invalid(format!(
                "fps must be positive and finite, found {}",
                self.fps
            )));
        }
        let mut names = std::collections::HashSet::new();
        for name in &self.joints {
            if name.is_empty() || !names.insert(name.as_str()) {
                return Err(MotionError::invalid(format!(
                    "joint name '{name}' is empty or used twice"
                )));
            }
        }
        let Some(first) = self.cameras.first() else {
            return Err(MotionError::invalid("track2d has no cameras"));
        };
        let n = self.joints.len();
        for (c, cam) in self.cameras.iter().enumerate() {
            if cam.name.is_empty() || self.cameras[..c].iter().any(|o| o.name == cam.name) {
                return Err(MotionError::invalid(format!(
                    "camera name '{}' is empty or used twice",
                    cam.name
                )));
            }
            if cam.frames.len() != first.frames.len() {
                return Err(MotionError::invalid(format!(
                    "camera '{}' has {} frames, camera '{}' {}",
                    cam.name,
                    cam.frames.len(),
                    first.name,
                    first.frames.len()
                )));
            }
            for (k, f) in cam.frames.iter().enumerate() {
                let bad = |message: String| MotionError::Frame {
                    frame: self.first_frame + k,
                    message: format!("camera '{}': {message}", cam.name),
                };
                if f.px.len() != n || f.reliability.len() != n || f.state.len() != n {
                    return Err(bad(format!(
                        "expected {n} pixels, reliabilities and states, found {}, {} and {}",
                        f.px.len(),
                        f.reliability.len(),
                        f.state.len()
                    )));
                }
                for j in 0..n {
                    let joint = &self.joints[j];
                    if f.px[j].is_some_and(|p| !(p[0].is_finite() && p[1].is_finite())) {
                        return Err(bad(format!("pixel of '{joint}' is not finite")));
                    }
                    if !(0.0..=1.0).contains(&f.reliability[j]) {
                        return Err(bad(format!(
                            "reliability of '{joint}' is {}, expected a value in [0, 1]",
                            f.reliability[j]
                        )));
                    }
                    if f.px[j].is_none() != (f.state[j] == JointState::Lost) {
                        return Err(bad(format!(
                            "'{joint}' must have a pixel unless its state is lost, and none if it is"
                        )));
                    }
                }
            }
        }
        Ok(())
    }

    /// Number of frames (of every camera).
    pub fn frame_count(&self) -> usize {
        self.cameras.first().map_or(0, |c| c.frames.len())
    }

    /// The index of joint `name`, if present.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j == name)
    }

    /// The track of camera `name`, if present.
    pub fn camera(&self, name: &str) -> Option<&CameraTrack> {
        self.cameras.iter().find(|c| c.name == name)
    }

    /// The document as JSON text, `{"vbhas": "track2d", "version": 1, …}`.
    pub fn to_json(&self) -> Result<String> {
        self.validate()?;
        write_document(self, TRACK2D_KIND, TRACK2D_VERSION)
    }

    /// Reads a `track2d` document, refusing another kind or version before
    /// looking at the body, then checking [`Track2d::validate`].
    pub fn from_json(text: &[u8]) -> Result<Track2d> {
        let t: Track2d = read_document(text, TRACK2D_KIND, TRACK2D_VERSION)?;
        t.validate()?;
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Track2d {
        Track2d {
            fps: 30.0,
            first_frame: 5,
            joints: vec!["Root".into(), "Head".into()],
            cameras: vec![CameraTrack {
                name: "cam0".into(),
                image_size: Some([640, 480]),
                frames: vec![
                    Track2dFrame {
                        px: vec![Some([320.25, 240.0]), Some([0.1 + 0.2, -3.5])],
                        reliability: vec![1.0, 0.5],
                        state: vec![JointState::Ok, JointState::Occluded],
                    },
                    Track2dFrame::lost(2),
                ],
            }],
        }
    }

    #[test]
    fn round_trips_exactly() -> Result<()> {
        let t = sample();
        let json = t.to_json()?;
        assert!(json.starts_with("{\n  \"vbhas\": \"track2d\",\n  \"version\": 1,"));
        assert!(json.contains("\"occluded\""));
        assert_eq!(Track2d::from_json(json.as_bytes())?, t);
        Ok(())
    }

    #[test]
    fn refuses_inconsistent_documents() {
        let mut t = sample();
        t.cameras[0].frames[1].state[0] = JointState::Ok;
        let e = t.to_json().unwrap_err().to_string();
        assert!(e.contains("frame 6") && e.contains("'Root'"), "{e}");

        let mut t = sample();
        t.cameras[0].frames[0].reliability[1] = 1.5;
        assert!(t.to_json().unwrap_err().to_string().contains("[0, 1]"));

        let mut t = sample();
        t.cameras[0].frames[0].px.pop();
        assert!(t.to_json().unwrap_err().to_string().contains("expected 2"));

        let mut t = sample();
        t.cameras.push(t.cameras[0].clone());
        assert!(t.to_json().unwrap_err().to_string().contains("used twice"));

        let json = sample()
            .to_json()
            .unwrap()
            .replace("\"state\"", "\"status\"");
        assert!(Track2d::from_json(json.as_bytes()).is_err());
        let json = sample().to_json().unwrap().replace("\"ok\"", "\"fine\"");
        assert!(Track2d::from_json(json.as_bytes()).is_err());
    }
}
