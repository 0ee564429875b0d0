//! The sequence solver `[O]`, beyond the book: root choices for the whole
//! clip by dynamic programming, then one refinement of every frame.
//!
//! The book keeps, frame by frame, the root nearest the previous frame
//! (§2.1.3.3). Where a bone crosses the plane perpendicular to its viewing
//! ray the two roots meet, both continuations are smooth, and that rule
//! picks the wrong one about half the time; noise makes it worse. Here:
//! 1. **Key triangle**: every P3P pose of every frame is a candidate; a
//!    Viterbi pass over pairs of consecutive candidates picks the sequence
//!    of least second differences (acceleration) of the three key joints
//!    (with `prior_lift`, the pose prior, [`crate::prior`], of the key
//!    joints and the pelvis each candidate carries, which pays the prior).
//! 2. **Other joints**, in the book's order, given their neighbour's chosen
//!    path: the two ray–sphere roots of every frame are the candidates, a
//!    root that breaks an anatomy rule pays a penalty (and every
//!    combination of a group's roots the prior's marginal), and the same
//!    second-order Viterbi pass picks the path; on the raw track (the
//!    track smoothed in time is lifted too, and the lift of lower data cost
//!    kept) each limb and the head by third differences instead
//!    ([`viterbi3`]). With `prior_lift` steps 1–2 run with the prior and
//!    without, and after step 3 the one of lower data cost is kept.
//!    2b. **Runs** ([`flip_runs_by_prior`]): on the lift kept, when it is
//!    the raw track's, each limb's runs between crossings are flipped
//!    where jerk plus the pose prior drop.
//! 3. **Refinement**: Gauss–Newton (with Levenberg damping) on all joint
//!    positions of all frames at once: reprojection error (σ = `sigma_px`),
//!    every rigid distance of the vbhas16 body (`sigma_bone_m`),
//!    acceleration (`accel_mps2`) and the knees' and elbows' joint limits
//!    (`joint_limit_weight`). Its normal equations are block banded in
//!    time and are factored from both ends of the clip at once, one core
//!    each ([`crate::banded`]). This averages the 2D noise over frames,
//!    which no frame-by-frame rule can.
//!    Optionally (`flip_search`) every bone's other depth branch between
//!    its crossings, its subtree and the whole body mirrored in depth, are
//!    tried and kept where the clip's cost with the prior drops.
//! 4. **Rigid stage** ([`crate::rigid`], `rigid`): the same terms over poses
//!    of the skeleton, so that the bones keep their lengths exactly.

use crate::anatomy::violates;
use crate::banded::BandSolver;
use crate::key_depths::key_depths;
use crate::lengths::{
    apply_bounds, bone_bounds, sided_trunk_from_image, BoneLengths, BOUND_QUANTILE, LENGTH_GROUPS,
};
use crate::model::{j, BodyModel, KEY_JOINTS, RIGID_PAIRS};
use crate::observe::{Observations, View};
use crate::prior::{pose_features, Marginal, PosePrior, PRIOR_DIM, PRIOR_PREFIXES};
use crate::ray_sphere::{ray_sphere, Roots};
use crate::solve::{
    key_candidates, link, reprojection_rms_px, Choice, Cue, Decision, KeyFrame, ReconLog,
    ReconParams, Reconstruction, Solver, ZERO_BONE_M,
};
use crate::{ReconError, Result};
use glam::DVec3;
use rayon::prelude::*;

/// The joints lifted together, each from a neighbour placed before it
/// (the book's [`SOLVE_ORDER`], grouped): their roots' combinations are
/// one candidate set, so that a rule on a child (the knee's hinge), a
/// rigid distance (the pelvis) or the pose prior (both arms or both legs
/// at once, which a depth mirror of one breaks) can decide its parent's
/// root. Their order is the pose prior's ([`PRIOR_PREFIXES`]).
const GROUPS: [&[(usize, usize)]; 4] = [
    &[
        (j::ROOT, j::CHEST),
        (j::L_HIP, j::ROOT),
        (j::R_HIP, j::ROOT),
    ],
    &[(j::NECK, j::CHEST), (j::HEAD, j::NECK)],
    &[
        (j::L_ELBOW, j::L_SHOULDER),
        (j::L_WRIST, j::L_ELBOW),
        (j::R_ELBOW, j::R_SHOULDER),
        (j::R_WRIST, j::R_ELBOW),
    ],
    &[
        (j::L_KNEE, j::L_HIP),
        (j::L_ANKLE, j::L_KNEE),
        (j::R_KNEE, j::R_HIP),
        (j::R_ANKLE, j::R_KNEE),
    ],
];

/// [`GROUPS`] as the solver lifts them without the prior, each limb
/// alone: its costs are then separable, so the DP gives the same path as
/// over [`GROUPS`] with far fewer states (16 a frame for both legs
/// against 4 for one, and the Viterbi pass is cubic in them).
const SPLIT_GROUPS: [&[(usize, usize)]; 6] = [
    &[(j::NECK, j::CHEST), (j::HEAD, j::NECK)],
    &[(j::L_ELBOW, j::L_SHOULDER), (j::L_WRIST, j::L_ELBOW)],
    &[(j::R_ELBOW, j::R_SHOULDER), (j::R_WRIST, j::R_ELBOW)],
    &[
        (j::ROOT, j::CHEST),
        (j::L_HIP, j::ROOT),
        (j::R_HIP, j::ROOT),
    ],
    &[(j::L_KNEE, j::L_HIP), (j::L_ANKLE, j::L_KNEE)],
    &[(j::R_KNEE, j::R_HIP), (j::R_ANKLE, j::R_KNEE)],
];

/// The index in [`GROUPS`] of the pelvis, which the key triangle's
/// choice also weighs when the prior is on.
const PELVIS_GROUP: usize = 0;

/// Whether `joint` is placed when the `bit`-th member of `group` is, the
/// groups `before` it lifted already: a key joint, a joint of an earlier
/// group, or an earlier member.
fn placed(
    joint: usize,
    before: &[&[(usize, usize)]],
    group: &[(usize, usize)],
    bit: usize,
) -> bool {
    if KEY_JOINTS.contains(&joint) {
        return true;
    }
    if let Some(i) = group.iter().position(|&(c, _)| c == joint) {
        return i < bit;
    }
    before.iter().any(|g| g.iter().any(|&(c, _)| c == joint))
}

/// The elbow's hinge `[O]`, a joint limit the book's rules leave out: the
/// forearm bends forward of the upper arm, so the wrist may not lie more
/// than 5 cm behind the shoulder–elbow line (body frame of the key
/// triangle).
fn hinge_violates(joint: usize, cand: DVec3, p: &[DVec3; 16]) -> bool {
    let (s, e) = match joint {
        j::L_WRIST => (p[j::L_SHOULDER], p[j::L_ELBOW]),
        j::R_WRIST => (p[j::R_SHOULDER], p[j::R_ELBOW]),
        _ => return false,
    };
    let (ls, rs, chest) = (p[j::L_SHOULDER], p[j::R_SHOULDER], p[j::CHEST]);
    let x = (ls - rs).normalize_or_zero();
    let up = (ls + rs) * 0.5 - chest;
    let y = (up - x * up.dot(x)).normalize_or_zero();
    let z = x.cross(y);
    let line = e - s;
    let t = if line.length_squared() > 0.0 {
        (cand - s).dot(line) / line.length_squared()
    } else {
        0.0
    };
    z.dot(cand - (s + line * t)) < -0.05
}

/// Picks one candidate per frame minimising `Σ unary + Σ |Δ²x|²/σ²` over
/// the points of each candidate (`cands[t][c]` is a list of points, the
/// same length for all). Viterbi on states (candidate at t−1, at t).
fn viterbi(cands: &[Vec<Vec<DVec3>>], unary: &[Vec<f64>], sigma: f64) -> Vec<usize> {
    let n = cands.len();
    if n == 0 {
        return Vec::new();
    }
    if n == 1 {
        return vec![argmin(&unary[0])];
    }
    let w = 1.0 / (sigma * sigma);
    // value[(a, b)] for the pair (t−1 = a, t = b), with back pointers.
    let m0 = cands[0].len();
    let m1 = cands[1].len();
    let mut value: Vec<f64> = (0..m0 * m1)
        .map(|s| unary[0][s / m1] + unary[1][s % m1])
        .collect();
    let mut back: Vec<Vec<usize>> = vec![Vec::new(); n];
    for t in 2..n {
        let (ma, mb, mc) = (cands[t - 2].len(), cands[t - 1].len(), cands[t].len());
        let mut next = vec![f64::INFINITY; mb * mc];
        let mut ptr = vec![0usize; mb * mc];
        for b in 0..mb {
            for c in 0..mc {
                for a in 0..ma {
                    let mut acc = 0.0;
                    for ((pa, pb), pc) in cands[t - 2][a]
                        .iter()
                        .zip(&cands[t - 1][b])
                        .zip(&cands[t][c])
                    {
                        acc += (*pc - 2.0 * *pb + *pa).length_squared();
                    }
                    let v = value[a * mb + b] + w * acc + unary[t][c];
                    if v < next[b * mc + c] {
                        next[b * mc + c] = v;
                        ptr[b * mc + c] = a;
                    }
                }
            }
        }
        value = next;
        back[t] = ptr;
    }
    let mc = cands[n - 1].len();
    let best = argmin(&value);
    let mut path = vec![0usize; n];
    path[n - 1] = best % mc;
    path[n - 2] = best / mc;
    for t in (2..n).rev() {
        let mc = cands[t].len();
        path[t - 2] = back[t][path[t - 1] * mc + path[t]];
    }
    path
}

/// [`viterbi`] on third differences (jerk) instead of second:
/// `Σ unary + Σ |Δ³x|²/σ²`, on states (candidates at t−2, t−1, t).
/// Where a bone crosses the plane perpendicular to its ray, a path that
/// stays on its root has a kink (its depth velocity reverses), which costs
/// it one frame's `|Δ²|²` but two frames' `|Δ³|²`; between crossings, a
/// smooth motion's third differences are smaller than its second by about
/// `ω·dt` (0.2 for a 1 Hz swing at 30 fps), so an interior that happens to
/// accelerate less on the mirror root (`crates/recon/README.md`) no longer
/// outweighs the kinks.
fn viterbi3(cands: &[Vec<Vec<DVec3>>], unary: &[Vec<f64>], sigma: f64) -> Vec<usize> {
    let n = cands.len();
    if n < 4 {
        return viterbi(cands, unary, sigma);
    }
    let w = 1.0 / (sigma * sigma);
    let (m0, m1, m2) = (cands[0].len(), cands[1].len(), cands[2].len());
    // value[(a, b, c)] for frames (t−2, t−1, t), from t = 2, with back
    // pointers to the candidate at t−3.
    let mut value: Vec<f64> = (0..m0 * m1 * m2)
        .map(|s| unary[0][s / (m1 * m2)] + unary[1][(s / m2) % m1] + unary[2][s % m2])
        .collect();
    let mut back: Vec<Vec<usize>> = vec![Vec::new(); n];
    for t in 3..n {
        let (ma, mb, mc, md) = (
            cands[t - 3].len(),
            cands[t - 2].len(),
            cands[t - 1].len(),
            cands[t].len(),
        );
        let mut next = vec![f64::INFINITY; mb * mc * md];
        let mut ptr = vec![0usize; mb * mc * md];
        for b in 0..mb {
            for c in 0..mc {
                // −x_{t−3} + (3x_{t−2} − 3x_{t−1}) + x_t: the middle once.
                let mid: Vec<DVec3> = cands[t - 2][b]
                    .iter()
                    .zip(&cands[t - 1][c])
                    .map(|(pb, pc)| 3.0 * (*pb - *pc))
                    .collect();
                for d in 0..md {
                    let s = (b * mc + c) * md + d;
                    for a in 0..ma {
                        let mut jerk = 0.0;
                        for ((pa, m), pd) in cands[t - 3][a].iter().zip(&mid).zip(&cands[t][d]) {
                            jerk += (*pd + *m - *pa).length_squared();
                        }
                        let v = value[(a * mb + b) * mc + c] + w * jerk + unary[t][d];
                        if v < next[s] {
                            next[s] = v;
                            ptr[s] = a;
                        }
                    }
                }
            }
        }
        value = next;
        back[t] = ptr;
    }
    let (mb, mc) = (cands[n - 2].len(), cands[n - 1].len());
    let best = argmin(&value);
    let mut path = vec![0usize; n];
    path[n - 1] = best % mc;
    path[n - 2] = (best / mc) % mb;
    path[n - 3] = best / (mb * mc);
    for t in (3..n).rev() {
        let (mc, md) = (cands[t - 1].len(), cands[t].len());
        path[t - 3] = back[t][(path[t - 2] * mc + path[t - 1]) * md + path[t]];
    }
    path
}

