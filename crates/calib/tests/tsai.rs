//! Tsai calibration (issue 4 item 3; spec 03-04 §6.4 T6.1–T6.3): Willson's
//! synthetic camera without and with his noise, his coplanar case, the real
//! two-camera target of `fixtures/calib/tsai-bailus`, and bad input.

use nalgebra::{Rotation3, Vector3};
use std::path::PathBuf;
use vbhas_calib::{
    calibrate_tsai, parse_tsai_points, CalibError, Planarity, Pose, TsaiCamera, TsaiObjective,
    TsaiOptions, TsaiSensor,
};

// The stereo rig there is for the stereo tests.
#[allow(dead_code)]
mod common;

use common::gauss;

/// Willson's sample camera (shared/data/README.md): f = 70 mm,
/// κ1 = −6e-4 mm⁻², T = (−100, −85, 2000) mm, R = 30°/1°/2°, Star-I
/// sensor, principal point (+4, +8) px from the centre, s_x = 1.
fn willson() -> TsaiCamera {
    let r = Rotation3::from_euler_angles(30f64.to_radians(), 1f64.to_radians(), 2f64.to_radians());
    TsaiCamera {
        sensor: TsaiSensor::STAR_I,
        f: 70.0,
        kappa1: -6e-4,
        sx: 1.0,
        cx: 288.0 + 4.0,
        cy: 288.0 + 8.0,
        pose: Pose::from_rotation(r.matrix(), Vector3::new(-100.0, -85.0, 2000.0)),
    }
}

fn options() -> TsaiOptions {
    TsaiOptions::new(TsaiSensor::STAR_I, [287.5, 287.5])
}

/// A 10 × 10 grid of points on each plane `z = zs[k]`: the points whose
/// ideal rays pass through a 10 × 10 pixel grid filling the image (30 px
/// margins). Willson's exact layout is not published (spec §8.1 S3 [D]);
/// spec S3's 200 × 200 × 100 mm grid covers only the middle half of the
/// image and leaves f and T_z too correlated for 0.1 % at his noise, so the
/// non-coplanar target spans the field of view and 300 mm in depth
/// (three planes, 300 points as his file), the coplanar one a plane
/// (100 points as his). Target noise `sigma_mm` per coordinate on the
/// points the calibration is given, image noise `sigma_px`.
fn target(
    cam: &TsaiCamera,
    zs: &[f64],
    sigma_mm: f64,
    sigma_px: f64,
) -> (Vec<Vector3<f64>>, Vec<[f64; 2]>) {
    let mut noise = gauss(0x5EED_0000_7541_0001);
    let rot = cam.pose.rotation();
    let centre = -(rot.transpose() * cam.pose.t);
    let k = cam.intrinsics();
    let mut world = Vec::new();
    let mut image = Vec::new();
    for &z in zs {
        for j in 0..10 {
            for i in 0..10 {
                let (pu, pv) = (30.0 + 516.0 * i as f64 / 9.0, 30.0 + 516.0 * j as f64 / 9.0);
                let ray =
                    rot.transpose() * Vector3::new((pu - k.cx) / k.fx, (pv - k.cy) / k.fy, 1.0);
                let x = centre + ray * ((z - centre.z) / ray.z);
                let [u, v] = cam.project(&x).unwrap().unwrap();
                assert!((0.0..576.0).contains(&u) && (0.0..576.0).contains(&v));
                world.push(x + Vector3::new(noise(), noise(), noise()) * sigma_mm);
                image.push([u + sigma_px * noise(), v + sigma_px * noise()]);
            }
        }
    }
    (world, image)
}

const PLANES: [f64; 3] = [0.0, 150.0, 300.0];

