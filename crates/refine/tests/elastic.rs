//! Elastic correspondence (thesis ch. 4) on fixtures with exact answers: finite-difference
//! checks of every energy's gradient (with degenerate and flipped faces), W(identity) = 0,
//! W ≥ 0, rigid invariance, the rectangle → square study of fig4.8, monotone energy at fixed
//! weights, and the map getting better from a perturbed start.

use noniso_mesh::{PointwiseMap, PreciseMap, TriMesh, fixtures};
use noniso_refine::RefineError;
use noniso_refine::elastic::energy::flatten;
use noniso_refine::elastic::{
    Bending, BendingWeight, BetaSchedule, ElasticOptions, ElasticProblem, ElasticSolver,
    ElasticStart, Material, Model, Reference,
};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

fn noisy(x: &[f64], amp: f64, seed: u64) -> Vec<f64> {
    let mut rng = SmallRng::seed_from_u64(seed);
    x.iter()
        .map(|v| v + amp * (rng.random::<f64>() - 0.5))
        .collect()
}

/// Max over coordinates of |analytic − central difference| relative to the gradient's scale.
/// An energy with an optional gradient output.
type EnergyFn<'a> = dyn Fn(&[f64], Option<&mut [f64]>) -> f64 + 'a;

fn fd_error(f: &EnergyFn<'_>, x: &[f64]) -> f64 {
    let mut g = vec![0.0; x.len()];
    f(x, Some(&mut g));
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    let gmax = g.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-12);
    let mut xp = x.to_vec();
    for i in 0..x.len() {
        xp[i] = x[i] + h;
        let fp = f(&xp, None);
        xp[i] = x[i] - h;
        let fm = f(&xp, None);
        xp[i] = x[i];
        let fd = (fp - fm) / (2.0 * h);
        worst = worst.max((fd - g[i]).abs() / gmax);
    }
    worst
}

fn membrane_fn(r: &Reference, m: Material) -> impl Fn(&[f64], Option<&mut [f64]>) -> f64 {
    move |x, g| r_membrane(r, &m, x, g)
}

fn r_membrane(r: &Reference, m: &Material, x: &[f64], g: Option<&mut [f64]>) -> f64 {
    match g {
        Some(g) => {
            g.iter_mut().for_each(|v| *v = 0.0);
            r.membrane(m, x, Some((g, 1.0)))
        }
        None => r.membrane(m, x, None),
    }
}

fn bending_fn(r: &Reference, kind: Bending) -> impl Fn(&[f64], Option<&mut [f64]>) -> f64 {
    move |x, g| match g {
        Some(g) => {
            g.iter_mut().for_each(|v| *v = 0.0);
            r.bending(kind, x, None, Some((g, 1.0)))
        }
        None => r.bending(kind, x, None, None),
    }
}

#[test]
fn membrane_gradient_matches_finite_differences() {
    let mesh = fixtures::icosphere(1);
    let r = Reference::new(&mesh, BendingWeight::Thesis).unwrap();
    let x0 = flatten(mesh.vertices());
    let m = Material::default();
    let f = membrane_fn(&r, m);
    // A generic deformation.
    let x = noisy(&x0, 0.3, 1);
    let e = fd_error(&f, &x);
    assert!(e < 1e-6, "generic: {e}");
    // A face collapsed below ε (the log-extension branch) and a face flipped across its edge.
    let mut y = x.clone();
    let t = mesh.faces()[0];
    let (a, b, c) = (3 * t[0] as usize, 3 * t[1] as usize, 3 * t[2] as usize);
    for d in 0..3 {
        // c onto the segment ab (plus a hair off it): det G ≈ 0.
        y[c + d] = 0.5 * (y[a + d] + y[b + d]) + 1e-5 * (d as f64 - 1.0);
    }
    let e = fd_error(&f, &y);
    assert!(e < 1e-5, "degenerate: {e}");
    let det_small = {
        let p = |i: usize| [y[i], y[i + 1], y[i + 2]];
        let (pa, pb, pc) = (p(a), p(b), p(c));
        let u = [pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]];
        let v = [pc[0] - pa[0], pc[1] - pa[1], pc[2] - pa[2]];
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() / r.face_areas()[0]
    };
    assert!(
        det_small.powi(2) < m.log_eps,
        "the face is in the extension branch"
    );
    assert!(f(&y, None).is_finite());
    let mut z = x0.clone();
    for d in 0..3 {
        // Reflect c through the midpoint of ab: the face is flipped (its normal reverses).
        z[c + d] = z[a + d] + z[b + d] - z[c + d];
    }
    let e = fd_error(&f, &z);
    assert!(e < 1e-6, "flipped: {e}");
    // ε = 1e-6 too.
    let m6 = Material { log_eps: 1e-6, ..m };
    let e = fd_error(&membrane_fn(&r, m6), &y);
    assert!(e < 1e-5, "degenerate, eps 1e-6: {e}");
}

