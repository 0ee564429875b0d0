//! Sparse pyramidal Lucas–Kanade optical flow (Bouguet's formulation) with
//! a forward–backward check \[O\]: the motion cue of trunk and limb blocks.
//! The book's tracker (ch 2.1.2; spec 02 §3.6) predicts a block's angle
//! from its own past angles only; the flow measures where points of the
//! bone went between two frames from the images themselves.
//!
//! Written here because no crate of the workspace's lists offers it
//! (`imageproc` has no Lucas–Kanade; no `opencv` binding is installed, and
//! DESIGN §5 keeps native libraries out): a pyramid of luminance images and
//! an iterative 2×2 solve per level are about a hundred lines.

use crate::frames::Frame;
use glam::DVec2;

/// One luminance image, row-major.
#[derive(Debug, Clone)]
struct Gray {
    w: usize,
    h: usize,
    v: Vec<f32>,
}

impl Gray {
    /// The value at `(x, y)` (pixel centres at integers), bilinear, the
    /// border repeated outside.
    #[inline]
    fn at(&self, x: f64, y: f64) -> f32 {
        let x = x.clamp(0.0, (self.w - 1) as f64);
        let y = y.clamp(0.0, (self.h - 1) as f64);
        let (x0, y0) = (x as usize, y as usize);
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let (x1, y1) = ((x0 + 1).min(self.w - 1), (y0 + 1).min(self.h - 1));
        let r0 = &self.v[y0 * self.w..];
        let r1 = &self.v[y1 * self.w..];
        let top = r0[x0] + fx * (r0[x1] - r0[x0]);
        let bottom = r1[x0] + fx * (r1[x1] - r1[x0]);
        top + fy * (bottom - top)
    }

    /// Half the size: a `[1 2 1]/4` blur each way, then every second pixel.
    fn half(&self) -> Gray {
        let (w, h) = (self.w.div_ceil(2), self.h.div_ceil(2));
        let px = |x: isize, y: isize| {
            let x = x.clamp(0, self.w as isize - 1) as usize;
            let y = y.clamp(0, self.h as isize - 1) as usize;
            self.v[y * self.w + x]
        };
        let mut v = Vec::with_capacity(w * h);
        for y in 0..h as isize {
            for x in 0..w as isize {
                let (cx, cy) = (2 * x, 2 * y);
                let row = |yy: isize| px(cx - 1, yy) + 2.0 * px(cx, yy) + px(cx + 1, yy);
                v.push((row(cy - 1) + 2.0 * row(cy) + row(cy + 1)) / 16.0);
            }
        }
        Gray { w, h, v }
    }
}

/// A frame's luminance at full resolution and `levels − 1` halvings.
#[derive(Debug, Clone)]
pub struct Pyramid {
    levels: Vec<Gray>,
}

impl Pyramid {
    /// The pyramid of `frame` (Rec. 601 luma of its sRGB values), at least
    /// one level, halving while both sides stay over 16 px.
    pub fn new(frame: &Frame, levels: usize) -> Pyramid {
        let base = Gray {
            w: frame.width as usize,
            h: frame.height as usize,
            v: frame
                .rgb
                .iter()
                .map(|p| 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2])
                .collect(),
        };
        let mut out = vec![base];
        while out.len() < levels.max(1) {
            let last = &out[out.len() - 1];
            if last.w < 32 || last.h < 32 {
                break;
            }
            out.push(last.half());
        }
        Pyramid { levels: out }
    }
}

/// Settings of the flow of one point.
#[derive(Debug, Clone, Copy)]
pub struct FlowParams {
    /// Window half-size at every level, px (the window is `2r + 1` square).
    pub radius: usize,
    /// Gauss–Newton steps per level at most.
    pub iterations: usize,
    /// A point whose backward flow lands further than this from where it
    /// started, px at full resolution, is rejected.
    pub fb_max_px: f64,
    /// A point whose window's mean absolute residual after the flow is over
    /// this (luma in `[0, 1]`) is rejected: the patch was not found.
    pub max_residual: f64,
}

impl Default for FlowParams {
    fn default() -> Self {
        FlowParams {
            radius: 7,
            iterations: 20,
            fb_max_px: 1.0,
            max_residual: 0.06,
        }
    }
}

