//! Area-weighted random sampling and farthest-point sampling.

use noniso_mesh::geodesic::FastMarching;
use noniso_mesh::sampling::{SamplingMetric, farthest_point_sampling, random_points_area_weighted};
use noniso_mesh::{SurfacePoint, TriMesh};
use rand::SeedableRng;
use rand::rngs::SmallRng;
use rand::seq::index::sample;

/// (n+1)² grid of [0,1]² with x warped to x², so faces near x = 0 are much smaller.
fn warped_grid(n: usize) -> TriMesh {
    let mut v = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let x = i as f64 / n as f64;
            v.push([x * x, j as f64 / n as f64, 0.0]);
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..n {
        for i in 0..n {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    TriMesh::new(v, f).unwrap()
}

fn plain_grid(n: usize) -> TriMesh {
    let g = warped_grid(n);
    let v: Vec<[f64; 3]> = (0..=n)
        .flat_map(|j| (0..=n).map(move |i| [i as f64 / n as f64, j as f64 / n as f64, 0.0]))
        .collect();
    TriMesh::new(v, g.faces().to_vec()).unwrap()
}

#[test]
fn area_weighted_samples_follow_area() {
    let m = warped_grid(40);
    let n = 20_000;
    let pts = random_points_area_weighted(&m, n, 7);
    assert_eq!(pts.len(), n);
    for p in &pts {
        assert!(p.bary.iter().all(|&w| (0.0..=1.0).contains(&w)));
        assert!((p.bary.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    // The region x < 1/4 has a quarter of the area but about half of the faces.
    let left = pts.iter().filter(|p| p.position(&m)[0] < 0.25).count() as f64 / n as f64;
    let sigma = (0.25 * 0.75 / n as f64).sqrt();
    println!("area-weighted: fraction in x<1/4 = {left:.4} (expected 0.25, sigma {sigma:.4})");
    assert!((left - 0.25).abs() < 4.0 * sigma);
    let face_frac = (0..m.n_faces())
        .filter(|&f| {
            let t = m.faces()[f];
            t.iter()
                .all(|&v| m.vertices()[v as usize][0] <= 0.25 + 1e-12)
        })
        .count() as f64
        / m.n_faces() as f64;
    assert!(face_frac > 0.45, "the test mesh must be non-uniform");
    // Same seed, same samples; other seed, other samples.
    assert_eq!(pts[..10], random_points_area_weighted(&m, 10, 7)[..]);
    assert_ne!(pts[..10], random_points_area_weighted(&m, 10, 8)[..]);
}

#[test]
fn points_are_uniform_inside_a_face() {
    let m = TriMesh::new(
        vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.3, 1.5, 0.0]],
        vec![[0, 1, 2]],
    )
    .unwrap();
    let n = 20_000;
    let pts = random_points_area_weighted(&m, n, 3);
    let sigma = (0.25 * 0.75 / n as f64).sqrt();
    // The corner sub-triangle {b_c > 1/2} has a quarter of the area, for each corner.
    for c in 0..3 {
        let frac = pts.iter().filter(|p| p.bary[c] > 0.5).count() as f64 / n as f64;
        assert!((frac - 0.25).abs() < 4.0 * sigma, "corner {c}: {frac}");
    }
    // The middle sub-triangle (all b_c < 1/2) too.
    let mid = pts
        .iter()
        .filter(|p| p.bary.iter().all(|&w| w < 0.5))
        .count() as f64
        / n as f64;
    assert!((mid - 0.25).abs() < 4.0 * sigma, "middle: {mid}");
}

fn min_pairwise(d: &[Vec<f64>], set: &[u32]) -> f64 {
    let mut m = f64::INFINITY;
    for (i, row) in d.iter().enumerate() {
        for (j, &s) in set.iter().enumerate() {
            if i != j {
                m = m.min(row[s as usize]);
            }
        }
    }
    m
}

#[test]
fn geodesic_fps_is_spread_and_covers() {
    let m = plain_grid(30);
    let fm = FastMarching::new(&m);
    let k = 16;
    let fps = farthest_point_sampling(&m, k, 0, SamplingMetric::Geodesic);
    assert_eq!(fps.len(), k);
    assert_eq!(fps[0], 0);
    let mut sorted = fps.clone();
    sorted.sort_unstable();
    sorted.dedup();
    assert_eq!(sorted.len(), k, "FPS samples are distinct");
    let rows: Vec<Vec<f64>> = fps
        .iter()
        .map(|&s| fm.distances_from_vertices(&[s]))
        .collect();
    let sep = min_pairwise(&rows, &fps);
    // Covering radius of the set: no vertex is farther than the separation (FPS property).
    let cover = fm
        .distances_from_vertices(&fps)
        .into_iter()
        .fold(0.0, f64::max);
    println!("geodesic FPS k={k}: min separation {sep:.4}, covering radius {cover:.4}");
    assert!(cover <= sep * 1.01 + 1e-9);
    // Random subsets of the same size are much less spread.
    let mut rng = SmallRng::seed_from_u64(11);
    let mut best_random: f64 = 0.0;
    for _ in 0..50 {
        let set: Vec<u32> = sample(&mut rng, m.n_vertices(), k)
            .into_iter()
            .map(|i| i as u32)
            .collect();
        let rows: Vec<Vec<f64>> = set
            .iter()
            .map(|&s| fm.distances_from_vertices(&[s]))
            .collect();
        best_random = best_random.max(min_pairwise(&rows, &set));
    }
    println!("best min separation over 50 random subsets: {best_random:.4}");
    assert!(sep > best_random);
    // On the unit square the second sample is the opposite corner.
    assert_eq!(fps[1], (m.n_vertices() - 1) as u32);
}

#[test]
fn euclidean_fps_picks_corners_first() {
    let n = 10;
    let m = plain_grid(n);
    let fps = farthest_point_sampling(&m, 4, 0, SamplingMetric::Euclidean);
    let last = (m.n_vertices() - 1) as u32;
    // (0,0) -> (1,1) -> the tie (1,0) / (0,1) goes to the lower index (1,0) -> (0,1).
    assert_eq!(fps, vec![0, last, n as u32, (n * (n + 1)) as u32]);
    // More samples than vertices: every vertex once.
    let all = farthest_point_sampling(&m, 10_000, 5, SamplingMetric::Euclidean);
    assert_eq!(all.len(), m.n_vertices());
}

#[test]
fn fps_reaches_every_component() {
    let a = plain_grid(5);
    let mut v = a.vertices().to_vec();
    let mut f = a.faces().to_vec();
    let off = v.len() as u32;
    v.extend(a.vertices().iter().map(|p| [p[0] + 0.5, p[1], 0.1]));
    f.extend(
        a.faces()
            .iter()
            .map(|t| [t[0] + off, t[1] + off, t[2] + off]),
    );
    let m = TriMesh::new(v, f).unwrap();
    let fps = farthest_point_sampling(&m, 2, 0, SamplingMetric::Geodesic);
    assert!(
        fps[1] >= off,
        "second sample must be on the unreached component"
    );
    // Euclidean FPS does not know about components: the far corner of the shifted copy wins.
    let e = farthest_point_sampling(&m, 2, 0, SamplingMetric::Euclidean);
    assert_eq!(e[1], off + (a.n_vertices() - 1) as u32);
}

#[test]
fn every_face_gets_samples_in_proportion_to_its_area() {
    // Samples land on every face of a small mesh, in proportion to area (chi-square-like bound).
    let m = warped_grid(4);
    let n = 40_000;
    let pts: Vec<SurfacePoint> = random_points_area_weighted(&m, n, 99);
    let mut counts = vec![0usize; m.n_faces()];
    for p in &pts {
        counts[p.face as usize] += 1;
    }
    let total = m.total_area();
    for (f, &c) in counts.iter().enumerate() {
        let p = m.face_areas()[f] / total;
        let sd = (n as f64 * p * (1.0 - p)).sqrt();
        assert!(
            (c as f64 - n as f64 * p).abs() < 5.0 * sd,
            "face {f}: {c} samples, expected {}",
            n as f64 * p
        );
    }
}
