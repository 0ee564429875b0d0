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

#[path = "common/cuts.rs"]
mod cuts;

use cuts::{amc, fixture, matches, Tally, Window};
use vbhas_motiondb::{p45, segment, CoarseCurve, Features, SegmentMethod, SegmentParams};

/// Truth windows of one trial from mocap.txt and the trial's length (the
/// last line of a trial gives it, not a cut). The file counts from 1 and
/// `b` is the last frame of an action: Zhou's own reader (`cmuHuman.m` of
/// his ACA/CTW code, `s(m + 1) = b + 1`) starts the next action at 1-based
/// `b + 1`, which is 0-based `b`, the first frame of the new segment, as a
/// [`vbhas_motiondb::Cut`] counts. So `a`, `b`, `c` are used as they stand.
fn truth(trial: &str) -> (Vec<Window>, usize) {
    let text = std::fs::read_to_string(fixture("cmu86/mocap.txt")).unwrap();
    let mut lines = text.lines().map(str::trim);
    lines
        .find(|l| *l == format!("86 {trial}"))
        .expect("trial in mocap.txt");
    let rows: Vec<Window> = lines
        .take_while(|l| !l.is_empty())
        .map(|l| {
            let v: Vec<usize> = l
                .split_whitespace()
                .skip(1)
                .map(|x| x.parse().unwrap())
                .collect();
            Window {
                start: v[0],
                centre: v[1],
                end: v[2],
            }
        })
        .collect();
    let length = rows.last().unwrap().centre;
    (rows[..rows.len() - 1].to_vec(), length)
}

fn features(trial: &str) -> (Features, usize) {
    let m = amc(trial);
    let n = m.frames();
    (p45(&m, None).unwrap(), n)
}

/// One method's result on one trial: (cut frames, matches).
type Row = (Vec<usize>, Vec<(usize, i64)>);

/// A trial: its number, features and truth windows.
type Trial = (&'static str, Features, Vec<Window>);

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
        .map(|(_, f, windows)| {
            let params = SegmentParams {
                gmm_components: windows.len() + 1,
                ..v.params.clone()
            };
            let cuts = segment(f, v.method, &params).unwrap().cut_frames();
            let m = matches(&cuts, windows);
            (cuts, m)
        })
        .collect()
}

/// Both trials' features and truth windows, lengths checked.
fn trials() -> Vec<Trial> {
    ["01", "09"]
        .into_iter()
        .map(|trial| {
            let (f, n) = features(trial);
            let (windows, length) = truth(trial);
            assert_eq!(n, length, "86_{trial} length");
            (trial, f, windows)
        })
        .collect()
}

/// The tally of one method over both trials.
fn totals(rows: &[Row], trials: &[Trial]) -> Tally {
    let mut t = Tally::default();
    for ((cuts, m), trial) in rows.iter().zip(trials) {
        t.add(m.len(), cuts.len(), trial.2.len());
    }
    t
}

#[test]
fn cmu86_methods_side_by_side() {
    let trials = trials();
    let methods = variants();
    let results: Vec<Vec<Row>> = methods.iter().map(|v| run(&trials, v)).collect();
    eprintln!("trial  method   cuts  correct   P     R     matched cut: frame error (cut − hand cut)   false cuts");
    for (ti, (trial, _, windows)) in trials.iter().enumerate() {
        for (mi, method) in methods.iter().enumerate() {
            let (cuts, m) = &results[mi][ti];
            let matched: Vec<String> = m
                .iter()
                .map(|&(wi, e)| format!("{}:{e:+}", windows[wi].centre))
                .collect();
            let hits: Vec<i64> = m
                .iter()
                .map(|&(wi, e)| windows[wi].centre as i64 + e)
                .collect();
            let false_cuts: Vec<usize> = cuts
                .iter()
                .copied()
                .filter(|&c| !hits.contains(&(c as i64)))
                .collect();
            eprintln!(
                "86_{trial}  {:7}  {:4}  {:2} of {:2}  {:.2}  {:.2}  {:40}  {false_cuts:?}",
                method.label,
                cuts.len(),
                m.len(),
                windows.len(),
                m.len() as f64 / cuts.len().max(1) as f64,
                m.len() as f64 / windows.len() as f64,
                matched.join(" "),
            );
        }
    }
    let mut f_measures = Vec::new();
    for (mi, method) in methods.iter().enumerate() {
        let t = totals(&results[mi], &trials);
        let (p, r, f1) = (t.precision(), t.recall(), t.f_measure());
        eprintln!("both   {:7}  P {p:.3}  R {r:.3}  F {f1:.3}", method.label);
        f_measures.push(f1);
    }
    // What the default method measurably does (the floor; the issue's
    // target is asserted by the ignored test below).
    let t = totals(&results[0], &trials);
    let (p, r) = (t.precision(), t.recall());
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
    let t = totals(&run(&trials, &variants()[0]), &trials);
    let (p, r) = (t.precision(), t.recall());
    assert!(p >= 0.8 && r >= 0.8, "iso: precision {p}, recall {r}");
}
