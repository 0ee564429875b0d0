//! Brown–Conrady lens distortion on normalised image coordinates (the
//! model of OpenCV and of Zhang 1998 §3.3; book 3.2.1, spec 03-04 §10.2).
//!
//! An ideal (undistorted) normalised point `(x, y) = (X/Z, Y/Z)` maps to
//!
//! ```text
//! r² = x² + y²,  radial = 1 + k1·r² + k2·r⁴ + k3·r⁶
//! x_d = x·radial + 2·p1·x·y + p2·(r² + 2x²)
//! y_d = y·radial + p1·(r² + 2y²) + 2·p2·x·y
//! ```
//!
//! [`Distortion::distort`] is that forward map, with its Jacobians;
//! [`Distortion::undistort`] inverts it by Newton's method with a
//! convergence check.

use crate::{MotionError, Result};
use serde::{Deserialize, Serialize};

/// Brown–Conrady coefficients, in OpenCV's order `(k1, k2, p1, p2, k3)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Distortion {
    /// Radial, r² term.
    pub k1: f64,
    /// Radial, r⁴ term.
    pub k2: f64,
    /// Tangential (decentring), first coefficient.
    pub p1: f64,
    /// Tangential (decentring), second coefficient.
    pub p2: f64,
    /// Radial, r⁶ term.
    pub k3: f64,
}

/// The forward map at one point with its derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distorted {
    /// The distorted normalised point `(x_d, y_d)`.
    pub point: [f64; 2],
    /// `∂(x_d, y_d)/∂(x, y)`, row-major: `[[∂x_d/∂x, ∂x_d/∂y], [∂y_d/∂x, ∂y_d/∂y]]`.
    pub d_point: [[f64; 2]; 2],
    /// `∂(x_d, y_d)/∂(k1, k2, p1, p2, k3)`, one row per output.
    pub d_coeffs: [[f64; 5]; 2],
}

impl Distortion {
    /// No distortion.
    pub const NONE: Distortion = Distortion {
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };

