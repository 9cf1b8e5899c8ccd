//! "Shapes to images" preprocessing of §5.2.2: even point sampling (10n area-weighted random
//! samples clustered to n by k-means, the sample nearest each centroid), distances by Dijkstra
//! on the 5-nearest-neighbour graph with disconnected components joined, measures μ, and
//! max-normalization of D.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use faer::Mat;
use noniso_mesh::{SurfacePoint, TriMesh};
use rand::Rng;
use rand::SeedableRng;
use rand::rngs::SmallRng;
use rayon::prelude::*;

use crate::error::{GwError, Result};

/// Options of the §5.2.2 sampling and distance computation.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct SamplingOptions {
    /// Number of points n ("typically around 1000", §5.2.2). Default 1000.
    pub n: usize,
    /// Oversampling factor: 10n random samples are clustered to n (§5.2.2). Default 10.
    pub oversampling: usize,
    /// Lloyd iterations of the k-means clustering. Default 20.
    pub kmeans_iterations: usize,
    /// Neighbours per point of the Dijkstra graph (§5.2.2: 5). Default 5.
    pub knn: usize,
    /// Seed of the random sampling / k-means++ initialization. Default 0.
    pub seed: u64,
}

impl Default for SamplingOptions {
    fn default() -> Self {
        Self {
            n: 1000,
            oversampling: 10,
            kmeans_iterations: 20,
            knn: 5,
            seed: 0,
        }
    }
}

impl SamplingOptions {
    /// Default options with `n` points.
    pub fn with_n(n: usize) -> Self {
        Self {
            n,
            ..Self::default()
        }
    }
}

/// A shape prepared for the metric alignment layer.
#[derive(Debug, Clone)]
pub struct SampledShape {
    /// The n selected points on the surface.
    pub points: Vec<SurfacePoint>,
    /// Their positions.
    pub positions: Vec<[f64; 3]>,
    /// Pairwise graph-geodesic distances D (n × n), divided by their maximum.
    pub d: Mat<f64>,
    /// The maximum distance D was divided by (in mesh units).
    pub d_scale: f64,
    /// Measure μ, normalized to total mass 1: the surface area of each point's k-means cluster
    /// (each random sample stands for area/(10n)); see [`mesh_vertex_shape`] for the
    /// one-third-of-incident-faces measure on mesh vertices.
    pub mu: Vec<f64>,
}

fn d2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// k-means (k-means++ seeding, then Lloyd) of `pts`; returns (assignment, centroids).
pub fn kmeans(
    pts: &[[f64; 3]],
    k: usize,
    iterations: usize,
    rng: &mut SmallRng,
) -> (Vec<usize>, Vec<[f64; 3]>) {
    let m = pts.len();
    let k = k.min(m).max(1);
    let mut cent: Vec<[f64; 3]> = Vec::with_capacity(k);
    cent.push(pts[rng.random_range(0..m)]);
    let mut best: Vec<f64> = pts.iter().map(|p| d2(p, &cent[0])).collect();
    while cent.len() < k {
        let total: f64 = best.iter().sum();
        let next = if total > 0.0 {
            let t = rng.random::<f64>() * total;
            let mut acc = 0.0;
            let mut idx = m - 1;
            for (i, b) in best.iter().enumerate() {
                acc += b;
                if acc >= t {
                    idx = i;
                    break;
                }
            }
            idx
        } else {
            rng.random_range(0..m)
        };
        let c = pts[next];
        cent.push(c);
        best.par_iter_mut()
            .zip(pts.par_iter())
            .for_each(|(b, p)| *b = b.min(d2(p, &c)));
    }
    let mut assign = vec![0usize; m];
    for _ in 0..iterations.max(1) {
        assign
            .par_iter_mut()
            .zip(pts.par_iter())
            .for_each(|(a, p)| {
                let mut bi = 0;
                let mut bd = f64::INFINITY;
                for (j, c) in cent.iter().enumerate() {
                    let d = d2(p, c);
                    if d < bd {
                        bd = d;
                        bi = j;
                    }
                }
                *a = bi;
            });
        let mut sum = vec![[0.0f64; 3]; k];
        let mut cnt = vec![0usize; k];
        for (p, &a) in pts.iter().zip(&assign) {
            for c in 0..3 {
                sum[a][c] += p[c];
            }
            cnt[a] += 1;
        }
        let mut moved = false;
        for j in 0..k {
            if cnt[j] > 0 {
                let c = [
                    sum[j][0] / cnt[j] as f64,
                    sum[j][1] / cnt[j] as f64,
                    sum[j][2] / cnt[j] as f64,
                ];
                moved |= c != cent[j];
                cent[j] = c;
            }
        }
        if !moved {
            break;
        }
    }
    (assign, cent)
}

