//! The head's Kalman filter: book §2.1.2, eqs. 2-1 … 2-9; spec 02 §3.3.
//!
//! State `S = (x, y, x', y', x'', y'')`: position, velocity, acceleration of
//! the head point, with "straight-line motion with variable acceleration"
//! (constant acceleration plus a random acceleration increment, 2-3). The
//! book's errata are fixed as spec 02 §5 items 1–3 say: the prediction uses
//! `S_{k−1}` (2-5), and the covariance update (2-8) is computed in Joseph
//! form `(I−KH)·C'·(I−KH)ᵀ + K·R·Kᵀ`, which stays symmetric and positive
//! semi-definite in floating point.

use glam::DVec2;
use nalgebra::{Matrix2, SMatrix, SVector};
use serde::{Deserialize, Serialize};

type Mat6 = SMatrix<f64, 6, 6>;
type Mat26 = SMatrix<f64, 2, 6>;
type Mat62 = SMatrix<f64, 6, 2>;
type Vec6 = SVector<f64, 6>;

/// Noise and start of the head filter (spec 02 §3.3 defaults, all \[O\]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KalmanParams {
    /// Measurement noise `R = r·I₂`, px² \[O\].
    pub r_px2: f64,
    /// Acceleration-increment noise `Q = q·I₂`, (px/frame²)² \[O\].
    pub q: f64,
    /// Diagonal of `C₀` for position, velocity and acceleration (each for
    /// x and y) \[O\]: `(1, 100, 25)`.
    pub c0_diag: [f64; 3],
}

impl Default for KalmanParams {
    fn default() -> Self {
        KalmanParams {
            r_px2: 1.0,
            q: 1.0,
            c0_diag: [1.0, 100.0, 25.0],
        }
    }
}

/// The filter: state `S` and covariance `C` (the book's `P`, renamed, spec
/// 02 §5 item 1), with `T = 1` frame.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadKalman {
    /// State `(x, y, x', y', x'', y'')` in px, px/frame, px/frame².
    pub s: Vec6,
    /// State covariance.
    pub c: Mat6,
    f: Mat6,
    gqg: Mat6,
    h: Mat26,
    r: Matrix2<f64>,
}

impl HeadKalman {
    /// A filter at rest at `p` (`S₀ = (p, 0, 0)`).
    pub fn new(p: DVec2, params: &KalmanParams) -> HeadKalman {
        let t = 1.0;
        let mut f = Mat6::identity();
        let mut g = Mat62::zeros();
        for a in 0..2 {
            f[(a, 2 + a)] = t;
            f[(a, 4 + a)] = 0.5 * t * t;
            f[(2 + a, 4 + a)] = t;
            // (2-3): G = [½T², T, 1]ᵀ per axis, as printed (spec 02 §5 item 5).
            g[(a, a)] = 0.5 * t * t;
            g[(2 + a, a)] = t;
            g[(4 + a, a)] = 1.0;
        }
        let q = Matrix2::identity() * params.q;
        let mut h = Mat26::zeros();
        h[(0, 0)] = 1.0;
        h[(1, 1)] = 1.0;
        let mut c = Mat6::zeros();
        for a in 0..2 {
            c[(a, a)] = params.c0_diag[0];
            c[(2 + a, 2 + a)] = params.c0_diag[1];
            c[(4 + a, 4 + a)] = params.c0_diag[2];
        }
        HeadKalman {
            s: Vec6::new(p.x, p.y, 0.0, 0.0, 0.0, 0.0),
            c,
            f,
            gqg: g * q * g.transpose(),
            h,
            r: Matrix2::identity() * params.r_px2,
        }
    }

    /// The position part of the state.
    pub fn position(&self) -> DVec2 {
        DVec2::new(self.s[0], self.s[1])
    }

    /// Prediction (2-5), (2-6): `S' = F·S`, `C' = F·C·Fᵀ + G·Q·Gᵀ`; returns
    /// the predicted position `H·S'`, where the search starts.
    pub fn predict(&mut self) -> DVec2 {
        self.s = self.f * self.s;
        self.c = self.f * self.c * self.f.transpose() + self.gqg;
        self.position()
    }

