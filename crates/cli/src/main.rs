//! The `vbhas` binary: parses the command line, runs one subcommand, and
//! turns its result into an exit status (DESIGN §3).
//!
//! Everything that computes lives in the library crates; this crate holds
//! flag definitions, input and output plumbing ([`io`]) and messages
//! ([`msg`]). Exit codes: 0 success, 1 the work failed (bad data, no
//! solution), 2 bad usage (clap's own errors, and [`cmd::UsageError`]).

mod cmd;
mod io;
mod msg;

use clap::{Parser, Subcommand};
use std::io::Write;
use std::process::ExitCode;

/// Video-based human animation: motion files in, motion files out.
#[derive(Parser)]
#[command(name = "vbhas", version, about, propagate_version = true)]
#[command(after_help = "Examples:\n  \
    vbhas info walk.bvh\n  \
    vbhas convert walk.bvh --fps 30 --frames 0:120 -o short.bvh\n  \
    vbhas fk walk.bvh --out-unit cm | head -3\n  \
    vbhas calib plane --model Model.txt --views data*.txt --unit in -o camera.json\n  \
    vbhas eval --truth truth.track2d.json tracked.track2d.json --json\n  \
    vbhas calib detect left*.jpg --board 9x6 --square 30 --unit mm -o views.json\n  \
    vbhas keyframe walk.bvh --ratio 10 -o kf.json && vbhas interp walk.bvh kf.json -o out.bvh\n  \
    vbhas synth concat --clip walk=a.bvh --clip run=b.bvh -o seq.bvh --truth seq.segtruth.json\n  \
    vbhas segment seq.bvh -o seq.segments.json && vbhas eval --truth seq.segtruth.json seq.segments.json\n  \
    vbhas index add lib.db clips/*.bvh && vbhas query lib.db probe.bvh -k 10\n  \
    vbhas camera --eye 0,1.2,4 --look-at 0,1,0 -o cam.json && vbhas render walk.bvh --camera cam.json --out frames/\n  \
    vbhas track frames/ --labels frames/truth.track2d.json -o walk.track2d.json\n  \
    vbhas recon frames/truth.track2d.json --camera frames/camera.json --skeleton walk.bvh -o walk.bvh\n  \
    vbhas capture frames/ --labels frames/truth.track2d.json --camera frames/camera.json --skeleton walk.bvh -o walk.bvh")]
struct Cli {
    /// Print nothing on stderr but errors.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Explain what is being done (on stderr).
    #[arg(short, long, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Info(cmd::info::Args),
    Convert(cmd::convert::Args),
    Fk(cmd::fk::Args),
    Calib(cmd::calib::Args),
    Eval(cmd::eval::Args),
    Keyframe(cmd::keyframe::Args),
    Interp(cmd::interp::Args),
    Segment(cmd::segment::Args),
    Cut(cmd::segment::CutArgs),
    Synth(cmd::synth::Args),
    Index(cmd::index::Args),
    Query(cmd::index::QueryArgs),
    Camera(cmd::camera::Args),
    Render(cmd::render::Args),
    Overlay(cmd::overlay::Args),
    Track(cmd::track::Args),
    Recon(cmd::recon::Args),
    Capture(cmd::capture::Args),
}

fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Info(args) => cmd::info::run(args),
        Command::Convert(args) => cmd::convert::run(args),
        Command::Fk(args) => cmd::fk::run(args),
        Command::Calib(args) => cmd::calib::run(args),
        Command::Eval(args) => cmd::eval::run(args),
        Command::Keyframe(args) => cmd::keyframe::run(args),
        Command::Interp(args) => cmd::interp::run(args),
        Command::Segment(args) => cmd::segment::run(args),
        Command::Cut(args) => cmd::segment::run_cut(args),
        Command::Synth(args) => cmd::synth::run(args),
        Command::Index(args) => cmd::index::run(args),
        Command::Query(args) => cmd::index::run_query(args),
        Command::Camera(args) => cmd::camera::run(args),
        Command::Render(args) => cmd::render::run(args),
        Command::Track(args) => cmd::track::run(args),
        Command::Overlay(args) => cmd::overlay::run(args),
        Command::Recon(args) => cmd::recon::run(args),
        Command::Capture(args) => cmd::capture::run(args),
    }
}

fn main() -> ExitCode {
    // Usage errors and --help exit here, with clap's codes (2 and 0).
    let cli = Cli::parse();
    msg::set_level(cli.quiet, cli.verbose);
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that stopped early (`vbhas fk x.bvh | head`) is not a
        // failure; say nothing, as ripgrep does.
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            // Not eprintln!: it panics when stderr is closed.
            let _ = writeln!(std::io::stderr(), "vbhas: {}", error_text(&e));
            if e.is::<cmd::UsageError>() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// The error and its causes, `a: b: c` (anyhow's `{:#}`), with control
/// characters escaped: messages quote bytes from the input, and escape
/// sequences in a garbage file must not reach the terminal raw.
fn error_text(e: &anyhow::Error) -> String {
    format!("{e:#}")
        .chars()
        .flat_map(|ch| {
            let escaped = ch.is_control().then(|| ch.escape_default());
            let plain = (!ch.is_control()).then_some(ch);
            escaped.into_iter().flatten().chain(plain)
        })
        .collect()
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