/// Even sampling of §5.2.2 and the distances / measure of the sampled points.
///
/// # Errors
/// [`GwError::TooFew`] if `n < 2` or the mesh has no area.
pub fn sample_shape(mesh: &TriMesh, o: &SamplingOptions) -> Result<SampledShape> {
    if o.n < 2 {
        return Err(GwError::TooFew {
            what: "sample_shape",
            reason: format!("need at least 2 points, asked for {}", o.n),
        });
    }
    let area = mesh.total_area();
    if area.is_nan() || area <= 0.0 {
        return Err(GwError::TooFew {
            what: "sample_shape",
            reason: "the mesh has zero area".into(),
        });
    }
    let m = o.n * o.oversampling.max(1);
    let samples = noniso_mesh::sampling::random_points_area_weighted(mesh, m, o.seed);
    let mut rng = SmallRng::seed_from_u64(o.seed.wrapping_add(1));
    let pos: Vec<[f64; 3]> = samples.iter().map(|s| s.position(mesh)).collect();
    let (assign, cent) = kmeans(&pos, o.n, o.kmeans_iterations, &mut rng);
    let k = cent.len();
    // The sample nearest each centroid (among the samples of its cluster).
    let mut pick = vec![usize::MAX; k];
    let mut pick_d = vec![f64::INFINITY; k];
    let mut count = vec![0usize; k];
    for (i, &a) in assign.iter().enumerate() {
        count[a] += 1;
        let d = d2(&pos[i], &cent[a]);
        if d < pick_d[a] {
            pick_d[a] = d;
            pick[a] = i;
        }
    }
    let keep: Vec<usize> = (0..k).filter(|&j| pick[j] != usize::MAX).collect();
    let points: Vec<SurfacePoint> = keep.iter().map(|&j| samples[pick[j]]).collect();
    let positions: Vec<[f64; 3]> = keep.iter().map(|&j| pos[pick[j]]).collect();
    let mu: Vec<f64> = keep.iter().map(|&j| count[j] as f64 / m as f64).collect();
    let (d, d_scale) = knn_geodesic_distances(&positions, o.knn)?;
    Ok(SampledShape {
        points,
        positions,
        d,
        d_scale,
        mu,
    })
}

/// The mesh vertices themselves as the point set: D by Dijkstra on the 5-NN graph of the
/// vertices, μ = one third of the incident face areas (§5.2.2), normalized to mass 1.
///
/// # Errors
/// As [`knn_geodesic_distances`].
pub fn mesh_vertex_shape(mesh: &TriMesh, knn: usize) -> Result<SampledShape> {
    let positions = mesh.vertices().to_vec();
    let (d, d_scale) = knn_geodesic_distances(&positions, knn)?;
    let a = mesh.vertex_dual_areas();
    let s: f64 = a.iter().sum();
    let mu = a.iter().map(|x| x / s).collect();
    let points = (0..mesh.n_vertices())
        .map(|v| {
            let f = mesh.vertex_faces().faces_of(v)[0];
            let c = mesh.faces()[f as usize]
                .iter()
                .position(|&x| x as usize == v)
                .expect("incident face contains the vertex");
            SurfacePoint::at_corner(f, c)
        })
        .collect();
    Ok(SampledShape {
        points,
        positions,
        d,
        d_scale,
        mu,
    })
}

/// A point cloud as the point set: D by Dijkstra on the k-NN graph, μ uniform (§5.2.2).
///
/// # Errors
/// As [`knn_geodesic_distances`].
pub fn point_cloud_shape(positions: &[[f64; 3]], knn: usize) -> Result<(Mat<f64>, Vec<f64>)> {
    let (d, _) = knn_geodesic_distances(positions, knn)?;
    let n = positions.len();
    Ok((d, vec![1.0 / n as f64; n]))
}

