//! Reliability and self-occlusion interpolation: book §2.1.2 ("S doubles
//! as the reliability"), spec 02 §3.7.
//!
//! A block's frame is low-reliability when its `D > κ·D_ref` (the tracker
//! decides it while tracking, as it also keeps such frames out of the
//! colour model). Afterwards, for each joint, a run of frames where its
//! block (or, with [`OcclusionInterp::Subtree`], any block it hangs from)
//! was low is filled by linear interpolation in time between the reliable
//! frames on either side, and marked `interpolated`. Runs longer than
//! `max_gap`, or touching the clip's ends or a lost frame, cannot be
//! filled: they keep the tracked pixels, are marked `occluded` (located but
//! not trusted) and are reported as [`FlaggedRun`]s for the user.

use crate::tracker::{bone_of, BlockRecord, FlaggedRun, TrackParams, Tracked, BONES};
use glam::DVec2;
use serde::{Deserialize, Serialize};
use vbhas_motion::{CameraTrack, JointState, Track2d, Track2dFrame, VBHAS16_JOINTS};

/// Which joints a low-reliability block's run interpolates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OcclusionInterp {
    /// Its distal joint and every joint below it, whose blocks were
    /// anchored on the wrong point \[O\].
    #[default]
    Subtree,
    /// Its distal joint only.
    Joint,
}

/// The bones a joint's pixel depends on: its own block first, then the
/// blocks above it up to the head's.
pub fn chain(joint: usize) -> Vec<usize> {
    let mut out = vec![bone_of(joint)];
    let mut b = out[0];
    while b != 0 {
        b = bone_of(BONES[b].anchor);
        out.push(b);
    }
    out
}

/// The most a low-reliability joint reads, as a fraction of `1/κ`.
const HELD_BELOW: f64 = 0.99;

