//! `vbhas calib pose`: the camera pose from the body's key triangle (book
//! §2.1.3.1; spec 02 §3.9), every P3P solution reported.

use super::parse_size;
use crate::cmd::usage;
use crate::io::{read_file, read_file_or_stdin, Input, Output};
use crate::msg;
use anyhow::Context;
use serde::Serialize;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use vbhas_calib::{
    focal_for_hfov, key_triangle_pose, vector_from_rotation, Camera, CameraDocument, Distortion,
    Intrinsics, KeyTriangle, KeyTrianglePose, Pose, PoseParams, FALLBACK_HFOV_DEG,
};
use vbhas_motion::{read_bvh, BvhReadOptions, JointMap, JointState, Track2d, VBHAS16_JOINTS};

/// The key joints, in the order the library takes them.
const KEY: [&str; 3] = ["L_Shoulder", "R_Shoulder", "Chest"];

/// Camera pose from the three key joints of the upper trunk (L_Shoulder,
/// R_Shoulder, Chest): Lowe's Newton iteration on the key lines, refined on
/// the exact pinhole, from five starts plus the closed-form P3P solutions.
///
/// The pixels come from a track2d (one frame of one camera) or --pixels;
/// the triangle from --sides, --height (vbhas16 proportions) or a BVH
/// --skeleton; K from --focal (with --principal or the image size) or
/// --intrinsics. The world frame of the written camera is the triangle's
/// object frame (X the body's left, Y up, Z forward, origin at the
/// triangle's centroid), t in metres. The pose closest to the upright start
/// is written; --json lists every solution (up to four).
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas calib pose first.track2d.json --focal 800 --height 1.75 -o camera.json\n  \
    vbhas calib pose --pixels 352,180,288,182,320,226 --sides 0.35,0.25,0.25 \
    --focal 800 --size 640x480 -o camera.json --json\n  \
    vbhas calib pose track.json --frame 0 --camera cam0 --skeleton subject.bvh \
    --intrinsics zhang.json -o pose.json")]
pub struct PoseArgs {
    /// A track2d document with the key joints; `-` reads stdin.
    #[arg(value_name = "TRACK2D", conflicts_with = "pixels")]
    pub input: Option<PathBuf>,
    /// The key joints' pixels instead of a track: LX,LY,RX,RY,CX,CY
    /// (L_Shoulder, R_Shoulder, Chest).
    #[arg(long, value_name = "LX,LY,RX,RY,CX,CY", value_parser = parse_pixels)]
    pub pixels: Option<[[f64; 2]; 3]>,
    /// Frame of the track to use (source frame number); its first by default.
    #[arg(long, value_name = "K")]
    pub frame: Option<usize>,
    /// Camera of the track to use (by name); needed when it has several.
    #[arg(long, value_name = "NAME")]
    pub camera: Option<String>,
    /// Triangle sides in metres: shoulder to shoulder, chest to left
    /// shoulder, chest to right shoulder.
    #[arg(long, value_name = "LR,CL,CR", value_parser = parse_sides, conflicts_with_all = ["height", "skeleton"])]
    pub sides: Option<[f64; 3]>,
    /// Subject height in metres: the vbhas16 triangle (shoulders 0.20·H
    /// apart, chest 0.10·H below them); 1.75 when no triangle is given.
    #[arg(long, value_name = "M", conflicts_with = "skeleton")]
    pub height: Option<f64>,
    /// A BVH whose rest pose gives the triangle (its vbhas16 L_Shoulder,
    /// R_Shoulder and Chest).
    #[arg(long, value_name = "FILE.bvh")]
    pub skeleton: Option<PathBuf>,
    /// Focal length in pixels.
    #[arg(long, value_name = "PX", conflicts_with = "intrinsics")]
    pub focal: Option<f64>,
    /// Principal point CX,CY in pixels; the image centre by default.
    #[arg(long, value_name = "CX,CY", value_parser = parse_point, conflicts_with = "intrinsics")]
    pub principal: Option<[f64; 2]>,
    /// Image size WxH (the track's own when it has one).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// A camera document whose K and distortion to use (its pose is ignored).
    #[arg(long, value_name = "CAMERA.json")]
    pub intrinsics: Option<PathBuf>,
    /// Camera document output (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Print a JSON report (every solution, every start, rms_px) on stdout;
    /// needs -o for the camera document.
    #[arg(long, requires = "output")]
    pub json: bool,
}

