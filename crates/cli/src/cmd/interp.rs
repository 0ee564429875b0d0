//! `vbhas interp`: a motion rebuilt from its key-frames (book §6.2.3.5,
//! spec 06 §2.7).

use super::MotionInput;
use crate::io::Output;
use crate::msg;
use std::path::PathBuf;
use vbhas_motion::bvh_bytes;
use vbhas_motiondb::{reconstruct, reconstruction_error, Interp, Keyframes};

/// Rebuild a motion from its key-frames: rotations interpolated per joint,
/// root translation likewise, written as BVH on the same skeleton.
///
/// The keyframes document must belong to this motion (same frame count).
/// With -v, prints the reconstruction error (mean joint position error in
/// mm, mean joint angle error in degrees) on stderr.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas keyframe walk.bvh -o kf.json && vbhas interp walk.bvh kf.json -o rebuilt.bvh\n  \
    vbhas interp 86_01.amc --asf 86.asf kf.json --interp linear -o rebuilt.bvh")]
pub struct Args {
    #[command(flatten)]
    pub input: MotionInput,
    /// The keyframes document (from `vbhas keyframe`).
    #[arg(value_name = "KEYFRAMES.json")]
    pub keyframes: PathBuf,
    /// Output BVH (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// pchip: monotone cubic on continuous exponential maps (the book's);
    /// linear: slerp.
    #[arg(long, value_enum, default_value = "pchip")]
    pub interp: InterpArg,
}

/// `--interp`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum InterpArg {
    /// Monotone cubic (Fritsch–Carlson) on continuous exponential maps.
    Pchip,
    /// Slerp of rotations, linear translations.
    Linear,
}

/// Runs `vbhas interp`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let output = Output::from_arg(args.output.as_deref());
    let name = args.input.source().name();
    let motion = args.input.read()?;
    let kpath = args.keyframes.display().to_string();
    let text = crate::io::read_file(&args.keyframes)?;
    let kf = Keyframes::from_json(&text).map_err(|e| anyhow::anyhow!("{kpath}: {e}"))?;
    kf.check_motion(motion.frames())
        .map_err(|e| anyhow::anyhow!("{kpath} does not fit {}: {e}", name.display()))?;
    let interp = match args.interp {
        InterpArg::Pchip => Interp::Pchip,
        InterpArg::Linear => Interp::Linear,
    };
    let rebuilt = reconstruct(&motion, &kf.keyframes, interp)
        .map_err(|e| anyhow::anyhow!("{}: {e}", name.display()))?;
    let err = reconstruction_error(&motion, &rebuilt)?;
    msg::info(format_args!(
        "{}: rebuilt from {} key-frames: mean joint position error {:.2} mm (max {:.1} mm), \
         mean joint angle error {:.3}°",
        name.display(),
        kf.keyframes.len(),
        err.position_mm,
        err.position_max_mm,
        err.angle_deg
    ));
    output.write(&bvh_bytes(&rebuilt))
}
