//! Segmentation of synthetic concatenations of different real clips
//! (issue 5 item 4, spec 06 §1.9): CMU BVH clips, each retargeted to
//! vbhas16 and turned into P45 features, joined at known frames. P45 drops
//! the root, so joining features is joining the retargeted motions.

use std::path::Path;
use vbhas_motion::{read_bvh, BvhReadOptions};
use vbhas_motiondb::{p45, segment, Features, Method, SegmentParams};

fn clip(name: &str, start: usize, end: usize) -> Features {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/cmu-misc")
        .join(name);
    let m = read_bvh(&path, BvhReadOptions::default()).unwrap();
    p45(&m.slice(start, end).unwrap(), None).unwrap()
}

#[test]
#[ignore = "issue 5 item 4 not met yet; run with --ignored --nocapture for the numbers"]
fn concatenations_are_cut_at_their_joins() {
    let pieces = [
        ("131_01.bvh", 0, 720),
        ("131_02.bvh", 100, 820),
        ("01_01.bvh", 0, 720),
        ("131_03.bvh", 200, 920),
        ("01_01.bvh", 1400, 2120),
    ];
    let orders: [&[usize]; 3] = [&[0, 1, 2, 3, 4], &[2, 0, 3, 1], &[4, 3, 0, 2, 1]];
    let tol = 30; // ±0.25 s at 120 fps (spec 06 §1.9).
    let (mut tp, mut detected, mut truth) = (0, 0, 0);
    for order in orders {
        let mut data = Vec::new();
        let mut joins = Vec::new();
        for (i, &p) in order.iter().enumerate() {
            let (name, a, b) = pieces[p];
            if i > 0 {
                joins.push(data.len() / 45);
            }
            data.extend(clip(name, a, b).data);
        }
        let f = Features::new(120.0, 45, data).unwrap();
        let s = segment(&f, Method::Iso, &SegmentParams::default()).unwrap();
        let cuts = s.cut_frames();
        let mut used = vec![false; cuts.len()];
        let mut errors = Vec::new();
        for &j in &joins {
            let best = (0..cuts.len())
                .filter(|&c| !used[c] && cuts[c].abs_diff(j) <= tol)
                .min_by_key(|&c| cuts[c].abs_diff(j));
            if let Some(c) = best {
                used[c] = true;
                errors.push(cuts[c] as i64 - j as i64);
            }
        }
        eprintln!("joins {joins:?} cuts {cuts:?} errors {errors:?}");
        tp += errors.len();
        detected += cuts.len();
        truth += joins.len();
    }
    let (p, r) = (tp as f64 / detected.max(1) as f64, tp as f64 / truth as f64);
    eprintln!("synthetic iso: precision {p:.3} recall {r:.3}");
    assert!(p >= 0.95 && r >= 0.95, "precision {p}, recall {r}");
}
