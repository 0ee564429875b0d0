//! Solves the sequence refinement's normal equations, which are block
//! pentadiagonal in time: a dense `m×m` block per frame (the joints of one
//! frame coupled by the rigid distances) and, between frames one and two
//! apart, multiples of the identity (the acceleration terms couple a
//! coordinate only with itself). Block Cholesky along the band, each block
//! factored by nalgebra. The rigid stage's equations have the same band
//! with dense blocks between frames ([`solve_banded_blocks`]); both share
//! the triangular solves.

use nalgebra::{DMatrix, DVector};

/// `A·x = b` for `A` = block-diagonal `diag` plus `o1[t]·I` between frames
/// `t` and `t+1` and `o2[t]·I` between `t` and `t+2` (symmetric). `b` holds
/// the right-hand side, frame-major, and receives `x`. `None` when `A` is
/// not positive definite.
pub fn solve_banded(diag: &[DMatrix<f64>], o1: &[f64], o2: &[f64], b: &mut [f64]) -> Option<()> {
    let n = diag.len();
    let m = diag.first().map_or(0, |d| d.nrows());
    if n == 0 || m == 0 {
        return Some(());
    }
    // With L the block Cholesky factor: inv[t] = L_tt⁻¹, and the transposes
    // t1[t] = L_{t,t−1}ᵀ, t2[t] = L_{t,t−2}ᵀ, kept transposed so that every
    // product is a plain or transposed gemm without copies.
    let mut inv: Vec<DMatrix<f64>> = Vec::with_capacity(n);
    let mut t1: Vec<DMatrix<f64>> = Vec::with_capacity(n);
    let mut t2: Vec<DMatrix<f64>> = Vec::with_capacity(n);
    let eye = DMatrix::<f64>::identity(m, m);
    let mut x = DMatrix::<f64>::zeros(m, m);
    // nalgebra's gemm_tr works by dot products; an explicit transpose and
    // its gemm (matrixmultiply's kernels) is several times faster here.
    let mut tr = DMatrix::<f64>::zeros(m, m);
    for t in 0..n {
        let mut s = diag[t].clone();
        // L_{t,t−2}·L_{t−2,t−2}ᵀ = o2·I, so L_{t,t−2}ᵀ = o2·L_{t−2,t−2}⁻¹.
        let a2 = if t >= 2 {
            &inv[t - 2] * o2[t - 2]
        } else {
            DMatrix::zeros(0, 0)
        };
        // L_{t,t−1}ᵀ = L_{t−1,t−1}⁻¹·(o1·I − L_{t−1,t−2}·L_{t,t−2}ᵀ).
        let a1 = if t >= 1 {
            x.copy_from(&eye);
            x *= o1[t - 1];
            if t >= 2 {
                t1[t - 1].transpose_to(&mut tr);
                x.gemm(-1.0, &tr, &a2, 1.0);
            }
            &inv[t - 1] * &x
        } else {
            DMatrix::zeros(0, 0)
        };
        if t >= 2 {
            a2.transpose_to(&mut tr);
            s.gemm(-1.0, &tr, &a2, 1.0);
        }
        if t >= 1 {
            a1.transpose_to(&mut tr);
            s.gemm(-1.0, &tr, &a1, 1.0);
        }
        inv.push(cholesky_inverse(s, &eye)?);
        t1.push(a1);
        t2.push(a2);
    }
    substitute(&inv, &t1, &t2, b);
    Some(())
}

