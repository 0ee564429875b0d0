//! A static camera's background [O]: the book's VBHAS films the subject
//! with one fixed camera (§2.1.2), so a pixel that shows the backdrop in
//! most frames gives the backdrop's colour, and a block of the body that
//! lies on that colour has slid off the body. The spec's tracker has no
//! such cue (spec 02 §3.4 compares blocks with their own colour models
//! only); this is the classic background-subtraction term added to it.
//!
//! The model is the per-pixel, per-channel median of a sample of frames
//! spread over the clip, and the noise scale `σ` is the MAD of frame −
//! median over every pixel and channel of the sample (×1.4826, a normal's
//! σ). A pixel's foreground evidence is its colour distance to the median
//! in `σ` units. Where the subject stood still through most of the sample
//! the median holds the subject: the cue is a bounded term of the search's
//! cost, never a mask, and the tracker drops it for a bone whose seed block
//! already reads as background. A sample in which most pixels are far from
//! their median (a moving camera, a light change) gives no model at all.

use crate::frames::Frame;
use crate::morph_block::Block;
use crate::{Result, TrackError};
use rayon::prelude::*;

/// Evidence below this many `σ` is background; above [`FAR_SIGMA`],
/// foreground; linear between. The colour distance of pure noise over
/// three channels is below 3σ in 97 % of pixels (χ with 3 degrees of
/// freedom) [O].
const NEAR_SIGMA: f32 = 3.0;
/// See [`NEAR_SIGMA`].
const FAR_SIGMA: f32 = 6.0;
/// A sample frame with more than this fraction of its pixels over
/// [`FAR_SIGMA`] from the median does not show the model's backdrop; a
/// model whose median frame does is refused [O] (a subject of a static
/// camera covers a few per cent of the image).
const MAX_FAR_FRACTION: f64 = 0.3;
/// `σ`'s floor, in colour units: a noise-free render has a MAD of 0 [O].
const SIGMA_FLOOR: f32 = 1.0 / 255.0;
/// The median of the χ distribution with 3 degrees of freedom: the median
/// length of a 3-vector of independent N(0, 1).
const CHI3_MEDIAN: f32 = 1.5382;
/// A pixel is in the model only if at least this fraction of the sample
/// lies within [`FAR_SIGMA`] of its median [O]: the median is the
/// backdrop's while the subject covers the pixel in under half the
/// sample, and where a subject that stays near one place covered it more
/// the pixel says nothing either way; 0.6 leaves a margin over half. On
/// the report's 131 clips (a walk and a hop that stay near the middle of
/// the image) 0.8 left most of the body's pixels out of the model, and
/// with 0.5 131_03 scored under the track without the cue.
const MIN_STABLE: f32 = 0.6;
/// The largest `σ` taken for noise, colour units (10 levels of 8 bits):
/// residuals of a typical size above it are not noise but a backdrop that
/// moved under the median (a panning camera) [O].
const MAX_SIGMA: f32 = 10.0 / 255.0;

/// The per-pixel median background of a static camera and its noise.
#[derive(Debug, Clone, PartialEq)]
pub struct Background {
    width: u32,
    height: u32,
    /// The median colour per pixel, `[r, g, b, s]` as [`Frame::rgb`], `s`
    /// 1 where the pixel is stable ([`MIN_STABLE`]), else 0.
    median: Vec<[f32; 4]>,
    /// The noise scale `σ`, colour units.
    sigma: f32,
    /// The median over the sample frames of the fraction of pixels further
    /// than [`FAR_SIGMA`] from the model.
    far_fraction: f64,
}

/// The frames `k` of a sample of at most `n` spread evenly over `count`
/// frames (the first and the last among them).
pub fn background_sample(count: usize, n: usize) -> Vec<usize> {
    if n == 0 || count == 0 {
        return Vec::new();
    }
    if n >= count {
        return (0..count).collect();
    }
    if n == 1 {
        return vec![0];
    }
    let mut v: Vec<usize> = (0..n)
        .map(|i| ((i * (count - 1)) as f64 / (n - 1) as f64).round() as usize)
        .collect();
    v.dedup();
    v
}

