//! Synthetic video with exact ground truth: a solid mannequin posed by any
//! motion that maps onto `vbhas16`, rendered on the CPU through a calibrated
//! camera (Brown–Conrady distortion included), with the true pixel,
//! visibility and world position of every joint in every frame.
//!
//! Every capture stage of the book is measured on such video: tracking
//! (ch 2, 3, 4), calibration and reconstruction. The same renderer is a
//! preview of any BVH as frames, from any camera, with no GPU or window.
//!
//! The body is 18 capsules ([`Mannequin`]: trunk, shoulders, neck, head,
//! limbs, hands and feet) round the exact forward kinematics of the source
//! skeleton's mapped joints; [`render_into`] ray-casts them through the
//! camera's per-pixel rays into a depth buffer and a part-id buffer, so
//! self-occlusion is real; [`joint_truth`] reads the occlusion flags from
//! those buffers; [`render_sequence`] renders many frames and cameras in
//! parallel and gathers the truth.
//!
//! # Book
//! - §2.1 and spec 02 §6.1: natural video of a textured subject (the
//!   [`Look::Natural`] look), backgrounds with clutter in clothing colours,
//!   sensor noise.
//! - §2.2: silhouettes on a static background ([`Look::Silhouette`]).
//! - ch 3 and ch 4, spec 03-04 §0.3 and §8.1: the marker suit with a
//!   coloured block at every joint and a coloured head ([`Look::Markers`]),
//!   16 hues at S 0.8, V 0.9; two-camera rigs; Lambert shading with
//!   ambient 0.6 and directional 0.4.
//!
//! # Entry points
//! - [`look_at`] and [`frame_path`]: make a camera, and make one frame a
//!   travelling subject's whole path.
//! - [`render_sequence`]: frames of a [`Job`] handed to a sink, with the
//!   [`Rendered`] truth (`track2d`, `points3d`, empty frames).
//! - [`View::new`], [`Mannequin::pose`], [`render_into`], [`joint_truth`]:
//!   one frame at a time, into caller-owned buffers.
//! - [`encode`]: PNG, JPEG, OpenEXR bytes of a frame.
//! - [`draw_track`], [`contact_sheet`], [`thumbnail`], [`frame_paths`],
//!   [`read_frame`]: overlays and contact sheets.
//!
//! # Conventions
//! Camera and pixels as DESIGN §2 (OpenCV axes, origin at the centre of the
//! top-left pixel). A joint's truth pixel is [`Camera::project`] of its
//! world position, so projecting `points3d` through the camera gives
//! `track2d` back exactly. A joint is `occluded` when the surface on its
//! pixel belongs to a part not attached to it and lies more than
//! [`OCCLUSION_MARGIN_M`] (× the subject's height over 1.75 m) in front of
//! it, or when it falls outside the image; `lost` when behind the camera.
//! Rendering is deterministic: random choices are seeded per camera and
//! frame ([`SplitMix64`]), never shared between threads.
//!
//! ```
//! use glam::DVec3;
//! use vbhas_motion::{camera::Distortion, parse_bvh, BvhReadOptions, JointMap, Unit};
//! use vbhas_render::{look_at, render_sequence, CameraSpec, Job, RenderParams};
//! let bvh = vbhas_motion::bvh_bytes(&vbhas_motion::Motion::zeros(
//!     vbhas_motion::vbhas16_skeleton(1.75, Unit::M).unwrap(), 1.0 / 30.0, 2));
//! let motion = parse_bvh(&bvh, BvhReadOptions { unit: Some(Unit::M) }).unwrap();
//! let map = JointMap::detect(&motion.skeleton).unwrap();
//! let camera = look_at(50.0, [64, 48], DVec3::new(0.0, 1.0, 4.0), DVec3::new(0.0, 1.0, 0.0),
//!                      DVec3::Y, Distortion::NONE).unwrap();
//! let cameras = [CameraSpec { name: "cam0".into(), camera, size: [64, 48] }];
//! let job = Job { motion: &motion, map: &map, frames: (0, 2), cameras: &cameras,
//!                 params: RenderParams::default() };
//! let truth = render_sequence(&job, |f| { assert!(f.body_pixels > 100); Ok(()) }).unwrap();
//! // The head's top is above the root in the image (smaller v).
//! let px = &truth.track2d.cameras[0].frames[0].px;
//! assert!(px[11].unwrap()[1] < px[0].unwrap()[1]);
//! ```
#![deny(missing_docs)]

mod body;
mod encode;
mod error;
mod look;
mod overlay;
mod raster;
mod sequence;
mod setup;

pub use body::{BodyPose, Mannequin, Material};
pub use encode::{encode, Format};
pub use error::{RenderError, Result};
pub use look::{
    add_noise, background, Background, Light, Look, RenderParams, SplitMix64, BLUR_SAMPLES,
    HEADLAMP_REFERENCE_M,
};
pub use overlay::{
    contact_sheet, draw_track, frame_paths, frame_paths_with, natural_cmp, overlay_frames,
    parents_by_name, read_frame, thumbnail, RESULT_COLOUR, TRUTH_COLOUR,
};
pub use raster::{render_into, FrameBuffers, View};
pub use sequence::{
    joint_truth, render_sequence, CameraSpec, Job, Rendered, RenderedFrame, OCCLUSION_MARGIN_M,
};
pub use setup::{frame_path, look_at, pose_looking_at};

#[doc(no_inline)]
pub use vbhas_motion::camera::Camera;
