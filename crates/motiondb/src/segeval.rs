//! Scoring a segmentation against known transitions (spec 06 §1.7, §1.9,
//! §4.2): the `segtruth` document and the one-to-one matching of cuts to
//! transitions that gives precision, recall and the frame error of each
//! matched cut.
//!
//! A [`SegTruth`] lists the transitions of a motion, each a half-open range
//! of frames in which a cut is right: the cross-fade of a join
//! ([`crate::Concatenation::truth`]), or a hand-labelled window around a
//! hand cut (CMU 86's `mocap.txt`, `fixtures/cmu86/*.segtruth.json`).
//! [`score_cuts`] widens each transition by a tolerance and matches cuts to
//! the widened windows one to one, greedily by distance to the
//! transition's centre (spec 06 §1.7 \[O\]): a second cut in the same
//! window is a false cut, and a cut inside two windows serves the nearer.
//! The book counts correct cuts the same way but does not say how it
//! matches (§6.1.3).

use crate::error::{MotionDbError, Result};
use serde::{Deserialize, Serialize};

/// The document kind of a [`SegTruth`].
pub const SEGTRUTH_KIND: &str = "segtruth";
/// The document version of a [`SegTruth`].
pub const SEGTRUTH_VERSION: u32 = 1;

/// One true transition between two actions.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transition {
    /// First frame of the transition, 0-based.
    pub start: usize,
    /// One past its last frame: a cut anywhere in `[start, end)` is right.
    pub end: usize,
    /// The hand-marked cut inside the transition (the first frame of the
    /// new action), when the truth has one; it is the centre that matching
    /// and the frame error use instead of the middle of `[start, end)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cut: Option<usize>,
    /// The action before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<String>,
    /// The action after.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<String>,
}

impl Transition {
    /// A transition `[start, end)` with no hand cut and no labels.
    pub fn new(start: usize, end: usize) -> Transition {
        Transition {
            start,
            end,
            cut: None,
            from: None,
            to: None,
        }
    }

    /// The frame a cut is measured from: the hand cut, else the middle of
    /// the range, `(start + end) / 2` rounded down (the middle frame of a
    /// cross-fade).
    pub fn centre(&self) -> usize {
        // Not (start + end) / 2: the same frame, without overflow on
        // absurd frame numbers from a file.
        self.cut
            .unwrap_or(self.start + self.end.saturating_sub(self.start) / 2)
    }
}

/// The known transitions of one motion: the body of the `segtruth`
/// document (`{"vbhas": "segtruth", "version": 1, "fps": 120.0, "frames":
/// 4579, "transitions": [{"start": 500, "end": 601, "cut": 550, "from":
/// "walk", "to": "jump"}]}`; docs/formats.md).
///
/// [`SegTruth::validate`] rules:
/// 1. `fps` is finite and positive, and `frames` ≥ 1;
/// 2. each transition is non-empty and inside the motion, `start < end ≤
///    frames`;
/// 3. a hand cut lies inside its transition, `start ≤ cut < end`;
/// 4. transitions are in order and do not overlap: each starts at or after
///    the previous one's `end`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegTruth {
    /// Frames per second of the motion.
    pub fps: f64,
    /// Frames in the motion (`n_frames` in spec 06 §4.2, read as well).
    pub frames: usize,
    /// The transitions, in order.
    pub transitions: Vec<Transition>,
}

/// What [`SegTruth::from_json`] reads: its fields plus the header (checked
/// first), so that `deny_unknown_fields` catches a misspelt field.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SegTruthIn {
    #[serde(default, rename = "vbhas")]
    _kind: Option<serde::de::IgnoredAny>,
    #[serde(default, rename = "version")]
    _version: Option<serde::de::IgnoredAny>,
    fps: f64,
    #[serde(alias = "n_frames")]
    frames: usize,
    transitions: Vec<Transition>,
}

impl SegTruth {
    /// The document as JSON, header first.
    pub fn to_json(&self) -> Result<String> {
        Ok(vbhas_motion::write_document(
            self,
            SEGTRUTH_KIND,
            SEGTRUTH_VERSION,
        )?)
    }

