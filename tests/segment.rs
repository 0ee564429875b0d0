//! End-to-end tests of `vbhas segment` and `vbhas cut` (issue 5 items 2, 3
//! and 8) on the CMU subject 86 fixtures, and of the evaluation around them:
//! `vbhas synth concat` (clips joined with known transitions) and `vbhas
//! eval` of a segments document against a segtruth.

#[allow(dead_code)] // Helpers other end-to-end tests use.
mod util;

use predicates::prelude::*;
use serde_json::Value;
use std::path::Path;
use util::{eval_json, fixture, scratch, vbhas};
use vbhas_motion::{read_bvh, BvhReadOptions};
use vbhas_motiondb::{SegTruth, Segmentation, Transition};

fn segment_86_09(dir: &std::path::Path) -> std::path::PathBuf {
    segment_86_09_with(dir, &[], "segments.json")
}

/// `vbhas segment 86_09 EXTRA… -o DIR/NAME`, which must succeed.
fn segment_86_09_with(dir: &std::path::Path, extra: &[&str], name: &str) -> std::path::PathBuf {
    let out = dir.join(name);
    vbhas()
        .arg("segment")
        .arg(fixture("cmu86/86_09.amc"))
        .arg("--asf")
        .arg(fixture("cmu86/86.asf"))
        .args(extra)
        .arg("-o")
        .arg(&out)
        .assert()
        .success();
    out
}

#[test]
fn segment_then_cut_tiles_the_motion() {
    let dir = scratch();
    let seg = segment_86_09(dir.path());
    let s = Segmentation::from_json(&std::fs::read(&seg).unwrap()).unwrap();
    assert_eq!(s.frames, 4794);
    assert!((s.fps - 120.0).abs() < 1e-9);
    assert!(!s.cuts.is_empty());
    let clips = dir.path().join("clips");
    vbhas()
        .arg("cut")
        .arg(fixture("cmu86/86_09.amc"))
        .arg("--asf")
        .arg(fixture("cmu86/86.asf"))
        .arg(&seg)
        .arg("--out")
        .arg(&clips)
        .assert()
        .success();
    let mut names: Vec<String> = std::fs::read_dir(&clips)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names.len(), s.segments.len());
    let mut total = 0;
    for (i, (name, r)) in names.iter().zip(&s.segments).enumerate() {
        assert_eq!(name, &format!("seg{i:02}_{:05}-{:05}.bvh", r.start, r.end));
        let m = read_bvh(&clips.join(name), BvhReadOptions::default()).unwrap();
        assert_eq!(m.frames(), r.end - r.start);
        total += m.frames();
    }
    assert_eq!(total, 4794);
}

#[test]
fn no_isomap_clusters_raw_poses_and_says_so() {
    // Spec 06 §1.9's ablation: the same coarse cuts, refined by k-means on
    // the raw P45 rows; the document echoes the switch.
    let dir = scratch();
    let out = segment_86_09_with(dir.path(), &["--no-isomap"], "raw.json");
    let raw = Segmentation::from_json(&std::fs::read(&out).unwrap()).unwrap();
    let iso = Segmentation::from_json(&std::fs::read(segment_86_09(dir.path())).unwrap()).unwrap();
    assert!(!raw.params.isomap && iso.params.isomap);
    assert_eq!(raw.coarse_cuts, iso.coarse_cuts);
    assert_ne!(raw.cut_frames(), iso.cut_frames());
}

#[test]
fn cut_refuses_segments_of_another_motion() {
    let dir = scratch();
    let seg = segment_86_09(dir.path());
    vbhas()
        .arg("cut")
        .arg(fixture("cmu86/86_01.amc"))
        .arg("--asf")
        .arg(fixture("cmu86/86.asf"))
        .arg(&seg)
        .arg("--out")
        .arg(dir.path().join("clips"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("do not fit"));
    assert!(!dir.path().join("clips").exists());
}

#[test]
fn segment_refuses_a_motion_shorter_than_a_window() {
    // 100 frames at 120 fps; the coarse scan needs 2 s.
    let dir = scratch();
    let m = read_bvh(&fixture("cmu-misc/131_01.bvh"), BvhReadOptions::default()).unwrap();
    let input = dir.path().join("short.bvh");
    std::fs::write(&input, vbhas_motion::bvh_bytes(&m.slice(0, 100).unwrap())).unwrap();
    vbhas()
        .arg("segment")
        .arg(&input)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("shorter than"));
}

