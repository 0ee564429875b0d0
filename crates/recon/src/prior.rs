//! A pose prior learned from motion capture `[O]`, beyond the book: the
//! sequence solver's way to tell a pose from its depth mirrors.
//!
//! Book §2.1.3.2 lifts every joint onto its viewing ray at its bone's
//! length from a placed neighbour; both roots of eq. 2-22 project onto
//! the same pixel with the same bone length, and between a bone's
//! crossings both continuations are smooth, so reprojection, bone lengths
//! and acceleration cannot tell a thigh swung forward from the same thigh
//! swung back (`crates/recon/README.md`, "Where the noisy error comes
//! from"). Real people move their limbs in a few coordinated ways (at a
//! walk the left thigh forward while the right is back, the arms against
//! the legs), and a depth mirror breaks those couplings. This prior is a
//! Gaussian mixture over the body's pose as unit bone directions in the
//! body's own frames ([`pose_features`]: head and arms in the chest's
//! frame of the key triangle, the spine and hip line there too, the legs
//! in the pelvis's frame), both sides jointly. It is view invariant, and a
//! depth mirror, which reflects the body's handedness, scores badly.
//!
//! The mixture is learned by EM ([`PosePrior::fit`]) from CMU and Xia
//! clips that are none of the report's test clips; the shipped model is
//! `data/pose_prior.json`, made by `examples/train_prior.rs`
//! (`docs/formats.md`, "pose prior"). Its features come in the order the
//! sequence solver lifts its groups (spec 02 §3.10), so that a group's
//! candidates are scored by the marginal of every group placed so far
//! ([`Marginal`]), a prefix of the features.

use crate::model::j;
use crate::{ReconError, Result};
use glam::{DMat3, DVec3};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// Length of [`pose_features`]: eleven unit directions.
pub const PRIOR_DIM: usize = 33;

/// The end of each prefix of [`pose_features`] that the sequence solver
/// scores: after the pelvis (6), the head (9), the arms (21) and the legs
/// (33).
pub const PRIOR_PREFIXES: [usize; 4] = [6, 9, 21, 33];

/// The vbhas16 joints with left and right exchanged, for mirrored training
/// poses.
const MIRROR: [usize; 16] = [
    j::ROOT,
    j::R_HIP,
    j::L_HIP,
    j::CHEST,
    j::R_KNEE,
    j::L_KNEE,
    j::NECK,
    j::R_SHOULDER,
    j::L_SHOULDER,
    j::R_ANKLE,
    j::L_ANKLE,
    j::HEAD,
    j::R_ELBOW,
    j::L_ELBOW,
    j::R_WRIST,
    j::L_WRIST,
];

/// The rotation whose rows are a body frame: x along `across` (right to
/// left), y along `up` made perpendicular to x, z = x × y (forward).
fn body_frame(across: DVec3, up: DVec3) -> DMat3 {
    let x = across.normalize_or_zero();
    let y = (up - x * up.dot(x)).normalize_or_zero();
    DMat3::from_cols(x, y, x.cross(y)).transpose()
}

