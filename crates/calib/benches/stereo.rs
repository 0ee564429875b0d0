//! The stereo refinement on the synthetic rig of the stereo tests (12 view
//! pairs of a 9×6 board, σ 0.2 px, each camera first calibrated by Zhang on
//! its own views): `joint` refines both cameras' intrinsics and distortion
//! with the poses (the default, Bouguet's), `fixed_intrinsics` only the
//! poses. Both include the per-view board poses and the initial estimate.

#![allow(missing_docs)] // criterion_group! generates an undocumented public fn

#[path = "../tests/common/mod.rs"]
#[allow(dead_code)]
mod common;

use common::stereo_rig::{board_views, rig, zhang_cameras};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use vbhas_calib::{calibrate_stereo, StereoOptions};

fn stereo(c: &mut Criterion) {
    let (left, right, rel) = rig();
    let (model, views, _) = board_views(&left, &right, &rel, 0.2, 0);
    let [zl, zr] = zhang_cameras(&model, &views);
    let mut group = c.benchmark_group("stereo_12_views");
    for (name, fix_intrinsics) in [("joint", false), ("fixed_intrinsics", true)] {
        let options = StereoOptions {
            fix_intrinsics,
            ..StereoOptions::default()
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                calibrate_stereo(&zl, &zr, black_box(&model), black_box(&views), &options).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, stereo);
criterion_main!(benches);
