//! BVH reading and writing, complete to the format as real files use it:
//! any channel count and order per joint, `End Site`, tabs, CRLF, blank
//! lines, exponents, a missing trailing newline, `Frame Time: .0083333`.
//!
//! Reading then writing without conversion is lossless: every number is
//! printed in the shortest form that parses back to the same f64.

use crate::error::syntax_error;
use crate::number::{parse_f64, parse_f64_at, push_f64, short_decimal_at};
use crate::skeleton::{Channel, Joint, Skeleton};
use crate::unit::Unit;
use crate::{Motion, MotionError, Result};
use glam::DVec3;
use rayon::prelude::*;
use std::path::Path;

/// How to read a BVH file.
#[derive(Debug, Clone, Copy, Default)]
pub struct BvhReadOptions {
    /// The file's length unit; `None` infers it from the rest height.
    pub unit: Option<Unit>,
}

/// Reads a BVH file, naming it in any error.
pub fn read_bvh(path: &Path, options: BvhReadOptions) -> Result<Motion> {
    let bytes = crate::error::read_file(path)?;
    parse_bvh(&bytes, options).map_err(|e| e.in_file(path))
}

/// Parses BVH text.
pub fn parse_bvh(text: &[u8], options: BvhReadOptions) -> Result<Motion> {
    let text = text.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(text);
    let mut p = Parser {
        text,
        pos: 0,
        joints: Vec::new(),
    };
    p.expect_keyword("HIERARCHY")?;
    while p.peek_is("ROOT") {
        p.next_token()?;
        p.joint(None)?;
    }
    if p.joints.is_empty() {
        return Err(p.error_here("expected ROOT after HIERARCHY"));
    }
    p.expect_keyword("MOTION")?;
    let frames = p.frames_header()?;
    let frame_time_tok = p.frame_time_header()?;
    let frame_time = p.number(frame_time_tok)?;
    if frame_time <= 0.0 {
        return Err(p.error_at(
            frame_time_tok.0,
            format!("frame time must be positive, found {frame_time}"),
        ));
    }
    // Frame values start on the line after `Frame Time`.
    let data_start = memchr::memchr(b'\n', &text[p.pos..]).map_or(text.len(), |i| p.pos + i + 1);
    let mut skeleton = Skeleton::new(std::mem::take(&mut p.joints), Unit::Cm)
        .map_err(|e| p.error_at(0, e.to_string()))?;
    let nch = skeleton.channel_count();
    if nch == 0 {
        return Err(p.error_at(0, "skeleton has no channels".into()));
    }
    let values = parse_frames(text, data_start, nch, frames)?;
    match options.unit {
        Some(u) => skeleton.unit = u,
        None => skeleton.infer_unit(),
    }
    Ok(Motion {
        skeleton,
        frame_time,
        values,
    })
}

/// A token as a byte range.
type Tok = (usize, usize);

struct Parser<'a> {
    text: &'a [u8],
    pos: usize,
    joints: Vec<Joint>,
}

/// Bytes that separate tokens (braces are tokens of their own).
fn is_space(b: u8) -> bool {
    // Every control byte separates, in the hierarchy and in the frames
    // alike (and as `number` ends a token): nothing below ' ' is meaningful
    // in BVH, and one rule keeps error columns and counts consistent.
    b <= b' '
}

impl<'a> Parser<'a> {
    fn skip_space(&mut self) {
        while self.pos < self.text.len() && is_space(self.text[self.pos]) {
            self.pos += 1;
        }
    }

    fn next_token(&mut self) -> Result<Tok> {
        self.skip_space();
        let start = self.pos;
        if start >= self.text.len() {
            return Err(self.error_at(start, "unexpected end of file".into()));
        }
        if matches!(self.text[start], b'{' | b'}') {
            self.pos += 1;
            return Ok((start, start + 1));
        }
        while self.pos < self.text.len()
            && !is_space(self.text[self.pos])
            && !matches!(self.text[self.pos], b'{' | b'}')
        {
            self.pos += 1;
        }
        Ok((start, self.pos))
    }

