//! Accuracy of both solvers on real CMU motions (issue 7 item 6): exact 2D,
//! 2D with 2 px of noise, and the default skeleton with no focal length.
//! `tools/recon_report.sh` runs it on the four clips, full length.
//!
//! Usage: `recon_report CLIP [--asf ASF] [--frames A:B] [--fps 30]
//! [--distance 4] [--azimuth 0] [--accel M/S²] [--iterations N] [--limit W]`.

use glam::DVec3;
use std::path::PathBuf;
use vbhas_eval::{eval_3d, Joints3d};
use vbhas_motion::{
    read_asf_amc, read_bvh, vbhas16_skeleton, AsfReadOptions, BvhReadOptions, Unit,
};
use vbhas_recon::synth::{add_noise, scene};
use vbhas_recon::{observations, reconstruct, BodyModel, ReconParams, Solver, View};

fn joints(points: &[[DVec3; 16]], fps: f64) -> Joints3d {
    Joints3d {
        fps,
        names: vbhas_motion::VBHAS16_JOINTS
            .iter()
            .map(|s| s.to_string())
            .collect(),
        parents: vbhas_motion::VBHAS16_PARENTS.to_vec(),
        frames: points
            .iter()
            .map(|p| p.iter().map(|&x| Some(x)).collect())
            .collect(),
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let clip = PathBuf::from(args.first().ok_or("usage: recon_report CLIP [--asf ASF]")?);
    let fps: f64 = get("--fps").map_or(Ok(30.0), |s| s.parse())?;
    let distance: f64 = get("--distance").map_or(Ok(4.0), |s| s.parse())?;
    let azimuth: f64 = get("--azimuth").map_or(Ok(0.0), |s| s.parse())?;
    let mut motion = match get("--asf") {
        Some(asf) => read_asf_amc(asf.as_ref(), &clip, AsfReadOptions::default())?,
        None => read_bvh(&clip, BvhReadOptions::default())?,
    };
    motion = motion.resample(fps)?;
    if let Some(r) = get("--frames") {
        let (a, b) = r.split_once(':').ok_or("--frames A:B")?;
        motion = motion.slice(a.parse()?, b.parse::<usize>()?.min(motion.frames()))?;
    }
    let sc = scene(&motion, distance, azimuth, 50.0)?;
    let truth = joints(&sc.truth, fps);
    let mut params = ReconParams::default();
    if let Some(a) = get("--accel") {
        params.accel_mps2 = a.parse()?;
    }
    if let Some(a) = get("--iterations") {
        params.refine_iterations = a.parse()?;
    }
    if let Some(a) = get("--limit") {
        params.joint_limit_weight = a.parse()?;
    }
    let name = clip
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    println!(
        "{name}: {} frames at {fps} fps, camera {distance} m away, f = {:.0} px",
        sc.truth.len(),
        sc.view.camera.intrinsics.fx
    );
    println!(
        "{:<34} {:>10} {:>10} {:>10} {:>9}",
        "case", "solver", "MPJPE mm", "PA mm", "secs"
    );
    let noisy = add_noise(&sc.track, 2.0, 1);
    // Default skeleton, no focal length: the 50° HFOV fallback (the truth
    // camera is also 50°) and the default camera→world mapping; PA-MPJPE
    // is what compares, as the world frames differ.
    let default_model = BodyModel::from_skeleton(&vbhas16_skeleton(1.75, Unit::M)?)?;
    let fallback = View::focal_only(sc.view.camera.intrinsics.fx, [640, 480]);
    let cases: [(&str, &vbhas_motion::Track2d, &BodyModel, &View); 3] = [
        (
            "exact 2D, true skeleton+camera",
            &sc.track,
            &sc.model,
            &sc.view,
        ),
        (
            "2 px noise, true skeleton+camera",
            &noisy,
            &sc.model,
            &sc.view,
        ),
        (
            "2 px noise, default skel, no f",
            &noisy,
            &default_model,
            &fallback,
        ),
    ];
    for (label, track, model, view) in cases {
        let obs = observations(track, None, view)?;
        for solver in [Solver::Book, Solver::Sequence] {
            let t0 = std::time::Instant::now();
            let rec = reconstruct(solver, &obs, view, model, None, &params)?;
            let secs = t0.elapsed().as_secs_f64();
            let result = joints(&rec.world_points(view), fps);
            let r = eval_3d(&truth, &result, None)?;
            println!(
                "{label:<34} {:>10} {:>10.1} {:>10.1} {:>9.3}",
                format!("{solver:?}").to_lowercase(),
                r.mpjpe_mm.unwrap_or(f64::NAN),
                r.pa_mpjpe_mm.unwrap_or(f64::NAN),
                secs
            );
        }
    }
    Ok(())
}
