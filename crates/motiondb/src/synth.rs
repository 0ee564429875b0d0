//! Synthetic multi-action motions with known joins (spec 06 §1.9, the
//! concatenation benchmark): single-action clips of one skeleton joined
//! end to end, each aligned to the previous one and cross-faded into it.
//!
//! Spec 06 §1.9 fixes the recipe: align each clip to the previous one by the
//! root's horizontal position and heading about the vertical axis, then
//! cross-fade over 0.5 s, slerping the joint rotations and lerping the root
//! translation; the truth of a join is its cross-fade interval. This is
//! evaluation tooling \[O\] (the book has none); [`concat_crossfade`] is its
//! entry point.

use crate::error::{MotionDbError, Result};
use crate::segeval::{SegTruth, Transition};
use crate::segment::SegmentRange;
use glam::{DQuat, DVec3};
use vbhas_motion::{LocalTransform, Motion};

/// Clips joined by [`concat_crossfade`].
#[derive(Debug, Clone, PartialEq)]
pub struct Concatenation {
    /// The joined motion, on the clips' skeleton.
    pub motion: Motion,
    /// Each join's cross-fade interval `[start, end)` in the joined motion's
    /// frames, in order: the truth of a segmentation (spec 06 §1.9).
    pub fades: Vec<SegmentRange>,
}

impl Concatenation {
    /// The truth of the joined motion: one transition per join, its
    /// cross-fade interval, labelled `from` clip `i` `to` clip `i + 1` by
    /// `labels` (one per clip, in order; a missing label stays unset).
    pub fn truth<S: AsRef<str>>(&self, labels: &[S]) -> SegTruth {
        let label = |i: usize| labels.get(i).map(|l| l.as_ref().to_string());
        SegTruth {
            fps: self.motion.fps(),
            frames: self.motion.frames(),
            transitions: self
                .fades
                .iter()
                .enumerate()
                .map(|(i, r)| Transition {
                    from: label(i),
                    to: label(i + 1),
                    ..Transition::new(r.start, r.end)
                })
                .collect(),
        }
    }
}

/// The root's heading: the angle about +Y of its forward (+Z) axis projected
/// onto the ground plane (Y up, DESIGN §2).
fn heading(q: DQuat) -> f64 {
    let f = q * DVec3::Z;
    f.x.atan2(f.z)
}

/// Joins `clips` (one skeleton, one frame rate) end to end with cross-fades
/// of `fade_s` seconds (`round(fade_s × fps)` frames, at least 1), as spec
/// 06 §1.9 builds its synthetic sequences.
///
/// Each clip after the first is turned about the vertical axis and moved
/// along the ground so that its first frame's root heading and horizontal
/// position are those of the joined motion where the fade starts (its
/// height is kept). Over the fade, the last frames of the joined motion and
/// the first frames of the clip are blended with a weight rising linearly
/// from just above 0 to just below 1: slerp for every joint's rotation, lerp
/// for the root's translation.
///
/// # Errors
/// [`MotionDbError::Invalid`] when there are no clips or the fade is not a
/// finite, non-negative time; [`MotionDbError::Clip`] naming the first
/// clip whose frame rate or skeleton differs from clip 0's or that is not
/// longer than the fade.
pub fn concat_crossfade(clips: &[Motion], fade_s: f64) -> Result<Concatenation> {
    let first = clips
        .first()
        .ok_or_else(|| MotionDbError::invalid("no clips to join"))?;
    let fps = first.fps();
    if !(fade_s.is_finite() && fade_s >= 0.0) {
        return Err(MotionDbError::invalid(format!(
            "cross-fade must be finite and not negative, found {fade_s} s"
        )));
    }
    let fade = ((fade_s * fps).round() as usize).max(1);
    for (i, c) in clips.iter().enumerate() {
        let refuse = |message: String| MotionDbError::Clip {
            index: i,
            inner: Box::new(MotionDbError::invalid(message)),
        };
        if (c.frame_time - first.frame_time).abs() > 1e-12 {
            return Err(refuse(format!(
                "frame rate {:.4} fps differs from clip 0's {fps:.4} fps",
                c.fps()
            )));
        }
        if c.skeleton != first.skeleton {
            return Err(refuse(
                "skeleton differs from clip 0's (joints, offsets or channels)".into(),
            ));
        }
        if c.frames() <= fade {
            return Err(refuse(format!(
                "{} frames, not longer than the {fade}-frame cross-fade",
                c.frames()
            )));
        }
    }
    // The root is the first node (parents come first).
    let poses = |m: &Motion| -> Result<Vec<Vec<LocalTransform>>> {
        (0..m.frames())
            .map(|k| Ok(m.local_transforms(k)?))
            .collect()
    };
    let mut out = poses(first)?;
    let mut fades = Vec::new();
    for clip in &clips[1..] {
        let mut next = poses(clip)?;
        let start = out.len() - fade;
        let (a, b) = (out[start][0], next[0][0]);
        let turn = DQuat::from_rotation_y(heading(a.rotation) - heading(b.rotation));
        let shift = DVec3::new(a.translation.x, 0.0, a.translation.z);
        let origin = DVec3::new(b.translation.x, 0.0, b.translation.z);
        for pose in &mut next {
            let root = &mut pose[0];
            root.rotation = (turn * root.rotation).normalize();
            root.translation = turn * (root.translation - origin) + shift;
        }
        for (i, pose) in next.iter().take(fade).enumerate() {
            let w = (i + 1) as f64 / (fade + 1) as f64;
            for (j, t) in out[start + i].iter_mut().enumerate() {
                t.rotation = t.rotation.slerp(pose[j].rotation, w).normalize();
                if j == 0 {
                    t.translation = t.translation.lerp(pose[j].translation, w);
                }
            }
        }
        fades.push(SegmentRange {
            start,
            end: start + fade,
        });
        out.extend(next.into_iter().skip(fade));
    }
    let mut motion = Motion::zeros(first.skeleton.clone(), first.frame_time, out.len());
    for (k, pose) in out.iter().enumerate() {
        motion.set_local_transforms(k, pose, k.checked_sub(1))?;
    }
    Ok(Concatenation { motion, fades })
}

