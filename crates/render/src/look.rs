//! Looks, backgrounds and the seeded random numbers behind them.
//!
//! Every random choice comes from [`SplitMix64`] seeded by `--seed` and the
//! place it serves (camera, frame, purpose), never from a shared generator:
//! frames rendered in any order on any number of threads get the same bytes.

use crate::body::Material;
use image::{Rgb, RgbImage};

/// How the subject is dressed (the capture chapters' settings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Look {
    /// Clothing-like colours with a fine texture per body part, skin on the
    /// head and hands: book ch 2 (natural video, §2.1).
    #[default]
    Natural,
    /// A dark suit with a coloured block at every joint and a coloured
    /// head: book ch 3 and ch 4 (spec 03-04 §0.3, §8.1).
    Markers,
    /// A plain, flat figure on a static background: book §2.2.
    Silhouette,
}

/// What lies behind the subject. It is static: the same image in every
/// frame of a camera (book §2.2 needs a static background).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Background {
    /// One colour.
    #[default]
    Plain,
    /// A random texture at two scales.
    Noise,
    /// Textured rectangles and ellipses, some in the clothing's colours.
    Clutter,
}

/// How the scene is lit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Light {
    /// A distant light from above, in front and to the left, with ambient
    /// light (spec 03-04 §8.1): brightness does not change with depth.
    #[default]
    Directional,
    /// A lamp at the camera's optical centre, with little ambient light:
    /// a surface's brightness falls with the square of its distance, so
    /// nearer parts are brighter, as the book's brightness cue assumes
    /// (§2.1.3.2; spec 02 §3.10 cue 3). Full at [`HEADLAMP_REFERENCE_M`].
    Headlamp,
}

/// Distance at which a surface facing the [`Light::Headlamp`] is lit as
/// brightly as the directional light lights it at best, metres `[O]`: the
/// middle of the capture chapters' 3–6 m.
pub const HEADLAMP_REFERENCE_M: f32 = 4.0;

/// Everything about a render but the camera and the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderParams {
    /// The subject's look.
    pub look: Look,
    /// The background.
    pub background: Background,
    /// The lighting.
    pub light: Light,
    /// Standard deviation of additive Gaussian sensor noise, in 8-bit
    /// levels (spec 03-04 §8.1 uses 2); 0 for none.
    pub noise_sigma: f64,
    /// Sub-frame renders averaged over the frame time (motion blur); 1 for
    /// none. Odd counts put one sample on the frame time itself.
    pub blur_samples: usize,
    /// Seed of every random choice.
    pub seed: u64,
}

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            look: Look::Natural,
            background: Background::Plain,
            light: Light::Directional,
            noise_sigma: 0.0,
            blur_samples: 1,
            seed: 0,
        }
    }
}

/// The blur sample count `--blur` uses \[O\]: five sub-frames over the frame
/// time smooth a limb moving 10 px per frame into 2 px steps.
pub const BLUR_SAMPLES: usize = 5;

/// Steele, Lea & Flood's SplitMix64 (2014): tiny, fast, and good enough for
/// textures and sensor noise; seeded per use so no state is shared.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator for `seed` and the `stream` it serves.
    pub fn new(seed: u64, stream: &[u64]) -> SplitMix64 {
        let mut s = SplitMix64(seed ^ 0x5851_F42D_4C95_7F2D);
        for &x in stream {
            s.0 ^= x.wrapping_mul(0x9E37_79B9_7F4A_7C15);
            s.next_u64();
        }
        s
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.0)
    }

    /// Uniform in `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// SplitMix64's finaliser: a bijective hash of 64 bits.
