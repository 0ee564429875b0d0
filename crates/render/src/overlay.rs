//! Looking at results: tracked joints and bones drawn on frames, frame
//! folders read in order, and contact sheets.

use crate::{RenderError, Result};
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_hollow_circle_mut, draw_line_segment_mut};
use std::path::{Path, PathBuf};
use vbhas_motion::{JointState, Track2dFrame, VBHAS16_JOINTS, VBHAS16_PARENTS};

/// Colour of a result's joints and bones.
pub const RESULT_COLOUR: Rgb<u8> = Rgb([255, 40, 200]);
/// Colour of the truth's joints and bones.
pub const TRUTH_COLOUR: Rgb<u8> = Rgb([40, 255, 90]);

/// The parent of each of `joints` by vbhas16's tree, matched by name; a
/// joint with no vbhas16 name, or whose parent is not in `joints`, has none.
pub fn parents_by_name(joints: &[String]) -> Vec<Option<usize>> {
    joints
        .iter()
        .map(|name| {
            let i = VBHAS16_JOINTS.iter().position(|j| j == name)?;
            let parent = VBHAS16_JOINTS[VBHAS16_PARENTS[i]?];
            joints.iter().position(|j| j == parent)
        })
        .collect()
}

/// Draws one frame of a track onto `image`: a bone from each joint to its
/// parent (`parents`, as [`parents_by_name`] gives), a filled dot per seen
/// joint and a ring per occluded or interpolated one; lost joints are left
/// out. `radius` is the dot's radius in pixels.
pub fn draw_track(
    image: &mut RgbImage,
    frame: &Track2dFrame,
    parents: &[Option<usize>],
    colour: Rgb<u8>,
    radius: i32,
) {
    for (i, parent) in parents.iter().enumerate() {
        let Some(p) = *parent else { continue };
        let (Some(Some(a)), Some(Some(b))) = (frame.px.get(i), frame.px.get(p)) else {
            continue;
        };
        // imageproc walks the whole segment, inside the image or not: clip
        // it first, as a joint near the camera plane projects far away.
        let (w, h) = image.dimensions();
        if let Some((p, q)) = clip_segment(*a, *b, [w as f64, h as f64]) {
            draw_line_segment_mut(image, p, q, colour);
        }
    }
    for (i, px) in frame.px.iter().enumerate() {
        let Some(px) = px else { continue };
        // Off the image (grown by the dot) there is nothing to draw, and
        // imageproc's circle arithmetic overflows for far-away centres.
        let r = radius as f64;
        let (w, h) = (image.width() as f64, image.height() as f64);
        if !(px[0] > -r - 1.0 && px[0] < w + r && px[1] > -r - 1.0 && px[1] < h + r) {
            continue;
        }
        let c = (px[0].round() as i32, px[1].round() as i32);
        match frame.state.get(i) {
            Some(JointState::Ok) => draw_filled_circle_mut(image, c, radius, colour),
            _ => draw_hollow_circle_mut(image, c, radius, colour),
        }
    }
}

/// The part of segment `a`–`b` inside the image (grown by one pixel), by
/// Liang and Barsky's clipping; `None` when none of it is.
fn clip_segment(a: [f64; 2], b: [f64; 2], size: [f64; 2]) -> Option<((f32, f32), (f32, f32))> {
    let d = [b[0] - a[0], b[1] - a[1]];
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for axis in 0..2 {
        let (lo, hi) = (-1.0, size[axis]);
        for (p, q) in [(-d[axis], a[axis] - lo), (d[axis], hi - a[axis])] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
    }
    // NaN (a non-finite end) compares as neither: nothing to draw.
    if !matches!(
        t0.partial_cmp(&t1),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    ) {
        return None;
    }
    let at = |t: f64| ((a[0] + t * d[0]) as f32, (a[1] + t * d[1]) as f32);
    Some((at(t0), at(t1)))
}

