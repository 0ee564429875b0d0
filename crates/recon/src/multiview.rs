//! Stereo and multi-view reconstruction of a joint track (book §4.3.3,
//! eqs. 4-35 … 4-37; DESIGN §1: stereo triangulation belongs to recon, the
//! epipolar geometry to calib).
//!
//! Each joint of each frame is triangulated from every camera of the rig
//! where the track has it as `ok` or `interpolated` (`occluded` and `lost`
//! views are dropped): linear DLT, then the reprojection error refined,
//! both by [`vbhas_calib::triangulate`] on the observed, distorted pixels.
//! The book triangulates with two cameras; N cameras add rows to the same
//! least squares.
//!
//! A joint that fewer than two cameras see (or whose rays are parallel)
//! is not triangulated in that frame: its position is interpolated in time
//! from the nearest frames where it was (held at the ends of the clip),
//! with confidence 0, so a BVH fit can still use it and no reader takes it
//! for a measurement.

use crate::observe::{state_weight, vbhas16_index};
use crate::solve::vbhas16_points3d;
use crate::{ReconError, Result};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use vbhas_calib::Camera;
use vbhas_motion::camera::RigDocument;
use vbhas_motion::{JointState, Points3d, Track2d, VBHAS16_JOINTS};

/// Parameters of [`triangulate_track`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MultiviewParams {
    /// Reprojection RMS, px, at which a triangulated joint's confidence is
    /// halved: `confidence = evidence · s² / (s² + rms²)` `[O]`.
    pub residual_scale_px: f64,
}

impl Default for MultiviewParams {
    fn default() -> Self {
        MultiviewParams {
            // A tracker's pixels are good to about a pixel; a joint whose
            // views disagree by several is likely mistracked in one.
            residual_scale_px: 2.0,
        }
    }
}

/// What the triangulation found, frame by frame (vbhas16 order).
#[derive(Debug, Clone, PartialEq)]
pub struct Multiview {
    /// Source index of the first frame.
    pub first_frame: usize,
    /// Frames per second.
    pub fps: f64,
    /// World position of each joint, metres: triangulated, or interpolated
    /// in time (confidence 0); `None` for a joint never triangulated.
    pub positions: Vec<[Option<DVec3>; 16]>,
    /// Confidence of each position, `[0, 1]`: 0 unless triangulated.
    pub confidence: Vec<[f64; 16]>,
    /// Cameras each joint was triangulated from (0 where it was not).
    pub views: Vec<[u8; 16]>,
    /// Reprojection RMS over the cameras used, px, where triangulated.
    pub residual_px: Vec<[Option<f64>; 16]>,
    /// The summary.
    pub log: MultiviewLog,
}

/// A summary of [`Multiview`] (the `triangulation_log` document's body).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MultiviewLog {
    /// The track's cameras, in its order, all found in the rig.
    pub cameras: Vec<String>,
    /// Reprojection RMS over every triangulated joint and camera, px.
    pub reprojection_rms_px: f64,
    /// The largest reprojection error of any joint in any camera, px.
    pub reprojection_max_px: f64,
    /// Joints triangulated, over all frames.
    pub triangulated: usize,
    /// Joints seen by fewer than two cameras (interpolated, confidence 0).
    pub too_few_views: usize,
    /// Joints whose views do not meet (parallel rays, behind a camera).
    pub degenerate: usize,
    /// Per frame.
    pub frames: Vec<FrameLog>,
}

/// One frame of a [`MultiviewLog`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameLog {
    /// Source frame index.
    pub frame: usize,
    /// Reprojection RMS over its triangulated joints and their cameras, px
    /// (`null` when none was triangulated).
    pub rms_px: Option<f64>,
    /// Cameras used per joint, vbhas16 order.
    pub views: [u8; 16],
}

