//! End-to-end tests of `vbhas camera`, `vbhas render` and `vbhas overlay`
//! (issue 3): the truth reprojects exactly, occlusion is real, frames are
//! deterministic, and bad input fails clearly, leaving nothing behind.
//!
//! Sizes stay small (tens of pixels to 160×120, a few frames) so that the
//! suite is quick in debug.

#[allow(dead_code)]
mod util;

use predicates::prelude::*;
use std::path::{Path, PathBuf};
use util::{fixture, scratch, vbhas};
use vbhas_motion::camera::{CameraDocument, RigDocument};
use vbhas_motion::{JointState, Points3d, Track2d};

const CLIP: &str = "cmu-misc/131_01.bvh";

/// Writes a camera document with `vbhas camera` and returns its path.
fn camera(dir: &Path, name: &str, args: &[&str]) -> PathBuf {
    let path = dir.join(name);
    vbhas()
        .arg("camera")
        .args(args)
        .arg("-o")
        .arg(&path)
        .assert()
        .success();
    path
}

/// A camera 4 m in front of 131_01's start position (root near
/// (0.27, 0.95, −1.85)), looking at it.
fn front_camera(dir: &Path, size: &str, extra: &[&str]) -> PathBuf {
    let mut args = vec![
        "--size",
        size,
        "--eye",
        "0.3,1.2,2.2",
        "--look-at",
        "0.27,0.95,-1.85",
    ];
    args.extend_from_slice(extra);
    camera(dir, "cam.json", &args)
}

fn render(args: &[&str]) -> assert_cmd::assert::Assert {
    vbhas().arg("render").arg(fixture(CLIP)).args(args).assert()
}

