//! The joint tree: names, parents, rest offsets, channels in file order and
//! end sites.

use crate::rotation::Axis;
use crate::unit::Unit;
use crate::{MotionError, Result};
use glam::DVec3;

/// One animated degree of freedom of a joint, as a BVH `CHANNELS` entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Translation along an axis, in the skeleton's unit. Replaces that
    /// component of the joint's offset (DESIGN §2).
    Position(Axis),
    /// Rotation about an axis, in degrees in files and radians inside.
    Rotation(Axis),
}

impl Channel {
    /// The BVH name (`Xposition`, `Zrotation`…).
    pub fn bvh_name(self) -> &'static str {
        match self {
            Channel::Position(Axis::X) => "Xposition",
            Channel::Position(Axis::Y) => "Yposition",
            Channel::Position(Axis::Z) => "Zposition",
            Channel::Rotation(Axis::X) => "Xrotation",
            Channel::Rotation(Axis::Y) => "Yrotation",
            Channel::Rotation(Axis::Z) => "Zrotation",
        }
    }

    /// Parses a BVH channel name, case-insensitively as real files need.
    pub fn from_bvh_name(s: &[u8]) -> Option<Channel> {
        let lower = s.to_ascii_lowercase();
        Some(match lower.as_slice() {
            b"xposition" => Channel::Position(Axis::X),
            b"yposition" => Channel::Position(Axis::Y),
            b"zposition" => Channel::Position(Axis::Z),
            b"xrotation" => Channel::Rotation(Axis::X),
            b"yrotation" => Channel::Rotation(Axis::Y),
            b"zrotation" => Channel::Rotation(Axis::Z),
            _ => return None,
        })
    }
}

/// A node of the skeleton: a joint, or the end site that closes a chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Unique name. End sites are named `<parent>_End` (as bvh-toolbox and
    /// the FK oracle name them).
    pub name: String,
    /// Index of the parent in [`Skeleton::joints`]; `None` for a root.
    pub parent: Option<usize>,
    /// Rest offset from the parent, in the skeleton's unit.
    pub offset: DVec3,
    /// Animated channels in file order.
    pub channels: Vec<Channel>,
    /// Index of this joint's first channel in a frame's values.
    pub first_channel: usize,
    /// An end site: no channels, no children, written as `End Site`.
    pub end_site: bool,
}

/// A joint tree whose nodes are stored parents-first, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    /// The nodes, each parent before its children.
    pub joints: Vec<Joint>,
    /// The unit of offsets and position channels.
    pub unit: Unit,
    /// Whether the unit was given (by the user or the file) or inferred.
    pub unit_inferred: bool,
}

impl Skeleton {
    /// Builds a skeleton from nodes in parents-first order, numbering the
    /// channels and checking the rules of [`Skeleton::validate`].
    pub fn new(mut joints: Vec<Joint>, unit: Unit) -> Result<Self> {
        let mut next = 0;
        for j in &mut joints {
            j.first_channel = next;
            next += j.channels.len();
        }
        let s = Skeleton {
            joints,
            unit,
            unit_inferred: false,
        };
        s.validate()?;
        Ok(s)
    }

    /// Checks the invariants every stage relies on:
    /// 1. at least one joint, and at least one that is not an end site;
    /// 2. each parent index points to an earlier node that is not an end site;
    /// 3. names are unique and non-empty;
    /// 4. end sites have no channels;
    /// 5. channels are numbered consecutively in node order;
    /// 6. offsets are finite.
    pub fn validate(&self) -> Result<()> {
        if self.joints.iter().all(|j| j.end_site) {
            return Err(MotionError::invalid("skeleton has no joints"));
        }
        let mut names = std::collections::HashSet::new();
        let mut next = 0;
        for (i, j) in self.joints.iter().enumerate() {
            if let Some(p) = j.parent {
                if p >= i || self.joints[p].end_site {
                    return Err(MotionError::invalid(format!(
                        "joint '{}' has parent index {p}, which is not an earlier joint",
                        j.name
                    )));
                }
            }
            if j.name.is_empty() || !names.insert(j.name.as_str()) {
                return Err(MotionError::invalid(format!(
                    "joint name '{}' is empty or used twice",
                    j.name
                )));
            }
            if j.end_site && !j.channels.is_empty() {
                return Err(MotionError::invalid(format!(
                    "end site '{}' has channels",
                    j.name
                )));
            }
            if j.first_channel != next {
                return Err(MotionError::invalid(format!(
                    "joint '{}' starts at channel {}, expected {next}",
                    j.name, j.first_channel
                )));
            }
            next += j.channels.len();
            if !j.offset.is_finite() {
                return Err(MotionError::invalid(format!(
                    "joint '{}' has a non-finite offset",
                    j.name
                )));
            }
        }
        Ok(())
    }

    /// Number of values in one frame.
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// The index of the node called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Indices of the joints that are not end sites.
    pub fn joint_indices(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.joints.len()).filter(|&i| !self.joints[i].end_site)
    }

    /// Direct children of node `i`.
    pub fn children(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        (i + 1..self.joints.len()).filter(move |&c| self.joints[c].parent == Some(i))
    }

    /// Positions of all nodes in the rest pose (every channel zero, position
    /// channels replaced by the offsets), in file units.
    pub fn rest_positions(&self) -> Vec<DVec3> {
        let mut p: Vec<DVec3> = Vec::with_capacity(self.joints.len());
        for j in &self.joints {
            let base = j.parent.map_or(DVec3::ZERO, |i| p[i]);
            p.push(base + j.offset);
        }
        p
    }

    /// The rest pose's vertical extent (max − min of y over all nodes), in
    /// file units: the standing height for an upright rest pose.
    pub fn rest_height(&self) -> f64 {
        let p = self.rest_positions();
        let (lo, hi) = p
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v.y), hi.max(v.y))
            });
        if hi >= lo {
            hi - lo
        } else {
            0.0
        }
    }

    /// Sets the unit from the rest height when none was given; keeps `cm`
    /// when the figure is too small or large to be a person.
    pub fn infer_unit(&mut self) {
        self.unit = Unit::infer_from_height(self.rest_height()).unwrap_or(Unit::Cm);
        self.unit_inferred = true;
    }
}
