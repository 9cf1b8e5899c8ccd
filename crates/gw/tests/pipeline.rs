//! §5.2.2 shapes-to-images preprocessing, the metric alignment layer and Siamese learning.

mod common;
use common::*;
use faer::Mat;
use noniso_gw::*;
use noniso_mesh::TriMesh;
use noniso_mesh::operators::{cotan_laplacian, spmv};

/// UV ellipsoid with semi-axes (a, b, c): `rings` latitude rings, `seg` longitudes, two poles.
fn ellipsoid(a: f64, b: f64, c: f64, rings: usize, seg: usize) -> TriMesh {
    let mut v = vec![[0.0, 0.0, c]];
    for r in 1..=rings {
        let th = std::f64::consts::PI * r as f64 / (rings + 1) as f64;
        for s in 0..seg {
            let ph = 2.0 * std::f64::consts::PI * s as f64 / seg as f64;
            v.push([
                a * th.sin() * ph.cos(),
                b * th.sin() * ph.sin(),
                c * th.cos(),
            ]);
        }
    }
    v.push([0.0, 0.0, -c]);
    let south = (v.len() - 1) as u32;
    let id = |r: usize, s: usize| (1 + (r - 1) * seg + s % seg) as u32;
    let mut f = Vec::new();
    for s in 0..seg {
        f.push([0, id(1, s), id(1, s + 1)]);
        f.push([south, id(rings, s + 1), id(rings, s)]);
    }
    for r in 1..rings {
        for s in 0..seg {
            f.push([id(r, s), id(r + 1, s), id(r + 1, s + 1)]);
            f.push([id(r, s), id(r + 1, s + 1), id(r, s + 1)]);
        }
    }
    TriMesh::new(v, f).unwrap()
}

#[test]
fn conformal_factor_solves_the_poisson_problem_and_has_the_right_sign() {
    let m = ellipsoid(1.0, 1.0, 2.5, 24, 32);
    let phi = vertex_conformal_factor(&m).unwrap();
    // W φ = K_target − K.
    let k = noniso_mesh::geometry::vertex_angle_defects(&m);
    let a = m.vertex_dual_areas();
    let (kt, at): (f64, f64) = (k.iter().sum(), a.iter().sum());
    let wphi = spmv(&cotan_laplacian(&m), &phi);
    let mut res = 0.0f64;
    for v in 0..m.n_vertices() {
        res = res.max((wphi[v] - (kt * a[v] / at - k[v])).abs());
    }
    assert!(res < 1e-9, "residual {res}");
    let mean: f64 = phi.iter().zip(a).map(|(p, w)| p * w).sum::<f64>() / at;
    assert!(mean.abs() < 1e-12);
    // Prolate ellipsoid: poles are more curved than the equator, so φ is lower there.
    let pole = phi[0];
    let eq = phi[1 + 12 * 32];
    assert!(pole < eq - 0.3, "pole {pole} equator {eq}");
    // On a sphere the curvature is already uniform: φ is nearly constant.
    let s = ellipsoid(1.0, 1.0, 1.0, 24, 32);
    let ps = vertex_conformal_factor(&s).unwrap();
    let spread =
        ps.iter().cloned().fold(f64::MIN, f64::max) - ps.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread < 0.1 * (eq - pole), "sphere spread {spread}");
}

#[test]
fn knn_dijkstra_follows_the_curve_and_joins_components() {
    // Points on a half circle: graph distance between the ends ~ π (not the chord 2).
    let n = 60;
    let mut p: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let t = std::f64::consts::PI * i as f64 / (n - 1) as f64;
            [t.cos(), t.sin(), 0.0]
        })
        .collect();
    let (d, scale) = knn_geodesic_distances(&p, 5).unwrap();
    assert!((scale - std::f64::consts::PI).abs() < 0.01, "{scale}");
    assert!((d[(0, n - 1)] - 1.0).abs() < 1e-12);
    assert!((d[(0, 30)] - 30.0 / 59.0).abs() < 0.01);
    // A far-away second cluster: still connected, finite distances.
    p.extend((0..5).map(|i| [10.0 + 0.01 * i as f64, 0.0, 0.0]));
    let (d, _) = knn_geodesic_distances(&p, 5).unwrap();
    assert!(d.col_iter().all(|c| c.iter().all(|x| x.is_finite())));
    for i in 0..p.len() {
        assert_eq!(d[(i, i)], 0.0);
        for j in 0..p.len() {
            assert_eq!(d[(i, j)], d[(j, i)]);
        }
    }
}