    fn peek(&mut self) -> Option<&'a [u8]> {
        let save = self.pos;
        let t = self.next_token().ok().map(|(a, b)| &self.text[a..b]);
        self.pos = save;
        t
    }

    fn peek_is(&mut self, word: &str) -> bool {
        self.peek()
            .is_some_and(|t| t.eq_ignore_ascii_case(word.as_bytes()))
    }

    fn slice(&self, t: Tok) -> &'a [u8] {
        &self.text[t.0..t.1]
    }

    fn show(&self, t: Tok) -> String {
        let s = self.slice(t);
        let s = &s[..s.len().min(40)];
        String::from_utf8_lossy(s).into_owned()
    }

    fn expect_keyword(&mut self, word: &str) -> Result<Tok> {
        let t = self.next_token().map_err(|_| {
            self.error_at(
                self.text.len(),
                format!("expected {word}, found end of file"),
            )
        })?;
        if !self.slice(t).eq_ignore_ascii_case(word.as_bytes()) {
            return Err(self.error_at(t.0, format!("expected {word}, found '{}'", self.show(t))));
        }
        Ok(t)
    }

    fn number(&self, t: Tok) -> Result<f64> {
        match parse_f64(self.slice(t)) {
            Some(v) if v.is_finite() => Ok(v),
            Some(v) => Err(self.error_at(t.0, format!("expected a finite number, found {v}"))),
            None => Err(self.error_at(t.0, format!("expected a number, found '{}'", self.show(t)))),
        }
    }

    fn vec3(&mut self) -> Result<DVec3> {
        let mut v = [0.0; 3];
        for x in &mut v {
            let t = self.next_token()?;
            *x = self.number(t)?;
        }
        Ok(DVec3::from_array(v))
    }

    /// `{ OFFSET … CHANNELS … children }` of a joint whose keyword was read.
    fn joint(&mut self, parent: Option<usize>) -> Result<()> {
        // The name runs to the `{`; some exporters put spaces in names.
        let mut name_parts = Vec::new();
        let open = loop {
            let t = self.next_token()?;
            if self.slice(t) == b"{" {
                break t;
            }
            if name_parts.len() > 16 {
                return Err(self.error_at(t.0, "expected '{' after the joint name".into()));
            }
            name_parts.push(String::from_utf8_lossy(self.slice(t)).into_owned());
        };
        if name_parts.is_empty() {
            return Err(self.error_at(open.0, "expected a joint name before '{'".into()));
        }
        let name = name_parts.join(" ");
        if self.joints.iter().any(|j| j.name == name) {
            return Err(self.error_at(open.0, format!("joint name '{name}' is used twice")));
        }
        self.expect_keyword("OFFSET")?;
        let offset = self.vec3()?;
        let mut channels = Vec::new();
        if self.peek_is("CHANNELS") {
            self.next_token()?;
            let t = self.next_token()?;
            let n = match std::str::from_utf8(self.slice(t))
                .ok()
                .and_then(|s| s.parse::<usize>().ok())
            {
                Some(n) if n <= 64 => n,
                _ => {
                    return Err(self.error_at(
                        t.0,
                        format!(
                            "expected a channel count after CHANNELS, found '{}'",
                            self.show(t)
                        ),
                    ))
                }
            };
            for i in 0..n {
                let t = self.next_token()?;
                match Channel::from_bvh_name(self.slice(t)) {
                    Some(c) => channels.push(c),
                    None => {
                        return Err(self.error_at(
                            t.0,
                            format!(
                            "expected {n} channel names after CHANNELS {n}, found '{}' as name {}",
                            self.show(t),
                            i + 1
                        ),
                        ))
                    }
                }
            }
        }
        let me = self.joints.len();
        self.joints.push(Joint {
            name,
            parent,
            offset,
            channels,
            first_channel: 0,
            end_site: false,
        });
        loop {
            let t = self.next_token()?;
            let word = self.slice(t);
            if word == b"}" {
                return Ok(());
            } else if word.eq_ignore_ascii_case(b"JOINT") {
                if self.joints.len() > 100_000 {
                    return Err(self.error_at(t.0, "more than 100000 joints".into()));
                }
                self.joint(Some(me))?;
            } else if word.eq_ignore_ascii_case(b"End") {
                self.expect_keyword("Site")?;
                self.expect_keyword("{")?;
                self.expect_keyword("OFFSET")?;
                let offset = self.vec3()?;
                self.expect_keyword("}")?;
                let base = format!("{}_End", self.joints[me].name);
                let mut name = base.clone();
                let mut k = 2;
                while self.joints.iter().any(|j| j.name == name) {
                    name = format!("{base}{k}");
                    k += 1;
                }
                self.joints.push(Joint {
                    name,
                    parent: Some(me),
                    offset,
                    channels: Vec::new(),
                    first_channel: 0,
                    end_site: true,
                });
            } else {
                return Err(self.error_at(
                    t.0,
                    format!("expected JOINT, End Site or '}}', found '{}'", self.show(t)),
                ));
            }
        }
    }

    /// `Frames: N` (also `Frames N`, `Frames : N`).
    fn frames_header(&mut self) -> Result<usize> {
        let t = self.next_token()?;
        let w = self.slice(t);
        if !(w.eq_ignore_ascii_case(b"Frames:") || w.eq_ignore_ascii_case(b"Frames")) {
            return Err(self.error_at(t.0, format!("expected 'Frames:', found '{}'", self.show(t))));
        }
        let mut t = self.next_token()?;
        if self.slice(t) == b":" {
            t = self.next_token()?;
        }
        std::str::from_utf8(self.slice(t))
            .ok()
            .and_then(|s| s.parse::<usize>().ok())
            .ok_or_else(|| {
                self.error_at(
                    t.0,
                    format!("expected a frame count, found '{}'", self.show(t)),
                )
            })
    }

    /// `Frame Time: t`; returns the token of t.
    fn frame_time_header(&mut self) -> Result<Tok> {
        let t = self.expect_keyword("Frame")?;
        let time = self.next_token()?;
        let w = self.slice(time);
        if !(w.eq_ignore_ascii_case(b"Time:") || w.eq_ignore_ascii_case(b"Time")) {
            return Err(self.error_at(
                t.0,
                format!("expected 'Frame Time:', found 'Frame {}'", self.show(time)),
            ));
        }
        let mut v = self.next_token()?;
        if self.slice(v) == b":" {
            v = self.next_token()?;
        }
        Ok(v)
    }

    fn error_here(&self, message: &str) -> MotionError {
        self.error_at(self.pos, message.to_string())
    }

    fn error_at(&self, offset: usize, message: String) -> MotionError {
        syntax_error(self.text, offset, message)
    }
}