    /// Keeps the current prediction within `max_px` of `from` (the last
    /// position) \[O\]: when the predicted step is longer, velocity and
    /// acceleration are scaled down by the same factor, so the predicted
    /// position lands `max_px` from `from` along the same direction.
    /// Returns the (possibly moved) prediction.
    pub fn limit_step(&mut self, from: DVec2, max_px: f64) -> DVec2 {
        let step = self.position() - from;
        let len = step.length();
        if len > max_px && len.is_finite() {
            let k = max_px / len;
            let p = from + step * k;
            self.s[0] = p.x;
            self.s[1] = p.y;
            for i in 2..6 {
                self.s[i] *= k;
            }
        }
        self.position()
    }

    /// The innovation covariance `H·C'·Hᵀ + R` of the current prediction.
    pub fn innovation_cov(&self) -> Matrix2<f64> {
        self.h * self.c * self.h.transpose() + self.r
    }

    /// The search radius cap of spec 02 §3.5:
    /// `clamp(3·sqrt(λmax(H C' Hᵀ + R)), lo, hi)` px.
    pub fn search_radius(&self, lo: f64, hi: f64) -> f64 {
        let e = self.innovation_cov().symmetric_eigenvalues();
        let l = e[0].max(e[1]).max(0.0);
        (3.0 * l.sqrt()).clamp(lo, hi)
    }