#[test]
fn segment_names_the_joints_an_unmappable_skeleton_lacks() {
    vbhas()
        .arg("segment")
        .arg(fixture("cmu-misc/sinusoidal.bvh"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("cannot map skeleton onto vbhas16"))
        .stderr(predicate::str::contains("L_Knee"));
}

#[test]
fn segment_of_a_constant_motion_is_one_segment() {
    let dir = scratch();
    let m = read_bvh(&fixture("cmu-misc/131_01.bvh"), BvhReadOptions::default()).unwrap();
    let n = m.skeleton.channel_count();
    let first = m.frame(0).to_vec();
    let mut still = m.clone();
    for k in 0..still.frames() {
        still.values[k * n..(k + 1) * n].copy_from_slice(&first);
    }
    let input = dir.path().join("still.bvh");
    std::fs::write(&input, vbhas_motion::bvh_bytes(&still)).unwrap();
    let out = vbhas().arg("segment").arg(&input).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = Segmentation::from_json(&out.stdout).unwrap();
    assert!(s.cuts.is_empty());
    assert_eq!(s.segments.len(), 1);
}

#[test]
fn segment_refuses_nan_values() {
    let dir = scratch();
    let text = std::fs::read_to_string(fixture("cmu-misc/131_01.bvh")).unwrap();
    let (head, frames) = text.split_at(text.find("Frame Time").unwrap());
    let mut lines: Vec<String> = frames.lines().map(str::to_string).collect();
    // The third frame's fourth value becomes NaN.
    let mut values: Vec<String> = lines[3].split_whitespace().map(str::to_string).collect();
    values[3] = "nan".into();
    lines[3] = values.join(" ");
    let input = dir.path().join("nan.bvh");
    std::fs::write(&input, format!("{head}{}\n", lines.join("\n"))).unwrap();
    vbhas()
        .arg("segment")
        .arg(&input)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("nan.bvh"))
        .stderr(predicate::str::contains("expected a finite number"));
}

/// `vbhas synth concat --asf 86.asf --clip …` of CMU 86 pieces into `dir`,
/// which must succeed: (the joined BVH, its segtruth).
fn concat_86(dir: &Path, clips: &[&str]) -> (std::path::PathBuf, std::path::PathBuf) {
    let (seq, truth) = (dir.join("seq.bvh"), dir.join("seq.segtruth.json"));
    let mut cmd = vbhas();
    cmd.args(["synth", "concat", "--asf"])
        .arg(fixture("cmu86/86.asf"));
    for c in clips {
        let (label, rest) = c.split_once('=').unwrap();
        let (file, range) = rest.split_once(':').unwrap();
        let path = fixture(&format!("cmu86/{file}"));
        cmd.arg("--clip")
            .arg(format!("{label}={}:{range}", path.display()));
    }
    cmd.arg("-o")
        .arg(&seq)
        .arg("--truth")
        .arg(&truth)
        .assert()
        .success();
    (seq, truth)
}

