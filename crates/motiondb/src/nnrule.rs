//! Nearest-neighbour-rule dynamic clustering (book §6.3.2, eqs. 6-6…6-9;
//! spec 06 §3.5): the number of clusters comes out of the data.

/// Clusters `n` samples under the symmetric distance matrix `delta`
/// (`n × n`, row-major). Returns each sample's cluster, numbered by first
/// appearance; no cluster is a singleton unless `n == 1`.
///
/// 1. `M_ij` is the rank of `j` among `i`'s neighbours (1 = nearest; ties by
///    index), and the NN value `L_ij = M_ij + M_ji − 2` (`L_ii = 2n`).
/// 2. Each sample links to its minimum-`L` partner (ties: smaller Δ, then
///    smaller index); the connected components are the first clusters, and
///    `α_max` of a cluster is the largest `L` over its links.
/// 3. For each cluster `i`, `γ_i` is the smallest `L` between a member and a
///    sample of another cluster `k`; the pair merges when `γ_i ≤ α_imax` or
///    `γ_i ≤ α_kmax` (eq. 6-8's non-negative cases), the new `α_max` being
///    `max(α_imax, α_kmax, γ_i)`. The mergeable pair of smallest `γ` merges
///    first, then everything is recomputed, until nothing merges.
pub fn nn_rule_clusters(n: usize, delta: &[f64]) -> Vec<usize> {
    assert_eq!(delta.len(), n * n, "distance matrix of {n} samples");
    if n <= 2 {
        return vec![0; n];
    }
    // Ranks: rank[i*n + j] = position of j in i's neighbour order, from 1.
    let mut rank = vec![0usize; n * n];
    let mut order: Vec<usize> = Vec::with_capacity(n);
    for i in 0..n {
        order.clear();
        order.extend((0..n).filter(|&j| j != i));
        order.sort_by(|&a, &b| {
            delta[i * n + a]
                .total_cmp(&delta[i * n + b])
                .then(a.cmp(&b))
        });
        for (r, &j) in order.iter().enumerate() {
            rank[i * n + j] = r + 1;
        }
    }
    let l = |i: usize, j: usize| -> usize {
        if i == j {
            2 * n
        } else {
            rank[i * n + j] + rank[j * n + i] - 2
        }
    };
    // Links and their components (union-find).
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut links = Vec::with_capacity(n);
    for i in 0..n {
        let j = (0..n)
            .filter(|&j| j != i)
            .min_by(|&a, &b| {
                l(i, a)
                    .cmp(&l(i, b))
                    .then(delta[i * n + a].total_cmp(&delta[i * n + b]))
                    .then(a.cmp(&b))
            })
            .expect("n > 2");
        links.push((i, j, l(i, j)));
        let (ri, rj) = (find(&mut parent, i), find(&mut parent, j));
        if ri != rj {
            parent[ri.max(rj)] = ri.min(rj);
        }
    }
    let mut label: Vec<usize> = (0..n).map(|i| find(&mut parent, i)).collect();
    let mut alpha_max = vec![0usize; n];
    for &(i, _, cost) in &links {
        let c = label[i];
        alpha_max[c] = alpha_max[c].max(cost);
    }
    loop {
        let roots: Vec<usize> = {
            let mut r: Vec<usize> = label.clone();
            r.sort_unstable();
            r.dedup();
            r
        };
        if roots.len() < 2 {
            break;
        }
        // γ_i and its partner for every cluster.
        let mut best: Option<(usize, usize, usize)> = None; // (γ, i, k)
        for &ci in &roots {
            let mut gamma: Option<(usize, usize)> = None;
            for a in (0..n).filter(|&a| label[a] == ci) {
                for b in (0..n).filter(|&b| label[b] != ci) {
                    let v = l(a, b);
                    let cand = (v, label[b]);
                    if gamma.is_none_or(|g| cand < g) {
                        gamma = Some(cand);
                    }
                }
            }
            let (g, ck) = gamma.expect("two clusters");
            if g <= alpha_max[ci] || g <= alpha_max[ck] {
                let cand = (g, ci.min(ck), ci.max(ck));
                if best.is_none_or(|b| cand < b) {
                    best = Some(cand);
                }
            }
        }
        let Some((g, keep, gone)) = best else { break };
        let a = alpha_max[keep].max(alpha_max[gone]).max(g);
        for x in label.iter_mut() {
            if *x == gone {
                *x = keep;
            }
        }
        alpha_max[keep] = a;
    }
    // Renumber by first appearance.
    let mut names: Vec<Option<usize>> = vec![None; n];
    let mut next = 0;
    label
        .iter()
        .map(|&c| {
            *names[c].get_or_insert_with(|| {
                next += 1;
                next - 1
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blobs() -> Vec<[f64; 2]> {
        // Three separated 2-D Gaussian blobs (σ = 1, centres 10 apart) of 20
        // points each, from a fixed seed.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = move || {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let centres = [[0.0, 0.0], [10.0, 0.0], [5.0, 9.0]];
        let mut pts = Vec::new();
        for c in centres {
            for _ in 0..20 {
                let (u, v) = (uniform().max(1e-12), uniform());
                let r = (-2.0 * u.ln()).sqrt();
                let a = std::f64::consts::TAU * v;
                pts.push([c[0] + r * a.cos(), c[1] + r * a.sin()]);
            }
        }
        pts
    }

    fn matrix(pts: &[[f64; 2]]) -> Vec<f64> {
        let n = pts.len();
        let mut d = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                d[i * n + j] =
                    ((pts[i][0] - pts[j][0]).powi(2) + (pts[i][1] - pts[j][1]).powi(2)).sqrt();
            }
        }
        d
    }

    #[test]
    fn three_blobs_give_three_clusters_without_singletons() {
        let pts = blobs();
        let c = nn_rule_clusters(pts.len(), &matrix(&pts));
        for b in 0..3 {
            let first = c[b * 20];
            assert!(c[b * 20..(b + 1) * 20].iter().all(|&x| x == first), "{c:?}");
        }
        assert_eq!(c.iter().max(), Some(&2), "{c:?}");
        for k in 0..3 {
            assert!(c.iter().filter(|&&x| x == k).count() >= 2);
        }
    }

    #[test]
    fn permuting_the_inputs_keeps_the_partition() {
        let pts = blobs();
        let perm: Vec<usize> = (0..pts.len()).map(|i| (i * 37 + 11) % pts.len()).collect();
        let shuffled: Vec<[f64; 2]> = perm.iter().map(|&i| pts[i]).collect();
        let a = nn_rule_clusters(pts.len(), &matrix(&pts));
        let b = nn_rule_clusters(pts.len(), &matrix(&shuffled));
        for x in 0..pts.len() {
            for y in 0..pts.len() {
                let same_a = a[perm[x]] == a[perm[y]];
                assert_eq!(same_a, b[x] == b[y]);
            }
        }
    }
}
