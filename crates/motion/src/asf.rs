//! ASF/AMC reading: the Acclaim skeleton (`.asf`) and motion (`.amc`) files
//! of the CMU motion capture database, the database's native format.
//!
//! # What is read
//! ASF: `:version`, `:name`, `:units` (`length`, `angle deg|rad`, `mass`),
//! `:documentation`, `:root` (`order`, `axis`, `position`, `orientation`),
//! `:bonedata` (per bone `id`, `name`, `direction`, `length`,
//! `axis a b c XYZ` with any order string, `dof` in any order of
//! `rx ry rz tx ty tz l`, `limits`, and the spec's `bodymass` / `cofmass`,
//! which are skipped) and `:hierarchy`. Unknown `:sections` are skipped
//! whole: everything this reader needs lives in the sections above, so
//! skipping is harmless. Unknown keys inside `:root` or a bone are errors (a
//! misspelt `dof` would otherwise silently freeze a joint); unknown keys in
//! `:units` are ignored. `#` starts a comment; commas and parentheses are
//! white space, as the Acclaim spec says; CRLF and tabs are fine.
//!
//! AMC: header lines (`:FULLY-SPECIFIED`, `:DEGREES`, `:RADIANS`; other
//! `:keywords` there are ignored), then frames: a line with the frame number,
//! then `bone v v v` lines in any order, values in the order of the bone's
//! `dof` line (the root's in its `order`). Frame numbers must count up by one
//! from whatever the first one is (CMU's start at 1); frame `n` of the file is
//! frame `n − first` of the motion (0-based, DESIGN §2). A bone a frame does
//! not list gets zeros for all its dofs, as CMU's own loaders do — so the rest
//! pose, not the previous frame. (A file cut exactly at a line end therefore
//! reads as a last frame with bones missing; a cut inside a line is an error.)
//! AMC has no frame time: [`AsfReadOptions::fps`], default 120 (CMU's rate).
//!
//! # Conventions
//! Angle triples (`axis`, root `orientation`) are about x, y and z; the order
//! string says in which order they are applied about fixed axes, so
//! `axis a b c XYZ` is `C = Rz(c)·Ry(b)·Rx(a)`. Likewise the dofs of a bone
//! (and the root's `order`) are applied in the order listed: `dof rx ry rz`
//! is `M = Rz·Ry·Rx`. Directions are unit vectors in the world frame of the
//! rest pose (normalised on reading).
//!
//! # Why an ASF-specific FK
//! An ASF bone rotates in its own axis frame `C` (given in world
//! coordinates), not in the frame of its parent. The standard ASF forward
//! kinematics is, per bone, `G = G_parent · C·M·C⁻¹` (root: `C` from
//! `orientation`, `M` from the root's rotation dofs), with the bone's tip at
//! its start plus `G · direction · length`. [`parse_amc`] turns this into a
//! BVH-like [`Motion`] whose rest pose has identity orientation: every bone
//! becomes a joint at the bone's *start* (its parent's tip), with offset =
//! the parent bone's `direction × length`; its local rotation is then exactly
//! `C·M·C⁻¹` (the world-aligned `G` frames make the parent's axis frame drop
//! out), written as `Zrotation Yrotation Xrotation` channels, as CMU's
//! cgspeed BVH conversion writes them. Leaf bones end in an end site at their
//! tip. [`crate::fk_all`] of the result gives the ASF world positions.
//! Translation dofs of a bone (`tx ty tz`, in its `C` frame) and a parent's
//! `l` (stretch along its direction) become position channels of the joint
//! they move; a leaf bone's `l` cannot move its end site, which keeps the rest
//! length.
//!
//! Lengths stay in ASF file units with [`Skeleton::unit`] set from
//! `:units length` ([`Unit::from_asf_length`]) unless an option gives one;
//! channel values are degrees.

use crate::error::{read_file, syntax_error};
use crate::motion::LocalTransform;
use crate::number::parse_f64;
use crate::rotation::Axis;
use crate::skeleton::{Channel, Joint, Skeleton};
use crate::unit::Unit;
use crate::{Motion, MotionError, Result};
use glam::{DQuat, DVec3};
use std::collections::HashMap;
use std::path::Path;

/// CMU's capture rate, the frame rate of an AMC file unless told otherwise.
pub const AMC_DEFAULT_FPS: f64 = 120.0;

/// The most values (frames × channels) a motion read from AMC may hold: a
/// guard against a huge allocation from a large ASF times many empty frames.
const MAX_VALUES: usize = 64 << 20;

/// How to read an ASF/AMC pair.
#[derive(Debug, Clone, Copy, Default)]
pub struct AsfReadOptions {
    /// The length unit to label the skeleton with; `None` takes the ASF's
    /// `:units length`.
    pub unit: Option<Unit>,
    /// Frames per second; `None` is [`AMC_DEFAULT_FPS`] (AMC stores no rate).
    pub fps: Option<f64>,
}

/// The angle unit of an ASF (`:units angle`) or AMC (`:DEGREES`, `:RADIANS`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AngleUnit {
    /// Degrees (`deg`), CMU's choice.
    #[default]
    Degrees,
    /// Radians (`rad`).
    Radians,
}

impl AngleUnit {
    /// `v` in this unit as radians.
    pub fn to_radians(self, v: f64) -> f64 {
        match self {
            AngleUnit::Degrees => v.to_radians(),
            AngleUnit::Radians => v,
        }
    }
}

/// One degree of freedom of an ASF bone or of the root.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dof {
    /// Rotation about an axis (`rx`, `ry`, `rz`; root `RX`…).
    Rotation(Axis),
    /// Translation along an axis (`tx`, `ty`, `tz`; root `TX`…).
    Translation(Axis),
    /// Stretch of the bone along its direction (`l`).
    Length,
}

impl Dof {
    /// Parses `rx`, `TY`, `l`… case-insensitively.
    fn parse(token: &[u8]) -> Option<Dof> {
        let lower = token.to_ascii_lowercase();
        Some(match lower.as_slice() {
            b"rx" => Dof::Rotation(Axis::X),
            b"ry" => Dof::Rotation(Axis::Y),
            b"rz" => Dof::Rotation(Axis::Z),
            b"tx" => Dof::Translation(Axis::X),
            b"ty" => Dof::Translation(Axis::Y),
            b"tz" => Dof::Translation(Axis::Z),
            b"l" => Dof::Length,
            _ => return None,
        })
    }
}

/// `:units` of an ASF file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AsfUnits {
    /// `length L`: file lengths are inches × L (CMU: 0.45).
    pub length: f64,
    /// `angle deg|rad`: the unit of `axis`, `orientation`, rotation limits and
    /// (unless the AMC says otherwise) the AMC's angles.
    pub angle: AngleUnit,
    /// `mass`: a multiplier kept as read.
    pub mass: f64,
}

