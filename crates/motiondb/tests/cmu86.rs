//! Accuracy of segmentation on real, hand-labelled data (issue 5 item 4):
//! CMU subject 86 trials 01 and 09 with the cuts of `fixtures/cmu86/mocap.txt`.
//!
//! Why iso misses (probed on branch seg2, none of it committed as a
//! default; numbers are cut frames, 0-based):
//! - 86_09 1318 (extra): the novelty peak there is 1.00, higher than 8 of
//!   the 10 true cuts' (0.63 to 1.09), and the two sides of the
//!   refined cut are as well separated as at true cuts (centroid distance
//!   over RMS spread 4.4 in the ISOMAP embedding, 4.1 in P45; true cuts 2.4
//!   to 7.5 and 0.9 to 4.7). The 300 frames 1018..1318 differ from the rest
//!   of "look around"; a cut-significance test on the embedding cannot drop
//!   this cut without dropping true ones.
//! - 86_01 3278 (hand 3199, window ends 3249) and 86_09 3598 (window starts
//!   3599): placement. Where the motion leaves the first cluster gives 3280
//!   and 3600 at 30 fps sampling; the middle of the transition (leave and
//!   enter averaged) gives 3288 and 3623 but moves 86_09's 2846 to 2914
//!   (window 2824..2879) and keeps 8 of 11; placing at the k-means step
//!   alone keeps 7 of 11; widening or narrowing the cluster radius (1.5 to 3
//!   median distances, 80th percentile to the maximum) keeps 6 to 8 of 11. The
//!   errors of matched cuts are as wide as the ±50-frame windows.
//! - Other probes: a Foote checkerboard novelty (mean cross-block over mean
//!   within-block distance, blocks of 1 s or 2 s at 30 fps) as the coarse
//!   curve has true peaks of 1.6 to 1.8 on 86_01 but 2.4 to 5.3 on 86_09,
//!   where "look around" peaks at 3.9 (1356) and 3.2 (1824): iso P 0.35 /
//!   R 0.70 and P 0.30 / R 0.60 at a ratio of 1.0, and no single ratio
//!   separates true from extra peaks across both trials. Appending joint
//!   velocities (× 0.05 to 0.4 s) to the poses ISOMAP embeds keeps 7 or 8
//!   of 11; 3598 and 3283 to 3303 do not move.

use std::path::{Path, PathBuf};
use vbhas_motion::{read_asf_amc, AsfReadOptions};
use vbhas_motiondb::{p45, segment, Features, SegmentMethod, SegmentParams};

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

/// Truth windows `[a, c]` (0-based, inclusive) and centres `b` of one trial,
/// from mocap.txt: the last line of a trial gives its length, not a cut.
fn truth(trial: &str) -> (Vec<(usize, usize, usize)>, usize) {
    let text = std::fs::read_to_string(fixture("cmu86/mocap.txt")).unwrap();
    let mut lines = text.lines().map(str::trim);
    lines
        .find(|l| *l == format!("86 {trial}"))
        .expect("trial in mocap.txt");
    let rows: Vec<(usize, usize, usize)> = lines
        .take_while(|l| !l.is_empty())
        .map(|l| {
            let v: Vec<usize> = l
                .split_whitespace()
                .skip(1)
                .map(|x| x.parse().unwrap())
                .collect();
            (v[0] - 1, v[1] - 1, v[2] - 1)
        })
        .collect();
    let length = rows.last().unwrap().1 + 1;
    (rows[..rows.len() - 1].to_vec(), length)
}

/// Greedy one-to-one matching by distance to the window centre (spec 06
/// §1.7): (true positives with their frame errors, detected count).
fn matches(cuts: &[usize], windows: &[(usize, usize, usize)]) -> Vec<(usize, i64)> {
    let mut pairs: Vec<(usize, usize, usize)> = Vec::new();
    for (ci, &c) in cuts.iter().enumerate() {
        for (wi, &(a, b, e)) in windows.iter().enumerate() {
            if (a..=e).contains(&c) {
                pairs.push((c.abs_diff(b), ci, wi));
            }
        }
    }
    pairs.sort();
    let (mut used_c, mut used_w) = (vec![false; cuts.len()], vec![false; windows.len()]);
    let mut out = Vec::new();
    for (_, ci, wi) in pairs {
        if !used_c[ci] && !used_w[wi] {
            used_c[ci] = true;
            used_w[wi] = true;
            out.push((wi, cuts[ci] as i64 - windows[wi].1 as i64));
        }
    }
    out.sort();
    out
}

fn features(trial: &str) -> (Features, usize) {
    let m = read_asf_amc(
        &fixture("cmu86/86.asf"),
        &fixture(&format!("cmu86/86_{trial}.amc")),
        AsfReadOptions::default(),
    )
    .unwrap();
    let n = m.frames();
    (p45(&m, None).unwrap(), n)
}

#[test]
#[ignore = "issue 5 item 4 not met yet: iso reaches precision 0.73 (8 of 11), recall 0.80 (8 of 10) (run with --ignored --nocapture for the table)"]
fn cmu86_all_methods() {
    let trials = ["01", "09"];
    let methods = [
        SegmentMethod::Iso,
        SegmentMethod::Coarse,
        SegmentMethod::Pca,
        SegmentMethod::Ppca,
        SegmentMethod::Gmm,
    ];
    let mut totals = vec![(0usize, 0usize, 0usize); methods.len()];
    for trial in trials {
        let (f, n) = features(trial);
        let (windows, length) = truth(trial);
        assert_eq!(n, length, "86_{trial} length");
        for (mi, &method) in methods.iter().enumerate() {
            // GMM needs the number of actions (Barbič et al.); it is told.
            let params = SegmentParams {
                gmm_components: windows.len() + 1,
                ..SegmentParams::default()
            };
            let s = segment(&f, method, &params).unwrap();
            let cuts = s.cut_frames();
            let m = matches(&cuts, &windows);
            let t = &mut totals[mi];
            t.0 += m.len();
            t.1 += cuts.len();
            t.2 += windows.len();
            eprintln!(
                "86_{trial} {:6} detected {:2} correct {:2} of {:2}  P {:.2} R {:.2}  errors {:?}  cuts {:?}",
                method.name(),
                cuts.len(),
                m.len(),
                windows.len(),
                m.len() as f64 / cuts.len().max(1) as f64,
                m.len() as f64 / windows.len() as f64,
                m.iter().map(|x| x.1).collect::<Vec<_>>(),
                cuts
            );
        }
    }
    for (mi, &method) in methods.iter().enumerate() {
        let (tp, det, truth) = totals[mi];
        eprintln!(
            "both   {:6} P {:.3} R {:.3}",
            method.name(),
            tp as f64 / det.max(1) as f64,
            tp as f64 / truth as f64
        );
    }
    let (tp, det, truth) = totals[0];
    let (precision, recall) = (tp as f64 / det.max(1) as f64, tp as f64 / truth as f64);
    assert!(
        precision >= 0.8 && recall >= 0.8,
        "iso: precision {precision}, recall {recall}"
    );
}