fn argmin(v: &[f64]) -> usize {
    v.iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i)
}

/// Savitzky–Golay weights of a 7-frame quadratic fit (Savitzky & Golay
/// 1964, table I): they keep motion up to constant acceleration exact and
/// scale white noise by 0.58.
const SG7: [f64; 7] = [
    -2.0 / 21.0,
    3.0 / 21.0,
    6.0 / 21.0,
    7.0 / 21.0,
    6.0 / 21.0,
    3.0 / 21.0,
    -2.0 / 21.0,
];

/// The rays smoothed in time where a joint is seen over the whole window.
fn smooth(obs: &Observations) -> Observations {
    let mut out = obs.clone();
    let n = obs.len();
    for k in 3..n.saturating_sub(3) {
        for jn in 0..16 {
            let mut acc = DVec3::ZERO;
            let mut px = [0.0; 2];
            let mut all = true;
            for (i, w) in SG7.iter().enumerate() {
                match (obs.rays[k + i - 3][jn], obs.pixels[k + i - 3][jn]) {
                    (Some(r), Some(p)) => {
                        acc += r * *w;
                        px = [px[0] + p[0] * w, px[1] + p[1] * w];
                    }
                    _ => all = false,
                }
            }
            if all {
                out.rays[k][jn] = Some(DVec3::new(acc.x, acc.y, 1.0));
                out.pixels[k][jn] = Some(px);
            }
        }
    }
    out
}

/// The ray of joint `jn` in frame `k`, or the nearest frame's where it is
/// lost (a hold of the 2D; the refinement gives it no weight).
fn ray_or_nearest(obs: &Observations, k: usize, jn: usize) -> Option<DVec3> {
    if let Some(r) = obs.rays[k][jn] {
        return Some(r);
    }
    (1..obs.len()).find_map(|d| {
        let before = k
            .checked_sub(d)
            .and_then(|i| obs.rays.get(i))
            .and_then(|r| r[jn]);
        before.or_else(|| obs.rays.get(k + d).and_then(|r| r[jn]))
    })
}

/// The sequence solver (module doc).
///
/// # Errors
/// [`ReconError::KeyTriangle`] or [`ReconError::Frame`] when no frame has a
/// key-triangle pose; [`ReconError::Invalid`] for an empty track.
pub fn reconstruct_sequence(
    raw: &Observations,
    view: &View,
    model: &BodyModel,
    params: &ReconParams,
) -> Result<Reconstruction> {
    let n = raw.len();
    if n == 0 {
        return Err(ReconError::invalid("the track has no frames"));
    }
    // Root choices are made twice: on the track as given, by the limbs'
    // third differences (which tell a kink at a crossing from a smooth
    // pass, [`viterbi3`]), and on the track smoothed in time by second
    // differences (noise flips choices made on single frames, and
    // amplified by a third difference it would decide them). The one whose
    // lifted sequence fits the track as given at lower cost is refined:
    // on exact 2D the first, with 2 px of noise the second. The one kept
    // then has its limbs' runs judged by the pose prior (step 2b).
    let sigma_acc = params.accel_mps2 / (raw.fps * raw.fps);
    let smoothed = smooth(raw);
    // Steps 1–2 with these parameters' root choices.
    let choose_with = |p: &ReconParams, model: &BodyModel| -> Result<Reconstruction> {
        // The two are independent: one core each.
        let (a, b) = rayon::join(
            || lift(raw, raw, view, model, p, Smoothness::Jerk),
            || lift(&smoothed, raw, view, model, p, Smoothness::Acceleration),
        );
        let (a, b) = (a?, b?);
        let (mut rec, _, mut lifted) = if b.1 < a.1 { b } else { a };
        // 2b. Only the lift kept has its runs judged by the prior.
        if lifted.iter().any(|g| g.jerk) {
            flip_runs_by_prior(model, sigma_acc, &mut rec.camera_points, &mut lifted);
        }
        rec.log.decisions = decisions_of(raw, &lifted);
        Ok(rec)
    };
    let plain = ReconParams {
        prior_weight: 0.0,
        ..params.clone()
    };
    // 0. The subject's proportions, when asked: lifted and refined with
    //    the bone lengths free ([`crate::lengths`]), re-lifted with what
    //    that found; the solver then runs on the fitted skeleton.
    let fitted;
    let model = if params.fit_lengths {
        fitted = fit_lengths(raw, model, params, sigma_acc, |m| choose_with(&plain, m))?;
        &fitted
    } else {
        model
    };
    let choose = |p: &ReconParams| choose_with(p, model);
    // 3. Refinement of the whole sequence; its cost.
    let refined = |mut rec: Reconstruction| {
        let c = refine(raw, model, params, sigma_acc, &mut rec.camera_points);
        (rec, c)
    };
    // The pose prior proposes root choices, the data decide: the lifts
    // with the prior and without are both refined, and the one of lower
    // cost (reprojection, bones, acceleration; no prior) is kept. On exact
    // 2D the plain lift is exact and a run on a wrong branch costs its
    // kinks at the crossings, so a prior that prefers a mirror of a pose
    // it never saw cannot spoil it; with noise the prior's lift often
    // lands in a basin of lower cost (`crates/recon/README.md`).
    let mut rec = if params.prior_lift && params.prior_weight > 0.0 {
        let (a, b) = rayon::join(|| choose(params), || choose(&plain));
        let (a, b) = (a?, b?);
        if a.camera_points == b.camera_points {
            // The same choices: one refinement serves.
            refined(a).0
        } else {
            let ((a, ca), (b, cb)) = rayon::join(|| refined(a), || refined(b));
            if ca <= cb {
                a
            } else {
                b
            }
        }
    } else {
        refined(choose(&plain)?).0
    };
    let refine_all = |pts: &mut [[DVec3; 16]]| refine(raw, model, params, sigma_acc, pts);
    // 3b. Each limb's other branch between its crossings.
    if params.flip_search && flip_search(raw, model, params, sigma_acc, &mut rec.camera_points) {
        refine_all(&mut rec.camera_points);
    }
    // 4. The rigid stage: the same terms over skeleton poses.
    if params.rigid {
        crate::rigid::refine_rigid(raw, model, params, &mut rec.camera_points)?;
    }
    rec.log.reprojection_rms_px = reprojection_rms_px(raw, &rec.camera_points);
    if params.fit_lengths {
        rec.fitted = Some(model.clone());
    }
    Ok(rec)
}

/// Rounds of [`fit_lengths`] `[O]`.
const LENGTH_ROUNDS: usize = 2;

/// The subject's bone lengths from the clip: the trunk's shape started
/// from the 2D of the frames facing the camera most, then
/// `LENGTH_ROUNDS` times the clip lifted with the current model
/// (`choose`) and refined with the lengths free. With
/// `length_bound_rounds` instead: each side's shoulders and hips from the
/// 2D ([`sided_trunk_from_image`]), then that many times the clip lifted
/// and each bone, each side its own, set to its bound
/// ([`bone_bounds`], [`apply_bounds`]). A clip of fewer than 3 frames has
/// no motion to tell proportions by: `model` as it is.
fn fit_lengths(
    raw: &Observations,
    model: &BodyModel,
    params: &ReconParams,
    sigma_acc: f64,
    choose: impl Fn(&BodyModel) -> Result<Reconstruction>,
) -> Result<BodyModel> {
    if raw.len() < 3 {
        return Ok(model.clone());
    }
    let mut lengths = BoneLengths::new(model)?;
    lengths.start_trunk_from_image(raw);
    let mut fitted = lengths.model(&lengths.scale)?;
    if params.length_bound_rounds > 0 {
        fitted = sided_trunk_from_image(raw, &fitted)?;
        for _ in 0..params.length_bound_rounds {
            let rec = choose(&fitted)?;
            let bounds = bone_bounds(raw, &rec.camera_points, BOUND_QUANTILE);
            fitted = apply_bounds(&fitted, &bounds)?;
        }
        return Ok(fitted);
    }
    for _ in 0..LENGTH_ROUNDS {
        let mut rec = choose(&fitted)?;
        refine_with(
            raw,
            &fitted,
            params,
            sigma_acc,
            &mut rec.camera_points,
            Some(&mut lengths),
        );
        fitted = lengths.model(&lengths.scale)?;
    }
    Ok(fitted)
}

/// The smoothness by which [`lift_groups`] chooses the roots of the
/// limbs and head (one limb a group; with the prior's larger groups, and
/// for the key triangle and the pelvis, always [`Smoothness::Acceleration`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Smoothness {
    /// Second differences ([`viterbi`]).
    Acceleration,
    /// Third differences ([`viterbi3`]).
    Jerk,
}

/// The solver's steps 1–2 with root choices made on `obs`; the result, its
/// cost against `raw` and the groups as chosen (for step 2b; the result's
/// decisions are left empty).
fn lift(
    obs: &Observations,
    raw: &Observations,
    view: &View,
    model: &BodyModel,
    params: &ReconParams,
    smoothness: Smoothness,
) -> Result<(Reconstruction, f64, Vec<LiftedGroup>)> {
    let n = obs.len();
    let dt = 1.0 / obs.fps;
    let sigma_acc = params.accel_mps2 * dt * dt;

    // 1. Key triangle candidates of every frame; a frame with none (a lost
    //    key joint, noise leaving no pose) follows its predecessor's by the
    //    key-distance LM (eq. 2-24).
    let mut key: Vec<Vec<Vec<DVec3>>> = Vec::with_capacity(n);
    let mut first_err = None;
    for k in 0..n {
        match key_candidates(obs, k, view, model) {
            Ok(c) if !c.is_empty() => key.push(c.into_iter().map(|p| p.to_vec()).collect()),
            Ok(_) => key.push(Vec::new()),
            Err(e) => {
                first_err.get_or_insert(e);
                key.push(Vec::new());
            }
        }
    }
    let Some(start) = key.iter().position(|c| !c.is_empty()) else {
        return Err(
            first_err.unwrap_or_else(|| ReconError::invalid("no frame has a key-triangle pose"))
        );
    };
    let d = model.key_sides();
    let follow = |from: &[DVec3], k: usize| -> Vec<DVec3> {
        match KEY_JOINTS.map(|jk| obs.rays[k][jk]) {
            [Some(a), Some(b), Some(c)] => key_depths(
                &[a, b, c],
                &d,
                [from[0].z, from[1].z, from[2].z],
                params.key_tol_m,
                params.key_iterations,
            )
            .points
            .to_vec(),
            _ => from.to_vec(),
        }
    };
    for k in (0..start).rev() {
        key[k] = key[k + 1].iter().map(|c| follow(c, k)).collect();
    }
    for k in start + 1..n {
        if key[k].is_empty() {
            key[k] = key[k - 1].iter().map(|c| follow(c, k)).collect();
        }
    }
    // Ties go to the book's order (upright facing first), by a whisker.
    let unary: Vec<Vec<f64>> = key
        .iter()
        .map(|c| (0..c.len()).map(|i| 1e-6 * i as f64).collect())
        .collect();
    let marginals = prior_marginals(params);
    let key_path = match &marginals {
        Some(m) => key_path_with_pelvis(obs, model, params, sigma_acc, m, &key, &unary),
        None => viterbi(&key, &unary, sigma_acc),
    };
    let mut pts = vec![[DVec3::ZERO; 16]; n];
    let mut key_frames = Vec::with_capacity(n);
    for k in 0..n {
        for (i, &jk) in KEY_JOINTS.iter().enumerate() {
            pts[k][jk] = key[k][key_path[k]][i];
        }
        key_frames.push(KeyFrame {
            frame: obs.first_frame + k,
            candidates: key[k].len(),
            chosen: key_path[k],
            residual_m: 0.0,
        });
    }

    // 2. The other joints in groups, by Viterbi.
    let lifted = lift_groups(
        obs,
        model,
        params,
        sigma_acc,
        smoothness,
        marginals.as_deref(),
        &mut pts,
    );

    let cost = cost(raw, model, &Weights::new(raw, params, sigma_acc), &pts);
    let confidence = raw.weight.clone();
    let rms = reprojection_rms_px(raw, &pts);
    Ok((
        Reconstruction {
            camera_points: pts,
            confidence,
            log: ReconLog {
                solver: Solver::Sequence,
                key_frames,
                decisions: Vec::new(),
                bone_m: model.bone,
                reprojection_rms_px: rms,
            },
            fitted: None,
        },
        cost,
        lifted,
    ))
}

