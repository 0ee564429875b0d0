//! Key-frames by error-driven refinement of uniform samples on the whole
//! pose (ours, `[O]`; docs/keyframes.md).
//!
//! LCS (§6.2) chooses key-frames on the eight bone angles; the
//! reconstruction error is measured on every joint, the root translation and
//! every twist. This method works on what is measured:
//!
//! - **Curve** ([`pose_curve`]): per frame, every rotating joint's local
//!   rotation as a continuous exponential map relative to frame 0 (what
//!   [`crate::reconstruct`] interpolates), and every translated joint's
//!   translation. Each 3-vector carries a weight, so that the weighted sum
//!   of the per-joint differences estimates the mean joint position error
//!   in mm plus [`ANGLE_WEIGHT`] times the mean joint angle error in
//!   degrees: a rotation error θ at joint j moves each joint below it by
//!   about θ times its rest distance from j.
//! - **Selection** ([`refine`]): start from uniform sampling with the same
//!   count, then move one key-frame at a time, within its neighbours, to the
//!   frame that minimises the estimated error of the intervals it touches,
//!   with the same PCHIP interpolation [`crate::reconstruct`] uses. A move is
//!   kept only when it lowers the estimate, so the result is never worse
//!   than uniform sampling in that estimate. Moving key i changes the PCHIP
//!   slopes of keys i−1, i, i+1 only (and the end slopes when near an end),
//!   so only the four intervals around it are re-evaluated.

use crate::keyframe::{end_slope, hermite, interior_slope, uniform_keyframes};
use glam::{DMat3, DQuat, DVec3};
use std::f64::consts::TAU;
use vbhas_motion::{continuous_expmaps, expmap_from_quat, fk_all, Channel, LocalTransform, Motion};

/// Degrees of mean joint angle error that weigh as much as this many mm of
/// mean joint position error in the refinement's objective.
pub const ANGLE_WEIGHT: f64 = 10.0;

/// A motion as a curve of 3-vectors per frame, with what is needed to
/// estimate the reconstruction error of an interpolated curve (see the
/// module documentation).
#[derive(Debug, Clone)]
pub struct PoseCurve {
    frames: usize,
    /// Values per frame: `groups × 3`, row-major over frames.
    values: Vec<f64>,
    /// Per group: its node, and whether it is a rotation (else the node's
    /// translation).
    groups: Vec<(usize, bool)>,
    /// Per node: parent, and whether it counts in the position error (not
    /// an end site).
    nodes: Vec<(Option<usize>, bool)>,
    /// Per frame and group, the 3×3 matrix (row-major) taking a small change
    /// of the group's vector to the world rotation (rad) or world
    /// translation it makes: the node's world rotation times the Jacobian of
    /// the exponential map at the frame's value, or the parent's world
    /// rotation for a translation.
    mats: Vec<[f64; 9]>,
    /// Per frame and node, its world position minus its parent's.
    bones: Vec<DVec3>,
    /// Rotation groups that turn far from frame 0 (more than [`FAR`]), with
    /// their tracks: where key-frame continuity could pick another turn.
    far: Vec<(usize, Vec<DQuat>)>,
    /// Weight of a joint's world position error (mm per metre, over the
    /// joints counted).
    pos_weight: f64,
    /// Weight of a joint's rotation error (degrees per radian times
    /// [`ANGLE_WEIGHT`], over the rotating joints).
    ang_weight: f64,
}

impl PoseCurve {
    /// Frames of the curve.
    pub fn frames(&self) -> usize {
        self.frames
    }

    fn dims(&self) -> usize {
        self.groups.len() * 3
    }

    fn at(&self, frame: usize, dim: usize) -> f64 {
        self.values[frame * self.dims() + dim]
    }

    fn vec3(&self, frame: usize, g: usize) -> DVec3 {
        let d = &self.values[frame * self.dims() + 3 * g..][..3];
        DVec3::new(d[0], d[1], d[2])
    }