/// `(name, got, want)` of all 11 parameters.
fn parameters(got: &TsaiCamera, want: &TsaiCamera) -> Vec<(&'static str, f64, f64)> {
    let (g, w) = (got.rpy(), want.rpy());
    vec![
        ("f", got.f, want.f),
        ("kappa1", got.kappa1, want.kappa1),
        ("cx", got.cx, want.cx),
        ("cy", got.cy, want.cy),
        ("sx", got.sx, want.sx),
        ("Rx", g[0], w[0]),
        ("Ry", g[1], w[1]),
        ("Rz", g[2], w[2]),
        ("Tx", got.pose.t.x, want.pose.t.x),
        ("Ty", got.pose.t.y, want.pose.t.y),
        ("Tz", got.pose.t.z, want.pose.t.z),
    ]
}

fn assert_exact(got: &TsaiCamera, want: &TsaiCamera, case: &str) {
    for (name, g, w) in parameters(got, want) {
        let rel = ((g - w) / w).abs();
        eprintln!("{case}: {name} {g:.12} (true {w}), relative error {rel:.2e}");
        assert!(
            rel < 1e-6,
            "{case}: {name} = {g}, true {w}, relative {rel:.2e}"
        );
    }
}

#[test]
fn willson_noncoplanar_noise_free_recovers_every_parameter() {
    let truth = willson();
    let (world, image) = target(&truth, &PLANES, 0.0, 0.0);
    assert_eq!(world.len(), 300);
    let r = calibrate_tsai(&world, &image, &options()).unwrap();
    assert!(!r.coplanar && r.converged);
    let names: Vec<&str> = r.stages.iter().map(|s| s.name).collect();
    assert_eq!(names, ["linear", "ftz", "nic", "full"]);
    assert_exact(&r.camera, &truth, "non-coplanar, noise-free");
    assert!(r.errors.mean_px < 1e-6, "{:?}", r.errors);
}

#[test]
fn willson_coplanar_noise_free_recovers_every_parameter() {
    let truth = willson();
    let (world, image) = target(&truth, &[0.0], 0.0, 0.0);
    let r = calibrate_tsai(&world, &image, &options()).unwrap();
    assert!(r.coplanar && r.converged);
    assert_exact(&r.camera, &truth, "coplanar, noise-free");
}

#[test]
fn coplanar_target_off_the_z0_plane() {
    // The same plane moved to z = 40 and tilted: the plane frame maps it.
    let truth = willson();
    let (world, image) = target(&truth, &[0.0], 0.0, 0.0);
    let tilt = Rotation3::from_euler_angles(0.2, -0.1, 0.3);
    let shift = Vector3::new(5.0, -3.0, 40.0);
    // World points X' = Q·X + s, so the camera sees them with R·Qᵀ, T − R·Qᵀ·s.
    let moved: Vec<_> = world.iter().map(|x| tilt * x + shift).collect();
    let r_true = truth.pose.rotation() * tilt.matrix().transpose();
    let want = TsaiCamera {
        pose: Pose::from_rotation(&r_true, truth.pose.t - r_true * shift),
        ..truth
    };
    let r = calibrate_tsai(&moved, &image, &options()).unwrap();
    assert!(r.coplanar);
    assert!((r.camera.f - 70.0).abs() < 1e-6, "f {}", r.camera.f);
    assert!(
        (r.camera.pose.t - want.pose.t).norm() < 1e-5,
        "{:?}",
        r.camera.pose.t
    );
    let dr = r.camera.pose.rotation() - want.pose.rotation();
    assert!(dr.amax() < 1e-8, "{dr}");
}

