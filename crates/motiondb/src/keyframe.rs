//! Key-frame extraction by layered curve simplification (LCS) and
//! reconstruction of a motion from its key-frames.
//!
//! # Book
//! - §6.2.2.1, eq. (6-4): eight bone angles against the central bone
//!   Root → Chest ([`bone_angles`]); spec 06 §2.2.
//! - §6.2.2.2: candidate key-frames, the extrema of the bone-angle curves
//!   ([`candidates`]); spec 06 §2.3.
//! - §6.2.2.3, eq. (6-5): point-to-line distance in R⁸ ([`line_distance`]);
//!   spec 06 §2.4.
//! - §6.2.2.4: SCS and LCS, with the book's pseudocode as
//!   [`LcsMode::Book`] and the problem statement's guarantee as
//!   [`LcsMode::Strict`] (default; [`lcs`]); spec 06 §2.5.
//! - §6.2.3.4, Fig. 6.20, Table 6.2: adaptive extraction parameter δ for a
//!   target key-frame count ([`adaptive_delta`]); spec 06 §2.6.
//! - §6.2.3.5: reconstruction by interpolation ([`reconstruct`]), and our
//!   error measures ([`reconstruction_error`]); spec 06 §2.7.
//!
//! Bone angles ignore root position and heading and any twist of a limb
//! about the central bone (an arm raised forward or sideways gives the same
//! angle): spec 06 §2.2 keeps this limitation, and so do we.

use crate::error::{MotionDbError, Result};
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};
use vbhas_motion::{
    continuous_expmaps, fk_all, quat_from_expmap, world_positions, Channel, JointMap,
    LocalTransform, Motion,
};

/// The `kind` of a [`Keyframes`] document.
pub const KEYFRAMES_KIND: &str = "keyframes";
/// The version of a [`Keyframes`] document.
pub const KEYFRAMES_VERSION: u32 = 1;

/// The eight limb bones of eq. (6-4), as (upper, lower) vbhas16 joint
/// indices ([`vbhas_motion::VBHAS16_JOINTS`]), in spec 06 §2.2's order:
/// left upper arm, left forearm, right upper arm, right forearm, left thigh,
/// left shank, right thigh, right shank.
pub const BONES: [(usize, usize); 8] = [
    (7, 12),
    (12, 14),
    (8, 13),
    (13, 15),
    (1, 4),
    (4, 9),
    (2, 5),
    (5, 10),
];

/// The central bone, Root → Chest (vbhas16 indices).
pub const CENTRAL_BONE: (usize, usize) = (0, 3);

/// The fewest frames key-frame extraction accepts: first, last and one
/// frame between them.
pub const MIN_FRAMES: usize = 3;

/// One frame's feature: the eight bone angles in radians, each in [0, π].
pub type BoneAngles = [f64; 8];

/// The eight bone angles of eq. (6-4) in every frame.
///
/// Joints are found through `map`, or by the naming conventions
/// [`JointMap::detect`] knows; an unmappable skeleton is an error that lists
/// the joints it lacks. A bone of zero length (or a zero central bone)
/// gives the angle π/2, the angle of no information.
pub fn bone_angles(motion: &Motion, map: Option<&JointMap>) -> Result<Vec<BoneAngles>> {
    let map = &*JointMap::given_or_detected(&motion.skeleton, map)?;
    let nodes = motion.skeleton.joints.len();
    let world = fk_all(motion);
    Ok(world
        .chunks_exact(nodes.max(1))
        .map(|w| {
            let p = |j: usize| w[map.nodes[j]].position;
            let center = p(CENTRAL_BONE.1) - p(CENTRAL_BONE.0);
            BONES.map(|(a, b)| angle_between(p(b) - p(a), center))
        })
        .collect())
}

/// The angle between two vectors, with the cosine clamped to [−1, 1]; π/2
/// when either is zero.
fn angle_between(a: DVec3, b: DVec3) -> f64 {
    let l = a.length() * b.length();
    if l < 1e-300 {
        return std::f64::consts::FRAC_PI_2;
    }
    (a.dot(b) / l).clamp(-1.0, 1.0).acos()
}

/// Candidate key-frames (spec 06 §2.3): frames 0 and N−1, and every frame
/// where a bone-angle curve has a local extremum (`θ[i−1] < θ[i] ≥ θ[i+1]`,
/// or the mirror image), sorted. A plateau counts once, at its first frame.
pub fn candidates(features: &[BoneAngles]) -> Vec<usize> {
    let n = features.len();
    let mut out = Vec::new();
    if n == 0 {
        return out;
    }
    out.push(0);
    for i in 1..n.saturating_sub(1) {
        let extremum = (0..8).any(|k| {
            let (a, b, c) = (features[i - 1][k], features[i][k], features[i + 1][k]);
            (a < b && b >= c) || (a > b && b <= c)
        });
        if extremum {
            out.push(i);
        }
    }
    if n > 1 {
        out.push(n - 1);
    }
    out
}

/// Eq. (6-5): the distance from `x` to the infinite line through `a` and
/// `b` in R⁸, the radicand clamped at 0. When `a` and `b` (nearly) coincide
/// (‖b − a‖ < 1e-9), the distance to `a`.
pub fn line_distance(x: &BoneAngles, a: &BoneAngles, b: &BoneAngles) -> f64 {
    let (mut uu, mut uv, mut vv) = (0.0, 0.0, 0.0);
    for k in 0..8 {
        let u = b[k] - a[k];
        let v = x[k] - a[k];
        uu += u * u;
        uv += u * v;
        vv += v * v;
    }
    if uu.sqrt() < 1e-9 {
        return vv.sqrt();
    }
    (vv - uv * uv / uu).max(0.0).sqrt()
}