/// The cameras of `rig` in the order of `track`'s cameras, matched by name,
/// with their image sizes checked.
fn rig_cameras(track: &Track2d, rig: &RigDocument) -> Result<Vec<Camera>> {
    let names = |v: &mut dyn Iterator<Item = &str>| v.collect::<Vec<_>>().join(", ");
    let track_names = names(&mut track.cameras.iter().map(|c| c.name.as_str()));
    let rig_names = names(&mut rig.cameras.iter().map(|c| c.name.as_str()));
    if track.cameras.len() < 2 {
        return Err(ReconError::invalid(format!(
            "triangulation needs a track of at least 2 cameras, found {} ({track_names})",
            track.cameras.len()
        )));
    }
    let cameras = rig.cameras()?;
    track
        .cameras
        .iter()
        .map(|ct| {
            let i = rig
                .cameras
                .iter()
                .position(|c| c.name == ct.name)
                .ok_or_else(|| {
                    ReconError::invalid(format!(
                        "the rig has no camera '{}': the track's cameras are {track_names}, \
                         the rig's {rig_names}",
                        ct.name
                    ))
                })?;
            if let (Some(a), Some(b)) = (ct.image_size, rig.cameras[i].camera.image_size) {
                if a != b {
                    return Err(ReconError::invalid(format!(
                        "camera '{}': the track's frames are {}x{} px but the rig's images are \
                         {}x{} px",
                        ct.name, a[0], a[1], b[0], b[1]
                    )));
                }
            }
            Ok(cameras[i].1)
        })
        .collect()
}

/// Triangulates every vbhas16 joint of every frame of `track` (two or more
/// cameras, named as in `rig`) as the module doc describes.
///
/// Confidence `[O]`: the evidence of the views, `1 − Π(1 − w_c)` with
/// `w_c` the track's reliability (halved for `interpolated`), times
/// `s² / (s² + rms²)` with `s` = [`MultiviewParams::residual_scale_px`]:
/// more agreeing views raise it, disagreeing ones lower it.
///
/// # Errors
/// [`ReconError::Invalid`] for a track of fewer than two cameras, a track
/// camera the rig lacks (both lists named), an image size that differs
/// from the rig's, a missing vbhas16 joint, an empty track, or a bad
/// `residual_scale_px`; [`ReconError::Motion`] for a track or rig that
/// does not validate.
pub fn triangulate_track(
    track: &Track2d,
    rig: &RigDocument,
    params: &MultiviewParams,
) -> Result<Multiview> {
    track.validate()?;
    let s = params.residual_scale_px;
    if !(s.is_finite() && s > 0.0) {
        return Err(ReconError::invalid(format!(
            "residual_scale_px must be positive, found {s}"
        )));
    }
    let cameras = rig_cameras(track, rig)?;
    let index = vbhas16_index(track)?;
    let n = track.frame_count();
    if n == 0 {
        return Err(ReconError::invalid("the track has no frames"));
    }
    let mut positions = vec![[None; 16]; n];
    let mut confidence = vec![[0.0; 16]; n];
    let mut views = vec![[0u8; 16]; n];
    let mut residual_px = vec![[None; 16]; n];
    let (mut sse, mut count, mut max_px) = (0.0, 0usize, 0.0f64);
    let (mut too_few, mut degenerate) = (0, 0);
    let mut frames = Vec::with_capacity(n);
    let mut cams = Vec::with_capacity(cameras.len());
    let mut pixels = Vec::with_capacity(cameras.len());
    for k in 0..n {
        let (mut frame_sse, mut frame_count) = (0.0, 0usize);
        for (jn, &i) in index.iter().enumerate() {
            cams.clear();
            pixels.clear();
            let mut miss = 1.0;
            for (c, ct) in track.cameras.iter().enumerate() {
                let f = &ct.frames[k];
                let (Some(px), JointState::Ok | JointState::Interpolated) = (f.px[i], f.state[i])
                else {
                    continue;
                };
                cams.push(cameras[c]);
                pixels.push(px);
                miss *= 1.0 - f.reliability[i] * state_weight(f.state[i]);
            }
            if cams.len() < 2 {
                too_few += 1;
                continue;
            }
            let Ok(t) = vbhas_calib::triangulate(&cams, &pixels) else {
                degenerate += 1;
                continue;
            };
            let rms = t.rms_px();
            let p = t.point;
            positions[k][jn] = Some(DVec3::new(p.x, p.y, p.z));
            confidence[k][jn] = (1.0 - miss) * s * s / (s * s + rms * rms);
            views[k][jn] = u8::try_from(cams.len()).unwrap_or(u8::MAX);
            residual_px[k][jn] = Some(rms);
            for e in &t.residual_px {
                frame_sse += e * e;
                max_px = max_px.max(*e);
            }
            frame_count += cams.len();
        }
        sse += frame_sse;
        count += frame_count;
        frames.push(FrameLog {
            frame: track.first_frame + k,
            rms_px: (frame_count > 0).then(|| (frame_sse / frame_count as f64).sqrt()),
            views: views[k],
        });
    }
    fill_in_time(&mut positions);
    let triangulated = views.iter().flatten().filter(|&&v| v > 0).count();
    Ok(Multiview {
        first_frame: track.first_frame,
        fps: track.fps,
        positions,
        confidence,
        views,
        residual_px,
        log: MultiviewLog {
            cameras: track.cameras.iter().map(|c| c.name.clone()).collect(),
            reprojection_rms_px: if count > 0 {
                (sse / count as f64).sqrt()
            } else {
                0.0
            },
            reprojection_max_px: max_px,
            triangulated,
            too_few_views: too_few,
            degenerate,
            frames,
        },
    })
}

