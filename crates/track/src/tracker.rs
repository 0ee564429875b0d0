//! The tracker of book §2.1.2 (spec 02 §3.1–3.7): 15 morph-blocks, one per
//! bone, built from the 16 labelled joints of the seed frame and tracked
//! from the head down. The head block's anchor is free, searched on the
//! ring path around its Kalman prediction; every other block is anchored at
//! its parent's joint as tracked in the same frame, so only its angle and
//! length are searched; a thigh and its shank (and, on request, an upper
//! arm and its forearm) are searched as one chain \[O\]. Reliability and
//! interpolation are a post-pass ([`crate::reliability`]).

use crate::background::{background_sample, Background};
use crate::flow::{flow_checked, FlowParams, Pyramid};
use crate::frames::Frame;
use crate::kalman::{HeadKalman, KalmanParams};
use crate::morph_block::{
    compare, compare_within, grid_size, resample_patch, sample_block, Block, Patch, Reference,
    Score, SimilarityParams,
};
use crate::reliability::{finish, OcclusionInterp};
use crate::search::{angle_diff, predict_angle, predict_head_height, ring_search, LimbPredictor};
use crate::{Result, TrackError};
use glam::DVec2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use vbhas_motion::{pixel_in_image, Corrections, Labels, Track2d, VBHAS16_JOINTS};

use vbhas_motion::v16::*;

/// What kind of block a bone is: it sets the search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoneKind {
    /// The head: free anchor (the head point), Kalman-predicted.
    Head,
    /// Neck, trunk, shoulders, hips: anchored, `Δθ_torso`.
    Torso,
    /// Arms and legs: anchored, `Δθ_limb`.
    Limb,
}

/// One tracked bone: anchor joint, distal joint, the block's aspect `n/m`
/// (spec 02 §1.3 table \[O\]), its length as a fraction of the subject's
/// height (the same table), its kind and the bone its anchor hangs on.
#[derive(Debug, Clone, Copy)]
pub struct Bone {
    /// The anchor joint (the head point for the head block).
    pub anchor: usize,
    /// The distal joint.
    pub distal: usize,
    /// Block aspect `n/m`.
    pub aspect: f64,
    /// Length / subject height.
    pub height_fraction: f64,
    /// The search it gets.
    pub kind: BoneKind,
}

const fn bone(anchor: usize, distal: usize, aspect: f64, frac: f64, kind: BoneKind) -> Bone {
    Bone {
        anchor,
        distal,
        aspect,
        height_fraction: frac,
        kind,
    }
}

/// The 15 blocks in tracking order, "from top to bottom" \[B\] (spec 02
/// §3.2): head; neck→chest, chest→root; shoulders; upper arms, forearms;
/// hips; thighs, shanks. Every anchor is tracked before its block.
pub const BONES: [Bone; 15] = [
    bone(HEAD, NECK, 0.65, 0.160, BoneKind::Head),
    bone(NECK, CHEST, 1.6, 0.120, BoneKind::Torso),
    bone(CHEST, ROOT, 1.0, 0.170, BoneKind::Torso),
    bone(CHEST, L_SHOULDER, 0.4, 0.141, BoneKind::Torso),
    bone(CHEST, R_SHOULDER, 0.4, 0.141, BoneKind::Torso),
    bone(L_SHOULDER, L_ELBOW, 0.30, 0.186, BoneKind::Limb),
    bone(R_SHOULDER, R_ELBOW, 0.30, 0.186, BoneKind::Limb),
    bone(L_ELBOW, L_WRIST, 0.30, 0.146, BoneKind::Limb),
    bone(R_ELBOW, R_WRIST, 0.30, 0.146, BoneKind::Limb),
    bone(ROOT, L_HIP, 1.0, 0.0625, BoneKind::Torso),
    bone(ROOT, R_HIP, 1.0, 0.0625, BoneKind::Torso),
    bone(L_HIP, L_KNEE, 0.35, 0.240, BoneKind::Limb),
    bone(R_HIP, R_KNEE, 0.35, 0.240, BoneKind::Limb),
    bone(L_KNEE, L_ANKLE, 0.25, 0.245, BoneKind::Limb),
    bone(R_KNEE, R_ANKLE, 0.25, 0.245, BoneKind::Limb),
];

/// The bone whose block places joint `joint` (the head block places both
/// `Head` and `Neck`).
pub fn bone_of(joint: usize) -> usize {
    if joint == HEAD {
        return 0;
    }
    BONES
        .iter()
        .position(|b| b.distal == joint)
        .unwrap_or_default()
}

/// The length of every bone of [`BONES`] in `skeleton`'s rest pose (a
/// vbhas16 skeleton: every joint of [`VBHAS16_JOINTS`] by name). A bone
/// may have no length (a retargeted CMU chest sits on its neck): it is
/// not bounded.
///
/// # Errors
/// [`TrackError::Invalid`] naming a missing joint, or for fewer than 8
/// bones of some length.
pub fn bone_lengths_of(skeleton: &vbhas_motion::Skeleton) -> Result<[f64; 15]> {
    let rest = skeleton.rest_positions();
    let at = |j: usize| {
        let name = VBHAS16_JOINTS[j];
        skeleton
            .index_of(name)
            .map(|i| rest[i])
            .ok_or_else(|| TrackError::invalid(format!("the skeleton has no joint {name}")))
    };
    let mut out = [0.0; 15];
    for (o, b) in out.iter_mut().zip(&BONES) {
        *o = at(b.anchor)?.distance(at(b.distal)?);
    }
    if !out.iter().all(|v| v.is_finite()) || out.iter().filter(|v| **v > 0.0).count() < 8 {
        return Err(TrackError::invalid(
            "the skeleton's bones have no usable lengths",
        ));
    }
    Ok(out)
}

/// Most candidates of an upper limb block the chain search keeps: each
/// costs a search of the block below.
const MAX_CHAIN_K: usize = 16;

/// How much longer than its bone's scaled length a block may be: labels
/// off by 2 px and the head height's jitter [O].
const CAP_MARGIN: f64 = 0.1;

/// Every parameter of the tracker, with the defaults of spec 02 §7.4 (tags
/// as the spec: \[B\] the book, \[O\] ours).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackParams {
    /// Frames per second of the output document.
    pub fps: f64,
    /// The head's Kalman filter (§3.3).
    pub kalman: KalmanParams,
    /// The block similarity (§3.4).
    pub similarity: SimilarityParams,
    /// Colour-model blend `λ`: `M ← (1−λ)·M + λ·M_new` \[O\] (§3.4).
    pub lambda: f64,
    /// Head angle half-range `Δθ_head`, degrees \[O\].
    pub head_dtheta_deg: f64,
    /// Head length half-range `Δm = max(head_dm_min_px, head_dm_frac·h)`.
    pub head_dm_frac: f64,
    /// See `head_dm_frac`, px.
    pub head_dm_min_px: f64,
    /// Largest change of the predicted head height per frame (2-14 guard).
    pub head_max_change: f64,
    /// Bounds of the head block's length as fractions of its length on
    /// the seed frame \[O\]: the subject's depth may change by this much.
    pub head_scale: [f64; 2],
    /// Longest predicted step of the head per frame, in head-block lengths
    /// \[O\]: the Kalman prediction is shortened to it (velocity and
    /// acceleration with it).
    pub head_max_speed: f64,
    /// Bounds of the head search radius `R_max`, px \[O\].
    pub head_radius_px: [f64; 2],
    /// Trunk block angle half-range `Δθ_torso`, degrees \[O\].
    pub torso_dtheta_deg: f64,
    /// Limb block angle half-range `Δθ_limb`, degrees \[O\].
    pub limb_dtheta_deg: f64,
    /// Relative length half-range `δm` of trunk and limb blocks \[O\].
    pub dm_frac: f64,
    /// Shortest block, px \[O\].
    pub min_m_px: f64,
    /// Angle step of the fine search, degrees \[O\].
    pub theta_step_deg: f64,
    /// Coarse-to-fine \[O\]: the whole range is scanned every
    /// `coarse_theta_steps` angle steps and `coarse_m_steps` length steps,
    /// then the best is refined at single steps around it. 1 and 1 scan
    /// every candidate, as the spec's exhaustive search.
    pub coarse_theta_steps: usize,
    /// See `coarse_theta_steps`.
    pub coarse_m_steps: usize,
    /// The coarse pass compares on a grid this many times coarser along
    /// and across the block (cells of about this many px), the fine pass at
    /// the book's full resolution \[O\]: the coarse pass only picks where the
    /// fine one looks, and it is most of the work (1: full resolution).
    pub coarse_cell_px: usize,
    /// Limb angle predictor (§3.6).
    pub limb_predictor: LimbPredictor,
    /// Low reliability: `D > κ·D_ref` \[O\] (§3.7).
    pub kappa: f64,
    /// `D_ref` is the median `D` of the last this many reliable frames \[O\].
    pub ref_window: usize,
    /// Floor of `D_ref` \[O\] (normalized similarity).
    pub d_ref_floor: f64,
    /// Reliable frames a block needs in its history before any frame is
    /// judged low \[O\]: the seed's next frame alone matches its model too
    /// well to be the reference.
    pub min_history: usize,
    /// Longest low-reliability run that is interpolated, frames \[O\].
    pub max_gap: usize,
    /// What the interpolation fills (§3.7).
    pub occlusion_interp: OcclusionInterp,
    /// A candidate with fewer of its cells on the image is not a match; a
    /// block with no such candidate is lost \[O\].
    pub min_valid_fraction: f64,
    /// How far past its distal joint a block is compared, as a fraction of
    /// its length \[O\] (0 is the book's block).
    pub extend_frac: f64,
    /// A trunk or limb block whose best match is low-reliability is
    /// searched again over `θ̂ ± recover_dtheta_deg` and twice the length
    /// range \[O\]; 0 (the default) turns it off: on the rendered CMU clips
    /// of `tools/track_report.sh` it lowered PCK@10 (the wider fan finds
    /// the other leg or the background as often as the lost limb).
    pub recover_dtheta_deg: f64,
    /// Pull of the seed frame's colours on an adapted model \[O\]: after each
    /// λ blend, `M ← (1−μ)·M + μ·M_seed`, so adaptation follows shading but
    /// cannot drift onto the background or the other limb (0 is the book's
    /// free adaptation).
    pub seed_pull: f64,
    /// Weight of the angle prior of trunk and limb blocks \[O\]: a candidate
    /// `Δ` radians from the predicted angle costs `D + angle_prior·Δ²`, so of
    /// two near-equal matches the one that continues the motion wins (0 is
    /// the book's flat search).
    pub angle_prior: f64,
    /// Search each trunk and limb block's length up to (or down to) its
    /// length on the seed frame, rescaled by the head's height (2-13), as
    /// well as `δm` round its last length \[O\]: a limb that foreshortened
    /// (a kick towards the camera) can come back in one frame, and a block
    /// that shrank onto a patch of the limb's colour is not kept there by
    /// its own history (false: the book's `m_{t−1}·(1 ± δm)` only).
    pub seed_length_search: bool,
    /// Weight of the length prior of trunk and limb blocks \[O\]: a candidate
    /// of length `m` costs `length_prior·ln(m / m_seed)²` more, `m_seed`
    /// its seed length rescaled by the head's height (0: none). A bone's
    /// image changes length only by foreshortening and depth, so of two
    /// near-equal matches the one nearer the bone's length wins; without
    /// it a block shrinks onto a patch of its colour (5 px thighs on
    /// 131_03) and matches anywhere. 0.03 was the best of 0.01, 0.03, 0.1
    /// on `tools/track_report.sh`'s 131_01 and 131_03.
    pub length_prior: f64,
    /// The subject's bone lengths (any unit), per bone of [`BONES`], from a
    /// skeleton ([`bone_lengths_of`]; `vbhas track --skeleton`) \[O\]: a
    /// block may foreshorten but not grow past its bone's length at the
    /// seed's scale, rescaled by the head block's height as depth changes
    /// (2-13). Without a skeleton the body proportions of spec 02 §1.3
    /// bound it ([`Bone::height_fraction`]; never below the bone's length on
    /// the seed frame) at the nearest depth `head_scale` allows: a bound on
    /// the search's cost, not a tracked scale. Not a parameter file's field.
    #[serde(skip)]
    pub bone_lengths: Option<[f64; 15]>,
    /// The twin guard of left and right limb blocks \[O\]: when the two
    /// blocks' distal joints meet within this many block widths though
    /// their predictions did not, the one that moved further from its
    /// prediction is held there (0: off; see `State::guard_twins`).
    pub twin_merge: f64,
    /// Weight of the background cue of trunk and limb blocks \[O\]
    /// ([`Background`]): a candidate whose core lies on the static
    /// camera's background costs `background_weight · f` more, `f` the
    /// fraction of its core that reads as background (0: off, and no model
    /// is built). A bone whose seed block reads as background (the subject
    /// stood there through the sample) goes without it, and a clip with no
    /// static background (a moving camera) runs without it, with a warning.
    /// 0.03 was the best of 0.02, 0.03, 0.05, 0.1, 0.2, 0.5 on
    /// `tools/track_report.sh`'s clips (0.1 and over lowered PCK@10: the
    /// cue then outweighs `D` and a limb settles on any foreground, such as
    /// the trunk).
    pub background_weight: f64,
    /// Frames sampled, spread over the clip, for the background's median
    /// \[O\] (at least 3).
    pub background_frames: usize,
    /// The motion cue's prediction \[O\] (`flow.rs`): points along each
    /// limb bone (and trunk bone, without `flow_limbs_only`; at
    /// `flow_fractions` of its length from the anchor) are followed from the last frame by pyramidal Lucas–Kanade
    /// flow, and the circular mean of their angles round the tracked
    /// anchor replaces the mean-of-two angle prediction, the centre of the
    /// block's search and its angle prior; the block match still decides
    /// within the search. A bone none of whose points pass the flow's
    /// checks keeps the mean-of-two prediction. Off: it lowered PCK@10 on the
    /// report's 131 clips by about 0.1 (README, Tried).
    pub flow_predict: bool,
    /// Weight of the motion cue's cost term \[O\]: a candidate costs
    /// `flow_weight · min(1, (e / (flow_tol · m))²)` more, `e` the mean
    /// distance of its points at `flow_fractions` from where the flow put
    /// them, `m` its length (0: none). Bounded by the weight, so a much
    /// better match still wins. 0.03 (on the limbs, `flow_fb_px` 0.5)
    /// raised PCK@10 on every clip of `tools/track_report.sh`; with
    /// `flow_fb_px` 1 the 75 frames of `tests/track.rs` drifted to a mean
    /// of 6.1 px (4.5 without; README).
    pub flow_weight: f64,
    /// The distance, in block lengths, at which the cost term saturates.
    pub flow_tol: f64,
    /// Where along a bone its points are, fractions of its length.
    pub flow_fractions: Vec<f64>,
    /// A point whose flow back from the new frame lands further than this
    /// from where it started is not used (occlusion, a limb crossing
    /// another), px.
    pub flow_fb_px: f64,
    /// A point whose window's mean absolute luma residual after the flow
    /// is over this is not used (the patch was not found).
    pub flow_max_residual: f64,
    /// Whether the motion cue is the limbs' only (upper arms, forearms,
    /// thighs, shanks), not the trunk's blocks.
    pub flow_limbs_only: bool,
    /// Lucas–Kanade window half-size, px, at each pyramid level.
    pub flow_radius: usize,
    /// Pyramid levels of the flow (1: full resolution only).
    pub flow_levels: usize,
    /// The chain search of each limb \[O\] (pictorial structures on a
    /// chain of two blocks): the upper arm's (thigh's) `chain_k` best
    /// distinct candidates are kept, the forearm (shank) is searched from
    /// each one's distal joint, and the pair of least summed cost (`D` and
    /// the priors of both blocks) is taken, so that an elbow or a knee is
    /// judged by whether a forearm or a shank hangs from it. 0 or 1: each
    /// block alone, greedily, as the book does. 4, on the legs only
    /// (`chain_arms` false), raised PCK@10 on every clip of
    /// `tools/track_report.sh` and on the means over jitter seeds 7–9 of
    /// its 131 clips (README).
    pub chain_k: usize,
    /// Whether the arms are chained too, not only the legs: on 01_01 the
    /// chained arms lowered PCK@10 (0.3850 against 0.3885 greedy; README).
    pub chain_arms: bool,
    /// The chain search's candidates of the upper block are distinct: their
    /// distal joints lie at least this far apart, px.
    pub chain_min_px: f64,
    /// The length range's reach \[O\]: a limb block's range always reaches
    /// up to `(1 + length_reach)` times its seed length rescaled by the
    /// body's size against the seed's (the larger of the trunk's
    /// neck-to-root length and the head's depth, within `head_scale`), never
    /// past the bone's longest projection at that size (its seed-scale bound,
    /// `bone_lengths` or the body proportions, so rescaled), however far the
    /// block has shrunk; 0 (the default): the range is the last length's
    /// `δm` (and the seed length's, `seed_length_search`) only. 0.1 and 0.25
    /// lowered PCK@10 on the report's 131 clips: a block that may grow
    /// matches the next segment of the limb (README, Tried).
    pub length_reach: f64,
}