/// `A·x = b` for a symmetric block-pentadiagonal `A` with dense blocks:
/// `diag[t]` = A_{t,t}, `up1[t]` = A_{t,t+1}, `up2[t]` = A_{t,t+2} (the
/// rigid stage's normal equations, whose frames couple through forward
/// kinematics Jacobians rather than through multiples of the identity).
/// `b` holds the right-hand side, frame-major, and receives `x`. `None`
/// when `A` is not positive definite.
pub fn solve_banded_blocks(
    diag: &[DMatrix<f64>],
    up1: &[DMatrix<f64>],
    up2: &[DMatrix<f64>],
    b: &mut [f64],
) -> Option<()> {
    let n = diag.len();
    let m = diag.first().map_or(0, |d| d.nrows());
    if n == 0 || m == 0 {
        return Some(());
    }
    // A = L·Lᵀ with L lower block-banded: inv[t] = L_tt⁻¹ and, transposed
    // as solve_banded keeps them, t1[t] = L_{t,t−1}ᵀ, t2[t] = L_{t,t−2}ᵀ.
    let mut inv: Vec<DMatrix<f64>> = Vec::with_capacity(n);
    let mut t1: Vec<DMatrix<f64>> = Vec::with_capacity(n);
    let mut t2: Vec<DMatrix<f64>> = Vec::with_capacity(n);
    let eye = DMatrix::<f64>::identity(m, m);
    for t in 0..n {
        let mut s = diag[t].clone();
        // A_{t,t−2} = L_{t,t−2}·L_{t−2,t−2}ᵀ, so L_{t,t−2}ᵀ = L_{t−2,t−2}⁻¹·A_{t−2,t}.
        let a2 = if t >= 2 {
            &inv[t - 2] * &up2[t - 2]
        } else {
            DMatrix::zeros(0, 0)
        };
        // A_{t,t−1} = L_{t,t−1}·L_{t−1,t−1}ᵀ + L_{t,t−2}·L_{t−1,t−2}ᵀ.
        let a1 = if t >= 1 {
            let mut x = up1[t - 1].clone();
            if t >= 2 {
                x -= t1[t - 1].transpose() * &a2;
            }
            &inv[t - 1] * x
        } else {
            DMatrix::zeros(0, 0)
        };
        if t >= 2 {
            s -= a2.transpose() * &a2;
        }
        if t >= 1 {
            s -= a1.transpose() * &a1;
        }
        inv.push(cholesky_inverse(s, &eye)?);
        t1.push(a1);
        t2.push(a2);
    }
    substitute(&inv, &t1, &t2, b);
    Some(())
}

/// `L⁻¹` for the Cholesky factor `L` of `s` (`eye`: the identity of its
/// size); `None` when `s` is not positive definite.
fn cholesky_inverse(s: DMatrix<f64>, eye: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let l = s.cholesky()?.unpack();
    let mut li = eye.clone();
    l.solve_lower_triangular_mut(&mut li).then_some(li)
}

