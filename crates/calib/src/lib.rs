//! Camera models and calibration (book 2.1.3.1, 3.2.1, 4.3; Zhang 1998;
//! Tsai 1987).
//!
//! # Entry points
//! - [`Camera`]: pinhole [`Intrinsics`] (`K`), Brown–Conrady [`Distortion`]
//!   and a world→camera [`Pose`]; [`Camera::project_with_jacobians`] gives
//!   pixels with analytic derivatives w.r.t. every parameter, and
//!   [`Distortion::undistort`] inverts the lens.
//! - [`TsaiCamera`]: Tsai's κ1 model on a [`TsaiSensor`], with conversion to
//!   and from the Brown–Conrady [`Camera`].
//! - [`CameraDocument`], [`RigDocument`]: the `camera` and `rig` JSON
//!   documents (DESIGN §4; defined in `vbhas_motion::camera`);
//!   [`PlanarViews`]: target correspondences as JSON.
//! - [`calibrate_plane`]: Zhang's planar calibration from N views
//!   ([`parse_points`] reads Zhang's text format).
//! - [`calibrate_tsai`]: Tsai's linear method and nonlinear refinement of
//!   the κ1 model, coplanar or not, from one view of a target
//!   ([`parse_tsai_points`] reads its `X,Y,Z,u,v` CSV).
//! - [`calibrate_stereo`]: the relative pose of two cameras from view
//!   pairs of a planar target, jointly refined with both cameras'
//!   intrinsics and distortion as Bouguet's toolbox does, or with them
//!   fixed ([`relative_pose_from_views`] is Bouguet's initial estimate), with
//!   [`fundamental_matrix`], [`epipolar_distance`], [`rectify`] and
//!   [`rectification_map`] ([`rectify_pair`], [`remap_into`] for images),
//!   [`triangulate_linear`] and [`triangulate`] (two or more cameras).
//! - [`detect_chessboard`]: a chessboard's inner corners in an image
//!   ([`read_gray`] decodes PNG or JPEG), sub-pixel and consistently
//!   ordered, with [`BoardSize::model_points`] as the matching target.
//! - [`calibrate_body`]: the two-step calibration from the body's trunk
//!   joints in the idle pose (book §3.2.1; spec 03-04 §3.1).
//! - [`lm::minimise`]: the dense Levenberg–Marquardt solver behind it.
//! - [`key_triangle_pose`]: the camera pose from the three key joints of
//!   the upper trunk (book §2.1.3.1; spec 02 §3.9), every P3P solution kept.
//!
//! # Conventions
//! OpenCV's camera frame: x right, y down, z forward; `X_c = R·X + t`
//! (world→camera), `R` as a rotation vector inside. `K` in pixels, pixel
//! origin at the centre of the top-left pixel, u right, v down. Distortion
//! acts on ideal normalised coordinates `(X_c/Z_c, Y_c/Z_c)` in OpenCV's
//! order `(k1, k2, p1, p2, k3)`. Calibration works in the unit of the
//! target points; the `camera` document stores `t` in metres (DESIGN §2).
//! f64 throughout.
//!
//! ```
//! use vbhas_calib::{Camera, Distortion, Intrinsics, Pose};
//! use nalgebra::Vector3;
//! let cam = Camera {
//!     intrinsics: Intrinsics { fx: 800.0, fy: 800.0, cx: 320.0, cy: 240.0, skew: 0.0 },
//!     distortion: Distortion::NONE,
//!     pose: Pose { rvec: Vector3::zeros(), t: Vector3::new(0.0, 0.0, 2.0) },
//! };
//! let [u, v] = cam.project(&Vector3::new(0.5, 0.0, 0.0)).unwrap();
//! assert!((u - 520.0).abs() < 1e-12 && (v - 240.0).abs() < 1e-12);
//! ```
#![deny(missing_docs)]

mod body;
mod detect;
mod document;
mod error;
pub mod lm;
mod pose;
mod stereo;
mod tsai;
mod tsai_calibration;
mod zhang;

// The camera model and its documents live in `vbhas_motion::camera`, shared
// with the renderer and reconstruction (DESIGN §4); calibration re-exports
// them so its users need one import.
pub use body::{
    calibrate_body, BodyCalibOptions, BodyCalibration, BODY_CALIB_JOINTS, BODY_CALIB_MODEL_M,
};
pub use detect::{
    detect_chessboard, gray_from_image, read_gray, BoardSize, Chessboard, DetectParams, GrayImage32,
};
pub use document::{PlanarViews, PLANAR_VIEWS_KIND, PLANAR_VIEWS_VERSION};
pub use error::{CalibError, Result};
pub use pose::{
    key_triangle_pose, KeyTriangle, KeyTrianglePose, LoweParams, PoseParams, PoseSolution,
    StartReport, FALLBACK_HFOV_DEG,
};
pub use stereo::{
    calibrate_stereo, epipolar_distance, epipolar_line, essential_matrix, fundamental_matrix,
    projection_matrix, rectification_map, rectify, rectify_pair, rectify_point,
    relative_pose_from_views, remap_into, triangulate, triangulate_linear, view_poses,
    Rectification, RectificationMap, RectifiedPair, StereoOptions, StereoResult, StereoUncertainty,
    Triangulated, ViewPair,
};
pub use tsai::{TsaiCamera, TsaiSensor};
pub use tsai_calibration::{
    calibrate_tsai, parse_tsai_points, tsai_errors, Planarity, TsaiErrors, TsaiObjective,
    TsaiOptions, TsaiPoints, TsaiResult, TsaiStage, TsaiStdErrors,
};
pub use vbhas_motion::camera::{
    d_rotate_d_vector, focal_for_hfov, nearest_rotation, rotation_from_vector, skew_matrix,
    vector_from_rotation, Camera, CameraDocument, Distorted, Distortion, Intrinsics, NamedCamera,
    Pose, Projection, RigDocument, ViewReport, CAMERA_KIND, CAMERA_VERSION, RIG_KIND, RIG_VERSION,
};
pub use zhang::{calibrate_plane, homography, parse_points, ZhangOptions, ZhangResult};