    /// Whether key-frames `a < p < b` in a row get, in the reconstruction's
    /// continuity along key-frames, the turns this curve holds at `p` and
    /// `b` (given those at `a`). Refinement only moves a key-frame where
    /// they do, so the curve's key values stay those
    /// [`crate::reconstruct`] interpolates.
    fn same_turns(&self, a: usize, p: usize, b: usize) -> bool {
        self.far.iter().all(|(g, track)| {
            let vp = nearest_turn(track[p], track[0], self.vec3(a, *g));
            let vb = nearest_turn(track[b], track[0], vp);
            (vp - self.vec3(p, *g)).length() < 1e-6 && (vb - self.vec3(b, *g)).length() < 1e-6
        })
    }

    /// The estimated error of frame `k` when its curve values are off by
    /// `diff` (`dims`): forward kinematics linearised at the frame's pose.
    /// `omega` and `dp` are scratch, one per node.
    fn frame_error(
        &self,
        k: usize,
        diff: &[f64],
        omega: &mut [DVec3],
        dp: &mut [DVec3],
    ) -> [f64; 2] {
        let groups = self.groups.len();
        let mats = &self.mats[k * groups..][..groups];
        let nodes = self.nodes.len();
        let bones = &self.bones[k * nodes..][..nodes];
        omega.fill(DVec3::ZERO);
        dp.fill(DVec3::ZERO);
        let mut ang = 0.0;
        for (g, &(node, rot)) in self.groups.iter().enumerate() {
            let m = &mats[g];
            let d = &diff[3 * g..3 * g + 3];
            let e = DVec3::new(
                m[0] * d[0] + m[1] * d[1] + m[2] * d[2],
                m[3] * d[0] + m[4] * d[1] + m[5] * d[2],
                m[6] * d[0] + m[7] * d[1] + m[8] * d[2],
            );
            if rot {
                ang += e.length();
                omega[node] += e;
            } else {
                dp[node] += e;
            }
        }
        // Each node's rotation and translation errors move the nodes below
        // it: carry them down, parents first.
        for j in 0..nodes {
            if let Some(q) = self.nodes[j].0 {
                let (oq, pq) = (omega[q], dp[q]);
                omega[j] += oq;
                dp[j] += pq + oq.cross(bones[j]);
            }
        }
        let pos: f64 = self
            .nodes
            .iter()
            .zip(dp.iter())
            .filter(|(n, _)| n.1)
            .map(|(_, d)| d.length())
            .sum();
        [self.pos_weight * pos, self.ang_weight * ang]
    }
}

