//! ASF/AMC reading against CMU's own files and the cgspeed BVH conversion of
//! the same take, plus bad and random input.

use glam::DVec3;
use proptest::prelude::*;
use std::path::PathBuf;
use vbhas_motion::{
    fk_all, parse_amc, parse_asf, read_asf, read_asf_amc, read_bvh, AsfReadOptions, BvhReadOptions,
    Motion, MotionError, Unit, WorldTransform,
};

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

/// How a cgspeed joint relates to the ASF skeleton: the ASF joint (a bone's
/// start, or an end site) at the same place, less the world vectors of the
/// ASF bones the conversion collapsed to zero length on the way there.
/// cgspeed's `Neck` and `LeftShoulder` sit at `Spine1` (offset 0), i.e. it
/// drops `thorax`'s length; `LeftFingerBase` and `LThumb` sit at `LeftHand`,
/// dropping `lwrist`'s (and the same on the right).
const SHARED: &[(&str, &str, &[&str])] = &[
    ("Hips", "root", &[]),
    ("LHipJoint", "lhipjoint", &[]),
    ("LeftUpLeg", "lfemur", &[]),
    ("LeftLeg", "ltibia", &[]),
    ("LeftFoot", "lfoot", &[]),
    ("LeftToeBase", "ltoes", &[]),
    ("LeftToeBase_End", "ltoes_End", &[]),
    ("RHipJoint", "rhipjoint", &[]),
    ("RightUpLeg", "rfemur", &[]),
    ("RightLeg", "rtibia", &[]),
    ("RightFoot", "rfoot", &[]),
    ("RightToeBase", "rtoes", &[]),
    ("RightToeBase_End", "rtoes_End", &[]),
    ("LowerBack", "lowerback", &[]),
    ("Spine", "upperback", &[]),
    ("Spine1", "thorax", &[]),
    ("Neck", "lowerneck", &["thorax"]),
    ("Neck1", "upperneck", &["thorax"]),
    ("Head", "head", &["thorax"]),
    ("Head_End", "head_End", &["thorax"]),
    ("LeftShoulder", "lclavicle", &["thorax"]),
    ("LeftArm", "lhumerus", &["thorax"]),
    ("LeftForeArm", "lradius", &["thorax"]),
    ("LeftHand", "lwrist", &["thorax"]),
    ("LeftFingerBase", "lhand", &["thorax", "lwrist"]),
    ("LFingers", "lfingers", &["thorax", "lwrist"]),
    ("LFingers_End", "lfingers_End", &["thorax", "lwrist"]),
    ("LThumb", "lthumb", &["thorax", "lwrist"]),
    ("LThumb_End", "lthumb_End", &["thorax", "lwrist"]),
    ("RightShoulder", "rclavicle", &["thorax"]),
    ("RightArm", "rhumerus", &["thorax"]),
    ("RightForeArm", "rradius", &["thorax"]),
    ("RightHand", "rwrist", &["thorax"]),
    ("RightFingerBase", "rhand", &["thorax", "rwrist"]),
    ("RFingers", "rfingers", &["thorax", "rwrist"]),
    ("RFingers_End", "rfingers_End", &["thorax", "rwrist"]),
    ("RThumb", "rthumb", &["thorax", "rwrist"]),
    ("RThumb_End", "rthumb_End", &["thorax", "rwrist"]),
];

/// World position (m) of ASF bone `name`'s tip − its start at frame `k`.
fn bone_vector(m: &Motion, w: &[WorldTransform], k: usize, name: &str) -> DVec3 {
    let sk = &m.skeleton;
    let n = sk.joints.len();
    let start = sk.index_of(name).unwrap();
    let tip = sk.children(start).next().unwrap();
    w[k * n + tip].position - w[k * n + start].position
}

/// The largest distance (m) over every frame and shared joint, and where,
/// with ASF motion frame k compared to BVH frame k + shift.
fn worst_deviation(amc: &Motion, bvh: &Motion, shift: usize) -> (f64, usize, &'static str) {
    let (wa, wb) = (fk_all(amc), fk_all(bvh));
    let (na, nb) = (amc.skeleton.joints.len(), bvh.skeleton.joints.len());
    let mut worst = (0.0, 0, "");
    for k in 0..amc.frames().min(bvh.frames() - shift) {
        for &(b, a, collapsed) in SHARED {
            let ja = amc
                .skeleton
                .index_of(a)
                .unwrap_or_else(|| panic!("no ASF joint {a}"));
            let jb = bvh
                .skeleton
                .index_of(b)
                .unwrap_or_else(|| panic!("no BVH joint {b}"));
            let mut p = wa[k * na + ja].position;
            for c in collapsed {
                p -= bone_vector(amc, &wa, k, c);
            }
            let d = (p - wb[(k + shift) * nb + jb].position).length();
            if d > worst.0 {
                worst = (d, k, b);
            }
        }
    }
    worst
}

