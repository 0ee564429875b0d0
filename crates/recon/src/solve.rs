//! Parameters, results and the decision log shared by both solvers, the
//! first frame's key triangle (book §2.1.3.1), and the book's solver
//! (§2.1.3.2–2.1.3.3; spec 02 §3.10, §3.11).

use crate::anatomy::{breaks_rigid, lightness, violates};
use crate::key_depths::key_depths;
use crate::model::{j, BodyModel, KEY_JOINTS, SOLVE_ORDER};
use crate::observe::{Observations, View};
use crate::ray_sphere::{ray_sphere, Roots};
use crate::{ReconError, Result};
use glam::{DMat3, DVec3};
use image::RgbImage;
use serde::{Deserialize, Serialize, Serializer};
use vbhas_calib::{key_triangle_pose, KeyTriangle, PoseParams};
use vbhas_motion::{Points3d, Points3dFrame, VBHAS16_JOINTS, VBHAS16_PARENTS};

/// Which solver lifts the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// The book's: frame by frame, the root nearest the previous frame.
    Book,
    /// Ours: root choices for the whole clip by dynamic programming, then
    /// a joint refinement of the sequence.
    Sequence,
}

/// What the book's continuity rule compares a candidate with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Continuity {
    /// The joint's position in the previous frame `[B]`.
    Previous,
    /// The constant-velocity prediction `2P^n − P^(n−1)` `[O]`.
    Predicted,
}