/// The frame of `frames` farthest from the chord `f[t]`–`f[b]` (the first
/// one on ties), with its ratio `d / ‖f[b] − f[t]‖` (spec 06 §2.4–2.5: for
/// a degenerate chord, +∞ when the distance exceeds 1e-9, else 0).
fn worst(
    f: &[BoneAngles],
    t: usize,
    b: usize,
    frames: impl Iterator<Item = usize>,
) -> Option<(usize, f64)> {
    let (a, e) = (&f[t], &f[b]);
    let mut u = [0.0; 8];
    let mut uu = 0.0;
    for k in 0..8 {
        u[k] = e[k] - a[k];
        uu += u[k] * u[k];
    }
    let chord = uu.sqrt();
    let degenerate = chord < 1e-9;
    let mut best: Option<(usize, f64)> = None;
    for i in frames {
        let x = &f[i];
        let (mut uv, mut vv) = (0.0, 0.0);
        for k in 0..8 {
            let v = x[k] - a[k];
            uv += u[k] * v;
            vv += v * v;
        }
        let d2 = if degenerate {
            vv
        } else {
            (vv - uv * uv / uu).max(0.0)
        };
        if best.is_none_or(|(_, bd)| d2 > bd) {
            best = Some((i, d2));
        }
    }
    best.map(|(i, d2)| {
        let d = d2.sqrt();
        let ratio = if degenerate {
            if d > 1e-9 {
                f64::INFINITY
            } else {
                0.0
            }
        } else {
            d / chord
        };
        (i, ratio)
    })
}

/// Which reading of the book's LCS to run (spec 06 §2.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LcsMode {
    /// The problem statement: when the candidates of an interval fit within
    /// δ, its other frames are checked too, so every frame of every
    /// key-frame interval has `ratio ≤ δ`. The default.
    #[default]
    Strict,
    /// The book's pseudocode literally: non-candidate frames are checked
    /// only in intervals that hold no candidate. Key-frame sets nest in δ.
    Book,
}

impl LcsMode {
    /// The name used on the command line and in documents.
    pub fn name(self) -> &'static str {
        match self {
            LcsMode::Strict => "strict",
            LcsMode::Book => "book",
        }
    }
}

/// Layered curve simplification (spec 06 §2.5, corrected pseudocode): the
/// sorted key-frames of `features` for extraction parameter `delta`, drawn
/// from `candidates` (the upper layer) as far as the mode allows. Frames 0
/// and N−1 are always key-frames; candidates outside the motion are
/// ignored. With candidates {0, N−1}, or every frame, this is SCS
/// (Douglas–Peucker on the ratio `d / chord`).
///
/// Promoting a lower-layer frame into the upper layer (Step 4) only ever
/// makes it an interval end, never an interior candidate, so the candidate
/// list is not changed here.
pub fn lcs(features: &[BoneAngles], candidates: &[usize], delta: f64, mode: LcsMode) -> Vec<usize> {
    let n = features.len();
    if n <= 2 {
        return (0..n).collect();
    }
    let mut cands: Vec<usize> = candidates.iter().copied().filter(|&c| c < n).collect();
    cands.sort_unstable();
    cands.dedup();
    const NOT_KEY: usize = usize::MAX;
    // next[i]: the key-frame after key-frame i (the book's `pair`), NOT_KEY
    // for a frame that is not one; frame N−1 points past the end.
    let mut next = vec![NOT_KEY; n];
    next[0] = n - 1;
    next[n - 1] = n;
    let mut t = 0;
    while t != n - 1 {
        let b = next[t];
        let lo = cands.partition_point(|&c| c <= t);
        let hi = cands.partition_point(|&c| c < b);
        let mut split = None;
        let mut lower = lo == hi;
        if lo < hi {
            if let Some((c, r)) = worst(features, t, b, cands[lo..hi].iter().copied()) {
                if r > delta {
                    split = Some(c);
                } else if mode == LcsMode::Strict {
                    lower = true;
                }
            }
        }
        if split.is_none() && lower {
            if let Some((f, r)) = worst(features, t, b, t + 1..b) {
                if r > delta {
                    split = Some(f);
                }
            }
        }
        match split {
            Some(s) => {
                next[s] = b;
                next[t] = s;
            }
            None => t = b,
        }
    }
    (0..n).filter(|&i| next[i] != NOT_KEY).collect()
}

/// Per frame, the eq. (6-5) distance (radians in R⁸) from its bone angles to
/// the chord of the key-frame interval it lies in; 0 at key-frames.
/// `keyframes` must be sorted and start at 0 and end at N−1.
pub fn frame_errors(features: &[BoneAngles], keyframes: &[usize]) -> Vec<f64> {
    let mut out = vec![0.0; features.len()];
    for w in keyframes.windows(2) {
        let (a, b) = (w[0], w[1]);
        for (i, o) in out.iter_mut().enumerate().take(b).skip(a + 1) {
            *o = line_distance(&features[i], &features[a], &features[b]);
        }
    }
    out
}

/// `count` key-frames spread evenly over `frames` frames (uniform sampling,
/// the book's baseline "US"): `round(i·(N−1)/(K−1))`, always including 0 and
/// N−1. `count` is clamped to [2, N] (or N when N < 2).
pub fn uniform_keyframes(frames: usize, count: usize) -> Vec<usize> {
    if frames <= 2 {
        return (0..frames).collect();
    }
    let k = count.clamp(2, frames);
    let mut out: Vec<usize> = (0..k)
        .map(|i| ((i as f64) * (frames - 1) as f64 / (k - 1) as f64).round() as usize)
        .collect();
    out.dedup();
    out
}

/// `f_inc(x) = sqrt(1 − (x − 1)²)`: speeds a rate up (spec 06 §2.6).
pub fn rate_up(x: f64) -> f64 {
    (1.0 - (x - 1.0) * (x - 1.0)).max(0.0).sqrt()
}

/// `f_dec(x) = 1 − sqrt(1 − x²)`: damps a rate (spec 06 §2.6), the inverse
/// of [`rate_up`].
pub fn rate_down(x: f64) -> f64 {
    1.0 - (1.0 - x * x).max(0.0).sqrt()
}

/// Starting values and limits of the adaptive δ loop (spec 06 §2.6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveParams {
    /// Initial δ (> 0).
    pub delta_init: f64,
    /// Initial increase rate, in (0, 1).
    pub inc_init: f64,
    /// Initial decrease rate, in (0, 1).
    pub dec_init: f64,
    /// Stop after this many reversals of direction (the book's 100).
    pub max_osc: usize,
    /// Stop after this many loops (ours, 1000).
    pub max_loops: usize,
}

