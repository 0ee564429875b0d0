//! Key-joint depths of a later frame from the distances between them
//! (book §2.1.3.3, eqs. 2-23, 2-24; spec 02 §3.11).

use glam::DVec3;
use nalgebra::{Matrix3, Vector3};

/// The three key joints of a frame found from their rays and distances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyDepths {
    /// Camera-frame positions `[L_Shoulder, R_Shoulder, Chest]`.
    pub points: [DVec3; 3],
    /// Largest `| |P_i − P_j| − d_ij |` left, metres.
    pub residual_m: f64,
    /// Levenberg–Marquardt iterations used.
    pub iterations: usize,
}

/// Pairs `(i, j)` of the three distance equations; `d[k]` belongs to
/// `PAIRS[k]`: shoulders, chest–left, chest–right.
const PAIRS: [(usize, usize); 3] = [(0, 1), (2, 0), (2, 1)];

/// Solves eq. 2-24 `|P_i − P_j| = d_ij` for the depths `Z_i` of
/// `P_i = Z_i·r_i` (eq. 2-23) by Levenberg–Marquardt from `z0` (the previous
/// frame's depths, which selects the P3P root continuous with it). Stops at
/// `max|r| < tol_m` or after `max_iter`; with noisy rays that admit no
/// exact solution it keeps the least-squares one and reports its residual.
pub fn key_depths(
    rays: &[DVec3; 3],
    d: &[f64; 3],
    z0: [f64; 3],
    tol_m: f64,
    max_iter: usize,
) -> KeyDepths {
    let residuals = |z: &[f64; 3]| -> Vector3<f64> {
        Vector3::from_fn(|k, _| {
            let (i, j) = PAIRS[k];
            (rays[i] * z[i] - rays[j] * z[j]).length() - d[k]
        })
    };
    let mut z = z0;
    let mut r = residuals(&z);
    let mut lambda = 1e-3;
    let mut it = 0;
    while it < max_iter && r.amax() >= tol_m {
        it += 1;
        let mut jac = Matrix3::zeros();
        for (k, &(i, j)) in PAIRS.iter().enumerate() {
            let diff = rays[i] * z[i] - rays[j] * z[j];
            let n = diff.length().max(1e-12);
            jac[(k, i)] = diff.dot(rays[i]) / n;
            jac[(k, j)] = -diff.dot(rays[j]) / n;
        }
        let jtj = jac.transpose() * jac;
        let g = jac.transpose() * r;
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj;
            for q in 0..3 {
                a[(q, q)] += lambda * jtj[(q, q)].max(1e-12);
            }
            let Some(h) = a.lu().solve(&(-g)) else {
                lambda *= 10.0;
                continue;
            };
            let trial = [z[0] + h[0], z[1] + h[1], z[2] + h[2]];
            let rt = residuals(&trial);
            if rt.norm_squared() < r.norm_squared() {
                z = trial;
                r = rt;
                lambda = (lambda * 0.1).max(1e-12);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    KeyDepths {
        points: [rays[0] * z[0], rays[1] * z[1], rays[2] * z[2]],
        residual_m: r.amax(),
        iterations: it,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn u_kt_1_rigid_motion_of_the_triangle_is_recovered() {
        // Spec 02 §6.3 U-KT-1: move the triangle rigidly by up to 10 cm and
        // 10°; the depths come back to 1e-6 m from the old ones.
        let tri = [
            DVec3::new(0.175, 0.1, 0.0),
            DVec3::new(-0.175, 0.1, 0.0),
            DVec3::new(0.0, -0.075, 0.02),
        ];
        let d = [
            (tri[0] - tri[1]).length(),
            (tri[2] - tri[0]).length(),
            (tri[2] - tri[1]).length(),
        ];
        let place = |q: DQuat, t: DVec3| tri.map(|p| q * p + t);
        let before = place(DQuat::from_rotation_y(0.3), DVec3::new(0.2, -0.1, 3.5));
        for (k, (axis, deg, shift)) in [
            (DVec3::Y, 10.0, DVec3::new(0.1, 0.0, 0.0)),
            (DVec3::X, -10.0, DVec3::new(0.0, 0.05, -0.08)),
            (
                DVec3::new(1.0, 1.0, 0.3).normalize(),
                7.0,
                DVec3::new(-0.05, 0.05, 0.05),
            ),
        ]
        .into_iter()
        .enumerate()
        {
            let q =
                DQuat::from_axis_angle(axis, f64::to_radians(deg)) * DQuat::from_rotation_y(0.3);
            let after = place(q, DVec3::new(0.2, -0.1, 3.5) + shift);
            let rays = after.map(|p| p / p.z);
            let kd = key_depths(&rays, &d, before.map(|p| p.z), 1e-12, 100);
            for (got, want) in kd.points.iter().zip(&after) {
                assert!((*got - *want).length() < 1e-6, "case {k}: {:?}", kd.points);
            }
        }
    }
}
