//! Tsai's camera model with one radial term κ1 (Tsai 1987; book 4.3.2,
//! eqs. 4-30…4-32; spec 03-04 §6.2 with its corrections, §10.2), and its
//! conversion to and from the Brown–Conrady [`Camera`].
//!
//! Tsai works on the sensor in millimetres: a camera point projects to
//! undistorted sensor coordinates `(X_u, Y_u) = f·(X_c, Y_c)/Z_c`; the lens
//! maps *observed* (distorted) sensor coordinates back to ideal ones,
//! `X_u = X_d·(1 + κ1·R_d²)`, `R_d² = X_d² + Y_d²`; pixels are
//! `u = s_x·X_d/d′_x + C_x`, `v = Y_d/d_y + C_y` with `d′_x = d_x·N_cx/N_fx`.
//!
//! Brown–Conrady runs the other way (ideal → distorted, on normalised
//! coordinates), so a one-term Tsai lens is not a one-term Brown–Conrady
//! lens: [`TsaiCamera::to_brown_conrady`] fits `k1, k2, k3` over the
//! image by least squares (to first order `k1 ≈ −κ1·f²`) and reports the
//! largest pixel disagreement; [`TsaiCamera::from_brown_conrady`] fits κ1.

use crate::{CalibError, Camera, Distortion, Intrinsics, Pose, Result};
use nalgebra::{Matrix3, Vector3};

/// Tsai's sensor constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TsaiSensor {
    /// Centre-to-centre distance of sensor cells along x, mm.
    pub dx: f64,
    /// Centre-to-centre distance of sensor cells along y, mm.
    pub dy: f64,
    /// Sensor cells along x.
    pub ncx: f64,
    /// Pixels along x in the frame grabber's image.
    pub nfx: f64,
}

impl TsaiSensor {
    /// The Photometrics Star-I of Willson's sample data: 576×576 cells of
    /// 0.023 mm, one pixel per cell.
    pub const STAR_I: TsaiSensor = TsaiSensor {
        dx: 0.023,
        dy: 0.023,
        ncx: 576.0,
        nfx: 576.0,
    };

    /// `d′_x = d_x·N_cx/N_fx`, the effective pixel pitch along x, mm.
    pub fn dpx(&self) -> f64 {
        self.dx * self.ncx / self.nfx
    }
}

/// A camera in Tsai's parametrisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TsaiCamera {
    /// Sensor constants.
    pub sensor: TsaiSensor,
    /// Effective focal length, mm.
    pub f: f64,
    /// Radial distortion, mm⁻² (undistorts observed sensor coordinates).
    pub kappa1: f64,
    /// Horizontal scale factor (1 for an exact pixel clock).
    pub sx: f64,
    /// Principal point u, px.
    pub cx: f64,
    /// Principal point v, px.
    pub cy: f64,
    /// World→camera pose, `X_c = R·X_w + T`.
    pub pose: Pose,
}

impl TsaiCamera {
    /// Observed pixel → ideal (undistorted) pixel, eqs. (4-31), (4-32).
    pub fn undistort_pixel(&self, u: f64, v: f64) -> [f64; 2] {
        let dpx = self.sensor.dpx();
        let x = dpx * (u - self.cx) / self.sx;
        let y = self.sensor.dy * (v - self.cy);
        let g = 1.0 + self.kappa1 * (x * x + y * y);
        [
            self.cx + self.sx * x * g / dpx,
            self.cy + y * g / self.sensor.dy,
        ]
    }

    /// The distorted sensor radius `R_d` with `R_u = R_d·(1 + κ1·R_d²)`,
    /// by Newton's method from `R_d = R_u`.
    fn distorted_radius(&self, ru: f64) -> Result<f64> {
        if self.kappa1 == 0.0 || ru == 0.0 {
            return Ok(ru);
        }
        let mut rd = ru;
        for _ in 0..30 {
            let e = rd * (1.0 + self.kappa1 * rd * rd) - ru;
            let slope = 1.0 + 3.0 * self.kappa1 * rd * rd;
            if slope <= 0.0 || !e.is_finite() {
                break;
            }
            let step = e / slope;
            rd -= step;
            if step.abs() <= 1e-13 * (1.0 + ru) {
                return Ok(rd);
            }
        }
        Err(CalibError::Diverged {
            method: "Tsai distortion",
            message: format!(
                "no sensor radius distorts to R_u = {ru} mm with κ1 = {}",
                self.kappa1
            ),
        })
    }

