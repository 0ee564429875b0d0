//! `vbhas index`: the motion library (book §6.3, DESIGN §5), and `vbhas
//! query`: content-based retrieval from it.

use super::{usage, FrameRange};
use crate::io::{has_extension, read_file, read_file_or_stdin, Input, MotionSource, Output};
use crate::msg;
use anyhow::Context;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use vbhas_motion::{JointMap, Motion, Unit};
use vbhas_motiondb::{
    content_hash, ClipFeatures, Library, Matcher, NewClip, QueryOptions, Segmentation,
};

/// Manage a motion library: one SQLite file of clips, labels, key-frames
/// and the index tree.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas index add lib.db clips/*.bvh --label-pattern '{style}_{content}_{}'\n  \
    vbhas segment long.bvh -o seg.json && vbhas index add lib.db long.bvh --segments seg.json\n  \
    vbhas index ls lib.db\n  \
    vbhas index merge shard1.db shard2.db -o all.db && vbhas query all.db probe.bvh -k 10")]
pub struct Args {
    #[command(subcommand)]
    pub command: IndexCommand,
}

/// `vbhas index` subcommands.
#[derive(clap::Subcommand)]
pub enum IndexCommand {
    Add(AddArgs),
    Ls(LsArgs),
    Rm(RmArgs),
    Label(LabelArgs),
    Merge(MergeArgs),
    Rebuild(RebuildArgs),
}

/// Add BVH or AMC clips (or the segments of one capture) to a library,
/// creating it if missing. A clip already there (same content) is skipped;
/// if any clip fails, nothing is added.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas index add lib.db walk.bvh run.bvh --labels labels.csv\n  \
    vbhas index add lib.db 86_01.amc 86_02.amc --asf 86.asf\n  \
    vbhas segment long.bvh | vbhas index add lib.db long.bvh --segments -")]
pub struct AddArgs {
    /// The library file.
    #[arg(value_name = "LIB.db")]
    pub library: PathBuf,
    /// Clips: BVH files, or AMC files with --asf.
    #[arg(value_name = "FILES", required = true)]
    pub files: Vec<PathBuf>,
    /// The ASF skeleton of AMC clips.
    #[arg(long, value_name = "FILE.asf")]
    pub asf: Option<PathBuf>,
    /// The clips' length unit (m, cm, mm, in, cmu, or a scale), overriding
    /// inference from the rest height.
    #[arg(long, value_name = "UNIT")]
    pub unit: Option<Unit>,
    /// Labels from a CSV file: `file,label[,label…]` per line (the file as
    /// given or its file name; a first line `file,…` is a header).
    #[arg(long, value_name = "CSV", conflicts_with = "label_pattern")]
    pub labels: Option<PathBuf>,
    /// Labels from file names: `{name}` takes the text up to the next
    /// literal part as the label `name=text`; `{}` skips text. E.g.
    /// `{style}_{content}_{}` labels `angry_13_000.bvh` with `style=angry`
    /// and `content=13`.
    #[arg(long, value_name = "PATTERN")]
    pub label_pattern: Option<String>,
    /// A segments document of the one FILE: add each segment as a clip.
    #[arg(long, value_name = "SEGMENTS.json")]
    pub segments: Option<PathBuf>,
    /// A joint_map document for skeletons no known naming fits.
    #[arg(long, value_name = "MAP.json")]
    pub joint_map: Option<PathBuf>,
}

