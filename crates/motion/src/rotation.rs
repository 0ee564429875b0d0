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
        let r0 = nalgebra::Vector4::from(residual(&angles));
        // Numerical Jacobian: a handful of channels at most.
        let h = 1e-7;
        let mut jac = nalgebra::DMatrix::<f64>::zeros(4, n);
        for i in 0..n {
            let mut a = angles.clone();
            a[i] += h;
            let col = (nalgebra::Vector4::from(residual(&a)) - r0) / h;
            jac.set_column(i, &col);
        }
        let jt = jac.transpose();
        let normal = &jt * &jac + nalgebra::DMatrix::<f64>::identity(n, n) * 1e-12;
        let rhs = -(&jt * r0);
        let Some(step) = normal.lu().solve(&rhs) else {
            break;
        };
        for (a, s) in angles.iter_mut().zip(step.iter()) {
            *a += s;
        }
        if step.amax() < 1e-12 {
            break;
        }
    }
    angles
}

/// The exponential map (rotation vector, axis × angle in radians) of `q`,
/// without choosing a hemisphere: `q` and `−q` give vectors of angle θ and
/// 2π − θ about opposite axes, so a caller that keeps the quaternion sign
/// continuous gets a continuous vector.
pub fn expmap_from_quat(q: DQuat) -> DVec3 {
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 && q.w > 0.0 {
        // First-order: θ ≈ 2s/w, axis v/s.
        return v * (2.0 / q.w);
    }
    if s == 0.0 {
        // −1: a full turn about an axis nobody can tell.
        return DVec3::ZERO;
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
/// (`log(reference⁻¹ · q_t)`), made continuous over time: each vector is
/// the one, among those adding whole turns about its axis, closest to the
/// previous vector, so there are no jumps where the angle passes π or 2π.
pub fn continuous_expmaps(track: &[DQuat], reference: DQuat) -> Vec<DVec3> {
    use std::f64::consts::TAU;
    let inv = reference.inverse();
    let mut prev: Option<DVec3> = None;
    track
        .iter()
        .map(|q| {
            let mut r = (inv * *q).normalize();
            if r.w < 0.0 {
                r = -r;
            }
            let v = expmap_from_quat(r);
            let out = match prev {
                None => v,
                Some(p) => {
                    // At a full turn the axis is lost; borrow the previous one.
                    let axis = v.try_normalize().or(p.try_normalize()).unwrap_or(DVec3::X);
                    let turns = ((p - v).dot(axis) / TAU).round();
                    v + axis * (turns * TAU)
                }
            };
            prev = Some(out);
            out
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use Axis::*;

    const ORDERS: [[Axis; 3]; 6] = [
        [X, Y, Z],
        [X, Z, Y],
        [Y, X, Z],
        [Y, Z, X],
        [Z, X, Y],
        [Z, Y, X],
    ];

    fn same_rotation(a: DQuat, b: DQuat) -> bool {
        a.dot(b).abs() > 1.0 - 1e-12
    }

    #[test]
    fn composition_is_first_channel_outermost() {
        // BVH `Zrotation Xrotation Yrotation` is Rz · Rx · Ry: the Y rotation
        // acts first on a vector.
        let q = quat_from_euler(&[Z, X, Y], &[0.3, -0.2, 1.1]);
        let m = glam::DMat3::from_rotation_z(0.3)
            * glam::DMat3::from_rotation_x(-0.2)
            * glam::DMat3::from_rotation_y(1.1);
        let v = DVec3::new(0.3, -1.0, 2.0);
        assert!((q * v - m * v).length() < 1e-12);
    }

    proptest! {
        #[test]
        fn every_order_decomposes_back(a in -3.1f64..3.1, b in -1.5f64..1.5, c in -3.1f64..3.1, o in 0usize..6) {
            let axes = ORDERS[o];
            let q = quat_from_euler(&axes, &[a, b, c]);
            let e = euler_from_quat(&axes, q, None);
            prop_assert!(same_rotation(quat_from_euler(&axes, &e), q));
            prop_assert!((e[0] - a).abs() < 1e-9 && (e[1] - b).abs() < 1e-9 && (e[2] - c).abs() < 1e-9);
        }

        #[test]
        fn near_picks_the_continuous_branch(a in -3.0f64..3.0, b in -1.4f64..1.4, c in -3.0f64..3.0, o in 0usize..6, turns in -2i32..3) {
            // A track that has wound past ±180° keeps winding.
            let axes = ORDERS[o];
            let shift = f64::from(turns) * std::f64::consts::TAU;
            let near = [a + shift, b, c - shift];
            let q = quat_from_euler(&axes, &[a + 0.01, b, c]);
            let e = euler_from_quat(&axes, q, Some(&near));
            prop_assert!(same_rotation(quat_from_euler(&axes, &e), q));
            prop_assert!((e[0] - near[0] - 0.01).abs() < 1e-6 && (e[2] - near[2]).abs() < 1e-6);
        }

        #[test]
        fn expmap_inverts(x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0) {
            let v = DVec3::new(x, y, z);
            prop_assume!(v.length() < 3.1);
            prop_assert!((expmap_from_quat(quat_from_expmap(v)) - v).length() < 1e-9);
        }
    }

    #[test]
    fn fewer_axes_fit_what_they_can_express() {
        let q = quat_from_euler(&[X], &[0.7]);
        assert!((euler_from_quat(&[X], q, None)[0] - 0.7).abs() < 1e-12);
        let q = quat_from_euler(&[Z, X], &[-0.4, 0.9]);
        let e = euler_from_quat(&[Z, X], q, None);
        assert!(
            (e[0] + 0.4).abs() < 1e-7 && (e[1] - 0.9).abs() < 1e-7,
            "{e:?}"
        );
    }

    #[test]
    fn expmaps_stay_continuous_through_half_turns() {
        // A steady spin about y from 0 to 3π: the plain log map jumps at π,
        // the continuous one keeps growing.
        let track: Vec<DQuat> = (0..=300)
            .map(|k| DQuat::from_rotation_y(k as f64 * 0.01 * std::f64::consts::PI))
            .collect();
        let v = continuous_expmaps(&track, DQuat::IDENTITY);
        for w in v.windows(2) {
            assert!((w[1] - w[0]).length() < 0.05, "{:?} → {:?}", w[0], w[1]);
        }
        assert!(v
            .iter()
            .zip(&track)
            .all(|(e, q)| same_rotation(quat_from_expmap(*e), *q)));
        let mut t = track.clone();
        make_continuous(&mut t);
        assert!(t.windows(2).all(|w| w[0].dot(w[1]) > 0.0));
    }
}
