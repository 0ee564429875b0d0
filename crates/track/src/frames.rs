//! Frames: a folder in natural order of file names (DESIGN §5), decoded to
//! f32 RGB once per frame (spec 02 §1.1), ahead of the tracker and in
//! parallel.
//!
//! Colour is sRGB-encoded in `[0, 1]`: 8- and 16-bit files are divided by
//! 255 or 65535; OpenEXR is linear light, so it is clamped to `[0, 1]` and
//! sRGB-encoded [O], because the colour models compare display-referred
//! values.

use crate::{Result, TrackError};
use image::RgbImage;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

/// File extensions read as frames (any case).
pub const FRAME_EXTENSIONS: [&str; 4] = ["png", "jpg", "jpeg", "exr"];

/// One frame as f32 RGB, row-major, one `[r, g, b, 0]` per pixel (the
/// fourth lane pads a pixel to 16 bytes, so the bilinear taps of the hot
/// loop work on whole vectors).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width · height` pixels, rows top to bottom.
    pub rgb: Vec<[f32; 4]>,
}

impl Frame {
    /// An 8-bit RGB image as a frame.
    pub fn from_rgb8(image: &RgbImage) -> Frame {
        let lut: Vec<f32> = (0..=255u8).map(|v| v as f32 / 255.0).collect();
        Frame {
            width: image.width(),
            height: image.height(),
            rgb: image
                .pixels()
                .map(|p| {
                    [
                        lut[p[0] as usize],
                        lut[p[1] as usize],
                        lut[p[2] as usize],
                        0.0,
                    ]
                })
                .collect(),
        }
    }

    /// The bilinear colour at `(x, y)` (pixel centres at integer
    /// coordinates), `None` outside the hull of the pixel centres (spec 02
    /// §1.2: samples outside the image are skipped).
    #[inline(always)]
    pub fn sample(&self, x: f32, y: f32) -> Option<[f32; 4]> {
        let (w, h) = (self.width as usize, self.height as usize);
        if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f32 && y <= (h - 1) as f32) {
            return None;
        }
        let (x0, y0) = (x as usize, y as usize);
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let x1 = (x0 + 1).min(w - 1);
        let y1 = (y0 + 1).min(h - 1);
        let p00 = self.rgb[y0 * w + x0];
        let p01 = self.rgb[y0 * w + x1];
        let p10 = self.rgb[y1 * w + x0];
        let p11 = self.rgb[y1 * w + x1];
        let mut out = [0.0f32; 4];
        for c in 0..4 {
            let top = p00[c] + fx * (p01[c] - p00[c]);
            let bottom = p10[c] + fx * (p11[c] - p10[c]);
            out[c] = top + fy * (bottom - top);
        }
        Some(out)
    }
}

