//! `vbhas fk`: world positions of every joint and end site, per frame.

use super::MotionInput;
use crate::io::Output;
use std::path::PathBuf;
use vbhas_motion::{Points3d, Unit};

/// World positions of every joint and end site per frame (forward kinematics).
///
/// Writes CSV (`time,Hips.x,Hips.y,Hips.z,…`, metres unless --out-unit) or,
/// with --json, a points3d document.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas fk walk.bvh -o walk_pos.csv\n  \
    vbhas fk walk.bvh --out-unit cm | head -3\n  \
    vbhas fk --json walk.bvh -o walk.points3d.json\n  \
    vbhas convert walk.bvh --fps 30 --to bvh | vbhas fk - > walk30_pos.csv")]
pub struct Args {
    #[command(flatten)]
    pub input: MotionInput,
    /// Output file (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Length unit of the CSV positions.
    #[arg(long, value_name = "UNIT", default_value = "m")]
    pub out_unit: Unit,
    /// Write a points3d JSON document (metres) instead of CSV.
    #[arg(long, conflicts_with = "out_unit")]
    pub json: bool,
}

/// Runs `vbhas fk`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let output = Output::from_arg(args.output.as_deref());
    let motion = args.input.read()?;
    let points = Points3d::from_motion(&motion);
    let bytes = if args.json {
        points.to_json()?.into_bytes()
    } else {
        points.to_csv(args.out_unit).into_bytes()
    };
    output.write(&bytes)
}
