//! `vbhas camera`: a camera (or a rig of cameras) from an eye, a look-at
//! point and a field of view, optionally framing a travelling subject.

use super::usage;
use crate::io::{Input, MotionSource, Output};
use anyhow::Context;
use glam::DVec3;
use std::path::PathBuf;
use vbhas_motion::camera::{CameraDocument, Distortion, NamedCamera, RigDocument};
use vbhas_motion::{fk_all, JointMap, Unit, VBHAS16_JOINTS};
use vbhas_render::{frame_path, look_at, Mannequin};

/// Makes a camera document (one --eye) or a rig document (several --eye):
/// a pinhole with square pixels and the principal point at the image
/// centre, at each eye, looking at --look-at with world +Y up.
///
/// --follow JOINT MOTION frames a travelling subject with one static pose
/// per camera: each camera keeps its view direction (eye to look-at), aims
/// at the centre of JOINT's path over the whole motion, and stands back
/// along that direction until the body's reach round every point of the
/// path (about 1 m round the root) fits in the image with a 10 % margin,
/// never nearer than |eye − look-at|. One static pose: the camera document
/// stays as it is, and the background stays static. JOINT is `root` or any vbhas16 joint
/// (matched through the motion's joint map) or a joint name of the motion.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas camera --fov-deg 50 --size 640x480 --eye 0,1.2,4 --look-at 0,1,0 -o cam.json\n  \
    vbhas camera --fov-deg 50 --size 640x480 --eye 3,1.2,3 --look-at 0,1,0 --follow root walk.bvh -o cam.json\n  \
    vbhas camera --fov-deg 45 --size 640x480 --eye -0.85,1.3,4 --eye 0.85,1.3,4 --look-at 0,1,0 -o rig.json\n  \
    vbhas camera --fov-deg 60 --size 320x240 --eye 0,1,3 --look-at 0,1,0 --dist -0.2,0.05,0,0,0 \
    | vbhas render walk.bvh --camera /dev/stdin --out frames/")]
pub struct Args {
    /// Horizontal field of view, degrees.
    #[arg(long, value_name = "DEG", default_value_t = 50.0)]
    pub fov_deg: f64,
    /// Image size WxH, pixels.
    #[arg(long, value_name = "WxH", value_parser = parse_size, default_value = "640x480")]
    pub size: [u32; 2],
    /// Camera centre X,Y,Z in metres (world, Y up); repeat for a rig of
    /// cameras cam0, cam1, … all looking at --look-at.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, required = true, allow_hyphen_values = true)]
    pub eye: Vec<DVec3>,
    /// The point every camera looks at, X,Y,Z in metres.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub look_at: DVec3,
    /// World direction that is up in the image.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, default_value = "0,1,0", allow_hyphen_values = true)]
    pub up: DVec3,
    /// Lens distortion k1,k2,p1,p2,k3 (Brown–Conrady, OpenCV order).
    #[arg(long, value_name = "K1,K2,P1,P2,K3", value_parser = parse_dist, allow_hyphen_values = true)]
    pub dist: Option<Distortion>,
    /// Frame the whole path of JOINT (e.g. root) over MOTION.
    #[arg(long, num_args = 2, value_names = ["JOINT", "MOTION"])]
    pub follow: Vec<String>,
    /// Length unit of the --follow motion (m, cm, mm, in…), overriding
    /// inference from its rest height.
    #[arg(long, value_name = "UNIT", requires = "follow")]
    pub unit: Option<Unit>,
    /// The ASF skeleton of an AMC --follow motion.
    #[arg(long, value_name = "FILE.asf", requires = "follow")]
    pub asf: Option<PathBuf>,
    /// Output file (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
}

/// `WxH` with both sides positive.
pub fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let bad = || format!("expected an image size WxH such as 640x480, found '{s}'");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 || w > 32768 || h > 32768 {
        return Err(bad());
    }
    Ok([w, h])
}

fn parse_numbers<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected {what}, found '{s}'"))?;
    let a: [f64; N] = v
        .try_into()
        .map_err(|_| format!("expected {what}, found '{s}'"))?;
    if a.iter().any(|x| !x.is_finite()) {
        return Err(format!("expected finite numbers for {what}, found '{s}'"));
    }
    Ok(a)
}

fn parse_vec3(s: &str) -> Result<DVec3, String> {
    parse_numbers::<3>(s, "three numbers X,Y,Z").map(DVec3::from_array)
}

fn parse_dist(s: &str) -> Result<Distortion, String> {
    parse_numbers::<5>(s, "five coefficients k1,k2,p1,p2,k3").map(Distortion::from_array)
}

/// The world path of `joint` over the motion at `path`, and the subject's
/// scale (height over 1.75 m) when the motion maps onto vbhas16.
fn follow_path(
    joint: &str,
    motion_path: &str,
    asf: Option<&std::path::Path>,
    unit: Option<Unit>,
) -> anyhow::Result<(Vec<DVec3>, f64)> {
    let input = Input::from_arg(std::path::Path::new(motion_path));
    let motion = MotionSource {
        input: &input,
        asf,
        unit,
    }
    .read()?;
    let sk = &motion.skeleton;
    let map = JointMap::detect(sk).ok();
    let node = VBHAS16_JOINTS
        .iter()
        .position(|j| j.eq_ignore_ascii_case(joint))
        .and_then(|i| map.as_ref().map(|m| m.nodes[i]))
        .or_else(|| sk.joints.iter().position(|j| j.name.eq_ignore_ascii_case(joint)))
        .or_else(|| joint.eq_ignore_ascii_case("root").then_some(0))
        .ok_or_else(|| {
            usage(format!(
                "--follow: {motion_path} has no joint '{joint}' (give root, a vbhas16 joint or one of its joints)"
            ))
        })?;
    let n = sk.joints.len();
    let path = fk_all(&motion)
        .chunks_exact(n)
        .map(|row| row[node].position)
        .collect();
    let scale = match &map {
        Some(m) => Mannequin::new(&motion, m)?.scale(),
        None => 1.0,
    };
    Ok((path, scale))
}

/// Runs `vbhas camera`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let output = Output::from_arg(args.output.as_deref());
    let distortion = args.dist.unwrap_or(Distortion::NONE);
    let follow = match args.follow.as_slice() {
        [] => None,
        [joint, motion] => Some(follow_path(joint, motion, args.asf.as_deref(), args.unit)?),
        _ => return Err(usage("--follow takes JOINT MOTION")),
    };
    let mut docs = Vec::new();
    for (i, eye) in args.eye.iter().enumerate() {
        let mut camera = look_at(
            args.fov_deg,
            args.size,
            *eye,
            args.look_at,
            args.up,
            distortion,
        )
        .map_err(|e| usage(format!("camera {i}: {e}")))?;
        if let Some((path, scale)) = &follow {
            camera = frame_path(
                &camera,
                args.size,
                path,
                *scale,
                (*eye - args.look_at).length(),
            )
            .context("--follow")?;
        }
        docs.push(CameraDocument::from_camera(&camera, Some(args.size)));
    }
    let json = if docs.len() == 1 {
        docs[0].to_json()?
    } else {
        RigDocument {
            cameras: docs
                .into_iter()
                .enumerate()
                .map(|(i, camera)| NamedCamera {
                    name: format!("cam{i}"),
                    camera,
                })
                .collect(),
        }
        .to_json()?
    };
    output.write(json.as_bytes())
}