fn numbers<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected {N} comma-separated numbers ({what}), found '{s}'"))?;
    v.try_into()
        .map_err(|_| format!("expected {N} comma-separated numbers ({what}), found '{s}'"))
}

fn parse_pixels(s: &str) -> Result<[[f64; 2]; 3], String> {
    let v: [f64; 6] = numbers(s, "LX,LY,RX,RY,CX,CY")?;
    Ok([[v[0], v[1]], [v[2], v[3]], [v[4], v[5]]])
}

fn parse_sides(s: &str) -> Result<[f64; 3], String> {
    numbers(s, "LR,CL,CR in metres")
}

fn parse_point(s: &str) -> Result<[f64; 2], String> {
    numbers(s, "CX,CY")
}

/// The pixels of `joints` from a track2d input (`-` for stdin; one frame of
/// one camera) or given directly (`--pixels`), with the track's image size;
/// `what` names the method in errors.
pub(super) fn joint_pixels<const N: usize>(
    input: Option<&Path>,
    pixels: Option<JointPixels<N>>,
    frame: Option<usize>,
    camera: Option<&str>,
    joints: [&str; N],
    what: &str,
) -> anyhow::Result<(JointPixels<N>, Option<[u32; 2]>)> {
    match (input, pixels) {
        (Some(path), None) => {
            let bytes = read_file_or_stdin(path, "track2d")?;
            let name = Input::from_arg(path).name();
            let track = Track2d::from_json(&bytes).map_err(|e| e.in_file(&name))?;
            pixels_from_track(
                &track,
                &name.display().to_string(),
                frame,
                camera,
                joints,
                what,
            )
        }
        (None, Some(px)) => {
            if frame.is_some() || camera.is_some() {
                return Err(usage(
                    "--frame and --camera select in a track2d input, not --pixels",
                ));
            }
            Ok((px, None))
        }
        _ => Err(usage(format!(
            "give a track2d input or --pixels with the {N} joints' X,Y ({})",
            joints.join(", ")
        ))),
    }
}

/// Pixels of N named joints.
pub(super) type JointPixels<const N: usize> = [[f64; 2]; N];

