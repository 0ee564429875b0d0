//! 2D accuracy of a tracked `track2d` against a truth `track2d` (DESIGN §6:
//! "2D error (px)"; issue 3 item 3).
//!
//! # What is compared
//! Joints are matched by name and cameras by name; a result camera must be
//! in the truth, and truth cameras the result lacks are not evaluated. Both
//! documents must cover the same frames (`first_frame` and frame count), and
//! a frame range narrows the comparison (source frame numbers, half-open).
//!
//! A *pair* is one (camera, frame, joint) whose truth has a pixel (truth
//! states `ok`, `occluded` and `interpolated` all count: the truth's pixel
//! of an occluded joint is still its true place), unless
//! [`Eval2dParams::visible_only`] leaves out the truth's `occluded` joints.
//! Truth joints with state `lost` are not evaluated.
//!
//! # Definitions
//! - **error** of a pair: Euclidean distance in pixels between the result's
//!   and the truth's pixel, when the result has a pixel.
//! - **lost** result joints (state `lost`, no pixel) are excluded from
//!   `mean_px` and `median_px`, count as PCK failures, and are counted in
//!   `lost` (per joint) and `lost_frames`.
//! - **`mean_px`, `median_px`**: over the located pairs (`null` when none
//!   is located); the median of an even count is the mean of the two middle
//!   values.
//! - **`pck5`, `pck10`**: the fraction of *all* pairs whose error is at most
//!   5 px (10 px); lost pairs fail.
//! - **identity swap**: a located result joint `j` whose pixel is nearer some
//!   other compared joint `k`'s truth pixel (same camera and frame) than its
//!   own by more than the margin: `|r_j − t_k| + margin < |r_j − t_j|`
//!   (margin 5 px by default, [`Eval2dParams::swap_margin_px`]). `swaps`
//!   counts such pairs; a left/right pair that trade places counts twice. A
//!   swap onto the mirror joint (`L_x` ↔ `R_x`, `Left…` ↔ `Right…`) is also
//!   counted in `lr_swaps`. Only joints both documents have are candidates.
//! - **`lost_frames`**: the (camera, frame) pairs in which at least one
//!   evaluated joint of the result is lost; `all_lost_frames`: those in which
//!   every evaluated joint is lost. With one camera these are frame counts.

use crate::error::{resolve_range, some_names, EvalError, Result};
use serde::Serialize;
use vbhas_motion::{JointState, Track2d};

/// The PCK thresholds behind `pck5` and `pck10`, px.
pub const PCK_PX: [f64; 2] = [5.0, 10.0];

/// Options of [`eval_2d`].
#[derive(Debug, Clone, PartialEq)]
pub struct Eval2dParams {
    /// How much nearer another joint's truth a result joint must be to count
    /// as a swap, px `[O]`: 5 px, the PCK5 radius, so that two truth joints
    /// that nearly coincide (a hip seen side-on) do not make swaps out of
    /// ordinary noise.
    pub swap_margin_px: f64,
    /// Only this camera (by name); all the result's cameras when `None`.
    pub camera: Option<String>,
    /// Source frames `[start, end)`; all frames when `None`.
    pub frames: Option<(usize, usize)>,
    /// Leave out pairs whose truth state is `occluded` (joints a tracker
    /// cannot see); they are still candidates for identity swaps.
    pub visible_only: bool,
}

impl Default for Eval2dParams {
    fn default() -> Self {
        Eval2dParams {
            swap_margin_px: 5.0,
            camera: None,
            frames: None,
            visible_only: false,
        }
    }
}

/// The numbers of one joint, or of all joints together.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stats2d {
    /// Evaluated pairs (truth has a pixel).
    pub pairs: usize,
    /// Pairs where the result is lost.
    pub lost: usize,
    /// Mean error over located pairs, px.
    pub mean_px: Option<f64>,
    /// Median error over located pairs, px.
    pub median_px: Option<f64>,
    /// Largest error over located pairs, px.
    pub max_px: Option<f64>,
    /// Fraction of pairs within 5 px.
    pub pck5: f64,
    /// Fraction of pairs within 10 px.
    pub pck10: f64,
    /// Identity swaps (see the module doc).
    pub swaps: usize,
    /// Swaps onto the mirror joint.
    pub lr_swaps: usize,
}

