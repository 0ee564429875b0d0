//! The sequence solver's rigid final stage `[O]`, beyond the book: the
//! whole clip refined in the skeleton's own parameters.
//!
//! The position refinement ([`crate::sequence`], step 3) holds the rigid
//! distances softly (`sigma_bone_m`), so its joints are no pose of any
//! skeleton, and the BVH fitted to them (spec 02 §3.12) lies centimetres
//! away; holding them harder makes the fit to the 2D worse. Here every frame
//! is a pose of the subject's vbhas16 skeleton (the [`BodyModel`]'s
//! offsets): the root's position and the orientation of each of the 11
//! joints that carry a child, started from `vbhas_motion::fit_vbhas16` of
//! the position solution. The data terms are the position refinement's
//! (reprojection through the camera weighted by the track's confidence,
//! acceleration of every joint); the rigid distances need no term, forward
//! kinematics keeps them exactly. So the positions written are the FK of a
//! skeleton pose, and a BVH fitted to them reproduces them.
//!
//! A step moves each orientation by a rotation vector ω applied, in the
//! camera frame, to the joint and everything below it: joint `k` moves by
//! `δp_k = δt + Σ_i ω_i × (p_k − p_i)` over the rotated ancestors `i` of
//! `k` (∂p_k/∂ω_i = −[p_k − p_i]×). The parametrisation is minimal: Root
//! and Chest, with three children each, turn freely (3 parameters), while a
//! joint with one child only swings its bone (2 parameters, ω across the
//! bone), since its twist moves no joint: 27 parameters a frame. Frames
//! couple only through the acceleration term, so the Gauss–Newton normal
//! equations are block pentadiagonal in time with 27×27 blocks
//! ([`crate::banded::BlockBandSolver`], factored from both ends on two threads).

use crate::banded::BlockBandSolver;
use crate::model::BodyModel;
use crate::observe::Observations;
use crate::solve::ReconParams;
use crate::{ReconError, Result};
use glam::{DMat3, DQuat, DVec3};
use rayon::prelude::*;
use vbhas_motion::{fit_vbhas16, fk_all, vbhas16_skeleton, Unit, VBHAS16_JOINTS, VBHAS16_PARENTS};

/// Parameters of one frame: the root position, then the rotation of each
/// joint with children (module doc).
const M: usize = 27;

/// Where each joint's rotation parameters sit in a frame's `M`, and which
/// rotations move each joint.
struct Layout {
    /// First parameter and count (3 for Root and Chest, 2 for a one-child
    /// joint) of each joint's rotation; `None` for leaves.
    params: [Option<(usize, usize)>; 16],
    /// The only child of a one-child joint (its bone fixes the swing plane).
    child: [Option<usize>; 16],
    /// The rotated proper ancestors of each joint (each moves it).
    ancestors: [Vec<usize>; 16],
    /// Where each joint's [`jacobian`] entries start in a frame's, and
    /// (last) their total.
    jstart: [usize; 17],
}

impl Layout {
    fn new() -> Layout {
        let mut params = [None; 16];
        let mut child = [None; 16];
        let mut next = 3;
        for jn in 0..16 {
            let kids: Vec<usize> = (0..16)
                .filter(|&c| VBHAS16_PARENTS[c] == Some(jn))
                .collect();
            let dof = match kids.len() {
                0 => continue,
                1 => 2,
                _ => 3,
            };
            if kids.len() == 1 {
                child[jn] = Some(kids[0]);
            }
            params[jn] = Some((next, dof));
            next += dof;
        }
        debug_assert_eq!(next, M);
        let ancestors = std::array::from_fn(|jn| {
            let mut up = Vec::new();
            let mut at = VBHAS16_PARENTS[jn];
            while let Some(a) = at {
                up.push(a);
                at = VBHAS16_PARENTS[a];
            }
            up
        });
        let mut jstart = [0; 17];
        for jn in 0..16 {
            let dof: usize = ancestors[jn]
                .iter()
                .filter_map(|&a: &usize| params[a].map(|(_, d)| d))
                .sum();
            jstart[jn + 1] = jstart[jn] + 3 + dof;
        }
        Layout {
            params,
            child,
            ancestors,
            jstart,
        }
    }