impl Default for AsfUnits {
    fn default() -> Self {
        AsfUnits {
            length: 1.0,
            angle: AngleUnit::Degrees,
            mass: 1.0,
        }
    }
}

/// `:root` of an ASF file.
#[derive(Debug, Clone, PartialEq)]
pub struct AsfRoot {
    /// `order`: the root's dofs, in the order of the AMC values and of
    /// application (translations and rotations only).
    pub order: Vec<Dof>,
    /// `axis`: the order in which `orientation`'s angles are applied.
    pub axis: [Axis; 3],
    /// `position`: rest position, added to the AMC translation (file units).
    pub position: DVec3,
    /// `orientation`: angles about x, y, z in radians.
    pub orientation: DVec3,
}

impl Default for AsfRoot {
    fn default() -> Self {
        AsfRoot {
            order: vec![
                Dof::Translation(Axis::X),
                Dof::Translation(Axis::Y),
                Dof::Translation(Axis::Z),
                Dof::Rotation(Axis::X),
                Dof::Rotation(Axis::Y),
                Dof::Rotation(Axis::Z),
            ],
            axis: [Axis::X, Axis::Y, Axis::Z],
            position: DVec3::ZERO,
            orientation: DVec3::ZERO,
        }
    }
}

impl AsfRoot {
    /// The root's axis frame `C`.
    pub fn axis_rotation(&self) -> DQuat {
        euler_applied(&self.axis, self.orientation)
    }
}

/// One bone of `:bonedata`.
#[derive(Debug, Clone, PartialEq)]
pub struct AsfBone {
    /// `id`, if given.
    pub id: Option<i64>,
    /// `name`: unique, and never `root`.
    pub name: String,
    /// `direction`, normalised: where the bone points in the rest pose (world
    /// frame).
    pub direction: DVec3,
    /// `length` in file units.
    pub length: f64,
    /// `axis`: the angles of the bone's axis frame about x, y, z, in radians.
    pub axis: DVec3,
    /// The order in which [`AsfBone::axis`]'s angles are applied.
    pub axis_order: [Axis; 3],
    /// `dof`, in file order: the order of the AMC values and of application.
    pub dofs: Vec<Dof>,
    /// `limits`, one `(min, max)` per dof: radians for rotations, file length
    /// units otherwise; may be infinite. Empty when the bone gives none.
    pub limits: Vec<(f64, f64)>,
    /// Index of the parent in [`Asf::bones`]; `None` when it is the root.
    pub parent: Option<usize>,
    /// The 1-based line of the bone's `begin`, for messages.
    pub line: usize,
}

impl AsfBone {
    /// The bone's axis frame `C`.
    pub fn axis_rotation(&self) -> DQuat {
        euler_applied(&self.axis_order, self.axis)
    }

    /// `direction × length`: the bone as a vector in the rest pose.
    pub fn vector(&self) -> DVec3 {
        self.direction * self.length
    }
}

/// A parsed ASF skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct Asf {
    /// `:version`, if given.
    pub version: Option<String>,
    /// `:name`, if given.
    pub name: Option<String>,
    /// `:units`.
    pub units: AsfUnits,
    /// `:documentation` text, lines joined by `\n`.
    pub documentation: String,
    /// `:root`.
    pub root: AsfRoot,
    /// `:bonedata`, in file order, each with its parent from `:hierarchy`.
    pub bones: Vec<AsfBone>,
}

/// The rotation of angles `v` (about x, y, z) applied in `order` about fixed
/// axes: the first axis of `order` is applied first (the rightmost factor).
fn euler_applied(order: &[Axis; 3], v: DVec3) -> DQuat {
    order.iter().fold(DQuat::IDENTITY, |q, a| {
        DQuat::from_axis_angle(a.unit(), v[a.index()]) * q
    })
}

impl Asf {
    /// The index in [`Asf::bones`] of the bone called `name`.
    pub fn bone_index(&self, name: &str) -> Option<usize> {
        self.bones.iter().position(|b| b.name == name)
    }

    /// Bone indices in depth-first order from the root, children in
    /// `:hierarchy` order: the order of the joints of [`Asf::skeleton`].
    pub fn depth_first(&self) -> Vec<usize> {
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); self.bones.len() + 1];
        for (i, b) in self.bones.iter().enumerate() {
            children[b.parent.map_or(0, |p| p + 1)].push(i);
        }
        let mut order = Vec::with_capacity(self.bones.len());
        let mut stack: Vec<usize> = children[0].iter().rev().copied().collect();
        while let Some(b) = stack.pop() {
            order.push(b);
            stack.extend(children[b + 1].iter().rev());
        }
        order
    }

    /// The skeleton [`parse_amc`] animates: a joint `root`, then one joint per
    /// bone at the bone's start (offset = the parent bone's vector), and an
    /// end site `<bone>_End` at each leaf bone's tip. Lengths in file units,
    /// labelled `unit` or else the ASF's `:units length`.
    pub fn skeleton(&self, unit: Option<Unit>) -> Result<Skeleton> {
        Ok(self.build(unit)?.0)
    }

    /// The skeleton and, per bone, its joint index.
    fn build(&self, unit: Option<Unit>) -> Result<(Skeleton, Vec<usize>)> {
        let order = self.depth_first();
        if order.len() != self.bones.len() {
            return Err(MotionError::invalid(
                "bones not connected to the root (parents must come from :hierarchy)",
            ));
        }
        let mut has_child = vec![false; self.bones.len()];
        for b in &self.bones {
            if let Some(p) = b.parent {
                has_child[p] = true;
            }
        }
        let pos = [Axis::X, Axis::Y, Axis::Z].map(Channel::Position);
        let rot = [Axis::Z, Axis::Y, Axis::X].map(Channel::Rotation);
        let mut joints = vec![Joint {
            name: "root".into(),
            parent: None,
            offset: self.root.position,
            channels: pos.iter().chain(&rot).copied().collect(),
            first_channel: 0,
            end_site: false,
        }];
        let mut joint_of = vec![0usize; self.bones.len()];
        let mut names: std::collections::HashSet<String> =
            self.bones.iter().map(|b| b.name.clone()).collect();
        names.insert("root".into());
        for &bi in &order {
            let b = &self.bones[bi];
            let (parent_joint, offset, parent_stretches) = match b.parent {
                None => (0, DVec3::ZERO, false),
                Some(p) => (
                    joint_of[p],
                    self.bones[p].vector(),
                    self.bones[p].dofs.contains(&Dof::Length),
                ),
            };
            let moves = parent_stretches || b.dofs.iter().any(|d| matches!(d, Dof::Translation(_)));
            let channels = if moves {
                pos.iter().chain(&rot).copied().collect()
            } else {
                rot.to_vec()
            };
            joint_of[bi] = joints.len();
            joints.push(Joint {
                name: b.name.clone(),
                parent: Some(parent_joint),
                offset,
                channels,
                first_channel: 0,
                end_site: false,
            });
            if !has_child[bi] {
                let base = format!("{}_End", b.name);
                let mut name = base.clone();
                let mut k = 2;
                while names.contains(&name) {
                    name = format!("{base}{k}");
                    k += 1;
                }
                names.insert(name.clone());
                joints.push(Joint {
                    name,
                    parent: Some(joint_of[bi]),
                    offset: b.vector(),
                    channels: Vec::new(),
                    first_channel: 0,
                    end_site: true,
                });
            }
        }
        let unit = unit.unwrap_or_else(|| Unit::from_asf_length(self.units.length));
        Ok((Skeleton::new(joints, unit)?, joint_of))
    }
}

