//! Accuracy of segmentation on real, hand-labelled data (issue 5 item 4):
//! CMU subject 86 trials 01 and 09 with the cuts of `fixtures/cmu86/mocap.txt`.
//!
//! [`cmu86_methods_side_by_side`] runs every method on both trials, prints
//! the table (per trial and method: cuts, matches, precision, recall, the
//! frame error of each matched cut; `--nocapture`) and asserts what the
//! default method measurably does today: recall ≥ 0.8, precision ≥ 0.7 and
//! the best F-measure of the table. [`cmu86_iso_reaches_the_target`] asserts
//! the target (≥ 0.8 both) and stays ignored until it holds.
//!
//! Measured (this file's table, debug build; correct / cuts made):
//!
//! | method | 86_01 (6 hand cuts) | 86_09 (4) | both P / R |
//! |---|---|---|---|
//! | iso (default) | 5 / 6 | 3 / 5 | 0.727 / 0.800 |
//! | coarse | 3 / 6 | 2 / 5 | 0.455 / 0.500 |
//! | pca | 1 / 5 | 4 / 7 | 0.417 / 0.500 |
//! | ppca | 4 / 7 | 4 / 6 | 0.615 / 0.800 |
//! | gmm (told K) | 1 / 5 | 2 / 5 | 0.300 / 0.300 |
//! | ppca15: PPCA with the talks' fixed R = 15 | 2 / 10 | 2 / 9 | 0.211 / 0.400 |
//! | isoppca: iso's accurate stage on PPCA's cuts | 5 / 7 | 3 / 6 | 0.615 / 0.800 |
//!
//! **The baselines** follow their sources line by line (`baselines.rs`:
//! PCA k = 2 s, τ = 0.9, ℓ = 0.5 s, 3 σ, restart at the cut; PPCA K = T =
//! 1.25 s, Δ = 1/12 s, τ = 0.95, σ² the mean discarded eigenvalue; GMM on
//! PCA components keeping 90 % of the variance; poses as quaternions of 15
//! joints against their 14), yet PPCA stays well under the 0.9 or more it
//! is recalled to reach in the paper (whose text was not at hand to check
//! the figures). Two differences the table cannot undo: our labels are
//! Zhou et al.'s for these trials, not Barbič et al.'s own, and two trials
//! are not their fourteen. Of the two R the sources give, the
//! fixed one (R = 15) cuts at most bumps of H inside long actions (row
//! ppca15). Feeding PPCA's cuts to ISOMAP + k-means (row isoppca) moves
//! them but drops none, so PPCA's extra cuts (86_01 2990 in a walk, 86_09
//! 1560 in "look around") stay.
//!
//! **Why iso misses the target** (earlier probes, none made a default):
//! - 86_09 1318 (extra) separates slow steps and arm gestures
//!   (1075..1400) from standing with the head moving (from 1425), all
//!   labelled "look around"; every method cuts there (coarse 1324, pca
//!   1312, ppca 1300, gmm 1413), its novelty peak (1.00) is above 8 of the
//!   10 true cuts' (0.63 to 1.09), and its two sides are as well separated
//!   as at true cuts, so no significance test drops it alone.
//! - 86_01 3278 (hand 3200, window ends 3250) and 86_09 3598 (window starts
//!   3600) are placement: at 86_01 the walk slows from 3150 and the kick
//!   starts at 3275, and the hand cut marks where the old action fades; at
//!   86_09 the legs start at 3600 to 3650 and the hand cut (3670) marks
//!   where the walk is under way. No one placement rule suits both: the
//!   middle of the transition gives 3288 and 3623 but moves 2846 out of its
//!   window; the k-means step alone keeps 7 of 11 cuts correct.
//! - Settings move cuts by tens of frames, as much as the ±50-frame
//!   windows, so 10 cuts cannot choose between them: ISOMAP k 8 to 15,
//!   `max_points` 300 to 700, stride 2 to 4, embedding dimension 2 to 4,
//!   cluster radius 1.5 to 3 median distances keep 6 to 9 of 11 (the one
//!   that passes, `max_points` 300, is chance); a Foote checkerboard
//!   novelty, or joint velocities appended to the poses, do no better.

