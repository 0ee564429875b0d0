//! Making cameras: a pinhole at an eye looking at a point, and a pose that
//! keeps a travelling subject's whole path in view.

use crate::{RenderError, Result};
use glam::DVec3;
use nalgebra::{Matrix3, Vector3};
use vbhas_motion::camera::{Camera, Distortion, Intrinsics, Pose};

/// A camera at `eye` looking at `target`, world `up` pointing up in the
/// image, with a horizontal field of view of `fov_deg` over an image of
/// `size` (square pixels, principal point at the image centre, which is
/// `((w − 1)/2, (h − 1)/2)` with the origin at the centre of the top-left
/// pixel).
///
/// # Errors
/// [`RenderError::Invalid`] for a field of view outside `(0, 180)`, an
/// empty size, `eye == target`, or a view direction along `up`.
pub fn look_at(
    fov_deg: f64,
    size: [u32; 2],
    eye: DVec3,
    target: DVec3,
    up: DVec3,
    distortion: Distortion,
) -> Result<Camera> {
    if !(fov_deg.is_finite() && fov_deg > 0.0 && fov_deg < 180.0) {
        return Err(RenderError::invalid(format!(
            "field of view must lie strictly between 0 and 180 degrees, found {fov_deg}"
        )));
    }
    if size[0] == 0 || size[1] == 0 {
        return Err(RenderError::invalid("image size must be positive"));
    }
    let f = vbhas_motion::camera::focal_for_hfov(fov_deg, size[0] as f64);
    let intrinsics = Intrinsics {
        fx: f,
        fy: f,
        cx: 0.5 * (size[0] as f64 - 1.0),
        cy: 0.5 * (size[1] as f64 - 1.0),
        skew: 0.0,
    };
    Ok(Camera {
        intrinsics,
        distortion,
        pose: pose_looking_at(eye, target, up)?,
    })
}

/// The world→camera pose of a camera at `eye` looking at `target` (OpenCV
/// axes: x right, y down, z forward).
///
/// # Errors
/// [`RenderError::Invalid`] when `eye == target`, a value is not finite,
/// or the view direction is parallel to `up`.
pub fn pose_looking_at(eye: DVec3, target: DVec3, up: DVec3) -> Result<Pose> {
    if !(eye.is_finite() && target.is_finite() && up.is_finite()) {
        return Err(RenderError::invalid("eye, look-at and up must be finite"));
    }
    let z = target - eye;
    if z.length() < 1e-9 {
        return Err(RenderError::invalid(
            "the eye and the look-at point coincide: no view direction",
        ));
    }
    let z = z.normalize();
    let x = z.cross(up);
    if x.length() < 1e-9 {
        return Err(RenderError::invalid(
            "the view direction is parallel to up: the camera's roll is undefined",
        ));
    }
    let x = x.normalize();
    let y = z.cross(x);
    let r = Matrix3::new(x.x, x.y, x.z, y.x, y.y, y.z, z.x, z.y, z.z);
    let t = -(r * Vector3::new(eye.x, eye.y, eye.z));
    Ok(Pose::from_rotation(&r, t))
}

/// How far the body reaches from its root, metres at 1.75 m: up to the head
/// (and raised hands), down to the feet, and sideways.
const BODY_UP_M: f64 = 1.0;
const BODY_DOWN_M: f64 = 1.0;
const BODY_SIDE_M: f64 = 0.5;
/// Share of each image half left free round the framed path.
const FRAME_MARGIN: f64 = 0.1;