/// sRGB encoding of a linear value in `[0, 1]` (IEC 61966-2-1).
fn srgb_from_linear(v: f32) -> f32 {
    let v = v.clamp(0.0, 1.0);
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

fn is_exr(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"))
}

/// The frame files of a folder (PNG, JPEG, EXR), in natural order of their
/// names (`f2.png` before `f10.png`); other files are skipped.
///
/// # Errors
/// [`TrackError::Image`] naming the folder when it cannot be read or holds
/// no frames.
pub fn frame_paths(dir: &Path) -> Result<Vec<PathBuf>> {
    vbhas_render::frame_paths_with(dir, &FRAME_EXTENSIONS).map_err(|e| match e {
        vbhas_render::RenderError::Image { path, message } => TrackError::Image { path, message },
        e => TrackError::image(dir, e),
    })
}

/// The size of a frame file from its header (no decoding).
///
/// # Errors
/// [`TrackError::Image`] naming the file.
pub fn frame_size(path: &Path) -> Result<[u32; 2]> {
    if is_exr(path) {
        let meta = exr::meta::MetaData::read_from_file(path, false)
            .map_err(|e| TrackError::image(path, format!("cannot read the EXR header: {e}")))?;
        let header = meta
            .headers
            .first()
            .ok_or_else(|| TrackError::image(path, "EXR file has no image"))?;
        let size = header.layer_size;
        return Ok([size.width() as u32, size.height() as u32]);
    }
    let (w, h) = image::image_dimensions(path)
        .map_err(|e| TrackError::image(path, format!("cannot read the image header: {e}")))?;
    Ok([w, h])
}

/// Checks that every frame file has the same size, from the headers, and
/// returns it: a mixed folder fails before any tracking is done.
///
/// # Errors
/// [`TrackError::Image`] naming the first file of another size (and the
/// first file's size), or a file whose header cannot be read;
/// [`TrackError::Invalid`] for an empty list.
pub fn check_frame_sizes(paths: &[PathBuf]) -> Result<[u32; 2]> {
    let first = paths
        .first()
        .ok_or_else(|| TrackError::invalid("no frames to track"))?;
    let size = frame_size(first)?;
    let sizes: Vec<Result<[u32; 2]>> = paths.par_iter().map(|p| frame_size(p)).collect();
    for (path, s) in paths.iter().zip(sizes) {
        let s = s?;
        if s != size {
            return Err(TrackError::image(
                path,
                format!(
                    "frame is {}x{}, but {} is {}x{}: all frames must have one size",
                    s[0],
                    s[1],
                    first.display(),
                    size[0],
                    size[1]
                ),
            ));
        }
    }
    Ok(size)
}

/// Decodes one frame file.
///
/// # Errors
/// [`TrackError::Image`] naming the file when it cannot be read or decoded.
pub fn read_frame(path: &Path) -> Result<Frame> {
    if is_exr(path) {
        return read_exr(path);
    }
    let img = image::ImageReader::open(path)
        .map_err(|e| TrackError::image(path, e))?
        .with_guessed_format()
        .map_err(|e| TrackError::image(path, e))?
        .decode()
        .map_err(|e| TrackError::image(path, format!("cannot decode: {e}")))?;
    let (width, height) = (img.width(), img.height());
    let rgb = match img {
        image::DynamicImage::ImageRgb8(rgb) => return Ok(Frame::from_rgb8(&rgb)),
        img if img.color().bytes_per_pixel() / img.color().channel_count() > 1 => img
            .to_rgb16()
            .pixels()
            .map(|p| {
                let f = |v: u16| v as f32 / 65535.0;
                [f(p[0]), f(p[1]), f(p[2]), 0.0]
            })
            .collect(),
        img => return Ok(Frame::from_rgb8(&img.to_rgb8())),
    };
    Ok(Frame { width, height, rgb })
}

fn read_exr(path: &Path) -> Result<Frame> {
    use exr::prelude::*;
    let image = read_first_rgba_layer_from_file(
        path,
        |resolution, _| {
            let (w, h) = (resolution.width(), resolution.height());
            (w, vec![[0.0f32; 4]; w * h])
        },
        |(w, pixels), position, (r, g, b, _a): (f32, f32, f32, f32)| {
            pixels[position.y() * *w + position.x()] = [
                srgb_from_linear(r),
                srgb_from_linear(g),
                srgb_from_linear(b),
                0.0,
            ];
        },
    )
    .map_err(|e| TrackError::image(path, format!("cannot decode the EXR file: {e}")))?;
    let size = image.layer_data.size;
    let (_, rgb) = image.layer_data.channel_data.pixels;
    Ok(Frame {
        width: size.width() as u32,
        height: size.height() as u32,
        rgb,
    })
}

/// Frames decoded at most this many ahead of the tracker [O]: enough to keep
/// both cores busy, little memory (a 640×480 frame is 4.9 MB as f32 RGBA).
const DECODE_AHEAD: usize = 8;

/// Calls `each(i, frame)` for `paths[order[0]]`, `paths[order[1]]`, … in
/// that order, while a second thread decodes the next frames in parallel
/// (rayon, in batches, through a bounded channel). Stops at the first error,
/// a decoding error naming its file.
///
/// # Errors
/// The first error of decoding or of `each`.
pub fn for_each_frame<F>(paths: &[PathBuf], order: &[usize], mut each: F) -> Result<()>
where
    F: FnMut(usize, Frame) -> Result<()>,
{
    let (tx, rx) = mpsc::sync_channel::<Result<(usize, Frame)>>(DECODE_AHEAD);
    std::thread::scope(|scope| {
        scope.spawn(move || {
            let batch = rayon::current_num_threads().max(1) * 2;
            for chunk in order.chunks(batch) {
                let decoded: Vec<Result<Frame>> =
                    chunk.par_iter().map(|&i| read_frame(&paths[i])).collect();
                for (&i, frame) in chunk.iter().zip(decoded) {
                    let failed = frame.is_err();
                    if tx.send(frame.map(|f| (i, f))).is_err() || failed {
                        return;
                    }
                }
            }
        });
        // Dropping the receiver on an early return ends the decoder's sends.
        for item in rx.iter() {
            let (i, frame) = item?;
            each(i, frame)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_samples_and_edges() {
        let mut img = RgbImage::new(3, 2);
        for (x, y, p) in img.enumerate_pixels_mut() {
            *p = image::Rgb([(x * 100) as u8, (y * 200) as u8, 7]);
        }
        let f = Frame::from_rgb8(&img);
        let s = f.sample(0.5, 0.25).unwrap();
        assert!((s[0] - 50.0 / 255.0).abs() < 1e-6 && (s[1] - 50.0 / 255.0).abs() < 1e-6);
        assert_eq!(f.sample(2.0, 1.0).unwrap()[0], 200.0 / 255.0);
        assert!(f.sample(-0.01, 0.0).is_none() && f.sample(2.01, 0.0).is_none());
        assert!(f.sample(0.0, 1.5).is_none() && f.sample(f32::NAN, 0.0).is_none());
    }

    #[test]
    fn folders_read_in_natural_order_and_refuse_mixed_sizes() -> Result<()> {
        let dir = tempfile::tempdir().map_err(|e| TrackError::invalid(e.to_string()))?;
        let save = |name: &str, w: u32| {
            RgbImage::from_pixel(w, 4, image::Rgb([10, 20, 30]))
                .save(dir.path().join(name))
                .map_err(|e| TrackError::invalid(e.to_string()))
        };
        save("f10.png", 5)?;
        save("f2.png", 5)?;
        save("f1.jpg", 5)?;
        std::fs::write(dir.path().join("notes.txt"), "x").unwrap();
        let paths = frame_paths(dir.path())?;
        let names: Vec<_> = paths
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["f1.jpg", "f2.png", "f10.png"]);
        assert_eq!(check_frame_sizes(&paths)?, [5, 4]);
        let f = read_frame(&paths[1])?;
        assert_eq!(f.rgb[0], [10.0 / 255.0, 20.0 / 255.0, 30.0 / 255.0, 0.0]);
        let mut seen = Vec::new();
        for_each_frame(&paths, &[2, 0, 1], |i, f| {
            seen.push((i, f.width));
            Ok(())
        })?;
        assert_eq!(seen, [(2, 5), (0, 5), (1, 5)]);

        save("f3.png", 6)?;
        let paths = frame_paths(dir.path())?;
        let e = check_frame_sizes(&paths).unwrap_err().to_string();
        assert!(
            e.contains("f3.png") && e.contains("6x4") && e.contains("5x4"),
            "{e}"
        );
        std::fs::write(dir.path().join("f4.png"), b"not a png").unwrap();
        let e = read_frame(&dir.path().join("f4.png"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("f4.png") && e.contains("decode"), "{e}");
        let e = frame_paths(&dir.path().join("nowhere"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nowhere"), "{e}");
        Ok(())
    }

    #[test]
    fn exr_frames_are_srgb_encoded() -> Result<()> {
        let dir = tempfile::tempdir().map_err(|e| TrackError::invalid(e.to_string()))?;
        let img = RgbImage::from_pixel(4, 3, image::Rgb([200, 100, 0]));
        let bytes = vbhas_render::encode(&img, vbhas_render::Format::Exr)
            .map_err(|e| TrackError::invalid(e.to_string()))?;
        let path = dir.path().join("a.exr");
        std::fs::write(&path, bytes).unwrap();
        assert_eq!(frame_size(&path)?, [4, 3]);
        let f = read_frame(&path)?;
        // Linear float written from 8-bit sRGB comes back as the 8-bit value.
        assert!((f.rgb[5][0] - 200.0 / 255.0).abs() < 1e-4, "{:?}", f.rgb[5]);
        assert!((f.rgb[5][1] - 100.0 / 255.0).abs() < 1e-4 && f.rgb[5][2] == 0.0);
        Ok(())
    }
}