    /// The rotation axes of each joint's parameters at positions `p`: the
    /// camera axes, or two axes across a one-child joint's bone.
    fn axes(&self, p: &[DVec3; 16]) -> [[DVec3; 3]; 16] {
        std::array::from_fn(|jn| match self.child[jn] {
            Some(c) => {
                // A bone of no length turns nothing; any pair will do.
                let (a, b) = (p[c] - p[jn]).normalize_or(DVec3::Z).any_orthonormal_pair();
                [a, b, DVec3::ZERO]
            }
            None => [DVec3::X, DVec3::Y, DVec3::Z],
        })
    }
}

/// One frame's skeleton pose in the camera frame: the root's position and
/// each joint's orientation (rest frame → camera; a leaf's is unused).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pose {
    root: DVec3,
    rot: [DQuat; 16],
}

/// Joint positions of `pose` (forward kinematics, vbhas16 order).
fn fk(offsets: &[DVec3; 16], pose: &Pose) -> [DVec3; 16] {
    let mut p = [pose.root; 16];
    for k in 1..16 {
        if let Some(parent) = VBHAS16_PARENTS[k] {
            p[k] = p[parent] + pose.rot[parent] * offsets[k];
        }
    }
    p
}

/// `pose` moved by `step` (this frame's `M` parameters on `axes`, module
/// doc): each joint's orientation turned by its own increment and its
/// ancestors'.
fn retract(layout: &Layout, axes: &[[DVec3; 3]; 16], pose: &Pose, step: &[f64]) -> Pose {
    let mut turn = [DQuat::IDENTITY; 16];
    let mut rot = pose.rot;
    for k in 0..16 {
        let above = VBHAS16_PARENTS[k].map_or(DQuat::IDENTITY, |p| turn[p]);
        let own = layout.params[k].map_or(DQuat::IDENTITY, |(at, dof)| {
            let w: DVec3 = (0..dof).map(|i| axes[k][i] * step[at + i]).sum();
            DQuat::from_scaled_axis(w)
        });
        turn[k] = own * above;
        rot[k] = (turn[k] * pose.rot[k]).normalize();
    }
    Pose {
        root: pose.root + DVec3::from_slice(&step[..3]),
        rot,
    }
}

/// Appends to `out` the parameters that move joint `k` of positions `p`,
/// each with ∂p_k/∂parameter: the axes for the root position, `a × (p_k −
/// p_i)` for axis `a` of ancestor `i` (−[p_k − p_i]× applied to the axis);
/// `layout.jstart` counts them.
fn jacobian(
    layout: &Layout,
    axes: &[[DVec3; 3]; 16],
    p: &[DVec3; 16],
    k: usize,
    out: &mut Vec<(usize, DVec3)>,
) {
    out.extend([(0, DVec3::X), (1, DVec3::Y), (2, DVec3::Z)]);
    for &i in &layout.ancestors[k] {
        if let Some((at, dof)) = layout.params[i] {
            let arm = p[k] - p[i];
            out.extend((0..dof).map(|a| (at + a, axes[i][a].cross(arm))));
        }
    }
}

/// `a·bᵀ`.
fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// Residual weights: the position refinement's (`√w·f/σ_px` per joint,
/// `1/σ_acc` per acceleration).
struct Weights {
    reproj: Vec<[f64; 16]>,
    acc: f64,
}

/// `½Σr²` of positions `pts`.
fn cost(obs: &Observations, w: &Weights, pts: &[[DVec3; 16]]) -> f64 {
    let mut c = 0.0;
    for (k, p) in pts.iter().enumerate() {
        for (jn, &x) in p.iter().enumerate() {
            if let Some(r) = obs.rays[k][jn] {
                if x.z <= 1e-9 {
                    return f64::INFINITY;
                }
                let s = w.reproj[k][jn];
                c += s * s * ((x.x / x.z - r.x).powi(2) + (x.y / x.z - r.y).powi(2));
            }
        }
        if k >= 1 && k + 1 < pts.len() {
            for jn in 0..16 {
                c += w.acc.powi(2)
                    * (pts[k + 1][jn] - 2.0 * p[jn] + pts[k - 1][jn]).length_squared();
            }
        }
    }
    0.5 * c
}