    /// Update (2-7)–(2-9) with the measured head point `z`, covariance in
    /// Joseph form. An innovation covariance that cannot be inverted (never
    /// with `R > 0`) leaves the prediction as it is.
    pub fn update(&mut self, z: DVec2) {
        let Some(inv) = self.innovation_cov().try_inverse() else {
            return;
        };
        let k = self.c * self.h.transpose() * inv;
        let innovation = nalgebra::Vector2::new(z.x, z.y) - self.h * self.s;
        self.s += k * innovation;
        let ikh = Mat6::identity() - k * self.h;
        self.c = ikh * self.c * ikh.transpose() + k * self.r * k.transpose();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SplitMix64 normal deviates (Box–Muller), seeded: the test is exact
    /// data, the same on every run.
    fn normals(seed: u64, n: usize) -> Vec<f64> {
        let mut r = vbhas_render::SplitMix64::new(seed, &[]);
        (0..n)
            .map(|_| {
                let u = r.next_f64().max(1e-300);
                let v = r.next_f64();
                (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
            })
            .collect()
    }

    /// A prediction within the bound is kept; a longer one is moved onto
    /// the bound along its direction, velocity and acceleration scaled by
    /// the same factor.
    #[test]
    fn limit_step_shortens_a_runaway_prediction() {
        let params = KalmanParams::default();
        let mut k = HeadKalman::new(DVec2::new(100.0, 50.0), &params);
        k.s[2] = 3.0; // px/frame
        k.s[4] = 1.0; // px/frame²
        let last = k.position();
        let p = k.predict();
        assert_eq!(k.limit_step(last, 10.0), p, "3.5 px step kept");
        let before = k.s;
        let mut k2 = HeadKalman::new(DVec2::new(100.0, 50.0), &params);
        k2.s[2] = 30.0;
        k2.s[3] = -40.0;
        let last = k2.position();
        let p = k2.predict();
        let step = p - last;
        let q = k2.limit_step(last, 10.0);
        assert!((q.distance(last) - 10.0).abs() < 1e-12, "{q}");
        assert!((q - last).normalize().distance(step.normalize()) < 1e-12);
        let f = 10.0 / step.length();
        assert!((k2.s[2] - 30.0 * f).abs() < 1e-12 && (k2.s[3] + 40.0 * f).abs() < 1e-12);
        assert_eq!(before, k.s);
    }

    fn is_symmetric_psd(c: &Mat6) -> bool {
        let sym = (c - c.transpose()).abs().max() <= 1e-9 * c.abs().max().max(1.0);
        let e = (0.5 * (c + c.transpose())).symmetric_eigenvalues();
        sym && e.iter().all(|&l| l >= -1e-9)
    }

    /// U-KF-1: a noise-free constant-acceleration track with R = 1e-6·I is
    /// predicted one step ahead to < 1e-3 px after 5 frames, and C stays
    /// symmetric PSD every step. "Noise-free" holds for the model too: with
    /// the default Q = I the filter expects the acceleration to wander by
    /// 1 px/frame² a frame, so the zero-mean prior on velocity and
    /// acceleration in C₀ is paid off only slowly (its pull decays as 1/k:
    /// 0.004 px at frame 6, under 1e-3 px from frame 17); that case is
    /// checked too, against the frame where it gets there.
    #[test]
    fn u_kf_1_noise_free_constant_acceleration() {
        let truth =
            |k: f64| DVec2::new(100.0 + 4.0 * k + 0.25 * k * k, 50.0 - 2.0 * k + 0.5 * k * k);
        for (q, from) in [(1e-6, 6), (1.0, 17)] {
            let params = KalmanParams {
                r_px2: 1e-6,
                q,
                ..KalmanParams::default()
            };
            let mut kf = HeadKalman::new(truth(0.0), &params);
            let mut last = f64::INFINITY;
            for k in 1..60 {
                let p = kf.predict();
                assert!(is_symmetric_psd(&kf.c), "q {q}: C' at frame {k}");
                let err = (p - truth(k as f64)).length();
                if k >= from {
                    assert!(err < 1e-3, "q {q}, frame {k}: prediction error {err} px");
                }
                // Decreasing, down to rounding.
                if k > 3 && err > 1e-6 {
                    assert!(
                        err <= last * (1.0 + 1e-9),
                        "q {q}, frame {k}: {err} after {last}"
                    );
                }
                last = err;
                kf.update(truth(k as f64));
                assert!(is_symmetric_psd(&kf.c), "q {q}: C at frame {k}");
            }
        }
    }

    /// U-KF-2: a CA track (5 px/frame, 0.5 px/frame²) with 1 px noise over
    /// 200 frames: the filter's one-step prediction RMS is at most half
    /// that of "the previous position" as the prediction.
    #[test]
    fn u_kf_2_beats_the_previous_position_under_noise() {
        let params = KalmanParams::default();
        let noise = normals(7, 400);
        let truth = |k: f64| DVec2::new(5.0 * k + 0.25 * k * k, 0.5 * (5.0 * k + 0.25 * k * k));
        let measured = |k: usize| truth(k as f64) + DVec2::new(noise[2 * k], noise[2 * k + 1]);
        let mut kf = HeadKalman::new(measured(0), &params);
        let (mut se_kf, mut se_prev) = (0.0, 0.0);
        for k in 1..200 {
            let p = kf.predict();
            se_kf += (p - truth(k as f64)).length_squared();
            se_prev += (measured(k - 1) - truth(k as f64)).length_squared();
            kf.update(measured(k));
        }
        let (rms_kf, rms_prev) = ((se_kf / 199.0).sqrt(), (se_prev / 199.0).sqrt());
        assert!(
            rms_kf <= 0.5 * rms_prev,
            "Kalman RMS {rms_kf:.3} px, previous-position RMS {rms_prev:.3} px"
        );
    }

    #[test]
    fn search_radius_follows_the_innovation() {
        let mut kf = HeadKalman::new(DVec2::ZERO, &KalmanParams::default());
        kf.predict();
        // C' position variance: 1 + 100 + 25/4 + 1/4 = 107.5; plus R = 1:
        // 3·sqrt(108.5) = 31.25 px.
        assert!((kf.search_radius(8.0, 40.0) - 3.0 * 108.5f64.sqrt()).abs() < 1e-9);
        assert_eq!(kf.search_radius(8.0, 20.0), 20.0);
    }
}