/// File extensions read as frames (the formats the `image` crate is built
/// with here; EXR frames are written but not read back).
const FRAME_EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// Natural order of file names: digit runs compare as numbers, so
/// `frame2.png` comes before `frame10.png`.
pub fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    let (mut a, mut b) = (a.as_bytes(), b.as_bytes());
    loop {
        match (a.first(), b.first()) {
            (None, None) => return std::cmp::Ordering::Equal,
            (None, _) => return std::cmp::Ordering::Less,
            (_, None) => return std::cmp::Ordering::Greater,
            (Some(x), Some(y)) if x.is_ascii_digit() && y.is_ascii_digit() => {
                let da = a.iter().take_while(|c| c.is_ascii_digit()).count();
                let db = b.iter().take_while(|c| c.is_ascii_digit()).count();
                let (na, nb) = (&a[..da], &b[..db]);
                let ta = trim_zeros(na);
                let tb = trim_zeros(nb);
                let ord = ta
                    .len()
                    .cmp(&tb.len())
                    .then_with(|| ta.cmp(tb))
                    .then(da.cmp(&db));
                if ord != std::cmp::Ordering::Equal {
                    return ord;
                }
                a = &a[da..];
                b = &b[db..];
            }
            (Some(x), Some(y)) => {
                if x != y {
                    return x.cmp(y);
                }
                a = &a[1..];
                b = &b[1..];
            }
        }
    }
}

fn trim_zeros(d: &[u8]) -> &[u8] {
    let z = d.iter().take_while(|&&c| c == b'0').count();
    &d[z..]
}

/// The image files of a frame folder, in natural order of their names
/// (DESIGN §5); other files are skipped.
///
/// # Errors
/// [`RenderError::Image`] when the folder cannot be read or holds no
/// frames.
pub fn frame_paths(dir: &Path) -> Result<Vec<PathBuf>> {
    frame_paths_with(dir, &FRAME_EXTENSIONS)
}

/// [`frame_paths`] for files with any of `extensions` (without the dot,
/// any case), e.g. a reader that decodes OpenEXR too.
///
/// # Errors
/// As [`frame_paths`].
pub fn frame_paths_with(dir: &Path, extensions: &[&str]) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| RenderError::image(dir, e))?;
    let mut out: Vec<(String, PathBuf)> = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| RenderError::image(dir, e))?;
        let path = entry.path();
        let is_frame = path.is_file()
            && path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| extensions.iter().any(|x| e.eq_ignore_ascii_case(x)));
        if is_frame {
            out.push((entry.file_name().to_string_lossy().into_owned(), path));
        }
    }
    if out.is_empty() {
        return Err(RenderError::image(
            dir,
            format!("no frames ({}) in this folder", extensions.join(", ")),
        ));
    }
    out.sort_by(|a, b| natural_cmp(&a.0, &b.0));
    Ok(out.into_iter().map(|(_, p)| p).collect())
}

/// Reads one frame as 8-bit RGB.
///
/// # Errors
/// [`RenderError::Image`] naming the file when it cannot be read or
/// decoded.
pub fn read_frame(path: &Path) -> Result<RgbImage> {
    let img = image::ImageReader::open(path)
        .map_err(|e| RenderError::image(path, e))?
        .with_guessed_format()
        .map_err(|e| RenderError::image(path, e))?
        .decode()
        .map_err(|e| RenderError::image(path, format!("cannot decode: {e}")))?;
    Ok(img.to_rgb8())
}

/// `image` scaled to `width` pixels wide (aspect kept), for a contact
/// sheet.
pub fn thumbnail(image: &RgbImage, width: u32) -> RgbImage {
    let (w, h) = image.dimensions();
    let width = width.clamp(1, w.max(1));
    let height = ((h as u64 * width as u64 + w as u64 / 2) / w.max(1) as u64).max(1) as u32;
    image::imageops::resize(image, width, height, image::imageops::FilterType::Triangle)
}

/// Gap between contact sheet tiles, pixels.
const SHEET_GAP: u32 = 2;

/// Tiles `tiles` (all one size) row by row, `columns` to a row, on a dark
/// ground with a small gap.
///
/// # Errors
/// [`RenderError::Invalid`] when there are no tiles or their sizes differ.
pub fn contact_sheet(tiles: &[RgbImage], columns: usize) -> Result<RgbImage> {
    let Some(first) = tiles.first() else {
        return Err(RenderError::invalid(
            "a contact sheet needs at least one frame",
        ));
    };
    let (tw, th) = first.dimensions();
    if let Some(t) = tiles.iter().find(|t| t.dimensions() != (tw, th)) {
        return Err(RenderError::invalid(format!(
            "contact sheet tiles differ in size: {tw}x{th} and {}x{}",
            t.width(),
            t.height()
        )));
    }
    let cols = columns.clamp(1, tiles.len()) as u32;
    let rows = tiles.len().div_ceil(cols as usize) as u32;
    let mut sheet = RgbImage::from_pixel(
        cols * tw + (cols + 1) * SHEET_GAP,
        rows * th + (rows + 1) * SHEET_GAP,
        Rgb([24, 24, 24]),
    );
    for (i, t) in tiles.iter().enumerate() {
        let (c, r) = (i as u32 % cols, i as u32 / cols);
        image::imageops::replace(
            &mut sheet,
            t,
            (SHEET_GAP + c * (tw + SHEET_GAP)) as i64,
            (SHEET_GAP + r * (th + SHEET_GAP)) as i64,
        );
    }
    Ok(sheet)
}

