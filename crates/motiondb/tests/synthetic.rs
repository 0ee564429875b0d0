//! Segmentation of synthetic concatenations with known joins (issue 5 item
//! 4; spec 06 §1.9, "concatenation benchmark").
//!
//! Built as spec 06 §1.9 says:
//! - **Clips**: single-action pieces of one CMU subject (86, one skeleton,
//!   120 fps), 3 to 10 s long, 2 to 8 per sequence, 50 sequences drawn
//!   with a fixed seed; the manifest (trial, action, frame range of every
//!   piece) is committed as `tests/data/segment_manifest.json` and checked
//!   against the seeded generator ([`manifest_is_the_seeded_draw`]).
//! - **Joins**: [`concat_crossfade`] aligns each clip to the previous one
//!   (root horizontal position and heading) and cross-fades over 0.5 s
//!   (slerp of every joint's rotation, lerp of the root translation).
//! - **Truth**: each cross-fade interval ([`vbhas_motiondb::Concatenation::truth`]), widened
//!   by the spec's ±0.25 s (30 frames); [`score_cuts`] matches one to one,
//!   greedy by distance to the middle of the fade (spec 06 §1.7).
//!
//! **The pieces** ([`PIECES`]) lie inside the hand-labelled actions of
//! 86_01 and 86_09 (`fixtures/cmu86/mocap.txt`), trimmed until each is one
//! behaviour by the mean angular speed of legs and arms (P45 exponential
//! maps, 0.2 s bins; range over the piece's bins, rad/s):
//!
//! | piece | legs | arms | piece | legs | arms |
//! |---|---|---|---|---|---|
//! | 01 walk 140..500 | 0.70–1.48 | 0.49–0.99 | 01 kick 3280..4010 | 0.21–4.65 | 0.19–1.47 |
//! | 01 jump 620..1090 | 0.74–4.53 | 1.01–4.25 | 01 punch 4080..4579 | 0.20–1.02 | 0.91–7.96 |
//! | 01 walk 1200..1925 | 0.73–1.60 | 0.47–1.62 | 09 walk 100..1000 | 0.75–1.92 | 0.38–1.51 |
//! | 01 punch 2035..2450 | 0.16–0.95 | 0.69–7.56 | 09 look 1425..2050 | 0.05–0.15 | 0.06–0.31 |
//! | 01 walk 2600..3140 | 0.53–1.42 | 0.38–1.00 | 09 clap 2200..2800 | 0.04–0.09 | 0.54–1.04 |
//! | | | | 09 clap 3050..3600 | 0.06–0.14 | 0.63–1.43 |
//!
//! 86_01's walk before the leg kick slows from 3150 and the kicks start at
//! 3275, so the kick piece starts at 3280. 86_09's "look around" holds three
//! behaviours (slow steps 1075..1275, arm gestures 1275..1400, then standing
//! with only head and trunk moving), of which only the last is long enough;
//! its "stand and clap" opens with steps (legs up to 1.2 rad/s, 2825..3025),
//! so that piece starts at 3050. Behaviours, not labels, make the classes:
//! "clap" and "stand and clap" are both clapping on still legs, one class.
//! Consecutive pieces are of different classes, so every join is a change
//! of behaviour. No pair shares a rest pose the way Fig. 6.11's kicks do,
//! so no join is set apart as known-hard.
//!
//! Measured (debug build, all 50 sequences, 213 joins, 112,033 frames;
//! [`all_methods_on_the_concatenations`] with `--ignored --nocapture`):
//!
//! | method | P | R | median absolute error of matched cuts (frames; an even count takes the mean of the middle two) |
//! |---|---|---|---|
//! | iso (default) | 0.981 (209 / 213) | 0.981 (209 / 213) | 12 |
//! | coarse | 1.000 (213 / 213) | 1.000 (213 / 213) | 17 |
//! | pca | 0.867 (124 / 143) | 0.582 (124 / 213) | 18.5 |
//! | ppca | 0.755 (160 / 212) | 0.751 (160 / 213) | 22 |
//! | gmm (told K) | 0.715 (118 / 165) | 0.554 (118 / 213) | 19.5 |
//! | iso `--no-isomap` (k-means on raw P45; printed by [`concatenations_are_cut_at_their_joins`]) | 0.952 | 0.925 | 12 |
//!
//! A cross-fade takes the pose from one behaviour to the next within 0.5 s,
//! and the coarse novelty curve peaks on it: the coarse stage alone finds
//! every join here. The refinement brings the median error from 17 to 12
//! frames (spec 06 §1.9: iso's may not be worse than coarse's, asserted)
//! at the cost of four misses; without ISOMAP it keeps the median but
//! loses recall (spec 06 §1.9: raw no better than iso in median error,
//! asserted). Iso's four misses are refined cuts 61 to 85 frames before
//! their join (the coarse cuts were inside the windows): three end a jump
//! piece and fall in its last jump (86_01 frames 984 to 989, legs at 2.9
//! to 4.5 rad/s), one ends a punch piece where the arms have come to rest
//! after the last punch (86_01 2363) before a piece of standing still.
//! Placing refined cuts at the middle of the k-means step (spec 06 §1.4)
//! instead of where the motion leaves the first cluster
//! ([`SegmentParams::transition_start`], chosen on CMU 86) scores P 0.976,
//! R 0.958 with a median error of 8 frames: it mends one of those misses
//! and loses other joins of the same jump pieces.

