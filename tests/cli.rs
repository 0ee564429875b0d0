//! End-to-end tests of the `vbhas` binary on the fixtures (DESIGN §3, §6):
//! what `info`, `convert` and `fk` print and write, and how they fail.

mod util;

use predicates::prelude::*;
use serde::Deserialize;
use std::path::Path;
use util::{fixture, motion, parse_csv, scratch, stdout_of, vbhas};
use vbhas_motion::{bvh_bytes, parse_bvh, BvhReadOptions, Points3d, Unit};

const WALK: &str = "fk-oracle/walk01.bvh";
const CMU: &str = "cmu-misc/01_01.bvh";

/// `info --json`, pinned: an unknown or missing field fails the test.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Info {
    joints: usize,
    end_sites: usize,
    channels: usize,
    frames: usize,
    fps: f64,
    frame_time: f64,
    duration_s: f64,
    height_m: f64,
    unit: String,
    unit_inferred: bool,
}

fn info_json(args: &[&str]) -> Info {
    let out = vbhas()
        .arg("info")
        .arg("--json")
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("info --json prints one Info object")
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

// ---- info ----------------------------------------------------------------

#[test]
fn info_json_of_cmu_01_01() {
    let i = info_json(&[path_str(&fixture(CMU))]);
    assert_eq!(i.frames, 2752);
    assert!((i.fps - 120.0).abs() < 0.01, "fps {}", i.fps);
    assert_eq!(i.joints, 31);
    assert_eq!(i.end_sites, 7);
    assert_eq!(i.channels, 96);
    assert_eq!(i.unit, "cmu");
    assert!(i.unit_inferred);
    assert!((i.duration_s - 2752.0 * i.frame_time).abs() < 1e-9);
}

#[test]
fn info_json_of_walk01() {
    let i = info_json(&[path_str(&fixture(WALK))]);
    assert_eq!(i.frames, 101);
    assert_eq!(i.unit, "cm");
    assert!(i.unit_inferred);
    assert!((1.6..1.9).contains(&i.height_m), "height {} m", i.height_m);
}

#[test]
fn info_unit_flag_overrides_inference() {
    let inferred = info_json(&[path_str(&fixture(WALK))]);
    let given = info_json(&["--unit", "mm", path_str(&fixture(WALK))]);
    assert_eq!(given.unit, "mm");
    assert!(!given.unit_inferred);
    assert!((given.height_m * 10.0 - inferred.height_m).abs() < 1e-9);
}

#[test]
fn info_text_lists_joint_names_only_with_verbose() {
    let walk = fixture(WALK);
    vbhas()
        .args(["info", path_str(&walk)])
        .assert()
        .success()
        .stdout(predicate::str::contains("frames:    101"))
        .stdout(predicate::str::contains("unit:      cm (inferred"))
        .stdout(predicate::str::contains("RightUpLeg").not());
    vbhas()
        .args(["-v", "info", path_str(&walk)])
        .assert()
        .success()
        .stdout(predicate::str::contains("  RightUpLeg (3 channels)"));
}

// ---- convert ---------------------------------------------------------------

#[test]
fn convert_bvh_to_bvh_is_lossless() {
    let dir = scratch();
    for rel in [WALK, CMU, "cmu-misc/131_01.bvh"] {
        let out = dir.path().join("out.bvh");
        vbhas()
            .args(["convert", path_str(&fixture(rel)), "-o", path_str(&out)])
            .assert()
            .success()
            .stdout("");
        let written = std::fs::read(&out).unwrap();
        let input = motion(rel);
        assert!(
            written == bvh_bytes(&input),
            "{rel}: not the library's bytes"
        );
        let back = parse_bvh(&written, BvhReadOptions::default()).unwrap();
        assert_eq!(back.skeleton.joints, input.skeleton.joints, "{rel}");
        assert_eq!(
            back.frame_time.to_bits(),
            input.frame_time.to_bits(),
            "{rel}"
        );
        assert_eq!(back.values.len(), input.values.len(), "{rel}");
        let same = back
            .values
            .iter()
            .zip(&input.values)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "{rel}: values changed");
    }
}