/// Draws a track (and a truth in [`TRUTH_COLOUR`] beneath it) onto every
/// frame of a folder, in parallel, handing each drawn frame to `sink` with
/// its index and source path.
///
/// # Errors
/// [`RenderError::Invalid`] when the frame count differs from a track's, or
/// a frame's size from a track's `image_size`; [`RenderError::Image`] for a
/// frame that cannot be read; whatever `sink` returns.
pub fn overlay_frames<F>(
    frames: &[PathBuf],
    result: &vbhas_motion::CameraTrack,
    truth: Option<&vbhas_motion::CameraTrack>,
    parents: &[Option<usize>],
    sink: F,
) -> Result<()>
where
    F: Fn(usize, &Path, RgbImage) -> Result<()> + Sync,
{
    use rayon::prelude::*;
    for (what, track) in std::iter::once(("result", result)).chain(truth.map(|t| ("truth", t))) {
        if track.frames.len() != frames.len() {
            return Err(RenderError::invalid(format!(
                "the frame folder has {} frames, the {what} track (camera {:?}) {}",
                frames.len(),
                track.name,
                track.frames.len()
            )));
        }
    }
    frames.par_iter().enumerate().try_for_each(|(k, path)| {
        let mut image = read_frame(path)?;
        for (what, track) in std::iter::once(("result", result)).chain(truth.map(|t| ("truth", t)))
        {
            if let Some([w, h]) = track.image_size {
                if image.dimensions() != (w, h) {
                    return Err(RenderError::image(
                        path,
                        format!(
                            "frame {k} is {}x{}, the {what} track (camera {:?}) says {w}x{h}",
                            image.width(),
                            image.height(),
                            track.name
                        ),
                    ));
                }
            }
        }
        let radius = (image.height() as i32 / 160).clamp(2, 8);
        if let Some(t) = truth {
            draw_track(&mut image, &t.frames[k], parents, TRUTH_COLOUR, radius + 1);
        }
        draw_track(
            &mut image,
            &result.frames[k],
            parents,
            RESULT_COLOUR,
            radius,
        );
        sink(k, path, image)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_are_clipped_to_the_image() {
        let size = [100.0, 50.0];
        assert_eq!(
            clip_segment([10.0, 10.0], [20.0, 20.0], size),
            Some(((10.0, 10.0), (20.0, 20.0)))
        );
        let (p, q) = clip_segment([50.0, 25.0], [1e12, 25.0], size).unwrap();
        assert_eq!(p, (50.0, 25.0));
        assert!((q.0 - 100.0).abs() < 1e-3 && q.1 == 25.0, "{q:?}");
        assert_eq!(clip_segment([-10.0, -10.0], [-5.0, 80.0], size), None);
        // Drawing a far-away bone is quick and touches the image.
        let mut img = RgbImage::new(100, 50);
        let frame = Track2dFrame {
            px: vec![Some([50.0, 25.0]), Some([-1e15, 3e14])],
            reliability: vec![1.0; 2],
            state: vec![JointState::Ok; 2],
        };
        draw_track(&mut img, &frame, &[None, Some(0)], RESULT_COLOUR, 2);
        assert_eq!(*img.get_pixel(50, 25), RESULT_COLOUR);
    }

    #[test]
    fn natural_order() {
        let mut v = vec!["f10.png", "f2.png", "f1.png", "f02.png", "a.png"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, ["a.png", "f1.png", "f2.png", "f02.png", "f10.png"]);
    }

    #[test]
    fn parents_follow_vbhas16_by_name() {
        let joints: Vec<String> = ["Chest", "Root", "Foo", "L_Shoulder"]
            .map(String::from)
            .to_vec();
        assert_eq!(parents_by_name(&joints), [Some(1), None, None, Some(0)]);
    }
}
