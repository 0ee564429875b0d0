//! `vbhas synth`: motions made from other motions with a known truth.
//! `vbhas synth concat` joins single-action clips with aligned cross-fades
//! and writes the joined motion and its `segtruth` (spec 06 §1.9, the
//! concatenation benchmark; `vbhas_motiondb::concat_crossfade`).

use super::{usage, FrameRange, Span};
use crate::io::{write_together, Input, MotionSource, Output};
use crate::msg;
use std::fmt;
use std::path::PathBuf;
use vbhas_motion::{bvh_bytes, Motion, Unit};
use vbhas_motiondb::{concat_crossfade, MotionDbError};

/// Make motions with a known truth.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas synth concat --clip walk=a.bvh --clip run=b.bvh -o seq.bvh --truth seq.segtruth.json \
    && vbhas segment seq.bvh | vbhas eval --truth seq.segtruth.json -")]
pub struct Args {
    #[command(subcommand)]
    pub command: Command,
}

/// What `vbhas synth` makes.
#[derive(clap::Subcommand)]
pub enum Command {
    Concat(ConcatArgs),
}

/// Join clips end to end with aligned cross-fades; write the motion and
/// the truth of its segmentation.
///
/// Each clip after the first is turned about the vertical axis and moved
/// along the ground so that it starts where and as the joined motion is
/// heading at the start of the cross-fade; over the fade, joint rotations
/// are slerped and the root translation lerped (spec 06 §1.9). The truth,
/// a segtruth document, has one transition per join: its cross-fade
/// interval, from one clip's label to the next one's. Clips share one
/// skeleton and frame rate (pieces of one subject's captures).
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas synth concat --clip walk=a.bvh:0:600 --clip run=b.bvh -o seq.bvh --truth seq.segtruth.json\n  \
    vbhas synth concat --asf 86.asf --clip 86_01.amc:140:500 --clip 86_09.amc:2200:2800 \
    --blend 60f -o seq.bvh --truth seq.segtruth.json\n  \
    vbhas segment seq.bvh -o seq.segments.json && vbhas eval --truth seq.segtruth.json seq.segments.json")]
pub struct ConcatArgs {
    /// A clip, in order: `[LABEL=]FILE[:START:END]`, frames `[START, END)`
    /// 0-based (`START:` or `:END` allowed), the whole file without them;
    /// BVH, or AMC with --asf. LABEL names its action in the truth (default
    /// the file's stem). Repeat for each clip.
    #[arg(long = "clip", value_name = "CLIP", required = true)]
    pub clips: Vec<ClipSpec>,
    /// The ASF skeleton of AMC clips.
    #[arg(long, value_name = "FILE.asf")]
    pub asf: Option<PathBuf>,
    /// The clips' length unit (m, cm, mm, in, cmu, or a scale like 0.05m),
    /// overriding inference from the rest height.
    #[arg(long, value_name = "UNIT")]
    pub unit: Option<Unit>,
    /// Length of each cross-fade: seconds (0.5, 0.5s) or frames (60f).
    #[arg(long, value_name = "TIME", default_value = "0.5s")]
    pub blend: Span,
    /// The joined motion, BVH (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "SEQ.bvh")]
    pub output: Option<PathBuf>,
    /// The segtruth document of the joined motion (written together with
    /// the motion: both or neither).
    #[arg(long, value_name = "TRUTH.json")]
    pub truth: Option<PathBuf>,
    /// Length unit of the written BVH (DESIGN §2: vbhas writes what it makes
    /// in centimetres).
    #[arg(long, value_name = "UNIT", default_value = "cm")]
    pub out_unit: Unit,
}

/// One `--clip`: `[LABEL=]FILE[:START:END]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipSpec {
    /// The action's name in the truth; the file's stem when absent.
    pub label: Option<String>,
    /// The motion file (`-`: BVH on stdin).
    pub path: PathBuf,
    /// The frames taken; the whole motion when absent.
    pub range: Option<FrameRange>,
}

impl ClipSpec {
    /// The label the truth gives this clip.
    fn label(&self) -> String {
        self.label.clone().unwrap_or_else(|| {
            self.path
                .file_stem()
                .map_or("stdin".into(), |s| s.to_string_lossy().into_owned())
        })
    }
}