fn median_of(v: &mut [f32]) -> f32 {
    v.sort_unstable_by(f32::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn distance(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let (r, g, bl) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    (r * r + g * g + bl * bl).sqrt()
}

impl Background {
    /// The model of `sample` (frames of one size, at least three).
    ///
    /// # Errors
    /// [`TrackError::Invalid`] for fewer than three frames, frames of
    /// different sizes, or a sample whose frames differ from their median
    /// by more than noise: typical residuals over 10 levels of 8 bits, or
    /// over 30 % of the pixels further than 6σ (a moving camera, changing
    /// light).
    pub fn from_sample<F: std::borrow::Borrow<Frame> + Sync>(sample: &[F]) -> Result<Background> {
        if sample.len() < 3 {
            return Err(TrackError::invalid(format!(
                "a background needs at least 3 frames, not {}",
                sample.len()
            )));
        }
        let sample: Vec<&Frame> = sample.iter().map(|f| f.borrow()).collect();
        let (width, height) = (sample[0].width, sample[0].height);
        if sample
            .iter()
            .any(|f| (f.width, f.height) != (width, height))
        {
            return Err(TrackError::invalid(
                "the background's frames are not all one size",
            ));
        }
        let n = (width * height) as usize;
        let median: Vec<[f32; 4]> = (0..n)
            .into_par_iter()
            .map_init(
                || vec![0.0f32; sample.len()],
                |buf, p| {
                    let mut out = [0.0f32; 4];
                    for (c, o) in out.iter_mut().take(3).enumerate() {
                        for (b, f) in buf.iter_mut().zip(&sample) {
                            *b = f.rgb[p][c];
                        }
                        *o = median_of(buf);
                    }
                    out
                },
            )
            .collect();
        // σ from the median colour distance of every pixel of the sample
        // to the model, on a histogram of 1/4096 steps (an exact median of
        // 10⁷ values would sort them all). The distance of three channels
        // of N(0, σ²) has the median 1.538σ (χ, 3 degrees of freedom); per
        // channel, 8-bit rounding of residuals of a few levels biases the
        // MAD (noise of σ = 2 levels gave a MAD of 1 level, σ 1.5).
        const BINS: usize = 4096;
        let hist = sample
            .par_iter()
            .map(|f| {
                let mut h = vec![0u64; BINS];
                for (a, b) in f.rgb.iter().zip(&median) {
                    let r = distance(a, b);
                    h[((r * BINS as f32) as usize).min(BINS - 1)] += 1;
                }
                h
            })
            .reduce(
                || vec![0u64; BINS],
                |mut a, b| {
                    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                    a
                },
            );
        let total: u64 = hist.iter().sum();
        let mut seen = 0u64;
        let mut mad_bin = 0usize;
        for (k, h) in hist.iter().enumerate() {
            seen += h;
            if 2 * seen >= total {
                mad_bin = k;
                break;
            }
        }
        let mad = (mad_bin as f32 + 0.5) / BINS as f32;
        let sigma = (mad / CHI3_MEDIAN).max(SIGMA_FLOOR);
        if sigma > MAX_SIGMA {
            return Err(TrackError::invalid(format!(
                "no static background: the sample's frames differ from their per-pixel \
                 median by {:.1} levels of 8 bits typically (at most {:.0} expected of sensor \
                 noise); a moving camera or changing light?",
                255.0 * sigma,
                255.0 * MAX_SIGMA
            )));
        }
        let far_px = FAR_SIGMA * sigma;
        let need = (MIN_STABLE * sample.len() as f32).ceil() as usize;
        let median: Vec<[f32; 4]> = median
            .into_par_iter()
            .enumerate()
            .map(|(p, mut m)| {
                let near = sample
                    .iter()
                    .filter(|f| distance(&f.rgb[p], &m) <= far_px)
                    .count();
                m[3] = if near >= need { 1.0 } else { 0.0 };
                m
            })
            .collect();
        let mut far: Vec<f64> = sample
            .par_iter()
            .map(|f| {
                let k = f
                    .rgb
                    .iter()
                    .zip(&median)
                    .filter(|(a, b)| distance(a, b) > FAR_SIGMA * sigma)
                    .count();
                k as f64 / n as f64
            })
            .collect();
        far.sort_by(f64::total_cmp);
        let far_fraction = far[far.len() / 2];
        if far_fraction > MAX_FAR_FRACTION {
            return Err(TrackError::invalid(format!(
                "no static background: in the median frame of the sample {:.0} % of the \
                 pixels are over {FAR_SIGMA}σ from their median (at most {:.0} % expected \
                 of a static camera); a moving camera or changing light?",
                100.0 * far_fraction,
                100.0 * MAX_FAR_FRACTION
            )));
        }
        Ok(Background {
            width,
            height,
            median,
            sigma,
            far_fraction,
        })
    }

    /// The noise scale `σ` (colour units, at least 1/255).
    pub fn sigma(&self) -> f32 {
        self.sigma
    }

    /// The median over the sample frames of the fraction of pixels further
    /// than 6σ from the model (the subject's share of the image, for a
    /// static camera).
    pub fn far_fraction(&self) -> f64 {
        self.far_fraction
    }

    /// The model's colour at pixel `(x, y)`, `None` where the pixel is not
    /// in the model: too few of the sample near its median (a subject
    /// that stayed there).
    pub fn colour(&self, x: u32, y: u32) -> Option<[f32; 3]> {
        let m = self.median[(y * self.width + x) as usize];
        (m[3] > 0.0).then_some([m[0], m[1], m[2]])
    }

    /// How much the pixel nearest `(x, y)` of `frame` looks like the
    /// background: 1 within 3σ of the model, 0 past 6σ, linear between;
    /// `None` off the image (or a frame of another size) and where the
    /// pixel is not in the model ([`Background::colour`]).
    #[inline]
    pub fn background_at(&self, frame: &Frame, x: f64, y: f64) -> Option<f32> {
        let (xi, yi) = (x.round(), y.round());
        if (frame.width, frame.height) != (self.width, self.height)
            || !(xi >= 0.0 && yi >= 0.0 && xi < self.width as f64 && yi < self.height as f64)
        {
            return None;
        }
        let p = yi as usize * self.width as usize + xi as usize;
        if self.median[p][3] == 0.0 {
            return None;
        }
        let z = distance(&frame.rgb[p], &self.median[p]) / self.sigma;
        Some(((FAR_SIGMA - z) / (FAR_SIGMA - NEAR_SIGMA)).clamp(0.0, 1.0))
    }

    /// The background fraction of `block`'s core in `frame`: the mean of
    /// [`Background::background_at`] over a 9 × 3 lattice along the middle
    /// 70 % of its length and the middle third of its width (the part that
    /// lies on the limb whatever its pose), over the points in the model;
    /// `None` with none.
    pub fn block_fraction(&self, frame: &Frame, block: &Block) -> Option<f64> {
        let e = block.axis();
        let en = glam::DVec2::new(-e.y, e.x);
        let (mut sum, mut k) = (0.0f64, 0usize);
        for i in 0..9 {
            let u = (0.15 + 0.7 * i as f64 / 8.0) * block.m;
            for v in [-1.0 / 6.0, 0.0, 1.0 / 6.0] {
                let p = block.anchor + u * e + v * block.n * en;
                if let Some(b) = self.background_at(frame, p.x, p.y) {
                    sum += b as f64;
                    k += 1;
                }
            }
        }
        (k > 0).then(|| sum / k as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textured backdrop (distinct colour per pixel) with, on frame `t`,
    /// a 12 px square of one colour at `x = 5 + 9t` (so no pixel is covered
    /// in more than two frames of ten), plus exact ±`noise` alternating
    /// noise on every channel; `shift` moves the backdrop `t·shift` px.
    fn scene(t: usize, noise: f32, shift: usize) -> Frame {
        scene_with(t, noise, shift, 5 + 9 * t)
    }

    /// [`scene`] with the square at `x = sq`.
    fn scene_with(t: usize, noise: f32, shift: usize, sq: usize) -> Frame {
        let (w, h) = (120u32, 40u32);
        let mut rgb = Vec::with_capacity((w * h) as usize);
        for y in 0..h as usize {
            for x in 0..w as usize {
                let xs = x + t * shift;
                let s = if (x + y + t) % 2 == 0 { noise } else { -noise };
                let mut p = [
                    0.2 + 0.6 * ((xs * 37 + y * 11) % 97) as f32 / 97.0,
                    0.2 + 0.6 * ((xs * 13 + y * 29) % 89) as f32 / 89.0,
                    0.2 + 0.6 * ((xs * 7 + y * 17) % 83) as f32 / 83.0,
                    0.0,
                ];
                if (sq..sq + 12).contains(&x) && (10..22).contains(&y) {
                    p = [0.9, 0.1, 0.1, 0.0];
                }
                for c in p.iter_mut().take(3) {
                    *c += s;
                }
                rgb.push(p);
            }
        }
        Frame {
            width: w,
            height: h,
            rgb,
        }
    }

    /// The median recovers the backdrop to the noise, σ is the noise (the
    /// residual of ±n noise is n everywhere but under the square), the
    /// moving square is foreground on every frame and the backdrop
    /// background; a block on the square reads 0, one beside it 1.
    #[test]
    fn the_median_recovers_a_backdrop_under_a_moving_square() -> Result<()> {
        let noise = 2.0 / 255.0;
        let frames: Vec<Frame> = (0..10).map(|t| scene(t, noise, 0)).collect();
        let bg = Background::from_sample(&frames)?;
        // Frame 100 has the square far off the image.
        let clean = scene(100, 0.0, 0);
        // The clean backdrop: exactly where the square never passed (the
        // median of ten values ±n, five each way), within the noise where
        // it covered one or two of the ten frames.
        for y in 0..40u32 {
            for x in 0..120u32 {
                let want = clean.rgb[(y * 120 + x) as usize];
                let got = bg.colour(x, y).unwrap();
                let tol = if (5..98).contains(&x) && (10..22).contains(&y) {
                    noise + 1e-5
                } else {
                    1e-5
                };
                for c in 0..3 {
                    assert!(
                        (got[c] - want[c]).abs() < tol,
                        "({x}, {y}): {got:?} {want:?}"
                    );
                }
            }
        }
        // Most pixels are n√3 from the median (the χ median is 1.538σ).
        let want = noise * 3f32.sqrt() / 1.5382;
        assert!((bg.sigma() - want).abs() < 0.5 / 4096.0, "{}", bg.sigma());
        // The square covers 144 of 4800 pixels.
        assert!(
            (bg.far_fraction() - 0.03).abs() < 1e-9,
            "{}",
            bg.far_fraction()
        );
        for (t, f) in frames.iter().enumerate() {
            let sq = 5.0 + 9.0 * t as f64;
            assert_eq!(bg.background_at(f, sq + 6.0, 16.0), Some(0.0), "frame {t}");
            let off = if t < 5 { sq + 40.0 } else { sq - 30.0 };
            assert_eq!(bg.background_at(f, off, 16.0), Some(1.0), "frame {t}");
        }
        let f = &frames[3];
        let on = Block {
            anchor: glam::DVec2::new(32.0, 16.0),
            m: 12.0,
            n: 6.0,
            theta: 0.0,
        };
        assert_eq!(bg.block_fraction(f, &on), Some(0.0));
        let beside = Block {
            anchor: glam::DVec2::new(80.0, 16.0),
            ..on
        };
        assert_eq!(bg.block_fraction(f, &beside), Some(1.0));
        assert_eq!(bg.background_at(f, -1.0, 3.0), None);
        assert_eq!(bg.background_at(f, 119.6, 3.0), None);
        Ok(())
    }

    /// A square that stays in one place through half the sample leaves
    /// its pixels out of the model (their median could be either); the
    /// backdrop beside it is in.
    #[test]
    fn a_subject_that_stays_is_left_out() -> Result<()> {
        // Frames 0-4: the square at x = 41..53; 5-9: off the image.
        let frames: Vec<Frame> = (0..10)
            .map(|t| scene_with(t, 2.0 / 255.0, 0, if t < 5 { 41 } else { 500 }))
            .collect();
        let bg = Background::from_sample(&frames)?;
        assert_eq!(bg.colour(47, 16), None);
        assert_eq!(bg.background_at(&frames[0], 47.0, 16.0), None);
        assert!(bg.colour(47, 5).is_some() && bg.colour(100, 16).is_some());
        assert_eq!(bg.background_at(&frames[0], 100.0, 16.0), Some(1.0));
        Ok(())
    }

    /// A camera panning 3 px a frame over the backdrop has no background:
    /// the model is refused, naming why; too small a sample is refused.
    #[test]
    fn a_moving_camera_gives_no_background() {
        let frames: Vec<Frame> = (0..10).map(|t| scene(t, 2.0 / 255.0, 3)).collect();
        let e = Background::from_sample(&frames).unwrap_err().to_string();
        assert!(e.contains("no static background"), "{e}");
        let e = Background::from_sample(&frames[..2])
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least 3"), "{e}");
    }

    #[test]
    fn samples_spread_over_the_clip() {
        assert_eq!(background_sample(10, 4), [0, 3, 6, 9]);
        assert_eq!(background_sample(3, 5), [0, 1, 2]);
        assert_eq!(background_sample(100, 1), [0]);
        assert!(background_sample(0, 5).is_empty() && background_sample(5, 0).is_empty());
    }
}