#[test]
fn even_sampling_and_features() {
    let m = ellipsoid(1.0, 1.5, 2.0, 16, 24);
    let mut o = SamplingOptions::with_n(120);
    o.seed = 3;
    let s = sample_shape(&m, &o).unwrap();
    let n = s.points.len();
    assert!((115..=120).contains(&n), "{n}");
    assert!((s.mu.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // Cluster areas near the average (each cluster holds ~10 random samples).
    let avg = 1.0 / n as f64;
    assert!(
        s.mu.iter().all(|&x| x < 3.0 * avg && x > 0.1 * avg),
        "{:?}",
        s.mu
    );
    // Much more even than the raw random samples: nearest-neighbour distances vary little.
    let nnd: Vec<f64> = (0..n)
        .map(|i| {
            (0..n)
                .filter(|&j| j != i)
                .map(|j| {
                    let (a, b) = (s.positions[i], s.positions[j]);
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
                })
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let mean = nnd.iter().sum::<f64>() / n as f64;
    let minr = nnd.iter().cloned().fold(f64::INFINITY, f64::min) / mean;
    assert!(minr > 0.3, "two samples nearly coincide: {minr}");
    let f = shape_features(&m, &s).unwrap();
    assert_eq!((f.nrows(), f.ncols()), (n, 2));
    assert!(f.col_iter().all(|c| c.iter().all(|x| x.is_finite())));
    // Column 0 against the analytic Gaussian curvature of the ellipsoid x²/a² + y²/b² + z²/c² = 1
    // at the sampled points: K = 1 / (a²b²c² (x²/a⁴ + y²/b⁴ + z²/c⁴)²).
    let (a, b, c) = (1.0f64, 1.5f64, 2.0f64);
    let exact: Vec<f64> = s
        .positions
        .iter()
        .map(|p| {
            let q = p[0] * p[0] / a.powi(4) + p[1] * p[1] / b.powi(4) + p[2] * p[2] / c.powi(4);
            1.0 / ((a * b * c).powi(2) * q * q)
        })
        .collect();
    let rel: f64 = (0..n)
        .map(|i| (f[(i, 0)] - exact[i]).abs() / exact[i])
        .sum::<f64>()
        / n as f64;
    let (kmin, kmax) = exact
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &k| (l.min(k), h.max(k)));
    // Measured 0.018 on this 16 × 24 mesh.
    assert!(
        rel < 0.05,
        "mean relative error of the Gaussian curvature {rel}"
    );
    // The feature follows K across its range (15× here), not only on average.
    assert!(kmax > 10.0 * kmin);
    let mut fs = vec![f];
    let (mu, sd) = standardize_features(&mut fs);
    assert_eq!(mu.len(), 2);
    assert!(sd.iter().all(|&x| x > 0.0));
    let m0: f64 = (0..n).map(|i| fs[0][(i, 0)]).sum::<f64>() / n as f64;
    assert!(m0.abs() < 1e-12);
}

fn small_layer(side: usize, alpha: f64) -> MetricAlignmentLayer {
    let mut o = LayerOptions::default();
    o.grid.side = side;
    o.initial = GwOptions::with(alpha, 20);
    o.warm = GwOptions::with(alpha, 3);
    o.warm.sinkhorn = SinkhornOptions::with_tol(1e-13);
    MetricAlignmentLayer::new(o)
}

#[test]
fn layer_images_and_gradient() {
    let mut r = rng(31);
    let n = 14;
    let layer = small_layer(4, 0.05);
    let d = dist(&points(&mut r, n, 3));
    let mu = random_measure(&mut r, n);
    // f = [1, x]: channel 0 must map to the constant image 1 (Γμ = 1).
    let fx: Vec<f64> = (0..n).map(|_| rand::Rng::random::<f64>(&mut r)).collect();
    let f = Mat::from_fn(n, 2, |i, c| if c == 0 { 1.0 } else { fx[i] });
    let x = LayerInput {
        d: d.as_ref(),
        mu: &mu,
        features: f.as_ref(),
    };
    let st = layer.initial_state(&x).unwrap();
    let out = layer.forward(&x, &st).unwrap();
    for i in 0..16 {
        assert!((out.images[(i, 0)] - 1.0).abs() < 1e-10);
    }
    assert_eq!(out.channel(4, 1)[(1, 2)], out.images[(6, 1)]);
    // L = ⟨W, f0⟩: backward vs central differences on a symmetric pair of D0 entries.
    let w = random_mat(&mut r, 16, 2, -1.0, 1.0);
    let g = layer.backward(&out, w.as_ref()).unwrap();
    let eval = |i: usize, j: usize, h: f64| {
        let mut l2 = layer.clone();
        let mut d0 = layer.d0().to_owned();
        d0[(i, j)] += h;
        d0[(j, i)] += h;
        l2.set_d0(d0).unwrap();
        let o = l2.forward(&x, &st).unwrap();
        let mut s = 0.0;
        for c in 0..2 {
            for p in 0..16 {
                s += w[(p, c)] * o.images[(p, c)];
            }
        }
        s
    };
    for (i, j) in [(1, 9), (3, 14), (0, 5)] {
        let h = 1e-5;
        let fd = (eval(i, j, h) - eval(i, j, -h)) / (2.0 * h);
        let an = g.d_d0_sym[(i, j)];
        assert!(an.abs() > 1e-6, "zero gradient at ({i}, {j})");
        assert!(
            (fd - an).abs() < 1e-5 * an.abs() + 1e-10,
            "({i},{j}): fd {fd} analytic {an}"
        );
    }
}

#[test]
fn siamese_training_decreases_the_hinge_loss() {
    let mut r = rng(41);
    let n = 18;
    // Class 0: two different random planar clouds with feature f = x − mean (images differ);
    // class 1: a cloud whose features are offset by 5, so it is beyond the margin from class 0.
    let mut ds = Vec::new();
    let mut fs = Vec::new();
    let labels = vec![0, 0, 1];
    for s in 0..3 {
        let pts: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                vec![
                    rand::Rng::random::<f64>(&mut r),
                    rand::Rng::random::<f64>(&mut r),
                    0.0,
                ]
            })
            .collect();
        // Zero-mean features: the image mean Σ μ0 f0 = Σ μ f cannot be changed by D0.
        let off = if s == 2 { 5.0 } else { 0.0 };
        let mx = pts.iter().map(|p| p[0]).sum::<f64>() / n as f64;
        fs.push(Mat::from_fn(n, 1, |i, _| pts[i][0] - mx + off));
        ds.push(dist(&pts));
    }
    let mu = uniform(n);
    let inputs: Vec<LayerInput<'_>> = (0..3)
        .map(|s| LayerInput {
            d: ds[s].as_ref(),
            mu: &mu,
            features: fs[s].as_ref(),
        })
        .collect();
    let mut layer = small_layer(4, 0.005);
    layer.options.warm.sinkhorn = SinkhornOptions::with_tol(1e-10);
    let margin = 1.0;
    let before = siamese_loss(&layer, &inputs, &labels, margin).unwrap();
    assert!(before > 0.01, "toy set already solved: {before}");
    let mut o = SiameseOptions::default();
    o.margin = margin;
    o.learning_rate = 0.05;
    o.epochs = 20;
    o.all_pairs = true;
    let hist = train_siamese(&mut layer, &inputs, &labels, &o).unwrap();
    let after = siamese_loss(&layer, &inputs, &labels, margin).unwrap();
    assert_eq!(hist.steps, 20);
    // The first epoch evaluates the initial D0 exactly like `siamese_loss`.
    assert!((hist.epoch_losses[0] - before).abs() < 1e-9 * before);
    let last = *hist.epoch_losses.last().unwrap();
    assert!(
        last < 0.6 * before,
        "training loss {before} -> {last}: {:?}",
        hist.epoch_losses
    );
    // keep_best (§5.3): the kept D0 is the one of the smallest training loss.
    let min = hist
        .epoch_losses
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    assert_eq!(hist.epoch_losses[hist.kept_epoch], min);
    // Re-mapping from scratch with the learned D0 (other local GW optima) is better too.
    assert!(after < 0.95 * before, "loss before {before}, after {after}");
    // D0 stays a symmetric, non-negative matrix with zero diagonal.
    let d0 = layer.d0();
    for i in 0..16 {
        assert_eq!(d0[(i, i)], 0.0);
        for j in 0..16 {
            assert_eq!(d0[(i, j)], d0[(j, i)]);
            assert!(d0[(i, j)] >= 0.0);
        }
    }
    // The random-pair schedule of §5.3 runs too.
    let mut l2 = small_layer(4, 0.005);
    let mut o2 = o.clone();
    o2.all_pairs = false;
    o2.epochs = 3;
    let h2 = train_siamese(&mut l2, &inputs, &labels, &o2).unwrap();
    assert_eq!(h2.epoch_losses.len(), 3);
}

#[test]
fn first_wks_entry_is_symmetric_on_a_sphere_and_peaks_at_the_tips_of_an_ellipsoid() {
    // Sphere: each eigenspace is rotation invariant, so Σ_k φ_k² over full eigenspaces and
    // hence the WKS are nearly constant.
    let s = ellipsoid(1.0, 1.0, 1.0, 20, 28);
    let w = vertex_wks_first(&s, 36).unwrap();
    let (lo, hi) = w
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    // Prolate ellipsoid: the lowest mode ~ cos along the long axis, whose square peaks at the
    // poles: the lowest-energy WKS is far larger at the tips than on the equator.
    let e = ellipsoid(1.0, 1.0, 3.0, 30, 28);
    let we = vertex_wks_first(&e, 36).unwrap();
    let (pole, eq) = (we[0], we[1 + 15 * 28]);
    assert!(pole > 2.0 * eq, "pole {pole} equator {eq}");
    assert!(
        (hi - lo) < 0.1 * (pole - eq),
        "sphere spread {} vs {}",
        hi - lo,
        pole - eq
    );
    // Scale invariance (unit-area normalization).
    let big = TriMesh::new(
        e.vertices()
            .iter()
            .map(|p| [3.0 * p[0], 3.0 * p[1], 3.0 * p[2]])
            .collect(),
        e.faces().to_vec(),
    )
    .unwrap();
    let wb = vertex_wks_first(&big, 36).unwrap();
    let dmax = we
        .iter()
        .zip(&wb)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dmax < 1e-6 * pole, "scale changed the WKS by {dmax}");
    // The three-feature default matrix has GC, CF, WKS columns in that order.
    let samp = sample_shape(&e, &SamplingOptions::with_n(60)).unwrap();
    let f = shape_features_with(&e, &samp, &FeatureOptions::default()).unwrap();
    assert_eq!(f.ncols(), 3);
    let gc_cf = shape_features(&e, &samp).unwrap();
    for i in 0..60 {
        assert_eq!(f[(i, 0)], gc_cf[(i, 0)]);
        assert_eq!(f[(i, 1)], gc_cf[(i, 1)]);
        assert!(f[(i, 2)] > 0.0);
    }
}