/// Reconstruction parameters; defaults from spec 02 §7.4 `[O]` unless
/// tagged. Field docs give units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReconParams {
    /// Roots closer than this share of the bone are one (tangent) `[O]`: 1e-3.
    pub tangent_tol: f64,
    /// A ray missing its sphere by at most this share of the bone adjusts
    /// the bone (frame 0) or takes the tangent point (later) `[O]`: 0.10.
    pub length_adjust_tol: f64,
    /// Key-depth LM stops when every distance is this close, metres `[O]`: 1e-7.
    pub key_tol_m: f64,
    /// Key-depth LM iterations `[O]`: 100.
    pub key_iterations: usize,
    /// Brightness window, pixels a side `[O]`: 7.
    pub brightness_window_px: u32,
    /// The book solver's continuity reference `[B: previous]`.
    pub continuity: Continuity,
    /// Book solver: the anatomy step also rejects a root that breaks a
    /// rigid distance of the trunk (the chest's body: neck to shoulders;
    /// the root's: hips to chest, hip to hip, the root by whether its hips
    /// can keep them) by more than 1 % `[O]`: false (T-REC-1's first-frame
    /// decisions 88.2 to 91.8 %, but the report's book rows move both
    /// ways; `crates/recon/README.md`).
    pub rigid_cue: bool,
    /// Sequence solver: 2D noise assumed, pixels `[O]`: 2.
    pub sigma_px: f64,
    /// Sequence solver: spread of the rigid distances, metres `[O]`: 0.005.
    pub sigma_bone_m: f64,
    /// Sequence solver: typical joint acceleration, m/s² `[O]`: 100 (lower
    /// smooths noise more but bends fast motion).
    pub accel_mps2: f64,
    /// Sequence solver: Gauss–Newton iterations of each refinement `[O]`: 6.
    pub refine_iterations: usize,
    /// Sequence solver: penalty of a root that breaks an anatomy rule, as
    /// an acceleration of this many m/s² in one frame `[O]`: 100.
    pub anatomy_penalty_mps2: f64,
    /// Sequence solver: end with the rigid stage, which refines the clip as
    /// poses of the skeleton so that every bone keeps its length and a BVH
    /// reproduces the positions `[O]`: true.
    pub rigid: bool,
    /// Sequence solver: Gauss–Newton iterations of the rigid stage `[O]`: 6.
    pub rigid_iterations: usize,
    /// Sequence solver: weight of the knees' and elbows' joint limits in
    /// the refinement, per unit of the sine by which a joint bends the
    /// wrong way past 5° (hyper-extension); 0 disables `[O]`: 0 (off: on
    /// the CMU clips of `tools/recon_report.sh` a weight of 10–100 leaves
    /// exact-2D figures within 0.2 mm and moves the 2 px noise ones both
    /// ways, by up to 18 mm; `crates/recon/README.md`).
    pub joint_limit_weight: f64,
    /// Sequence solver: after the refinement, try on every run between a
    /// bone's crossings its other depth sign, its subtree mirrored in depth
    /// and (trunk and thighs) the whole body mirrored, each refined
    /// locally, keeping what lowers the clip's cost `[O]`: false (off: with
    /// 2 px noise and `joint_limit_weight` 100 it gains 0–33 mm MPJPE on
    /// the CMU clips of `tools/recon_report.sh`, still far from 40 mm, and
    /// makes the solver tens of times slower; `crates/recon/README.md`).
    pub flip_search: bool,
    /// Sequence solver: weight of the pose prior learned from motion
    /// capture ([`crate::prior`]) on its negative log density (a cost in
    /// `½Σr²`): in the basin search's judgement of its versions and, with
    /// `prior_lift`, in the root choices, whose lift with it and without
    /// are both refined and the one of lower data cost kept; 0 disables
    /// `[O]`: 0.3 (on
    /// 131_01 with 2 px noise, 1 gives a lift of higher data cost than the
    /// plain one, so nothing changes; `crates/recon/README.md`).
    pub prior_weight: f64,
    /// Sequence solver: also lift the clip with the prior in the root
    /// choices (the second lift and refinement above) `[O]`: false. It
    /// gains 9.1 and 2.6 mm MPJPE with 2 px noise on 131_01 and 01_01 and
    /// nothing on 131_03 and 86_01, at 2.0–2.7 times the default's time,
    /// which would put it under issue 7's 1,000 frames/s; the basin search
    /// judges its versions with the prior either way.
    pub prior_lift: bool,
    /// Sequence solver: estimate the subject's proportions from the clip
    /// (each left–right pair of bones' length, shared by every frame, the
    /// standing height held, a weak prior towards the given skeleton's
    /// proportions) before solving on them `[O]`: false; `vbhas recon`
    /// sets it when no `--skeleton` is given (with the default skeleton
    /// and no focal length it gains 27–45 mm PA-MPJPE with 2 px noise on
    /// the CMU clips of `tools/recon_report.sh`; `crates/recon/README.md`).
    pub fit_lengths: bool,
    /// Sequence solver: points of the ray between a limb joint's (or the
    /// head's) two roots that the root choices may also take, where the
    /// roots lie closer than `lift_grid_span` of the bone, each paying its
    /// distance's misfit to the bone (σ `lift_grid_sigma` of the bone);
    /// 0 disables `[O]`: 0. With a bone slightly too long the ray never
    /// touches its sphere at a crossing and the roots stay apart there, so
    /// without these the true path must jump the gap in one frame. Off by
    /// default: at 5, limbs 0.5 % off come 2–45 mm MPJPE nearer on the CMU
    /// clips of `tools/recon_report.sh`, but exact 2D from eight headings
    /// misses 5 mm on 5 of 32 views against 1, and the noisy and no-f rows
    /// move both ways (`crates/recon/README.md`).
    pub lift_grid: usize,
    /// Sequence solver: roots closer than this share of the bone get
    /// `lift_grid`'s points between them, and a run of the root choices
    /// may end where they do `[O]`: 0.3 (a bone up to 1 % too long).
    pub lift_grid_span: f64,
    /// Sequence solver: spread of a `lift_grid` point's distance from its
    /// parent about the bone, as a share of the bone `[O]`: 0.1 (0.01 and
    /// 0.05 left more mirror runs with limbs 0.5 % off).
    pub lift_grid_sigma: f64,
    /// With `fit_lengths`: start each side's shoulders and hips from the
    /// 2D, then take each bone's length, each side its own, from the upper
    /// envelope of its parent's distance from its viewing ray
    /// (`crate::lengths::bone_bounds`: no root choice needed), on a lift
    /// of the clip, `length_bound_rounds` times, instead of the refinement
    /// with the lengths free `[O]`: 0 (off). At 2, with the default
    /// skeleton and no focal length, the proportions come back 1.1–3.3 %
    /// off on three report clips against the refinement's 6.2–7.6 %
    /// (86_01: 12.7 against 19.4), but PA-MPJPE moves both ways (exact 2D
    /// 110.9 / 66.3 / 56.2 / 192.8 mm against 89.2 / 77.4 / 73.5 / 119.6;
    /// 2 px noise worse on all four), so it is opt-in
    /// (`crates/recon/README.md`).
    pub length_bound_rounds: usize,
}