impl Default for AdaptiveParams {
    fn default() -> Self {
        AdaptiveParams {
            delta_init: 0.5,
            inc_init: 0.5,
            dec_init: 0.5,
            max_osc: 100,
            max_loops: 1000,
        }
    }
}

/// One loop of the adaptive search: the δ tried, the count it gave, and the
/// rates in force when it was tried.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveStep {
    /// δ tried.
    pub delta: f64,
    /// Key-frames it gave.
    pub count: usize,
    /// Increase rate before this loop's update.
    pub inc: f64,
    /// Decrease rate before this loop's update.
    pub dec: f64,
}

/// What the adaptive δ loop ended with (Table 6.2's columns).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adaptive {
    /// The count asked for.
    pub desired: usize,
    /// Whether a δ giving exactly `desired` was found.
    pub converged: bool,
    /// The δ returned: the one that hit `desired`, else the first closest.
    pub delta: f64,
    /// The count that δ gives.
    pub count: usize,
    /// Loops run.
    pub loops: usize,
    /// Reversals of direction.
    pub oscillations: usize,
    /// Increase rate at the end.
    pub inc_final: f64,
    /// Decrease rate at the end.
    pub dec_final: f64,
    /// The parameters it started from.
    pub params: AdaptiveParams,
    /// Every loop, in order.
    pub trace: Vec<AdaptiveStep>,
}

/// The adaptive extraction parameter of §6.2.3.4 (spec 06 §2.6, update rule
/// reconstructed and checked against Table 6.2): adjusts δ until `count(δ)`
/// — the number of key-frames δ gives — equals `desired`.
///
/// Too many key-frames raise δ by `δ·(1 + inc)`, too few lower it by
/// `δ·(1 − dec)`; a rate is used first and then sped up ([`rate_up`]) while
/// the direction holds, and the previous direction's rate is damped
/// ([`rate_down`]) at a reversal. After `max_osc` reversals or `max_loops`
/// loops the first δ whose count came closest is returned.
pub fn adaptive_delta(
    desired: usize,
    params: &AdaptiveParams,
    mut count: impl FnMut(f64) -> usize,
) -> Adaptive {
    #[derive(PartialEq, Clone, Copy)]
    enum Dir {
        Up,
        Down,
    }
    let mut delta = params.delta_init;
    let (mut inc, mut dec) = (params.inc_init, params.dec_init);
    let mut prev: Option<Dir> = None;
    let (mut osc, mut loops) = (0, 0);
    let mut best: Option<(f64, usize)> = None;
    let mut trace = Vec::new();
    let converged = loop {
        loops += 1;
        let n = count(delta);
        trace.push(AdaptiveStep {
            delta,
            count: n,
            inc,
            dec,
        });
        if best.is_none_or(|(_, b)| n.abs_diff(desired) < b.abs_diff(desired)) {
            best = Some((delta, n));
        }
        if n == desired {
            break true;
        }
        let dir = if n > desired { Dir::Up } else { Dir::Down };
        if prev.is_some_and(|p| p != dir) {
            osc += 1;
            if osc >= params.max_osc {
                break false;
            }
        }
        delta = match dir {
            Dir::Up => delta * (1.0 + inc),
            Dir::Down => delta * (1.0 - dec),
        };
        match prev {
            Some(p) if p != dir => match p {
                Dir::Up => inc = rate_down(inc),
                Dir::Down => dec = rate_down(dec),
            },
            _ => match dir {
                Dir::Up => inc = rate_up(inc),
                Dir::Down => dec = rate_up(dec),
            },
        }
        prev = Some(dir);
        if loops >= params.max_loops {
            break false;
        }
    };
    let (delta, n) = best.unwrap_or((params.delta_init, 0));
    Adaptive {
        desired,
        converged,
        delta,
        count: n,
        loops,
        oscillations: osc,
        inc_final: inc,
        dec_final: dec,
        params: *params,
        trace,
    }
}

/// How many key-frames to extract.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// Exactly this many (adaptive δ), 2 ≤ K ≤ N.
    Count(usize),
    /// Compression ratio N / K (adaptive δ for K = max(2, round(N/R))),
    /// R ≥ 1.
    Ratio(f64),
    /// A fixed δ (≥ 0), no adaptation.
    Delta(f64),
}

impl Target {
    /// The key-frame count asked for in a motion of `frames` frames (`None`
    /// for a fixed δ). A count above the frame count, below 2, or a ratio
    /// below 1 or not finite is an error: clamping would hide a mistake.
    pub fn desired(self, frames: usize) -> Result<Option<usize>> {
        match self {
            Target::Count(k) if k < 2 => Err(MotionDbError::invalid(format!(
                "key-frame count must be at least 2 (first and last frame), found {k}"
            ))),
            Target::Count(k) if k > frames => Err(MotionDbError::invalid(format!(
                "key-frame count {k} is more than the motion's {frames} frames"
            ))),
            Target::Count(k) => Ok(Some(k)),
            Target::Ratio(r) if !(r.is_finite() && r >= 1.0) => Err(MotionDbError::invalid(
                format!("compression ratio must be a number ≥ 1, found {r}"),
            )),
            Target::Ratio(r) => Ok(Some(
                ((frames as f64 / r).round() as usize).clamp(2, frames),
            )),
            Target::Delta(d) if !(d.is_finite() && d >= 0.0) => Err(MotionDbError::invalid(
                format!("δ must be a finite number ≥ 0, found {d}"),
            )),
            Target::Delta(_) => Ok(None),
        }
    }
}

/// How [`extract_keyframes`] chooses key-frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum KeyframeMethod {
    /// Ours (`[O]`, [`crate::refine()`]): uniform sampling refined by moving
    /// key-frames to lower the estimated reconstruction error of the whole
    /// pose. The default.
    #[default]
    Refine,
    /// The book's layered curve simplification on the eight bone angles.
    Lcs,
}

impl KeyframeMethod {
    /// The name used on the command line and in documents.
    pub fn name(self) -> &'static str {
        match self {
            KeyframeMethod::Refine => "refine",
            KeyframeMethod::Lcs => "lcs",
        }
    }
}

