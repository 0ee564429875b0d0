//! The subject's proportions as unknowns of the sequence refinement `[O]`
//! (`ReconParams::fit_lengths`), beyond the book, which takes its bone
//! lengths as given (spec 02 §3.10).
//!
//! One camera cannot see the subject's size (every depth and length
//! scaled together projects the same), but it sees proportions: a rigid
//! bone seen over a clip in many orientations has one length that fits
//! every frame's foreshortening. So the rest offsets become unknowns
//! shared by every frame, left and right mirrored: each limb bone's and
//! the head's length along its rest direction, and the two trunk bodies'
//! shapes (the hips' offsets from the root, the shoulders' from the
//! chest, in all three axes; the spine's and neck's heights), 13 in all.
//! A gauge residual holds the standing height, a weak prior pulls each
//! unknown to the starting skeleton's, and each stays within
//! anthropometric bounds; the trunk's start is read from the 2D of the
//! frames facing the camera most ([`BoneLengths::start_trunk_from_image`]). The refinement solves for them with the
//! positions by a Schur complement on these few unknowns, so its
//! time-banded structure stays.
//!
//! Opt-in instead (`ReconParams::length_bound_rounds`): each bone's
//! length, each side its own, read off the clip's rays without choosing
//! a limb's roots ([`bone_bounds`], Taylor 2000's bound under
//! perspective), on a key triangle whose sides the 2D shows
//! ([`sided_trunk_from_image`]).

use crate::model::{j, BodyModel, RIGID_PAIRS};
use crate::ReconError;
use crate::Result;
use glam::DVec3;
use vbhas_motion::VBHAS16_PARENTS;

/// Unknowns: the hips' x (mirrored), y, z; the spine's y; thigh and
/// shank; the neck's y; the shoulders' x (mirrored), y, z; head, upper
/// arm, forearm.
pub(crate) const LENGTH_GROUPS: usize = 13;

/// A limb-like bone: its length along the rest direction.
const LENGTH: u8 = 0;
/// Along one axis, x mirrored for the right side.
const AXIS: [u8; 3] = [1, 2, 3];

/// Each unknown: its joints (left, then the mirrored right, if any), its
/// kind, and its bounds as shares of the standing height `[O]`: adult
/// segment lengths as fractions of height vary by well under ±30 %
/// about the mean (Winter, *Biomechanics and Motor Control of Human
/// Movement*, ch. 4); the trunk offsets' bounds are wider (skeletons put
/// their hip and shoulder joints differently: CMU's shoulders sit at the
/// neck's height, its neck base on the chest).
const UNKNOWNS: [(usize, Option<usize>, u8, f64, f64); LENGTH_GROUPS] = [
    (j::L_HIP, Some(j::R_HIP), AXIS[0], 0.02, 0.09),
    (j::L_HIP, Some(j::R_HIP), AXIS[1], -0.09, 0.0),
    (j::L_HIP, Some(j::R_HIP), AXIS[2], -0.05, 0.05),
    (j::CHEST, None, AXIS[1], 0.10, 0.25),
    (j::L_KNEE, Some(j::R_KNEE), LENGTH, 0.17, 0.31),
    (j::L_ANKLE, Some(j::R_ANKLE), LENGTH, 0.17, 0.31),
    (j::NECK, None, AXIS[1], 0.003, 0.15),
    (j::L_SHOULDER, Some(j::R_SHOULDER), AXIS[0], 0.06, 0.14),
    (j::L_SHOULDER, Some(j::R_SHOULDER), AXIS[1], 0.02, 0.15),
    (j::L_SHOULDER, Some(j::R_SHOULDER), AXIS[2], -0.05, 0.05),
    (j::HEAD, None, LENGTH, 0.08, 0.25),
    (j::L_ELBOW, Some(j::R_ELBOW), LENGTH, 0.13, 0.24),
    (j::L_WRIST, Some(j::R_WRIST), LENGTH, 0.10, 0.19),
];