/// `camera` turned into one that frames a whole path: it keeps the view
/// direction, aims at the centre of the box round `path` (a joint's world
/// positions over the motion, usually the root's) grown by the body's
/// reach, and stands back along the view direction until the body's box
/// round every path point lies inside the image with a margin (pinhole geometry; lens
/// distortion is ignored for this choice). It never comes nearer than
/// `min_distance` to the centre. One pose for the whole motion keeps the
/// camera document unchanged and the camera static, as the capture
/// chapters assume.
///
/// # Errors
/// [`RenderError::Invalid`] for an empty path or non-finite points.
pub fn frame_path(
    camera: &Camera,
    size: [u32; 2],
    path: &[DVec3],
    scale: f64,
    min_distance: f64,
) -> Result<Camera> {
    if path.is_empty() || path.iter().any(|p| !p.is_finite()) {
        return Err(RenderError::invalid(
            "--follow: the path to frame is empty or not finite",
        ));
    }
    let (mut lo, mut hi) = (path[0], path[0]);
    for p in path {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let s = scale;
    lo -= DVec3::new(BODY_SIDE_M, BODY_DOWN_M, BODY_SIDE_M) * s;
    hi += DVec3::new(BODY_SIDE_M, BODY_UP_M, BODY_SIDE_M) * s;
    let centre = 0.5 * (lo + hi);
    let rot = camera.pose.rotation();
    let k = &camera.intrinsics;
    // Normalised half extents of the image left for the box.
    let tx = (1.0 - FRAME_MARGIN) * 0.5 * size[0] as f64 / k.fx;
    let ty = (1.0 - FRAME_MARGIN) * 0.5 * size[1] as f64 / k.fy;
    let mut dist = min_distance.max(0.0);
    // Every path point's body box must fit, not the box round the whole
    // path: that is as safe and frames a path running in depth tighter.
    // Long paths are subsampled to at most 512 points, ends kept.
    let step = path.len().div_ceil(512).max(1);
    let samples = path.iter().step_by(step).chain(path.last());
    let reach_lo = DVec3::new(BODY_SIDE_M, BODY_DOWN_M, BODY_SIDE_M) * s;
    let reach_hi = DVec3::new(BODY_SIDE_M, BODY_UP_M, BODY_SIDE_M) * s;
    for p in samples {
        for i in 0..8 {
            let corner = DVec3::new(
                if i & 1 == 0 {
                    p.x - reach_lo.x
                } else {
                    p.x + reach_hi.x
                },
                if i & 2 == 0 {
                    p.y - reach_lo.y
                } else {
                    p.y + reach_hi.y
                },
                if i & 4 == 0 {
                    p.z - reach_lo.z
                } else {
                    p.z + reach_hi.z
                },
            );
            let d = corner - centre;
            let q = rot * Vector3::new(d.x, d.y, d.z);
            // Camera z of the corner is q.z + dist; it must see |q.x| within tx.
            dist = dist.max(q.x.abs() / tx - q.z).max(q.y.abs() / ty - q.z);
        }
    }
    // The camera stands at centre − dist·(view direction).
    let view = Vector3::new(rot[(2, 0)], rot[(2, 1)], rot[(2, 2)]);
    let c = Vector3::new(centre.x, centre.y, centre.z) - view * dist;
    Ok(Camera {
        pose: Pose {
            rvec: camera.pose.rvec,
            t: -(rot * c),
        },
        ..*camera
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_centres_the_target_and_keeps_up_up() {
        let cam = look_at(
            50.0,
            [640, 480],
            DVec3::new(0.0, 1.5, 5.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::Y,
            Distortion::NONE,
        )
        .unwrap();
        let c = cam.project(&Vector3::new(0.0, 1.0, 0.0)).unwrap();
        assert!(
            (c[0] - 319.5).abs() < 1e-9 && (c[1] - 239.5).abs() < 1e-9,
            "{c:?}"
        );
        // A point above the target is higher in the image (smaller v); one to
        // the world's +X is to the right seen from +Z.
        let above = cam.project(&Vector3::new(0.0, 1.5, 0.0)).unwrap();
        assert!(above[1] < c[1]);
        let right = cam.project(&Vector3::new(0.5, 1.0, 0.0)).unwrap();
        assert!(right[0] > c[0]);
        // 50° across 640 px.
        let edge = cam.project(&Vector3::new(0.0, 1.0, 0.0)).unwrap();
        assert!(edge[0] > 0.0);
        assert!(look_at(
            0.0,
            [640, 480],
            DVec3::ZERO,
            DVec3::Z,
            DVec3::Y,
            Distortion::NONE
        )
        .is_err());
        assert!(look_at(
            50.0,
            [640, 480],
            DVec3::ZERO,
            DVec3::Y,
            DVec3::Y,
            Distortion::NONE
        )
        .is_err());
    }

    #[test]
    fn frame_path_keeps_every_point_in_view() {
        let cam = look_at(
            50.0,
            [320, 240],
            DVec3::new(0.0, 1.0, 3.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::Y,
            Distortion::NONE,
        )
        .unwrap();
        let path: Vec<DVec3> = (0..50)
            .map(|i| DVec3::new(-4.0 + 0.2 * i as f64, 0.9, 1.0))
            .collect();
        let framed = frame_path(&cam, [320, 240], &path, 1.0, 3.0).unwrap();
        for p in &path {
            for dy in [-1.0, 1.0] {
                let q = framed.project(&Vector3::new(p.x, p.y + dy, p.z)).unwrap();
                assert!(
                    q[0] >= 0.0 && q[0] <= 319.0 && q[1] >= 0.0 && q[1] <= 239.0,
                    "{q:?}"
                );
            }
        }
        assert_eq!(framed.pose.rvec, cam.pose.rvec);
    }
}
