//! Key-frames of CMU 86_01 (4,579 frames at 120 fps) for compression ratio
//! 10 (issue 5 item 7: ≤ 0.2 s): the default method (refine: whole-pose
//! curve, then the refinement of uniform samples), and the book's LCS (bone
//! angles, then strict LCS in every loop of the adaptive δ search).

// criterion_group! makes an undocumented public function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;
use vbhas_motion::{read_asf_amc, AsfReadOptions};
use vbhas_motiondb::{extract_keyframes, KeyframeMethod, KeyframeParams, Target};

fn bench(c: &mut Criterion) {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/cmu86");
    let m = read_asf_amc(
        &f.join("86.asf"),
        &f.join("86_01.amc"),
        AsfReadOptions::default(),
    )
    .expect("86_01 reads");
    let mut g = c.benchmark_group("keyframe");
    g.sample_size(20);
    g.bench_function("86_01_ratio10_refine", |b| {
        b.iter(|| {
            extract_keyframes(&m, None, Target::Ratio(10.0), &KeyframeParams::default())
                .expect("key-frames")
        })
    });
    let lcs = KeyframeParams {
        method: KeyframeMethod::Lcs,
        ..Default::default()
    };
    g.bench_function("86_01_ratio10_lcs", |b| {
        b.iter(|| extract_keyframes(&m, None, Target::Ratio(10.0), &lcs).expect("key-frames"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