impl std::str::FromStr for ClipSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        // A label is what comes before the first '=', unless that part
        // holds a path separator (then the '=' belongs to a file name).
        let (label, rest) = match s.split_once('=') {
            Some((l, r)) if !l.contains(['/', '\\']) => (Some(l), r),
            _ => (None, s),
        };
        if label.is_some_and(|l| l.trim().is_empty()) {
            return Err(format!("empty label before '=' in '{s}'"));
        }
        // FILE:START:END when the last two fields read as a frame range;
        // anything else is all file name (a drive letter, a colon in a
        // name).
        let mut parts = rest.rsplitn(3, ':');
        let (end, start, file) = (parts.next(), parts.next(), parts.next());
        let (path, range) = match (file, start, end) {
            (Some(f), Some(a), Some(b)) if !f.is_empty() => match format!("{a}:{b}").parse() {
                Ok(r) => (f, Some(r)),
                Err(_) => (rest, None),
            },
            _ => (rest, None),
        };
        if path.is_empty() {
            return Err(format!(
                "expected [LABEL=]FILE[:START:END], found '{s}' (no file)"
            ));
        }
        Ok(ClipSpec {
            label: label.map(str::to_string),
            path: PathBuf::from(path),
            range,
        })
    }
}

impl fmt::Display for ClipSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some(r) = self.range {
            let side = |v: Option<usize>| v.map_or(String::new(), |v| v.to_string());
            write!(f, ":{}:{}", side(r.start), side(r.end))?;
        }
        Ok(())
    }
}

/// Runs `vbhas synth`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Concat(a) => run_concat(a),
    }
}

fn run_concat(args: ConcatArgs) -> anyhow::Result<()> {
    let output = Output::from_arg(args.output.as_deref());
    let truth_out = args.truth.as_deref().map(|p| Output::from_arg(Some(p)));
    if matches!(
        (&output, &truth_out),
        (Output::Stdout, Some(Output::Stdout))
    ) {
        return Err(usage(
            "the motion and its truth cannot both go to stdout: give -o or a --truth path",
        ));
    }
    // A file given for several clips is read once.
    let mut read: Vec<(PathBuf, Motion)> = Vec::new();
    let mut clips = Vec::with_capacity(args.clips.len());
    for spec in &args.clips {
        let at = match read.iter().position(|(p, _)| *p == spec.path) {
            Some(i) => i,
            None => {
                let motion = MotionSource {
                    input: &Input::from_arg(&spec.path),
                    asf: args.asf.as_deref(),
                    unit: args.unit,
                }
                .read()?;
                read.push((spec.path.clone(), motion));
                read.len() - 1
            }
        };
        let motion = &read[at].1;
        clips.push(match spec.range {
            Some(r) => {
                let (a, b) = r.resolve(motion.frames());
                motion
                    .slice(a, b)
                    .map_err(|e| e.in_file(Input::from_arg(&spec.path).name()))?
            }
            None => motion.clone(),
        });
    }
    let blend_s = args.blend.seconds(clips[0].fps());
    let joined = concat_crossfade(&clips, blend_s).map_err(|e| match e {
        MotionDbError::Clip { index, inner } => anyhow::anyhow!(
            "clip {index} ({}): {inner} (clip 0: {})",
            args.clips[index],
            args.clips[0]
        ),
        e => e.into(),
    })?;
    let labels: Vec<String> = args.clips.iter().map(ClipSpec::label).collect();
    msg::info(format_args!(
        "{} clips joined: {} frames, {} transitions",
        clips.len(),
        joined.motion.frames(),
        joined.fades.len()
    ));
    let bvh = bvh_bytes(&joined.motion.with_unit(args.out_unit));
    let truth = match truth_out {
        Some(_) => Some(joined.truth(&labels).to_json()?),
        None => None,
    };
    let mut outputs = vec![(output, bvh.as_slice())];
    if let (Some(t), Some(json)) = (truth_out, &truth) {
        outputs.push((t, json.as_bytes()));
    }
    write_together(&outputs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clip(s: &str) -> Result<ClipSpec, String> {
        s.parse()
    }

    #[test]
    fn clip_specs_parse() {
        let c = clip("walk=clips/a.bvh:10:200").unwrap();
        assert_eq!(c.label.as_deref(), Some("walk"));
        assert_eq!(c.path, PathBuf::from("clips/a.bvh"));
        assert_eq!(c.range.unwrap().resolve(500), (10, 200));
        assert_eq!(c.to_string(), "clips/a.bvh:10:200");
        let c = clip("86_01.amc").unwrap();
        assert_eq!((c.label.as_deref(), c.range), (None, None));
        assert_eq!(c.label(), "86_01");
        assert_eq!(
            clip("a.bvh:100:").unwrap().range.unwrap().resolve(500),
            (100, 500)
        );
        // Not a range: all file name.
        assert_eq!(clip("C:a.bvh").unwrap().path, PathBuf::from("C:a.bvh"));
        assert_eq!(clip("x:y:z.bvh").unwrap().path, PathBuf::from("x:y:z.bvh"));
        // An '=' inside a folder name is not a label.
        let c = clip("runs/a=b/c.bvh").unwrap();
        assert_eq!((c.label, c.path), (None, PathBuf::from("runs/a=b/c.bvh")));
        for bad in ["", "=a.bvh", "walk="] {
            assert!(clip(bad).is_err(), "{bad}");
        }
    }
}