fn read<T>(path: &Path, f: fn(&[u8]) -> vbhas_motion::Result<T>) -> T {
    f(&std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every file under `dir`, relative, sorted, with its bytes.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

/// Projecting truth.points3d.json through each written camera gives
/// truth.track2d.json to 1e-9 px, through a lens with distortion, for a
/// lone camera and for a rig.
#[test]
fn truth_reprojects_through_the_written_cameras() {
    let dir = scratch();
    let cam = front_camera(dir.path(), "80x60", &["--dist", "-0.2,0.05,0.001,-0.001,0"]);
    let out = dir.path().join("one");
    render(&[
        "--camera",
        cam.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--fps",
        "30",
        "--frames",
        "10:13",
    ])
    .success();
    let rig = camera(
        dir.path(),
        "rig.json",
        &[
            "--size",
            "64x48",
            "--eye",
            "-0.6,1.3,2.2",
            "--eye",
            "0.9,1.1,2.0",
            "--look-at",
            "0.27,0.95,-1.85",
        ],
    );
    let out_rig = dir.path().join("rig");
    render(&[
        "--rig",
        rig.to_str().unwrap(),
        "--out",
        out_rig.to_str().unwrap(),
        "--frames",
        "100:102",
    ])
    .success();
    let mut cameras = vec![(
        "cam0".to_string(),
        read(&out.join("camera.json"), CameraDocument::from_json),
        out.clone(),
    )];
    let rig_doc = read(&out_rig.join("rig.json"), RigDocument::from_json);
    for c in rig_doc.cameras {
        cameras.push((c.name, c.camera, out_rig.clone()));
    }
    let mut checked = 0;
    for (name, doc, dir) in cameras {
        let track = read(&dir.join("truth.track2d.json"), Track2d::from_json);
        let points = read(&dir.join("truth.points3d.json"), Points3d::from_json);
        assert_eq!(track.joints, vbhas_motion::VBHAS16_JOINTS.map(String::from));
        assert_eq!(points.joints, track.joints);
        let cam = doc.camera().unwrap();
        let ct = track.cameras.iter().find(|c| c.name == name).unwrap();
        assert_eq!(ct.image_size, doc.image_size);
        assert_eq!(ct.frames.len(), points.frames.len());
        for (k, (f, p)) in ct.frames.iter().zip(&points.frames).enumerate() {
            for j in 0..16 {
                let x = p.positions[j].unwrap();
                let q = cam.project(&nalgebra::Vector3::new(x.x, x.y, x.z)).unwrap();
                let t = f.px[j].unwrap();
                let e = (q[0] - t[0]).hypot(q[1] - t[1]);
                assert!(e < 1e-9, "{name} frame {k} joint {j}: {e:e} px");
                assert_eq!(f.reliability[j], 1.0);
                checked += 1;
            }
        }
        // Frames are named by the motion's frame index.
        let sub = if dir == out {
            dir.clone()
        } else {
            dir.join(&name)
        };
        let first = track.first_frame;
        assert!(
            sub.join(format!("{first:05}.png")).is_file(),
            "{}",
            sub.display()
        );
    }
    assert_eq!(checked, 16 * (3 + 2 * 2));
}

/// Frame 12 of 131_01 at 30 fps, seen from the subject's right-hand side
/// (+X) and from the other side (−X), found by inspection: the right
/// hand hangs by the hip on the far side of the body from +X, so the right
/// wrist is occluded there and seen from −X; the left wrist the other way
/// round.
#[test]
fn hand_behind_the_torso_is_occluded() {
    let dir = scratch();
    let state = |eye: &str, name: &str| {
        let cam = camera(
            dir.path(),
            &format!("{name}.json"),
            &[
                "--size",
                "160x120",
                "--fov-deg",
                "40",
                "--eye",
                eye,
                "--look-at",
                "0.27,0.95,-1.85",
            ],
        );
        let out = dir.path().join(name);
        render(&[
            "--camera",
            cam.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--fps",
            "30",
            "--frames",
            "12:13",
        ])
        .success();
        let track = read(&out.join("truth.track2d.json"), Track2d::from_json);
        let f = &track.cameras[0].frames[0];
        let of = |j: &str| f.state[track.joints.iter().position(|n| n == j).unwrap()];
        (of("R_Wrist"), of("L_Wrist"), of("Head"))
    };
    let (r, l, head) = state("3.27,1.2,-1.85", "plus_x");
    assert_eq!(r, JointState::Occluded, "right wrist from +X");
    assert_eq!(l, JointState::Ok, "left wrist from +X");
    assert_eq!(head, JointState::Ok);
    let (r, l, head) = state("-2.73,1.2,-1.85", "minus_x");
    assert_eq!(r, JointState::Ok, "right wrist from -X");
    assert_eq!(l, JointState::Occluded, "left wrist from -X");
    assert_eq!(head, JointState::Ok);
}

/// Same arguments and seed: the same bytes, whatever the thread count;
/// another seed with noise: other frames, the same truth.
#[test]
fn frames_are_deterministic() {
    let dir = scratch();
    let cam = front_camera(dir.path(), "64x48", &[]);
    let run = |name: &str, seed: &str, threads: &str| {
        let out = dir.path().join(name);
        vbhas()
            .env("RAYON_NUM_THREADS", threads)
            .arg("render")
            .arg(fixture(CLIP))
            .args(["--camera", cam.to_str().unwrap(), "--out"])
            .arg(&out)
            .args(["--frames", "300:304", "--noise", "4", "--blur"])
            .args([
                "--background",
                "clutter",
                "--look",
                "markers",
                "--seed",
                seed,
            ])
            .assert()
            .success();
        files(&out)
    };
    let a = run("a", "7", "1");
    let b = run("b", "7", "3");
    assert_eq!(a.len(), 4 + 3);
    assert!(a == b, "same seed, different bytes");
    let c = run("c", "8", "2");
    let frames = |v: &[(PathBuf, Vec<u8>)]| {
        v.iter()
            .filter(|(p, _)| p.extension().is_some_and(|e| e == "png"))
            .map(|(_, b)| b.clone())
            .collect::<Vec<_>>()
    };
    let (fa, fc) = (frames(&a), frames(&c));
    assert_eq!(fa.len(), 4);
    assert!(
        fa.iter().zip(&fc).all(|(x, y)| x != y),
        "another seed, same frames"
    );
    let truth = |v: &[(PathBuf, Vec<u8>)]| {
        v.iter()
            .find(|(p, _)| p.ends_with("truth.track2d.json"))
            .unwrap()
            .1
            .clone()
    };
    assert_eq!(truth(&a), truth(&c));
}

/// The looks differ, and the body sits on a background that is the same
/// in every frame of the silhouette look.
#[test]
fn looks_and_formats() {
    let dir = scratch();
    let cam = front_camera(dir.path(), "64x48", &[]);
    let mut images = Vec::new();
    for look in ["natural", "markers", "silhouette"] {
        let out = dir.path().join(look);
        render(&[
            "--camera",
            cam.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--frames",
            "0:2",
            "--look",
            look,
        ])
        .success();
        let img = image::open(out.join("00000.png")).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (64, 48));
        images.push(img);
    }
    assert!(images[0] != images[1] && images[1] != images[2]);
    // The silhouette look: two colours only, the figure's and the ground's.
    let mut colours: Vec<[u8; 3]> = images[2].pixels().map(|p| p.0).collect();
    colours.sort();
    colours.dedup();
    assert_eq!(colours.len(), 2, "{colours:?}");
    for (format, magic) in [
        ("jpg", &[0xFF, 0xD8][..]),
        ("exr", &[0x76, 0x2F, 0x31, 0x01][..]),
    ] {
        let out = dir.path().join(format);
        render(&[
            "--camera",
            cam.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--frames",
            "0:1",
            "--format",
            format,
        ])
        .success();
        let bytes = std::fs::read(out.join(format!("00000.{format}"))).unwrap();
        assert!(bytes.starts_with(magic), "{format}");
    }
}

/// --contact-sheet tiles every Nth frame; --size rescales the camera.
#[test]
fn contact_sheet_and_size() {
    let dir = scratch();
    let cam = front_camera(dir.path(), "640x480", &[]);
    let out = dir.path().join("f");
    let sheet = dir.path().join("sheet.png");
    render(&[
        "--camera",
        cam.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--size",
        "80x60",
        "--frames",
        "0:9",
        "--contact-sheet",
        sheet.to_str().unwrap(),
        "--every",
        "4",
    ])
    .success();
    // Frames 0, 4, 8: three 80x60 tiles in a row, 2 px gaps.
    let img = image::open(&sheet).unwrap();
    assert_eq!((img.width(), img.height()), (3 * 80 + 4 * 2, 60 + 2 * 2));
    let doc = read(&out.join("camera.json"), CameraDocument::from_json);
    assert_eq!(doc.image_size, Some([80, 60]));
    let original = read(&cam, CameraDocument::from_json);
    assert!((doc.k[0][0] - original.k[0][0] / 8.0).abs() < 1e-9);
    assert!((doc.k[0][2] - 39.5).abs() < 1e-9, "cx {}", doc.k[0][2]);
}

/// --follow frames a travelling subject: every root position of the whole
/// clip projects inside the image.
#[test]
fn follow_keeps_the_path_in_view() {
    let dir = scratch();
    let clip = fixture(CLIP);
    let cam = camera(
        dir.path(),
        "follow.json",
        &[
            "--size",
            "320x240",
            "--eye",
            "3,1.5,2",
            "--look-at",
            "0,1,0",
            "--follow",
            "root",
            clip.to_str().unwrap(),
        ],
    );
    let c = read(&cam, CameraDocument::from_json).camera().unwrap();
    let motion = util::motion(CLIP);
    let world = vbhas_motion::world_positions(&motion);
    let n = motion.skeleton.joints.len();
    for row in world.chunks(n) {
        let p = row[0];
        let q = c.project(&nalgebra::Vector3::new(p.x, p.y, p.z)).unwrap();
        assert!(
            (0.0..320.0).contains(&q[0]) && (0.0..240.0).contains(&q[1]),
            "root at {q:?}"
        );
    }
    // Without --follow the same eye loses the subject for part of the clip.
    let plain = camera(
        dir.path(),
        "plain.json",
        &[
            "--size",
            "320x240",
            "--fov-deg",
            "20",
            "--eye",
            "3,1.5,2",
            "--look-at",
            "0,1,0",
        ],
    );
    let c = read(&plain, CameraDocument::from_json).camera().unwrap();
    let outside = world.chunks(n).any(|row| {
        let p = row[0];
        c.project(&nalgebra::Vector3::new(p.x, p.y, p.z))
            .is_none_or(|q| !((0.0..320.0).contains(&q[0]) && (0.0..240.0).contains(&q[1])))
    });
    assert!(outside);
    // Two eyes make a rig.
    let rig = camera(
        dir.path(),
        "rig.json",
        &["--eye", "-1,1,4", "--eye", "1,1,4", "--look-at", "0,1,0"],
    );
    let rig = read(&rig, RigDocument::from_json);
    let names: Vec<&str> = rig.cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["cam0", "cam1"]);
}

