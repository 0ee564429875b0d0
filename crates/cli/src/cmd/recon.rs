//! `vbhas recon`: 3D joint positions from a monocular 2D track (book
//! §2.1.3; spec 02 §3.10–3.11), by the book's solver or the sequence solver,
//! or from a multi-camera track and its rig by triangulation (book §4.3.3).

use crate::cmd::usage;
use crate::io::{
    has_extension, read_file, read_file_or_stdin, vbhas16_skeleton_of, write_together, Output,
};
use crate::msg;
use anyhow::Context;
use std::path::{Path, PathBuf};
use vbhas_calib::FALLBACK_HFOV_DEG;
use vbhas_motion::camera::CameraDocument;
use vbhas_motion::camera::RigDocument;
use vbhas_motion::{bvh_bytes, fit_vbhas16_report, vbhas16_skeleton, Skeleton, Track2d, Unit};
use vbhas_recon::{
    observations, reconstruct, triangulate_track, triangulation_log_json, BodyModel,
    MultiviewParams, ReconParams, Solver, View,
};

/// Lifts a 2D joint track to 3D joint positions.
///
/// The track's 16 vbhas16 joints are lifted through the camera: the key
/// triangle (shoulders, chest) by its pose in frame 0, every other joint on
/// its viewing ray at its bone's length from a known neighbour. `--solver
/// book` resolves each joint's two roots frame by frame as the book does
/// (anatomy and brightness in frame 0, then continuity); `sequence`
/// (default) chooses them for the whole clip by dynamic programming and
/// refines all frames together, last as poses of the skeleton, so that every
/// bone keeps its length and the BVH reproduces the points3d (`"rigid":
/// false` in --params turns that stage off). Without --skeleton the
/// subject's proportions are fitted from the clip first (`"fit_lengths":
/// false` in --params keeps the default skeleton's) and the BVH is
/// written on them. Positions are in the camera
/// document's world; with only --focal, in the default world of spec 02
/// §1.2 (x right, y up, z towards the camera, origin at the camera). Joints
/// lost in the track get confidence 0.
///
/// With --rig, the track holds two or more cameras named as in the rig
/// document, and each joint of each frame is triangulated (linear, then
/// reprojection error refined) from every camera where it is `ok` or
/// `interpolated`; positions are in the rig's world. A joint fewer than two
/// cameras see is interpolated in time from its neighbouring frames with
/// confidence 0. --log then writes a triangulation_log (reprojection RMS
/// per frame) and --params takes the triangulation's parameters.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas recon stereo/truth.track2d.json --rig stereo/rig.json -o walk.points3d.json -v\n  \
    vbhas recon walk.track2d.json --camera cam.json --skeleton walk.bvh -o walk.bvh --points walk.points3d.json\n  \
    vbhas recon walk.track2d.json --focal 686 --solver book --frames frames/ -o j.points3d.json --log log.json\n  \
    vbhas track frames/ --labels first.json | vbhas recon - --camera cam.json > walk.bvh")]
pub struct Args {
    /// A track2d document; `-` (the default) reads stdin.
    #[arg(value_name = "TRACK2D", default_value = "-")]
    pub input: PathBuf,
    #[command(flatten)]
    pub subject: SubjectArgs,
    /// Which camera of the track (by name), when it has several.
    #[arg(long, value_name = "NAME")]
    pub view: Option<String>,
    /// A rig document naming the track's cameras: triangulate them all.
    #[arg(long, value_name = "RIG.json", conflicts_with_all = ["camera", "focal", "solver", "view", "frames"])]
    pub rig: Option<PathBuf>,
    /// The video frames (folder), for the book's brightness cue in frame 0.
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// The frame number of the --frames folder's first file (default 0), as
    /// `vbhas track --first-frame`.
    #[arg(long, value_name = "N", default_value_t = 0, requires = "frames")]
    pub first_frame: usize,
    /// Parameters as JSON (fields of --print-params, which with --rig shows
    /// the triangulation's; missing ones default).
    #[arg(long, value_name = "FILE.json")]
    pub params: Option<PathBuf>,
    /// Print the default parameters as JSON and exit.
    #[arg(long)]
    pub print_params: bool,
    /// Output: BVH of the fitted skeleton (cm), or a points3d document when
    /// the name ends in .json; stdout (BVH) when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Also write the points3d document here.
    #[arg(long, value_name = "PATH")]
    pub points: Option<PathBuf>,
    /// Write the decision log (recon_log JSON; with --rig a
    /// triangulation_log) here.
    #[arg(long, value_name = "PATH")]
    pub log: Option<PathBuf>,
}