/// The starting poses: `fit_vbhas16` of `pts` on the model's skeleton, in
/// the camera frame (the fit is frame-free: Kabsch at Root and Chest,
/// swings on one-child joints).
fn initial_poses(model: &BodyModel, pts: &[[DVec3; 16]], frame_time: f64) -> Result<Vec<Pose>> {
    let mut skeleton = vbhas16_skeleton(1.0, Unit::M)?;
    let mut node = [0usize; 16];
    for (k, name) in VBHAS16_JOINTS.iter().enumerate() {
        node[k] = skeleton
            .index_of(name)
            .ok_or_else(|| ReconError::invalid(format!("vbhas16 skeleton lacks {name}")))?;
        if k > 0 {
            skeleton.joints[node[k]].offset = model.offsets[k];
        }
    }
    let motion = fit_vbhas16(&skeleton, pts, frame_time)?;
    let nodes = skeleton.joints.len();
    Ok(fk_all(&motion)
        .chunks_exact(nodes)
        .map(|row| Pose {
            root: row[node[0]].position,
            rot: node.map(|i| row[i].rotation),
        })
        .collect())
}

/// Replaces the camera-frame positions `pts` by the FK of the skeleton
/// poses that best fit `obs` (module doc); returns the Gauss–Newton
/// iterations taken.
///
/// # Errors
/// [`ReconError::Motion`] when a position is not finite.
pub(crate) fn refine_rigid(
    obs: &Observations,
    model: &BodyModel,
    params: &ReconParams,
    pts: &mut [[DVec3; 16]],
) -> Result<usize> {
    let n = pts.len();
    if n == 0 {
        return Ok(0);
    }
    let dt = 1.0 / obs.fps;
    let w = Weights {
        reproj: obs
            .weight
            .iter()
            .map(|ws| ws.map(|x| x.sqrt() * obs.focal_px / params.sigma_px))
            .collect(),
        acc: if n >= 3 {
            1.0 / (params.accel_mps2 * dt * dt)
        } else {
            0.0
        },
    };
    let layout = Layout::new();
    let mut poses = initial_poses(model, pts, dt)?;
    let mut cur: Vec<[DVec3; 16]> = poses.iter().map(|q| fk(&model.offsets, q)).collect();
    let mut current = cost(obs, &w, &cur);
    let mut lambda = 1e-4;
    let wa2 = w.acc * w.acc;
    // Buffers of every iteration: the Jacobians, the normal equations'
    // blocks (`diag` only its lower triangle), the gradient, the factor.
    let mm = M * M;
    let per_frame = layout.jstart[16];
    let mut jac: Vec<(usize, DVec3)> = Vec::with_capacity(n * per_frame);
    let mut diag = vec![0.0; n * mm];
    // A block per frame (the last one or two unused), so that frames
    // assemble in parallel.
    let mut up1 = vec![0.0; n * mm];
    let mut up2 = vec![0.0; n * mm];
    let mut g = vec![0.0; n * M];
    let mut step = vec![0.0; n * M];
    let mut solver = BlockBandSolver::new(n, M);
    let mut iterations = 0;
    'outer: for _ in 0..params.rigid_iterations {
        iterations += 1;
        let axes: Vec<[[DVec3; 3]; 16]> = cur.iter().map(|p| layout.axes(p)).collect();
        jac.clear();
        for (p, ax) in cur.iter().zip(&axes) {
            for k in 0..16 {
                jacobian(&layout, ax, p, k, &mut jac);
            }
        }
        let rows = |f: usize, jn: usize| {
            &jac[f * per_frame + layout.jstart[jn]..f * per_frame + layout.jstart[jn + 1]]
        };
        // The acceleration about frame c has weights 1, −2, 1 on frames
        // c−1, c, c+1 (for 1 ≤ c ≤ n−2); frame f's weight in it.
        let coef = |f: usize, c: usize| -> f64 {
            if c == 0 || c + 2 > n || f + 1 < c || f > c + 1 {
                0.0
            } else {
                [1.0, -2.0, 1.0][f + 1 - c]
            }
        };
        // Per frame and joint, the residuals' Hessian on the joint's
        // position is one 3×3 matrix (reprojection through the camera plus
        // the acceleration terms summed over the three frames that hold
        // it), so each block is Jᵀ·H·J over the joint's few parameters
        // (a joint moves with its ancestors only), lower triangle only.
        let blocks = diag
            .par_chunks_mut(mm)
            .zip(g.par_chunks_mut(M))
            .zip(up1.par_chunks_mut(mm).zip(up2.par_chunks_mut(mm)));
        blocks.enumerate().for_each(|(f, ((h, gf), (u1, u2)))| {
            h.fill(0.0);
            gf.fill(0.0);
            let cs = f.saturating_sub(1)..f + 2;
            let acc_ff: f64 = wa2 * cs.clone().map(|c| coef(f, c).powi(2)).sum::<f64>();
            for (jn, &x) in cur[f].iter().enumerate() {
                let mut hm = DMat3::from_diagonal(DVec3::splat(acc_ff));
                let mut e: DVec3 = cs
                    .clone()
                    .filter(|&c| coef(f, c) != 0.0)
                    .map(|c| {
                        wa2 * coef(f, c) * (cur[c + 1][jn] - 2.0 * cur[c][jn] + cur[c - 1][jn])
                    })
                    .sum();
                if let Some(r) = obs.rays[f][jn] {
                    let s2 = w.reproj[f][jn].powi(2);
                    let iz = 1.0 / x.z;
                    let ju = DVec3::new(iz, 0.0, -x.x * iz * iz);
                    let jv = DVec3::new(0.0, iz, -x.y * iz * iz);
                    let (ru, rv) = (x.x * iz - r.x, x.y * iz - r.y);
                    hm += s2 * (outer(ju, ju) + outer(jv, jv));
                    e += s2 * (ju * ru + jv * rv);
                }
                let js = rows(f, jn);
                for (u, &(iu, au)) in js.iter().enumerate() {
                    gf[iu] += au.dot(e);
                    let hau = hm * au;
                    for &(iv, av) in &js[..=u] {
                        let (row, col) = (iu.max(iv), iu.min(iv));
                        h[col * M + row] += hau.dot(av);
                    }
                }
            }
            // Frames one and two ahead: the weights summed over the
            // accelerations that hold both, times Jₜᵀ·Jₜ₊ₖ per joint.
            for (d, blk) in [(1, u1), (2, u2)] {
                if f + d >= n {
                    continue;
                }
                let wk: f64 = wa2 * cs.clone().map(|c| coef(f, c) * coef(f + d, c)).sum::<f64>();
                blk.fill(0.0);
                if wk == 0.0 {
                    continue;
                }
                for jn in 0..16 {
                    let theirs = rows(f + d, jn);
                    for &(iu, au) in rows(f, jn) {
                        let au = au * wk;
                        for &(iv, av) in theirs {
                            blk[iv * M + iu] += au.dot(av);
                        }
                    }
                }
            }
        });
        for _ in 0..6 {
            let damped = |t: usize, out: &mut [f64]| {
                let h = &diag[t * mm..(t + 1) * mm];
                out.copy_from_slice(h);
                for i in 0..M {
                    out[i * M + i] += lambda * h[i * M + i].max(1e-9);
                }
            };
            if solver.factor(damped, &up1, &up2).is_none() {
                lambda *= 10.0;
                continue;
            }
            for (s, v) in step.iter_mut().zip(&g) {
                *s = -v;
            }
            solver.solve(&mut step);
            let (trial, trial_pts): (Vec<Pose>, Vec<[DVec3; 16]>) = poses
                .par_iter()
                .zip(axes.par_iter().zip(step.par_chunks(M)))
                .map(|(q, (ax, st))| {
                    let q = retract(&layout, ax, q, st);
                    (q, fk(&model.offsets, &q))
                })
                .unzip();
            let c = cost(obs, &w, &trial_pts);
            if c < current {
                let gain = (current - c) / current.max(1e-300);
                poses = trial;
                cur = trial_pts;
                current = c;
                lambda = (lambda * 0.3).max(1e-9);
                if gain < 1e-10 {
                    break 'outer;
                }
                continue 'outer;
            }
            lambda *= 10.0;
        }
        break;
    }
    pts.copy_from_slice(&cur);
    Ok(iterations)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::j;

    /// A pose with every orientation turned a little differently.
    fn some_pose(root: DVec3) -> Pose {
        Pose {
            root,
            rot: std::array::from_fn(|k| {
                DQuat::from_scaled_axis(DVec3::new(0.3 * k as f64, -0.2, 0.1 * (k % 3) as f64))
                    .normalize()
            }),
        }
    }

    fn model() -> BodyModel {
        let s = vbhas16_skeleton(1.75, Unit::M).unwrap();
        BodyModel::from_skeleton(&s).unwrap()
    }

    #[test]
    fn fk_jacobian_matches_finite_differences() {
        let layout = Layout::new();
        let m = model();
        let pose = some_pose(DVec3::new(0.1, -0.2, 4.0));
        let p = fk(&m.offsets, &pose);
        let axes = layout.axes(&p);
        let h = 1e-6;
        for param in 0..M {
            let mut step = [0.0; M];
            step[param] = h;
            let plus = fk(&m.offsets, &retract(&layout, &axes, &pose, &step));
            step[param] = -h;
            let minus = fk(&m.offsets, &retract(&layout, &axes, &pose, &step));
            for k in 0..16 {
                let numeric = (plus[k] - minus[k]) / (2.0 * h);
                let mut rows = Vec::new();
                jacobian(&layout, &axes, &p, k, &mut rows);
                assert_eq!(rows.len(), layout.jstart[k + 1] - layout.jstart[k]);
                let analytic: DVec3 = rows
                    .iter()
                    .filter(|(i, _)| *i == param)
                    .map(|(_, d)| *d)
                    .sum();
                assert!(
                    (numeric - analytic).length() < 1e-8,
                    "joint {k}, parameter {param}: {numeric} vs {analytic}"
                );
            }
        }
        // Leaves carry no parameters; the wrist hangs from the root
        // position and four rotated joints (Root, Chest: 3 each; shoulder,
        // elbow: 2 each, their twist moving nothing).
        assert_eq!(layout.params[j::L_WRIST], None);
        assert_eq!(layout.params[j::CHEST].map(|x| x.1), Some(3));
        assert_eq!(layout.params[j::L_ELBOW].map(|x| x.1), Some(2));
        let mut rows = Vec::new();
        jacobian(&layout, &axes, &p, j::L_WRIST, &mut rows);
        assert_eq!(rows.len(), 3 + 3 + 3 + 2 + 2);
    }

    /// 30 frames of CMU 131_01 (30 fps) seen from 4 m: its scene and the
    /// observations of `truth` (world positions) through its camera.
    fn clip_scene() -> crate::synth::Scene {
        let m = crate::synth::cmu_clip("131_01.bvh", 30);
        crate::synth::scene(&m, 4.0, 0.0, 50.0).unwrap()
    }

    fn observe(sc: &crate::synth::Scene, world: &[[DVec3; 16]]) -> Observations {
        let track = crate::synth::project(world, &sc.view, 30.0);
        crate::observe::observations(&track, None, &sc.view).unwrap()
    }

    fn to_cam(sc: &crate::synth::Scene, world: &[[DVec3; 16]]) -> Vec<[DVec3; 16]> {
        let (r, t) = sc.view.cam_from_world();
        world.iter().map(|p| p.map(|x| r * x + t)).collect()
    }

    /// Largest distance between matching joints, metres.
    fn max_gap(a: &[[DVec3; 16]], b: &[[DVec3; 16]]) -> f64 {
        a.iter()
            .zip(b)
            .flat_map(|(p, q)| p.iter().zip(q).map(|(x, y)| x.distance(*y)))
            .fold(0.0, f64::max)
    }

    /// A deterministic, non-rigid disturbance of up to `size` metres per
    /// coordinate.
    fn disturb(pts: &[[DVec3; 16]], size: f64) -> Vec<[DVec3; 16]> {
        pts.iter()
            .enumerate()
            .map(|(k, p)| {
                std::array::from_fn(|jn| {
                    let a = (k * 16 + jn) as f64;
                    p[jn] + DVec3::new((a * 1.3).sin(), (a * 2.1).cos(), (a * 0.7).sin()) * size
                })
            })
            .collect()
    }

    /// Every bone of every frame at the model's length.
    fn assert_skeleton_bones(pts: &[[DVec3; 16]], model: &BodyModel) {
        assert!(
            bone_spread(pts) < 1e-9,
            "bones vary by {} m",
            bone_spread(pts)
        );
        for k in 1..16 {
            let len = pts[0][k].distance(pts[0][VBHAS16_PARENTS[k].unwrap()]);
            assert!((len - model.bone[k]).abs() < 1e-9, "bone {k}: {len} m");
        }
    }

    /// Largest change of any bone's length over the frames, metres.
    fn bone_spread(pts: &[[DVec3; 16]]) -> f64 {
        (1..16)
            .map(|k| {
                let parent = VBHAS16_PARENTS[k].unwrap();
                let lens = pts.iter().map(|p| p[k].distance(p[parent]));
                let (lo, hi) = lens.fold((f64::MAX, 0.0f64), |(lo, hi), l| (lo.min(l), hi.max(l)));
                hi - lo
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn noise_free_clip_stays_exact() {
        // One real pose gliding at 1 m/s: exact 2D and no acceleration, so
        // the truth is the cost's zero; started on it or 1 cm off (and not
        // rigid), the stage ends on it. Seen from the front the right thigh
        // is nearly across its ray: 2 cm takes the knee over, onto its
        // mirror, which is another zero (29 mm off even after 100
        // iterations).
        let sc = clip_scene();
        let world: Vec<[DVec3; 16]> = (0..30)
            .map(|k| sc.truth[0].map(|x| x + DVec3::new(k as f64 / 30.0, 0.0, 0.0)))
            .collect();
        let obs = observe(&sc, &world);
        let truth = to_cam(&sc, &world);
        let params = ReconParams {
            rigid_iterations: 30,
            ..Default::default()
        };
        for start in [truth.clone(), disturb(&truth, 0.01)] {
            let mut pts = start;
            refine_rigid(&obs, &sc.model, &params, &mut pts).unwrap();
            let gap = max_gap(&pts, &truth);
            assert!(gap <= 1e-6, "{gap} m from the truth");
        }
    }

    #[test]
    fn non_rigid_input_comes_out_rigid() {
        // The real clip with exact 2D, started from the truth disturbed by
        // up to 2 cm per coordinate: bones come out of one length each, the
        // skeleton's, and on the optimum reached from the truth itself
        // (which the acceleration term pulls about 3 mm off it) to a
        // fraction of a millimetre: 12 iterations end 0.36 mm from it on
        // the mean, a nearby optimum of the same terms (20 and 30 end
        // there too).
        let sc = clip_scene();
        let obs = observe(&sc, &sc.truth);
        let truth = to_cam(&sc, &sc.truth);
        let params = ReconParams {
            rigid_iterations: 12,
            ..Default::default()
        };
        let mut optimum = truth.clone();
        refine_rigid(&obs, &sc.model, &params, &mut optimum).unwrap();
        let mut pts = disturb(&truth, 0.02);
        assert!(bone_spread(&pts) > 0.02);
        refine_rigid(&obs, &sc.model, &params, &mut pts).unwrap();
        assert_skeleton_bones(&pts, &sc.model);
        let mean = |a: &[[DVec3; 16]], b: &[[DVec3; 16]]| {
            a.iter()
                .zip(b)
                .flat_map(|(p, q)| p.iter().zip(q).map(|(x, y)| x.distance(*y)))
                .sum::<f64>()
                / (16 * a.len()) as f64
        };
        let (off, bias) = (mean(&pts, &optimum), mean(&optimum, &truth));
        assert!(off < 5e-4, "{:.3} mm from the optimum", off * 1e3);
        assert!(bias < 5e-3, "optimum {:.2} mm from the truth", bias * 1e3);
    }
    #[test]
    fn one_and_two_frames_come_out_rigid() {
        // No acceleration term, and in frame 1 a forearm never seen: the
        // damping alone holds what no residual fixes.
        let sc = clip_scene();
        for n in [1, 2] {
            let world = &sc.truth[..n];
            let mut obs = observe(&sc, world);
            obs.rays[n - 1][j::L_WRIST] = None;
            obs.weight[n - 1][j::L_WRIST] = 0.0;
            let truth = to_cam(&sc, world);
            let mut pts = disturb(&truth, 0.01);
            refine_rigid(&obs, &sc.model, &ReconParams::default(), &mut pts).unwrap();
            assert!(pts.iter().flatten().all(|x| x.is_finite()));
            assert_skeleton_bones(&pts, &sc.model);
        }
    }
}