impl Default for ReconParams {
    fn default() -> Self {
        ReconParams {
            tangent_tol: 1e-3,
            length_adjust_tol: 0.10,
            key_tol_m: 1e-7,
            key_iterations: 100,
            brightness_window_px: 7,
            continuity: Continuity::Previous,
            rigid_cue: false,
            sigma_px: 2.0,
            sigma_bone_m: 0.005,
            accel_mps2: 100.0,
            refine_iterations: 6,
            anatomy_penalty_mps2: 100.0,
            rigid: true,
            rigid_iterations: 6,
            joint_limit_weight: 0.0,
            flip_search: false,
            prior_weight: 0.3,
            prior_lift: false,
            fit_lengths: false,
            lift_grid: 0,
            lift_grid_span: 0.3,
            lift_grid_sigma: 0.1,
            length_bound_rounds: 0,
        }
    }
}

impl ReconParams {
    /// Checks that every number is one the solvers can use: finite, the
    /// spreads and scales positive, the weights and tolerances not
    /// negative, so a `--params` file cannot turn costs into NaN.
    ///
    /// # Errors
    /// [`ReconError::Invalid`] naming the first field out of range.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("key_tol_m", self.key_tol_m),
            ("sigma_px", self.sigma_px),
            ("sigma_bone_m", self.sigma_bone_m),
            ("accel_mps2", self.accel_mps2),
            ("lift_grid_span", self.lift_grid_span),
            ("lift_grid_sigma", self.lift_grid_sigma),
        ];
        let not_negative = [
            ("tangent_tol", self.tangent_tol),
            ("length_adjust_tol", self.length_adjust_tol),
            ("anatomy_penalty_mps2", self.anatomy_penalty_mps2),
            ("joint_limit_weight", self.joint_limit_weight),
            ("prior_weight", self.prior_weight),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ReconError::invalid(format!(
                    "{name} must be a positive number, not {v}"
                )));
            }
        }
        for (name, v) in not_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ReconError::invalid(format!(
                    "{name} must be a number ≥ 0, not {v}"
                )));
            }
        }
        Ok(())
    }
}

/// Which root a joint took.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Choice {
    /// `Z−`, nearer the camera.
    Near,
    /// `Z+`.
    Far,
    /// The one root of a tangent ray, or the ray's point nearest the
    /// sphere when it misses.
    Tangent,
    /// No observation: carried from the previous frame (or the rest pose).
    Carried,
}

/// What decided a choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Cue {
    /// Only one candidate existed.
    Single,
    /// Exactly one root broke an anatomy rule.
    Anatomy,
    /// The HLS brightness of parent and child (frame 0).
    Brightness,
    /// Every cue abstained: the near root.
    Undecided,
    /// Nearest to the previous frame (or its prediction).
    Continuity,
    /// The sequence solver's dynamic programme.
    Smoothness,
    /// The joint was lost in this frame.
    Lost,
}

fn joint_name<S: Serializer>(j: &usize, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(VBHAS16_JOINTS.get(*j).copied().unwrap_or("?"))
}

/// One joint's lift in one frame (spec 02 §3.10: case, choice, cue, length
/// adjustment).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Decision {
    /// Source frame index.
    pub frame: usize,
    /// vbhas16 joint.
    #[serde(serialize_with = "joint_name")]
    pub joint: usize,
    /// Roots of eq. 2-22: 0 (miss), 1 (tangent), 2.
    pub roots: u8,
    /// The root taken.
    pub chosen: Choice,
    /// What decided.
    pub cue: Cue,
    /// The bone's new length when frame 0 adjusted it, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub len_adjust_m: Option<f64>,
    /// The ray missed the sphere by more than the tolerance: the book asks
    /// the user to correct this joint.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub needs_user: bool,
}

/// The key triangle of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KeyFrame {
    /// Source frame index.
    pub frame: usize,
    /// Candidate poses of the triangle (P3P solutions, or 1 for the book's
    /// later frames).
    pub candidates: usize,
    /// Which candidate was taken.
    pub chosen: usize,
    /// Largest distance residual of eq. 2-24, metres (0 for P3P poses).
    pub residual_m: f64,
}