/// The camera, the subject and the solver: what `vbhas recon` and `vbhas
/// capture` both take.
#[derive(clap::Args)]
pub struct SubjectArgs {
    /// A camera document: K, lens, and the world the output is written in.
    #[arg(long, value_name = "CAMERA.json", conflicts_with = "focal")]
    pub camera: Option<PathBuf>,
    /// Focal length in pixels (principal point at the image centre);
    /// without it or --camera, a 50° horizontal field of view.
    #[arg(long, value_name = "PX")]
    pub focal: Option<f64>,
    /// A motion file (BVH, or ASF) whose skeleton maps onto vbhas16: its
    /// bone lengths are the subject's.
    #[arg(long, value_name = "FILE")]
    pub skeleton: Option<PathBuf>,
    /// The skeleton file's length unit, overriding inference.
    #[arg(long, value_name = "UNIT", requires = "skeleton")]
    pub unit: Option<Unit>,
    /// Subject height in metres for the default vbhas16 skeleton.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 1.75,
        conflicts_with = "skeleton"
    )]
    pub height: f64,
    /// book (the book's frame-by-frame rule) or sequence (ours).
    #[arg(long, value_name = "SOLVER", default_value = "sequence", value_parser = parse_solver)]
    pub solver: Solver,
}

fn parse_solver(s: &str) -> Result<Solver, String> {
    match s {
        "book" => Ok(Solver::Book),
        "sequence" => Ok(Solver::Sequence),
        _ => Err(format!("expected book or sequence, found '{s}'")),
    }
}

/// The subject's model: `--skeleton` retargeted onto vbhas16, or the
/// default skeleton of `--height`.
fn body_model(args: &Args) -> anyhow::Result<(Skeleton, BodyModel)> {
    let skeleton: Skeleton = match &args.subject.skeleton {
        None => vbhas16_skeleton(args.subject.height, Unit::M)?,
        Some(path) => vbhas16_skeleton_of(path, args.subject.unit, None)
            .with_context(|| format!("{}: --skeleton", path.display()))?,
    };
    let model = BodyModel::from_skeleton(&skeleton)?;
    Ok((skeleton, model))
}

/// The camera: a document, or `--focal` / the 50° fallback with the
/// default world (spec 02 §1.2: `(Xw, Yw, Zw) = (Xc, −Yc, −Zc)`).
fn view(args: &Args, track_size: Option<[u32; 2]>) -> anyhow::Result<View> {
    if let Some(path) = &args.subject.camera {
        let doc = CameraDocument::from_json(&read_file(path)?).map_err(|e| e.in_file(path))?;
        return Ok(View {
            camera: doc.camera().map_err(|e| e.in_file(path))?,
            image_size: doc.image_size,
        });
    }
    let size = track_size.ok_or_else(|| {
        anyhow::anyhow!("the track has no image_size, which --focal and the fallback need for the principal point; give --camera")
    })?;
    let f = match args.subject.focal {
        Some(f) if f.is_finite() && f > 0.0 => f,
        Some(f) => {
            return Err(usage(format!(
                "--focal must be a positive number of pixels, found {f}"
            )))
        }
        None => {
            let view = View::hfov_only(FALLBACK_HFOV_DEG, size);
            msg::warn(format_args!(
                "no --camera or --focal: assuming a {FALLBACK_HFOV_DEG}° horizontal field of view (f = {:.1} px)",
                view.camera.intrinsics.fx
            ));
            return Ok(view);
        }
    };
    Ok(View::focal_only(f, size))
}

