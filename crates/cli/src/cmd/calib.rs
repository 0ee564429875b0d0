//! `vbhas calib`: camera calibration (book 3.2.1; Zhang 1998).
//!
//! `vbhas calib plane` runs Zhang's planar calibration on point
//! correspondences (Zhang's text files or a `planar_views` document) and
//! writes a `camera` document. `vbhas calib detect` finds a chessboard's
//! corners in images and writes the `planar_views` document `plane` reads.

use crate::cmd::usage;
use crate::io::Output;
use anyhow::Context;
use serde::Serialize;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use vbhas_calib::{
    calibrate_plane, detect_chessboard, parse_points, read_gray, BoardSize, CalibError,
    CameraDocument, DetectParams, PlanarViews, ViewReport, ZhangOptions, ZhangResult,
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