/// Everything a run decided: `decisions` holds only joint-frames with a
/// real choice or a problem (two roots, a miss, a lost joint), so the log
/// stays small.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReconLog {
    /// The solver that ran.
    pub solver: Solver,
    /// Key triangle per frame.
    pub key_frames: Vec<KeyFrame>,
    /// Joint decisions.
    pub decisions: Vec<Decision>,
    /// Bone lengths after frame 0's adjustments, metres, vbhas16 order
    /// (Root: 0).
    pub bone_m: [f64; 16],
    /// RMS reprojection error of the result against the track, pixels.
    pub reprojection_rms_px: f64,
}

/// Joint positions per frame with their confidences and the log.
#[derive(Debug, Clone, PartialEq)]
pub struct Reconstruction {
    /// Camera-frame positions, metres, vbhas16 order.
    pub camera_points: Vec<[DVec3; 16]>,
    /// Confidence of each position, `[0, 1]`.
    pub confidence: Vec<[f64; 16]>,
    /// The decisions.
    pub log: ReconLog,
    /// The subject's model the solver fitted (`ReconParams::fit_lengths`),
    /// which the positions keep; `None` when it took the given one.
    pub fitted: Option<BodyModel>,
}

impl Reconstruction {
    /// The world positions as a `points3d` document (vbhas16 names).
    pub fn to_points3d(&self, view: &View, fps: f64) -> Points3d {
        vbhas16_points3d(
            fps,
            self.camera_points
                .iter()
                .map(|p| p.map(|x| Some(view.world_from_cam(x)))),
            &self.confidence,
        )
    }

    /// The world positions, vbhas16 order (the input of a BVH fit).
    pub fn world_points(&self, view: &View) -> Vec<[DVec3; 16]> {
        self.camera_points
            .iter()
            .map(|p| p.map(|x| view.world_from_cam(x)))
            .collect()
    }
}

/// A `points3d` of vbhas16 joints from per-frame world positions and
/// confidences.
pub(crate) fn vbhas16_points3d(
    fps: f64,
    positions: impl Iterator<Item = [Option<DVec3>; 16]>,
    confidence: &[[f64; 16]],
) -> Points3d {
    let mut out = Points3d::new(
        fps,
        VBHAS16_JOINTS.iter().map(|s| s.to_string()).collect(),
        VBHAS16_PARENTS.to_vec(),
    );
    out.frames = positions
        .zip(confidence)
        .map(|(p, c)| Points3dFrame {
            positions: p.to_vec(),
            confidence: c.to_vec(),
        })
        .collect();
    out
}

/// Bones shorter than this are taken as none: the joint sits on its
/// neighbour, whatever its pixel says.
pub(crate) const ZERO_BONE_M: f64 = 1e-6;

/// The length linking `a` and `b` in [`SOLVE_ORDER`] (a bone either way).
pub(crate) fn link(model: &BodyModel, a: usize, b: usize) -> f64 {
    if VBHAS16_PARENTS[a] == Some(b) {
        model.bone[a]
    } else {
        model.bone[b]
    }
}

/// Every key-triangle pose of frame `k` in the camera frame, the one the
/// book would take (closest to upright facing, spec 02 §3.9 step 8, with
/// "upright" taken in the output world so a tilted camera is allowed for)
/// first.
pub(crate) fn key_candidates(
    obs: &Observations,
    k: usize,
    view: &View,
    model: &BodyModel,
) -> Result<Vec<[DVec3; 3]>> {
    let frame = obs.first_frame + k;
    let mut px = [[0.0; 2]; 3];
    for (i, &jk) in KEY_JOINTS.iter().enumerate() {
        px[i] = obs.pixels[k][jk].ok_or_else(|| {
            ReconError::frame(
                frame,
                format!(
                    "key joint {} is lost; the key triangle needs all three",
                    VBHAS16_JOINTS[jk]
                ),
            )
        })?;
    }
    let [lr, cl, cr] = model.key_sides();
    let tri = KeyTriangle::from_sides(lr, cl, cr)
        .map_err(|source| ReconError::KeyTriangle { frame, source })?;
    let pose = key_triangle_pose(
        &px,
        &view.camera.intrinsics,
        &view.camera.distortion,
        &tri,
        &PoseParams::default(),
    )
    .map_err(|source| ReconError::KeyTriangle { frame, source })?;
    let (cam_from_world, _) = view.cam_from_world();
    let up_cam = cam_from_world * DVec3::Y;
    let mut sols: Vec<(f64, [DVec3; 3])> = pose
        .solutions
        .iter()
        .map(|s| {
            let pts = tri.points.map(|p| {
                let c = s.rotation * p + s.t;
                DVec3::new(c.x, c.y, c.z)
            });
            let rot = DMat3::from_cols_slice(s.rotation.as_slice());
            // Object Y is the trunk's up, object Z its forward; facing the
            // camera means forward points back along the view ray.
            let centre = (pts[0] + pts[1] + pts[2]) / 3.0;
            let toward = -centre.normalize_or_zero();
            let toward_h = (toward - up_cam * toward.dot(up_cam)).normalize_or_zero();
            let want_z = if pose.facing { toward_h } else { -toward_h };
            let score = (rot * DVec3::Y).dot(up_cam) + (rot * DVec3::Z).dot(want_z);
            (-score, pts)
        })
        .collect();
    sols.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(sols.into_iter().map(|s| s.1).collect())
}

