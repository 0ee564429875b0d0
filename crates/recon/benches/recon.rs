//! Reconstruction speed (issue 7 item 7): frames per second of the book's
//! solver and the sequence solver (with and without its rigid stage) on
//! 131_01 (30 fps, 249 frames), exact 2D and 2 px noise, true skeleton and
//! camera, the default and with the pose prior's lift (`prior_lift`); the
//! opt-in basin search with joint limits and the prior's lift, some hundred
//! times slower, on its first 60 frames (`recon_131_01_60`).

#![allow(missing_docs)] // criterion_group! generates an undocumented public fn
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use vbhas_motion::{read_bvh, BvhReadOptions};
use vbhas_recon::synth::{add_noise, scene, Scene};
use vbhas_recon::{observations, reconstruct, ReconParams, Solver};

/// One criterion group: every run of `runs` on `sc`'s exact track and on it
/// with 2 px of noise.
fn group(c: &mut Criterion, name: &str, sc: &Scene, runs: &[(Solver, &str, &ReconParams)]) {
    let mut g = c.benchmark_group(name);
    g.sample_size(10);
    g.throughput(Throughput::Elements(sc.truth.len() as u64));
    for (label, track) in [
        ("exact", sc.track.clone()),
        ("noise2px", add_noise(&sc.track, 2.0, 1)),
    ] {
        let obs = observations(&track, None, &sc.view).expect("observations");
        for &(solver, run, p) in runs {
            g.bench_function(BenchmarkId::new(run, label), |b| {
                b.iter(|| reconstruct(solver, &obs, &sc.view, &sc.model, None, p).expect("recon"))
            });
        }
    }
    g.finish();
}

fn bench(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/cmu-misc/131_01.bvh"
    );
    let motion = read_bvh(path.as_ref(), BvhReadOptions::default())
        .and_then(|m| m.resample(30.0))
        .expect("fixture");
    let sc = scene(&motion, 4.0, 0.0, 50.0).expect("scene");
    let params = ReconParams::default();
    // The sequence solver without its rigid final stage.
    let soft = ReconParams {
        rigid: false,
        ..params.clone()
    };
    // With the pose prior's lift too: two lift pairs and two
    // refinements, not one.
    let prior_lift = ReconParams {
        prior_lift: true,
        ..params.clone()
    };
    let runs = [
        (Solver::Book, "book", &params),
        (Solver::Sequence, "sequence-soft", &soft),
        (Solver::Sequence, "sequence", &params),
        (Solver::Sequence, "sequence-priorlift", &prior_lift),
    ];
    group(c, "recon_131_01", &sc, &runs);
    // The basin search with the joint limits, on a short clip.
    let short = scene(&motion.slice(0, 60).expect("slice"), 4.0, 0.0, 50.0).expect("scene");
    let flip = ReconParams {
        flip_search: true,
        joint_limit_weight: 100.0,
        prior_lift: true,
        ..params.clone()
    };
    let runs = [
        (Solver::Sequence, "sequence", &params),
        (Solver::Sequence, "sequence-flip", &flip),
    ];
    group(c, "recon_131_01_60", &short, &runs);
}

criterion_group!(benches, bench);
criterion_main!(benches);