/// The prior's marginal over the groups placed once each group of
/// [`GROUPS`] is, when the prior is on.
fn prior_marginals(params: &ReconParams) -> Option<Vec<Marginal>> {
    (params.prior_weight > 0.0)
        .then(PosePrior::shipped)
        .and_then(|p| p.ok())
        .map(|p| PRIOR_PREFIXES.iter().map(|&d| p.marginal(d)).collect())
}

/// Step 1 with the prior: the key triangle's P3P twins share their
/// pixels and side lengths, and the smoothness alone picks the wrong one
/// in runs when the 2D is noisy; the spine and hips hanging from each
/// tell them apart (a trunk bent back past what people do). So every
/// (key candidate, pelvis combination) is a state, the pelvis paying its
/// unary of step 2 with the prior, and the Viterbi pass runs on the six
/// trunk joints; the key path is returned, and the pelvis is chosen
/// again with the rest in step 2.
fn key_path_with_pelvis(
    obs: &Observations,
    model: &BodyModel,
    params: &ReconParams,
    sigma_acc: f64,
    marginals: &[Marginal],
    key: &[Vec<Vec<DVec3>>],
    key_unary: &[Vec<f64>],
) -> Vec<usize> {
    let group = GROUPS[PELVIS_GROUP];
    let combos = 1usize << group.len();
    let mut cands = Vec::with_capacity(key.len());
    let mut unary = Vec::with_capacity(key.len());
    for (k, tris) in key.iter().enumerate() {
        let mut ck = Vec::with_capacity(tris.len() * combos);
        let mut uk = Vec::with_capacity(tris.len() * combos);
        for (tri, u0) in tris.iter().zip(&key_unary[k]) {
            let mut p = [DVec3::ZERO; 16];
            for (&jk, x) in KEY_JOINTS.iter().zip(tri) {
                p[jk] = *x;
            }
            let m = Some(&marginals[PELVIS_GROUP]);
            let before = &GROUPS[..PELVIS_GROUP];
            let g = group_candidates(obs, model, params, sigma_acc, m, k, before, group, &p);
            for (pose, u) in g.poses.iter().zip(&g.unary) {
                let joints = KEY_JOINTS.iter().chain(group.iter().map(|(c, _)| c));
                ck.push(joints.map(|&jn| pose[jn]).collect());
                uk.push(u0 + u);
            }
        }
        cands.push(ck);
        unary.push(uk);
    }
    viterbi(&cands, &unary, sigma_acc)
        .into_iter()
        .map(|s| s / combos)
        .collect()
}

/// Step 2: the joints of [`GROUPS`] (with the prior) or [`SPLIT_GROUPS`]
/// from their placed neighbours in `pts`,
/// every combination of a group's roots a candidate, by Viterbi; the
/// groups as chosen.
fn lift_groups(
    obs: &Observations,
    model: &BodyModel,
    params: &ReconParams,
    sigma_acc: f64,
    smoothness: Smoothness,
    marginals: Option<&[Marginal]>,
    pts: &mut [[DVec3; 16]],
) -> Vec<LiftedGroup> {
    let n = pts.len();
    // 2. The other joints in groups (pelvis, head, arms, legs), every
    //    combination of their roots a candidate, by Viterbi.
    let groups: &'static [&'static [(usize, usize)]] = if marginals.is_some() {
        &GROUPS
    } else {
        &SPLIT_GROUPS
    };
    let mut lifted = Vec::with_capacity(groups.len());
    for (gi, &group) in groups.iter().enumerate() {
        let mut cands: Vec<Vec<Vec<DVec3>>> = Vec::with_capacity(n);
        let mut unary: Vec<Vec<f64>> = Vec::with_capacity(n);
        let mut counts: Vec<Vec<u8>> = Vec::with_capacity(n);
        let mut codes: Vec<Vec<Codes>> = Vec::with_capacity(n);
        for (k, pk) in pts.iter().enumerate() {
            let m = marginals.map(|m| &m[gi]);
            let before = &groups[..gi];
            let c = group_candidates(obs, model, params, sigma_acc, m, k, before, group, pk);
            cands.push(
                c.poses
                    .iter()
                    .map(|p| group.iter().map(|&(child, _)| p[child]).collect())
                    .collect(),
            );
            unary.push(c.unary);
            counts.push(c.roots);
            codes.push(c.codes);
        }
        // The pelvis's eight combinations (cubic in them already) and its
        // rigid distances: second differences; each limb's four: third.
        let jerk = smoothness == Smoothness::Jerk && marginals.is_none() && group.len() <= 2;
        let path = if jerk {
            viterbi3(&cands, &unary, sigma_acc)
        } else {
            viterbi(&cands, &unary, sigma_acc)
        };
        for (k, p) in pts.iter_mut().enumerate() {
            for (bit, &(child, _)) in group.iter().enumerate() {
                p[child] = cands[k][path[k]][bit];
            }
        }
        lifted.push(LiftedGroup {
            group,
            cands,
            unary,
            counts,
            codes,
            grid: if group.len() <= 2 {
                params.lift_grid
            } else {
                0
            },
            span: params.lift_grid_span,
            path,
            jerk,
        });
    }
    lifted
}

/// The decisions of the groups as chosen: each two-root, tangent or lost
/// joint of each frame.
fn decisions_of(obs: &Observations, lifted: &[LiftedGroup]) -> Vec<Decision> {
    let mut decisions = Vec::new();
    for g in lifted {
        let n = g.path.len();
        for k in 0..n {
            for (bit, &(child, _)) in g.group.iter().enumerate() {
                let lost = obs.rays[k][child].is_none();
                let roots = g.counts[k][bit];
                let code = g.codes[k][g.path[k]][bit];
                if roots != 1 || lost {
                    decisions.push(Decision {
                        frame: obs.first_frame + k,
                        joint: child,
                        roots,
                        chosen: match (lost, roots) {
                            (true, _) => Choice::Carried,
                            (_, 2) if code == 0 => Choice::Near,
                            (_, 2) if code == 1 => Choice::Far,
                            // A grid point: the side of the ray's foot it
                            // lies on, the foot itself as a tangent.
                            (_, 2) => {
                                let s = grid_share(code as usize - 2, g.grid);
                                if s.abs() < 1e-12 {
                                    Choice::Tangent
                                } else if s < 0.0 {
                                    Choice::Near
                                } else {
                                    Choice::Far
                                }
                            }
                            _ => Choice::Tangent,
                        },
                        cue: if lost {
                            Cue::Lost
                        } else if roots == 2 {
                            Cue::Smoothness
                        } else {
                            Cue::Single
                        },
                        len_adjust_m: None,
                        needs_user: false,
                    });
                }
            }
        }
    }
    decisions
}

/// One group as [`lift_groups`] chose it: its candidates per frame (the
/// members' positions), their unary costs, root counts and codes, the
/// path.
struct LiftedGroup {
    group: &'static [(usize, usize)],
    cands: Vec<Vec<Vec<DVec3>>>,
    unary: Vec<Vec<f64>>,
    counts: Vec<Vec<u8>>,
    codes: Vec<Vec<Codes>>,
    /// The grid points a member's close roots got (`lift_grid` or 0).
    grid: usize,
    /// `lift_grid_span`.
    span: f64,
    path: Vec<usize>,
    /// Chosen by third differences (a limb or the head of the raw lift).
    jerk: bool,
}

/// Weight of the pose prior's negative log density (the whole body's,
/// [`crate::prior`]) in [`flip_runs_by_prior`], against the DP's `Σr²`
/// `[O]`: 0.01. The prior scores a pose well or badly by tens of units a
/// frame, the mirror runs that third differences miss differ from the
/// truth by a few units of jerk in all, so a small weight decides them;
/// at 0.03 a prior that prefers the mirror of some of the truth's runs
/// takes them (3 of 32 views over 5 mm of exact 2D against 1).
const RUN_PRIOR_WEIGHT: f64 = 0.01;

/// Where a bone's two roots come closer than this share of its length at
/// a local least distance, [`flip_runs`] takes it for a crossing, where a
/// run may end `[O]`: 0.15 (with `lift_grid`, its span if larger: a bone
/// slightly too long never brings its roots closer than `2√(2ε)` of it).
const RUN_CROSSING: f64 = 0.15;

/// Step 2b `[O]`: third differences leave a limb on its mirror root for a
/// run where that run's interior is smoother than the truth's by more
/// than its kinks cost, mostly runs that touch the clip's start or end
/// (one kink); there the data cannot tell them apart, and how people move
/// can. Each limb's and the head's runs between crossings are flipped
/// ([`flip_runs`]) where the whole path's third differences plus the pose
/// prior (every other group as chosen, flips of the earlier ones
/// included) drop. The limbs hang from the key triangle and the pelvis
/// only, so no group's candidates move. (A second pass over the groups
/// changed the 32 views of `exact_2d_every_view_reaches_the_target` by
/// 0.5 mm at most.)
fn flip_runs_by_prior(
    model: &BodyModel,
    sigma_acc: f64,
    pts: &mut [[DVec3; 16]],
    lifted: &mut [LiftedGroup],
) {
    let Ok(prior) = PosePrior::shipped() else {
        return;
    };
    let full = prior.marginal(PRIOR_DIM);
    for g in lifted.iter_mut().filter(|g| g.jerk) {
        // Flips only ever reach the path's candidate mirrored by some
        // mask: the prior of those alone (the others never enter the
        // cost, and with `lift_grid` they are most of them).
        let masks = 1usize << g.group.len();
        let cost: Vec<Vec<f64>> = (&*pts, &g.cands, &g.codes, &g.path)
            .into_par_iter()
            .map(|(p, ck, codes, &at)| {
                let mut c = vec![f64::INFINITY; ck.len()];
                for i in (0..masks).filter_map(|m| flipped(codes, at, m, g.grid)) {
                    let mut q = *p;
                    for (&(child, _), x) in g.group.iter().zip(&ck[i]) {
                        q[child] = *x;
                    }
                    c[i] = 2.0 * RUN_PRIOR_WEIGHT * full.cost(&pose_features(&q));
                }
                c
            })
            .collect();
        let lens: Vec<f64> = g.group.iter().map(|&(c, k)| link(model, c, k)).collect();
        let flip = |k: usize, at: usize, mask: usize| flipped(&g.codes[k], at, mask, g.grid);
        // With the grid the path may cross wherever the roots lie within
        // its span, and a run may end there.
        let crossing = if g.grid > 0 {
            RUN_CROSSING.max(g.span)
        } else {
            RUN_CROSSING
        };
        let (cands, unary) = (&g.cands, &g.unary);
        if flip_runs(
            cands,
            unary,
            &cost,
            &lens,
            crossing,
            sigma_acc,
            flip,
            &mut g.path,
        ) {
            for (k, p) in pts.iter_mut().enumerate() {
                for (bit, &(child, _)) in g.group.iter().enumerate() {
                    p[child] = g.cands[k][g.path[k]][bit];
                }
            }
        }
    }
}