fn noisy_report(zs: &[f64], case: &str) -> TsaiCamera {
    let truth = willson();
    let (world, image) = target(&truth, zs, 0.04, 0.02);
    let r = calibrate_tsai(&world, &image, &options()).unwrap();
    let c = r.camera;
    let df = (c.f - truth.f) / truth.f;
    let dt = c.pose.t - truth.pose.t;
    let dk = (c.kappa1 - truth.kappa1) / truth.kappa1;
    eprintln!(
        "{case}: f {:.4} ({:+.3} %), κ1 {:.5e} ({:+.2} %), T ({:.3}, {:.3}, {:.3}) Δ ({:+.3}, {:+.3}, {:+.3}) mm, \
         cx {:.2} cy {:.2} sx {:.6}, mean {:.4} px",
        c.f,
        100.0 * df,
        c.kappa1,
        100.0 * dk,
        c.pose.t.x,
        c.pose.t.y,
        c.pose.t.z,
        dt.x,
        dt.y,
        dt.z,
        c.cx,
        c.cy,
        c.sx,
        r.errors.mean_px
    );
    let lin = r.stages[0].camera;
    eprintln!(
        "{case}: linear stage f {:.4} ({:+.3} %), T ({:.2}, {:.2}, {:.2})",
        lin.f,
        100.0 * (lin.f - 70.0) / 70.0,
        lin.pose.t.x,
        lin.pose.t.y,
        lin.pose.t.z
    );
    c
}

#[test]
fn willson_noncoplanar_with_his_noise() {
    let truth = willson();
    let c = noisy_report(&PLANES, "non-coplanar, noisy");
    assert!(((c.f - truth.f) / truth.f).abs() < 1e-3, "f {}", c.f);
    let dt = c.pose.t - truth.pose.t;
    assert!(dt.amax() < 1.0, "ΔT {dt:?} mm");
    assert!(
        ((c.kappa1 - truth.kappa1) / truth.kappa1).abs() < 0.02,
        "κ1 {}",
        c.kappa1
    );
    let (g, w) = (c.rpy(), truth.rpy());
    for k in 0..3 {
        assert!(
            (g[k] - w[k]).abs() < 3e-4,
            "angle {k}: {} vs {}",
            g[k],
            w[k]
        );
    }
}

#[test]
fn willson_coplanar_with_his_noise() {
    // One view of one plane tilted 30° separates f from T_z far less well
    // than a 3D target: over eight other seeds f erred by up to 0.5 % and
    // T_z by up to 10 mm, so the bounds here are those, not item 3's. The
    // reported standard error of f is about 0.3 % on these points: no
    // estimator meets item 3's 0.1 % here (see the test below for
    // Willson's own coplanar camera).
    let truth = willson();
    let c = noisy_report(&[0.0], "coplanar, noisy");
    assert!(((c.f - truth.f) / truth.f).abs() < 1e-2, "f {}", c.f);
    let (world, image) = target(&truth, &[0.0], 0.04, 0.02);
    let r = calibrate_tsai(&world, &image, &options()).unwrap();
    let sd = r.std_errors.expect("standard errors");
    let sd_f = sd.f.unwrap() / truth.f;
    eprintln!("coplanar, noisy: standard error of f {:.3} %", 100.0 * sd_f);
    assert!((0.002..0.005).contains(&sd_f), "σ_f {sd_f}");
    assert!((c.f - truth.f).abs() < 3.0 * sd.f.unwrap());
    assert_eq!(sd.sx, None, "s_x is fixed for a plane");
    let dt = c.pose.t - truth.pose.t;
    assert!(
        dt.x.abs() < 1.0 && dt.y.abs() < 1.0 && dt.z.abs() < 20.0,
        "ΔT {dt:?} mm"
    );
    assert!(
        ((c.kappa1 - truth.kappa1) / truth.kappa1).abs() < 0.02,
        "κ1 {}",
        c.kappa1
    );
}