/// The whole-pose curve of `motion` (module documentation).
///
/// Rotations are exponential maps relative to frame 0 made continuous
/// first along `anchors` (sorted frames, the starting key-frames) exactly as
/// [`crate::reconstruct`] makes them continuous along key-frames, then from
/// each anchor frame by frame. Where a joint turns full circle (the root's
/// heading over a long capture) continuity along frames and along key-frames
/// can pick different turns; anchoring keeps the curve on the turns the
/// reconstruction will use.
pub fn pose_curve(motion: &Motion, anchors: &[usize]) -> crate::Result<PoseCurve> {
    let joints = &motion.skeleton.joints;
    let nodes = joints.len();
    let frames = motion.frames();
    let mut poses = vec![LocalTransform::default(); nodes * frames];
    for (k, p) in poses.chunks_exact_mut(nodes.max(1)).enumerate() {
        motion.local_transforms_into(k, p)?;
    }
    let world = fk_all(motion);
    let has = |j: usize, pos: bool| {
        joints[j]
            .channels
            .iter()
            .any(|c| matches!(c, Channel::Position(_)) == pos)
    };
    let mut groups: Vec<(usize, bool)> = (0..nodes)
        .filter(|&j| has(j, false))
        .map(|j| (j, true))
        .collect();
    let n_rot = groups.len().max(1) as f64;
    groups.extend((0..nodes).filter(|&j| has(j, true)).map(|j| (j, false)));
    // End sites neither count in the position error nor carry a joint, so
    // the estimate runs on the other nodes only.
    let real: Vec<usize> = (0..nodes).filter(|&j| !joints[j].end_site).collect();
    let mut compact = vec![usize::MAX; nodes];
    for (c, &j) in real.iter().enumerate() {
        compact[j] = c;
    }
    let node_info: Vec<(Option<usize>, bool)> = real
        .iter()
        .map(|&j| (joints[j].parent.map(|p| compact[p]), true))
        .collect();
    let n_real = real.len().max(1) as f64;
    let ng = groups.len();
    let dims = ng * 3;
    let mut values = vec![0.0; frames * dims];
    let mut mats = vec![[0.0; 9]; frames * ng];
    let mut far = Vec::new();
    for (g, &(j, rot)) in groups.iter().enumerate() {
        let col: Vec<DVec3> = if rot {
            let track: Vec<DQuat> = (0..frames).map(|k| poses[k * nodes + j].rotation).collect();
            let col = anchored_expmaps(&track, anchors);
            if col.iter().any(|v| v.length() > FAR) {
                far.push((g, track));
            }
            col
        } else {
            (0..frames)
                .map(|k| poses[k * nodes + j].translation)
                .collect()
        };
        for (k, v) in col.iter().enumerate() {
            values[k * dims + 3 * g..][..3].copy_from_slice(&v.to_array());
            let m = if rot {
                let r = DMat3::from_quat(world[k * nodes + j].rotation);
                r * expmap_jacobian(*v)
            } else {
                joints[j].parent.map_or(DMat3::IDENTITY, |p| {
                    DMat3::from_quat(world[k * nodes + p].rotation)
                })
            };
            let t = m.transpose().to_cols_array(); // row-major
            mats[k * ng + g] = t;
        }
    }
    let nr = real.len();
    let mut bones = vec![DVec3::ZERO; frames * nr];
    for k in 0..frames {
        for (c, &j) in real.iter().enumerate() {
            if let Some(p) = joints[j].parent {
                bones[k * nr + c] = world[k * nodes + j].position - world[k * nodes + p].position;
            }
        }
    }
    let groups = groups.iter().map(|&(j, rot)| (compact[j], rot)).collect();
    Ok(PoseCurve {
        frames,
        values,
        groups,
        nodes: node_info,
        mats,
        bones,
        far,
        pos_weight: 1000.0 / n_real,
        ang_weight: ANGLE_WEIGHT * 180.0 / std::f64::consts::PI / n_rot,
    })
}

/// The least gain of the estimate (summed over frames) a move must bring.
const MIN_GAIN: f64 = 1e-9;

/// Rotations farther than this from frame 0 (radians) can land on another
/// turn of the exponential map.
const FAR: f64 = 2.5;

/// `log(reference⁻¹ q)` on the turn nearest `prev`, as
/// [`vbhas_motion::continuous_expmaps`] picks it.
fn nearest_turn(q: DQuat, reference: DQuat, prev: DVec3) -> DVec3 {
    let mut r = (reference.inverse() * q).normalize();
    if r.w < 0.0 {
        r = -r;
    }
    let v = expmap_from_quat(r);
    let axis = v
        .try_normalize()
        .or(prev.try_normalize())
        .unwrap_or(DVec3::X);
    let turns = ((prev - v).dot(axis) / TAU).round();
    v + axis * (turns * TAU)
}

/// Exponential maps of `track` relative to its first rotation: continuous
/// along `anchors`, then frame by frame from each anchor.
fn anchored_expmaps(track: &[DQuat], anchors: &[usize]) -> Vec<DVec3> {
    let reference = track[0];
    let inv = reference.inverse();
    let principal = |q: DQuat| {
        let mut r = (inv * q).normalize();
        if r.w < 0.0 {
            r = -r;
        }
        expmap_from_quat(r)
    };
    // The turn of `q` closest to `p`, as continuous_expmaps picks it.
    let near = |q: DQuat, p: DVec3| nearest_turn(q, reference, p);
    let at: Vec<DQuat> = anchors.iter().map(|&a| track[a]).collect();
    let keys = continuous_expmaps(&at, reference);
    let mut out = vec![DVec3::ZERO; track.len()];
    let mut next = 0;
    let mut prev = principal(track[0]);
    for (k, o) in out.iter_mut().enumerate() {
        if next < anchors.len() && anchors[next] == k {
            prev = keys[next];
            next += 1;
        } else {
            prev = near(track[k], prev);
        }
        *o = prev;
    }
    out
}

