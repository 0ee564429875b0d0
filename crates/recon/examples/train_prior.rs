//! Learns the sequence solver's pose prior (`src/prior.rs`) from motion
//! capture that is none of the report's test clips (131_01, 131_03, 01_01,
//! 86_01): every frame at 30 fps, and its left–right mirror, of CMU 131_02
//! (walk), 86_09 (walks, jumps, punches, kicks), 11_01 (walk and turn),
//! bvh-toolbox's walk01 and the nine Xia style clips of `fixtures/`.
//!
//! Usage, from the repository root: `cargo run --release -p vbhas-recon
//! --example train_prior -- [COMPONENTS] [ITERATIONS]`, which writes
//! `crates/recon/data/pose_prior.json` (defaults 8 and 60).

use std::io::Write;
use vbhas_motion::{read_asf_amc, read_bvh, AsfReadOptions, BvhReadOptions};
use vbhas_recon::prior::{mirrored_pose, pose_features, PosePrior, PRIOR_DIM};
use vbhas_recon::synth::truth_of;

/// The training clips: (label, motion file, ASF where it is AMC).
const CLIPS: [(&str, &str, Option<&str>); 13] = [
    ("CMU 131_02", "fixtures/cmu-misc/131_02.bvh", None),
    (
        "CMU 86_09",
        "fixtures/cmu86/86_09.amc",
        Some("fixtures/cmu86/86.asf"),
    ),
    (
        "CMU 11_01",
        "fixtures/cmu-misc/11_01.amc",
        Some("fixtures/cmu-misc/11.asf"),
    ),
    ("bvh-toolbox walk01", "fixtures/fk-oracle/walk01.bvh", None),
    (
        "Xia angry_13_000",
        "fixtures/style-xia/angry_13_000.bvh",
        None,
    ),
    (
        "Xia depressed_13_000",
        "fixtures/style-xia/depressed_13_000.bvh",
        None,
    ),
    (
        "Xia depressed_18_000",
        "fixtures/style-xia/depressed_18_000.bvh",
        None,
    ),
    (
        "Xia neutral_01_000",
        "fixtures/style-xia/neutral_01_000.bvh",
        None,
    ),
    (
        "Xia neutral_16_000",
        "fixtures/style-xia/neutral_16_000.bvh",
        None,
    ),
    ("Xia old_13_000", "fixtures/style-xia/old_13_000.bvh", None),
    (
        "Xia sexy_01_000",
        "fixtures/style-xia/sexy_01_000.bvh",
        None,
    ),
    (
        "Xia sexy_01_001",
        "fixtures/style-xia/sexy_01_001.bvh",
        None,
    ),
    (
        "Xia strutting_01_000",
        "fixtures/style-xia/strutting_01_000.bvh",
        None,
    ),
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let k: usize = args.first().map_or(Ok(8), |s| s.parse())?;
    let iterations: usize = args.get(1).map_or(Ok(60), |s| s.parse())?;
    let mut samples: Vec<[f64; PRIOR_DIM]> = Vec::new();
    let mut trained_on = Vec::new();
    for (label, path, asf) in CLIPS {
        let motion = match asf {
            Some(asf) => read_asf_amc(asf.as_ref(), path.as_ref(), AsfReadOptions::default())?,
            None => read_bvh(path.as_ref(), BvhReadOptions::default())?,
        }
        .resample(30.0)?;
        let (_, truth) = truth_of(&motion)?;
        for p in &truth {
            samples.push(pose_features(p));
            samples.push(pose_features(&mirrored_pose(p)));
        }
        eprintln!("{label}: {} frames", truth.len());
        trained_on.push(format!(
            "{label} ({} frames at 30 fps, and mirrored)",
            truth.len()
        ));
    }
    trained_on.push(format!(
        "EM, {k} full-covariance Gaussians, {iterations} iterations (examples/train_prior.rs)"
    ));
    let prior = PosePrior::fit(&samples, k, iterations, trained_on)?;
    // Six significant digits keep the file small and the model unchanged
    // at the precision a pose's features have.
    let mut prior = prior;
    for c in &mut prior.components {
        let round = |v: &mut f64| *v = format!("{:.6e}", *v).parse().unwrap_or(*v);
        round(&mut c.weight);
        c.mean.iter_mut().for_each(round);
        c.covariance.iter_mut().for_each(round);
    }
    let text = serde_json::to_string(&prior)?;
    let out = "crates/recon/data/pose_prior.json";
    std::fs::File::create(out)?.write_all(text.as_bytes())?;
    eprintln!("{} samples -> {out} ({} bytes)", samples.len(), text.len());
    Ok(())
}
