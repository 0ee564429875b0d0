//! Bad BVH input: every case is an error with a place, never a panic or a
//! huge allocation.

use proptest::prelude::*;
use std::path::PathBuf;
use vbhas_motion::{parse_bvh, read_bvh, BvhReadOptions, MotionError};

fn walk01() -> Vec<u8> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/fk-oracle/walk01.bvh");
    std::fs::read(p).unwrap()
}

const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\tJOINT Leg\n\t{\n\t\tOFFSET 0 -40 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 -40 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.04\n0 90 0 0 0 0 0 0 0\n1 90 0 0 0 0 10 0 0\n";

/// The error, which must be a syntax error: its line, column and message.
fn syntax(text: &[u8]) -> (usize, usize, String) {
    match parse_bvh(text, BvhReadOptions::default()) {
        Err(MotionError::Syntax {
            line,
            column,
            message,
        }) => (line, column, message),
        other => panic!("expected a syntax error, got {other:?}"),
    }
}

#[test]
fn the_small_file_is_fine() {
    let m = parse_bvh(SMALL.as_bytes(), BvhReadOptions::default()).unwrap();
    assert_eq!(m.frames(), 2);
    assert_eq!(m.skeleton.joints.len(), 3);
}

#[test]
fn format_variants_real_files_use() {
    // CRLF, no trailing newline, blank lines in the frames, exponents,
    // `Frame Time` without a leading zero, 6 channels on a non-root joint.
    let crlf = SMALL.replace('\n', "\r\n");
    assert_eq!(
        parse_bvh(crlf.trim_end().as_bytes(), Default::default())
            .unwrap()
            .frames(),
        2
    );
    let blank = SMALL.replace("0 0 0\n1 90", "0 0 0\n\n   \n1 90");
    assert_eq!(
        parse_bvh(blank.as_bytes(), Default::default())
            .unwrap()
            .frames(),
        2
    );
    let expo = SMALL.replace("1 90 0 0 0 0 10", "1e0 9.0E+1 0 0 0 0 1.0e1");
    let m = parse_bvh(expo.as_bytes(), Default::default()).unwrap();
    assert_eq!(m.frame(1)[0..2], [1.0, 90.0]);
    assert_eq!(m.frame(1)[6], 10.0);
    let dot = SMALL.replace("0.04", ".04");
    assert_eq!(
        parse_bvh(dot.as_bytes(), Default::default())
            .unwrap()
            .frame_time,
        0.04
    );
    let six = SMALL
        .replace(
            "CHANNELS 3 Zrotation",
            "CHANNELS 6 Xposition Yposition Zposition Zrotation",
        )
        .replace("0 90 0 0 0 0 0 0 0\n", "0 90 0 0 0 0 0 -40 0 0 0 0\n")
        .replace("1 90 0 0 0 0 10 0 0\n", "1 90 0 0 0 0 0 -40 0 10 0 0\n");
    let m = parse_bvh(six.as_bytes(), Default::default()).unwrap();
    assert_eq!(m.skeleton.channel_count(), 12);
}

#[test]
fn truncated_files_say_how_many_frames_were_found() {
    let full = walk01();
    let (_, _, msg) = syntax(&full[..full.len() - 3000]);
    assert!(msg.contains("frame"), "{msg}");
    // Cut inside the hierarchy.
    let cut = full
        .windows(14)
        .position(|w| w == b"JOINT RightLeg")
        .unwrap()
        + 5;
    let (line, _, msg) = syntax(&full[..cut]);
    assert!(line == 10 && msg.contains("end of file"), "{line}: {msg}");
    // Cut after the header: no frames at all.
    let header_end = SMALL.find("0 90").unwrap();
    let (_, _, msg) = syntax(&SMALL.as_bytes()[..header_end]);
    assert!(msg.contains("0 of the 2 frames"), "{msg}");
}

#[test]
fn wrong_value_counts_name_frame_line_and_column() {
    let few = SMALL.replace("1 90 0 0 0 0 10 0 0", "1 90 0 0 0 0 10 0");
    let (line, col, msg) = syntax(few.as_bytes());
    assert_eq!((line, col), (20, 1));
    assert_eq!(msg, "frame 1: expected 9 values, found 8");
    let many = SMALL.replace("1 90 0 0 0 0 10 0 0", "1 90 0 0 0 0 10 0 0 7");
    let (line, col, msg) = syntax(many.as_bytes());
    assert_eq!((line, col), (20, 21));
    assert!(msg.contains("found more"), "{msg}");
    let extra = format!("{SMALL}2 90 0 0 0 0 0 0 0\n");
    let (line, _, msg) = syntax(extra.as_bytes());
    assert_eq!(line, 21);
    assert!(msg.contains("more frames than the 2"), "{msg}");
}

#[test]
fn non_finite_and_non_numbers_are_located() {
    for bad in ["nan", "NaN", "inf", "-inf", "1e999", "abc", "1.2.3", "0x10"] {
        let text = SMALL.replace("1 90 0 0 0 0 10 0 0", &format!("1 90 0 {bad} 0 0 10 0 0"));
        let (line, col, msg) = syntax(text.as_bytes());
        assert_eq!((line, col), (20, 8), "{bad}: {msg}");
        assert!(msg.starts_with("frame 1: expected a"), "{bad}: {msg}");
    }
    let text = SMALL.replace(
        "OFFSET 0 -40 0\n\t\tCHANNELS",
        "OFFSET 0 nan 0\n\t\tCHANNELS",
    );
    let (line, col, _) = syntax(text.as_bytes());
    assert_eq!((line, col), (8, 12));
}

#[test]
fn hierarchy_mistakes_are_located() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "CHANNELS 3 Zrotation Xrotation",
            "CHANNELS 3 Zrotation Wrotation",
            "channel names",
        ),
        (
            "CHANNELS 3 Zrotation",
            "CHANNELS x Zrotation",
            "channel count",
        ),
        ("JOINT Leg", "BONE Leg", "expected JOINT, End Site or '}'"),
        ("HIERARCHY", "HIERARCHX", "expected HIERARCHY"),
        ("MOTION", "MOTOIN", "expected MOTION"),
        ("Frames: 2", "Frames: two", "frame count"),
        (
            "Frame Time: 0.04",
            "Frame Time: 0",
            "frame time must be positive",
        ),
        (
            "Frame Time: 0.04",
            "Frame Time: -1",
            "frame time must be positive",
        ),
        ("JOINT Leg", "JOINT Hips", "used twice"),
    ];
    for (from, to, want) in cases {
        let text = SMALL.replacen(from, to, 1);
        let (line, col, msg) = syntax(text.as_bytes());
        assert!(msg.contains(want), "{to}: {msg}");
        assert!(line >= 1 && col >= 1);
    }
}