/// The right Jacobian of the exponential map at `v`: a small change `dv`
/// of the map turns the rotation by about `J·dv` (in the rotated frame).
/// Far from the identity the map is not isometric (near a turn of 2π a
/// change across the axis barely turns at all), so differences of
/// exponential maps alone misjudge the error of joints that turned far from
/// their frame-0 rotation, such as the root's heading.
fn expmap_jacobian(v: DVec3) -> DMat3 {
    let t2 = v.length_squared();
    let t = t2.sqrt();
    let (a, b) = if t < 1e-6 {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    // J = I − a·[v]× + b·[v]×²
    let k = DMat3::from_cols(
        DVec3::new(0.0, v.z, -v.y),
        DVec3::new(-v.z, 0.0, v.x),
        DVec3::new(v.y, -v.x, 0.0),
    );
    DMat3::IDENTITY - k * a + k * k * b
}

/// Key-frame positions with key `i` tried at frame `p`.
#[derive(Clone, Copy)]
struct Keys<'a> {
    keys: &'a [usize],
    i: usize,
    p: usize,
}

impl Keys<'_> {
    fn at(&self, m: usize) -> usize {
        if m == self.i {
            self.p
        } else {
            self.keys[m]
        }
    }
}

/// The PCHIP slope of dimension `c` at key `m` (exactly as
/// [`crate::reconstruct`] computes it on the key values).
fn slope(f: &PoseCurve, keys: Keys<'_>, m: usize, c: usize) -> f64 {
    let n = keys.keys.len();
    let x = |i: usize| keys.at(i) as f64;
    let y = |i: usize| f.at(keys.at(i), c);
    let h = |i: usize| x(i + 1) - x(i);
    let s = |i: usize| (y(i + 1) - y(i)) / h(i);
    if n == 2 {
        return s(0);
    }
    if m == 0 {
        end_slope(h(0), h(1), s(0), s(1))
    } else if m == n - 1 {
        end_slope(h(n - 2), h(n - 3), s(n - 2), s(n - 3))
    } else {
        interior_slope(h(m - 1), h(m), s(m - 1), s(m))
    }
}

/// The keys whose slopes change when key `i` of `n` moves, as a range.
fn touched(i: usize, n: usize) -> (usize, usize) {
    let lo = if i <= 2 { 0 } else { i - 1 };
    let hi = if i + 3 >= n { n - 1 } else { i + 1 };
    (lo, hi)
}

/// Scratch of one evaluation.
struct Scratch {
    slopes: Vec<f64>,
    diff: Vec<f64>,
    omega: Vec<DVec3>,
    dp: Vec<DVec3>,
}

impl Scratch {
    fn new(f: &PoseCurve) -> Scratch {
        Scratch {
            slopes: Vec::new(),
            diff: vec![0.0; f.dims()],
            omega: vec![DVec3::ZERO; f.nodes.len()],
            dp: vec![DVec3::ZERO; f.nodes.len()],
        }
    }
}

/// Estimated (position, angle) error of the inner frames of interval `a`
/// (keys a, a+1), with the slopes of keys `lo..` from `local` and the
/// others from `stored`.
fn interval_cost(
    f: &PoseCurve,
    keys: Keys<'_>,
    a: usize,
    stored: &[f64],
    lo: usize,
    sc: &mut Scratch,
) -> [f64; 2] {
    let dims = f.dims();
    let (ka, kb) = (keys.at(a), keys.at(a + 1));
    let h = (kb - ka) as f64;
    let Scratch {
        slopes: local,
        diff,
        omega,
        dp,
    } = sc;
    let pick = |m: usize| -> &[f64] {
        if m >= lo && (m - lo + 1) * dims <= local.len() {
            &local[(m - lo) * dims..][..dims]
        } else {
            &stored[m * dims..][..dims]
        }
    };
    let (da, db) = (pick(a), pick(a + 1));
    let (ya, yb) = (
        &f.values[ka * dims..][..dims],
        &f.values[kb * dims..][..dims],
    );
    let mut total = [0.0; 2];
    for k in ka + 1..kb {
        let t = (k - ka) as f64 / h;
        let (t2, t3) = (t * t, t * t * t);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = (t3 - 2.0 * t2 + t) * h;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = (t3 - t2) * h;
        let truth = &f.values[k * dims..][..dims];
        for c in 0..dims {
            diff[c] = h00 * ya[c] + h10 * da[c] + h01 * yb[c] + h11 * db[c] - truth[c];
        }
        let e = f.frame_error(k, diff, omega, dp);
        total[0] += e[0];
        total[1] += e[1];
    }
    total
}

