//! Small numerical helpers shared by the segmentation methods: a seeded
//! random generator, running covariances with their eigen-decomposition
//! (nalgebra's `SymmetricEigen`), and k-means.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// SplitMix64: a tiny seeded generator, enough for k-means++ and restarts;
/// the same seed gives the same numbers on every platform.
pub(crate) struct Rng(u64);

impl Rng {
    pub(crate) fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `0..n` (`n > 0`).
    pub(crate) fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
}

/// Sums of the rows and their outer products, for the mean and covariance
/// of a growing set of rows.
pub(crate) struct Moments {
    n: usize,
    s1: DVector<f64>,
    s2: DMatrix<f64>,
}

impl Moments {
    pub(crate) fn new(dim: usize) -> Moments {
        Moments {
            n: 0,
            s1: DVector::zeros(dim),
            s2: DMatrix::zeros(dim, dim),
        }
    }

    pub(crate) fn add(&mut self, row: &[f64]) {
        self.n += 1;
        let d = row.len();
        for i in 0..d {
            self.s1[i] += row[i];
            for j in 0..=i {
                self.s2[(i, j)] += row[i] * row[j];
            }
        }
    }

    pub(crate) fn count(&self) -> usize {
        self.n
    }

    pub(crate) fn mean(&self) -> DVector<f64> {
        &self.s1 / self.n.max(1) as f64
    }

    /// The (biased) covariance, symmetric.
    pub(crate) fn covariance(&self) -> DMatrix<f64> {
        let n = self.n.max(1) as f64;
        let mu = self.mean();
        let d = mu.len();
        let mut c = DMatrix::zeros(d, d);
        for i in 0..d {
            for j in 0..=i {
                let v = self.s2[(i, j)] / n - mu[i] * mu[j];
                c[(i, j)] = v;
                c[(j, i)] = v;
            }
        }
        c
    }
}

/// Eigenvalues (descending, negatives clamped to 0) and matching unit
/// eigenvectors (columns) of a symmetric matrix.
pub(crate) fn eigen_desc(m: DMatrix<f64>) -> (Vec<f64>, DMatrix<f64>) {
    let e = SymmetricEigen::new(m);
    let mut order: Vec<usize> = (0..e.eigenvalues.len()).collect();
    order.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
    let values = order.iter().map(|&i| e.eigenvalues[i].max(0.0)).collect();
    let vectors = DMatrix::from_fn(e.eigenvectors.nrows(), order.len(), |r, c| {
        e.eigenvectors[(r, order[c])]
    });
    (values, vectors)
}

/// Eigenvalues only, descending, negatives clamped to 0.
pub(crate) fn eigenvalues_desc(m: DMatrix<f64>) -> Vec<f64> {
    let mut v: Vec<f64> = m
        .symmetric_eigenvalues()
        .iter()
        .map(|x| x.max(0.0))
        .collect();
    v.sort_by(|a, b| b.total_cmp(a));
    v
}

/// The smallest `r ≥ 1` whose leading eigenvalues hold a fraction `tau` of
/// the total (all of them when the total is 0).
pub(crate) fn rank_for_energy(values: &[f64], tau: f64) -> usize {
    let total: f64 = values.iter().sum();
    if total <= 0.0 {
        return 1.min(values.len());
    }
    let mut acc = 0.0;
    for (i, v) in values.iter().enumerate() {
        acc += v;
        if acc >= tau * total {
            return i + 1;
        }
    }
    values.len()
}

fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Result of [`kmeans`].
pub(crate) struct KMeans {
    pub(crate) labels: Vec<usize>,
    pub(crate) inertia: f64,
}

/// k-means on `points` (rows of `dim`): k-means++ seeding, `restarts` runs
/// of at most `iters` Lloyd iterations each, the lowest inertia kept.
/// Deterministic for a seed.
pub(crate) fn kmeans(
    points: &[f64],
    dim: usize,
    k: usize,
    seed: u64,
    restarts: usize,
    iters: usize,
) -> KMeans {
    let n = points.len() / dim;
    let k = k.clamp(1, n.max(1));
    let row = |i: usize| &points[i * dim..(i + 1) * dim];
    let mut rng = Rng::new(seed);
    let mut best: Option<KMeans> = None;
    for _ in 0..restarts.max(1) {
        // k-means++ seeding.
        let mut centres = Vec::with_capacity(k * dim);
        centres.extend_from_slice(row(rng.below(n)));
        let mut d2: Vec<f64> = (0..n).map(|i| sq_dist(row(i), &centres[..dim])).collect();
        for _ in 1..k {
            let total: f64 = d2.iter().sum();
            let pick = if total > 0.0 {
                let mut target = rng.uniform() * total;
                let mut chosen = n - 1;
                for (i, &d) in d2.iter().enumerate() {
                    if target < d {
                        chosen = i;
                        break;
                    }
                    target -= d;
                }
                chosen
            } else {
                rng.below(n)
            };
            let c = row(pick).to_vec();
            for (i, d) in d2.iter_mut().enumerate() {
                *d = d.min(sq_dist(row(i), &c));
            }
            centres.extend_from_slice(&c);
        }
        let mut labels = vec![0usize; n];
        let mut inertia = f64::INFINITY;
        for it in 0..iters.max(1) {
            let mut changed = it == 0;
            inertia = 0.0;
            for (i, label) in labels.iter_mut().enumerate() {
                let (mut bl, mut bd) = (0, f64::INFINITY);
                for c in 0..k {
                    let d = sq_dist(row(i), &centres[c * dim..(c + 1) * dim]);
                    if d < bd {
                        bd = d;
                        bl = c;
                    }
                }
                if *label != bl {
                    *label = bl;
                    changed = true;
                }
                inertia += bd;
            }
            if !changed {
                break;
            }
            let mut sums = vec![0.0; k * dim];
            let mut counts = vec![0usize; k];
            for (i, &l) in labels.iter().enumerate() {
                counts[l] += 1;
                for (s, v) in sums[l * dim..(l + 1) * dim].iter_mut().zip(row(i)) {
                    *s += v;
                }
            }
            for c in 0..k {
                if counts[c] > 0 {
                    for d in 0..dim {
                        centres[c * dim + d] = sums[c * dim + d] / counts[c] as f64;
                    }
                }
            }
        }
        if best.as_ref().is_none_or(|b| inertia < b.inertia) {
            best = Some(KMeans { labels, inertia });
        }
    }
    best.unwrap_or(KMeans {
        labels: vec![0; n],
        inertia: 0.0,
    })
}
