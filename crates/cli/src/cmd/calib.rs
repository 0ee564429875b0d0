//! `vbhas calib`: camera calibration (book 3.2.1; Zhang 1998).
//!
//! `vbhas calib plane` runs Zhang's planar calibration on point
//! correspondences (Zhang's text files or a `planar_views` document) and
//! writes a `camera` document; `vbhas calib pose` ([`pose`]) finds a camera's
//! pose from the body's key triangle (book 2.1.3.1). `vbhas calib tsai` runs
//! Tsai's calibration (book 4.3) on one view of a target given as an
//! `X,Y,Z,u,v` CSV; `vbhas calib stereo` finds the relative pose of two
//! calibrated cameras and writes a `rig` document.
//! `vbhas calib body` ([`body`]) calibrates from the trunk joints of a
//! subject in the idle pose (book 3.2.1). `vbhas calib rectify`
//! ([`rectify`]) resamples a rig's image pairs so that rows correspond.
//! `vbhas calib detect` finds a chessboard's
//! corners in images and writes the `planar_views` document `plane` reads.

pub mod body;
pub mod pose;
pub mod rectify;

use crate::cmd::usage;
use crate::io::Output;
use anyhow::Context;
use serde::Serialize;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use vbhas_calib::{
    calibrate_plane, detect_chessboard, parse_points, read_gray, BoardSize, CalibError,
    CameraDocument, DetectParams, PlanarViews, TsaiOptions, ViewReport, ZhangOptions, ZhangResult,
};
use vbhas_motion::Unit;

/// Camera calibration.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: Command,
}

/// The calibration methods.
#[derive(clap::Subcommand)]
pub enum Command {
    Plane(PlaneArgs),
    Tsai(TsaiArgs),
    Stereo(StereoArgs),
    Pose(pose::PoseArgs),
    Body(body::BodyArgs),
    Rectify(rectify::RectifyArgs),
    Detect(DetectArgs),
}

/// Finds a chessboard's inner corners in each image, to sub-pixel
/// precision, and writes them as a planar_views document for `calib plane`.
///
/// Corners come row by row, COLS per row, the board seen from its front
/// (x × y turns like the image's u × v). A board held level starts at its
/// top-left inner corner, x right, y down; of the two orders an oblong
/// board allows, the one whose x points most towards the lower right is
/// taken (stood on end, x runs down). The model points are (col·SQUARE,
/// row·SQUARE) in metres. An image where the board is not found is
/// reported on stderr and left out; the run fails only when no image has
/// the board. All images must have one size.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas calib detect left*.jpg --board 9x6 --square 30 --unit mm -o views.json\n  \
    vbhas calib plane --points views.json --size 640x480 -o camera.json\n  \
    vbhas calib detect left01.jpg --board 9x6 --json | jq '.images[0].corners[0]'")]
pub struct DetectArgs {
    /// The images (PNG or JPEG), one view each.
    #[arg(value_name = "IMG", required_unless_present = "print_params")]
    pub images: Vec<PathBuf>,
    /// Inner corners COLSxROWS (a 10×7-square board has 9x6).
    #[arg(
        long,
        value_name = "COLSxROWS",
        required_unless_present = "print_params"
    )]
    pub board: Option<BoardSize>,
    /// Side of one square, in --unit; model points are written in metres.
    #[arg(long, value_name = "SIZE", default_value_t = 1.0)]
    pub square: f64,
    /// Unit of --square (m, cm, mm, in…).
    #[arg(long, value_name = "UNIT", default_value = "m")]
    pub unit: Unit,
    /// planar_views output (written atomically); stdout when absent or `-`,
    /// unless --json is given without -o.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Print the corners of every image as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Detector parameters as JSON (fields as --print-params shows; missing
    /// ones keep their defaults).
    #[arg(long, value_name = "FILE.json")]
    pub params: Option<PathBuf>,
    /// Print the default detector parameters as JSON and exit.
    #[arg(long, exclusive = true)]
    pub print_params: bool,
}

/// Zhang's planar calibration: intrinsics, distortion and one pose per view
/// from N ≥ 3 views of a flat target.
///
/// The target points and image points come either as Zhang's text files
/// (whitespace-separated numbers; consecutive pairs are X Y in the model
/// and u v in each view, same order) or as one planar_views JSON document.
/// Writes a camera document: K, distortion, and the pose of the first view
/// with t in metres; per-view poses and errors are under "views". A summary
/// goes to stderr.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas calib plane --model Model.txt --views data1.txt data2.txt data3.txt data4.txt \
    data5.txt --unit in --size 640x480 -o camera.json\n  \
    vbhas calib plane --model Model.txt data?.txt --unit in -o camera.json\n  \
    vbhas calib plane --points views.json --skew -o camera.json --json | jq .rms_px")]
