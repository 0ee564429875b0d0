//! Key-frame quality on the fixture clips (issue 5 item 6): reconstruction
//! error against compression ratio, the default method (refine, ours) and
//! the book's LCS against uniform sampling.
//!
//! Every BVH fixture whose skeleton maps onto vbhas16 (all but the 4-joint
//! `sinusoidal` chains), plus the first 1,000 frames of CMU 86_01.

use std::path::{Path, PathBuf};
use vbhas_motion::{read_asf_amc, read_bvh, AsfReadOptions, BvhReadOptions, Motion};
use vbhas_motiondb::{
    extract_keyframes, reconstruct, reconstruction_error, uniform_keyframes, Interp,
    KeyframeMethod, KeyframeParams, LcsMode, ReconstructionError, Target,
};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
}

fn bvh_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            bvh_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "bvh") {
            out.push(p);
        }
    }
}

/// The clips: every mappable BVH fixture, and 86_01's first 1,000 frames.
fn clips() -> Vec<(String, Motion)> {
    let mut paths = Vec::new();
    bvh_files(&fixtures(), &mut paths);
    let mut out: Vec<(String, Motion)> = paths
        .iter()
        .filter(|p| !p.to_string_lossy().contains("sinusoidal"))
        .map(|p| {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            (name, read_bvh(p, BvhReadOptions::default()).unwrap())
        })
        .collect();
    let f = fixtures().join("cmu86");
    let m = read_asf_amc(
        &f.join("86.asf"),
        &f.join("86_01.amc"),
        AsfReadOptions::default(),
    )
    .unwrap()
    .slice(0, 1000)
    .unwrap();
    out.push(("86_01[0:1000]".into(), m));
    assert!(out.len() >= 15, "{} clips", out.len());
    out
}

/// Strict LCS, as the book's method is run here.
fn lcs_params() -> KeyframeParams {
    KeyframeParams {
        method: KeyframeMethod::Lcs,
        ..Default::default()
    }
}

/// Key-frames by `params` at `ratio`, and the error of the motion rebuilt
/// from them and from uniform samples of the same count.
fn errors_with(
    m: &Motion,
    ratio: f64,
    params: &KeyframeParams,
) -> (usize, ReconstructionError, ReconstructionError) {
    let kf = extract_keyframes(m, None, Target::Ratio(ratio), params).unwrap();
    let lcs =
        reconstruction_error(m, &reconstruct(m, &kf.keyframes, Interp::Pchip).unwrap()).unwrap();
    let u = uniform_keyframes(m.frames(), kf.keyframes.len());
    let us = reconstruction_error(m, &reconstruct(m, &u, Interp::Pchip).unwrap()).unwrap();
    (kf.keyframes.len(), lcs, us)
}

/// LCS key-frames at `ratio` (see [`errors_with`]).
fn errors(m: &Motion, ratio: f64) -> (usize, ReconstructionError, ReconstructionError) {
    errors_with(m, ratio, &lcs_params())
}

/// Error falls monotonically as the ratio falls (40, 20, 10, 5), in both
/// measures. (The count reached is printed, not asserted: strict LCS does
/// not nest in δ, and on long clips the adaptive search can settle up to
/// ~15 % off the target, e.g. 240 for 275 on 01_01.)
#[test]
fn lcs_error_falls_as_ratio_falls() {
    let mut failed: Vec<String> = Vec::new();
    for (name, m) in clips() {
        let mut prev: Option<ReconstructionError> = None;
        for ratio in [40.0, 20.0, 10.0, 5.0] {
            let (n, e, u) = errors(&m, ratio);
            eprintln!(
                "{name:>20} ratio {ratio:>4}: {n:>4} key-frames (want {:>4}), LCS {:6.2} mm {:5.2}°, uniform {:6.2} mm {:5.2}°",
                ((m.frames() as f64 / ratio).round() as usize).max(2),
                e.position_mm, e.angle_deg, u.position_mm, u.angle_deg
            );
            if let Some(p) = prev {
                if !(e.position_mm < p.position_mm && e.angle_deg < p.angle_deg) {
                    failed.push(format!("{name} ratio {ratio}: {e:?} not below {p:?}"));
                }
            }
            prev = Some(e);
        }
    }
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}

/// Issue 5 item 6's threshold, for the default method: on every clip, at
/// ratio 10, refine rebuilds the motion with a lower mean joint position
/// error and a lower mean joint angle error than uniform sampling with the
/// same number of key-frames and the same reconstruction (PCHIP).
#[test]
fn refine_beats_uniform_at_ratio_10() {
    let mut lost = Vec::new();
    for (name, m) in clips() {
        let (n, e, u) = errors_with(&m, 10.0, &KeyframeParams::default());
        eprintln!(
            "{name:>20} ratio 10: {n:>4} key-frames, refine {:6.2} mm {:5.3}°, uniform {:6.2} mm {:5.3}°",
            e.position_mm, e.angle_deg, u.position_mm, u.angle_deg
        );
        assert_eq!(n, (m.frames() as f64 / 10.0).round() as usize, "{name}");
        if !(e.position_mm < u.position_mm && e.angle_deg < u.angle_deg) {
            lost.push(format!("{name}: refine {e:?}, uniform {u:?}"));
        }
    }
    assert!(lost.is_empty(), "{}", lost.join("\n"));
}