#[test]
fn convert_reads_stdin_and_writes_stdout() {
    let walk = fixture(WALK);
    let out = vbhas()
        .args(["convert", "-", "--to", "bvh"])
        .pipe_stdin(&walk)
        .unwrap()
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stdout == bvh_bytes(&motion(WALK)));
    // And a two-stage pipe through `info -`.
    let info = vbhas()
        .args(["info", "--json", "-"])
        .write_stdin(out.stdout)
        .output()
        .unwrap();
    let info: Info = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info.frames, 101);
}

#[test]
fn convert_frames_keeps_a_half_open_range() {
    let dir = scratch();
    let out = dir.path().join("cut.bvh");
    let input = motion(WALK);
    let n = input.skeleton.channel_count();
    for (range, want) in [("10:20", 10..20), ("95:", 95..101), (":5", 0..5)] {
        vbhas()
            .args(["convert", path_str(&fixture(WALK)), "--frames", range])
            .args(["-o", path_str(&out)])
            .assert()
            .success();
        let cut = vbhas_motion::read_bvh(&out, BvhReadOptions::default()).unwrap();
        assert_eq!(cut.frames(), want.len(), "{range}");
        assert_eq!(
            cut.values,
            input.values[want.start * n..want.end * n],
            "{range}"
        );
    }
}

#[test]
fn convert_fps_resamples() {
    let dir = scratch();
    let out = dir.path().join("30.bvh");
    vbhas()
        .args([
            "convert",
            path_str(&fixture(CMU)),
            "--fps",
            "30",
            "-o",
            path_str(&out),
        ])
        .assert()
        .success();
    let i = info_json(&[path_str(&out)]);
    // 2752 frames at 1/0.0083333 fps span 22.9249 s: 687 steps of 1/30 s.
    assert_eq!(i.frames, 688);
    assert_eq!(i.frames, motion(CMU).resample(30.0).unwrap().frames());
    assert!((i.fps - 30.0).abs() < 1e-9, "fps {}", i.fps);
}

#[test]
fn convert_out_unit_rescales_bvh() {
    let dir = scratch();
    let out = dir.path().join("m.bvh");
    vbhas()
        .args([
            "convert",
            path_str(&fixture(WALK)),
            "--out-unit",
            "m",
            "-o",
            path_str(&out),
        ])
        .assert()
        .success();
    let cm = motion(WALK);
    let m = vbhas_motion::read_bvh(
        &out,
        BvhReadOptions {
            unit: Some(Unit::M),
        },
    )
    .unwrap();
    assert!((m.skeleton.rest_height() * 100.0 - cm.skeleton.rest_height()).abs() < 1e-9);
    // Rotations do not change with the unit; the root's Yposition does.
    assert_eq!(m.frame(3)[3..6], cm.frame(3)[3..6]);
    assert!((m.frame(3)[1] * 100.0 - cm.frame(3)[1]).abs() < 1e-9);
}