/// The pose features of vbhas16 positions (any frame of reference; a
/// rotation or translation of the whole body leaves them unchanged): unit
/// directions, in the chest's frame (the key triangle: across the
/// shoulders, up from the chest to their midpoint) of chest→root, right
/// hip→left hip, chest→head, left shoulder→elbow, then the left forearm in
/// the upper arm's frame (across as the chest, up along the upper arm),
/// and the right arm's two; in the pelvis's frame (across the hips, up
/// from the root to the chest) the left thigh, then the left shank in the
/// thigh's frame, and the right leg's two. A zero-length bone gives a zero
/// direction. In a limb's own frame a hinge's flexion has one sign, which
/// a depth mirror of the limb reverses.
pub fn pose_features(p: &[DVec3; 16]) -> [f64; PRIOR_DIM] {
    let chest = body_frame(
        p[j::L_SHOULDER] - p[j::R_SHOULDER],
        (p[j::L_SHOULDER] + p[j::R_SHOULDER]) * 0.5 - p[j::CHEST],
    );
    let pelvis = body_frame(p[j::L_HIP] - p[j::R_HIP], p[j::CHEST] - p[j::ROOT]);
    // A limb's lower bone in its upper bone's frame (up along the upper
    // bone, across as the trunk's), where a hinge's flexion is one sign.
    let limb = |trunk: DMat3, a: usize, b: usize| body_frame(trunk.row(0), p[a] - p[b]);
    let bones: [(DMat3, usize, usize); 11] = [
        (chest, j::CHEST, j::ROOT),
        (chest, j::R_HIP, j::L_HIP),
        (chest, j::CHEST, j::HEAD),
        (chest, j::L_SHOULDER, j::L_ELBOW),
        (
            limb(chest, j::L_SHOULDER, j::L_ELBOW),
            j::L_ELBOW,
            j::L_WRIST,
        ),
        (chest, j::R_SHOULDER, j::R_ELBOW),
        (
            limb(chest, j::R_SHOULDER, j::R_ELBOW),
            j::R_ELBOW,
            j::R_WRIST,
        ),
        (pelvis, j::L_HIP, j::L_KNEE),
        (limb(pelvis, j::L_HIP, j::L_KNEE), j::L_KNEE, j::L_ANKLE),
        (pelvis, j::R_HIP, j::R_KNEE),
        (limb(pelvis, j::R_HIP, j::R_KNEE), j::R_KNEE, j::R_ANKLE),
    ];
    let mut f = [0.0; PRIOR_DIM];
    for (i, (r, a, b)) in bones.into_iter().enumerate() {
        let d = r * (p[b] - p[a]).normalize_or_zero();
        f[3 * i..3 * i + 3].copy_from_slice(&d.to_array());
    }
    f
}

/// `p` reflected through the plane x = 0 with left and right exchanged: a
/// real pose of the other handedness (the mirrored training sample).
pub fn mirrored_pose(p: &[DVec3; 16]) -> [DVec3; 16] {
    std::array::from_fn(|k| {
        let q = p[MIRROR[k]];
        DVec3::new(-q.x, q.y, q.z)
    })
}

/// One Gaussian of the mixture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorComponent {
    /// Mixing weight (the weights sum to 1).
    pub weight: f64,
    /// Mean of the features, [`PRIOR_DIM`] values.
    pub mean: Vec<f64>,
    /// Covariance, [`PRIOR_DIM`]² values, row-major.
    pub covariance: Vec<f64>,
}

/// The learned mixture, as `data/pose_prior.json` stores it
/// (`docs/formats.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PosePrior {
    /// Always `"pose_prior"`.
    pub vbhas: String,
    /// Always 1.
    pub version: u32,
    /// The clips it was learned from, and how.
    pub trained_on: Vec<String>,
    /// The Gaussians.
    pub components: Vec<PriorComponent>,
}

/// The shipped model (`examples/train_prior.rs` writes it).
const SHIPPED: &str = include_str!("../data/pose_prior.json");

/// Variance added to every feature's, so that a direction the training
/// clips never moved (a zero-length bone) keeps the covariance regular:
/// (0.03)², about 1.7° of a unit direction.
const MIN_VARIANCE: f64 = 9e-4;

/// Weight of the broad part [`PosePrior::fit`] adds to the mixture.
const BROAD_WEIGHT: f64 = 0.1;

/// How much wider than the samples' spread the broad part is.
const BROAD_SCALE: f64 = 2.0;