/// The smallest eigenvalue of the window's structure tensor (per pixel)
/// under which the flow is not solved: a flat or one-directional window
/// does not fix both components.
const MIN_EIGEN: f64 = 1e-5;

/// Where `p` of `prev` is in `next` by pyramidal Lucas–Kanade (Bouguet
/// 2000), and the window's mean absolute residual there; `None` where a
/// level's window is too flat to solve or the point leaves the image.
pub fn lk(prev: &Pyramid, next: &Pyramid, p: DVec2, params: &FlowParams) -> Option<(DVec2, f64)> {
    let n = prev.levels.len().min(next.levels.len());
    let r = params.radius as isize;
    let mut guess = DVec2::ZERO;
    let mut residual = f64::INFINITY;
    for l in (0..n).rev() {
        let (i, j) = (&prev.levels[l], &next.levels[l]);
        let s = (1u32 << l) as f64;
        let u = p / s;
        // The window's gradients on `prev` (central differences), fixed
        // over the iterations (Bouguet: only the next image is resampled).
        let mut win = Vec::with_capacity(((2 * r + 1) * (2 * r + 1)) as usize);
        let (mut gxx, mut gxy, mut gyy) = (0.0f64, 0.0f64, 0.0f64);
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (u.x + dx as f64, u.y + dy as f64);
                let ix = 0.5 * (i.at(x + 1.0, y) - i.at(x - 1.0, y)) as f64;
                let iy = 0.5 * (i.at(x, y + 1.0) - i.at(x, y - 1.0)) as f64;
                gxx += ix * ix;
                gxy += ix * iy;
                gyy += iy * iy;
                win.push((x, y, i.at(x, y) as f64, ix, iy));
            }
        }
        let count = win.len() as f64;
        let det = gxx * gyy - gxy * gxy;
        let tr = gxx + gyy;
        let min_eig = 0.5 * (tr - (tr * tr - 4.0 * det).max(0.0).sqrt());
        if min_eig / count < MIN_EIGEN {
            return None;
        }
        let mut v = DVec2::ZERO;
        for _ in 0..params.iterations {
            let (mut bx, mut by) = (0.0, 0.0);
            for &(x, y, iv, ix, iy) in &win {
                let d = iv - j.at(x + guess.x + v.x, y + guess.y + v.y) as f64;
                bx += d * ix;
                by += d * iy;
            }
            let eta = DVec2::new(gyy * bx - gxy * by, gxx * by - gxy * bx) / det;
            v += eta;
            if eta.length() < 0.003 {
                break;
            }
        }
        let d = guess + v;
        if l == 0 {
            residual = win
                .iter()
                .map(|&(x, y, iv, ..)| (iv - j.at(x + d.x, y + d.y) as f64).abs())
                .sum::<f64>()
                / count;
            guess = d;
        } else {
            guess = 2.0 * d;
        }
    }
    let q = p + guess;
    let b = &next.levels[0];
    let inside = q.x >= 0.0 && q.y >= 0.0 && q.x <= (b.w - 1) as f64 && q.y <= (b.h - 1) as f64;
    (inside && q.is_finite()).then_some((q, residual))
}