/// The two triangular solves of a block Cholesky `A = L·Lᵀ` along the band:
/// `inv[t]` = L_tt⁻¹, `t1[t]` = L_{t,t−1}ᵀ, `t2[t]` = L_{t,t−2}ᵀ; `b` holds the
/// right-hand side, frame-major, and receives `x`.
fn substitute(inv: &[DMatrix<f64>], t1: &[DMatrix<f64>], t2: &[DMatrix<f64>], b: &mut [f64]) {
    let n = inv.len();
    let m = inv.first().map_or(0, |d| d.nrows());
    // Forward: L·y = b, in place.
    let mut r = DVector::<f64>::zeros(m);
    for t in 0..n {
        r.copy_from_slice(&b[t * m..(t + 1) * m]);
        if t >= 1 {
            let prev = DVector::from_column_slice(&b[(t - 1) * m..t * m]);
            r.gemv_tr(-1.0, &t1[t], &prev, 1.0);
        }
        if t >= 2 {
            let prev = DVector::from_column_slice(&b[(t - 2) * m..(t - 1) * m]);
            r.gemv_tr(-1.0, &t2[t], &prev, 1.0);
        }
        let y = &inv[t] * &r;
        b[t * m..(t + 1) * m].copy_from_slice(y.as_slice());
    }
    // Back: Lᵀ·x = y, in place.
    for t in (0..n).rev() {
        r.copy_from_slice(&b[t * m..(t + 1) * m]);
        if t + 1 < n {
            let next = DVector::from_column_slice(&b[(t + 1) * m..(t + 2) * m]);
            r.gemv(-1.0, &t1[t + 1], &next, 1.0);
        }
        if t + 2 < n {
            let next = DVector::from_column_slice(&b[(t + 2) * m..(t + 3) * m]);
            r.gemv(-1.0, &t2[t + 2], &next, 1.0);
        }
        let xt = inv[t].tr_mul(&r);
        b[t * m..(t + 1) * m].copy_from_slice(xt.as_slice());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_dense_solve() {
        let (n, m) = (7, 4);
        let mut s = 3u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let diag: Vec<DMatrix<f64>> = (0..n)
            .map(|_| {
                let a = DMatrix::from_fn(m, m, |_, _| rnd());
                &a * a.transpose() + DMatrix::identity(m, m) * 8.0
            })
            .collect();
        let o1: Vec<f64> = (0..n - 1).map(|_| rnd()).collect();
        let o2: Vec<f64> = (0..n - 2).map(|_| rnd()).collect();
        let mut dense = DMatrix::<f64>::zeros(n * m, n * m);
        for t in 0..n {
            dense.view_mut((t * m, t * m), (m, m)).copy_from(&diag[t]);
            for i in 0..m {
                if t + 1 < n {
                    dense[(t * m + i, (t + 1) * m + i)] = o1[t];
                    dense[((t + 1) * m + i, t * m + i)] = o1[t];
                }
                if t + 2 < n {
                    dense[(t * m + i, (t + 2) * m + i)] = o2[t];
                    dense[((t + 2) * m + i, t * m + i)] = o2[t];
                }
            }
        }
        let rhs: Vec<f64> = (0..n * m).map(|_| rnd()).collect();
        let mut x = rhs.clone();
        solve_banded(&diag, &o1, &o2, &mut x).unwrap();
        let want = dense.lu().solve(&nalgebra::DVector::from_vec(rhs)).unwrap();
        for i in 0..n * m {
            assert!(
                (x[i] - want[i]).abs() < 1e-10,
                "{i}: {} vs {}",
                x[i],
                want[i]
            );
        }
    }
    #[test]
    fn dense_blocks_match_a_dense_solve() {
        let (n, m) = (6, 5);
        // A fixed, irregular fill: sin of distinct arguments.
        let fill = |t: usize, k: usize| {
            move |i: usize, j: usize| ((1 + t * 31 + k * 7 + i * 5 + j * 3) as f64).sin() * 0.5
        };
        let diag: Vec<DMatrix<f64>> = (0..n)
            .map(|t| {
                let a = DMatrix::from_fn(m, m, fill(t, 0));
                &a * a.transpose() + DMatrix::identity(m, m) * 12.0
            })
            .collect();
        let up1: Vec<DMatrix<f64>> = (0..n - 1)
            .map(|t| DMatrix::from_fn(m, m, fill(t, 1)))
            .collect();
        let up2: Vec<DMatrix<f64>> = (0..n - 2)
            .map(|t| DMatrix::from_fn(m, m, fill(t, 2)))
            .collect();
        let mut dense = DMatrix::<f64>::zeros(n * m, n * m);
        for t in 0..n {
            dense.view_mut((t * m, t * m), (m, m)).copy_from(&diag[t]);
            for (d, up) in [(1, &up1), (2, &up2)] {
                if t + d < n {
                    dense
                        .view_mut((t * m, (t + d) * m), (m, m))
                        .copy_from(&up[t]);
                    dense
                        .view_mut(((t + d) * m, t * m), (m, m))
                        .copy_from(&up[t].transpose());
                }
            }
        }
        let rhs: Vec<f64> = (0..n * m).map(|i| (i as f64 * 0.37).cos()).collect();
        let mut x = rhs.clone();
        solve_banded_blocks(&diag, &up1, &up2, &mut x).unwrap();
        let want = dense.lu().solve(&nalgebra::DVector::from_vec(rhs)).unwrap();
        for i in 0..n * m {
            assert!(
                (x[i] - want[i]).abs() < 1e-10,
                "{i}: {} vs {}",
                x[i],
                want[i]
            );
        }
    }
}
