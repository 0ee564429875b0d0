//! Rendering a motion's frames through one or more cameras, in parallel,
//! with the ground truth of every joint in every frame and camera.

use crate::body::{all_parts, BodyPose, Mannequin};
use crate::look::{add_noise, RenderParams};
use crate::raster::{render_into, FrameBuffers, View};
use crate::{RenderError, Result};
use image::RgbImage;
use rayon::prelude::*;
use vbhas_motion::camera::Camera;
use vbhas_motion::{
    CameraTrack, JointMap, JointState, Motion, Points3d, Points3dFrame, Track2d, Track2dFrame,
    VBHAS16_JOINTS, VBHAS16_PARENTS,
};

/// A joint is hidden when the surface on its pixel belongs to a part not
/// attached to it and lies at least this much nearer the camera, metres
/// \[O\]: clearly in front, not merely grazing the joint's own limb.
pub const OCCLUSION_MARGIN_M: f64 = 0.03;

/// One camera to render through.
#[derive(Debug, Clone)]
pub struct CameraSpec {
    /// Its name (`cam0` for a lone camera, the rig's names otherwise).
    pub name: String,
    /// The camera.
    pub camera: Camera,
    /// Image `[width, height]`.
    pub size: [u32; 2],
}

/// What to render: a motion, how it maps onto vbhas16, the frames
/// `[start, end)` and the cameras.
#[derive(Debug, Clone, Copy)]
pub struct Job<'a> {
    /// The motion (already resampled to the output frame rate).
    pub motion: &'a Motion,
    /// Its mapping onto vbhas16.
    pub map: &'a JointMap,
    /// Frames `[start, end)` of `motion` to render.
    pub frames: (usize, usize),
    /// The cameras.
    pub cameras: &'a [CameraSpec],
    /// Look, background, noise, blur, seed.
    pub params: RenderParams,
}

/// One rendered frame, as handed to the caller's sink.
#[derive(Debug)]
pub struct RenderedFrame<'a> {
    /// Index into [`Job::cameras`].
    pub camera: usize,
    /// The motion's frame index.
    pub frame: usize,
    /// The image.
    pub image: &'a RgbImage,
    /// How many pixels show the body (0: the camera saw nothing of it).
    pub body_pixels: usize,
}

/// The truth of a rendered sequence.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// Every vbhas16 joint's pixel, in every frame and camera, with its
    /// state from the depth buffer (`ok`, `occluded`, or `lost` when behind
    /// the camera); reliability 1 (0 for `lost`); `first_frame` is the
    /// range's start.
    pub track2d: Track2d,
    /// World joint positions of the rendered frames, metres.
    pub points3d: Points3d,
    /// `(camera, frame)` of every frame whose image shows nothing of the
    /// subject.
    pub empty: Vec<(usize, usize)>,
}

/// The states of the 16 joints of `pose` in the frame whose depth and part
/// buffers are `buffers`.
///
/// A joint outside the image is `occluded` (not visible in the frame); one
/// behind the camera is `lost`, with no pixel.
pub fn joint_truth(view: &View, pose: &BodyPose, buffers: &FrameBuffers) -> Track2dFrame {
    let parts = all_parts();
    let [w, h] = view.size;
    let mut out = Track2dFrame::lost(16);
    for (i, x) in pose.joints.iter().enumerate() {
        let xw = nalgebra::Vector3::new(x.x, x.y, x.z);
        // Behind the camera, or so near its plane that the pixel is not a
        // number: no pixel.
        let Some(px) = view
            .camera
            .project(&xw)
            .filter(|p| p[0].is_finite() && p[1].is_finite())
        else {
            continue;
        };
        let z = view.to_camera(*x).z;
        out.px[i] = Some(px);
        out.reliability[i] = 1.0;
        let (u, v) = (px[0].round(), px[1].round());
        out.state[i] = if !(u >= 0.0 && v >= 0.0 && u < w as f64 && v < h as f64) {
            JointState::Occluded
        } else {
            match buffers.part_at(u as u32, v as u32) {
                Some((pid, depth))
                    if !parts[pid].attached.contains(&i)
                        && (depth as f64) < z - OCCLUSION_MARGIN_M * pose.scale =>
                {
                    JointState::Occluded
                }
                _ => JointState::Ok,
            }
        };
    }
    out
}

/// The pose `offset` frames (in `[-1, 1]`) from frame `k`, between the
/// neighbouring frames (clamped at the ends).
fn pose_at(poses: &[BodyPose], k: usize, offset: f64) -> BodyPose {
    if offset < 0.0 && k > 0 {
        poses[k].lerp(&poses[k - 1], -offset)
    } else if offset > 0.0 && k + 1 < poses.len() {
        poses[k].lerp(&poses[k + 1], offset)
    } else {
        poses[k]
    }
}

/// Scratch of one worker thread.
struct Scratch {
    buffers: FrameBuffers,
    image: RgbImage,
    sub: RgbImage,
}

impl Scratch {
    fn new(size: [u32; 2]) -> Scratch {
        Scratch {
            buffers: FrameBuffers::new(size),
            image: RgbImage::new(size[0], size[1]),
            sub: RgbImage::new(size[0], size[1]),
        }
    }
}