pub struct PlaneArgs {
    /// The target's points, X Y pairs (Z = 0), in the unit of --unit.
    #[arg(long, value_name = "FILE", conflicts_with = "points")]
    pub model: Option<PathBuf>,
    /// One file of u v pixel pairs per view, in the model's order.
    #[arg(long, value_name = "FILE", num_args = 1.., requires = "model")]
    pub views: Vec<PathBuf>,
    /// More view files, as positional arguments (`--model M.txt V1.txt V2.txt…`).
    #[arg(value_name = "VIEW", requires = "model")]
    pub view_files: Vec<PathBuf>,
    /// A planar_views JSON document instead of --model and --views.
    #[arg(long, value_name = "FILE.json")]
    pub points: Option<PathBuf>,
    /// Length unit of the target points (m, cm, mm, in…); t is written in metres.
    #[arg(long, value_name = "UNIT", default_value = "m")]
    pub unit: Unit,
    /// Image size WxH in pixels, recorded in the camera document.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// Estimate the skew γ (Zhang's full model); zero skew by default, as OpenCV.
    #[arg(long)]
    pub skew: bool,
    /// Estimate the tangential distortion p1, p2 (fixed at 0 by default).
    #[arg(long)]
    pub tangential: bool,
    /// Estimate the radial k3 term (fixed at 0 by default).
    #[arg(long)]
    pub k3: bool,
    /// Camera document output (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Print a JSON report (parameters, rms_px, per-view errors) on stdout;
    /// needs -o for the camera document.
    #[arg(long, requires = "output")]
    pub json: bool,
}

/// `WxH`, both positive.
fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let bad = || format!("expected an image size WxH such as 640x480, found '{s}'");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok([w, h])
}

/// The `--json` report; field names are part of the interface.
#[derive(Serialize)]
struct Report {
    method: &'static str,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    skew: f64,
    k1: f64,
    k2: f64,
    p1: f64,
    p2: f64,
    k3: f64,
    rms_px: f64,
    view_rms_px: Vec<f64>,
    iterations: usize,
    converged: bool,
}

/// Runs `vbhas calib`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Plane(a) => plane(a),
        Command::Tsai(a) => tsai(a),
        Command::Stereo(a) => stereo(a),
        Command::Pose(a) => pose::run(a),
        Command::Body(a) => body::run(a),
        Command::Rectify(a) => rectify::run(a),
        Command::Detect(a) => detect(a),
    }
}