impl Default for TrackParams {
    fn default() -> Self {
        TrackParams {
            fps: 30.0,
            kalman: KalmanParams::default(),
            similarity: SimilarityParams::default(),
            lambda: 0.3,
            head_dtheta_deg: 10.0,
            head_dm_frac: 0.1,
            head_dm_min_px: 2.0,
            head_max_change: 0.2,
            head_scale: [0.5, 2.0],
            head_max_speed: 0.5,
            head_radius_px: [8.0, 40.0],
            torso_dtheta_deg: 15.0,
            limb_dtheta_deg: 30.0,
            dm_frac: 0.2,
            min_m_px: 3.0,
            theta_step_deg: 1.0,
            coarse_theta_steps: 3,
            coarse_m_steps: 2,
            coarse_cell_px: 2,
            limb_predictor: LimbPredictor::Mean,
            kappa: 1.5,
            ref_window: 10,
            d_ref_floor: 0.01,
            min_history: 3,
            max_gap: 15,
            occlusion_interp: OcclusionInterp::Subtree,
            min_valid_fraction: 0.5,
            extend_frac: 0.25,
            recover_dtheta_deg: 0.0,
            seed_pull: 0.3,
            angle_prior: 0.05,
            seed_length_search: true,
            length_prior: 0.03,
            bone_lengths: None,
            twin_merge: 1.0,
            background_weight: 0.03,
            background_frames: 30,
            flow_predict: false,
            flow_weight: 0.03,
            flow_tol: 0.25,
            flow_fractions: vec![0.5, 0.9],
            flow_fb_px: 0.5,
            flow_max_residual: 0.06,
            flow_limbs_only: true,
            flow_radius: 4,
            flow_levels: 3,
            chain_k: 4,
            chain_arms: false,
            chain_min_px: 5.0,
            length_reach: 0.0,
        }
    }
}

impl TrackParams {
    /// Whether the motion cue is on (its prediction or its cost term).
    fn flows(&self) -> bool {
        self.flow_predict || self.flow_weight > 0.0
    }

    /// The flow's settings of one point.
    fn flow_params(&self) -> FlowParams {
        FlowParams {
            radius: self.flow_radius,
            fb_max_px: self.flow_fb_px,
            max_residual: self.flow_max_residual,
            ..FlowParams::default()
        }
    }

    /// Checks that every parameter is usable (finite, positive where it
    /// must be).
    ///
    /// # Errors
    /// [`TrackError::Invalid`] naming the parameter.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("fps", self.fps),
            ("kalman.r_px2", self.kalman.r_px2),
            ("kalman.q", self.kalman.q),
            ("similarity.epsilon", self.similarity.epsilon),
            ("theta_step_deg", self.theta_step_deg),
            ("min_m_px", self.min_m_px),
            ("kappa", self.kappa),
            ("head_radius_px[1]", self.head_radius_px[1]),
            ("head_max_speed", self.head_max_speed),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(TrackError::invalid(format!(
                    "parameter {name} must be positive, found {v}"
                )));
            }
        }
        let non_negative = [
            ("head_dtheta_deg", self.head_dtheta_deg),
            ("torso_dtheta_deg", self.torso_dtheta_deg),
            ("limb_dtheta_deg", self.limb_dtheta_deg),
            ("dm_frac", self.dm_frac),
            ("head_dm_frac", self.head_dm_frac),
            ("head_dm_min_px", self.head_dm_min_px),
            ("head_max_change", self.head_max_change),
            ("d_ref_floor", self.d_ref_floor),
            ("extend_frac", self.extend_frac),
            ("recover_dtheta_deg", self.recover_dtheta_deg),
            ("angle_prior", self.angle_prior),
            ("length_prior", self.length_prior),
            ("twin_merge", self.twin_merge),
            ("background_weight", self.background_weight),
            ("flow_weight", self.flow_weight),
            ("flow_fb_px", self.flow_fb_px),
            ("flow_max_residual", self.flow_max_residual),
            ("chain_min_px", self.chain_min_px),
            ("length_reach", self.length_reach),
            ("head_radius_px[0]", self.head_radius_px[0]),
            ("similarity.w1", self.similarity.w1),
            ("similarity.w2", self.similarity.w2),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(TrackError::invalid(format!(
                    "parameter {name} must be finite and at least 0, found {v}"
                )));
            }
        }
        if !(0.0..=1.0).contains(&self.lambda)
            || !(0.0..=1.0).contains(&self.min_valid_fraction)
            || !(0.0..=1.0).contains(&self.seed_pull)
        {
            return Err(TrackError::invalid(
                "parameters lambda, min_valid_fraction and seed_pull must lie in [0, 1]",
            ));
        }
        if self.flows()
            && (!(self.flow_tol.is_finite() && self.flow_tol > 0.0)
                || self.flow_levels == 0
                || self.flow_fractions.is_empty()
                || self.flow_fractions.len() > MAX_FLOW_POINTS
                || self
                    .flow_fractions
                    .iter()
                    .any(|f| !(f.is_finite() && *f > 0.0 && *f <= 1.5)))
        {
            return Err(TrackError::invalid(
                "parameters flow_tol must be positive, flow_levels at least 1 and \
                 flow_fractions 1 to 4 values, each in (0, 1.5]",
            ));
        }
        if self.chain_k > MAX_CHAIN_K {
            return Err(TrackError::invalid(format!(
                "parameter chain_k must be at most {MAX_CHAIN_K}, found {}",
                self.chain_k
            )));
        }
        if self.background_weight > 0.0 && self.background_frames < 3 {
            return Err(TrackError::invalid(
                "parameter background_frames must be at least 3",
            ));
        }
        if self.coarse_theta_steps == 0
            || self.coarse_m_steps == 0
            || self.ref_window == 0
            || !(1..=8).contains(&self.coarse_cell_px)
        {
            return Err(TrackError::invalid(
                "parameters coarse_theta_steps, coarse_m_steps and ref_window must be at least 1, coarse_cell_px 1 to 8",
            ));
        }
        // The search grid must stay small: a step of 1e-9 degrees would
        // ask for billions of candidates.
        let steps = |half: f64| half / self.theta_step_deg;
        if steps(
            self.head_dtheta_deg
                .max(self.torso_dtheta_deg)
                .max(self.limb_dtheta_deg),
        ) > 720.0
        {
            return Err(TrackError::invalid(
                "theta_step_deg is too small for the angle ranges (over 720 steps each side)",
            ));
        }
        if let Some(l) = &self.bone_lengths {
            if !l.iter().all(|v| v.is_finite() && *v >= 0.0) || l.iter().all(|v| *v == 0.0) {
                return Err(TrackError::invalid(
                    "the skeleton's bone lengths must be finite, at least 0, and not all 0",
                ));
            }
        }
        let [lo, hi] = self.head_scale;
        if !(lo > 0.0 && lo <= hi && hi.is_finite()) {
            return Err(TrackError::invalid(
                "head_scale must be [lo, hi] with 0 < lo ≤ hi",
            ));
        }
        if self.head_radius_px[0] > self.head_radius_px[1] || self.head_radius_px[1] > 200.0 {
            return Err(TrackError::invalid(
                "head_radius_px must be [lo, hi] with lo ≤ hi ≤ 200",
            ));
        }
        Ok(())
    }
}

/// The joints a track starts from: all 16, on one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Seed {
    /// The frame the pixels are on (0-based).
    pub frame: usize,
    /// Pixel of each joint of [`VBHAS16_JOINTS`].
    pub joints: [DVec2; 16],
    /// The image size the pixels were given for, when known.
    pub image_size: Option<[u32; 2]>,
}

impl Seed {
    /// The seed of a `labels` document: every vbhas16 joint must be
    /// labelled (the missing ones are named), and no other name may appear.
    ///
    /// # Errors
    /// [`TrackError::MissingJoints`], [`TrackError::Invalid`] for an
    /// unknown joint name.
    pub fn from_labels(labels: &Labels) -> Result<Seed> {
        if let Some(name) = labels
            .joints
            .keys()
            .find(|n| !VBHAS16_JOINTS.contains(&n.as_str()))
        {
            return Err(TrackError::invalid(format!(
                "unknown joint '{name}' in the labels; expected the vbhas16 joints {}",
                VBHAS16_JOINTS.join(", ")
            )));
        }
        let missing: Vec<String> = VBHAS16_JOINTS
            .iter()
            .filter(|n| !labels.joints.contains_key(**n))
            .map(|n| n.to_string())
            .collect();
        if !missing.is_empty() {
            return Err(TrackError::MissingJoints { missing });
        }
        let joints = std::array::from_fn(|i| {
            let p = labels.joints[VBHAS16_JOINTS[i]];
            DVec2::new(p[0], p[1])
        });
        Ok(Seed {
            frame: labels.frame,
            joints,
            image_size: Some(labels.image_size),
        })
    }

