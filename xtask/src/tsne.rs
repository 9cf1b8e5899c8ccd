//! Exact t-SNE (van der Maaten & Hinton 2008) for the small embeddings of the reproductions
//! (fig5.8: one point per shape, N ≈ 100): Gaussian input affinities calibrated to a
//! perplexity by bisection on each point's precision, Student-t output affinities, gradient
//! descent with early exaggeration, momentum and per-coordinate gains. O(N²) per iteration.

use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

/// Options of [`tsne`].
#[derive(Debug, Clone)]
pub struct TsneOptions {
    /// Perplexity (effective number of neighbours). Default 10.
    pub perplexity: f64,
    /// Gradient iterations. Default 1000.
    pub iterations: usize,
    /// Early exaggeration factor for the first `exaggeration_iters`. Default 12 / 250.
    pub exaggeration: f64,
    pub exaggeration_iters: usize,
    /// Learning rate. Default 100.
    pub learning_rate: f64,
    /// Seed of the initial layout.
    pub seed: u64,
}

impl Default for TsneOptions {
    fn default() -> Self {
        Self {
            perplexity: 10.0,
            iterations: 1000,
            exaggeration: 12.0,
            exaggeration_iters: 250,
            learning_rate: 100.0,
            seed: 0,
        }
    }
}

/// Conditional affinities p_{j|i} ∝ exp(−β d²_ij) of point `i` (row of squared distances),
/// with β found by bisection so that exp(H) equals the perplexity.
pub fn conditional_row(row: &[f64], i: usize, perplexity: f64) -> Vec<f64> {
    let n = row.len();
    let target = perplexity.ln();
    let dmin = (0..n)
        .filter(|&j| j != i)
        .map(|j| row[j])
        .fold(f64::INFINITY, f64::min);
    let weights = |beta: f64| -> (Vec<f64>, f64) {
        let mut w = vec![0.0; n];
        let (mut z, mut zd) = (0.0, 0.0);
        for j in 0..n {
            if j != i {
                w[j] = (-beta * (row[j] - dmin)).exp();
                z += w[j];
                zd += w[j] * (row[j] - dmin);
            }
        }
        w.iter_mut().for_each(|x| *x /= z);
        // Entropy H = ln Z + β E[d − dmin].
        (w, z.ln() + beta * zd / z)
    };
    let mean: f64 = row.iter().sum::<f64>() / (n - 1).max(1) as f64;
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    let mut beta = if mean > 0.0 { 1.0 / mean } else { 1.0 };
    for _ in 0..200 {
        let (_, h) = weights(beta);
        if (h - target).abs() < 1e-10 {
            break;
        }
        if h > target {
            lo = beta;
            beta = if hi.is_finite() {
                0.5 * (beta + hi)
            } else {
                2.0 * beta
            };
        } else {
            hi = beta;
            beta = 0.5 * (beta + lo);
        }
    }
    weights(beta).0
}

/// Symmetric input affinities P = (p_{j|i} + p_{i|j}) / 2N (row-major N × N, Σ = 1) from
/// squared distances.
pub fn affinities(d2: &[f64], n: usize, perplexity: f64) -> Vec<f64> {
    let mut p = vec![0.0; n * n];
    for i in 0..n {
        let r = conditional_row(&d2[i * n..(i + 1) * n], i, perplexity);
        p[i * n..(i + 1) * n].copy_from_slice(&r);
    }
    let mut s = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            s[i * n + j] = ((p[i * n + j] + p[j * n + i]) / (2.0 * n as f64)).max(1e-12);
        }
    }
    s
}