impl PosePrior {
    /// The shipped model, parsed once.
    ///
    /// # Errors
    /// [`ReconError::Invalid`] if the shipped file is malformed (a build
    /// defect, which the crate's tests catch).
    pub fn shipped() -> Result<&'static PosePrior> {
        static PRIOR: OnceLock<std::result::Result<PosePrior, String>> = OnceLock::new();
        PRIOR
            .get_or_init(|| PosePrior::from_json(SHIPPED).map_err(|e| e.to_string()))
            .as_ref()
            .map_err(|e| ReconError::invalid(format!("data/pose_prior.json: {e}")))
    }

    /// Parses and checks a model.
    ///
    /// # Errors
    /// [`ReconError::Invalid`] for bad JSON, another kind or version, or
    /// components of the wrong size.
    pub fn from_json(text: &str) -> Result<PosePrior> {
        let prior: PosePrior = serde_json::from_str(text)
            .map_err(|e| ReconError::invalid(format!("pose prior: {e}")))?;
        if prior.vbhas != "pose_prior" || prior.version != 1 {
            return Err(ReconError::invalid(format!(
                "expected pose_prior v1, found {} v{}",
                prior.vbhas, prior.version
            )));
        }
        if prior.components.is_empty() {
            return Err(ReconError::invalid("pose prior: no components"));
        }
        for (i, c) in prior.components.iter().enumerate() {
            if c.mean.len() != PRIOR_DIM || c.covariance.len() != PRIOR_DIM * PRIOR_DIM {
                return Err(ReconError::invalid(format!(
                    "pose prior: component {i} has {} means and {} covariances, expected {PRIOR_DIM} and {}",
                    c.mean.len(),
                    c.covariance.len(),
                    PRIOR_DIM * PRIOR_DIM
                )));
            }
        }
        Ok(prior)
    }

    /// Fits a mixture of `k` Gaussians to feature vectors by EM
    /// (Dempster, Laird & Rubin 1977), seeded by k-means++ on a fixed
    /// SplitMix64 stream, so the same samples give the same model.
    ///
    /// # Errors
    /// [`ReconError::Invalid`] with fewer samples than `k`.
    pub fn fit(
        samples: &[[f64; PRIOR_DIM]],
        k: usize,
        iterations: usize,
        trained_on: Vec<String>,
    ) -> Result<PosePrior> {
        let n = samples.len();
        if k == 0 || n < k {
            return Err(ReconError::invalid(format!(
                "pose prior: {n} samples for {k} components"
            )));
        }
        let d = PRIOR_DIM;
        let dist2 =
            |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum() };
        // k-means++ seeds.
        let mut uniform = crate::synth::uniform_stream(0x5EED);
        let mut means: Vec<Vec<f64>> = vec![samples[0].to_vec()];
        let mut near: Vec<f64> = samples.iter().map(|s| dist2(s, &means[0])).collect();
        while means.len() < k {
            let total: f64 = near.iter().sum();
            let mut pick = uniform() * total;
            let mut idx = n - 1;
            for (i, w) in near.iter().enumerate() {
                if pick < *w {
                    idx = i;
                    break;
                }
                pick -= w;
            }
            means.push(samples[idx].to_vec());
            for (w, s) in near.iter_mut().zip(samples) {
                *w = w.min(dist2(s, &samples[idx]));
            }
        }
        let mut comps: Vec<PriorComponent> = means
            .into_iter()
            .map(|mean| {
                let mut covariance = vec![0.0; d * d];
                for i in 0..d {
                    covariance[i * d + i] = 0.05;
                }
                PriorComponent {
                    weight: 1.0 / k as f64,
                    mean,
                    covariance,
                }
            })
            .collect();
        let mut resp = vec![0.0; n * k];
        for _ in 0..iterations {
            // E step.
            let gauss: Vec<Gaussian> = comps.iter().map(|c| Gaussian::new(c, d)).collect();
            for (s, r) in samples.iter().zip(resp.chunks_exact_mut(k)) {
                for (ri, g) in r.iter_mut().zip(&gauss) {
                    *ri = g.log_density(s);
                }
                let top = r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let sum: f64 = r.iter().map(|v| (v - top).exp()).sum();
                for v in r.iter_mut() {
                    *v = (*v - top).exp() / sum;
                }
            }
            // M step.
            for (c, comp) in comps.iter_mut().enumerate() {
                let nk: f64 = (0..n).map(|i| resp[i * k + c]).sum::<f64>().max(1e-9);
                let mut mean = vec![0.0; d];
                for (i, s) in samples.iter().enumerate() {
                    let r = resp[i * k + c];
                    for (m, x) in mean.iter_mut().zip(s) {
                        *m += r * x;
                    }
                }
                mean.iter_mut().for_each(|m| *m /= nk);
                let mut cov = vec![0.0; d * d];
                for (i, s) in samples.iter().enumerate() {
                    let r = resp[i * k + c];
                    if r < 1e-12 {
                        continue;
                    }
                    for a in 0..d {
                        let da = r * (s[a] - mean[a]);
                        for b in 0..=a {
                            cov[a * d + b] += da * (s[b] - mean[b]);
                        }
                    }
                }
                for a in 0..d {
                    for b in 0..=a {
                        let v = cov[a * d + b] / nk + if a == b { MIN_VARIANCE } else { 0.0 };
                        cov[a * d + b] = v;
                        cov[b * d + a] = v;
                    }
                }
                *comp = PriorComponent {
                    weight: nk / n as f64,
                    mean,
                    covariance: cov,
                };
            }
        }
        // A broad part for poses the clips never showed (a knee raised
        // above the hip in a test clip, none in training): without it such
        // a pose scores far below any mirror of it that the mixture knows,
        // and the prior would overrule exact data. Its covariance is the
        // samples' own, BROAD_SCALE² wider, so it ranks poses the mixture
        // does not know by their distance from the typical pose only.
        let mut mean = vec![0.0; d];
        for s in samples {
            for (m, x) in mean.iter_mut().zip(s) {
                *m += x / n as f64;
            }
        }
        let mut cov = vec![0.0; d * d];
        for s in samples {
            for a in 0..d {
                for b in 0..d {
                    cov[a * d + b] +=
                        (s[a] - mean[a]) * (s[b] - mean[b]) / n as f64 * BROAD_SCALE * BROAD_SCALE;
                }
            }
        }
        for a in 0..d {
            cov[a * d + a] += MIN_VARIANCE;
        }
        comps
            .iter_mut()
            .for_each(|c| c.weight *= 1.0 - BROAD_WEIGHT);
        comps.push(PriorComponent {
            weight: BROAD_WEIGHT,
            mean,
            covariance: cov,
        });
        Ok(PosePrior {
            vbhas: "pose_prior".into(),
            version: 1,
            trained_on,
            components: comps,
        })
    }

    /// The mixture's marginal over the first `dims` features.
    pub fn marginal(&self, dims: usize) -> Marginal {
        let dims = dims.min(PRIOR_DIM);
        Marginal {
            dims,
            parts: self
                .components
                .iter()
                .map(|c| Gaussian::new(c, dims))
                .collect(),
        }
    }
}

