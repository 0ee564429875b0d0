//! A motion: a skeleton and its channel values frame by frame, held as the
//! file gave them (file units, degrees), so writing gives them back unchanged.

use crate::rotation::{euler_from_quat, Axis};
use crate::skeleton::{Channel, Skeleton};
use crate::unit::Unit;
use crate::{MotionError, Result};
use glam::{DQuat, DVec3};

/// A skeleton's local transform at one node and frame, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalTransform {
    /// Translation from the parent (metres): the offset, with position
    /// channels replacing its components.
    pub translation: DVec3,
    /// Rotation relative to the parent.
    pub rotation: DQuat,
}

impl Default for LocalTransform {
    fn default() -> Self {
        LocalTransform {
            translation: DVec3::ZERO,
            rotation: DQuat::IDENTITY,
        }
    }
}

/// Frames of channel values for a skeleton: the editable, plain motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// The joint tree.
    pub skeleton: Skeleton,
    /// Seconds per frame.
    pub frame_time: f64,
    /// `frames × channel_count` values, row-major, in file units and degrees.
    pub values: Vec<f64>,
}

impl Motion {
    /// A motion of `frames` frames with every channel zero.
    pub fn zeros(skeleton: Skeleton, frame_time: f64, frames: usize) -> Self {
        let n = skeleton.channel_count();
        Motion {
            skeleton,
            frame_time,
            values: vec![0.0; n * frames],
        }
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        match self.skeleton.channel_count() {
            0 => 0,
            n => self.values.len() / n,
        }
    }

    /// Frames per second.
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// Duration in seconds (frames × frame time).
    pub fn duration(&self) -> f64 {
        self.frames() as f64 * self.frame_time
    }

    /// The values of frame `k`.
    pub fn frame(&self, k: usize) -> &[f64] {
        let n = self.skeleton.channel_count();
        &self.values[k * n..(k + 1) * n]
    }

    /// Checks what a reader or a builder must guarantee:
    /// 1. the skeleton is valid ([`Skeleton::validate`]);
    /// 2. the frame time is finite and positive;
    /// 3. the values fill whole frames;
    /// 4. every value is finite.
    pub fn validate(&self) -> Result<()> {
        self.skeleton.validate()?;
        if !(self.frame_time.is_finite() && self.frame_time > 0.0) {
            return Err(MotionError::invalid(format!(
                "frame time must be positive and finite, found {}",
                self.frame_time
            )));
        }
        let n = self.skeleton.channel_count();
        if n == 0 && !self.values.is_empty() || n > 0 && self.values.len() % n != 0 {
            return Err(MotionError::invalid(format!(
                "{} values do not fill whole frames of {n} channels",
                self.values.len()
            )));
        }
        if let Some(i) = self.values.iter().position(|v| !v.is_finite()) {
            let j = self.channel_owner(i % n.max(1));
            return Err(MotionError::Frame {
                frame: i / n.max(1),
                message: format!(
                    "channel {} of joint '{}' is {}",
                    i % n.max(1),
                    self.skeleton.joints[j].name,
                    self.values[i]
                ),
            });
        }
        Ok(())
    }

    fn channel_owner(&self, c: usize) -> usize {
        self.skeleton
            .joints
            .iter()
            .rposition(|j| j.first_channel <= c && !j.channels.is_empty())
            .unwrap_or(0)
    }

    /// Local transforms of every node at frame `k`, in SI units, into `out`
    /// (one per node; an error when `out` has another length).
    pub fn local_transforms_into(&self, k: usize, out: &mut [LocalTransform]) -> Result<()> {
        let joints = &self.skeleton.joints;
        if out.len() != joints.len() {
            return Err(MotionError::invalid(format!(
                "output holds {} transforms, skeleton has {} nodes",
                out.len(),
                joints.len()
            )));
        }
        if k >= self.frames() {
            return Err(MotionError::invalid(format!(
                "frame {k} is past the last frame ({})",
                self.frames()
            )));
        }
        let scale = self.skeleton.unit.metres();
        let values = self.frame(k);
        for (j, o) in joints.iter().zip(out.iter_mut()) {
            let mut t = j.offset;
            let mut r = DQuat::IDENTITY;
            for (c, &v) in j.channels.iter().zip(&values[j.first_channel..]) {
                match c {
                    Channel::Position(a) => t[a.index()] = v,
                    Channel::Rotation(a) => r *= DQuat::from_axis_angle(a.unit(), v.to_radians()),
                }
            }
            *o = LocalTransform {
                translation: t * scale,
                rotation: r,
            };
        }
        Ok(())
    }

    /// Local transforms of every node at frame `k`.
    pub fn local_transforms(&self, k: usize) -> Result<Vec<LocalTransform>> {
        let mut out = vec![LocalTransform::default(); self.skeleton.joints.len()];
        self.local_transforms_into(k, &mut out)?;
        Ok(out)
    }