/// Renders one frame: the centre sample (whose depth buffer gives the
/// truth), the other blur samples averaged in, then sensor noise.
fn render_frame(
    view: &View,
    poses: &[BodyPose],
    k: usize,
    params: &RenderParams,
    s: &mut Scratch,
) -> Result<(Track2dFrame, usize)> {
    let samples = params.blur_samples.max(1);
    let centre = pose_at(poses, k, 0.0);
    let mut covered = render_into(view, &centre, params.look, &mut s.buffers, &mut s.image)?;
    let truth = joint_truth(view, &centre, &s.buffers);
    if samples > 1 {
        // Samples spread evenly over the frame time, centred on it.
        s.buffers.accum.clear();
        s.buffers
            .accum
            .extend(s.image.as_raw().iter().map(|&v| v as u16));
        for i in 0..samples {
            let offset = (i as f64 + 0.5) / samples as f64 - 0.5;
            if offset.abs() < 1e-12 {
                continue;
            }
            let pose = pose_at(poses, k, offset);
            covered += render_into(view, &pose, params.look, &mut s.buffers, &mut s.sub)?;
            for (a, &v) in s.buffers.accum.iter_mut().zip(s.sub.as_raw()) {
                *a += v as u16;
            }
        }
        let n = samples as u16;
        for (o, &a) in s.image.iter_mut().zip(&s.buffers.accum) {
            *o = ((a + n / 2) / n) as u8;
        }
    }
    add_noise(&mut s.image, params.noise_sigma, params.seed, view.index, k);
    Ok((truth, covered))
}

/// Renders every frame of `job` through every camera, in parallel over
/// frames, handing each image to `sink` (which may encode and write it) as
/// it is done; returns the truth.
///
/// Images depend only on the job and each frame's own seed, never on the
/// order threads finish in: the same job gives the same bytes.
///
/// # Errors
/// [`RenderError::Invalid`] for an empty or out-of-range frame range, a
/// camera with a bad size, no cameras; whatever `sink` returns.
pub fn render_sequence<F>(job: &Job, sink: F) -> Result<Rendered>
where
    F: Fn(RenderedFrame) -> Result<()> + Sync,
{
    let (start, end) = job.frames;
    let total = job.motion.frames();
    if start >= end || end > total {
        return Err(RenderError::invalid(format!(
            "frame range {start}:{end} is empty or past the end of the motion's {total} frames"
        )));
    }
    if job.cameras.is_empty() {
        return Err(RenderError::invalid("no camera to render through"));
    }
    let mannequin = Mannequin::new(job.motion, job.map)?;
    let poses = mannequin.poses(job.motion)?;
    let views: Vec<View> = job
        .cameras
        .iter()
        .enumerate()
        .map(|(i, c)| {
            View::new(&c.camera, c.size, i, &job.params)
                .map_err(|e| RenderError::invalid(format!("camera {:?}: {e}", c.name)))
        })
        .collect::<Result<_>>()?;
    let items: Vec<(usize, usize)> = (0..views.len())
        .flat_map(|c| (start..end).map(move |k| (c, k)))
        .collect();
    let results: Vec<(Track2dFrame, usize)> = items
        .par_iter()
        .map_init(
            || None::<Scratch>,
            |scratch, &(c, k)| {
                let view = &views[c];
                let s = match scratch {
                    Some(s) if s.image.dimensions() == (view.size[0], view.size[1]) => s,
                    _ => scratch.insert(Scratch::new(view.size)),
                };
                let (truth, covered) = render_frame(view, &poses, k, &job.params, s)?;
                sink(RenderedFrame {
                    camera: c,
                    frame: k,
                    image: &s.image,
                    body_pixels: covered,
                })?;
                Ok((truth, covered))
            },
        )
        .collect::<Result<_>>()?;
    let n = end - start;
    let mut empty = Vec::new();
    let cameras = job
        .cameras
        .iter()
        .enumerate()
        .map(|(c, spec)| CameraTrack {
            name: spec.name.clone(),
            image_size: Some(spec.size),
            frames: results[c * n..(c + 1) * n]
                .iter()
                .enumerate()
                .map(|(i, (truth, covered))| {
                    if *covered == 0 {
                        empty.push((c, start + i));
                    }
                    truth.clone()
                })
                .collect(),
        })
        .collect();
    let joints: Vec<String> = VBHAS16_JOINTS.iter().map(|s| s.to_string()).collect();
    let track2d = Track2d {
        fps: job.motion.fps(),
        first_frame: start,
        joints: joints.clone(),
        cameras,
    };
    let mut points3d = Points3d::new(job.motion.fps(), joints, VBHAS16_PARENTS.to_vec());
    points3d.frames = poses[start..end]
        .iter()
        .map(|p| Points3dFrame {
            positions: p.joints.iter().map(|&x| Some(x)).collect(),
            confidence: vec![1.0; 16],
        })
        .collect();
    Ok(Rendered {
        track2d,
        points3d,
        empty,
    })
}
