//! Scale of the motion library (issue 6 item 4): a library of 10,000 clips
//! (augmented copies of the fixtures: time warps of 0.8–1.2, mirrors, noise),
//! built once per run, then
//! - `query/tree` and `query/flat`: one query, k = 10 (target ≤ 100 ms with
//!   the tree);
//! - `add/features_1000_frames`: features and key-frames of a 1,000-frame
//!   clip (CMU 86_01 frames 0..1000 at 120 fps);
//! - `add/insert`: adding that clip to the 10,000-clip library (target for
//!   both together ≤ 50 ms).
//!
//! It prints the build time, the size on disk per 1,000 clips and the
//! P@10 of tree and flat search over 20 queries. With
//! `VBHAS_BENCH_LIBRARY=PATH` it keeps the library it builds at PATH, and a
//! later run reuses it (the build takes minutes); `vbhas query PATH …` can
//! then be timed on it too.

// criterion_group! makes an undocumented public function.
#![allow(missing_docs)]

#[path = "../tests/common/retrieval_set.rs"]
#[allow(dead_code)]
mod retrieval_set;

use criterion::{criterion_group, criterion_main, Criterion};
use retrieval_set::{base_motions, noisy};
use std::path::Path;
use std::time::Instant;
use vbhas_motiondb::retrieval::LEVEL_DIMS;
use vbhas_motiondb::{content_hash, ClipFeatures, Library, Matcher, NewClip, QueryOptions};

const CLIPS: usize = 10_000;
/// Queries of the quality pass (every 500th clip).
const QUERIES: usize = 20;

/// `f` played `factor` times as long, by linear interpolation of its tracks.
fn warp(f: &ClipFeatures, factor: f64) -> ClipFeatures {
    let n = f.frames;
    let m = ((n as f64 * factor).round() as usize).max(4);
    let levels = std::array::from_fn(|l| {
        let d = LEVEL_DIMS[l];
        let src = &f.levels[l];
        let mut out = Vec::with_capacity(m * d);
        for t in 0..m {
            let x = t as f64 * (n - 1) as f64 / (m - 1) as f64;
            let (i, w) = (x.floor() as usize, x - x.floor());
            let j = (i + 1).min(n - 1);
            for c in 0..d {
                out.push(src[i * d + c] * (1.0 - w) + src[j * d + c] * w);
            }
        }
        out
    });
    ClipFeatures { frames: m, levels }
}

struct Bench {
    _dir: tempfile::TempDir,
    lib: Library,
    queries: Vec<(String, vbhas_motiondb::ClipKeys)>,
    labels: std::collections::HashMap<i64, String>,
}

fn build() -> Bench {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("library-10k.db");
    match std::env::var_os("VBHAS_BENCH_LIBRARY") {
        Some(kept) if Path::new(&kept).exists() => {
            // A library an earlier run kept: work on a copy.
            std::fs::copy(&kept, &path).unwrap();
        }
        kept => make_library(&path, kept.as_deref().map(Path::new)),
    }
    let lib = Library::open(&path, false).unwrap();
    let tree = lib.tree().unwrap();
    let leaves: Vec<usize> = (0..tree.nodes.len())
        .filter(|&n| tree.nodes[n].is_leaf())
        .map(|n| tree.members_under(n).len())
        .collect();
    let size = std::fs::metadata(&path).unwrap().len();
    println!(
        "library: {} clips; {} nodes, {} leaves (largest {}); {:.2} MB on disk = {:.2} MB per 1,000 clips",
        lib.len().unwrap(),
        tree.nodes.len(),
        leaves.len(),
        leaves.iter().max().unwrap_or(&0),
        size as f64 / 1e6,
        size as f64 / 1e6 / (lib.len().unwrap() as f64 / 1000.0)
    );
    let clips = lib.clips().unwrap();
    let labels = clips.iter().map(|c| (c.id, c.labels[0].clone())).collect();
    let queries = clips
        .iter()
        .step_by(CLIPS / QUERIES)
        .map(|c| (c.labels[0].clone(), lib.keys(c.id).unwrap().unwrap()))
        .collect();
    Bench {
        _dir: dir,
        lib,
        queries,
        labels,
    }
}