/// Willson's own coplanar case (his `csyn.c`, `cc_generate_calibration_constants`
/// and `generate_calibration_data`): f = 270 mm, κ1 = −6e-4 mm⁻²,
/// T = (150, −75, 6600) mm, R = 20°/5°/88°, the Star-I sensor with its
/// principal point (+4, +8) px off centre, and a 10 × 10 grid at 20 mm pitch
/// from (10, 10) on Z = 0.
fn willson_coplanar() -> (TsaiCamera, Vec<Vector3<f64>>) {
    let r = Rotation3::from_euler_angles(20f64.to_radians(), 5f64.to_radians(), 88f64.to_radians());
    let camera = TsaiCamera {
        f: 270.0,
        pose: Pose::from_rotation(r.matrix(), Vector3::new(150.0, -75.0, 6600.0)),
        ..willson()
    };
    let grid = (0..100)
        .map(|k| {
            Vector3::new(
                10.0 + 20.0 * (k / 10) as f64,
                10.0 + 20.0 * (k % 10) as f64,
                0.0,
            )
        })
        .collect();
    (camera, grid)
}

#[test]
fn willson_coplanar_case_noise_free_recovers_every_parameter() {
    let (truth, world) = willson_coplanar();
    let image: Vec<_> = world
        .iter()
        .map(|x| truth.project(x).unwrap().unwrap())
        .collect();
    let r = calibrate_tsai(&world, &image, &options()).unwrap();
    assert!(r.coplanar && r.converged);
    assert_exact(&r.camera, &truth, "Willson's coplanar case, noise-free");
}

/// Item 3 asks f within 0.1 % and T within 1 mm on Willson's coplanar case
/// with his noise. His 190 mm plane seen 6.6 m away through a 270 mm lens
/// is nearly orthographic, so f and T_z trade against each other: the
/// standard error of f is about 5 % (the Cramér–Rao bound at the truth,
/// computed once from the projection's Jacobian, is 5.19 %; 3.1 % even with
/// C_x, C_y known), and no unbiased estimator meets the target. What is
/// asserted instead: over 16 noise draws the errors are as large as the
/// reported standard errors say, no larger, so the calibration is as good
/// as the data allow and says how good that is.
#[test]
fn willson_coplanar_case_with_his_noise_is_as_good_as_the_data_allow() {
    let (truth, world) = willson_coplanar();
    let (mut z2_f, mut z2_tz, mut sd_f_mean) = (0.0, 0.0, 0.0);
    let draws = 16;
    for seed in 0..draws {
        let mut noise = gauss(0xC0_91A4 + 7919 * seed);
        let image: Vec<_> = world
            .iter()
            .map(|x| {
                let xn = x + Vector3::new(noise(), noise(), noise()) * 0.04;
                let [u, v] = truth.project(&xn).unwrap().unwrap();
                [u + 0.02 * noise(), v + 0.02 * noise()]
            })
            .collect();
        let r = calibrate_tsai(&world, &image, &options()).unwrap();
        assert!(r.coplanar && r.converged);
        let sd = r.std_errors.expect("standard errors");
        let (sd_f, sd_tz) = (sd.f.unwrap(), sd.t[2].unwrap());
        let (df, dtz) = (r.camera.f - truth.f, r.camera.pose.t.z - truth.pose.t.z);
        eprintln!(
            "draw {seed}: f {:+.3} % (σ {:.3} %), T_z {dtz:+.1} mm (σ {sd_tz:.1}), κ1 {:+.2} %",
            100.0 * df / truth.f,
            100.0 * sd_f / truth.f,
            100.0 * (r.camera.kappa1 - truth.kappa1) / truth.kappa1
        );
        assert!(df.abs() < 4.0 * sd_f && dtz.abs() < 4.0 * sd_tz);
        z2_f += (df / sd_f).powi(2) / draws as f64;
        z2_tz += (dtz / sd_tz).powi(2) / draws as f64;
        sd_f_mean += sd_f / truth.f / draws as f64;
    }
    let (z_f, z_tz) = (z2_f.sqrt(), z2_tz.sqrt());
    eprintln!(
        "Willson's coplanar case: mean σ_f {:.2} %, RMS error / σ: f {z_f:.2}, T_z {z_tz:.2}",
        100.0 * sd_f_mean
    );
    assert!((0.5..1.6).contains(&z_f) && (0.5..1.6).contains(&z_tz));
    assert!(
        sd_f_mean > 0.03,
        "σ_f {sd_f_mean}: the data determine f better than measured"
    );
}

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/calib/tsai-bailus")
        .join(name)
}