/// Spread of the prior on each unknown `[O]`: weak, 2 % of the height
/// (3.5 cm at 1.75 m).
const PRIOR_SHARE: f64 = 0.02;

/// Where a depth offset of zero starts, a share of the height `[O]`.
const Z_KICK: f64 = 0.005;

/// Weight of the height gauge, per unit of relative height change: stiff,
/// so the size stays the starting skeleton's.
const GAUGE_WEIGHT: f64 = 1e4;

/// The unknowns and what the residuals need of them.
#[derive(Debug, Clone)]
pub(crate) struct BoneLengths {
    /// The starting skeleton's offsets (the root's and any joint no
    /// unknown moves keep theirs).
    base: [DVec3; 16],
    /// `∂ offset(k) / ∂ θ_g`.
    basis: [[DVec3; LENGTH_GROUPS]; 16],
    /// Whether joint k's offset is the unknowns' (else `base`).
    moved: [bool; 16],
    /// `∂ rest(j) / ∂ θ_g`: the sum of joint j's chain's basis.
    partial: [[DVec3; LENGTH_GROUPS]; 16],
    /// `∂ height / ∂ θ_g` over the starting height.
    height: [f64; LENGTH_GROUPS],
    /// The starting values, metres.
    start: [f64; LENGTH_GROUPS],
    /// Bounds, metres.
    lo: [f64; LENGTH_GROUPS],
    hi: [f64; LENGTH_GROUPS],
    /// `1 / σ` of the prior, per metre.
    prior: f64,
    /// The current unknowns, metres.
    pub(crate) scale: [f64; LENGTH_GROUPS],
}

impl BoneLengths {
    /// The unknowns at `model`'s offsets (a right side that is not the
    /// left's mirror starts at their mean).
    ///
    /// # Errors
    /// [`ReconError::Invalid`] when `model` has no standing height (head
    /// not above the ankles in its rest pose).
    pub(crate) fn new(model: &BodyModel) -> Result<BoneLengths> {
        let mut basis = [[DVec3::ZERO; LENGTH_GROUPS]; 16];
        let mut moved = [false; 16];
        let mut start = [0.0; LENGTH_GROUPS];
        for (g, &(l, r, kind, _, _)) in UNKNOWNS.iter().enumerate() {
            let sides = [(l, 1.0), (r.unwrap_or(l), -1.0)];
            let sides = &sides[..if r.is_some() { 2 } else { 1 }];
            let mut sum = 0.0;
            for &(k, mirror) in sides {
                let o = model.offsets[k];
                moved[k] = true;
                if kind == LENGTH {
                    basis[k][g] = o.normalize_or(DVec3::NEG_Y);
                    sum += o.length();
                } else {
                    let a = (kind - 1) as usize;
                    let sign = if a == 0 { mirror } else { 1.0 };
                    let mut e = DVec3::ZERO;
                    e[a] = sign;
                    basis[k][g] = e;
                    sum += sign * o[a];
                }
            }
            start[g] = sum / sides.len() as f64;
        }
        let start_at = start;
        let mut partial = [[DVec3::ZERO; LENGTH_GROUPS]; 16];
        for k in 1..16 {
            if let Some(p) = VBHAS16_PARENTS[k] {
                partial[k] = partial[p];
                for g in 0..LENGTH_GROUPS {
                    partial[k][g] += basis[k][g];
                }
            }
        }
        let up: [f64; LENGTH_GROUPS] =
            std::array::from_fn(|g| (partial[j::HEAD][g] - partial[j::L_ANKLE][g]).y);
        let h0: f64 = up.iter().zip(&start).map(|(u, s)| u * s).sum();
        if !(h0.is_finite() && h0 > 1e-3) {
            return Err(ReconError::invalid(
                "the skeleton's rest pose has no standing height (head above ankles along Y) to fit its proportions to",
            ));
        }
        // Every rigid distance is even in a depth offset of zero (the
        // default skeleton's hips and shoulders), so Gauss–Newton could
        // not move it: it starts a little forward (its sign is a mirror
        // the distances cannot tell).
        let mut scale = start_at;
        for (g, u) in UNKNOWNS.iter().enumerate() {
            if u.2 == AXIS[2] && scale[g].abs() < Z_KICK * h0 {
                scale[g] = Z_KICK * h0;
            }
        }
        Ok(BoneLengths {
            base: model.offsets,
            basis,
            moved,
            partial,
            height: up.map(|u| u / h0),
            start,
            lo: UNKNOWNS.map(|u| u.3 * h0),
            hi: UNKNOWNS.map(|u| u.4 * h0),
            prior: 1.0 / (PRIOR_SHARE * h0),
            scale,
        })
    }