    /// Observed pixel of world point `x`; `None` behind the camera.
    ///
    /// # Errors
    /// [`CalibError::Diverged`] when the point lies beyond the radius that
    /// the lens can image (κ1 > 0 folds the image over).
    pub fn project(&self, x: &Vector3<f64>) -> Result<Option<[f64; 2]>> {
        let xc = self.pose.transform(x);
        if xc.z <= 0.0 {
            return Ok(None);
        }
        let (xu, yu) = (self.f * xc.x / xc.z, self.f * xc.y / xc.z);
        let ru = xu.hypot(yu);
        let rd = self.distorted_radius(ru)?;
        let s = if ru == 0.0 { 1.0 } else { rd / ru };
        Ok(Some([
            self.sx * xu * s / self.sensor.dpx() + self.cx,
            yu * s / self.sensor.dy + self.cy,
        ]))
    }

    /// Tsai's rotation angles `[R_x, R_y, R_z]`, radians, with
    /// `R = R_z·R_y·R_x` (spec 03-04 §0.1, E4.31).
    pub fn rpy(&self) -> [f64; 3] {
        let r = nalgebra::Rotation3::from_matrix_unchecked(self.pose.rotation());
        let (x, y, z) = r.euler_angles();
        [x, y, z]
    }

    /// The Brown–Conrady intrinsics `fx = f·s_x/d′_x`, `fy = f/d_y`.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            fx: self.f * self.sx / self.sensor.dpx(),
            fy: self.f / self.sensor.dy,
            cx: self.cx,
            cy: self.cy,
            skew: 0.0,
        }
    }

    /// The nearest Brown–Conrady camera: same `K` and pose, `k1, k2, k3`
    /// fitted by least squares to Tsai's lens over ideal normalised radii
    /// `0..=r_max` (take the image corner's radius), `p1 = p2 = 0`. Also
    /// returns the largest disagreement over that range, px.
    ///
    /// # Errors
    /// [`CalibError::Invalid`] for a non-positive f or radius;
    /// [`CalibError::Diverged`] when Tsai's lens cannot image part of the
    /// range.
    pub fn to_brown_conrady(&self, r_max: f64) -> Result<(Camera, f64)> {
        if !(self.f > 0.0 && r_max > 0.0) {
            return Err(CalibError::invalid(
                "Tsai to Brown–Conrady needs f > 0 and a positive radius",
            ));
        }
        // ρ_d(ρ_u): normalised distorted radius of each ideal radius.
        let n = 200;
        let mut pairs = Vec::with_capacity(n);
        for i in 1..=n {
            let rho_u = r_max * i as f64 / n as f64;
            let rho_d = self.distorted_radius(rho_u * self.f)? / self.f;
            pairs.push((rho_u, rho_d));
        }
        // ρ_d − ρ_u = k1·ρ_u³ + k2·ρ_u⁵ + k3·ρ_u⁷, scaled columns for conditioning.
        let mut ata = Matrix3::<f64>::zeros();
        let mut atb = Vector3::<f64>::zeros();
        for &(ru, rd) in &pairs {
            let s = ru / r_max;
            let row = Vector3::new(s.powi(3), s.powi(5), s.powi(7)) * r_max;
            ata += row * row.transpose();
            atb += row * (rd - ru);
        }
        let c = ata
            .try_inverse()
            .map(|inv| inv * atb)
            .ok_or_else(|| CalibError::invalid("cannot fit Brown–Conrady terms"))?;
        let distortion = Distortion {
            k1: c[0] / r_max.powi(2),
            k2: c[1] / r_max.powi(4),
            k3: c[2] / r_max.powi(6),
            ..Distortion::NONE
        };
        let k = self.intrinsics();
        let worst = pairs
            .iter()
            .map(|&(ru, rd)| {
                let [bc, _] = distortion.apply(ru, 0.0);
                (bc - rd).abs() * k.fx.max(k.fy)
            })
            .fold(0.0, f64::max);
        Ok((
            Camera {
                intrinsics: k,
                distortion,
                pose: self.pose,
            },
            worst,
        ))
    }

    /// The nearest Tsai camera on `sensor`: `f = fy·d_y`, `s_x = fx·d′_x/f`,
    /// and κ1 fitted by least squares over ideal normalised radii
    /// `0..=r_max`. Also returns the largest disagreement, px.
    ///
    /// # Errors
    /// [`CalibError::Invalid`] when the camera has skew or tangential terms,
    /// which Tsai's model lacks, or a non-positive radius.
    pub fn from_brown_conrady(
        camera: &Camera,
        sensor: TsaiSensor,
        r_max: f64,
    ) -> Result<(TsaiCamera, f64)> {
        let k = camera.intrinsics;
        let d = camera.distortion;
        if k.skew != 0.0 || d.p1 != 0.0 || d.p2 != 0.0 {
            return Err(CalibError::invalid(
                "Tsai's model has no skew and no tangential distortion",
            ));
        }
        if r_max <= 0.0 || !r_max.is_finite() {
            return Err(CalibError::invalid("the fitting radius must be positive"));
        }
        let f = k.fy * sensor.dy;
        let sx = k.fx * sensor.dpx() / f;
        // ρ_u − ρ_d = κ1·f²·ρ_d³ over the range.
        let n = 200;
        let (mut num, mut den) = (0.0, 0.0);
        let mut pairs = Vec::with_capacity(n);
        for i in 1..=n {
            let ru = r_max * i as f64 / n as f64;
            let [rd, _] = d.apply(ru, 0.0);
            pairs.push((ru, rd));
            let a = f * f * rd.powi(3);
            num += a * (ru - rd);
            den += a * a;
        }
        let kappa1 = if den > 0.0 { num / den } else { 0.0 };
        let tsai = TsaiCamera {
            sensor,
            f,
            kappa1,
            sx,
            cx: k.cx,
            cy: k.cy,
            pose: camera.pose,
        };
        let mut worst: f64 = 0.0;
        for (ru, rd) in pairs {
            let rd_tsai = tsai.distorted_radius(ru * f)? / f;
            worst = worst.max((rd_tsai - rd).abs() * k.fx.max(k.fy));
        }
        Ok((tsai, worst))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Willson's sample camera (shared/data/README.md): f = 70 mm,
    /// κ1 = −6e-4 mm⁻², T = (−100, −85, 2000) mm, Star-I sensor, principal
    /// point offset (+4, +8) px from the centre.
    fn willson() -> TsaiCamera {
        let r = nalgebra::Rotation3::from_euler_angles(
            30f64.to_radians(),
            1f64.to_radians(),
            2f64.to_radians(),
        );
        TsaiCamera {
            sensor: TsaiSensor::STAR_I,
            f: 70.0,
            kappa1: -6e-4,
            sx: 1.0,
            cx: 288.0 + 4.0,
            cy: 288.0 + 8.0,
            pose: Pose::from_rotation(r.matrix(), Vector3::new(-100.0, -85.0, 2000.0)),
        }
    }

    /// Normalised radius of the Star-I image corner.
    fn corner_radius(t: &TsaiCamera) -> f64 {
        let k = t.intrinsics();
        (288.0f64 / k.fx).hypot(288.0 / k.fy) * 1.05
    }

    #[test]
    fn undistort_inverts_projection() {
        let t = willson();
        let x = Vector3::new(120.0, -60.0, 40.0);
        let [u, v] = t.project(&x).unwrap().unwrap();
        let [ui, vi] = t.undistort_pixel(u, v);
        // The ideal pixel is the plain pinhole projection.
        let xc = t.pose.transform(&x);
        let k = t.intrinsics();
        let (pu, pv) = (k.fx * xc.x / xc.z + k.cx, k.fy * xc.y / xc.z + k.cy);
        assert!(
            (ui - pu).abs() < 1e-9 && (vi - pv).abs() < 1e-9,
            "{ui} {pu}"
        );
    }

    #[test]
    fn brown_conrady_conversion_agrees_over_the_image() {
        let t = willson();
        let r = corner_radius(&t);
        let (cam, worst) = t.to_brown_conrady(r).unwrap();
        eprintln!(
            "Tsai → Brown–Conrady: {:?}, worst {worst:.2e} px",
            cam.distortion
        );
        assert!(worst < 0.01, "worst {worst} px");
        // First order: k1 ≈ −κ1·f² (spec 03-04 §10.2: ≈ +2.94 here).
        assert!((cam.distortion.k1 + t.kappa1 * t.f * t.f).abs() < 0.05 * 2.94);
        // Projections agree pixel for pixel.
        for p in [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(150.0, 100.0, -30.0),
            Vector3::new(-120.0, 140.0, 60.0),
        ] {
            let a = t.project(&p).unwrap().unwrap();
            let b = cam.project(&p).unwrap();
            assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 0.01, "{a:?} {b:?}");
        }
        // And back: the same Tsai camera.
        let (back, worst) = TsaiCamera::from_brown_conrady(&cam, t.sensor, r).unwrap();
        eprintln!("and back: κ1 {:.6e}, worst {worst:.2e} px", back.kappa1);
        assert!(worst < 0.01, "worst {worst} px");
        assert!((back.f - t.f).abs() < 1e-9 && (back.sx - 1.0).abs() < 1e-12);
        assert!(
            ((back.kappa1 - t.kappa1) / t.kappa1).abs() < 1e-3,
            "{}",
            back.kappa1
        );
    }

    #[test]
    fn from_brown_conrady_refuses_what_tsai_cannot_model() {
        let (mut cam, _) = willson().to_brown_conrady(0.1).unwrap();
        cam.distortion.p1 = 1e-3;
        assert!(TsaiCamera::from_brown_conrady(&cam, TsaiSensor::STAR_I, 0.1).is_err());
    }
}
