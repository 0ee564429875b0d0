//! Accuracy of both solvers on real CMU motions (issue 7 item 6): exact 2D,
//! 2D with 2 px of noise, and the default skeleton with no focal length
//! (exact 2D and 2 px noise; there also `seq+len`, the sequence solver
//! fitting the subject's proportions, `fit_lengths`, whose bone ratios
//! against the truth's close the report).
//! A case of 0.25 px noise (true skeleton and camera) shows how little
//! noise the root choices stand. Another, `limbs ±0.5 %`, is exact 2D through the true camera on
//! the true skeleton with its limb bones 0.5 % off (thighs, upper arms
//! and head longer, shanks and forearms shorter): how much a skeleton
//! that is nearly right costs.
//! The sequence solver runs without its rigid stage (`seq-soft`) and with
//! it (`sequence`, the default). Each result is also fitted to its skeleton
//! and written as a BVH in centimetres, as `vbhas recon` does; that BVH,
//! re-read, is measured against the truth and against the positions it
//! was fitted to (`BVH-pts`: mean / max, mm).
//! `tools/recon_report.sh` runs it on the four clips, full length.
//!
//! Usage: `recon_report CLIP [--asf ASF] [--frames A:B] [--fps 30]
//! [--distance 4] [--azimuth 0] [--hfov 50] [--accel M/S²] [--iterations N]
//! [--rigid-iterations N] [--limit W] [--flip] [--prior W] [--rigid-cue]
//! [--noise-only] [--lengths-only] [--length-bounds N] [--cases 'PREFIX;..']
//! [--grid N] [--grid-span S] [--grid-sigma S]` (`--noise-only`: only the
//! 2 px noise case with the true skeleton and camera, only the `sequence`
//! solver, for slow options; `--lengths-only`: only the `seq+len` rows and
//! the ratios; `--length-bounds N`: `seq+len` takes its lengths from the
//! bounds, `ReconParams::length_bound_rounds`; `--cases`: only the cases
//! whose label starts with one of these; `--grid`, `--grid-span`,
//! `--grid-sigma`: `ReconParams::lift_grid` and its span and spread;
//! `--prior W`: the prior at weight W in the root choices too,
//! `prior_lift`; `--rigid-cue`: the book solver's `rigid_cue`; `--hfov`:
//! the scene camera's horizontal field of view, degrees, while the "no f"
//! rows assume `vbhas_calib::FALLBACK_HFOV_DEG` as `vbhas recon` does).