#[test]
fn convert_to_points3d_and_csv_by_extension() {
    let dir = scratch();
    let json = dir.path().join("walk.json");
    let csv = dir.path().join("walk.csv");
    for out in [&json, &csv] {
        vbhas()
            .args(["convert", path_str(&fixture(WALK)), "-o", path_str(out)])
            .assert()
            .success();
    }
    let p = Points3d::from_json(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(p.frames.len(), 101);
    assert_eq!(p.joints.len(), 24);
    let (header, rows) = parse_csv(&std::fs::read_to_string(&csv).unwrap());
    assert_eq!(header.len(), 1 + 24 * 3);
    assert_eq!(rows.len(), 101);
    // Metres by default: the Hips start about 1.04 m up.
    assert!((rows[0][2] - 1.03511).abs() < 1e-9, "Hips.y {}", rows[0][2]);
}

// ---- fk ---------------------------------------------------------------------

#[test]
fn fk_csv_matches_the_bvh_toolbox_oracle() {
    let out = vbhas()
        .args(["fk", path_str(&fixture(WALK)), "--out-unit", "cm"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (ours_h, ours) = parse_csv(&stdout_of(&out));
    let oracle_text = std::fs::read_to_string(fixture("fk-oracle/walk01_pos.csv")).unwrap();
    let (oracle_h, oracle) = parse_csv(&oracle_text);
    let sorted = |h: &[String]| {
        let mut v = h.to_vec();
        v.sort();
        v
    };
    assert_eq!(sorted(&ours_h), sorted(&oracle_h), "different columns");
    assert_eq!(ours.len(), 101);
    assert_eq!(oracle.len(), 101);
    let mut worst = 0.0f64;
    for (col, name) in oracle_h.iter().enumerate() {
        let ours_col = ours_h.iter().position(|h| h == name).unwrap();
        for (k, (a, b)) in ours.iter().zip(&oracle).enumerate() {
            let d = (a[ours_col] - b[col]).abs();
            assert!(
                d < 1e-4,
                "{name} at frame {k}: ours {} oracle {}",
                a[ours_col],
                b[col]
            );
            worst = worst.max(d);
        }
    }
    eprintln!("fk vs oracle: largest difference {worst:.2e} (cm; s for time)");
}

#[test]
fn fk_json_is_a_points3d_document() {
    let dir = scratch();
    let out = dir.path().join("walk.points3d.json");
    vbhas()
        .args([
            "fk",
            "--json",
            path_str(&fixture(WALK)),
            "-o",
            path_str(&out),
        ])
        .assert()
        .success();
    let text = std::fs::read(&out).unwrap();
    let p = Points3d::from_json(&text).unwrap();
    assert_eq!(p, Points3d::from_motion(&motion(WALK)));
}

#[test]
fn fk_into_a_closed_pipe_is_a_quiet_success() {
    use std::io::Read;
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_vbhas"))
        .args(["fk", path_str(&fixture(CMU))])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read one line's worth, then hang up, as `| head -1` would.
    let mut first = [0u8; 64];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(first.starts_with(b"time,Hips.x"));
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
    assert!(out.status.success(), "{:?}", out.status);
}

// ---- failures ------------------------------------------------------------

/// Bad inputs, each with what the message must say beyond the file name.
fn bad_inputs(dir: &Path) -> Vec<(&'static str, std::path::PathBuf, &'static str)> {
    let walk = std::fs::read(fixture(WALK)).unwrap();
    let text = String::from_utf8(walk.clone()).unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    // Frame 10's first value becomes NaN.
    let header_end = text.find("Frame Time").unwrap();
    let data = header_end + text[header_end..].find('\n').unwrap() + 1;
    let mut nan = text[..data].to_string();
    for (k, line) in text[data..].lines().enumerate() {
        if k == 10 {
            let rest = line.trim_start().split_once(char::is_whitespace).unwrap().1;
            nan.push_str(&format!("nan {rest}\n"));
        } else {
            nan.push_str(line);
            nan.push('\n');
        }
    }
    // Deterministic bytes that are not text.
    let garbage: Vec<u8> = (0u32..512)
        .map(|i| (i.wrapping_mul(2654435761) >> 24) as u8)
        .collect();
    vec![
        ("empty", write("empty.bvh", b""), "line 1"),
        (
            "truncated",
            write("half.bvh", &walk[..walk.len() / 2]),
            "line ",
        ),
        ("garbage", write("garbage.bvh", &garbage), "line 1"),
        ("nan", write("nan.bvh", nan.as_bytes()), "frame 10"),
        ("missing", dir.join("no-such-file.bvh"), "no such file"),
    ]
}

#[test]
fn bad_input_fails_naming_the_file_and_writes_nothing() {
    let dir = scratch();
    for (case, input, want) in bad_inputs(dir.path()) {
        let out = dir.path().join(format!("{case}-out.bvh"));
        let a = vbhas()
            .args(["convert", path_str(&input), "-o", path_str(&out)])
            .assert()
            .code(1)
            .stdout("");
        let err = String::from_utf8_lossy(&a.get_output().stderr).to_lowercase();
        let name = input.file_name().unwrap().to_str().unwrap();
        assert!(err.starts_with("vbhas: "), "{case}: {err}");
        assert!(
            err.contains(name),
            "{case}: message does not name the file: {err}"
        );
        assert!(err.contains(want), "{case}: expected '{want}' in: {err}");
        assert_eq!(err.lines().count(), 1, "{case}: one message, once: {err}");
        let raw = err.trim_end().chars().any(char::is_control);
        assert!(
            !raw,
            "{case}: control characters reach the terminal: {err:?}"
        );
        assert!(!out.exists(), "{case}: left an output file");
        for fk in [["fk", "--json"], ["fk", "--out-unit=m"]] {
            vbhas()
                .args(fk)
                .args([path_str(&input), "-o", path_str(&out)])
                .assert()
                .code(1);
            assert!(!out.exists(), "{case}: fk left an output file");
        }
        vbhas()
            .args(["info", path_str(&input)])
            .assert()
            .code(1)
            .stdout("");
    }
    // Only the fixtures we wrote: no temporary files left behind.
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 4, "{left:?}");
}

#[test]
fn a_failed_run_keeps_a_good_output_file() {
    let dir = scratch();
    let out = dir.path().join("good.bvh");
    vbhas()
        .args(["convert", path_str(&fixture(WALK)), "-o", path_str(&out)])
        .assert()
        .success();
    let good = std::fs::read(&out).unwrap();
    for (case, input, _) in bad_inputs(dir.path()) {
        vbhas()
            .args(["convert", path_str(&input), "-o", path_str(&out)])
            .assert()
            .code(1);
        assert!(
            std::fs::read(&out).unwrap() == good,
            "{case}: overwrote the good file"
        );
    }
    vbhas()
        .args([
            "convert",
            path_str(&fixture(WALK)),
            "--frames",
            "5:3",
            "-o",
            path_str(&out),
        ])
        .assert()
        .code(1);
    assert!(
        std::fs::read(&out).unwrap() == good,
        "--frames 5:3 overwrote the good file"
    );
}

#[test]
fn bad_frame_ranges_fail_naming_the_file() {
    let dir = scratch();
    let out = dir.path().join("cut.bvh");
    let walk = fixture(WALK);
    for range in ["5:3", "0:500", "101:", "7:7"] {
        vbhas()
            .args([
                "convert",
                path_str(&walk),
                "--frames",
                range,
                "-o",
                path_str(&out),
            ])
            .assert()
            .code(1)
            .stderr(predicate::str::contains("walk01.bvh"))
            .stderr(predicate::str::contains("frame range"));
        assert!(!out.exists(), "{range}: left an output file");
    }
}

#[test]
fn bad_usage_exits_2() {
    let walk = fixture(WALK);
    let w = path_str(&walk);
    let cases: &[&[&str]] = &[
        &["convert", w, "--bogus"],
        &["frobnicate"],
        &["convert", w],                  // stdout needs --to
        &["convert", w, "-o", "out.xyz"], // unknown extension
        &["convert", w, "--to", "points3d", "--out-unit", "cm"],
        &["convert", w, "--to", "glb", "--out-unit", "cm"],
        &["convert", w, "--to", "bvh", "--skeleton", "vbhas15"],
        &["convert", w, "--to", "bvh", "--frames", "abc"],
        &["convert", w, "--to", "bvh", "--fps", "0"],
        &["convert", w, "--to", "bvh", "--unit", "furlong"],
        &["fk", w, "--json", "--out-unit", "cm"],
        &["info"],
        &["-q", "-v", "info", w],
    ];
    for args in cases {
        vbhas()
            .args(*args)
            .assert()
            .code(2)
            .stdout("")
            .stderr(predicate::str::is_empty().not());
    }
    assert!(!Path::new("out.xyz").exists());
}

#[test]
fn every_subcommand_help_shows_an_example_pipeline() {
    for cmd in ["info", "convert", "fk"] {
        vbhas()
            .args([cmd, "--help"])
            .assert()
            .success()
            .stdout(predicate::str::contains("Examples:"))
            .stdout(predicate::str::contains(" | vbhas").or(predicate::str::contains("| head")));
    }
}

// ---- ASF/AMC, glTF, vbhas16 ----------------------------------------------

#[test]
fn info_and_convert_read_amc_with_its_asf() {
    let amc = fixture("cmu-misc/01_01.amc");
    let asf = fixture("cmu-misc/01.asf");
    let i = info_json(&[path_str(&amc), "--asf", path_str(&asf)]);
    // The ASF's `:units length 0.45` is CMU's unit, given by the file.
    assert_eq!(i.unit, "cmu");
    assert!(!i.unit_inferred);
    assert_eq!(i.frames, 2751);
    assert_eq!(i.fps, 120.0);
    assert!((1.4..1.9).contains(&i.height_m), "height {} m", i.height_m);
    // AMC to BVH keeps the motion: FK of the BVH equals FK of the AMC.
    let dir = scratch();
    let bvh = dir.path().join("01_01.bvh");
    vbhas()
        .args([
            "convert",
            path_str(&amc),
            "--asf",
            path_str(&asf),
            "-o",
            path_str(&bvh),
        ])
        .assert()
        .success();
    let from_amc = vbhas()
        .args(["fk", path_str(&amc), "--asf", path_str(&asf)])
        .output()
        .unwrap();
    let from_bvh = vbhas().args(["fk", path_str(&bvh)]).output().unwrap();
    assert!(from_amc.status.success() && from_bvh.status.success());
    let (ha, a) = parse_csv(&stdout_of(&from_amc));
    let (hb, b) = parse_csv(&stdout_of(&from_bvh));
    assert_eq!(ha, hb);
    assert_eq!(a.len(), 2751);
    let worst = a
        .iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "AMC vs its BVH: {worst} m");
}

#[test]
fn amc_needs_its_asf() {
    let amc = fixture("cmu-misc/01_01.amc");
    let asf = fixture("cmu-misc/01.asf");
    vbhas()
        .args(["info", path_str(&amc)])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--asf"));
    vbhas()
        .args(["info", "-", "--asf", path_str(&asf)])
        .pipe_stdin(&amc)
        .unwrap()
        .assert()
        .code(2);
    vbhas()
        .args(["info", path_str(&amc), "--asf", "no-such.asf"])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("no-such.asf"));
}