/// The rest vector from `known` to `child` in the camera frame (a lost
/// joint's stand-in when no earlier frame has it).
fn rest_vector(model: &BodyModel, child: usize, known: usize, cam_from_world: DMat3) -> DVec3 {
    let v = if VBHAS16_PARENTS[child] == Some(known) {
        model.offsets[child]
    } else {
        -model.offsets[known]
    };
    cam_from_world * v
}

/// Lifts every non-key joint of frame `k` given its key joints (spec 02
/// §3.10 and §3.11), pushing decisions. `prev` holds the frames before.
#[allow(clippy::too_many_arguments)]
fn lift_frame(
    obs: &Observations,
    k: usize,
    key: [DVec3; 3],
    model: &mut BodyModel,
    prev: &[[DVec3; 16]],
    image: Option<&RgbImage>,
    view: &View,
    params: &ReconParams,
    log: &mut Vec<Decision>,
    conf: &mut [f64; 16],
) -> [DVec3; 16] {
    let mut p = [DVec3::ZERO; 16];
    // Joints placed from this frame's rays, for the rigid distances.
    let mut placed = [false; 16];
    for (i, &jk) in KEY_JOINTS.iter().enumerate() {
        p[jk] = key[i];
        conf[jk] = obs.weight[k][jk];
        placed[jk] = true;
    }
    let frame = obs.first_frame + k;
    let (cam_from_world, _) = view.cam_from_world();
    for &(child, known) in &SOLVE_ORDER {
        let base = p[known];
        let len = link(model, child, known);
        let Some(ray) = obs.rays[k][child] else {
            p[child] = base
                + match prev.last() {
                    Some(q) => q[child] - q[known],
                    None => rest_vector(model, child, known, cam_from_world),
                };
            conf[child] = 0.0;
            log.push(Decision {
                frame,
                joint: child,
                roots: 0,
                chosen: Choice::Carried,
                cue: Cue::Lost,
                len_adjust_m: None,
                needs_user: false,
            });
            continue;
        };
        conf[child] = obs.weight[k][child];
        if len < ZERO_BONE_M {
            p[child] = base;
            continue;
        }
        let roots = ray_sphere(ray, base, len, params.tangent_tol);
        let mut decision = Decision {
            frame,
            joint: child,
            roots: roots.count(),
            chosen: Choice::Tangent,
            cue: Cue::Single,
            len_adjust_m: None,
            needs_user: false,
        };
        p[child] = match roots {
            Roots::Tangent(x) => x,
            Roots::Miss { point, distance_m } => {
                if (distance_m - len) / len <= params.length_adjust_tol {
                    if k == 0 {
                        // The book adjusts the skeleton: for good, in frame 0.
                        set_link(model, child, known, distance_m);
                        decision.len_adjust_m = Some(distance_m);
                    }
                } else {
                    decision.needs_user = true;
                    conf[child] = 0.0;
                }
                // Less sure than an exact root; the length is off.
                conf[child] *= 0.5;
                point
            }
            Roots::Two { near, far } => {
                let bad = [near, far].map(|x| {
                    violates(child, x, &p)
                        || (params.rigid_cue
                            && (breaks_rigid(child, x, &p, &placed, model)
                                || (child == j::ROOT
                                    && !hips_can_fit(obs, k, x, &p, model, params.tangent_tol))))
                });
                let (pick_far, cue) = if bad[0] != bad[1] {
                    (bad[0], Cue::Anatomy)
                } else if let Some(q) = prev.last() {
                    let target = match (params.continuity, prev.len()) {
                        (Continuity::Predicted, n) if n >= 2 => 2.0 * q[child] - prev[n - 2][child],
                        _ => q[child],
                    };
                    (
                        far.distance(target) < near.distance(target),
                        Cue::Continuity,
                    )
                } else {
                    match brightness_says_near(obs, k, child, known, image, params) {
                        Some(near_is_brighter) => (!near_is_brighter, Cue::Brightness),
                        None => (false, Cue::Undecided),
                    }
                };
                decision.cue = cue;
                decision.chosen = if pick_far { Choice::Far } else { Choice::Near };
                if pick_far {
                    far
                } else {
                    near
                }
            }
        };
        placed[child] = true;
        if decision.roots != 1 {
            log.push(decision);
        }
    }
    p
}