/// One Gaussian ready to evaluate: mean, the inverse of the covariance's
/// Cholesky factor (lower, row-major) and the log of weight / √det.
#[derive(Debug, Clone)]
struct Gaussian {
    mean: Vec<f64>,
    inv_chol: Vec<f64>,
    log_norm: f64,
}

impl Gaussian {
    /// The marginal of `c` over its first `dims` features.
    fn new(c: &PriorComponent, dims: usize) -> Gaussian {
        let d = PRIOR_DIM;
        let cov = DMatrix::from_fn(dims, dims, |a, b| c.covariance[a * d + b]);
        // EM keeps the covariance regular (MIN_VARIANCE); a file edited
        // by hand may not be, and then this part is floored instead.
        let chol = nalgebra::Cholesky::new(cov.clone()).or_else(|| {
            nalgebra::Cholesky::new(cov + DMatrix::identity(dims, dims) * MIN_VARIANCE)
        });
        let (inv_chol, log_det) = match chol {
            Some(ch) => {
                let l = ch.l();
                let log_det = 2.0 * (0..dims).map(|i| l[(i, i)].ln()).sum::<f64>();
                let inv = l
                    .solve_lower_triangular(&DMatrix::identity(dims, dims))
                    .unwrap_or_else(|| DMatrix::identity(dims, dims));
                (
                    (0..dims * dims)
                        .map(|i| inv[(i / dims, i % dims)])
                        .collect(),
                    log_det,
                )
            }
            None => (vec![0.0; dims * dims], 0.0),
        };
        Gaussian {
            mean: c.mean[..dims].to_vec(),
            inv_chol,
            log_norm: c.weight.max(1e-300).ln() - 0.5 * log_det,
        }
    }

    /// `log(weight·N(f))` without the `(2π)^(d/2)` all parts share.
    fn log_density(&self, f: &[f64]) -> f64 {
        let d = self.mean.len();
        let mut m = 0.0;
        for a in 0..d {
            let row = &self.inv_chol[a * d..a * d + a + 1];
            let y: f64 = row
                .iter()
                .zip(&f[..=a])
                .zip(&self.mean[..=a])
                .map(|((l, x), mu)| l * (x - mu))
                .sum();
            m += y * y;
        }
        self.log_norm - 0.5 * m
    }
}

/// The mixture's marginal over a prefix of the features (the groups the
/// sequence solver has placed).
#[derive(Debug, Clone)]
pub struct Marginal {
    dims: usize,
    parts: Vec<Gaussian>,
}