#[test]
fn empty_and_binary_files() {
    let (line, col, msg) = syntax(b"");
    assert_eq!((line, col), (1, 1));
    assert!(msg.contains("expected HIERARCHY"), "{msg}");
    let garbage: Vec<u8> = (0..4096u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    syntax(&garbage);
}

#[test]
fn a_huge_frame_claim_allocates_nothing_large() {
    // 2 billion frames claimed in a few hundred bytes: a quick, clear error.
    let text = SMALL.replace("Frames: 2", "Frames: 2000000000");
    let (_, _, msg) = syntax(text.as_bytes());
    assert!(msg.contains("2 of the 2000000000 frames"), "{msg}");
}

#[test]
fn errors_from_files_name_the_file() {
    let dir = tempfile_dir();
    let path = dir.join("broken.bvh");
    std::fs::write(&path, &walk01()[..500]).unwrap();
    let e = read_bvh(&path, BvhReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&path.display().to_string()) && e.contains("line "),
        "{e}"
    );
    let missing = dir.join("missing.bvh");
    let e = read_bvh(&missing, BvhReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.bvh"), "{e}");
}

fn tempfile_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("vbhas-bvh-bad-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let _ = parse_bvh(&bytes, BvhReadOptions::default());
    }

    #[test]
    fn mutated_files_never_panic(
        cut in 0usize..SMALL.len(),
        flips in proptest::collection::vec((0usize..SMALL.len(), any::<u8>()), 0..6),
    ) {
        let mut b = SMALL.as_bytes().to_vec();
        for (i, v) in flips {
            b[i] = v;
        }
        let _ = parse_bvh(&b, BvhReadOptions::default());
        let _ = parse_bvh(&b[..cut], BvhReadOptions::default());
    }

    #[test]
    fn generated_motions_round_trip(
        values in proptest::collection::vec(-1e6f64..1e6, 9 * 3),
        time in 1e-4f64..1.0,
    ) {
        let mut text = SMALL.replace("Frames: 2", "Frames: 3").replace("0.04", &vbhas_motion::format_f64(time));
        let cut = text.find("0 90 0").unwrap();
        text.truncate(cut);
        for row in values.chunks(9) {
            let line: Vec<String> = row.iter().map(|v| vbhas_motion::format_f64(*v)).collect();
            text.push_str(&line.join("\t"));
            text.push('\n');
        }
        let m = parse_bvh(text.as_bytes(), BvhReadOptions::default()).unwrap();
        prop_assert_eq!(&m.values, &values);
        let again = parse_bvh(&vbhas_motion::bvh_bytes(&m), BvhReadOptions::default()).unwrap();
        prop_assert_eq!(again, m);
    }
}
