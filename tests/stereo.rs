//! Rigs end to end (issue 4 items 7 and 9): `vbhas render --rig` of a real
//! clip through three cameras (one with lens distortion), then `vbhas recon
//! --rig` triangulates the truth track back to the truth 3D, and `vbhas
//! calib rectify` turns a rendered pair so that each marker lies on one row
//! of both images. Bad input fails with exit 1 and writes nothing.

#[allow(dead_code)] // Helpers other end-to-end tests use.
mod util;

use std::path::{Path, PathBuf};
use util::{fixture, scratch, vbhas};
use vbhas_eval::{eval_3d, Joints3d};
use vbhas_motion::camera::RigDocument;
use vbhas_motion::{JointState, Points3d, Track2d};

const CLIP: &str = "cmu-misc/131_01.bvh";
/// Frames rendered (131_01 at 30 fps).
const FRAMES: usize = 6;

/// Renders FRAMES frames of 131_01 with markers through a rig of three
/// 320×240 cameras round its start position, `cam1` with a barrel lens;
/// returns the render folder (frames, truth, `rig.json`).
fn setup(d: &Path) -> PathBuf {
    let rig0 = d.join("rig0.json");
    vbhas()
        .args(["camera", "--size", "320x240", "--fov-deg", "45"])
        .args(["--eye", "-0.5,1.3,1.0", "--eye", "0.9,1.1,1.0"])
        .args(["--eye", "2.6,1.5,-0.8", "--look-at", "0.27,0.95,-1.85"])
        .arg("-o")
        .arg(&rig0)
        .assert()
        .success();
    let mut rig = RigDocument::from_json(&std::fs::read(&rig0).unwrap()).unwrap();
    rig.cameras[1].camera.dist = [-0.18, 0.04, 5e-4, -3e-4, 0.0];
    std::fs::write(&rig0, rig.to_json().unwrap()).unwrap();
    let out = d.join("r");
    vbhas()
        .arg("render")
        .arg(fixture(CLIP))
        .arg("--rig")
        .arg(&rig0)
        .arg("--out")
        .arg(&out)
        .args(["--fps", "30", "--frames", &format!("0:{FRAMES}")])
        .args(["--look", "markers"])
        .assert()
        .success();
    out
}