/// --follow reads an AMC motion through --asf: the camera that frames CMU
/// 01_01 from its AMC is the one that frames the BVH conversion of the same
/// take (the same root path), and an AMC without --asf is refused.
#[test]
fn follow_reads_amc_with_its_asf() {
    let dir = scratch();
    let view = [
        "--eye",
        "0,1.3,4",
        "--look-at",
        "0,1.1,0",
        "--follow",
        "root",
    ];
    let follow = |name: &str, motion: &str, extra: &[&str]| {
        let mut args = view.to_vec();
        args.push(motion);
        args.extend_from_slice(extra);
        let path = camera(dir.path(), name, &args);
        read(&path, CameraDocument::from_json).camera().unwrap()
    };
    let amc = fixture("cmu-misc/01_01.amc");
    let asf = fixture("cmu-misc/01.asf");
    let bvh = fixture("cmu-misc/01_01.bvh");
    let from_amc = follow(
        "amc.json",
        amc.to_str().unwrap(),
        &["--asf", asf.to_str().unwrap()],
    );
    let from_bvh = follow("bvh.json", bvh.to_str().unwrap(), &[]);
    // Both aim at the centre of the same root path along the same view
    // direction; how far each stands back depends on the subject's height,
    // which the BVH conversion reads shorter (it drops the thorax bones).
    let centre = vbhas_eval::camera_centre;
    let turn =
        vbhas_eval::rotation_angle_between(&from_amc.pose.rotation(), &from_bvh.pose.rotation());
    assert!(turn < 1e-3, "view directions {turn} rad apart");
    let axis = from_bvh.pose.rotation().row(2).transpose();
    let off_axis = (centre(&from_amc) - centre(&from_bvh)).cross(&axis).norm();
    assert!(
        off_axis < 0.01,
        "camera centres {off_axis} m off the shared view axis"
    );
    // --follow stood the camera back from its 4 m eye to fit the jumps.
    assert!(centre(&from_amc).z > 4.0, "{}", centre(&from_amc));
    vbhas()
        .arg("camera")
        .args(view)
        .arg(&amc)
        .assert()
        .code(2)
        .stderr(predicates::str::contains("--asf"));
}

