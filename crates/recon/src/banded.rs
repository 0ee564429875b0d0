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
//! inverse per frame (about 2.7·m³ multiply–adds, nearly all in
//! matrixmultiply's kernels, against 4.7·m³ for the Cholesky-factor form
//! with explicit off-diagonal blocks and `L⁻¹`). [`BandSolver`] runs two
//! such sweeps at once, from either end of the clip. The `n·m²` buffers
//! live in [`Banded`] and are reused by every factorisation of a
//! refinement. The rigid stage's equations have the same band with dense
//! blocks between frames ([`BlockBanded`], the same `Gₜ` form;
//! [`BlockBandSolver`] from both ends on two threads).

use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut, DVector, DVectorView, DVectorViewMut};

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
    /// Scratch: the Schur complement.
    s: Vec<f64>,
    /// Scratch of [`spd_inverse`].
    x: Vec<f64>,
    /// Scratch: a transpose, copied (m² against the gemm's m³) rather than
    /// viewed with swapped strides: nalgebra 0.35's gemm below 6×6 goes
    /// through `axcpy`, which walks a strided column by its slice length
    /// and writes out of bounds.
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

/// Up to this size [`spd_inverse`] works element by element.
const LEAF: usize = 12;

/// Scratch that [`spd_inverse`] needs for an `n×n` block.
fn scratch_len(n: usize) -> usize {
    if n <= LEAF {
        2 * n * n
    } else {
        let h = n / 2;
        (n - h) * h + scratch_len(h).max(scratch_len(n - h))
    }
}