/// One image in the `detect --json` report; field names are part of the
/// interface.
#[derive(Serialize)]
struct DetectedImage {
    path: String,
    found: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    width: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    height: Option<u32>,
    /// Corner pixels, row-major, origin at the centre of the top-left pixel.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    corners: Vec<[f64; 2]>,
    /// Half-size of the sub-pixel window used (OpenCV's `winSize`).
    #[serde(skip_serializing_if = "Option::is_none")]
    subpix_half_window_px: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

/// The `detect --json` report.
#[derive(Serialize)]
struct DetectReport {
    board: String,
    cols: usize,
    rows: usize,
    found: usize,
    images: Vec<DetectedImage>,
}

/// A line on stderr unless `-q`.
fn note(message: impl std::fmt::Display) {
    if !crate::msg::quiet() {
        let _ = writeln!(std::io::stderr(), "vbhas: {message}");
    }
}

fn detect(args: DetectArgs) -> anyhow::Result<()> {
    if args.print_params {
        let mut text = serde_json::to_string_pretty(&DetectParams::default())?;
        text.push('\n');
        return Output::Stdout.write(text.as_bytes());
    }
    let board = args.board.context("--board is required")?;
    if !(args.square.is_finite() && args.square > 0.0) {
        return Err(usage(format!(
            "--square must be a positive length, found {}",
            args.square
        )));
    }
    let output = match (&args.output, args.json) {
        (None, true) => None,
        (o, _) => Some(Output::from_arg(o.as_deref())),
    };
    let params = match &args.params {
        None => DetectParams::default(),
        Some(path) => {
            let bytes = crate::io::read_file(path)?;
            serde_json::from_slice(&bytes)
                .with_context(|| format!("{}: not detector parameters", path.display()))?
        }
    };
    let mut size: Option<(u32, u32, &Path)> = None;
    let mut images = Vec::with_capacity(args.images.len());
    let mut views = Vec::new();
    for path in &args.images {
        let name = path.display().to_string();
        let mut entry = DetectedImage {
            path: name.clone(),
            found: false,
            width: None,
            height: None,
            corners: Vec::new(),
            subpix_half_window_px: None,
            error: None,
        };
        let img = match read_gray(path) {
            Ok(img) => img,
            Err(e) => {
                crate::msg::warn(&e);
                entry.error = Some(e.to_string());
                images.push(entry);
                continue;
            }
        };
        let (w, h) = img.dimensions();
        entry.width = Some(w);
        entry.height = Some(h);
        match size {
            None => size = Some((w, h, path)),
            // Views of different sizes cannot calibrate one camera.
            Some((w0, h0, first)) if (w0, h0) != (w, h) => {
                return Err(CalibError::invalid(format!(
                    "the image is {w}x{h} px, but {} is {w0}x{h0}: all views must have one size",
                    first.display()
                ))
                .in_file(path)
                .into());
            }
            Some(_) => {}
        }
        match detect_chessboard(&img, board, &params) {
            Ok(board) => {
                note(format_args!("{name}: {} corners", board.corners.len()));
                entry.found = true;
                entry.subpix_half_window_px = Some(board.subpix_half_window_px);
                views.push(board.corners.clone());
                entry.corners = board.corners;
            }
            Err(e) => {
                let e = e.in_file(path);
                crate::msg::warn(&e);
                entry.error = Some(e.to_string());
            }
        }
        images.push(entry);
    }
    let found = views.len();
    note(format_args!(
        "detect: the {} board in {found} of {} images",
        board,
        args.images.len()
    ));
    if found == 0 {
        return Err(anyhow::anyhow!(
            "no image shows the whole {} board; nothing is written",
            board
        ));
    }
    if let Some(output) = output {
        let doc = PlanarViews {
            model: board.model_points(args.square * args.unit.metres()),
            views,
        };
        output.write(doc.to_json()?.as_bytes())?;
    }
    if args.json {
        let report = DetectReport {
            board: board.to_string(),
            cols: board.cols,
            rows: board.rows,
            found,
            images,
        };
        let mut text = serde_json::to_string_pretty(&report)?;
        text.push('\n');
        Output::Stdout.write(text.as_bytes())?;
    }
    Ok(())
}

fn read_points_file(path: &Path) -> anyhow::Result<Vec<[f64; 2]>> {
    let bytes = crate::io::read_file(path)?;
    let text = String::from_utf8(bytes)
        .map_err(|_| CalibError::invalid("not UTF-8 text").in_file(path))?;
    Ok(parse_points(&text).map_err(|e| e.in_file(path))?)
}

fn plane(args: PlaneArgs) -> anyhow::Result<()> {
    let output = Output::from_arg(args.output.as_deref());
    let (model, views, names): (_, _, Vec<String>) = match (&args.points, &args.model) {
        (Some(path), None) => {
            let bytes = crate::io::read_file(path)?;
            let doc = PlanarViews::from_json(&bytes).map_err(|e| e.in_file(path))?;
            let names = (0..doc.views.len()).map(|i| format!("view {i}")).collect();
            (doc.model, doc.views, names)
        }
        (None, Some(model)) => {
            let files: Vec<&PathBuf> = args.views.iter().chain(&args.view_files).collect();
            if files.is_empty() {
                return Err(usage(
                    "--model needs its views: --views FILE… or VIEW files",
                ));
            }
            let m = read_points_file(model)?;
            let v = files
                .iter()
                .map(|p| read_points_file(p))
                .collect::<anyhow::Result<Vec<_>>>()?;
            let names = files.iter().map(|p| p.display().to_string()).collect();
            (m, v, names)
        }
        _ => return Err(usage("give --model and --views, or --points FILE.json")),
    };
    let options = ZhangOptions {
        estimate_skew: args.skew,
        estimate_tangential: args.tangential,
        estimate_k3: args.k3,
        ..ZhangOptions::default()
    };
    let result = calibrate_plane(&model, &views, &options).map_err(|e| match e {
        // Name the file of a view the library refers to by index.
        CalibError::PointCountMismatch { view, .. } if view < names.len() => {
            anyhow::Error::new(e).context(names[view].clone())
        }
        e => anyhow::Error::new(e),
    })?;
    if !result.converged {
        return Err(anyhow::anyhow!(
            "Zhang refinement did not converge in {} iterations (rms {:.4} px); \
             the result is not written",
            result.iterations,
            result.rms_px
        ));
    }
    let doc = document(&result, args.unit, args.size, model.len())?;
    eprint_summary(&result, &names);
    output.write(doc.to_json()?.as_bytes())?;
    if args.json {
        let d = result.distortion;
        let k = result.intrinsics;
        let report = Report {
            method: "zhang",
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            skew: k.skew,
            k1: d.k1,
            k2: d.k2,
            p1: d.p1,
            p2: d.p2,
            k3: d.k3,
            rms_px: result.rms_px,
            view_rms_px: result.view_rms_px.clone(),
            iterations: result.iterations,
            converged: result.converged,
        };
        let mut text = serde_json::to_string_pretty(&report)?;
        text.push('\n');
        Output::Stdout.write(text.as_bytes())?;
    }
    Ok(())
}

/// The camera document: view 0's pose as the camera's, t in metres.
fn document(
    result: &ZhangResult,
    unit: Unit,
    size: Option<[u32; 2]>,
    points: usize,
) -> anyhow::Result<CameraDocument> {
    let scale = unit.metres();
    let mut camera = result.camera(0).context("no views")?;
    camera.pose.t *= scale;
    let mut doc = CameraDocument::from_camera(&camera, size);
    doc.rms_px = Some(result.rms_px);
    doc.views = result
        .poses
        .iter()
        .zip(&result.view_rms_px)
        .map(|(pose, &rms_px)| {
            let r = pose.rotation();
            ViewReport {
                rms_px,
                points,
                r: [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[(i, j)])),
                t: (pose.t * scale).into(),
            }
        })
        .collect();
    Ok(doc)
}

/// fx, fy, cx, cy, skew, distortion, RMS and per-view RMS on stderr (not with -q).
fn eprint_summary(r: &ZhangResult, names: &[String]) {
    if crate::msg::quiet() {
        return;
    }
    let k = r.intrinsics;
    let d = r.distortion;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "zhang: {} views, {} iterations{}",
        r.poses.len(),
        r.iterations,
        if r.converged { "" } else { " (not converged)" }
    );
    let _ = writeln!(
        s,
        "  fx {:.4}  fy {:.4}  cx {:.4}  cy {:.4}  skew {:.4}",
        k.fx, k.fy, k.cx, k.cy, k.skew
    );
    let _ = writeln!(
        s,
        "  k1 {:.6}  k2 {:.6}  p1 {:.6}  p2 {:.6}  k3 {:.6}",
        d.k1, d.k2, d.p1, d.p2, d.k3
    );
    let _ = writeln!(s, "  rms {:.4} px", r.rms_px);
    for (name, rms) in names.iter().zip(&r.view_rms_px) {
        let _ = writeln!(s, "    {name}: {rms:.4} px");
    }
    let _ = std::io::stderr().write_all(s.as_bytes());
}

