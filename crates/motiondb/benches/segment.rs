//! Speed of segmentation (issue 5 item 7): CMU 86_01, 4,579 frames at
//! 120 fps; target ≤ 1 s for the default method (release).

#![allow(missing_docs)] // criterion_group! generates an undocumented public fn

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;
use std::time::Duration;
use vbhas_motion::{read_asf_amc, AsfReadOptions};
use vbhas_motiondb::{p45, segment, SegmentMethod, SegmentParams};

fn bench(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/cmu86");
    let motion = read_asf_amc(
        &dir.join("86.asf"),
        &dir.join("86_01.amc"),
        AsfReadOptions::default(),
    )
    .expect("fixture reads");
    let features = p45(&motion, None).expect("features");
    let params = SegmentParams::default();
    let mut g = c.benchmark_group("86_01");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    g.bench_function("p45 features", |b| b.iter(|| p45(&motion, None).unwrap()));
    for method in [
        SegmentMethod::Iso,
        SegmentMethod::Coarse,
        SegmentMethod::Pca,
        SegmentMethod::Ppca,
        SegmentMethod::Gmm,
    ] {
        g.bench_function(format!("segment {}", method.name()), |b| {
            b.iter(|| segment(&features, method, &params).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