    /// The coefficients as `[k1, k2, p1, p2, k3]`.
    pub fn to_array(self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// Coefficients from `[k1, k2, p1, p2, k3]`.
    pub fn from_array(a: [f64; 5]) -> Distortion {
        Distortion {
            k1: a[0],
            k2: a[1],
            p1: a[2],
            p2: a[3],
            k3: a[4],
        }
    }

    /// True when every coefficient is zero.
    pub fn is_none(&self) -> bool {
        self.to_array().iter().all(|&c| c == 0.0)
    }

    /// Forward map of an ideal normalised point to the distorted one.
    pub fn apply(&self, x: f64, y: f64) -> [f64; 2] {
        self.distort(x, y).point
    }

    /// Forward map with its Jacobians w.r.t. the point and the coefficients.
    pub fn distort(&self, x: f64, y: f64) -> Distorted {
        let Distortion { k1, k2, p1, p2, k3 } = *self;
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let radial = 1.0 + k1 * r2 + k2 * r4 + k3 * r6;
        let d_radial = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4; // ∂radial/∂r²
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let dxd_dx = radial + 2.0 * x * x * d_radial + 2.0 * p1 * y + 6.0 * p2 * x;
        let dxd_dy = 2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y;
        let dyd_dx = 2.0 * x * y * d_radial + 2.0 * p1 * x + 2.0 * p2 * y;
        let dyd_dy = radial + 2.0 * y * y * d_radial + 6.0 * p1 * y + 2.0 * p2 * x;
        Distorted {
            point: [xd, yd],
            d_point: [[dxd_dx, dxd_dy], [dyd_dx, dyd_dy]],
            d_coeffs: [
                [x * r2, x * r4, 2.0 * x * y, r2 + 2.0 * x * x, x * r6],
                [y * r2, y * r4, r2 + 2.0 * y * y, 2.0 * x * y, y * r6],
            ],
        }
    }

    /// True when at radius² `r2` the radial factor is positive and the
    /// distorted radius `r·radial(r²)` still grows with `r`.
    fn radial_is_monotone(&self, r2: f64) -> bool {
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let d_radial = self.k1 + 2.0 * self.k2 * r2 + 3.0 * self.k3 * r2 * r2;
        radial > 0.0 && radial + 2.0 * r2 * d_radial > 0.0
    }

    /// Inverse map: the ideal normalised point whose distortion is
    /// `(xd, yd)`, by Newton's method from `(xd, yd)`.
    ///
    /// # Errors
    /// [`MotionError::Diverged`] when 50 iterations do not bring the
    /// residual below 1e-14 (relative to `1 + |(xd, yd)|`), or the root
    /// found lies beyond the fold of the radial profile (where the
    /// distorted radius stops growing): both happen outside the region
    /// where the model is invertible.
    pub fn undistort(&self, xd: f64, yd: f64) -> Result<[f64; 2]> {
        if !(xd.is_finite() && yd.is_finite()) {
            return Err(MotionError::invalid("cannot undistort a non-finite point"));
        }
        if self.is_none() {
            return Ok([xd, yd]);
        }
        let tol = 1e-14 * (1.0 + xd.hypot(yd));
        let (mut x, mut y) = (xd, yd);
        for _ in 0..50 {
            let d = self.distort(x, y);
            let (ex, ey) = (d.point[0] - xd, d.point[1] - yd);
            let [[a, b], [c, e]] = d.d_point;
            let det = a * e - b * c;
            if ex.hypot(ey) <= tol {
                // A root beyond the fold of the radial profile is no
                // inverse: the lens never images a point there.
                if det > 0.0 && self.radial_is_monotone(x * x + y * y) {
                    return Ok([x, y]);
                }
                break;
            }
            if !det.is_finite() || det.abs() < 1e-12 {
                break;
            }
            x -= (e * ex - b * ey) / det;
            y -= (a * ey - c * ex) / det;
            if !(x.is_finite() && y.is_finite()) {
                break;
            }
        }
        Err(MotionError::Diverged {
            method: "undistortion",
            message: format!(
                "no ideal point distorts to ({xd}, {yd}) within 50 Newton steps; \
                 the point lies outside the region where the lens model is invertible"
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LENS: Distortion = Distortion {
        k1: -0.23,
        k2: 0.19,
        p1: 1e-3,
        p2: -2e-3,
        k3: 0.05,
    };

    #[test]
    fn undistort_inverts_distort() {
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.4, 0.35), (0.1, 0.5)] {
            let [xd, yd] = LENS.apply(x, y);
            let [xu, yu] = LENS.undistort(xd, yd).unwrap();
            assert!((xu - x).abs() < 1e-12 && (yu - y).abs() < 1e-12);
        }
    }

    #[test]
    fn undistort_reports_failure_outside_the_model() {
        // Barrel distortion folds back: nothing distorts to a point this far out.
        let lens = Distortion {
            k1: -0.5,
            ..Distortion::NONE
        };
        assert!(matches!(
            lens.undistort(5.0, 5.0),
            Err(MotionError::Diverged { .. })
        ));
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let (x, y) = (0.31, -0.22);
        let d = LENS.distort(x, y);
        let h = 1e-7;
        for (i, (dx, dy)) in [(h, 0.0), (0.0, h)].into_iter().enumerate() {
            let p = LENS.apply(x + dx, y + dy);
            let m = LENS.apply(x - dx, y - dy);
            for r in 0..2 {
                let fd = (p[r] - m[r]) / (2.0 * h);
                assert!((fd - d.d_point[r][i]).abs() < 1e-7, "point {r} {i}");
            }
        }
        for i in 0..5 {
            let mut a = LENS.to_array();
            a[i] += h;
            let p = Distortion::from_array(a).apply(x, y);
            a[i] -= 2.0 * h;
            let m = Distortion::from_array(a).apply(x, y);
            for r in 0..2 {
                let fd = (p[r] - m[r]) / (2.0 * h);
                assert!((fd - d.d_coeffs[r][i]).abs() < 1e-7, "coeff {r} {i}");
            }
        }
    }
}