// ---------------------------------------------------------------------------
// Tokens and lines

/// A token as a byte range of the text.
#[derive(Debug, Clone, Copy)]
struct Tok {
    start: usize,
    end: usize,
}

/// Separators: white space, and the commas and parentheses the Acclaim spec
/// treats as white space.
fn is_sep(b: u8) -> bool {
    matches!(
        b,
        b' ' | b'\t' | b'\r' | b'\n' | b'\x0b' | b'\x0c' | b',' | b'(' | b')'
    )
}

/// Walks a text line by line, splitting each into tokens, comments removed.
struct Lines<'a> {
    text: &'a [u8],
    pos: usize,
}

impl<'a> Lines<'a> {
    fn new(text: &'a [u8]) -> Self {
        let text = text.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(text);
        Lines { text, pos: 0 }
    }

    /// The next line with at least one token: its start offset, and its
    /// tokens in `out`. `None` at the end of the text.
    fn next_line(&mut self, out: &mut Vec<Tok>) -> Option<usize> {
        let text = self.text;
        while self.pos < text.len() {
            let start = self.pos;
            let end = memchr::memchr(b'\n', &text[start..]).map_or(text.len(), |i| start + i);
            self.pos = end + 1;
            let code_end = memchr::memchr(b'#', &text[start..end]).map_or(end, |i| start + i);
            out.clear();
            let mut i = start;
            while i < code_end {
                while i < code_end && is_sep(text[i]) {
                    i += 1;
                }
                let s = i;
                while i < code_end && !is_sep(text[i]) {
                    i += 1;
                }
                if i > s {
                    out.push(Tok { start: s, end: i });
                }
            }
            if !out.is_empty() {
                return Some(start);
            }
        }
        None
    }
}

/// Shared helpers for turning tokens into values with located errors.
struct Src<'a> {
    text: &'a [u8],
}

impl<'a> Src<'a> {
    fn bytes(&self, t: Tok) -> &'a [u8] {
        &self.text[t.start..t.end]
    }

    fn show(&self, t: Tok) -> String {
        let s = self.bytes(t);
        String::from_utf8_lossy(&s[..s.len().min(40)]).into_owned()
    }

    /// A located error; one on an unterminated last line says the file may
    /// be cut short.
    fn err(&self, offset: usize, message: impl Into<String>) -> MotionError {
        let mut message = message.into();
        let rest = &self.text[offset.min(self.text.len())..];
        if !self.text.is_empty()
            && !self.text.ends_with(b"\n")
            && memchr::memchr(b'\n', rest).is_none()
            && !message.contains("truncated")
        {
            message.push_str(" (the last line has no line end: truncated?)");
        }
        syntax_error(self.text, offset, message)
    }

    fn line_of(&self, offset: usize) -> usize {
        memchr::memchr_iter(b'\n', &self.text[..offset.min(self.text.len())]).count() + 1
    }

    /// A finite number, or an error naming what it is for.
    fn number(&self, t: Tok, what: &str) -> Result<f64> {
        match parse_f64(self.bytes(t)) {
            Some(v) if v.is_finite() => Ok(v),
            Some(_) => Err(self.err(
                t.start,
                format!("{what}: expected a finite number, found '{}'", self.show(t)),
            )),
            None => Err(self.err(
                t.start,
                format!("{what}: expected a number, found '{}'", self.show(t)),
            )),
        }
    }

    /// Exactly `N` numbers in `toks[1..]` (the key is `toks[0]`).
    fn numbers<const N: usize>(
        &self,
        line_end: usize,
        toks: &[Tok],
        what: &str,
    ) -> Result<[f64; N]> {
        if toks.len() - 1 != N {
            let at = toks.get(N + 1).map_or(line_end, |t| t.start);
            return Err(self.err(
                at,
                format!("{what}: expected {N} numbers, found {}", toks.len() - 1),
            ));
        }
        let mut v = [0.0; N];
        for (x, t) in v.iter_mut().zip(&toks[1..]) {
            *x = self.number(*t, what)?;
        }
        Ok(v)
    }
}

/// An axis order such as `XYZ` or `zyx`: three distinct axes.
fn parse_axis_order(s: &[u8]) -> Option<[Axis; 3]> {
    if s.len() != 3 {
        return None;
    }
    let mut out = [Axis::X; 3];
    for (o, c) in out.iter_mut().zip(s) {
        *o = match c.to_ascii_lowercase() {
            b'x' => Axis::X,
            b'y' => Axis::Y,
            b'z' => Axis::Z,
            _ => return None,
        };
    }
    (out[0] != out[1] && out[1] != out[2] && out[0] != out[2]).then_some(out)
}

/// End of the line that starts at `start` (for errors about missing tokens).
fn line_end(text: &[u8], start: usize) -> usize {
    let end = memchr::memchr(b'\n', &text[start..]).map_or(text.len(), |i| start + i);
    if end > start && text[end - 1] == b'\r' {
        end - 1
    } else {
        end
    }
}

// ---------------------------------------------------------------------------
// ASF

