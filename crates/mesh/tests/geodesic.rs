//! Geodesic distances against analytic truth: great-circle distances on the unit icosphere and
//! Euclidean distances on flat (also sheared, obtuse) grids; Dijkstra against brute force.

use std::collections::HashMap;

use noniso_mesh::geodesic::{
    DijkstraGraph, FastMarching, FrontModel, GeodesicMethod, HeatBoundary, HeatOptions, HeatSolver,
    dijkstra_distances, distance_at_point, distance_matrix, fast_marching_distances,
};
use noniso_mesh::{SurfacePoint, TriMesh};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

// ---------------------------------------------------------------------------------------------
// Private mesh generators.

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn normalize(a: [f64; 3]) -> [f64; 3] {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}
fn euclid(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sub(a, b);
    dot(d, d).sqrt()
}

/// Unit icosphere: icosahedron (faces found as the triples of mutually adjacent vertices),
/// `k` times 1-to-4 subdivided, vertices projected to the unit sphere, faces oriented outward.
fn icosphere(k: usize) -> TriMesh {
    let p = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<[f64; 3]> = Vec::new();
    for &a in &[-1.0, 1.0] {
        for &b in &[-p, p] {
            v.push([0.0, a, b]);
            v.push([a, b, 0.0]);
            v.push([b, 0.0, a]);
        }
    }
    let mut f: Vec<[u32; 3]> = Vec::new();
    let adj = |i: usize, j: usize| (euclid(v[i], v[j]) - 2.0).abs() < 1e-9;
    for i in 0..12 {
        for j in i + 1..12 {
            for k2 in j + 1..12 {
                if adj(i, j) && adj(j, k2) && adj(i, k2) {
                    f.push([i as u32, j as u32, k2 as u32]);
                }
            }
        }
    }
    assert_eq!(f.len(), 20);
    let mut v: Vec<[f64; 3]> = v.into_iter().map(normalize).collect();
    for _ in 0..k {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut nf = Vec::with_capacity(4 * f.len());
        let mut m = |a: u32, b: u32, v: &mut Vec<[f64; 3]>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mid.entry(key).or_insert_with(|| {
                let (pa, pb) = (v[a as usize], v[b as usize]);
                v.push(normalize([pa[0] + pb[0], pa[1] + pb[1], pa[2] + pb[2]]));
                (v.len() - 1) as u32
            })
        };
        for t in &f {
            let ab = m(t[0], t[1], &mut v);
            let bc = m(t[1], t[2], &mut v);
            let ca = m(t[2], t[0], &mut v);
            nf.push([t[0], ab, ca]);
            nf.push([ab, t[1], bc]);
            nf.push([ca, bc, t[2]]);
            nf.push([ab, bc, ca]);
        }
        f = nf;
    }
    for t in &mut f {
        let (a, b, c) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
        if dot(cross(sub(b, a), sub(c, a)), a) < 0.0 {
            t.swap(1, 2);
        }
    }
    TriMesh::new(v, f).expect("icosphere is valid")
}

/// (n+1)² grid on the parallelogram spanned by (1, 0) and (shear, 1), split along one diagonal;
/// `shear > 0` creates obtuse corners. Optional deterministic jitter.
fn grid(n: usize, shear: f64, jitter: f64) -> TriMesh {
    let mut v = Vec::new();
    let mut state = 0x1234_5678_u64;
    let mut rnd = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    let h = 1.0 / n as f64;
    for j in 0..=n {
        for i in 0..=n {
            let (mut x, mut y) = (i as f64 * h, j as f64 * h);
            if jitter > 0.0 && i > 0 && i < n && j > 0 && j < n {
                x += jitter * h * rnd();
                y += jitter * h * rnd();
            }
            v.push([x + shear * y, y, 0.0]);
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            f.push([a, b, c]);
            f.push([a, c, d]);
        }
    }
    TriMesh::new(v, f).expect("grid is valid")
}

