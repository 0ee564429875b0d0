//! From a `track2d` and a camera to what the solvers use: per frame and
//! joint a viewing ray in the camera frame (lens undone), a weight, and the
//! pixel (for the brightness cue).

use crate::{ReconError, Result};
use glam::{DMat3, DVec3};
use vbhas_motion::camera::{Camera, Distortion, Intrinsics, Pose};
use vbhas_motion::{find_vbhas16, JointState, Track2d, VBHAS16_JOINTS};

/// How much an observation is trusted relative to a seen one, by state
/// `[O]`: occluded and interpolated joints were guessed by the tracker.
const GUESSED_WEIGHT: f64 = 0.5;

/// The camera the reconstruction looks through: intrinsics, lens, and the
/// world frame the output is written in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// The camera (its pose maps the output world to the camera frame).
    pub camera: Camera,
    /// Image `[width, height]`, when known.
    pub image_size: Option<[u32; 2]>,
}

impl View {
    /// A camera of focal length `focal_px` with the principal point at the
    /// image centre and the default world of spec 02 §1.2: `(Xw, Yw, Zw) =
    /// (Xc, −Yc, −Zc)`, the camera at the origin (`--focal` alone).
    pub fn focal_only(focal_px: f64, size: [u32; 2]) -> View {
        let flip = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, -1.0));
        View {
            camera: Camera {
                intrinsics: Intrinsics {
                    fx: focal_px,
                    fy: focal_px,
                    cx: 0.5 * (size[0] as f64 - 1.0),
                    cy: 0.5 * (size[1] as f64 - 1.0),
                    skew: 0.0,
                },
                distortion: Distortion::NONE,
                pose: Pose::from_rotation(&flip, nalgebra::Vector3::zeros()),
            },
            image_size: Some(size),
        }
    }

    /// [`View::focal_only`] for a camera of horizontal field of view
    /// `hfov_deg` (the focal length `0.5 · width / tan(hfov / 2)`).
    pub fn hfov_only(hfov_deg: f64, size: [u32; 2]) -> View {
        View::focal_only(
            0.5 * size[0] as f64 / (0.5 * hfov_deg).to_radians().tan(),
            size,
        )
    }

    /// World→camera rotation as glam.
    pub fn cam_from_world(&self) -> (DMat3, DVec3) {
        let r = self.camera.pose.rotation();
        let t = self.camera.pose.t;
        (
            DMat3::from_cols_slice(r.as_slice()),
            DVec3::new(t.x, t.y, t.z),
        )
    }

    /// A camera frame point in the world.
    pub fn world_from_cam(&self, p: DVec3) -> DVec3 {
        let (r, t) = self.cam_from_world();
        r.transpose() * (p - t)
    }
}

/// The track as rays: `rays[k][j]` is `(x, y, 1)` of joint `j`'s ideal
/// normalised image point in frame `k` (so `P = Z·ray`), `None` where lost.
#[derive(Debug, Clone, PartialEq)]
pub struct Observations {
    /// Source index of the first frame.
    pub first_frame: usize,
    /// Frames per second.
    pub fps: f64,
    /// Rays per frame, vbhas16 order.
    pub rays: Vec<[Option<DVec3>; 16]>,
    /// Pixels per frame (as tracked), vbhas16 order.
    pub pixels: Vec<[Option<[f64; 2]>; 16]>,
    /// Trust in each observation, `[0, 1]`: the track's reliability,
    /// halved for occluded or interpolated joints, 0 when lost.
    pub weight: Vec<[f64; 16]>,
    /// Focal length in pixels (`fx`), to express ray errors in pixels.
    pub focal_px: f64,
}

impl Observations {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.rays.len()
    }

    /// Whether there are no frames.
    pub fn is_empty(&self) -> bool {
        self.rays.is_empty()
    }
}

/// Reads camera `camera` (by name; the only one when `None`) of `track`.
///
/// # Errors
/// [`ReconError::Invalid`] for an empty track, a missing vbhas16 joint (all
/// named), an unknown camera, or an image size that differs from the
/// camera's; [`ReconError::Frame`] for a pixel the lens cannot undo.
pub fn observations(track: &Track2d, camera: Option<&str>, view: &View) -> Result<Observations> {
    track.validate()?;
    let cam = match camera {
        Some(name) => track
            .camera(name)
            .ok_or_else(|| ReconError::invalid(format!("the track has no camera '{name}'")))?,
        None if track.cameras.len() == 1 => &track.cameras[0],
        None => {
            return Err(ReconError::invalid(format!(
                "the track has {} cameras; name one",
                track.cameras.len()
            )))
        }
    };
    if cam.frames.is_empty() {
        return Err(ReconError::invalid("the track has no frames"));
    }
    let index = vbhas16_index(track)?;
    if let (Some(a), Some(b)) = (cam.image_size, view.image_size) {
        if a != b {
            return Err(ReconError::invalid(format!(
                "the track's frames are {}x{} px but the camera's images are {}x{} px",
                a[0], a[1], b[0], b[1]
            )));
        }
    }
    let k = &view.camera.intrinsics;
    let lens = &view.camera.distortion;
    let mut out = Observations {
        first_frame: track.first_frame,
        fps: track.fps,
        rays: Vec::with_capacity(cam.frames.len()),
        pixels: Vec::with_capacity(cam.frames.len()),
        weight: Vec::with_capacity(cam.frames.len()),
        focal_px: k.fx,
    };
    for (f, frame) in cam.frames.iter().enumerate() {
        let mut rays = [None; 16];
        let mut pixels = [None; 16];
        let mut weight = [0.0; 16];
        for (jn, &i) in index.iter().enumerate() {
            let Some(px) = frame.px[i] else { continue };
            let [xd, yd] = k.to_normalised(px[0], px[1]);
            let [x, y] = lens.undistort(xd, yd).map_err(|e| {
                ReconError::frame(
                    track.first_frame + f,
                    format!("{} pixel {px:?}: {e}", VBHAS16_JOINTS[jn]),
                )
            })?;
            rays[jn] = Some(DVec3::new(x, y, 1.0));
            pixels[jn] = Some(px);
            weight[jn] = frame.reliability[i] * state_weight(frame.state[i]);
        }
        out.rays.push(rays);
        out.pixels.push(pixels);
        out.weight.push(weight);
    }
    Ok(out)
}

/// How much a joint in `state` is trusted relative to a seen one.
pub(crate) fn state_weight(state: JointState) -> f64 {
    match state {
        JointState::Ok => 1.0,
        JointState::Occluded | JointState::Interpolated => GUESSED_WEIGHT,
        JointState::Lost => 0.0,
    }
}

/// The index in `track` of each vbhas16 joint.
///
/// # Errors
/// [`ReconError::Invalid`] naming every vbhas16 joint the track lacks.
pub(crate) fn vbhas16_index(track: &Track2d) -> Result<[usize; 16]> {
    find_vbhas16(|name| track.joint_index(name)).map_err(|missing| {
        ReconError::invalid(format!(
            "the track lacks the vbhas16 joints {}",
            missing.join(", ")
        ))
    })
}