    /// The seed of a `track2d` document: its first frame, of camera
    /// `camera` (or the first camera), as `labels` on frame `first_frame`.
    ///
    /// # Errors
    /// [`TrackError::MissingJoints`] for joints absent or lost there;
    /// [`TrackError::Invalid`] for an unknown camera or an empty track.
    pub fn from_track2d(track: &Track2d, camera: Option<&str>) -> Result<Seed> {
        let cam = match camera {
            Some(name) => track.camera(name).ok_or_else(|| {
                TrackError::invalid(format!("the track2d has no camera named '{name}'"))
            })?,
            None => track
                .cameras
                .first()
                .ok_or_else(|| TrackError::invalid("the track2d has no cameras"))?,
        };
        let frame = cam
            .frames
            .first()
            .ok_or_else(|| TrackError::invalid("the track2d has no frames"))?;
        let mut missing = Vec::new();
        let mut joints = [DVec2::ZERO; 16];
        for (i, name) in VBHAS16_JOINTS.iter().enumerate() {
            match track.joint_index(name).and_then(|k| frame.px[k]) {
                Some(p) => joints[i] = DVec2::new(p[0], p[1]),
                None => missing.push(name.to_string()),
            }
        }
        if !missing.is_empty() {
            return Err(TrackError::MissingJoints { missing });
        }
        Ok(Seed {
            frame: track.first_frame,
            joints,
            image_size: cam.image_size,
        })
    }

    /// Checks the seed against the frames: its frame exists, its image size
    /// (if given) is theirs, and every joint lies on the image (those off
    /// it are named).
    ///
    /// # Errors
    /// [`TrackError::Frame`] or [`TrackError::Invalid`].
    pub fn check(&self, frames: usize, size: [u32; 2]) -> Result<()> {
        if self.frame >= frames {
            return Err(TrackError::invalid(format!(
                "the labels are on frame {}, but there are {frames} frames",
                self.frame
            )));
        }
        if let Some(s) = self.image_size.filter(|s| *s != size) {
            return Err(TrackError::invalid(format!(
                "the labels are for a {}x{} image, the frames are {}x{}",
                s[0], s[1], size[0], size[1]
            )));
        }
        let outside: Vec<String> = self
            .joints
            .iter()
            .zip(VBHAS16_JOINTS)
            .filter(|(p, _)| !(p.is_finite() && pixel_in_image([p.x, p.y], size)))
            .map(|(p, n)| format!("{n} at ({}, {})", p.x, p.y))
            .collect();
        if !outside.is_empty() {
            return Err(TrackError::Frame {
                frame: self.frame,
                message: format!(
                    "labels outside the {}x{} image: {}",
                    size[0],
                    size[1],
                    outside.join(", ")
                ),
            });
        }
        Ok(())
    }
}

/// A user correction: joint `joint` is at `px` on frame `frame`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// 0-based frame.
    pub frame: usize,
    /// Index into [`VBHAS16_JOINTS`].
    pub joint: usize,
    /// The pixel.
    pub px: DVec2,
}

/// The fixes of a `corrections` document, checked against the frames.
///
/// # Errors
/// [`TrackError::Frame`] for an unknown joint, a frame past the end or a
/// pixel off the image.
pub fn fixes_from(corrections: &Corrections, frames: usize, size: [u32; 2]) -> Result<Vec<Fix>> {
    corrections
        .corrections
        .iter()
        .map(|c| {
            let bad = |message: String| TrackError::Frame {
                frame: c.frame,
                message,
            };
            let joint = VBHAS16_JOINTS
                .iter()
                .position(|n| *n == c.joint)
                .ok_or_else(|| {
                    bad(format!(
                        "correction of unknown joint '{}'; expected a vbhas16 joint",
                        c.joint
                    ))
                })?;
            if c.frame >= frames {
                return Err(bad(format!(
                    "correction of {} past the last frame ({} frames)",
                    c.joint, frames
                )));
            }
            if !pixel_in_image([c.x, c.y], size) {
                return Err(bad(format!(
                    "correction of {} at ({}, {}) lies off the {}x{} image",
                    c.joint, c.x, c.y, size[0], size[1]
                )));
            }
            Ok(Fix {
                frame: c.frame,
                joint,
                px: DVec2::new(c.x, c.y),
            })
        })
        .collect()
}

/// What the tracker found for one block in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockRecord {
    /// The matched block (the last known one when lost).
    pub block: Block,
    /// Its dissimilarity `D` to the colour model (0 on the seed frame).
    pub d: f64,
    /// The reference `D_ref` it was judged against (`None` before any
    /// reliable history).
    pub d_ref: Option<f64>,
    /// Low reliability: `D > κ·D_ref`.
    pub low: bool,
    /// No match (off the image, or its anchor is lost).
    pub lost: bool,
    /// Set by the seed or a user correction, not searched.
    pub fixed: bool,
}

impl BlockRecord {
    /// The reliability in `[0, 1]`: `min(1, D_ref / D)` (1 on fixed and
    /// seed frames, 0 when lost); low reliability is below `1/κ`.
    pub fn reliability(&self) -> f64 {
        if self.lost {
            return 0.0;
        }
        if self.fixed {
            return 1.0;
        }
        match self.d_ref {
            Some(r) if self.d > r => (r / self.d).clamp(0.0, 1.0),
            _ => 1.0,
        }
    }
}

/// A run of frames a user should look at: low reliability that could not
/// be interpolated (too long, or touching the start or end of the clip).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlaggedRun {
    /// The joint.
    pub joint: String,
    /// First frame of the run.
    pub start: usize,
    /// One past its last frame.
    pub end: usize,
    /// Why it was not interpolated: `too_long`, `at_start`, `at_end`.
    pub reason: &'static str,
}

/// The result of a track: the `track2d` document and what lies behind it.
#[derive(Debug, Clone)]
pub struct Tracked {
    /// The joints per frame (one camera, `cam0`).
    pub track2d: Track2d,
    /// Per frame, per bone of [`BONES`]: the block as tracked.
    pub blocks: Vec<Vec<BlockRecord>>,
    /// Low-reliability runs left for the user.
    pub flagged: Vec<FlaggedRun>,
    /// What the user should know of how the track ran (a cue left off and
    /// why).
    pub warnings: Vec<String>,
}

/// A bone's colour model: an RGB patch at its own grid, the size of the
/// block it was taken from (spec 02 §3.4 "colour model update").
#[derive(Debug, Clone)]
struct Model {
    patch: Patch,
    size: (f64, f64),
}

impl Model {
    /// The colours of `block` grown by `ext` past its distal joint.
    fn take(frame: &Frame, block: &Block, ext: f64) -> Model {
        let block = &extended(block, ext);
        let (rows, cols) = grid_size((block.m, block.n), (block.m, block.n));
        Model {
            patch: sample_block(frame, block, rows, cols),
            size: (block.m, block.n),
        }
    }

    /// `M ← (1−λ)·M_old + λ·M_new` on the new block's grid, then
    /// `M ← (1−μ)·M + μ·M_seed` (`seed_pull`).
    fn blend(
        &mut self,
        frame: &Frame,
        block: &Block,
        lambda: f64,
        ext: f64,
        seed: &Model,
        mu: f64,
    ) {
        let new = Model::take(frame, block, ext);
        let old = resample_patch(&self.patch, new.patch.rows, new.patch.cols);
        let mixed = mix(&old, &new.patch, lambda as f32);
        self.patch = if mu > 0.0 {
            let s = resample_patch(&seed.patch, new.patch.rows, new.patch.cols);
            mix(&mixed, &s, mu as f32)
        } else {
            mixed
        };
        self.size = new.size;
    }
}

/// `(1−l)·a + l·b` cell by cell (a cell off the image in one takes the
/// other's colour).
fn mix(a: &Patch, b: &Patch, l: f32) -> Patch {
    let cells = a
        .cells
        .iter()
        .zip(&b.cells)
        .map(|(o, n)| match (o, n) {
            (Some(o), Some(n)) => Some(std::array::from_fn(|k| (1.0 - l) * o[k] + l * n[k])),
            (Some(c), None) | (None, Some(c)) => Some(*c),
            (None, None) => None,
        })
        .collect();
    Patch { cells, ..*b }
}

#[derive(Debug, Clone)]
struct BoneState {
    block: Block,
    /// The angle one frame before `block`'s.
    prev_theta: Option<f64>,
    /// The head length one frame before `block`'s (head only).
    prev_m: Option<f64>,
    model: Model,
    /// The colours on the seed (or last corrected) frame.
    seed_model: Model,
    /// The block's length on the seed (or last corrected) frame, at the
    /// seed's depth.
    seed_m: f64,
    aspect: f64,
    history: VecDeque<f64>,
    /// Consecutive low-reliability frames up to now.
    low_run: usize,
}

impl BoneState {
    /// Starts the bone again from its current block, as on a seed frame
    /// \[O\]: the colour model and the seed's colours and length are taken
    /// from `frame`, and the angle and length history (the predictors'
    /// memory) and the reliability history are dropped. Without this a
    /// correction kept the angles of the wrong frames before it, so the
    /// mean-of-two prediction (and the angle prior round it) pulled the
    /// block halfway back to where it had been lost, and the reference
    /// `D_ref` of wrong matches judged the corrected one.
    fn reanchor(&mut self, frame: &Frame, depth: f64, params: &TrackParams) {
        self.model = Model::take(frame, &self.block, params.extend_frac);
        self.seed_model = self.model.clone();
        self.seed_m = self.block.m / depth;
        self.prev_theta = None;
        self.prev_m = None;
        self.history.clear();
        self.low_run = 0;
    }
}

/// The tracker between frames.
#[derive(Debug, Clone)]
struct State {
    bones: Vec<BoneState>,
    /// Longest block per bone at the seed's head height, px
    /// ([`seed_caps`]; 0: not bounded).
    caps: [f64; 15],
    /// The head block's length on the seed frame.
    head_m0: f64,
    /// The trunk's neck-to-root length on the seed frame.
    trunk0: f64,
    kalman: HeadKalman,
    head_lost: bool,
    /// Per bone: whether the background cue applies ([`State::new`]).
    background: [bool; 15],
    /// The last frame's pyramid, for the motion cue (`None`: off).
    prev: Option<Pyramid>,
}

/// Everything one frame's search needs but the state.
struct Ctx<'a> {
    params: &'a TrackParams,
    frame: &'a Frame,
    background: Option<&'a Background>,
    /// The last frame's and this frame's pyramids, with the motion cue.
    flow: Option<(&'a Pyramid, &'a Pyramid)>,
}

/// A scored candidate: the candidate, its score and its cost (`D` and
/// what the priors and cues add).
type Match = (Cand, Score, f64);

/// A candidate (angle, length) of an anchored block.
#[derive(Debug, Clone, Copy)]
struct Cand {
    anchor: DVec2,
    theta: f64,
    m: f64,
}