/// Below this many bytes of frame data, splitting across threads costs more
/// than it saves.
const PARALLEL_MIN_BYTES: usize = 256 * 1024;

/// Parses `frames` lines of `nch` numbers from `text[start..]`; blank lines
/// are skipped and anything after the last frame must be blank.
fn parse_frames(text: &[u8], start: usize, nch: usize, frames: usize) -> Result<Vec<f64>> {
    let data = &text[start..];
    // Split at line ends into one chunk per thread.
    let chunks = if data.len() >= PARALLEL_MIN_BYTES {
        rayon::current_num_threads().max(1) * 2
    } else {
        1
    };
    let mut bounds = vec![0];
    for c in 1..chunks {
        let guess = data.len() * c / chunks;
        let cut = memchr::memchr(b'\n', &data[guess..]).map_or(data.len(), |i| guess + i + 1);
        if cut > *bounds.last().unwrap_or(&0) && cut < data.len() {
            bounds.push(cut);
        }
    }
    bounds.push(data.len());
    // A value takes at least two bytes (digit, separator), so the file bounds
    // what a frame count may claim: no huge allocation from a lying header.
    let per_chunk_cap = |len: usize| (len / 2 + 1).min(frames.saturating_mul(nch));
    let parts: Vec<std::result::Result<Vec<f64>, usize>> = bounds
        .par_windows(2)
        .map(|w| {
            let chunk = &data[w[0]..w[1]];
            let mut out = Vec::with_capacity(per_chunk_cap(chunk.len()));
            parse_lines(chunk, nch, &mut out)
                .map(|_| out)
                .map_err(|e| start + w[0] + e)
        })
        .collect();
    let mut values = Vec::new();
    for part in parts {
        match part {
            // One chunk (a small file or one thread): take it, don't copy it.
            Ok(v) if values.is_empty() => values = v,
            Ok(v) => values.extend_from_slice(&v),
            Err(at) => return Err(frame_line_error(text, start, at, nch)),
        }
    }
    let found = values.len() / nch;
    if found < frames {
        return Err(syntax_error(
            text,
            text.len(),
            format!(
                "file ends after {found} of the {frames} frames its header declares (truncated?)"
            ),
        ));
    }
    if found > frames {
        // Point at the first line past the declared frames.
        let mut seen = 0;
        for (off, line) in lines(data) {
            if !is_blank(line) {
                if seen == frames {
                    return Err(syntax_error(
                        text,
                        start + off,
                        format!("more frames than the {frames} the header declares"),
                    ));
                }
                seen += 1;
            }
        }
    }
    Ok(values)
}