    /// The model of the unknowns `scale`.
    pub(crate) fn model(&self, scale: &[f64; LENGTH_GROUPS]) -> Result<BodyModel> {
        BodyModel::from_offsets(std::array::from_fn(|k| {
            if self.moved[k] {
                (0..LENGTH_GROUPS)
                    .map(|g| self.basis[k][g] * scale[g])
                    .sum()
            } else {
                self.base[k]
            }
        }))
    }

    /// `∂ rigid_q / ∂ θ_g` of every pair of [`RIGID_PAIRS`] at `scale`.
    pub(crate) fn rigid_partials(
        &self,
        scale: &[f64; LENGTH_GROUPS],
    ) -> [[f64; LENGTH_GROUPS]; 21] {
        let rest = |jn: usize| -> DVec3 {
            (0..LENGTH_GROUPS)
                .map(|g| self.partial[jn][g] * scale[g])
                .sum()
        };
        RIGID_PAIRS.map(|(a, b)| {
            let v = rest(a) - rest(b);
            let len = v.length();
            if len < 1e-12 {
                return [0.0; LENGTH_GROUPS];
            }
            let u = v / len;
            std::array::from_fn(|g| u.dot(self.partial[a][g] - self.partial[b][g]))
        })
    }

    /// The prior's residuals (one per unknown, then the gauge) with their
    /// gradients.
    pub(crate) fn prior_residuals(
        &self,
        scale: &[f64; LENGTH_GROUPS],
    ) -> impl Iterator<Item = (f64, [f64; LENGTH_GROUPS])> + '_ {
        let gauge = (
            GAUGE_WEIGHT
                * (0..LENGTH_GROUPS)
                    .map(|g| self.height[g] * (scale[g] - self.start[g]))
                    .sum::<f64>(),
            self.height.map(|h| GAUGE_WEIGHT * h),
        );
        let at = *scale;
        (0..LENGTH_GROUPS)
            .map(move |g| {
                let mut grad = [0.0; LENGTH_GROUPS];
                grad[g] = self.prior;
                (self.prior * (at[g] - self.start[g]), grad)
            })
            .chain(std::iter::once(gauge))
    }

    /// The prior's cost `½Σr²` at `scale`.
    pub(crate) fn prior_cost(&self, scale: &[f64; LENGTH_GROUPS]) -> f64 {
        0.5 * self.prior_residuals(scale).map(|(r, _)| r * r).sum::<f64>()
    }

    /// `scale` held inside the bounds (a non-finite unknown: the start).
    pub(crate) fn clamp(&self, scale: [f64; LENGTH_GROUPS]) -> [f64; LENGTH_GROUPS] {
        std::array::from_fn(|g| {
            let s = scale[g];
            if s.is_finite() {
                s.clamp(self.lo[g].min(self.start[g]), self.hi[g].max(self.start[g]))
            } else {
                self.start[g]
            }
        })
    }
}

/// Share of the frames, those that face the camera most, whose 2D the
/// trunk's shape is read from `[O]`.
const FRONTAL_SHARE: f64 = 0.1;