impl Ctx<'_> {
    /// Where the points of the last frame's `block` at `flow_fractions`
    /// went in this frame, those that pass the flow's checks (none without
    /// the motion cue).
    fn flowed(&self, block: &Block) -> Vec<(f64, DVec2)> {
        let Some((prev, next)) = self.flow else {
            return Vec::new();
        };
        let fp = self.params.flow_params();
        let e = block.axis();
        self.params
            .flow_fractions
            .iter()
            .filter_map(|&f| {
                let p = block.anchor + f * block.m * e;
                flow_checked(prev, next, p, &fp).map(|q| (f, q))
            })
            .collect()
    }

    /// Scores every candidate against `model` (in parallel, in order),
    /// abandoning those whose cost must exceed `best` ([`compare_within`];
    /// `None`), and lowering `best` to each valid cost found; each score
    /// comes with its cost ([`Penalty`] and the background cue added).
    fn score_all(
        &self,
        model: &Model,
        aspect: f64,
        cands: &[Cand],
        penalty: &Penalty,
        best: &BestCost,
        coarsen: usize,
    ) -> Vec<Option<(Score, f64)>> {
        let sim = &self.params.similarity;
        // One reference per comparison grid, built before the parallel loop.
        let mut refs: HashMap<(usize, usize), Reference> = HashMap::new();
        let ext = 1.0 + self.params.extend_frac;
        let k = coarsen.max(1);
        let grids: Vec<(usize, usize)> = cands
            .iter()
            .map(|c| {
                let (r, q) = grid_size(model.size, (c.m * ext, c.m * aspect));
                (r.div_ceil(k), q.div_ceil(k))
            })
            .collect();
        for g in &grids {
            refs.entry(*g)
                .or_insert_with(|| Reference::new(&resample_patch(&model.patch, g.0, g.1), sim));
        }
        cands
            .par_iter()
            .zip(grids.par_iter())
            .map(|(c, g)| {
                let block = Block {
                    anchor: c.anchor,
                    m: c.m * ext,
                    n: c.m * aspect,
                    theta: c.theta,
                };
                let extra = penalty.extra(c) + self.background_cost(penalty, c, aspect);
                // The slack keeps rounding from abandoning a candidate
                // that ties the best.
                let bound = best.get() - extra + BOUND_SLACK * (1.0 + best.get());
                let s = compare_within(&refs[g], self.frame, &block, sim, bound)?;
                if s.valid >= self.params.min_valid_fraction && s.d.is_finite() {
                    best.offer(s.d + extra);
                }
                Some((s, s.d + extra))
            })
            .collect()
    }

    /// The background cue's cost of candidate `c`: its weight times the
    /// fraction of the block's core (not its extension past the distal
    /// joint) that reads as background (0 without a weight or a model).
    fn background_cost(&self, penalty: &Penalty, c: &Cand, aspect: f64) -> f64 {
        match self.background {
            Some(bg) if penalty.background > 0.0 => {
                let f = bg.block_fraction(self.frame, &c.block(aspect));
                penalty.background * f.unwrap_or(0.0)
            }
            _ => 0.0,
        }
    }

    /// The best-scoring candidate with enough cells on the image, its score
    /// and its cost; with a `penalty` or the background cue, chosen by cost
    /// (the returned score is still the plain `D`, the reliability's
    /// measure). Only a candidate that
    /// costs less than `below` can be returned (`f64::INFINITY`: any).
    /// `coarsen` > 1 compares on a grid that many times coarser each way.
    fn best(
        &self,
        model: &Model,
        aspect: f64,
        cands: &[Cand],
        penalty: &Penalty,
        below: f64,
        coarsen: usize,
    ) -> Option<Match> {
        let bound = BestCost::new(below);
        let scores = self.score_all(model, aspect, cands, penalty, &bound, coarsen);
        let mut best: Option<Match> = None;
        for (c, s) in cands.iter().zip(scores) {
            let Some((s, k)) = s else { continue };
            if s.valid < self.params.min_valid_fraction || !s.d.is_finite() {
                continue;
            }
            if k < below && best.is_none_or(|(_, _, b)| k < b) {
                best = Some((*c, s, k));
            }
        }
        best
    }

    /// The coarse grid at `anchor`: angles `θ̂ + k·step` for `|k·step| ≤
    /// half` and `k` a multiple of `coarse_theta_steps`, lengths
    /// `m_c + i` px within `m_range` for `i` a multiple of `coarse_m_steps`.
    fn coarse_grid(&self, anchor: DVec2, g: &Grid) -> Vec<Cand> {
        let (ct, cm) = (
            self.params.coarse_theta_steps as i64,
            self.params.coarse_m_steps as i64,
        );
        let mut is: Vec<i64> = (g.lo..=g.hi).filter(|i| i.rem_euclid(cm) == 0).collect();
        if is.is_empty() {
            is.push(0i64.clamp(g.lo, g.hi.max(g.lo)));
        }
        let ks: Vec<i64> = (-g.kt..=g.kt).filter(|k| k.rem_euclid(ct) == 0).collect();
        g.cands(anchor, &ks, &is)
    }

    /// Single steps round a coarse winner `c0`.
    fn fine_grid(&self, c0: &Cand, g: &Grid) -> Vec<Cand> {
        let (ct, cm) = (
            self.params.coarse_theta_steps as i64,
            self.params.coarse_m_steps as i64,
        );
        let k0 = ((c0.theta - g.theta_hat) / g.step).round() as i64;
        let i0 = (c0.m - g.m_centre).round() as i64;
        let ks: Vec<i64> = ((k0 - ct + 1).max(-g.kt)..=(k0 + ct - 1).min(g.kt)).collect();
        let is: Vec<i64> = ((i0 - cm + 1).max(g.lo)..=(i0 + cm - 1).min(g.hi)).collect();
        g.cands(c0.anchor, &ks, &is)
    }

    /// Coarse-to-fine search of angle and length at a fixed anchor: the
    /// best candidate, its score and its cost, if that costs less than
    /// `below`. The coarse pass is bounded by `below` too, though its costs
    /// are not the full resolution's: a block none of whose coarse
    /// candidates comes under it is taken to have no match under it.
    fn search_anchored(
        &self,
        model: &Model,
        aspect: f64,
        anchor: DVec2,
        g: &Grid,
        below: f64,
    ) -> Option<Match> {
        let pen = &g.penalty;
        let coarse = self.coarse_grid(anchor, g);
        if !self.coarse_to_fine() {
            return self.best(model, aspect, &coarse, pen, below, 1);
        }
        let k = self.params.coarse_cell_px;
        let (c0, s0, k0) = self.best(model, aspect, &coarse, pen, below, k)?;
        // The fine grid holds the coarse winner, scored again at full
        // resolution with its neighbours.
        let fine = self.fine_grid(&c0, g);
        self.best(model, aspect, &fine, pen, below, 1)
            .or_else(|| (k == 1 && k0 < below).then_some((c0, s0, k0)))
    }

    /// The chain search's candidates of an upper limb block at `anchor`
    /// (`TrackParams::chain_k`): the coarse grid scored in full (no early
    /// termination, which would leave all but the best unscored), then, in
    /// order of cost, each candidate whose distal joint lies `chain_min_px`
    /// from those taken, up to `chain_k`, each refined at full resolution
    /// on its fine grid; returned cheapest first.
    fn top_candidates(&self, model: &Model, aspect: f64, anchor: DVec2, g: &Grid) -> Vec<Match> {
        let p = self.params;
        let coarse = self.coarse_grid(anchor, g);
        let k = if self.coarse_to_fine() {
            p.coarse_cell_px
        } else {
            1
        };
        let scores = self.score_all(
            model,
            aspect,
            &coarse,
            &g.penalty,
            &BestCost::unbounded(),
            k,
        );
        let mut ranked: Vec<Match> = coarse
            .iter()
            .zip(scores)
            .filter_map(|(c, s)| {
                let (s, cost) = s?;
                (s.valid >= p.min_valid_fraction && s.d.is_finite()).then_some((*c, s, cost))
            })
            .collect();
        ranked.sort_by(|a, b| a.2.total_cmp(&b.2));
        let mut picked: Vec<Match> = Vec::with_capacity(p.chain_k);
        for r in ranked {
            if picked.len() == p.chain_k {
                break;
            }
            let distal = r.0.distal();
            if picked
                .iter()
                .all(|q| q.0.distal().distance(distal) >= p.chain_min_px)
            {
                picked.push(r);
            }
        }
        if !self.coarse_to_fine() {
            return picked;
        }
        let mut refined: Vec<Match> = picked
            .iter()
            .filter_map(|(c0, ..)| {
                self.best(
                    model,
                    aspect,
                    &self.fine_grid(c0, g),
                    &g.penalty,
                    f64::INFINITY,
                    1,
                )
            })
            .collect();
        refined.sort_by(|a, b| a.2.total_cmp(&b.2));
        refined
    }

    /// Whether searches go coarse-to-fine (not every candidate scanned).
    fn coarse_to_fine(&self) -> bool {
        self.params.coarse_theta_steps > 1 || self.params.coarse_m_steps > 1
    }
}

/// The search ranges of one block in one frame.
#[derive(Debug, Clone, Copy)]
struct Grid {
    theta_hat: f64,
    /// Angle step, radians.
    step: f64,
    /// Angle steps each side.
    kt: i64,
    m_centre: f64,
    /// Length offsets from `m_centre`, px: `lo..=hi`.
    lo: i64,
    hi: i64,
    /// What a candidate costs beyond its `D`.
    penalty: Penalty,
}

/// What a candidate's cost adds to its `D` [O]: an angle prior round the
/// prediction and a length prior round the seed's length.
#[derive(Debug, Clone, Copy, Default)]
struct Penalty {
    theta_hat: f64,
    /// Weight per radian² (0: none).
    prior: f64,
    /// The length the length prior pulls to, px.
    m_seed: f64,
    /// Weight per `ln(m / m_seed)²` (0: none).
    length_prior: f64,
    /// Weight of the block's background fraction (0: none;
    /// `TrackParams::background_weight`).
    background: f64,
    /// Weight of the motion cue's term (0: none; `TrackParams::flow_weight`).
    flow: f64,
    /// Its saturation distance, block lengths.
    flow_tol: f64,
    /// The flowed points (fraction along the bone, position): the first
    /// `flow_n`.
    flow_pts: [(f64, DVec2); MAX_FLOW_POINTS],
    flow_n: usize,
}

impl Penalty {
    /// What `c` costs beyond its `D` (at least 0).
    fn extra(&self, c: &Cand) -> f64 {
        let mut k = self.prior * angle_diff(c.theta, self.theta_hat).powi(2);
        if self.length_prior > 0.0 {
            k += self.length_prior * (c.m / self.m_seed).ln().powi(2);
        }
        if self.flow > 0.0 && self.flow_n > 0 {
            let e = DVec2::new(c.theta.cos(), c.theta.sin());
            let pts = &self.flow_pts[..self.flow_n];
            let mean = pts
                .iter()
                .map(|&(f, q)| (c.anchor + f * c.m * e).distance(q))
                .sum::<f64>()
                / pts.len() as f64;
            k += self.flow * (mean / (self.flow_tol * c.m)).powi(2).min(1.0);
        }
        k
    }

    /// The motion cue's term from the points that passed the flow's
    /// checks (none: no term, as without the cue).
    fn set_flow(&mut self, params: &TrackParams, flowed: &[(f64, DVec2)]) {
        self.flow = params.flow_weight;
        self.flow_tol = params.flow_tol;
        self.flow_n = flowed.len().min(MAX_FLOW_POINTS);
        self.flow_pts[..self.flow_n].copy_from_slice(&flowed[..self.flow_n]);
    }
}

/// Most points per bone of the motion cue (`TrackParams::flow_fractions`).
const MAX_FLOW_POINTS: usize = 4;

/// The circular mean of the angles of the flowed points round `anchor`
/// (`None` without a point clear of it).
fn flow_angle(anchor: DVec2, flowed: &[(f64, DVec2)]) -> Option<f64> {
    let sum: DVec2 = flowed
        .iter()
        .map(|&(_, q)| q - anchor)
        .filter(|d| d.length() >= 1.0)
        .map(|d| d.normalize())
        .sum();
    (sum.length() > 1e-9).then(|| sum.y.atan2(sum.x))
}

/// A bone whose seed block reads as background over more than this
/// fraction of its core goes without the background cue [O]: the model
/// holds the subject there.
const MAX_SEED_BACKGROUND: f64 = 0.5;

/// Relative slack of the early-termination bound ([`compare_within`]).
const BOUND_SLACK: f64 = 1e-9;

/// The lowest cost found so far by a parallel search, shared by its
/// workers. Costs are non-negative (or +∞), and the bits of non-negative
/// f64s order as their values, so an atomic minimum of the bits keeps it;
/// the flag says whether offers lower it.
struct BestCost(AtomicU64, bool);

impl BestCost {
    fn new(v: f64) -> BestCost {
        BestCost(AtomicU64::new(v.max(0.0).to_bits()), true)
    }

    /// A bound that stays at +∞: every candidate is scored in full.
    fn unbounded() -> BestCost {
        BestCost(AtomicU64::new(f64::INFINITY.to_bits()), false)
    }

    fn get(&self) -> f64 {
        f64::from_bits(self.0.load(Ordering::Relaxed))
    }

    fn offer(&self, v: f64) {
        if self.1 && v >= 0.0 {
            self.0.fetch_min(v.to_bits(), Ordering::Relaxed);
        }
    }
}

impl Grid {
    fn new(
        params: &TrackParams,
        theta_hat: f64,
        half_deg: f64,
        m_centre: f64,
        range: (f64, f64),
    ) -> Grid {
        let lo = (range.0 - m_centre).ceil() as i64;
        let hi = ((range.1 - m_centre).floor() as i64).max(lo);
        Grid {
            theta_hat,
            step: params.theta_step_deg.to_radians(),
            kt: (half_deg / params.theta_step_deg).floor() as i64,
            m_centre,
            lo,
            hi,
            penalty: Penalty {
                theta_hat,
                ..Penalty::default()
            },
        }
    }

    fn cands(&self, anchor: DVec2, ks: &[i64], is: &[i64]) -> Vec<Cand> {
        ks.iter()
            .flat_map(|&k| {
                is.iter().map(move |&i| Cand {
                    anchor,
                    theta: self.theta_hat + k as f64 * self.step,
                    m: self.m_centre + i as f64,
                })
            })
            .collect()
    }
}