/// Reads an ASF file, naming it in any error.
pub fn read_asf(path: &Path) -> Result<Asf> {
    let bytes = read_file(path)?;
    parse_asf(&bytes).map_err(|e| e.in_file(path))
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Section {
    None,
    Units,
    Documentation,
    Root,
    BoneData,
    Hierarchy,
    Skip,
}

/// A bone between `begin` and `end`, before checks.
#[derive(Default)]
struct BoneDraft {
    begin: usize,
    id: Option<i64>,
    name: Option<(String, usize)>,
    direction: Option<DVec3>,
    length: Option<f64>,
    axis: Option<(DVec3, [Axis; 3])>,
    dofs: Vec<Dof>,
    limits: Vec<f64>,
    /// Limit values still expected on following lines.
    pending_limits: usize,
    limits_at: usize,
}

/// Parses ASF text.
pub fn parse_asf(text: &[u8]) -> Result<Asf> {
    let mut lines = Lines::new(text);
    let text = lines.text;
    let src = Src { text };
    let mut toks = Vec::new();
    let mut asf = Asf {
        version: None,
        name: None,
        units: AsfUnits::default(),
        documentation: String::new(),
        root: AsfRoot::default(),
        bones: Vec::new(),
    };
    let mut section = Section::None;
    let mut seen: HashMap<&'static str, usize> = HashMap::new();
    // Angles are stored raw and converted once `:units` is known for sure.
    let mut raw_orientation = DVec3::ZERO;
    let mut drafts: Vec<BoneDraft> = Vec::new();
    let mut bone: Option<BoneDraft> = None;
    // Hierarchy: `begin` seen / `end` seen; each line's parent and children.
    let mut hier_open = false;
    let mut hier_closed = false;
    let mut hier_lines: Vec<(Tok, Vec<Tok>)> = Vec::new();

    while let Some(start) = lines.next_line(&mut toks) {
        let end = line_end(text, start);
        let first = toks[0];
        let word = src.bytes(first);
        if word.first() == Some(&b':') {
            if let Some(b) = &bone {
                return Err(src.err(
                    first.start,
                    format!(
                        "bone begun at line {} has no 'end' before this section",
                        src.line_of(b.begin)
                    ),
                ));
            }
            if section == Section::Hierarchy && hier_open && !hier_closed {
                return Err(src.err(first.start, "':hierarchy' has no 'end' before this section"));
            }
            let key = word.to_ascii_lowercase();
            let (name, next): (&'static str, Section) = match key.as_slice() {
                b":version" => ("version", Section::None),
                b":name" => ("name", Section::None),
                b":units" => ("units", Section::Units),
                b":documentation" => ("documentation", Section::Documentation),
                b":root" => ("root", Section::Root),
                b":bonedata" => ("bonedata", Section::BoneData),
                b":hierarchy" => ("hierarchy", Section::Hierarchy),
                _ => ("", Section::Skip),
            };
            if !name.is_empty() {
                if let Some(line) = seen.insert(name, src.line_of(start)) {
                    return Err(src.err(
                        first.start,
                        format!("second ':{name}' section (the first is at line {line})"),
                    ));
                }
            }
            let rest = || {
                let s = toks.get(1).map_or(end, |t| t.start);
                let e = toks.last().map_or(end, |t| t.end).max(s);
                String::from_utf8_lossy(&text[s..e]).into_owned()
            };
            match next {
                Section::None if name == "version" => asf.version = Some(rest()),
                Section::None => asf.name = Some(rest()),
                _ if toks.len() > 1 && next != Section::Skip && next != Section::Documentation => {
                    return Err(src.err(
                        toks[1].start,
                        format!("nothing expected after ':{name}' on its line"),
                    ));
                }
                Section::Documentation if toks.len() > 1 => asf.documentation = rest(),
                _ => {}
            }
            section = next;
            continue;
        }
        match section {
            Section::None => {
                return Err(src.err(
                    first.start,
                    format!("expected a ':section' keyword, found '{}'", src.show(first)),
                ))
            }
            Section::Skip => {}
            Section::Documentation => {
                let s = first.start;
                let e = toks.last().map_or(s, |t| t.end);
                if !asf.documentation.is_empty() {
                    asf.documentation.push('\n');
                }
                asf.documentation
                    .push_str(&String::from_utf8_lossy(&text[s..e]));
            }
            Section::Units => {
                let key = word.to_ascii_lowercase();
                match key.as_slice() {
                    b"length" => {
                        let [v] = src.numbers::<1>(end, &toks, "length")?;
                        if v <= 0.0 {
                            return Err(
                                src.err(toks[1].start, "length: expected a positive number")
                            );
                        }
                        asf.units.length = v;
                    }
                    b"mass" => asf.units.mass = src.numbers::<1>(end, &toks, "mass")?[0],
                    b"angle" => {
                        let t = toks.get(1).copied();
                        asf.units.angle = match t.map(|t| src.bytes(t).to_ascii_lowercase()) {
                            Some(v) if toks.len() == 2 && (v == b"deg" || v == b"degrees") => {
                                AngleUnit::Degrees
                            }
                            Some(v) if toks.len() == 2 && (v == b"rad" || v == b"radians") => {
                                AngleUnit::Radians
                            }
                            _ => {
                                return Err(src.err(
                                    t.map_or(end, |t| t.start),
                                    "angle: expected 'deg' or 'rad'",
                                ))
                            }
                        };
                    }
                    // Other unit keys change nothing this reader uses.
                    _ => {}
                }
            }
            Section::Root => {
                let key = word.to_ascii_lowercase();
                match key.as_slice() {
                    b"order" => {
                        let mut order = Vec::new();
                        for &t in &toks[1..] {
                            match Dof::parse(src.bytes(t)) {
                                Some(d @ (Dof::Rotation(_) | Dof::Translation(_)))
                                    if !order.contains(&d) =>
                                {
                                    order.push(d)
                                }
                                _ => {
                                    return Err(src.err(
                                        t.start,
                                        format!(
                                            "root order: expected distinct TX TY TZ RX RY RZ, found '{}'",
                                            src.show(t)
                                        ),
                                    ))
                                }
                            }
                        }
                        asf.root.order = order;
                    }
                    b"axis" => {
                        let t = toks.get(1).copied();
                        match t.and_then(|t| parse_axis_order(src.bytes(t))) {
                            Some(a) if toks.len() == 2 => asf.root.axis = a,
                            _ => {
                                return Err(src.err(
                                    t.map_or(end, |t| t.start),
                                    "root axis: expected an order such as XYZ",
                                ))
                            }
                        }
                    }
                    b"position" => {
                        asf.root.position =
                            DVec3::from_array(src.numbers::<3>(end, &toks, "root position")?)
                    }
                    b"orientation" => {
                        raw_orientation =
                            DVec3::from_array(src.numbers::<3>(end, &toks, "root orientation")?)
                    }
                    _ => {
                        return Err(src.err(
                            first.start,
                            format!(
                            "expected order, axis, position or orientation in :root, found '{}'",
                            src.show(first)
                        ),
                        ))
                    }
                }
            }
            Section::BoneData => {
                let key = word.to_ascii_lowercase();
                let mut finished = false;
                let Some(b) = bone.as_mut() else {
                    if key == b"begin" && toks.len() == 1 {
                        if drafts.len() >= 100_000 {
                            return Err(src.err(first.start, "more than 100000 bones"));
                        }
                        bone = Some(BoneDraft {
                            begin: start,
                            ..BoneDraft::default()
                        });
                        continue;
                    }
                    return Err(src.err(
                        first.start,
                        format!("expected 'begin' of a bone, found '{}'", src.show(first)),
                    ));
                };
                if b.pending_limits > 0 {
                    // Limits continue on the lines after `limits`.
                    if parse_f64(word).is_some() {
                        take_limits(&src, b, &toks)?;
                        continue;
                    }
                    return Err(src.err(
                        first.start,
                        format!(
                            "limits: expected {} more numbers (a pair per dof), found '{}'",
                            b.pending_limits,
                            src.show(first)
                        ),
                    ));
                }
                match key.as_slice() {
                    b"end" if toks.len() == 1 => finished = true,
                    b"id" => {
                        let [v] = src.numbers::<1>(end, &toks, "id")?;
                        if v != v.trunc() || v.abs() > 1e15 {
                            return Err(src.err(toks[1].start, "id: expected an integer"));
                        }
                        b.id = Some(v as i64);
                    }
                    b"name" => {
                        if toks.len() != 2 {
                            return Err(src.err(
                                toks.get(2).map_or(end, |t| t.start),
                                "name: expected one word",
                            ));
                        }
                        let t = toks[1];
                        let name = std::str::from_utf8(src.bytes(t)).map_err(|_| {
                            src.err(t.start, "name: expected UTF-8 text")
                        })?;
                        b.name = Some((name.to_string(), t.start));
                    }
                    b"direction" => {
                        let d = DVec3::from_array(src.numbers::<3>(end, &toks, "direction")?);
                        let len = d.length();
                        b.direction = Some(if len > 0.0 && len.is_finite() { d / len } else { d });
                    }
                    b"length" => {
                        let [v] = src.numbers::<1>(end, &toks, "length")?;
                        if v < 0.0 {
                            return Err(src.err(toks[1].start, "length: expected a number ≥ 0"));
                        }
                        b.length = Some(v);
                    }
                    b"axis" => {
                        if toks.len() != 5 && toks.len() != 4 {
                            return Err(src.err(
                                toks.get(5).map_or(end, |t| t.start),
                                "axis: expected three angles and an order such as XYZ",
                            ));
                        }
                        let mut v = [0.0; 3];
                        for (x, t) in v.iter_mut().zip(&toks[1..4]) {
                            *x = src.number(*t, "axis")?;
                        }
                        let order = match toks.get(4) {
                            None => [Axis::X, Axis::Y, Axis::Z],
                            Some(&t) => parse_axis_order(src.bytes(t)).ok_or_else(|| {
                                src.err(
                                    t.start,
                                    format!(
                                        "axis: expected an order such as XYZ, found '{}'",
                                        src.show(t)
                                    ),
                                )
                            })?,
                        };
                        b.axis = Some((DVec3::from_array(v), order));
                    }
                    b"dof" => {
                        b.dofs.clear();
                        for &t in &toks[1..] {
                            match Dof::parse(src.bytes(t)) {
                                Some(d) if !b.dofs.contains(&d) => b.dofs.push(d),
                                _ => {
                                    return Err(src.err(
                                        t.start,
                                        format!(
                                            "dof: expected distinct rx ry rz tx ty tz l, found '{}'",
                                            src.show(t)
                                        ),
                                    ))
                                }
                            }
                        }
                    }
                    b"limits" => {
                        b.limits.clear();
                        b.pending_limits = 2 * b.dofs.len();
                        b.limits_at = first.start;
                        if b.pending_limits == 0 {
                            return Err(src.err(first.start, "limits: no dof line before it"));
                        }
                        take_limits(&src, b, &toks[1..])?;
                    }
                    // In the Acclaim spec; nothing here uses them.
                    b"bodymass" | b"cofmass" => {}
                    _ => {
                        return Err(src.err(
                            first.start,
                            format!(
                                "expected a bone field (id, name, direction, length, axis, dof, limits) or 'end', found '{}'",
                                src.show(first)
                            ),
                        ))
                    }
                }
                if finished {
                    drafts.extend(bone.take());
                }
            }
            Section::Hierarchy => {
                if hier_closed {
                    return Err(src.err(
                        first.start,
                        format!(
                            "expected a ':section' after the hierarchy's 'end', found '{}'",
                            src.show(first)
                        ),
                    ));
                }
                if !hier_open {
                    if word.eq_ignore_ascii_case(b"begin") && toks.len() == 1 {
                        hier_open = true;
                        continue;
                    }
                    return Err(src.err(
                        first.start,
                        format!(
                            "expected 'begin' in :hierarchy, found '{}'",
                            src.show(first)
                        ),
                    ));
                }
                if word.eq_ignore_ascii_case(b"end") && toks.len() == 1 {
                    hier_closed = true;
                    continue;
                }
                if toks.len() < 2 {
                    return Err(src.err(end, "expected a parent and its children"));
                }
                hier_lines.push((first, toks[1..].to_vec()));
            }
        }
    }
    let eof = text.len();
    if let Some(b) = bone {
        return Err(src.err(
            eof,
            format!(
                "file ends inside the bone begun at line {} (no 'end'; truncated?)",
                src.line_of(b.begin)
            ),
        ));
    }
    for name in ["root", "bonedata", "hierarchy"] {
        if !seen.contains_key(name) {
            return Err(src.err(
                eof,
                format!("no ':{name}' section (empty or truncated file?)"),
            ));
        }
    }
    if !hier_closed {
        return Err(src.err(eof, "file ends inside ':hierarchy' (no 'end'; truncated?)"));
    }

    let angle = asf.units.angle;
    asf.root.orientation = raw_orientation.map(|v| angle.to_radians(v));
    let mut index: HashMap<String, usize> = HashMap::new();
    for d in drafts {
        let at = d.begin;
        let line = src.line_of(at);
        let missing = |what: &str| src.err(at, format!("bone begun here has no '{what}'"));
        let (name, name_at) = d.name.ok_or_else(|| missing("name"))?;
        let direction = d.direction.ok_or_else(|| missing("direction"))?;
        let length = d.length.ok_or_else(|| missing("length"))?;
        let (axis, axis_order) = d.axis.ok_or_else(|| missing("axis"))?;
        if name.eq_ignore_ascii_case("root") {
            return Err(src.err(name_at, "a bone may not be called 'root'"));
        }
        if let Some(&other) = index.get(&name) {
            return Err(src.err(
                name_at,
                format!(
                    "bone name '{name}' is used twice (first at line {})",
                    asf.bones[other].line
                ),
            ));
        }
        let limits = d
            .limits
            .chunks_exact(2)
            .zip(&d.dofs)
            .map(|(p, dof)| match dof {
                Dof::Rotation(_) => (angle.to_radians(p[0]), angle.to_radians(p[1])),
                _ => (p[0], p[1]),
            })
            .collect();
        index.insert(name.clone(), asf.bones.len());
        asf.bones.push(AsfBone {
            id: d.id,
            name,
            direction,
            length,
            axis: axis.map(|v| angle.to_radians(v)),
            axis_order,
            dofs: d.dofs,
            limits,
            parent: None,
            line,
        });
    }

    // Parents from the hierarchy: each bone exactly one, all reachable.
    let mut has_parent = vec![false; asf.bones.len()];
    for (parent_tok, children) in &hier_lines {
        let parent_name = src.bytes(*parent_tok);
        let parent = if parent_name.eq_ignore_ascii_case(b"root") {
            None
        } else {
            match std::str::from_utf8(parent_name)
                .ok()
                .and_then(|n| index.get(n))
            {
                Some(&p) => Some(p),
                None => {
                    return Err(src.err(
                        parent_tok.start,
                        format!(
                            "hierarchy names '{}', which is not a bone",
                            src.show(*parent_tok)
                        ),
                    ))
                }
            }
        };
        for &c in children {
            let Some(&ci) = std::str::from_utf8(src.bytes(c))
                .ok()
                .and_then(|n| index.get(n))
            else {
                return Err(src.err(
                    c.start,
                    format!(
                        "hierarchy names '{}', which is not a bone{}",
                        src.show(c),
                        if src.bytes(c).eq_ignore_ascii_case(b"root") {
                            " (the root cannot be a child)"
                        } else {
                            ""
                        }
                    ),
                ));
            };
            if has_parent[ci] {
                return Err(src.err(
                    c.start,
                    format!("bone '{}' is given a second parent", src.show(c)),
                ));
            }
            if parent == Some(ci) {
                return Err(src.err(c.start, format!("bone '{}' is its own parent", src.show(c))));
            }
            has_parent[ci] = true;
            asf.bones[ci].parent = parent;
        }
    }
    let mut reached = vec![false; asf.bones.len()];
    for b in asf.depth_first() {
        reached[b] = true;
    }
    if let Some(bi) = reached.iter().position(|r| !r) {
        let b = &asf.bones[bi];
        let why = if has_parent[bi] {
            // Follow parents: without reaching the root, they loop.
            "its parents form a cycle in :hierarchy"
        } else {
            "it has no parent in :hierarchy"
        };
        return Err(MotionError::Syntax {
            line: b.line,
            column: 1,
            message: format!("bone '{}' is not connected to the root: {why}", b.name),
        });
    }
    Ok(asf)
}

/// Takes limit numbers from `toks` into the draft.
fn take_limits(src: &Src, b: &mut BoneDraft, toks: &[Tok]) -> Result<()> {
    for &t in toks {
        if b.pending_limits == 0 {
            return Err(src.err(
                t.start,
                format!(
                    "limits: expected {} numbers (a pair per dof), found more",
                    2 * b.dofs.len()
                ),
            ));
        }
        let v = match parse_f64(src.bytes(t)) {
            Some(v) if !v.is_nan() => v,
            _ => {
                return Err(src.err(
                    t.start,
                    format!("limits: expected a number or inf, found '{}'", src.show(t)),
                ))
            }
        };
        b.limits.push(v);
        b.pending_limits -= 1;
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// AMC

/// Reads an ASF skeleton and an AMC motion of it, naming the file an error
/// is in.
pub fn read_asf_amc(asf_path: &Path, amc_path: &Path, options: AsfReadOptions) -> Result<Motion> {
    let asf = read_asf(asf_path)?;
    asf.skeleton(options.unit)
        .map_err(|e| e.in_file(asf_path))?;
    let bytes = read_file(amc_path)?;
    parse_amc(&asf, &bytes, options).map_err(|e| e.in_file(amc_path))
}

/// Parses AMC text as a motion of `asf` (see the module documentation for
/// the skeleton it builds and the rules for frames).
pub fn parse_amc(asf: &Asf, text: &[u8], options: AsfReadOptions) -> Result<Motion> {
    let fps = options.fps.unwrap_or(AMC_DEFAULT_FPS);
    if !(fps.is_finite() && fps > 0.0) {
        return Err(MotionError::invalid(format!(
            "frame rate must be positive and finite, found {fps}"
        )));
    }
    let (skeleton, joint_of) = asf.build(options.unit)?;

    // Slot 0 is the root, slot b + 1 bone b; each owns a run of raw values.
    let mut first_value = Vec::with_capacity(asf.bones.len() + 2);
    let mut width = 0;
    first_value.push(0);
    width += asf.root.order.len();
    for b in &asf.bones {
        first_value.push(width);
        width += b.dofs.len();
    }
    first_value.push(width);
    let slot_dofs = |slot: usize| -> &[Dof] {
        if slot == 0 {
            &asf.root.order
        } else {
            &asf.bones[slot - 1].dofs
        }
    };
    let mut slot_of: HashMap<&[u8], usize> = HashMap::with_capacity(asf.bones.len() + 1);
    slot_of.insert(&b"root"[..], 0);
    for (i, b) in asf.bones.iter().enumerate() {
        slot_of.insert(b.name.as_bytes(), i + 1);
    }

    let mut lines = Lines::new(text);
    let text = lines.text;
    let src = Src { text };
    let mut toks = Vec::new();
    let mut angle = asf.units.angle;
    let mut raw: Vec<f64> = Vec::new();
    let mut listed = vec![usize::MAX; asf.bones.len() + 1];
    let mut frames = 0usize;
    let mut last_number = 0u64;
    let per_frame = width.max(skeleton.channel_count()).max(1);
    while let Some(start) = lines.next_line(&mut toks) {
        let end = line_end(text, start);
        let first = toks[0];
        let word = src.bytes(first);
        if word.first() == Some(&b':') {
            if frames > 0 {
                return Err(src.err(
                    first.start,
                    format!("header keyword '{}' after the first frame", src.show(first)),
                ));
            }
            if word.eq_ignore_ascii_case(b":degrees") {
                angle = AngleUnit::Degrees;
            } else if word.eq_ignore_ascii_case(b":radians") {
                angle = AngleUnit::Radians;
            }
            // `:FULLY-SPECIFIED` and anything else: nothing to do.
            continue;
        }
        if toks.len() == 1 && word.iter().all(u8::is_ascii_digit) {
            let n = std::str::from_utf8(word)
                .ok()
                .and_then(|s| s.parse::<u64>().ok())
                .ok_or_else(|| src.err(first.start, "frame number too large"))?;
            if frames > 0 && Some(n) != last_number.checked_add(1) {
                return Err(src.err(
                    first.start,
                    format!(
                        "expected frame number {}, found {n}",
                        last_number.saturating_add(1)
                    ),
                ));
            }
            if (frames + 1).saturating_mul(per_frame) > MAX_VALUES {
                return Err(src.err(
                    first.start,
                    format!("more than {MAX_VALUES} values: too large a motion"),
                ));
            }
            last_number = n;
            raw.resize(raw.len() + width, 0.0);
            frames += 1;
            continue;
        }
        let Some(&slot) = slot_of.get(word) else {
            return Err(src.err(
                first.start,
                format!(
                    "'{}' is neither a bone of the ASF nor a frame number",
                    src.show(first)
                ),
            ));
        };
        if frames == 0 {
            return Err(src.err(first.start, "expected a frame number before bone values"));
        }
        let name = if slot == 0 {
            "root"
        } else {
            &asf.bones[slot - 1].name
        };
        if listed[slot] == frames {
            return Err(src.err(
                first.start,
                format!("bone '{name}' is listed twice in frame {last_number}"),
            ));
        }
        listed[slot] = frames;
        let dofs = slot_dofs(slot);
        let values = &toks[1..];
        if values.len() != dofs.len() {
            let at = values.get(dofs.len()).map_or(end, |t| t.start);
            return Err(src.err(
                at,
                format!(
                    "bone '{name}' has {} dofs, found {} values",
                    dofs.len(),
                    values.len()
                ),
            ));
        }
        let row = (frames - 1) * width + first_value[slot];
        for (i, (&t, dof)) in values.iter().zip(dofs).enumerate() {
            let v = src.number(t, name)?;
            raw[row + i] = match dof {
                Dof::Rotation(_) => angle.to_radians(v),
                _ => v,
            };
        }
    }
    if frames == 0 {
        return Err(src.err(text.len(), "no frames (empty or truncated AMC?)"));
    }

    // Per bone: C, C⁻¹; per joint: local transforms from the raw values.
    let c_root = asf.root.axis_rotation();
    let c: Vec<DQuat> = asf.bones.iter().map(AsfBone::axis_rotation).collect();
    let scale = skeleton.unit.metres();
    let nodes = skeleton.joints.len();
    let nch = skeleton.channel_count();
    let mut motion = Motion::zeros(skeleton, 1.0 / fps, frames);
    let mut pose = vec![LocalTransform::default(); nodes];
    // Translations in file units, to write the position channels exactly.
    let mut file_t = vec![DVec3::ZERO; nodes];
    for (j, joint) in motion.skeleton.joints.iter().enumerate() {
        file_t[j] = joint.offset;
        pose[j].translation = joint.offset * scale;
    }
    for k in 0..frames {
        let row = &raw[k * width..(k + 1) * width];
        let (t, m, _) = apply_dofs(&asf.root.order, &row[..first_value[1]]);
        file_t[0] = asf.root.position + t;
        pose[0] = LocalTransform {
            translation: file_t[0] * scale,
            rotation: c_root * m * c_root.inverse(),
        };
        for (bi, b) in asf.bones.iter().enumerate() {
            let j = joint_of[bi];
            let (t, m, _) = apply_dofs(&b.dofs, &row[first_value[bi + 1]..first_value[bi + 2]]);
            let mut offset = DVec3::ZERO;
            if let Some(p) = b.parent {
                let parent = &asf.bones[p];
                let l = stretch(&parent.dofs, &row[first_value[p + 1]..first_value[p + 2]]);
                offset = parent.direction * (parent.length + l);
            }
            file_t[j] = offset + c[bi] * t;
            pose[j] = LocalTransform {
                translation: file_t[j] * scale,
                rotation: c[bi] * m * c[bi].inverse(),
            };
        }
        motion.set_local_transforms(k, &pose, k.checked_sub(1))?;
        for (j, joint) in motion.skeleton.joints.iter().enumerate() {
            for (ci, ch) in joint.channels.iter().enumerate() {
                if let Channel::Position(a) = ch {
                    motion.values[k * nch + joint.first_channel + ci] = file_t[j][a.index()];
                }
            }
        }
    }
    motion.validate()?;
    Ok(motion)
}

/// A bone's (or the root's) translation, rotation `M` (dofs applied in
/// order) and stretch from its raw values (radians and file units).
fn apply_dofs(dofs: &[Dof], values: &[f64]) -> (DVec3, DQuat, f64) {
    let mut t = DVec3::ZERO;
    let mut m = DQuat::IDENTITY;
    let mut l = 0.0;
    for (d, &v) in dofs.iter().zip(values) {
        match d {
            Dof::Rotation(a) => m = DQuat::from_axis_angle(a.unit(), v) * m,
            Dof::Translation(a) => t[a.index()] = v,
            Dof::Length => l = v,
        }
    }
    (t, m, l)
}

/// The `l` value among a bone's raw values (0 without an `l` dof).
fn stretch(dofs: &[Dof], values: &[f64]) -> f64 {
    apply_dofs(dofs, values).2
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fk_all;

    const TINY_ASF: &str = "\
# a two-bone arm
:version 1.10
:name tiny
:units
  mass 1.0
  length 1.0
  angle deg
:documentation
  made by hand
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name upper
     direction 1 0 0
     length 2
     axis 0 0 90 XYZ
     dof rx ry rz
     limits (-180 180) (-90 90)
            (-inf inf)
  end
  begin
     id 2
     name lower
     direction 0 1 0
     length 1
     axis 0 0 0 XYZ
     dof rz
  end
:hierarchy
  begin
    root upper
    upper lower
  end
";

    #[test]
    fn parses_a_small_asf() {
        let asf = parse_asf(TINY_ASF.as_bytes()).unwrap();
        assert_eq!(asf.name.as_deref(), Some("tiny"));
        assert_eq!(asf.documentation, "made by hand");
        assert_eq!(asf.bones.len(), 2);
        assert_eq!(asf.bones[1].parent, Some(0));
        assert_eq!(asf.bones[0].limits.len(), 3);
        assert_eq!(asf.bones[0].limits[2], (f64::NEG_INFINITY, f64::INFINITY));
        assert!((asf.bones[0].axis.z - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        let sk = asf.skeleton(None).unwrap();
        let names: Vec<&str> = sk.joints.iter().map(|j| j.name.as_str()).collect();
        assert_eq!(names, ["root", "upper", "lower", "lower_End"]);
        assert_eq!(sk.unit, Unit::In);
    }

    /// FK of the converted motion against the ASF formula written out by hand.
    #[test]
    fn conversion_follows_the_asf_formula() {
        let asf = parse_asf(TINY_ASF.as_bytes()).unwrap();
        let amc = b":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 10 20 30\nupper 30 -40 50\nlower 60\n2\nlower 10\n";
        let m = parse_amc(
            &asf,
            amc,
            AsfReadOptions {
                unit: Some(Unit::M),
                fps: None,
            },
        )
        .unwrap();
        assert_eq!(m.frames(), 2);
        assert!((m.frame_time - 1.0 / 120.0).abs() < 1e-15);
        let w = fk_all(&m);
        let n = m.skeleton.joints.len();
        let r = |a: Axis, deg: f64| DQuat::from_axis_angle(a.unit(), deg.to_radians());
        use Axis::*;
        let g_root = r(Z, 30.0) * r(Y, 20.0) * r(X, 10.0);
        let c_up = r(Z, 90.0);
        let g_up = g_root * c_up * (r(Z, 50.0) * r(Y, -40.0) * r(X, 30.0)) * c_up.inverse();
        let g_low = g_up * r(Z, 60.0);
        let root = DVec3::new(1.0, 2.0, 3.0);
        let elbow = root + g_up * DVec3::new(2.0, 0.0, 0.0);
        let hand = elbow + g_low * DVec3::new(0.0, 1.0, 0.0);
        for (i, want) in [root, root, elbow, hand].iter().enumerate() {
            assert!((w[i].position - *want).length() < 1e-12, "node {i}");
        }
        // Frame 2 lists only `lower`: root and upper are zero (rest).
        let hand2 = DVec3::new(2.0, 0.0, 0.0) + r(Z, 10.0) * DVec3::Y;
        assert!((w[n + 3].position - hand2).length() < 1e-12);
    }

    #[test]
    fn axis_and_dof_orders_are_application_orders() {
        let text = TINY_ASF
            .replace("axis 0 0 90 XYZ", "axis 20 0 90 ZYX")
            .replace(
                "dof rx ry rz\n     limits (-180 180) (-90 90)\n            (-inf inf)",
                "dof rz tx rx",
            );
        let asf = parse_asf(text.as_bytes()).unwrap();
        let amc = b"1\nroot 0 0 0 0 0 0\nupper 40 0.5 -70\n";
        let m = parse_amc(&asf, amc, AsfReadOptions::default()).unwrap();
        let w = fk_all(&m);
        let r = |a: Axis, deg: f64| DQuat::from_axis_angle(a.unit(), deg.to_radians());
        use Axis::*;
        let c = r(X, 20.0) * r(Z, 90.0);
        let g = c * (r(X, -70.0) * r(Z, 40.0)) * c.inverse();
        let start = c * DVec3::new(0.5, 0.0, 0.0);
        let scale = m.skeleton.unit.metres();
        assert!((w[1].position - start * scale).length() < 1e-12);
        let elbow = start + g * DVec3::new(2.0, 0.0, 0.0);
        assert!((w[2].position - elbow * scale).length() < 1e-12);
    }

    #[test]
    fn stretch_moves_the_child() {
        let text = TINY_ASF.replace(
            "dof rx ry rz\n     limits (-180 180) (-90 90)\n            (-inf inf)",
            "dof l",
        );
        let asf = parse_asf(text.as_bytes()).unwrap();
        let m = parse_amc(&asf, b"1\nupper 0.5\n", AsfReadOptions::default()).unwrap();
        let w = fk_all(&m);
        let scale = m.skeleton.unit.metres();
        assert!((w[2].position / scale - DVec3::new(2.5, 0.0, 0.0)).length() < 1e-12);
    }

    fn err_at(r: Result<impl std::fmt::Debug>) -> (usize, usize, String) {
        match r {
            Err(MotionError::Syntax {
                line,
                column,
                message,
            }) => (line, column, message),
            other => panic!("expected a syntax error, got {other:?}"),
        }
    }

    #[test]
    fn bad_asf_is_located() {
        let (l, _, m) = err_at(parse_asf(b""));
        assert_eq!(l, 1);
        assert!(m.contains("no ':root'"), "{m}");
        let cut = &TINY_ASF[..TINY_ASF.find("name lower").unwrap()];
        let (_, _, m) = err_at(parse_asf(cut.as_bytes()));
        assert!(m.contains("truncated"), "{m}");
        let (l, c, m) = err_at(parse_asf(
            TINY_ASF.replace("upper lower", "upper elbow").as_bytes(),
        ));
        assert_eq!((l, c), (37, 11));
        assert!(m.contains("'elbow'"), "{m}");
        let cycle = TINY_ASF.replace("root upper\n", "lower upper\n");
        let (l, _, m) = err_at(parse_asf(cycle.as_bytes()));
        assert_eq!(l, 16);
        assert!(m.contains("cycle"), "{m}");
        let (l, c, m) = err_at(parse_asf(
            TINY_ASF.replace("length 2", "length nan").as_bytes(),
        ));
        assert_eq!((l, c), (20, 13));
        assert!(m.contains("finite"), "{m}");
        let (_, _, m) = err_at(parse_asf(TINY_ASF.replace("dof rz", "dof rw").as_bytes()));
        assert!(m.contains("'rw'"), "{m}");
        let (_, _, m) = err_at(parse_asf(b"\x00\xff\xfe garbage\n"));
        assert!(m.contains("section"), "{m}");
        // An unknown section is skipped whole.
        let extra = TINY_ASF.replace(
            ":documentation",
            ":mystery\n  whatever 1 2 3\n:documentation",
        );
        assert!(parse_asf(extra.as_bytes()).is_ok());
        // CRLF and tabs.
        let crlf = TINY_ASF.replace('\n', "\r\n").replace("  ", "\t");
        assert_eq!(
            parse_asf(crlf.as_bytes()).unwrap(),
            parse_asf(TINY_ASF.as_bytes()).unwrap()
        );
    }

    #[test]
    fn bad_amc_is_located() {
        let asf = parse_asf(TINY_ASF.as_bytes()).unwrap();
        let o = AsfReadOptions::default();
        let (l, c, m) = err_at(parse_amc(&asf, b"1\nupper 1 2\n", o));
        assert_eq!((l, c), (2, 10));
        assert!(m.contains("3 dofs, found 2"), "{m}");
        let (l, c, m) = err_at(parse_amc(&asf, b"1\nupper 1 2 3 4\n", o));
        assert_eq!((l, c), (2, 13));
        assert!(m.contains("found 4"), "{m}");
        let (_, c, m) = err_at(parse_amc(&asf, b"1\nforearm 1\n", o));
        assert_eq!(c, 1);
        assert!(m.contains("'forearm'"), "{m}");
        let (_, c, m) = err_at(parse_amc(&asf, b"1\nupper 1 inf 3\n", o));
        assert_eq!(c, 9);
        assert!(m.contains("finite"), "{m}");
        let (_, _, m) = err_at(parse_amc(&asf, b"1\nupper 1 NaN 3\n", o));
        assert!(m.contains("finite"), "{m}");
        let (l, _, m) = err_at(parse_amc(&asf, b"1\n3\n", o));
        assert_eq!(l, 2);
        assert!(m.contains("expected frame number 2"), "{m}");
        let (_, _, m) = err_at(parse_amc(&asf, b":DEGREES\n", o));
        assert!(m.contains("no frames"), "{m}");
        let (_, _, m) = err_at(parse_amc(&asf, b"upper 1 2 3\n", o));
        assert!(m.contains("frame number before"), "{m}");
        let (_, _, m) = err_at(parse_amc(&asf, b"1\nlower 1\nlower 2\n", o));
        assert!(m.contains("twice"), "{m}");
        assert!(parse_amc(
            &asf,
            b"1\n",
            AsfReadOptions {
                unit: None,
                fps: Some(0.0)
            }
        )
        .is_err());
    }
}