/// Parameters of [`KeyframeMethod::Refine`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RefineParams {
    /// Most sweeps over the key-frames (it stops earlier when a sweep moves
    /// none).
    pub passes: usize,
    /// Farthest a key-frame moves in one step, in frames.
    pub radius: usize,
}

impl Default for RefineParams {
    fn default() -> Self {
        RefineParams {
            passes: 2,
            radius: 2,
        }
    }
}

/// Parameters of [`extract_keyframes`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KeyframeParams {
    /// Which method.
    pub method: KeyframeMethod,
    /// LCS reading ([`KeyframeMethod::Lcs`]).
    pub mode: LcsMode,
    /// Adaptive δ loop, for a count or ratio target ([`KeyframeMethod::Lcs`]).
    pub adaptive: AdaptiveParams,
    /// Refinement ([`KeyframeMethod::Refine`]).
    pub refine: RefineParams,
}

/// Where a [`Keyframes`] document's motion came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeyframeSource {
    /// Frames of the motion.
    pub frames: usize,
    /// Its frame rate.
    pub fps: f64,
    /// The naming that mapped its joints onto vbhas16 (`motionbuilder`,
    /// `cmu-asf`…, or `custom`).
    pub joint_map: String,
}

/// The `keyframes` document (DESIGN §4, docs/formats.md): key-frames of one
/// motion and how they were found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "KeyframesIn")]
pub struct Keyframes {
    /// The motion they belong to.
    pub source: KeyframeSource,
    /// The extraction method: `refine` or `lcs`.
    pub method: String,
    /// LCS reading used; absent for `refine`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<LcsMode>,
    /// The feature the curve is made of (`bone_angles_8` for LCS,
    /// `pose_expmaps` for refine).
    pub feature: String,
    /// δ used (LCS); absent for `refine`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delta: Option<f64>,
    /// Key-frames: sorted 0-based frame indices, first and last included.
    pub keyframes: Vec<usize>,
    /// Candidate key-frames (extrema of the bone-angle curves; empty for
    /// `refine`).
    pub candidates: Vec<usize>,
    /// Frames / key-frames.
    pub compression_ratio: f64,
    /// Per frame, 0 at key-frames. LCS: eq. (6-5) distance (radians) of its
    /// bone angles from the chord of its key-frame interval. Refine: the
    /// estimated error of its reconstruction, mm of joint position plus
    /// [`crate::ANGLE_WEIGHT`] × degrees of joint angle.
    pub error: Vec<f64>,
    /// The adaptive δ search, for a count or ratio target.
    pub adaptive: Option<Adaptive>,
}

/// What [`Keyframes`] reads: its fields plus the header (checked already by
/// [`Keyframes::from_json`]), so `deny_unknown_fields` still catches a
/// misspelt field.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct KeyframesIn {
    #[serde(default, rename = "vbhas")]
    _kind: Option<serde::de::IgnoredAny>,
    #[serde(default, rename = "version")]
    _version: Option<serde::de::IgnoredAny>,
    source: KeyframeSource,
    method: String,
    #[serde(default)]
    mode: Option<LcsMode>,
    feature: String,
    #[serde(default)]
    delta: Option<f64>,
    keyframes: Vec<usize>,
    candidates: Vec<usize>,
    compression_ratio: f64,
    error: Vec<f64>,
    #[serde(default)]
    adaptive: Option<Adaptive>,
}

impl From<KeyframesIn> for Keyframes {
    fn from(k: KeyframesIn) -> Self {
        Keyframes {
            source: k.source,
            method: k.method,
            mode: k.mode,
            feature: k.feature,
            delta: k.delta,
            keyframes: k.keyframes,
            candidates: k.candidates,
            compression_ratio: k.compression_ratio,
            error: k.error,
            adaptive: k.adaptive,
        }
    }
}

impl Keyframes {
    /// The document as JSON, header first.
    pub fn to_json(&self) -> Result<String> {
        Ok(vbhas_motion::write_document(
            self,
            KEYFRAMES_KIND,
            KEYFRAMES_VERSION,
        )?)
    }

    /// Reads a `keyframes` document, refusing another kind or version, and
    /// checks [`Keyframes::validate`].
    pub fn from_json(text: &[u8]) -> Result<Keyframes> {
        let k: Keyframes = vbhas_motion::read_document(text, KEYFRAMES_KIND, KEYFRAMES_VERSION)?;
        k.validate()?;
        Ok(k)
    }

    /// Checks the key-frames against the document's own frame count
    /// ([`check_keyframes`]) and one error per frame.
    pub fn validate(&self) -> Result<()> {
        check_keyframes(&self.keyframes, self.source.frames)?;
        if self.error.len() != self.source.frames {
            return Err(MotionDbError::invalid(format!(
                "{} per-frame errors for {} frames",
                self.error.len(),
                self.source.frames
            )));
        }
        Ok(())
    }

    /// Checks that this document belongs to a motion of `frames` frames.
    pub fn check_motion(&self, frames: usize) -> Result<()> {
        if self.source.frames != frames {
            return Err(MotionDbError::invalid(format!(
                "key-frames were made for a motion of {} frames, this one has {frames}",
                self.source.frames
            )));
        }
        check_keyframes(&self.keyframes, frames)
    }
}

/// Checks a key-frame list for a motion of `frames` frames: strictly
/// increasing, starting at 0 and ending at N−1.
pub fn check_keyframes(keyframes: &[usize], frames: usize) -> Result<()> {
    if frames == 0 {
        return Err(MotionDbError::invalid("motion has no frames"));
    }
    if keyframes.first() != Some(&0) || keyframes.last() != Some(&(frames - 1)) {
        return Err(MotionDbError::invalid(format!(
            "key-frames must start at frame 0 and end at the last frame {}, found {:?}…{:?}",
            frames - 1,
            keyframes.first(),
            keyframes.last()
        )));
    }
    if let Some(w) = keyframes.windows(2).find(|w| w[0] >= w[1]) {
        return Err(MotionDbError::invalid(format!(
            "key-frames must be strictly increasing, found {} then {}",
            w[0], w[1]
        )));
    }
    Ok(())
}