impl Marginal {
    /// The negative log density of the features' prefix (up to a constant).
    pub fn cost(&self, features: &[f64; PRIOR_DIM]) -> f64 {
        let f = &features[..self.dims];
        let mut top = f64::NEG_INFINITY;
        let mut logs = [0.0; 64];
        let parts = self.parts.len().min(logs.len());
        for (l, g) in logs.iter_mut().zip(&self.parts) {
            *l = g.log_density(f);
            top = top.max(*l);
        }
        let sum: f64 = logs[..parts].iter().map(|l| (l - top).exp()).sum();
        -(top + sum.ln())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::truth_of;
    use vbhas_motion::{read_bvh, BvhReadOptions};

    #[test]
    fn shipped_prior_parses() {
        let prior = PosePrior::shipped().expect("shipped prior");
        assert!(prior.components.len() >= 2);
        let w: f64 = prior.components.iter().map(|c| c.weight).sum();
        assert!((w - 1.0).abs() < 1e-6, "weights sum to {w}");
    }

    #[test]
    fn prior_scores_held_out_poses_above_their_depth_mirrors() {
        // CMU 131_03 (a hop; no training clip) seen from 4 m in front: each
        // depth mirror below projects onto the truth's pixels, so only a
        // prior can tell it from the truth. Mirrors that move a joint by
        // under 10 cm (a limb near its crossing) are left out.
        use crate::model::j;
        use crate::sequence::depth_mirror;
        let motion = crate::synth::cmu_clip("131_03.bvh", usize::MAX);
        let sc = crate::synth::scene(&motion, 4.0, 0.0, 50.0).expect("scene");
        let (r, t) = sc.view.cam_from_world();
        let m = PosePrior::shipped().expect("prior").marginal(PRIOR_DIM);
        let mirrors: [(&str, usize, &[usize]); 5] = [
            (
                "body",
                j::CHEST,
                &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15],
            ),
            ("left leg", j::L_HIP, &[j::L_KNEE, j::L_ANKLE]),
            ("right leg", j::R_HIP, &[j::R_KNEE, j::R_ANKLE]),
            ("left arm", j::L_SHOULDER, &[j::L_ELBOW, j::L_WRIST]),
            ("right arm", j::R_SHOULDER, &[j::R_ELBOW, j::R_WRIST]),
        ];
        for (name, about, moved) in mirrors {
            let (mut wins, mut frames, mut truth_sum, mut mirror_sum) = (0, 0, 0.0, 0.0);
            for p in &sc.truth {
                let truth = p.map(|x| r * x + t);
                let mut mirror = truth;
                let z = truth[about].z;
                for &k in moved {
                    mirror[k] = depth_mirror(truth[k], z);
                }
                if moved.iter().all(|&k| mirror[k].distance(truth[k]) < 0.1) {
                    continue;
                }
                let (a, b) = (
                    m.cost(&pose_features(&truth)),
                    m.cost(&pose_features(&mirror)),
                );
                frames += 1;
                wins += usize::from(a < b);
                truth_sum += a;
                mirror_sum += b;
            }
            eprintln!("{name}: truth lower in {wins} of {frames} frames; sums {truth_sum:.0} against {mirror_sum:.0}");
            assert!(frames >= 20, "{name}: only {frames} frames");
            assert!(
                wins * 100 >= frames * 90,
                "{name}: truth lower in {wins} of {frames} frames"
            );
            assert!(
                truth_sum + 10.0 * frames as f64 <= mirror_sum,
                "{name}: {truth_sum:.0} against {mirror_sum:.0}"
            );
        }
    }

    #[test]
    fn features_ignore_rigid_motion_and_see_handedness() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../fixtures/cmu-misc/131_01.bvh"
        );
        let motion = read_bvh(path.as_ref(), BvhReadOptions::default()).expect("fixture");
        let (_, truth) = truth_of(&motion).expect("truth");
        let p = truth[40];
        let rot = glam::DQuat::from_euler(glam::EulerRot::YXZ, 1.1, 0.3, -0.2);
        let moved = p.map(|x| rot * x + DVec3::new(0.4, -1.0, 5.0));
        let (a, b) = (pose_features(&p), pose_features(&moved));
        let gap = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(gap < 1e-12, "features move by {gap} under a rigid motion");
        // A reflection (with the labels kept) is not a rigid motion.
        let reflected = p.map(|x| DVec3::new(x.x, x.y, -x.z));
        let c = pose_features(&reflected);
        let gap = a
            .iter()
            .zip(&c)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(gap > 0.1, "a reflection moves the features by only {gap}");
    }
}