fn great_circle(a: [f64; 3], b: [f64; 3]) -> f64 {
    dot(normalize(a), normalize(b)).clamp(-1.0, 1.0).acos()
}

/// (max, mean) relative error of `d` against `truth` over vertices with truth > `r_min`.
fn rel_errors(d: &[f64], truth: &[f64], r_min: f64) -> (f64, f64, usize) {
    let mut max: f64 = 0.0;
    let mut sum = 0.0;
    let mut n = 0;
    for (x, t) in d.iter().zip(truth) {
        if *t > r_min {
            let e = (x - t).abs() / t;
            max = max.max(e);
            sum += e;
            n += 1;
        }
    }
    (max, sum / n.max(1) as f64, n)
}

fn sphere_truth(mesh: &TriMesh, s: [f64; 3]) -> Vec<f64> {
    mesh.vertices()
        .iter()
        .map(|&p| great_circle(p, s))
        .collect()
}

fn plane_truth(mesh: &TriMesh, s: [f64; 3]) -> Vec<f64> {
    mesh.vertices().iter().map(|&p| euclid(p, s)).collect()
}

/// The vertex closest to `p`.
fn closest_vertex(mesh: &TriMesh, p: [f64; 3]) -> u32 {
    let v = mesh.vertices();
    (0..v.len())
        .min_by(|&a, &b| euclid(v[a], p).total_cmp(&euclid(v[b], p)))
        .unwrap() as u32
}

// ---------------------------------------------------------------------------------------------
// Fast marching.

#[test]
fn fmm_sphere_within_one_percent() {
    // Errors are first order (they halve from subdivision 4 to 5) and largest at the antipode,
    // where all geodesics from the source meet (the cut locus). Subdivision 5: everything
    // beyond 3h from the source is within 1%; subdivision 4: within 1% up to 3h from the
    // antipode, 1.5% everywhere.
    for (k, max_all) in [(4, 0.015), (5, 0.01)] {
        let m = icosphere(k);
        let h = m.mean_edge_length();
        let fm = FastMarching::new(&m);
        for src in [0u32, 7, (m.n_vertices() - 1) as u32] {
            let d = fm.distances_from_vertices(&[src]);
            let truth = sphere_truth(&m, m.vertices()[src as usize]);
            let (max, mean, n) = rel_errors(&d, &truth, 3.0 * h);
            let cap: Vec<f64> = truth
                .iter()
                .map(|&t| {
                    if t < std::f64::consts::PI - 3.0 * h {
                        t
                    } else {
                        0.0
                    }
                })
                .collect();
            let (max_cap, _, _) = rel_errors(&d, &cap, 3.0 * h);
            println!(
                "FMM icosphere({k}) nv={} h={h:.4} src={src}: d>3h: max rel err {max:.5}, mean {mean:.6} over {n} vertices; 3h<d<pi-3h: max {max_cap:.5}",
                m.n_vertices()
            );
            assert!(max <= max_all, "FMM max relative error {max}");
            assert!(max_cap <= 0.01, "FMM max relative error {max_cap} > 1%");
            assert!(mean <= 0.005);
            assert_eq!(d[src as usize], 0.0);
        }
    }
}

#[test]
fn fmm_plane_within_one_percent_including_obtuse() {
    for (shear, jitter) in [(0.0, 0.0), (0.6, 0.0), (0.0, 0.3)] {
        let m = grid(60, shear, jitter);
        let h = m.mean_edge_length();
        let fm = FastMarching::new(&m);
        let (nobt, nsplit) = fm.obtuse_corners();
        if shear > 0.0 {
            assert!(
                nobt > 0 && nsplit > 0,
                "sheared grid must exercise unfolding"
            );
        }
        for target in [[0.0, 0.0, 0.0], [0.5 + 0.5 * shear, 0.5, 0.0]] {
            let src = closest_vertex(&m, target);
            let s = m.vertices()[src as usize];
            let d = fm.distances_from_vertices(&[src]);
            let truth = plane_truth(&m, s);
            let (max, mean, n) = rel_errors(&d, &truth, 3.0 * h);
            println!(
                "FMM grid shear={shear} jitter={jitter} obtuse={nobt}/{nsplit} src={src}: \
                 max rel err {max:.5}, mean {mean:.6} over {n}"
            );
            assert!(max <= 0.01, "FMM max relative error {max} > 1%");
        }
    }
}

