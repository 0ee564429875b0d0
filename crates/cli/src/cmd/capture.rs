//! `vbhas capture`: video to BVH in one run, `vbhas track` then `vbhas
//! recon` in-process (the book's VBHAS V1.0, §2.1). Each half is its own
//! command's code; this only carries the options across.

use crate::io::Output;
use std::path::PathBuf;

/// Tracks the 16 joints through a folder of frames from joints labelled on
/// one frame, lifts them to 3D and writes the motion as BVH: `vbhas track`
/// and `vbhas recon` in one run, the frames also serving recon's
/// brightness cue. The same as `vbhas track FRAMES/ --labels L | vbhas
/// recon - …`. Nothing is written unless the whole run succeeds.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas capture frames/ --labels first.json --focal 686 -o walk.bvh\n  \
    vbhas capture frames/ --labels frames/truth.track2d.json --camera frames/camera.json --skeleton walk.bvh -o out.bvh && vbhas eval --truth frames/truth.points3d.json out.bvh\n  \
    vbhas capture frames/ --labels first.json --fix fixes.json --track t.track2d.json --points p.points3d.json -o walk.bvh")]
pub struct Args {
    #[command(flatten)]
    pub input: super::track::TrackInput,
    /// Frames per second of the video.
    #[arg(long, value_name = "FPS", value_parser = super::parse_fps)]
    pub fps: Option<f64>,
    #[command(flatten)]
    pub subject: super::recon::SubjectArgs,
    /// Tracker parameters (JSON, as `vbhas track --params`).
    #[arg(long, value_name = "PARAMS.json")]
    pub track_params: Option<PathBuf>,
    /// Reconstruction parameters (JSON, as `vbhas recon --params`).
    #[arg(long, value_name = "PARAMS.json")]
    pub recon_params: Option<PathBuf>,
    /// Output BVH (a points3d for `.json`); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Also write the 2D track (track2d document) here.
    #[arg(long, value_name = "PATH")]
    pub track: Option<PathBuf>,
    /// Also write the 3D joint positions (points3d document) here.
    #[arg(long, value_name = "PATH")]
    pub points: Option<PathBuf>,
    /// Write the reconstruction's decision log (recon_log JSON) here.
    #[arg(long, value_name = "PATH")]
    pub log: Option<PathBuf>,
}

/// Runs `vbhas capture`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let frames = args.input.frames.clone();
    let first_frame = args.input.first_frame;
    let track_args = super::track::Args {
        input: args.input,
        output: None,
        fps: args.fps,
        similarity: None,
        limb_predictor: None,
        occlusion_interp: None,
        skeleton: None,
        unit: None,
        background_weight: None,
        params: args.track_params,
        print_params: false,
        report: false,
        json: false,
        threshold: None,
    };
    // recon's input is the track in memory; `input` names nothing it reads.
    let recon_args = super::recon::Args {
        input: frames.clone(),
        subject: args.subject,
        view: None,
        rig: None,
        frames: Some(frames.clone()),
        first_frame,
        params: args.recon_params,
        print_params: false,
        output: args.output,
        points: args.points,
        log: args.log,
    };
    let recon_params = super::recon::recon_params(&recon_args)?;
    let (tracked, _) = super::track::track(&track_args)?;
    let lifted = super::recon::lift(
        &recon_args,
        &recon_params,
        &tracked.track2d,
        &format!("the track of {}", frames.display()),
    )?;
    // Both halves succeeded: now write everything or nothing, the track first.
    let track_json;
    let mut first = Vec::new();
    if let Some(path) = &args.track {
        track_json = tracked.track2d.to_json()?;
        first.push((Output::from_arg(Some(path)), track_json.as_bytes()));
    }
    super::recon::write_with(&recon_args, &lifted, first)
}