/// Sums pairs.
fn sum2(it: impl Iterator<Item = [f64; 2]>) -> [f64; 2] {
    it.fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]])
}

/// A move of one key: its new frame, the old and new (position, angle)
/// estimates of the intervals it touches, and the new slopes of the keys
/// whose slopes change.
type Move = (usize, [f64; 2], [f64; 2], Vec<f64>);

/// The best frame for key `i` within `radius` (strictly between its
/// neighbours): the one with the least summed estimate over the intervals
/// it touches, among those that keep the reconstruction's turns. Returns
/// `(frame, old cost, new cost, new slopes of keys lo..=hi)` when it beats
/// the current frame.
fn best_move(
    f: &PoseCurve,
    keys: &[usize],
    slopes: &[f64],
    cost: &[[f64; 2]],
    i: usize,
    radius: usize,
    sc: &mut Scratch,
) -> Option<Move> {
    let n = keys.len();
    let dims = f.dims();
    let (lo, hi) = touched(i, n);
    let (ia, ib) = (lo.saturating_sub(1), hi.min(n - 2));
    let current = sum2(cost[ia..=ib].iter().copied());
    let here = keys[i];
    let from = (keys[i - 1] + 1).max(here.saturating_sub(radius));
    let to = (keys[i + 1] - 1).min(here + radius);
    let mut best: Option<(usize, [f64; 2], Vec<f64>)> = None;
    // A move must win by more than rounding (a constant motion has nothing
    // to gain).
    let now = current[0] + current[1];
    let mut best_sum = now - (now * 1e-12).max(MIN_GAIN);
    for p in from..=to {
        if p == here || !f.same_turns(keys[i - 1], p, keys[i + 1]) {
            continue;
        }
        let k = Keys { keys, i, p };
        sc.slopes.clear();
        for m in lo..=hi {
            for c in 0..dims {
                sc.slopes.push(slope(f, k, m, c));
            }
        }
        // Costs are not negative: stop once this frame cannot win.
        let mut c = [0.0; 2];
        for a in ia..=ib {
            let e = interval_cost(f, k, a, slopes, lo, sc);
            c = [c[0] + e[0], c[1] + e[1]];
            if c[0] + c[1] >= best_sum {
                break;
            }
        }
        if c[0] + c[1] < best_sum {
            best_sum = c[0] + c[1];
            best = Some((p, c, sc.slopes.clone()));
        }
    }
    best.map(|(p, c, s)| (p, current, c, s))
}