#[cfg(test)]
mod tests {
    use super::*;
    use vbhas_motion::{vbhas16_skeleton, Unit};

    /// A vbhas16 motion walking along x at 1.2 m/s, its root turned by
    /// `yaw_deg` and its left knee bent by `knee_deg`.
    fn chain(frames: usize, yaw_deg: f64, x: f64, knee_deg: f64) -> Motion {
        let sk = vbhas16_skeleton(1.75, Unit::M).unwrap();
        let knee = sk.index_of("L_Knee").unwrap();
        let mut m = Motion::zeros(sk, 1.0 / 120.0, frames);
        for k in 0..frames {
            let mut pose = m.local_transforms(k).unwrap();
            pose[0].translation = DVec3::new(x + 0.01 * k as f64, 1.0, 0.0);
            pose[0].rotation = DQuat::from_rotation_y(yaw_deg.to_radians());
            pose[knee].rotation = DQuat::from_rotation_x(knee_deg.to_radians());
            m.set_local_transforms(k, &pose, k.checked_sub(1)).unwrap();
        }
        m
    }

    #[test]
    fn joins_align_and_fade() {
        let a = chain(200, 0.0, 0.0, 10.0);
        let b = chain(150, 90.0, 5.0, 50.0);
        let c = concat_crossfade(&[a, b], 0.5).unwrap();
        assert_eq!(c.motion.frames(), 200 + 150 - 60);
        assert_eq!(
            c.fades,
            vec![SegmentRange {
                start: 140,
                end: 200
            }]
        );
        let pose = |k| c.motion.local_transforms(k).unwrap();
        let j = c.motion.skeleton.index_of("L_Knee").unwrap();
        let knee = |k: usize| pose(k)[j].rotation.to_axis_angle().1.to_degrees();
        // Before the fade: clip A; after it: clip B; inside: in between,
        // rising.
        assert!((knee(139) - 10.0).abs() < 1e-9, "{}", knee(139));
        assert!((knee(200) - 50.0).abs() < 1e-9, "{}", knee(200));
        let mid = knee(169);
        assert!((mid - 30.0).abs() < 1.0, "{mid}");
        assert!((140..199).all(|k| knee(k + 1) > knee(k)));
        // B is turned to A's heading and moved to A's position where the
        // fade starts, then keeps its own velocity (turned with it).
        let root = |k| pose(k)[0];
        assert!(heading(root(200).rotation).abs() < 1e-9);
        let p = root(200).translation;
        let start = 1.40; // A's root x at frame 140
        assert!((p - DVec3::new(start, 1.0, 0.0)).length() < 0.61, "{p}");
        let v = root(250).translation - root(249).translation;
        assert!((v.length() - 0.01).abs() < 1e-9 && v.x.abs() < 1e-9, "{v}");
        // Its truth: the fade, labelled by the clips.
        let t = c.truth(&["walk", "run"]);
        assert_eq!((t.frames, t.fps), (290, 120.0));
        assert_eq!(
            t.transitions,
            vec![Transition {
                cut: None,
                from: Some("walk".into()),
                to: Some("run".into()),
                ..Transition::new(140, 200)
            }]
        );
        t.validate().unwrap();
        assert_eq!(c.truth::<&str>(&[]).transitions[0].from, None);
    }

    #[test]
    fn refuses_what_cannot_join() {
        let a = chain(200, 0.0, 0.0, 10.0);
        assert!(concat_crossfade(&[], 0.5).is_err());
        let short = chain(60, 0.0, 0.0, 0.0);
        let e = concat_crossfade(&[a.clone(), short], 0.5).unwrap_err();
        assert!(e.to_string().contains("clip 1: 60 frames"), "{e}");
        let mut slow = chain(200, 0.0, 0.0, 0.0);
        slow.frame_time = 1.0 / 60.0;
        let e = concat_crossfade(&[a.clone(), slow], 0.5).unwrap_err();
        assert!(matches!(e, MotionDbError::Clip { index: 1, .. }), "{e}");
        assert!(
            e.to_string().contains("frame rate 60.0000 fps differs"),
            "{e}"
        );
        let mut other = chain(200, 0.0, 0.0, 0.0);
        other.skeleton = vbhas16_skeleton(1.6, Unit::M).unwrap();
        let e = concat_crossfade(&[a, other], 0.5).unwrap_err();
        assert!(e.to_string().contains("clip 1: skeleton differs"), "{e}");
    }
}
