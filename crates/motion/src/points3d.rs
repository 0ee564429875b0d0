//! The `points3d` document (DESIGN §4): world positions of named joints,
//! frame by frame, with a confidence each. Reconstruction writes it; the
//! evaluator and the BVH fit read it; `vbhas fk` makes one from a motion.
//!
//! ```json
//! {"vbhas": "points3d", "version": 1, "fps": 120.0,
//!  "joints": ["Hips", "Spine", "Head"], "parents": [null, 0, 1],
//!  "frames": [{"positions": [[0, 1, 0], [0, 1.2, 0], null],
//!              "confidence": [1.0, 0.9, 0.0]}]}
//! ```
//!
//! Positions are metres, world frame (right-handed, Y up); `null` marks a
//! joint not seen in that frame.

use crate::document::{read_document, write_document};
use crate::fk::fk_all;
use crate::number::push_f64;
use crate::vbhas16::find_vbhas16;
use crate::{Motion, MotionError, Result, Unit, VBHAS16_JOINTS};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The document kind in the `vbhas` field.
pub const POINTS3D_KIND: &str = "points3d";
/// The one version this crate reads and writes.
pub const POINTS3D_VERSION: u32 = 1;

/// World positions of named joints over time: the body of a `points3d`
/// document (the header is added and checked by [`Points3d::to_json`] and
/// [`Points3d::from_json`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "Points3dIn")]
pub struct Points3d {
    /// Frames per second.
    pub fps: f64,
    /// Joint names, parents before children.
    pub joints: Vec<String>,
    /// Index of each joint's parent in `joints`; `None` for a root.
    pub parents: Vec<Option<usize>>,
    /// One entry per frame.
    pub frames: Vec<Points3dFrame>,
}

/// What [`Points3d`] reads: its fields plus the header, which
/// [`Points3d::from_json`] has checked already, so that
/// `deny_unknown_fields` still catches a misspelt field.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Points3dIn {
    #[serde(default, rename = "vbhas")]
    _kind: Option<serde::de::IgnoredAny>,
    #[serde(default, rename = "version")]
    _version: Option<serde::de::IgnoredAny>,
    fps: f64,
    joints: Vec<String>,
    parents: Vec<Option<usize>>,
    frames: Vec<Points3dFrame>,
}

impl From<Points3dIn> for Points3d {
    fn from(p: Points3dIn) -> Self {
        Points3d {
            fps: p.fps,
            joints: p.joints,
            parents: p.parents,
            frames: p.frames,
        }
    }
}

/// One frame of a [`Points3d`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Points3dFrame {
    /// World position of each joint (metres), `None` where it is unknown.
    pub positions: Vec<Option<DVec3>>,
    /// Confidence of each position, in `[0, 1]`.
    pub confidence: Vec<f64>,
}

impl Points3d {
    /// An empty document for these joints.
    pub fn new(fps: f64, joints: Vec<String>, parents: Vec<Option<usize>>) -> Self {
        Points3d {
            fps,
            joints,
            parents,
            frames: Vec::new(),
        }
    }

    /// The world positions of every joint and end site of `motion` in every
    /// frame ([`fk_all`]), all with confidence 1.
    pub fn from_motion(motion: &Motion) -> Points3d {
        let sk = &motion.skeleton;
        let n = sk.joints.len();
        let mut out = Points3d::new(
            motion.fps(),
            sk.joints.iter().map(|j| j.name.clone()).collect(),
            sk.joints.iter().map(|j| j.parent).collect(),
        );
        if n > 0 {
            out.frames = fk_all(motion)
                .chunks_exact(n)
                .map(|row| Points3dFrame {
                    positions: row.iter().map(|w| Some(w.position)).collect(),
                    confidence: vec![1.0; n],
                })
                .collect();
        }
        out
    }