/// [`viterbi3`]'s cost of `path` over frames `lo..hi`, with `prior` added
/// to the unary: each frame's, and the third differences of the stencils
/// within.
fn jerk_cost(
    cands: &[Vec<Vec<DVec3>>],
    unary: &[Vec<f64>],
    prior: &[Vec<f64>],
    w: f64,
    path: &[usize],
    lo: usize,
    hi: usize,
) -> f64 {
    let mut c = 0.0;
    for k in lo..hi {
        c += unary[k][path[k]] + prior[k][path[k]];
        if k >= lo + 3 {
            let x = |d: usize| &cands[k - d][path[k - d]];
            for (((a, b), c3), d) in x(0).iter().zip(x(1)).zip(x(2)).zip(x(3)) {
                c += w * (*a - 3.0 * *b + 3.0 * *c3 - *d).length_squared();
            }
        }
    }
    c
}

/// The candidate of frame `k`'s `codes` that is candidate `at` with the
/// members of `mask` (one bit a member) mirrored in depth, if the frame has
/// it (a lower member's grid depends on where its upper one lies).
fn flipped(codes: &[Codes], at: usize, mask: usize, grid: usize) -> Option<usize> {
    let mut c = codes[at];
    for (b, x) in c.iter_mut().enumerate() {
        if (mask >> b) & 1 == 1 {
            *x = mirror_code(*x, grid);
        }
    }
    codes.iter().position(|x| *x == c)
}

/// Flips runs of `path` (candidate indices; `flip(k, at, mask)` is frame
/// `k`'s candidate `at` with the members of `mask`, one bit a member,
/// mirrored, [`flipped`]) between a member's crossings (its roots closer
/// than `crossing` of its length at a local least distance, [`RUN_CROSSING`]), or a crossing
/// and the clip's start or end: the member's bit, and for the upper
/// member its lower one's too (the whole limb mirrored); each run's end
/// at the crossing's frame or the next. The best flip of each run that
/// lowers [`jerk_cost`] with `prior` is kept; up to three passes.
/// Whether anything was flipped.
#[allow(clippy::too_many_arguments)]
fn flip_runs(
    cands: &[Vec<Vec<DVec3>>],
    unary: &[Vec<f64>],
    prior: &[Vec<f64>],
    lens: &[f64],
    crossing: f64,
    sigma: f64,
    flip: impl Fn(usize, usize, usize) -> Option<usize>,
    path: &mut [usize],
) -> bool {
    let n = path.len();
    let w = 1.0 / (sigma * sigma);
    let mut any = false;
    for _ in 0..3 {
        let mut improved = false;
        for (bit, &len) in lens.iter().enumerate() {
            if len < ZERO_BONE_M {
                continue;
            }
            let sep: Vec<f64> = (0..n)
                .map(|k| {
                    flip(k, path[k], 1 << bit).map_or(f64::INFINITY, |o| {
                        cands[k][path[k]][bit].distance(cands[k][o][bit])
                    })
                })
                .collect();
            let mut bounds = vec![0];
            bounds.extend((1..n.saturating_sub(1)).filter(|&k| {
                sep[k] <= sep[k - 1] && sep[k] <= sep[k + 1] && sep[k] < crossing * len
            }));
            bounds.push(n);
            let masks: &[usize] = if bit + 1 < lens.len() {
                &[1 << bit, (1 << bit) | (1 << (bit + 1))]
            } else {
                &[1 << bit]
            };
            let mut trial = path.to_vec();
            for run in bounds.windows(2) {
                let mut best: Option<(f64, usize, usize, usize)> = None;
                for (ds, de) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let s = if run[0] == 0 { 0 } else { run[0] + ds };
                    let e = if run[1] == n { n } else { (run[1] + de).min(n) };
                    if s >= e {
                        continue;
                    }
                    let (lo, hi) = (s.saturating_sub(3), (e + 3).min(n));
                    let now = jerk_cost(cands, unary, prior, w, path, lo, hi);
                    for &mask in masks {
                        trial[lo..hi].copy_from_slice(&path[lo..hi]);
                        let all = (s..e).all(|k| match flip(k, path[k], mask) {
                            Some(o) => {
                                trial[k] = o;
                                true
                            }
                            None => false,
                        });
                        if !all {
                            continue;
                        }
                        let d = jerk_cost(cands, unary, prior, w, &trial, lo, hi) - now;
                        if d < -1e-9 && best.is_none_or(|b| d < b.0) {
                            best = Some((d, s, e, mask));
                        }
                    }
                }
                if let Some((_, s, e, mask)) = best {
                    for k in s..e {
                        // Every frame of the run has its flip (tried above).
                        if let Some(o) = flip(k, path[k], mask) {
                            path[k] = o;
                        }
                        trial[k] = path[k];
                    }
                    improved = true;
                }
            }
        }
        any |= improved;
        if !improved {
            break;
        }
    }
    any
}

/// The most members a group has ([`GROUPS`]' arms and legs).
const MAX_MEMBERS: usize = 4;

/// Which point of its ray a group member took: 0 the near root, 1 the far
/// one (the same point when there is one), `2 + i` the `i`-th of
/// [`ReconParams::lift_grid`]'s points between them.
type Codes = [u8; MAX_MEMBERS];

/// The `i`-th of `count` points between two roots, as a share of the
/// half-gap from their midpoint (the ray's foot): evenly spaced inside
/// (−1, 1), so that point `count − 1 − i` is its mirror.
fn grid_share(i: usize, count: usize) -> f64 {
    -1.0 + 2.0 * (i + 1) as f64 / (count + 1) as f64
}

/// `code`'s depth mirror about the ray's foot: near and far swap, a grid
/// point takes its mirror.
fn mirror_code(code: u8, grid: usize) -> u8 {
    match code {
        0 => 1,
        1 => 0,
        g => (2 + grid - 1 - (g as usize - 2)) as u8,
    }
}

/// One frame's candidates for a group: every combination of its joints'
/// roots (and grid points), as whole poses, with their unary costs (`Σr²`,
/// the DP's units), each joint's number of roots and what each member
/// took. The combinations of roots alone come first, the `bit`-th
/// member's root in bit `bit` of the index; those with a grid point after
/// them.
struct GroupCandidates {
    poses: Vec<[DVec3; 16]>,
    unary: Vec<f64>,
    roots: Vec<u8>,
    codes: Vec<Codes>,
}

/// The candidates of `group` in frame `k`, the groups `before` it lifted
/// already, from the placed joints of `pk` (step 2): ray–sphere roots, a
/// ray's miss, the anatomy rules, rigid distances to placed joints, the
/// hinges' limits and the pose prior's marginal `prior` over the groups
/// placed with this one; for a limb or the head, with `lift_grid`, the
/// points between close roots at their distances' misfit.
#[allow(clippy::too_many_arguments)]
fn group_candidates(
    obs: &Observations,
    model: &BodyModel,
    params: &ReconParams,
    sigma_acc: f64,
    prior: Option<&Marginal>,
    k: usize,
    before: &[&[(usize, usize)]],
    group: &[(usize, usize)],
    pk: &[DVec3; 16],
) -> GroupCandidates {
    let penalty = (params.anatomy_penalty_mps2 / params.accel_mps2).powi(2);
    let grid = if group.len() <= 2 {
        params.lift_grid
    } else {
        0
    };
    // Members placed one after another, each partial combination expanded
    // by the next member's options (its roots depend on where its
    // neighbour went).
    let mut partial: Vec<([DVec3; 16], f64, Codes)> = vec![(*pk, 0.0, [0; MAX_MEMBERS])];
    let mut nk = Vec::with_capacity(group.len());
    for (bit, &(child, known)) in group.iter().enumerate() {
        let len = link(model, child, known);
        let mut next = Vec::with_capacity(partial.len() * (2 + grid));
        for (pi, (p, u, codes)) in partial.iter().enumerate() {
            let base = p[known];
            let mut options: Vec<(DVec3, f64)> = Vec::with_capacity(2 + grid);
            if len < ZERO_BONE_M {
                options.extend([(base, 0.0), (base, 0.0)]);
                if pi == 0 {
                    nk.push(1);
                }
            } else {
                let roots = match ray_or_nearest(obs, k, child) {
                    Some(ray) => ray_sphere(ray, base, len, params.tangent_tol),
                    // Never seen: straight away from the camera.
                    None => Roots::Tangent(base + base.normalize_or_zero() * len),
                };
                if pi == 0 {
                    nk.push(roots.count());
                }
                let miss = match roots {
                    Roots::Miss { distance_m, .. } => {
                        ((distance_m - len) / params.sigma_bone_m).powi(2) * sigma_acc.powi(2)
                    }
                    _ => 0.0,
                };
                options.extend(roots.candidates().map(|x| (x, miss)));
                // One member off its roots at a time: a crossing of both
                // bones in one frame is rare, and the DP's work grows with
                // the fourth power of the candidates.
                let on_grid = codes.iter().any(|&c| c >= 2);
                if let Roots::Two { near, far } = roots {
                    if grid > 0 && !on_grid && near.distance(far) < params.lift_grid_span * len {
                        let sigma = params.lift_grid_sigma * len;
                        let (mid, half) = ((near + far) * 0.5, (far - near) * 0.5);
                        options.extend((0..grid).map(|i| {
                            let x = mid + half * grid_share(i, grid);
                            let r = (x.distance(base) - len) / sigma;
                            (x, r * r * sigma_acc.powi(2))
                        }));
                    }
                }
            }
            for (code, &(x, cost)) in options.iter().enumerate() {
                let mut p = *p;
                let mut u = u + cost;
                let mut codes = *codes;
                codes[bit] = code as u8;
                if len < ZERO_BONE_M {
                    p[child] = x;
                    next.push((p, u, codes));
                    continue;
                }
                if violates(child, x, &p) || hinge_violates(child, x, &p) {
                    u += penalty * sigma_acc.powi(2);
                }
                p[child] = x;
                // Rigid distances to joints already placed (the pelvis).
                for (q, &(a, b)) in RIGID_PAIRS.iter().enumerate() {
                    let other = if a == child {
                        b
                    } else if b == child {
                        a
                    } else {
                        continue;
                    };
                    if other == known || !placed(other, before, group, bit) {
                        continue;
                    }
                    let r = ((p[child] - p[other]).length() - model.rigid[q]) / params.sigma_bone_m;
                    u += r * r * sigma_acc.powi(2);
                }
                next.push((p, u, codes));
            }
        }
        partial = next;
    }
    // The combinations of roots alone at their bit indices, then the rest.
    let combos = 1usize << group.len();
    let mut order: Vec<usize> = vec![usize::MAX; combos];
    let mut extra = Vec::new();
    for (i, (_, _, codes)) in partial.iter().enumerate() {
        if codes.iter().all(|&c| c < 2) {
            let at: usize = (0..group.len()).map(|b| (codes[b] as usize) << b).sum();
            order[at] = i;
        } else {
            extra.push(i);
        }
    }
    order.extend(extra);
    let mut ck = Vec::with_capacity(order.len());
    let mut uk = Vec::with_capacity(order.len());
    let mut codes = Vec::with_capacity(order.len());
    for i in order {
        let (p, mut u, c) = partial[i];
        // The hinges this group closes, at the refinement's weight
        // (its cost is ½r², the DP's Σ|Δ²|²/σ², twice as much).
        for (hinge, &(_, _, lower, _)) in HINGES.iter().enumerate() {
            if params.joint_limit_weight > 0.0 && group.iter().any(|&(c, _)| c == lower) {
                if let Some((e, _)) = limit_residual(&p, hinge) {
                    u += (params.joint_limit_weight * e).powi(2) * sigma_acc.powi(2);
                }
            }
        }
        // The prior's negative log density is a cost in `½Σr²`;
        // the DP's unary counts `Σr²`.
        if let Some(m) = prior {
            u += 2.0 * params.prior_weight * m.cost(&pose_features(&p)) * sigma_acc.powi(2);
        }
        ck.push(p);
        uk.push(u / sigma_acc.powi(2));
        codes.push(c);
    }
    GroupCandidates {
        poses: ck,
        unary: uk,
        roots: nk,
        codes,
    }
}