/// Tsai's calibration (book 4.3.1–4.3.2): f, κ1, principal point, scale
/// factor s_x and pose from one view of a 3D or planar target.
///
/// The points come as a CSV with the header X,Y,Z,u,v (target coordinates
/// in --unit, pixels). The sensor is --sensor star-i or --pixel-mm DX,DY
/// (one sensor cell per pixel). The linear method starts from the image
/// centre; Levenberg–Marquardt then refines f, T_z, κ1, then all but the
/// principal point, then all parameters. A target on one plane is
/// detected (or forced with --coplanar) and calibrated with s_x = 1.
/// Writes a camera document (K and pose; Tsai's κ1 converted to the
/// nearest k1, k2, k3) and a summary on stderr.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas calib tsai --points left.csv --size 3000x3000 --pixel-mm 0.001096,0.001096 \
    --flip-z -o left.json\n  \
    vbhas calib tsai --points ncc.csv --sensor star-i --size 576x576 --json -o cam.json | jq .f_mm")]
pub struct TsaiArgs {
    /// CSV of target points and their pixels, header X,Y,Z,u,v.
    #[arg(long, value_name = "FILE.csv")]
    pub points: PathBuf,
    /// Length unit of X, Y, Z (mm, m, cm, in…); the calibration works in mm.
    #[arg(long, value_name = "UNIT", default_value = "mm")]
    pub unit: Unit,
    /// Image size WxH in pixels: the nominal principal point is its centre.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: [u32; 2],
    /// Pixel pitch DX,DY in mm (one sensor cell per image pixel).
    #[arg(long, value_name = "DX,DY", value_parser = parse_pitch, conflicts_with = "sensor")]
    pub pixel_mm: Option<[f64; 2]>,
    /// A known sensor: star-i (Photometrics Star I, 576×576 cells of 0.023 mm).
    #[arg(long, value_name = "NAME", value_parser = ["star-i"])]
    pub sensor: Option<String>,
    /// Treat the target as planar (the points may carry measurement noise off the plane).
    #[arg(long, conflicts_with = "non_coplanar")]
    pub coplanar: bool,
    /// Treat the target as 3D even when it is nearly planar.
    #[arg(long)]
    pub non_coplanar: bool,
    /// Nonlinear objective: sensor (Willson's undistorted sensor error, mm)
    /// or pixel (then a last pass on the reprojection error, px).
    #[arg(long, value_name = "OBJ", default_value = "sensor", value_parser = ["sensor", "pixel"])]
    pub objective: String,
    /// T_x = A4·T_y as the book and Willson's code (E4.28), not A4·T_y/s_x.
    #[arg(long)]
    pub willson_compat: bool,
    /// Negate Z before calibrating: for target coordinates that are
    /// left-handed as seen. The camera is then in the flipped frame.
    #[arg(long)]
    pub flip_z: bool,
    /// Camera document output (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Print a JSON report (parameters of every stage, errors) on stdout;
    /// needs -o for the camera document.
    #[arg(long, requires = "output")]
    pub json: bool,
}

/// `DX,DY`, both positive, mm.
fn parse_pitch(s: &str) -> Result<[f64; 2], String> {
    let bad = || format!("expected a pixel pitch DX,DY in mm such as 0.01,0.01, found '{s}'");
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    let a: f64 = a.trim().parse().map_err(|_| bad())?;
    let b: f64 = b.trim().parse().map_err(|_| bad())?;
    if !(a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite()) {
        return Err(bad());
    }
    Ok([a, b])
}

/// One stage of the `--json` report.
#[derive(Serialize)]
struct TsaiStageReport {
    name: &'static str,
    f_mm: f64,
    kappa1: f64,
    sx: f64,
    cx: f64,
    cy: f64,
    r_deg: [f64; 3],
    t_mm: [f64; 3],
    cost: f64,
    iterations: usize,
}

/// Standard errors of the `calib tsai` estimates (null where held fixed).
#[derive(Serialize)]
struct TsaiStdErrorsReport {
    f_mm: Option<f64>,
    kappa1: Option<f64>,
    sx: Option<f64>,
    cx: Option<f64>,
    cy: Option<f64>,
    r_deg: [Option<f64>; 3],
    t_mm: [Option<f64>; 3],
}

impl From<&vbhas_calib::TsaiStdErrors> for TsaiStdErrorsReport {
    fn from(e: &vbhas_calib::TsaiStdErrors) -> Self {
        TsaiStdErrorsReport {
            f_mm: e.f,
            kappa1: e.kappa1,
            sx: e.sx,
            cx: e.cx,
            cy: e.cy,
            r_deg: e.rpy.map(|r| r.map(f64::to_degrees)),
            t_mm: e.t,
        }
    }
}