/// List a library's clips.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  vbhas index ls lib.db\n  vbhas index ls lib.db --json | jq length"
)]
pub struct LsArgs {
    /// The library file.
    #[arg(value_name = "LIB.db")]
    pub library: PathBuf,
    /// JSON lines, one clip per line, instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Remove clips by id (see `vbhas index ls`).
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  vbhas index rm lib.db 3 7")]
pub struct RmArgs {
    /// The library file.
    #[arg(value_name = "LIB.db")]
    pub library: PathBuf,
    /// Clip ids.
    #[arg(value_name = "ID", required = true)]
    pub ids: Vec<i64>,
}

/// Add or remove labels of a clip.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  vbhas index label lib.db 3 walk style=old --remove run")]
pub struct LabelArgs {
    /// The library file.
    #[arg(value_name = "LIB.db")]
    pub library: PathBuf,
    /// Clip id.
    #[arg(value_name = "ID")]
    pub id: i64,
    /// Labels to add.
    #[arg(value_name = "LABEL")]
    pub add: Vec<String>,
    /// Labels to remove.
    #[arg(long, value_name = "LABEL")]
    pub remove: Vec<String>,
}

/// Merge libraries (shards built on different machines) into a new one.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  vbhas index merge a.db b.db -o all.db")]
pub struct MergeArgs {
    /// The libraries to merge.
    #[arg(value_name = "LIB.db", required = true, num_args = 2..)]
    pub inputs: Vec<PathBuf>,
    /// The new library (must not exist).
    #[arg(short, long, value_name = "OUT.db")]
    pub output: PathBuf,
}

/// Rebuild the index tree by NN-rule clustering of every clip (add does it
/// when the library has doubled since the last build).
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  vbhas index rebuild lib.db")]
pub struct RebuildArgs {
    /// The library file.
    #[arg(value_name = "LIB.db")]
    pub library: PathBuf,
}

/// Runs `vbhas index`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        IndexCommand::Add(a) => add(a),
        IndexCommand::Ls(a) => ls(a),
        IndexCommand::Rm(a) => {
            let mut lib = Library::open(&a.library, false)?;
            let n = lib.remove(&a.ids)?;
            msg::info(format_args!("removed {n} clips"));
            Ok(())
        }
        IndexCommand::Label(a) => {
            let mut lib = Library::open(&a.library, false)?;
            Ok(lib.label(a.id, &a.add, &a.remove)?)
        }
        IndexCommand::Merge(a) => {
            let inputs: Vec<&Path> = a.inputs.iter().map(PathBuf::as_path).collect();
            let r = Library::merge(&inputs, &a.output)?;
            msg::info(format_args!(
                "{}: {} clips ({} duplicates skipped)",
                a.output.display(),
                r.added.len(),
                r.skipped.len()
            ));
            Ok(())
        }
        IndexCommand::Rebuild(a) => Ok(Library::open(&a.library, false)?.rebuild_tree()?),
    }
}

/// Labels of a file, from a CSV table or a file-name pattern.
enum Labeller {
    None,
    Table(HashMap<String, Vec<String>>),
    Pattern(Vec<PatternPart>),
}

enum PatternPart {
    Literal(String),
    Field(Option<String>),
}

fn parse_pattern(p: &str) -> anyhow::Result<Vec<PatternPart>> {
    let mut parts = Vec::new();
    let mut rest = p;
    while !rest.is_empty() {
        match rest.find('{') {
            Some(0) => {
                let close = rest
                    .find('}')
                    .ok_or_else(|| usage(format!("--label-pattern '{p}': a '{{' is not closed")))?;
                let name = &rest[1..close];
                if matches!(parts.last(), Some(PatternPart::Field(_))) {
                    return Err(usage(format!(
                        "--label-pattern '{p}': two fields need a literal between them"
                    )));
                }
                parts.push(PatternPart::Field(
                    (!name.is_empty()).then(|| name.to_string()),
                ));
                rest = &rest[close + 1..];
            }
            Some(i) => {
                parts.push(PatternPart::Literal(rest[..i].to_string()));
                rest = &rest[i..];
            }
            None => {
                parts.push(PatternPart::Literal(rest.to_string()));
                rest = "";
            }
        }
    }
    Ok(parts)
}

/// Labels `name=value` of a file stem under a pattern; `None` when it does
/// not match.
fn match_pattern(parts: &[PatternPart], stem: &str) -> Option<Vec<String>> {
    let mut labels = Vec::new();
    let mut rest = stem;
    for (i, part) in parts.iter().enumerate() {
        match part {
            PatternPart::Literal(l) => rest = rest.strip_prefix(l.as_str())?,
            PatternPart::Field(name) => {
                let end = match parts.get(i + 1) {
                    Some(PatternPart::Literal(l)) => rest.find(l.as_str())?,
                    _ => rest.len(),
                };
                if let Some(n) = name {
                    labels.push(format!("{n}={}", &rest[..end]));
                }
                rest = &rest[end..];
            }
        }
    }
    rest.is_empty().then_some(labels)
}

