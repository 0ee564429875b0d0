//! `vbhas info`: what a motion file holds.

use super::MotionInput;
use crate::io::Output;
use crate::msg;
use serde::Serialize;
use std::fmt::Write;
use vbhas_motion::Motion;

/// Show a motion's skeleton, frames, rate, duration, height and unit.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas info walk.bvh\n  \
    vbhas -v info walk.bvh            # also list the joints\n  \
    vbhas info --json walk.bvh | jq .height_m\n  \
    vbhas convert walk.bvh --fps 30 --to bvh | vbhas info -")]
pub struct Args {
    #[command(flatten)]
    pub input: MotionInput,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The `--json` output; field names are part of the interface.
#[derive(Serialize)]
struct Info {
    joints: usize,
    end_sites: usize,
    channels: usize,
    frames: usize,
    fps: f64,
    frame_time: f64,
    duration_s: f64,
    height_m: f64,
    unit: String,
    unit_inferred: bool,
}

impl Info {
    fn of(m: &Motion) -> Info {
        let sk = &m.skeleton;
        let end_sites = sk.joints.iter().filter(|j| j.end_site).count();
        Info {
            joints: sk.joints.len() - end_sites,
            end_sites,
            channels: sk.channel_count(),
            frames: m.frames(),
            fps: m.fps(),
            frame_time: m.frame_time,
            duration_s: m.duration(),
            height_m: sk.rest_height() * sk.unit.metres(),
            unit: sk.unit.to_string(),
            unit_inferred: sk.unit_inferred,
        }
    }
}

/// Runs `vbhas info`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let motion = args.input.read()?;
    let info = Info::of(&motion);
    let mut text = if args.json {
        serde_json::to_string_pretty(&info)?
    } else {
        let mut s = String::new();
        let _ = writeln!(s, "file:      {}", args.input.source().name().display());
        let _ = writeln!(
            s,
            "joints:    {} (and {} end sites)",
            info.joints, info.end_sites
        );
        let _ = writeln!(s, "channels:  {} per frame", info.channels);
        let _ = writeln!(s, "frames:    {}", info.frames);
        let _ = writeln!(
            s,
            "fps:       {} (frame time {} s)",
            round(info.fps, 4),
            info.frame_time
        );
        let _ = writeln!(s, "duration:  {} s", round(info.duration_s, 3));
        let _ = writeln!(s, "height:    {} m (rest pose)", round(info.height_m, 3));
        let how = if info.unit_inferred {
            "inferred from the rest height; --unit overrides"
        } else {
            "given"
        };
        let _ = write!(s, "unit:      {} ({how})", info.unit);
        if msg::verbose() {
            s.push_str("\njoints:");
            for j in motion.skeleton.joints.iter().filter(|j| !j.end_site) {
                let _ = write!(s, "\n  {} ({} channels)", j.name, j.channels.len());
            }
        }
        s
    };
    text.push('\n');
    Output::Stdout.write(text.as_bytes())
}

/// `v` to `digits` decimals, for display only.
fn round(v: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (v * f).round() / f
}