/// The first tracked frame's image, for the brightness cue.
fn first_image(
    dir: &Path,
    first_file: usize,
    track: &Track2d,
    size: Option<[u32; 2]>,
) -> anyhow::Result<image::RgbImage> {
    let paths = vbhas_render::frame_paths(dir)?;
    let path = track
        .first_frame
        .checked_sub(first_file)
        .and_then(|k| paths.get(k))
        .ok_or_else(|| {
            anyhow::anyhow!(
                "{}: frames {first_file}..{} ({} first; --first-frame sets its number), \
                 but the track starts at frame {}",
                dir.display(),
                first_file + paths.len(),
                paths[0].file_name().unwrap_or_default().to_string_lossy(),
                track.first_frame
            )
        })?;
    let img = vbhas_render::read_frame(path)?;
    if let Some([w, h]) = size {
        if img.dimensions() != (w, h) {
            return Err(anyhow::anyhow!(
                "{}: the frame is {}x{} px, the track's {w}x{h}",
                path.display(),
                img.width(),
                img.height()
            ));
        }
    }
    Ok(img)
}

/// What one reconstruction writes: the primary output (BVH, or the
/// points3d for a `.json` -o), the points3d, and the decision log when
/// `--log` asked for it.
pub(crate) struct Lifted {
    primary: Vec<u8>,
    points: String,
    log: Option<String>,
}

/// The solver's parameters: --params, or the defaults; without --skeleton
/// `fit_lengths` is on unless --params says otherwise.
pub(crate) fn recon_params(args: &Args) -> anyhow::Result<ReconParams> {
    let fit = args.subject.skeleton.is_none();
    Ok(match &args.params {
        None => ReconParams {
            fit_lengths: fit,
            ..ReconParams::default()
        },
        Some(path) => {
            let mut doc: serde_json::Value = serde_json::from_slice(&read_file(path)?)
                .with_context(|| format!("{}: not JSON", path.display()))?;
            if let Some(obj) = doc.as_object_mut() {
                obj.entry("fit_lengths").or_insert(fit.into());
            }
            let p: ReconParams = serde_json::from_value(doc)
                .with_context(|| format!("{}: not recon parameters", path.display()))?;
            p.validate()
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            p
        }
    })
}

/// Lifts `track` (read from `name`) to 3D and fits the skeleton, as `args`
/// say; writes nothing. `vbhas capture` runs it on its own track.
pub(crate) fn lift(
    args: &Args,
    params: &ReconParams,
    track: &Track2d,
    name: &str,
) -> anyhow::Result<Lifted> {
    let points_out = args
        .output
        .as_deref()
        .is_some_and(|o| has_extension(o, "json"));
    let track_size = match &args.view {
        Some(v) => track.camera(v).and_then(|c| c.image_size),
        None => track.cameras.first().and_then(|c| c.image_size),
    };
    let (skeleton, model) = body_model(args)?;
    let view = view(args, track_size)?;
    let obs = observations(track, args.view.as_deref(), &view).with_context(|| name.to_string())?;
    let image = match &args.frames {
        Some(dir) => Some(first_image(
            dir,
            args.first_frame,
            track,
            track_size.or(view.image_size),
        )?),
        None => None,
    };
    let rec = reconstruct(
        args.subject.solver,
        &obs,
        &view,
        &model,
        image.as_ref(),
        params,
    )
    .with_context(|| name.to_string())?;
    msg::info(format_args!(
        "recon: {} frames, reprojection {:.2} px rms, {} decisions logged",
        rec.camera_points.len(),
        rec.log.reprojection_rms_px,
        rec.log.decisions.len()
    ));
    // Fitted proportions (`fit_lengths` in --params) are the skeleton's.
    let skeleton = match &rec.fitted {
        Some(m) => m.apply_to(&skeleton)?,
        None => skeleton,
    };
    let points = rec.to_points3d(&view, track.fps).to_json()?;
    let primary = if points_out {
        points.clone().into_bytes()
    } else {
        fit_bvh(&skeleton, &rec.world_points(&view), track.fps, name)?
    };
    let log = match &args.log {
        Some(_) => Some(vbhas_recon::log_json(&rec.log)?),
        None => None,
    };
    Ok(Lifted {
        primary,
        points,
        log,
    })
}

/// Spec 02 §3.12: the positions become rotations of the subject's
/// skeleton, written in centimetres (DESIGN §2).
fn fit_bvh(
    skeleton: &Skeleton,
    points: &[[glam::DVec3; 16]],
    fps: f64,
    name: &str,
) -> anyhow::Result<Vec<u8>> {
    let fit = fit_vbhas16_report(skeleton, points, 1.0 / fps).with_context(|| name.to_string())?;
    msg::info(format_args!(
        "recon: BVH fit, FK error mean {:.2} mm, max {:.2} mm",
        fit.mean_error_m * 1e3,
        fit.max_error_m * 1e3
    ));
    Ok(bvh_bytes(&fit.motion.with_unit(Unit::Cm)))
}