/// Whether some pair of hip roots lifted from the root at `root` keeps
/// the rigid distances of the root's body (each hip to the chest, hip to
/// hip; [`breaks_rigid`]): the root's own rule, since its rigid partners
/// are lifted from it. True when a hip is lost.
fn hips_can_fit(
    obs: &Observations,
    k: usize,
    root: DVec3,
    p: &[DVec3; 16],
    model: &BodyModel,
    tangent_tol: f64,
) -> bool {
    let roots = |h: usize| {
        obs.rays[k][h].map(|ray| ray_sphere(ray, root, model.bone[h], tangent_tol).candidates())
    };
    let (Some(left), Some(right)) = (roots(j::L_HIP), roots(j::R_HIP)) else {
        return true;
    };
    let mut q = *p;
    q[j::ROOT] = root;
    let mut placed = [false; 16];
    placed[j::CHEST] = true;
    placed[j::ROOT] = true;
    left.iter().any(|&l| {
        if breaks_rigid(j::L_HIP, l, &q, &placed, model) {
            return false;
        }
        let (mut q, mut placed) = (q, placed);
        q[j::L_HIP] = l;
        placed[j::L_HIP] = true;
        right
            .iter()
            .any(|&r| !breaks_rigid(j::R_HIP, r, &q, &placed, model))
    })
}

/// How far the joints lifted from `joint` at `x` in frame `k` (its
/// subtree in [`SOLVE_ORDER`]) miss their bones at best: each ray's miss
/// relative to its bone, summed, with every two-root joint taking the root
/// under which its own subtree misses least. Free of the cues, so a wrong
/// choice below cannot make a key-triangle pose look worse than it is.
fn subtree_misfit(
    obs: &Observations,
    k: usize,
    joint: usize,
    x: DVec3,
    model: &BodyModel,
    tangent_tol: f64,
) -> f64 {
    let mut sum = 0.0;
    for &(child, _) in SOLVE_ORDER.iter().filter(|&&(_, known)| known == joint) {
        let Some(ray) = obs.rays[k][child] else {
            continue;
        };
        let len = link(model, child, joint);
        let below = |y| subtree_misfit(obs, k, child, y, model, tangent_tol);
        sum += if len < ZERO_BONE_M {
            below(x)
        } else {
            match ray_sphere(ray, x, len, tangent_tol) {
                Roots::Two { near, far } => below(near).min(below(far)),
                Roots::Tangent(y) => below(y),
                Roots::Miss { point, distance_m } => (distance_m - len) / len + below(point),
            }
        };
    }
    sum
}

/// Spec 02 §3.10 cue 3: nearer regions are brighter, so a child brighter
/// than its parent takes the near root. `None` without a frame image.
fn brightness_says_near(
    obs: &Observations,
    k: usize,
    child: usize,
    known: usize,
    image: Option<&RgbImage>,
    params: &ReconParams,
) -> Option<bool> {
    let img = image?;
    let w = params.brightness_window_px;
    let lc = lightness(img, obs.pixels[k][child]?, w)?;
    let lp = lightness(img, obs.pixels[k][known]?, w)?;
    (lc != lp).then_some(lc > lp)
}

fn set_link(model: &mut BodyModel, a: usize, b: usize, len: f64) {
    let jn = if VBHAS16_PARENTS[a] == Some(b) { a } else { b };
    model.offsets[jn] = model.offsets[jn].normalize_or_zero() * len;
    if let Ok(m) = BodyModel::from_offsets(model.offsets) {
        *model = m;
    }
}

