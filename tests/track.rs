//! End-to-end tests of `vbhas track` (issue 7): a short rendered CMU clip
//! tracked from jittered truth labels meets the issue's accuracy targets,
//! corrections re-anchor the tracker, `--report` lists doubtful frames, a
//! subject leaving the image is lost (not guessed) until corrected, and bad
//! input fails clearly with nothing written.
//!
//! The clip is 35 frames of CMU 131_03 at 640×480 (natural look, clutter,
//! noise 2), rendered once through the binary and shared. The issue's
//! targets hold over such a short clip; over the full clips they do not
//! yet (`tools/track_report.sh`, crates/track/README.md).

#[allow(dead_code)]
mod util;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use util::{fixture, render_natural, scratch, vbhas};
use vbhas_eval::{eval_2d, Eval2dParams, Report2d};
use vbhas_motion::{
    pixel_in_image, Correction, Corrections, JointState, Labels, Track2d, VBHAS16_JOINTS,
};

const CLIP: &str = "cmu-misc/131_03.bvh";
const FRAMES: &str = "0:35";
const COUNT: usize = 35;

/// The shared render: (scratch dir kept alive, frames folder).
fn clip() -> &'static (tempfile::TempDir, PathBuf) {
    static CLIP_DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    CLIP_DIR.get_or_init(|| {
        let dir = scratch();
        let (frames, _) = render_natural(dir.path(), &fixture(CLIP), FRAMES);
        (dir, frames)
    })
}

fn truth(frames: &Path) -> Track2d {
    Track2d::from_json(&std::fs::read(frames.join("truth.track2d.json")).unwrap()).unwrap()
}

/// Labels: the truth's first frame moved by 1.5 px in a different direction
/// for every joint (within the issue's "up to 2 px").
fn labels(truth: &Track2d) -> Labels {
    let cam = &truth.cameras[0];
    let px = &cam.frames[0].px;
    let joints = truth
        .joints
        .iter()
        .zip(px)
        .enumerate()
        .map(|(i, (name, p))| {
            let p = p.expect("every joint is in the first frame");
            let a = 2.4 * i as f64;
            (name.clone(), [p[0] + 1.5 * a.cos(), p[1] + 1.5 * a.sin()])
        })
        .collect();
    Labels {
        image_size: cam.image_size.unwrap(),
        frame: 0,
        joints,
        depth_hint: Default::default(),
    }
}

/// The shared clip, a scratch folder, the truth and jittered labels in it.
fn setup() -> (&'static Path, tempfile::TempDir, Track2d, PathBuf) {
    let frames = clip().1.as_path();
    let dir = scratch();
    let truth = truth(frames);
    let l = write(
        &dir.path().join("first.json"),
        labels(&truth).to_json().unwrap(),
    );
    (frames, dir, truth, l)
}

fn write(path: &Path, text: String) -> PathBuf {
    std::fs::write(path, text).unwrap();
    path.to_path_buf()
}

/// `vbhas track FRAMES --labels L -o OUT EXTRA…`, asserted.
fn track(frames: &Path, labels: &Path, out: &Path, extra: &[&str]) -> assert_cmd::assert::Assert {
    vbhas()
        .arg("track")
        .arg(frames)
        .arg("--labels")
        .arg(labels)
        .arg("-o")
        .arg(out)
        .args(extra)
        .assert()
}

/// `result` against `truth` over the joints the truth sees (`vbhas eval
/// --visible-only`).
fn eval_visible(truth: &Track2d, result: &Track2d) -> Report2d {
    let p = Eval2dParams {
        visible_only: true,
        ..Default::default()
    };
    eval_2d(truth, result, &p).unwrap()
}

fn read_track(path: &Path) -> Track2d {
    Track2d::from_json(&std::fs::read(path).unwrap()).unwrap()
}