fn is_blank(line: &[u8]) -> bool {
    line.iter().all(|&b| is_space(b))
}

/// Lines of `data` with their offsets, without the `\n`.
fn lines(data: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    let mut pos = 0;
    std::iter::from_fn(move || {
        if pos >= data.len() {
            return None;
        }
        let end = memchr::memchr(b'\n', &data[pos..]).map_or(data.len(), |i| pos + i);
        let item = (pos, &data[pos..end]);
        pos = end + 1;
        Some(item)
    })
}

/// Parses whole lines of exactly `nch` numbers each (blank lines skipped);
/// on failure returns the offset (in `data`) of the line that is wrong.
fn parse_lines(data: &[u8], nch: usize, out: &mut Vec<f64>) -> std::result::Result<(), usize> {
    let mut i = 0;
    let mut line_start = 0;
    let mut count = 0;
    loop {
        // '\n' also ends the frame.
        while i < data.len() && is_space(data[i]) {
            if data[i] == b'\n' {
                if count != 0 && count != nch {
                    return Err(line_start);
                }
                count = 0;
                line_start = i + 1;
            }
            i += 1;
        }
        if i >= data.len() {
            break;
        }
        if count == nch {
            return Err(line_start);
        }
        // The short-decimal path gives only finite values; the general one
        // may give NaN or infinity, which a frame must not hold.
        match short_decimal_at(data, i)
            .or_else(|| parse_f64_at(data, i).filter(|(v, _)| v.is_finite()))
        {
            Some((v, end)) => {
                out.push(v);
                i = end;
            }
            None => return Err(line_start),
        }
        count += 1;
    }
    if count != 0 && count != nch {
        return Err(line_start);
    }
    Ok(())
}

