//! Editing operations on real motions: resampling, slicing, unit changes.

use std::path::PathBuf;
use vbhas_motion::{read_bvh, world_positions, BvhReadOptions, Unit};

fn walk01() -> vbhas_motion::Motion {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/fk-oracle/walk01.bvh");
    read_bvh(&p, BvhReadOptions::default()).unwrap()
}

#[test]
fn doubling_the_rate_keeps_every_frame_and_interpolates_between() {
    let m = walk01();
    let r = m.resample(2.0 * m.fps()).unwrap();
    assert_eq!(r.frames(), 2 * m.frames() - 1);
    let (p, q) = (world_positions(&m), world_positions(&r));
    let nodes = m.skeleton.joints.len();
    for k in 0..m.frames() {
        assert_eq!(r.frame(2 * k), m.frame(k), "frame {k} is kept bit for bit");
    }
    // An in-between frame lies close to the midpoint of its neighbours (a
    // walk at 24 fps bends little within 1/48 s).
    for k in 0..m.frames() - 1 {
        for j in 0..nodes {
            let mid = (p[k * nodes + j] + p[(k + 1) * nodes + j]) * 0.5;
            let d = (q[(2 * k + 1) * nodes + j] - mid).length();
            assert!(d < 0.01, "frame {k}.5, node {j}: {d} m from the midpoint");
        }
    }
    // Euler tracks stay continuous: no channel jumps by more than 90°.
    let n = r.skeleton.channel_count();
    for k in 1..r.frames() {
        for c in 0..n {
            let jump = (r.values[k * n + c] - r.values[(k - 1) * n + c]).abs();
            assert!(jump < 90.0, "frame {k}, channel {c}: jump {jump}");
        }
    }
}

#[test]
fn halving_the_rate_takes_every_other_frame() {
    let m = walk01();
    let r = m.resample(m.fps() / 2.0).unwrap();
    assert_eq!(r.frames(), 51);
    for k in 0..r.frames() {
        assert_eq!(r.frame(k), m.frame(2 * k));
    }
    assert!(m.resample(0.0).is_err() && m.resample(f64::NAN).is_err());
}

#[test]
fn slices_are_half_open_and_checked() {
    let m = walk01();
    let s = m.slice(10, 20).unwrap();
    assert_eq!(s.frames(), 10);
    assert_eq!(s.frame(0), m.frame(10));
    assert_eq!(s.frame(9), m.frame(19));
    assert!(m.slice(5, 5).is_err() && m.slice(0, 102).is_err());
}

#[test]
fn unit_changes_move_nothing() {
    let m = walk01();
    let mm = m.with_unit(Unit::Mm);
    assert_eq!(mm.skeleton.unit, Unit::Mm);
    let (a, b) = (world_positions(&m), world_positions(&mm));
    assert!(a.iter().zip(&b).all(|(x, y)| (*x - *y).length() < 1e-12));
    // Offsets are 10× bigger numbers; rotations untouched.
    assert_eq!(
        mm.skeleton.joints[1].offset,
        m.skeleton.joints[1].offset * 10.0
    );
    assert_eq!(mm.frame(5)[3..6], m.frame(5)[3..6]);
}
