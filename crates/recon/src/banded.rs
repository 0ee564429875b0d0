//! Solves the sequence refinement's normal equations, which are block
//! pentadiagonal in time: a dense `m×m` block per frame (the joints of one
//! frame coupled by the rigid distances) and, between frames one and two
//! apart, multiples of the identity (the acceleration terms couple a
//! coordinate only with itself).
//!
//! Block LDLᵀ along the band, kept in the form that needs the fewest dense
//! products: with `Gₜ = Sₜ⁻¹` (the inverse of frame `t`'s Schur
//! complement) the factor two frames back is `o2·Gₜ₋₂` for free, the one a
//! frame back is `Mₜ = (o1·I − o2·Mₜ₋₁ᵀ)·Gₜ₋₁`, and
//! `Sₜ = Aₜₜ − o2²·Gₜ₋₂ − o1·Mₜ + o2·Mₜ·Mₜ₋₁`: two gemms and one SPD
//! inverse per frame (about 2.5·m³ multiply–adds, against 4.7·m³ for the
//! Cholesky-factor form with explicit off-diagonal blocks). The buffers
//! live in [`Banded`] and are reused by every factorisation of a
//! refinement, so a Gauss–Newton iteration allocates nothing.

use nalgebra::{DMatrixView, DMatrixViewMut, DVectorView, DVectorViewMut};

/// The factor of `A` = block-diagonal `Aₜₜ` (`m×m`, column-major) plus
/// `o1[t]·I` between frames `t` and `t+1` and `o2[t]·I` between `t` and
/// `t+2` (symmetric, positive definite).
pub struct Banded {
    n: usize,
    m: usize,
    o1: Vec<f64>,
    o2: Vec<f64>,
    /// `Gₜ = Sₜ⁻¹`, frame-major.
    g: Vec<f64>,
    /// `Mₜ = Lₜ,ₜ₋₁` of the unit lower factor (frame 0's is unused).
    l1: Vec<f64>,
    /// Scratch: the Schur complement, then its Cholesky factor.
    s: Vec<f64>,
    /// Scratch: the inverse of that factor.
    x: Vec<f64>,
    /// Scratch: a transpose (nalgebra's small-matrix gemm mishandles
    /// strided transposed views, so transposes are copied; m² against m³).
    xt: Vec<f64>,
}

/// A column-major `m×m` view of `a`.
fn view(a: &[f64], m: usize) -> DMatrixView<'_, f64> {
    DMatrixView::from_slice(a, m, m)
}

fn view_mut(a: &mut [f64], m: usize) -> DMatrixViewMut<'_, f64> {
    DMatrixViewMut::from_slice(a, m, m)
}

/// In-place lower Cholesky factor of the column-major `a` (the upper
/// triangle is not read); `false` unless positive definite. Column by
/// column, each update an axpy on contiguous memory.
fn cholesky(a: &mut [f64], m: usize) -> bool {
    for jc in 0..m {
        let (done, rest) = a.split_at_mut(jc * m);
        let col = &mut rest[..m];
        for k in 0..jc {
            let lk = &done[k * m..(k + 1) * m];
            let f = lk[jc];
            if f != 0.0 {
                for (c, l) in col[jc..].iter_mut().zip(&lk[jc..]) {
                    *c -= f * l;
                }
            }
        }
        let d = col[jc];
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        col[jc] = d;
        for c in &mut col[jc + 1..] {
            *c /= d;
        }
    }
    true
}

/// `x = l⁻¹` for the lower-triangular column-major `l` (its upper part is
/// ignored); `x`'s upper part is zeroed.
fn lower_inverse(l: &[f64], x: &mut [f64], m: usize) {
    x.fill(0.0);
    for jc in 0..m {
        let col = &mut x[jc * m..(jc + 1) * m];
        col[jc] = 1.0;
        for k in jc..m {
            let lk = &l[k * m..(k + 1) * m];
            let v = col[k] / lk[k];
            col[k] = v;
            if v != 0.0 {
                for (c, l) in col[k + 1..].iter_mut().zip(&lk[k + 1..]) {
                    *c -= v * l;
                }
            }
        }
    }
}