#[test]
fn euclidean_distances_are_chords_and_max_normalized() {
    // Half circle: the ends are the farthest pair (chord 2); the graph geodesic is the arc π.
    let n = 41;
    let p: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let t = std::f64::consts::PI * i as f64 / (n - 1) as f64;
            [t.cos(), t.sin(), 0.0]
        })
        .collect();
    let (de, me) = euclidean_distances(&p);
    let (dg, mg) = knn_geodesic_distances(&p, 5).unwrap();
    assert!((me - 2.0).abs() < 1e-12, "{me}");
    assert!((mg - std::f64::consts::PI).abs() < 0.01, "{mg}");
    assert_eq!(de[(0, n - 1)], 1.0);
    // Quarter arc: chord √2 vs arc π/2, each divided by its own maximum.
    let q = (n - 1) / 2;
    assert!((de[(0, q)] * me - 2f64.sqrt()).abs() < 1e-12);
    assert!((dg[(0, q)] * mg - std::f64::consts::FRAC_PI_2).abs() < 0.01);
    // max_normalize leaves an all-zero matrix alone.
    let mut z = Mat::<f64>::zeros(3, 3);
    assert_eq!(max_normalize(&mut z), 0.0);
    assert!(z[(1, 2)] == 0.0);
}

#[test]
fn literal_vertex_and_point_cloud_measures() {
    // Mesh vertices as the point set: μ_v = (1/3 Σ incident face areas) / total area, computed
    // here from the faces directly; the points sit exactly on their vertices.
    let m = ellipsoid(1.0, 0.7, 0.5, 8, 12);
    let s = mesh_vertex_shape(&m, 5).unwrap();
    let nv = m.n_vertices();
    let mut third = vec![0.0; nv];
    let mut total = 0.0;
    for f in m.faces() {
        let [a, b, c] = f.map(|i| m.vertices()[i as usize]);
        let (u, v) = (
            [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
            [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
        );
        let cr = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let area = 0.5 * (cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]).sqrt();
        total += area;
        for &i in f {
            third[i as usize] += area / 3.0;
        }
    }
    assert_eq!(s.mu.len(), nv);
    for v in 0..nv {
        assert!((s.mu[v] - third[v] / total).abs() < 1e-14, "vertex {v}");
        let p = s.points[v].position(&m);
        for c in 0..3 {
            assert!((p[c] - m.vertices()[v][c]).abs() < 1e-14);
        }
    }
    // D is symmetric, zero on the diagonal and max-normalized.
    let mut mx = 0.0f64;
    for i in 0..nv {
        assert_eq!(s.d[(i, i)], 0.0);
        for j in 0..nv {
            assert_eq!(s.d[(i, j)], s.d[(j, i)]);
            mx = mx.max(s.d[(i, j)]);
        }
    }
    assert_eq!(mx, 1.0);
    // A point cloud gets the uniform measure; equally spaced points on a line have graph
    // geodesics |i − j| h, so D = |i − j| / (n − 1).
    let n = 17;
    let line: Vec<[f64; 3]> = (0..n).map(|i| [0.3 * i as f64, 0.0, 0.0]).collect();
    let (d, mu) = point_cloud_shape(&line, 5).unwrap();
    assert!(mu.iter().all(|&x| (x - 1.0 / n as f64).abs() < 1e-15));
    for i in 0..n {
        for j in 0..n {
            let want = (i as f64 - j as f64).abs() / (n - 1) as f64;
            assert!((d[(i, j)] - want).abs() < 1e-12, "({i}, {j})");
        }
    }
}