    /// Reads a `segtruth` document, refusing another kind or version or an
    /// unknown field, and checks [`SegTruth::validate`]. The caller adds
    /// the file's name.
    pub fn from_json(text: &[u8]) -> Result<SegTruth> {
        let t: SegTruthIn = vbhas_motion::read_document(text, SEGTRUTH_KIND, SEGTRUTH_VERSION)?;
        let t = SegTruth {
            fps: t.fps,
            frames: t.frames,
            transitions: t.transitions,
        };
        t.validate()?;
        Ok(t)
    }

    /// Checks the rules of [`SegTruth`]; the error names the transition by
    /// its 0-based index.
    pub fn validate(&self) -> Result<()> {
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(MotionDbError::invalid(format!(
                "segtruth: fps must be finite and positive, found {}",
                self.fps
            )));
        }
        if self.frames == 0 {
            return Err(MotionDbError::invalid("segtruth: a motion of 0 frames"));
        }
        let mut previous_end = 0;
        for (i, t) in self.transitions.iter().enumerate() {
            let bad = |what: String| {
                MotionDbError::invalid(format!(
                    "segtruth: transition {i} [{}, {}): {what}",
                    t.start, t.end
                ))
            };
            if t.start >= t.end {
                return Err(bad(
                    "empty; expected start < end (a cut at frame c alone is [c, c + 1))".into(),
                ));
            }
            if t.end > self.frames {
                return Err(bad(format!(
                    "ends past the motion's {} frames",
                    self.frames
                )));
            }
            if let Some(c) = t.cut.filter(|c| !(t.start..t.end).contains(c)) {
                return Err(bad(format!("its cut {c} is outside it")));
            }
            if t.start < previous_end {
                return Err(bad(format!(
                    "starts before the previous transition ends ({previous_end}); \
                     expected increasing, non-overlapping transitions"
                )));
            }
            previous_end = t.end;
        }
        Ok(())
    }

    /// Frames of `tol_s` seconds at the truth's rate, `round(tol_s × fps)`
    /// (spec 06 §0.1).
    ///
    /// # Errors
    /// [`MotionDbError::Invalid`] for a negative or non-finite tolerance.
    pub fn tolerance_frames(&self, tol_s: f64) -> Result<usize> {
        if !(tol_s.is_finite() && tol_s >= 0.0) {
            return Err(MotionDbError::invalid(format!(
                "tolerance must be finite and not negative, found {tol_s} s"
            )));
        }
        Ok((tol_s * self.fps).round() as usize)
    }
}

/// How one transition was scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransitionScore {
    /// The transition, `[start, end)`.
    pub start: usize,
    /// One past its last frame.
    pub end: usize,
    /// The frame errors are measured from ([`Transition::centre`]).
    pub centre: usize,
    /// Where a cut counts: the transition widened by the tolerance on both
    /// sides and kept inside the motion, half-open `[a, b)`.
    pub window: [usize; 2],
    /// The action before, as the truth names it.
    pub from: Option<String>,
    /// The action after.
    pub to: Option<String>,
    /// The cut matched to it, if any.
    pub cut: Option<usize>,
    /// `cut − centre`, frames.
    pub error_frames: Option<i64>,
}

/// Counts and rates of cuts against transitions, for one motion or pooled
/// over several ([`SegSummary::pool`]). A rate with nothing to divide by is
/// `None` (no cuts: no precision; no transitions: no recall).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegSummary {
    /// Cuts made.
    pub cuts: usize,
    /// Cuts matched to a transition.
    pub correct: usize,
    /// True transitions.
    pub transitions: usize,
    /// `correct / cuts`.
    pub precision: Option<f64>,
    /// `correct / transitions` (each transition takes one cut at most).
    pub recall: Option<f64>,
    /// The harmonic mean of precision and recall (0 when both are 0).
    pub f_measure: Option<f64>,
    /// Mean |cut − centre| of the matched cuts, frames.
    pub mean_abs_error_frames: Option<f64>,
    /// Median |cut − centre| of the matched cuts, frames (the mean of the
    /// two middle ones for an even count).
    pub median_abs_error_frames: Option<f64>,
}

