//! Key-frames of CMU 86_01 (4,579 frames at 120 fps): bone angles, then LCS
//! with the adaptive δ for compression ratio 10 (issue 5 item 7: ≤ 0.2 s).

// criterion_group! makes an undocumented public function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;
use vbhas_motion::{read_asf_amc, AsfReadOptions};
use vbhas_motiondb::{extract_keyframes, KeyframeParams, Target};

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
    g.bench_function("86_01_ratio10", |b| {
        b.iter(|| {
            extract_keyframes(&m, None, Target::Ratio(10.0), &KeyframeParams::default())
                .expect("key-frames")
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
