//! `vbhas eval`: the quality numbers of a result against an exact truth
//! (DESIGN §6, issue 3 item 3), as a table or, with `--json`, an object
//! scripts gate on. The numbers and their definitions are `vbhas_eval`'s,
//! and for segmentations `vbhas_motiondb`'s ([`score_cuts`], spec 06 §1.7).

use super::{FrameRange, Span};
use crate::cmd::usage;
use crate::io::{has_extension, read_file};
use anyhow::Context;
use serde::Serialize;
use serde_json::{Map, Value};
use std::fmt::Write as _;
use std::io::{Read, Write as _};
use std::path::{Path, PathBuf};
use vbhas_eval::{
    camera_errors, eval_2d, eval_3d, eval_motion, reprojection, CameraErrors, ContactParams,
    Eval2dParams, Joints3d, MotionReport, Report2d, Report3d, Reprojection,
};
use vbhas_motion::camera::{Camera, CameraDocument, RigDocument};
use vbhas_motion::{parse_bvh, BvhReadOptions, Motion, MotionError, Points3d, Track2d};
use vbhas_motiondb::{score_cuts, SegScore, SegTruth, Segmentation};

/// A cut within this of a transition counts (spec 06 §1.9: ±0.25 s).
const DEFAULT_TOL_S: f64 = 0.25;

/// Compare a result with the exact truth of a scene.
///
/// The kinds are read from the files (a document's "vbhas" field, or BVH
/// text): a track2d result against a track2d truth (pixel error, PCK,
/// identity swaps, lost frames); points3d or BVH against points3d or BVH
/// (MPJPE after root alignment, PA-MPJPE, bone-length CV; BVH as its vbhas16
/// joints); BVH against BVH adds rotation errors and foot sliding; a camera
/// against a truth camera or rig (focal length, principal point, rotation,
/// centre) and, given the truth's points3d and track2d, the reprojection
/// RMS; a segments result against a segtruth (per transition the matched
/// cut and its frame error, false cuts, precision, recall, F). Give --truth
/// once per truth file a comparison needs.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas eval --truth out/truth.track2d.json tracked.track2d.json\n  \
    vbhas eval --truth out/truth.points3d.json recon.points3d.json --json | jq .mpjpe_mm\n  \
    vbhas eval --truth walk.bvh recon.bvh --frames 0:120\n  \
    vbhas eval --truth out/cam0.json --truth out/truth.points3d.json \
    --truth out/truth.track2d.json calibrated.json --json\n  \
    vbhas synth concat --clip walk=a.bvh --clip run=b.bvh -o seq.bvh --truth seq.segtruth.json \
    && vbhas segment seq.bvh -o seq.segments.json \
    && vbhas eval --truth seq.segtruth.json seq.segments.json\n  \
    vbhas eval --truth fixtures/cmu86/86_09.segtruth.json segments.json --tol 0")]
pub struct Args {
    /// The result: track2d, points3d, camera, segments (JSON) or BVH; `-`
    /// reads stdin.
    #[arg(value_name = "RESULT")]
    pub result: PathBuf,
    /// A truth file (track2d, points3d, camera, rig, segtruth or BVH);
    /// repeat for camera results (a truth camera or rig, and/or points3d +
    /// track2d).
    #[arg(long, value_name = "TRUTH", required = true)]
    pub truth: Vec<PathBuf>,
    /// Only this camera of a track2d or rig (by name).
    #[arg(long, value_name = "NAME")]
    pub camera: Option<String>,
    /// Frames to compare, A:B (0-based, half-open; source frame numbers of a
    /// track2d).
    #[arg(long, value_name = "A:B")]
    pub frames: Option<FrameRange>,
    /// A joint nearer another joint's truth than its own by more than this
    /// counts as an identity swap, px.
    #[arg(long, value_name = "PX", default_value_t = 5.0)]
    pub swap_margin_px: f64,
    /// 2D: leave out joints the truth marks occluded (scores only what a
    /// tracker can see).
    #[arg(long)]
    pub visible_only: bool,
    /// Segments: a cut counts within this of a transition, in seconds (0.25,
    /// 0.25s) or frames (30f) at the truth's rate [default: 0.25s]; 0 for
    /// truths whose transitions are their tolerance (CMU 86's windows).
    #[arg(long, value_name = "TIME")]
    pub tol: Option<Span>,
    /// Print a JSON object (summary fields at the top level) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One input file, by kind.
enum Doc {
    Track(Track2d),
    Points(Points3d),
    Camera(Camera),
    Rig(Vec<(String, Camera)>),
    Motion(Box<Motion>),
    Segments(Box<Segmentation>),
    SegTruth(SegTruth),
}

impl Doc {
    fn kind(&self) -> &'static str {
        match self {
            Doc::Track(_) => "track2d",
            Doc::Points(_) => "points3d",
            Doc::Camera(_) => "camera",
            Doc::Rig(_) => "rig",
            Doc::Motion(_) => "BVH motion",
            Doc::Segments(_) => "segments",
            Doc::SegTruth(_) => "segtruth",
        }
    }
}