/// Explains what is wrong with the frame line at `at`: the first bad number,
/// or the count.
fn frame_line_error(text: &[u8], start: usize, at: usize, nch: usize) -> MotionError {
    let line_end = memchr::memchr(b'\n', &text[at..]).map_or(text.len(), |i| at + i);
    let line = &text[at..line_end];
    let frame = lines(&text[start..at])
        .filter(|(_, l)| !is_blank(l))
        .count();
    let mut i = 0;
    let mut count = 0;
    loop {
        while i < line.len() && is_space(line[i]) {
            i += 1;
        }
        if i >= line.len() {
            break;
        }
        let s = i;
        while i < line.len() && !is_space(line[i]) {
            i += 1;
        }
        let tok = &line[s..i];
        count += 1;
        let shown = String::from_utf8_lossy(&tok[..tok.len().min(40)]).into_owned();
        match parse_f64(tok) {
            None => {
                return syntax_error(
                    text,
                    at + s,
                    format!("frame {frame}: expected a number, found '{shown}'"),
                )
            }
            Some(v) if !v.is_finite() => {
                return syntax_error(
                    text,
                    at + s,
                    format!("frame {frame}: expected a finite number, found '{shown}'"),
                )
            }
            _ if count > nch => {
                return syntax_error(
                    text,
                    at + s,
                    format!("frame {frame}: expected {nch} values, found more"),
                )
            }
            _ => {}
        }
    }
    syntax_error(
        text,
        at,
        format!("frame {frame}: expected {nch} values, found {count}"),
    )
}

/// Writes a motion as BVH text: tabs, one frame per line, numbers that parse
/// back to exactly the stored values.
pub fn write_bvh(motion: &Motion, out: &mut impl std::io::Write) -> std::io::Result<()> {
    out.write_all(&bvh_bytes(motion))
}

/// A motion as BVH bytes.
pub fn bvh_bytes(motion: &Motion) -> Vec<u8> {
    let sk = &motion.skeleton;
    let nch = sk.channel_count();
    let mut o: Vec<u8> = Vec::with_capacity(4096 + motion.values.len() * 10);
    o.extend_from_slice(b"HIERARCHY\n");
    // Depth of each node, and a stack of open braces to close.
    let mut depth = vec![0usize; sk.joints.len()];
    let mut open: Vec<usize> = Vec::new();
    let tabs = |o: &mut Vec<u8>, n: usize| o.extend(std::iter::repeat_n(b'\t', n));
    for (i, j) in sk.joints.iter().enumerate() {
        while let Some(&top) = open.last() {
            if Some(top) == j.parent {
                break;
            }
            open.pop();
            tabs(&mut o, depth[top]);
            o.extend_from_slice(b"}\n");
        }
        depth[i] = j.parent.map_or(0, |p| depth[p] + 1);
        let d = depth[i];
        tabs(&mut o, d);
        if j.end_site {
            o.extend_from_slice(b"End Site\n");
        } else {
            o.extend_from_slice(if j.parent.is_none() {
                b"ROOT "
            } else {
                b"JOINT "
            });
            o.extend_from_slice(j.name.as_bytes());
            o.push(b'\n');
        }
        tabs(&mut o, d);
        o.extend_from_slice(b"{\n");
        tabs(&mut o, d + 1);
        o.extend_from_slice(b"OFFSET");
        for v in j.offset.to_array() {
            o.push(b' ');
            push_f64(&mut o, v);
        }
        o.push(b'\n');
        if !j.end_site {
            tabs(&mut o, d + 1);
            o.extend_from_slice(format!("CHANNELS {}", j.channels.len()).as_bytes());
            for c in &j.channels {
                o.push(b' ');
                o.extend_from_slice(c.bvh_name().as_bytes());
            }
            o.push(b'\n');
        }
        open.push(i);
    }
    while let Some(top) = open.pop() {
        tabs(&mut o, depth[top]);
        o.extend_from_slice(b"}\n");
    }
    o.extend_from_slice(b"MOTION\n");
    o.extend_from_slice(format!("Frames: {}\nFrame Time: ", motion.frames()).as_bytes());
    push_f64(&mut o, motion.frame_time);
    o.push(b'\n');
    if nch > 0 {
        for row in motion.values.chunks_exact(nch) {
            for (i, &v) in row.iter().enumerate() {
                if i > 0 {
                    o.push(b' ');
                }
                push_f64(&mut o, v);
            }
            o.push(b'\n');
        }
    }
    o
}