/// What `read` finds in each of the frames that face the camera most:
/// the [`FRONTAL_SHARE`] of widest shoulders for their spine (chest over
/// root). `read` gets a joint's 2D (`p`, from its ray) and the image's
/// trunk axes: `up` the spine's direction, whichever way the camera holds
/// the body, `across` its normal (towards the left shoulder of an upright
/// body seen from the front) and `len` the spine's length. Empty when no
/// frame shows the trunk.
fn frontal_features<const N: usize>(
    obs: &crate::observe::Observations,
    read: impl Fn(
        &dyn Fn(usize) -> Option<glam::DVec2>,
        glam::DVec2,
        glam::DVec2,
        f64,
    ) -> Option<[f64; N]>,
) -> Vec<[f64; N]> {
    let mut frames: Vec<(f64, [f64; N])> = obs
        .rays
        .iter()
        .filter_map(|r| {
            let p = |k: usize| r[k].map(|x| x.truncate());
            let spine = p(j::CHEST)? - p(j::ROOT)?;
            let len = spine.length();
            if len.is_nan() || len <= 1e-9 {
                return None;
            }
            let up = spine / len;
            let across = glam::DVec2::new(-up.y, up.x);
            let width = (p(j::L_SHOULDER)? - p(j::R_SHOULDER)?).dot(across).abs();
            Some((width / len, read(&p, up, across, len)?))
        })
        .filter(|(s, v)| s.is_finite() && v.iter().all(|x| x.is_finite()))
        .collect();
    frames.sort_by(|a, b| b.0.total_cmp(&a.0));
    frames.truncate((frames.len() as f64 * FRONTAL_SHARE).ceil() as usize);
    frames.into_iter().map(|f| f.1).collect()
}