/// The bones whose depth sign [`flip_search`] revisits: (child, parent,
/// the child's descendants, which move with it). The trunk's bones carry
/// whole limbs (the spine the pelvis and both legs).
const FLIP_BONES: [(usize, usize, &[usize]); 14] = [
    (j::HEAD, j::NECK, &[]),
    (j::L_SHOULDER, j::CHEST, &[j::L_ELBOW, j::L_WRIST]),
    (j::R_SHOULDER, j::CHEST, &[j::R_ELBOW, j::R_WRIST]),
    (j::L_ELBOW, j::L_SHOULDER, &[j::L_WRIST]),
    (j::R_ELBOW, j::R_SHOULDER, &[j::R_WRIST]),
    (j::L_WRIST, j::L_ELBOW, &[]),
    (j::R_WRIST, j::R_ELBOW, &[]),
    (
        j::ROOT,
        j::CHEST,
        &[
            j::L_HIP,
            j::R_HIP,
            j::L_KNEE,
            j::R_KNEE,
            j::L_ANKLE,
            j::R_ANKLE,
        ],
    ),
    (j::L_HIP, j::ROOT, &[j::L_KNEE, j::L_ANKLE]),
    (j::R_HIP, j::ROOT, &[j::R_KNEE, j::R_ANKLE]),
    (j::L_KNEE, j::L_HIP, &[j::L_ANKLE]),
    (j::R_KNEE, j::R_HIP, &[j::R_ANKLE]),
    (j::L_ANKLE, j::L_KNEE, &[]),
    (j::R_ANKLE, j::R_KNEE, &[]),
];

/// The bones whose runs also try the whole body mirrored in depth (the
/// key triangle's twin with every bone below it): the spine, a shoulder
/// and the thighs, whose crossings bound the runs where the trunk's tilt
/// can be wrong.
const BODY_MIRROR_RUNS: [usize; 4] = [j::ROOT, j::L_SHOULDER, j::L_KNEE, j::R_KNEE];

/// A bone is near its crossing (its two roots close, so a path may switch
/// there) while the sine of its angle out of the plane perpendicular to
/// the viewing ray is below this.
const CROSSING_SIN: f64 = 0.2;

/// Frames either side of a run that its local refinement also moves.
const FLIP_MARGIN: usize = 3;

/// Passes of [`flip_search`] over every bone, each followed by a
/// refinement of the whole clip; it stops early when a pass keeps no move.
const FLIP_PASSES: usize = 3;

/// The least drop of the clip's cost (`½Σr²`) for which [`flip_search`]
/// keeps a move: reprojection-equivalent branches that tie (exact 2D, a
/// bone that stays near its crossing) keep the DP's choice.
const FLIP_MIN_GAIN: f64 = 5.0;

/// The observations of frames `a..b`.
fn window(obs: &Observations, a: usize, b: usize) -> Observations {
    Observations {
        first_frame: obs.first_frame + a,
        fps: obs.fps,
        rays: obs.rays[a..b].to_vec(),
        pixels: obs.pixels[a..b].to_vec(),
        weight: obs.weight[a..b].to_vec(),
        focal_px: obs.focal_px,
    }
}

/// `x` moved along its own viewing ray to the depth mirrored about
/// `z_about` (`2·z_about − z`): the same pixel, and under near-weak
/// perspective the same distances within the mirrored set.
pub(crate) fn depth_mirror(x: DVec3, z_about: f64) -> DVec3 {
    x * ((2.0 * z_about - x.z) / x.z)
}

/// Step 3b `[O]`: a bone's depth sign can only change where it crosses the
/// plane perpendicular to its viewing ray, and between two crossings the
/// DP and the refinement keep whichever branch they took, even when the
/// other is better for the whole clip. For every bone of [`FLIP_BONES`]
/// and every run of frames between its crossings, these versions of the
/// run are tried: the child on its other root (reflected along its ray
/// about the foot of the perpendicular from the parent, descendants
/// carried); the child's whole subtree mirrored in depth about the parent
/// (a whole leg, arm or lower body: each joint on its ray at the mirrored
/// depth); and, on the runs of [`BODY_MIRROR_RUNS`], the whole body
/// mirrored in depth about the chest (the key triangle's P3P twin). Each,
/// and the run as it is, is refined locally with every joint free (the
/// run and [`FLIP_MARGIN`] frames either side), and the one of least cost
/// in the clip is kept where it gains at least [`FLIP_MIN_GAIN`]: a basin
/// search over the branches the DP could not tell apart. Passes repeat ([`FLIP_PASSES`]) with a refinement
/// of the whole clip between them, while moves are kept. Returns whether
/// anything moved.
fn flip_search(
    obs: &Observations,
    model: &BodyModel,
    params: &ReconParams,
    sigma_acc: f64,
    pts: &mut [[DVec3; 16]],
) -> bool {
    let mut any = false;
    for pass in 0..FLIP_PASSES {
        if pass > 0 {
            refine(obs, model, params, sigma_acc, pts);
        }
        let moved = flip_pass(obs, model, params, sigma_acc, pts);
        any |= moved;
        if !moved {
            break;
        }
    }
    any
}

/// One pass of [`flip_search`] over every bone; whether a move was kept.
fn flip_pass(
    obs: &Observations,
    model: &BodyModel,
    params: &ReconParams,
    sigma_acc: f64,
    pts: &mut [[DVec3; 16]],
) -> bool {
    let n = pts.len();
    let mut any = false;
    // The pose prior judges the versions with the data: mirror branches
    // tie on the data, not on how people move.
    let prior = prior_marginals(params).and_then(|m| m.last().cloned());
    let prior_cost = |t: &[[DVec3; 16]]| -> f64 {
        prior.as_ref().map_or(0.0, |m| {
            params.prior_weight * t.iter().map(|p| m.cost(&pose_features(p))).sum::<f64>()
        })
    };
    for &(child, parent, carried) in &FLIP_BONES {
        let len = link(model, child, parent);
        if len < ZERO_BONE_M {
            continue;
        }
        // Signed out-of-plane sine per frame; 0 where the child is lost.
        let side: Vec<f64> = (0..n)
            .map(|k| match obs.rays[k][child] {
                Some(r) => r.normalize().dot(pts[k][child] - pts[k][parent]) / len,
                None => 0.0,
            })
            .collect();
        let mut k = 0;
        while k < n {
            if side[k].abs() < CROSSING_SIN {
                k += 1;
                continue;
            }
            let start = k;
            let sign = side[k].signum();
            while k < n && side[k] * sign >= CROSSING_SIN {
                k += 1;
            }
            let (a, b) = (start, k);
            let (wa, wb) = (a.saturating_sub(FLIP_MARGIN), (b + FLIP_MARGIN).min(n));
            // Judged in the clip: the window and the two frames either side
            // its accelerations reach, whose cost alone can change. No move
            // can gain more than that cost: below the least gain kept, the
            // run is left as it is (exact 2D, where all its versions tie).
            let (ea, eb) = (wa.saturating_sub(2), (wb + 2).min(n));
            let ext = window(obs, ea, eb);
            let w = Weights::new(&ext, params, sigma_acc);
            let mut trial = pts[ea..eb].to_vec();
            let data_now = cost(&ext, model, &w, &trial);
            if data_now < FLIP_MIN_GAIN {
                continue;
            }
            let now = data_now + prior_cost(&trial);
            let keep = pts[wa..wb].to_vec();
            let run = a - wa..b - wa;
            let moved = std::iter::once(&child).chain(carried);
            let mut flip = keep.clone();
            for f in &mut flip[run.clone()] {
                let u = f[child].normalize_or_zero();
                let d = -2.0 * u.dot(f[child] - f[parent]) * u;
                for &c in moved.clone() {
                    f[c] += d;
                }
            }
            let mut mirror = keep.clone();
            for f in &mut mirror[run.clone()] {
                let z = f[parent].z;
                for &c in moved.clone() {
                    f[c] = depth_mirror(f[c], z);
                }
            }
            let mut tries = vec![keep.clone(), flip, mirror];
            if BODY_MIRROR_RUNS.contains(&child) {
                let mut body = keep;
                for f in &mut body[run] {
                    let z = f[j::CHEST].z;
                    *f = f.map(|x| depth_mirror(x, z));
                }
                tries.push(body);
            }
            let sub = window(obs, wa, wb);
            // The versions are independent: refined on both cores.
            tries.par_iter_mut().for_each(|t| {
                refine(&sub, model, params, sigma_acc, t);
            });
            let mut best = (now - FLIP_MIN_GAIN, None);
            for (i, cand) in tries.iter().enumerate() {
                trial[wa - ea..wb - ea].copy_from_slice(cand);
                let c = cost(&ext, model, &w, &trial) + prior_cost(&trial);
                if c < best.0 {
                    best = (c, Some(i));
                }
            }
            if let Some(i) = best.1 {
                pts[wa..wb].copy_from_slice(&tries[i]);
                any |= i > 0;
            }
        }
    }
    any
}

/// The hinges whose limits the refinement keeps `[O]`: (upper joint,
/// hinge, lower joint, the sign of flexion about the trunk's left–right
/// axis). The knee bends the shank backward, the elbow the forearm
/// forward, whatever the hip's or shoulder's flexion.
const HINGES: [(usize, usize, usize, f64); 4] = [
    (j::L_HIP, j::L_KNEE, j::L_ANKLE, 1.0),
    (j::R_HIP, j::R_KNEE, j::R_ANKLE, 1.0),
    (j::L_SHOULDER, j::L_ELBOW, j::L_WRIST, -1.0),
    (j::R_SHOULDER, j::R_ELBOW, j::R_WRIST, -1.0),
];

/// Hyper-extension allowed before the limit pulls: sin 5°.
const LIMIT_SIN: f64 = 0.087_155_742_747_658_17;

/// A hinge's limit residual `−sin 5° − flexion` (positive past the limit)
/// with its gradient with respect to the upper, hinge and lower joints,
/// the trunk's axis held (it comes from other joints; Gauss–Newton takes
/// it as fixed for a step, the cost uses it exact). `None` within the
/// limit or for a degenerate limb.
fn limit_residual(p: &[DVec3; 16], hinge: usize) -> Option<(f64, [DVec3; 3])> {
    let (a, b, c, flex) = HINGES[hinge];
    let axis = if hinge < 2 {
        p[j::L_HIP] - p[j::R_HIP]
    } else {
        p[j::L_SHOULDER] - p[j::R_SHOULDER]
    }
    .normalize_or_zero();
    let (du, dv) = (p[b] - p[a], p[c] - p[b]);
    let (lu, lv) = (du.length(), dv.length());
    if axis == DVec3::ZERO || lu < ZERO_BONE_M || lv < ZERO_BONE_M {
        return None;
    }
    let (u, v) = (du / lu, dv / lv);
    // Signed sine of the bend about the axis: s = axis·(u × v).
    let s = axis.dot(u.cross(v));
    let excess = -LIMIT_SIN - flex * s;
    if excess <= 0.0 {
        return None;
    }
    let perp = |w: DVec3, g: DVec3| g - w * w.dot(g);
    let gu = perp(u, v.cross(axis)) / lu * -flex;
    let gv = perp(v, axis.cross(u)) / lv * -flex;
    Some((excess, [-gu, gu - gv, gv]))
}

