//! Joint positions → vbhas16 rotations (spec 02 §3.12): the fit's FK gives
//! back the positions it was fitted to, on random in-limit poses (U-BVH-1)
//! and on real CMU motion retargeted onto vbhas16.

use glam::{DQuat, DVec3};
use std::path::PathBuf;
use vbhas_motion::{
    bvh_bytes, fit_vbhas16, fit_vbhas16_report, fk_all, parse_bvh, read_bvh, retarget_vbhas16,
    vbhas16_skeleton, BvhReadOptions, Channel, Motion, Skeleton, Unit, VBHAS16_JOINTS,
    VBHAS16_PARENTS,
};

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

/// splitmix64: a seeded generator, so every run tests the same poses.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        (z ^ (z >> 31)) as f64 / u64::MAX as f64
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// The node index of each vbhas16 joint.
fn nodes(s: &Skeleton) -> [usize; 16] {
    VBHAS16_JOINTS.map(|n| s.index_of(n).expect("a vbhas16 skeleton"))
}

/// FK world transforms of the 16 joints, per frame.
fn joints16(m: &Motion) -> Vec<[(DVec3, DQuat); 16]> {
    let (node, n) = (nodes(&m.skeleton), m.skeleton.joints.len());
    fk_all(m)
        .chunks_exact(n)
        .map(|row| node.map(|i| (row[i].position, row[i].rotation)))
        .collect()
}

fn positions16(m: &Motion) -> Vec<[DVec3; 16]> {
    joints16(m).iter().map(|f| f.map(|(p, _)| p)).collect()
}

/// Worst distance (metres) between two position tracks.
fn worst_distance(a: &[[DVec3; 16]], b: &[[DVec3; 16]]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (*p - *q).length()))
        .fold(0.0, f64::max)
}