#[path = "common/cmu86.rs"]
mod cmu86;

use cmu86::{amc, fixture};
use vbhas_motiondb::{
    p45, score_cuts, segment, CoarseCurve, Features, SegScore, SegSummary, SegTruth, SegmentMethod,
    SegmentParams, Transition,
};

/// One trial's truth as `mocap.txt` gives it. The file counts from 1 and
/// `b` is the last frame of an action: Zhou's own reader (`cmuHuman.m` of
/// his ACA/CTW code, `s(m + 1) = b + 1`) starts the next action at 1-based
/// `b + 1`, which is 0-based `b`, the first frame of the new segment, as a
/// [`vbhas_motiondb::Cut`] counts. So `a`, `b`, `c` are used as they stand:
/// a cut anywhere in `a..=c` is right, the transition `[a, c + 1)` with
/// the hand cut `b`, from the row's action to the next row's. The trial's
/// last line gives its length, not a cut.
fn mocap_txt_truth(trial: &str) -> SegTruth {
    let text = std::fs::read_to_string(fixture("cmu86/mocap.txt")).unwrap();
    let mut lines = text.lines().map(str::trim);
    lines
        .find(|l| *l == format!("86 {trial}"))
        .expect("trial in mocap.txt");
    let rows: Vec<(String, [usize; 3])> = lines
        .take_while(|l| !l.is_empty())
        .map(|l| {
            let mut words = l.split_whitespace();
            let label = words.next().unwrap().to_string();
            let v: Vec<usize> = words.map(|x| x.parse().unwrap()).collect();
            (label, [v[0], v[1], v[2]])
        })
        .collect();
    let transitions = rows
        .windows(2)
        .map(|w| {
            let (from, [a, b, c]) = &w[0];
            Transition {
                cut: Some(*b),
                from: Some(from.clone()),
                to: Some(w[1].0.clone()),
                ..Transition::new(*a, c + 1)
            }
        })
        .collect();
    SegTruth {
        fps: 120.0,
        frames: rows.last().unwrap().1[1],
        transitions,
    }
}

/// The committed truth of `86_{trial}`.
fn segtruth_path(trial: &str) -> std::path::PathBuf {
    fixture(&format!("cmu86/86_{trial}.segtruth.json"))
}