/// `D_ref`: the median of the reliable history, floored; `None` without
/// history.
fn d_ref(history: &VecDeque<f64>, floor: f64) -> Option<f64> {
    if history.is_empty() {
        return None;
    }
    let mut v: Vec<f64> = history.iter().copied().collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let med = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    Some(med.max(floor))
}

/// A block's width floor: half its nominal length for the seed's body size
/// times its aspect, so a bone foreshortened on the seed frame still gets a
/// block as wide as the limb [O].
fn seed_width(bone: &Bone, m: f64, body_px: f64) -> f64 {
    (bone.aspect * m.max(0.5 * bone.height_fraction * body_px)).max(3.0)
}

/// The longest block each bone may have at the seed's scale, px: its
/// length in `bone_lengths` (a skeleton's, any unit) or, without one, in
/// the body proportions of spec 02 §1.3 ([`Bone::height_fraction`]),
/// times the seed's px per unit, and never shorter than the bone is on
/// the seed frame; `CAP_MARGIN` longer for labels off by 2 px [O].
///
/// A bone's image can only shrink by foreshortening (2-13: its length at
/// depth `Z` is at most `L·f/Z`), so no block need be searched longer.
/// Without this bound a block on a plain region may grow by `δm` a frame
/// without end, and the search's cost with it (cells `∝ m²`, lengths
/// `∝ m`): on 86_01 the hip blocks (aspect 1) reached 330 px and the
/// track ran at 1.2 frames/s. The seed's px per unit is the largest
/// ratio over the longer half of the bones (short ones are too noisy for
/// labels off by 2 px): the least foreshortened of them sets it. A bone
/// of length 0 in the skeleton (a retargeted CMU chest on its neck) is
/// not bounded (0).
fn seed_caps(p: &[DVec2; 16], bone_lengths: Option<&[f64; 15]>) -> [f64; 15] {
    let l = bone_lengths
        .copied()
        .unwrap_or(BONES.map(|b| b.height_fraction));
    let mut sorted = l;
    sorted.sort_by(f64::total_cmp);
    let median = sorted[7];
    let seed_len = BONES.map(|b| (p[b.distal] - p[b.anchor]).length());
    let scale = l
        .iter()
        .zip(&seed_len)
        .filter(|(len, _)| **len >= median)
        .map(|(len, s)| s / len)
        .fold(0.0, f64::max);
    std::array::from_fn(|b| {
        if l[b] > 0.0 {
            (l[b] * scale).max(seed_len[b]) * (1.0 + CAP_MARGIN)
        } else {
            0.0
        }
    })
}

impl State {
    /// The state on the seed frame; with a `background`, the bones whose
    /// seed block is mostly foreground get its cue (the others' pixels are
    /// in the model: the subject stood there), and the names of those that
    /// do not are returned.
    fn new(
        seed: &Seed,
        frame: &Frame,
        params: &TrackParams,
        background: Option<&Background>,
    ) -> (State, Vec<&'static str>) {
        let p = &seed.joints;
        // The subject's height in px from the trunk (neck to root is 0.29
        // of the height, spec 02 §1.3).
        let body_px = (p[NECK] - p[ROOT]).length() / 0.29;
        let bones: Vec<BoneState> = BONES
            .iter()
            .map(|b| {
                let d = p[b.distal] - p[b.anchor];
                let m = d.length().max(params.min_m_px);
                let n = seed_width(b, d.length(), body_px);
                let block = Block {
                    anchor: p[b.anchor],
                    m,
                    n,
                    theta: d.y.atan2(d.x),
                };
                let model = Model::take(frame, &block, params.extend_frac);
                BoneState {
                    block,
                    prev_theta: None,
                    prev_m: None,
                    seed_model: model.clone(),
                    seed_m: m,
                    model,
                    aspect: n / m,
                    history: VecDeque::new(),
                    low_run: 0,
                }
            })
            .collect();
        let caps = seed_caps(p, params.bone_lengths.as_ref());
        let mut without = Vec::new();
        let cue: Vec<bool> = bones
            .iter()
            .zip(&BONES)
            .map(|(st, bone)| {
                let Some(bg) = background else { return false };
                // Off only where it reads as background: a block whose
                // pixels are out of the model still gets the cue elsewhere.
                let on = bg
                    .block_fraction(frame, &st.block)
                    .is_none_or(|f| f < MAX_SEED_BACKGROUND);
                if !on && bone.kind != BoneKind::Head {
                    without.push(VBHAS16_JOINTS[bone.distal]);
                }
                on
            })
            .collect();
        let state = State {
            caps,
            head_m0: (p[NECK] - p[HEAD]).length().max(params.min_m_px),
            trunk0: (p[NECK] - p[ROOT]).length().max(params.min_m_px),
            bones,
            kalman: HeadKalman::new(p[HEAD], &params.kalman),
            head_lost: false,
            background: std::array::from_fn(|b| cue[b]),
            prev: params
                .flows()
                .then(|| Pyramid::new(frame, params.flow_levels)),
        };
        (state, without)
    }

    /// The subject's nearness relative to the seed frame, from the head
    /// block's length (2-13: length ∝ 1/depth), within the head's own
    /// bounds (head_scale).
    fn depth(&self, params: &TrackParams) -> f64 {
        let [lo, hi] = params.head_scale;
        (self.bones[0].block.m / self.head_m0).clamp(lo, hi)
    }

    fn seed_records(&self) -> Vec<BlockRecord> {
        self.bones
            .iter()
            .map(|b| BlockRecord {
                block: b.block,
                d: 0.0,
                d_ref: None,
                low: false,
                lost: false,
                fixed: true,
            })
            .collect()
    }

    /// Records a found block: reliability test, then (when reliable) the
    /// history and the colour model.
    fn accept(
        &mut self,
        b: usize,
        block: Block,
        d: f64,
        how: How,
        frame: &Frame,
        params: &TrackParams,
    ) -> BlockRecord {
        // For a corrected block's length at the seed's depth.
        let depth = self.depth(params);
        let fixed = how == How::Fixed;
        let st = &mut self.bones[b];
        let r = (st.history.len() >= params.min_history)
            .then(|| d_ref(&st.history, params.d_ref_floor))
            .flatten();
        let mut low = how == How::Held || (!fixed && r.is_some_and(|r| d > params.kappa * r));
        st.low_run = if low { st.low_run + 1 } else { 0 };
        if st.low_run > params.max_gap {
            // A run too long to interpolate has outlived its reference:
            // the colours seen now become the model again, or a block whose
            // look changed (a turn, light) stays low for good [O].
            st.history.clear();
            st.low_run = 0;
            low = false;
        }
        st.prev_theta = Some(st.block.theta);
        st.prev_m = Some(st.block.m);
        st.block = block;
        if fixed {
            // A user's block is right by definition: the bone starts again
            // from it (spec 02 §3.1).
            st.reanchor(frame, depth, params);
        } else if !low {
            st.history.push_back(d);
            while st.history.len() > params.ref_window {
                st.history.pop_front();
            }
            st.model.blend(
                frame,
                &block,
                params.lambda,
                params.extend_frac,
                &st.seed_model,
                params.seed_pull,
            );
        }
        BlockRecord {
            block,
            d,
            d_ref: r,
            low,
            lost: false,
            fixed,
        }
    }

    fn lost(&self, b: usize) -> BlockRecord {
        BlockRecord {
            block: self.bones[b].block,
            d: f64::INFINITY,
            d_ref: None,
            low: false,
            lost: true,
            fixed: false,
        }
    }

    /// Tracks one frame; `fixes` are the user's joints on it.
    fn step(
        &mut self,
        frame: &Frame,
        background: Option<&Background>,
        fixes: &HashMap<usize, DVec2>,
        params: &TrackParams,
    ) -> (Vec<Option<DVec2>>, Vec<BlockRecord>) {
        let prev = self.prev.take();
        let pyramid = prev
            .as_ref()
            .map(|_| Pyramid::new(frame, params.flow_levels));
        let ctx = Ctx {
            params,
            frame,
            background,
            flow: prev.as_ref().zip(pyramid.as_ref()),
        };
        let mut joints: Vec<Option<DVec2>> = vec![None; 16];
        let mut records = Vec::with_capacity(BONES.len());
        records.push(self.step_head(&ctx, fixes, &mut joints));
        let depth = self.depth(params);
        let mut b = 1;
        while b < BONES.len() {
            // A left limb bone and its right twin come one after the other
            // and hang from joints placed before them: both are searched,
            // then judged as a pair.
            let twin = (b + 1 < BONES.len() && is_left_of(b, b + 1)).then_some(b + 1);
            let scale = self.body_scale(&joints, depth, params);
            let at = Where {
                depth,
                scale,
                fixes,
            };
            // With the chain search, an upper limb pair and the pair
            // below it (the next two bones) are searched as two chains.
            let chained = params.chain_k > 1 && (params.chain_arms || !is_arm(b));
            let chain = twin.filter(|_| chained).and_then(|r| {
                let (cl, cr) = (child_limb(b)?, child_limb(r)?);
                (cl == b + 2 && cr == r + 2).then_some((r, cl, cr))
            });
            if let Some((r, cl, cr)) = chain {
                let (ul, ll) = self.find_chain(&ctx, b, cl, &joints, &at);
                let (ur, lr) = self.find_chain(&ctx, r, cr, &joints, &at);
                let mut uppers = vec![ul, ur];
                if params.twin_merge > 0.0 {
                    self.guard_twins(&ctx, [b, r], &mut uppers);
                }
                // An upper block the guard held no longer carries the
                // lower block chosen with it: that one is searched again
                // from where the upper block is held.
                let lowers: Vec<Option<Found>> = [ll, lr]
                    .into_iter()
                    .zip(&uppers)
                    .map(|(l, u)| l.filter(|_| !matches!(u, Found::Block { how: How::Held, .. })))
                    .collect();
                self.place(b, uppers, &ctx, &at, &mut joints, &mut records);
                let mut found: Vec<Found> = lowers
                    .into_iter()
                    .zip([cl, cr])
                    .map(|(l, c)| l.unwrap_or_else(|| self.find(&ctx, c, &joints, &at)))
                    .collect();
                if params.twin_merge > 0.0 {
                    self.guard_twins(&ctx, [cl, cr], &mut found);
                }
                self.place(cl, found, &ctx, &at, &mut joints, &mut records);
                b += 4;
                continue;
            }
            let mut found = vec![self.find(&ctx, b, &joints, &at)];
            if let Some(r) = twin {
                found.push(self.find(&ctx, r, &joints, &at));
                if params.twin_merge > 0.0 {
                    self.guard_twins(&ctx, [b, r], &mut found);
                }
            }
            b += found.len();
            self.place(b - found.len(), found, &ctx, &at, &mut joints, &mut records);
        }
        self.prev = pyramid.or(prev);
        (joints, records)
    }

    /// Records the blocks `found` of bones `first, first + 1, …` and puts
    /// their distal joints in `joints`.
    fn place(
        &mut self,
        first: usize,
        found: Vec<Found>,
        ctx: &Ctx,
        at: &Where,
        joints: &mut [Option<DVec2>],
        records: &mut Vec<BlockRecord>,
    ) {
        let (frame, params, fixes) = (ctx.frame, ctx.params, at.fixes);
        for (k, f) in found.into_iter().enumerate() {
            let bone = first + k;
            let distal = BONES[bone].distal;
            match f {
                Found::Lost => {
                    joints[distal] = fixes.get(&distal).copied();
                    records.push(self.lost(bone));
                }
                Found::Block { block, d, how, .. } => {
                    let fix = fixes.get(&distal).filter(|_| how == How::Fixed);
                    joints[distal] = Some(fix.copied().unwrap_or(block.distal()));
                    records.push(self.accept(bone, block, d, how, frame, params));
                    // A block hung from a corrected joint starts again
                    // from this frame too: the user saw it and left it
                    // as it is (unless the twin guard held it, as it
                    // took the other limb).
                    if how == How::Searched && fixes.contains_key(&BONES[bone].anchor) {
                        self.bones[bone].reanchor(frame, at.depth, params);
                    }
                }
            }
        }
    }

    /// The body's size now against the seed's: the larger of the trunk's
    /// neck-to-root length (when both are placed) and the head's depth,
    /// within `head_scale`. A trunk bent towards the camera is shortened,
    /// a head block may lag the subject's approach: the larger is the
    /// nearer to the body's true scale.
    fn body_scale(&self, joints: &[Option<DVec2>], depth: f64, params: &TrackParams) -> f64 {
        let trunk = match (joints[NECK], joints[ROOT]) {
            (Some(n), Some(r)) => n.distance(r) / self.trunk0,
            _ => 0.0,
        };
        let [lo, hi] = params.head_scale;
        trunk.max(depth).clamp(lo, hi)
    }

