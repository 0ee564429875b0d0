//! The pinhole camera with Brown–Conrady distortion (book 2.1.3.1, 3.2.1;
//! Zhang 1998 §2; spec 03-04 §6, §10.2): intrinsics `K`, pose world→camera,
//! projection of world points with analytic Jacobians, and rotation
//! vectors.
//!
//! A world point `X` goes to the camera frame as `X_c = R·X + t`, to the
//! ideal normalised image as `(x, y) = (X_c/Z_c, Y_c/Z_c)`, through the lens
//! ([`Distortion`]) to `(x_d, y_d)`, and to pixels by
//! `u = fx·x_d + skew·y_d + cx`, `v = fy·y_d + cy`.

mod distortion;
mod document;
mod rig;

pub use distortion::{Distorted, Distortion};
pub use document::{CameraDocument, ViewReport, CAMERA_KIND, CAMERA_VERSION};
pub use rig::{NamedCamera, RigDocument, RIG_KIND, RIG_VERSION};

use crate::{MotionError, Result};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Pinhole intrinsics in pixels: `K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along u, px (Zhang's α).
    pub fx: f64,
    /// Focal length along v, px (Zhang's β).
    pub fy: f64,
    /// Principal point u, px (Zhang's u0).
    pub cx: f64,
    /// Principal point v, px (Zhang's v0).
    pub cy: f64,
    /// Skew, px (Zhang's γ; 0 for rectangular pixels).
    pub skew: f64,
}

impl Intrinsics {
    /// The matrix `K`.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0,
        )
    }

    /// Intrinsics from an upper-triangular `K` with `K[2][2] = 1`.
    ///
    /// # Errors
    /// [`MotionError::Invalid`] when `K` is not of that form, a focal length is
    /// not positive, or an entry is not finite.
    pub fn from_k(k: &Matrix3<f64>) -> Result<Intrinsics> {
        if k.iter().any(|v| !v.is_finite()) {
            return Err(MotionError::invalid(
                "camera matrix K has a non-finite entry",
            ));
        }
        if k[(1, 0)] != 0.0 || k[(2, 0)] != 0.0 || k[(2, 1)] != 0.0 || k[(2, 2)] != 1.0 {
            return Err(MotionError::invalid(
                "camera matrix K must be [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]",
            ));
        }
        if k[(0, 0)] <= 0.0 || k[(1, 1)] <= 0.0 {
            return Err(MotionError::invalid(format!(
                "camera matrix K: focal lengths must be positive, found fx {} fy {}",
                k[(0, 0)],
                k[(1, 1)]
            )));
        }
        Ok(Intrinsics {
            fx: k[(0, 0)],
            fy: k[(1, 1)],
            cx: k[(0, 2)],
            cy: k[(1, 2)],
            skew: k[(0, 1)],
        })
    }

    /// Pixel of a distorted normalised point.
    pub fn to_pixel(&self, xd: f64, yd: f64) -> [f64; 2] {
        [
            self.fx * xd + self.skew * yd + self.cx,
            self.fy * yd + self.cy,
        ]
    }

    /// Distorted normalised point of a pixel (`K⁻¹`).
    pub fn to_normalised(&self, u: f64, v: f64) -> [f64; 2] {
        let yd = (v - self.cy) / self.fy;
        [(u - self.cx - self.skew * yd) / self.fx, yd]
    }
}

/// Rotation world→camera as a rotation vector (axis × angle, radians) and
/// translation `t`: `X_c = R(rvec)·X + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation vector (Rodrigues).
    pub rvec: Vector3<f64>,
    /// Translation, in the unit of the world points.
    pub t: Vector3<f64>,
}

impl Pose {
    /// The identity pose.
    pub fn identity() -> Pose {
        Pose {
            rvec: Vector3::zeros(),
            t: Vector3::zeros(),
        }
    }

    /// The rotation matrix `R`.
    pub fn rotation(&self) -> Matrix3<f64> {
        rotation_from_vector(&self.rvec)
    }