fn committed_truth(trial: &str) -> SegTruth {
    let path = segtruth_path(trial);
    let text = std::fs::read(&path).unwrap();
    SegTruth::from_json(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn segtruth_files_are_mocap_txt() {
    for trial in ["01", "09"] {
        let made = mocap_txt_truth(trial);
        made.validate().unwrap();
        if std::env::var_os("VBHAS_WRITE_SEGTRUTH").is_some() {
            std::fs::write(segtruth_path(trial), made.to_json().unwrap()).unwrap();
        }
        assert_eq!(
            committed_truth(trial),
            made,
            "fixtures/cmu86/86_{trial}.segtruth.json is not mocap.txt's 86 {trial}; \
             rerun with VBHAS_WRITE_SEGTRUTH=1 after changing the conversion"
        );
    }
}

fn features(trial: &str) -> (Features, usize) {
    let m = amc(trial);
    let n = m.frames();
    (p45(&m, None).unwrap(), n)
}

/// One method's result on one trial: its cut frames, scored.
type Row = (Vec<usize>, SegScore);

/// A trial: its number, features and truth.
type Trial = (&'static str, Features, SegTruth);

/// A method with its parameters, as the table names it.
struct Variant {
    label: &'static str,
    method: SegmentMethod,
    params: SegmentParams,
}

/// The five methods with their defaults, then two variants from the
/// baselines' sources: PPCA with the talks' fixed R = 15, and the book's
/// accurate stage fed with PPCA's cuts.
fn variants() -> Vec<Variant> {
    let plain = |label, method| Variant {
        label,
        method,
        params: SegmentParams::default(),
    };
    vec![
        plain("iso", SegmentMethod::Iso),
        plain("coarse", SegmentMethod::Coarse),
        plain("pca", SegmentMethod::Pca),
        plain("ppca", SegmentMethod::Ppca),
        plain("gmm", SegmentMethod::Gmm),
        Variant {
            label: "ppca15",
            method: SegmentMethod::Ppca,
            params: SegmentParams {
                ppca_threshold: Some(15.0),
                ..SegmentParams::default()
            },
        },
        Variant {
            label: "isoppca",
            method: SegmentMethod::Iso,
            params: SegmentParams {
                coarse_curve: CoarseCurve::Ppca,
                ..SegmentParams::default()
            },
        },
    ]
}

/// Runs a variant on both trials; GMM is told the number of actions
/// (Barbič et al.'s method needs it).
fn run(trials: &[Trial], v: &Variant) -> Vec<Row> {
    trials
        .iter()
        .map(|(_, f, truth)| {
            let params = SegmentParams {
                gmm_components: truth.transitions.len() + 1,
                ..v.params.clone()
            };
            let cuts = segment(f, v.method, &params).unwrap().cut_frames();
            // mocap.txt's windows are the tolerance already.
            let score = score_cuts(&cuts, truth, 0);
            (cuts, score)
        })
        .collect()
}

/// Both trials' features and committed truths, lengths checked.
fn trials() -> Vec<Trial> {
    ["01", "09"]
        .into_iter()
        .map(|trial| {
            let (f, n) = features(trial);
            let truth = committed_truth(trial);
            assert_eq!(n, truth.frames, "86_{trial} length");
            (trial, f, truth)
        })
        .collect()
}

/// One method over both trials: (precision, recall, F), 0 where undefined.
fn totals(rows: &[Row]) -> (f64, f64, f64) {
    let t = SegSummary::pool(rows.iter().map(|r| &r.1));
    let rate = |x: Option<f64>| x.unwrap_or(0.0);
    (rate(t.precision), rate(t.recall), rate(t.f_measure))
}

#[test]
fn cmu86_methods_side_by_side() {
    let trials = trials();
    let methods = variants();
    let results: Vec<Vec<Row>> = methods.iter().map(|v| run(&trials, v)).collect();
    eprintln!("trial  method   cuts  correct   P     R     matched cut: frame error (cut − hand cut)   false cuts");
    for (ti, (trial, _, _)) in trials.iter().enumerate() {
        for (mi, method) in methods.iter().enumerate() {
            let (cuts, s) = &results[mi][ti];
            let matched: Vec<String> = s
                .per_transition
                .iter()
                .filter_map(|t| Some(format!("{}:{:+}", t.centre, t.error_frames?)))
                .collect();
            let m = &s.summary;
            eprintln!(
                "86_{trial}  {:7}  {:4}  {:2} of {:2}  {:.2}  {:.2}  {:40}  {:?}",
                method.label,
                cuts.len(),
                m.correct,
                m.transitions,
                m.precision.unwrap_or(0.0),
                m.recall.unwrap_or(0.0),
                matched.join(" "),
                s.false_cuts,
            );
        }
    }
    let mut f_measures = Vec::new();
    for (mi, method) in methods.iter().enumerate() {
        let (p, r, f1) = totals(&results[mi]);
        eprintln!("both   {:7}  P {p:.3}  R {r:.3}  F {f1:.3}", method.label);
        f_measures.push(f1);
    }
    // What the default method measurably does (the floor; the issue's
    // target is asserted by the ignored test below).
    let (p, r, _) = totals(&results[0]);
    assert!(r >= 0.8 && p >= 0.7, "iso: precision {p}, recall {r}");
    for (mi, method) in methods.iter().enumerate().skip(1) {
        assert!(
            f_measures[0] > f_measures[mi],
            "iso F {} not above {} F {}",
            f_measures[0],
            method.label,
            f_measures[mi]
        );
    }
}

#[test]
#[ignore = "issue 5 item 4 not met yet: iso reaches precision 0.73 (8 of 11), recall 0.80 (8 of 10); \
            see the module comment (cmu86_methods_side_by_side prints the table)"]
fn cmu86_iso_reaches_the_target() {
    let trials = trials();
    let (p, r, _) = totals(&run(&trials, &variants()[0]));
    assert!(p >= 0.8 && r >= 0.8, "iso: precision {p}, recall {r}");
}