struct Named {
    path: PathBuf,
    doc: Doc,
}

/// Reads a file (or stdin) and tells its kind from its content.
fn load(path: &Path) -> anyhow::Result<Named> {
    let bytes = if path.as_os_str() == "-" {
        let mut b = Vec::new();
        std::io::stdin()
            .lock()
            .read_to_end(&mut b)
            .context("cannot read stdin")?;
        b
    } else {
        read_file(path)?
    };
    let name = if path.as_os_str() == "-" {
        PathBuf::from("<stdin>")
    } else {
        path.to_path_buf()
    };
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    let in_file = |e: MotionError| e.in_file(&name);
    let doc = if bytes[start..].starts_with(b"HIERARCHY") || has_extension(path, "bvh") {
        Doc::Motion(Box::new(
            parse_bvh(&bytes, BvhReadOptions::default()).map_err(in_file)?,
        ))
    } else {
        #[derive(serde::Deserialize)]
        struct Header {
            vbhas: Option<String>,
        }
        let kind = serde_json::from_slice::<Header>(&bytes)
            .ok()
            .and_then(|h| h.vbhas);
        match kind.as_deref() {
            Some("track2d") => Doc::Track(Track2d::from_json(&bytes).map_err(in_file)?),
            Some("points3d") => Doc::Points(Points3d::from_json(&bytes).map_err(in_file)?),
            Some("camera") => Doc::Camera(
                CameraDocument::from_json(&bytes)
                    .and_then(|d| d.camera())
                    .map_err(in_file)?,
            ),
            Some("rig") => {
                let rig = RigDocument::from_json(&bytes).map_err(in_file)?;
                let cams = rig.cameras().map_err(in_file)?;
                Doc::Rig(cams.into_iter().map(|(n, c)| (n.to_string(), c)).collect())
            }
            Some("segments") => Doc::Segments(Box::new(
                Segmentation::from_json(&bytes).with_context(|| name.display().to_string())?,
            )),
            Some("segtruth") => Doc::SegTruth(
                SegTruth::from_json(&bytes).with_context(|| name.display().to_string())?,
            ),
            Some(other) => anyhow::bail!(
                "{}: cannot evaluate a {other} document; expected track2d, points3d, camera, \
                 rig, segments, segtruth or BVH",
                name.display()
            ),
            None => anyhow::bail!(
                "{}: neither BVH nor a vbhas JSON document (no \"vbhas\" field)",
                name.display()
            ),
        }
    };
    Ok(Named { path: name, doc })
}

fn joints3d(doc: &Doc) -> anyhow::Result<Option<Joints3d>> {
    Ok(match doc {
        Doc::Points(p) => Some(Joints3d::from_points3d(p)),
        Doc::Motion(m) => Some(Joints3d::from_motion(m, None)?),
        _ => None,
    })
}