/// Replaces the symmetric positive definite `s` (only its lower triangle
/// is read) by its inverse, in full; `false` unless positive definite.
///
/// By halves, `s = [[A, Bᵀ], [B, C]]`: with `W = B·A⁻¹` and the Schur
/// complement `Sc = C − W·Bᵀ`, `s⁻¹ = [[A⁻¹ + Wᵀ·Sc⁻¹·W, ·], [−Sc⁻¹·W,
/// Sc⁻¹]]`, recursively. Nearly all the work is then gemm (matrixmultiply's
/// FMA kernels), where a plain Cholesky-and-invert runs at SSE2 speed.
fn spd_inverse(s: &mut DMatrixViewMut<'_, f64>, scratch: &mut [f64]) -> bool {
    let n = s.nrows();
    if n <= LEAF {
        let (l, rest) = scratch.split_at_mut(n * n);
        let x = &mut rest[..n * n];
        for jc in 0..n {
            for i in jc..n {
                l[jc * n + i] = s[(i, jc)];
            }
        }
        if !cholesky(l, n) {
            return false;
        }
        lower_inverse(l, x, n);
        // s⁻¹ = L⁻ᵀ·L⁻¹; column jc of L⁻¹ is zero above jc.
        for jc in 0..n {
            for i in jc..n {
                let v: f64 = (i..n).map(|k| x[i * n + k] * x[jc * n + k]).sum();
                s[(i, jc)] = v;
                s[(jc, i)] = v;
            }
        }
        return true;
    }
    let h = n / 2;
    let r = n - h;
    let (w, deeper) = scratch.split_at_mut(r * h);
    let mut w = DMatrixViewMut::from_slice(w, r, h);
    let (mut left, mut right) = s.columns_range_pair_mut(0..h, h..);
    let (mut a, mut b) = left.rows_range_pair_mut(0..h, h..);
    let (mut up, mut c) = right.rows_range_pair_mut(0..h, h..);
    if !spd_inverse(&mut a, deeper) {
        return false;
    }
    w.gemm(1.0, &b, &a, 0.0);
    b.transpose_to(&mut up);
    c.gemm(-1.0, &w, &up, 1.0);
    if !spd_inverse(&mut c, deeper) {
        return false;
    }
    b.gemm(-1.0, &c, &w, 0.0);
    w.transpose_to(&mut up);
    a.gemm(-1.0, &up, &b, 1.0);
    b.transpose_to(&mut up);
    true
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
            x: vec![0.0; scratch_len(m)],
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
        block: impl Fn(usize, &mut [f64]),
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
            let gt = &mut self.g[t * mm..(t + 1) * mm];
            gt.copy_from_slice(&self.s);
            if !spd_inverse(&mut view_mut(gt, m), &mut self.x) {
                return None;
            }
        }
        Some(())
    }

    /// The last two frames' block of `A⁻¹` (`n ≥ 2`), from the factor:
    /// `(A⁻¹)ₙ₋₁,ₙ₋₁ = Gₙ₋₁`, `(A⁻¹)ₙ₋₂,ₙ₋₁ = −Mₙ₋₁ᵀ·Gₙ₋₁` and
    /// `(A⁻¹)ₙ₋₂,ₙ₋₂ = Gₙ₋₂ + Mₙ₋₁ᵀ·Gₙ₋₁·Mₙ₋₁` (the trailing block of `L⁻¹`
    /// is `[[I, 0], [−Mₙ₋₁, I]]`). Returned as `(p00, p01, p11)`.
    fn tail_inverse(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (n, m) = (self.n, self.m);
        let mm = m * m;
        let g1 = &self.g[(n - 1) * mm..n * mm];
        let ml = &self.l1[(n - 1) * mm..n * mm];
        let mut mlt = vec![0.0; mm];
        view(ml, m).transpose_to(&mut view_mut(&mut mlt, m));
        let mut p01 = vec![0.0; mm];
        view_mut(&mut p01, m).gemm(-1.0, &view(&mlt, m), &view(g1, m), 0.0);
        let mut p00 = self.g[(n - 2) * mm..(n - 1) * mm].to_vec();
        view_mut(&mut p00, m).gemm(-1.0, &view(&p01, m), &view(ml, m), 1.0);
        (p00, p01, g1.to_vec())
    }

    /// Solves `A·x = b` with the last factorisation; `b` holds the
    /// right-hand side, frame-major, and receives `x`.
    pub fn solve(&self, b: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        let mm = m * m;
        let g = |t: usize| view(&self.g[t * mm..(t + 1) * mm], m);
        // Forward, L·y = b: yₜ = bₜ − Mₜ·yₜ₋₁ − o2·Gₜ₋₂·yₜ₋₂, which stays
        // zero up to b's first non-zero frame (the two-sided solve's second
        // pass has only its last two).
        let first = b.iter().position(|&v| v != 0.0).map_or(n, |i| i / m);
        for t in first + 1..n {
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

/// Below this many frames [`BandSolver`] factors in one sweep.
const TWO_SIDED_MIN: usize = 16;

/// Where a two-sided factorisation of `n` frames splits: the first middle
/// frame `p`, the top half's and the bottom half's frame counts (one sweep,
/// `(0, n, 0)`, below [`TWO_SIDED_MIN`]).
fn two_sided_split(n: usize) -> (usize, usize, usize) {
    if n >= TWO_SIDED_MIN {
        let p = n / 2 - 1;
        (p, p, n - p - 2)
    } else {
        (0, n, 0)
    }
}

/// The frames of `b` (`m` values each) in reverse order: a bottom half's
/// right-hand side in its own order.
fn reversed_frames(b: &[f64], m: usize) -> Vec<f64> {
    b.chunks_exact(m).rev().flatten().copied().collect()
}

/// `A·x = b` for the band of [`Banded`], factored from both ends at once
/// on two threads (a twisted factorisation): frames `[0, p)` by one sweep
/// forward, `[p+2, n)` by one backward, and the two frames `p, p+1` that
/// join them by the Schur complement `Z` that both halves leave on them.
/// The same flops as one sweep, plus one `2m×2m` inverse.
pub struct BandSolver {
    n: usize,
    m: usize,
    p: usize,
    o1: Vec<f64>,
    o2: Vec<f64>,
    top: Banded,
    bot: Banded,
    /// `Z⁻¹`, `2m×2m` column-major, frame `p` first.
    zinv: Vec<f64>,
    scratch: Vec<f64>,
}

impl BandSolver {
    /// Buffers for `n` frames of `m` unknowns.
    pub fn new(n: usize, m: usize) -> BandSolver {
        let (p, nt, nb) = two_sided_split(n);
        BandSolver {
            n,
            m,
            p,
            o1: Vec::new(),
            o2: Vec::new(),
            top: Banded::new(nt, m),
            bot: Banded::new(nb, m),
            zinv: vec![0.0; 4 * m * m],
            scratch: vec![0.0; scratch_len(2 * m)],
        }
    }

    fn two_sided(&self) -> bool {
        self.bot.n > 0
    }

    /// Factors `A`; `block(t, out)` writes `Aₜₜ` into `out` (at least its
    /// lower triangle), from either thread. `o1` has `n−1` entries, `o2`
    /// `n−2`. `None` when `A` is not positive definite.
    pub fn factor(
        &mut self,
        o1: &[f64],
        o2: &[f64],
        block: impl Fn(usize, &mut [f64]) + Sync,
    ) -> Option<()> {
        if !self.two_sided() {
            return self.top.factor(o1, o2, block);
        }
        let (n, m, p) = (self.n, self.m, self.p);
        let nb = self.bot.n;
        self.o1.clear();
        self.o1.extend_from_slice(&o1[..n - 1]);
        self.o2.clear();
        self.o2.extend_from_slice(&o2[..n - 2]);
        // The bottom half, reversed: its frame t is frame n−1−t.
        let o1b: Vec<f64> = (0..nb - 1).map(|t| o1[n - 2 - t]).collect();
        let o2b: Vec<f64> = (0..nb - 2).map(|t| o2[n - 3 - t]).collect();
        let (top, bot) = (&mut self.top, &mut self.bot);
        let block = &block;
        let (a, b) = rayon::join(
            || top.factor(o1, o2, block),
            || bot.factor(&o1b, &o2b, |t, out| block(n - 1 - t, out)),
        );
        a?;
        b?;
        // Z = A restricted to frames p, q = p+1, less what the halves'
        // eliminations leave on them: with U the halves' inverses on
        // their last two frames and E the couplings into p, q,
        // Z = A_MM − E·U·Eᵀ, per half.
        let mm = m * m;
        let m2 = 2 * m;
        let (t00, t01, t11) = self.top.tail_inverse();
        let (b00, b01, b11) = self.bot.tail_inverse();
        let (ta, tb, tc) = (o2[p - 2], o1[p - 1], o2[p - 1]);
        let (ba, bb, bc) = (o2[p + 1], o1[p + 1], o2[p]);
        let z = &mut self.zinv;
        let mut dpp = vec![0.0; mm];
        let mut dqq = vec![0.0; mm];
        block(p, &mut dpp);
        block(p + 1, &mut dqq);
        for jc in 0..m {
            for i in jc..m {
                let (ij, ji) = (jc * m + i, i * m + jc);
                let kpp = ta * ta * t00[ij] + ta * tb * (t01[ij] + t01[ji]) + tb * tb * t11[ij];
                let kqq = ba * ba * b00[ij] + ba * bb * (b01[ij] + b01[ji]) + bb * bb * b11[ij];
                z[jc * m2 + i] = dpp[ij] - kpp - bc * bc * b11[ij];
                z[(m + jc) * m2 + m + i] = dqq[ij] - kqq - tc * tc * t11[ij];
            }
            // Z_qp = o1·I − (top K_pq)ᵀ − bottom K_qp, with
            // K_pq = tc·(ta·U01 + tb·U11) and K_qp = bc·(ba·U'01 + bb·U'11).
            for i in 0..m {
                let (ij, ji) = (jc * m + i, i * m + jc);
                let kt = tc * (ta * t01[ji] + tb * t11[ji]);
                let kb = bc * (ba * b01[ij] + bb * b11[ij]);
                let eye = if i == jc { o1[p] } else { 0.0 };
                z[jc * m2 + m + i] = eye - kt - kb;
            }
        }
        if !spd_inverse(&mut view_mut(z, m2), &mut self.scratch) {
            return None;
        }
        Some(())
    }

    /// Solves `A·x = b` with the last factorisation; `b` holds the
    /// right-hand side, frame-major, and receives `x`.
    pub fn solve(&self, b: &mut [f64]) {
        if !self.two_sided() {
            return self.top.solve(b);
        }
        let (m, p) = (self.m, self.p);
        let nb = self.bot.n;
        let (o1, o2) = (&self.o1, &self.o2);
        let (ta, tb, tc) = (o2[p - 2], o1[p - 1], o2[p - 1]);
        let (ba, bb, bc) = (o2[p + 1], o1[p + 1], o2[p]);
        let (bt, rest) = b.split_at_mut(p * m);
        let (bm, bbot) = rest.split_at_mut(2 * m);
        // The bottom half's right-hand side in its own (reversed) order.
        let mut yb = reversed_frames(bbot, m);
        let mut yt = bt.to_vec();
        rayon::join(|| self.top.solve(&mut yt), || self.bot.solve(&mut yb));
        // y of frames p−2, p−1 (top) and p+2, p+3 (bottom).
        let top = |k: usize, i: usize| yt[(p - k) * m + i];
        let bot = |k: usize, i: usize| yb[(nb - 1 - (k - 2)) * m + i];
        let mut r = vec![0.0; 2 * m];
        for i in 0..m {
            r[i] = bm[i] - ta * top(2, i) - tb * top(1, i) - bc * bot(2, i);
            r[m + i] = bm[m + i] - tc * top(1, i) - bb * bot(2, i) - ba * bot(3, i);
        }
        let mut xm = DVectorViewMut::from_slice(bm, 2 * m);
        xm.gemv(
            1.0,
            &view(&self.zinv, 2 * m),
            &DVectorView::from_slice(&r, 2 * m),
            0.0,
        );
        // Each half: x = y − A_half⁻¹·(Eᵀ·x_M), Eᵀ·x_M nonzero on the two
        // frames next to the middle.
        let (xp, xq) = (&bm[..m], &bm[m..]);
        let mut et = vec![0.0; p * m];
        let mut eb = vec![0.0; nb * m];
        for i in 0..m {
            et[(p - 2) * m + i] = ta * xp[i];
            et[(p - 1) * m + i] = tb * xp[i] + tc * xq[i];
            eb[(nb - 1) * m + i] = bc * xp[i] + bb * xq[i];
            eb[(nb - 2) * m + i] = ba * xq[i];
        }
        rayon::join(|| self.top.solve(&mut et), || self.bot.solve(&mut eb));
        for (x, (y, e)) in bt.iter_mut().zip(yt.iter().zip(&et)) {
            *x = y - e;
        }
        for (y, e) in yb.iter_mut().zip(&eb) {
            *y -= e;
        }
        bbot.copy_from_slice(&reversed_frames(&yb, m));
    }
}

/// The factor of a symmetric positive definite block-pentadiagonal `A`
/// with dense blocks between frames (the rigid stage's normal equations,
/// whose frames couple through forward-kinematics Jacobians rather than
/// through multiples of the identity): `Aₜₜ`, `Uₜ = Aₜ₋₁,ₜ` and
/// `Vₜ = Aₜ₋₂,ₜ`, all `m×m` column-major.
///
/// The same LDLᵀ as [`Banded`], `Gₜ = Sₜ⁻¹`, with the lower factor's
/// blocks kept transposed: `Qₜ = Lₜ,ₜ₋₂ᵀ = Gₜ₋₂·Vₜ`, `Pₜ = Lₜ,ₜ₋₁ᵀ =
/// Gₜ₋₁·(Uₜ − Pₜ₋₁ᵀ·Vₜ)` and `Sₜ = Aₜₜ − Vₜᵀ·Qₜ − Pₜᵀ·Kₜ` with `Kₜ = Uₜ −
/// Pₜ₋₁ᵀ·Vₜ`: five gemms and one [`spd_inverse`] per frame, all in
/// matrixmultiply's kernels, into buffers reused by every factorisation.
pub struct BlockBanded {
    n: usize,
    m: usize,
    /// `Gₜ = Sₜ⁻¹`, frame-major.
    g: Vec<f64>,
    /// `Pₜ` (frame 0's unused).
    p: Vec<f64>,
    /// `Qₜ` (frames 0 and 1 unused).
    q: Vec<f64>,
    /// Scratch: the Schur complement, `Kₜ`, a transpose, [`spd_inverse`]'s.
    s: Vec<f64>,
    k: Vec<f64>,
    xt: Vec<f64>,
    x: Vec<f64>,
}

impl BlockBanded {
    /// Buffers for `n` frames of `m` unknowns.
    pub fn new(n: usize, m: usize) -> BlockBanded {
        BlockBanded {
            n,
            m,
            g: vec![0.0; n * m * m],
            p: vec![0.0; n * m * m],
            q: vec![0.0; n * m * m],
            s: vec![0.0; m * m],
            k: vec![0.0; m * m],
            xt: vec![0.0; m * m],
            x: vec![0.0; scratch_len(m)],
        }
    }

    /// Factors `A`; `diag(t, out)` writes `Aₜₜ` into `out` (at least its
    /// lower triangle); `up1` holds `Aₜ,ₜ₊₁` for `t < n−1` and `up2`
    /// `Aₜ,ₜ₊₂` for `t < n−2`, frame-major. `None` when `A` is not
    /// positive definite.
    pub fn factor(
        &mut self,
        diag: impl Fn(usize, &mut [f64]),
        up1: &[f64],
        up2: &[f64],
    ) -> Option<()> {
        let (n, m) = (self.n, self.m);
        let mm = m * m;
        for t in 0..n {
            diag(t, &mut self.s);
            if t >= 2 {
                let v = &up2[(t - 2) * mm..(t - 1) * mm];
                let qt = &mut self.q[t * mm..(t + 1) * mm];
                let g2 = &self.g[(t - 2) * mm..(t - 1) * mm];
                view_mut(qt, m).gemm(1.0, &view(g2, m), &view(v, m), 0.0);
                // Transposes copied, not viewed (the note on `Banded::xt`).
                view(v, m).transpose_to(&mut view_mut(&mut self.xt, m));
                view_mut(&mut self.s, m).gemm(-1.0, &view(&self.xt, m), &view(qt, m), 1.0);
            }
            if t >= 1 {
                self.k.copy_from_slice(&up1[(t - 1) * mm..t * mm]);
                let (before, from_t) = self.p.split_at_mut(t * mm);
                if t >= 2 {
                    let p1 = &before[(t - 1) * mm..];
                    view(p1, m).transpose_to(&mut view_mut(&mut self.xt, m));
                    let v = &up2[(t - 2) * mm..(t - 1) * mm];
                    view_mut(&mut self.k, m).gemm(-1.0, &view(&self.xt, m), &view(v, m), 1.0);
                }
                let pt = &mut from_t[..mm];
                let g1 = &self.g[(t - 1) * mm..t * mm];
                view_mut(pt, m).gemm(1.0, &view(g1, m), &view(&self.k, m), 0.0);
                view(pt, m).transpose_to(&mut view_mut(&mut self.xt, m));
                view_mut(&mut self.s, m).gemm(-1.0, &view(&self.xt, m), &view(&self.k, m), 1.0);
            }
            let gt = &mut self.g[t * mm..(t + 1) * mm];
            gt.copy_from_slice(&self.s);
            if !spd_inverse(&mut view_mut(gt, m), &mut self.x) {
                return None;
            }
        }
        Some(())
    }

    /// Solves `A·x = b` with the last factorisation; `b` holds the
    /// right-hand side, frame-major, and receives `x`.
    pub fn solve(&mut self, b: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        let mm = m * m;
        let r = &mut self.k[..m];
        // Forward, L·y = b: yₜ = bₜ − Pₜᵀ·yₜ₋₁ − Qₜᵀ·yₜ₋₂.
        for t in 1..n {
            let (before, from_t) = b.split_at_mut(t * m);
            let mut yt = DVectorViewMut::from_slice(&mut from_t[..m], m);
            let y1 = DVectorView::from_slice(&before[(t - 1) * m..], m);
            yt.gemv_tr(-1.0, &view(&self.p[t * mm..(t + 1) * mm], m), &y1, 1.0);
            if t >= 2 {
                let y2 = DVectorView::from_slice(&before[(t - 2) * m..(t - 1) * m], m);
                yt.gemv_tr(-1.0, &view(&self.q[t * mm..(t + 1) * mm], m), &y2, 1.0);
            }
        }
        // Back, D·Lᵀ·x = y: xₜ = Gₜ·yₜ − Pₜ₊₁·xₜ₊₁ − Qₜ₊₂·xₜ₊₂.
        for t in (0..n).rev() {
            let (upto, after) = b.split_at_mut((t + 1) * m);
            let xt = &mut upto[t * m..];
            r.copy_from_slice(xt);
            let mut out = DVectorViewMut::from_slice(xt, m);
            out.gemv(
                1.0,
                &view(&self.g[t * mm..(t + 1) * mm], m),
                &DVectorView::from_slice(r, m),
                0.0,
            );
            if t + 1 < n {
                let x1 = DVectorView::from_slice(&after[..m], m);
                out.gemv(
                    -1.0,
                    &view(&self.p[(t + 1) * mm..(t + 2) * mm], m),
                    &x1,
                    1.0,
                );
            }
            if t + 2 < n {
                let x2 = DVectorView::from_slice(&after[m..2 * m], m);
                out.gemv(
                    -1.0,
                    &view(&self.q[(t + 2) * mm..(t + 3) * mm], m),
                    &x2,
                    1.0,
                );
            }
        }
    }
}

impl BlockBanded {
    /// The last two frames' block of `A⁻¹` (`n ≥ 2`), `2m×2m`, frame
    /// `n−2` first: `Gₙ₋₁`, `−Pₙ₋₁·Gₙ₋₁` and `Gₙ₋₂ + Pₙ₋₁·Gₙ₋₁·Pₙ₋₁ᵀ`
    /// (the trailing block of `L⁻¹` is `[[I, 0], [−Pₙ₋₁ᵀ, I]]`).
    fn tail_inverse(&self) -> DMatrix<f64> {
        let (n, m) = (self.n, self.m);
        let mm = m * m;
        let g1 = view(&self.g[(n - 1) * mm..n * mm], m);
        let pl = view(&self.p[(n - 1) * mm..n * mm], m);
        let p01 = -(pl * g1);
        let p00 = view(&self.g[(n - 2) * mm..(n - 1) * mm], m) - &p01 * pl.transpose();
        let mut u = DMatrix::zeros(2 * m, 2 * m);
        u.view_mut((0, 0), (m, m)).copy_from(&p00);
        u.view_mut((0, m), (m, m)).copy_from(&p01);
        u.view_mut((m, 0), (m, m)).copy_from(&p01.transpose());
        u.view_mut((m, m), (m, m)).copy_from(&g1);
        u
    }
}

/// [`BlockBanded`] factored from both ends at once on two threads, as
/// [`BandSolver`] does for the soft refinement's band: frames `[0, p)`
/// forward, `[p+2, n)` backward (its couplings transposed), and the two
/// frames `p, p+1` that join them by the Schur complement `Z = A_MM −
/// Σ E·U·Eᵀ` over the halves (`U` a half's inverse on its two frames next
/// to the middle, `E` their couplings into it).
pub struct BlockBandSolver {
    n: usize,
    m: usize,
    p: usize,
    top: BlockBanded,
    bot: BlockBanded,
    /// The bottom half's couplings, reversed and transposed.
    up1b: Vec<f64>,
    up2b: Vec<f64>,
    /// `E` of each half (`2m×2m`; the top's columns frames `p−2, p−1`,
    /// the bottom's `p+3, p+2`) and `Z⁻¹`, frame `p` first.
    et: DMatrix<f64>,
    eb: DMatrix<f64>,
    zinv: Vec<f64>,
    scratch: Vec<f64>,
}

impl BlockBandSolver {
    /// Buffers for `n` frames of `m` unknowns.
    pub fn new(n: usize, m: usize) -> BlockBandSolver {
        let (p, nt, nb) = two_sided_split(n);
        BlockBandSolver {
            n,
            m,
            p,
            top: BlockBanded::new(nt, m),
            bot: BlockBanded::new(nb, m),
            up1b: vec![0.0; nb.saturating_sub(1) * m * m],
            up2b: vec![0.0; nb.saturating_sub(2) * m * m],
            et: DMatrix::zeros(2 * m, 2 * m),
            eb: DMatrix::zeros(2 * m, 2 * m),
            zinv: vec![0.0; 4 * m * m],
            scratch: vec![0.0; scratch_len(2 * m)],
        }
    }

    /// As [`BlockBanded::factor`]; `diag` may be called from either thread.
    pub fn factor(
        &mut self,
        diag: impl Fn(usize, &mut [f64]) + Sync,
        up1: &[f64],
        up2: &[f64],
    ) -> Option<()> {
        let (n, m, p) = (self.n, self.m, self.p);
        if self.bot.n == 0 {
            return self.top.factor(diag, up1, up2);
        }
        let mm = m * m;
        let nb = self.bot.n;
        let blk = |a: &[f64], t: usize| view(&a[t * mm..(t + 1) * mm], m).into_owned();
        // The bottom half's frame s is frame n−1−s.
        for s in 0..nb - 1 {
            let src = view(&up1[(n - 2 - s) * mm..(n - 1 - s) * mm], m);
            src.transpose_to(&mut view_mut(&mut self.up1b[s * mm..(s + 1) * mm], m));
        }
        for s in 0..nb - 2 {
            let src = view(&up2[(n - 3 - s) * mm..(n - 2 - s) * mm], m);
            src.transpose_to(&mut view_mut(&mut self.up2b[s * mm..(s + 1) * mm], m));
        }
        let (top, bot) = (&mut self.top, &mut self.bot);
        let (up1b, up2b) = (&self.up1b, &self.up2b);
        let diag = &diag;
        let (a, b) = rayon::join(
            || top.factor(diag, &up1[..(p - 1) * mm], &up2[..(p - 2) * mm]),
            || bot.factor(|s, out| diag(n - 1 - s, out), up1b, up2b),
        );
        a?;
        b?;
        // E: rows frames p, p+1; A_{i,j} for i > j is up(j)ᵀ.
        self.et.fill(0.0);
        self.et
            .view_mut((0, 0), (m, m))
            .tr_copy_from(&blk(up2, p - 2));
        self.et
            .view_mut((0, m), (m, m))
            .tr_copy_from(&blk(up1, p - 1));
        self.et
            .view_mut((m, m), (m, m))
            .tr_copy_from(&blk(up2, p - 1));
        self.eb.fill(0.0);
        self.eb.view_mut((0, m), (m, m)).copy_from(&blk(up2, p));
        self.eb.view_mut((m, 0), (m, m)).copy_from(&blk(up2, p + 1));
        self.eb.view_mut((m, m), (m, m)).copy_from(&blk(up1, p + 1));
        let mut z = DMatrix::zeros(2 * m, 2 * m);
        let mut d = vec![0.0; mm];
        for (at, t) in [(0, p), (m, p + 1)] {
            diag(t, &mut d);
            z.view_mut((at, at), (m, m)).copy_from(&view(&d, m));
        }
        z.view_mut((m, 0), (m, m)).tr_copy_from(&blk(up1, p));
        let ut = self.top.tail_inverse();
        let ub = self.bot.tail_inverse();
        z -= &self.et * ut * self.et.transpose() + &self.eb * ub * self.eb.transpose();
        self.zinv.copy_from_slice(z.as_slice());
        if !spd_inverse(&mut view_mut(&mut self.zinv, 2 * m), &mut self.scratch) {
            return None;
        }
        Some(())
    }

    /// Solves `A·x = b` with the last factorisation; `b` holds the
    /// right-hand side, frame-major, and receives `x`.
    pub fn solve(&mut self, b: &mut [f64]) {
        let (m, p) = (self.m, self.p);
        if self.bot.n == 0 {
            return self.top.solve(b);
        }
        let nb = self.bot.n;
        let (bt, rest) = b.split_at_mut(p * m);
        let (bm, bbot) = rest.split_at_mut(2 * m);
        // The bottom half's right-hand side in its own (reversed) order.
        let mut yb = reversed_frames(bbot, m);
        let mut yt = bt.to_vec();
        let (top, bot) = (&mut self.top, &mut self.bot);
        rayon::join(|| top.solve(&mut yt), || bot.solve(&mut yb));
        // The halves' frames next to the middle: the top's p−2, p−1, the
        // bottom's p+3, p+2 (its last two, reversed).
        let tail_t = DVectorView::from_slice(&yt[(p - 2) * m..], 2 * m);
        let tail_b = DVectorView::from_slice(&yb[(nb - 2) * m..], 2 * m);
        let r = DVector::from_column_slice(bm) - &self.et * tail_t - &self.eb * tail_b;
        let xm = view(&self.zinv, 2 * m) * r;
        bm.copy_from_slice(xm.as_slice());
        // Each half: x = y − A_half⁻¹·(Eᵀ·x_M), Eᵀ·x_M on its two frames
        // next to the middle.
        let mut ct = vec![0.0; p * m];
        let mut cb = vec![0.0; nb * m];
        ct[(p - 2) * m..].copy_from_slice(self.et.tr_mul(&xm).as_slice());
        cb[(nb - 2) * m..].copy_from_slice(self.eb.tr_mul(&xm).as_slice());
        let (top, bot) = (&mut self.top, &mut self.bot);
        rayon::join(|| top.solve(&mut ct), || bot.solve(&mut cb));
        for (x, (y, c)) in bt.iter_mut().zip(yt.iter().zip(&ct)) {
            *x = y - c;
        }
        for (y, c) in yb.iter_mut().zip(&cb) {
            *y -= c;
        }
        bbot.copy_from_slice(&reversed_frames(&yb, m));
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
        for (n, m) in [
            (7usize, 4usize),
            (6, 9),
            (2, 9),
            (1, 3),
            (5, 13),
            (4, 48),
            (16, 5),
            (23, 13),
            (20, 24),
        ] {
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
            // And from both ends (two-sided from TWO_SIDED_MIN frames).
            let mut x2 = rhs.clone();
            let mut f2 = BandSolver::new(n, m);
            f2.factor(&o1, &o2, |t, out| out.copy_from_slice(diag[t].as_slice()))
                .unwrap();
            f2.solve(&mut x2);
            let want = dense.lu().solve(&nalgebra::DVector::from_vec(rhs)).unwrap();
            for (how, got) in [("one sweep", &x), ("two-sided", &x2)] {
                for (i, (g, w)) in got.iter().zip(want.iter()).enumerate() {
                    assert!((g - w).abs() < 1e-10, "{how}, n {n} m {m}, {i}: {g} vs {w}");
                }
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
        // Two-sided, 20 frames: couplings 0.9 make the Toeplitz band
        // indefinite (its least eigenvalue is 1 − 1.8·cos(π/21) < 0);
        // 0.3 and 0.1 keep it above 1 − 0.6 − 0.2.
        let n = 20;
        let mut f = BandSolver::new(n, m);
        let eye = |_: usize, out: &mut [f64]| out.copy_from_slice(&[1.0, 0.0, 0.0, 1.0]);
        assert!(f
            .factor(&vec![0.9; n - 1], &vec![0.0; n - 2], eye)
            .is_none());
        assert!(f
            .factor(&vec![0.3; n - 1], &vec![0.1; n - 2], eye)
            .is_some());
    }

    #[test]
    fn dense_blocks_match_a_dense_solve() {
        // m = 4, 5 take nalgebra's small-matrix loops, 27 (the rigid
        // stage's) matrixmultiply's kernels; n = 1 and 2 have no or one
        // coupling; 16 and 21 are factored from both ends.
        for (n, m) in [(6usize, 5usize), (1, 4), (2, 3), (9, 27), (16, 4), (21, 27)] {
            // A fixed, irregular fill: sin of distinct arguments.
            let fill = |t: usize, k: usize| {
                move |i: usize, j: usize| ((1 + t * 31 + k * 7 + i * 5 + j * 3) as f64).sin() * 0.5
            };
            let diag: Vec<DMatrix<f64>> = (0..n)
                .map(|t| {
                    let a = DMatrix::from_fn(m, m, fill(t, 0));
                    &a * a.transpose() + DMatrix::identity(m, m) * (2.5 * m as f64)
                })
                .collect();
            let up1: Vec<DMatrix<f64>> = (0..n.saturating_sub(1))
                .map(|t| DMatrix::from_fn(m, m, fill(t, 1)))
                .collect();
            let up2: Vec<DMatrix<f64>> = (0..n.saturating_sub(2))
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
            let flat = |v: &[DMatrix<f64>]| -> Vec<f64> {
                v.iter().flat_map(|b| b.iter().copied()).collect()
            };
            let mut f = BlockBanded::new(n, m);
            // Only the lower triangle of a diagonal block is to be read.
            let lower = |t: usize, out: &mut [f64]| {
                for (jc, col) in out.chunks_exact_mut(m).enumerate() {
                    for (i, v) in col.iter_mut().enumerate() {
                        *v = if i >= jc { diag[t][(i, jc)] } else { f64::NAN };
                    }
                }
            };
            f.factor(lower, &flat(&up1), &flat(&up2)).unwrap();
            // And from both ends (two-sided from TWO_SIDED_MIN frames).
            let mut f2 = BlockBandSolver::new(n, m);
            f2.factor(lower, &flat(&up1), &flat(&up2)).unwrap();
            // Solved twice: the factor is reused.
            for (scale, two) in [(1.0, false), (-2.0, false), (1.0, true), (-2.0, true)] {
                let mut x: Vec<f64> = rhs.iter().map(|v| v * scale).collect();
                if two {
                    f2.solve(&mut x);
                } else {
                    f.solve(&mut x);
                }
                let want = dense
                    .clone()
                    .lu()
                    .solve(&nalgebra::DVector::from_vec(rhs.clone()))
                    .unwrap();
                for i in 0..n * m {
                    let w = want[i] * scale;
                    assert!(
                        (x[i] - w).abs() < 1e-10,
                        "n {n} m {m}, {i}: {} vs {w}",
                        x[i]
                    );
                }
            }
        }
    }

    #[test]
    fn dense_blocks_refuse_an_indefinite_matrix() {
        // Two frames of I coupled by 1.1·I: eigenvalues 1 ± 1.1.
        let mut f = BlockBanded::new(2, 2);
        let eye = |_: usize, out: &mut [f64]| out.copy_from_slice(&[1.0, 0.0, 0.0, 1.0]);
        assert!(f.factor(eye, &[1.1, 0.0, 0.0, 1.1], &[]).is_none());
        assert!(f.factor(eye, &[0.9, 0.0, 0.0, 0.9], &[]).is_some());
    }
}
