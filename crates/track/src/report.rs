//! Where a user should look: the frames whose reliability fell below a
//! threshold, most doubtful first (issue 7 item 2).

use serde::Serialize;
use vbhas_motion::{JointState, Track2d};

/// One doubtful frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DoubtfulFrame {
    /// The frame (source index).
    pub frame: usize,
    /// Its lowest joint reliability.
    pub reliability: f64,
    /// The joints below the threshold there, least reliable first, with
    /// their reliability and state.
    pub joints: Vec<DoubtfulJoint>,
}

/// One joint of a [`DoubtfulFrame`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DoubtfulJoint {
    /// Joint name.
    pub joint: String,
    /// Its reliability.
    pub reliability: f64,
    /// Its state.
    pub state: JointState,
}

/// The frames of camera `camera` (index) where some joint's reliability is
/// below `threshold`, sorted by that lowest reliability (then frame).
pub fn doubtful_frames(track: &Track2d, camera: usize, threshold: f64) -> Vec<DoubtfulFrame> {
    let Some(cam) = track.cameras.get(camera) else {
        return Vec::new();
    };
    let mut out: Vec<DoubtfulFrame> = cam
        .frames
        .iter()
        .enumerate()
        .filter_map(|(k, f)| {
            let mut joints: Vec<DoubtfulJoint> = f
                .reliability
                .iter()
                .enumerate()
                .filter(|(_, &r)| r < threshold)
                .map(|(j, &r)| DoubtfulJoint {
                    joint: track.joints[j].clone(),
                    reliability: r,
                    state: f.state[j],
                })
                .collect();
            joints.sort_by(|a, b| a.reliability.total_cmp(&b.reliability));
            let reliability = joints.first()?.reliability;
            Some(DoubtfulFrame {
                frame: track.first_frame + k,
                reliability,
                joints,
            })
        })
        .collect();
    out.sort_by(|a, b| {
        a.reliability
            .total_cmp(&b.reliability)
            .then(a.frame.cmp(&b.frame))
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use vbhas_motion::{CameraTrack, Track2dFrame};

    #[test]
    fn most_doubtful_first() {
        let frame = |r: [f64; 2]| Track2dFrame {
            px: vec![Some([1.0, 1.0]); 2],
            reliability: r.to_vec(),
            state: vec![JointState::Ok; 2],
        };
        let track = Track2d {
            fps: 30.0,
            first_frame: 10,
            joints: vec!["Head".into(), "Neck".into()],
            cameras: vec![CameraTrack {
                name: "cam0".into(),
                image_size: None,
                frames: vec![frame([1.0, 1.0]), frame([0.5, 0.2]), frame([0.6, 1.0])],
            }],
        };
        let d = doubtful_frames(&track, 0, 0.66);
        assert_eq!(d.iter().map(|f| f.frame).collect::<Vec<_>>(), [11, 12]);
        assert_eq!(d[0].joints[0].joint, "Neck");
        assert_eq!(d[0].joints.len(), 2);
        assert!(doubtful_frames(&track, 1, 0.66).is_empty());
    }
}