/// The pixels of `joints` from one frame and camera of a track (its first
/// frame and only camera by default), with the track's image size; `what`
/// names the method in errors.
fn pixels_from_track<const N: usize>(
    track: &Track2d,
    name: &str,
    frame: Option<usize>,
    camera: Option<&str>,
    joints: [&str; N],
    what: &str,
) -> anyhow::Result<(JointPixels<N>, Option<[u32; 2]>)> {
    let cam = match camera {
        Some(c) => track.camera(c).with_context(|| {
            format!(
                "{name}: no camera '{c}' (it has {})",
                track
                    .cameras
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?,
        None if track.cameras.len() == 1 => &track.cameras[0],
        None => anyhow::bail!(
            "{name}: {} cameras; say which with --camera",
            track.cameras.len()
        ),
    };
    let k = frame.unwrap_or(track.first_frame);
    let last = track.first_frame + track.frame_count();
    if k < track.first_frame || k >= last {
        anyhow::bail!(
            "{name}: frame {k} is outside its frames {}:{last}",
            track.first_frame
        );
    }
    let f = &cam.frames[k - track.first_frame];
    let missing: Vec<&str> = joints
        .iter()
        .copied()
        .filter(|j| track.joint_index(j).is_none())
        .collect();
    if !missing.is_empty() {
        anyhow::bail!(
            "{name}: no joint {} ({what} needs {})",
            missing.join(", "),
            joints.join(", ")
        );
    }
    let mut px = [[0.0; 2]; N];
    for (i, j) in joints.iter().enumerate() {
        let idx = track.joint_index(j).unwrap_or_default();
        match (f.px[idx], f.state[idx]) {
            (Some(p), s) if s != JointState::Lost => px[i] = p,
            _ => anyhow::bail!("{name}: frame {k}, camera '{}': {j} is lost", cam.name),
        }
    }
    Ok((px, cam.image_size))
}

/// The triangle of a BVH's rest pose.
fn triangle_from_skeleton(path: &std::path::Path) -> anyhow::Result<KeyTriangle> {
    let motion = read_bvh(path, BvhReadOptions::default())?;
    let map = JointMap::detect(&motion.skeleton).map_err(|e| e.in_file(path))?;
    let rest = motion.skeleton.rest_positions();
    let m = motion.skeleton.unit.metres();
    let at = |name: &str| {
        let i = VBHAS16_JOINTS.iter().position(|j| *j == name).unwrap_or(0);
        rest[map.nodes[i]] * m
    };
    let (l, r, c) = (at("L_Shoulder"), at("R_Shoulder"), at("Chest"));
    KeyTriangle::from_sides((l - r).length(), (c - l).length(), (c - r).length())
        .with_context(|| format!("{}: the rest pose's key triangle", path.display()))
}

#[derive(Serialize)]
struct LoweReport {
    dx: f64,
    dy: f64,
    dz: f64,
    w: [f64; 3],
}

#[derive(Serialize)]
struct SolutionReport {
    #[serde(rename = "R")]
    r: [[f64; 3]; 3],
    t: [f64; 3],
    rvec: [f64; 3],
    distance_m: f64,
    residual_px: f64,
    angle_from_r0_deg: f64,
    found_by: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    lowe: Option<LoweReport>,
}

#[derive(Serialize)]
struct StartJson {
    label: String,
    converged: bool,
    iterations: usize,
    residual_px: Option<f64>,
    solution: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    failure: Option<String>,
}

/// The `--json` report; field names are part of the interface.
#[derive(Serialize)]
struct Report {
    method: &'static str,
    facing: bool,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    rms_px: f64,
    triangle_m: [[f64; 3]; 3],
    solutions: Vec<SolutionReport>,
    starts: Vec<StartJson>,
}

/// Runs `vbhas calib pose`.
pub fn run(args: PoseArgs) -> anyhow::Result<()> {
    let output = Output::from_arg(args.output.as_deref());
    let (pixels, track_size) = joint_pixels(
        args.input.as_deref(),
        args.pixels,
        args.frame,
        args.camera.as_deref(),
        KEY,
        "the key triangle",
    )?;
    let mut size = args.size.or(track_size);
    let model = match (args.sides, args.height, &args.skeleton) {
        (Some([lr, cl, cr]), _, _) => KeyTriangle::from_sides(lr, cl, cr)?,
        (_, _, Some(path)) => triangle_from_skeleton(path)?,
        (_, Some(h), _) => KeyTriangle::from_height(h)?,
        _ => {
            msg::warn("no --sides, --height or --skeleton: assuming a subject 1.75 m tall");
            KeyTriangle::from_height(1.75)?
        }
    };
    let (intrinsics, distortion) = match (&args.intrinsics, args.focal) {
        (Some(path), _) => {
            let doc = CameraDocument::from_json(&read_file(path)?).map_err(|e| e.in_file(path))?;
            let cam = doc.camera().map_err(|e| e.in_file(path))?;
            size = size.or(doc.image_size);
            (cam.intrinsics, cam.distortion)
        }
        (None, focal) => {
            let centre = match (args.principal, size) {
                (Some(p), _) => p,
                (None, Some([w, h])) => [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0],
                (None, None) => {
                    return Err(usage(
                        "give --principal CX,CY or --size WxH (or --intrinsics CAMERA.json)",
                    ))
                }
            };
            let f = match (focal, size) {
                (Some(f), _) => f,
                (None, Some([w, _])) => {
                    let f = focal_for_hfov(FALLBACK_HFOV_DEG, w as f64);
                    msg::warn(format_args!(
                        "no --focal: assuming a {FALLBACK_HFOV_DEG}° horizontal field of view, f = {f:.1} px"
                    ));
                    f
                }
                (None, None) => return Err(usage("give --focal PX or --intrinsics CAMERA.json")),
            };
            if !(f.is_finite() && f > 0.0) {
                return Err(usage(format!(
                    "--focal must be a positive number, found {f}"
                )));
            }
            (
                Intrinsics {
                    fx: f,
                    fy: f,
                    cx: centre[0],
                    cy: centre[1],
                    skew: 0.0,
                },
                Distortion::NONE,
            )
        }
    };
    let result = key_triangle_pose(
        &pixels,
        &intrinsics,
        &distortion,
        &model,
        &PoseParams::default(),
    )?;
    let best = &result.solutions[0];
    let camera = Camera {
        intrinsics,
        distortion,
        pose: Pose::from_rotation(&best.rotation, best.t),
    };
    let mut doc = CameraDocument::from_camera(&camera, size);
    doc.rms_px = Some(best.residual_px);
    eprint_summary(&result);
    output.write(doc.to_json()?.as_bytes())?;
    if args.json {
        let report = report(&result, &intrinsics, &model);
        let mut text = serde_json::to_string_pretty(&report)?;
        text.push('\n');
        Output::Stdout.write(text.as_bytes())?;
    }
    Ok(())
}

fn rows(m: &impl std::ops::Index<(usize, usize), Output = f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)]))
}