/// Refuses motions with fewer than [`MIN_FRAMES`] frames.
fn check_length(motion: &Motion) -> Result<()> {
    if motion.frames() < MIN_FRAMES {
        return Err(MotionDbError::TooShort {
            frames: motion.frames(),
            needed: MIN_FRAMES,
            what: "key-frame extraction".into(),
        });
    }
    Ok(())
}

/// Key-frames of a motion. [`KeyframeMethod::Refine`] (default): the requested
/// count, by refinement of uniform samples on the whole pose
/// ([`crate::refine()`]). [`KeyframeMethod::Lcs`]: LCS on its bone angles (spec 06
/// §2): the candidates, then a fixed δ or the adaptive search for a count.
///
/// Errors: fewer than [`MIN_FRAMES`] frames, an unmappable skeleton (the
/// error lists the joints; both methods record the vbhas16 mapping), a
/// count above the frame count or below 2, a bad ratio or δ, a δ target for
/// refine. A constant motion is no error: every δ gives its two ends, and a
/// larger count is reported as not converged (LCS).
pub fn extract_keyframes(
    motion: &Motion,
    map: Option<&JointMap>,
    target: Target,
    params: &KeyframeParams,
) -> Result<Keyframes> {
    check_length(motion)?;
    let map = &*JointMap::given_or_detected(&motion.skeleton, map)?;
    let n = motion.frames();
    let desired = target.desired(n)?;
    if params.method == KeyframeMethod::Refine {
        let Some(k) = desired else {
            return Err(MotionDbError::invalid(
                "a fixed δ applies to LCS only; give the refine method a count or a ratio",
            ));
        };
        let curve = crate::refine::pose_curve(motion, &uniform_keyframes(n, k))?;
        let (keyframes, error) =
            crate::refine::refine(&curve, k, params.refine.passes, params.refine.radius);
        return Ok(Keyframes {
            source: KeyframeSource {
                frames: n,
                fps: motion.fps(),
                joint_map: map.preset.clone(),
            },
            method: KeyframeMethod::Refine.name().into(),
            mode: None,
            feature: "pose_expmaps".into(),
            delta: None,
            compression_ratio: n as f64 / keyframes.len() as f64,
            error,
            keyframes,
            candidates: Vec::new(),
            adaptive: None,
        });
    }
    let features = bone_angles(motion, Some(map))?;
    let cands = candidates(&features);
    let (delta, adaptive) = match (target, desired) {
        (Target::Delta(d), _) => (d, None),
        (_, k) => {
            let k = k.unwrap_or(2);
            let a = adaptive_delta(k, &params.adaptive, |d| {
                lcs(&features, &cands, d, params.mode).len()
            });
            (a.delta, Some(a))
        }
    };
    let keyframes = lcs(&features, &cands, delta, params.mode);
    Ok(Keyframes {
        source: KeyframeSource {
            frames: n,
            fps: motion.fps(),
            joint_map: map.preset.clone(),
        },
        method: KeyframeMethod::Lcs.name().into(),
        mode: Some(params.mode),
        feature: "bone_angles_8".into(),
        delta: Some(delta),
        compression_ratio: n as f64 / keyframes.len() as f64,
        error: frame_errors(&features, &keyframes),
        keyframes,
        candidates: cands,
        adaptive,
    })
}

/// How [`reconstruct`] fills the frames between key-frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Interp {
    /// Slerp of rotations, linear root translation.
    Linear,
    /// Monotone cubic (Fritsch–Carlson PCHIP, the book's ref. 23) on
    /// continuous exponential maps of the rotations and on translations.
    #[default]
    Pchip,
}

/// Fritsch–Carlson slopes of the monotone cubic through `(xs, ys)`
/// (`xs` strictly increasing).
fn pchip_slopes(xs: &[f64], ys: &[f64]) -> Vec<f64> {
    let n = xs.len();
    if n < 2 {
        return vec![0.0; n];
    }
    let h: Vec<f64> = xs.windows(2).map(|w| w[1] - w[0]).collect();
    let s: Vec<f64> = (0..n - 1).map(|k| (ys[k + 1] - ys[k]) / h[k]).collect();
    if n == 2 {
        return vec![s[0], s[0]];
    }
    let mut d = vec![0.0; n];
    for k in 1..n - 1 {
        d[k] = interior_slope(h[k - 1], h[k], s[k - 1], s[k]);
    }
    d[0] = end_slope(h[0], h[1], s[0], s[1]);
    d[n - 1] = end_slope(h[n - 2], h[n - 3], s[n - 2], s[n - 3]);
    d
}

/// Fritsch–Carlson slope at an interior point, from the widths `h0`, `h1`
/// and secant slopes `s0`, `s1` of the intervals before and after it.
pub(crate) fn interior_slope(h0: f64, h1: f64, s0: f64, s1: f64) -> f64 {
    if s0 * s1 > 0.0 {
        let w1 = 2.0 * h1 + h0;
        let w2 = h1 + 2.0 * h0;
        (w1 + w2) / (w1 / s0 + w2 / s1)
    } else {
        0.0
    }
}

/// The shape-preserving end slope, from the end interval (`h0`, `s0`) and
/// the one next to it (`h1`, `s1`).
pub(crate) fn end_slope(h0: f64, h1: f64, s0: f64, s1: f64) -> f64 {
    let e = ((2.0 * h0 + h1) * s0 - h0 * s1) / (h0 + h1);
    if e * s0 <= 0.0 {
        0.0
    } else if s0 * s1 <= 0.0 && e.abs() > (3.0 * s0).abs() {
        3.0 * s0
    } else {
        e
    }
}

/// The cubic Hermite value at `x` in `[x0, x1]`.
pub(crate) fn hermite(x: f64, x0: f64, x1: f64, y0: f64, y1: f64, d0: f64, d1: f64) -> f64 {
    let h = x1 - x0;
    let t = (x - x0) / h;
    let (t2, t3) = (t * t, t * t * t);
    (2.0 * t3 - 3.0 * t2 + 1.0) * y0
        + (t3 - 2.0 * t2 + t) * h * d0
        + (-2.0 * t3 + 3.0 * t2) * y1
        + (t3 - t2) * h * d1
}