/// The Bailey project's target: 3000×3000 px, 1.096 µm pixels.
fn bailus_options(objective: TsaiObjective) -> TsaiOptions {
    let sensor = TsaiSensor {
        dx: 1.096e-3,
        dy: 1.096e-3,
        ncx: 3000.0,
        nfx: 3000.0,
    };
    TsaiOptions {
        objective,
        ..TsaiOptions::new(sensor, [1499.5, 1499.5])
    }
}

#[test]
fn tsai_bailus_real_target_beats_the_peer() {
    let mut centres = Vec::new();
    for (side, peer_px) in [("left", 2.51), ("right", 3.58)] {
        let text = std::fs::read_to_string(fixture(&format!("{side}.csv"))).unwrap();
        let vbhas_calib::TsaiPoints { world, image } = parse_tsai_points(&text).unwrap();
        assert_eq!(world.len(), 26);
        // The target's axes are left-handed as seen (x grows to the left,
        // z to the right, y up; the peer's f comes out negative): mirror z.
        let e = calibrate_tsai(&world, &image, &bailus_options(TsaiObjective::Sensor)).unwrap_err();
        eprintln!("{side} as given: {e}");
        let world: Vec<_> = world.iter().map(|x| Vector3::new(x.x, x.y, -x.z)).collect();
        for objective in [TsaiObjective::Sensor, TsaiObjective::Pixel] {
            let r = calibrate_tsai(&world, &image, &bailus_options(objective)).unwrap();
            let c = r.camera;
            eprintln!(
                "{side} {objective:?}: mean {:.3} px (peer {peer_px}), rms {:.3}, max {:.3}; \
                 f {:.4} mm, κ1 {:.4e}, sx {:.5}, C ({:.1}, {:.1}), T {:?}",
                r.errors.mean_px,
                r.errors.rms_px,
                r.errors.max_px,
                c.f,
                c.kappa1,
                c.sx,
                c.cx,
                c.cy,
                c.pose.t.as_slice()
            );
            assert!(!r.coplanar);
            assert!(
                r.errors.mean_px <= peer_px,
                "{side} {objective:?}: mean {:.3} px > peer {peer_px}",
                r.errors.mean_px
            );
            if objective == TsaiObjective::Sensor {
                centres.push(-(c.pose.rotation().transpose() * c.pose.t));
            }
        }
    }
    // The peer's "baseline 32.50" is |T_left − T_right|, which is not the
    // distance between the cameras when their rotations differ (here by
    // 2.3°); its own camera centres −Rᵀ·T lie 23.11 mm apart.
    let baseline = (centres[0] - centres[1]).norm();
    eprintln!(
        "tsai-bailus baseline {baseline:.2} mm (peer: camera centres 23.11 mm apart, |ΔT| 32.50 mm)"
    );
    assert!((baseline - 23.11).abs() < 1.0, "baseline {baseline} mm");
}