/// Builds the 10,000-clip library at `path` (and copies it to `keep`).
fn make_library(path: &Path, keep: Option<&Path>) {
    let t = Instant::now();
    let bases: Vec<(String, ClipFeatures)> = base_motions()
        .into_iter()
        .map(|(c, m)| (c, ClipFeatures::from_motion(&m, None).unwrap()))
        .collect();
    let mut clips = Vec::with_capacity(CLIPS);
    for i in 0..CLIPS {
        let (class, base) = &bases[i % bases.len()];
        let k = i / bases.len();
        let factor = 0.8 + 0.4 * ((k * 7919) % 1000) as f64 / 1000.0;
        let mut f = warp(base, factor);
        if k % 2 == 1 {
            f = f.mirrored();
        }
        let f = noisy(&f, 0.02, i as u64 + 1);
        let keys = f.keys();
        clips.push(NewClip {
            hash: content_hash(&[format!("bench clip {i}").as_bytes()]),
            path: format!("bench/{class}/{i:05}.bvh"),
            start: 0,
            end: f.frames * 4,
            fps: 120.0,
            skeleton: "bench".into(),
            labels: vec![class.clone()],
            keys,
        });
    }
    let features_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut lib = Library::open(path, true).unwrap();
    lib.add(&clips).unwrap();
    drop(lib);
    println!(
        "built {CLIPS} clips: features {features_s:.1} s, insert + tree {:.1} s",
        t.elapsed().as_secs_f64()
    );
    if let Some(keep) = keep {
        std::fs::copy(path, keep).unwrap();
    }
}

fn quality(b: &Bench) {
    for flat in [true, false] {
        let t = Instant::now();
        let mut p10 = 0.0;
        let mut evaluated = 0;
        for (class, q) in &b.queries {
            let r = b
                .lib
                .query(
                    q,
                    &QueryOptions {
                        k: 11,
                        flat,
                        matcher: Matcher::Elastic,
                    },
                )
                .unwrap();
            evaluated += r.evaluated;
            // The query itself is in the library: skip the first hit.
            p10 += r.hits[1..]
                .iter()
                .filter(|h| &b.labels[&h.clip] == class)
                .count() as f64
                / 10.0;
        }
        let n = b.queries.len() as f64;
        println!(
            "{}: P@10 {:.3} over {} queries, {:.0} distances and {:.1} ms per query",
            if flat { "flat" } else { "tree" },
            p10 / n,
            b.queries.len(),
            evaluated as f64 / n,
            t.elapsed().as_secs_f64() * 1e3 / n
        );
    }
}

fn benches(c: &mut Criterion) {
    let mut b = build();
    quality(&b);
    let q = b.queries[3].1.clone();
    let mut g = c.benchmark_group("query");
    g.sample_size(10);
    for (name, flat) in [("tree", false), ("flat", true)] {
        let opts = QueryOptions {
            k: 10,
            flat,
            matcher: Matcher::Elastic,
        };
        g.bench_function(name, |bench| bench.iter(|| b.lib.query(&q, &opts).unwrap()));
    }
    g.finish();
    // Adding a 1,000-frame clip: its features, then the insert.
    let m = vbhas_motion::read_asf_amc(
        &retrieval_set::fixture("cmu86/86.asf"),
        &retrieval_set::fixture("cmu86/86_01.amc"),
        vbhas_motion::AsfReadOptions::default(),
    )
    .unwrap()
    .slice(0, 1000)
    .unwrap();
    let mut g = c.benchmark_group("add");
    g.sample_size(10);
    g.bench_function("features_1000_frames", |bench| {
        bench.iter(|| ClipFeatures::from_motion(&m, None).unwrap().keys())
    });
    let keys = ClipFeatures::from_motion(&m, None).unwrap().keys();
    let mut n = 0u64;
    g.bench_function("insert", |bench| {
        bench.iter(|| {
            n += 1;
            b.lib
                .add(&[NewClip {
                    hash: content_hash(&[format!("added {n}").as_bytes()]),
                    path: "86_01.amc".into(),
                    start: 0,
                    end: 1000,
                    fps: 120.0,
                    skeleton: "31 joints, cmu-asf naming".into(),
                    labels: Vec::new(),
                    keys: keys.clone(),
                }])
                .unwrap()
        })
    });
    g.finish();
}

criterion_group!(library, benches);
criterion_main!(library);