/// RMS distance, in pixels, of every observed joint's projection from its
/// tracked ray.
pub(crate) fn reprojection_rms_px(obs: &Observations, pts: &[[DVec3; 16]]) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for (rays, p) in obs.rays.iter().zip(pts) {
        for (r, x) in rays.iter().zip(p) {
            if let Some(r) = r {
                if x.z > 0.0 {
                    s += ((x.x / x.z - r.x).powi(2) + (x.y / x.z - r.y).powi(2))
                        * obs.focal_px.powi(2);
                    n += 1;
                }
            }
        }
    }
    if n == 0 {
        0.0
    } else {
        (s / n as f64).sqrt()
    }
}

/// The book's solver (spec 02 §3.10–3.11): the key triangle of frame 0 by
/// the key-triangle pose (the pose closest to upright facing), every other
/// joint by ray–sphere with anatomy, then brightness (`frame0`, the first
/// frame's image), deciding; later frames' key depths by eq. 2-24 from the
/// previous frame's, and continuity.
///
/// # Errors
/// [`ReconError::KeyTriangle`] when frame 0's key triangle has no pose;
/// [`ReconError::Frame`] when a key joint of frame 0 is lost.
pub fn reconstruct_book(
    obs: &Observations,
    view: &View,
    model: &BodyModel,
    frame0: Option<&RgbImage>,
    params: &ReconParams,
) -> Result<Reconstruction> {
    if obs.is_empty() {
        return Err(ReconError::invalid("the track has no frames"));
    }
    let mut model = model.clone();
    let first = key_candidates(obs, 0, view, &model)?;
    let mut key_frames = vec![KeyFrame {
        frame: obs.first_frame,
        candidates: first.len(),
        chosen: 0,
        residual_m: 0.0,
    }];
    let mut decisions = Vec::new();
    let mut pts: Vec<[DVec3; 16]> = Vec::with_capacity(obs.len());
    let mut conf = vec![[0.0; 16]; obs.len()];
    // Frame 0's triangle [O]: the book has one pose, P3P up to four. Take
    // the one under which the rest of the body fits its bones best (rays
    // missing their spheres by least, summed relative to the bone, over
    // the best of each joint's roots), the most upright-facing on a tie.
    let mut best: Option<(f64, usize)> = None;
    for (c, key) in first.iter().enumerate() {
        let misfit: f64 = KEY_JOINTS
            .iter()
            .zip(key)
            .map(|(&jk, &x)| subtree_misfit(obs, 0, jk, x, &model, params.tangent_tol))
            .sum();
        if best.is_none_or(|(b, _)| misfit < b - 1e-9) {
            best = Some((misfit, c));
        }
    }
    let chosen = best.map_or(0, |b| b.1);
    key_frames[0].chosen = chosen;
    let p0 = lift_frame(
        obs,
        0,
        first[chosen],
        &mut model,
        &[],
        frame0,
        view,
        params,
        &mut decisions,
        &mut conf[0],
    );
    pts.push(p0);
    // Frame-0 model distances (spec 02 §3.11: they do not drift).
    let d = model.key_sides();
    for k in 1..obs.len() {
        let q = &pts[k - 1];
        let key_prev = KEY_JOINTS.map(|jk| q[jk]);
        let rays = KEY_JOINTS.map(|jk| obs.rays[k][jk]);
        let (key, residual) = match rays {
            [Some(a), Some(b), Some(c)] => {
                let kd = key_depths(
                    &[a, b, c],
                    &d,
                    key_prev.map(|p| p.z),
                    params.key_tol_m,
                    params.key_iterations,
                );
                (kd.points, kd.residual_m)
            }
            // A lost key joint: the triangle stays where it was.
            _ => (key_prev, f64::NAN),
        };
        key_frames.push(KeyFrame {
            frame: obs.first_frame + k,
            candidates: 1,
            chosen: 0,
            residual_m: if residual.is_finite() { residual } else { 0.0 },
        });
        let p = lift_frame(
            obs,
            k,
            key,
            &mut model,
            &pts,
            None,
            view,
            params,
            &mut decisions,
            &mut conf[k],
        );
        if !residual.is_finite() {
            for &jk in &KEY_JOINTS {
                conf[k][jk] = 0.0;
            }
        }
        pts.push(p);
    }
    let rms = reprojection_rms_px(obs, &pts);
    Ok(Reconstruction {
        camera_points: pts,
        confidence: conf,
        log: ReconLog {
            solver: Solver::Book,
            key_frames,
            decisions,
            bone_m: model.bone,
            reprojection_rms_px: rms,
        },
        fitted: None,
    })
}