/// `count` key-frames of `curve`: uniform sampling refined by moving each
/// key-frame to where the estimated reconstruction error of the intervals
/// around it is least (module documentation). At most `passes` sweeps over
/// the key-frames; each move stays within `radius` frames of the key-frame
/// and strictly between its neighbours. Returns the key-frames (sorted,
/// first and last frame included) and the estimated error per frame.
pub fn refine(
    curve: &PoseCurve,
    count: usize,
    passes: usize,
    radius: usize,
) -> (Vec<usize>, Vec<f64>) {
    use rayon::prelude::*;
    let n = curve.frames;
    let mut keys = uniform_keyframes(n, count);
    let dims = curve.dims();
    let kn = keys.len();
    if kn < 3 {
        return (keys, vec![0.0; n]);
    }
    let none = Keys {
        keys: &keys,
        i: usize::MAX,
        p: 0,
    };
    let mut slopes = Vec::with_capacity(kn * dims);
    for m in 0..kn {
        for c in 0..dims {
            slopes.push(slope(curve, none, m, c));
        }
    }
    let mut sc = Scratch::new(curve);
    let mut cost: Vec<[f64; 2]> = (0..kn - 1)
        .map(|a| interval_cost(curve, none, a, &slopes, kn, &mut sc))
        .collect();
    let start = sum2(cost.iter().copied());
    let mut total = start;
    // Keys near the ends move the end slopes: one at a time. The others in
    // five classes by index mod 5: keys of one class touch disjoint
    // intervals and read no slope another changes, so a class is
    // evaluated in parallel and its moves are independent.
    // A key whose neighbours (3 either side) did not move since it was last
    // tried would be tried in vain.
    let mut dirty = vec![true; kn];
    for _ in 0..passes {
        let mut moved = false;
        let mut classes: Vec<Vec<usize>> = vec![Vec::new(); 6];
        let todo: Vec<usize> = (1..kn - 1).filter(|&i| dirty[i]).collect();
        dirty.fill(false);
        for &i in &todo {
            let c = if i <= 3 || i + 4 >= kn { 5 } else { i % 5 };
            classes[c].push(i);
        }
        for (ci, class) in classes.iter().enumerate() {
            let moves: Vec<(usize, Option<Move>)> = if ci == 5 {
                Vec::new()
            } else {
                class
                    .par_iter()
                    .map_init(
                        || Scratch::new(curve),
                        |sc, &i| (i, best_move(curve, &keys, &slopes, &cost, i, radius, sc)),
                    )
                    .collect()
            };
            let sequential = ci == 5;
            let list: Vec<usize> = if sequential {
                class.clone()
            } else {
                Vec::new()
            };
            let mut apply = |i: usize,
                             mv: Move,
                             keys: &mut Vec<usize>,
                             slopes: &mut Vec<f64>,
                             cost: &mut Vec<[f64; 2]>,
                             sc: &mut Scratch|
             -> bool {
                let (p, old, new, local) = mv;
                // The position estimate of the whole motion never rises
                // above uniform sampling's.
                if total[0] - old[0] + new[0] > start[0] {
                    return false;
                }
                let (lo, hi) = touched(i, keys.len());
                keys[i] = p;
                slopes[lo * dims..(hi + 1) * dims].copy_from_slice(&local);
                let k = Keys {
                    keys,
                    i: usize::MAX,
                    p: 0,
                };
                let (ia, ib) = (lo.saturating_sub(1), hi.min(keys.len() - 2));
                for (a, c) in cost.iter_mut().enumerate().take(ib + 1).skip(ia) {
                    *c = interval_cost(curve, k, a, slopes, keys.len(), sc);
                }
                total = [total[0] - old[0] + new[0], total[1] - old[1] + new[1]];
                for d in dirty
                    .iter_mut()
                    .take((i + 4).min(kn))
                    .skip(i.saturating_sub(3))
                {
                    *d = true;
                }
                true
            };
            for (i, mv) in moves {
                if let Some(mv) = mv {
                    moved |= apply(i, mv, &mut keys, &mut slopes, &mut cost, &mut sc);
                }
            }
            for i in list {
                if let Some(mv) = best_move(curve, &keys, &slopes, &cost, i, radius, &mut sc) {
                    moved |= apply(i, mv, &mut keys, &mut slopes, &mut cost, &mut sc);
                }
            }
        }
        if !moved {
            break;
        }
    }
    let mut per_frame = vec![0.0; n];
    let k = Keys {
        keys: &keys,
        i: usize::MAX,
        p: 0,
    };
    for a in 0..kn - 1 {
        for (f, e) in per_frame
            .iter_mut()
            .enumerate()
            .take(keys[a + 1])
            .skip(keys[a] + 1)
        {
            *e = frame_cost(curve, k, a, f, &slopes, &mut sc);
        }
    }
    (keys, per_frame)
}

/// The estimated error of frame `frame` inside interval `a`.
fn frame_cost(
    f: &PoseCurve,
    keys: Keys<'_>,
    a: usize,
    frame: usize,
    slopes: &[f64],
    sc: &mut Scratch,
) -> f64 {
    let dims = f.dims();
    let (ka, kb) = (keys.at(a), keys.at(a + 1));
    for c in 0..dims {
        sc.diff[c] = hermite(
            frame as f64,
            ka as f64,
            kb as f64,
            f.at(ka, c),
            f.at(kb, c),
            slopes[a * dims + c],
            slopes[(a + 1) * dims + c],
        ) - f.at(frame, c);
    }
    let e = f.frame_error(frame, &sc.diff, &mut sc.omega, &mut sc.dp);
    e[0] + e[1]
}