    /// The search of trunk or limb block `b` from its parent's joint in
    /// `joints` (or the user's block, on a corrected frame).
    fn find(&self, ctx: &Ctx, b: usize, joints: &[Option<DVec2>], at: &Where) -> Found {
        let bone = &BONES[b];
        let Some(anchor) = joints[bone.anchor] else {
            return Found::Lost;
        };
        let plan = self.plan(ctx, b, anchor, &self.guess(ctx, b), at);
        if let Some(f) = at.fixes.get(&bone.distal).copied() {
            let st = &self.bones[b];
            let block = fixed_block(anchor, f, st.aspect, ctx.params);
            let d = ctx.score(&st.model, &block).d;
            return Found::Block {
                block,
                d,
                how: How::Fixed,
                predicted: plan.predicted,
            };
        }
        let r = self.search_plan(ctx, b, &plan, f64::INFINITY);
        self.found(b, &plan, r)
    }

    /// The chain search of upper limb block `u` and the block `c` hung
    /// from it (`TrackParams::chain_k`): of `u`'s distinct best candidates,
    /// the one whose cost plus the cost of `c`'s best match from its distal
    /// joint is least, with that match (`None`: `c` is to be searched
    /// from the `u` placed, as on a corrected frame or with no match of
    /// `c` from any candidate). A candidate of `u` is not searched further
    /// once its own cost reaches the best sum, and `c`'s search from it
    /// stops at the best sum less its cost.
    fn find_chain(
        &self,
        ctx: &Ctx,
        u: usize,
        c: usize,
        joints: &[Option<DVec2>],
        at: &Where,
    ) -> (Found, Option<Found>) {
        let (upper, lower) = (&BONES[u], &BONES[c]);
        let anchor = match joints[upper.anchor] {
            Some(a)
                if !at.fixes.contains_key(&upper.distal)
                    && !at.fixes.contains_key(&lower.distal) =>
            {
                a
            }
            _ => return (self.find(ctx, u, joints, at), None),
        };
        let pu = self.plan(ctx, u, anchor, &self.guess(ctx, u), at);
        let su = &self.bones[u];
        let tops = ctx.top_candidates(&su.model, su.aspect, anchor, &pu.grid);
        let Some(&first) = tops.first() else {
            return (self.find(ctx, u, joints, at), None);
        };
        let gc = self.guess(ctx, c);
        let mut best: Option<(Match, Plan, Match)> = None;
        let mut bound = f64::INFINITY;
        for t in tops {
            // Sorted by cost, and a lower block costs at least 0.
            if t.2 >= bound {
                break;
            }
            let pc = self.plan(ctx, c, t.0.distal(), &gc, at);
            if let Some(l) = self.search_plan(ctx, c, &pc, bound - t.2) {
                if t.2 + l.2 < bound {
                    bound = t.2 + l.2;
                    best = Some((t, pc, l));
                }
            }
        }
        match best {
            Some((t, pc, l)) => (
                self.found(u, &pu, Some(t)),
                Some(self.found(c, &pc, Some(l))),
            ),
            None => (self.found(u, &pu, Some(first)), None),
        }
    }

    /// What block `b`'s search knows before its anchor is placed.
    fn guess(&self, ctx: &Ctx, b: usize) -> Guess {
        let params = ctx.params;
        let st = &self.bones[b];
        // Limbs only by default: on the trunk's blocks the cue lowered
        // PCK@10 on 131_03 (README, Tried).
        let flowed = if BONES[b].kind == BoneKind::Limb || !params.flow_limbs_only {
            ctx.flowed(&st.block)
        } else {
            Vec::new()
        };
        Guess {
            theta_hat: predict_angle(st.block.theta, st.prev_theta, params.limb_predictor),
            flowed,
        }
    }

    /// Block `b`'s search from `anchor`: its ranges and costs.
    fn plan(&self, ctx: &Ctx, b: usize, anchor: DVec2, guess: &Guess, at: &Where) -> Plan {
        let params = ctx.params;
        let bone = &BONES[b];
        let st = &self.bones[b];
        let mut theta_hat = guess.theta_hat;
        if params.flow_predict {
            if let Some(t) = flow_angle(anchor, &guess.flowed) {
                theta_hat = t;
            }
        }
        let predicted = Block {
            anchor,
            m: st.block.m,
            n: st.block.m * st.aspect,
            theta: theta_hat,
        };
        let half = match bone.kind {
            BoneKind::Limb => params.limb_dtheta_deg,
            _ => params.torso_dtheta_deg,
        };
        let m1 = st.block.m;
        // A skeleton's cap follows depth. The body proportions only
        // bound the search, at the nearest depth head_scale allows: a
        // head block that lags the subject's approach (131_03) would
        // otherwise clamp true limbs.
        let cap = if self.caps[b] > 0.0 {
            let scale = if params.bone_lengths.is_some() {
                at.depth
            } else {
                params.head_scale[1]
            };
            (self.caps[b] * scale).max(params.min_m_px)
        } else {
            f64::INFINITY
        };
        let range_of = |dm: f64| {
            (
                (m1 * (1.0 - dm)).max(params.min_m_px).min(cap),
                (m1 * (1.0 + dm)).max(params.min_m_px).min(cap),
            )
        };
        let mut range = range_of(params.dm_frac);
        let m_seed = (st.seed_m * at.depth).clamp(params.min_m_px, cap);
        if params.seed_length_search {
            range = (range.0.min(m_seed), range.1.max(m_seed));
        }
        if params.length_reach > 0.0 && bone.kind == BoneKind::Limb && self.caps[b] > 0.0 {
            // However far the block has shrunk, its seed length at the
            // body's present size, and a margin, stay in reach (never past
            // the bone's longest projection at that size).
            let top = (st.seed_m * at.scale * (1.0 + params.length_reach))
                .min(self.caps[b] * at.scale)
                .clamp(params.min_m_px, cap);
            range.1 = range.1.max(top);
        }
        let mut grid = Grid::new(params, theta_hat, half, m1, range);
        grid.penalty.prior = params.angle_prior;
        grid.penalty.m_seed = m_seed;
        grid.penalty.length_prior = params.length_prior;
        if self.background[b] {
            grid.penalty.background = params.background_weight;
        }
        grid.penalty.set_flow(params, &guess.flowed);
        Plan {
            anchor,
            grid,
            predicted,
            wide: Grid::new(
                params,
                theta_hat,
                params.recover_dtheta_deg.max(half),
                m1,
                range_of(2.0 * params.dm_frac),
            ),
            half,
        }
    }

    /// The best match of block `b` on `plan` that costs less than `below`,
    /// with its score and cost.
    fn search_plan(&self, ctx: &Ctx, b: usize, plan: &Plan, below: f64) -> Option<Match> {
        let params = ctx.params;
        let st = &self.bones[b];
        let mut found = ctx.search_anchored(&st.model, st.aspect, plan.anchor, &plan.grid, below);
        // A bad match may be a limb that moved past the predicted
        // range ("sudden large limb deformation", §2.1.5): look again
        // over a wider fan before calling it low [O].
        let limit = d_ref(&st.history, params.d_ref_floor).map(|r| params.kappa * r);
        let bad = match (found, limit) {
            (Some((_, s, _)), Some(l)) => s.d > l,
            (None, _) => true,
            _ => false,
        };
        if bad && params.recover_dtheta_deg > plan.half {
            if let Some(w) =
                ctx.search_anchored(&st.model, st.aspect, plan.anchor, &plan.wide, below)
            {
                if found.is_none_or(|(_, f, _)| w.1.d < f.d) {
                    found = Some(w);
                }
            }
        }
        found
    }

    /// What a search on `plan` gives block `b`.
    fn found(&self, b: usize, plan: &Plan, r: Option<Match>) -> Found {
        match r {
            Some((c, s, _)) => Found::Block {
                block: c.block(self.bones[b].aspect),
                d: s.d,
                how: How::Searched,
                predicted: plan.predicted,
            },
            None => Found::Lost,
        }
    }

    /// The head block: the ring search round the Kalman prediction, the
    /// height prediction (2-13, 2-14), the Kalman update (spec 02 §3.3,
    /// §3.5); a corrected `Head` resets the filter's position.
    fn step_head(
        &mut self,
        ctx: &Ctx,
        fixes: &HashMap<usize, DVec2>,
        joints: &mut [Option<DVec2>],
    ) -> BlockRecord {
        let params = ctx.params;
        let head_fix = fixes.get(&HEAD).copied();
        let neck_fix = fixes.get(&NECK).copied();
        let last = self.kalman.position();
        self.kalman.predict();
        // A head moves at most head_max_speed of its own length a frame
        // (the fastest of the report's clips, 01_01's jumps, 0.25): a
        // longer predicted step is a velocity gone wrong, which would
        // drive the search off the body and the image [O].
        let max_step = params.head_max_speed * self.bones[0].block.m;
        let predicted = self.kalman.limit_step(last, max_step);
        if let Some(h) = head_fix {
            // The head starts again at the user's pixel, at rest, as on
            // the seed frame: the velocity and acceleration estimated from
            // the frames before the correction are those of a lost head.
            self.kalman = HeadKalman::new(h, &params.kalman);
            self.head_lost = false;
        }
        if self.head_lost {
            // Lost stays lost until a correction of the head: a search
            // round a stale prediction would lock onto anything.
            joints[NECK] = neck_fix;
            return self.lost(0);
        }
        let st = &self.bones[0];
        // The head's length is its depth (2-13): kept within head_scale of
        // the seed's, so that a block sliding off the head cannot shrink
        // to a dot that matches anywhere [O].
        let band = (
            (params.head_scale[0] * self.head_m0).max(params.min_m_px),
            (params.head_scale[1] * self.head_m0).max(params.min_m_px),
        );
        let h_hat = predict_head_height(st.block.m, st.prev_m, params.head_max_change)
            .clamp(band.0, band.1);
        let dm = params.head_dm_min_px.max(params.head_dm_frac * h_hat);
        let range = (
            (h_hat - dm).max(band.0),
            (h_hat + dm).min(band.1).max(band.0),
        );
        // The background cue is not the head's: on the report's 131 clips
        // it lowered PCK@10 (see the crate README's Tried notes).
        let grid = Grid::new(params, st.block.theta, params.head_dtheta_deg, h_hat, range);
        let found: Option<(Block, f64, bool)> = match (head_fix, neck_fix) {
            (Some(h), Some(n)) => {
                let block = fixed_block(h, n, st.aspect, params);
                Some((block, ctx.score(&st.model, &block).d, true))
            }
            (Some(h), None) => ctx
                .search_anchored(&st.model, st.aspect, h, &grid, f64::INFINITY)
                .map(|(c, s, _)| (c.block(st.aspect), s.d, true)),
            (None, _) => ctx
                .search_head(&st.model, st.aspect, predicted, &grid, &self.kalman)
                .map(|(c, s)| {
                    let block = match neck_fix {
                        Some(n) => fixed_block(c.anchor, n, st.aspect, params),
                        None => c.block(st.aspect),
                    };
                    (block, s.d, neck_fix.is_some())
                }),
        };
        let Some((block, d, fixed)) = found else {
            self.head_lost = head_fix.is_none();
            joints[HEAD] = head_fix;
            joints[NECK] = neck_fix;
            return self.lost(0);
        };
        if head_fix.is_none() {
            self.kalman.update(block.anchor);
        }
        joints[HEAD] = Some(block.anchor);
        joints[NECK] = Some(neck_fix.unwrap_or(block.distal()));
        self.accept(
            0,
            block,
            d,
            if fixed { How::Fixed } else { How::Searched },
            ctx.frame,
            params,
        )
    }
}

/// Where in the frame the trunk and limb searches stand: the subject's
/// depth from the head block ([`State::depth`]), the body's scale
/// ([`State::body_scale`]) and the user's joints.
struct Where<'a> {
    depth: f64,
    scale: f64,
    fixes: &'a HashMap<usize, DVec2>,
}

/// What a trunk or limb block's search knows before its anchor is placed:
/// the predicted angle and the motion cue's flowed points.
struct Guess {
    theta_hat: f64,
    flowed: Vec<(f64, DVec2)>,
}

/// One trunk or limb block's search from one anchor.
struct Plan {
    anchor: DVec2,
    grid: Grid,
    /// The block at the predicted angle and the last length.
    predicted: Block,
    /// The recovery's grid (`TrackParams::recover_dtheta_deg`).
    wide: Grid,
    /// The angle half-range, degrees.
    half: f64,
}

/// Whether bone `b` is an upper arm or a forearm.
fn is_arm(b: usize) -> bool {
    BONES[b].kind == BoneKind::Limb
        && [L_SHOULDER, R_SHOULDER, L_ELBOW, R_ELBOW].contains(&BONES[b].anchor)
}