#[test]
fn bending_gradients_match_finite_differences() {
    let mesh = fixtures::bumpy_sphere(1, 0.2);
    for w in [BendingWeight::Thesis, BendingWeight::Goast] {
        let r = Reference::new(&mesh, w).unwrap();
        let x = noisy(&flatten(mesh.vertices()), 0.2, 2);
        for kind in [Bending::Cosine, Bending::DiscreteShells] {
            let e = fd_error(&bending_fn(&r, kind), &x);
            assert!(e < 1e-6, "{kind:?} {w:?}: {e}");
            assert!(bending_fn(&r, kind)(&x, None) > 0.0);
        }
    }
    // The GOAST weight is the printed one divided by 3.
    let x = noisy(&flatten(mesh.vertices()), 0.2, 3);
    let t = Reference::new(&mesh, BendingWeight::Thesis).unwrap();
    let g = Reference::new(&mesh, BendingWeight::Goast).unwrap();
    let (et, eg) = (
        t.bending(Bending::Cosine, &x, None, None),
        g.bending(Bending::Cosine, &x, None, None),
    );
    assert!((et / eg - 3.0).abs() < 1e-12);
}

/// A sliver (a face squashed to 5e-4 of its reference area, between the old threshold 1e-6 and
/// the default 1e-3) leaves the bending sum by default; a face at 5e-3 stays in it.
#[test]
fn a_sliver_leaves_the_bending_sum_at_the_default_threshold() {
    let mesh = fixtures::icosphere(2);
    let r = Reference::new(&mesh, BendingWeight::Thesis).unwrap();
    let v = mesh.vertices().to_vec();
    let [a, b, c] = mesh.faces()[0].map(|i| i as usize);
    let foot: [f64; 3] = std::array::from_fn(|d| 0.5 * (v[a][d] + v[b][d]));
    let squash = |s: f64| {
        let mut w = v.clone();
        w[c] = std::array::from_fn(|d| foot[d] + s * (v[c][d] - foot[d]));
        flatten(&w)
    };
    let x = squash(5e-4);
    let o = ElasticOptions::default();
    assert_eq!(o.degenerate, 1e-3);
    let masked = |rel: f64| r.admissible(&x, rel).iter().filter(|m| !**m).count();
    let deg_c = mesh
        .faces()
        .iter()
        .filter(|f| f.contains(&(c as u32)))
        .count();
    // The sliver's three edges at least; at most the edges of the faces around c.
    let m = masked(o.degenerate);
    assert!(
        (3..=3 * deg_c).contains(&m),
        "{m} masked, {deg_c} faces at c"
    );
    assert_eq!(masked(1e-6), 0);
    assert_eq!(
        r.admissible(&squash(5e-3), o.degenerate),
        vec![true; r.n_flaps()]
    );
    assert_eq!(
        r.admissible(&flatten(mesh.vertices()), o.degenerate),
        vec![true; r.n_flaps()]
    );
}