#[test]
fn fmm_planar_front_model_is_first_order_accurate() {
    // The original Kimmel–Sethian planar update: a few percent near the source, better far.
    let m = icosphere(4);
    let h = m.mean_edge_length();
    let fm = FastMarching::with_model(&m, FrontModel::Planar);
    let d = fm.distances_from_vertices(&[0]);
    let truth = sphere_truth(&m, m.vertices()[0]);
    let (max, mean, _) = rel_errors(&d, &truth, 3.0 * h);
    let (max_far, mean_far, _) = rel_errors(&d, &truth, 0.5);
    println!(
        "FMM planar icosphere(4): max {max:.5} mean {mean:.6} (d>3h); max {max_far:.5} mean \
         {mean_far:.6} (d>0.5)"
    );
    assert!(max < 0.1 && mean < 0.02);
    let g = grid(60, 0.6, 0.0);
    let fm = FastMarching::with_model(&g, FrontModel::Planar);
    let d = fm.distances_from_vertices(&[0]);
    let (max, mean, _) = rel_errors(&d, &plane_truth(&g, g.vertices()[0]), 0.5);
    println!("FMM planar sheared grid: max {max:.5} mean {mean:.6} (d>0.5)");
    assert!(max < 0.05);
}

#[test]
fn fmm_from_point_inside_face_matches_analytic() {
    // Plane: exact Euclidean distance from the point.
    let g = grid(40, 0.3, 0.0);
    let p = SurfacePoint::new(1234, [0.2, 0.3, 0.5]);
    let x = p.position(&g);
    let fm = FastMarching::new(&g);
    let d = fm.distances_from_points(&[p]);
    let truth = plane_truth(&g, x);
    let (max, mean, _) = rel_errors(&d, &truth, 2.0 * g.mean_edge_length());
    println!("FMM plane from interior point: max {max:.2e}, mean {mean:.2e}");
    assert!(max < 0.01);
    // The corners of the source face are exact.
    for &c in &g.faces()[1234] {
        assert!((d[c as usize] - truth[c as usize]).abs() < 1e-12);
    }
    // Interpolated value at the point itself is small (of the order of the edge length).
    assert!(distance_at_point(&d, &g, &p) < g.mean_edge_length());

    // Sphere: great-circle distance from the radial projection of the point.
    let m = icosphere(4);
    let p = SurfacePoint::new(500, [0.6, 0.1, 0.3]);
    let x = p.position(&m);
    let fm = FastMarching::new(&m);
    let d = fm.distances_from_points(&[p]);
    let (max, mean, _) = rel_errors(&d, &sphere_truth(&m, x), 3.0 * m.mean_edge_length());
    println!("FMM sphere from interior point: max {max:.5}, mean {mean:.6}");
    assert!(max < 0.01);
    // Differs from a vertex source at the nearest corner (not a trivial rounding).
    let dv = fm.distances_from_vertices(&[p.nearest_corner_vertex(&m)]);
    assert!(
        d.iter()
            .zip(&dv)
            .any(|(a, b)| (a - b).abs() > 0.2 * m.mean_edge_length())
    );
}