/// Angle (radians) between two rotations, accurate near zero (unlike the
/// arccosine of their dot product).
fn angle(a: DQuat, b: DQuat) -> f64 {
    let d = a.inverse() * b;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

/// The largest change (degrees) of any rotation channel between frames.
fn largest_euler_step(m: &Motion) -> f64 {
    let n = m.skeleton.channel_count();
    let rot: Vec<usize> = m
        .skeleton
        .joints
        .iter()
        .flat_map(|j| {
            j.channels
                .iter()
                .enumerate()
                .filter(|(_, c)| matches!(c, Channel::Rotation(_)))
                .map(move |(i, _)| j.first_channel + i)
        })
        .collect();
    m.values
        .chunks_exact(n)
        .collect::<Vec<_>>()
        .windows(2)
        .flat_map(|w| rot.iter().map(move |&c| (w[1][c] - w[0][c]).abs()))
        .fold(0.0, f64::max)
}

/// The largest turn (degrees) of any joint's world orientation between
/// consecutive frames from `first` on: a flip shows as a turn near 180°.
fn largest_turn(m: &Motion, first: usize) -> f64 {
    joints16(m)[first..]
        .windows(2)
        .flat_map(|w| (0..16).map(move |j| angle(w[0][j].1, w[1][j].1).to_degrees()))
        .fold(0.0, f64::max)
}

/// Spec 02 §1.3 joint limits (degrees) as (Z, X, Y) ranges, the order of
/// vbhas16's `Zrotation Xrotation Yrotation` channels; right-side joints
/// mirror Z.
fn limits(joint: &str) -> [(f64, f64); 3] {
    let mirror = |[z, x, y]: [(f64, f64); 3]| [(-z.1, -z.0), x, y];
    let left = |name: &str| match name {
        "Shoulder" => [(-30.0, 180.0), (-180.0, 60.0), (-90.0, 90.0)],
        "Elbow" => [(0.0, 0.0), (-150.0, 0.0), (-90.0, 90.0)],
        "Hip" => [(-30.0, 45.0), (-120.0, 30.0), (-45.0, 45.0)],
        "Knee" => [(0.0, 0.0), (0.0, 150.0), (0.0, 0.0)],
        _ => [(0.0, 0.0); 3],
    };
    match joint {
        "Root" => [(-90.0, 90.0), (-90.0, 90.0), (-180.0, 180.0)],
        "Chest" => [(-30.0, 30.0), (-30.0, 60.0), (-45.0, 45.0)],
        "Neck" => [(-40.0, 40.0), (-45.0, 60.0), (-70.0, 70.0)],
        j => match j.split_once('_') {
            Some(("L", part)) => left(part),
            Some(("R", part)) => mirror(left(part)),
            _ => [(0.0, 0.0); 3],
        },
    }
}

/// A motion of independent random in-limit poses on the default skeleton,
/// in centimetres, with a random root path.
fn random_motion(frames: usize, seed: u64) -> Motion {
    let s = vbhas16_skeleton(1.75, Unit::Cm).unwrap();
    let mut m = Motion::zeros(s, 1.0 / 30.0, frames);
    let n = m.skeleton.channel_count();
    let mut rng = Rng(seed);
    for k in 0..frames {
        for j in m.skeleton.joints.clone() {
            if j.end_site {
                continue;
            }
            let mut c = j.first_channel;
            if j.parent.is_none() {
                for _ in 0..3 {
                    m.values[k * n + c] = rng.uniform(-200.0, 200.0);
                    c += 1;
                }
            }
            for (lo, hi) in limits(&j.name) {
                m.values[k * n + c] = rng.uniform(lo, hi);
                c += 1;
            }
        }
    }
    m
}

#[test]
fn u_bvh_1_random_in_limit_poses_are_reproduced() {
    let truth = random_motion(200, 7);
    let want = joints16(&truth);
    let positions = positions16(&truth);
    let fit = fit_vbhas16_report(&truth.skeleton, &positions, truth.frame_time).unwrap();
    let got = joints16(&fit.motion);
    let worst = worst_distance(&positions, &positions16(&fit.motion));
    assert!(worst < 1e-6, "FK error {worst} m");
    assert!(fit.max_error_m < 1e-6, "reported {} m", fit.max_error_m);
    assert!((fit.max_error_m - worst).abs() < 1e-12, "report = measure");
    // The trunk's triangles fix Root and Chest completely, twist included.
    for (k, (g, w)) in got.iter().zip(&want).enumerate() {
        for j in [0, 3] {
            let a = angle(g[j].1, w[j].1);
            assert!(a < 1e-9, "frame {k} {}: {a} rad", VBHAS16_JOINTS[j]);
        }
    }
    assert_eq!(fit.motion.frame_time, truth.frame_time);
    assert_eq!(fit.motion.skeleton, truth.skeleton);
}

/// FK positions of a CMU clip retargeted onto vbhas16 (exactly reachable by
/// its skeleton), fitted and checked three ways.
/// `first`: the first frame of real motion (CMU BVH conversions open with a
/// T-pose frame).
fn check_real_clip(rel: &str, first: usize) {
    let source = read_bvh(&fixture(rel), BvhReadOptions::default()).unwrap();
    let truth = retarget_vbhas16(&source, None).unwrap();
    let want = joints16(&truth);
    let positions = positions16(&truth);
    let fit = fit_vbhas16(&truth.skeleton, &positions, truth.frame_time).unwrap();
    let worst = worst_distance(&positions, &positions16(&fit));
    eprintln!("{rel}: {} frames, FK error {worst:.2e} m", positions.len());
    assert!(worst < 1e-6, "{rel}: FK error {worst} m");

    // Root and Chest rotations are the retarget's own, twist included.
    let got = joints16(&fit);
    for (k, (g, w)) in got.iter().zip(&want).enumerate() {
        for j in [0, 3] {
            let a = angle(g[j].1, w[j].1);
            assert!(a < 1e-9, "{rel} frame {k} {}: {a} rad", VBHAS16_JOINTS[j]);
        }
    }

    // Through BVH text (the writer's rounding) and back: within 1 mm.
    let unit = fit.skeleton.unit;
    let back = parse_bvh(&bvh_bytes(&fit), BvhReadOptions { unit: Some(unit) }).unwrap();
    let worst_bvh = worst_distance(&positions, &positions16(&back));
    eprintln!("{rel}: after BVH text {worst_bvh:.2e} m");
    assert!(
        worst_bvh < 1e-3,
        "{rel}: BVH round trip error {worst_bvh} m"
    );

    // Unwrapped channels: no ±180° or 360° jumps between frames.
    let step = largest_euler_step(&fit);
    eprintln!("{rel}: largest Euler step {step:.1}°");
    assert!(
        step < 180.0,
        "{rel}: a channel jumps {step}° between frames"
    );
    // No flips: no joint turns faster than the retargeted source's fastest
    // joint (a zero-twist fit only removes turning).
    let (turn, source_turn) = (largest_turn(&fit, first), largest_turn(&truth, first));
    eprintln!("{rel}: largest turn per frame {turn:.1}° (source {source_turn:.1}°)");
    assert!(
        turn <= source_turn,
        "{rel}: a joint turns {turn}° in a frame"
    );
}

#[test]
fn cmu_131_01_retargeted_is_reproduced() {
    check_real_clip("cmu-misc/131_01.bvh", 0);
}

#[test]
fn cmu_01_01_retargeted_is_reproduced() {
    check_real_clip("cmu-misc/01_01.bvh", 1);
}

#[test]
fn noisy_positions_keep_bone_lengths_and_continuity() {
    let source = read_bvh(&fixture("cmu-misc/131_01.bvh"), BvhReadOptions::default()).unwrap();
    let truth = retarget_vbhas16(&source.slice(0, 400).unwrap(), None).unwrap();
    let clean = positions16(&truth);
    let mut rng = Rng(11);
    let sigma = 0.005;
    // Uniform noise of standard deviation 5 mm per axis.
    let half = sigma * 3f64.sqrt();
    let noisy: Vec<[DVec3; 16]> = clean
        .iter()
        .map(|f| {
            f.map(|p| {
                p + DVec3::new(
                    rng.uniform(-half, half),
                    rng.uniform(-half, half),
                    rng.uniform(-half, half),
                )
            })
        })
        .collect();
    let fit = fit_vbhas16_report(&truth.skeleton, &noisy, truth.frame_time).unwrap();
    let fitted = positions16(&fit.motion);

    // Bone lengths are the skeleton's in every frame.
    let scale = truth.skeleton.unit.metres();
    let node = nodes(&truth.skeleton);
    for f in &fitted {
        for (j, p) in VBHAS16_PARENTS.iter().enumerate() {
            let Some(p) = *p else { continue };
            let rest = truth.skeleton.joints[node[j]].offset.length() * scale;
            let d = (f[j] - f[p]).length();
            assert!(
                (d - rest).abs() < 1e-9,
                "{}: {d} m vs {rest} m",
                VBHAS16_JOINTS[j]
            );
        }
    }

    // The report is the error against the noisy input, which it measures.
    let n = noisy.len() as f64 * 16.0;
    let mean: f64 = noisy
        .iter()
        .zip(&fitted)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (*p - *q).length()))
        .sum::<f64>()
        / n;
    assert!((fit.mean_error_m - mean).abs() < 1e-12);
    assert!((fit.max_error_m - worst_distance(&noisy, &fitted)).abs() < 1e-12);
    // The fit keeps bone directions and rest lengths, so errors add up down
    // each chain (measured: 10.4 mm mean, 29 mm worst at an ankle, against
    // 8 mm mean noise); both stay within a few noise widths.
    let to_truth: f64 = clean
        .iter()
        .zip(&fitted)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (*p - *q).length()))
        .sum::<f64>()
        / n;
    eprintln!(
        "noisy 131_01: mean error {:.2} mm to input (max {:.2} mm, frame {} {}), {:.2} mm to truth",
        fit.mean_error_m * 1e3,
        fit.max_error_m * 1e3,
        fit.worst_frame,
        fit.worst_joint,
        to_truth * 1e3
    );
    assert!(fit.mean_error_m < 3.0 * sigma, "{} m", fit.mean_error_m);
    assert!(to_truth < 3.0 * sigma, "{to_truth} m");

    let step = largest_euler_step(&fit.motion);
    let clean_step =
        largest_euler_step(&fit_vbhas16(&truth.skeleton, &clean, truth.frame_time).unwrap());
    eprintln!("noisy 131_01: largest Euler step {step:.1}° (clean {clean_step:.1}°)");
    assert!(step < 180.0, "a channel jumps {step}°");
    let clean_fit = fit_vbhas16(&truth.skeleton, &clean, truth.frame_time).unwrap();
    let (turn, clean_turn) = (largest_turn(&fit.motion, 0), largest_turn(&clean_fit, 0));
    eprintln!("noisy 131_01: largest turn per frame {turn:.1}° (clean {clean_turn:.1}°)");
    // Per-frame noise turns the pelvis by up to ~15° between frames (5 mm on
    // the hips' 55 mm lever, at 120 fps, unsmoothed); a flip would turn a
    // joint by ~180°.
    assert!(turn < 45.0, "a joint turns {turn}° in one frame");
}