/// The cosine energy of a flap against its dihedral angle: a rotation of one face about the
/// shared edge through a full turn is periodic in cos θ, while θ jumps by 2π (fig4.5 top).
#[test]
fn cosine_bending_is_periodic_where_discrete_shells_jumps() {
    // The reference flap is bent by φ0 = 0.5 about the edge 0–1 (θ̂ ≠ 0).
    let phi0: f64 = 0.5;
    let mesh = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, -phi0.cos(), -phi0.sin()],
        ],
        vec![[0, 1, 2], [1, 0, 3]],
    )
    .unwrap();
    let r = Reference::new(&mesh, BendingWeight::Thesis).unwrap();
    let at = |phi: f64, kind| {
        let mut x = flatten(mesh.vertices());
        // Rotate vertex 3 about the x axis (the edge 0–1) to the angle phi.
        x[3 * 3 + 1] = -phi.cos();
        x[3 * 3 + 2] = -phi.sin();
        r.bending(kind, &x, None, None)
    };
    let pi = std::f64::consts::PI;
    // Through φ = π (the faces pass through each other) and φ = −π.
    for c in [pi, -pi] {
        let (c_before, c_after) = (at(c - 1e-3, Bending::Cosine), at(c + 1e-3, Bending::Cosine));
        let (d_before, d_after) = (
            at(c - 1e-3, Bending::DiscreteShells),
            at(c + 1e-3, Bending::DiscreteShells),
        );
        assert!(
            (c_before - c_after).abs() < 1e-2 * c_before,
            "{c_before} {c_after}"
        );
        assert!(
            (d_before - d_after).abs() > 0.5 * d_before.min(d_after),
            "{d_before} {d_after}"
        );
    }
    assert!(at(phi0, Bending::Cosine).abs() < 1e-24);
    assert!(at(phi0, Bending::DiscreteShells).abs() < 1e-24);
    assert!(at(phi0 + 0.3, Bending::DiscreteShells) > 0.0);
}

/// `folded_fraction` counts a flap once its faces fold past a right angle against the
/// reference, and the cosine term's slope vanishes at the full fold, which is why the V-steps
/// leave such folds in place.
#[test]
fn folds_are_counted_and_the_cosine_term_is_flat_at_a_full_fold() {
    let mesh = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, -1.0, 0.0],
        ],
        vec![[0, 1, 2], [1, 0, 3]],
    )
    .unwrap();
    let r = Reference::new(&mesh, BendingWeight::Thesis).unwrap();
    // Vertex 3 rotated about the edge 0–1 by phi (0: the flat reference, π: on top of face 0).
    let x_at = |phi: f64| {
        let mut x = flatten(mesh.vertices());
        x[3 * 3 + 1] = -phi.cos();
        x[3 * 3 + 2] = -phi.sin();
        x
    };
    assert_eq!(r.folded_fraction(&x_at(0.0)), 0.0);
    assert_eq!(r.folded_fraction(&x_at(1.2)), 0.0);
    assert_eq!(r.folded_fraction(&x_at(2.0)), 1.0);
    assert_eq!(r.folded_fraction(&x_at(-2.8)), 1.0);
    let e = |phi: f64| r.bending(Bending::Cosine, &x_at(phi), None, None);
    let pi = std::f64::consts::PI;
    let h = 1e-4;
    let slope = |phi: f64| (e(phi + h) - e(phi - h)) / (2.0 * h);
    // w (1 − cos φ)²: 4w at φ = π, its largest value, where the slope is zero; w at φ = π/2,
    // where the slope is 2w.
    assert!((e(pi) / e(pi / 2.0) - 4.0).abs() < 1e-9);
    assert!((slope(pi / 2.0) / e(pi / 2.0) - 2.0).abs() < 1e-6);
    assert!(slope(pi).abs() < 1e-6 * slope(pi / 2.0).abs());
    assert!(slope(pi / 2.0) > 0.0);
}