impl SegSummary {
    /// The summary of `cuts` cuts made against `transitions` transitions,
    /// with the frame error of each correct cut.
    pub fn new(cuts: usize, transitions: usize, errors: &[i64]) -> SegSummary {
        let correct = errors.len();
        let rate = |n: usize| (n > 0).then(|| correct as f64 / n as f64);
        let (precision, recall) = (rate(cuts), rate(transitions));
        let f_measure = match (precision, recall) {
            (Some(p), Some(r)) if p + r > 0.0 => Some(2.0 * p * r / (p + r)),
            (Some(_), Some(_)) => Some(0.0),
            _ => None,
        };
        let mut abs: Vec<u64> = errors.iter().map(|e| e.unsigned_abs()).collect();
        abs.sort_unstable();
        let mean =
            (correct > 0).then(|| abs.iter().map(|&e| e as f64).sum::<f64>() / correct as f64);
        let median = (correct > 0).then(|| {
            let m = correct / 2;
            if correct % 2 == 1 {
                abs[m] as f64
            } else {
                (abs[m - 1] as f64 + abs[m] as f64) / 2.0
            }
        });
        SegSummary {
            cuts,
            correct,
            transitions,
            precision,
            recall,
            f_measure,
            mean_abs_error_frames: mean,
            median_abs_error_frames: median,
        }
    }

    /// Several motions' scores pooled: counts summed, errors taken
    /// together (a method's precision and recall over a benchmark).
    pub fn pool<'a>(scores: impl IntoIterator<Item = &'a SegScore>) -> SegSummary {
        let (mut cuts, mut transitions, mut errors) = (0, 0, Vec::new());
        for s in scores {
            cuts += s.summary.cuts;
            transitions += s.summary.transitions;
            errors.extend(s.errors());
        }
        SegSummary::new(cuts, transitions, &errors)
    }
}

/// Cuts scored against a [`SegTruth`] by [`score_cuts`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegScore {
    /// The tolerance each transition was widened by, frames.
    pub tol_frames: usize,
    /// Frames per second of the truth (for errors in seconds).
    pub fps: f64,
    /// Per transition, in the truth's order.
    pub per_transition: Vec<TransitionScore>,
    /// Cuts matched to no transition, increasing.
    pub false_cuts: Vec<usize>,
    /// Mean |cut − centre| of the matched cuts, seconds.
    pub mean_abs_error_s: Option<f64>,
    /// Median |cut − centre| of the matched cuts, seconds.
    pub median_abs_error_s: Option<f64>,
    /// Counts, rates and errors.
    #[serde(flatten)]
    pub summary: SegSummary,
}

impl SegScore {
    /// The frame error of each matched cut, by transition.
    pub fn errors(&self) -> impl Iterator<Item = i64> + '_ {
        self.per_transition.iter().filter_map(|t| t.error_frames)
    }
}

/// Scores `cuts` (frames where a new segment starts, as
/// [`crate::Segmentation::cut_frames`] gives them) against `truth`, each
/// transition widened by `tol_frames` on both sides (spec 06 §1.7).
///
/// Matching is one to one and greedy: every (cut, transition) pair whose
/// cut lies in the transition's window is ranked by the cut's distance to
/// the transition's [`Transition::centre`], and pairs are taken nearest
/// first while both are free; ties go to the cut given first, then the
/// earlier transition. A cut left over is a false cut, a transition left over a
/// miss.
///
/// ```
/// use vbhas_motiondb::{score_cuts, SegTruth, Transition};
/// let truth = SegTruth {
///     fps: 120.0,
///     frames: 1000,
///     transitions: vec![Transition::new(300, 360), Transition::new(700, 760)],
/// };
/// // 325 is 5 frames before the first fade's middle (330); 340 falls in
/// // the same window but comes second; 500 is in none.
/// let s = score_cuts(&[325, 340, 500], &truth, 30);
/// assert_eq!(s.per_transition[0].error_frames, Some(-5));
/// assert_eq!(s.per_transition[1].cut, None);
/// assert_eq!(s.false_cuts, vec![340, 500]);
/// assert_eq!((s.summary.precision, s.summary.recall), (Some(1.0 / 3.0), Some(0.5)));
/// ```
pub fn score_cuts(cuts: &[usize], truth: &SegTruth, tol_frames: usize) -> SegScore {
    let windows: Vec<[usize; 2]> = truth
        .transitions
        .iter()
        .map(|t| {
            let end = t.end.saturating_add(tol_frames).min(truth.frames);
            [t.start.saturating_sub(tol_frames), end.max(t.end)]
        })
        .collect();
    let mut pairs: Vec<(usize, usize, usize)> = Vec::new();
    for (ci, &c) in cuts.iter().enumerate() {
        for (ti, (t, w)) in truth.transitions.iter().zip(&windows).enumerate() {
            if (w[0]..w[1]).contains(&c) {
                pairs.push((c.abs_diff(t.centre()), ci, ti));
            }
        }
    }
    pairs.sort_unstable();
    let mut cut_of = vec![None; truth.transitions.len()];
    let mut used = vec![false; cuts.len()];
    for (_, ci, ti) in pairs {
        if !used[ci] && cut_of[ti].is_none() {
            used[ci] = true;
            cut_of[ti] = Some(cuts[ci]);
        }
    }
    let per_transition: Vec<TransitionScore> = truth
        .transitions
        .iter()
        .zip(windows)
        .zip(cut_of)
        .map(|((t, window), cut)| TransitionScore {
            start: t.start,
            end: t.end,
            centre: t.centre(),
            window,
            from: t.from.clone(),
            to: t.to.clone(),
            cut,
            error_frames: cut.map(|c| signed_difference(c, t.centre())),
        })
        .collect();
    let mut false_cuts: Vec<usize> = cuts
        .iter()
        .zip(&used)
        .filter(|(_, &u)| !u)
        .map(|(&c, _)| c)
        .collect();
    false_cuts.sort_unstable();
    let errors: Vec<i64> = per_transition
        .iter()
        .filter_map(|t| t.error_frames)
        .collect();
    let summary = SegSummary::new(cuts.len(), truth.transitions.len(), &errors);
    let seconds = |frames: Option<f64>| frames.map(|f| f / truth.fps);
    SegScore {
        tol_frames,
        fps: truth.fps,
        per_transition,
        false_cuts,
        mean_abs_error_s: seconds(summary.mean_abs_error_frames),
        median_abs_error_s: seconds(summary.median_abs_error_frames),
        summary,
    }
}