/// The numbers of one joint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointReport2d {
    /// Joint name.
    pub name: String,
    /// Its numbers.
    #[serde(flatten)]
    pub stats: Stats2d,
}

/// What [`eval_2d`] finds. Field names are an interface (`--json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report2d {
    /// Source frames compared, `[start, end)`.
    pub frames: [usize; 2],
    /// Cameras compared.
    pub cameras: Vec<String>,
    /// All joints together.
    #[serde(flatten)]
    pub summary: Stats2d,
    /// (camera, frame) pairs with at least one evaluated joint lost.
    pub lost_frames: usize,
    /// (camera, frame) pairs with every evaluated joint lost.
    pub all_lost_frames: usize,
    /// Per joint, in the truth's joint order.
    pub joints: Vec<JointReport2d>,
}

/// The mirror name of a left/right joint (`L_Hip` ↔ `R_Hip`, `LeftArm` ↔
/// `RightArm`), if it has one.
pub fn mirror_name(name: &str) -> Option<String> {
    let swaps = [
        ("L_", "R_"),
        ("R_", "L_"),
        ("Left", "Right"),
        ("Right", "Left"),
        ("l", "r"),
        ("r", "l"),
    ];
    for (from, to) in swaps {
        if let Some(rest) = name.strip_prefix(from) {
            // CMU ASF's lfemur/rfemur: one lower-case letter before a word.
            if from.len() == 1 && !rest.starts_with(|c: char| c.is_ascii_lowercase()) {
                continue;
            }
            return Some(format!("{to}{rest}"));
        }
    }
    for (from, to) in [("_L", "_R"), ("_R", "_L")] {
        if let Some(rest) = name.strip_suffix(from) {
            return Some(format!("{rest}{to}"));
        }
    }
    None
}

#[derive(Default)]
struct Acc {
    pairs: usize,
    lost: usize,
    errors: Vec<f64>,
    within: [usize; 2],
    swaps: usize,
    lr_swaps: usize,
}

