//! Frame files: PNG, JPEG and OpenEXR.

use crate::{RenderError, Result};
use image::{ImageEncoder, RgbImage};

/// An image file format for frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Format {
    /// 8-bit RGB PNG (lossless).
    #[default]
    Png,
    /// OpenEXR, linear-light 32-bit float RGB (the 8-bit sRGB values
    /// decoded to linear), for pipelines that work in linear light.
    Exr,
    /// 8-bit RGB JPEG at quality 92 (lossy: compression artefacts as a real
    /// camera's).
    Jpg,
}

impl Format {
    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Exr => "exr",
            Format::Jpg => "jpg",
        }
    }
}

/// JPEG quality of [`Format::Jpg`] [O].
const JPEG_QUALITY: u8 = 92;

/// sRGB-encoded 8-bit value to linear light (IEC 61966-2-1).
fn linear_from_srgb(v: u8) -> f32 {
    let c = v as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The bytes of `image` as a `format` file.
///
/// # Errors
/// [`RenderError::Invalid`] when the encoder fails.
pub fn encode(image: &RgbImage, format: Format) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    let (w, h) = image.dimensions();
    let fail = |e: &dyn std::fmt::Display| {
        RenderError::invalid(format!(
            "cannot encode a {w}x{h} {}: {e}",
            format.extension()
        ))
    };
    match format {
        Format::Png => {
            image::codecs::png::PngEncoder::new_with_quality(
                &mut bytes,
                image::codecs::png::CompressionType::Fast,
                image::codecs::png::FilterType::Adaptive,
            )
            .write_image(image.as_raw(), w, h, image::ExtendedColorType::Rgb8)
            .map_err(|e| fail(&e))?;
        }
        Format::Jpg => {
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, JPEG_QUALITY)
                .write_image(image.as_raw(), w, h, image::ExtendedColorType::Rgb8)
                .map_err(|e| fail(&e))?;
        }
        Format::Exr => {
            use exr::prelude::*;
            let lut: Vec<f32> = (0..=255u8).map(linear_from_srgb).collect();
            let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
                let p = image.get_pixel(pos.x() as u32, pos.y() as u32).0;
                (lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize])
            });
            let img = Image::from_channels((w as usize, h as usize), channels);
            let mut cursor = std::io::Cursor::new(&mut bytes);
            img.write()
                .non_parallel()
                .to_buffered(&mut cursor)
                .map_err(|e| fail(&e))?;
        }
    }
    Ok(bytes)
}