/// The default method's error falls monotonically as the ratio falls (40,
/// 20, 10, 5), in both measures, on every clip.
#[test]
fn refine_error_falls_as_ratio_falls() {
    let mut failed: Vec<String> = Vec::new();
    for (name, m) in clips() {
        let mut prev: Option<ReconstructionError> = None;
        for ratio in [40.0, 20.0, 10.0, 5.0] {
            let (_, e, _) = errors_with(&m, ratio, &KeyframeParams::default());
            if let Some(p) = prev {
                if !(e.position_mm < p.position_mm && e.angle_deg < p.angle_deg) {
                    failed.push(format!("{name} ratio {ratio}: {e:?} not below {p:?}"));
                }
            }
            prev = Some(e);
        }
    }
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}

/// The book's LCS against uniform sampling at ratio 10, printed, not
/// asserted: LCS on the eight bone angles loses to uniform sampling on
/// these clips (docs/keyframes.md), which is why refine is the default.
#[test]
fn lcs_against_uniform_at_ratio_10_printed() {
    let mut lcs_wins = 0;
    let clips = clips();
    for (name, m) in &clips {
        let (n, e, u) = errors(m, 10.0);
        let win = e.position_mm < u.position_mm && e.angle_deg < u.angle_deg;
        lcs_wins += usize::from(win);
        eprintln!(
            "{name:>20} ratio 10: {n:>4} key-frames, LCS {:6.2} mm {:5.3}°, uniform {:6.2} mm {:5.3}°{}",
            e.position_mm,
            e.angle_deg,
            u.position_mm,
            u.angle_deg,
            if win { "" } else { "  (uniform better)" }
        );
    }
    eprintln!(
        "LCS below uniform in both measures on {lcs_wins} of {} clips",
        clips.len()
    );
}

/// Rebuilding from every frame changes nothing; book mode also hits its
/// target count on a real clip, refine hits it exactly, and key-frames keep
/// the file's numbers.
#[test]
fn reconstruction_is_exact_at_keyframes() {
    let (_, m) = clips()
        .into_iter()
        .find(|(n, _)| n == "angry_13_000")
        .unwrap();
    let all: Vec<usize> = (0..m.frames()).collect();
    let e = reconstruction_error(&m, &reconstruct(&m, &all, Interp::Pchip).unwrap()).unwrap();
    assert!(e.position_mm < 1e-9 && e.angle_deg < 1e-6, "{e:?}");
    let params = KeyframeParams {
        method: KeyframeMethod::Lcs,
        mode: LcsMode::Book,
        ..Default::default()
    };
    let kf = extract_keyframes(&m, None, Target::Count(14), &params).unwrap();
    assert!(kf.keyframes.len().abs_diff(14) <= 1);
    let ours = extract_keyframes(&m, None, Target::Count(14), &KeyframeParams::default()).unwrap();
    assert_eq!(ours.keyframes.len(), 14);
    assert_eq!(ours.method, "refine");
    for keys in [&kf.keyframes, &ours.keyframes] {
        for interp in [Interp::Pchip, Interp::Linear] {
            let r = reconstruct(&m, keys, interp).unwrap();
            for &k in keys {
                assert_eq!(r.frame(k), m.frame(k));
            }
        }
    }
}

/// Spec 06 §2.10 K4 and K5 on a real clip: strict LCS keeps every frame of
/// every interval within δ; book mode's key-frame sets nest as δ grows.
#[test]
fn strict_bound_and_book_nesting_on_a_real_clip() {
    let (_, m) = clips()
        .into_iter()
        .find(|(n, _)| n == "neutral_01_000")
        .unwrap();
    let f = vbhas_motiondb::bone_angles(&m, None).unwrap();
    let c = vbhas_motiondb::candidates(&f);
    for delta in [0.05, 0.1, 0.2, 0.4] {
        let k = vbhas_motiondb::lcs(&f, &c, delta, LcsMode::Strict);
        for w in k.windows(2) {
            let chord: f64 = (0..8)
                .map(|j| (f[w[1]][j] - f[w[0]][j]).powi(2))
                .sum::<f64>()
                .sqrt();
            for i in w[0] + 1..w[1] {
                let d = vbhas_motiondb::line_distance(&f[i], &f[w[0]], &f[w[1]]);
                assert!(
                    d <= delta * chord + 1e-12,
                    "frame {i}: {d} > {delta}·{chord}"
                );
            }
        }
    }
    let mut prev: Option<Vec<usize>> = None;
    for i in 1..=100 {
        let k = vbhas_motiondb::lcs(&f, &c, i as f64 * 0.02, LcsMode::Book);
        if let Some(p) = &prev {
            assert!(k.iter().all(|x| p.contains(x)), "δ = {}", i as f64 * 0.02);
        }
        prev = Some(k);
    }
}