#[test]
fn fmm_multi_source_is_min_of_single_sources() {
    let m = icosphere(4);
    let fm = FastMarching::new(&m);
    let sources = [3u32, 1000, 2000];
    let multi = fm.distances_from_vertices(&sources);
    let singles: Vec<Vec<f64>> = sources
        .iter()
        .map(|&s| fm.distances_from_vertices(&[s]))
        .collect();
    let h = m.mean_edge_length();
    let mut worst: f64 = 0.0;
    for i in 0..m.n_vertices() {
        let mn = singles.iter().map(|d| d[i]).fold(f64::INFINITY, f64::min);
        worst = worst.max((multi[i] - mn).abs());
    }
    println!("FMM multi vs min of singles: max abs diff {worst:.2e} (h = {h:.3})");
    assert!(worst < 0.05 * h);
    for &s in &sources {
        assert_eq!(multi[s as usize], 0.0);
    }
    // Incremental source addition equals the multi-source march.
    let mut inc = fm.distances_from_vertices(&sources[..1]);
    for &s in &sources[1..] {
        fm.add_source(&mut inc, s);
    }
    let diff = inc
        .iter()
        .zip(&multi)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff < 0.05 * h, "incremental vs multi-source: {diff}");
}

// ---------------------------------------------------------------------------------------------
// Heat method.

#[test]
fn heat_sphere_and_plane_within_a_few_percent() {
    let m = icosphere(4);
    let h = m.mean_edge_length();
    let hs = HeatSolver::new(&m, &HeatOptions::default()).unwrap();
    assert!((hs.info.time - h * h).abs() < 1e-15);
    for src in [0u32, 1500] {
        let d = hs.distances(&[src]);
        let truth = sphere_truth(&m, m.vertices()[src as usize]);
        let (max, mean, _) = rel_errors(&d, &truth, 3.0 * h);
        let (max_far, mean_far, _) = rel_errors(&d, &truth, 0.5);
        println!(
            "heat icosphere(4) src={src}: max {max:.4} mean {mean:.5} (d>3h); \
             max {max_far:.4} mean {mean_far:.5} (d>0.5)"
        );
        assert!(mean < 0.03 && max < 0.1, "heat sphere errors {max} {mean}");
        assert!(max_far < 0.05);
        assert_eq!(d[src as usize], 0.0);
    }
    let g = grid(50, 0.0, 0.2);
    let hs = HeatSolver::new(&g, &HeatOptions::default()).unwrap();
    let src = closest_vertex(&g, [0.5, 0.5, 0.0]);
    let d = hs.distances(&[src]);
    let truth = plane_truth(&g, g.vertices()[src as usize]);
    let (max, mean, _) = rel_errors(&d, &truth, 3.0 * g.mean_edge_length());
    println!("heat jittered grid: max {max:.4} mean {mean:.5} (d>3h)");
    assert!(mean < 0.03 && max < 0.1);
    // A point source inside a face.
    let p = SurfacePoint::new(2450, [0.3, 0.3, 0.4]);
    let d = hs.distances_from_points(&[p]);
    let truth = plane_truth(&g, p.position(&g));
    let (max, mean, _) = rel_errors(&d, &truth, 3.0 * g.mean_edge_length());
    println!("heat grid from interior point: max {max:.4} mean {mean:.5}");
    assert!(mean < 0.03 && max < 0.1);
    assert!(distance_at_point(&d, &g, &p).abs() < g.mean_edge_length());
}

#[test]
fn heat_averaged_boundary_condition_beats_neumann_near_the_boundary() {
    let g = grid(50, 0.0, 0.2);
    let r0 = 3.0 * g.mean_edge_length();
    let mut worst = [0.0f64; 2];
    for target in [[0.5, 0.08], [0.1, 0.1], [0.5, 0.5], [0.0, 0.3], [0.9, 0.6]] {
        let src = closest_vertex(&g, [target[0], target[1], 0.0]);
        let truth = plane_truth(&g, g.vertices()[src as usize]);
        for (k, b) in [HeatBoundary::Neumann, HeatBoundary::Averaged]
            .into_iter()
            .enumerate()
        {
            let hs = HeatSolver::new(&g, &HeatOptions::default().boundary(b)).unwrap();
            let (max, mean, _) = rel_errors(&hs.distances(&[src]), &truth, r0);
            println!("heat grid, source at {target:?}, {b:?}: max {max:.4} mean {mean:.5}");
            worst[k] = worst[k].max(max);
        }
    }
    assert!(worst[1] < worst[0]);
    assert!(worst[1] < 0.11);
}

