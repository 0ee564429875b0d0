//! Rotations: Euler channels at file boundaries, quaternions inside, and
//! exponential maps made continuous over time for signal processing (DESIGN §2).

use glam::{DQuat, DVec3};

/// A coordinate axis, as named by a BVH `Xrotation` or an ASF `rx`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// The x axis.
    X,
    /// The y axis.
    Y,
    /// The z axis.
    Z,
}

impl Axis {
    /// The unit vector along this axis.
    pub fn unit(self) -> DVec3 {
        match self {
            Axis::X => DVec3::X,
            Axis::Y => DVec3::Y,
            Axis::Z => DVec3::Z,
        }
    }

    /// 0, 1 or 2.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The rotation of a sequence of Euler angles (radians) about `axes`,
/// composed as BVH and ASF compose them: the first channel is the outermost
/// factor, `R = R(axes[0]) · R(axes[1]) · …`, applied to column vectors.
pub fn quat_from_euler(axes: &[Axis], angles: &[f64]) -> DQuat {
    axes.iter()
        .zip(angles)
        .fold(DQuat::IDENTITY, |q, (axis, &a)| {
            q * DQuat::from_axis_angle(axis.unit(), a)
        })
}

/// Euler angles (radians) about `axes` that give `q`, for 1 to 3 axes.
///
/// Three distinct axes decompose exactly (up to the usual gimbal freedom);
/// with two or one axis, or a repeated axis, the result is the closest
/// rotation that the axes can express (found by a few Gauss–Newton steps
/// from the swing–twist projection). `near`, if given, picks among the
/// equivalent solutions the one closest to it, so consecutive frames do not
/// jump by 360° or flip to the mirrored solution.
pub fn euler_from_quat(axes: &[Axis], q: DQuat, near: Option<&[f64]>) -> Vec<f64> {
    let q = q.normalize();
    let mut out = match axes {
        [] => Vec::new(),
        [a] => vec![twist_angle(q, a.unit())],
        [a, b, c] if a != b && b != c && a != c => {
            let (x, y, z) = q.to_euler(euler_rot(*a, *b, *c));
            let main = [x, y, z];
            let Some(near) = near.filter(|n| n.len() == 3) else {
                return main.to_vec();
            };
            // A distinct-axis decomposition has a second solution
            // (α + π, π − β, γ + π), since R_a(π)·R_b(θ) = R_b(−θ)·R_a(π) and
            // R_a(π)·R_c(π) = R_b(±π). Take whichever, wrapped by 2π, lies nearer.
            use std::f64::consts::PI;
            let alt = [x + PI, PI - y, z + PI];
            let wrapped = |s: [f64; 3]| -> ([f64; 3], f64) {
                let w = [0, 1, 2].map(|i| wrap_near(s[i], near[i]));
                let d = (0..3).map(|i| (w[i] - near[i]).powi(2)).sum();
                (w, d)
            };
            let (m, dm) = wrapped(main);
            let (a, da) = wrapped(alt);
            return if da < dm { a.to_vec() } else { m.to_vec() };
        }
        _ => closest_euler(axes, q),
    };
    if let Some(near) = near {
        for (x, n) in out.iter_mut().zip(near) {
            *x = wrap_near(*x, *n);
        }
    }
    out
}

/// glam's intrinsic order for BVH's `R(a)·R(b)·R(c)`.
fn euler_rot(a: Axis, b: Axis, c: Axis) -> glam::EulerRot {
    use glam::EulerRot::*;
    use Axis::*;
    match (a, b, c) {
        (X, Y, Z) => XYZ,
        (X, Z, Y) => XZY,
        (Y, X, Z) => YXZ,
        (Y, Z, X) => YZX,
        (Z, X, Y) => ZXY,
        (Z, Y, X) => ZYX,
        _ => unreachable!("only called with three distinct axes"),
    }
}

/// `x + 2πk` closest to `near`.
fn wrap_near(x: f64, near: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    x - ((x - near) / tau).round() * tau
}

/// The angle of `q`'s twist about `axis` (swing–twist decomposition).
fn twist_angle(q: DQuat, axis: DVec3) -> f64 {
    let v = DVec3::new(q.x, q.y, q.z);
    let p = axis * v.dot(axis);
    2.0 * p.dot(axis).atan2(q.w)
}

/// Least-squares Euler angles for axis sequences that cannot express every
/// rotation: minimise the quaternion distance by Gauss–Newton.
fn closest_euler(axes: &[Axis], q: DQuat) -> Vec<f64> {
    let mut angles: Vec<f64> = axes.iter().map(|a| twist_angle(q, a.unit())).collect();
    let residual = |angles: &[f64]| -> [f64; 4] {
        let mut r = quat_from_euler(axes, angles);
        if r.dot(q) < 0.0 {
            r = -r;
        }
        let d = r - q;
        [d.x, d.y, d.z, d.w]
    };
    let n = axes.len();
    for _ in 0..20 {
        let r0 = residual(&angles);
        // Numerical Jacobian (n ≤ a handful of channels).
        let h = 1e-7;
        let mut jac = vec![[0.0; 4]; n];
        for (i, col) in jac.iter_mut().enumerate() {
            let mut a = angles.clone();
            a[i] += h;
            let r1 = residual(&a);
            for k in 0..4 {
                col[k] = (r1[k] - r0[k]) / h;
            }
        }
        // Normal equations, solved by Gaussian elimination on an n×n system.
        let mut m = vec![vec![0.0; n + 1]; n];
        for i in 0..n {
            for j in 0..n {
                m[i][j] = (0..4).map(|k| jac[i][k] * jac[j][k]).sum::<f64>();
            }
            m[i][i] += 1e-12;
            m[i][n] = -(0..4).map(|k| jac[i][k] * r0[k]).sum::<f64>();
        }
        let Some(step) = solve_small(m) else { break };
        for (a, s) in angles.iter_mut().zip(&step) {
            *a += s;
        }
        if step.iter().map(|s| s.abs()).fold(0.0, f64::max) < 1e-12 {
            break;
        }
    }
    angles
}

fn solve_small(mut m: Vec<Vec<f64>>) -> Option<Vec<f64>> {
    let n = m.len();
    for c in 0..n {
        let p = (c..n).max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))?;
        if m[p][c].abs() < 1e-300 {
            return None;
        }
        m.swap(c, p);
        let pivot = m[c].clone();
        for (r, row) in m.iter_mut().enumerate() {
            if r != c {
                let f = row[c] / pivot[c];
                for (x, p) in row[c..].iter_mut().zip(&pivot[c..]) {
                    *x -= f * p;
                }
            }
        }
    }
    Some((0..n).map(|i| m[i][n] / m[i][i]).collect())
}

