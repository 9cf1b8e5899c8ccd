//! Surface sampling: area-weighted random points and farthest-point sampling.
//!
//! Farthest-point sampling (FPS) picks landmarks for the geodesic Voronoi initialization of RHM
//! (thesis §3.3) and the sample sets of Gromov–Wasserstein (§5.2); the geodesic variant updates
//! the distance-to-set field incrementally with fast marching started at each new sample, so
//! each step only marches through the region the new sample takes over.

use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

use crate::geodesic::FastMarching;
use crate::map::SurfacePoint;
use crate::trimesh::{TriMesh, dist};

/// `n` points uniformly distributed with respect to surface area: a face is drawn with
/// probability proportional to its area, then a uniform point in it
/// (b = (1 − √r₁, √r₁ (1 − r₂), √r₁ r₂)). Deterministic for a given `seed` (SmallRng).
pub fn random_points_area_weighted(mesh: &TriMesh, n: usize, seed: u64) -> Vec<SurfacePoint> {
    let areas = mesh.face_areas();
    let mut cdf = Vec::with_capacity(areas.len());
    let mut acc = 0.0;
    for &a in areas {
        acc += a;
        cdf.push(acc);
    }
    let total = acc;
    let mut rng = SmallRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let x = rng.random::<f64>() * total;
            let f = cdf.partition_point(|&c| c <= x).min(areas.len() - 1);
            let r1: f64 = rng.random::<f64>().sqrt();
            let r2: f64 = rng.random();
            SurfacePoint::new(f as u32, [1.0 - r1, r1 * (1.0 - r2), r1 * r2])
        })
        .collect()
}

/// Distance used by farthest-point sampling.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SamplingMetric {
    /// Geodesic distance (fast marching, updated incrementally).
    Geodesic,
    /// Euclidean distance in R³.
    Euclidean,
}

/// Farthest-point sampling of `n` vertices starting at `first`: each new sample is the vertex
/// farthest from the samples chosen so far (ties: lowest index; unreachable vertices, i.e. other
/// connected components, count as infinitely far). Returns `min(n, #V)` distinct vertices, fewer
/// if all remaining vertices coincide with a sample.
///
/// # Panics
/// When `first` is not a vertex of `mesh`.
#[track_caller]
pub fn farthest_point_sampling(
    mesh: &TriMesh,
    n: usize,
    first: u32,
    metric: SamplingMetric,
) -> Vec<u32> {
    let nv = mesh.n_vertices();
    assert!(
        (first as usize) < nv,
        "farthest_point_sampling: first vertex {first} but the mesh has {nv} vertices"
    );
    let n = n.min(nv);
    let mut out = Vec::with_capacity(n);
    if n == 0 {
        return out;
    }
    let mut d = vec![f64::INFINITY; nv];
    let fm = match metric {
        SamplingMetric::Geodesic => Some(FastMarching::new(mesh)),
        SamplingMetric::Euclidean => None,
    };
    let v = mesh.vertices();
    let mut next = first;
    loop {
        out.push(next);
        match &fm {
            Some(fm) => fm.add_source(&mut d, next),
            None => {
                let p = v[next as usize];
                for (x, q) in d.iter_mut().zip(v) {
                    *x = x.min(dist(p, *q));
                }
            }
        }
        d[next as usize] = 0.0;
        if out.len() == n {
            break;
        }
        let mut best = 0usize;
        for i in 1..nv {
            if d[i] > d[best] {
                best = i;
            }
        }
        if d[best] <= 0.0 {
            break;
        }
        next = best as u32;
    }
    out
}