/// The issue's targets on the short clip: mean ≤ 3 px, PCK@10 ≥ 95 % over
/// visible joints, no identity swaps, no corrections.
#[test]
fn short_clip_meets_the_accuracy_targets() {
    let (frames, dir, truth, l) = setup();
    let out = dir.path().join("t.track2d.json");
    track(frames, &l, &out, &[]).success();
    let result = read_track(&out);
    assert_eq!(result.frame_count(), COUNT);
    let r = eval_visible(&truth, &result);
    let s = &r.summary;
    let mean = s.mean_px.unwrap();
    assert!(mean <= 3.0, "mean {mean:.2} px");
    assert!(s.pck10 >= 0.95, "PCK@10 {:.3}", s.pck10);
    assert_eq!(s.swaps, 0, "identity swaps");
    assert_eq!(r.lost_frames, 0);
    // The true skeleton's bone lengths (`--skeleton`) bound the blocks;
    // on this clip the targets still hold with them.
    let out3 = dir.path().join("t3.json");
    let bvh = fixture(CLIP);
    track(frames, &l, &out3, &["--skeleton", bvh.to_str().unwrap()]).success();
    let bounded = eval_visible(&truth, &read_track(&out3));
    let b = &bounded.summary;
    assert!(
        b.mean_px.unwrap() <= 3.0 && b.pck10 >= 0.95 && b.swaps == 0,
        "--skeleton: mean {:?} px, PCK@10 {:.3}, {} swaps",
        b.mean_px,
        b.pck10,
        b.swaps
    );
    // A track seeded from the truth document itself (its first frame)
    // gives a valid track of the same length.
    let out2 = dir.path().join("t2.json");
    track(frames, &frames.join("truth.track2d.json"), &out2, &[]).success();
    assert_eq!(read_track(&out2).frame_count(), COUNT);
}