    /// A pose from a rotation matrix (made exactly orthonormal first) and `t`.
    pub fn from_rotation(r: &Matrix3<f64>, t: Vector3<f64>) -> Pose {
        Pose {
            rvec: vector_from_rotation(&nearest_rotation(r)),
            t,
        }
    }

    /// `R·X + t`.
    pub fn transform(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation() * x + self.t
    }
}

/// The focal length, pixels, of an image `width_px` wide seen over a
/// horizontal field of view of `hfov_deg`: `(W/2) / tan(hfov/2)`.
pub fn focal_for_hfov(hfov_deg: f64, width_px: f64) -> f64 {
    0.5 * width_px / (0.5 * hfov_deg).to_radians().tan()
}

/// `R = exp([r]×)` (Rodrigues' formula).
pub fn rotation_from_vector(r: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = r.norm_squared();
    let k = skew_matrix(r);
    let (a, b) = if theta2 < 1e-16 {
        (1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0)
    } else {
        let theta = theta2.sqrt();
        (theta.sin() / theta, (1.0 - theta.cos()) / theta2)
    };
    Matrix3::identity() + k * a + k * k * b
}

/// The rotation vector of a rotation matrix (angle in `[0, π]`), from the
/// matrix's quaternion in closed form (nalgebra's `from_rotation_matrix`).
/// nalgebra's `from_matrix` iterates from the identity and can stay there
/// for a half turn, whose matrix is symmetric: every level camera with y
/// down is one (180° about a horizontal axis), and some came out as the
/// identity: a camera upside down.
pub fn vector_from_rotation(r: &Matrix3<f64>) -> Vector3<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)).scaled_axis()
}

/// The rotation nearest to `m` in the Frobenius norm (`U·Vᵀ` of its SVD,
/// with the sign fixed so that the determinant is +1).
pub fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Matrix3::identity();
    };
    let mut d = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    u * d * v_t
}

/// `[v]×`, the matrix with `[v]×·w = v × w`.
pub fn skew_matrix(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `∂(R(r)·x)/∂r` (Gallego & Yezzi 2015, eq. 9): `−R·[x]×·(r·rᵀ + (Rᵀ − I)·[r]×)/|r|²`,
/// and `−R·[x]×·(I − [r]×/2)` near `r = 0`.
pub fn d_rotate_d_vector(r: &Vector3<f64>, rot: &Matrix3<f64>, x: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = r.norm_squared();
    let rx = skew_matrix(r);
    let right = if theta2 < 1e-16 {
        Matrix3::identity() - rx * 0.5
    } else {
        (r * r.transpose() + (rot.transpose() - Matrix3::identity()) * rx) / theta2
    };
    -(rot * skew_matrix(x)) * right
}

/// A pinhole camera with lens distortion and a pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// `K`.
    pub intrinsics: Intrinsics,
    /// Lens distortion.
    pub distortion: Distortion,
    /// World→camera pose.
    pub pose: Pose,
}

/// A projected point with its derivatives, one row per pixel coordinate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// The pixel `(u, v)`.
    pub pixel: [f64; 2],
    /// `∂(u, v)/∂(fx, fy, cx, cy, skew)`.
    pub d_intrinsics: [[f64; 5]; 2],
    /// `∂(u, v)/∂(k1, k2, p1, p2, k3)`.
    pub d_distortion: [[f64; 5]; 2],
    /// `∂(u, v)/∂rvec`.
    pub d_rvec: [[f64; 3]; 2],
    /// `∂(u, v)/∂t`.
    pub d_t: [[f64; 3]; 2],
}

impl Camera {
    /// The pixel of world point `x`, or `None` when it is not in front of
    /// the camera.
    pub fn project(&self, x: &Vector3<f64>) -> Option<[f64; 2]> {
        let xc = self.pose.transform(x);
        if xc.z <= 0.0 {
            return None;
        }
        let [xd, yd] = self.distortion.apply(xc.x / xc.z, xc.y / xc.z);
        Some(self.intrinsics.to_pixel(xd, yd))
    }

    /// The pixel of world point `x` with its Jacobians w.r.t. intrinsics,
    /// distortion and pose; `None` behind the camera.
    pub fn project_with_jacobians(&self, x: &Vector3<f64>) -> Option<Projection> {
        let rot = self.pose.rotation();
        self.project_with_rotation(&rot, x)
    }