fn read_01_01() -> Motion {
    read_asf_amc(
        &fixture("cmu-misc/01.asf"),
        &fixture("cmu-misc/01_01.amc"),
        AsfReadOptions::default(),
    )
    .unwrap()
}

#[test]
fn amc_matches_the_cgspeed_bvh_of_the_same_take() {
    let amc = read_01_01();
    let bvh = read_bvh(
        &fixture("cmu-misc/01_01.bvh"),
        BvhReadOptions {
            unit: Some(Unit::Cmu),
        },
    )
    .unwrap();
    assert_eq!(amc.frames(), 2751);
    assert_eq!(bvh.frames(), 2752);
    assert_eq!(amc.skeleton.unit, Unit::Cmu);
    assert!((amc.fps() - 120.0).abs() < 1e-9);
    let height = amc.skeleton.rest_height() * amc.skeleton.unit.metres();
    assert!((1.5..2.0).contains(&height), "height {height} m");
    // BVH frame 0 is the added T-pose; AMC file frame k (1-based), which is
    // motion frame k − 1, is BVH frame k.
    let (worst, k, joint) = worst_deviation(&amc, &bvh, 1);
    eprintln!(
        "01_01 AMC vs cgspeed BVH: worst {:.3} mm ({:.4} % of {height:.3} m) at {joint}, motion frame {k}",
        worst * 1000.0,
        100.0 * worst / height
    );
    assert!(
        worst < 0.005 * height,
        "worst {worst} m at {joint}, frame {k}"
    );
    // The other alignment is clearly wrong.
    let (off, _, _) = worst_deviation(&amc, &bvh, 0);
    assert!(off > 0.02 * height, "shift 0 gives {off} m");
}

#[test]
fn other_subjects_parse_with_plausible_heights() {
    for (asf, amc, frames) in [
        ("cmu-misc/11.asf", "cmu-misc/11_01.amc", 597),
        ("cmu86/86.asf", "cmu86/86_01.amc", 4579),
        ("cmu86/86.asf", "cmu86/86_09.amc", 4794),
    ] {
        let m = read_asf_amc(&fixture(asf), &fixture(amc), AsfReadOptions::default()).unwrap();
        assert_eq!(m.frames(), frames, "{amc}");
        let height = m.skeleton.rest_height() * m.skeleton.unit.metres();
        assert!((1.5..2.0).contains(&height), "{asf}: height {height} m");
        // Metres as a label: numbers unchanged, read as metres.
        let metres = read_asf_amc(
            &fixture(asf),
            &fixture(amc),
            AsfReadOptions {
                unit: Some(Unit::M),
                fps: Some(60.0),
            },
        )
        .unwrap();
        assert_eq!(metres.values, m.values);
        assert_eq!(metres.skeleton.unit, Unit::M);
        assert!((metres.frame_time - 1.0 / 60.0).abs() < 1e-15);
    }
}

#[test]
fn root_values_are_kept_exactly() {
    let m = read_01_01();
    // First AMC frame: `root 9.37216 17.8693 -17.3198 -2.01677 -7.59696 -3.23164`.
    assert_eq!(&m.frame(0)[..3], &[9.37216, 17.8693, -17.3198]);
    // Root rotation channels are Z Y X = the AMC's rz ry rx.
    for (got, want) in m.frame(0)[3..6].iter().zip([-3.23164, -7.59696, -2.01677]) {
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }
}