#[path = "common/cmu86.rs"]
mod cmu86;

use cmu86::amc;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use vbhas_motion::Motion;
use vbhas_motiondb::{
    concat_crossfade, p45, score_cuts, segment, Features, SegScore, SegSummary, SegTruth,
    SegmentMethod, SegmentParams,
};

/// Cross-fade of a join: 0.5 s (spec 06 §1.9).
const FADE_S: f64 = 0.5;
/// A cut within this of a cross-fade is correct: ±0.25 s (spec 06 §1.9).
const TOLERANCE_S: f64 = 0.25;
/// Seed of the draw of [`manifest`].
const SEED: u64 = 1;
/// Sequences drawn: at least 50 (spec 06 §1.9).
const SEQUENCES: usize = 50;

/// Single-behaviour pieces (trial, class, frames `[start, end)`, 0-based);
/// the module comment says how each was trimmed.
const PIECES: [(&str, &str, usize, usize); 12] = [
    ("01", "walk", 140, 500),
    ("01", "jump", 620, 1090),
    ("01", "walk", 1200, 1925),
    ("01", "punch", 2035, 2450),
    ("01", "walk", 2600, 3140),
    ("01", "kick", 3280, 4010),
    ("01", "punch", 4080, 4579),
    ("09", "walk", 100, 1000),
    ("09", "look", 1425, 2050),
    ("09", "clap", 2200, 2800),
    ("09", "clap", 3050, 3600),
    ("09", "walk", 3750, 4794),
];

/// One piece of a sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Piece {
    trial: String,
    action: String,
    start: usize,
    end: usize,
}

/// The committed manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    seed: u64,
    fade_s: f64,
    tolerance_s: f64,
    sequences: Vec<Vec<Piece>>,
}

/// SplitMix64, enough for a reproducible draw.
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) % n as u64) as usize
    }
}

/// The seeded draw: 2 to 8 pieces per sequence, each class different from
/// the previous one (classes drawn uniformly, then a piece of the class),
/// each a random 3 to 10 s stretch of its piece.
fn manifest() -> Manifest {
    let classes = ["walk", "jump", "punch", "kick", "look", "clap"];
    let (shortest, longest) = (360, 1200); // 3 s and 10 s at 120 fps
    let mut rng = Rng(SEED);
    let mut sequences = Vec::new();
    for _ in 0..SEQUENCES {
        let count = 2 + rng.below(7);
        let mut seq: Vec<Piece> = Vec::new();
        for _ in 0..count {
            let class = loop {
                let c = classes[rng.below(classes.len())];
                if seq.last().is_none_or(|p| p.action != c) {
                    break c;
                }
            };
            let options: Vec<_> = PIECES.iter().filter(|p| p.1 == class).collect();
            let &(trial, _, a, b) = options[rng.below(options.len())];
            let len = shortest + rng.below((b - a).min(longest) - shortest + 1);
            let start = a + rng.below(b - a - len + 1);
            seq.push(Piece {
                trial: format!("86_{trial}"),
                action: class.to_string(),
                start,
                end: start + len,
            });
        }
        sequences.push(seq);
    }
    Manifest {
        seed: SEED,
        fade_s: FADE_S,
        tolerance_s: TOLERANCE_S,
        sequences,
    }
}

fn manifest_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/segment_manifest.json")
}