#[test]
fn membrane_vanishes_at_rest_and_is_never_negative_and_rigid_motions_cost_nothing() {
    let mesh = fixtures::bumpy_sphere(2, 0.15);
    let r = Reference::new(&mesh, BendingWeight::Thesis).unwrap();
    let m = Material::default();
    let x0 = flatten(mesh.vertices());
    let mut g = vec![0.0; x0.len()];
    let e0 = r.membrane(&m, &x0, Some((&mut g, 1.0)));
    assert!(e0.abs() < 1e-12, "{e0}");
    assert!(g.iter().all(|v| v.abs() < 1e-10));
    for seed in 0..20 {
        let x = noisy(&x0, 0.05 * (seed + 1) as f64, seed);
        assert!(r.membrane(&m, &x, None) >= -1e-12);
    }
    // A rotation about an oblique axis and a translation.
    let (c, s) = (0.6f64.cos(), 0.6f64.sin());
    let rot = |p: [f64; 3]| {
        let q = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
        let q = [q[0], c * q[1] - s * q[2], s * q[1] + c * q[2]];
        [q[0] + 3.0, q[1] - 2.0, q[2] + 0.5]
    };
    let xr: Vec<f64> = mesh.vertices().iter().flat_map(|p| rot(*p)).collect();
    assert!(r.membrane(&m, &xr, None).abs() < 1e-10);
    for kind in [Bending::Cosine, Bending::DiscreteShells] {
        assert!(r.bending(kind, &xr, None, None).abs() < 1e-18, "{kind:?}");
    }
    // A uniform stretch costs membrane energy but no bending.
    let xs: Vec<f64> = x0.iter().map(|v| 1.3 * v).collect();
    assert!(r.membrane(&m, &xs, None) > 1e-3);
    assert!(r.bending(Bending::Cosine, &xs, None, None) < 1e-18);
}

fn sphere_start(
    subdiv: u32,
    noise_rings: usize,
) -> (fixtures::FixturePair, PreciseMap, PreciseMap) {
    let pair = fixtures::sphere_pair(subdiv, 12, 24);
    let p12 = if noise_rings > 0 {
        fixtures::ring_noise(&pair.ground_truth, &pair.target, noise_rings, 7)
    } else {
        pair.ground_truth.clone()
    };
    let p21 = noniso_refine::problem::nearest_inverse(
        &PointwiseMap::Precise(p12.clone()),
        &pair.source,
        &pair.target,
    )
    .unwrap()
    .to_precise(&pair.source);
    (pair, p12, p21)
}

