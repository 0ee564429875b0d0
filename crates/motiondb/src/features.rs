//! Per-frame feature vectors of a motion (spec 06 §0.4).
//!
//! # Book
//! - §6.1.2.1, eqs. (6-1)–(6-2): a frame is the root translation and 16 joint
//!   rotations; segmentation drops the root's translation and orientation and
//!   keeps the rotations of the other 15 joints, a 45-D vector per frame
//!   ([`p45`]).
//!
//! Rotations are exponential maps (axis × angle, radians) of each vbhas16
//! joint's local rotation, made continuous over time
//! ([`vbhas_motion::continuous_expmaps`]), so Euclidean frame distances do
//! not jump where a Euler or quaternion representation would.

use crate::error::{MotionDbError, Result};
use glam::DQuat;
use vbhas_motion::{
    continuous_expmaps, retarget_vbhas16, JointMap, LocalTransform, Motion, VBHAS16_JOINTS,
};

/// Dimension of a P45 feature vector: 15 joints × 3.
pub const P45_DIM: usize = 45;

/// Feature vectors of a motion, one row per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    /// Frames per second of the motion they came from.
    pub fps: f64,
    /// Values per frame (45 for P45).
    pub dim: usize,
    /// `frames × dim` values, row-major.
    pub data: Vec<f64>,
}

impl Features {
    /// Features from rows of `dim` values; an error when `data` does not
    /// fill whole rows, a value is not finite, or `fps` is not positive.
    pub fn new(fps: f64, dim: usize, data: Vec<f64>) -> Result<Features> {
        if dim == 0 || data.len() % dim != 0 {
            return Err(MotionDbError::invalid(format!(
                "{} values do not fill rows of {dim}",
                data.len()
            )));
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(MotionDbError::invalid(format!(
                "frame rate must be positive, found {fps}"
            )));
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(MotionDbError::invalid(format!(
                "frame {}: feature {} is {}",
                i / dim,
                i % dim,
                data[i]
            )));
        }
        Ok(Features { fps, dim, data })
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.data.len() / self.dim.max(1)
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The feature vector of frame `t`.
    pub fn row(&self, t: usize) -> &[f64] {
        &self.data[t * self.dim..(t + 1) * self.dim]
    }

    /// Frames `[start, end)` as new features.
    pub fn slice(&self, start: usize, end: usize) -> Features {
        Features {
            fps: self.fps,
            dim: self.dim,
            data: self.data[start * self.dim..end * self.dim].to_vec(),
        }
    }
}

/// Euclidean distance between two feature vectors.
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// P45 features (spec 06 §0.4): the motion retargeted onto vbhas16 (by
/// `map`, or the naming detected from its joint names), then the local
/// rotations of joints 1–15 as continuous exponential maps. Root
/// translation and orientation are dropped [B].
///
/// # Errors
/// [`MotionDbError::Motion`] when the skeleton cannot be mapped (the message
/// lists the vbhas16 joints that have no source joint) or the motion is
/// invalid (NaN values).
pub fn p45(motion: &Motion, map: Option<&JointMap>) -> Result<Features> {
    motion.validate()?;
    let m16 = retarget_vbhas16(motion, map)?;
    p45_of_vbhas16(&m16)
}

/// P45 features of a motion already on the vbhas16 skeleton (its joints
/// found by name).
pub fn p45_of_vbhas16(m16: &Motion) -> Result<Features> {
    let sk = &m16.skeleton;
    let nodes: Vec<usize> = VBHAS16_JOINTS[1..]
        .iter()
        .map(|name| {
            sk.index_of(name).ok_or_else(|| {
                MotionDbError::invalid(format!("vbhas16 motion lacks joint '{name}'"))
            })
        })
        .collect::<Result<_>>()?;
    let frames = m16.frames();
    let mut pose = vec![LocalTransform::default(); sk.joints.len()];
    let mut tracks: Vec<Vec<DQuat>> = vec![Vec::with_capacity(frames); nodes.len()];
    for k in 0..frames {
        m16.local_transforms_into(k, &mut pose)?;
        for (track, &n) in tracks.iter_mut().zip(&nodes) {
            track.push(pose[n].rotation);
        }
    }
    let mut data = vec![0.0; frames * P45_DIM];
    for (j, track) in tracks.iter().enumerate() {
        for (k, v) in continuous_expmaps(track, DQuat::IDENTITY)
            .into_iter()
            .enumerate()
        {
            data[k * P45_DIM + 3 * j..k * P45_DIM + 3 * j + 3].copy_from_slice(&v.to_array());
        }
    }
    Features::new(m16.fps(), P45_DIM, data)
}