/// Over 75 frames of the same clip (the right leg's kick, the wrists
/// crossing the shirt) the blocks keep their lengths (the seed-length
/// search and length prior): before them these labels drifted to a mean
/// of 5.94 px and PCK@10 0.835 (123 swaps). With them and the motion cue,
/// the greedy blocks reach 4.19 px, 0.909, 38 swaps; the chain search of
/// the legs (the default, `chain_k` 4: a knee judged with the shank hung
/// from it) 3.78 px, 0.936, 29; with the arms too (an elbow judged with
/// its forearm) 3.58 px, 0.945, 20 (2026-12-24). The issue's targets do not
/// hold this far yet. Corrections stick: the oracle user of
/// `tools/track_corrections.py` brought the clip to PCK@10 ≥ 99 % with 40
/// corrections (18 rounds) once a correction re-anchored every block it
/// touches; before, 47 (21 rounds); both before the motion cue and the
/// chain search.
#[test]
fn seventy_five_frames_keep_the_limbs() {
    let dir = scratch();
    let (frames, _) = render_natural(dir.path(), &fixture(CLIP), "0:75");
    let truth = truth(&frames);
    let l = write(
        &dir.path().join("first.json"),
        labels(&truth).to_json().unwrap(),
    );
    let out = dir.path().join("t.track2d.json");
    track(&frames, &l, &out, &[]).success();
    let r = eval_visible(&truth, &read_track(&out));
    let s = &r.summary;
    let mean = s.mean_px.unwrap();
    assert!(mean <= 5.0, "mean {mean:.2} px");
    assert!(s.pck10 >= 0.87, "PCK@10 {:.3}", s.pck10);
    assert_eq!(r.lost_frames, 0);
    // The chain search against the greedy blocks: the default chains the
    // legs; with the arms too it cuts the swaps by more.
    let other = |name: &str, json: &str| {
        let p = write(&dir.path().join(format!("{name}.json")), json.into());
        let out = dir.path().join(format!("{name}.track2d.json"));
        track(&frames, &l, &out, &["--params", p.to_str().unwrap()]).success();
        eval_visible(&truth, &read_track(&out)).summary
    };
    let greedy = other("greedy", r#"{"chain_k": 0}"#);
    let all = other("arms", r#"{"chain_arms": true}"#);
    let gmean = greedy.mean_px.unwrap();
    let amean = all.mean_px.unwrap();
    assert!(
        mean < gmean && s.pck10 > greedy.pck10 && s.swaps < greedy.swaps,
        "legs chained: {mean:.2} px, PCK@10 {:.3}, {} swaps; greedy {gmean:.2} px, {:.3}, {}",
        s.pck10,
        s.swaps,
        greedy.pck10,
        greedy.swaps
    );
    assert!(
        amean <= 4.0 && amean < gmean && all.swaps * 3 <= greedy.swaps * 2,
        "arms and legs chained: {amean:.2} px, {} swaps; greedy {gmean:.2} px, {} swaps",
        all.swaps,
        greedy.swaps
    );
    let (fixes, pck10) = oracle_corrections(&frames, &l, &truth, dir.path(), 25);
    assert!(
        pck10 >= 0.99 && fixes <= 44,
        "{fixes} corrections reach PCK@10 {pck10:.3}"
    );
}

/// The oracle user of `tools/track_corrections.py`: each round, on the
/// earliest frame where a visible joint is over 10 px off, every joint over
/// 5 px off is corrected to its true pixel, and the clip is tracked again;
/// until PCK@10 ≥ 0.99 or `rounds` rounds. Returns the corrections used and
/// the last PCK@10.
fn oracle_corrections(
    frames: &Path,
    labels: &Path,
    truth: &Track2d,
    dir: &Path,
    rounds: usize,
) -> (usize, f64) {
    let cam = &truth.cameras[0];
    let size = cam.image_size.unwrap();
    let mut fixes: Vec<Correction> = Vec::new();
    let out = dir.join("oracle.track2d.json");
    let path = dir.join("oracle.fixes.json");
    for round in 0..=rounds {
        let mut extra = Vec::new();
        if !fixes.is_empty() {
            let doc = Corrections {
                corrections: fixes.clone(),
            };
            write(&path, doc.to_json().unwrap());
            extra = vec!["--fix", path.to_str().unwrap()];
        }
        track(frames, labels, &out, &extra).success();
        let result = read_track(&out);
        let pck10 = eval_visible(truth, &result).summary.pck10;
        if pck10 >= 0.99 || round == rounds {
            return (fixes.len(), pck10);
        }
        let at: Vec<usize> = truth
            .joints
            .iter()
            .map(|n| result.joint_index(n).unwrap())
            .collect();
        let off = |k: usize, j: usize| match result.cameras[0].frames[k].px[at[j]] {
            Some(q) => {
                let p = cam.frames[k].px[j].unwrap();
                (p[0] - q[0]).hypot(p[1] - q[1])
            }
            None => f64::INFINITY,
        };
        let seen = |k: usize, j: usize| {
            cam.frames[k].px[j].is_some() && cam.frames[k].state[j] == JointState::Ok
        };
        let Some(k) =
            (0..cam.frames.len()).find(|&k| (0..at.len()).any(|j| seen(k, j) && off(k, j) > 10.0))
        else {
            return (fixes.len(), pck10);
        };
        for j in (0..at.len()).filter(|&j| seen(k, j) && off(k, j) > 5.0) {
            let p = cam.frames[k].px[j].unwrap();
            let name = &truth.joints[j];
            let done = fixes.iter().any(|f| f.frame == k && &f.joint == name);
            if !done && pixel_in_image(p, size) {
                fixes.push(Correction {
                    frame: k,
                    joint: name.clone(),
                    x: p[0],
                    y: p[1],
                });
            }
        }
    }
    unreachable!("the last round returns")
}

/// A correction is imposed exactly (state ok, reliability 1) and the
/// blocks below it hang from it; `--report --json` lists frames most
/// doubtful first; frames before the correction are unchanged.
#[test]
fn corrections_reanchor_and_the_report_ranks_frames() {
    let (frames, dir, truth, l) = setup();
    let plain = dir.path().join("plain.json");
    track(frames, &l, &plain, &[]).success();
    let plain = read_track(&plain);
    // Put the left elbow 6 px off its tracked place on frame 12.
    let e = truth.joint_index("L_Elbow").unwrap();
    let w = truth.joint_index("L_Wrist").unwrap();
    let p = plain.cameras[0].frames[12].px[e].unwrap();
    let fixed = [p[0] + 6.0, p[1]];
    let fixes = Corrections {
        corrections: vec![Correction {
            frame: 12,
            joint: "L_Elbow".into(),
            x: fixed[0],
            y: fixed[1],
        }],
    };
    let f = write(&dir.path().join("fixes.json"), fixes.to_json().unwrap());
    let out = dir.path().join("fixed.json");
    let assert = track(
        frames,
        &l,
        &out,
        &[
            "--fix",
            f.to_str().unwrap(),
            "--report",
            "--json",
            "--threshold",
            "1.01",
        ],
    )
    .success();
    let t = read_track(&out);
    let f12 = &t.cameras[0].frames[12];
    assert_eq!(f12.px[e], Some(fixed));
    assert_eq!(f12.state[e], JointState::Ok);
    assert_eq!(f12.reliability[e], 1.0);
    // The forearm hangs from the corrected elbow: the wrist moved too.
    assert_ne!(f12.px[w], plain.cameras[0].frames[12].px[w]);
    // Frames before the correction are tracked as before: the same
    // joints are ok there, at the same pixels (only the extent of a bad
    // run the correction changes, and so its interpolation, may differ).
    for k in 0..12 {
        let (a, b) = (&t.cameras[0].frames[k], &plain.cameras[0].frames[k]);
        for (j, name) in VBHAS16_JOINTS.iter().enumerate() {
            let ok = (a.state[j] == JointState::Ok, b.state[j] == JointState::Ok);
            assert!(
                ok == (false, false) || (ok == (true, true) && a.px[j] == b.px[j]),
                "frame {k}, {name}: {:?} {:?} after, {:?} {:?} before",
                a.px[j],
                a.state[j],
                b.px[j],
                b.state[j]
            );
        }
    }
    let report: serde_json::Value = serde_json::from_slice(&assert.get_output().stdout).unwrap();
    assert_eq!(report["threshold"], 1.01);
    let listed = report["frames"].as_array().unwrap();
    // Threshold above 1 lists every frame that is not all-perfect.
    assert!(!listed.is_empty());
    let rel: Vec<f64> = listed
        .iter()
        .map(|f| f["reliability"].as_f64().unwrap())
        .collect();
    assert!(rel.windows(2).all(|w| w[0] <= w[1]), "{rel:?}");
    // --json without -o would mix the track and the report: usage error.
    vbhas()
        .arg("track")
        .arg(frames)
        .arg("--labels")
        .arg(&l)
        .args(["--report", "--json"])
        .assert()
        .code(2);
}

/// A subject that leaves the image is marked lost, never tracked onto the
/// background as if seen, and tracking resumes where a correction puts the
/// joints back.
#[test]
fn a_subject_leaving_the_image_is_lost_until_corrected() {
    let (_keep, frames) = clip();
    let dir = scratch();
    let truth = truth(frames);
    let first = image::open(frames.join("00000.png")).unwrap().to_rgb8();
    let (w, h) = first.dimensions();
    // The subject starts 250 px left of its rendered place and slides
    // left 10 px a frame; at frame 9 it is back where it started.
    let shift = |t: usize| if t < 9 { 250 + 10 * t } else { 250 };
    let moved = dir.path().join("moved");
    std::fs::create_dir(&moved).unwrap();
    for t in 0..12 {
        let s = shift(t) as u32;
        let img = image::RgbImage::from_fn(w, h, |x, y| {
            if x + s < w {
                *first.get_pixel(x + s, y)
            } else {
                image::Rgb([128, 128, 128])
            }
        });
        img.save(moved.join(format!("f{t}.png"))).unwrap();
    }
    let shifted = |t: usize, p: [f64; 2]| [p[0] - shift(t) as f64, p[1]];
    let mut l = labels(&truth);
    for p in l.joints.values_mut() {
        *p = shifted(0, *p);
    }
    let l = write(&dir.path().join("first.json"), l.to_json().unwrap());
    let truth0 = &truth.cameras[0].frames[0].px;
    let fixes = Corrections {
        corrections: VBHAS16_JOINTS
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let j = truth.joint_index(name).unwrap();
                let p = shifted(10, truth0[j].unwrap());
                let _ = i;
                Correction {
                    frame: 10,
                    joint: name.to_string(),
                    x: p[0],
                    y: p[1],
                }
            })
            .collect(),
    };
    let f = write(&dir.path().join("fixes.json"), fixes.to_json().unwrap());
    let out = dir.path().join("t.json");
    track(&moved, &l, &out, &["--fix", f.to_str().unwrap()]).success();
    let t = read_track(&out);
    let frames = &t.cameras[0].frames;
    // By frame 8 the head (x ≈ 70 − 80) is off the image: all lost, and
    // so is frame 9, where the subject reappears uncorrected.
    for k in [8, 9] {
        assert!(
            frames[k].state.iter().all(|s| *s == JointState::Lost),
            "frame {k}: {:?}",
            frames[k].state
        );
    }
    // Nothing is ever "ok" off the image.
    for (k, f) in frames.iter().enumerate() {
        for (j, p) in f.px.iter().enumerate() {
            if let Some(p) = p {
                if f.state[j] == JointState::Ok {
                    assert!(p[0] > -20.0, "frame {k} joint {j} at {p:?}");
                }
            }
        }
    }
    // Corrected on frame 10, tracked again on 11 (the subject stands still).
    let head = truth.joint_index("Head").unwrap();
    let p = frames[11].px[head].expect("head tracked again");
    let want = shifted(11, truth0[head].unwrap());
    assert!(
        (p[0] - want[0]).hypot(p[1] - want[1]) < 3.0,
        "head {p:?}, truth {want:?}"
    );
    assert_eq!(frames[11].state[head], JointState::Ok);
}

