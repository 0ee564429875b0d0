//! Synthetic views of a real motion with exact truth, for tests, the bench
//! and the report: the motion retargeted onto vbhas16 (its true skeleton),
//! a camera at chest height some metres away, the exact 2D of every joint,
//! and seeded Gaussian pixel noise.

use crate::model::BodyModel;
use crate::observe::View;
use crate::{ReconError, Result};
use glam::DVec3;
use vbhas_motion::camera::Distortion;
use vbhas_motion::{
    fk_all, retarget_vbhas16, Motion, Points3d, Points3dFrame, Track2d, VBHAS16_JOINTS,
    VBHAS16_PARENTS,
};

/// A motion seen by a camera, with the truth.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The true skeleton's model.
    pub model: BodyModel,
    /// World positions per frame, vbhas16 order.
    pub truth: Vec<[DVec3; 16]>,
    /// The camera.
    pub view: View,
    /// The exact track (no noise).
    pub track: Track2d,
}

/// The vbhas16 world positions of `motion` (retargeted, so that the true
/// skeleton's FK reproduces them exactly) and its model.
pub fn truth_of(motion: &Motion) -> Result<(BodyModel, Vec<[DVec3; 16]>)> {
    let v16 = retarget_vbhas16(motion, None)?;
    let model = BodyModel::from_skeleton(&v16.skeleton)?;
    let nodes: Vec<usize> = VBHAS16_JOINTS
        .iter()
        .map(|n| v16.skeleton.index_of(n).unwrap_or(0))
        .collect();
    let n = v16.skeleton.joints.len();
    let world = fk_all(&v16);
    let truth = world
        .chunks_exact(n)
        .map(|row| std::array::from_fn(|j| row[nodes[j]].position))
        .collect();
    Ok((model, truth))
}

/// `motion` seen from `distance_m` in front of its first frame's root
/// (along the body's facing, turned by `azimuth_deg` about Y), at chest
/// height, looking at the root's mean position, 640×480 px, `hfov_deg`.
pub fn scene(motion: &Motion, distance_m: f64, azimuth_deg: f64, hfov_deg: f64) -> Result<Scene> {
    let (model, truth) = truth_of(motion)?;
    if truth.is_empty() {
        return Err(ReconError::invalid("the motion has no frames"));
    }
    let mean = truth.iter().map(|p| p[0]).sum::<DVec3>() / truth.len() as f64;
    // The body's facing in frame 0 from its left (left hip minus right
    // hip), Y up: a body whose left is +X faces +Z.
    let left = truth[0][1] - truth[0][2];
    let fwd = DVec3::new(-left.z, 0.0, left.x).normalize_or(DVec3::Z);
    let fwd = glam::DQuat::from_rotation_y(azimuth_deg.to_radians()) * fwd;
    let chest = truth[0][3].y;
    let eye = DVec3::new(mean.x, chest, mean.z) + fwd * distance_m;
    let target = DVec3::new(mean.x, chest, mean.z);
    let size = [640, 480];
    let camera = vbhas_render::look_at(hfov_deg, size, eye, target, DVec3::Y, Distortion::NONE)
        .map_err(|e| ReconError::invalid(e.to_string()))?;
    let view = View {
        camera,
        image_size: Some(size),
    };
    let track = project(&truth, &view, 1.0 / motion.frame_time);
    Ok(Scene {
        model,
        truth,
        view,
        track,
    })
}

/// Positions of the 16 vbhas16 joints per frame as `vbhas_eval`'s input,
/// every joint present: a truth or a result to score with
/// `vbhas_eval::eval_3d`.
pub fn joints3d(points: &[[DVec3; 16]], fps: f64) -> vbhas_eval::Joints3d {
    vbhas_eval::Joints3d {
        fps,
        names: VBHAS16_JOINTS.iter().map(|s| s.to_string()).collect(),
        parents: VBHAS16_PARENTS.to_vec(),
        frames: points
            .iter()
            .map(|p| p.iter().map(|&x| Some(x)).collect())
            .collect(),
    }
}

/// The exact track of world points through the view (a perfect
/// tracker: `vbhas_eval::track2d_from_points3d`; joints behind the camera
/// are lost).
pub fn project(points: &[[DVec3; 16]], view: &View, fps: f64) -> Track2d {
    let mut doc = Points3d::new(
        fps,
        VBHAS16_JOINTS.iter().map(|s| s.to_string()).collect(),
        VBHAS16_PARENTS.to_vec(),
    );
    doc.frames = points
        .iter()
        .map(|p| Points3dFrame {
            positions: p.iter().map(|&x| Some(x)).collect(),
            confidence: vec![1.0; 16],
        })
        .collect();
    vbhas_eval::track2d_from_points3d(&doc, "cam0", &view.camera, view.image_size)
}

/// `track` with independent Gaussian noise of `sigma_px` on every pixel
/// coordinate (Box–Muller on a seeded SplitMix64).
pub fn add_noise(track: &Track2d, sigma_px: f64, seed: u64) -> Track2d {
    let mut uniform = uniform_stream(seed);
    let mut out = track.clone();
    for cam in &mut out.cameras {
        for f in &mut cam.frames {
            for p in f.px.iter_mut().flatten() {
                let (u1, u2) = (uniform(), uniform());
                let r = (-2.0 * u1.ln()).sqrt() * sigma_px;
                let a = std::f64::consts::TAU * u2;
                p[0] += r * a.cos();
                p[1] += r * a.sin();
            }
        }
    }
    out
}

/// `model` with its limbs slightly off, as a subject's proportions come
/// back from a clip: thighs, upper arms and head `share` longer, shanks and
/// forearms `share` shorter (`recon_report`'s row `limbs ±0.5 %`).
///
/// # Errors
/// As [`BodyModel::from_offsets`] (a `share` of −1 or below).
pub fn limbs_off(model: &BodyModel, share: f64) -> Result<BodyModel> {
    use crate::model::j;
    let mut offsets = model.offsets;
    for (joints, sign) in [
        (
            &[j::L_KNEE, j::R_KNEE, j::L_ELBOW, j::R_ELBOW, j::HEAD][..],
            1.0,
        ),
        (&[j::L_ANKLE, j::R_ANKLE, j::L_WRIST, j::R_WRIST][..], -1.0),
    ] {
        for &k in joints {
            offsets[k] *= 1.0 + sign * share;
        }
    }
    BodyModel::from_offsets(offsets)
}

/// Uniform numbers in (0, 1) from a SplitMix64 stream (Steele, Lea &
/// Flood 2014) seeded by `seed`: the same seed, the same numbers.
pub(crate) fn uniform_stream(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
}

/// The first `frames` (all, if fewer) of the repository's CMU clip
/// `fixtures/cmu-misc/NAME` at 30 fps, for the crate's unit tests.
#[cfg(test)]
pub(crate) fn cmu_clip(name: &str, frames: usize) -> Motion {
    let path = format!(
        "{}/../../fixtures/cmu-misc/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    let m = vbhas_motion::read_bvh(path.as_ref(), Default::default())
        .and_then(|m| m.resample(30.0))
        .expect("fixture");
    m.slice(0, frames.min(m.frames())).expect("slice")
}