use std::path::PathBuf;
use vbhas_eval::{eval_3d, Joints3d};
use vbhas_motion::{
    bvh_bytes, fit_vbhas16, parse_bvh, read_asf_amc, read_bvh, retarget_vbhas16, vbhas16_skeleton,
    AsfReadOptions, BvhReadOptions, Skeleton, Unit,
};
use vbhas_recon::synth::{add_noise, joints3d as joints, scene};
use vbhas_recon::{observations, reconstruct, BodyModel, ReconParams, Solver, View};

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
    let hfov: f64 = get("--hfov").map_or(Ok(50.0), |s| s.parse())?;
    let mut motion = match get("--asf") {
        Some(asf) => read_asf_amc(asf.as_ref(), &clip, AsfReadOptions::default())?,
        None => read_bvh(&clip, BvhReadOptions::default())?,
    };
    motion = motion.resample(fps)?;
    if let Some(r) = get("--frames") {
        let (a, b) = r.split_once(':').ok_or("--frames A:B")?;
        motion = motion.slice(a.parse()?, b.parse::<usize>()?.min(motion.frames()))?;
    }
    let sc = scene(&motion, distance, azimuth, hfov)?;
    let truth = joints(&sc.truth, fps);
    let mut params = ReconParams::default();
    if let Some(a) = get("--accel") {
        params.accel_mps2 = a.parse()?;
    }
    if let Some(a) = get("--iterations") {
        params.refine_iterations = a.parse()?;
    }
    if let Some(a) = get("--rigid-iterations") {
        params.rigid_iterations = a.parse()?;
    }
    if args.iter().any(|a| a == "--flip") {
        params.flip_search = true;
    }
    if let Some(a) = get("--limit") {
        params.joint_limit_weight = a.parse()?;
    }
    if let Some(a) = get("--grid") {
        params.lift_grid = a.parse()?;
    }
    if let Some(a) = get("--grid-span") {
        params.lift_grid_span = a.parse()?;
    }
    if let Some(a) = get("--grid-sigma") {
        params.lift_grid_sigma = a.parse()?;
    }
    if args.iter().any(|a| a == "--rigid-cue") {
        params.rigid_cue = true;
    }
    if let Some(a) = get("--length-bounds") {
        params.length_bound_rounds = a.parse()?;
    }
    if let Some(a) = get("--prior") {
        params.prior_weight = a.parse()?;
        params.prior_lift = true;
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
        "{:<34} {:>9} {:>9} {:>7} {:>9} {:>7} {:>13} {:>7}",
        "case", "solver", "MPJPE mm", "PA mm", "BVH MPJPE", "BVH PA", "BVH-pts mm", "secs"
    );
    let noisy = add_noise(&sc.track, 2.0, 1);
    let slightly = add_noise(&sc.track, 0.25, 1);
    // Default skeleton, no focal length: `vbhas recon`'s HFOV fallback (the
    // scene's own unless --hfov says otherwise) and the default
    // camera→world mapping; PA-MPJPE is what compares, as the world frames
    // differ.
    let default_skeleton = vbhas16_skeleton(1.75, Unit::M)?;
    let default_model = BodyModel::from_skeleton(&default_skeleton)?;
    let true_skeleton = retarget_vbhas16(&motion, None)?.skeleton;
    let fallback = View::hfov_only(vbhas_calib::FALLBACK_HFOV_DEG, [640, 480]);
    let off_limbs = vbhas_recon::synth::limbs_off(&sc.model, 0.005)?;
    let off_skeleton = off_limbs.apply_to(&true_skeleton)?;
    type Case<'a> = (
        &'a str,
        &'a vbhas_motion::Track2d,
        &'a BodyModel,
        &'a Skeleton,
        &'a View,
    );
    let cases: [Case; 6] = [
        (
            "exact 2D, true skeleton+camera",
            &sc.track,
            &sc.model,
            &true_skeleton,
            &sc.view,
        ),
        (
            "2 px noise, true skeleton+camera",
            &noisy,
            &sc.model,
            &true_skeleton,
            &sc.view,
        ),
        (
            "0.25 px noise, true skel+camera",
            &slightly,
            &sc.model,
            &true_skeleton,
            &sc.view,
        ),
        (
            "exact 2D, limbs ±0.5 %, camera",
            &sc.track,
            &off_limbs,
            &off_skeleton,
            &sc.view,
        ),
        (
            "exact 2D, default skel, no f",
            &sc.track,
            &default_model,
            &default_skeleton,
            &fallback,
        ),
        (
            "2 px noise, default skel, no f",
            &noisy,
            &default_model,
            &default_skeleton,
            &fallback,
        ),
    ];
    let soft = ReconParams {
        rigid: false,
        ..params.clone()
    };
    let fit = ReconParams {
        fit_lengths: true,
        ..params.clone()
    };
    let noise_only = args.iter().any(|a| a == "--noise-only");
    // `--cases 'a;b'`: only the cases whose label starts with one of these.
    let only: Option<Vec<String>> =
        get("--cases").map(|c| c.split(';').map(str::to_string).collect());
    let lengths_only = args.iter().any(|a| a == "--lengths-only");
    let mut ratios = Vec::new();
    for (label, track, model, skeleton, view) in cases {
        if noise_only && !label.starts_with("2 px noise, true")
            || only
                .as_ref()
                .is_some_and(|o| !o.iter().any(|c| label.starts_with(c.as_str())))
        {
            continue;
        }
        let default_skel = label.contains("default skel");
        let obs = observations(track, None, view)?;
        for (solver, name, p) in [
            (Solver::Book, "book", &params),
            (Solver::Sequence, "seq-soft", &soft),
            (Solver::Sequence, "sequence", &params),
            (Solver::Sequence, "seq+len", &fit),
        ] {
            if noise_only && name != "sequence"
                || !default_skel && name == "seq+len"
                || lengths_only && name != "seq+len"
            {
                continue;
            }
            let t0 = std::time::Instant::now();
            let rec = reconstruct(solver, &obs, view, model, None, p)?;
            let secs = t0.elapsed().as_secs_f64();
            let world = rec.world_points(view);
            let result = joints(&world, fps);
            let r = eval_3d(&truth, &result, None)?;
            // What `vbhas recon -o x.bvh` writes, read back: on the
            // fitted lengths when they were fitted.
            let fitted_skeleton = if name == "seq+len" {
                ratios.push((label, rec.fitted.clone().unwrap_or(model.clone())));
                rec.fitted.as_ref().unwrap_or(model).apply_to(skeleton)?
            } else {
                skeleton.clone()
            };
            let fitted = fit_vbhas16(&fitted_skeleton, &world, 1.0 / fps)?;
            let bvh = parse_bvh(&bvh_bytes(&fitted.with_unit(Unit::Cm)), Default::default())?;
            let from_bvh = Joints3d::from_motion(&bvh, None)?;
            let b = eval_3d(&truth, &from_bvh, None)?;
            let (mut sum, mut max) = (0.0, 0.0f64);
            for (f, p) in from_bvh.frames.iter().zip(&world) {
                for (x, y) in f.iter().zip(p) {
                    let e = x.map_or(f64::NAN, |x| x.distance(*y));
                    sum += e;
                    max = max.max(e);
                }
            }
            let gap_mm = 1e3 * sum / (16 * world.len()) as f64;
            println!(
                "{label:<34} {name:>9} {:>9.1} {:>7.1} {:>9.1} {:>7.1} {:>13} {:>7.3}",
                r.mpjpe_mm.unwrap_or(f64::NAN),
                r.pa_mpjpe_mm.unwrap_or(f64::NAN),
                b.mpjpe_mm.unwrap_or(f64::NAN),
                b.pa_mpjpe_mm.unwrap_or(f64::NAN),
                format!("{gap_mm:.4}/{:.4}", max * 1e3),
                secs
            );
        }
    }
    // Proportions: each bone pair's length over the truth's, both scaled
    // to the same summed length of the 15 bones.
    let norm = |m: &BodyModel| -> Vec<f64> {
        let b = &m.bone;
        let total: f64 = b.iter().sum();
        PAIRS
            .iter()
            .map(|&(l, r)| (b[l] + b[r]) / total)
            .chain([m.rigid[15] / total, m.rigid[18] / total])
            .collect()
    };
    let t = norm(&sc.model);
    let show = |what: &str, m: &BodyModel| {
        let v = norm(m);
        // A bone the truth lacks (CMU's neck) has no ratio.
        let q: Vec<Option<f64>> = v
            .iter()
            .zip(&t)
            .map(|(a, b)| (*b > 1e-4).then(|| a / b))
            .collect();
        let known: Vec<f64> = q.iter().flatten().copied().collect();
        let mean = known.iter().map(|x| (x - 1.0).abs()).sum::<f64>() / known.len() as f64;
        let cells: Vec<String> = q
            .iter()
            .map(|x| x.map_or("-".into(), |x| format!("{x:.3}")))
            .collect();
        println!(
            "{what:<34} {} | mean |ratio-1| {:.1} %",
            cells.join(" "),
            100.0 * mean
        );
    };
    println!(
        "bone ratios over the truth's (sums of bones equal): hips spine thigh shank neck shoulder head upper-arm forearm | shoulder width, hip width"
    );
    show("default skeleton", &default_model);
    for (label, m) in &ratios {
        show(&format!("fitted, {label}"), m);
    }
    Ok(())
}

/// The left and right joint of each length group (the same joint twice
/// for the spine, neck and head).
const PAIRS: [(usize, usize); 9] = {
    use vbhas_motion::v16 as j;
    [
        (j::L_HIP, j::R_HIP),
        (j::CHEST, j::CHEST),
        (j::L_KNEE, j::R_KNEE),
        (j::L_ANKLE, j::R_ANKLE),
        (j::NECK, j::NECK),
        (j::L_SHOULDER, j::R_SHOULDER),
        (j::HEAD, j::HEAD),
        (j::L_ELBOW, j::R_ELBOW),
        (j::L_WRIST, j::R_WRIST),
    ]
};