/// Bad input: exit 1, a message naming the problem, and no output file.
#[test]
fn bad_input_fails_clearly_and_writes_nothing() {
    let dir = scratch();
    let d = dir.path();
    let frames = d.join("frames");
    std::fs::create_dir(&frames).unwrap();
    for k in 0..3 {
        image::RgbImage::from_pixel(64, 48, image::Rgb([90, 60, 30]))
            .save(frames.join(format!("{k}.png")))
            .unwrap();
    }
    let mut good = Labels {
        image_size: [64, 48],
        frame: 0,
        joints: VBHAS16_JOINTS
            .iter()
            .enumerate()
            .map(|(i, n)| (n.to_string(), [10.0 + 2.0 * i as f64, 5.0 + 2.0 * i as f64]))
            .collect(),
        depth_hint: Default::default(),
    };
    let out = d.join("out.json");
    let run = |labels: &Path, folder: &Path, extra: &[&str]| {
        let a = track(folder, labels, &out, extra).code(1);
        assert!(!out.exists(), "output written");
        String::from_utf8_lossy(&a.get_output().stderr).to_string()
    };
    let ok_labels = write(&d.join("good.json"), good.to_json().unwrap());

    // Labels off the image, named (the document refuses them).
    let text = good.to_json().unwrap().replacen(
        "[\n      10.0,\n      5.0\n    ]",
        "[\n      70.0,\n      5.0\n    ]",
        1,
    );
    let off = write(&d.join("off.json"), text);
    let e = run(&off, &frames, &[]);
    assert!(
        e.contains("off.json") && e.contains("outside the 64x48 image"),
        "{e}"
    );

    // Missing joints, named.
    good.joints.remove("L_Wrist");
    good.joints.remove("R_Knee");
    let missing = write(&d.join("missing.json"), good.to_json().unwrap());
    let e = run(&missing, &frames, &[]);
    assert!(
        e.contains("L_Wrist") && e.contains("R_Knee") && e.contains("lack"),
        "{e}"
    );

    // Labels for another image size.
    let mut other = Labels::from_json(&std::fs::read(&ok_labels).unwrap()).unwrap();
    other.image_size = [640, 480];
    let other = write(&d.join("other.json"), other.to_json().unwrap());
    let e = run(&other, &frames, &[]);
    assert!(e.contains("640x480") && e.contains("64x48"), "{e}");

    // A document of another kind.
    let wrong = write(
        &d.join("wrong.json"),
        "{\"vbhas\": \"points3d\", \"version\": 1}".into(),
    );
    let e = run(&wrong, &frames, &[]);
    assert!(e.contains("expected labels v1, found points3d"), "{e}");

    // A --skeleton that is no motion file, named.
    let e = run(
        &ok_labels,
        &frames,
        &["--skeleton", wrong.to_str().unwrap()],
    );
    assert!(e.contains("wrong.json: --skeleton"), "{e}");

    // An empty folder.
    let empty = d.join("empty");
    std::fs::create_dir(&empty).unwrap();
    let e = run(&ok_labels, &empty, &[]);
    assert!(e.contains("empty") && e.contains("no frames"), "{e}");

    // Mixed sizes, named.
    let mixed = d.join("mixed");
    std::fs::create_dir(&mixed).unwrap();
    for (k, w) in [(0, 64), (1, 64), (2, 50)] {
        image::RgbImage::from_pixel(w, 48, image::Rgb([90, 60, 30]))
            .save(mixed.join(format!("{k}.png")))
            .unwrap();
    }
    let e = run(&ok_labels, &mixed, &[]);
    assert!(
        e.contains("2.png") && e.contains("50x48") && e.contains("one size"),
        "{e}"
    );

    // An unreadable frame, named.
    let broken = d.join("broken");
    std::fs::create_dir(&broken).unwrap();
    for k in 0..2 {
        std::fs::copy(frames.join("0.png"), broken.join(format!("{k}.png"))).unwrap();
    }
    std::fs::write(broken.join("2.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
    let e = run(&ok_labels, &broken, &[]);
    assert!(e.contains("2.png"), "{e}");

    // A correction of an unknown joint, or past the end.
    let bad_fix = Corrections {
        corrections: vec![Correction {
            frame: 7,
            joint: "L_Wrist".into(),
            x: 1.0,
            y: 1.0,
        }],
    };
    let f = write(&d.join("fix.json"), bad_fix.to_json().unwrap());
    let e = run(&ok_labels, &frames, &["--fix", f.to_str().unwrap()]);
    assert!(
        e.contains("fix.json") && e.contains("frame 7") && e.contains("outside the folder's"),
        "{e}"
    );
}
