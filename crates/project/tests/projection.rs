//! Accelerated projection vs exhaustive search on generated meshes embedded in R^k.

use noniso_project::{
    EmbeddedMesh, FaceMethod, NearestMethod, ProjectError, ProjectOptions, ProjectionTarget,
    exhaustive_project, project_point_triangle,
};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::f64::consts::TAU;

/// Torus grid with `n × m` vertices; returns faces and the (u, v) angles of the vertices.
fn torus(n: usize, m: usize) -> (Vec<[u32; 3]>, Vec<(f64, f64)>) {
    let mut uv = Vec::new();
    for i in 0..n {
        for j in 0..m {
            uv.push((TAU * i as f64 / n as f64, TAU * j as f64 / m as f64));
        }
    }
    let id = |i: usize, j: usize| ((i % n) * m + (j % m)) as u32;
    let mut f = Vec::new();
    for i in 0..n {
        for j in 0..m {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (f, uv)
}

/// k smooth periodic functions cos(a u + b v + θ) with low frequencies growing like √j
/// (a spectral-like embedding).
struct SmoothEmbedding {
    params: Vec<(f64, f64, f64, f64)>,
}

impl SmoothEmbedding {
    fn new(k: usize, rng: &mut SmallRng) -> Self {
        let params = (0..k)
            .map(|j| {
                let fmax = 1 + ((j as f64).sqrt() as i32);
                let a = rng.random_range(-fmax..=fmax) as f64;
                let b = rng.random_range(-fmax..=fmax) as f64;
                (
                    a,
                    b,
                    rng.random_range(0.0..TAU),
                    1.0 / (1.0 + j as f64).sqrt(),
                )
            })
            .collect();
        Self { params }
    }
    fn eval(&self, u: f64, v: f64, out: &mut Vec<f64>) {
        for &(a, b, th, amp) in &self.params {
            out.push(amp * (a * u + b * v + th).cos());
        }
    }
}

fn smooth_case(k: usize, n: usize, nq: usize, noise: f64, seed: u64) -> (EmbeddedMesh, Vec<f64>) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let (faces, uv) = torus(n, n + 3);
    let emb = SmoothEmbedding::new(k, &mut rng);
    let mut coords = Vec::new();
    for &(u, v) in &uv {
        emb.eval(u, v, &mut coords);
    }
    let mut q = Vec::new();
    for _ in 0..nq {
        let (u, v) = (rng.random_range(0.0..TAU), rng.random_range(0.0..TAU));
        let s = q.len();
        emb.eval(u, v, &mut q);
        for x in &mut q[s..] {
            *x += noise * rng.random_range(-1.0..1.0);
        }
    }
    (EmbeddedMesh::new(&faces, coords, k).unwrap(), q)
}

fn with_faces(m: FaceMethod) -> ProjectOptions {
    let mut o = ProjectOptions::default();
    o.faces = m;
    o
}

fn assert_same(mesh: &EmbeddedMesh, q: &[f64], opts: &ProjectOptions) -> f64 {
    let p = ProjectionTarget::new(mesh.clone(), opts);
    let fast = p.project(q).unwrap();
    let slow = exhaustive_project(mesh, q).unwrap();
    assert_eq!(fast.points.len(), q.len() / mesh.dim());
    let mut face_diff = 0;
    for i in 0..fast.points.len() {
        let (a, b) = (fast.sq_dist[i], slow.sq_dist[i]);
        assert!(
            (a - b).abs() <= 1e-12 * b.max(1e-300) + 1e-15,
            "query {i}: fast {a} vs exhaustive {b}"
        );
        if fast.points[i].face != slow.points[i].face {
            // Allowed only for a tie: the exhaustive face must give the same distance.
            face_diff += 1;
        }
        assert!((fast.points[i].bary.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
    // Same Gram arithmetic and the same tie rule: the faces agree exactly here.
    assert_eq!(face_diff, 0);
    assert!(fast.stats.faces_examined_max >= 1);
    fast.stats.fraction_faces_examined
}

#[test]
fn matches_exhaustive_on_spectral_like_embeddings() {
    for (k, noise, seed) in [
        (3, 0.05, 1),
        (6, 0.02, 2),
        (16, 0.05, 3),
        (60, 0.02, 4),
        (120, 0.1, 5),
    ] {
        let (mesh, q) = smooth_case(k, 24, 600, noise, seed);
        for m in [FaceMethod::Tree, FaceMethod::Dense, FaceMethod::Auto] {
            let frac = assert_same(&mesh, &q, &with_faces(m));
            // Not a scan of all faces: the culling must prune.
            assert!(frac < 0.5, "k={k}, {m:?}: examined {frac} of the faces");
        }
    }
}

#[test]
fn matches_exhaustive_on_random_high_dimensional_coordinates() {
    let mut rng = SmallRng::seed_from_u64(9);
    let (faces, uv) = torus(12, 13);
    for k in [2usize, 30, 300] {
        let coords: Vec<f64> = (0..uv.len() * k)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let mesh = EmbeddedMesh::new(&faces, coords, k).unwrap();
        let q: Vec<f64> = (0..300 * k).map(|_| rng.random_range(-1.0..1.0)).collect();
        assert_same(&mesh, &q, &with_faces(FaceMethod::Tree));
        assert_same(&mesh, &q, &with_faces(FaceMethod::Dense));
    }
}

#[test]
fn options_do_not_change_the_result() {
    let (mesh, q) = smooth_case(30, 20, 500, 0.05, 11);
    let base = ProjectionTarget::new(mesh.clone(), &ProjectOptions::default())
        .project(&q)
        .unwrap();
    let mut variants = Vec::new();
    for (faces, nearest, use_dm, thesis, leaf, par) in [
        (FaceMethod::Tree, NearestMethod::Tree, true, false, 1, true),
        (
            FaceMethod::Tree,
            NearestMethod::BruteForce,
            true,
            true,
            16,
            true,
        ),
        (
            FaceMethod::Tree,
            NearestMethod::Auto,
            false,
            false,
            4,
            false,
        ),
        (FaceMethod::Tree, NearestMethod::Auto, true, true, 4, false),
        (FaceMethod::Dense, NearestMethod::Auto, true, false, 4, true),
        (
            FaceMethod::Dense,
            NearestMethod::Auto,
            true,
            false,
            4,
            false,
        ),
    ] {
        let mut o = ProjectOptions::default();
        o.faces = faces;
        o.nearest = nearest;
        o.use_delta_min = use_dm;
        o.thesis_face_test = thesis;
        o.face_leaf_size = leaf;
        o.parallel = par;
        variants.push((
            o.clone(),
            ProjectionTarget::new(mesh.clone(), &o).project(&q).unwrap(),
        ));
    }
    for (o, r) in &variants {
        assert_eq!(r.points, base.points, "{o:?}");
        assert_eq!(r.sq_dist, base.sq_dist, "{o:?}");
    }
    // The thesis test rejects some faces when leaves are large.
    assert!(variants[1].1.stats.faces_culled_mean > 0.0);
}

#[test]
fn nearest_vertex_methods_agree_with_brute_force() {
    let mut rng = SmallRng::seed_from_u64(21);
    for (k, smooth) in [(3usize, true), (40, true), (100, false)] {
        let (mesh, q) = if smooth {
            smooth_case(k, 20, 400, 0.1, 30 + k as u64)
        } else {
            let (faces, uv) = torus(15, 15);
            let c: Vec<f64> = (0..uv.len() * k)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let q: Vec<f64> = (0..400 * k).map(|_| rng.random_range(-1.0..1.0)).collect();
            (EmbeddedMesh::new(&faces, c, k).unwrap(), q)
        };
        let mut results = Vec::new();
        for m in [
            NearestMethod::Tree,
            NearestMethod::BruteForce,
            NearestMethod::Auto,
        ] {
            let mut o = ProjectOptions::default();
            o.nearest = m;
            results.push(
                ProjectionTarget::new(mesh.clone(), &o)
                    .nearest_vertices(&q)
                    .unwrap(),
            );
        }
        for (i, p) in q.chunks_exact(k).enumerate() {
            let mut best = (f64::INFINITY, 0u32);
            for v in 0..mesh.n_vertices() {
                let d: f64 = mesh
                    .vertex(v)
                    .iter()
                    .zip(p)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                if d < best.0 {
                    best = (d, v as u32);
                }
            }
            for r in &results {
                assert_eq!(r.0[i], best.1, "k={k} query {i}");
                assert!((r.1[i] - best.0).abs() <= 1e-13 * best.0);
            }
        }
    }
}

#[test]
fn brute_force_survives_cancellation_far_from_the_origin() {
    // All points offset by 1e6: ‖a‖² + ‖b‖² − 2ab cancels catastrophically; the exact
    // recomputation of near-ties must still find the true nearest vertex.
    let mut rng = SmallRng::seed_from_u64(4);
    let (faces, uv) = torus(10, 10);
    let k = 8;
    let c: Vec<f64> = (0..uv.len() * k)
        .map(|_| 1e6 + rng.random_range(-1e-3..1e-3))
        .collect();
    let q: Vec<f64> = (0..200 * k)
        .map(|_| 1e6 + rng.random_range(-1e-3..1e-3))
        .collect();
    let mesh = EmbeddedMesh::new(&faces, c, k).unwrap();
    let mut o = ProjectOptions::default();
    o.nearest = NearestMethod::BruteForce;
    let (bv, _) = ProjectionTarget::new(mesh.clone(), &o)
        .nearest_vertices(&q)
        .unwrap();
    o.nearest = NearestMethod::Tree;
    let (tv, td) = ProjectionTarget::new(mesh.clone(), &o)
        .nearest_vertices(&q)
        .unwrap();
    assert_eq!(bv, tv);
    for (i, p) in q.chunks_exact(k).enumerate() {
        let best = (0..mesh.n_vertices())
            .map(|v| {
                mesh.vertex(v)
                    .iter()
                    .zip(p)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
            })
            .fold(f64::INFINITY, f64::min);
        assert!((td[i] - best).abs() <= 1e-12 * best, "{} vs {best}", td[i]);
    }
}

#[test]
fn block_weights_equal_scaled_coordinates() {
    let (mesh, q) = smooth_case(16, 16, 300, 0.05, 8);
    let blocks = [(8usize, 4.0), (8usize, 0.25)];
    let s: Vec<f64> = (0..16).map(|j| if j < 8 { 2.0 } else { 0.5 }).collect();
    let scaled_coords: Vec<f64> = (0..mesh.n_vertices())
        .flat_map(|v| {
            mesh.vertex(v)
                .into_iter()
                .zip(&s)
                .map(|(x, s)| x * s)
                .collect::<Vec<_>>()
        })
        .collect();
    let scaled_q: Vec<f64> = q
        .chunks_exact(16)
        .flat_map(|r| r.iter().zip(&s).map(|(x, s)| x * s))
        .collect();
    let plain = EmbeddedMesh::new(mesh.faces(), scaled_coords, 16).unwrap();
    let weighted = mesh.clone().with_block_weights(&blocks).unwrap();
    let a = ProjectionTarget::new(weighted.clone(), &ProjectOptions::default())
        .project(&q)
        .unwrap();
    let a2 = ProjectionTarget::new(weighted.clone(), &with_faces(FaceMethod::Dense))
        .project(&q)
        .unwrap();
    assert_eq!(a.points, a2.points);
    let b = ProjectionTarget::new(plain.clone(), &ProjectOptions::default())
        .project(&scaled_q)
        .unwrap();
    let unweighted = ProjectionTarget::new(mesh.clone(), &ProjectOptions::default())
        .project(&q)
        .unwrap();
    for i in 0..a.points.len() {
        assert_eq!(a.points[i].face, b.points[i].face);
        assert!((a.sq_dist[i] - b.sq_dist[i]).abs() <= 1e-12 * b.sq_dist[i] + 1e-15);
    }
    // The weighting matters (otherwise this test would not test anything).
    assert!(
        a.points
            .iter()
            .zip(&unweighted.points)
            .any(|(x, y)| x.face != y.face)
    );
}

#[test]
fn degenerate_faces_and_unreferenced_vertices() {
    // A strip with a collinear face, a repeated-vertex face and an unreferenced vertex that is
    // the closest vertex to every query (it must not be used as Δmin).
    let k = 5;
    let mut rng = SmallRng::seed_from_u64(2);
    let mut coords = Vec::new();
    let nv = 40;
    for i in 0..nv {
        let mut row = vec![0.0; k];
        row[0] = (i / 2) as f64;
        row[1] = (i % 2) as f64;
        row[2] = 0.1 * ((i as f64) * 0.7).sin();
        coords.extend(row);
    }
    // Vertex nv: unreferenced, placed at the query cloud's centre.
    coords.extend([5.0, 0.5, 3.0, 0.0, 0.0]);
    let mut faces: Vec<[u32; 3]> = Vec::new();
    for i in 0..(nv as u32 - 2) {
        faces.push([i, i + 1, i + 2]);
    }
    faces.push([0, 2, 4]); // collinear
    faces.push([6, 6, 7]); // repeated vertex
    let mesh = EmbeddedMesh::new(&faces, coords, k).unwrap();
    let q: Vec<f64> = (0..200)
        .flat_map(|_| {
            vec![
                5.0 + rng.random_range(-6.0..6.0),
                0.5 + rng.random_range(-1.0..1.0),
                3.0 + rng.random_range(-0.5..0.5),
                rng.random_range(-0.1..0.1),
                0.0,
            ]
        })
        .collect();
    assert_same(&mesh, &q, &with_faces(FaceMethod::Tree));
    assert_same(&mesh, &q, &with_faces(FaceMethod::Dense));
    let p = ProjectionTarget::new(mesh.clone(), &ProjectOptions::default());
    let (v, _) = p.nearest_vertices(&q).unwrap();
    assert!(v.iter().all(|&v| (v as usize) < nv));
    for sp in p.project_to_vertices(&q).unwrap().iter().zip(&v) {
        assert_eq!(
            mesh.faces()[sp.0.face as usize][sp.0.bary.iter().position(|&w| w == 1.0).unwrap()],
            *sp.1
        );
    }
}

#[test]
fn single_triangle_matches_point_triangle() {
    let mut rng = SmallRng::seed_from_u64(13);
    let k = 9;
    let c: Vec<f64> = (0..3 * k).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mesh = EmbeddedMesh::new(&[[0, 1, 2]], c.clone(), k).unwrap();
    let q: Vec<f64> = (0..50 * k).map(|_| rng.random_range(-2.0..2.0)).collect();
    let r = ProjectionTarget::new(mesh.clone(), &ProjectOptions::default())
        .project(&q)
        .unwrap();
    for (i, p) in q.chunks_exact(k).enumerate() {
        let (w, d) = project_point_triangle(p, &c[..k], &c[k..2 * k], &c[2 * k..]);
        assert_eq!(r.points[i].bary, w);
        assert_eq!(r.sq_dist[i], d);
    }
}

#[test]
fn bad_queries_are_typed_errors() {
    let (mesh, _) = smooth_case(4, 6, 1, 0.0, 1);
    let p = ProjectionTarget::new(mesh.clone(), &ProjectOptions::default());
    assert_eq!(
        p.project(&[0.0; 5]).unwrap_err(),
        ProjectError::QueryLength { len: 5, k: 4 }
    );
    let mut q = vec![0.0; 8];
    q[6] = f64::INFINITY;
    assert!(matches!(
        p.project(&q).unwrap_err(),
        ProjectError::NonFiniteQuery {
            query: 1,
            coord: 2,
            ..
        }
    ));
    assert!(p.nearest_vertices(&q).is_err());
    let empty = p.project(&[]).unwrap();
    assert!(empty.points.is_empty());
}

/// A target kept across re-embeddings (the RHM / elastic use): after `set_columns` and
/// `set_block_weights` the refitted trees give exactly the exhaustive answer for the new
/// coordinates, the same as a target built afresh; column-major `MatRef` queries give the
/// same answer as the row-major buffer.
#[test]
fn refitted_target_matches_a_fresh_one_and_exhaustive_search() {
    let (mesh, q) = smooth_case(8, 24, 300, 0.05, 21);
    let n = mesh.n_vertices();
    for faces in [FaceMethod::Tree, FaceMethod::Dense] {
        let opts = with_faces(faces);
        let mut target = ProjectionTarget::new(mesh.clone(), &opts);
        // Build every structure, so that the updates below refit rather than build.
        target.build_trees();
        let first = target.project(&q).unwrap();
        let _ = target.nearest_vertices(&q).unwrap();
        // Move the last four coordinates a lot (a twist plus a shift): as an RHM X-step moves
        // the X_ji block of its target embedding.
        let mut rng = SmallRng::seed_from_u64(4);
        let block = faer::Mat::<f64>::from_fn(n, 4, |i, j| {
            let x = mesh.vertex(i)[4 + j];
            1.7 * x + 0.4 * mesh.vertex(i)[(j + 1) % 4] + 0.05 * rng.random_range(-1.0..1.0)
        });
        target.set_columns(4, block.as_ref()).unwrap();
        target.set_block_weights(&[(4, 0.3), (4, 2.5)]).unwrap();
        let moved = target.mesh().clone();
        let refit = target.project(&q).unwrap();
        let fresh = ProjectionTarget::new(moved.clone(), &opts)
            .project(&q)
            .unwrap();
        let exact = exhaustive_project(&moved, &q).unwrap();
        assert_eq!(refit.points, fresh.points, "{faces:?}");
        for i in 0..refit.points.len() {
            assert!(
                (refit.sq_dist[i] - exact.sq_dist[i]).abs() <= 1e-12 * exact.sq_dist[i] + 1e-14
            );
        }
        assert!(
            refit
                .points
                .iter()
                .zip(&first.points)
                .filter(|(a, b)| a.face != b.face)
                .count()
                > 30,
            "the update must change the answer (else this test tests nothing)"
        );
        let (nv, nd) = target.nearest_vertices(&q).unwrap();
        let (fv, fd) = ProjectionTarget::new(moved.clone(), &opts)
            .nearest_vertices(&q)
            .unwrap();
        assert_eq!((nv, nd), (fv, fd));
        // Column-major queries, read in place.
        let qm = faer::Mat::<f64>::from_fn(q.len() / 8, 8, |i, j| q[i * 8 + j]);
        let by_mat = target.project_mat(qm.as_ref()).unwrap();
        assert_eq!(by_mat.points, refit.points);
        assert_eq!(by_mat.sq_dist, refit.sq_dist);
        // Rebuilding gives the same answer again.
        target.rebuild();
        assert_eq!(target.project(&q).unwrap().points, refit.points);
    }
}

#[test]
fn updates_with_bad_coordinates_are_refused_and_change_nothing() {
    let (mesh, q) = smooth_case(6, 10, 40, 0.05, 3);
    let n = mesh.n_vertices();
    let mut target = ProjectionTarget::new(mesh.clone(), &ProjectOptions::default());
    let before = target.project(&q).unwrap();
    let mut bad = faer::Mat::<f64>::zeros(n, 2);
    bad[(7, 1)] = f64::NAN;
    assert!(matches!(
        target.set_columns(4, bad.as_ref()),
        Err(ProjectError::NonFiniteVertex {
            vertex: 7,
            coord: 5,
            ..
        })
    ));
    assert!(matches!(
        target.set_columns(5, faer::Mat::<f64>::zeros(n, 2).as_ref()),
        Err(ProjectError::CoordsLength { .. })
    ));
    assert!(matches!(
        target.set_block_weights(&[(3, 1.0), (3, 0.0)]),
        Err(ProjectError::BlockWeight { block: 1, .. })
    ));
    assert_eq!(target.project(&q).unwrap().points, before.points);
    let wrong = faer::Mat::<f64>::zeros(3, 5);
    assert!(matches!(
        target.project_mat(wrong.as_ref()),
        Err(ProjectError::QueryLength { .. })
    ));
}

/// One refit for new weights and new columns gives what the two separate updates give, and
/// what a target built afresh on the final coordinates gives; a bad update changes nothing.
#[test]
fn weights_and_columns_in_one_refit() {
    let (mesh, q) = smooth_case(6, 16, 300, 0.05, 21);
    let n = mesh.n_vertices();
    let mut rng = SmallRng::seed_from_u64(21);
    let block = faer::Mat::<f64>::from_fn(n, 3, |r, c| {
        mesh.vertex(r)[3 + c] + 0.05 * rng.random_range(-1.0..1.0)
    });
    let w0 = [(3usize, 1.0), (3usize, 1.0)];
    let w1 = [(3usize, 9.0), (3usize, 0.5)];
    let base = mesh.clone().with_block_weights(&w0).unwrap();
    let opts = ProjectOptions::default();
    let mut one = ProjectionTarget::new(base.clone(), &opts);
    let mut two = ProjectionTarget::new(base.clone(), &opts);
    // Build the trees first, so that both refit them.
    one.project(&q).unwrap();
    two.project(&q).unwrap();
    one.set_weights_and_columns(&w1, 3, block.as_ref()).unwrap();
    two.set_block_weights(&w1).unwrap();
    two.set_columns(3, block.as_ref()).unwrap();
    let mut fresh_mesh = mesh.clone();
    fresh_mesh.set_columns(3, block.as_ref()).unwrap();
    let fresh = ProjectionTarget::new(fresh_mesh.with_block_weights(&w1).unwrap(), &opts);
    let (a, b, c) = (
        one.project(&q).unwrap(),
        two.project(&q).unwrap(),
        fresh.project(&q).unwrap(),
    );
    assert_eq!(a.points, b.points);
    assert_eq!(a.sq_dist, b.sq_dist);
    for i in 0..a.points.len() {
        assert_eq!(a.points[i].face, c.points[i].face, "query {i}");
        assert!((a.sq_dist[i] - c.sq_dist[i]).abs() <= 1e-12 * c.sq_dist[i] + 1e-15);
    }
    // The update moved the answers (otherwise the test would test nothing).
    let before = ProjectionTarget::new(base, &opts).project(&q).unwrap();
    assert!(
        a.points
            .iter()
            .zip(&before.points)
            .any(|(x, y)| x.face != y.face)
    );
    // A bad weight is refused and leaves the target as it was.
    let bad = one.set_weights_and_columns(&[(3, -1.0), (3, 1.0)], 3, block.as_ref());
    assert!(
        matches!(bad, Err(ProjectError::BlockWeight { .. })),
        "{bad:?}"
    );
    assert_eq!(one.project(&q).unwrap().points, a.points);
}