pub(crate) fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A hash of a 3D lattice cell and a salt, as a value in `[-1, 1]`.
#[inline]
pub(crate) fn cell_noise(x: i32, y: i32, z: i32, salt: u64) -> f32 {
    let h = mix((x as u32 as u64)
        ^ ((y as u32 as u64) << 21)
        ^ ((z as u32 as u64) << 42)
        ^ salt.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    (h >> 40) as f32 * (2.0 / (1u64 << 24) as f32) - 1.0
}

/// Base colour of a material in the natural look, per part (left and right
/// limbs differ a little, so that a tracker can tell them apart as the
/// book's subjects' clothes allow).
pub(crate) fn natural_colour(material: Material, part: usize) -> [f32; 3] {
    let tint = if part % 2 == 0 { 1.0 } else { 0.9 };
    match material {
        Material::Shirt => [48.0 * tint, 92.0 * tint, 160.0],
        Material::Trousers => [92.0, 84.0 * tint, 62.0 * tint],
        Material::Skin | Material::Head => [222.0, 170.0, 136.0],
        Material::Shoe => [40.0, 34.0, 30.0],
    }
}

/// Hair colour of the natural look.
pub(crate) const HAIR: [f32; 3] = [58.0, 40.0, 28.0];

/// The suit of the markers look (spec 03-04 §8.1's grey, darkened as the
/// brief's "dark suit").
pub(crate) const SUIT: [f32; 3] = [58.0, 58.0, 64.0];

/// The flat colour of the silhouette look.
pub(crate) const SILHOUETTE: [f32; 3] = [36.0, 36.0, 44.0];

/// The colour of joint `j`'s marker: 16 hues evenly spaced at S = 0.8,
/// V = 0.9 (spec 03-04 §8.1, ch 4 blocks).
pub(crate) fn marker_colour(joint: usize) -> [f32; 3] {
    // Consecutive indices are neighbours in the body; step the hue wheel
    // by 7/16 so that neighbours get far-apart hues.
    let h = ((joint * 7) % 16) as f32 / 16.0 * 6.0;
    let (s, v) = (0.8f32, 0.9f32);
    let c = v * s;
    let x = c * (1.0 - ((h % 2.0) - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [(r + m) * 255.0, (g + m) * 255.0, (b + m) * 255.0]
}

/// The plain background colour of a look.
fn plain_colour(look: Look) -> [u8; 3] {
    match look {
        Look::Natural => [168, 164, 150],
        // spec 03-04 §8.1: uniform (90, 90, 90).
        Look::Markers => [90, 90, 90],
        Look::Silhouette => [200, 200, 196],
    }
}

/// The static background of a camera of `size`, drawn with `imageproc`.
pub fn background(params: &RenderParams, camera_index: usize, size: [u32; 2]) -> RgbImage {
    let [w, h] = size;
    let base = plain_colour(params.look);
    let mut img = RgbImage::from_pixel(w, h, Rgb(base));
    let mut rng = SplitMix64::new(params.seed, &[1, camera_index as u64]);
    match params.background {
        Background::Plain => {}
        Background::Noise => {
            // Two octaves of cell noise: blotches of 24 px and grain of 4 px.
            let salt = rng.next_u64();
            for (x, y, p) in img.enumerate_pixels_mut() {
                let coarse = cell_noise((x / 24) as i32, (y / 24) as i32, 0, salt);
                let fine = cell_noise((x / 4) as i32, (y / 4) as i32, 1, salt);
                let v = 38.0 * coarse + 16.0 * fine;
                p.0 = base.map(|b| (b as f32 + v).clamp(0.0, 255.0) as u8);
            }
        }
        Background::Clutter => {
            let area = (w as f64 * h as f64).max(1.0);
            let count = (area / 9000.0).clamp(8.0, 80.0) as usize;
            let palette = [
                natural_colour(Material::Shirt, 0),
                natural_colour(Material::Trousers, 0),
                natural_colour(Material::Skin, 0),
                natural_colour(Material::Shoe, 0),
            ];
            for _ in 0..count {
                // Half the shapes take a clothing colour: clutter that a
                // colour-based tracker can mistake for the subject.
                let colour = if rng.next_f64() < 0.5 {
                    palette[(rng.next_u64() % palette.len() as u64) as usize]
                } else {
                    [
                        rng.range(20.0, 240.0) as f32,
                        rng.range(20.0, 240.0) as f32,
                        rng.range(20.0, 240.0) as f32,
                    ]
                };
                let rgb = Rgb(colour.map(|c| c as u8));
                let cx = rng.range(0.0, w as f64) as i32;
                let cy = rng.range(0.0, h as f64) as i32;
                let rw = rng.range(0.03, 0.2) * w as f64;
                let rh = rng.range(0.03, 0.2) * h as f64;
                if rng.next_f64() < 0.5 {
                    let rect =
                        imageproc::rect::Rect::at(cx - (rw / 2.0) as i32, cy - (rh / 2.0) as i32)
                            .of_size(rw.max(1.0) as u32, rh.max(1.0) as u32);
                    imageproc::drawing::draw_filled_rect_mut(&mut img, rect, rgb);
                } else {
                    imageproc::drawing::draw_filled_ellipse_mut(
                        &mut img,
                        (cx, cy),
                        (rw / 2.0).max(1.0) as i32,
                        (rh / 2.0).max(1.0) as i32,
                        rgb,
                    );
                }
            }
            // A grain over everything, so that shapes are textured too.
            let salt = rng.next_u64();
            for (x, y, p) in img.enumerate_pixels_mut() {
                let v = 14.0 * cell_noise((x / 3) as i32, (y / 3) as i32, 2, salt);
                for c in 0..3 {
                    p.0[c] = (p.0[c] as f32 + v).clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
    img
}

/// Adds Gaussian noise of `sigma` levels to every channel (Box–Muller on
/// a generator seeded for this camera and frame).
pub fn add_noise(img: &mut RgbImage, sigma: f64, seed: u64, camera_index: usize, frame: usize) {
    if sigma <= 0.0 {
        return;
    }
    let mut rng = SplitMix64::new(seed, &[2, camera_index as u64, frame as u64]);
    let s = sigma as f32;
    let mut spare: Option<f32> = None;
    for v in img.as_mut().iter_mut() {
        let n = match spare.take() {
            Some(n) => n,
            None => {
                let u1 = (1.0 - rng.next_f64()) as f32; // (0, 1]
                let u2 = rng.next_f64() as f32;
                let r = (-2.0 * u1.ln()).sqrt();
                let (sin, cos) = (std::f32::consts::TAU * u2).sin_cos();
                spare = Some(r * sin);
                r * cos
            }
        };
        *v = (*v as f32 + s * n).round().clamp(0.0, 255.0) as u8;
    }
}
