//! Rendering speed (issue 3): 640×480 frames of CMU 131_01 through a
//! pinhole camera 3.5 m from the subject (who then stands about 350 px
//! tall), to memory on one thread; PNG encoding of such a frame apart; and
//! a whole sequence with all threads (rayon).

#![allow(missing_docs)] // criterion_group! generates an undocumented public fn

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::DVec3;
use image::RgbImage;
use std::path::Path;
use vbhas_motion::camera::Distortion;
use vbhas_motion::{read_bvh, BvhReadOptions, JointMap};
use vbhas_render::{
    encode, look_at, render_into, render_sequence, Background, CameraSpec, Format, FrameBuffers,
    Job, Look, Mannequin, RenderParams, View,
};

/// This thread's CPU time (user + system) in seconds, from Linux's
/// `/proc/thread-self/stat` (clock ticks of 1/100 s); `None` elsewhere.
fn thread_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    // Fields after the parenthesised name: state is field 3, utime 14, stime 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/cmu-misc/131_01.bvh");
    let motion = read_bvh(&path, BvhReadOptions::default()).expect("fixture reads");
    let map = JointMap::detect(&motion.skeleton).expect("3ds Max naming maps");
    let mannequin = Mannequin::new(&motion, &map).unwrap();
    let poses = mannequin.poses(&motion).unwrap();
    let size = [640, 480];
    let camera = look_at(
        50.0,
        size,
        DVec3::new(0.3, 1.2, 1.6),
        DVec3::new(0.3, 0.95, -1.9),
        DVec3::Y,
        Distortion::NONE,
    )
    .unwrap();

    // On a shared machine wall time counts the waits for a core; the
    // thread's CPU time does not. Render every frame of the clip once per
    // look and report both rates.
    for look in [Look::Natural, Look::Markers, Look::Silhouette] {
        let params = RenderParams {
            look,
            ..RenderParams::default()
        };
        let view = View::new(&camera, size, 0, &params).unwrap();
        let mut buffers = FrameBuffers::new(size);
        let mut image = RgbImage::new(size[0], size[1]);
        let (t0, c0) = (std::time::Instant::now(), thread_cpu_s());
        for pose in &poses {
            render_into(&view, pose, look, &mut buffers, &mut image).unwrap();
        }
        let wall = t0.elapsed().as_secs_f64();
        let n = poses.len() as f64;
        match (c0, thread_cpu_s()) {
            (Some(a), Some(b)) if b > a => println!(
                "{look:?}: {} frames, {:.1} frames/s wall, {:.1} frames per CPU second (one thread)",
                poses.len(),
                n / wall,
                n / (b - a)
            ),
            _ => println!("{look:?}: {} frames, {:.1} frames/s wall", poses.len(), n / wall),
        }
    }

    let mut group = c.benchmark_group("render_640x480_131_01");
    group.throughput(Throughput::Elements(1));
    for look in [Look::Natural, Look::Markers, Look::Silhouette] {
        let params = RenderParams {
            look,
            ..RenderParams::default()
        };
        let view = View::new(&camera, size, 0, &params).unwrap();
        let mut buffers = FrameBuffers::new(size);
        let mut image = RgbImage::new(size[0], size[1]);
        let mut k = 0;
        group.bench_function(BenchmarkId::new("one_thread", format!("{look:?}")), |b| {
            b.iter(|| {
                // Step through the clip so that every pose is rendered.
                k = (k + 7) % poses.len();
                render_into(&view, &poses[k], look, &mut buffers, &mut image).unwrap()
            })
        });
    }
    let params = RenderParams::default();
    let view = View::new(&camera, size, 0, &params).unwrap();
    let mut buffers = FrameBuffers::new(size);
    let mut image = RgbImage::new(size[0], size[1]);
    render_into(&view, &poses[400], Look::Natural, &mut buffers, &mut image).unwrap();
    group.bench_function("png_encode", |b| {
        b.iter(|| encode(&image, Format::Png).unwrap())
    });
    group.finish();

    // The whole pipeline (FK, views, frames, truth) over 120 frames with
    // rayon's default thread count, to memory.
    let mut group = c.benchmark_group("render_sequence_640x480_131_01");
    group.sample_size(10);
    group.throughput(Throughput::Elements(120));
    let cameras = [CameraSpec {
        name: "cam0".into(),
        camera,
        size,
    }];
    for (name, background) in [
        ("plain", Background::Plain),
        ("clutter", Background::Clutter),
    ] {
        let job = Job {
            motion: &motion,
            map: &map,
            frames: (300, 420),
            cameras: &cameras,
            params: RenderParams {
                background,
                ..RenderParams::default()
            },
        };
        group.bench_function(BenchmarkId::new("all_threads", name), |b| {
            b.iter(|| render_sequence(&job, |_| Ok(())).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
