//! `vbhas convert`: a motion into another format, unit, rate, range or
//! skeleton.

use super::{parse_fps, usage, FrameRange, MotionInput};
use crate::io::{has_extension, Output};
use crate::msg;
use std::path::{Path, PathBuf};
use vbhas_motion::{
    bvh_bytes, gltf_bytes, retarget_vbhas16, GltfFormat, JointMap, MotionError, Points3d, Unit,
};

/// Convert a motion to BVH, glTF, points3d JSON or CSV.
///
/// Reads BVH (or AMC with --asf), then cuts (--frames), resamples (--fps),
/// retargets (--skeleton) and rescales (--out-unit), in that order.
#[derive(clap::Args)]
#[command(
    after_help = "Without options, BVH to BVH is lossless: every number comes back as read.\n\n\
    Examples:\n  \
    vbhas convert walk.bvh -o walk.glb\n  \
    vbhas convert walk.bvh --frames 120:240 --fps 30 --out-unit m -o step.bvh\n  \
    vbhas convert walk.bvh -o walk_pos.csv --out-unit cm\n  \
    vbhas convert 01_01.amc --asf 01.asf --skeleton vbhas16 -o 01_01_16.bvh\n  \
    cat walk.bvh | vbhas convert - --to points3d | jq .fps"
)]
pub struct Args {
    #[command(flatten)]
    pub input: MotionInput,
    /// Output file (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Output format; otherwise taken from the extension of -o (.bvh, .glb,
    /// .gltf, .json = points3d, .csv). Needed when writing to stdout.
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub to: Option<Format>,
    /// Length unit of the output: rescales BVH offsets and positions; the
    /// unit of CSV positions (default m). glTF and points3d are metres.
    #[arg(long, value_name = "UNIT")]
    pub out_unit: Option<Unit>,
    /// Resample to this frame rate (slerp for rotations, linear for
    /// translations).
    #[arg(long, value_name = "FPS", value_parser = parse_fps)]
    pub fps: Option<f64>,
    /// Keep frames A..B only: 0-based, half-open; `A:` and `:B` allowed.
    #[arg(long, value_name = "A:B")]
    pub frames: Option<FrameRange>,
    /// Retarget onto a canonical skeleton, mapping joints by their names
    /// (CMU ASF and BVH, 3ds Max, Mixamo and Unity-humanoid conventions).
    #[arg(long, value_enum, value_name = "NAME")]
    pub skeleton: Option<TargetSkeleton>,
    /// With --skeleton vbhas16: a joint_map document naming the source joint
    /// of each vbhas16 joint, for skeletons no known naming fits.
    #[arg(long, value_name = "MAP.json", requires = "skeleton")]
    pub joint_map: Option<PathBuf>,
}

/// What `convert` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// BVH motion.
    Bvh,
    /// Binary glTF (one .glb file).
    Glb,
    /// glTF JSON with embedded buffers.
    Gltf,
    /// A points3d JSON document of world joint positions.
    Points3d,
    /// World joint positions as CSV.
    Csv,
}

impl Format {
    fn from_path(path: &Path) -> Option<Format> {
        [
            ("bvh", Format::Bvh),
            ("glb", Format::Glb),
            ("gltf", Format::Gltf),
            ("json", Format::Points3d),
            ("csv", Format::Csv),
        ]
        .into_iter()
        .find(|(ext, _)| has_extension(path, ext))
        .map(|(_, f)| f)
    }
}

/// Skeletons `--skeleton` can retarget onto.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TargetSkeleton {
    /// The 16-joint capture skeleton (DESIGN §2).
    Vbhas16,
}

/// Runs `vbhas convert`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let output = Output::from_arg(args.output.as_deref());
    let format = match (args.to, &output) {
        (Some(f), _) => f,
        (None, Output::Path(p)) => Format::from_path(p).ok_or_else(|| {
            usage(format!(
                "{}: cannot tell the output format from the extension; \
                 use .bvh, .glb, .gltf, .json or .csv, or give --to",
                p.display()
            ))
        })?,
        (None, Output::Stdout) => {
            return Err(usage(
                "writing to stdout needs --to bvh|glb|gltf|points3d|csv",
            ))
        }
    };
    if args.out_unit.is_some() && !matches!(format, Format::Bvh | Format::Csv) {
        return Err(usage(
            "--out-unit applies to bvh and csv output; glTF and points3d are always metres",
        ));
    }

    let name = args.input.source().name();
    let in_file = |e: MotionError| e.in_file(&name);
    let mut motion = args.input.read()?;
    if let Some(range) = args.frames {
        let (start, end) = range.resolve(motion.frames());
        motion = motion.slice(start, end).map_err(in_file)?;
    }
    if let Some(fps) = args.fps {
        motion = motion.resample(fps).map_err(in_file)?;
    }
    if let Some(TargetSkeleton::Vbhas16) = args.skeleton {
        let map = match &args.joint_map {
            Some(path) => Some(JointMap::read(&motion.skeleton, path)?),
            None => None,
        };
        motion = retarget_vbhas16(&motion, map.as_ref()).map_err(in_file)?;
    }
    msg::info(format_args!(
        "{}: {} frames at {} fps",
        name.display(),
        motion.frames(),
        motion.fps()
    ));
    let bytes = match format {
        Format::Bvh => match args.out_unit {
            Some(u) => bvh_bytes(&motion.with_unit(u)),
            None => bvh_bytes(&motion),
        },
        Format::Csv => Points3d::from_motion(&motion)
            .to_csv(args.out_unit.unwrap_or(Unit::M))
            .into_bytes(),
        Format::Points3d => Points3d::from_motion(&motion)
            .to_json()
            .map_err(in_file)?
            .into_bytes(),
        Format::Glb => gltf_bytes(&motion, GltfFormat::Glb).map_err(in_file)?,
        Format::Gltf => gltf_bytes(&motion, GltfFormat::Gltf).map_err(in_file)?,
    };
    output.write(&bytes)
}