/// The hinges of a frame past their limits, when limits are on: (joints,
/// residual, gradient).
fn limits<'a>(
    p: &'a [DVec3; 16],
    w: &'a Weights,
) -> impl Iterator<Item = ([usize; 3], f64, [DVec3; 3])> + 'a {
    HINGES
        .iter()
        .enumerate()
        .filter(move |_| w.limit > 0.0)
        .filter_map(move |(hinge, &(a, b, c, _))| {
            limit_residual(p, hinge).map(|(e, g)| ([a, b, c], e, g))
        })
}

/// Residual weights of the refinement.
struct Weights {
    /// Per frame and joint: `√w·f/σ_px` (0 where lost).
    reproj: Vec<[f64; 16]>,
    bone: f64,
    acc: f64,
    limit: f64,
}

impl Weights {
    fn new(obs: &Observations, params: &ReconParams, sigma_acc: f64) -> Weights {
        Weights {
            reproj: obs
                .weight
                .iter()
                .map(|ws| std::array::from_fn(|jn| ws[jn].sqrt() * obs.focal_px / params.sigma_px))
                .collect(),
            bone: 1.0 / params.sigma_bone_m,
            acc: if obs.len() >= 3 { 1.0 / sigma_acc } else { 0.0 },
            limit: params.joint_limit_weight,
        }
    }
}

/// The refinement's cost `½Σr²`.
fn cost(obs: &Observations, model: &BodyModel, w: &Weights, pts: &[[DVec3; 16]]) -> f64 {
    let mut c = 0.0;
    for (k, p) in pts.iter().enumerate() {
        for (jn, &x) in p.iter().enumerate() {
            if let Some(r) = obs.rays[k][jn] {
                if x.z <= 1e-9 {
                    return f64::INFINITY;
                }
                let s = w.reproj[k][jn];
                c += s * s * ((x.x / x.z - r.x).powi(2) + (x.y / x.z - r.y).powi(2));
            }
        }
        for (q, &(a, b)) in RIGID_PAIRS.iter().enumerate() {
            let dl = model.rigid[q];
            let v = p[a] - p[b];
            c += w.bone
                * w.bone
                * if dl < ZERO_BONE_M {
                    v.length_squared()
                } else {
                    (v.length() - dl).powi(2)
                };
        }
        for (_, e, _) in limits(p, w) {
            c += (w.limit * e).powi(2);
        }
        if k >= 1 && k + 1 < pts.len() {
            for jn in 0..16 {
                c += w.acc
                    * w.acc
                    * (pts[k + 1][jn] - 2.0 * p[jn] + pts[k - 1][jn]).length_squared();
            }
        }
    }
    0.5 * c
}

/// Adds `s·a·bᵀ` for 3-vectors into the 3×3 block (ra, rb) of the
/// column-major `m×m` block `h`.
fn add_outer(h: &mut [f64], m: usize, ra: usize, rb: usize, a: DVec3, b: DVec3, s: f64) {
    for jx in 0..3 {
        let col = &mut h[(rb + jx) * m + ra..(rb + jx) * m + ra + 3];
        for (i, c) in col.iter_mut().enumerate() {
            *c += s * a[i] * b[jx];
        }
    }
}

/// Gauss–Newton with Levenberg damping on every position of every frame
/// (module doc, step 3).
fn refine(
    obs: &Observations,
    model: &BodyModel,
    params: &ReconParams,
    sigma_acc: f64,
    pts: &mut [[DVec3; 16]],
) -> f64 {
    refine_with(obs, model, params, sigma_acc, pts, None)
}