/// One interpolated channel set per node: values at key-frames and their
/// slopes.
struct Track {
    values: Vec<[f64; 3]>,
    slopes: Vec<[f64; 3]>,
}

fn track(xs: &[f64], values: Vec<[f64; 3]>) -> Track {
    let mut slopes = vec![[0.0; 3]; values.len()];
    for c in 0..3 {
        let ys: Vec<f64> = values.iter().map(|v| v[c]).collect();
        for (s, d) in slopes.iter_mut().zip(pchip_slopes(xs, &ys)) {
            s[c] = d;
        }
    }
    Track { values, slopes }
}

impl Track {
    fn at(&self, xs: &[f64], seg: usize, x: f64) -> DVec3 {
        let v: [f64; 3] = std::array::from_fn(|c| {
            hermite(
                x,
                xs[seg],
                xs[seg + 1],
                self.values[seg][c],
                self.values[seg + 1][c],
                self.slopes[seg][c],
                self.slopes[seg + 1][c],
            )
        });
        DVec3::from_array(v)
    }
}

/// Rebuilds a motion from the key-frames of `motion` (spec 06 §2.7): every
/// joint's local rotation at the key-frames interpolated (slerp, or PCHIP
/// on continuous exponential maps), position channels likewise (linear or
/// PCHIP). Key-frames keep their values exactly. Same skeleton, same frame
/// rate.
pub fn reconstruct(motion: &Motion, keyframes: &[usize], interp: Interp) -> Result<Motion> {
    let frames = motion.frames();
    check_keyframes(keyframes, frames)?;
    let nodes = motion.skeleton.joints.len();
    let key_poses: Vec<Vec<LocalTransform>> = keyframes
        .iter()
        .map(|&k| motion.local_transforms(k))
        .collect::<std::result::Result<_, _>>()?;
    let xs: Vec<f64> = keyframes.iter().map(|&k| k as f64).collect();
    // Per node, continuous exponential maps of its key rotations (relative
    // to the first key rotation), and translations, with PCHIP slopes.
    let (mut refs, mut rot_tracks, mut pos_tracks) = (Vec::new(), Vec::new(), Vec::new());
    if interp == Interp::Pchip {
        for j in 0..nodes {
            let qs: Vec<DQuat> = key_poses.iter().map(|p| p[j].rotation).collect();
            let reference = qs[0];
            let maps = continuous_expmaps(&qs, reference);
            refs.push(reference);
            rot_tracks.push(track(&xs, maps.iter().map(|v| v.to_array()).collect()));
            pos_tracks.push(track(
                &xs,
                key_poses
                    .iter()
                    .map(|p| p[j].translation.to_array())
                    .collect(),
            ));
        }
    }
    let mut out = motion.clone();
    let mut pose = vec![LocalTransform::default(); nodes];
    let mut seg = 0;
    for k in 0..frames {
        while seg + 2 < keyframes.len() && keyframes[seg + 1] <= k {
            seg += 1;
        }
        let (a, b) = (keyframes[seg], keyframes[seg + 1]);
        if k == a || k == b {
            continue; // key-frames keep the file's numbers
        }
        let x = k as f64;
        let w = (x - a as f64) / (b - a) as f64;
        for (j, p) in pose.iter_mut().enumerate() {
            *p = match interp {
                Interp::Linear => {
                    let (pa, pb) = (key_poses[seg][j], key_poses[seg + 1][j]);
                    LocalTransform {
                        translation: pa.translation.lerp(pb.translation, w),
                        rotation: pa.rotation.slerp(pb.rotation, w).normalize(),
                    }
                }
                Interp::Pchip => LocalTransform {
                    translation: pos_tracks[j].at(&xs, seg, x),
                    rotation: (refs[j] * quat_from_expmap(rot_tracks[j].at(&xs, seg, x)))
                        .normalize(),
                },
            };
        }
        out.set_local_transforms(k, &pose, k.checked_sub(1))?;
    }
    Ok(out)
}

/// Reconstruction error of `rebuilt` against `original` (spec 06 §2.7,
/// our measures).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReconstructionError {
    /// Mean distance between world joint positions (every joint, no end
    /// sites; forward kinematics of both motions), millimetres.
    pub position_mm: f64,
    /// Largest such distance, millimetres.
    pub position_max_mm: f64,
    /// Mean geodesic angle between local joint rotations (every joint with
    /// rotation channels), degrees.
    pub angle_deg: f64,
}