/// Fills each joint's missing frames linearly between the nearest known
/// ones, holding the first and last known positions at the ends.
fn fill_in_time(positions: &mut [[Option<DVec3>; 16]]) {
    for j in 0..16 {
        let known: Vec<(usize, DVec3)> = positions
            .iter()
            .enumerate()
            .filter_map(|(k, p)| p[j].map(|x| (k, x)))
            .collect();
        let (Some(&first), Some(&last)) = (known.first(), known.last()) else {
            continue;
        };
        for (k, p) in positions.iter_mut().enumerate() {
            if p[j].is_some() {
                continue;
            }
            // The known frames either side of k (k is not one of them).
            let after = known.partition_point(|&(i, _)| i < k);
            p[j] = Some(
                match (after.checked_sub(1).map(|i| known[i]), known.get(after)) {
                    (Some((a, pa)), Some(&(b, pb))) => pa.lerp(pb, (k - a) as f64 / (b - a) as f64),
                    (None, _) => first.1,
                    (_, None) => last.1,
                },
            );
        }
    }
}

impl Multiview {
    /// The `points3d` document: vbhas16 joints, world metres.
    pub fn to_points3d(&self) -> Points3d {
        vbhas16_points3d(self.fps, self.positions.iter().copied(), &self.confidence)
    }

    /// Every joint's world position in every frame (the input of a BVH
    /// fit).
    ///
    /// # Errors
    /// [`ReconError::Invalid`] naming the joints no frame triangulated.
    pub fn world_points(&self) -> Result<Vec<[DVec3; 16]>> {
        let never: Vec<&str> = (0..16)
            .filter(|&j| self.positions.iter().all(|p| p[j].is_none()))
            .map(|j| VBHAS16_JOINTS[j])
            .collect();
        if !never.is_empty() {
            return Err(ReconError::invalid(format!(
                "no frame has two cameras seeing {}; nothing to fit a skeleton to",
                never.join(", ")
            )));
        }
        Ok(self
            .positions
            .iter()
            .map(|p| p.map(|x| x.unwrap_or(DVec3::ZERO)))
            .collect())
    }
}

/// The document kind of a [`MultiviewLog`].
pub const TRIANGULATION_LOG_KIND: &str = "triangulation_log";

