//! `vbhas track`: the book's 2D tracker (§2.1.2) over a folder of frames;
//! the algorithm is `vbhas_track`'s.

use super::usage;
use crate::io::{read_file, Output};
use crate::msg;
use anyhow::Context;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use vbhas_motion::{Corrections, Labels, Track2d};
use vbhas_track::{
    doubtful_frames, fixes_from, frame_paths, track_files, LimbPredictor, OcclusionInterp, Seed,
    SimilarityForm, TrackParams, Tracked,
};

/// Tracks the 16 vbhas16 joints through a folder of frames (PNG, JPEG or
/// EXR, natural order of names, one size), from joints labelled on one
/// frame: a morph-block per bone, the head found round its Kalman
/// prediction, every other block hung from its parent's joint (book
/// §2.1.2). Writes a track2d document: per frame and joint a pixel, a
/// reliability in [0, 1] and a state (ok; interpolated over a short run of
/// bad matches; occluded where a bad run could not be filled, which is
/// reported; lost when the body left the image).
///
/// --labels takes a labels document or a track2d document (its first
/// frame), so a render's truth.track2d.json or an earlier track can seed a
/// run. --fix re-anchors the tracker at the corrected frames. Nothing is
/// written unless the whole run succeeds.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas track frames/ --labels first.json -o walk.track2d.json\n  \
    vbhas track frames/ --labels frames/truth.track2d.json -o t.json && vbhas eval --truth frames/truth.track2d.json t.json\n  \
    vbhas track frames/ --labels first.json --fix fixes.json --report -o walk.track2d.json\n  \
    vbhas track frames/ --labels first.json -o t.json --report --json | jq '.[0]'\n  \
    vbhas track frames/ --labels first.json -o t.json && vbhas overlay frames/ t.json --out check/")]
pub struct Args {
    #[command(flatten)]
    pub input: TrackInput,
    /// Output file (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Frames per second written in the track.
    #[arg(long, value_name = "FPS", value_parser = super::parse_fps)]
    pub fps: Option<f64>,
    /// Similarity form: normalized (weighted mean, default) or raw (the
    /// book's sum, eq. 2-11).
    #[arg(long, value_enum)]
    pub similarity: Option<SimilarityArg>,
    /// Angle prediction of trunk and limb blocks: mean of the last two
    /// (the book's) or extrapolate.
    #[arg(long, value_enum)]
    pub limb_predictor: Option<PredictorArg>,
    /// What a bad run of a block interpolates: its joint and everything
    /// below it (subtree), or the joint alone.
    #[arg(long, value_enum)]
    pub occlusion_interp: Option<InterpArg>,
    /// A motion file (BVH, or ASF) whose skeleton maps onto vbhas16: no
    /// bone's block may grow past its bone length at the first frame's
    /// scale (it may foreshorten), rescaled with the head's height.
    /// Without it the body proportions of vbhas16 bound them, at the nearest
    /// depth the head's scale band allows.
    #[arg(long, value_name = "FILE")]
    pub skeleton: Option<PathBuf>,
    /// The skeleton file's length unit, overriding inference.
    #[arg(long, value_name = "UNIT", requires = "skeleton")]
    pub unit: Option<vbhas_motion::Unit>,
    /// Weight of the static-camera background cue (default 0.03; 0: off,
    /// for a camera that moves or a subject that never does): a block whose
    /// core lies on the background (the per-pixel median of frames
    /// sampled over the clip) costs this much more per unit of its
    /// background fraction. Left off, with a warning, when the camera moves.
    #[arg(long, value_name = "W")]
    pub background_weight: Option<f64>,
    /// Tracker parameters (JSON, any subset of --print-params' fields).
    #[arg(long, value_name = "PARAMS.json")]
    pub params: Option<PathBuf>,
    /// Print the parameters in effect as JSON and exit.
    #[arg(long)]
    pub print_params: bool,
    /// List the frames where a joint's reliability fell below --threshold,
    /// most doubtful first, and the runs left for the user (stderr table).
    #[arg(long)]
    pub report: bool,
    /// With --report: print the report as JSON on stdout instead (the
    /// track then needs -o).
    #[arg(long, requires = "report")]
    pub json: bool,
    /// Reliability under which --report lists a frame (default 1/κ, the
    /// tracker's own low-reliability line).
    #[arg(long, value_name = "R", requires = "report")]
    pub threshold: Option<f64>,
}