#[test]
fn synth_concat_segment_eval_scores_an_easy_sequence_perfectly() {
    // Three single-behaviour pieces of subject 86 (the synthetic
    // benchmark's walk, punch and clap pieces): 360 + 415 + 600 frames,
    // joined by 60-frame (0.5 s) cross-fades.
    let dir = scratch();
    let (seq, truth) = concat_86(
        dir.path(),
        &[
            "walk=86_01.amc:140:500",
            "punch=86_01.amc:2035:2450",
            "clap=86_09.amc:2200:2800",
        ],
    );
    let m = read_bvh(&seq, BvhReadOptions::default()).unwrap();
    assert_eq!(m.frames(), 360 + 415 + 600 - 2 * 60);
    assert_eq!(m.skeleton.unit, vbhas_motion::Unit::Cm);
    let t = SegTruth::from_json(&std::fs::read(&truth).unwrap()).unwrap();
    let labelled = |a, b, from: &str, to: &str| Transition {
        from: Some(from.into()),
        to: Some(to.into()),
        ..Transition::new(a, b)
    };
    // Each fade ends where the previous clips' frames, less the fades
    // before, end: 360, then 360 + 415 − 60.
    assert_eq!(
        t,
        SegTruth {
            fps: 120.0,
            frames: 1255,
            transitions: vec![
                labelled(300, 360, "walk", "punch"),
                labelled(655, 715, "punch", "clap")
            ],
        }
    );
    let segments = dir.path().join("seq.segments.json");
    vbhas()
        .arg("segment")
        .arg(&seq)
        .arg("-o")
        .arg(&segments)
        .assert()
        .success();
    let r = eval_json(&[&truth], &segments, &[]);
    assert_eq!(r["eval"], "segments");
    assert_eq!(r["tol_frames"], 30, "the default ±0.25 s at 120 fps");
    assert_eq!(
        (r["cuts"].as_u64(), r["correct"].as_u64()),
        (Some(2), Some(2))
    );
    assert_eq!(
        (r["precision"].as_f64(), r["recall"].as_f64()),
        (Some(1.0), Some(1.0))
    );
    for (tr, centre) in r["per_transition"]
        .as_array()
        .unwrap()
        .iter()
        .zip([330, 685])
    {
        assert_eq!(tr["centre"], centre);
        let e = tr["error_frames"].as_i64().unwrap();
        assert!(e.abs() <= 30, "{tr}");
        assert_eq!(tr["cut"].as_i64(), Some(centre + e));
    }
    // The table says the same.
    let out = vbhas()
        .arg("eval")
        .arg("--truth")
        .arg(&truth)
        .arg(&segments)
        .output()
        .unwrap();
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(table.contains("walk → punch"), "{table}");
    assert!(table.contains("false cuts: none"), "{table}");
    assert!(
        table.contains("precision 1.000, recall 1.000, F 1.000"),
        "{table}"
    );
    // A tolerance in frames: 0f keeps only the fades themselves.
    let strict = eval_json(&[&truth], &segments, &["--tol", "0f"]);
    assert_eq!(strict["tol_frames"], 0);
    assert_eq!(
        strict["per_transition"][0]["window"],
        serde_json::json!([300, 360])
    );
}

#[test]
fn eval_of_cmu86_against_its_segtruth_gives_the_test_counts() {
    // The README's figure for 86_09: iso cuts 3 of the 4 hand cuts within
    // mocap.txt's windows (--tol 0: the windows are the tolerance), with
    // two false cuts (crates/motiondb/tests/cmu86.rs prints the same).
    let dir = scratch();
    let seg = segment_86_09(dir.path());
    let r = eval_json(
        &[&fixture("cmu86/86_09.segtruth.json")],
        &seg,
        &["--tol", "0"],
    );
    assert_eq!(r["method"], "iso");
    assert_eq!(
        (
            r["cuts"].as_u64(),
            r["correct"].as_u64(),
            r["transitions"].as_u64()
        ),
        (Some(5), Some(3), Some(4))
    );
    assert_eq!(r["false_cuts"], serde_json::json!([1318, 3598]));
    let errors: Vec<Value> = r["per_transition"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["error_frames"].clone())
        .collect();
    assert_eq!(
        errors,
        vec![
            Value::from(-2),
            Value::from(-42),
            Value::from(16),
            Value::Null
        ]
    );
    // Against the other trial's truth: refused, naming both files.
    vbhas()
        .arg("eval")
        .arg("--truth")
        .arg(fixture("cmu86/86_01.segtruth.json"))
        .arg(&seg)
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "segments.json: segments of 4794 frames",
        ))
        .stderr(predicate::str::contains("86_01.segtruth.json (4579 frames"));
}

