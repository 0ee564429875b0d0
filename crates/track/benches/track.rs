//! Speed of the tracker (issue 7 item 4: at least 30 frames/s at 640×480,
//! release, frames on disk as PNG). The clip: 60 frames of CMU 131_03 at
//! 30 fps, natural look on a cluttered background with noise 2, through a
//! 640×480 camera 4 m away that frames the whole path (as `vbhas camera
//! --follow root`), rendered once into a temporary folder of PNGs.
//!
//! `cargo bench -p vbhas-track --bench track`: `track_files` is the whole
//! of `vbhas track` but the JSON (decode ahead in parallel + track);
//! `track_frames` the tracker alone on decoded frames; `compare` one
//! block comparison (the hot loop).
#![allow(missing_docs)] // criterion_group! generates an undocumented public fn

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::DVec3;
use std::path::{Path, PathBuf};
use vbhas_motion::camera::Distortion;
use vbhas_motion::{fk_all, read_bvh, BvhReadOptions, JointMap};
use vbhas_render::{
    encode, frame_path, look_at, render_sequence, Background, CameraSpec, Format, Job, Look,
    Mannequin, RenderParams,
};
use vbhas_track::{
    compare, read_frame, sample_block, track_files, track_frames, Block, Frame, Reference, Seed,
    SimilarityParams, TrackParams,
};

const FRAMES: usize = 60;
const SIZE: [u32; 2] = [640, 480];

/// Renders the clip into `dir`; returns the frame paths and the seed
/// (the truth's first frame).
fn render(dir: &Path) -> (Vec<PathBuf>, Seed) {
    let clip = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/cmu-misc/131_03.bvh");
    let motion = read_bvh(&clip, BvhReadOptions::default())
        .and_then(|m| m.resample(30.0))
        .expect("fixture reads");
    let map = JointMap::detect(&motion.skeleton).expect("maps onto vbhas16");
    let n = motion.skeleton.joints.len();
    let path: Vec<DVec3> = fk_all(&motion)
        .chunks_exact(n)
        .map(|row| row[map.nodes[0]].position)
        .collect();
    let (eye, target) = (DVec3::new(0.0, 1.3, 4.0), DVec3::new(0.0, 1.1, 0.0));
    let camera = look_at(50.0, SIZE, eye, target, DVec3::Y, Distortion::NONE).unwrap();
    let scale = Mannequin::new(&motion, &map).expect("a body").scale();
    let camera = frame_path(&camera, SIZE, &path, scale, (eye - target).length()).unwrap();
    let cameras = [CameraSpec {
        name: "cam0".into(),
        camera,
        size: SIZE,
    }];
    let job = Job {
        motion: &motion,
        map: &map,
        frames: (0, FRAMES),
        cameras: &cameras,
        params: RenderParams {
            look: Look::Natural,
            background: Background::Clutter,
            noise_sigma: 2.0,
            blur_samples: 1,
            seed: 1,
            ..RenderParams::default()
        },
    };
    let truth = render_sequence(&job, |f| {
        let bytes = encode(f.image, Format::Png)?;
        std::fs::write(dir.join(format!("{:05}.png", f.frame)), bytes)
            .map_err(|e| vbhas_render::RenderError::image(dir, e))
    })
    .expect("renders");
    let seed = Seed::from_track2d(&truth.track2d, None).expect("seed");
    let paths = (0..FRAMES)
        .map(|k| dir.join(format!("{k:05}.png")))
        .collect();
    (paths, seed)
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("a scratch folder");
    let (paths, seed) = render(dir.path());
    let params = TrackParams::default();
    let mut g = c.benchmark_group("track");
    g.sample_size(10);
    g.throughput(Throughput::Elements(FRAMES as u64));
    g.bench_function("track_files_640x480", |b| {
        b.iter(|| track_files(&paths, &seed, &[], &params, None).expect("tracks"))
    });
    let frames: Vec<Frame> = paths.iter().map(|p| read_frame(p).unwrap()).collect();
    g.bench_function("track_frames_640x480", |b| {
        b.iter(|| track_frames(&frames, &seed, &[], &params).expect("tracks"))
    });
    g.finish();

    // One thigh-sized comparison: 72 × 25 cells.
    let block = Block {
        anchor: glam::DVec2::new(300.0, 250.0),
        m: 72.0,
        n: 25.0,
        theta: 1.4,
    };
    let sim = SimilarityParams::default();
    let reference = Reference::new(&sample_block(&frames[0], &block, 72, 25), &sim);
    let moved = Block {
        theta: 1.45,
        ..block
    };
    let mut g = c.benchmark_group("similarity");
    g.throughput(Throughput::Elements(72 * 25));
    g.bench_function("compare_72x25", |b| {
        b.iter(|| compare(&reference, &frames[1], std::hint::black_box(&moved), &sim))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