/// What was compared, for the table and the JSON.
struct Outcome {
    r2d: Option<Report2d>,
    r3d: Option<Report3d>,
    motion: Option<MotionReport>,
    camera: Option<CameraErrors>,
    reproj: Option<Reprojection>,
    /// The segmentation method and its score.
    segments: Option<(&'static str, SegScore)>,
}

/// Runs `vbhas eval`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.swap_margin_px.is_finite() && args.swap_margin_px >= 0.0) {
        return Err(usage(format!(
            "--swap-margin-px must be a finite number ≥ 0, found {}",
            args.swap_margin_px
        )));
    }
    let result = load(&args.result)?;
    let truths = args
        .truth
        .iter()
        .map(|p| load(p))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let context = |truth: &Named| {
        format!(
            "{} against the truth {}",
            result.path.display(),
            truth.path.display()
        )
    };
    let find = |want: &[&str]| truths.iter().find(|t| want.contains(&t.doc.kind()));
    let refuse = |need: &str| {
        anyhow::anyhow!(
            "{}: a {} result needs a {need} truth; given {}",
            result.path.display(),
            result.doc.kind(),
            truths
                .iter()
                .map(|t| format!("{} ({})", t.path.display(), t.doc.kind()))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let mut out = Outcome {
        r2d: None,
        r3d: None,
        motion: None,
        camera: None,
        reproj: None,
        segments: None,
    };
    if args.tol.is_some() && !matches!(result.doc, Doc::Segments(_)) {
        return Err(usage("--tol applies to segments results"));
    }
    match &result.doc {
        Doc::Track(r) => {
            let (t, truth) = truths
                .iter()
                .find_map(|t| match &t.doc {
                    Doc::Track(x) => Some((t, x)),
                    _ => None,
                })
                .ok_or_else(|| refuse("track2d"))?;
            let frames = args.frames.map(|f| {
                let (a, b) = f.resolve(truth.first_frame + truth.frame_count());
                (f.start.map_or(truth.first_frame, |_| a), b)
            });
            let params = Eval2dParams {
                swap_margin_px: args.swap_margin_px,
                camera: args.camera.clone(),
                frames,
                visible_only: args.visible_only,
            };
            out.r2d = Some(eval_2d(truth, r, &params).with_context(|| context(t))?);
        }
        Doc::Points(_) | Doc::Motion(_) => {
            if args.camera.is_some() {
                return Err(usage("--camera applies to track2d and camera results"));
            }
            let t = find(&["points3d", "BVH motion"]).ok_or_else(|| refuse("points3d or BVH"))?;
            let (Some(tj), Some(rj)) = (joints3d(&t.doc)?, joints3d(&result.doc)?) else {
                return Err(refuse("points3d or BVH"));
            };
            let frames = args.frames.map(|f| f.resolve(tj.frames.len()));
            out.r3d = Some(eval_3d(&tj, &rj, frames).with_context(|| context(t))?);
            if let (Doc::Motion(tm), Doc::Motion(rm)) = (&t.doc, &result.doc) {
                out.motion = Some(
                    eval_motion(tm, rm, &ContactParams::default(), frames)
                        .with_context(|| context(t))?,
                );
            }
        }
        Doc::Camera(cam) => {
            if let Some(t) = find(&["camera", "rig"]) {
                let truth = match &t.doc {
                    Doc::Camera(c) => *c,
                    Doc::Rig(cams) => {
                        pick_rig_camera(cams, args.camera.as_deref()).with_context(|| context(t))?
                    }
                    _ => return Err(refuse("camera or rig")),
                };
                out.camera = Some(camera_errors(&truth, cam));
            }
            let points = truths.iter().find_map(|t| match &t.doc {
                Doc::Points(x) => Some((t, x)),
                _ => None,
            });
            let track = truths.iter().find_map(|t| match &t.doc {
                Doc::Track(x) => Some((t, x)),
                _ => None,
            });
            if let (Some((p, points)), Some((tr, track))) = (points, track) {
                let frames = args.frames.map(|f| {
                    let (a, b) = f.resolve(track.first_frame + track.frame_count());
                    (f.start.map_or(track.first_frame, |_| a), b)
                });
                out.reproj = Some(
                    reprojection(points, track, args.camera.as_deref(), cam, frames).with_context(
                        || {
                            format!(
                                "{} through {} against {}",
                                p.path.display(),
                                result.path.display(),
                                tr.path.display()
                            )
                        },
                    )?,
                );
            }
            if out.camera.is_none() && out.reproj.is_none() {
                return Err(refuse("camera or rig, or points3d and track2d,"));
            }
        }
        Doc::Rig(_) => anyhow::bail!(
            "{}: a rig result: evaluate one camera document at a time",
            result.path.display()
        ),
        Doc::Segments(s) => {
            if args.camera.is_some() || args.frames.is_some() || args.visible_only {
                return Err(usage(
                    "--camera, --frames and --visible-only do not apply to segments results",
                ));
            }
            let (t, truth) = truths
                .iter()
                .find_map(|t| match &t.doc {
                    Doc::SegTruth(x) => Some((t, x)),
                    _ => None,
                })
                .ok_or_else(|| refuse("segtruth"))?;
            if s.frames != truth.frames || (s.fps - truth.fps).abs() > 1e-6 * truth.fps {
                anyhow::bail!(
                    "{}: segments of {} frames at {} fps do not fit the truth {} ({} frames at \
                     {} fps)",
                    result.path.display(),
                    s.frames,
                    s.fps,
                    t.path.display(),
                    truth.frames,
                    truth.fps
                );
            }
            let tol = args.tol.map_or(DEFAULT_TOL_S, |tol| tol.seconds(truth.fps));
            let tol_frames = truth.tolerance_frames(tol).with_context(|| context(t))?;
            out.segments = Some((
                s.method.name(),
                score_cuts(&s.cut_frames(), truth, tol_frames),
            ));
        }
        Doc::SegTruth(_) => anyhow::bail!(
            "{}: a segtruth is a truth: give it with --truth, and a segments document as the \
             result",
            result.path.display()
        ),
    }
    let text = if args.json {
        let mut s = serde_json::to_string_pretty(&json_report(&result, &truths, &out)?)?;
        s.push('\n');
        s
    } else {
        table(&result, &out)
    };
    let mut stdout = std::io::stdout().lock();
    stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
        .context("cannot write to stdout")
}

fn pick_rig_camera(cams: &[(String, Camera)], name: Option<&str>) -> anyhow::Result<Camera> {
    let names = || {
        cams.iter()
            .map(|c| c.0.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match name {
        Some(n) => cams.iter().find(|c| c.0 == n).map(|c| c.1).ok_or_else(|| {
            anyhow::anyhow!("camera '{n}' is not in the truth rig (it has {})", names())
        }),
        None if cams.len() == 1 => Ok(cams[0].1),
        None => anyhow::bail!(
            "the truth rig has {} cameras ({}); say which with --camera",
            cams.len(),
            names()
        ),
    }
}

/// Serialises `value` and adds its fields to `map`.
fn merge(map: &mut Map<String, Value>, value: &impl Serialize) -> anyhow::Result<()> {
    if let Value::Object(m) = serde_json::to_value(value)? {
        map.extend(m);
    }
    Ok(())
}

fn json_report(result: &Named, truths: &[Named], out: &Outcome) -> anyhow::Result<Value> {
    let mut map = Map::new();
    let kind = match (&out.r2d, &out.r3d, &out.motion) {
        _ if out.segments.is_some() => "segments",
        (Some(_), _, _) => "2d",
        (_, Some(_), Some(_)) => "motion",
        (_, Some(_), None) => "3d",
        _ => "camera",
    };
    map.insert("eval".into(), Value::from(kind));
    map.insert(
        "result".into(),
        Value::from(result.path.display().to_string()),
    );
    map.insert(
        "truth".into(),
        Value::from(
            truths
                .iter()
                .map(|t| t.path.display().to_string())
                .collect::<Vec<_>>(),
        ),
    );
    if let Some(r) = &out.r2d {
        merge(&mut map, r)?;
    }
    if let Some(r) = &out.r3d {
        merge(&mut map, r)?;
    }
    if let Some(r) = &out.motion {
        merge(&mut map, r)?;
    }
    if let Some(r) = &out.camera {
        merge(&mut map, r)?;
    }
    if let Some(r) = &out.reproj {
        merge(&mut map, r)?;
    }
    if let Some((method, score)) = &out.segments {
        map.insert("method".into(), Value::from(*method));
        merge(&mut map, score)?;
    }
    Ok(Value::Object(map))
}

fn num(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |v| format!("{v:.digits$}"))
}

fn table(result: &Named, out: &Outcome) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}", result.path.display());
    if let Some(r) = &out.r2d {
        let _ = writeln!(
            s,
            "2D, cameras {}, frames {}:{}",
            r.cameras.join(", "),
            r.frames[0],
            r.frames[1]
        );
        let _ = writeln!(
            s,
            "{:<16} {:>6} {:>5} {:>9} {:>9} {:>9} {:>7} {:>7} {:>6}",
            "joint", "pairs", "lost", "mean_px", "median_px", "max_px", "pck5", "pck10", "swaps"
        );
        let rows = r
            .joints
            .iter()
            .map(|j| (j.name.as_str(), &j.stats))
            .chain([("all", &r.summary)]);
        for (name, st) in rows {
            let _ = writeln!(
                s,
                "{:<16} {:>6} {:>5} {:>9} {:>9} {:>9} {:>7.4} {:>7.4} {:>6}",
                name,
                st.pairs,
                st.lost,
                num(st.mean_px, 3),
                num(st.median_px, 3),
                num(st.max_px, 3),
                st.pck5,
                st.pck10,
                st.swaps
            );
        }
        let _ = writeln!(
            s,
            "lost_frames {} (all joints lost in {}), left/right swaps {}",
            r.lost_frames, r.all_lost_frames, r.summary.lr_swaps
        );
    }
    if let Some(r) = &out.r3d {
        let _ = writeln!(
            s,
            "3D, frames {}:{}, aligned at {}",
            r.frames[0], r.frames[1], r.root
        );
        let _ = writeln!(
            s,
            "{:<16} {:>6} {:>10} {:>12} {:>10}",
            "joint", "pairs", "mpjpe_mm", "pa_mpjpe_mm", "max_mm"
        );
        for j in &r.joints {
            let _ = writeln!(
                s,
                "{:<16} {:>6} {:>10} {:>12} {:>10}",
                j.name,
                j.pairs,
                num(j.mpjpe_mm, 2),
                num(j.pa_mpjpe_mm, 2),
                num(j.max_mm, 2)
            );
        }
        let _ = writeln!(
            s,
            "{:<16} {:>6} {:>10} {:>12}",
            "all",
            r.pairs,
            num(r.mpjpe_mm, 2),
            num(r.pa_mpjpe_mm, 2)
        );
        let _ = writeln!(
            s,
            "bone_cv {} (truth {}), missing {}, frames skipped {}",
            num(r.bone_cv, 5),
            num(r.truth_bone_cv, 5),
            r.missing,
            r.frames_skipped
        );
    }
    if let Some(m) = &out.motion {
        let _ = writeln!(s, "rotations (joints matched by {}):", m.mapping);
        for j in &m.joint_angles {
            let _ = writeln!(
                s,
                "{:<16} mean {:>8.3}°  max {:>8.3}°",
                j.name, j.angle_err_deg, j.max_deg
            );
        }
        let _ = writeln!(s, "angle_err_deg {}", num(m.angle_err_deg, 3));
        let _ = writeln!(
            s,
            "foot contacts {}, foot_slide_cm mean {} max {}",
            m.contacts.len(),
            num(m.foot_slide_cm, 3),
            num(m.max_foot_slide_cm, 3)
        );
    }
    if let Some(c) = &out.camera {
        let _ = writeln!(
            s,
            "camera errors (result − truth): fx {:+.3} px ({:+.4} %), fy {:+.3} px, \
             cx {:+.3} px, cy {:+.3} px, rotation {:.4}°, centre {:.4} m ({:.3} %)",
            c.fx_err_px,
            c.fx_rel * 100.0,
            c.fy_err_px,
            c.cx_err_px,
            c.cy_err_px,
            c.rotation_err_deg,
            c.centre_err_m,
            c.centre_rel * 100.0
        );
    }
    if let Some(r) = &out.reproj {
        let _ = writeln!(
            s,
            "reprojection through {} frames {}:{}: rms_px {} max {} over {} points ({} behind)",
            r.camera,
            r.frames[0],
            r.frames[1],
            num(r.rms_px, 4),
            num(r.max_px, 4),
            r.points,
            r.behind
        );
    }
    if let Some((method, score)) = &out.segments {
        segments_table(&mut s, method, score);
    }
    s
}