/// The `--json` report of `calib tsai`; field names are part of the interface.
#[derive(Serialize)]
struct TsaiReport {
    method: &'static str,
    coplanar: bool,
    objective: &'static str,
    f_mm: f64,
    kappa1: f64,
    sx: f64,
    cx: f64,
    cy: f64,
    /// Tsai's angles R_x, R_y, R_z (R = Rz·Ry·Rx), degrees.
    r_deg: [f64; 3],
    t_mm: [f64; 3],
    fx: f64,
    fy: f64,
    dist: [f64; 5],
    brown_conrady_max_px: f64,
    rms_px: f64,
    mean_px: f64,
    max_px: f64,
    undistorted_mean_px: f64,
    object_mean_mm: f64,
    normalised_error: f64,
    points: usize,
    world_offset_mm: [f64; 3],
    /// How well the points determine each parameter; null when they do
    /// not determine them at all.
    std_errors: Option<TsaiStdErrorsReport>,
    flip_z: bool,
    stages: Vec<TsaiStageReport>,
    iterations: usize,
    converged: bool,
}

fn stage_report(s: &vbhas_calib::TsaiStage) -> TsaiStageReport {
    let c = &s.camera;
    TsaiStageReport {
        name: s.name,
        f_mm: c.f,
        kappa1: c.kappa1,
        sx: c.sx,
        cx: c.cx,
        cy: c.cy,
        r_deg: c.rpy().map(f64::to_degrees),
        t_mm: c.pose.t.into(),
        cost: s.cost,
        iterations: s.iterations,
    }
}

fn tsai(args: TsaiArgs) -> anyhow::Result<()> {
    use vbhas_calib::{calibrate_tsai, parse_tsai_points, Planarity, TsaiObjective, TsaiSensor};
    let output = Output::from_arg(args.output.as_deref());
    let [w, h] = args.size;
    let sensor = match (&args.pixel_mm, args.sensor.as_deref()) {
        (Some([dx, dy]), None) => TsaiSensor {
            dx: *dx,
            dy: *dy,
            ncx: f64::from(w),
            nfx: f64::from(w),
        },
        (None, Some("star-i")) => TsaiSensor::STAR_I,
        _ => {
            return Err(usage(
                "give the sensor: --pixel-mm DX,DY or --sensor star-i",
            ))
        }
    };
    let path = &args.points;
    let bytes = crate::io::read_file(path)?;
    let text = String::from_utf8(bytes)
        .map_err(|_| CalibError::invalid("not UTF-8 text").in_file(path))?;
    let vbhas_calib::TsaiPoints { mut world, image } =
        parse_tsai_points(&text).map_err(|e| e.in_file(path))?;
    let mm = args.unit.metres() * 1000.0;
    for x in &mut world {
        *x *= mm;
        if args.flip_z {
            x.z = -x.z;
        }
    }
    let mut options = TsaiOptions::new(
        sensor,
        [(f64::from(w) - 1.0) / 2.0, (f64::from(h) - 1.0) / 2.0],
    );
    options.planarity = match (args.coplanar, args.non_coplanar) {
        (true, _) => Planarity::Coplanar,
        (_, true) => Planarity::NonCoplanar,
        _ => Planarity::Auto,
    };
    let pixel = args.objective == "pixel";
    options.objective = if pixel {
        TsaiObjective::Pixel
    } else {
        TsaiObjective::Sensor
    };
    options.willson_compat = args.willson_compat;
    let result = calibrate_tsai(&world, &image, &options).map_err(|e| e.in_file(path))?;
    let c = result.camera;
    // The Brown–Conrady fit covers the image out to its farthest corner.
    let k = c.intrinsics();
    let r_max = [
        [0.0, 0.0],
        [f64::from(w) - 1.0, 0.0],
        [0.0, f64::from(h) - 1.0],
        [f64::from(w) - 1.0, f64::from(h) - 1.0],
    ]
    .iter()
    .map(|p| {
        let [u, v] = c.undistort_pixel(p[0], p[1]);
        ((u - k.cx) / k.fx).hypot((v - k.cy) / k.fy)
    })
    .fold(0.0, f64::max);
    let (mut camera, bc_worst) = c.to_brown_conrady(r_max).map_err(|e| e.in_file(path))?;
    camera.pose.t *= 1e-3;
    let mut doc = CameraDocument::from_camera(&camera, Some(args.size));
    doc.rms_px = Some(result.errors.rms_px);
    let e = result.errors;
    if !crate::msg::quiet() {
        let mut s = String::new();
        let [rx, ry, rz] = c.rpy().map(f64::to_degrees);
        let _ = writeln!(
            s,
            "tsai: {} points, {}, {} iterations{}",
            world.len(),
            if result.coplanar {
                "coplanar"
            } else {
                "non-coplanar"
            },
            result.iterations,
            if args.flip_z { ", Z flipped" } else { "" }
        );
        let _ = writeln!(
            s,
            "  f {:.6} mm  kappa1 {:.6e} /mm2  sx {:.6}  cx {:.3}  cy {:.3}",
            c.f, c.kappa1, c.sx, c.cx, c.cy
        );
        let _ = writeln!(
            s,
            "  R {rx:.6} {ry:.6} {rz:.6} deg  T {:.4} {:.4} {:.4} mm",
            c.pose.t.x, c.pose.t.y, c.pose.t.z
        );
        let _ = writeln!(
            s,
            "  mean {:.4} px  rms {:.4} px  max {:.4} px  (undistorted mean {:.4} px, object {:.4} mm)",
            e.mean_px, e.rms_px, e.max_px, e.undistorted_mean_px, e.object_mean_mm
        );
        if let Some(sd) = result.std_errors {
            let show = |v: Option<f64>| v.map_or("fixed".to_string(), |v| format!("{v:.3e}"));
            let _ = writeln!(
                s,
                "  standard errors: f {} mm  kappa1 {}  T {} {} {} mm",
                show(sd.f),
                show(sd.kappa1),
                show(sd.t[0]),
                show(sd.t[1]),
                show(sd.t[2])
            );
        }
        let _ = writeln!(s, "  as Brown-Conrady k1 k2 k3: within {bc_worst:.3} px");
        let _ = std::io::stderr().write_all(s.as_bytes());
    }
    output.write(doc.to_json()?.as_bytes())?;
    if args.json {
        let report = TsaiReport {
            method: "tsai",
            coplanar: result.coplanar,
            objective: if pixel { "pixel" } else { "sensor" },
            f_mm: c.f,
            kappa1: c.kappa1,
            sx: c.sx,
            cx: c.cx,
            cy: c.cy,
            r_deg: c.rpy().map(f64::to_degrees),
            t_mm: c.pose.t.into(),
            fx: k.fx,
            fy: k.fy,
            dist: camera.distortion.to_array(),
            brown_conrady_max_px: bc_worst,
            rms_px: e.rms_px,
            mean_px: e.mean_px,
            max_px: e.max_px,
            undistorted_mean_px: e.undistorted_mean_px,
            object_mean_mm: e.object_mean_mm,
            normalised_error: e.normalised,
            points: world.len(),
            world_offset_mm: result.world_offset.into(),
            std_errors: result.std_errors.as_ref().map(Into::into),
            flip_z: args.flip_z,
            stages: result.stages.iter().map(stage_report).collect(),
            iterations: result.iterations,
            converged: result.converged,
        };
        let mut text = serde_json::to_string_pretty(&report)?;
        text.push('\n');
        Output::Stdout.write(text.as_bytes())?;
    }
    Ok(())
}

