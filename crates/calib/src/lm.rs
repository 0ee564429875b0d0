//! A compact dense Levenberg–Marquardt least-squares solver (Marquardt's
//! diagonal scaling, Cholesky on the damped normal equations).
//!
//! Why our own: calibration problems here have tens of parameters and a few
//! thousand residuals, so a dense `JᵀJ` is tiny, and the analytic Jacobians
//! of [`crate::Camera`] are at hand. A crate such as `levenberg-marquardt`
//! would fit too, but its MINPACK-style trait interface adds plumbing (and a
//! second nalgebra whenever its version lags the workspace's) for what is a
//! few dozen lines over nalgebra's Cholesky.
//!
//! A step is accepted only when it lowers the cost; when no damping gives a
//! lower cost the current point is a numerical minimum and the solver stops
//! there, reporting convergence (as it does for the relative-decrease,
//! step-size and gradient rules). Only the iteration limit reports
//! non-convergence.

use nalgebra::{DMatrix, DVector};

/// Stopping rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    /// Outer iterations (accepted or not) at most.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub ftol: f64,
    /// Stop when the step is smaller than `xtol·(|p| + xtol)`.
    pub xtol: f64,
    /// Stop when the largest gradient entry `|Jᵀr|` is below this.
    pub gtol: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 200,
            ftol: 1e-15,
            xtol: 1e-14,
            gtol: 1e-14,
        }
    }
}

/// What the solver did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmReport {
    /// Iterations run.
    pub iterations: usize,
    /// True when a stopping rule other than the iteration limit ended it.
    pub converged: bool,
    /// Sum of squared residuals at the start.
    pub initial_cost: f64,
    /// Sum of squared residuals at the end.
    pub cost: f64,
}

/// Minimises `|r(p)|²` from `p0`. `f(p)` returns the residuals and the
/// Jacobian `∂r/∂p`, or `None` where the model is not defined (a point
/// behind the camera); such a step is rejected like one that raises the
/// cost. Returns `None` when `f(p0)` is undefined or not finite.
pub fn minimise<F>(
    p0: DVector<f64>,
    mut f: F,
    options: LmOptions,
) -> Option<(DVector<f64>, LmReport)>
where
    F: FnMut(&DVector<f64>) -> Option<(DVector<f64>, DMatrix<f64>)>,
{
    let finite = |r: &DVector<f64>, j: &DMatrix<f64>| {
        r.iter().all(|v| v.is_finite()) && j.iter().all(|v| v.is_finite())
    };
    let mut p = p0;
    let (mut r, mut j) = f(&p).filter(|(r, j)| finite(r, j))?;
    let mut cost = r.norm_squared();
    let initial_cost = cost;
    let mut lambda = 1e-3;
    let mut converged = false;
    let mut iterations = 0;
    while iterations < options.max_iterations {
        iterations += 1;
        let g = j.tr_mul(&r);
        if g.amax() <= options.gtol {
            converged = true;
            break;
        }
        let a = j.tr_mul(&j);
        let floor = 1e-15 * a.diagonal().amax().max(1e-300);
        let mut accepted = false;
        while lambda < 1e16 {
            let mut damped = a.clone();
            for i in 0..damped.nrows() {
                damped[(i, i)] += lambda * a[(i, i)].max(floor);
            }
            let Some(chol) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = chol.solve(&(-&g));
            if step.norm() <= options.xtol * (p.norm() + options.xtol) {
                converged = true;
                break;
            }
            let trial = &p + &step;
            match f(&trial).filter(|(r, j)| finite(r, j)) {
                Some((tr, tj)) if tr.norm_squared() < cost => {
                    let new_cost = tr.norm_squared();
                    let reduction = (cost - new_cost) / cost.max(1e-300);
                    p = trial;
                    r = tr;
                    j = tj;
                    cost = new_cost;
                    lambda = (lambda / 10.0).max(1e-12);
                    accepted = true;
                    if reduction < options.ftol {
                        converged = true;
                    }
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if converged {
            break;
        }
        if !accepted {
            // No step lowers the cost at any damping: a numerical minimum.
            converged = true;
            break;
        }
    }
    Some((
        p,
        LmReport {
            iterations,
            converged,
            initial_cost,
            cost,
        },
    ))
}

/// The Jacobian of `f` at `p` by central differences, `steps[i]` being the
/// half-step of parameter `i`; `f(p, out)` fills the `m` residuals and
/// returns false where the model is not defined. For models whose analytic
/// derivatives would cost more code than they save (Tsai's staged
/// refinement, the stereo rig); error O(h²).
pub fn central_jacobian<F>(
    p: &DVector<f64>,
    steps: &[f64],
    m: usize,
    mut f: F,
) -> Option<DMatrix<f64>>
where
    F: FnMut(&DVector<f64>, &mut [f64]) -> bool,
{
    let mut j = DMatrix::zeros(m, p.len());
    let (mut plus, mut minus) = (vec![0.0; m], vec![0.0; m]);
    let mut q = p.clone();
    for (i, &h) in steps.iter().enumerate().take(p.len()) {
        q[i] = p[i] + h;
        let ok = f(&q, &mut plus);
        q[i] = p[i] - h;
        let ok = ok && f(&q, &mut minus);
        q[i] = p[i];
        if !ok {
            return None;
        }
        for r in 0..m {
            j[(r, i)] = (plus[r] - minus[r]) / (2.0 * h);
        }
    }
    Some(j)
}

/// The covariance of least-squares parameters at a minimum,
/// `σ̂²·(JᵀJ)⁻¹` with `σ̂² = cost / (m − n)` the residual variance (`cost`
/// the sum of squared residuals of the `m × n` Jacobian `j`): the
/// standard errors a calibration reports beside its estimates. `None` when
/// `JᵀJ` is singular (a parameter the data do not determine) or there are
/// no more residuals than parameters.
pub fn covariance(j: &DMatrix<f64>, cost: f64) -> Option<DMatrix<f64>> {
    let (m, n) = j.shape();
    if m <= n {
        return None;
    }
    let variance = cost / (m - n) as f64;
    let cov = (j.transpose() * j).try_inverse()? * variance;
    cov.iter().all(|v| v.is_finite()).then_some(cov)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimises_rosenbrock() {
        // r = (10 (y − x²), 1 − x): minimum at (1, 1).
        let f = |p: &DVector<f64>| {
            let (x, y) = (p[0], p[1]);
            let r = DVector::from_vec(vec![10.0 * (y - x * x), 1.0 - x]);
            let j = DMatrix::from_row_slice(2, 2, &[-20.0 * x, 10.0, -1.0, 0.0]);
            Some((r, j))
        };
        let (p, report) =
            minimise(DVector::from_vec(vec![-1.2, 1.0]), f, LmOptions::default()).unwrap();
        assert!(report.converged, "{report:?}");
        assert!(
            (p[0] - 1.0).abs() < 1e-10 && (p[1] - 1.0).abs() < 1e-10,
            "{p}"
        );
    }
}