/// The exponential map (rotation vector, axis × angle in radians) of `q`,
/// without choosing a hemisphere: `q` and `−q` give vectors of angle θ and
/// 2π − θ about opposite axes, so a caller that keeps the quaternion sign
/// continuous gets a continuous vector.
pub fn expmap_from_quat(q: DQuat) -> DVec3 {
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        // First-order: θ ≈ 2s/w, axis v/s.
        return v * (2.0 / q.w);
    }
    v * (2.0 * s.atan2(q.w) / s)
}

/// The rotation of an exponential map (rotation vector).
pub fn quat_from_expmap(v: DVec3) -> DQuat {
    let angle = v.length();
    if angle < 1e-12 {
        return DQuat::from_xyzw(v.x * 0.5, v.y * 0.5, v.z * 0.5, 1.0).normalize();
    }
    DQuat::from_axis_angle(v / angle, angle)
}

/// Exponential maps of a rotation track relative to `reference`
/// (`log(reference⁻¹ · q_t)`), made continuous over time: each quaternion's
/// sign is chosen to be closest to the previous one, so the vectors have no
/// jumps where the angle passes π.
pub fn continuous_expmaps(track: &[DQuat], reference: DQuat) -> Vec<DVec3> {
    let inv = reference.inverse();
    let mut prev: Option<DQuat> = None;
    track
        .iter()
        .map(|q| {
            let mut r = (inv * *q).normalize();
            match prev {
                Some(p) if p.dot(r) < 0.0 => r = -r,
                None if r.w < 0.0 => r = -r,
                _ => {}
            }
            prev = Some(r);
            expmap_from_quat(r)
        })
        .collect()
}

/// Makes a quaternion track's signs continuous in place (no `q`/`−q` flips).
pub fn make_continuous(track: &mut [DQuat]) {
    for i in 1..track.len() {
        if track[i - 1].dot(track[i]) < 0.0 {
            track[i] = -track[i];
        }
    }
}
