//! Retargeting real CMU skeletons onto vbhas16 by joint names.

use std::path::PathBuf;
use vbhas_motion::{
    bvh_bytes, parse_bvh, read_bvh, retarget_vbhas16, world_positions, BvhReadOptions, JointMap,
    VBHAS16_JOINTS,
};

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

/// Mean and worst distance (metres) between each vbhas16 joint and the source
/// joint it maps to, over all frames.
fn retarget_error(rel: &str, preset: &str) -> (f64, f64, f64) {
    let m = read_bvh(&fixture(rel), BvhReadOptions::default()).unwrap();
    let map = JointMap::detect(&m.skeleton).unwrap();
    assert_eq!(map.preset, preset, "{rel}");
    let r = retarget_vbhas16(&m, Some(&map)).unwrap();
    assert_eq!(r.frames(), m.frames());
    let (src, dst) = (world_positions(&m), world_positions(&r));
    let (ns, nd) = (m.skeleton.joints.len(), r.skeleton.joints.len());
    let (mut sum, mut worst, mut count) = (0.0, 0.0f64, 0);
    let mut per = [0.0f64; 16];
    for k in 0..m.frames() {
        for (j, name) in VBHAS16_JOINTS.iter().enumerate() {
            let d = r.skeleton.index_of(name).unwrap();
            let e = (dst[k * nd + d] - src[k * ns + map.nodes[j]]).length();
            sum += e;
            per[j] += e / m.frames() as f64;
            worst = worst.max(e);
            count += 1;
        }
    }
    eprintln!(
        "{rel} mean per joint, mm: {:?}",
        per.map(|x| (x * 1e3).round())
    );
    let height = m.skeleton.rest_height() * m.skeleton.unit.metres();
    // The output is a valid BVH that reads back.
    parse_bvh(&bvh_bytes(&r), BvhReadOptions::default()).unwrap();
    (sum / count as f64, worst, height)
}

#[test]
fn cmu_bvh_conventions_retarget_onto_the_source_joints() {
    for (rel, preset) in [
        ("cmu-misc/01_01.bvh", "motionbuilder"),
        ("fk-oracle/walk01.bvh", "motionbuilder"),
        ("style-xia/angry_13_000.bvh", "motionbuilder"),
        ("cmu-misc/131_01.bvh", "3dsmax"),
    ] {
        let (mean, worst, height) = retarget_error(rel, preset);
        eprintln!(
            "{rel}: mean {:.1} mm, worst {:.1} mm, height {height:.2} m",
            mean * 1e3,
            worst * 1e3
        );
        // A rigid 16-joint skeleton cannot follow a bending spine or a
        // shrugging clavicle exactly; these bounds hold the fit to what it
        // reaches (7–25 mm mean on these clips).
        assert!(mean < 0.02 * height, "{rel}: mean error {mean} m");
        assert!(worst < 0.06 * height, "{rel}: worst error {worst} m");
    }
}
