//! BVH parse throughput against the `bvh_anim` crate on the same file in the
//! same run, and forward-kinematics speed, on CMU 01_01 (2 MB, 2,752 frames).

#![allow(missing_docs)] // criterion_group! generates an undocumented public fn
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;
use std::path::PathBuf;
use vbhas_motion::{fk_all, parse_bvh, BvhReadOptions};

fn clip() -> Vec<u8> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/cmu-misc/01_01.bvh");
    std::fs::read(p).expect("fixtures/cmu-misc/01_01.bvh")
}

fn read(c: &mut Criterion) {
    let bytes = clip();
    let mut g = c.benchmark_group("bvh_read_01_01");
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.bench_function("vbhas", |b| {
        b.iter(|| parse_bvh(black_box(&bytes), BvhReadOptions::default()).unwrap())
    });
    g.bench_function("vbhas_1_thread", |b| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        pool.install(|| b.iter(|| parse_bvh(black_box(&bytes), BvhReadOptions::default()).unwrap()))
    });
    g.bench_function("bvh_anim", |b| {
        b.iter(|| bvh_anim::from_bytes(black_box(&bytes[..])).unwrap())
    });
    g.finish();
}

fn forward_kinematics(c: &mut Criterion) {
    let m = parse_bvh(&clip(), BvhReadOptions::default()).unwrap();
    let mut g = c.benchmark_group("fk_01_01");
    // Throughput in elements = frames, so criterion reports frames per second.
    g.throughput(Throughput::Elements(m.frames() as u64));
    g.bench_function("all_joints_all_frames", |b| {
        b.iter(|| fk_all(black_box(&m)))
    });
    g.finish();
}

criterion_group!(benches, read, forward_kinematics);
criterion_main!(benches);
