//! Tsai's calibration (linear, ftz, nic, full) on 300 noise-free points of
//! Willson's synthetic camera (issue 4 item 10): three planes 150 mm apart,
//! 10 × 10 points each, spanning the Star-I image.

#![allow(missing_docs)] // criterion_group! generates an undocumented public fn
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Rotation3, Vector3};
use std::hint::black_box;
use vbhas_calib::{calibrate_tsai, Pose, TsaiCamera, TsaiOptions, TsaiSensor};

fn tsai(c: &mut Criterion) {
    let r = Rotation3::from_euler_angles(30f64.to_radians(), 1f64.to_radians(), 2f64.to_radians());
    let cam = TsaiCamera {
        sensor: TsaiSensor::STAR_I,
        f: 70.0,
        kappa1: -6e-4,
        sx: 1.0,
        cx: 292.0,
        cy: 296.0,
        pose: Pose::from_rotation(r.matrix(), Vector3::new(-100.0, -85.0, 2000.0)),
    };
    let rot = cam.pose.rotation();
    let centre = -(rot.transpose() * cam.pose.t);
    let k = cam.intrinsics();
    let mut world = Vec::new();
    let mut image = Vec::new();
    for z in [0.0, 150.0, 300.0] {
        for j in 0..10 {
            for i in 0..10 {
                let (pu, pv) = (30.0 + 516.0 * i as f64 / 9.0, 30.0 + 516.0 * j as f64 / 9.0);
                let ray =
                    rot.transpose() * Vector3::new((pu - k.cx) / k.fx, (pv - k.cy) / k.fy, 1.0);
                let x = centre + ray * ((z - centre.z) / ray.z);
                image.push(cam.project(&x).unwrap().unwrap());
                world.push(x);
            }
        }
    }
    let options = TsaiOptions::new(TsaiSensor::STAR_I, [287.5, 287.5]);
    c.bench_function("tsai_300_points", |b| {
        b.iter(|| calibrate_tsai(black_box(&world), black_box(&image), &options).unwrap())
    });
}

criterion_group!(benches, tsai);
criterion_main!(benches);