impl Labeller {
    fn new(args: &AddArgs) -> anyhow::Result<Labeller> {
        if let Some(p) = &args.label_pattern {
            return Ok(Labeller::Pattern(parse_pattern(p)?));
        }
        let Some(csv) = &args.labels else {
            return Ok(Labeller::None);
        };
        let text = String::from_utf8(read_file(csv)?)
            .with_context(|| format!("{}: not UTF-8 text", csv.display()))?;
        let mut table: HashMap<String, Vec<String>> = HashMap::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || (n == 0 && line.starts_with("file,")) {
                continue;
            }
            let mut fields = line.split(',').map(str::trim);
            let file = fields.next().unwrap_or_default();
            let labels: Vec<String> = fields.filter(|l| !l.is_empty()).map(String::from).collect();
            if file.is_empty() || labels.is_empty() {
                anyhow::bail!(
                    "{}:{}: expected `file,label[,label…]`, found '{line}'",
                    csv.display(),
                    n + 1
                );
            }
            table.entry(file.to_string()).or_default().extend(labels);
        }
        Ok(Labeller::Table(table))
    }

    fn labels(&self, path: &Path) -> Vec<String> {
        let name = path
            .file_name()
            .and_then(|s| s.to_str())
            .unwrap_or_default();
        match self {
            Labeller::None => Vec::new(),
            Labeller::Table(t) => t
                .get(path.to_str().unwrap_or_default())
                .or_else(|| t.get(name))
                .cloned()
                .unwrap_or_default(),
            Labeller::Pattern(p) => {
                let stem = path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or_default();
                match_pattern(p, stem).unwrap_or_else(|| {
                    msg::warn(format_args!(
                        "{}: the label pattern does not match",
                        path.display()
                    ));
                    Vec::new()
                })
            }
        }
    }
}

/// A clip's features, with its file named in any error.
fn features(motion: &Motion, map: Option<&JointMap>, name: &Path) -> anyhow::Result<ClipFeatures> {
    ClipFeatures::from_motion(motion, map).with_context(|| name.display().to_string())
}

fn read_motion(path: &Path, asf: Option<&Path>, unit: Option<Unit>) -> anyhow::Result<Motion> {
    let input = Input::from_arg(path);
    let asf = asf.filter(|_| has_extension(path, "amc"));
    MotionSource {
        input: &input,
        asf,
        unit,
    }
    .read()
}