#[test]
fn convert_writes_gltf_and_glb() {
    let dir = scratch();
    let input = motion(WALK);
    for (ext, magic) in [("glb", &b"glTF"[..]), ("gltf", &b"{"[..])] {
        let out = dir.path().join(format!("walk.{ext}"));
        vbhas()
            .args(["convert", path_str(&fixture(WALK)), "-o", path_str(&out)])
            .assert()
            .success();
        let bytes = std::fs::read(&out).unwrap();
        assert!(bytes.starts_with(magic), "{ext}");
        assert!(
            bytes == vbhas_motion::gltf_bytes(&input, format_of(ext)).unwrap(),
            "{ext}"
        );
        let (doc, buffers, _) = gltf::import_slice(&bytes).expect("a valid glTF");
        assert_eq!(doc.animations().count(), 1, "{ext}");
        assert_eq!(doc.skins().next().unwrap().joints().count(), 24, "{ext}");
        assert_eq!(buffers.len(), 1, "{ext}");
    }
    // `--to` over stdout gives the same bytes.
    let out = vbhas()
        .args(["convert", path_str(&fixture(WALK)), "--to", "glb"])
        .output()
        .unwrap();
    assert!(out.stdout == vbhas_motion::gltf_bytes(&input, format_of("glb")).unwrap());
}

