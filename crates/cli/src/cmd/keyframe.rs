//! `vbhas keyframe`: key-frames of a motion, by refinement of uniform
//! samples on the whole pose (ours, default) or by the book's layered curve
//! simplification (book §6.2, spec 06 §2).

use super::{usage, MotionInput};
use crate::io::Output;
use crate::msg;
use std::path::PathBuf;
use vbhas_motion::JointMap;
use vbhas_motiondb::{
    extract_keyframes, AdaptiveParams, KeyframeMethod, KeyframeParams, LcsMode, Target,
};

/// Extract key-frames.
///
/// --method refine (default, ours) starts from uniform sampling and moves
/// each key-frame to where the reconstruction (PCHIP, as `vbhas interp`
/// does it) of the whole pose is estimated best: it gives exactly the count
/// asked for and rebuilds with less error than uniform sampling.
/// --method lcs is the book's layered curve simplification of the eight
/// bone angles (§6.2), --mode strict or book.
///
/// The target is a key-frame count (--count), a compression ratio frames /
/// key-frames (--ratio, default 10, the book's best trade-off) or, for lcs, a
/// fixed δ (--delta). For lcs a count or ratio adapts δ as the book's Fig.
/// 6.20 does; when no δ gives the count exactly, the closest count is kept
/// and the document says `converged: false`. A count above the frame count
/// is an error.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas keyframe walk.bvh -o walk.keyframes.json\n  \
    vbhas keyframe 86_01.amc --asf 86.asf --count 400 -o kf.json\n  \
    vbhas keyframe 86_01.amc --asf 86.asf --method lcs --mode book --count 400 -o kf.json\n  \
    vbhas keyframe walk.bvh --method lcs --delta 0.2 | jq .keyframes\n  \
    vbhas keyframe walk.bvh -o kf.json && vbhas interp walk.bvh kf.json -o rebuilt.bvh")]
pub struct Args {
    #[command(flatten)]
    pub input: MotionInput,
    /// Output keyframes document (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
    /// Number of key-frames wanted (2 ≤ N ≤ frames).
    #[arg(long, value_name = "N", conflicts_with_all = ["ratio", "delta"])]
    pub count: Option<usize>,
    /// Compression ratio wanted, frames / key-frames (≥ 1).
    #[arg(long, value_name = "R", conflicts_with = "delta")]
    pub ratio: Option<f64>,
    /// A fixed extraction parameter δ (≥ 0), no adaptation (lcs only).
    #[arg(long, value_name = "D")]
    pub delta: Option<f64>,
    /// How to choose key-frames: refine (ours, default) or lcs (the
    /// book's).
    #[arg(long, value_enum, default_value = "refine")]
    pub method: MethodArg,
    /// LCS reading: strict checks every frame of every interval; book runs
    /// the book's pseudocode literally (lcs only).
    #[arg(long, value_enum, default_value = "strict")]
    pub mode: Mode,
    /// A joint_map document naming the source joint of each vbhas16 joint,
    /// for skeletons no known naming fits.
    #[arg(long, value_name = "MAP.json")]
    pub joint_map: Option<PathBuf>,
    /// Initial δ of the adaptive search.
    #[arg(long, value_name = "D", default_value_t = 0.5)]
    pub delta_init: f64,
    /// Initial increase rate of δ, in (0, 1).
    #[arg(long, value_name = "X", default_value_t = 0.5)]
    pub inc_init: f64,
    /// Initial decrease rate of δ, in (0, 1).
    #[arg(long, value_name = "X", default_value_t = 0.5)]
    pub dec_init: f64,
    /// Reversals of the search before it settles for the closest count.
    #[arg(long, value_name = "N", default_value_t = 100)]
    pub max_osc: usize,
}

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// Uniform samples moved to lower the estimated reconstruction error of
    /// the whole pose (ours).
    Refine,
    /// The book's layered curve simplification of the eight bone angles.
    Lcs,
}

/// `--mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Every frame of every key-frame interval within δ (default).
    Strict,
    /// The book's pseudocode.
    Book,
}

/// Runs `vbhas keyframe`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let output = Output::from_arg(args.output.as_deref());
    let rate_ok = |x: f64| x > 0.0 && x < 1.0;
    if !(rate_ok(args.inc_init) && rate_ok(args.dec_init)) {
        return Err(usage("--inc-init and --dec-init must lie in (0, 1)"));
    }
    if !(args.delta_init.is_finite() && args.delta_init > 0.0) {
        return Err(usage("--delta-init must be positive"));
    }
    let target = match (args.count, args.ratio, args.delta) {
        (Some(n), _, _) => Target::Count(n),
        (_, Some(r), _) => Target::Ratio(r),
        (_, _, Some(d)) => Target::Delta(d),
        _ => Target::Ratio(10.0),
    };
    let method = match args.method {
        MethodArg::Refine => KeyframeMethod::Refine,
        MethodArg::Lcs => KeyframeMethod::Lcs,
    };
    if method == KeyframeMethod::Refine && args.delta.is_some() {
        return Err(usage(
            "--delta is the LCS parameter; use it with --method lcs, or give refine --count or --ratio",
        ));
    }
    let params = KeyframeParams {
        method,
        mode: match args.mode {
            Mode::Strict => LcsMode::Strict,
            Mode::Book => LcsMode::Book,
        },
        adaptive: AdaptiveParams {
            delta_init: args.delta_init,
            inc_init: args.inc_init,
            dec_init: args.dec_init,
            max_osc: args.max_osc,
            ..AdaptiveParams::default()
        },
        ..KeyframeParams::default()
    };
    let name = args.input.source().name();
    let motion = args.input.read()?;
    let map = match &args.joint_map {
        Some(path) => Some(JointMap::read(&motion.skeleton, path)?),
        None => None,
    };
    let kf = extract_keyframes(&motion, map.as_ref(), target, &params)
        .map_err(|e| anyhow::anyhow!("{}: {e}", name.display()))?;
    if let Some(a) = kf.adaptive.as_ref().filter(|a| !a.converged) {
        msg::warn(format_args!(
            "{}: no δ gives {} key-frames; kept the closest, {}",
            name.display(),
            a.desired,
            a.count
        ));
    }
    let how = match kf.delta {
        Some(d) => format!("lcs, δ {d:.4}"),
        None => kf.method.clone(),
    };
    msg::info(format_args!(
        "{}: {} key-frames of {} frames (ratio {:.2}, {how})",
        name.display(),
        kf.keyframes.len(),
        kf.source.frames,
        kf.compression_ratio,
    ));
    output.write(kf.to_json()?.as_bytes())
}
