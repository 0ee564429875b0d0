//! Solves the sequence refinement's normal equations, which are block
//! pentadiagonal in time: a dense `m×m` block per frame (the joints of one
//! frame coupled by the rigid distances) and, between frames one and two
//! apart, multiples of the identity (the acceleration terms couple a
//! coordinate only with itself). Block Cholesky along the band, each block
//! factored by nalgebra.

use nalgebra::DMatrix;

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
    // l0[t] = L_tt, inv[t] = L_tt⁻¹, l1[t] = L_{t,t−1}, l2[t] = L_{t,t−2}.
    let mut l0: Vec<DMatrix<f64>> = Vec::with_capacity(n);
    let mut inv: Vec<DMatrix<f64>> = Vec::with_capacity(n);
    let mut l1: Vec<DMatrix<f64>> = Vec::with_capacity(n);
    let mut l2: Vec<DMatrix<f64>> = Vec::with_capacity(n);
    let zero = DMatrix::<f64>::zeros(m, m);
    for t in 0..n {
        let mut s = diag[t].clone();
        let a2 = if t >= 2 {
            // L_{t,t−2}·L_{t−2,t−2}ᵀ = o2·I.
            inv[t - 2].transpose() * o2[t - 2]
        } else {
            zero.clone()
        };
        let a1 = if t >= 1 {
            let mut rhs = DMatrix::<f64>::identity(m, m) * o1[t - 1];
            if t >= 2 {
                rhs.gemm(-1.0, &a2, &l1[t - 1].transpose(), 1.0);
            }
            rhs * inv[t - 1].transpose()
        } else {
            zero.clone()
        };
        if t >= 2 {
            s.gemm(-1.0, &a2, &a2.transpose(), 1.0);
        }
        if t >= 1 {
            s.gemm(-1.0, &a1, &a1.transpose(), 1.0);
        }
        let chol = s.cholesky()?;
        let l = chol.unpack();
        let li = l.clone().try_inverse()?;
        l0.push(l);
        inv.push(li);
        l1.push(a1);
        l2.push(a2);
    }
    // Forward: L·y = b.
    let block = |v: &[f64], t: usize| nalgebra::DVector::from_column_slice(&v[t * m..(t + 1) * m]);
    let mut y: Vec<nalgebra::DVector<f64>> = Vec::with_capacity(n);
    for t in 0..n {
        let mut r = block(b, t);
        if t >= 1 {
            r -= &l1[t] * &y[t - 1];
        }
        if t >= 2 {
            r -= &l2[t] * &y[t - 2];
        }
        y.push(&inv[t] * r);
    }
    // Back: Lᵀ·x = y.
    let mut x: Vec<nalgebra::DVector<f64>> = vec![nalgebra::DVector::zeros(m); n];
    for t in (0..n).rev() {
        let mut r = y[t].clone();
        if t + 1 < n {
            r -= l1[t + 1].transpose() * &x[t + 1];
        }
        if t + 2 < n {
            r -= l2[t + 2].transpose() * &x[t + 2];
        }
        x[t] = inv[t].transpose() * r;
    }
    for t in 0..n {
        b[t * m..(t + 1) * m].copy_from_slice(x[t].as_slice());
    }
    Some(())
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
}