/// The [`MultiviewLog`] as a `{"vbhas": "triangulation_log", "version": 1,
/// …}` document.
///
/// # Errors
/// [`ReconError::Motion`] when serialisation fails.
pub fn triangulation_log_json(log: &MultiviewLog) -> Result<String> {
    Ok(vbhas_motion::write_document(
        log,
        TRIANGULATION_LOG_KIND,
        1,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use vbhas_motion::camera::{CameraDocument, Distortion, Intrinsics, NamedCamera, Pose};
    use vbhas_motion::{CameraTrack, Track2dFrame};

    /// Two cameras 1 m apart looking down +z at a point 3 m away, the
    /// second with a lens; a third off to the side.
    fn rig() -> RigDocument {
        let cam = |x: f64, ry: f64, k1: f64| Camera {
            intrinsics: Intrinsics {
                fx: 500.0,
                fy: 500.0,
                cx: 160.0,
                cy: 120.0,
                skew: 0.0,
            },
            distortion: Distortion {
                k1,
                ..Distortion::NONE
            },
            pose: Pose {
                rvec: Vector3::new(0.0, ry, 0.0),
                t: Vector3::new(x, 0.0, 0.0),
            },
        };
        let named = |name: &str, c: Camera| NamedCamera {
            name: name.into(),
            camera: CameraDocument::from_camera(&c, Some([320, 240])),
        };
        RigDocument {
            cameras: vec![
                named("a", cam(0.5, 0.0, 0.0)),
                named("b", cam(-0.5, 0.0, -0.1)),
                named("c", cam(1.0, 0.3, 0.0)),
            ],
        }
    }

    fn track(rig: &RigDocument, truth: &[[DVec3; 16]]) -> Track2d {
        let cams = rig.cameras().unwrap();
        Track2d {
            fps: 30.0,
            first_frame: 4,
            joints: VBHAS16_JOINTS.iter().map(|s| s.to_string()).collect(),
            cameras: cams
                .iter()
                .map(|(name, c)| CameraTrack {
                    name: name.to_string(),
                    image_size: Some([320, 240]),
                    frames: truth
                        .iter()
                        .map(|f| Track2dFrame {
                            px: f
                                .iter()
                                .map(|x| c.project(&Vector3::new(x.x, x.y, x.z)))
                                .collect(),
                            reliability: vec![1.0; 16],
                            state: vec![JointState::Ok; 16],
                        })
                        .collect(),
                })
                .collect(),
        }
    }

    fn truth(frames: usize) -> Vec<[DVec3; 16]> {
        (0..frames)
            .map(|k| {
                std::array::from_fn(|j| {
                    DVec3::new(
                        0.1 * (j % 4) as f64 - 0.15 + 0.01 * k as f64,
                        0.1 * (j / 4) as f64 - 0.2,
                        3.0 + 0.02 * j as f64,
                    )
                })
            })
            .collect()
    }

    #[test]
    fn exact_views_give_the_points_and_occluded_views_are_dropped() {
        let rig = rig();
        let truth = truth(5);
        let mut t = track(&rig, &truth);
        // Joint 3 occluded in two of the three cameras in frame 2, in one
        // camera in frame 3 (two views left).
        for c in 0..2 {
            t.cameras[c].frames[2].state[3] = JointState::Occluded;
        }
        t.cameras[2].frames[3].state[3] = JointState::Occluded;
        let m = triangulate_track(&t, &rig, &MultiviewParams::default()).unwrap();
        // Joint 3 of frame 2 is interpolated: exact, as the truth moves linearly.
        for (k, f) in truth.iter().enumerate() {
            for (j, x) in f.iter().enumerate() {
                let e = (m.positions[k][j].unwrap() - *x).length();
                assert!(e < 1e-9, "frame {k} joint {j}: {e:e} m");
            }
        }
        assert_eq!(m.views[2][3], 0);
        assert_eq!(m.confidence[2][3], 0.0);
        assert_eq!(m.views[3][3], 2);
        assert_eq!(m.views[1][3], 3);
        assert!(m.confidence[1][3] > 0.999);
        assert_eq!(m.log.too_few_views, 1);
        assert_eq!(m.log.triangulated, 5 * 16 - 1);
        assert!(m.log.reprojection_max_px < 1e-6);
        assert_eq!(m.log.frames[0].frame, 4);
        let p = m.to_points3d();
        p.validate().unwrap();
        assert_eq!(m.world_points().unwrap().len(), 5);
    }

    #[test]
    fn bad_tracks_are_refused() {
        let rig = rig();
        let mut t = track(&rig, &truth(2));
        t.cameras[1].name = "z".into();
        let e = triangulate_track(&t, &rig, &MultiviewParams::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "the rig has no camera 'z': the track's cameras are a, z, c, the rig's a, b, c"
        );
        t.cameras.truncate(1);
        let e = triangulate_track(&t, &rig, &MultiviewParams::default()).unwrap_err();
        assert!(
            e.to_string().contains("at least 2 cameras, found 1 (a)"),
            "{e}"
        );
        let mut t = track(&rig, &truth(2));
        t.cameras[2].image_size = Some([640, 480]);
        let e = triangulate_track(&t, &rig, &MultiviewParams::default()).unwrap_err();
        assert!(
            e.to_string()
                .contains("640x480 px but the rig's images are 320x240"),
            "{e}"
        );
        // A joint no frame triangulates: points3d keeps it null, a fit refuses.
        let mut t = track(&rig, &truth(2));
        for c in &mut t.cameras[1..] {
            for f in &mut c.frames {
                f.state[5] = JointState::Occluded;
            }
        }
        let m = triangulate_track(&t, &rig, &MultiviewParams::default()).unwrap();
        assert!(m.positions.iter().all(|p| p[5].is_none()));
        let e = m.world_points().unwrap_err();
        assert!(e.to_string().contains(VBHAS16_JOINTS[5]), "{e}");
    }
}
