//! `vbhas calib body`: the two-step camera calibration from the body's
//! trunk joints in the idle pose (book §3.2.1; spec 03-04 §3.1).

use super::parse_size;
use super::pose::joint_pixels;
use crate::cmd::usage;
use crate::io::Output;
use crate::msg;
use serde::Serialize;
use std::path::PathBuf;
use vbhas_calib::{
    calibrate_body, BodyCalibOptions, CameraDocument, BODY_CALIB_JOINTS, BODY_CALIB_MODEL_M,
};

/// The height the built-in trunk model is drawn for, metres.
const MODEL_HEIGHT_M: f64 = 1.75;

/// Camera calibration from the body (book §3.2.1): on a frame where the
/// subject stands in the idle pose, facing the camera, the six trunk joints
/// Chest, Root, L_Shoulder, R_Shoulder, L_Hip, R_Hip are taken as points of
/// one plane (the built-in model, scaled to --height); Tsai's coplanar
/// linear step gives R, T_x, T_y, the second step f and T_z, and a
/// Levenberg–Marquardt refinement follows. When the points do not determine
/// f (its standard error above 5 %, as for a subject a few metres away with
/// noisy pixels) f is the prior --focal-prior. The world frame of the
/// written camera is the body plane's: x to the subject's left, y up,
/// origin at the chest, metres.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas calib body first.track2d.json --height 1.8 -o camera.json\n  \
    vbhas calib body track.json --frame 0 --camera cam0 --focal-prior 800 -o camera.json --json\n  \
    vbhas calib body --pixels 320,200,320,270,362,188,278,188,343,284,297,284 --size 640x480 \
    -o camera.json")]
pub struct BodyArgs {
    /// A track2d document with the six joints; `-` reads stdin.
    #[arg(value_name = "TRACK2D", conflicts_with = "pixels")]
    pub input: Option<PathBuf>,
    /// The six joints' pixels instead of a track, X,Y pairs in the order
    /// Chest, Root, L_Shoulder, R_Shoulder, L_Hip, R_Hip.
    #[arg(long, value_name = "X,Y,…", value_parser = parse_pixels)]
    pub pixels: Option<[[f64; 2]; 6]>,
    /// Frame of the track to use (source frame number); its first by default.
    #[arg(long, value_name = "K")]
    pub frame: Option<usize>,
    /// Camera of the track to use (by name); needed when it has several.
    #[arg(long, value_name = "NAME")]
    pub camera: Option<String>,
    /// Subject height in metres: scales the trunk model (drawn for 1.75 m).
    #[arg(long, value_name = "M", default_value_t = MODEL_HEIGHT_M)]
    pub height: f64,
    /// Image size WxH (the track's own when it has one).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// Focal length in pixels used when the points do not determine it;
    /// the image width by default (≈ 53° horizontal field of view).
    #[arg(long, value_name = "PX")]
    pub focal_prior: Option<f64>,
    /// Keep the two linear steps' camera (no refinement).
    #[arg(long)]
    pub no_refine: bool,
    /// Camera document output (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Print a JSON report (rms_px, f, whether f came from the prior) on
    /// stdout; needs -o for the camera document.
    #[arg(long, requires = "output")]
    pub json: bool,
}

fn parse_pixels(s: &str) -> Result<[[f64; 2]; 6], String> {
    let err = || format!("expected 12 comma-separated numbers (6 X,Y pairs), found '{s}'");
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| err())?;
    if v.len() != 12 {
        return Err(err());
    }
    Ok(std::array::from_fn(|i| [v[2 * i], v[2 * i + 1]]))
}

/// The `--json` report; field names are part of the interface.
#[derive(Serialize)]
struct Report {
    method: &'static str,
    rms_px: f64,
    f_px: f64,
    cx: f64,
    cy: f64,
    f_from_prior: bool,
    f_rel_std: Option<f64>,
    condition: f64,
    iterations: usize,
    joints: [&'static str; 6],
    residuals_px: Vec<f64>,
    linear_f_px: f64,
    distance_m: f64,
}

/// Runs `vbhas calib body`.
pub fn run(args: BodyArgs) -> anyhow::Result<()> {
    let output = Output::from_arg(args.output.as_deref());
    let (pixels, track_size) = joint_pixels(
        args.input.as_deref(),
        args.pixels,
        args.frame,
        args.camera.as_deref(),
        BODY_CALIB_JOINTS,
        "the body calibration",
    )?;
    let Some(size) = args.size.or(track_size) else {
        return Err(usage("give --size WxH (the track has no image size)"));
    };
    if !(args.height.is_finite() && args.height > 0.0) {
        return Err(usage(format!(
            "--height must be a positive number of metres, found {}",
            args.height
        )));
    }
    let mut options = BodyCalibOptions::for_image(size);
    if let Some(f) = args.focal_prior {
        if !(f.is_finite() && f > 0.0) {
            return Err(usage(format!(
                "--focal-prior must be a positive number of pixels, found {f}"
            )));
        }
        options.f_prior_px = f;
    }
    options.refine = !args.no_refine;
    let scale = args.height / MODEL_HEIGHT_M;
    let model = BODY_CALIB_MODEL_M.map(|p| [p[0] * scale, p[1] * scale]);
    let result = calibrate_body(&model, &pixels, &options)?;
    let k = result.camera.intrinsics;
    if result.weak_perspective {
        msg::warn(format_args!(
            "the body points do not determine the focal length; using the prior f = {:.1} px \
             (--focal-prior)",
            k.fx
        ));
    }
    msg::info(format_args!(
        "body calibration: f {:.1} px, distance {:.3} m, RMS {:.3} px",
        k.fx,
        result.camera.pose.t.norm(),
        result.rms_px
    ));
    let mut doc = CameraDocument::from_camera(&result.camera, Some(size));
    doc.rms_px = Some(result.rms_px);
    output.write(doc.to_json()?.as_bytes())?;
    if args.json {
        let report = Report {
            method: "body",
            rms_px: result.rms_px,
            f_px: k.fx,
            cx: k.cx,
            cy: k.cy,
            f_from_prior: result.weak_perspective,
            f_rel_std: result.f_rel_std,
            condition: result.condition,
            iterations: result.iterations,
            joints: BODY_CALIB_JOINTS,
            residuals_px: result.residuals_px.clone(),
            linear_f_px: result.linear.intrinsics.fx,
            distance_m: result.camera.pose.t.norm(),
        };
        let mut text = serde_json::to_string_pretty(&report)?;
        text.push('\n');
        Output::Stdout.write(text.as_bytes())?;
    }
    Ok(())
}