/// `g = xᵀ·x` for the lower-triangular column-major `x`, with `xt` its
/// transpose: with `x` split in halves `[[X₁₁, 0], [X₂₁, X₂₂]]`, the zero
/// block costs nothing, so four half-size gemms do the work of one full
/// one at half its price.
fn gram_lower(x: &[f64], xt: &[f64], g: &mut [f64], m: usize) {
    let h = m / 2;
    let (xv, xtv) = (view(x, m), view(xt, m));
    let mut gv = view_mut(g, m);
    let (x11, x21, x22) = (
        xv.view((0, 0), (h, h)),
        xv.view((h, 0), (m - h, h)),
        xv.view((h, h), (m - h, m - h)),
    );
    let (x11t, x21t, x22t) = (
        xtv.view((0, 0), (h, h)),
        xtv.view((0, h), (h, m - h)),
        xtv.view((h, h), (m - h, m - h)),
    );
    let mut g11 = gv.view_mut((0, 0), (h, h));
    g11.gemm(1.0, &x11t, &x11, 0.0);
    g11.gemm(1.0, &x21t, &x21, 1.0);
    gv.view_mut((h, 0), (m - h, h)).gemm(1.0, &x22t, &x21, 0.0);
    gv.view_mut((h, h), (m - h, m - h))
        .gemm(1.0, &x22t, &x22, 0.0);
    for jc in h..m {
        for i in 0..h {
            gv[(i, jc)] = gv[(jc, i)];
        }
    }
}

impl Banded {
    /// Buffers for `n` frames of `m` unknowns.
    pub fn new(n: usize, m: usize) -> Banded {
        Banded {
            n,
            m,
            o1: Vec::new(),
            o2: Vec::new(),
            g: vec![0.0; n * m * m],
            l1: vec![0.0; n * m * m],
            s: vec![0.0; m * m],
            x: vec![0.0; m * m],
            xt: vec![0.0; m * m],
        }
    }

    /// Factors `A`; `block(t, out)` writes `Aₜₜ` into `out` (at least its
    /// lower triangle). `o1` has `n−1` entries, `o2` `n−2`. `None` when
    /// `A` is not positive definite.
    pub fn factor(
        &mut self,
        o1: &[f64],
        o2: &[f64],
        mut block: impl FnMut(usize, &mut [f64]),
    ) -> Option<()> {
        let (n, m) = (self.n, self.m);
        let mm = m * m;
        self.o1.clear();
        self.o1.extend_from_slice(&o1[..n.saturating_sub(1)]);
        self.o2.clear();
        self.o2.extend_from_slice(&o2[..n.saturating_sub(2)]);
        for t in 0..n {
            block(t, &mut self.s);
            if t >= 1 {
                let c1 = self.o1[t - 1];
                let (before, from_t) = self.l1.split_at_mut(t * mm);
                let mt = &mut from_t[..mm];
                let g1 = &self.g[(t - 1) * mm..t * mm];
                // Mₜ = o1·Gₜ₋₁ − o2·Mₜ₋₁ᵀ·Gₜ₋₁.
                for (d, s) in mt.iter_mut().zip(g1) {
                    *d = c1 * s;
                }
                if t >= 2 {
                    let c2 = self.o2[t - 2];
                    let m1 = &before[(t - 1) * mm..];
                    view(m1, m).transpose_to(&mut view_mut(&mut self.xt, m));
                    view_mut(mt, m).gemm(-c2, &view(&self.xt, m), &view(g1, m), 1.0);
                    // Sₜ += o2·Mₜ·Mₜ₋₁ − o2²·Gₜ₋₂.
                    view_mut(&mut self.s, m).gemm(c2, &view(mt, m), &view(m1, m), 1.0);
                    let g2 = &self.g[(t - 2) * mm..(t - 1) * mm];
                    for (d, g) in self.s.iter_mut().zip(g2) {
                        *d -= c2 * c2 * g;
                    }
                }
                for (d, v) in self.s.iter_mut().zip(mt.iter()) {
                    *d -= c1 * v;
                }
            }
            if !cholesky(&mut self.s, m) {
                return None;
            }
            lower_inverse(&self.s, &mut self.x, m);
            view(&self.x, m).transpose_to(&mut view_mut(&mut self.xt, m));
            gram_lower(&self.x, &self.xt, &mut self.g[t * mm..(t + 1) * mm], m);
        }
        Some(())
    }