fn format_of(ext: &str) -> vbhas_motion::GltfFormat {
    vbhas_motion::GltfFormat::from_path(Path::new(&format!("x.{ext}"))).unwrap()
}

#[test]
fn convert_retargets_onto_vbhas16() {
    let dir = scratch();
    let out = dir.path().join("walk16.json");
    vbhas()
        .args(["convert", path_str(&fixture(WALK)), "--skeleton", "vbhas16"])
        .args(["-o", path_str(&out)])
        .assert()
        .success();
    let p = Points3d::from_json(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(p.frames.len(), 101);
    for name in vbhas_motion::VBHAS16_JOINTS {
        assert!(
            p.joints.iter().any(|j| j == name),
            "no {name} in {:?}",
            p.joints
        );
    }
    // The binary gives exactly the library's retargeting...
    let lib = vbhas_motion::retarget_vbhas16(&motion(WALK), None).unwrap();
    assert_eq!(p, Points3d::from_motion(&lib));
    // ...and its wrist follows the source's hand, within what a rigid
    // 16-joint skeleton can reach (the library's own bound: 6% of height).
    let src = Points3d::from_motion(&motion(WALK));
    let (w16, wsrc) = (
        p.joints.iter().position(|j| j == "L_Wrist").unwrap(),
        src.joints.iter().position(|j| j == "LeftHand").unwrap(),
    );
    for k in [0, 50, 100] {
        let d = (p.position(k, w16).unwrap() - src.position(k, wsrc).unwrap()).length();
        assert!(d < 0.06 * 1.85, "frame {k}: L_Wrist {d} m from LeftHand");
    }
    // A skeleton with no human joint names fails, saying what is missing.
    vbhas()
        .args([
            "-q",
            "convert",
            path_str(&fixture("cmu-misc/sinusoidal.bvh")),
        ])
        .args([
            "--skeleton",
            "vbhas16",
            "-o",
            path_str(&dir.path().join("x.bvh")),
        ])
        .assert()
        .code(1)
        .stderr(predicate::str::contains(
            "sinusoidal.bvh: cannot map skeleton onto vbhas16",
        ));
    assert!(!dir.path().join("x.bvh").exists());
}

#[test]
fn a_joint_map_document_maps_any_skeleton() {
    // Name sinusoidal.bvh's four-joint chain as if it were a body: a map
    // that names every vbhas16 joint works, the result's root follows the
    // source root, and a map naming a joint the file lacks fails, saying so.
    let dir = scratch();
    let names = [
        ("Root", "base"),
        ("L_Hip", "child1"),
        ("R_Hip", "child1"),
        ("Chest", "child1"),
        ("L_Knee", "child2"),
        ("R_Knee", "child2"),
        ("Neck", "child2"),
        ("L_Shoulder", "child2"),
        ("R_Shoulder", "child2"),
        ("L_Ankle", "child3"),
        ("R_Ankle", "child3"),
        ("Head", "child3"),
        ("L_Elbow", "child3"),
        ("R_Elbow", "child3"),
        ("L_Wrist", "child3"),
        ("R_Wrist", "child3"),
    ];
    let write_map = |file: &str, names: &[(&str, &str)]| {
        let joints: serde_json::Map<String, serde_json::Value> = names
            .iter()
            .map(|(k, v)| (k.to_string(), serde_json::Value::from(*v)))
            .collect();
        let doc = serde_json::json!({"vbhas": "joint_map", "version": 1, "joints": joints});
        let path = dir.path().join(file);
        std::fs::write(&path, doc.to_string()).unwrap();
        path
    };
    let good = write_map("good.json", &names);
    let out = dir.path().join("chain16.json");
    let src = fixture("cmu-misc/sinusoidal.bvh");
    vbhas()
        .args(["-q", "convert", path_str(&src), "--skeleton", "vbhas16"])
        .args(["--joint-map", path_str(&good), "-o", path_str(&out)])
        .assert()
        .success();
    let p = Points3d::from_json(&std::fs::read(&out).unwrap()).unwrap();
    let s = Points3d::from_motion(&motion("cmu-misc/sinusoidal.bvh"));
    assert_eq!(p.frames.len(), 120);
    let root = p.joints.iter().position(|j| j == "Root").unwrap();
    for k in [0, 60, 119] {
        let d = (p.position(k, root).unwrap() - s.position(k, 0).unwrap()).length();
        assert!(d < 0.05, "frame {k}: Root {d} m from base");
    }
    let mut wrong = names;
    wrong[15].1 = "child9";
    let bad = write_map("bad.json", &wrong);
    let out2 = dir.path().join("x.bvh");
    vbhas()
        .args(["-q", "convert", path_str(&src), "--skeleton", "vbhas16"])
        .args(["--joint-map", path_str(&bad), "-o", path_str(&out2)])
        .assert()
        .code(1)
        .stderr(
            predicate::str::contains("bad.json").and(predicate::str::contains("R_Wrist (child9)")),
        );
    assert!(!out2.exists());
    // --joint-map without --skeleton is bad usage.
    vbhas()
        .args([
            "convert",
            path_str(&src),
            "--joint-map",
            path_str(&good),
            "-o",
            path_str(&out2),
        ])
        .assert()
        .code(2);
}