#[derive(PartialEq)]
struct Item(f64, usize);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// Symmetric k-NN graph (each point linked to its k nearest neighbours by Euclidean length),
/// with disconnected components joined iteratively by their closest pair of points.
/// Returns adjacency lists.
pub fn knn_graph(p: &[[f64; 3]], k: usize) -> Vec<Vec<(usize, f64)>> {
    let n = p.len();
    let nn: Vec<Vec<usize>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut c: Vec<(f64, usize)> = (0..n)
                .filter(|&j| j != i)
                .map(|j| (d2(&p[i], &p[j]), j))
                .collect();
            let kk = k.min(c.len());
            if kk < c.len() {
                c.select_nth_unstable_by(kk, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            }
            c.truncate(kk);
            c.into_iter().map(|(_, j)| j).collect()
        })
        .collect();
    let mut adj: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    let add = |adj: &mut Vec<Vec<(usize, f64)>>, i: usize, j: usize| {
        if !adj[i].iter().any(|&(x, _)| x == j) {
            let w = d2(&p[i], &p[j]).sqrt();
            adj[i].push((j, w));
            adj[j].push((i, w));
        }
    };
    for i in 0..n {
        for &j in &nn[i] {
            add(&mut adj, i, j);
        }
    }
    loop {
        let comp = components(&adj);
        let nc = comp.iter().max().map_or(0, |m| m + 1);
        if nc <= 1 {
            break;
        }
        // Closest pair between component 0 and any other component.
        let (mut bi, mut bj, mut bd) = (0, 0, f64::INFINITY);
        for i in 0..n {
            if comp[i] != 0 {
                continue;
            }
            for j in 0..n {
                if comp[j] != 0 {
                    let d = d2(&p[i], &p[j]);
                    if d < bd {
                        (bi, bj, bd) = (i, j, d);
                    }
                }
            }
        }
        add(&mut adj, bi, bj);
    }
    adj
}

fn components(adj: &[Vec<(usize, f64)>]) -> Vec<usize> {
    let n = adj.len();
    let mut comp = vec![usize::MAX; n];
    let mut c = 0;
    for s in 0..n {
        if comp[s] != usize::MAX {
            continue;
        }
        let mut stack = vec![s];
        comp[s] = c;
        while let Some(v) = stack.pop() {
            for &(w, _) in &adj[v] {
                if comp[w] == usize::MAX {
                    comp[w] = c;
                    stack.push(w);
                }
            }
        }
        c += 1;
    }
    comp
}

/// Single-source Dijkstra on adjacency lists.
pub fn dijkstra(adj: &[Vec<(usize, f64)>], src: usize) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; adj.len()];
    let mut heap = BinaryHeap::new();
    dist[src] = 0.0;
    heap.push(Item(0.0, src));
    while let Some(Item(d, v)) = heap.pop() {
        if d > dist[v] {
            continue;
        }
        for &(w, l) in &adj[v] {
            let nd = d + l;
            if nd < dist[w] {
                dist[w] = nd;
                heap.push(Item(nd, w));
            }
        }
    }
    dist
}

/// All-pairs graph distances on the k-NN graph of `p` (components joined), symmetrized and
/// divided by their maximum (§5.2.2). Returns (D, max).
///
/// # Errors
/// [`GwError::TooFew`] for fewer than 2 points; [`GwError::NonFinite`] for non-finite positions.
pub fn knn_geodesic_distances(p: &[[f64; 3]], k: usize) -> Result<(Mat<f64>, f64)> {
    let n = p.len();
    if n < 2 || k == 0 {
        return Err(GwError::TooFew {
            what: "knn_geodesic_distances",
            reason: format!("need at least 2 points and k >= 1, got {n} points, k = {k}"),
        });
    }
    for (i, q) in p.iter().enumerate() {
        for c in q {
            if !c.is_finite() {
                return Err(GwError::NonFinite {
                    what: "point positions",
                    at: format!("{i}"),
                    value: *c,
                });
            }
        }
    }
    let adj = knn_graph(p, k);
    let rows: Vec<Vec<f64>> = (0..n).into_par_iter().map(|s| dijkstra(&adj, s)).collect();
    let mut d = Mat::from_fn(n, n, |i, j| 0.5 * (rows[i][j] + rows[j][i]));
    let m = max_normalize(&mut d);
    Ok((d, m))
}

/// Divides a distance matrix by its largest entry in place (§5.2.2: "normalize each distance
/// matrix by its maximal value") and returns that maximum (an all-zero matrix is left as is).
pub fn max_normalize(d: &mut Mat<f64>) -> f64 {
    let mut m = 0.0f64;
    for j in 0..d.ncols() {
        for i in 0..d.nrows() {
            m = m.max(d[(i, j)]);
        }
    }
    if m > 0.0 {
        for j in 0..d.ncols() {
            for i in 0..d.nrows() {
                d[(i, j)] /= m;
            }
        }
    }
    m
}

/// Straight-line distances between points, max-normalized (the "Euclidean" alternative to
/// graph geodesics in Table 5.3). Returns (D, max).
pub fn euclidean_distances(p: &[[f64; 3]]) -> (Mat<f64>, f64) {
    let n = p.len();
    let mut d = Mat::from_fn(n, n, |i, j| d2(&p[i], &p[j]).sqrt());
    let m = max_normalize(&mut d);
    (d, m)
}
