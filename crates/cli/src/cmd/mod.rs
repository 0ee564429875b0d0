//! One module per subcommand, each an `Args` (the flags, as clap parses
//! them) and a `run(args)` that reads the input, calls the library and writes
//! the output. Flag types several subcommands share live here.

pub mod calib;
pub mod camera;
pub mod capture;
pub mod convert;
pub mod eval;
pub mod fk;
pub mod index;
pub mod info;
pub mod interp;
pub mod keyframe;
pub mod overlay;
pub mod recon;
pub mod render;
pub mod segment;
pub mod synth;
pub mod track;

use crate::io::{Input, MotionSource};
use std::fmt;
use std::path::PathBuf;
use vbhas_motion::Unit;

/// Bad usage found after parsing (an option that does not fit the output,
/// a missing `--to`): exits 2, as clap's own usage errors do.
#[derive(Debug)]
pub struct UsageError(String);

/// A [`UsageError`] with this message, as an [`anyhow::Error`].
pub fn usage(message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(UsageError(message.into()))
}

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// The motion a subcommand reads: a path or `-`, plus how to read it.
#[derive(clap::Args)]
pub struct MotionInput {
    /// Motion file: BVH, or AMC with --asf; `-` reads BVH from stdin.
    #[arg(value_name = "FILE")]
    pub input: PathBuf,
    /// The ASF skeleton of an AMC input.
    #[arg(long, value_name = "FILE.asf")]
    pub asf: Option<PathBuf>,
    /// The input's length unit (m, cm, mm, in, cmu, or a scale like 0.05m),
    /// overriding inference from the rest height.
    #[arg(long, value_name = "UNIT")]
    pub unit: Option<Unit>,
}

impl MotionInput {
    /// The primary input.
    pub fn source(&self) -> Input {
        Input::from_arg(&self.input)
    }

    /// Reads the motion.
    pub fn read(&self) -> anyhow::Result<vbhas_motion::Motion> {
        MotionSource {
            input: &self.source(),
            asf: self.asf.as_deref(),
            unit: self.unit,
        }
        .read()
    }
}

/// A half-open range of 0-based frames, `A:B`, `A:` or `:B`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRange {
    /// First frame kept; `None` for 0.
    pub start: Option<usize>,
    /// First frame dropped; `None` for the end.
    pub end: Option<usize>,
}

impl FrameRange {
    /// `[start, end)` within a motion of `frames` frames (not checked here:
    /// [`vbhas_motion::Motion::slice`] refuses an empty or too long range).
    pub fn resolve(self, frames: usize) -> (usize, usize) {
        (self.start.unwrap_or(0), self.end.unwrap_or(frames))
    }
}

impl std::str::FromStr for FrameRange {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad =
            || format!("expected a frame range A:B, A: or :B (0-based, half-open), found '{s}'");
        let (a, b) = s.split_once(':').ok_or_else(bad)?;
        let side = |t: &str| -> Result<Option<usize>, String> {
            match t.trim() {
                "" => Ok(None),
                t => t.parse().map(Some).map_err(|_| bad()),
            }
        };
        Ok(FrameRange {
            start: side(a)?,
            end: side(b)?,
        })
    }
}

/// A frame rate: finite and positive.
pub fn parse_fps(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("expected a positive frame rate, found '{s}'")),
    }
}

/// A span of time as spec 06 §0.1 takes it: seconds (`0.25`, `0.25s`) or
/// frames (`30f`), which become each other at a motion's rate as
/// `round(seconds × fps)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Span {
    /// Seconds.
    Seconds(f64),
    /// Frames.
    Frames(usize),
}

impl Span {
    /// In seconds at `fps`.
    pub fn seconds(self, fps: f64) -> f64 {
        match self {
            Span::Seconds(s) => s,
            Span::Frames(f) => f as f64 / fps,
        }
    }
}

impl std::str::FromStr for Span {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || format!("expected seconds (0.25, 0.25s) or frames (30f), found '{s}'");
        let t = s.trim();
        if let Some(f) = t.strip_suffix('f') {
            return f.trim().parse().map(Span::Frames).map_err(|_| bad());
        }
        match t.strip_suffix('s').unwrap_or(t).trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => Ok(Span::Seconds(v)),
            _ => Err(bad()),
        }
    }
}

impl fmt::Display for Span {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Span::Seconds(s) => write!(f, "{s}s"),
            Span::Frames(n) => write!(f, "{n}f"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_ranges_parse() {
        let r = |s: &str| s.parse::<FrameRange>();
        assert_eq!(
            r("10:20"),
            Ok(FrameRange {
                start: Some(10),
                end: Some(20)
            })
        );
        assert_eq!(
            r("5:"),
            Ok(FrameRange {
                start: Some(5),
                end: None
            })
        );
        assert_eq!(r(":7").unwrap().resolve(100), (0, 7));
        assert_eq!(r("5:").unwrap().resolve(100), (5, 100));
        // Parsed, then refused by the library as empty: a failure of the work.
        assert_eq!(r("5:3").unwrap().resolve(100), (5, 3));
        for bad in ["5", "a:b", "-1:3", "1:2:3", ""] {
            assert!(r(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn spans_parse_in_seconds_or_frames() {
        let p = |s: &str| s.parse::<Span>();
        assert_eq!(p("0.25"), Ok(Span::Seconds(0.25)));
        assert_eq!(p("0.5s"), Ok(Span::Seconds(0.5)));
        assert_eq!(p("30f"), Ok(Span::Frames(30)));
        assert_eq!(p("0"), Ok(Span::Seconds(0.0)));
        assert_eq!(p("30f").unwrap().seconds(120.0), 0.25);
        for bad in ["", "s", "f", "-1", "-2f", "nan", "inf", "1.5f", "2m"] {
            assert!(p(bad).is_err(), "{bad}");
        }
    }
}