fn report(r: &KeyTrianglePose, k: &Intrinsics, model: &KeyTriangle) -> Report {
    Report {
        method: "key-triangle",
        facing: r.facing,
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
        rms_px: r.solutions[0].residual_px,
        triangle_m: model.points.map(|p| [p.x, p.y, p.z]),
        solutions: r
            .solutions
            .iter()
            .map(|s| SolutionReport {
                r: rows(&s.rotation),
                t: s.t.into(),
                rvec: vector_from_rotation(&s.rotation).into(),
                distance_m: s.t.norm(),
                residual_px: s.residual_px,
                angle_from_r0_deg: s.angle_from_r0_deg,
                found_by: s.found_by.clone(),
                lowe: s.lowe.map(|l| LoweReport {
                    dx: l.dx,
                    dy: l.dy,
                    dz: l.dz,
                    w: l.w.into(),
                }),
            })
            .collect(),
        starts: r
            .starts
            .iter()
            .map(|s| StartJson {
                label: s.label.clone(),
                converged: s.converged,
                iterations: s.iterations,
                residual_px: s.residual_px,
                solution: s.solution,
                failure: s.failure.clone(),
            })
            .collect(),
    }
}

/// The chosen pose and the alternatives on stderr (not with -q).
fn eprint_summary(r: &KeyTrianglePose) {
    if msg::quiet() {
        return;
    }
    let mut s = format!(
        "key-triangle pose: {} solution(s), subject {} the camera\n",
        r.solutions.len(),
        if r.facing {
            "facing"
        } else {
            "turned away from"
        }
    );
    for (i, sol) in r.solutions.iter().enumerate() {
        s.push_str(&format!(
            "  {}{}: {:.2}° from upright start, distance {:.4} m, residual {:.2e} px ({})\n",
            if i == 0 { "chosen " } else { "" },
            i,
            sol.angle_from_r0_deg,
            sol.t.norm(),
            sol.residual_px,
            sol.found_by.join(", ")
        ));
    }
    let failed = r.starts.iter().filter(|s| !s.converged).count();
    if failed > 0 {
        s.push_str(&format!(
            "  {failed} start(s) did not converge (see --json)\n"
        ));
    }
    let _ = std::io::stderr().write_all(s.as_bytes());
}
