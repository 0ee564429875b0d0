//! The first-frame cues that pick one of a joint's two roots: anatomy rules
//! and HLS brightness (book §2.1.3.2; spec 02 §3.10, rule formalisation
//! ours).

use crate::model::{j, BodyModel, RIGID_PAIRS};
use glam::DVec3;
use image::RgbImage;

const SIN_30: f64 = 0.5;
const SIN_45: f64 = std::f64::consts::FRAC_1_SQRT_2;
const SIN_60: f64 = 0.866_025_403_784_438_6;
/// The knee may sit this far behind the hip–ankle line, metres.
const KNEE_BACK_M: f64 = 0.01;

fn unit(v: DVec3) -> DVec3 {
    v.try_normalize().unwrap_or(DVec3::ZERO)
}

/// `(x, y, z)` of a frame built from a left–right axis and an up vector:
/// `x = unit(left − right)`, `y` = the part of `up` perpendicular to it,
/// `z = x × y` (forward).
fn frame(left: DVec3, right: DVec3, up: DVec3) -> (DVec3, DVec3, DVec3) {
    let x = unit(left - right);
    let y = unit(up - x * up.dot(x));
    (x, y, x.cross(y))
}

/// Whether `cand` for joint `joint` breaks a rule, given the joints known
/// so far (`p`; at least every joint solved before `joint` in
/// [`crate::model::SOLVE_ORDER`]).
pub fn violates(joint: usize, cand: DVec3, p: &[DVec3; 16]) -> bool {
    let (ls, rs, chest) = (p[j::L_SHOULDER], p[j::R_SHOULDER], p[j::CHEST]);
    let (_, yb, zb) = frame(ls, rs, (ls + rs) * 0.5 - chest);
    let pelvis = || frame(p[j::L_HIP], p[j::R_HIP], chest - p[j::ROOT]);
    match joint {
        j::NECK => (cand - chest).dot(yb) <= 0.0,
        j::HEAD => unit(cand - p[j::NECK]).dot(zb) < -SIN_45,
        j::L_ELBOW | j::R_ELBOW => {
            let s = if joint == j::L_ELBOW { ls } else { rs };
            unit(cand - s).dot(zb) < -SIN_60
        }
        j::L_WRIST | j::R_WRIST => {
            let (s, e) = if joint == j::L_WRIST {
                (ls, p[j::L_ELBOW])
            } else {
                (rs, p[j::R_ELBOW])
            };
            let upper = unit(e - s);
            let fore = unit(cand - e);
            // The book's example: a forearm pointing back while the upper
            // arm points forward; and no elbow bent past 160°.
            (upper.dot(zb) > 0.5 && fore.dot(zb) < -0.5)
                || upper.dot(fore) < (160f64).to_radians().cos()
        }
        j::ROOT => unit(cand - chest).dot(-yb) < (60f64).to_radians().cos(),
        j::L_KNEE | j::R_KNEE => {
            let hip = if joint == j::L_KNEE {
                p[j::L_HIP]
            } else {
                p[j::R_HIP]
            };
            unit(cand - hip).dot(pelvis().2) < -SIN_30
        }
        j::L_ANKLE | j::R_ANKLE => {
            let (hip, knee) = if joint == j::L_ANKLE {
                (p[j::L_HIP], p[j::L_KNEE])
            } else {
                (p[j::R_HIP], p[j::R_KNEE])
            };
            let seg = cand - hip;
            let t = if seg.length_squared() > 0.0 {
                ((knee - hip).dot(seg) / seg.length_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            pelvis().2.dot(knee - (hip + seg * t)) < -KNEE_BACK_M
        }
        _ => false,
    }
}

/// How far a root may break a rigid distance of the skeleton, as a share
/// of the distance `[O]`: 1 % (a few mm on the trunk; a mirror root often
/// keeps the distances to within a centimetre, and an absolute 1 cm
/// decided worse in T-REC-1, `crates/recon/README.md`).
const RIGID_TOL: f64 = 0.01;

/// Whether `cand` for `joint` breaks one of the skeleton's rigid distances
/// to a joint already placed (`placed`): the pairs of
/// [`crate::model::RIGID_PAIRS`] inside the trunk's two rigid bodies (the
/// chest with neck and shoulders, the root with hips and chest), which no
/// vbhas16 pose changes (`[O]`, a rule beyond the book's; the bones
/// themselves hold by construction).
pub(crate) fn breaks_rigid(
    joint: usize,
    cand: DVec3,
    p: &[DVec3; 16],
    placed: &[bool; 16],
    model: &BodyModel,
) -> bool {
    RIGID_PAIRS.iter().zip(model.rigid).any(|(&(a, b), d)| {
        let other = match (a == joint, b == joint) {
            (true, _) => b,
            (_, true) => a,
            _ => return false,
        };
        placed[other] && (cand.distance(p[other]) - d).abs() > RIGID_TOL * d
    })
}

/// Mean HLS lightness `(max + min)/2` of the `window`×`window` pixels
/// round `px` (in [0, 1]); samples outside the image are skipped, `None`
/// when none is inside.
pub fn lightness(image: &RgbImage, px: [f64; 2], window: u32) -> Option<f64> {
    let (w, h) = image.dimensions();
    let half = (window / 2) as i64;
    let (cx, cy) = (px[0].round() as i64, px[1].round() as i64);
    let (mut sum, mut n) = (0.0, 0u32);
    for y in cy - half..=cy + half {
        for x in cx - half..=cx + half {
            if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                continue;
            }
            let c = image.get_pixel(x as u32, y as u32).0;
            let (hi, lo) = (
                c.iter().max().copied().unwrap_or(0),
                c.iter().min().copied().unwrap_or(0),
            );
            sum += (hi as f64 + lo as f64) / (2.0 * 255.0);
            n += 1;
        }
    }
    (n > 0).then(|| sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An upright body facing +z... in the camera frame the subject faces
    /// the camera (−z): left shoulder at +x seen from behind is camera −x.
    fn body() -> [DVec3; 16] {
        let mut p = [DVec3::ZERO; 16];
        // World-like axes: x left, y up, z forward.
        p[j::CHEST] = DVec3::new(0.0, 1.3, 0.0);
        p[j::L_SHOULDER] = DVec3::new(0.17, 1.47, 0.0);
        p[j::R_SHOULDER] = DVec3::new(-0.17, 1.47, 0.0);
        p[j::ROOT] = DVec3::new(0.0, 1.0, 0.0);
        p[j::L_HIP] = DVec3::new(0.1, 0.95, 0.0);
        p[j::R_HIP] = DVec3::new(-0.1, 0.95, 0.0);
        p[j::L_ELBOW] = DVec3::new(0.2, 1.17, 0.0);
        p[j::L_KNEE] = DVec3::new(0.1, 0.53, 0.05);
        p
    }

    #[test]
    fn rules_reject_the_anatomically_impossible_root() {
        let p = body();
        // A knee bent backwards (ankle in front of the knee line).
        assert!(violates(j::L_ANKLE, DVec3::new(0.1, 0.12, 0.2), &p));
        assert!(!violates(j::L_ANKLE, DVec3::new(0.1, 0.12, -0.1), &p));
        // A neck below the chest; a root above it.
        assert!(violates(j::NECK, DVec3::new(0.0, 1.2, 0.0), &p));
        assert!(!violates(j::NECK, DVec3::new(0.0, 1.5, 0.0), &p));
        assert!(violates(j::ROOT, DVec3::new(0.0, 1.6, 0.0), &p));
        // Upper arm forward, forearm back.
        let mut q = p;
        q[j::L_ELBOW] = DVec3::new(0.17, 1.3, 0.25);
        assert!(violates(j::L_WRIST, DVec3::new(0.17, 1.25, 0.0), &q));
        assert!(!violates(j::L_WRIST, DVec3::new(0.17, 1.25, 0.5), &q));
        // Hip hyperextension beyond 30°.
        assert!(violates(j::L_KNEE, DVec3::new(0.1, 0.7, -0.3), &p));
    }

    #[test]
    fn rigid_distances_reject_a_hip_off_its_pelvis() {
        // The body's own rest pose as the model: its trunk distances hold.
        let p = body();
        let offsets = std::array::from_fn(|k| {
            vbhas_motion::VBHAS16_PARENTS[k].map_or(DVec3::ZERO, |q| p[k] - p[q])
        });
        let model = BodyModel::from_offsets(offsets).unwrap();
        let mut placed = [false; 16];
        for k in [j::CHEST, j::L_SHOULDER, j::R_SHOULDER, j::ROOT, j::L_HIP] {
            placed[k] = true;
        }
        assert!(!breaks_rigid(j::R_HIP, p[j::R_HIP], &p, &placed, &model));
        // The right hip swung 8 cm forward on its bone from the root: the
        // chest and the other hip are now the wrong distance away.
        let swung = p[j::ROOT] + DVec3::new(-0.06, -0.05, 0.08).normalize() * model.bone[j::R_HIP];
        assert!(breaks_rigid(j::R_HIP, swung, &p, &placed, &model));
        // Not placed, a partner does not count.
        placed[j::L_HIP] = false;
        placed[j::CHEST] = false;
        assert!(!breaks_rigid(j::R_HIP, swung, &p, &placed, &model));
    }

    #[test]
    fn lightness_is_the_hls_mean_over_the_window() {
        let mut img = RgbImage::new(20, 20);
        for (x, _, px) in img.enumerate_pixels_mut() {
            *px = if x < 10 {
                image::Rgb([255, 0, 0])
            } else {
                image::Rgb([255, 255, 255])
            };
        }
        assert!((lightness(&img, [3.0, 3.0], 7).unwrap() - 0.5).abs() < 1e-12);
        assert!((lightness(&img, [16.0, 3.0], 7).unwrap() - 1.0).abs() < 1e-12);
        // Half the window outside the image is skipped.
        assert!((lightness(&img, [19.0, 0.0], 7).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(lightness(&img, [-10.0, 3.0], 7), None);
    }
}