#[test]
fn bad_input_is_refused_with_a_reason() {
    let truth = willson();
    let (world, image) = target(&truth, &PLANES, 0.0, 0.0);
    let o = options();
    let err =
        |w: &[Vector3<f64>], i: &[[f64; 2]], o: &TsaiOptions| calibrate_tsai(w, i, o).unwrap_err();
    // Too few points: 6 non-coplanar, 4 coplanar.
    let six: Vec<_> = [0, 1, 2, 150, 151, 250].iter().map(|&i| world[i]).collect();
    let six_px: Vec<_> = [0, 1, 2, 150, 151, 250].iter().map(|&i| image[i]).collect();
    let e = err(&six, &six_px, &o);
    assert!(
        matches!(
            e,
            CalibError::TooFewPoints {
                need: 7,
                found: 6,
                ..
            }
        ),
        "{e}"
    );
    let e = err(&world[..4], &image[..4], &o);
    assert!(
        matches!(
            e,
            CalibError::TooFewPoints {
                need: 5,
                found: 4,
                ..
            }
        ),
        "{e}"
    );
    // Mismatched counts.
    let e = err(&world, &image[..299], &o);
    assert!(matches!(e, CalibError::PointCountMismatch { .. }), "{e}");
    assert!(e.to_string().contains("299 image points"), "{e}");
    // NaN.
    let mut bad = image.clone();
    bad[7][1] = f64::NAN;
    let e = err(&world, &bad, &o);
    assert!(e.to_string().contains("image point 7"), "{e}");
    let mut bad = world.clone();
    bad[3].z = f64::INFINITY;
    let e = err(&bad, &image, &o);
    assert!(e.to_string().contains("target point 3"), "{e}");
    // Coincident and collinear targets.
    let same = vec![Vector3::new(1.0, 2.0, 3.0); 10];
    let e = err(&same, &image[..10], &o);
    assert!(e.to_string().contains("coincide"), "{e}");
    let line: Vec<_> = (0..10)
        .map(|i| Vector3::new(i as f64, 2.0 * i as f64, 0.0))
        .collect();
    let e = err(&line, &image[..10], &o);
    assert!(e.to_string().contains("collinear"), "{e}");
    // Coplanar points forced through the 3D method, and the reverse.
    let plane = &world[..100];
    let e = err(
        plane,
        &image[..100],
        &TsaiOptions {
            planarity: Planarity::NonCoplanar,
            ..o
        },
    );
    assert!(e.to_string().contains("coplanar method"), "{e}");
    let e = err(
        &world,
        &image,
        &TsaiOptions {
            planarity: Planarity::Coplanar,
            ..o
        },
    );
    assert!(e.to_string().contains("not coplanar"), "{e}");
    // A view that sees the plane edge-on: every image point on one line.
    let edge: Vec<[f64; 2]> = (0..100).map(|i| [100.0 + i as f64, 200.0]).collect();
    let e = err(plane, &edge, &o);
    assert!(matches!(e, CalibError::Degenerate { .. }), "{e}");
    // Image points that coincide.
    let e = err(&world, &vec![[287.5, 287.5]; 300], &o);
    assert!(matches!(e, CalibError::Degenerate { .. }), "{e}");
}

#[test]
fn tsai_points_csv_parses_and_reports_bad_lines() {
    let p = parse_tsai_points("X,Y,Z,u,v\n# a comment\n1,2,3,4.5,6\n\n7,8,9,10,11\n").unwrap();
    let (w, i) = (p.world, p.image);
    assert_eq!(w.len(), 2);
    assert_eq!(w[1], Vector3::new(7.0, 8.0, 9.0));
    assert_eq!(i[0], [4.5, 6.0]);
    let e = parse_tsai_points("x,y,z,u,v\n1,2,3,4\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "line 2, column 1: expected 5 fields X,Y,Z,u,v, found 4"
    );
    let e = parse_tsai_points("X,Y,Z,u,v\n1,2,abc,4,5\n").unwrap_err();
    assert_eq!(
        e.to_string(),
        "line 2, column 5: expected a finite number, found 'abc'"
    );
    let e = parse_tsai_points("1,2,3,4,5\n").unwrap_err();
    assert!(
        e.to_string().contains("expected the header X,Y,Z,u,v"),
        "{e}"
    );
    let e = parse_tsai_points("X,Y,Z,u,v\n1,2,3,nan,5\n").unwrap_err();
    assert!(e.to_string().contains("finite number"), "{e}");
}