/// KL(P ‖ Q) of a layout.
pub fn kl_divergence(p: &[f64], y: &[[f64; 2]]) -> f64 {
    let n = y.len();
    let mut z = 0.0;
    for i in 0..n {
        for j in 0..n {
            if i != j {
                z += 1.0 / (1.0 + dist2(y[i], y[j]));
            }
        }
    }
    let mut kl = 0.0;
    for i in 0..n {
        for j in 0..n {
            if i != j {
                let q = (1.0 / (1.0 + dist2(y[i], y[j])) / z).max(1e-300);
                kl += p[i * n + j] * (p[i * n + j] / q).ln();
            }
        }
    }
    kl
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// 2-D t-SNE layout of N points given their squared distances (row-major N × N).
pub fn tsne(d2: &[f64], n: usize, o: &TsneOptions) -> Vec<[f64; 2]> {
    assert_eq!(d2.len(), n * n, "t-SNE: distance matrix is not N x N");
    let p = affinities(d2, n, o.perplexity.min((n as f64 - 1.0) / 3.0).max(1.0));
    let mut rng = SmallRng::seed_from_u64(o.seed);
    let mut y: Vec<[f64; 2]> = (0..n)
        .map(|_| {
            [
                1e-4 * (rng.random::<f64>() - 0.5),
                1e-4 * (rng.random::<f64>() - 0.5),
            ]
        })
        .collect();
    let mut vel = vec![[0.0f64; 2]; n];
    let mut gains = vec![[1.0f64; 2]; n];
    let mut num = vec![0.0; n * n];
    for it in 0..o.iterations {
        let ex = if it < o.exaggeration_iters {
            o.exaggeration
        } else {
            1.0
        };
        let momentum = if it < o.exaggeration_iters { 0.5 } else { 0.8 };
        let mut z = 0.0;
        for i in 0..n {
            for j in 0..n {
                let v = if i == j {
                    0.0
                } else {
                    1.0 / (1.0 + dist2(y[i], y[j]))
                };
                num[i * n + j] = v;
                z += v;
            }
        }
        for i in 0..n {
            let mut g = [0.0; 2];
            for j in 0..n {
                if i != j {
                    let w = (ex * p[i * n + j] - num[i * n + j] / z) * num[i * n + j];
                    g[0] += 4.0 * w * (y[i][0] - y[j][0]);
                    g[1] += 4.0 * w * (y[i][1] - y[j][1]);
                }
            }
            for c in 0..2 {
                // Delta-bar-delta gains: grow when the step keeps its direction.
                gains[i][c] = if (g[c] > 0.0) != (vel[i][c] > 0.0) {
                    gains[i][c] + 0.2
                } else {
                    (gains[i][c] * 0.8).max(0.01)
                };
                vel[i][c] = momentum * vel[i][c] - o.learning_rate * gains[i][c] * g[c];
            }
        }
        for i in 0..n {
            y[i][0] += vel[i][0];
            y[i][1] += vel[i][1];
        }
        // Keep the layout centred.
        let (mx, my) = y.iter().fold((0.0, 0.0), |(a, b), v| (a + v[0], b + v[1]));
        for v in &mut y {
            v[0] -= mx / n as f64;
            v[1] -= my / n as f64;
        }
    }
    y
}

/// Leave-one-out 1-nearest-neighbour class agreement under squared distances `d2`,
/// restricted to `queries` (each query's neighbour is searched among all other points).
pub fn one_nn_accuracy(d2: &[f64], n: usize, labels: &[usize], queries: &[usize]) -> f64 {
    let mut ok = 0usize;
    for &i in queries {
        let j = (0..n)
            .filter(|&j| j != i)
            .min_by(|&a, &b| d2[i * n + a].total_cmp(&d2[i * n + b]))
            .unwrap_or(i);
        ok += usize::from(labels[j] == labels[i]);
    }
    ok as f64 / queries.len().max(1) as f64
}

/// Squared Euclidean distances between the rows of a row-major `n × dim` array.
pub fn squared_distances(x: &[f64], n: usize, dim: usize) -> Vec<f64> {
    let mut d = vec![0.0; n * n];
    for i in 0..n {
        for j in i + 1..n {
            let s: f64 = (0..dim)
                .map(|c| (x[i * dim + c] - x[j * dim + c]).powi(2))
                .sum();
            d[i * n + j] = s;
            d[j * n + i] = s;
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three Gaussian clusters in 10-D, interleaved in index order.
    fn clusters(n_per: usize, sep: f64, seed: u64) -> (Vec<f64>, Vec<usize>) {
        let mut rng = SmallRng::seed_from_u64(seed);
        let dim = 10;
        let mut x = Vec::new();
        let mut lab = Vec::new();
        for i in 0..3 * n_per {
            let c = i % 3;
            for k in 0..dim {
                let centre = if k == c { sep } else { 0.0 };
                // Box-Muller normal.
                let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-12), rng.random());
                x.push(centre + (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos());
            }
            lab.push(c);
        }
        (x, lab)
    }

    #[test]
    fn affinities_have_the_requested_perplexity() {
        let (x, _) = clusters(10, 3.0, 1);
        let n = 30;
        let d2 = squared_distances(&x, n, 10);
        let perp = 7.0;
        for i in 0..n {
            let r = conditional_row(&d2[i * n..(i + 1) * n], i, perp);
            assert_eq!(r[i], 0.0);
            assert!((r.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let h: f64 = -r
                .iter()
                .filter(|&&x| x > 0.0)
                .map(|x| x * x.ln())
                .sum::<f64>();
            assert!(
                (h.exp() - perp).abs() < 1e-6,
                "row {i}: perplexity {}",
                h.exp()
            );
            // The nearest point gets more affinity than the farthest.
            let others = || (0..n).filter(move |&j| j != i);
            let near = others().min_by(|&a, &b| d2[i * n + a].total_cmp(&d2[i * n + b]));
            let far = others().max_by(|&a, &b| d2[i * n + a].total_cmp(&d2[i * n + b]));
            let (near, far) = (near.unwrap(), far.unwrap());
            assert!(r[near] > r[far]);
        }
        let p = affinities(&d2, n, perp);
        let total: f64 = p.iter().sum();
        assert!((total - 1.0).abs() < 1e-6, "sum {total}");
        for i in 0..n {
            for j in 0..n {
                assert!((p[i * n + j] - p[j * n + i]).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn separated_clusters_stay_separated_and_kl_drops() {
        let (x, lab) = clusters(15, 8.0, 2);
        let n = 45;
        let d2 = squared_distances(&x, n, 10);
        let o = TsneOptions::default();
        let y = tsne(&d2, n, &o);
        let flat: Vec<f64> = y.iter().flat_map(|v| [v[0], v[1]]).collect();
        let e2 = squared_distances(&flat, n, 2);
        let all: Vec<usize> = (0..n).collect();
        assert_eq!(one_nn_accuracy(&e2, n, &lab, &all), 1.0);
        // The optimized layout fits P far better than a random one of the same spread.
        let p = affinities(&d2, n, o.perplexity);
        let mut rng = SmallRng::seed_from_u64(5);
        let spread = y
            .iter()
            .map(|v| v[0].abs().max(v[1].abs()))
            .fold(0.0, f64::max);
        let rand_layout: Vec<[f64; 2]> = (0..n)
            .map(|_| {
                [
                    spread * (rng.random::<f64>() - 0.5),
                    spread * (rng.random::<f64>() - 0.5),
                ]
            })
            .collect();
        let (kl_opt, kl_rand) = (kl_divergence(&p, &y), kl_divergence(&p, &rand_layout));
        assert!(kl_opt < 0.5 * kl_rand, "KL {kl_opt} vs random {kl_rand}");
        // Shuffled labels: 1-NN agreement drops to about chance (1/3).
        let mut shuffled = lab.clone();
        for i in (1..n).rev() {
            shuffled.swap(i, rng.random_range(0..=i));
        }
        assert!(one_nn_accuracy(&e2, n, &shuffled, &all) < 0.6);
    }
}