/// The relative pose of two calibrated cameras (book 4.3.3; Bouguet's
/// stereo calibration): the right camera's pose in the left camera's frame.
///
/// With --points-left and --points-right (planar_views documents of the
/// same target, view i of one paired with view i of the other), each
/// camera's board pose per view is found with its own K and distortion,
/// the median of the per-view relative poses starts (Bouguet's initial
/// estimate), and Levenberg–Marquardt refines, on the reprojection error
/// of both cameras, the relative pose, one board pose per pair and both
/// cameras' intrinsics and distortion (as Bouguet's toolbox does: fx, fy,
/// cx, cy, k1, k2, and the skew, p1 p2 or k3 where a camera document has
/// them non-zero); --fix-intrinsics holds the documents' intrinsics
/// instead. Without points, the per-view poses recorded in the two camera
/// documents ("views", as `vbhas calib plane` writes them) give the
/// initial estimate only. Writes a rig document: the left camera at the
/// origin, the right one at the relative pose (t in metres), each with its
/// refined K and distortion; the report adds the essential and fundamental
/// matrices, the rectification and each camera's intrinsics before and
/// after.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas calib stereo --left left.json --right right.json --points-left lv.json \
    --points-right rv.json --unit mm -o rig.json --json | jq .baseline\n  \
    vbhas calib stereo --left left.json --right right.json --points-left lv.json \
    --points-right rv.json --unit mm --fix-intrinsics -o rig.json\n  \
    vbhas calib stereo --left left.json --right right.json -o rig.json")]
pub struct StereoArgs {
    /// The left camera document (K and distortion; its views for the poses-only mode).
    #[arg(long, value_name = "FILE.json")]
    pub left: PathBuf,
    /// The right camera document.
    #[arg(long, value_name = "FILE.json")]
    pub right: PathBuf,
    /// planar_views document of the left images.
    #[arg(long, value_name = "FILE.json", requires = "points_right")]
    pub points_left: Option<PathBuf>,
    /// planar_views document of the right images, same model and view order.
    #[arg(long, value_name = "FILE.json", requires = "points_left")]
    pub points_right: Option<PathBuf>,
    /// Length unit of the target points (m, mm, in…); the rig's t is in metres.
    #[arg(long, value_name = "UNIT", default_value = "m")]
    pub unit: Unit,
    /// Names of the two cameras in the rig.
    #[arg(long, value_name = "A,B", default_value = "left,right")]
    pub names: String,
    /// Rig document output (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Print a JSON report on stdout; needs -o for the rig document.
    #[arg(long, requires = "output")]
    pub json: bool,
    /// Hold both cameras' intrinsics and distortion at their documents' values and
    /// refine only the poses.
    #[arg(long, requires = "points_left")]
    pub fix_intrinsics: bool,
}