fn add(args: AddArgs) -> anyhow::Result<()> {
    if args.segments.is_some() && args.files.len() != 1 {
        return Err(usage("--segments needs exactly one motion file"));
    }
    if args.files.iter().any(|f| f.as_os_str() == "-") {
        return Err(usage("index add reads clips from files, not stdin"));
    }
    let labeller = Labeller::new(&args)?;
    let asf_bytes = match &args.asf {
        Some(p) => Some(read_file(p)?),
        None => None,
    };
    let segments = match &args.segments {
        Some(p) => {
            let text = read_file_or_stdin(p, "segments document")?;
            Some(Segmentation::from_json(&text).with_context(|| p.display().to_string())?)
        }
        None => None,
    };
    let mut clips = Vec::new();
    for file in &args.files {
        let bytes = read_file(file)?;
        let motion = read_motion(file, args.asf.as_deref(), args.unit)?;
        let map = match &args.joint_map {
            Some(p) => Some(JointMap::read(&motion.skeleton, p)?),
            None => None,
        };
        let preset = JointMap::given_or_detected(&motion.skeleton, map.as_ref())
            .map_err(|e| e.in_file(file))?
            .preset
            .clone();
        let skeleton = format!("{} joints, {preset} naming", motion.skeleton.joints.len());
        let labels = labeller.labels(file);
        let ranges: Vec<(usize, usize)> = match &segments {
            Some(s) => {
                if s.frames != motion.frames() {
                    anyhow::bail!(
                        "{}: segments of {} frames do not fit {} ({} frames)",
                        args.segments.as_deref().unwrap_or(Path::new("-")).display(),
                        s.frames,
                        file.display(),
                        motion.frames()
                    );
                }
                s.segments.iter().map(|r| (r.start, r.end)).collect()
            }
            None => vec![(0, motion.frames())],
        };
        let whole = ranges.len() == 1 && ranges[0] == (0, motion.frames());
        for (start, end) in ranges {
            let clip = if whole {
                motion.clone()
            } else {
                motion.slice(start, end).map_err(|e| e.in_file(file))?
            };
            let name = if whole {
                file.clone()
            } else {
                PathBuf::from(format!("{}[{start}:{end}]", file.display()))
            };
            let f = features(&clip, map.as_ref(), &name)?;
            let range = format!("{start}:{end}");
            let mut parts: Vec<&[u8]> = vec![&bytes];
            if let Some(a) = asf_bytes.as_deref().filter(|_| has_extension(file, "amc")) {
                parts.push(a);
            }
            if !whole {
                parts.push(range.as_bytes());
            }
            clips.push(NewClip {
                hash: content_hash(&parts),
                path: file.display().to_string(),
                start,
                end,
                fps: motion.fps(),
                skeleton: skeleton.clone(),
                labels: labels.clone(),
                keys: f.keys(),
            });
        }
    }
    let t = Instant::now();
    let mut lib = Library::open(&args.library, true)?;
    let r = lib.add(&clips)?;
    for s in &r.skipped {
        msg::info(format_args!("{s}: already in the library, skipped"));
    }
    msg::info(format_args!(
        "{}: added {} clips, skipped {}, tree {} ({:.1} ms)",
        args.library.display(),
        r.added.len(),
        r.skipped.len(),
        match (r.added.is_empty(), r.rebuilt) {
            (true, _) => "unchanged",
            (false, true) => "rebuilt",
            (false, false) => "placed",
        },
        t.elapsed().as_secs_f64() * 1e3
    ));
    Ok(())
}

fn ls(args: LsArgs) -> anyhow::Result<()> {
    let lib = Library::open(&args.library, false)?;
    let mut out = String::new();
    let clips = lib.clips()?;
    if args.json {
        for c in &clips {
            let v = serde_json::json!({
                "id": c.id, "path": c.path, "start": c.start, "end": c.end, "fps": c.fps,
                "seconds": (c.end - c.start) as f64 / c.fps, "skeleton": c.skeleton,
                "labels": c.labels, "hash": c.hash, "leaf": c.leaf,
            });
            out.push_str(&v.to_string());
            out.push('\n');
        }
    } else {
        out.push_str("id\tframes\tfps\tseconds\tleaf\tlabels\tpath\n");
        for c in &clips {
            out.push_str(&format!(
                "{}\t{}:{}\t{:.3}\t{:.2}\t{}\t{}\t{}\n",
                c.id,
                c.start,
                c.end,
                c.fps,
                (c.end - c.start) as f64 / c.fps,
                c.leaf.map_or("-".to_string(), |l| l.to_string()),
                if c.labels.is_empty() {
                    "-".to_string()
                } else {
                    c.labels.join(",")
                },
                c.path
            ));
        }
    }
    Output::Stdout.write(out.as_bytes())
}

/// Retrieve the library clips most like an example motion (book §6.3.2):
/// down the index tree by votes of level features, then the leaf ranked by
/// the elastic match of full-body key-frames.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  \
    vbhas query lib.db probe.bvh -k 10\n  \
    vbhas query lib.db 86_01.amc --asf 86.asf --frames 0:550 --json -o hits.json\n  \
    vbhas query lib.db probe.bvh --flat --match nc")]