/// [`refine`], with the bone lengths' scales as unknowns too when
/// `lengths` is given ([`crate::lengths`]): the model is `lengths`'s, its
/// scales are updated, and the cost returned includes their prior.
fn refine_with(
    obs: &Observations,
    model: &BodyModel,
    params: &ReconParams,
    sigma_acc: f64,
    pts: &mut [[DVec3; 16]],
    mut lengths: Option<&mut BoneLengths>,
) -> f64 {
    let n = pts.len();
    let w = Weights::new(obs, params, sigma_acc);
    let m = 48;
    let mm = m * m;
    // With lengths free: the current model and, per iteration, the
    // scales' columns of JᵀJ (`hxs`, one frame-major column per group),
    // their own block and gradient.
    let mut fitted = match &lengths {
        Some(l) => l.model(&l.scale).unwrap_or_else(|_| model.clone()),
        None => model.clone(),
    };
    let nl = if lengths.is_some() { LENGTH_GROUPS } else { 0 };
    let mut hxs = vec![0.0; nl * n * m];
    let mut ycols = vec![0.0; nl * n * m];
    let mut hss = [[0.0; LENGTH_GROUPS]; LENGTH_GROUPS];
    let mut gs = [0.0; LENGTH_GROUPS];
    let prior_cost = |l: &Option<&mut BoneLengths>, s: &[f64; LENGTH_GROUPS]| {
        l.as_ref().map_or(0.0, |l| l.prior_cost(s))
    };
    let wa2 = w.acc * w.acc;
    // The acceleration part of JᵀJ: scalars per frame pair.
    let mut acc_diag = vec![0.0; n];
    let mut o1 = vec![0.0; n.saturating_sub(1)];
    let mut o2 = vec![0.0; n.saturating_sub(2)];
    for k in 1..n.saturating_sub(1) {
        acc_diag[k - 1] += wa2;
        acc_diag[k] += 4.0 * wa2;
        acc_diag[k + 1] += wa2;
        o1[k - 1] -= 2.0 * wa2;
        o1[k] -= 2.0 * wa2;
        o2[k - 1] += wa2;
    }
    // Buffers shared by every iteration: the frames' blocks of JᵀJ, the
    // gradient, the step, the trial positions and the band's factor.
    let mut hess = vec![0.0; n * mm];
    let mut g = vec![0.0; n * m];
    let mut step = vec![0.0; n * m];
    let mut trial = pts.to_vec();
    let mut band = BandSolver::new(n, m);
    let mut scale = lengths.as_ref().map_or([0.0; LENGTH_GROUPS], |l| l.scale);
    let mut current = cost(obs, &fitted, &w, pts) + prior_cost(&lengths, &scale);
    let mut lambda = 1e-4;
    for _ in 0..params.refine_iterations {
        let model = &fitted;
        hess.fill(0.0);
        g.fill(0.0);
        for (k, (h, gk)) in hess
            .chunks_exact_mut(mm)
            .zip(g.chunks_exact_mut(m))
            .enumerate()
        {
            let p = &pts[k];
            for jn in 0..16 {
                let Some(r) = obs.rays[k][jn] else {
                    continue;
                };
                let x = p[jn];
                let s2 = w.reproj[k][jn].powi(2);
                let iz = 1.0 / x.z;
                let ju = DVec3::new(iz, 0.0, -x.x * iz * iz);
                let jv = DVec3::new(0.0, iz, -x.y * iz * iz);
                let (ru, rv) = (x.x * iz - r.x, x.y * iz - r.y);
                add_outer(h, m, 3 * jn, 3 * jn, ju, ju, s2);
                add_outer(h, m, 3 * jn, 3 * jn, jv, jv, s2);
                for i in 0..3 {
                    gk[3 * jn + i] += s2 * (ju[i] * ru + jv[i] * rv);
                }
            }
            let b2 = w.bone * w.bone;
            for (q, &(a, b)) in RIGID_PAIRS.iter().enumerate() {
                let dl = model.rigid[q];
                let v = p[a] - p[b];
                if dl < ZERO_BONE_M {
                    for i in 0..3 {
                        let (ia, ib) = (3 * a + i, 3 * b + i);
                        h[ia * m + ia] += b2;
                        h[ib * m + ib] += b2;
                        h[ib * m + ia] -= b2;
                        h[ia * m + ib] -= b2;
                        gk[ia] += b2 * v[i];
                        gk[ib] -= b2 * v[i];
                    }
                    continue;
                }
                let len = v.length().max(1e-12);
                let u = v / len;
                let res = len - dl;
                add_outer(h, m, 3 * a, 3 * a, u, u, b2);
                add_outer(h, m, 3 * b, 3 * b, u, u, b2);
                add_outer(h, m, 3 * a, 3 * b, u, u, -b2);
                add_outer(h, m, 3 * b, 3 * a, u, u, -b2);
                for i in 0..3 {
                    gk[3 * a + i] += b2 * u[i] * res;
                    gk[3 * b + i] -= b2 * u[i] * res;
                }
            }
            let l2 = w.limit * w.limit;
            for (joints, e, grad) in limits(p, &w) {
                for (ga, &ja) in grad.iter().zip(&joints) {
                    for (gb, &jb) in grad.iter().zip(&joints) {
                        add_outer(h, m, 3 * ja, 3 * jb, *ga, *gb, l2);
                    }
                    for i in 0..3 {
                        gk[3 * ja + i] += l2 * e * ga[i];
                    }
                }
            }
            if n >= 3 {
                for jn in 0..16 {
                    // Gradient of ½Σ|Δ²x|²·wa²: Dᵀ(D·x) per coordinate.
                    let mut gsum = DVec3::ZERO;
                    for (c, coef) in [
                        (k as isize - 1, 1.0),
                        (k as isize, -2.0),
                        (k as isize + 1, 1.0),
                    ] {
                        if c >= 1 && (c as usize) + 1 < n {
                            let c = c as usize;
                            gsum += coef * (pts[c + 1][jn] - 2.0 * pts[c][jn] + pts[c - 1][jn]);
                        }
                    }
                    for i in 0..3 {
                        gk[3 * jn + i] += wa2 * gsum[i];
                    }
                }
            }
            for i in 0..m {
                // The time couplings, shared by all coordinates.
                h[i * m + i] += acc_diag[k];
            }
        }
        if let Some(l) = &lengths {
            length_terms(l, &scale, model, &w, pts, &mut hxs, &mut hss, &mut gs);
        }
        let mut accepted = false;
        for _ in 0..6 {
            let damped = band.factor(&o1, &o2, |k, out| {
                let h = &hess[k * mm..(k + 1) * mm];
                out.copy_from_slice(h);
                for i in 0..m {
                    out[i * m + i] += lambda * h[i * m + i].max(1e-9);
                }
            });
            if damped.is_none() {
                lambda *= 10.0;
                continue;
            }
            for (s, gi) in step.iter_mut().zip(&g) {
                *s = -gi;
            }
            band.solve(&mut step);
            let mut trial_scale = scale;
            if nl > 0 {
                let Some(ds) = schur_step(&band, &hxs, &mut ycols, &hss, &gs, lambda, &mut step)
                else {
                    lambda *= 10.0;
                    continue;
                };
                for (t, d) in trial_scale.iter_mut().zip(ds) {
                    *t += d;
                }
                trial_scale = lengths
                    .as_ref()
                    .map_or(trial_scale, |l| l.clamp(trial_scale));
            }
            for (t, p) in trial.iter_mut().zip(pts.iter()) {
                *t = *p;
            }
            for (k, t) in trial.iter_mut().enumerate() {
                for (jn, x) in t.iter_mut().enumerate() {
                    let o = k * m + 3 * jn;
                    *x += DVec3::new(step[o], step[o + 1], step[o + 2]);
                }
            }
            let trial_model = match &lengths {
                Some(l) => match l.model(&trial_scale) {
                    Ok(tm) => Some(tm),
                    Err(_) => {
                        lambda *= 10.0;
                        continue;
                    }
                },
                None => None,
            };
            let c = cost(obs, trial_model.as_ref().unwrap_or(model), &w, &trial)
                + prior_cost(&lengths, &trial_scale);
            if c < current {
                pts.copy_from_slice(&trial);
                if let (Some(tm), Some(l)) = (trial_model, lengths.as_deref_mut()) {
                    scale = trial_scale;
                    l.scale = scale;
                    fitted = tm;
                }
                let gain = (current - c) / current.max(1e-300);
                current = c;
                lambda = (lambda * 0.3).max(1e-9);
                accepted = true;
                if gain < 1e-10 {
                    return current;
                }
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            return current;
        }
    }
    current
}

/// The bone-length scales' parts of the normal equations at `scale`:
/// `hxs` (their columns against the positions, one frame-major column per
/// group), `hss` and `gs` (their own block and gradient, the prior's
/// included), for the rigid residuals `|pₐ − p_b| − d_q(scale)`.
#[allow(clippy::too_many_arguments)]
fn length_terms(
    l: &BoneLengths,
    scale: &[f64; LENGTH_GROUPS],
    model: &BodyModel,
    w: &Weights,
    pts: &[[DVec3; 16]],
    hxs: &mut [f64],
    hss: &mut [[f64; LENGTH_GROUPS]; LENGTH_GROUPS],
    gs: &mut [f64; LENGTH_GROUPS],
) {
    let m = 48;
    let nm = pts.len() * m;
    hxs.fill(0.0);
    *hss = [[0.0; LENGTH_GROUPS]; LENGTH_GROUPS];
    *gs = [0.0; LENGTH_GROUPS];
    let dd = l.rigid_partials(scale);
    let b2 = w.bone * w.bone;
    for (k, p) in pts.iter().enumerate() {
        for (q, &(a, b)) in RIGID_PAIRS.iter().enumerate() {
            let dl = model.rigid[q];
            if dl < ZERO_BONE_M {
                continue;
            }
            let v = p[a] - p[b];
            let len = v.length().max(1e-12);
            let u = v / len;
            let res = len - dl;
            for g in 0..LENGTH_GROUPS {
                // ∂r/∂scale_g of r = |pₐ − p_b| − d_q.
                let js = -dd[q][g];
                if js == 0.0 {
                    continue;
                }
                let col = &mut hxs[g * nm + k * m..g * nm + (k + 1) * m];
                for i in 0..3 {
                    col[3 * a + i] += b2 * u[i] * js;
                    col[3 * b + i] -= b2 * u[i] * js;
                }
                gs[g] += b2 * js * res;
                for h in 0..LENGTH_GROUPS {
                    hss[g][h] -= b2 * js * dd[q][h];
                }
            }
        }
    }
    for (r, grad) in l.prior_residuals(scale) {
        for g in 0..LENGTH_GROUPS {
            gs[g] += grad[g] * r;
            for h in 0..LENGTH_GROUPS {
                hss[g][h] += grad[g] * grad[h];
            }
        }
    }
}

/// The Schur complement on the length scales: with `band` factoring the
/// positions' damped block `A` and `step` holding `−A⁻¹g`, solves
/// `(H_ss − H_sxA⁻¹H_xs)·Δs = −g_s − H_sx·step` (H_ss damped by `lambda`),
/// makes `step` the positions' part `step − A⁻¹H_xs·Δs` and returns `Δs`;
/// `None` when the complement is not positive definite.
fn schur_step(
    band: &BandSolver,
    hxs: &[f64],
    ycols: &mut [f64],
    hss: &[[f64; LENGTH_GROUPS]; LENGTH_GROUPS],
    gs: &[f64; LENGTH_GROUPS],
    lambda: f64,
    step: &mut [f64],
) -> Option<[f64; LENGTH_GROUPS]> {
    let nm = step.len();
    ycols.copy_from_slice(hxs);
    for y in ycols.chunks_exact_mut(nm) {
        band.solve(y);
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut s = nalgebra::SMatrix::<f64, LENGTH_GROUPS, LENGTH_GROUPS>::zeros();
    let mut rhs = nalgebra::SVector::<f64, LENGTH_GROUPS>::zeros();
    for g in 0..LENGTH_GROUPS {
        let hg = &hxs[g * nm..(g + 1) * nm];
        for h in 0..LENGTH_GROUPS {
            s[(g, h)] = hss[g][h] - dot(hg, &ycols[h * nm..(h + 1) * nm]);
        }
        s[(g, g)] += lambda * hss[g][g].max(1e-9);
        rhs[g] = -gs[g] - dot(hg, step);
    }
    let ds = s.cholesky()?.solve(&rhs);
    if !ds.iter().all(|d| d.is_finite()) {
        return None;
    }
    for (g, y) in ycols.chunks_exact(nm).enumerate() {
        for (x, yi) in step.iter_mut().zip(y) {
            *x -= yi * ds[g];
        }
    }
    Some(std::array::from_fn(|g| ds[g]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::observations;
    use crate::synth::scene;

    #[test]
    fn joint_limits_pull_a_hyper_extended_knee_back() {
        // 131_01 seen from the front: the ankle's two ray–sphere roots
        // about the knee project to the same pixel at the same bone length,
        // one the true flexed knee, the other bent forward. A frame where
        // that other root hyper-extends the left knee by well past 5° is a
        // configuration the reprojection and bone terms cannot tell from
        // the truth; only the joint limit can.
        let motion = crate::synth::cmu_clip("131_01.bvh", 249);
        let sc = scene(&motion, 4.0, 0.0, 50.0).expect("scene");
        let (r, t) = sc.view.cam_from_world();
        let obs = observations(&sc.track, None, &sc.view).expect("observations");
        let len = sc.model.bone[j::L_ANKLE];
        let (k, truth, flipped, excess) = (0..obs.len())
            .find_map(|k| {
                let truth = sc.truth[k].map(|x| r * x + t);
                let roots = ray_sphere(obs.rays[k][j::L_ANKLE]?, truth[j::L_KNEE], len, 1e-3);
                let other = roots.candidates().into_iter().max_by(|a, b| {
                    a.distance(truth[j::L_ANKLE])
                        .total_cmp(&b.distance(truth[j::L_ANKLE]))
                })?;
                let mut flipped = truth;
                flipped[j::L_ANKLE] = other;
                let (e, _) = limit_residual(&flipped, 0)?;
                (e > 0.05 && e < 0.2 && limit_residual(&truth, 0).is_none())
                    .then_some((k, truth, flipped, e))
            })
            .expect("a frame whose other root hyper-extends the knee");
        let one = Observations {
            first_frame: obs.first_frame + k,
            rays: vec![obs.rays[k]],
            pixels: vec![obs.pixels[k]],
            weight: vec![obs.weight[k]],
            ..obs.clone()
        };
        let refined = |weight: f64| {
            let params = ReconParams {
                joint_limit_weight: weight,
                ..ReconParams::default()
            };
            let mut pts = vec![flipped];
            refine(&one, &sc.model, &params, 0.1, &mut pts);
            pts[0]
        };
        // Without the limit the wrong root is a minimum: nothing moves.
        let off = refined(0.0);
        assert!(off[j::L_ANKLE].distance(flipped[j::L_ANKLE]) < 1e-6);
        // With it the knee is brought within its limit by another
        // configuration that still projects within a pixel with every bone
        // within a millimetre of its length (in one frame the limit cannot
        // say which of the knee's and ankle's roots are true; continuity
        // does that). In frame 28 seen from the front the soft terms settle
        // 0.55 px off, the same after 60 iterations as after 6.
        let on = refined(100.0);
        let left = limit_residual(&on, 0).map_or(0.0, |(e, _)| e);
        let reproj = reprojection_rms_px(&one, &[on]);
        let bones = [(j::L_KNEE, j::L_HIP), (j::L_ANKLE, j::L_KNEE)]
            .map(|(c, p)| (on[c].distance(on[p]) - sc.model.bone[c]).abs());
        assert!(
            left < 0.005 && reproj < 1.0 && bones.iter().all(|&d| d < 1e-3),
            "frame {k}: excess sine {excess:.3} -> {left:.4}, {reproj:.3} px, bones off {bones:?} m"
        );
        // And the truth, within its limits, is left where it is.
        let mut pts = vec![truth];
        let params = ReconParams {
            joint_limit_weight: 100.0,
            ..ReconParams::default()
        };
        refine(&one, &sc.model, &params, 0.1, &mut pts);
        assert!(pts[0][j::L_ANKLE].distance(truth[j::L_ANKLE]) < 1e-6);
    }

    #[test]
    fn lift_grid_adds_mirrored_points_between_close_roots_and_keeps_the_roots() {
        // 131_01 from the front, the left arm from the true shoulder: in a
        // frame whose elbow's roots lie within `lift_grid_span` of the
        // upper arm, the grid's points lie on the elbow's ray between its
        // roots, in mirror pairs about the ray's foot, and the roots'
        // combinations come first, exactly as without the grid.
        let motion = crate::synth::cmu_clip("131_01.bvh", 249);
        let sc = scene(&motion, 4.0, 0.0, 50.0).expect("scene");
        let (r, t) = sc.view.cam_from_world();
        let obs = observations(&sc.track, None, &sc.view).expect("observations");
        let group = SPLIT_GROUPS[1];
        let len = link(&sc.model, j::L_ELBOW, j::L_SHOULDER);
        let grid = ReconParams {
            lift_grid: 5,
            ..ReconParams::default()
        };
        let (k, truth) = (0..obs.len())
            .find_map(|k| {
                let truth = sc.truth[k].map(|x| r * x + t);
                let ray = obs.rays[k][j::L_ELBOW]?;
                match ray_sphere(ray, truth[j::L_SHOULDER], len, 1e-3) {
                    Roots::Two { near, far }
                        if near.distance(far) < 0.5 * grid.lift_grid_span * len =>
                    {
                        Some((k, truth))
                    }
                    _ => None,
                }
            })
            .expect("a frame whose elbow's roots are close");
        let at = |p: &ReconParams| {
            group_candidates(
                &obs,
                &sc.model,
                p,
                0.1,
                None,
                k,
                &SPLIT_GROUPS[..1],
                group,
                &truth,
            )
        };
        let (plain, with) = (at(&ReconParams::default()), at(&grid));
        assert_eq!(plain.poses.len(), 4);
        for (i, c) in plain.codes.iter().enumerate() {
            assert_eq!([c[0] as usize, c[1] as usize], [i & 1, i >> 1]);
            assert_eq!(plain.poses[i], with.poses[i]);
            assert!((plain.unary[i] - with.unary[i]).abs() < 1e-12);
        }
        // The elbow's five points, each with both of the wrist's roots.
        assert_eq!(with.poses.len(), 4 + 5 * 2, "frame {k}");
        let ray = obs.rays[k][j::L_ELBOW].expect("seen");
        let [near, far] = ray_sphere(ray, truth[j::L_SHOULDER], len, 1e-3).candidates();
        for (i, c) in with.codes.iter().enumerate().skip(4) {
            let e = with.poses[i][j::L_ELBOW];
            assert!(c[0] >= 2 && c[1] < 2, "{c:?}");
            assert!(e.cross(ray).length() < 1e-9 * e.length(), "off the ray");
            assert!(e.distance(near) + e.distance(far) < near.distance(far) + 1e-9);
            // Its mirror is there, as far on the other side of the foot.
            let m = flipped(&with.codes, i, 1, 5).expect("the mirror");
            let foot = (near + far) * 0.5;
            assert!((with.poses[m][j::L_ELBOW] - foot + (e - foot)).length() < 1e-9);
            // Inside the sphere: it pays its misfit to the bone.
            assert!(with.unary[i] > 0.0);
        }
        for i in 0..4 {
            assert_eq!(flipped(&with.codes, i, 1, 5), Some(i ^ 1));
            assert_eq!(flipped(&with.codes, i, 3, 5), Some(i ^ 3));
        }
    }
}

#[cfg(test)]
mod length_tests {
    use super::*;
    use crate::observe::observations;
    use crate::synth::{scene, Scene};
    use vbhas_motion::{fit_vbhas16, vbhas16_skeleton, Unit};

    /// CMU clip `name`'s first `frames` at 30 fps, seen from 4 m in front.
    fn clip(name: &str, frames: usize) -> Scene {
        scene(&crate::synth::cmu_clip(name, frames), 4.0, 0.0, 50.0).expect("scene")
    }

    fn default_model() -> BodyModel {
        BodyModel::from_skeleton(&vbhas16_skeleton(1.75, Unit::M).expect("skeleton"))
            .expect("model")
    }

    /// Standing height of a vbhas16 rest pose (head over ankle).
    fn height(m: &BodyModel) -> f64 {
        let o = &m.offsets;
        (o[j::CHEST] + o[j::NECK] + o[j::HEAD] - o[j::L_HIP] - o[j::L_KNEE] - o[j::L_ANKLE]).y
    }

    /// Each bone's share of the summed bones, fitted over true; the neck,
    /// which CMU's skeleton lacks, left out.
    fn ratios(fitted: &BodyModel, truth: &BodyModel) -> Vec<f64> {
        let (sf, st): (f64, f64) = (fitted.bone.iter().sum(), truth.bone.iter().sum());
        (1..16)
            .filter(|&k| k != j::NECK)
            .map(|k| (fitted.bone[k] / sf) / (truth.bone[k] / st))
            .collect()
    }

    #[test]
    fn bounds_on_a_lift_bring_limbs_two_percent_off_back() {
        // 131_03 (exact 2D, whole) on its true skeleton with the thighs,
        // upper arms and head 2 % long and the shanks and forearms 2 %
        // short: one lift and its bounds put every limb bone back within
        // 0.5 % of the truth's (measured 0.18 % at worst), where the lift
        // on those lengths takes mirrors. The head stays upright and keeps
        // its (wrong) length, unbounded.
        let sc = clip("131_03.bvh", 10_000);
        let obs = observations(&sc.track, None, &sc.view).expect("observations");
        let off = crate::synth::limbs_off(&sc.model, 0.02).expect("model");
        let lift = ReconParams {
            rigid: false,
            refine_iterations: 0,
            ..ReconParams::default()
        };
        let rec = reconstruct_sequence(&obs, &sc.view, &off, &lift).expect("lift");
        let b = bone_bounds(&obs, &rec.camera_points, BOUND_QUANTILE);
        let fitted = apply_bounds(&off, &b).expect("model");
        // The bounds are read in the key triangle's scale, the truth's.
        let f = fitted.bone[j::L_SHOULDER] / sc.model.bone[j::L_SHOULDER];
        for k in [
            j::L_KNEE,
            j::R_KNEE,
            j::L_ANKLE,
            j::R_ANKLE,
            j::L_ELBOW,
            j::R_ELBOW,
            j::L_WRIST,
            j::R_WRIST,
        ] {
            let r = fitted.bone[k] / f / sc.model.bone[k];
            assert!((r - 1.0).abs() < 0.005, "bone {k}: {r:.4} of the truth's");
        }
    }

    #[test]
    fn the_image_shows_each_side_of_the_key_triangle() {
        // 131_03's chest–shoulder sides are 0.191 and 0.177 m for a 0.333 m
        // shoulder width: the frames facing the camera show each side's
        // share within 1 % (measured 0.3 and 0.4 %), from the default
        // skeleton's symmetric one.
        let sc = clip("131_03.bvh", 10_000);
        let obs = observations(&sc.track, None, &sc.view).expect("observations");
        let m = sided_trunk_from_image(&obs, &default_model()).expect("model");
        let (got, truth) = (m.key_sides(), sc.model.key_sides());
        for side in [1, 2] {
            let r = (got[side] / got[0]) / (truth[side] / truth[0]);
            assert!(
                (r - 1.0).abs() < 0.01,
                "side {side}: {got:?} against {truth:?}"
            );
        }
    }

    #[test]
    fn rigid_partials_match_finite_differences() {
        let l = BoneLengths::new(&default_model()).expect("lengths");
        let at = l.scale;
        let dd = l.rigid_partials(&at);
        let h = 1e-6;
        for g in 0..LENGTH_GROUPS {
            let (mut up, mut down) = (at, at);
            up[g] += h;
            down[g] -= h;
            let (mu, md) = (l.model(&up).expect("up"), l.model(&down).expect("down"));
            for (q, d) in dd.iter().enumerate() {
                let fd = (mu.rigid[q] - md.rigid[q]) / (2.0 * h);
                assert!(
                    (fd - d[g]).abs() < 1e-6,
                    "pair {q}, unknown {g}: {fd} against {}",
                    d[g]
                );
            }
        }
    }

    #[test]
    fn lengths_free_recover_the_proportions_from_the_points() {
        // Exact 2D of 131_01 and its true positions (scaled to the
        // default skeleton's height, the size the fit holds), refined
        // from the default skeleton's proportions with the lengths free:
        // the clip's 2D and rigid distances pull them to the truth's.
        let sc = clip("131_01.bvh", 120);
        let (r, t) = sc.view.cam_from_world();
        let obs = observations(&sc.track, None, &sc.view).expect("observations");
        let start = default_model();
        let f = height(&start) / height(&sc.model);
        let mut pts: Vec<[DVec3; 16]> = sc
            .truth
            .iter()
            .map(|p| p.map(|x| (r * x + t) * f))
            .collect();
        let params = ReconParams {
            refine_iterations: 50,
            ..ReconParams::default()
        };
        let sigma_acc = params.accel_mps2 / (obs.fps * obs.fps);
        let before = ratios(&start, &sc.model);
        let mut held = pts.clone();
        refine(&obs, &start, &params, sigma_acc, &mut held);
        let mut l = BoneLengths::new(&start).expect("lengths");
        refine_with(&obs, &start, &params, sigma_acc, &mut pts, Some(&mut l));
        let fitted = l.model(&l.scale).expect("model");
        let after = ratios(&fitted, &sc.model);
        let worst = |v: &[f64]| v.iter().map(|x| (x - 1.0).abs()).fold(0.0, f64::max);
        let mean = |v: &[f64]| v.iter().map(|x| (x - 1.0).abs()).sum::<f64>() / v.len() as f64;
        assert!(
            worst(&after) < 0.1 && mean(&after) < 0.035 && mean(&before) > 0.1,
            "before {before:.3?}, after {after:.3?}"
        );
        let joints = |pts: &[[DVec3; 16]]| crate::synth::joints3d(pts, 30.0);
        let cam_truth: Vec<[DVec3; 16]> = sc.truth.iter().map(|p| p.map(|x| r * x + t)).collect();
        let pa = |p: &[[DVec3; 16]]| {
            vbhas_eval::eval_3d(&joints(&cam_truth), &joints(p), None)
                .expect("eval")
                .pa_mpjpe_mm
                .expect("PA")
        };
        let (pa_free, pa_held) = (pa(&pts), pa(&held));
        // Measured: ratios worst 8.6 % off (the head: CMU's has no neck
        // below it), mean 2.6 %, from 26.9 % / 13.5 %; PA-MPJPE 21.1 mm
        // against 70.0 with the default lengths held.
        assert!(
            pa_free < 30.0 && pa_held > 50.0,
            "PA-MPJPE {pa_free:.1} mm free, {pa_held:.1} held"
        );
    }

    #[test]
    fn fitted_proportions_beat_the_default_on_a_real_clip() {
        // 131_03 (a hop), exact 2D, the default skeleton and no skeleton
        // known: the whole solver with the proportions fitted against it
        // on the default's (`crates/recon/README.md`, the report's row).
        let motion = crate::synth::cmu_clip("131_03.bvh", usize::MAX);
        let sc = scene(&motion, 4.0, 0.0, 50.0).expect("scene");
        let obs = observations(&sc.track, None, &sc.view).expect("observations");
        let start = default_model();
        let run = |fit_lengths: bool| {
            let params = ReconParams {
                fit_lengths,
                ..ReconParams::default()
            };
            let rec = reconstruct_sequence(&obs, &sc.view, &start, &params).expect("recon");
            let joints = |pts: &[[DVec3; 16]]| crate::synth::joints3d(pts, 30.0);
            let pa = vbhas_eval::eval_3d(
                &joints(&sc.truth),
                &joints(&rec.world_points(&sc.view)),
                None,
            )
            .expect("eval")
            .pa_mpjpe_mm
            .expect("PA");
            let model = rec.fitted.unwrap_or_else(|| start.clone());
            let off = ratios(&model, &sc.model);
            (
                pa,
                off.iter().map(|x| (x - 1.0).abs()).sum::<f64>() / off.len() as f64,
            )
        };
        let ((pa_default, off_default), (pa_fit, off_fit)) = (run(false), run(true));
        // Measured: 141.9 -> 117.6 mm, each bone's share 13.5 % -> 6.2 % off.
        assert!(
            pa_fit < pa_default - 15.0 && off_fit < 0.7 * off_default,
            "PA-MPJPE {pa_default:.1} -> {pa_fit:.1} mm, bones off {:.1} -> {:.1} %",
            100.0 * off_default,
            100.0 * off_fit
        );
    }

    #[test]
    fn a_degenerate_clip_keeps_finite_proportions() {
        let sc = clip("131_01.bvh", 30);
        let obs = observations(&sc.track, None, &sc.view).expect("observations");
        let start = default_model();
        // The refinement with the lengths free, and the bounds.
        for rounds in [0, 2] {
            let params = ReconParams {
                fit_lengths: true,
                length_bound_rounds: rounds,
                ..ReconParams::default()
            };
            // One frame: no motion to tell proportions by, the model as given.
            let one = Observations {
                rays: vec![obs.rays[0]],
                pixels: vec![obs.pixels[0]],
                weight: vec![obs.weight[0]],
                ..obs.clone()
            };
            let rec = reconstruct_sequence(&one, &sc.view, &start, &params).expect("one frame");
            assert_eq!(rec.fitted.as_ref(), Some(&start));
            // Thirty identical frames: fitted, finite, within the bounds.
            let still = Observations {
                rays: vec![obs.rays[0]; 30],
                pixels: vec![obs.pixels[0]; 30],
                weight: vec![obs.weight[0]; 30],
                ..obs.clone()
            };
            let rec = reconstruct_sequence(&still, &sc.view, &start, &params).expect("still clip");
            let fitted = rec.fitted.expect("fitted");
            let h = height(&start);
            for k in 1..16 {
                let b = fitted.bone[k];
                assert!(
                    b.is_finite() && b < 0.4 * h,
                    "{}: {b}",
                    vbhas_motion::VBHAS16_JOINTS[k]
                );
            }
            if rounds > 0 {
                // No bone turns, so none is bounded: the limbs stay the
                // given skeleton's.
                for k in [j::L_KNEE, j::L_ANKLE, j::L_ELBOW, j::R_WRIST, j::HEAD] {
                    let (a, b) = (fitted.bone[k], start.bone[k]);
                    assert!((a - b).abs() < 1e-9 * b, "{k}: {a} against {b}");
                }
            }
            assert!(rec.camera_points.iter().flatten().all(|x| x.is_finite()));
        }
    }

    #[test]
    fn the_fitted_skeleton_reproduces_the_points() {
        // The BVH that `vbhas recon` writes without --skeleton is fitted on
        // the fitted lengths, which the rigid stage keeps exactly: those
        // of the refinement with the lengths free and the bounds' (each
        // side its own).
        let sc = clip("131_01.bvh", 40);
        let obs = observations(&sc.track, None, &sc.view).expect("observations");
        let skeleton = vbhas16_skeleton(1.75, Unit::Cm).expect("skeleton");
        let start = BodyModel::from_skeleton(&skeleton).expect("model");
        for rounds in [0, 2] {
            let params = ReconParams {
                fit_lengths: true,
                length_bound_rounds: rounds,
                ..ReconParams::default()
            };
            let rec = reconstruct_sequence(&obs, &sc.view, &start, &params).expect("recon");
            let fitted = rec.fitted.as_ref().expect("fitted");
            assert_ne!(fitted.bone, start.bone);
            let world = rec.world_points(&sc.view);
            let motion = fit_vbhas16(
                &fitted.apply_to(&skeleton).expect("skeleton"),
                &world,
                1.0 / 30.0,
            )
            .expect("fit");
            let again = crate::synth::truth_of(&motion).expect("fk").1;
            let gap = again
                .iter()
                .zip(&world)
                .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| x.distance(*y)))
                .fold(0.0, f64::max);
            assert!(gap < 1e-3, "rounds {rounds}: {gap} m");
        }
    }
}