/// overlay draws onto every frame; counts and sizes must match.
#[test]
fn overlay_draws_and_checks_its_inputs() {
    let dir = scratch();
    let cam = front_camera(dir.path(), "64x48", &[]);
    let frames = dir.path().join("frames");
    render(&[
        "--camera",
        cam.to_str().unwrap(),
        "--out",
        frames.to_str().unwrap(),
        "--frames",
        "0:3",
    ])
    .success();
    let truth = frames.join("truth.track2d.json");
    let out = dir.path().join("ov");
    vbhas()
        .arg("overlay")
        .arg(&frames)
        .arg(&truth)
        .arg("--truth")
        .arg(&truth)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    for k in 0..3 {
        let name = format!("{k:05}.png");
        let a = image::open(frames.join(&name)).unwrap().to_rgb8();
        let b = image::open(out.join(&name)).unwrap().to_rgb8();
        assert_eq!(a.dimensions(), b.dimensions());
        assert!(a != b, "frame {k} not drawn on");
    }
    // One frame fewer than the track.
    std::fs::remove_file(frames.join("00002.png")).unwrap();
    vbhas()
        .arg("overlay")
        .arg(&frames)
        .arg(&truth)
        .arg("--out")
        .arg(dir.path().join("ov2"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("has 2 frames").and(predicate::str::contains("3")));
    // A frame of another size.
    image::RgbImage::new(10, 10)
        .save(frames.join("00002.png"))
        .unwrap();
    vbhas()
        .arg("overlay")
        .arg(&frames)
        .arg(&truth)
        .arg("--out")
        .arg(dir.path().join("ov3"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("00002.png").and(predicate::str::contains("10x10")));
}

/// Bad input: each fails with a clear message, the right code, and leaves
/// no frames behind.
#[test]
fn bad_input_fails_clearly() {
    let dir = scratch();
    let cam = front_camera(dir.path(), "32x24", &[]);
    let out = dir.path().join("out");
    let out_s = out.to_str().unwrap();
    let cam_s = cam.to_str().unwrap();
    // Not even the output folder, which the failed run made.
    let nothing_written = || assert!(!out.exists(), "{} left behind", out.display());

    // An unknown camera field.
    let text = std::fs::read_to_string(&cam).unwrap();
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, text.replacen("\"k\"", "\"focal\": 1,\n  \"k\"", 1)).unwrap();
    render(&["--camera", bad.to_str().unwrap(), "--out", out_s])
        .code(1)
        .stderr(predicate::str::contains("bad.json").and(predicate::str::contains("focal")));
    nothing_written();

    // A camera that looks away: a warning per frame, exit 1, nothing written.
    let away = camera(
        dir.path(),
        "away.json",
        &["--size", "32x24", "--eye", "0,1,2.2", "--look-at", "0,1,10"],
    );
    render(&[
        "--camera",
        away.to_str().unwrap(),
        "--out",
        out_s,
        "--frames",
        "0:3",
    ])
    .code(1)
    .stderr(
        predicate::str::contains("frame 0, camera \"cam0\": the camera sees nothing")
            .and(predicate::str::contains("frame 2, camera"))
            .and(predicate::str::contains("in any of the 3 frames")),
    );
    nothing_written();

    // Some frames empty, some not (the subject walks out of a narrow view
    // along +Z after about 4 s): warnings, success.
    let edge = camera(
        dir.path(),
        "edge.json",
        &[
            "--size",
            "32x24",
            "--fov-deg",
            "10",
            "--eye",
            "3.3,1,-1.85",
            "--look-at",
            "0.3,0.95,-1.85",
        ],
    );
    let out_edge = dir.path().join("edge");
    let assert = vbhas()
        .arg("render")
        .arg(fixture(CLIP))
        .args(["--camera", edge.to_str().unwrap(), "--out"])
        .arg(&out_edge)
        .args(["--fps", "2"])
        .assert()
        .success();
    let stderr = String::from_utf8_lossy(&assert.get_output().stderr).to_string();
    assert!(stderr.contains("sees nothing of the subject"), "{stderr}");
    assert!(out_edge.join("truth.track2d.json").is_file());

    // A skeleton with none of vbhas16's joints.
    vbhas()
        .arg("render")
        .arg(fixture("cmu-misc/sinusoidal.bvh"))
        .args(["--camera", cam_s, "--out", out_s])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("L_Wrist").and(predicate::str::contains("vbhas16")));
    nothing_written();

    // Bad ranges and sizes.
    render(&["--camera", cam_s, "--out", out_s, "--frames", "5:3"])
        .code(1)
        .stderr(predicate::str::contains("5:3"));
    render(&["--camera", cam_s, "--out", out_s, "--frames", "990:2000"])
        .code(1)
        .stderr(predicate::str::contains("994 frames"));
    nothing_written();
    render(&["--camera", cam_s, "--out", out_s, "--frames", "a:b"]).code(2);
    render(&["--camera", cam_s, "--out", out_s, "--size", "0x10"])
        .code(2)
        .stderr(predicate::str::contains("640x480"));
    render(&["--camera", cam_s, "--out", out_s, "--size", "64"]).code(2);
    render(&["--out", out_s]).code(2);
    vbhas()
        .args(["camera", "--eye", "0,1", "--look-at", "0,0,0"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("X,Y,Z"));
    vbhas()
        .args(["camera", "--eye", "0,1,0", "--look-at", "0,1,0"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("coincide"));
    nothing_written();
}

/// A rig's track names its cameras: overlay needs --camera to pick one,
/// and draws that camera's frames.
#[test]
fn overlay_of_a_rig_needs_a_camera() {
    let dir = scratch();
    let rig = camera(
        dir.path(),
        "rig.json",
        &[
            "--size",
            "48x36",
            "--eye",
            "-0.6,1.3,2.2",
            "--eye",
            "0.9,1.1,2.0",
            "--look-at",
            "0.27,0.95,-1.85",
        ],
    );
    let out = dir.path().join("stereo");
    render(&[
        "--rig",
        rig.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "0:2",
    ])
    .success();
    let truth = out.join("truth.track2d.json");
    vbhas()
        .arg("overlay")
        .arg(out.join("cam1"))
        .arg(&truth)
        .arg("--out")
        .arg(dir.path().join("ov"))
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("\"cam0\", \"cam1\"")
                .and(predicate::str::contains("--camera")),
        );
    vbhas()
        .arg("overlay")
        .arg(out.join("cam1"))
        .arg(&truth)
        .args(["--camera", "cam9", "--out"])
        .arg(dir.path().join("ov"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("no camera \"cam9\""));
    vbhas()
        .arg("overlay")
        .arg(out.join("cam1"))
        .arg(&truth)
        .args(["--camera", "cam1", "--truth"])
        .arg(&truth)
        .arg("--out")
        .arg(dir.path().join("ov"))
        .assert()
        .success();
    assert!(dir.path().join("ov/00001.png").is_file());
}

/// The truth `vbhas render` writes is what `vbhas eval` reads: against
/// itself every 2D and 3D error is zero, and reprojecting the truth's
/// points through the written (distorted) camera gives an RMS of zero.
#[test]
fn eval_reads_the_truth_render_writes() {
    let dir = scratch();
    let cam = front_camera(dir.path(), "80x60", &["--dist", "-0.2,0.05,0.001,-0.001,0"]);
    let out = dir.path().join("f");
    render(&[
        "--camera",
        cam.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "10:13",
    ])
    .success();
    let eval = |args: &[&Path]| -> serde_json::Value {
        let o = vbhas()
            .arg("eval")
            .arg("--json")
            .args(args.iter().skip(1).flat_map(|t| [Path::new("--truth"), t]))
            .arg(args[0])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (track, points, camera) = (
        out.join("truth.track2d.json"),
        out.join("truth.points3d.json"),
        out.join("camera.json"),
    );
    let r = eval(&[&track, &track]);
    assert_eq!(r["mean_px"], 0.0);
    assert_eq!(r["pck5"], 1.0);
    let r = eval(&[&points, &points]);
    assert_eq!(r["mpjpe_mm"], 0.0);
    let r = eval(&[&camera, &camera, &points, &track]);
    let rms = r["rms_px"].as_f64().unwrap();
    assert!(rms < 1e-9, "rms {rms} px");
}

/// In the markers look each visible limb joint carries its own block: within
/// 3 px of every `ok` shoulder, elbow, wrist, hip and knee of the truth lies
/// a pixel of that joint's hue (16 hues 22.5° apart, spec 03-04 §8.1), at
/// frames 0, 15 and 30 of 131_01 at 10 fps seen from the front. Left out:
/// the trunk's front patches (Root, Chest; hidden when the subject turns),
/// the neck (under the chin), the head (its joint is the vertex, on the
/// outline) and the ankles (a foot pointing at the camera covers its
/// ankle's block, and the foot, attached to the ankle, leaves it `ok`).
#[test]
fn markers_sit_on_the_joints() {
    let dir = scratch();
    let cam = front_camera(dir.path(), "160x120", &[]);
    let out = dir.path().join("m");
    render(&[
        "--camera",
        cam.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--look",
        "markers",
        "--fps",
        "10",
        "--frames",
        "0:31",
    ])
    .success();
    let track = read(&out.join("truth.track2d.json"), Track2d::from_json);
    let hue = |p: [u8; 3]| -> Option<f64> {
        let [r, g, b] = p.map(|c| c as f64);
        let (max, min) = (r.max(g).max(b), r.min(g).min(b));
        if max - min < 50.0 {
            return None;
        }
        let d = max - min;
        let h = if max == r {
            ((g - b) / d).rem_euclid(6.0)
        } else if max == g {
            (b - r) / d + 2.0
        } else {
            (r - g) / d + 4.0
        };
        Some(h * 60.0)
    };
    let limbs = [
        "L_Shoulder",
        "R_Shoulder",
        "L_Elbow",
        "R_Elbow",
        "L_Wrist",
        "R_Wrist",
        "L_Hip",
        "R_Hip",
        "L_Knee",
        "R_Knee",
    ];
    let mut checked = 0;
    for k in [0usize, 15, 30] {
        let img = image::open(out.join(format!("{k:05}.png")))
            .unwrap()
            .to_rgb8();
        let f = &track.cameras[0].frames[k];
        for (j, name) in track.joints.iter().enumerate() {
            if f.state[j] != JointState::Ok || !limbs.contains(&name.as_str()) {
                continue;
            }
            let want = ((j * 7) % 16) as f64 * 22.5;
            let p = f.px[j].unwrap();
            let (u, v) = (p[0].round() as i64, p[1].round() as i64);
            let found = (-3..=3).any(|dy| {
                (-3..=3).any(|dx| {
                    let (x, y) = (u + dx, v + dy);
                    (0..160).contains(&x)
                        && (0..120).contains(&y)
                        && hue(img.get_pixel(x as u32, y as u32).0).is_some_and(|h| {
                            let d = (h - want).abs();
                            d.min(360.0 - d) < 11.25
                        })
                })
            });
            assert!(
                found,
                "frame {k}: no block of {name}'s hue {want}° near {p:?}"
            );
            checked += 1;
        }
    }
    assert!(checked >= 20, "{checked} joints checked");
}

/// `--light headlamp` lights by a lamp at the camera: seen from twice as
/// far along the same line, the same body point is darker by the inverse
/// square (from 4 m and 8 m: `0.15 + 0.85` against `0.15 + 0.85 / 4`, a
/// ratio of 2.76), while the directional light shows it alike.
#[test]
fn the_headlamp_falls_off_with_the_square_of_the_distance() {
    let tmp = scratch();
    let dir = tmp.path();
    // Along +Z from a point on the chest of 131_01's first frame.
    let target = "0.27,1.2,-1.85";
    let brightness = |light: &str, eye_z: f64| -> f64 {
        let name = format!("{light}{eye_z}");
        let cam = camera(
            dir,
            &format!("{name}.json"),
            &[
                "--size",
                "160x120",
                "--fov-deg",
                "20",
                "--eye",
                &format!("0.27,1.2,{eye_z}"),
                "--look-at",
                target,
            ],
        );
        let out = dir.join(&name);
        render(&[
            "--camera",
            cam.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--frames",
            "0:1",
            "--light",
            light,
        ])
        .success();
        let img = image::open(out.join("00000.png")).unwrap().to_rgb8();
        // The mean of a 3×3 window at the image centre, the target.
        let mut sum = 0.0;
        for y in 59..62 {
            for x in 79..82 {
                sum += img.get_pixel(x, y).0.iter().map(|&c| c as f64).sum::<f64>();
            }
        }
        sum / 27.0
    };
    let headlamp = brightness("headlamp", 2.15) / brightness("headlamp", 6.15);
    let directional = brightness("directional", 2.15) / brightness("directional", 6.15);
    eprintln!("4 m over 8 m: headlamp {headlamp:.3}, directional {directional:.3}");
    assert!(
        (2.4..3.1).contains(&headlamp),
        "headlamp 4 m / 8 m: {headlamp:.3}"
    );
    assert!(
        (0.9..1.1).contains(&directional),
        "directional 4 m / 8 m: {directional:.3}"
    );
}
