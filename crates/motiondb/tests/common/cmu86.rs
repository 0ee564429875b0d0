//! Fixtures shared by the segmentation tests on CMU 86 and on its synthetic
//! concatenations (their scoring is `vbhas_motiondb::score_cuts`).

#![allow(dead_code)] // each test binary uses some of these

use std::path::{Path, PathBuf};
use vbhas_motion::{read_asf_amc, AsfReadOptions, Motion};

/// A file of the workspace's `fixtures/`.
pub fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(rel)
}

/// CMU subject 86's trial `86_{trial}` (`"01"`, `"09"`).
pub fn amc(trial: &str) -> Motion {
    read_asf_amc(
        &fixture("cmu86/86.asf"),
        &fixture(&format!("cmu86/86_{trial}.amc")),
        AsfReadOptions::default(),
    )
    .unwrap()
}