pub struct QueryArgs {
    /// The library file.
    #[arg(value_name = "LIB.db")]
    pub library: PathBuf,
    /// The example: BVH, or AMC with --asf.
    #[arg(value_name = "EXAMPLE")]
    pub example: PathBuf,
    /// The ASF skeleton of an AMC example.
    #[arg(long, value_name = "FILE.asf")]
    pub asf: Option<PathBuf>,
    /// The example's length unit, overriding inference.
    #[arg(long, value_name = "UNIT")]
    pub unit: Option<Unit>,
    /// Results wanted.
    #[arg(short, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub k: u64,
    /// Use only frames A:B of the example (0-based, half-open).
    #[arg(long, value_name = "A:B")]
    pub frames: Option<FrameRange>,
    /// Rank every clip (brute force) instead of descending the tree.
    #[arg(long)]
    pub flat: bool,
    /// Distance the results are ranked by: the book's elastic match, or the
    /// nearest-centre or nearest-neighbour baselines.
    #[arg(long = "match", value_enum, default_value = "em")]
    pub matcher: MatchArg,
    /// A joint_map document for the example's skeleton.
    #[arg(long, value_name = "MAP.json")]
    pub joint_map: Option<PathBuf>,
    /// Write a `results` JSON document instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Output file (written atomically); stdout when absent or `-`.
    #[arg(short, long, value_name = "PATH")]
    pub output: Option<PathBuf>,
}

/// `--match` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MatchArg {
    /// Elastic match, eq. (6-11).
    Em,
    /// Nearest centre.
    Nc,
    /// Nearest neighbour.
    Nn,
}

/// Runs `vbhas query`.
pub fn run_query(args: QueryArgs) -> anyhow::Result<()> {
    let output = Output::from_arg(args.output.as_deref());
    let t = Instant::now();
    let lib = Library::open(&args.library, false)?;
    let motion = read_motion(&args.example, args.asf.as_deref(), args.unit)?;
    let (start, end) = args
        .frames
        .map_or((0, motion.frames()), |r| r.resolve(motion.frames()));
    let clip = if (start, end) == (0, motion.frames()) {
        motion
    } else {
        motion
            .slice(start, end)
            .map_err(|e| e.in_file(&args.example))?
    };
    let map = match &args.joint_map {
        Some(p) => Some(JointMap::read(&clip.skeleton, p)?),
        None => None,
    };
    let keys = features(&clip, map.as_ref(), &args.example)?.keys();
    let matcher = match args.matcher {
        MatchArg::Em => Matcher::Elastic,
        MatchArg::Nc => Matcher::NearestCentre,
        MatchArg::Nn => Matcher::NearestNeighbour,
    };
    let opts = QueryOptions {
        k: args.k as usize,
        flat: args.flat,
        matcher,
    };
    let r = lib.query(&keys, &opts)?;
    // A clip removed by another process since the ranking is left out.
    let mut hits = Vec::with_capacity(r.hits.len());
    for h in &r.hits {
        if let Some(c) = lib.clip(h.clip)? {
            hits.push((h, c));
        }
    }
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let text = if args.json {
        let ranked: Vec<serde_json::Value> = hits
            .iter()
            .enumerate()
            .map(|(i, (h, c))| {
                serde_json::json!({
                    "rank": i + 1, "clip": h.clip, "path": c.path, "start": c.start,
                    "end": c.end, "labels": c.labels, "distance": h.distance,
                })
            })
            .collect();
        let body = serde_json::json!({
            "query": {"path": args.example.display().to_string(), "start": start, "end": end},
            "library": args.library.display().to_string(),
            "flat": args.flat, "match": matcher.name(), "k": args.k,
            "route": r.route, "evaluated": r.evaluated, "ranked": ranked, "timing_ms": ms,
        });
        vbhas_motion::write_document(&body, "results", 1)?
    } else {
        let mut s = String::from("rank\tid\tdistance\tlabels\tclip\n");
        for (i, (h, c)) in hits.iter().enumerate() {
            s.push_str(&format!(
                "{}\t{}\t{:.4}\t{}\t{}[{}:{}]\n",
                i + 1,
                h.clip,
                h.distance,
                if c.labels.is_empty() {
                    "-".to_string()
                } else {
                    c.labels.join(",")
                },
                c.path,
                c.start,
                c.end
            ));
        }
        s
    };
    msg::info(format_args!(
        "{}: {} distances, route {:?}, {ms:.1} ms",
        args.library.display(),
        r.evaluated,
        r.route
    ));
    output.write(text.as_bytes())
}