impl Acc {
    fn stats(mut self) -> Stats2d {
        self.errors.sort_by(f64::total_cmp);
        let n = self.errors.len();
        let mean = (n > 0).then(|| self.errors.iter().sum::<f64>() / n as f64);
        let median = (n > 0).then(|| {
            if n % 2 == 1 {
                self.errors[n / 2]
            } else {
                0.5 * (self.errors[n / 2 - 1] + self.errors[n / 2])
            }
        });
        let frac = |c: usize| {
            if self.pairs == 0 {
                0.0
            } else {
                c as f64 / self.pairs as f64
            }
        };
        Stats2d {
            pairs: self.pairs,
            lost: self.lost,
            mean_px: mean,
            median_px: median,
            max_px: self.errors.last().copied(),
            pck5: frac(self.within[0]),
            pck10: frac(self.within[1]),
            swaps: self.swaps,
            lr_swaps: self.lr_swaps,
        }
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Compares `result` with `truth` as the module doc defines.
///
/// # Errors
/// [`EvalError::NoCommonJoints`], [`EvalError::FrameMismatch`] (another
/// `first_frame` or frame count), [`EvalError::NoSuchCamera`] (a result
/// camera, or the one asked for, missing from a side),
/// [`EvalError::BadRange`].
pub fn eval_2d(truth: &Track2d, result: &Track2d, params: &Eval2dParams) -> Result<Report2d> {
    // Joints: the truth's order, those the result has too.
    let common: Vec<(usize, usize)> = truth
        .joints
        .iter()
        .enumerate()
        .filter_map(|(tj, name)| result.joint_index(name).map(|rj| (tj, rj)))
        .collect();
    if common.is_empty() {
        return Err(EvalError::NoCommonJoints {
            truth: some_names(&truth.joints),
            result: some_names(&result.joints),
        });
    }
    let (tn, rn) = (truth.frame_count(), result.frame_count());
    if truth.first_frame != result.first_frame || tn != rn {
        let words = |first: usize, n: usize| format!("{n} frames from frame {first}");
        return Err(EvalError::FrameMismatch {
            truth: words(truth.first_frame, tn),
            result: words(result.first_frame, rn),
        });
    }
    let (a, b) = resolve_range(params.frames, truth.first_frame, tn)?;
    let names = |t: &Track2d| some_names(&t.cameras.iter().map(|c| &c.name).collect::<Vec<_>>());
    let cameras: Vec<&str> = match &params.camera {
        Some(name) => {
            if result.camera(name).is_none() {
                return Err(EvalError::NoSuchCamera {
                    name: name.clone(),
                    side: "result",
                    available: names(result),
                });
            }
            vec![name.as_str()]
        }
        None => result.cameras.iter().map(|c| c.name.as_str()).collect(),
    };
    for name in &cameras {
        if truth.camera(name).is_none() {
            return Err(EvalError::NoSuchCamera {
                name: name.to_string(),
                side: "truth",
                available: names(truth),
            });
        }
    }
    // For each compared joint, the compared joint that is its mirror.
    let mirror: Vec<Option<usize>> = common
        .iter()
        .map(|&(tj, _)| {
            let m = mirror_name(&truth.joints[tj])?;
            common.iter().position(|&(t, _)| truth.joints[t] == m)
        })
        .collect();

    let mut per_joint: Vec<Acc> = common.iter().map(|_| Acc::default()).collect();
    let (mut lost_frames, mut all_lost_frames) = (0, 0);
    for name in &cameras {
        let (Some(tc), Some(rc)) = (truth.camera(name), result.camera(name)) else {
            continue;
        };
        for k in (a - truth.first_frame)..(b - truth.first_frame) {
            let (tf, rf) = (&tc.frames[k], &rc.frames[k]);
            let (mut evaluated, mut lost) = (0, 0);
            for (c, &(tj, rj)) in common.iter().enumerate() {
                let Some(t) = tf.px[tj] else { continue };
                if params.visible_only && tf.state[tj] == JointState::Occluded {
                    continue;
                }
                let acc = &mut per_joint[c];
                acc.pairs += 1;
                evaluated += 1;
                let Some(r) = rf.px[rj].filter(|_| rf.state[rj] != JointState::Lost) else {
                    acc.lost += 1;
                    lost += 1;
                    continue;
                };
                let e = dist(r, t);
                acc.errors.push(e);
                for (w, thr) in acc.within.iter_mut().zip(PCK_PX) {
                    if e <= thr {
                        *w += 1;
                    }
                }
                // The nearest other truth joint, by a margin.
                let nearer = common
                    .iter()
                    .enumerate()
                    .filter(|&(o, _)| o != c)
                    .filter_map(|(o, &(ot, _))| tf.px[ot].map(|p| (o, dist(r, p))))
                    .filter(|&(_, d)| d + params.swap_margin_px < e)
                    .min_by(|x, y| x.1.total_cmp(&y.1));
                if let Some((o, _)) = nearer {
                    acc.swaps += 1;
                    if mirror[c] == Some(o) {
                        acc.lr_swaps += 1;
                    }
                }
            }
            if lost > 0 {
                lost_frames += 1;
            }
            if evaluated > 0 && lost == evaluated {
                all_lost_frames += 1;
            }
        }
    }
    let mut all = Acc::default();
    for acc in &per_joint {
        all.pairs += acc.pairs;
        all.lost += acc.lost;
        all.errors.extend_from_slice(&acc.errors);
        all.within[0] += acc.within[0];
        all.within[1] += acc.within[1];
        all.swaps += acc.swaps;
        all.lr_swaps += acc.lr_swaps;
    }
    Ok(Report2d {
        frames: [a, b],
        cameras: cameras.iter().map(|c| c.to_string()).collect(),
        summary: all.stats(),
        lost_frames,
        all_lost_frames,
        joints: common
            .iter()
            .zip(per_joint)
            .map(|(&(tj, _), acc)| JointReport2d {
                name: truth.joints[tj].clone(),
                stats: acc.stats(),
            })
            .collect(),
    })
}