#[test]
fn world_origin_in_the_view_plane_uses_the_offset_rule() {
    // Spec §6.4 T6.5: T_y ≈ 0 (the world origin on the camera's y_c = 0
    // plane, the book's "origin in the view plane") makes eq. 4-27
    // ill-conditioned; the target is shifted and the pose mapped back.
    let truth = TsaiCamera {
        pose: Pose {
            t: Vector3::new(-100.0, 0.5, 2000.0),
            ..willson().pose
        },
        ..willson()
    };
    for (noise_mm, noise_px) in [(0.0, 0.0), (0.04, 0.02)] {
        let (world, image) = target(&truth, &PLANES, noise_mm, noise_px);
        let r = calibrate_tsai(&world, &image, &options()).unwrap();
        let c = r.camera;
        let dt = c.pose.t - truth.pose.t;
        eprintln!(
            "T_y = 0.5 mm, noise {noise_mm} mm / {noise_px} px: offset {:?}, linear T_y {:.3}, \
             f {:.6} ΔT {:?}",
            r.world_offset.as_slice(),
            r.stages[0].camera.pose.t.y,
            c.f,
            dt.as_slice()
        );
        assert!(r.world_offset.norm() > 0.0, "the offset rule did not run");
        if noise_mm == 0.0 {
            assert!(
                (c.f - 70.0).abs() < 1e-6 && dt.amax() < 1e-6,
                "f {} ΔT {dt:?}",
                c.f
            );
        } else {
            assert!(
                ((c.f - 70.0) / 70.0).abs() < 1e-3 && dt.amax() < 1.0,
                "f {} ΔT {dt:?}",
                c.f
            );
        }
    }
}

#[test]
fn scale_factor_and_willson_compat() {
    // A pixel clock 2 % off (s_x = 1.02) is recovered exactly either way.
    let truth = TsaiCamera {
        sx: 1.02,
        ..willson()
    };
    let (world, image) = target(&truth, &PLANES, 0.0, 0.0);
    let compat = TsaiOptions {
        willson_compat: true,
        ..options()
    };
    assert_exact(
        &calibrate_tsai(&world, &image, &options()).unwrap().camera,
        &truth,
        "s_x = 1.02",
    );
    assert_exact(
        &calibrate_tsai(&world, &image, &compat).unwrap().camera,
        &truth,
        "s_x = 1.02, compat",
    );
    // E4.28 in the linear stage alone: without distortion and from the true
    // principal point, T_x = A4·T_y/s_x is exact and the book's (and
    // Willson's) A4·T_y is off by the factor s_x.
    let pinhole = TsaiCamera {
        kappa1: 0.0,
        ..truth
    };
    let (world, image) = target(&pinhole, &PLANES, 0.0, 0.0);
    let centred = TsaiOptions {
        image_centre: [truth.cx, truth.cy],
        ..options()
    };
    let lin = |o: &TsaiOptions| {
        let r = calibrate_tsai(&world, &image, o).unwrap();
        (r.stages[0].camera, r.world_offset)
    };
    let (fixed, _) = lin(&centred);
    let (book, offset) = lin(&TsaiOptions {
        willson_compat: true,
        ..centred
    });
    // |T_y| = 85 < 0.05·|T| here, so the offset rule ran: the linear stage
    // saw T′ = T − R·Δ and the book's rule scaled T′_x by s_x.
    let rd = truth.pose.rotation() * offset;
    let book_want = 1.02 * (-100.0 - rd.x) + rd.x;
    eprintln!(
        "linear T_x {:.9} (corrected), {:.9} (book; expected {book_want:.9} with the offset {:?}), true -100",
        fixed.pose.t.x,
        book.pose.t.x,
        offset.as_slice()
    );
    assert!((fixed.pose.t.x + 100.0).abs() < 1e-9, "{}", fixed.pose.t.x);
    assert!(
        (book.pose.t.x - book_want).abs() < 1e-9,
        "{}",
        book.pose.t.x
    );
    assert!((fixed.sx - 1.02).abs() < 1e-12 && (fixed.f - 70.0).abs() < 1e-9);
}