/// The limb bone hung from limb bone `b`'s distal joint (an upper arm's
/// forearm, a thigh's shank), if any.
fn child_limb(b: usize) -> Option<usize> {
    (BONES[b].kind == BoneKind::Limb)
        .then(|| {
            BONES
                .iter()
                .position(|c| c.kind == BoneKind::Limb && c.anchor == BONES[b].distal)
        })
        .flatten()
}

/// How a block of a frame was placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum How {
    /// The search's best match.
    Searched,
    /// The user's (seed or correction).
    Fixed,
    /// Held at its prediction: its match was the twin limb's \[O\].
    Held,
}

/// What [`State::find`] gives a block.
#[derive(Debug, Clone, Copy)]
enum Found {
    /// No anchor, or no candidate with enough cells on the image.
    Lost,
    Block {
        block: Block,
        d: f64,
        how: How,
        /// The block at the predicted angle and the last length.
        predicted: Block,
    },
}

/// Whether bone `l` is a left limb bone and `r` its right twin.
fn is_left_of(l: usize, r: usize) -> bool {
    let (a, b) = (&BONES[l], &BONES[r]);
    let (na, nb) = (VBHAS16_JOINTS[a.distal], VBHAS16_JOINTS[b.distal]);
    a.kind == BoneKind::Limb
        && na
            .strip_prefix("L_")
            .is_some_and(|x| nb.strip_prefix("R_") == Some(x))
}

impl State {
    /// The twin guard \[O\] (book §2.1.2 tracks each limb alone; issue 7
    /// item 6's swaps): in the natural look both legs (and both arms) wear
    /// one colour, so where their images meet a block may match its twin's
    /// limb as well as its own, and then it follows that limb for good.
    /// When the two blocks' distal joints end within `twin_merge` block
    /// widths of each other though their predictions lay further apart,
    /// the one that moved further from its prediction took the other's
    /// limb: it is held at its prediction, as an occluded limb is, and
    /// judged low, so that it keeps out of its colour model and the
    /// post-pass interpolates it. A user's block is never held.
    fn guard_twins(&self, ctx: &Ctx, pair: [usize; 2], found: &mut [Found]) {
        let [Found::Block {
            block: a,
            how: ha,
            predicted: pa,
            ..
        }, Found::Block {
            block: b,
            how: hb,
            predicted: pb,
            ..
        }] = *found
        else {
            return;
        };
        let near = ctx.params.twin_merge * a.n.max(b.n);
        if a.distal().distance(b.distal()) >= near || pa.distal().distance(pb.distal()) < near {
            return;
        }
        let dev = |x: &Block, p: &Block, h: How| {
            if h == How::Fixed {
                -1.0
            } else {
                x.distal().distance(p.distal())
            }
        };
        let k = if dev(&a, &pa, ha) >= dev(&b, &pb, hb) {
            0
        } else {
            1
        };
        let Found::Block { how, predicted, .. } = found[k] else {
            return;
        };
        if how == How::Fixed {
            return;
        }
        let mut block = predicted;
        block.m = block.m.max(ctx.params.min_m_px);
        let d = ctx.score(&self.bones[pair[k]].model, &block).d;
        found[k] = Found::Block {
            block,
            d,
            how: How::Held,
            predicted,
        };
    }
}

impl Ctx<'_> {
    /// One block against a model.
    fn score(&self, model: &Model, block: &Block) -> Score {
        let sim = &self.params.similarity;
        let block = &extended(block, self.params.extend_frac);
        let g = grid_size(model.size, (block.m, block.n));
        let r = Reference::new(&resample_patch(&model.patch, g.0, g.1), sim);
        compare(&r, self.frame, block, sim)
    }

    /// The head's search (spec 02 §3.5): anchors ring by ring round the
    /// prediction, each with the coarse angle × length grid (a whole ring
    /// scored at once, in parallel); then angle and length refined at the
    /// best anchor, and the anchor at ±½ px [O].
    fn search_head(
        &self,
        model: &Model,
        aspect: f64,
        predicted: DVec2,
        grid: &Grid,
        kalman: &HeadKalman,
    ) -> Option<(Cand, Score)> {
        let p = self.params;
        // The head's grid adds nothing to `D` (no priors, no background).
        let pen = &grid.penalty;
        let r_max = kalman
            .search_radius(p.head_radius_px[0], p.head_radius_px[1])
            .round() as i32;
        // One bound over every ring: an anchor that cannot beat the best
        // so far, on any ring, cannot change the path's outcome.
        let so_far = BestCost::new(f64::INFINITY);
        let coarsen = if self.coarse_to_fine() {
            p.coarse_cell_px
        } else {
            1
        };
        let found = ring_search(r_max, |offsets| {
            let per: Vec<Vec<Cand>> = offsets
                .iter()
                .map(|&(dx, dy)| {
                    self.coarse_grid(predicted + DVec2::new(dx as f64, dy as f64), grid)
                })
                .collect();
            let flat: Vec<Cand> = per.iter().flatten().copied().collect();
            let scores = self.score_all(model, aspect, &flat, pen, &so_far, coarsen);
            let mut out = Vec::with_capacity(offsets.len());
            let mut at = 0;
            for cands in &per {
                let mut best: (f64, Option<Match>) = (f64::NEG_INFINITY, None);
                for (c, s) in cands.iter().zip(&scores[at..at + cands.len()]) {
                    let Some((s, k)) = s else { continue };
                    if s.valid >= p.min_valid_fraction && s.d.is_finite() && -k > best.0 {
                        best = (-k, Some((*c, *s, *k)));
                    }
                }
                at += cands.len();
                out.push(best);
            }
            out
        })?;
        let (c0, s0, k0) = found.value?;
        let (mut c, mut s, mut k) = (c0, s0, k0);
        let fine = self.fine_grid(&c0, grid);
        // The ring's coarse score is not the full-resolution one: the
        // fine grid (which holds the ring's winner) is scored afresh.
        let below = if coarsen == 1 { k } else { f64::INFINITY };
        match self.best(model, aspect, &fine, pen, below, 1) {
            Some(found) => (c, s, k) = found,
            None if coarsen > 1 => return None,
            None => {}
        }
        let mut subpixel = Vec::with_capacity(8);
        for dy in [-0.5, 0.0, 0.5] {
            for dx in [-0.5, 0.0, 0.5] {
                if dx != 0.0 || dy != 0.0 {
                    subpixel.push(Cand {
                        anchor: c.anchor + DVec2::new(dx, dy),
                        ..c
                    });
                }
            }
        }
        if let Some((c2, s2, _)) = self.best(model, aspect, &subpixel, pen, k, 1) {
            (c, s) = (c2, s2);
        }
        Some((c, s))
    }
}

impl Cand {
    /// Where the candidate puts its distal joint.
    fn distal(&self) -> DVec2 {
        self.block(0.0).distal()
    }

    fn block(&self, aspect: f64) -> Block {
        Block {
            anchor: self.anchor,
            m: self.m,
            n: self.m * aspect,
            theta: self.theta,
        }
    }
}

/// `block` grown by `ext · m` past its distal end: the part of the next
/// segment (or the hand, the foot, the chest below the neck) that a block
/// covers so that its length is pinned by where the colours change, not
/// only by its texture [O]. Without it, a block on a plain limb matches as
/// well when shorter, and its length drifts.
fn extended(block: &Block, ext: f64) -> Block {
    Block {
        m: block.m * (1.0 + ext),
        ..*block
    }
}

/// The block from `anchor` to a user's `distal` pixel.
fn fixed_block(anchor: DVec2, distal: DVec2, aspect: f64, params: &TrackParams) -> Block {
    let mut block = Block::between(anchor, distal, 0.0);
    block.m = block.m.max(params.min_m_px);
    block.n = block.m * aspect;
    block
}

/// The background of a clip of `count` frames, from the sample
/// [`background_sample`] picks (`sample` gives those frames: decoded, or
/// borrowed from memory), when `params` ask for it; a clip without a
/// static background gives `None` and the warning why.
fn clip_background<F, B>(
    count: usize,
    params: &TrackParams,
    sample: F,
) -> Result<(Option<Background>, Vec<String>)>
where
    F: FnOnce(&[usize]) -> Result<Vec<B>>,
    B: std::borrow::Borrow<Frame> + Sync,
{
    if params.background_weight <= 0.0 {
        return Ok((None, Vec::new()));
    }
    let sample = sample(&background_sample(count, params.background_frames))?;
    Ok(match Background::from_sample(&sample) {
        Ok(bg) => (Some(bg), Vec::new()),
        Err(e) => (None, vec![format!("background cue off: {e}")]),
    })
}