/// The frames, the first labels and the corrections: what `vbhas track`
/// and `vbhas capture` both take.
#[derive(clap::Args)]
pub struct TrackInput {
    /// Folder of frames (PNG, JPEG or EXR, natural order of names).
    #[arg(value_name = "FRAMES")]
    pub frames: PathBuf,
    /// Joint pixels to start from: a labels document (all 16 joints on
    /// one frame) or a track2d document (its first frame).
    #[arg(long, value_name = "LABELS.json")]
    pub labels: PathBuf,
    /// User corrections (a corrections document: frame, joint, x, y):
    /// those joints are imposed on those frames and the tracker is
    /// re-anchored there.
    #[arg(long, value_name = "FIXES.json")]
    pub fix: Option<PathBuf>,
    /// The frame number of the folder's first file (default 0): labels,
    /// corrections and the written track count frames from it. A folder
    /// written by `vbhas render --frames 60:120` starts at 60.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub first_frame: usize,
}

/// `--similarity`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum SimilarityArg {
    /// Weighted mean difference (spec 02 §3.4).
    Normalized,
    /// The book's raw weighted sum (2-11).
    Raw,
}

/// `--limb-predictor`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum PredictorArg {
    /// Mean of the last two angles (book).
    Mean,
    /// 2θ(t−1) − θ(t−2).
    Extrapolate,
}

/// `--occlusion-interp`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum InterpArg {
    /// The joint and every joint below it.
    Subtree,
    /// The joint alone.
    Joint,
}

fn params(args: &Args) -> anyhow::Result<TrackParams> {
    let mut p = match &args.params {
        Some(path) => serde_json::from_slice::<TrackParams>(&read_file(path)?)
            .with_context(|| format!("{}: not tracker parameters", path.display()))?,
        None => TrackParams::default(),
    };
    if let Some(fps) = args.fps {
        p.fps = fps;
    }
    if let Some(w) = args.background_weight {
        p.background_weight = w;
    }
    if let Some(s) = args.similarity {
        p.similarity.form = match s {
            SimilarityArg::Normalized => SimilarityForm::Normalized,
            SimilarityArg::Raw => SimilarityForm::Raw,
        };
    }
    if let Some(l) = args.limb_predictor {
        p.limb_predictor = match l {
            PredictorArg::Mean => LimbPredictor::Mean,
            PredictorArg::Extrapolate => LimbPredictor::Extrapolate,
        };
    }
    if let Some(o) = args.occlusion_interp {
        p.occlusion_interp = match o {
            InterpArg::Subtree => OcclusionInterp::Subtree,
            InterpArg::Joint => OcclusionInterp::Joint,
        };
    }
    if let Some(path) = &args.skeleton {
        let sk = crate::io::vbhas16_skeleton_of(path, args.unit, None)
            .with_context(|| format!("{}: --skeleton", path.display()))?;
        p.bone_lengths = Some(
            vbhas_track::bone_lengths_of(&sk)
                .map_err(|e| anyhow::anyhow!("{}: --skeleton: {e}", path.display()))?,
        );
    }
    p.validate().map_err(|e| match &args.params {
        Some(path) => anyhow::anyhow!("{}: {e}", path.display()),
        None => e.into(),
    })?;
    Ok(p)
}

/// The seed: a labels document, or a track2d's first frame.
fn seed(path: &Path) -> anyhow::Result<Seed> {
    let bytes = read_file(path)?;
    #[derive(serde::Deserialize)]
    struct Header {
        vbhas: Option<String>,
    }
    let kind = serde_json::from_slice::<Header>(&bytes)
        .ok()
        .and_then(|h| h.vbhas);
    let at = |e: &dyn std::fmt::Display| anyhow::anyhow!("{}: {e}", path.display());
    match kind.as_deref() {
        Some("track2d") => {
            let t = Track2d::from_json(&bytes).map_err(|e| at(&e))?;
            Seed::from_track2d(&t, None).map_err(|e| at(&e))
        }
        _ => {
            let l = Labels::from_json(&bytes).map_err(|e| at(&e))?;
            Seed::from_labels(&l).map_err(|e| at(&e))
        }
    }
}

#[derive(Serialize)]
struct Report<'a> {
    threshold: f64,
    frames: Vec<vbhas_track::DoubtfulFrame>,
    flagged: &'a [vbhas_track::FlaggedRun],
}

fn report_table(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} frames with a joint below reliability {:.3}, most doubtful first:",
        r.frames.len(),
        r.threshold
    );
    let _ = writeln!(s, "{:>7}  {:>11}  joints", "frame", "reliability");
    for f in r.frames.iter().take(40) {
        let joints: Vec<String> = f
            .joints
            .iter()
            .take(6)
            .map(|j| format!("{} {:.2}", j.joint, j.reliability))
            .collect();
        let more = f.joints.len().saturating_sub(6);
        let _ = writeln!(
            s,
            "{:>7}  {:>11.3}  {}{}",
            f.frame,
            f.reliability,
            joints.join(", "),
            if more > 0 {
                format!(" (+{more})")
            } else {
                String::new()
            }
        );
    }
    if r.frames.len() > 40 {
        let _ = writeln!(s, "… {} more (--json lists all)", r.frames.len() - 40);
    }
    let _ = writeln!(
        s,
        "{} runs left for the user (too long to interpolate, or at an end):",
        r.flagged.len()
    );
    for run in r.flagged.iter().take(40) {
        let _ = writeln!(
            s,
            "  {:<10} frames {}..{} ({})",
            run.joint, run.start, run.end, run.reason
        );
    }
    s
}