    /// [`Camera::project_with_jacobians`] with `R` already computed (the
    /// hot loop of calibration projects many points per pose).
    pub fn project_with_rotation(
        &self,
        rot: &Matrix3<f64>,
        x: &Vector3<f64>,
    ) -> Option<Projection> {
        let xc = rot * x + self.pose.t;
        if xc.z <= 0.0 {
            return None;
        }
        let iz = 1.0 / xc.z;
        let (xn, yn) = (xc.x * iz, xc.y * iz);
        let d = self.distortion.distort(xn, yn);
        let [xd, yd] = d.point;
        let k = &self.intrinsics;
        let pixel = k.to_pixel(xd, yd);
        // ∂(u, v)/∂(x_d, y_d)
        let a = [[k.fx, k.skew], [0.0, k.fy]];
        // ∂(x, y)/∂X_c
        let n = [[iz, 0.0, -xn * iz], [0.0, iz, -yn * iz]];
        // ∂(u, v)/∂(x, y) = a · d_point, and likewise for the coefficients.
        let uv_xy: [[f64; 2]; 2] =
            [0, 1].map(|r| [0, 1].map(|c| a[r][0] * d.d_point[0][c] + a[r][1] * d.d_point[1][c]));
        let d_distortion: [[f64; 5]; 2] = [0, 1].map(|r| {
            [0, 1, 2, 3, 4].map(|c| a[r][0] * d.d_coeffs[0][c] + a[r][1] * d.d_coeffs[1][c])
        });
        // ∂(u, v)/∂X_c = uv_xy · n; that is ∂/∂t.
        let d_t: [[f64; 3]; 2] =
            [0, 1].map(|r| [0, 1, 2].map(|c| uv_xy[r][0] * n[0][c] + uv_xy[r][1] * n[1][c]));
        let dr = d_rotate_d_vector(&self.pose.rvec, rot, x);
        let d_rvec: [[f64; 3]; 2] =
            [0, 1].map(|r| [0, 1, 2].map(|c| (0..3).map(|i| d_t[r][i] * dr[(i, c)]).sum()));
        Some(Projection {
            pixel,
            d_intrinsics: [[xd, 0.0, 1.0, 0.0, yd], [0.0, yd, 0.0, 1.0, 0.0]],
            d_distortion,
            d_rvec,
            d_t,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        Camera {
            intrinsics: Intrinsics {
                fx: 830.0,
                fy: 845.0,
                cx: 310.0,
                cy: 200.0,
                skew: 0.7,
            },
            distortion: Distortion {
                k1: -0.22,
                k2: 0.18,
                p1: 2e-3,
                p2: -1e-3,
                k3: 0.02,
            },
            pose: Pose {
                rvec: Vector3::new(0.2, -0.35, 0.1),
                t: Vector3::new(-3.0, 2.0, 14.0),
            },
        }
    }

    #[test]
    fn rotation_vector_round_trips() {
        for r in [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.3, -0.2, 0.1),
            Vector3::new(2.0, 1.0, -0.5),
            Vector3::new(1e-10, 0.0, 0.0),
        ] {
            let m = rotation_from_vector(&r);
            assert!((m.transpose() * m - Matrix3::identity()).norm() < 1e-14);
            assert!((vector_from_rotation(&m) - r).norm() < 1e-12, "{r}");
        }
    }

    /// Every level camera with y down (x right, z its heading) is a half
    /// turn about a horizontal axis, a symmetric matrix: its pose keeps it
    /// (an iterative fit from the identity once returned the identity).
    #[test]
    fn level_cameras_keep_their_rotation() {
        let up = Vector3::y();
        for step in 0..72 {
            let heading = (step as f64 * 5.0 + 0.5).to_radians();
            let z = Vector3::new(heading.sin(), 0.0, heading.cos());
            let x = z.cross(&up).normalize();
            let y = z.cross(&x);
            let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
            let pose = Pose::from_rotation(&r, Vector3::zeros());
            assert!(
                (pose.rotation() - r).norm() < 1e-9,
                "heading {step}: {r} became {}",
                pose.rotation()
            );
        }
    }

    /// Every analytic derivative of the projection against central
    /// differences.
    #[test]
    fn projection_jacobians_match_finite_differences() {
        let cam = camera();
        let x = Vector3::new(1.3, -0.7, 0.4);
        let p = cam.project_with_jacobians(&x).unwrap();
        assert_eq!(p.pixel, cam.project(&x).unwrap());
        let h = 1e-6;
        let fd = |f: &dyn Fn(&mut Camera, f64)| -> [f64; 2] {
            let (mut a, mut b) = (cam, cam);
            f(&mut a, h);
            f(&mut b, -h);
            let (pa, pb) = (a.project(&x).unwrap(), b.project(&x).unwrap());
            [(pa[0] - pb[0]) / (2.0 * h), (pa[1] - pb[1]) / (2.0 * h)]
        };
        let check = |name: &str, analytic: [f64; 2], numeric: [f64; 2]| {
            for r in 0..2 {
                let scale = 1.0 + analytic[r].abs();
                assert!(
                    (analytic[r] - numeric[r]).abs() < 1e-5 * scale,
                    "{name}[{r}]: analytic {} numeric {}",
                    analytic[r],
                    numeric[r]
                );
            }
        };
        type Nudge<'a> = &'a dyn Fn(&mut Camera, f64);
        let intr: [Nudge; 5] = [
            &|c, h| c.intrinsics.fx += h,
            &|c, h| c.intrinsics.fy += h,
            &|c, h| c.intrinsics.cx += h,
            &|c, h| c.intrinsics.cy += h,
            &|c, h| c.intrinsics.skew += h,
        ];
        for (i, f) in intr.iter().enumerate() {
            check(
                "intrinsics",
                [p.d_intrinsics[0][i], p.d_intrinsics[1][i]],
                fd(f),
            );
        }
        for i in 0..5 {
            let f = move |c: &mut Camera, h: f64| {
                let mut a = c.distortion.to_array();
                a[i] += h;
                c.distortion = Distortion::from_array(a);
            };
            check(
                "distortion",
                [p.d_distortion[0][i], p.d_distortion[1][i]],
                fd(&f),
            );
        }
        for i in 0..3 {
            check(
                "rvec",
                [p.d_rvec[0][i], p.d_rvec[1][i]],
                fd(&move |c: &mut Camera, h: f64| c.pose.rvec[i] += h),
            );
            check(
                "t",
                [p.d_t[0][i], p.d_t[1][i]],
                fd(&move |c: &mut Camera, h: f64| c.pose.t[i] += h),
            );
        }
        // Near the identity rotation too.
        let mut c0 = cam;
        c0.pose.rvec = Vector3::zeros();
        let p0 = c0.project_with_jacobians(&x).unwrap();
        for i in 0..3 {
            let (mut a, mut b) = (c0, c0);
            a.pose.rvec[i] += h;
            b.pose.rvec[i] -= h;
            let (pa, pb) = (a.project(&x).unwrap(), b.project(&x).unwrap());
            check(
                "rvec at 0",
                [p0.d_rvec[0][i], p0.d_rvec[1][i]],
                [(pa[0] - pb[0]) / (2.0 * h), (pa[1] - pb[1]) / (2.0 * h)],
            );
        }
    }

    #[test]
    fn k_round_trips_and_refuses_bad_matrices() {
        let k = camera().intrinsics;
        assert_eq!(Intrinsics::from_k(&k.k()).unwrap(), k);
        let [xd, yd] = k.to_normalised(400.0, 123.0);
        let [u, v] = k.to_pixel(xd, yd);
        assert!((u - 400.0).abs() < 1e-12 && (v - 123.0).abs() < 1e-12);
        let mut bad = k.k();
        bad[(1, 0)] = 1.0;
        assert!(Intrinsics::from_k(&bad).is_err());
        let mut neg = k.k();
        neg[(0, 0)] = -1.0;
        assert!(Intrinsics::from_k(&neg).is_err());
    }
}