fn read<T>(path: &Path, f: fn(&[u8]) -> vbhas_motion::Result<T>) -> T {
    f(&std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Runs `vbhas recon TRACK --rig RIG -o OUT.points3d.json` and reads it.
fn recon(track: &Path, rig: &Path, out: &Path) -> Points3d {
    vbhas()
        .arg("recon")
        .arg(track)
        .arg("--rig")
        .arg(rig)
        .arg("-o")
        .arg(out)
        .assert()
        .success();
    read(out, Points3d::from_json)
}

/// (largest, mean) world error of the confident joints, mm, and how many.
fn confident_error_mm(truth: &Points3d, p: &Points3d) -> (f64, f64, usize) {
    let (mut max, mut sum, mut n) = (0.0f64, 0.0, 0);
    for (t, r) in truth.frames.iter().zip(&p.frames) {
        for j in 0..16 {
            if r.confidence[j] > 0.0 {
                let e = (r.positions[j].unwrap() - t.positions[j].unwrap()).length() * 1e3;
                max = max.max(e);
                sum += e;
                n += 1;
            }
        }
    }
    (max, sum / n.max(1) as f64, n)
}

/// Runs a command expecting exit 1 with `want` in stderr and `never` not
/// created.
fn refused(cmd: &mut assert_cmd::Command, want: &str, never: &Path) {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(want), "expected '{want}' in: {err}");
    assert!(!never.exists(), "{} was written", never.display());
}

#[test]
fn rig_triangulation_and_rectification() {
    let dir = scratch();
    let d = dir.path();
    let r = setup(d);
    let (rig, track_path) = (r.join("rig.json"), r.join("truth.track2d.json"));
    let truth = read(&r.join("truth.points3d.json"), Points3d::from_json);
    let track = read(&track_path, Track2d::from_json);
    assert_eq!(track.cameras.len(), 3);

    // (a) Exact 2D: the triangulated joints are the truth.
    let p = recon(&track_path, &rig, &d.join("p.points3d.json"));
    assert_eq!(p.frames.len(), FRAMES);
    let (max_mm, mean_mm, n) = confident_error_mm(&truth, &p);
    let seen_twice = (0..FRAMES)
        .flat_map(|k| (0..16).map(move |j| (k, j)))
        .filter(|&(k, j)| {
            let ok = |c: &vbhas_motion::CameraTrack| c.frames[k].state[j] == JointState::Ok;
            track.cameras.iter().filter(|c| ok(c)).count() >= 2
        })
        .count();
    eprintln!(
        "exact 2D: {n} of {} joints triangulated ({seen_twice} seen by ≥ 2 cameras), \
         error mean {mean_mm:.2e} mm, max {max_mm:.2e} mm",
        FRAMES * 16
    );
    assert_eq!(n, seen_twice);
    assert!(max_mm < 1e-3, "exact 2D: max error {max_mm:e} mm");
    let mpjpe = eval_3d(
        &Joints3d::from_points3d(&truth),
        &Joints3d::from_points3d(&p),
        None,
    )
    .unwrap()
    .mpjpe_mm
    .unwrap();
    eprintln!("exact 2D: root-aligned MPJPE over all joints {mpjpe:.3} mm");

    // BVH out: the subject's skeleton fitted to the triangulated joints.
    let bvh_path = d.join("exact.bvh");
    vbhas()
        .arg("recon")
        .arg(&track_path)
        .arg("--rig")
        .arg(&rig)
        .arg("--skeleton")
        .arg(fixture(CLIP))
        .arg("-o")
        .arg(&bvh_path)
        .assert()
        .success();
    let m = vbhas_motion::read_bvh(&bvh_path, Default::default()).unwrap();
    let fk = Joints3d::from_motion(&m, None).unwrap();
    let fit = eval_3d(&Joints3d::from_points3d(&truth), &fk, None)
        .unwrap()
        .mpjpe_mm
        .unwrap();
    // Measured 5.7 mm, the fit's own FK error (`-v`): the render's truth
    // joints are the BVH's, whose vbhas16 distances are not rigid (spine
    // joints between Chest and the shoulders bend), as `vbhas convert
    // truth.points3d.json --skeleton-from 131_01.bvh` gives too.
    eprintln!("exact 2D, BVH fit: MPJPE {fit:.3} mm");
    assert!(fit < 10.0, "BVH fit {fit} mm");

    // A joint occluded in all but one camera gets confidence 0, and its
    // position comes from its neighbouring frames.
    let mut t = track.clone();
    let wrist = t.joint_index("L_Wrist").unwrap();
    for c in &mut t.cameras {
        for f in &mut c.frames[1..4] {
            f.state[wrist] = JointState::Ok;
        }
    }
    for c in &mut t.cameras[1..] {
        c.frames[2].state[wrist] = JointState::Occluded;
    }
    let occluded = d.join("occluded.json");
    std::fs::write(&occluded, t.to_json().unwrap()).unwrap();
    let q = recon(&occluded, &rig, &d.join("q.points3d.json"));
    let pos = |p: &Points3d, k: usize| p.frames[k].positions[wrist].unwrap();
    assert_eq!(q.frames[2].confidence[wrist], 0.0);
    assert!(q.frames[1].confidence[wrist] > 0.9);
    let mid = 0.5 * (pos(&q, 1) + pos(&q, 3));
    assert!((pos(&q, 2) - mid).length() < 1e-9);

    // 0.5 px Gaussian noise on every pixel of every camera.
    let noisy = d.join("noisy.json");
    let t = vbhas_recon::synth::add_noise(&track, 0.5, 11);
    std::fs::write(&noisy, t.to_json().unwrap()).unwrap();
    let log = d.join("log.json");
    vbhas()
        .arg("recon")
        .arg(&noisy)
        .arg("--rig")
        .arg(&rig)
        .args(["--height", "1.7", "--log"])
        .arg(&log)
        .arg("-o")
        .arg(d.join("noisy.bvh"))
        .arg("--points")
        .arg(d.join("noisy.points3d.json"))
        .assert()
        .success();
    let pn = read(&d.join("noisy.points3d.json"), Points3d::from_json);
    let (max_mm, mean_mm, _) = confident_error_mm(&truth, &pn);
    let log: serde_json::Value = serde_json::from_slice(&std::fs::read(&log).unwrap()).unwrap();
    let rms = log["reprojection_rms_px"].as_f64().unwrap();
    eprintln!(
        "0.5 px noise: error mean {mean_mm:.2} mm, max {max_mm:.2} mm, reprojection {rms:.3} px rms"
    );
    assert_eq!(log["vbhas"], "triangulation_log");
    assert_eq!(log["frames"].as_array().unwrap().len(), FRAMES);
    // Measured 5.6 mm mean, 27.8 mm max (seed 11), 0.48 px rms.
    assert!(mean_mm < 8.0 && max_mm < 40.0, "{mean_mm} {max_mm}");
    assert!(rms > 0.2 && rms < 0.7, "{rms} px");
    let bvh = vbhas_motion::read_bvh(&d.join("noisy.bvh"), Default::default()).unwrap();
    assert_eq!(bvh.frames(), FRAMES);

    // (b) Rectification of frame 0 of cam0 and cam1 (the one with a lens).
    let rect = d.join("rect");
    let frame = |c: &str| r.join(c).join("00000.png");
    vbhas()
        .args(["calib", "rectify", "--rig"])
        .arg(&rig)
        .args(["--pair", "cam0,cam1"])
        .arg(frame("cam0"))
        .arg(frame("cam1"))
        .arg("-o")
        .arg(&rect)
        .assert()
        .success();
    let rr = read(&rect.join("rectified.rig.json"), RigDocument::from_json);
    let rc = rr.cameras().unwrap();
    assert_eq!(rc.len(), 2);
    assert_eq!(rc[0].1.distortion, vbhas_calib::Distortion::NONE);
    // Truth pixels of a joint, through rectify_point, share their row; the
    // rectified cameras put the truth 3D there.
    let rig_doc = read(&rig, RigDocument::from_json);
    let cams = rig_doc.cameras().unwrap();
    let pair = vbhas_calib::rectify_pair(&cams[0].1, &cams[1].1).unwrap();
    let k = &pair.rectification;
    let (mut row_px, mut cam_px) = (0.0f64, 0.0f64);
    let mut rows = Vec::new();
    for j in 0..16 {
        let (a, b) = (
            track.cameras[0].frames[0].px[j].unwrap(),
            track.cameras[1].frames[0].px[j].unwrap(),
        );
        let ra = vbhas_calib::rectify_point(&cams[0].1, &k.r_left, &k.k, a).unwrap();
        let rb = vbhas_calib::rectify_point(&cams[1].1, &k.r_right, &k.k, b).unwrap();
        row_px = row_px.max((ra[1] - rb[1]).abs());
        let x = truth.frames[0].positions[j].unwrap();
        let x = nalgebra::Vector3::new(x.x, x.y, x.z);
        let pa = rc[0].1.project(&x).unwrap();
        cam_px = cam_px.max((pa[0] - ra[0]).hypot(pa[1] - ra[1]));
        let both_ok = (0..2).all(|c| track.cameras[c].frames[0].state[j] == JointState::Ok);
        if both_ok {
            rows.push((j, [a, b], [ra, rb]));
        }
    }
    assert!(row_px < 1e-6, "rectified rows differ by {row_px:e} px");
    // The rectified pixels triangulate through rectified.rig.json to the truth.
    let mut tri_mm = 0.0f64;
    for (j, _, rp) in &rows {
        let x = truth.frames[0].positions[*j].unwrap();
        let t = vbhas_calib::triangulate(&[rc[0].1, rc[1].1], rp).unwrap();
        tri_mm = tri_mm.max((t.point - nalgebra::Vector3::new(x.x, x.y, x.z)).norm() * 1e3);
    }
    assert!(
        tri_mm < 1e-6,
        "rectified triangulation off by {tri_mm:e} mm"
    );
    assert!(
        cam_px < 1e-6,
        "rectified camera vs rectify_point {cam_px:e} px"
    );
    // In the rectified images, each visible marker's centroid rows agree.
    let img =
        |c: &str, dir: &Path| vbhas_render::read_frame(&dir.join(c).join("00000.png")).unwrap();
    let (src, dst) = (
        [img("cam0", &r), img("cam1", &r)],
        [img("cam0", &rect), img("cam1", &rect)],
    );
    let (mut worst, mut sum) = (0.0f64, 0.0);
    let mut measured = 0;
    for (j, px, rp) in &rows {
        let mut centroid_rows = [0.0; 2];
        let mut enough = true;
        for c in 0..2 {
            let p = src[c]
                .get_pixel(px[c][0].round() as u32, px[c][1].round() as u32)
                .0;
            let saturated = |q: [u8; 3]| q.iter().max().unwrap() - q.iter().min().unwrap() > 80;
            if !saturated(p) {
                enough = false;
                break;
            }
            let (mut sum, mut count) = (0.0, 0);
            let (u0, v0) = (rp[c][0].round() as i64, rp[c][1].round() as i64);
            for v in v0 - 10..=v0 + 10 {
                for u in u0 - 10..=u0 + 10 {
                    let (w, h) = dst[c].dimensions();
                    if u < 0 || v < 0 || u >= i64::from(w) || v >= i64::from(h) {
                        continue;
                    }
                    let q = dst[c].get_pixel(u as u32, v as u32).0;
                    let close = (0..3).all(|i| (i32::from(q[i]) - i32::from(p[i])).abs() < 40);
                    if close && saturated(q) {
                        sum += v as f64;
                        count += 1;
                    }
                }
            }
            if count < 12 {
                enough = false;
                break;
            }
            centroid_rows[c] = sum / f64::from(count);
        }
        if enough {
            measured += 1;
            let e = (centroid_rows[0] - centroid_rows[1]).abs();
            eprintln!("  marker {j}: centroid rows {centroid_rows:.2?}, Δ {e:.3} px");
            worst = worst.max(e);
            sum += e;
        }
    }
    let mean = sum / f64::from(measured.max(1));
    eprintln!(
        "rectified images: {measured} markers, centroid rows differ by {mean:.3} px mean, \
         {worst:.3} px max"
    );
    // Measured 0.40 px mean, 0.78 px max: a marker is a band round its
    // limb, and the limb hides a different part of it in each view, so a
    // blob's centroid sits up to ~1.3 px off its joint's rectified row (the
    // joints themselves agree to 1e-6 px above).
    assert!(measured >= 5, "only {measured} markers measured");
    assert!(
        mean < 0.5 && worst < 1.0,
        "marker centroid rows differ by {mean:.3} px mean, {worst:.3} px max"
    );

    // Two frame folders: every frame pair, named as its source.
    let rect_all = d.join("rect_all");
    vbhas()
        .args(["calib", "rectify", "--rig"])
        .arg(&rig)
        .args(["--pair", "cam0,cam1"])
        .arg(r.join("cam0"))
        .arg(r.join("cam1"))
        .arg("-o")
        .arg(&rect_all)
        .assert()
        .success();
    for c in ["cam0", "cam1"] {
        let frames = vbhas_render::frame_paths(&rect_all.join(c)).unwrap();
        assert_eq!(frames.len(), FRAMES, "{c}");
        assert!(frames[0].ends_with(format!("{c}/00000.png")));
    }
    assert_eq!(
        std::fs::read(rect_all.join("cam1/00000.png")).unwrap(),
        std::fs::read(rect.join("cam1/00000.png")).unwrap()
    );

    // (c) Bad input: each a clear error, exit 1, nothing written.
    let never = d.join("never.points3d.json");
    let mut short = read(&rig, RigDocument::from_json);
    short.cameras.pop();
    let short_rig = d.join("short.rig.json");
    std::fs::write(&short_rig, short.to_json().unwrap()).unwrap();
    refused(
        vbhas()
            .arg("recon")
            .arg(&track_path)
            .arg("--rig")
            .arg(&short_rig)
            .arg("-o")
            .arg(&never),
        "the rig has no camera 'cam2': the track's cameras are cam0, cam1, cam2, the rig's cam0, cam1",
        &never,
    );
    let mut one = track.clone();
    one.cameras.truncate(1);
    let one_path = d.join("one.json");
    std::fs::write(&one_path, one.to_json().unwrap()).unwrap();
    refused(
        vbhas()
            .arg("recon")
            .arg(&one_path)
            .arg("--rig")
            .arg(&rig)
            .arg("-o")
            .arg(&never),
        "triangulation needs a track of at least 2 cameras, found 1 (cam0)",
        &never,
    );
    let text = std::fs::read_to_string(&track_path).unwrap();
    let nan = d.join("nan.json");
    std::fs::write(&nan, text.replacen("\"px\": [\n", "\"px\": [\n NaN,", 1)).unwrap();
    refused(
        vbhas()
            .arg("recon")
            .arg(&nan)
            .arg("--rig")
            .arg(&rig)
            .arg("-o")
            .arg(&never),
        "nan.json",
        &never,
    );
    // --rig with a monocular camera or solver is bad usage.
    let out = vbhas()
        .arg("recon")
        .arg(&track_path)
        .arg("--rig")
        .arg(&rig)
        .args(["--solver", "book"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be used with"));
    // Images of a size the rig's cameras do not have.
    let small = d.join("small.png");
    image::RgbImage::new(64, 48).save(&small).unwrap();
    let never_dir = d.join("never");
    refused(
        vbhas()
            .args(["calib", "rectify", "--rig"])
            .arg(&rig)
            .args(["--pair", "cam0,cam1"])
            .arg(frame("cam0"))
            .arg(&small)
            .arg("-o")
            .arg(&never_dir),
        "small.png: the image is 64x48 px, but camera 'cam1'",
        &never_dir.join("rectified.rig.json"),
    );
    assert!(!never_dir.exists(), "the output folder it created is gone");
    // A rig of three cameras needs --pair.
    let out = vbhas()
        .args(["calib", "rectify", "--rig"])
        .arg(&rig)
        .arg(frame("cam0"))
        .arg(frame("cam1"))
        .arg("-o")
        .arg(&never_dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("choose two with --pair"));
}