    /// Checks what every reader may rely on:
    /// 1. `fps` is finite and positive;
    /// 2. `joints` and `parents` have one entry per joint, names are unique
    ///    and non-empty;
    /// 3. each parent is an earlier joint;
    /// 4. every frame has one position and one confidence per joint;
    /// 5. positions are finite, confidences lie in `[0, 1]`.
    pub fn validate(&self) -> Result<()> {
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(MotionError::invalid(format!(
                "fps must be positive and finite, found {}",
                self.fps
            )));
        }
        let n = self.joints.len();
        if self.parents.len() != n {
            return Err(MotionError::invalid(format!(
                "{n} joints but {} parents",
                self.parents.len()
            )));
        }
        let mut names = std::collections::HashSet::new();
        for (i, (name, parent)) in self.joints.iter().zip(&self.parents).enumerate() {
            if name.is_empty() || !names.insert(name.as_str()) {
                return Err(MotionError::invalid(format!(
                    "joint name '{name}' is empty or used twice"
                )));
            }
            if parent.is_some_and(|p| p >= i) {
                return Err(MotionError::invalid(format!(
                    "joint '{name}' has parent {}, which is not an earlier joint",
                    parent.unwrap_or_default()
                )));
            }
        }
        for (k, f) in self.frames.iter().enumerate() {
            let bad = |message: String| MotionError::Frame { frame: k, message };
            if f.positions.len() != n || f.confidence.len() != n {
                return Err(bad(format!(
                    "expected {n} positions and confidences, found {} and {}",
                    f.positions.len(),
                    f.confidence.len()
                )));
            }
            if let Some(j) = f
                .positions
                .iter()
                .position(|p| p.is_some_and(|p| !p.is_finite()))
            {
                return Err(bad(format!(
                    "position of '{}' is not finite",
                    self.joints[j]
                )));
            }
            if let Some(j) = f.confidence.iter().position(|c| !(0.0..=1.0).contains(c)) {
                return Err(bad(format!(
                    "confidence of '{}' is {}, expected a value in [0, 1]",
                    self.joints[j], f.confidence[j]
                )));
            }
        }
        Ok(())
    }

    /// The document as JSON text, `{"vbhas": "points3d", "version": 1, …}`.
    pub fn to_json(&self) -> Result<String> {
        self.validate()?;
        write_document(self, POINTS3D_KIND, POINTS3D_VERSION)
    }

    /// Reads a `points3d` document, refusing another kind or version before
    /// looking at the body, then checking [`Points3d::validate`].
    pub fn from_json(text: &[u8]) -> Result<Points3d> {
        let p: Points3d = read_document(text, POINTS3D_KIND, POINTS3D_VERSION)?;
        p.validate()?;
        Ok(p)
    }

    /// The positions as CSV in `unit`: a header
    /// `time,Hips.x,Hips.y,Hips.z,…` then one row per frame, time in seconds
    /// from frame 0, numbers in the shortest form that reads back exactly,
    /// and empty cells where a position is `None`.
    pub fn to_csv(&self, unit: Unit) -> String {
        let scale = unit.metres();
        let mut o: Vec<u8> = Vec::with_capacity(64 + self.frames.len() * self.joints.len() * 30);
        o.extend_from_slice(b"time");
        for name in &self.joints {
            for axis in ["x", "y", "z"] {
                o.extend_from_slice(format!(",{name}.{axis}").as_bytes());
            }
        }
        o.push(b'\n');
        for (k, f) in self.frames.iter().enumerate() {
            push_f64(&mut o, k as f64 / self.fps);
            for p in &f.positions {
                for c in 0..3 {
                    o.push(b',');
                    if let Some(p) = p {
                        push_f64(&mut o, p[c] / scale);
                    }
                }
            }
            o.push(b'\n');
        }
        String::from_utf8(o).unwrap_or_default()
    }

    /// The position of joint `j` at frame `k`, when known.
    pub fn position(&self, k: usize, j: usize) -> Option<DVec3> {
        self.frames.get(k)?.positions.get(j).copied().flatten()
    }

    /// The positions of the 16 vbhas16 joints in every frame, in
    /// [`VBHAS16_JOINTS`] order, picked by name (other joints, such as end
    /// sites, are ignored): the input of [`crate::fit_vbhas16`].
    ///
    /// # Errors
    /// A vbhas16 joint the document does not have (all such joints named), or
    /// a frame where one of them is unknown (`null`) or not finite.
    pub fn vbhas16_positions(&self) -> Result<Vec<[DVec3; 16]>> {
        let index =
            find_vbhas16(|name| self.joints.iter().position(|j| j == name)).map_err(|missing| {
                MotionError::invalid(format!(
                    "points3d has no vbhas16 joint {} (it names {})",
                    missing.join(", "),
                    self.joints.join(", ")
                ))
            })?;
        self.frames
            .iter()
            .enumerate()
            .map(|(k, f)| {
                let mut out = [DVec3::ZERO; 16];
                for (j, &i) in index.iter().enumerate() {
                    out[j] = match f.positions.get(i).copied().flatten() {
                        Some(p) if p.is_finite() => p,
                        _ => {
                            return Err(MotionError::Frame {
                                frame: k,
                                message: format!(
                                    "'{}' has no finite position; fitting needs all 16 joints",
                                    VBHAS16_JOINTS[j]
                                ),
                            })
                        }
                    };
                }
                Ok(out)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{parse_bvh, BvhReadOptions};

    const TOY: &[u8] = b"HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n \
        JOINT Head\n {\n  OFFSET 0 50 0\n  CHANNELS 1 Zrotation\n  End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n}\n\
        MOTION\nFrames: 2\nFrame Time: 0.5\n1 2 3 0\n0 100 0 90\n";

    fn toy() -> Points3d {
        Points3d::from_motion(
            &parse_bvh(
                TOY,
                BvhReadOptions {
                    unit: Some(Unit::Cm),
                },
            )
            .unwrap(),
        )
    }

    #[test]
    fn from_motion_holds_every_node() -> Result<()> {
        let p = toy();
        assert_eq!(p.joints, ["Hips", "Head", "Head_End"]);
        assert_eq!(p.parents, [None, Some(0), Some(1)]);
        assert_eq!(p.fps, 2.0);
        assert_eq!(p.frames.len(), 2);
        // Frame 1: root at 1 m, head 0.5 m above, and the head turned 90°
        // about Z swings its end site to -x.
        let end = p.position(1, 2).unwrap();
        assert!((end - DVec3::new(-0.1, 1.5, 0.0)).length() < 1e-12, "{end}");
        assert_eq!(p.frames[0].confidence, [1.0; 3]);
        p.validate()
    }

    #[test]
    fn json_round_trips_exactly() -> Result<()> {
        let mut p = toy();
        // Values whose shortest form serde_json reads back exactly only with
        // its `float_roundtrip` feature (a 1/0.0416667 s frame rate).
        p.fps = 1.0 / 0.0416667;
        p.frames[0].positions[0] = Some(DVec3::new(-9.238720000000001e-9, 1.03511, 0.1 + 0.2));
        p.frames[1].positions[1] = None;
        p.frames[1].confidence[1] = 0.0;
        let text = p.to_json()?;
        assert!(text.starts_with("{\n  \"vbhas\": \"points3d\",\n  \"version\": 1,"));
        let back = Points3d::from_json(text.as_bytes())?;
        assert_eq!(back, p);
        assert_eq!(back.to_json()?, text);
        Ok(())
    }

    #[test]
    fn refuses_other_kinds_and_versions() {
        let text = toy().to_json().unwrap();
        let other = text.replace("\"points3d\"", "\"track2d\"");
        let e = Points3d::from_json(other.as_bytes())
            .unwrap_err()
            .to_string();
        assert_eq!(e, "expected points3d v1, found track2d v1");
        let newer = text.replace("\"version\": 1", "\"version\": 2");
        let e = Points3d::from_json(newer.as_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected points3d v1, found points3d v2"), "{e}");
        let bare = r#"{"fps": 1, "joints": [], "parents": [], "frames": []}"#;
        let e = Points3d::from_json(bare.as_bytes())
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a vbhas document"), "{e}");
    }

    #[test]
    fn refuses_inconsistent_bodies() {
        let head = r#"{"vbhas": "points3d", "version": 1, "fps": 30, "joints": ["A", "B"], "#;
        let cases = [
            (
                r#""parents": [null], "frames": []}"#,
                "2 joints but 1 parents",
            ),
            (
                r#""parents": [1, null], "frames": []}"#,
                "not an earlier joint",
            ),
            (
                r#""parents": [null, 0], "frames": [{"positions": [[0,0,0]], "confidence": [1, 1]}]}"#,
                "frame 0: expected 2 positions",
            ),
            (
                r#""parents": [null, 0], "frames": [{"positions": [null, null], "confidence": [1, 2]}]}"#,
                "confidence of 'B' is 2",
            ),
            (
                r#""parents": [null, 0], "frame": []}"#,
                "unknown field `frame`",
            ),
        ];
        for (tail, want) in cases {
            let text = format!("{head}{tail}");
            let e = Points3d::from_json(text.as_bytes())
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{tail}: {e}");
        }
    }

    #[test]
    fn vbhas16_positions_pick_joints_by_name() -> Result<()> {
        let s = crate::vbhas16_skeleton(1.75, Unit::Cm)?;
        let mut m = Motion::zeros(s, 0.5, 2);
        m.values[1] = 100.0; // Root Yposition, cm
        let mut p = Points3d::from_motion(&m);
        let got = p.vbhas16_positions()?;
        assert_eq!(got.len(), 2);
        // Frame 0: Root at 1 m; L_Knee 0.055·Hs to its left, 0.27·Hs below.
        assert!((got[0][0] - DVec3::new(0.0, 1.0, 0.0)).length() < 1e-12);
        let knee = DVec3::new(0.055 * 1.75, 1.0 - 0.27 * 1.75, 0.0);
        assert!((got[0][4] - knee).length() < 1e-12, "{}", got[0][4]);
        let knee = p.joints.iter().position(|j| j == "L_Knee").unwrap();
        p.frames[1].positions[knee] = None;
        let e = p.vbhas16_positions().unwrap_err().to_string();
        assert!(
            e.starts_with("frame 1: 'L_Knee' has no finite position"),
            "{e}"
        );
        let e = toy().vbhas16_positions().unwrap_err().to_string();
        assert!(
            e.contains("no vbhas16 joint Root, L_Hip") && e.contains("names Hips, Head"),
            "{e}"
        );
        Ok(())
    }

    #[test]
    fn csv_has_a_named_column_per_axis() {
        let csv = toy().to_csv(Unit::Cm);
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "time,Hips.x,Hips.y,Hips.z,Head.x,Head.y,Head.z,Head_End.x,Head_End.y,Head_End.z"
        );
        assert_eq!(lines.next().unwrap(), "0,1,2,3,1,52,3,1,62,3");
        let row: Vec<f64> = lines
            .next()
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(row[0], 0.5);
        assert!(
            (row[7] + 10.0).abs() < 1e-9 && (row[8] - 150.0).abs() < 1e-9,
            "{row:?}"
        );
        assert_eq!(lines.next(), None);
    }
}
