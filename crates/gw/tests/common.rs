//! Shared helpers for the GW integration tests.
#![allow(dead_code)]

use faer::Mat;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

pub fn rng(seed: u64) -> SmallRng {
    SmallRng::seed_from_u64(seed)
}

pub fn points(rng: &mut SmallRng, n: usize, dim: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|_| (0..dim).map(|_| rng.random::<f64>()).collect())
        .collect()
}

/// Euclidean distance matrix normalized by its maximum.
pub fn dist(p: &[Vec<f64>]) -> Mat<f64> {
    let n = p.len();
    let mut d = Mat::from_fn(n, n, |i, j| {
        p[i].iter()
            .zip(&p[j])
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt()
    });
    let m = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| d[(i, j)])
        .fold(0.0, f64::max);
    for j in 0..n {
        for i in 0..n {
            d[(i, j)] /= m;
        }
    }
    d
}

pub fn uniform(n: usize) -> Vec<f64> {
    vec![1.0 / n as f64; n]
}

pub fn random_measure(rng: &mut SmallRng, n: usize) -> Vec<f64> {
    let v: Vec<f64> = (0..n).map(|_| 0.5 + rng.random::<f64>()).collect();
    let s: f64 = v.iter().sum();
    v.iter().map(|x| x / s).collect()
}

pub fn random_mat(rng: &mut SmallRng, r: usize, c: usize, lo: f64, hi: f64) -> Mat<f64> {
    Mat::from_fn(r, c, |_, _| lo + (hi - lo) * rng.random::<f64>())
}
