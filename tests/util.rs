//! Helpers shared by the end-to-end tests: fixtures, the built binary, and
//! scratch directories.

use assert_cmd::Command;
use std::path::{Path, PathBuf};
use vbhas_motion::{read_bvh, BvhReadOptions, Motion};

/// A file under the repository's `fixtures/`.
pub fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

/// The `vbhas` binary this test run built.
pub fn vbhas() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vbhas"))
}

/// A fresh scratch directory, removed when dropped.
pub fn scratch() -> tempfile::TempDir {
    tempfile::tempdir().expect("cannot create a scratch directory")
}

/// A fixture read by the library, as the binary should read it.
pub fn motion(rel: &str) -> Motion {
    read_bvh(&fixture(rel), BvhReadOptions::default()).expect("fixture reads")
}

/// The command's stdout as UTF-8.
pub fn stdout_of(out: &std::process::Output) -> String {
    String::from_utf8(out.stdout.clone()).expect("stdout is UTF-8")
}

/// `vbhas eval --json` of `result` against these truths with `extra`
/// flags, which must succeed: the report.
#[allow(dead_code)] // Only the eval and segment tests use it.
pub fn eval_json(truths: &[&Path], result: &Path, extra: &[&str]) -> serde_json::Value {
    let mut cmd = vbhas();
    cmd.arg("eval").arg("--json");
    for t in truths {
        cmd.arg("--truth").arg(t);
    }
    let out = cmd.args(extra).arg(result).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&stdout_of(&out)).unwrap()
}

/// Parses CSV text with a header into (header, rows of numbers).
pub fn parse_csv(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header row")
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split(',')
                .map(|v| {
                    v.trim()
                        .parse()
                        .unwrap_or_else(|_| panic!("not a number: {v:?}"))
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// A rendered clip: `vbhas camera` at `eye` looking at `look_at`, standing
/// back until `motion`'s root path stays in view (`--follow root`; 640×480,
/// 50° by default), then `vbhas render` of `motion` through it with
/// `render_args`, into `dir`. Returns the frames folder and the camera file.
#[allow(dead_code)] // Only the test binaries that render use it.
pub fn render_following(
    dir: &Path,
    motion: &Path,
    eye: &str,
    look_at: &str,
    render_args: &[&str],
) -> (PathBuf, PathBuf) {
    let cam = dir.join("cam.json");
    vbhas()
        .args(["camera", "--eye", eye, "--look-at", look_at])
        .args(["--follow", "root"])
        .arg(motion)
        .arg("-o")
        .arg(&cam)
        .assert()
        .success();
    let frames = dir.join("frames");
    vbhas()
        .arg("render")
        .arg(motion)
        .arg("--camera")
        .arg(&cam)
        .arg("--out")
        .arg(&frames)
        .args(render_args)
        .assert()
        .success();
    (frames, cam)
}

/// The scene of the capture and track tests (and the README's main job):
/// `motion` at 30 fps, `frames` (`A:B`), natural look on clutter with
/// sensor noise 2, seed 1, through a camera 4 m away at chest height
/// stood back to frame the root path ([`render_following`]).
#[allow(dead_code)] // Only the capture and track tests use it.
pub fn render_natural(dir: &Path, motion: &Path, frames: &str) -> (PathBuf, PathBuf) {
    render_following(
        dir,
        motion,
        "0,1.3,4",
        "0,1.1,0",
        &[
            "--fps",
            "30",
            "--frames",
            frames,
            "--look",
            "natural",
            "--background",
            "clutter",
            "--noise",
            "2",
            "--seed",
            "1",
        ],
    )
}

/// The largest distance, metres, between a joint of `a` and the same joint
/// of `b` over every frame both know (issue 7 item 6: a BVH against the
/// points3d it was fitted to, with no alignment).
#[allow(dead_code)] // Only the recon and capture tests use it.
pub fn max_joint_gap_m(a: &vbhas_eval::Joints3d, b: &vbhas_eval::Joints3d) -> f64 {
    assert_eq!(a.frames.len(), b.frames.len(), "frame counts");
    let mut max = 0.0f64;
    for (fa, fb) in a.frames.iter().zip(&b.frames) {
        for (name, pa) in a.names.iter().zip(fa) {
            let j = b.index(name).unwrap_or_else(|| panic!("no joint {name}"));
            if let (Some(x), Some(y)) = (pa, fb[j]) {
                max = max.max(x.distance(y));
            }
        }
    }
    max
}

/// The largest change of any bone's length over the frames, metres, from
/// the positions themselves (a rigid skeleton's is zero).
#[allow(dead_code)] // Only the recon and capture tests use it.
pub fn bone_length_spread_m(p: &vbhas_eval::Joints3d) -> f64 {
    let mut max = 0.0f64;
    for (j, parent) in p.parents.iter().enumerate() {
        let Some(parent) = *parent else { continue };
        let lens: Vec<f64> = p
            .frames
            .iter()
            .filter_map(|f| Some(f[j]?.distance(f[parent]?)))
            .collect();
        let lo = lens.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = lens.iter().copied().fold(0.0, f64::max);
        if !lens.is_empty() {
            max = max.max(hi - lo);
        }
    }
    max
}