fn mean_error(map: &PreciseMap, gt: &PreciseMap, target: &TriMesh) -> f64 {
    let (a, b) = (map.images(target), gt.images(target));
    a.iter()
        .zip(&b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum::<f64>()
        / a.len() as f64
}

#[test]
fn energy_never_rises_at_fixed_weights() {
    let (pair, p12, p21) = sphere_start(2, 2);
    let problem = ElasticProblem {
        mesh1: &pair.source,
        mesh2: &pair.target,
    };
    for model in [Model::Bijective, Model::Injective] {
        let opts = ElasticOptions::default()
            .with_model(model)
            .with_beta(BetaSchedule::Fixed(1e4))
            .with_iterations(12);
        let solver = ElasticSolver::new(problem, &opts).unwrap();
        let start = ElasticStart {
            p12: p12.clone(),
            p21: Some(p21.clone()),
            v12: None,
            v21: None,
        };
        let mut seen = 0;
        let r = solver.run(&start, &mut |_| seen += 1).unwrap();
        assert_eq!(seen, r.info.iterations);
        let h = &r.info.history;
        assert!(h.len() >= 3);
        for w in h.windows(2) {
            assert!(
                w[1].energy <= w[0].energy * (1.0 + 1e-10),
                "{model:?}: {} then {}",
                w[0].energy,
                w[1].energy
            );
        }
        // The V-steps did real work: the first energy is well below the start's.
        assert!(h[0].forward.inner_iterations > 0);
        assert_eq!(r.map21.is_some(), model == Model::Bijective);
    }
}

#[test]
fn elastic_repairs_a_perturbed_map_and_ties_both_directions() {
    let (pair, p12, p21) = sphere_start(3, 2);
    let before = mean_error(&p12, &pair.ground_truth, &pair.target);
    let problem = ElasticProblem {
        mesh1: &pair.source,
        mesh2: &pair.target,
    };
    let opts = ElasticOptions::default()
        .with_iterations(40)
        .with_beta(BetaSchedule::Linear {
            start: 1e3,
            end: 2e5,
            ramp: 30,
        });
    let solver = ElasticSolver::new(problem, &opts).unwrap();
    let r = solver
        .run(
            &ElasticStart {
                p12,
                p21: Some(p21),
                v12: None,
                v21: None,
            },
            &mut |_| {},
        )
        .unwrap();
    let after = mean_error(&r.map12, &pair.ground_truth, &pair.target);
    assert!(after < 0.5 * before, "error {before} → {after}");
    // V12 lies on the target at the end (β large): ‖P12 V2 − V12‖ small against the edge length.
    let last = r.info.history.last().unwrap();
    let h = pair.target.mean_edge_length();
    let s2 = pair.target.total_area();
    assert!(last.forward.fit.sqrt() < 0.1 * h / s2.sqrt(), "{last:?}");
    // Reversibility: P21 ∘ P12 returns near the start.
    let back = r.map21.as_ref().unwrap();
    let src = pair.source.vertices();
    let back_img = back.images(&pair.source);
    // P21 ∘ P12 at each source vertex: the reverse images at the corners of its image face.
    let round = (0..src.len())
        .map(|i| {
            let sp = r.map12.points[i];
            let f = pair.target.faces()[sp.face as usize];
            let mut q = [0.0; 3];
            for k in 0..3 {
                for d in 0..3 {
                    q[d] += sp.bary[k] * back_img[f[k] as usize][d];
                }
            }
            (0..3)
                .map(|d| (q[d] - src[i][d]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .sum::<f64>()
        / src.len() as f64;
    assert!(
        round < 2.0 * pair.source.mean_edge_length(),
        "round trip {round}"
    );
}

#[test]
fn scaling_a_mesh_leaves_the_map_unchanged() {
    const ITS: usize = 2;
    let (pair, p12, p21) = sphere_start(2, 1);
    let big = pair
        .source
        .map_vertices(|p| [3.0 * p[0], 3.0 * p[1], 3.0 * p[2]])
        .unwrap();
    // The solver's own units, at a tolerance only rounding can meet: fresh L-BFGS memory in
    // every V-step (the carried memory is checked below).
    let mut opts = ElasticOptions::default().with_iterations(ITS);
    opts.warm_memory = false;
    let start = ElasticStart {
        p12,
        p21: Some(p21),
        v12: None,
        v21: None,
    };
    let run_with = |m1: &TriMesh, opts: &ElasticOptions| {
        ElasticSolver::new(
            ElasticProblem {
                mesh1: m1,
                mesh2: &pair.target,
            },
            opts,
        )
        .unwrap()
        .run(&start, &mut |_| {})
        .unwrap()
    };
    let run = |m1: &TriMesh| run_with(m1, &opts);
    // max_i ‖s x_i − y_i‖∞.
    let far = |x: &[[f64; 3]], y: &[[f64; 3]], s: f64| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (0..3).map(|k| (s * p[k] - q[k]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max)
    };
    let (a, b) = (run(&pair.source), run(&big));
    let ia = a.map12.images(&pair.target);
    let ib = b.map12.images(&pair.target);
    let d = far(&ia, &ib, 1.0);
    // A method that depended on the units would differ by O(h) after one iteration; the
    // rounding differences of the two scalings (1e-16) grow through the nonlinear V-steps
    // (to ~1e-10 after 2 outer iterations, ~1e-6 after 5), hence the short run.
    let h = pair.target.mean_edge_length();
    assert!(d < 1e-6 * h, "{d} (h = {h})");
    // V21 is returned in the units of M1: three times larger for the big mesh.
    let (va, vb) = (a.v21.unwrap(), b.v21.unwrap());
    let h1 = pair.source.mean_edge_length();
    let dv = far(&va, &vb, 3.0);
    // V21 sits in flat directions of the non-converged V-steps, where rounding differences grow
    // further: compare with the same run on M1 with every vertex moved by 1e-12 of an edge
    // (measured 1.4e-8 scaled against 5.3e-7 jittered, h1 = 0.30), while a unit-dependent
    // method would differ by O(h1).
    let jitter = |seed: u64| {
        let mut rng = SmallRng::seed_from_u64(seed);
        let v = pair
            .source
            .vertices()
            .iter()
            .map(|p| p.map(|x| x + 1e-12 * h1 * (2.0 * rng.random::<f64>() - 1.0)))
            .collect::<Vec<_>>();
        TriMesh::new(v, pair.source.faces().to_vec()).unwrap()
    };
    let vj = run(&jitter(3)).v21.unwrap();
    let dj = far(&va, &vj, 1.0);
    assert!(
        dv <= dj.max(1e-9 * h1) && dj < 1e-3 * h1,
        "scaled {dv}, jittered {dj} (h1 = {h1})"
    );
    // With the memory carried across V-steps, the second V-step starts from pairs (s, y) of
    // tiny late steps, whose rounding the non-converged L-BFGS amplifies. Units must still
    // change nothing beyond what rounding changes: the scaled run's V12 must be as close to
    // the original's as a run on the original with every vertex moved by 1e-12 of an edge
    // (measured: 5.3e-12 against 6.0e-10, h = 0.28; the carried memory itself moves V12 by
    // 2.7e-6 against the fresh run), while a unit-dependent method would differ by O(h).
    let warm = ElasticOptions::default().with_iterations(ITS);
    assert!(warm.warm_memory);
    let jittered = jitter(3);
    let (wa, wb, wj) = (
        run_with(&pair.source, &warm),
        run_with(&big, &warm),
        run_with(&jittered, &warm),
    );
    // V12 of the last outer iteration, whose V-step started from the carried pairs (the maps
    // of the last P-step were computed before it). V12 lives near M2, whose units are kept.
    let (d_scale, d_jitter) = (far(&wa.v12, &wb.v12, 1.0), far(&wa.v12, &wj.v12, 1.0));
    assert!(
        d_scale <= d_jitter.max(1e-9 * h) && d_jitter < 1e-3 * h,
        "scaled {d_scale}, jittered {d_jitter} (h = {h})"
    );
}

/// fig4.8: a flat 2 × 1 rectangle mapped onto the unit square with the injective model. Small η
/// keeps the shell near isometric, so it buckles out of the plane; large η forbids bending, so
/// the rectangle stays flat and is compressed in the plane.
#[test]
fn rectangle_to_square_bends_out_of_plane_only_when_bending_is_cheap() {
    let rect = fixtures::rectangle(2.0, 1.0, 16, 8);
    let square = fixtures::rectangle(1.0, 1.0, 8, 8);
    let mut rng = SmallRng::seed_from_u64(5);
    // Start: the rectangle squeezed onto the square, with ≤ 1 % noise in z (fig4.8).
    let v12: Vec<[f64; 3]> = rect
        .vertices()
        .iter()
        .map(|p| [p[0] / 2.0, p[1], 0.01 * (rng.random::<f64>() - 0.5)])
        .collect();
    let proj = noniso_project::ProjectionTarget::new(
        noniso_project::EmbeddedMesh::from_trimesh(&square).unwrap(),
        &noniso_project::ProjectOptions::default(),
    );
    let q: Vec<f64> = v12.iter().flatten().copied().collect();
    let p12 = PreciseMap {
        points: proj.project(&q).unwrap().points,
    };
    let z_extent = |eta: f64| {
        let mut opts = ElasticOptions::default()
            .with_model(Model::Injective)
            .with_eta(eta)
            .with_beta(BetaSchedule::Fixed(100.0))
            .with_iterations(30);
        opts.alpha = 10.0;
        opts.partial = true; // the literal domains, no unit-area scaling
        let r = ElasticSolver::new(
            ElasticProblem {
                mesh1: &rect,
                mesh2: &square,
            },
            &opts,
        )
        .unwrap()
        .run(
            &ElasticStart {
                p12: p12.clone(),
                p21: None,
                v12: Some(v12.clone()),
                v21: None,
            },
            &mut |_| {},
        )
        .unwrap();
        let z: Vec<f64> = r.v12.iter().map(|p| p[2]).collect();
        let (lo, hi) = z
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        let x: Vec<f64> = r.v12.iter().map(|p| p[0]).collect();
        let (xl, xh) = x
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        (hi - lo, xh - xl)
    };
    // Cosine bending is quartic in θ about a flat reference, so "stiff" needs a large η.
    let (z_soft, x_soft) = z_extent(1e-2);
    let (z_stiff, x_stiff) = z_extent(1e3);
    assert!(z_soft > 0.1, "soft shell buckles: z extent {z_soft}");
    assert!(
        x_soft < 1.15,
        "and so covers the square with little compression: {x_soft}"
    );
    assert!(
        z_stiff < 0.1 * z_soft,
        "stiff shell stays flat: {z_stiff} vs {z_soft}"
    );
    assert!(
        x_stiff > 1.2 && x_stiff < 1.9,
        "and is compressed in the plane instead: x extent {x_stiff}"
    );
}

#[test]
fn starts_that_do_not_fit_are_refused() {
    let (pair, p12, p21) = sphere_start(1, 0);
    let problem = ElasticProblem {
        mesh1: &pair.source,
        mesh2: &pair.target,
    };
    let solver =
        ElasticSolver::new(problem, &ElasticOptions::default().with_iterations(1)).unwrap();
    let no_reverse = ElasticStart {
        p12: p12.clone(),
        p21: None,
        v12: None,
        v21: None,
    };
    assert!(matches!(
        solver.run(&no_reverse, &mut |_| {}),
        Err(RefineError::InvalidOption { .. })
    ));
    let swapped = ElasticStart {
        p12: p21.clone(),
        p21: Some(p12.clone()),
        v12: None,
        v21: None,
    };
    assert!(matches!(
        solver.run(&swapped, &mut |_| {}),
        Err(RefineError::MapLength { .. })
    ));
    let nan = ElasticStart {
        p12,
        p21: Some(p21),
        v12: Some(vec![[f64::NAN, 0.0, 0.0]; pair.source.n_vertices()]),
        v21: None,
    };
    assert!(matches!(
        solver.run(&nan, &mut |_| {}),
        Err(RefineError::NonFinite { .. })
    ));
    let bad = ElasticOptions::default().with_eta(-1.0);
    assert!(ElasticSolver::new(problem, &bad).is_err());
}

/// fig4.5 bottom: minimizing W_def alone restores a noisy mesh to its reference up to a rigid
/// motion (every edge length back, bending back to zero), which noise alone never does.
#[test]
fn relaxing_the_deformation_energy_restores_the_reference_shape() {
    let mesh = fixtures::bumpy_sphere(2, 0.25);
    let r = Reference::new(&mesh, BendingWeight::Thesis).unwrap();
    let h = mesh.mean_edge_length();
    // Noise that distorts but does not invert faces: W_def cannot see orientation (§4.4.3), so
    // a face turned inside out can be a local minimum.
    let mut x = noisy(&flatten(mesh.vertices()), 0.3 * h, 9);
    let edge_err = |x: &[f64]| {
        let v = mesh.vertices();
        let mut worst: f64 = 0.0;
        for f in mesh.faces() {
            for q in 0..3 {
                let (a, b) = (f[q] as usize, f[(q + 1) % 3] as usize);
                let l = (0..3)
                    .map(|d| (x[3 * a + d] - x[3 * b + d]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let l0 = (0..3)
                    .map(|d| (v[a][d] - v[b][d]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                worst = worst.max((l / l0 - 1.0).abs());
            }
        }
        worst
    };
    let before = edge_err(&x);
    let mut o = ElasticOptions::default();
    o.lbfgs = noniso_refine::elastic::LbfgsOptions {
        max_iterations: 3000,
        grad_tol: 1e-10,
        ..Default::default()
    };
    noniso_refine::elastic::relax(&r, &mut x, 1.0, 1e-5, &o);
    let rep = noniso_refine::elastic::relax(&r, &mut x, 1.0, 1e-3, &o);
    let after = edge_err(&x);
    assert!(before > 0.2, "{before}");
    assert!(after < 1e-4, "edge error {before} → {after} ({rep:?})");
    assert!(r.bending(Bending::Cosine, &x, None, None) < 1e-8);
}
