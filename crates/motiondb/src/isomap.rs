//! ISOMAP (Tenenbaum et al. 2000, book ref. [11]; book §6.1.2.3, spec 06
//! §1.4): a k-nearest-neighbour graph, geodesic distances by Dijkstra from
//! every node, classical MDS of them by nalgebra's `SymmetricEigen`.

use crate::linalg::eigen_desc;
use nalgebra::DMatrix;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A heap entry ordered by smallest distance first.
#[derive(PartialEq)]
struct Entry(f64, usize);

impl Eq for Entry {}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

/// Symmetrised k-NN graph of `points` (rows of `dim`), as adjacency lists of
/// (neighbour, Euclidean length). If it is not connected, the edges between
/// temporally adjacent rows are added [spec 06 §1.4 step 2].
pub(crate) fn knn_graph(points: &[f64], dim: usize, k: usize) -> Vec<Vec<(usize, f64)>> {
    let n = points.len() / dim;
    let row = |i: usize| &points[i * dim..(i + 1) * dim];
    let mut adj: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    let mut cand: Vec<(f64, usize)> = Vec::with_capacity(n);
    for i in 0..n {
        cand.clear();
        for j in 0..n {
            if j != i {
                let d: f64 = row(i)
                    .iter()
                    .zip(row(j))
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                cand.push((d, j));
            }
        }
        let kk = k.min(cand.len());
        if kk == 0 {
            continue;
        }
        cand.select_nth_unstable_by(kk - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(d, j) in &cand[..kk] {
            let d = d.sqrt();
            adj[i].push((j, d));
            adj[j].push((i, d));
        }
    }
    for list in &mut adj {
        list.sort_by_key(|a| a.0);
        list.dedup_by(|a, b| a.0 == b.0);
    }
    if !connected(&adj) {
        for i in 1..n {
            let d = row(i)
                .iter()
                .zip(row(i - 1))
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            adj[i].push((i - 1, d));
            adj[i - 1].push((i, d));
        }
    }
    adj
}

fn connected(adj: &[Vec<(usize, f64)>]) -> bool {
    if adj.is_empty() {
        return true;
    }
    let mut seen = vec![false; adj.len()];
    let mut stack = vec![0];
    seen[0] = true;
    let mut count = 1;
    while let Some(i) = stack.pop() {
        for &(j, _) in &adj[i] {
            if !seen[j] {
                seen[j] = true;
                count += 1;
                stack.push(j);
            }
        }
    }
    count == adj.len()
}

/// Shortest-path lengths from `source` to every node (binary-heap Dijkstra),
/// into `dist`.
pub(crate) fn dijkstra(adj: &[Vec<(usize, f64)>], source: usize, dist: &mut [f64]) {
    dist.fill(f64::INFINITY);
    dist[source] = 0.0;
    let mut heap = BinaryHeap::new();
    heap.push(Entry(0.0, source));
    while let Some(Entry(d, i)) = heap.pop() {
        if d > dist[i] {
            continue;
        }
        for &(j, w) in &adj[i] {
            let nd = d + w;
            if nd < dist[j] {
                dist[j] = nd;
                heap.push(Entry(nd, j));
            }
        }
    }
}

/// ISOMAP embedding of `points` (rows of `dim`) into `out_dim` dimensions
/// with a `k`-NN graph: rows of `out_dim` values, `Y = V Λ^{1/2}`.
pub(crate) fn isomap(points: &[f64], dim: usize, k: usize, out_dim: usize) -> Vec<f64> {
    let n = points.len() / dim;
    if n == 0 {
        return Vec::new();
    }
    let adj = knn_graph(points, dim, k);
    // Squared geodesic distances.
    let mut d2 = DMatrix::<f64>::zeros(n, n);
    let mut dist = vec![0.0; n];
    for s in 0..n {
        dijkstra(&adj, s, &mut dist);
        for (t, &d) in dist.iter().enumerate() {
            // The graph is connected; guard anyway.
            let d = if d.is_finite() { d } else { 0.0 };
            d2[(s, t)] = d * d;
        }
    }
    // Symmetrise (Dijkstra is exact, so only rounding differs).
    let d2 = (&d2 + d2.transpose()) * 0.5;
    // B = −½ H D² H by row, column and grand means.
    let row_mean: Vec<f64> = (0..n).map(|i| d2.row(i).sum() / n as f64).collect();
    let grand = row_mean.iter().sum::<f64>() / n as f64;
    let b = DMatrix::from_fn(n, n, |i, j| {
        -0.5 * (d2[(i, j)] - row_mean[i] - row_mean[j] + grand)
    });
    let (values, vectors) = eigen_desc(b);
    let m = out_dim.min(n);
    let mut y = vec![0.0; n * out_dim];
    for c in 0..m {
        let s = values[c].sqrt();
        for i in 0..n {
            y[i * out_dim + c] = vectors[(i, c)] * s;
        }
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spearman rank correlation.
    fn spearman(a: &[f64], b: &[f64]) -> f64 {
        fn ranks(v: &[f64]) -> Vec<f64> {
            let mut idx: Vec<usize> = (0..v.len()).collect();
            idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
            let mut r = vec![0.0; v.len()];
            for (rank, &i) in idx.iter().enumerate() {
                r[i] = rank as f64;
            }
            r
        }
        let (ra, rb) = (ranks(a), ranks(b));
        let n = a.len() as f64;
        let ma = ra.iter().sum::<f64>() / n;
        let mb = rb.iter().sum::<f64>() / n;
        let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let va: f64 = ra.iter().map(|x| (x - ma) * (x - ma)).sum();
        let vb: f64 = rb.iter().map(|y| (y - mb) * (y - mb)).sum();
        cov / (va * vb).sqrt()
    }

    /// Spec 06 §1.9 S2: a Swiss roll unrolls; embedding distances rank like
    /// the intrinsic ones (ρ ≥ 0.95).
    #[test]
    fn swiss_roll_unrolls() {
        let mut rng = crate::linalg::Rng::new(7);
        let n = 1000;
        let mut pts = Vec::new();
        let mut intrinsic = Vec::new();
        for _ in 0..n {
            let t = 1.5 * std::f64::consts::PI * (1.0 + 2.0 * rng.uniform());
            let h = 20.0 * rng.uniform();
            pts.extend_from_slice(&[t * t.cos(), h, t * t.sin()]);
            // Arc length of the spiral r = t: ½(t√(1+t²) + asinh t).
            let s = 0.5 * (t * (1.0 + t * t).sqrt() + t.asinh());
            intrinsic.push((s, h));
        }
        let y = isomap(&pts, 3, 10, 2);
        let (mut de, mut di) = (Vec::new(), Vec::new());
        for i in (0..n).step_by(5) {
            for j in (i + 1..n).step_by(7) {
                de.push(
                    ((y[2 * i] - y[2 * j]).powi(2) + (y[2 * i + 1] - y[2 * j + 1]).powi(2)).sqrt(),
                );
                let (a, b) = (intrinsic[i], intrinsic[j]);
                di.push(((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt());
            }
        }
        let rho = spearman(&de, &di);
        assert!(rho >= 0.95, "Spearman rho {rho}");
    }

    #[test]
    fn dijkstra_on_a_path() {
        let adj = vec![vec![(1, 1.0)], vec![(0, 1.0), (2, 2.0)], vec![(1, 2.0)]];
        let mut d = vec![0.0; 3];
        dijkstra(&adj, 0, &mut d);
        assert_eq!(d, vec![0.0, 1.0, 3.0]);
    }
}