/// Compares two motions of one skeleton frame by frame.
pub fn reconstruction_error(original: &Motion, rebuilt: &Motion) -> Result<ReconstructionError> {
    let (fa, fb) = (original.frames(), rebuilt.frames());
    let joints = &original.skeleton.joints;
    if fa != fb || joints.len() != rebuilt.skeleton.joints.len() {
        return Err(MotionDbError::invalid(format!(
            "cannot compare a motion of {fa} frames and {} nodes with one of {fb} frames and {} nodes",
            joints.len(),
            rebuilt.skeleton.joints.len()
        )));
    }
    let nodes = joints.len();
    let rotating: Vec<usize> = (0..nodes)
        .filter(|&j| {
            joints[j]
                .channels
                .iter()
                .any(|c| matches!(c, Channel::Rotation(_)))
        })
        .collect();
    let real: Vec<usize> = (0..nodes).filter(|&j| !joints[j].end_site).collect();
    let (pa, pb) = (world_positions(original), world_positions(rebuilt));
    let (mut pos_sum, mut pos_max, mut ang_sum) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..fa {
        for &j in &real {
            let d = (pa[k * nodes + j] - pb[k * nodes + j]).length();
            pos_sum += d;
            pos_max = pos_max.max(d);
        }
        let (la, lb) = (original.local_transforms(k)?, rebuilt.local_transforms(k)?);
        for &j in &rotating {
            let dot = la[j].rotation.dot(lb[j].rotation).abs().min(1.0);
            ang_sum += 2.0 * dot.acos();
        }
    }
    let pos_n = (fa * real.len()).max(1) as f64;
    let ang_n = (fa * rotating.len()).max(1) as f64;
    Ok(ReconstructionError {
        position_mm: pos_sum / pos_n * 1000.0,
        position_max_mm: pos_max * 1000.0,
        angle_deg: (ang_sum / ang_n).to_degrees(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A curve in R⁸ from a function of the frame index.
    fn curve(n: usize, f: impl Fn(f64) -> [f64; 8]) -> Vec<BoneAngles> {
        (0..n).map(|i| f(i as f64)).collect()
    }

    fn wavy(n: usize) -> Vec<BoneAngles> {
        curve(n, |t| {
            std::array::from_fn(|k| 1.5 + (t * 0.05 * (k + 1) as f64).sin() * 0.4)
        })
    }

    #[test]
    fn line_distance_is_orthogonal_projection() {
        let a = [0.1, 0.2, 0.3, 0.0, 1.0, -1.0, 0.5, 0.25];
        let b = [1.0, -0.2, 0.7, 0.3, 0.0, 2.0, 0.5, 0.0];
        for x in [
            [0.3, 0.1, 0.9, -0.2, 0.4, 0.4, 0.1, 1.0],
            // beyond the segment end: the line, not the segment, counts
            [3.0, -1.0, 1.5, 0.9, -2.0, 8.0, 0.5, -0.5],
        ] {
            let u: Vec<f64> = (0..8).map(|k| b[k] - a[k]).collect();
            let v: Vec<f64> = (0..8).map(|k| x[k] - a[k]).collect();
            let t =
                (0..8).map(|k| u[k] * v[k]).sum::<f64>() / (0..8).map(|k| u[k] * u[k]).sum::<f64>();
            let d = (0..8)
                .map(|k| (v[k] - t * u[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!((line_distance(&x, &a, &b) - d).abs() < 1e-12);
        }
        // degenerate chord: the distance to the point
        let x = [1.0; 8];
        let d0: f64 = (0..8).map(|k| (x[k] - a[k]).powi(2)).sum::<f64>().sqrt();
        assert!((line_distance(&x, &a, &a) - d0).abs() < 1e-12);
    }

    #[test]
    fn lcs_reduces_to_scs_with_trivial_or_full_candidates() {
        let f = wavy(300);
        let all: Vec<usize> = (0..300).collect();
        for mode in [LcsMode::Strict, LcsMode::Book] {
            for delta in [0.01, 0.05, 0.2] {
                let ends = lcs(&f, &[0, 299], delta, mode);
                let full = lcs(&f, &all, delta, mode);
                assert_eq!(ends, full, "{mode:?} δ={delta}");
                assert!(ends.len() > 2);
            }
        }
    }

    #[test]
    fn strict_mode_bounds_every_frame_and_book_mode_nests() {
        let f = wavy(400);
        let c = candidates(&f);
        for delta in [0.02, 0.05, 0.1, 0.3] {
            let k = lcs(&f, &c, delta, LcsMode::Strict);
            for w in k.windows(2) {
                if let Some((_, r)) = worst(&f, w[0], w[1], w[0] + 1..w[1]) {
                    assert!(r <= delta, "ratio {r} > δ {delta}");
                }
            }
        }
        let grid: Vec<f64> = (1..=200).map(|i| i as f64 * 0.01).collect();
        let sets: Vec<Vec<usize>> = grid
            .iter()
            .map(|&d| lcs(&f, &c, d, LcsMode::Book))
            .collect();
        for w in sets.windows(2) {
            assert!(w[1].iter().all(|k| w[0].contains(k)), "book mode nests");
        }
    }

    #[test]
    fn candidates_are_extrema_and_ends() {
        let f = curve(50, |t| [(t * 0.3).sin(); 8]);
        let c = candidates(&f);
        assert_eq!(c[0], 0);
        assert_eq!(*c.last().unwrap(), 49);
        for &i in &c[1..c.len() - 1] {
            let (a, b, d) = (f[i - 1][0], f[i][0], f[i + 1][0]);
            assert!((a < b && b >= d) || (a > b && b <= d));
        }
        // sin(0.3 t) on 0..49 has extrema near t = 5.2, 15.7, 26.2, 36.7, 47.1
        assert_eq!(c.len(), 7);
    }

    /// Mock `count(δ)`: K*+1 below `lo`, K* on `[lo, hi]`, K*−1 above.
    fn replay(d0: f64, inc: f64, dec: f64, lo: f64, hi: f64) -> Adaptive {
        let params = AdaptiveParams {
            delta_init: d0,
            inc_init: inc,
            dec_init: dec,
            max_osc: 100,
            max_loops: 1000,
        };
        adaptive_delta(5, &params, |d| {
            if d < lo {
                6
            } else if d > hi {
                4
            } else {
                5
            }
        })
    }

    fn r4(x: f64) -> f64 {
        (x * 1e4).round() / 1e4
    }

    /// Table 6.2 rows 1–4 (spec 06 §2.10 K6), to 4 decimals.
    #[test]
    fn adaptive_delta_replays_table_6_2() {
        // (δ0, inc0, dec0, lo, hi, loops, osc, δ, inc, dec)
        let rows = [
            (
                100.0, 0.01, 0.01, 0.4966, 0.4980, 28, 8, 0.4970, 1.0, 0.1411,
            ),
            (0.01, 0.90, 0.90, 0.4847, 0.4857, 11, 2, 0.4852, 1.0, 0.5641),
            (
                1.0, 0.90, 0.01, 0.4145, 0.4153, 4, 0, 0.4149, 0.9000, 0.8729,
            ),
            (
                1.0, 0.01, 0.90, 0.2736, 0.2745, 16, 6, 0.2738, 0.9919, 0.5641,
            ),
        ];
        for (i, &(d0, inc, dec, lo, hi, loops, osc, delta, inc_f, dec_f)) in rows.iter().enumerate()
        {
            let a = replay(d0, inc, dec, lo, hi);
            let row = i + 1;
            assert!(a.converged, "row {row}");
            assert_eq!(a.loops, loops, "row {row} loops");
            assert_eq!(a.oscillations, osc, "row {row} oscillations");
            assert_eq!(r4(a.delta), delta, "row {row} δ {}", a.delta);
            assert_eq!(r4(a.inc_final), inc_f, "row {row} inc {}", a.inc_final);
            assert_eq!(r4(a.dec_final), dec_f, "row {row} dec {}", a.dec_final);
            // The book's "approaches 1": the ladder reaches 1.0 in f64 too
            // (spec 06 §2.6), so only the rounding is checked above.
        }
        // Row 2's δ trace.
        let a = replay(0.01, 0.9, 0.9, 0.4847, 0.4857);
        let trace: Vec<f64> = a.trace.iter().map(|s| r4(s.delta)).collect();
        assert_eq!(
            trace,
            [0.01, 0.019, 0.0379, 0.0758, 0.1516, 0.3032, 0.6065, 0.0606, 0.1213, 0.2426, 0.4852]
        );
    }

    #[test]
    fn rate_ladders_are_inverse() {
        let mut x = 0.01;
        let up: Vec<f64> = (0..4)
            .map(|_| {
                x = rate_up(x);
                r4(x)
            })
            .collect();
        assert_eq!(up, [0.1411, 0.5121, 0.8729, 0.9919]);
        for v in [0.1, 0.3, 0.7, 0.9] {
            assert!((rate_down(rate_up(v)) - v).abs() < 1e-9);
        }
    }

    #[test]
    fn pchip_is_monotone_and_interpolates() {
        let xs = [0.0, 1.0, 3.0, 4.0, 7.0];
        let ys = [0.0, 1.0, 1.0, 2.0, 5.0];
        let d = pchip_slopes(&xs, &ys);
        let mut prev = f64::NEG_INFINITY;
        for s in 0..4 {
            for i in 0..=20 {
                let x = xs[s] + (xs[s + 1] - xs[s]) * i as f64 / 20.0;
                let y = hermite(x, xs[s], xs[s + 1], ys[s], ys[s + 1], d[s], d[s + 1]);
                assert!(y >= prev - 1e-12);
                prev = y;
            }
        }
        assert_eq!(d[1], 0.0); // flat neighbour: no overshoot
    }

    #[test]
    fn uniform_keyframes_spread_evenly() {
        assert_eq!(uniform_keyframes(11, 3), [0, 5, 10]);
        assert_eq!(uniform_keyframes(5, 9), [0, 1, 2, 3, 4]);
        assert_eq!(uniform_keyframes(100, 1), [0, 99]);
    }

    #[test]
    fn targets_refuse_impossible_counts() {
        assert!(Target::Count(101).desired(100).is_err());
        assert!(Target::Count(1).desired(100).is_err());
        assert!(Target::Ratio(0.5).desired(100).is_err());
        assert!(Target::Delta(f64::NAN).desired(100).is_err());
        assert_eq!(Target::Ratio(10.0).desired(95).unwrap(), Some(10));
        assert_eq!(Target::Ratio(1000.0).desired(95).unwrap(), Some(2));
    }

    /// Spec 06 §2.10 K2 on the vbhas16 I-pose: limbs hanging down are at π
    /// to the central bone; an upper arm raised sideways is at π/2, and a
    /// knee bent 90° puts the shank at π/2.
    #[test]
    fn bone_angles_of_synthetic_poses() {
        use std::f64::consts::{FRAC_PI_2, PI};
        use vbhas_motion::{vbhas16_skeleton, Unit};
        let sk = vbhas16_skeleton(1.7, Unit::M).unwrap();
        let mut m = Motion::zeros(sk, 1.0 / 60.0, 2);
        let f = bone_angles(&m, None).unwrap();
        for a in f[0] {
            assert!((a - PI).abs() < 1e-9, "{:?}", f[0]);
        }
        let mut pose = m.local_transforms(1).unwrap();
        let at = |name: &str| m.skeleton.index_of(name).unwrap();
        pose[at("L_Shoulder")].rotation = DQuat::from_rotation_z(FRAC_PI_2);
        pose[at("R_Knee")].rotation = DQuat::from_rotation_x(FRAC_PI_2);
        m.set_local_transforms(1, &pose, None).unwrap();
        let f = bone_angles(&m, None).unwrap();
        assert!((f[1][0] - FRAC_PI_2).abs() < 1e-9, "upper arm {}", f[1][0]);
        assert!(
            (f[1][1] - FRAC_PI_2).abs() < 1e-9,
            "forearm follows {}",
            f[1][1]
        );
        assert!((f[1][7] - FRAC_PI_2).abs() < 1e-9, "shank {}", f[1][7]);
        assert!((f[1][6] - PI).abs() < 1e-9, "thigh stays {}", f[1][6]);
    }

    #[test]
    fn keyframes_document_round_trips_and_refuses_others() {
        let features = wavy(120);
        let c = candidates(&features);
        let k = lcs(&features, &c, 0.1, LcsMode::Strict);
        let doc = Keyframes {
            source: KeyframeSource {
                frames: 120,
                fps: 60.0,
                joint_map: "vbhas16".into(),
            },
            method: "lcs".into(),
            mode: Some(LcsMode::Strict),
            feature: "bone_angles_8".into(),
            delta: Some(0.1),
            compression_ratio: 120.0 / k.len() as f64,
            error: frame_errors(&features, &k),
            keyframes: k,
            candidates: c,
            adaptive: Some(adaptive_delta(6, &AdaptiveParams::default(), |d| {
                lcs(&features, &candidates(&features), d, LcsMode::Strict).len()
            })),
        };
        let text = doc.to_json().unwrap();
        assert!(text.starts_with("{\n  \"vbhas\": \"keyframes\",\n  \"version\": 1,"));
        assert_eq!(Keyframes::from_json(text.as_bytes()).unwrap(), doc);
        assert!(doc.check_motion(121).is_err());
        let misspelt = text.replacen("\"delta\"", "\"detla\"", 1);
        assert!(Keyframes::from_json(misspelt.as_bytes()).is_err());
        let other = text.replacen("\"keyframes\",", "\"segments\",", 1);
        let e = Keyframes::from_json(other.as_bytes())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("expected keyframes v1, found segments v1"),
            "{e}"
        );
        let mut bad = doc.clone();
        bad.keyframes = vec![0, 50, 50, 119];
        assert!(bad.validate().is_err());
    }
}