#[test]
fn errors_name_the_file() {
    let dir = std::env::temp_dir().join(format!("vbhas-asf-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let amc = dir.join("bad.amc");
    std::fs::write(&amc, b":DEGREES\n1\nroot 1 2 3\n").unwrap();
    let e = read_asf_amc(&fixture("cmu-misc/01.asf"), &amc, AsfReadOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("bad.amc: line 3, column 11"), "{msg}");
    let asf = dir.join("bad.asf");
    std::fs::write(&asf, b":root\n  axis XYW\n").unwrap();
    let msg = read_asf(&asf).unwrap_err().to_string();
    assert!(msg.contains("bad.asf: line 2, column 8"), "{msg}");
    let msg = read_asf_amc(&dir.join("missing.asf"), &amc, AsfReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("missing.asf"), "{msg}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_inputs_are_errors_with_a_place() {
    let asf_text = std::fs::read(fixture("cmu-misc/01.asf")).unwrap();
    let asf = parse_asf(&asf_text).unwrap();
    let o = AsfReadOptions::default();
    let cases: &[(&[u8], &str)] = &[
        (b"", "no frames"),
        (b"1\nroot 1 2 3 4 5\n", "6 dofs, found 5"),
        (b"1\nlfemur 1 2 3 4\n", "3 dofs, found 4"),
        (b"1\nlfemur 1 nan 3\n", "finite"),
        (b"1\nlfemur 1 -inf 3\n", "finite"),
        (b"1\nlfemur 1 x 3\n", "expected a number"),
        (b"1\nlelbow 1\n", "'lelbow'"),
        (b"\x89PNG\r\n\x1a\n\x00\x00", "neither a bone"),
        (b"1\nroot 1 2 3 4 5 6\n:DEGREES\n", "after the first frame"),
    ];
    for (text, want) in cases {
        match parse_amc(&asf, text, o) {
            Err(MotionError::Syntax { message, .. }) => {
                assert!(message.contains(want), "{message:?} lacks {want:?}")
            }
            other => panic!(
                "{:?}: expected a syntax error, got {other:?}",
                String::from_utf8_lossy(text)
            ),
        }
    }
    let s = String::from_utf8(asf_text).unwrap();
    let asf_cases: Vec<(String, &str)> = vec![
        (s[..s.len() / 2].to_string(), "truncated"),
        (
            s[..s.find(":hierarchy").unwrap()].to_string(),
            "no ':hierarchy'",
        ),
        (
            s.replace("lhumerus lradius", "lhumerus lelbow"),
            "'lelbow', which is not a bone",
        ),
        (s.replace("lfemur ltibia", "ltoes ltibia"), "cycle"),
        (
            s.replace("rfemur rtibia", "rtibia rtibia"),
            "its own parent",
        ),
        (
            s.replace("ltibia lfoot", "ltibia lfoot lfemur"),
            "second parent",
        ),
        (s.replace("length 7.1578", "length inf"), "finite"),
        (s.replace("dof rx ry rz", "dof rx rq rz"), "'rq'"),
        (s.replace("name lfemur", "name rfemur"), "used twice"),
        (s.replace("angle deg", "angle grad"), "'deg' or 'rad'"),
        ("\u{0}\u{1}binary\u{7f}".to_string(), "section"),
    ];
    for (text, want) in &asf_cases {
        match parse_asf(text.as_bytes()) {
            Err(MotionError::Syntax {
                line,
                column,
                message,
            }) => {
                assert!(line >= 1 && column >= 1);
                assert!(message.contains(want), "{message:?} lacks {want:?}")
            }
            other => panic!("expected a syntax error containing {want:?}, got {other:?}"),
        }
    }
    // An unknown section is skipped; an unknown field in a bone is not.
    assert!(parse_asf(s.replace(":root", ":skin\n  mesh.obj\n:root").as_bytes()).is_ok());
    assert!(parse_asf(s.replace("id 2", "id 2\n  colour red").as_bytes()).is_err());
}

/// The first `frames` frames of 01_01.amc, header included.
fn amc_head(frames: usize) -> Vec<u8> {
    let text = std::fs::read_to_string(fixture("cmu-misc/01_01.amc")).unwrap();
    let cut = text.find(&format!("\r\n{}\r\n", frames + 1)).unwrap();
    text.as_bytes()[..cut + 2].to_vec()
}

fn mutate(mut v: Vec<u8>, cut: usize, flips: &[(usize, u8)]) -> Vec<u8> {
    for &(at, byte) in flips {
        if !v.is_empty() {
            let i = at % v.len();
            v[i] = byte;
        }
    }
    v.truncate(cut % (v.len() + 1));
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = parse_asf(&bytes);
        let asf = parse_asf(&std::fs::read(fixture("cmu-misc/01.asf")).unwrap()).unwrap();
        let _ = parse_amc(&asf, &bytes, AsfReadOptions::default());
    }

    #[test]
    fn mutated_files_never_panic(
        cut in any::<usize>(),
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..6),
    ) {
        let asf_text = std::fs::read(fixture("cmu-misc/01.asf")).unwrap();
        let asf = parse_asf(&asf_text).unwrap();
        let amc = amc_head(20);
        let bad_asf = mutate(asf_text, cut, &flips);
        if let Ok(a) = parse_asf(&bad_asf) {
            let _ = parse_amc(&a, &amc, AsfReadOptions::default());
        }
        let bad_amc = mutate(amc, cut, &flips);
        if let Ok(m) = parse_amc(&asf, &bad_amc, AsfReadOptions::default()) {
            prop_assert!(m.frames() <= 20 + 1);
            prop_assert!(m.validate().is_ok());
        }
    }
}
