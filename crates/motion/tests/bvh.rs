//! BVH reading, writing and FK against real files and an independent oracle.

use std::path::PathBuf;
use vbhas_motion::{bvh_bytes, fk_all, parse_bvh, read_bvh, BvhReadOptions, Unit};

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

fn all_bvh_fixtures() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for dir in ["cmu-misc", "fk-oracle", "style-xia"] {
        for e in std::fs::read_dir(fixture(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "bvh") {
                out.push(p);
            }
        }
    }
    out.sort();
    assert!(
        out.len() >= 14,
        "expected the shipped BVH fixtures, found {}",
        out.len()
    );
    out
}

#[test]
fn fk_matches_the_bvh_toolbox_oracle() {
    let m = read_bvh(&fixture("fk-oracle/walk01.bvh"), BvhReadOptions::default()).unwrap();
    assert_eq!(m.frames(), 101);
    assert_eq!(m.skeleton.unit, Unit::Cm);
    let csv = std::fs::read_to_string(fixture("fk-oracle/walk01_pos.csv")).unwrap();
    let mut rows = csv.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').map(str::trim).collect();
    let world = fk_all(&m);
    let nodes = m.skeleton.joints.len();
    let scale = m.skeleton.unit.metres();
    let mut worst = 0.0f64;
    let mut checked = 0;
    let mut frames = 0;
    for (k, row) in rows.enumerate() {
        let vals: Vec<f64> = row.split(',').map(|v| v.trim().parse().unwrap()).collect();
        assert!((vals[0] - k as f64 * m.frame_time).abs() < 1e-4);
        for (col, name) in header.iter().enumerate().skip(1) {
            let (joint, axis) = name.rsplit_once('.').unwrap();
            let j = m
                .skeleton
                .index_of(joint)
                .unwrap_or_else(|| panic!("no node {joint}"));
            let a = match axis {
                "x" => 0,
                "y" => 1,
                _ => 2,
            };
            let ours = world[k * nodes + j].position[a] / scale;
            worst = worst.max((ours - vals[col]).abs());
            checked += 1;
        }
        frames += 1;
    }
    assert_eq!(frames, 101);
    // Every joint and end site, three coordinates each.
    assert_eq!(checked, 101 * nodes * 3);
    assert!(
        worst < 1e-4,
        "largest deviation from the oracle: {worst} cm"
    );
    eprintln!("walk01 FK: largest deviation from the oracle {worst:.3e} cm");
}

#[test]
fn every_fixture_round_trips_losslessly() {
    for path in all_bvh_fixtures() {
        let m = read_bvh(&path, BvhReadOptions::default()).unwrap();
        let text = bvh_bytes(&m);
        let back = parse_bvh(
            &text,
            BvhReadOptions {
                unit: Some(m.skeleton.unit),
            },
        )
        .unwrap_or_else(|e| panic!("{}: rewritten file does not parse: {e}", path.display()));
        assert_eq!(
            back.skeleton.joints,
            m.skeleton.joints,
            "{}",
            path.display()
        );
        assert_eq!(back.frame_time.to_bits(), m.frame_time.to_bits());
        assert_eq!(back.values.len(), m.values.len());
        for (a, b) in back.values.iter().zip(&m.values) {
            assert_eq!(a.to_bits(), b.to_bits(), "{}", path.display());
        }
        // Writing is a fixed point after one pass.
        assert_eq!(bvh_bytes(&back), text, "{}", path.display());
    }
}

#[test]
fn sinusoidal_numbers_are_exact() {
    let raw = std::fs::read_to_string(fixture("cmu-misc/sinusoidal.bvh")).unwrap();
    let m = parse_bvh(raw.as_bytes(), BvhReadOptions::default()).unwrap();
    assert_eq!(m.frames(), 120);
    assert_eq!(m.frame_time, 0.016666666666666666);
    let written = String::from_utf8(bvh_bytes(&m)).unwrap();
    // Every number of the original, in order, equals the written one.
    let numbers = |s: &str| -> Vec<f64> {
        s.split_whitespace()
            .filter_map(|t| t.parse::<f64>().ok())
            .collect()
    };
    let (a, b) = (numbers(&raw), numbers(&written));
    assert_eq!(a.len(), b.len());
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    // Channel 9 (child2's first rotation) is the file's triangle wave:
    // −90° rising 1° a frame to −45° at frame 45, back to −90° at 90, rising again.
    for k in 0..120i32 {
        let tri = if k <= 45 {
            k
        } else if k <= 90 {
            90 - k
        } else {
            k - 90
        };
        assert_eq!(m.frame(k as usize)[9], f64::from(tri - 90), "frame {k}");
    }
}

#[test]
fn cgspeed_frame_time_without_leading_zero() {
    let m = read_bvh(&fixture("cmu-misc/01_01.bvh"), BvhReadOptions::default()).unwrap();
    assert_eq!(m.frames(), 2752);
    assert_eq!(m.frame_time, 0.0083333);
    assert_eq!(m.skeleton.unit, Unit::Cmu);
    assert_eq!(m.skeleton.joints.iter().filter(|j| !j.end_site).count(), 31);
}