/// Tracks the frames of `args` (everything but the output): the tracker's
/// result and the parameters it ran with. `vbhas capture` runs it too.
pub(crate) fn track(args: &Args) -> anyhow::Result<(Tracked, TrackParams)> {
    let params = params(args)?;
    let paths = frame_paths(&args.input.frames)?;
    let offset = args.input.first_frame;
    let mut seed = seed(&args.input.labels)?;
    let size = vbhas_track::check_frame_sizes(&paths)?;
    // The tracker counts frames by their place in the folder.
    let folder_frames = || {
        format!(
            "{}: frames {offset}..{} ({} first; --first-frame sets its number)",
            args.input.frames.display(),
            offset + paths.len(),
            paths[0].file_name().unwrap_or_default().to_string_lossy()
        )
    };
    seed.frame = seed
        .frame
        .checked_sub(offset)
        .filter(|&k| k < paths.len())
        .ok_or_else(|| {
            anyhow::anyhow!(
                "{}: the labels are on frame {}, outside the folder's {}",
                args.input.labels.display(),
                seed.frame,
                folder_frames()
            )
        })?;
    let fixes = match &args.input.fix {
        Some(path) => {
            let c = Corrections::from_json(&read_file(path)?)
                .with_context(|| path.display().to_string())?;
            let inside = offset..offset + paths.len();
            if let Some(fix) = c.corrections.iter().find(|c| !inside.contains(&c.frame)) {
                anyhow::bail!(
                    "{}: a correction of {} on frame {}, outside the folder's {}",
                    path.display(),
                    fix.joint,
                    fix.frame,
                    folder_frames()
                );
            }
            let mut fixes = fixes_from(&c, offset + paths.len(), size)
                .with_context(|| path.display().to_string())?;
            for fix in &mut fixes {
                fix.frame -= offset;
            }
            fixes
        }
        None => Vec::new(),
    };
    msg::info(format_args!(
        "tracking {} frames of {}x{} from frame {}",
        paths.len(),
        size[0],
        size[1],
        seed.frame + offset
    ));
    let start = std::time::Instant::now();
    let mut tracked: Tracked = track_files(&paths, &seed, &fixes, &params, None)
        .with_context(|| args.input.frames.display().to_string())?;
    tracked.track2d.first_frame += offset;
    for run in &mut tracked.flagged {
        run.start += offset;
        run.end += offset;
    }
    let secs = start.elapsed().as_secs_f64();
    msg::info(format_args!(
        "tracked {} frames in {secs:.2} s ({:.1} frames/s)",
        paths.len(),
        paths.len() as f64 / secs.max(1e-9)
    ));
    for w in &tracked.warnings {
        msg::warn(format_args!("{w}"));
    }
    if !tracked.flagged.is_empty() && !args.report {
        msg::warn(format_args!(
            "{} low-reliability runs could not be interpolated (marked occluded); \
             --report lists them",
            tracked.flagged.len()
        ));
    }
    Ok((tracked, params))
}

/// Runs `vbhas track`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.print_params {
        let mut text = serde_json::to_string_pretty(&params(&args)?)?;
        text.push('\n');
        return Output::Stdout.write(text.as_bytes());
    }
    let out = Output::from_arg(args.output.as_deref());
    if args.json && matches!(out, Output::Stdout) {
        return Err(usage(
            "--report --json prints the report on stdout: give -o PATH for the track",
        ));
    }
    let (tracked, params) = track(&args)?;
    let text = tracked.track2d.to_json()?;
    let report = args.report.then(|| {
        let threshold = args.threshold.unwrap_or(1.0 / params.kappa);
        Report {
            threshold,
            frames: doubtful_frames(&tracked.track2d, 0, threshold),
            flagged: &tracked.flagged,
        }
    });
    out.write(text.as_bytes())?;
    if let Some(r) = report {
        if args.json {
            let mut j = serde_json::to_string_pretty(&r)?;
            j.push('\n');
            Output::Stdout.write(j.as_bytes())?;
        } else if !msg::quiet() {
            use std::io::Write;
            let _ = std::io::stderr().write_all(report_table(&r).as_bytes());
        }
    }
    Ok(())
}