#[test]
fn heat_rejects_bad_options_and_handles_components() {
    let m = icosphere(2);
    assert!(HeatSolver::new(&m, &HeatOptions::with_t_coef(0.0)).is_err());
    assert!(HeatSolver::new(&m, &HeatOptions::with_t_coef(f64::NAN)).is_err());
    let two = two_components();
    let hs = HeatSolver::new(&two, &HeatOptions::default()).unwrap();
    let d = hs.distances(&[0]);
    let half = two.n_vertices() / 2;
    assert!(d[..half].iter().all(|x| x.is_finite()));
    assert!(d[half..].iter().all(|x| x.is_infinite()));
}

#[test]
fn heat_multi_source_close_to_min_of_singles() {
    let m = icosphere(4);
    let hs = HeatSolver::new(&m, &HeatOptions::default()).unwrap();
    let sources = [3u32, 1000];
    let multi = hs.distances(&sources);
    let a = hs.distances(&sources[..1]);
    let b = hs.distances(&sources[1..]);
    let mut worst: f64 = 0.0;
    for i in 0..m.n_vertices() {
        worst = worst.max((multi[i] - a[i].min(b[i])).abs());
    }
    println!("heat multi vs min of singles: max abs diff {worst:.4}");
    assert!(worst < 0.1);
}

// ---------------------------------------------------------------------------------------------
// Dijkstra.

#[test]
fn dijkstra_is_an_upper_bound_of_the_true_distance() {
    let m = icosphere(3);
    let h = m.mean_edge_length();
    for src in [0u32, 100, 500] {
        let d = dijkstra_distances(&m, &[src]);
        let truth = sphere_truth(&m, m.vertices()[src as usize]);
        let mut over: f64 = 0.0;
        for (x, t) in d.iter().zip(&truth) {
            // The polyhedral geodesic is slightly shorter than the great circle (chords).
            assert!(
                *x >= t * (1.0 - h * h / 12.0) - 1e-12,
                "Dijkstra {x} below truth {t}"
            );
            over = over.max(x - t);
        }
        assert!(
            over > 0.01,
            "Dijkstra should overestimate somewhere on a sphere"
        );
    }
    // Random sources on a sheared, jittered grid: Dijkstra ≥ Euclidean truth ≥ FMM − O(h²),
    // and FMM (which includes the edge updates) never exceeds Dijkstra.
    let g = grid(30, 0.4, 0.3);
    let fm = FastMarching::new(&g);
    let mut rng = SmallRng::seed_from_u64(5);
    for _ in 0..20 {
        let src = rng.random_range(0..g.n_vertices() as u32);
        let d = dijkstra_distances(&g, &[src]);
        let f = fm.distances_from_vertices(&[src]);
        let truth = plane_truth(&g, g.vertices()[src as usize]);
        for i in 0..g.n_vertices() {
            assert!(
                d[i] >= truth[i] - 1e-12,
                "Dijkstra below the Euclidean distance"
            );
            assert!(f[i] <= d[i] + 1e-12, "FMM above Dijkstra");
        }
    }
}