/// The post-pass: interpolation of low runs, states, reliabilities, and
/// the `track2d` document.
pub(crate) fn finish(
    mut joints: Vec<Vec<Option<DVec2>>>,
    records: Vec<Vec<BlockRecord>>,
    user: &[[bool; 16]],
    size: [u32; 2],
    params: &TrackParams,
) -> Tracked {
    let n = joints.len();
    let mut state = vec![vec![JointState::Ok; 16]; n];
    let mut reliability = vec![vec![0.0f64; 16]; n];
    let mut flagged = Vec::new();
    for j in 0..16 {
        let bones = match params.occlusion_interp {
            OcclusionInterp::Subtree => chain(j),
            OcclusionInterp::Joint => vec![bone_of(j)],
        };
        // A joint the user placed (labels, corrections) is right whatever
        // its blocks matched.
        let bad: Vec<bool> = (0..n)
            .map(|t| !user[t][j] && bones.iter().any(|&b| records[t][b].low))
            .collect();
        for t in 0..n {
            reliability[t][j] = bones
                .iter()
                .map(|&b| records[t][b].reliability())
                .fold(1.0, f64::min);
            if bad[t] {
                // A frame judged low reads below the report's threshold
                // 1/κ even where its D is not above κ·D_ref: the twin guard
                // holds a block at its prediction without a match, and its
                // D there can be small. It ranks as the least doubtful low.
                reliability[t][j] = reliability[t][j].min(HELD_BELOW / params.kappa);
            }
            if user[t][j] {
                reliability[t][j] = 1.0;
            }
            if joints[t][j].is_none() {
                state[t][j] = JointState::Lost;
                reliability[t][j] = 0.0;
            }
        }
        let good = |t: usize, joints: &Vec<Vec<Option<DVec2>>>| joints[t][j].is_some() && !bad[t];
        let mut t = 0;
        while t < n {
            if !(bad[t] && joints[t][j].is_some()) {
                t += 1;
                continue;
            }
            let start = t;
            while t < n && bad[t] && joints[t][j].is_some() {
                t += 1;
            }
            let end = t;
            let before = start.checked_sub(1).filter(|&a| good(a, &joints));
            let after = (end < n && good(end, &joints)).then_some(end);
            let reason = match (before, after) {
                _ if end - start > params.max_gap => Some("too_long"),
                (None, _) if start == 0 => Some("at_start"),
                (_, None) if end == n => Some("at_end"),
                (None, _) | (_, None) => Some("next_to_lost"),
                _ => None,
            };
            match (reason, before, after) {
                (None, Some(a), Some(b)) => {
                    let (pa, pb) = (
                        joints[a][j].unwrap_or_default(),
                        joints[b][j].unwrap_or_default(),
                    );
                    for (k, row) in joints.iter_mut().enumerate().take(end).skip(start) {
                        let w = (k - a) as f64 / (b - a) as f64;
                        row[j] = Some(pa.lerp(pb, w));
                        state[k][j] = JointState::Interpolated;
                    }
                }
                (reason, _, _) => {
                    for row in state.iter_mut().take(end).skip(start) {
                        row[j] = JointState::Occluded;
                    }
                    flagged.push(FlaggedRun {
                        joint: VBHAS16_JOINTS[j].to_string(),
                        start,
                        end,
                        reason: reason.unwrap_or("too_long"),
                    });
                }
            }
        }
    }
    let frames = (0..n)
        .map(|t| Track2dFrame {
            px: joints[t].iter().map(|p| p.map(|p| [p.x, p.y])).collect(),
            reliability: reliability[t].clone(),
            state: state[t].clone(),
        })
        .collect();
    flagged.sort_by(|a, b| (a.start, &a.joint).cmp(&(b.start, &b.joint)));
    Tracked {
        warnings: Vec::new(),
        track2d: Track2d {
            fps: params.fps,
            first_frame: 0,
            joints: VBHAS16_JOINTS.iter().map(|s| s.to_string()).collect(),
            cameras: vec![CameraTrack {
                name: "cam0".into(),
                image_size: Some(size),
                frames,
            }],
        },
        blocks: records,
        flagged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::morph_block::Block;

    fn record(low: bool) -> BlockRecord {
        BlockRecord {
            block: Block {
                anchor: DVec2::ZERO,
                m: 10.0,
                n: 3.0,
                theta: 0.0,
            },
            d: if low { 0.1 } else { 0.02 },
            d_ref: Some(0.02),
            low,
            lost: false,
            fixed: false,
        }
    }

    #[test]
    fn chains_run_up_to_the_head() {
        let name = |i: usize| VBHAS16_JOINTS[i];
        let wrist = VBHAS16_JOINTS.iter().position(|n| *n == "L_Wrist").unwrap();
        let c: Vec<&str> = chain(wrist)
            .iter()
            .map(|&b| name(BONES[b].distal))
            .collect();
        assert_eq!(c, ["L_Wrist", "L_Elbow", "L_Shoulder", "Chest", "Neck"]);
        assert_eq!(chain(11), [0]);
    }

    /// A block held at its prediction (low, though its `D` there is below
    /// `D_ref`) reads below `1/κ`, so `--report` lists it; a reliable
    /// block with the same `D` reads 1.
    #[test]
    fn a_held_block_reads_as_low() {
        let n = 3;
        let wrist = VBHAS16_JOINTS.iter().position(|n| *n == "L_Wrist").unwrap();
        let forearm = bone_of(wrist);
        let joints = vec![vec![Some(DVec2::new(5.0, 5.0)); 16]; n];
        let records: Vec<Vec<BlockRecord>> = (0..n)
            .map(|t| {
                (0..15)
                    .map(|b| BlockRecord {
                        d: 0.01,
                        low: b == forearm && t == 1,
                        ..record(false)
                    })
                    .collect()
            })
            .collect();
        let params = TrackParams::default();
        let out = finish(joints, records, &vec![[false; 16]; n], [64, 48], &params);
        let frames = &out.track2d.cameras[0].frames;
        assert!(frames[1].reliability[wrist] < 1.0 / params.kappa);
        assert_eq!(frames[0].reliability[wrist], 1.0);
        let doubtful = crate::doubtful_frames(&out.track2d, 0, 1.0 / params.kappa);
        assert_eq!(doubtful.len(), 1);
        assert_eq!(doubtful[0].frame, 1);
        assert_eq!(doubtful[0].joints[0].joint, "L_Wrist");
    }

    /// A low run of 3 frames on the left forearm between reliable frames is
    /// interpolated (wrist only: its subtree is itself); a run touching the
    /// end is flagged, not filled.
    #[test]
    fn short_runs_interpolate_and_end_runs_are_flagged() {
        let n = 10;
        let wrist = VBHAS16_JOINTS.iter().position(|n| *n == "L_Wrist").unwrap();
        let forearm = bone_of(wrist);
        let joints: Vec<Vec<Option<DVec2>>> = (0..n)
            .map(|t| {
                (0..16)
                    .map(|j| Some(DVec2::new(t as f64 * 2.0 + j as f64, 5.0)))
                    .collect()
            })
            .collect();
        let mut joints = joints;
        for row in joints.iter_mut().take(6).skip(3) {
            row[wrist] = Some(DVec2::new(999.0, 999.0));
        }
        let records: Vec<Vec<BlockRecord>> = (0..n)
            .map(|t| {
                (0..15)
                    .map(|b| record(b == forearm && ((3..6).contains(&t) || t == 9)))
                    .collect()
            })
            .collect();
        let user = vec![[false; 16]; n];
        let out = finish(joints, records, &user, [64, 48], &TrackParams::default());
        let frames = &out.track2d.cameras[0].frames;
        for (t, f) in frames.iter().enumerate().take(6).skip(3) {
            let p = f.px[wrist].unwrap();
            assert!(
                (p[0] - (t as f64 * 2.0 + wrist as f64)).abs() < 1e-12,
                "{t}: {p:?}"
            );
            assert_eq!(f.state[wrist], JointState::Interpolated);
            assert!(f.reliability[wrist] < 1.0 / 1.5);
        }
        assert_eq!(frames[2].state[wrist], JointState::Ok);
        assert_eq!(frames[9].state[wrist], JointState::Occluded);
        assert_eq!(
            out.flagged,
            [FlaggedRun {
                joint: "L_Wrist".into(),
                start: 9,
                end: 10,
                reason: "at_end"
            }]
        );
        assert!(out.track2d.validate().is_ok());
    }
}