/// The committed manifest.
fn committed() -> Manifest {
    let text = std::fs::read_to_string(manifest_path()).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// A sequence built from the manifest: features, truth and tolerance.
struct Sequence {
    actions: Vec<String>,
    features: Features,
    truth: SegTruth,
    tol_frames: usize,
}

fn sequences(m: &Manifest) -> Vec<Sequence> {
    let trials = [("86_01", amc("01")), ("86_09", amc("09"))];
    let motion = |trial: &str| -> &Motion { &trials.iter().find(|t| t.0 == trial).unwrap().1 };
    // Sequences are independent: built (and scored, below) in parallel, in
    // order, so the two cores of CI share the work.
    m.sequences
        .par_iter()
        .map(|seq| {
            let clips: Vec<Motion> = seq
                .iter()
                .map(|p| motion(&p.trial).slice(p.start, p.end).unwrap())
                .collect();
            let joined = concat_crossfade(&clips, m.fade_s).unwrap();
            let features = p45(&joined.motion, None).unwrap();
            let actions: Vec<String> = seq.iter().map(|p| p.action.clone()).collect();
            let truth = joined.truth(&actions);
            let tol_frames = truth.tolerance_frames(m.tolerance_s).unwrap();
            Sequence {
                actions,
                features,
                truth,
                tol_frames,
            }
        })
        .collect()
}

/// Runs `method` on every sequence, printing the ones it gets wrong, and
/// pools the scores; GMM is told the number of pieces (Barbič et al.'s
/// method needs it).
fn score(seqs: &[Sequence], method: SegmentMethod, params: &SegmentParams) -> SegSummary {
    let results: Vec<(Vec<usize>, SegScore)> = seqs
        .par_iter()
        .map(|s| {
            let params = SegmentParams {
                gmm_components: s.truth.transitions.len() + 1,
                ..params.clone()
            };
            let cuts = segment(&s.features, method, &params).unwrap().cut_frames();
            let score = score_cuts(&cuts, &s.truth, s.tol_frames);
            (cuts, score)
        })
        .collect();
    for (i, (s, (cuts, score))) in seqs.iter().zip(&results).enumerate() {
        let m = &score.summary;
        if m.correct != m.cuts || m.correct != m.transitions {
            let joins: Vec<usize> = s.truth.transitions.iter().map(|t| t.centre()).collect();
            eprintln!(
                "{} sequence {i} {:?}: joins {joins:?} cuts {cuts:?}",
                method.name(),
                s.actions
            );
        }
    }
    SegSummary::pool(results.iter().map(|r| &r.1))
}

/// Precision, recall (0 where undefined) and the median frame error.
fn rates(t: &SegSummary) -> (f64, f64, f64) {
    (
        t.precision.unwrap_or(0.0),
        t.recall.unwrap_or(0.0),
        t.median_abs_error_frames.unwrap_or(f64::INFINITY),
    )
}

#[test]
fn manifest_is_the_seeded_draw() {
    let drawn = manifest();
    if std::env::var_os("VBHAS_WRITE_MANIFEST").is_some() {
        let text = serde_json::to_string_pretty(&drawn).unwrap() + "\n";
        std::fs::write(manifest_path(), text).unwrap();
    }
    assert_eq!(
        committed(),
        drawn,
        "tests/data/segment_manifest.json is not the draw of seed {SEED}; \
         rerun with VBHAS_WRITE_MANIFEST=1 after changing the draw"
    );
    // What spec 06 §1.9 asks of the set.
    assert!(drawn.sequences.len() >= 50);
    for seq in &drawn.sequences {
        assert!((2..=8).contains(&seq.len()), "{seq:?}");
        assert!(seq.windows(2).all(|w| w[0].action != w[1].action));
        assert!(seq
            .iter()
            .all(|p| (360..=1200).contains(&(p.end - p.start))));
    }
}

#[test]
fn concatenations_are_cut_at_their_joins() {
    let seqs = sequences(&committed());
    let defaults = SegmentParams::default();
    let t = score(&seqs, SegmentMethod::Iso, &defaults);
    let (p, r, iso_e) = rates(&t);
    let (_, _, coarse_e) = rates(&score(&seqs, SegmentMethod::Coarse, &defaults));
    let raw = SegmentParams {
        isomap: false,
        ..SegmentParams::default()
    };
    let (raw_p, raw_r, raw_e) = rates(&score(&seqs, SegmentMethod::Iso, &raw));
    eprintln!(
        "synthetic iso: precision {p:.3} ({} of {}), recall {r:.3} ({} of {}); median error \
         {iso_e} frames (coarse alone {coarse_e}, k-means on raw P45 {raw_e}, \
         which scores P {raw_p:.3} R {raw_r:.3})",
        t.correct, t.cuts, t.correct, t.transitions,
    );
    // Issue 5 item 4 and spec 06 §1.9's pass targets.
    assert!(p >= 0.95 && r >= 0.95, "precision {p}, recall {r}");
    assert!(
        iso_e <= coarse_e,
        "median error iso {iso_e} > coarse {coarse_e}"
    );
    assert!(
        raw_e >= iso_e,
        "median error without ISOMAP {raw_e} < iso {iso_e}"
    );
}

#[test]
#[ignore = "slow in debug (about 90 s: PPCA alone takes 50 s); run with --ignored --nocapture for the \
            module comment's table"]
fn all_methods_on_the_concatenations() {
    let seqs = sequences(&committed());
    let methods = [
        SegmentMethod::Iso,
        SegmentMethod::Coarse,
        SegmentMethod::Pca,
        SegmentMethod::Ppca,
        SegmentMethod::Gmm,
    ];
    let frames: usize = seqs.iter().map(|s| s.features.frames()).sum();
    let joins: usize = seqs.iter().map(|s| s.truth.transitions.len()).sum();
    eprintln!("{} sequences, {joins} joins, {frames} frames", seqs.len());
    let mut rows = Vec::new();
    for m in methods {
        let t = score(&seqs, m, &SegmentParams::default());
        let (p, r, median) = rates(&t);
        rows.push(format!(
            "{:6}  P {p:.3} ({} / {})  R {r:.3} ({} / {})  median error {median} frames",
            m.name(),
            t.correct,
            t.cuts,
            t.correct,
            t.transitions,
        ));
    }
    for row in rows {
        eprintln!("{row}");
    }
}