/// The median of feature `i` over `frames` (not empty).
fn median_of<const N: usize>(frames: &[[f64; N]], i: usize) -> f64 {
    let mut v: Vec<f64> = frames.iter().map(|f| f[i]).collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

impl BoneLengths {
    /// Starts the trunk's unknowns (the hips' and shoulders' offsets in the
    /// image plane, the neck's height) at the shape the 2D shows where the
    /// body faces the camera most: the frames of widest shoulders for
    /// their spine (chest over root), the trunk taken as parallel to the
    /// image there (its joints at one depth), each offset measured along
    /// the image's spine and across it, as a share of the spine, median
    /// over those frames. The lift on a trunk of the wrong shape tilts it
    /// in every frame; the refinement does not undo that. Nothing changes
    /// when no frame shows the trunk.
    pub(crate) fn start_trunk_from_image(&mut self, obs: &crate::observe::Observations) {
        // [hip x, hip y, neck y, shoulder x, shoulder y].
        let frames = frontal_features(obs, |p, up, across, len| {
            let (root, chest, neck) = (p(j::ROOT)?, p(j::CHEST)?, p(j::NECK)?);
            let (ls, rs, lh, rh) = (
                p(j::L_SHOULDER)?,
                p(j::R_SHOULDER)?,
                p(j::L_HIP)?,
                p(j::R_HIP)?,
            );
            Some([
                0.5 * (lh - rh).dot(across).abs() / len,
                (0.5 * (lh + rh) - root).dot(up) / len,
                (neck - chest).dot(up) / len,
                0.5 * (ls - rs).dot(across).abs() / len,
                (0.5 * (ls + rs) - chest).dot(up) / len,
            ])
        });
        if frames.is_empty() {
            return;
        }
        let spine = self.start[3];
        let mut scale = self.scale;
        for (i, g) in [0, 1, 6, 7, 8].into_iter().enumerate() {
            scale[g] = median_of(&frames, i) * spine;
        }
        self.scale = self.clamp(scale);
    }
}

/// A bone's bound is taken only where the clip turns it: its least
/// distance over the frames below this share of its greatest `[O]`. A
/// bone held at one angle to its rays (one frame, a still clip) says
/// nothing of its length beyond a lower bound.
const BOUND_MIN_SPREAD: f64 = 0.05;

/// Share of a bound's frames below the value taken as the bone's length
/// `[O]`: 1 is the greatest distance (exact 2D); below it, noise.
pub(crate) const BOUND_QUANTILE: f64 = 1.0;

/// Distance of `p` from the line through the optical centre along `ray`.
fn ray_distance(p: DVec3, ray: DVec3) -> f64 {
    p.cross(ray).length() / ray.length()
}

/// The bone's length from its frames' distances `d`, or `None` where the
/// clip does not turn it ([`BOUND_MIN_SPREAD`]), shows too few frames, or
/// the bone has no length (CMU's neck).
fn envelope(mut d: Vec<f64>, quantile: f64) -> Option<f64> {
    d.retain(|x| x.is_finite());
    if d.len() < 3 {
        return None;
    }
    d.sort_by(f64::total_cmp);
    let (lo, hi) = (d[0], d[d.len() - 1]);
    if hi < crate::solve::ZERO_BONE_M || hi - lo < BOUND_MIN_SPREAD * hi {
        return None;
    }
    let at = ((d.len() - 1) as f64 * quantile.clamp(0.0, 1.0)).round() as usize;
    Some(d[at])
}

/// The bones bounded, (child, parent, whether the parent is a limb's
/// middle joint or the neck, placed by either of its roots), in tree
/// order: each parent's own bound comes first.
const BOUNDED: [(usize, usize, bool); 13] = [
    (j::ROOT, j::CHEST, false),
    (j::L_HIP, j::ROOT, false),
    (j::R_HIP, j::ROOT, false),
    (j::NECK, j::CHEST, false),
    (j::HEAD, j::NECK, true),
    (j::L_ELBOW, j::L_SHOULDER, false),
    (j::R_ELBOW, j::R_SHOULDER, false),
    (j::L_WRIST, j::L_ELBOW, true),
    (j::R_WRIST, j::R_ELBOW, true),
    (j::L_KNEE, j::L_HIP, false),
    (j::R_KNEE, j::R_HIP, false),
    (j::L_ANKLE, j::L_KNEE, true),
    (j::R_ANKLE, j::R_KNEE, true),
];

/// Each bone's length from the clip's rays, independent of the roots
/// chosen for the limbs (Taylor 2000's principle, here under
/// perspective): with a joint's parent at `p` the child's ray passes `p`
/// at a distance `d ≤ L`, and `d = L` where the bone crosses the plane
/// across its ray, as a swinging limb does many times a clip, so `L` is
/// the upper envelope of `d` over the frames (`quantile`). The parent's
/// position is the lift's (`pts`) for the trunk's joints (the key
/// triangle's P3P, the root and hips) and, for a limb's middle joint
/// (elbow, knee) and the neck, either of its two ray–sphere roots from
/// its own parent at its bound, the one giving the smaller `d` (a lower
/// bound whichever the truth is, and the truth's where the joint is on
/// its near root). Lengths are in the lift's units (the key triangle's
/// size: P3P holds it). `None` where a bone's bound is not taken (a
/// still clip, a lost joint; [`envelope`]). The spine is the chest's
/// bone (child `CHEST`), the root's entry is `None`.
pub(crate) fn bone_bounds(
    obs: &crate::observe::Observations,
    pts: &[[DVec3; 16]],
    quantile: f64,
) -> [Option<f64>; 16] {
    let n = obs.len().min(pts.len());
    let mut out = [None; 16];
    for &(child, parent, via_roots) in &BOUNDED {
        // The bone's own slot: the spine is the chest's bone.
        let slot = if child == j::ROOT { j::CHEST } else { child };
        let grand = VBHAS16_PARENTS[parent].unwrap_or(parent);
        // A middle joint without a bound (CMU's neck has no length) is
        // the lift's.
        let parent_len = if via_roots { out[parent] } else { None };
        let d = (0..n)
            .filter_map(|k| {
                let ray = obs.rays[k][child]?;
                let from = match parent_len {
                    None => [pts[k][parent]; 2],
                    Some(len) => {
                        crate::ray_sphere::ray_sphere(obs.rays[k][parent]?, pts[k][grand], len, 0.0)
                            .candidates()
                    }
                };
                Some(ray_distance(from[0], ray).min(ray_distance(from[1], ray)))
            })
            .collect();
        out[slot] = envelope(d, quantile);
    }
    out
}

/// `model` with each bone of `bounds` (as [`bone_bounds`] gives them) at
/// its bound along its rest direction, scaled back to `model`'s standing
/// height (one camera sees no size), a bone held within `share_bounds`'s
/// anthropometric shares of the height. A bone without a bound keeps
/// `model`'s; each side keeps its own (a subject's sides differ by a few
/// per cent: 131_01's upper arms 0.240 and 0.252 m, and on a bone only
/// 0.5 % off the lift takes mirrors, `crates/recon/README.md`).
pub(crate) fn apply_bounds(model: &BodyModel, bounds: &[Option<f64>; 16]) -> Result<BodyModel> {
    let mut offsets = model.offsets;
    for (k, b) in bounds.iter().enumerate() {
        if let Some(len) = b {
            let dir = offsets[k].normalize_or(DVec3::NEG_Y);
            offsets[k] = dir * *len;
        }
    }
    let height = |o: &[DVec3; 16]| {
        (o[j::CHEST] + o[j::NECK] + o[j::HEAD] - o[j::L_HIP] - o[j::L_KNEE] - o[j::L_ANKLE]).y
    };
    let (h0, h) = (height(&model.offsets), height(&offsets));
    if !(h0.is_finite() && h.is_finite()) || h0 <= 1e-3 || h <= 1e-3 {
        return Ok(model.clone());
    }
    for o in &mut offsets {
        *o *= h0 / h;
    }
    // Anthropometric shares of the height for the limbs (the UNKNOWNS'
    // bounds): a bound outside them falls back to the model's bone.
    for &(l, r, kind, lo, hi) in &UNKNOWNS {
        if kind != LENGTH {
            continue;
        }
        for k in [Some(l), r].into_iter().flatten() {
            let len = offsets[k].length();
            if !(len >= lo * h0 && len <= hi * h0) {
                offsets[k] = model.offsets[k];
            }
        }
    }
    BodyModel::from_offsets(offsets)
}

/// `model` with each side's shoulder (from the chest) and hip (from the
/// root) at the offsets the 2D shows where the body faces the camera most,
/// each side its own: as [`BoneLengths::start_trunk_from_image`] (the
/// frames of widest shoulders for their spine, the trunk taken as parallel
/// to the image, median over them), in shares of the image's spine times
/// `model`'s spine, each offset's depth kept. The key triangle is the
/// scale every bound is read in and P3P holds it in every frame, so its
/// shape must be the subject's: an isosceles one on the truth's other
/// bones costs 102.8 / 72.7 / 80.2 mm PA-MPJPE on 131_01 / 131_03 / 01_01
/// (exact 2D, no f) where the truth's gives 12.8 / 2.1 / 36.7 after the
/// bounds (131_01's chest–shoulder sides are 0.191 and 0.177 m).
/// `model` as it is when no frame shows the trunk.
pub(crate) fn sided_trunk_from_image(
    obs: &crate::observe::Observations,
    model: &BodyModel,
) -> Result<BodyModel> {
    const SIDES: [(usize, usize); 4] = [
        (j::L_SHOULDER, j::CHEST),
        (j::R_SHOULDER, j::CHEST),
        (j::L_HIP, j::ROOT),
        (j::R_HIP, j::ROOT),
    ];
    // [across, up] of each of SIDES over the spine, in turn.
    let frames = frontal_features(obs, |p, up, across, len| {
        let mut v = [0.0; 8];
        for (i, &(c, par)) in SIDES.iter().enumerate() {
            let d = p(c)? - p(par)?;
            v[2 * i] = d.dot(across).abs() / len;
            v[2 * i + 1] = d.dot(up) / len;
        }
        Some(v)
    });
    if frames.is_empty() {
        return Ok(model.clone());
    }
    let spine = model.bone[j::CHEST];
    let mut offsets = model.offsets;
    for (i, &(c, _)) in SIDES.iter().enumerate() {
        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
        let (across, up) = (median_of(&frames, 2 * i), median_of(&frames, 2 * i + 1));
        offsets[c] = DVec3::new(sign * across * spine, up * spine, offsets[c].z);
    }
    BodyModel::from_offsets(offsets)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::observations;
    use crate::synth::{cmu_clip, scene};

    #[test]
    fn bounds_from_the_true_positions_are_the_true_bones() {
        // Exact 2D of 131_01 (whole, 249 frames) and its true positions in
        // the camera frame: every bound is a lower bound of its bone, and
        // each limb, the spine and the hips turn enough to reach it
        // (measured: within 0.8 % of every bone, most to 1e-4).
        let sc = scene(&cmu_clip("131_01.bvh", 10_000), 4.0, 0.0, 50.0).expect("scene");
        let (r, t) = sc.view.cam_from_world();
        let obs = observations(&sc.track, None, &sc.view).expect("observations");
        let pts: Vec<[DVec3; 16]> = sc.truth.iter().map(|p| p.map(|x| r * x + t)).collect();
        let b = bone_bounds(&obs, &pts, BOUND_QUANTILE);
        for &(child, _, _) in &BOUNDED {
            let k = if child == j::ROOT { j::CHEST } else { child };
            let truth = sc.model.bone[k];
            if truth < crate::solve::ZERO_BONE_M || k == j::HEAD {
                // CMU's neck (its base on the chest); the head, upright
                // all through a walk, turns less than BOUND_MIN_SPREAD.
                assert!(b[k].is_none(), "bone {k}: {:?}", b[k]);
                continue;
            }
            let Some(got) = b[k] else {
                panic!("bone {k} has no bound");
            };
            assert!(
                got <= truth * (1.0 + 1e-9) && got > truth * 0.99,
                "bone {k}: {got} against {truth}"
            );
        }
        // The model they make keeps its standing height and the truth's
        // proportions.
        let m = apply_bounds(&sc.model, &b).expect("model");
        for k in 1..16 {
            let (a, t) = (m.bone[k], sc.model.bone[k]);
            assert!(
                (a - t).abs() <= 0.01 * t + 1e-9,
                "bone {k}: {a} against {t}"
            );
        }
    }

    #[test]
    fn a_still_clip_keeps_the_given_bones() {
        // Every frame the same pose (and a single frame): no bone turns,
        // so none is bounded and the model comes back as it was, finite.
        let sc = scene(&cmu_clip("131_01.bvh", 30), 4.0, 0.0, 50.0).expect("scene");
        let (r, t) = sc.view.cam_from_world();
        let mut obs = observations(&sc.track, None, &sc.view).expect("observations");
        for k in 1..obs.len() {
            obs.rays[k] = obs.rays[0];
        }
        let pts = vec![sc.truth[0].map(|x| r * x + t); obs.len()];
        for frames in [obs.len(), 1] {
            let mut o = obs.clone();
            o.rays.truncate(frames);
            let b = bone_bounds(&o, &pts[..frames], BOUND_QUANTILE);
            assert!(b.iter().all(Option::is_none), "{b:?}");
            let m = apply_bounds(&sc.model, &b).expect("model");
            assert_eq!(m, sc.model);
        }
    }
}