/// `a − b` as a signed number of frames, saturating (frame numbers past
/// `i64::MAX` only come from broken files, and must not panic).
fn signed_difference(a: usize, b: usize) -> i64 {
    let magnitude = i64::try_from(a.abs_diff(b)).unwrap_or(i64::MAX);
    if a >= b {
        magnitude
    } else {
        -magnitude
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(frames: usize, ranges: &[(usize, usize)]) -> SegTruth {
        SegTruth {
            fps: 120.0,
            frames,
            transitions: ranges.iter().map(|&(a, b)| Transition::new(a, b)).collect(),
        }
    }

    fn matched(s: &SegScore) -> Vec<Option<usize>> {
        s.per_transition.iter().map(|t| t.cut).collect()
    }

    #[test]
    fn a_perfect_answer_scores_one() {
        let t = truth(1000, &[(100, 160), (500, 560)]);
        let s = score_cuts(&[130, 530], &t, 0);
        assert_eq!(matched(&s), vec![Some(130), Some(530)]);
        assert!(s.false_cuts.is_empty());
        let m = &s.summary;
        assert_eq!((m.cuts, m.correct, m.transitions), (2, 2, 2));
        assert_eq!(
            (m.precision, m.recall, m.f_measure),
            (Some(1.0), Some(1.0), Some(1.0))
        );
        assert_eq!(m.median_abs_error_frames, Some(0.0));
    }

    #[test]
    fn the_window_is_half_open_and_widened_by_the_tolerance() {
        let t = truth(1000, &[(100, 160)]);
        // Without tolerance: 100..=159.
        assert_eq!(matched(&score_cuts(&[99], &t, 0)), vec![None]);
        assert_eq!(matched(&score_cuts(&[100], &t, 0)), vec![Some(100)]);
        assert_eq!(matched(&score_cuts(&[159], &t, 0)), vec![Some(159)]);
        assert_eq!(matched(&score_cuts(&[160], &t, 0)), vec![None]);
        // ±30: 70..=189.
        let s = score_cuts(&[70], &t, 30);
        assert_eq!(
            (s.per_transition[0].window, s.per_transition[0].error_frames),
            ([70, 190], Some(-60))
        );
        assert_eq!(matched(&score_cuts(&[189], &t, 30)), vec![Some(189)]);
        assert_eq!(matched(&score_cuts(&[190], &t, 30)), vec![None]);
    }

    #[test]
    fn windows_stay_inside_the_motion() {
        let t = truth(200, &[(10, 40), (180, 200)]);
        let s = score_cuts(&[], &t, 30);
        assert_eq!(s.per_transition[0].window, [0, 70]);
        assert_eq!(s.per_transition[1].window, [150, 200]);
    }

    #[test]
    fn a_second_cut_in_one_window_is_false() {
        let t = truth(1000, &[(100, 160)]);
        // 135 is nearer the centre (130) than 120, so it takes the window.
        let s = score_cuts(&[120, 135], &t, 0);
        assert_eq!(matched(&s), vec![Some(135)]);
        assert_eq!(s.false_cuts, vec![120]);
        assert_eq!(s.summary.precision, Some(0.5));
        assert_eq!(s.summary.recall, Some(1.0));
    }

    #[test]
    fn ties_go_to_the_earlier_cut() {
        // 125 and 135 are both 5 from the centre 130.
        let t = truth(1000, &[(100, 160)]);
        let s = score_cuts(&[125, 135], &t, 0);
        assert_eq!(matched(&s), vec![Some(125)]);
        assert_eq!(s.false_cuts, vec![135]);
        // The same cuts given in the other order: the earlier one given.
        let s = score_cuts(&[135, 125], &t, 0);
        assert_eq!(matched(&s), vec![Some(135)]);
    }

    #[test]
    fn a_cut_in_two_windows_serves_the_nearer_and_frees_the_other() {
        // Widened by 30, [100,160) and [200,260) overlap on 170..190.
        let t = truth(1000, &[(100, 160), (200, 260)]);
        // 175 is 45 from 130 and 55 from 230: it goes to the first.
        let s = score_cuts(&[175], &t, 30);
        assert_eq!(matched(&s), vec![Some(175), None]);
        // With 140 nearer the first, 175 moves on to the second.
        let s = score_cuts(&[140, 175], &t, 30);
        assert_eq!(matched(&s), vec![Some(140), Some(175)]);
        assert_eq!(s.per_transition[1].error_frames, Some(-55));
        assert_eq!(s.summary.f_measure, Some(1.0));
        // Equal distances (180: 50 from 130, 50 from 230): the earlier
        // transition takes it.
        let s = score_cuts(&[180], &t, 30);
        assert_eq!(matched(&s), vec![Some(180), None]);
    }

    #[test]
    fn a_hand_cut_is_the_centre() {
        let mut t = truth(2000, &[(880, 1046)]);
        t.transitions[0].cut = Some(1020);
        let s = score_cuts(&[1018], &t, 0);
        assert_eq!(s.per_transition[0].centre, 1020);
        assert_eq!(s.per_transition[0].error_frames, Some(-2));
    }

    #[test]
    fn empty_cuts_and_no_transitions() {
        let t = truth(1000, &[(100, 160), (500, 560)]);
        let s = score_cuts(&[], &t, 30);
        let m = &s.summary;
        assert_eq!(
            (m.precision, m.recall, m.f_measure),
            (None, Some(0.0), None)
        );
        assert_eq!(m.mean_abs_error_frames, None);
        let none = truth(1000, &[]);
        let s = score_cuts(&[400], &none, 30);
        assert_eq!(s.false_cuts, vec![400]);
        let m = &s.summary;
        assert_eq!(
            (m.precision, m.recall, m.f_measure),
            (Some(0.0), None, None)
        );
        let s = score_cuts(&[], &none, 30);
        assert_eq!((s.summary.precision, s.summary.recall), (None, None));
        // Cuts that miss every window: precision and recall 0, F 0.
        let s = score_cuts(&[300], &t, 0);
        assert_eq!(s.summary.f_measure, Some(0.0));
    }

    #[test]
    fn errors_summarise_and_pool() {
        let t = truth(1000, &[(100, 160), (400, 460), (700, 760)]);
        // Errors −10, +4, +1 (centres 130, 430, 730).
        let a = score_cuts(&[120, 434, 731, 900], &t, 0);
        assert_eq!(a.errors().collect::<Vec<_>>(), vec![-10, 4, 1]);
        assert_eq!(a.summary.median_abs_error_frames, Some(4.0));
        assert_eq!(a.summary.mean_abs_error_frames, Some(5.0));
        assert_eq!(a.mean_abs_error_s, Some(5.0 / 120.0));
        assert_eq!(a.summary.precision, Some(0.75));
        let b = score_cuts(&[128], &t, 0);
        let p = SegSummary::pool([&a, &b]);
        assert_eq!((p.cuts, p.correct, p.transitions), (5, 4, 6));
        // |e| 1, 2, 4, 10: median between 2 and 4.
        assert_eq!(p.median_abs_error_frames, Some(3.0));
        assert_eq!(p.recall, Some(4.0 / 6.0));
    }

    #[test]
    fn round_trips_and_reads_the_spec_spelling() {
        let mut t = truth(4579, &[(500, 601), (1100, 1201)]);
        t.transitions[0].cut = Some(550);
        t.transitions[0].from = Some("walk".into());
        t.transitions[0].to = Some("jump".into());
        let text = t.to_json().unwrap();
        assert!(
            text.starts_with("{\n  \"vbhas\": \"segtruth\",\n  \"version\": 1,"),
            "{text}"
        );
        assert_eq!(SegTruth::from_json(text.as_bytes()).unwrap(), t);
        let spec = br#"{"vbhas": "segtruth", "version": 1, "fps": 120, "n_frames": 900,
            "transitions": [{"start": 790, "end": 830, "from": "walk", "to": "run"}]}"#;
        let s = SegTruth::from_json(spec).unwrap();
        assert_eq!((s.frames, s.transitions[0].centre()), (900, 810));
    }

    #[test]
    fn refuses_bad_documents() {
        let doc = |body: &str| format!(r#"{{"vbhas": "segtruth", "version": 1, {body}}}"#);
        let cases = [
            (
                doc(r#""fps": 0, "frames": 10, "transitions": []"#),
                "fps must be finite and positive",
            ),
            (
                doc(r#""fps": 120, "frames": 0, "transitions": []"#),
                "0 frames",
            ),
            (
                doc(r#""fps": 120, "frames": 900, "transitions": [{"start": 5, "end": 5}]"#),
                "transition 0 [5, 5): empty",
            ),
            (
                doc(
                    r#""fps": 120, "frames": 900, "transitions": [{"start": 5, "end": 10},
                    {"start": 800, "end": 901}]"#,
                ),
                "transition 1 [800, 901): ends past the motion's 900 frames",
            ),
            (
                doc(
                    r#""fps": 120, "frames": 900, "transitions": [{"start": 5, "end": 10, "cut": 10}]"#,
                ),
                "transition 0 [5, 10): its cut 10 is outside it",
            ),
            (
                doc(
                    r#""fps": 120, "frames": 900, "transitions": [{"start": 50, "end": 100},
                    {"start": 99, "end": 120}]"#,
                ),
                "transition 1 [99, 120): starts before the previous transition ends (100)",
            ),
            (
                doc(
                    r#""fps": 120, "frames": 900, "transitions": [{"start": 50, "end": 100},
                    {"start": 10, "end": 20}]"#,
                ),
                "transition 1 [10, 20): starts before",
            ),
            (
                doc(r#""fps": 120, "frame": 900, "transitions": []"#),
                "unknown field `frame`",
            ),
            (
                r#"{"vbhas": "segments", "version": 1, "fps": 120}"#.to_string(),
                "expected segtruth v1, found segments v1",
            ),
            (
                r#"{"vbhas": "segtruth", "version": 2, "fps": 120}"#.to_string(),
                "unsupported version",
            ),
        ];
        for (text, want) in cases {
            let e = SegTruth::from_json(text.as_bytes())
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
    }

    #[test]
    fn absurd_frame_numbers_do_not_overflow() {
        let big = usize::MAX;
        let t = SegTruth {
            fps: 120.0,
            frames: big,
            transitions: vec![Transition::new(big - 10, big)],
        };
        t.validate().unwrap();
        assert_eq!(t.transitions[0].centre(), big - 5);
        let s = score_cuts(&[big - 1, 3], &t, usize::MAX);
        assert_eq!(s.per_transition[0].error_frames, Some(4));
        assert_eq!(s.per_transition[0].window, [0, big]);
        assert_eq!(signed_difference(0, big), -i64::MAX);
        assert_eq!(signed_difference(big, 0), i64::MAX);
    }

    #[test]
    fn tolerance_in_seconds() {
        let t = truth(1000, &[]);
        assert_eq!(t.tolerance_frames(0.25).unwrap(), 30);
        assert_eq!(t.tolerance_frames(0.0).unwrap(), 0);
        assert!(t.tolerance_frames(-0.1).is_err());
        assert!(t.tolerance_frames(f64::NAN).is_err());
    }
}