/// The segments part of the table: one row per transition, then the false
/// cuts and the summary.
fn segments_table(s: &mut String, method: &str, score: &SegScore) {
    let m = &score.summary;
    let _ = writeln!(
        s,
        "segments ({method}) against {} transitions, tolerance ±{} frames ({:.3} s at {} fps)",
        m.transitions,
        score.tol_frames,
        score.tol_frames as f64 / score.fps,
        score.fps
    );
    let _ = writeln!(
        s,
        "{:>3}  {:<28} {:>14} {:>14} {:>7} {:>7} {:>7}",
        "#", "from → to", "transition", "window", "centre", "cut", "error"
    );
    for (i, t) in score.per_transition.iter().enumerate() {
        let labels = format!(
            "{} → {}",
            t.from.as_deref().unwrap_or("-"),
            t.to.as_deref().unwrap_or("-")
        );
        let _ = writeln!(
            s,
            "{i:>3}  {labels:<28} {:>14} {:>14} {:>7} {:>7} {:>7}",
            format!("[{}, {})", t.start, t.end),
            format!("[{}, {})", t.window[0], t.window[1]),
            t.centre,
            t.cut.map_or("-".into(), |c| c.to_string()),
            t.error_frames.map_or("-".into(), |e| format!("{e:+}")),
        );
    }
    let false_cuts: Vec<String> = score.false_cuts.iter().map(|c| c.to_string()).collect();
    let _ = writeln!(
        s,
        "false cuts: {}",
        if false_cuts.is_empty() {
            "none".into()
        } else {
            false_cuts.join(" ")
        }
    );
    let _ = writeln!(
        s,
        "cuts {}, correct {}, transitions {}: precision {}, recall {}, F {}",
        m.cuts,
        m.correct,
        m.transitions,
        num(m.precision, 3),
        num(m.recall, 3),
        num(m.f_measure, 3)
    );
    let _ = writeln!(
        s,
        "|error| mean {} frames ({} s), median {} frames ({} s)",
        num(m.mean_abs_error_frames, 2),
        num(score.mean_abs_error_s, 3),
        num(m.median_abs_error_frames, 2),
        num(score.median_abs_error_s, 3)
    );
}