#[test]
fn bad_inputs_are_refused_with_their_place() {
    let s = vbhas16_skeleton(1.75, Unit::Cm).unwrap();
    let truth = random_motion(3, 1);
    let mut p = positions16(&truth);
    let e = fit_vbhas16(&s, &[], 1.0 / 30.0).unwrap_err().to_string();
    assert!(e.contains("no frames"), "{e}");
    let e = fit_vbhas16(&s, &p, 0.0).unwrap_err().to_string();
    assert!(e.contains("frame time"), "{e}");
    p[2][12].y = f64::NAN;
    let e = fit_vbhas16(&s, &p, 1.0 / 30.0).unwrap_err().to_string();
    assert_eq!(e, "frame 2: position of 'L_Elbow' is not finite");
    p[2][12].y = f64::INFINITY;
    assert!(fit_vbhas16(&s, &p, 1.0 / 30.0).is_err());
    let p = positions16(&truth);

    // A CMU skeleton is not vbhas16 until retargeted: the error names the
    // missing joints.
    let cmu = read_bvh(&fixture("cmu-misc/01_01.bvh"), BvhReadOptions::default()).unwrap();
    let e = fit_vbhas16(&cmu.skeleton, &p, 1.0 / 30.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("not a vbhas16 skeleton") && e.contains("L_Knee"),
        "{e}"
    );

    // The right names in the wrong tree.
    let mut wrong = s.clone();
    let (knee, hip) = (
        wrong.index_of("L_Knee").unwrap(),
        wrong.index_of("R_Hip").unwrap(),
    );
    wrong.joints[knee].parent = Some(hip);
    let e = fit_vbhas16(&wrong, &p, 1.0 / 30.0).unwrap_err().to_string();
    assert!(
        e.contains("'L_Knee' hangs from R_Hip, expected L_Hip"),
        "{e}"
    );

    // A root without position channels cannot carry the root path.
    let mut fixed = s.clone();
    let root = fixed.index_of("Root").unwrap();
    fixed.joints[root].channels.drain(0..3);
    let fixed = Skeleton::new(fixed.joints, Unit::Cm).unwrap();
    let e = fit_vbhas16(&fixed, &p, 1.0 / 30.0).unwrap_err().to_string();
    assert!(e.contains("position channels"), "{e}");
}