#[test]
fn dijkstra_matches_bellman_ford_and_is_exact_on_a_path() {
    let g = grid(12, 0.2, 0.4);
    let d = dijkstra_distances(&g, &[5, 77]);
    // Bellman–Ford by repeated relaxation over all edges.
    let v = g.vertices();
    let mut bf = vec![f64::INFINITY; g.n_vertices()];
    bf[5] = 0.0;
    bf[77] = 0.0;
    loop {
        let mut changed = false;
        for &[a, b] in &g.topology().edges {
            let l = euclid(v[a as usize], v[b as usize]);
            let (a, b) = (a as usize, b as usize);
            if bf[a] + l < bf[b] {
                bf[b] = bf[a] + l;
                changed = true;
            }
            if bf[b] + l < bf[a] {
                bf[a] = bf[b] + l;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    for (x, y) in d.iter().zip(&bf) {
        assert!((x - y).abs() < 1e-12);
    }
    // A strip of triangles: the bottom row is a straight path; Dijkstra is exact along it.
    let n = 20;
    let mut verts = Vec::new();
    for i in 0..=n {
        verts.push([i as f64 * 0.37, 0.0, 0.0]);
    }
    for i in 0..=n {
        verts.push([i as f64 * 0.37, 1.0, 0.0]);
    }
    let mut faces = Vec::new();
    for i in 0..n as u32 {
        let (a, b, c, e) = (i, i + 1, i + 2 + n as u32, i + 1 + n as u32);
        faces.push([a, b, c]);
        faces.push([a, c, e]);
    }
    let strip = TriMesh::new(verts, faces).unwrap();
    let d = dijkstra_distances(&strip, &[0]);
    for i in 0..=n {
        assert!((d[i] - i as f64 * 0.37).abs() < 1e-12);
    }
    // Multi-source Dijkstra is exactly the min of single sources.
    let gr = DijkstraGraph::new(&g);
    let a = gr.distances(&[5]);
    let b = gr.distances(&[77]);
    let ab = gr.distances(&[5, 77]);
    for i in 0..g.n_vertices() {
        assert_eq!(ab[i], a[i].min(b[i]));
    }
}

fn two_components() -> TriMesh {
    let a = grid(6, 0.0, 0.0);
    let mut v = a.vertices().to_vec();
    let mut f = a.faces().to_vec();
    let off = v.len() as u32;
    v.extend(a.vertices().iter().map(|p| [p[0] + 3.0, p[1], p[2] + 1.0]));
    f.extend(
        a.faces()
            .iter()
            .map(|t| [t[0] + off, t[1] + off, t[2] + off]),
    );
    TriMesh::new(v, f).unwrap()
}

#[test]
fn unreachable_vertices_are_infinite() {
    let m = two_components();
    let half = m.n_vertices() / 2;
    for d in [
        dijkstra_distances(&m, &[3]),
        fast_marching_distances(&m, &[3]),
    ] {
        assert!(d[..half].iter().all(|x| x.is_finite()));
        assert!(d[half..].iter().all(|x| *x == f64::INFINITY));
    }
    let d = fast_marching_distances(&m, &[]);
    assert!(d.iter().all(|x| x.is_infinite()));
}

// ---------------------------------------------------------------------------------------------
// Distance matrix and interpolation.

#[test]
fn distance_matrix_rows_match_single_solves() {
    let m = icosphere(3);
    let sources = [0u32, 10, 200, 641];
    for method in [
        GeodesicMethod::Dijkstra,
        GeodesicMethod::FastMarching,
        GeodesicMethod::Heat,
    ] {
        let dm = distance_matrix(&m, &sources, method).unwrap();
        assert_eq!(dm.len(), sources.len());
        for (row, &s) in dm.iter().zip(&sources) {
            let single = match method {
                GeodesicMethod::Dijkstra => dijkstra_distances(&m, &[s]),
                GeodesicMethod::FastMarching => fast_marching_distances(&m, &[s]),
                GeodesicMethod::Heat => HeatSolver::new(&m, &HeatOptions::default())
                    .unwrap()
                    .distances(&[s]),
            };
            assert_eq!(row, &single, "{method:?}");
        }
        // Approximately symmetric: d(s_i, s_j) ≈ d(s_j, s_i).
        for i in 0..sources.len() {
            for j in 0..sources.len() {
                let (a, b) = (dm[i][sources[j] as usize], dm[j][sources[i] as usize]);
                assert!(
                    (a - b).abs() <= 0.02 * a.max(b) + 1e-12,
                    "{method:?} {a} {b}"
                );
            }
        }
    }
    assert!(distance_matrix(&m, &[0, 100_000], GeodesicMethod::Dijkstra).is_err());
}

#[test]
fn distance_at_point_interpolates_barycentrically() {
    let g = grid(4, 0.0, 0.0);
    // A linear field is reproduced exactly.
    let field: Vec<f64> = g
        .vertices()
        .iter()
        .map(|p| 2.0 * p[0] - p[1] + 0.5)
        .collect();
    let p = SurfacePoint::new(9, [0.1, 0.6, 0.3]);
    let x = p.position(&g);
    assert!((distance_at_point(&field, &g, &p) - (2.0 * x[0] - x[1] + 0.5)).abs() < 1e-12);
    // Infinite corners with zero weight are ignored.
    let mut inf = field.clone();
    let c = g.faces()[9][2] as usize;
    inf[c] = f64::INFINITY;
    let q = SurfacePoint::new(9, [0.5, 0.5, 0.0]);
    assert!(distance_at_point(&inf, &g, &q).is_finite());
}

// ---------------------------------------------------------------------------------------------
// Real data timing (report only; skipped when the data is absent).

fn read_off(path: &std::path::Path) -> Option<TriMesh> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut tok = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .flat_map(|l| l.split_whitespace());
    if tok.next()? != "OFF" {
        return None;
    }
    let nv: usize = tok.next()?.parse().ok()?;
    let nf: usize = tok.next()?.parse().ok()?;
    let _ne = tok.next()?;
    let mut v = Vec::with_capacity(nv);
    for _ in 0..nv {
        let mut p = [0.0; 3];
        for x in &mut p {
            *x = tok.next()?.parse().ok()?;
        }
        v.push(p);
    }
    let mut f = Vec::with_capacity(nf);
    for _ in 0..nf {
        let k: usize = tok.next()?.parse().ok()?;
        let idx: Vec<u32> = (0..k)
            .map(|_| tok.next().and_then(|t| t.parse().ok()))
            .collect::<Option<_>>()?;
        for i in 1..k.saturating_sub(1) {
            f.push([idx[0], idx[i], idx[i + 1]]);
        }
    }
    TriMesh::new(v, f).ok()
}

#[test]
#[ignore = "a timing report on the shared data (../shared/data or $NONISO_DATA): run with --ignored --nocapture"]
fn faust_timing_report() {
    let root = std::env::var("NONISO_DATA").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data").to_string()
    });
    let path = std::path::Path::new(&root).join("faust_5k/vtx_5k/tr_reg_000.off");
    let m = read_off(&path)
        .unwrap_or_else(|| panic!("{} not readable (set NONISO_DATA)", path.display()));
    let t0 = std::time::Instant::now();
    let fm = FastMarching::new(&m);
    let t_fm_setup = t0.elapsed();
    let t0 = std::time::Instant::now();
    let d_fm = fm.distances_from_vertices(&[0]);
    let t_fm = t0.elapsed();
    let t0 = std::time::Instant::now();
    let hs = HeatSolver::new(&m, &HeatOptions::default()).unwrap();
    let t_heat_setup = t0.elapsed();
    let t0 = std::time::Instant::now();
    let d_heat = hs.distances(&[0]);
    let t_heat = t0.elapsed();
    let t0 = std::time::Instant::now();
    let d_dij = dijkstra_distances(&m, &[0]);
    let t_dij = t0.elapsed();
    let (obt, split) = fm.obtuse_corners();
    let mut rel = 0.0;
    let mut n = 0;
    for i in 0..m.n_vertices() {
        if d_fm[i] > 0.05 {
            rel += (d_heat[i] - d_fm[i]).abs() / d_fm[i];
            n += 1;
        }
        assert!(d_dij[i] >= d_fm[i] - 1e-9 * (1.0 + d_fm[i]));
    }
    println!(
        "FAUST tr_reg_000 (nv={}, nf={}, obtuse corners {obt}, split {split}): FMM setup {:?}, \
         FMM solve {:?}; heat setup {:?}, heat solve {:?}; Dijkstra {:?}; mean |heat-FMM|/FMM \
         = {:.4}",
        m.n_vertices(),
        m.n_faces(),
        t_fm_setup,
        t_fm,
        t_heat_setup,
        t_heat,
        t_dij,
        rel / n as f64
    );
}