/// Where `p` of `prev` is in `next`, only if the flow passes its checks:
/// the window is found (residual) and the flow back from there returns
/// within `fb_max_px` of `p` (an occluded point, or one on a limb crossing
/// another, flows somewhere else and does not come back).
pub fn flow_checked(
    prev: &Pyramid,
    next: &Pyramid,
    p: DVec2,
    params: &FlowParams,
) -> Option<DVec2> {
    let (q, res) = lk(prev, next, p, params)?;
    if res > params.max_residual {
        return None;
    }
    let (back, _) = lk(next, prev, q, params)?;
    (back.distance(p) <= params.fb_max_px).then_some(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth texture (a sum of blobs and waves) at any real point, so a
    /// shifted or rotated image is exact.
    fn texture(x: f64, y: f64) -> f32 {
        let mut v = 0.5 + 0.15 * (x * 0.21 + y * 0.07).sin() + 0.1 * (y * 0.17 - x * 0.05).cos();
        for (cx, cy, s) in [(40.0, 50.0, 6.0), (90.0, 30.0, 9.0), (70.0, 90.0, 5.0)] {
            let d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
            v += 0.2 * (-d2 / (2.0 * s * s)).exp();
        }
        v as f32
    }

    /// A frame of `w × h` whose pixel `(x, y)` shows `f(x, y)` in grey.
    fn frame(w: u32, h: u32, f: impl Fn(f64, f64) -> f32) -> Frame {
        let mut rgb = Vec::with_capacity((w * h) as usize);
        for y in 0..h {
            for x in 0..w {
                let v = f(x as f64, y as f64);
                rgb.push([v, v, v, 0.0]);
            }
        }
        Frame {
            width: w,
            height: h,
            rgb,
        }
    }

    /// A known sub-pixel shift is recovered to 0.05 px at several points,
    /// through the pyramid (the shift is over a window's half-size).
    #[test]
    fn recovers_a_subpixel_shift() {
        let shift = DVec2::new(3.37, -2.61);
        let a = Pyramid::new(&frame(128, 128, texture), 3);
        let b = Pyramid::new(
            &frame(128, 128, |x, y| texture(x - shift.x, y - shift.y)),
            3,
        );
        let p = FlowParams::default();
        for pt in [(40.0, 50.0), (64.0, 64.0), (88.5, 33.25), (70.0, 85.0)] {
            let pt = DVec2::new(pt.0, pt.1);
            let q = flow_checked(&a, &b, pt, &p).expect("a textured point flows");
            let err = (q - pt - shift).length();
            assert!(
                err < 0.05,
                "at {pt}: flow {} want {shift}, error {err}",
                q - pt
            );
        }
        // A point not moved stays put.
        let q = flow_checked(&a, &a, DVec2::new(64.0, 64.0), &p).unwrap();
        assert!(q.distance(DVec2::new(64.0, 64.0)) < 1e-6);
    }

    /// Under a 4° rotation about the centre, the blobs' centres 27–42 px
    /// out move 1.9–2.9 px along their arcs, and each is found within
    /// 0.3 px (a small rotation is a local shift to the window's first
    /// order).
    #[test]
    fn follows_a_rotation() {
        let (c, a) = (DVec2::new(64.0, 64.0), 4f64.to_radians());
        let rot = |p: DVec2, a: f64| c + DVec2::from_angle(a).rotate(p - c);
        let i = Pyramid::new(&frame(128, 128, texture), 3);
        let j = Pyramid::new(
            &frame(128, 128, |x, y| {
                let q = rot(DVec2::new(x, y), -a);
                texture(q.x, q.y)
            }),
            3,
        );
        let p = FlowParams::default();
        for pt in [(40.0, 50.0), (90.0, 30.0), (70.0, 90.0)] {
            let pt = DVec2::new(pt.0, pt.1);
            let want = rot(pt, a);
            let q = flow_checked(&i, &j, pt, &p).expect("a rotated point flows");
            assert!(q.distance(want) < 0.3, "at {pt}: {q}, want {want}");
        }
    }

    /// A point covered in the next frame by an occluder (another texture
    /// over a 30 px square) is rejected, while a point of the same pair
    /// away from it is found.
    #[test]
    fn rejects_an_occluded_point() {
        let shift = DVec2::new(1.5, 0.5);
        let i = Pyramid::new(&frame(128, 128, texture), 3);
        let j = Pyramid::new(
            &frame(128, 128, |x, y| {
                if (x - 40.0).abs() < 15.0 && (y - 50.0).abs() < 15.0 {
                    0.3 + 0.3 * ((x * 0.9).sin() * (y * 0.7).cos()) as f32
                } else {
                    texture(x - shift.x, y - shift.y)
                }
            }),
            3,
        );
        let p = FlowParams::default();
        assert!(flow_checked(&i, &j, DVec2::new(40.0, 50.0), &p).is_none());
        let free = DVec2::new(95.0, 90.0);
        let q = flow_checked(&i, &j, free, &p).expect("the free point flows");
        assert!((q - free - shift).length() < 0.05, "{q}");
    }

    /// A flat window is not solved.
    #[test]
    fn refuses_a_flat_window() {
        let i = Pyramid::new(&frame(64, 64, |_, _| 0.5), 3);
        assert!(lk(&i, &i, DVec2::new(32.0, 32.0), &FlowParams::default()).is_none());
    }
}