    /// Writes local transforms (SI) into frame `k`'s channels, in the file's
    /// channel orders. Rotations become Euler angles close to `near`'s frame
    /// (usually the previous one) so angle tracks stay continuous.
    /// Translations only reach joints with position channels.
    pub fn set_local_transforms(
        &mut self,
        k: usize,
        pose: &[LocalTransform],
        near: Option<usize>,
    ) -> Result<()> {
        let n = self.skeleton.channel_count();
        if pose.len() != self.skeleton.joints.len() || k >= self.frames() {
            return Err(MotionError::invalid(format!(
                "cannot set frame {k} of {} from {} transforms for {} nodes",
                self.frames(),
                pose.len(),
                self.skeleton.joints.len()
            )));
        }
        let scale = self.skeleton.unit.metres();
        for (ji, j) in self.skeleton.joints.iter().enumerate() {
            if j.channels.is_empty() {
                continue;
            }
            let rot_axes: Vec<Axis> = j
                .channels
                .iter()
                .filter_map(|c| match c {
                    Channel::Rotation(a) => Some(*a),
                    Channel::Position(_) => None,
                })
                .collect();
            let near_angles: Option<Vec<f64>> = near.filter(|&p| p < self.frames()).map(|p| {
                j.channels
                    .iter()
                    .zip(&self.values[p * n + j.first_channel..])
                    .filter(|(c, _)| matches!(c, Channel::Rotation(_)))
                    .map(|(_, v)| v.to_radians())
                    .collect()
            });
            let angles = euler_from_quat(&rot_axes, pose[ji].rotation, near_angles.as_deref());
            let mut ai = 0;
            let t = pose[ji].translation / scale;
            for (ci, c) in j.channels.iter().enumerate() {
                let v = match c {
                    Channel::Position(a) => t[a.index()],
                    Channel::Rotation(_) => {
                        ai += 1;
                        angles[ai - 1].to_degrees()
                    }
                };
                self.values[k * n + j.first_channel + ci] = v;
            }
        }
        Ok(())
    }

    /// Frames `[start, end)` as a new motion.
    pub fn slice(&self, start: usize, end: usize) -> Result<Motion> {
        if start >= end || end > self.frames() {
            return Err(MotionError::invalid(format!(
                "frame range {start}:{end} is empty or past the end of {} frames",
                self.frames()
            )));
        }
        let n = self.skeleton.channel_count();
        Ok(Motion {
            skeleton: self.skeleton.clone(),
            frame_time: self.frame_time,
            values: self.values[start * n..end * n].to_vec(),
        })
    }

    /// The same motion at another frame rate: rotations interpolated by slerp,
    /// translations linearly, over the original duration's span of sample
    /// times (the first frame stays; the last sample is the last time not past
    /// the original last frame).
    pub fn resample(&self, fps: f64) -> Result<Motion> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(MotionError::invalid(format!(
                "frame rate must be positive, found {fps}"
            )));
        }
        let frames = self.frames();
        if frames == 0 {
            return Err(MotionError::invalid(
                "cannot resample a motion with no frames",
            ));
        }
        let span = (frames - 1) as f64 * self.frame_time;
        let new_frames = (span * fps + 1e-9).floor() as usize + 1;
        let mut out = Motion::zeros(self.skeleton.clone(), 1.0 / fps, new_frames);
        let poses: Vec<Vec<LocalTransform>> = (0..frames)
            .map(|k| self.local_transforms(k))
            .collect::<Result<_>>()?;
        let n = self.skeleton.channel_count();
        for k in 0..new_frames {
            let t = k as f64 / fps / self.frame_time;
            // A sample that falls on an original frame keeps the file's
            // numbers (and their Euler branch) bit for bit; the next
            // interpolated frame then continues from them.
            let nearest = t.round() as usize;
            if (t - t.round()).abs() < 1e-9 && nearest < frames {
                out.values[k * n..(k + 1) * n].copy_from_slice(self.frame(nearest));
                continue;
            }
            let i0 = (t.floor() as usize).min(frames - 1);
            let i1 = (i0 + 1).min(frames - 1);
            let w = (t - i0 as f64).clamp(0.0, 1.0);
            let pose: Vec<LocalTransform> = poses[i0]
                .iter()
                .zip(&poses[i1])
                .map(|(a, b)| LocalTransform {
                    translation: a.translation.lerp(b.translation, w),
                    rotation: a.rotation.slerp(b.rotation, w),
                })
                .collect();
            out.set_local_transforms(k, &pose, k.checked_sub(1))?;
        }
        Ok(out)
    }

    /// The same motion with lengths written in `unit`: offsets and position
    /// channels rescaled.
    pub fn with_unit(&self, unit: Unit) -> Motion {
        let f = self.skeleton.unit.metres() / unit.metres();
        let mut out = self.clone();
        out.skeleton.unit = unit;
        out.skeleton.unit_inferred = false;
        if f == 1.0 {
            return out;
        }
        let n = out.skeleton.channel_count();
        for j in &mut out.skeleton.joints {
            j.offset *= f;
            for (ci, c) in j.channels.iter().enumerate() {
                if matches!(c, Channel::Position(_)) {
                    let col = j.first_channel + ci;
                    for row in out.values.chunks_exact_mut(n) {
                        row[col] *= f;
                    }
                }
            }
        }
        out
    }
}