/// The `--json` report of `calib stereo`; field names are part of the interface.
#[derive(Serialize)]
struct StereoReport {
    method: &'static str,
    /// True when the joint refinement ran (points given).
    refined: bool,
    /// True when it refined the cameras' intrinsics and distortion too.
    intrinsics_refined: bool,
    /// Each camera's intrinsics in the rig and as its document gave them.
    cameras: [StereoCameraReport; 2],
    /// Right from left rotation vector, radians.
    om: [f64; 3],
    #[serde(rename = "R")]
    r: [[f64; 3]; 3],
    /// Right from left translation, target units (metres without points).
    t: [f64; 3],
    t_m: [f64; 3],
    baseline: f64,
    baseline_m: f64,
    rotation_deg: f64,
    initial_om: [f64; 3],
    initial_t: [f64; 3],
    /// One standard deviation of `om` (rad) and `t` (target units) after a
    /// joint refinement; null without points.
    om_std: Option<[f64; 3]>,
    t_std: Option<[f64; 3]>,
    /// `[T]×·R`, T in metres.
    essential: [[f64; 3]; 3],
    /// On undistorted pixels, unit Frobenius norm.
    fundamental: [[f64; 3]; 3],
    /// Reprojection RMS of the joint refinement, px; null without points.
    rms_px: Option<f64>,
    rms_left_px: Option<f64>,
    rms_right_px: Option<f64>,
    /// Mean and largest epipolar distance of the point pairs (undistorted), px.
    epipolar_mean_px: Option<f64>,
    epipolar_max_px: Option<f64>,
    /// RMS of the triangulated board points against the refined board, target units.
    triangulation_rms: Option<f64>,
    views: usize,
    iterations: usize,
    converged: bool,
    rectification: RectificationReport,
}

/// One camera of the `calib stereo` report.
#[derive(Serialize)]
struct StereoCameraReport {
    name: String,
    /// `[fx, fy, cx, cy, skew]`, px, as written to the rig.
    k: [f64; 5],
    /// `[k1, k2, p1, p2, k3]`, as written to the rig.
    dist: [f64; 5],
    /// The same from the camera document that was read.
    initial_k: [f64; 5],
    initial_dist: [f64; 5],
    /// One standard deviation of `k` and `dist` after a joint refinement
    /// (zero where held fixed); null without points.
    k_std: Option<[f64; 5]>,
    dist_std: Option<[f64; 5]>,
}

impl StereoCameraReport {
    fn new(
        name: &str,
        cam: &vbhas_calib::Camera,
        initial: &vbhas_calib::Camera,
        std: Option<([f64; 5], [f64; 5])>,
    ) -> Self {
        let k = |c: &vbhas_calib::Camera| {
            let i = &c.intrinsics;
            [i.fx, i.fy, i.cx, i.cy, i.skew]
        };
        let d = |c: &vbhas_calib::Camera| {
            let d = &c.distortion;
            [d.k1, d.k2, d.p1, d.p2, d.k3]
        };
        StereoCameraReport {
            name: name.to_string(),
            k: k(cam),
            dist: d(cam),
            initial_k: k(initial),
            initial_dist: d(initial),
            k_std: std.map(|s| s.0),
            dist_std: std.map(|s| s.1),
        }
    }
}

#[derive(Serialize)]
struct RectificationReport {
    r_left: [[f64; 3]; 3],
    r_right: [[f64; 3]; 3],
    /// Common `[fx, fy, cx, cy]` of both rectified images.
    k: [f64; 4],
}

fn rows3(m: &impl std::ops::Index<(usize, usize), Output = f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|r| [0, 1, 2].map(|c| m[(r, c)]))
}

fn read_camera(path: &Path) -> anyhow::Result<CameraDocument> {
    let bytes = crate::io::read_file(path)?;
    Ok(CameraDocument::from_json(&bytes).map_err(|e| CalibError::from(e).in_file(path))?)
}

fn read_views(path: &Path) -> anyhow::Result<PlanarViews> {
    let bytes = crate::io::read_file(path)?;
    Ok(PlanarViews::from_json(&bytes).map_err(|e| e.in_file(path))?)
}

