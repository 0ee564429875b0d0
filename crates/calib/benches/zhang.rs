//! Zhang's planar calibration on his five views (256 points each), zero
//! skew and k1 k2 as OpenCV's `calibrateCamera` with
//! `CALIB_ZERO_TANGENT_DIST | CALIB_FIX_K3` (issue 4 item 10; OpenCV is run
//! by hand, see the README's Measurements).

#![allow(missing_docs)] // criterion_group! generates an undocumented public fn
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::PathBuf;
use vbhas_calib::{calibrate_plane, parse_points, ZhangOptions};

fn points(name: &str) -> Vec<[f64; 2]> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/calib/zhang1998")
        .join(name);
    parse_points(&std::fs::read_to_string(p).expect("fixture")).expect("parses")
}

fn zhang(c: &mut Criterion) {
    let model = points("Model.txt");
    let views: Vec<_> = (1..=5).map(|i| points(&format!("data{i}.txt"))).collect();
    let options = ZhangOptions::default();
    c.bench_function("zhang_5_views", |b| {
        b.iter(|| calibrate_plane(black_box(&model), black_box(&views), &options).unwrap())
    });
}

criterion_group!(benches, zhang);
criterion_main!(benches);