/// Tracks frames given by `source`, which calls its callback with each
/// frame index in the order it is given and the decoded frame.
#[allow(clippy::too_many_arguments)]
fn run<S>(
    count: usize,
    size: [u32; 2],
    source: S,
    seed: &Seed,
    fixes: &[Fix],
    params: &TrackParams,
    background: (Option<Background>, Vec<String>),
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<Tracked>
where
    S: FnOnce(&[usize], &mut dyn FnMut(usize, &Frame) -> Result<()>) -> Result<()>,
{
    let (background, mut warnings) = background;
    let background = background.as_ref();
    let mut by_frame: HashMap<usize, HashMap<usize, DVec2>> = HashMap::new();
    for f in fixes {
        if f.frame >= count {
            return Err(TrackError::Frame {
                frame: f.frame,
                message: format!("correction past the last frame ({count} frames)"),
            });
        }
        by_frame.entry(f.frame).or_default().insert(f.joint, f.px);
    }
    // Forward from the seed frame, then backward from the frame before it.
    let order: Vec<usize> = (seed.frame..count).chain((0..seed.frame).rev()).collect();
    let mut joints: Vec<Vec<Option<DVec2>>> = vec![Vec::new(); count];
    let mut records: Vec<Vec<BlockRecord>> = vec![Vec::new(); count];
    let mut seeded: Option<State> = None;
    let mut state: Option<State> = None;
    let mut done = 0usize;
    let empty = HashMap::new();
    source(&order, &mut |k, frame| {
        if (frame.width, frame.height) != (size[0], size[1]) {
            return Err(TrackError::Frame {
                frame: k,
                message: format!(
                    "frame is {}x{}, the others {}x{}",
                    frame.width, frame.height, size[0], size[1]
                ),
            });
        }
        if k == seed.frame {
            let (s, without) = State::new(seed, frame, params, background);
            if !without.is_empty() {
                warnings.push(format!(
                    "background cue off for the blocks of {}: they read as background on the \
                     seed frame (the subject stood there through the sample, or the labels are \
                     off the body)",
                    without.join(", ")
                ));
            }
            joints[k] = seed.joints.iter().map(|p| Some(*p)).collect();
            records[k] = s.seed_records();
            seeded = Some(s.clone());
            state = Some(s);
        } else {
            if k + 1 == seed.frame {
                // The backward pass starts again from the seed.
                state = seeded.clone();
            }
            let Some(st) = state.as_mut() else {
                return Err(TrackError::invalid("frames came out of order"));
            };
            let (j, r) = st.step(
                frame,
                background,
                by_frame.get(&k).unwrap_or(&empty),
                params,
            );
            joints[k] = j;
            records[k] = r;
        }
        done += 1;
        if let Some(p) = progress {
            p(done);
        }
        Ok(())
    })?;
    let mut user = vec![[false; 16]; count];
    user[seed.frame] = [true; 16];
    for f in fixes {
        user[f.frame][f.joint] = true;
    }
    let mut tracked = finish(joints, records, &user, size, params);
    tracked.warnings = warnings;
    Ok(tracked)
}

/// Tracks frames in memory.
///
/// # Errors
/// [`TrackError`] for a bad seed, bad fixes, bad parameters or frames of
/// different sizes.
pub fn track_frames(
    frames: &[Frame],
    seed: &Seed,
    fixes: &[Fix],
    params: &TrackParams,
) -> Result<Tracked> {
    let first = frames
        .first()
        .ok_or_else(|| TrackError::invalid("no frames to track"))?;
    let size = [first.width, first.height];
    params.validate()?;
    seed.check(frames.len(), size)?;
    // Frames of another size leave the cue off here and fail in `run`.
    let background = clip_background(frames.len(), params, |ks| {
        Ok(ks.iter().map(|&k| &frames[k]).collect())
    })?;
    run(
        frames.len(),
        size,
        |order, each| {
            for &k in order {
                each(k, &frames[k])?;
            }
            Ok(())
        },
        seed,
        fixes,
        params,
        background,
        None,
    )
}

/// Tracks the frame files `paths` (in this order), decoding ahead in
/// parallel while the tracker runs ([`crate::for_each_frame`]); the sizes
/// are checked from the headers first, so a mixed folder fails at once.
/// `progress` is called with the number of frames done.
///
/// # Errors
/// As [`track_frames`], and [`TrackError::Image`] naming a file that
/// cannot be read or decoded.
pub fn track_files(
    paths: &[std::path::PathBuf],
    seed: &Seed,
    fixes: &[Fix],
    params: &TrackParams,
    progress: Option<&(dyn Fn(usize) + Sync)>,
) -> Result<Tracked> {
    let size = crate::frames::check_frame_sizes(paths)?;
    params.validate()?;
    seed.check(paths.len(), size)?;
    let background = clip_background(paths.len(), params, |ks| {
        ks.par_iter()
            .map(|&k| crate::read_frame(&paths[k]))
            .collect()
    })?;
    run(
        paths.len(),
        size,
        |order, each| crate::frames::for_each_frame(paths, order, |k, f| each(k, &f)),
        seed,
        fixes,
        params,
        background,
        progress,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use vbhas_motion::{vbhas16_skeleton, Unit};

    /// Bone lengths are the rest distances between each bone's joints; a
    /// skeleton without a vbhas16 joint is refused, naming it.
    #[test]
    fn bone_lengths_follow_the_rest_pose() {
        let sk = vbhas16_skeleton(1.75, Unit::M).unwrap();
        let l = bone_lengths_of(&sk).unwrap();
        let rest = sk.rest_positions();
        let at = |j: usize| rest[sk.index_of(VBHAS16_JOINTS[j]).unwrap()];
        let thigh = BONES.iter().position(|b| b.distal == L_KNEE).unwrap();
        assert!((l[thigh] - at(L_HIP).distance(at(L_KNEE))).abs() < 1e-12);
        assert!(l[thigh] > 0.3 && l[thigh] < 0.6, "{}", l[thigh]);
        let mut p = TrackParams {
            bone_lengths: Some(l),
            ..Default::default()
        };
        assert!(p.validate().is_ok());
        p.bone_lengths = Some([0.0; 15]);
        assert!(p.validate().is_err());
        let mut renamed = sk.clone();
        let k = renamed.index_of("L_Knee").unwrap();
        renamed.joints[k].name = "Knee".into();
        let e = bone_lengths_of(&renamed).unwrap_err().to_string();
        assert!(e.contains("L_Knee"), "{e}");
    }

    /// An upright seed drawn in the table's proportions at 300 px of
    /// height: each cap is its bone's length there plus the margin; a bone
    /// longer on the seed than the table says keeps its seed length; a
    /// skeleton's zero-length bone is not bounded.
    #[test]
    fn caps_bound_each_block_by_its_bone() {
        let body = 300.0;
        let mut p = [DVec2::ZERO; 16];
        p[HEAD] = DVec2::new(100.0, 10.0);
        // Every bone straight down from its anchor, in tracking order.
        for b in &BONES {
            p[b.distal] = p[b.anchor] + DVec2::new(0.0, b.height_fraction * body);
        }
        let caps = seed_caps(&p, None);
        for (b, c) in BONES.iter().zip(caps) {
            let want = b.height_fraction * body * (1.0 + CAP_MARGIN);
            assert!((c - want).abs() < 1e-9, "{b:?}: cap {c}, want {want}");
        }
        // A hip twice the table's width is its own bound.
        let hip = BONES.iter().position(|b| b.distal == L_HIP).unwrap();
        let wide = 2.0 * BONES[hip].height_fraction * body;
        p[L_HIP] = p[ROOT] + DVec2::new(wide, 0.0);
        let caps = seed_caps(&p, None);
        assert!((caps[hip] - wide * (1.0 + CAP_MARGIN)).abs() < 1e-9);
        let mut l = BONES.map(|b| b.height_fraction);
        l[hip] = 0.0;
        assert_eq!(seed_caps(&p, Some(&l))[hip], 0.0);
    }

    /// The twin guard pairs exactly the four limb bones with their right
    /// twins, each right after its left one (trunk pairs such as the hips
    /// are not limbs); the chain search hangs forearms from upper arms and
    /// shanks from thighs.
    #[test]
    fn twins_are_the_limb_pairs() {
        let pairs: Vec<(usize, usize)> = (1..BONES.len())
            .flat_map(|l| (1..BONES.len()).map(move |r| (l, r)))
            .filter(|&(l, r)| is_left_of(l, r))
            .collect();
        let want: Vec<(usize, usize)> = [L_ELBOW, L_WRIST, L_KNEE, L_ANKLE]
            .iter()
            .map(|&j| (bone_of(j), bone_of(j) + 1))
            .collect();
        assert_eq!(pairs, want);
        for (l, r) in pairs {
            assert_eq!(
                VBHAS16_JOINTS[BONES[r].distal],
                VBHAS16_JOINTS[BONES[l].distal].replace("L_", "R_")
            );
        }
        // The chain search's limbs: each upper pair's lower pair is the
        // next two bones, and a lower block carries none.
        for j in [L_ELBOW, L_KNEE] {
            let u = bone_of(j);
            assert_eq!(child_limb(u), Some(u + 2));
            assert_eq!(child_limb(u + 1), Some(u + 3));
            assert_eq!(child_limb(u + 2), None);
        }
        assert_eq!(child_limb(bone_of(L_SHOULDER)), None);
        let arms: Vec<usize> = (0..BONES.len()).filter(|&b| is_arm(b)).collect();
        assert_eq!(arms, [L_ELBOW, R_ELBOW, L_WRIST, R_WRIST].map(bone_of));
    }

    /// The textured backdrop of the crate's example, `t` frames on,
    /// panning `pan` px a frame, with the 16 joints as dots moving 1 px a
    /// frame (`solid`: a yellow box round them, moving 6 px a frame).
    fn figure(t: i64, pan: i64, solid: bool) -> Frame {
        Frame::from_rgb8(&image::RgbImage::from_fn(120, 90, |x, y| {
            let (xi, yi) = (x as i64, y as i64);
            let on = if solid {
                (36 + 6 * t..62 + 6 * t).contains(&xi) && (16..54).contains(&yi)
            } else {
                (0..16).any(|i| {
                    let (jx, jy) = (40 + (i % 4) * 6 + t, 20 + (i / 4) * 10);
                    (xi - jx).abs() <= 1 && (yi - jy).abs() <= 1
                })
            };
            if on {
                return image::Rgb([250, 250, 20]);
            }
            let x = (xi + t * pan).rem_euclid(1000);
            image::Rgb([
                (x * 7 % 251) as u8,
                (yi * 13 % 241) as u8,
                ((x * yi) % 239) as u8,
            ])
        }))
    }

    /// The motion cue's term: nothing for a candidate through its flowed
    /// points, growing with the square of their mean distance, saturating
    /// at the weight; no term without flowed points. Its angle is the
    /// circular mean round the anchor. Bad settings are refused only with
    /// the cue on.
    #[test]
    fn the_motion_cue_is_bounded() {
        let params = TrackParams {
            flow_weight: 0.02,
            flow_tol: 0.25,
            ..Default::default()
        };
        let anchor = DVec2::new(100.0, 100.0);
        let theta = 30f64.to_radians();
        let e = DVec2::from_angle(theta);
        let flowed = [(0.5, anchor + 20.0 * e), (0.9, anchor + 36.0 * e)];
        let mut pen = Penalty::default();
        pen.set_flow(&params, &flowed);
        let at = |theta: f64| Cand {
            anchor,
            theta,
            m: 40.0,
        };
        assert!(pen.extra(&at(theta)) < 1e-12);
        // 5° off: the points are chords of 2·sin 2.5° times 20 and 36 px
        // away, a mean of 2.44 px, 0.244 of the saturation's 10 px.
        let off = pen.extra(&at(theta + 5f64.to_radians()));
        let want = 0.02 * (40.0 * 0.7 * 2.0 * (2.5f64.to_radians()).sin() / 10.0).powi(2);
        assert!((off - want).abs() < 1e-9, "{off} {want}");
        assert_eq!(pen.extra(&at(theta + 1.0)), 0.02);
        pen.set_flow(&params, &[]);
        assert_eq!(pen.extra(&at(theta + 1.0)), 0.0);
        let t = flow_angle(anchor, &flowed).unwrap();
        assert!((t - theta).abs() < 1e-12);
        assert!(flow_angle(anchor, &[(0.5, anchor)]).is_none());
        for bad in [vec![], vec![0.5; 5], vec![0.0], vec![f64::NAN]] {
            let p = TrackParams {
                flow_fractions: bad.clone(),
                ..params.clone()
            };
            assert!(p.validate().is_err(), "{bad:?}");
            let off = TrackParams {
                flow_weight: 0.0,
                ..p
            };
            assert!(off.validate().is_ok());
        }
    }

    /// On a panning camera the background cue is left off, with a
    /// warning, and the track is the one without it. On a static camera
    /// it is on: for every block of a figure that covers its blocks, and
    /// not (with a warning naming them) for the blocks of a figure of dots,
    /// which lie on the backdrop between the dots.
    #[test]
    fn a_moving_camera_turns_the_background_cue_off() {
        let seed = Seed {
            frame: 0,
            joints: std::array::from_fn(|i| {
                DVec2::new(40.0 + (i % 4) as f64 * 6.0, 20.0 + (i / 4) as f64 * 10.0)
            }),
            image_size: Some([120, 90]),
        };
        let with = TrackParams {
            background_weight: 0.05,
            background_frames: 8,
            ..Default::default()
        };
        let panning: Vec<Frame> = (0..8).map(|t| figure(t, 3, false)).collect();
        let on = track_frames(&panning, &seed, &[], &with).unwrap();
        let without = TrackParams {
            background_weight: 0.0,
            ..Default::default()
        };
        let off = track_frames(&panning, &seed, &[], &without).unwrap();
        assert_eq!(on.warnings.len(), 1, "{:?}", on.warnings);
        assert!(
            on.warnings[0].contains("background cue off")
                && on.warnings[0].contains("moving camera"),
            "{:?}",
            on.warnings
        );
        assert_eq!(on.track2d, off.track2d);
        assert!(off.warnings.is_empty());
        let solid: Vec<Frame> = (0..8).map(|t| figure(t, 0, true)).collect();
        let bg = crate::Background::from_sample(&solid).unwrap();
        // At least the box (26 × 38 px of 120 × 90) is far from the model,
        // and where it passed in half the frames the model is neither.
        assert!(
            (0.0915..0.3).contains(&bg.far_fraction()),
            "{}",
            bg.far_fraction()
        );
        let on = track_frames(&solid, &seed, &[], &with).unwrap();
        assert!(on.warnings.is_empty(), "{:?}", on.warnings);
        let dots: Vec<Frame> = (0..8).map(|t| figure(t, 0, false)).collect();
        let on = track_frames(&dots, &seed, &[], &with).unwrap();
        assert_eq!(on.warnings.len(), 1, "{:?}", on.warnings);
        assert!(on.warnings[0].contains("background cue off for the blocks of Chest, Root"));
    }

    /// A candidate costs `background_weight` times its core's background
    /// fraction: nothing on the moving box, the whole weight on the
    /// backdrop it never crossed, nothing without a weight or a model.
    #[test]
    fn the_background_cue_costs_a_block_on_the_backdrop() {
        let frames: Vec<Frame> = (0..8).map(|t| figure(t, 0, true)).collect();
        let bg = crate::Background::from_sample(&frames).unwrap();
        let params = TrackParams::default();
        let ctx = Ctx {
            params: &params,
            frame: &frames[0],
            background: Some(&bg),
            flow: None,
        };
        let pen = Penalty {
            background: 0.03,
            ..Penalty::default()
        };
        // Down from (40, 20), 20 px long, 6 px wide: inside the box of
        // frame 0 (x 36..62, y 16..54); at x = 110 on bare backdrop.
        let on = Cand {
            anchor: DVec2::new(40.0, 20.0),
            theta: std::f64::consts::FRAC_PI_2,
            m: 20.0,
        };
        let off = Cand {
            anchor: DVec2::new(110.0, 20.0),
            ..on
        };
        assert_eq!(ctx.background_cost(&pen, &on, 0.3), 0.0);
        assert!((ctx.background_cost(&pen, &off, 0.3) - 0.03).abs() < 1e-12);
        assert_eq!(ctx.background_cost(&Penalty::default(), &off, 0.3), 0.0);
        let none = Ctx {
            background: None,
            ..ctx
        };
        assert_eq!(none.background_cost(&pen, &off, 0.3), 0.0);
    }

    /// The head's length band must be ordered and positive.
    #[test]
    fn head_scale_is_checked() {
        for bad in [[1.0, 0.5], [0.0, 2.0], [0.5, f64::INFINITY]] {
            let p = TrackParams {
                head_scale: bad,
                ..Default::default()
            };
            assert!(p.validate().unwrap_err().to_string().contains("head_scale"));
        }
    }
}