fn stereo(args: StereoArgs) -> anyhow::Result<()> {
    use vbhas_calib::{
        calibrate_stereo, essential_matrix, fundamental_matrix, rectify, relative_pose_from_views,
        NamedCamera, Pose, RigDocument, StereoOptions,
    };
    let output = Output::from_arg(args.output.as_deref());
    let (name_l, name_r) = match args.names.split_once(',') {
        Some((a, b)) if !a.trim().is_empty() && !b.trim().is_empty() && a.trim() != b.trim() => {
            (a.trim().to_string(), b.trim().to_string())
        }
        _ => return Err(usage("--names needs two different names A,B")),
    };
    let doc_l = read_camera(&args.left)?;
    let doc_r = read_camera(&args.right)?;
    let cam_l = doc_l
        .camera()
        .map_err(|e| CalibError::from(e).in_file(&args.left))?;
    let cam_r = doc_r
        .camera()
        .map_err(|e| CalibError::from(e).in_file(&args.right))?;
    let scale = args.unit.metres();
    // (relative pose in target units, metres per unit, refined result)
    let (rel, initial, per_metre, result) = match (&args.points_left, &args.points_right) {
        (Some(pl), Some(pr)) => {
            let vl = read_views(pl)?;
            let vr = read_views(pr)?;
            if vl.model != vr.model {
                return Err(anyhow::anyhow!(
                    "{} and {}: the two documents describe different targets (their models differ)",
                    pl.display(),
                    pr.display()
                ));
            }
            if vl.views.len() != vr.views.len() {
                return Err(anyhow::anyhow!(
                    "{} has {} views but {} has {}: views are paired by their order",
                    pl.display(),
                    vl.views.len(),
                    pr.display(),
                    vr.views.len()
                ));
            }
            let pairs: Vec<_> = vl.views.into_iter().zip(vr.views).collect();
            let options = StereoOptions {
                fix_intrinsics: args.fix_intrinsics,
                ..StereoOptions::default()
            };
            let r = calibrate_stereo(&cam_l, &cam_r, &vl.model, &pairs, &options)?;
            (r.right_from_left, r.initial, scale, Some(r))
        }
        _ => {
            let poses = vbhas_calib::view_poses;
            let (pl, pr) = (poses(&doc_l), poses(&doc_r));
            if pl.is_empty() || pr.is_empty() {
                return Err(usage(
                    "without --points-left/--points-right both camera documents need their \
                     per-view poses (\"views\")",
                ));
            }
            if pl.len() != pr.len() {
                return Err(anyhow::anyhow!(
                    "{} has {} views but {} has {}: views are paired by their order",
                    args.left.display(),
                    pl.len(),
                    args.right.display(),
                    pr.len()
                ));
            }
            let rel = relative_pose_from_views(&pl, &pr)?;
            (rel, rel, 1.0, None)
        }
    };
    let rel_m = Pose {
        rvec: rel.rvec,
        t: rel.t * per_metre,
    };
    // The rig's cameras: refined by the joint refinement, else as read.
    let (rig_l, rig_r) = match &result {
        Some(r) => (r.left, r.right),
        None => (cam_l, cam_r),
    };
    let fundamental = fundamental_matrix(&rig_l.intrinsics, &rig_r.intrinsics, &rel)?;
    let rect = rectify(&rig_l.intrinsics, &rig_r.intrinsics, &rel)?;
    let mut left_doc = CameraDocument::from_camera(
        &vbhas_calib::Camera {
            pose: Pose::identity(),
            ..rig_l
        },
        doc_l.image_size,
    );
    let mut right_doc = CameraDocument::from_camera(
        &vbhas_calib::Camera {
            pose: rel_m,
            ..rig_r
        },
        doc_r.image_size,
    );
    if let Some(r) = &result {
        left_doc.rms_px = Some(r.rms_left_px);
        right_doc.rms_px = Some(r.rms_right_px);
    }
    let std = result.as_ref().and_then(|r| r.std);
    let cam_std = |c: usize| std.map(|s| (s.k[c], s.dist[c]));
    let cameras = [
        StereoCameraReport::new(&name_l, &rig_l, &cam_l, cam_std(0)),
        StereoCameraReport::new(&name_r, &rig_r, &cam_r, cam_std(1)),
    ];
    let rig = RigDocument {
        cameras: vec![
            NamedCamera {
                name: name_l,
                camera: left_doc,
            },
            NamedCamera {
                name: name_r,
                camera: right_doc,
            },
        ],
    };
    let angle_deg = rel.rvec.norm().to_degrees();
    if !crate::msg::quiet() {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "stereo: {}",
            match &result {
                Some(r) => format!(
                    "{} view pairs, {} iterations, rms {:.4} px (left {:.4}, right {:.4}), \
                     intrinsics {}",
                    r.board_poses.len(),
                    r.iterations,
                    r.rms_px,
                    r.rms_left_px,
                    r.rms_right_px,
                    if r.intrinsics_refined {
                        "refined"
                    } else {
                        "fixed"
                    }
                ),
                None => "initial estimate from the documents' per-view poses".into(),
            }
        );
        let _ =
            writeln!(
            s,
            "  om {:.6} {:.6} {:.6} rad ({angle_deg:.4} deg)  T {:.6} {:.6} {:.6}  baseline {:.6}",
            rel.rvec.x, rel.rvec.y, rel.rvec.z, rel.t.x, rel.t.y, rel.t.z, rel.t.norm()
        );
        let _ = std::io::stderr().write_all(s.as_bytes());
    }
    output.write(rig.to_json()?.as_bytes())?;
    if args.json {
        let k = rect.k;
        let report = StereoReport {
            method: "stereo",
            refined: result.is_some(),
            intrinsics_refined: result.as_ref().is_some_and(|r| r.intrinsics_refined),
            cameras,
            om: rel.rvec.into(),
            r: rows3(&rel.rotation()),
            t: rel.t.into(),
            t_m: rel_m.t.into(),
            baseline: rel.t.norm(),
            baseline_m: rel_m.t.norm(),
            rotation_deg: angle_deg,
            initial_om: initial.rvec.into(),
            initial_t: initial.t.into(),
            om_std: std.map(|s| s.rvec.into()),
            t_std: std.map(|s| s.t.into()),
            essential: rows3(&essential_matrix(&rel_m)),
            fundamental: rows3(&fundamental),
            rms_px: result.as_ref().map(|r| r.rms_px),
            rms_left_px: result.as_ref().map(|r| r.rms_left_px),
            rms_right_px: result.as_ref().map(|r| r.rms_right_px),
            epipolar_mean_px: result.as_ref().map(|r| r.epipolar_mean_px),
            epipolar_max_px: result.as_ref().map(|r| r.epipolar_max_px),
            triangulation_rms: result.as_ref().map(|r| r.triangulation_rms),
            views: result
                .as_ref()
                .map_or(doc_l.views.len(), |r| r.board_poses.len()),
            iterations: result.as_ref().map_or(0, |r| r.iterations),
            converged: result.as_ref().is_none_or(|r| r.converged),
            rectification: RectificationReport {
                r_left: rows3(&rect.r_left),
                r_right: rows3(&rect.r_right),
                k: [k.fx, k.fy, k.cx, k.cy],
            },
        };
        let mut text = serde_json::to_string_pretty(&report)?;
        text.push('\n');
        Output::Stdout.write(text.as_bytes())?;
    }
    Ok(())
}