/// Triangulates a multi-camera `track` through the rig at `rig_path` and
/// fits the skeleton, as `args` say; writes nothing.
fn lift_rig(args: &Args, rig_path: &Path, track: &Track2d, name: &str) -> anyhow::Result<Lifted> {
    let params: MultiviewParams = match &args.params {
        None => MultiviewParams::default(),
        Some(path) => serde_json::from_slice(&read_file(path)?)
            .with_context(|| format!("{}: not triangulation parameters", path.display()))?,
    };
    let rig = RigDocument::from_json(&read_file(rig_path)?).map_err(|e| e.in_file(rig_path))?;
    let mv = triangulate_track(track, &rig, &params)
        .with_context(|| format!("{name} with {}", rig_path.display()))?;
    let log = &mv.log;
    msg::info(format_args!(
        "recon: {} frames triangulated from {} cameras ({}), reprojection {:.3} px rms,          {:.3} px max; {} joints seen by fewer than 2 cameras, {} degenerate (confidence 0)",
        mv.positions.len(),
        log.cameras.len(),
        log.cameras.join(", "),
        log.reprojection_rms_px,
        log.reprojection_max_px,
        log.too_few_views,
        log.degenerate
    ));
    if msg::verbose() {
        for f in &log.frames {
            msg::info(format_args!(
                "  frame {}: {} px rms",
                f.frame,
                f.rms_px.map_or("-".into(), |r| format!("{r:.3}"))
            ));
        }
    }
    let points = mv.to_points3d().to_json()?;
    let primary = if args
        .output
        .as_deref()
        .is_some_and(|o| has_extension(o, "json"))
    {
        points.clone().into_bytes()
    } else {
        let (skeleton, _) = body_model(args)?;
        let world = mv.world_points().with_context(|| name.to_string())?;
        fit_bvh(&skeleton, &world, track.fps, name)?
    };
    let log = match &args.log {
        Some(_) => Some(triangulation_log_json(log)?),
        None => None,
    };
    Ok(Lifted {
        primary,
        points,
        log,
    })
}

/// Writes what [`lift`] made to the paths `args` name (all computed
/// before anything is written).
pub(crate) fn write(args: &Args, lifted: &Lifted) -> anyhow::Result<()> {
    write_with(args, lifted, Vec::new())
}

/// [`write()`], after the `outputs` already given (capture's track): nothing is left
/// behind unless every output can be written.
pub(crate) fn write_with<'a>(
    args: &'a Args,
    lifted: &'a Lifted,
    mut outputs: Vec<(Output, &'a [u8])>,
) -> anyhow::Result<()> {
    if let (Some(path), Some(text)) = (&args.log, &lifted.log) {
        outputs.push((Output::from_arg(Some(path)), text.as_bytes()));
    }
    if let Some(path) = &args.points {
        outputs.push((Output::from_arg(Some(path)), lifted.points.as_bytes()));
    }
    if args.output.is_some() || args.points.is_none() {
        outputs.push((Output::from_arg(args.output.as_deref()), &lifted.primary));
    }
    write_together(&outputs)
}

/// Runs `vbhas recon`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.print_params {
        let mut text = match args.rig {
            Some(_) => serde_json::to_string_pretty(&MultiviewParams::default())?,
            None => serde_json::to_string_pretty(&ReconParams::default())?,
        };
        text.push('\n');
        return Output::Stdout.write(text.as_bytes());
    }
    // With --rig, lift_rig reads --params as the triangulation's.
    let params = match args.rig {
        Some(_) => ReconParams::default(),
        None => recon_params(&args)?,
    };
    let name = args.input.display().to_string();
    let bytes = read_file_or_stdin(&args.input, "track2d")?;
    let track = Track2d::from_json(&bytes).map_err(|e| e.in_file(&args.input))?;
    let lifted = match &args.rig {
        Some(rig) => lift_rig(&args, rig, &track, &name)?,
        None => lift(&args, &params, &track, &name)?,
    };
    write(&args, &lifted)
}