    /// Solves `A·x = b` with the last factorisation; `b` holds the
    /// right-hand side, frame-major, and receives `x`.
    pub fn solve(&self, b: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        let mm = m * m;
        let g = |t: usize| view(&self.g[t * mm..(t + 1) * mm], m);
        // Forward, L·y = b: yₜ = bₜ − Mₜ·yₜ₋₁ − o2·Gₜ₋₂·yₜ₋₂.
        for t in 1..n {
            let (before, from_t) = b.split_at_mut(t * m);
            let mut yt = DVectorViewMut::from_slice(&mut from_t[..m], m);
            let y1 = DVectorView::from_slice(&before[(t - 1) * m..], m);
            yt.gemv(-1.0, &view(&self.l1[t * mm..(t + 1) * mm], m), &y1, 1.0);
            if t >= 2 {
                let y2 = DVectorView::from_slice(&before[(t - 2) * m..(t - 1) * m], m);
                yt.gemv(-self.o2[t - 2], &g(t - 2), &y2, 1.0);
            }
        }
        // Back, D·Lᵀ·x = y: xₜ = Gₜ·(yₜ − o2·xₜ₊₂) − Mₜ₊₁ᵀ·xₜ₊₁.
        let mut r = vec![0.0; m];
        for t in (0..n).rev() {
            let (upto, after) = b.split_at_mut((t + 1) * m);
            let xt = &mut upto[t * m..];
            r.copy_from_slice(xt);
            if t + 2 < n {
                let c2 = self.o2[t];
                for (ri, x2) in r.iter_mut().zip(&after[m..2 * m]) {
                    *ri -= c2 * x2;
                }
            }
            let mut out = DVectorViewMut::from_slice(xt, m);
            out.gemv(1.0, &g(t), &DVectorView::from_slice(&r, m), 0.0);
            if t + 1 < n {
                let x1 = DVectorView::from_slice(&after[..m], m);
                out.gemv_tr(
                    -1.0,
                    &view(&self.l1[(t + 1) * mm..(t + 2) * mm], m),
                    &x1,
                    1.0,
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    #[test]
    fn matches_a_dense_solve() {
        // m = 4 takes nalgebra's small-matrix loops, m = 9 matrixmultiply's
        // strided kernels (the transposed views).
        for (n, m) in [(7usize, 4usize), (6, 9), (2, 9), (1, 3), (5, 13)] {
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
            let o1: Vec<f64> = (0..n.saturating_sub(1)).map(|_| rnd()).collect();
            let o2: Vec<f64> = (0..n.saturating_sub(2)).map(|_| rnd()).collect();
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
            let mut f = Banded::new(n, m);
            f.factor(&o1, &o2, |t, out| out.copy_from_slice(diag[t].as_slice()))
                .unwrap();
            f.solve(&mut x);
            let want = dense.lu().solve(&nalgebra::DVector::from_vec(rhs)).unwrap();
            for i in 0..n * m {
                assert!(
                    (x[i] - want[i]).abs() < 1e-10,
                    "n {n} m {m}, {i}: {} vs {}",
                    x[i],
                    want[i]
                );
            }
        }
    }

    #[test]
    fn refuses_an_indefinite_matrix() {
        let (n, m) = (3, 2);
        let mut f = Banded::new(n, m);
        // Diagonal blocks I, coupling 0.9·I to the next frame: the middle
        // Schur complement 1 − 0.81 stays positive, the last 1 − 0.9²/0.19
        // does not.
        let ok = f.factor(&[0.9, 0.9], &[0.0], |_, out| {
            out.copy_from_slice(&[1.0, 0.0, 0.0, 1.0])
        });
        assert!(ok.is_none());
        let ok = f.factor(&[0.3, 0.3], &[0.1], |_, out| {
            out.copy_from_slice(&[1.0, 0.0, 0.0, 1.0])
        });
        assert!(ok.is_some());
    }
}