#[test]
fn eval_refuses_a_bad_segtruth_naming_the_file_and_transition() {
    let dir = scratch();
    let seg = segment_86_09(dir.path());
    let bad = dir.path().join("bad.segtruth.json");
    std::fs::write(
        &bad,
        r#"{"vbhas": "segtruth", "version": 1, "fps": 120, "frames": 4794,
            "transitions": [{"start": 900, "end": 1000}, {"start": 950, "end": 1100}]}"#,
    )
    .unwrap();
    vbhas()
        .arg("eval")
        .arg("--truth")
        .arg(&bad)
        .arg(&seg)
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "bad.segtruth.json: segtruth: transition 1 [950, 1100)",
        ))
        .stderr(predicate::str::contains(
            "starts before the previous transition ends",
        ));
}

/// Runs `vbhas synth concat ARGS -o DIR/seq.bvh --truth DIR/seq.json`,
/// which must fail with exit 1 and a message holding every one of `want`,
/// leaving no output (and the file already at seq.bvh as it was).
fn concat_fails(args: &[String], want: &[&str]) {
    let dir = scratch();
    let (seq, truth) = (dir.path().join("seq.bvh"), dir.path().join("seq.json"));
    std::fs::write(&seq, "keep").unwrap();
    let mut a = vbhas()
        .args(["synth", "concat"])
        .args(args)
        .arg("-o")
        .arg(&seq)
        .arg("--truth")
        .arg(&truth)
        .assert()
        .code(1);
    for w in want {
        a = a.stderr(predicate::str::contains(*w));
    }
    assert_eq!(std::fs::read_to_string(&seq).unwrap(), "keep");
    assert!(!truth.exists());
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "temporary files left: {left:?}");
}

#[test]
fn synth_concat_refuses_bad_clips_and_writes_nothing() {
    let bvh = |name: &str| fixture(&format!("cmu-misc/{name}")).display().to_string();
    let clip = |s: String| ["--clip".to_string(), s];
    // A range past the clip's end (131_01 has 994 frames).
    concat_fails(
        &[
            clip(format!("{}:0:2000", bvh("131_01.bvh"))),
            clip(bvh("131_02.bvh")),
        ]
        .concat(),
        &[
            "131_01.bvh",
            "frame range 0:2000 is empty or past the end of 994 frames",
        ],
    );
    // An empty range.
    concat_fails(
        &[
            clip(format!("{}:500:400", bvh("131_01.bvh"))),
            clip(bvh("131_02.bvh")),
        ]
        .concat(),
        &["131_01.bvh", "frame range 500:400"],
    );
    // A clip not longer than the 0.5 s (60-frame) cross-fade.
    concat_fails(
        &[
            clip(bvh("131_01.bvh")),
            clip(format!("{}:100:160", bvh("131_02.bvh"))),
        ]
        .concat(),
        &[
            "clip 1 (",
            "131_02.bvh:100:160): 60 frames, not longer than the 60-frame cross-fade",
        ],
    );
    // Another frame rate (and skeleton): names both files.
    concat_fails(
        &[clip(bvh("131_01.bvh")), clip(bvh("sinusoidal.bvh"))].concat(),
        &[
            "sinusoidal.bvh): frame rate 60.0000 fps differs",
            "(clip 0: ",
            "131_01.bvh)",
        ],
    );
    // Another skeleton at the same rate (CMU subject 1 in the
    // MotionBuilder-style conversion).
    concat_fails(
        &[clip(bvh("131_01.bvh")), clip(bvh("01_01.bvh"))].concat(),
        &["clip 1 (", "01_01.bvh): skeleton differs from clip 0's"],
    );
    // A file that is not there.
    concat_fails(
        &[clip(bvh("131_01.bvh")), clip(bvh("nothere.bvh"))].concat(),
        &["nothere.bvh"],
    );
    // No clip at all is bad usage.
    vbhas()
        .args(["synth", "concat", "-o", "x.bvh"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--clip"));
}
