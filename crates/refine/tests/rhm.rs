//! RHM (thesis ch. 3) on fixture pairs with exact ground truth: the energy never increases at
//! a fixed β, the X-step is the exact minimizer of its block, the result does not depend on
//! the meshes' scales, RHM from a perturbed map reaches the exact map's error floor and is more
//! reversible than DND, and every initialization runs.

use std::sync::Arc;

use faer::Mat;
use noniso_mesh::fixtures::{self, FixturePair};
use noniso_mesh::{PointwiseMap, PreciseMap, TriMesh};
use noniso_refine::dnd::{DndOptions, denoise};
use noniso_refine::rhm::{BetaSchedule, RhmOptions, RhmProblem, RhmSolver, RhmStart, rhm};
use noniso_refine::{Init, PairProblem, Shape, Side};
use noniso_spectral::EigenOptions;
use noniso_spectral::embedding::{EmbeddingOptions, geodesic_embedding};
use rand::{Rng, SeedableRng, rngs::SmallRng};

fn problem(pair: &FixturePair, k: usize) -> PairProblem {
    let e = EigenOptions::default();
    PairProblem::new(
        Arc::new(Shape::new(&pair.source, k, &e, Side::Source).unwrap()),
        Arc::new(Shape::new(&pair.target, k, &e, Side::Target).unwrap()),
    )
}

/// Mean distance in R³ between the images of a map and of the ground truth, ÷ √area.
fn mean_err(map: &PreciseMap, gt: &PreciseMap, target: &TriMesh) -> f64 {
    let (a, b) = (map.images(target), gt.images(target));
    let s: f64 = a
        .iter()
        .zip(&b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum();
    s / a.len() as f64 / target.total_area().sqrt()
}

/// Mean round-trip distance |x − P21(P12(x))| ÷ √area over the source vertices.
fn round_trip(p12: &PreciseMap, p21: &PreciseMap, src: &TriMesh, tgt: &TriMesh) -> f64 {
    let img21 = p21.images(src);
    let s: f64 = p12
        .points
        .iter()
        .zip(src.vertices())
        .map(|(sp, x)| {
            let f = tgt.faces()[sp.face as usize];
            let mut y = [0.0; 3];
            for c in 0..3 {
                for d in 0..3 {
                    y[d] += sp.bary[c] * img21[f[c] as usize][d];
                }
            }
            ((y[0] - x[0]).powi(2) + (y[1] - x[1]).powi(2) + (y[2] - x[2]).powi(2)).sqrt()
        })
        .sum();
    s / src.n_vertices() as f64 / src.total_area().sqrt()
}

/// The ground truth moved to a random vertex of the 2-ring around its nearest vertex.
fn ring_noise(gt: &PreciseMap, tgt: &TriMesh, seed: u64) -> PreciseMap {
    fixtures::ring_noise(gt, tgt, 2, seed)
}

fn small_embedding() -> EmbeddingOptions {
    let mut e = EmbeddingOptions::default();
    e.samples = 120;
    e
}

#[test]
fn the_energy_never_increases_at_a_fixed_beta_and_the_x_step_is_exact() {
    let pair = fixtures::sphere_pair(3, 14, 28);
    let (m1, m2) = (&pair.source, &pair.target);
    let (e1, e2) = (
        geodesic_embedding(m1, &small_embedding()).unwrap(),
        geodesic_embedding(m2, &small_embedding()).unwrap(),
    );
    let pr = RhmProblem::new(m1, m2, e1.coords.as_ref(), e2.coords.as_ref()).unwrap();
    let opts = RhmOptions::default()
        .with_beta(BetaSchedule::Fixed(0.05))
        .with_iterations(12);
    let solver = RhmSolver::new(pr, &[], &opts).unwrap();
    let noisy = ring_noise(&pair.ground_truth, m2, 5);
    let start = RhmStart {
        p12: Some(noisy),
        p21: Some(
            noniso_refine::problem::nearest_inverse(
                &PointwiseMap::Precise(pair.ground_truth.clone()),
                m1,
                m2,
            )
            .unwrap()
            .to_precise(m1),
        ),
        ..Default::default()
    };
    let r = solver.run(&start, &mut |_| {}).unwrap();
    let e: Vec<f64> = r.info.history.iter().map(|h| h.energy).collect();
    eprintln!("energies at fixed β: {e:?}");
    for w in e.windows(2) {
        assert!(
            w[1] <= w[0] * (1.0 + 1e-10),
            "energy rose: {} -> {}",
            w[0],
            w[1]
        );
    }
    assert!(
        e.last().unwrap() < &(0.95 * e[0]),
        "the energy should fall: {e:?}"
    );
    // The last X-step minimized its block: moving X21 in any direction raises Ē (the X21
    // block's terms only: P's fixed).
    let (d, rr, q, _) = solver.energy_terms(&r.map12, &r.map21, r.x12.as_ref(), r.x21.as_ref());
    let total = |x21: &Mat<f64>| {
        let (d, rr, q, _) = solver.energy_terms(&r.map12, &r.map21, r.x12.as_ref(), x21.as_ref());
        opts.alpha * d + (1.0 - opts.alpha) * rr + 0.05 * q
    };
    let base = opts.alpha * d + (1.0 - opts.alpha) * rr + 0.05 * q;
    let mut rng = SmallRng::seed_from_u64(9);
    for _ in 0..5 {
        let z = Mat::<f64>::from_fn(r.x21.nrows(), r.x21.ncols(), |_, _| {
            rng.random_range(-1.0..1.0)
        });
        for eps in [1e-3, 1e-5] {
            let moved = &r.x21 + &z * faer::Scale(eps);
            assert!(
                total(&moved) >= base - 1e-13 * base,
                "X21 is not the block minimizer"
            );
        }
    }
}

/// (3.5)–(3.10) normalize every term by the areas: scaling M1 by 3 and M2 by 1/4 (and their
/// embeddings with them) leaves the alternation's maps and energies unchanged.
#[test]
fn scaling_the_meshes_leaves_the_maps_unchanged() {
    let pair = fixtures::disk_pair(8, 10);
    let (e1, e2) = (
        geodesic_embedding(&pair.source, &small_embedding()).unwrap(),
        geodesic_embedding(&pair.target, &small_embedding()).unwrap(),
    );
    let run = |c1: f64, c2: f64| {
        let m1 = pair
            .source
            .map_vertices(|p| [c1 * p[0], c1 * p[1], c1 * p[2]])
            .unwrap();
        let m2 = pair
            .target
            .map_vertices(|p| [c2 * p[0], c2 * p[1], c2 * p[2]])
            .unwrap();
        let (x1, x2) = (&e1.coords * faer::Scale(c1), &e2.coords * faer::Scale(c2));
        let pr = RhmProblem::new(&m1, &m2, x1.as_ref(), x2.as_ref()).unwrap();
        let solver = RhmSolver::new(pr, &[], &RhmOptions::default().with_iterations(15)).unwrap();
        let start = RhmStart {
            p12: Some(ring_noise(&pair.ground_truth, &m2, 3)),
            p21: Some(
                noniso_refine::problem::nearest_inverse(
                    &PointwiseMap::Precise(pair.ground_truth.clone()),
                    &m1,
                    &m2,
                )
                .unwrap()
                .to_precise(&m1),
            ),
            ..Default::default()
        };
        solver.run(&start, &mut |_| {}).unwrap()
    };
    let a = run(1.0, 1.0);
    let b = run(3.0, 0.25);
    // Compare image points (a point on an edge may be reported on either of its faces).
    let (ia, ib) = (a.map12.images(&pair.target), b.map12.images(&pair.target));
    let dev = ia
        .iter()
        .zip(&ib)
        .map(|(x, y)| (0..3).map(|c| (x[c] - y[c]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    let faces = a
        .map12
        .points
        .iter()
        .zip(&b.map12.points)
        .filter(|(x, y)| x.face == y.face)
        .count();
    eprintln!(
        "scale invariance: max image deviation {dev:.2e}, {faces}/{} rows on the same face",
        ia.len()
    );
    assert!(dev < 1e-7, "images moved by {dev}");
    for (x, y) in a.info.history.iter().zip(&b.info.history) {
        assert!(
            (x.energy - y.energy).abs() <= 1e-8 * x.energy,
            "energies {} vs {}",
            x.energy,
            y.energy
        );
    }
    // A mesh's embedding scales with it, up to a rigid motion (which no term of Ē sees):
    // compare distances between embedded vertices.
    // (On an asymmetric shape: on the disk, repeated MDS eigenvalues make the top-8 subspace
    // depend on rounding.)
    let shape = fixtures::asymmetric_pair(2, 10, 20).target;
    let e1 = geodesic_embedding(&shape, &small_embedding()).unwrap();
    let scaled = shape
        .map_vertices(|p| [3.0 * p[0], 3.0 * p[1], 3.0 * p[2]])
        .unwrap();
    let es = geodesic_embedding(&scaled, &small_embedding()).unwrap();
    let d = |x: &Mat<f64>, u: usize, v: usize| {
        (0..x.ncols())
            .map(|c| (x[(u, c)] - x[(v, c)]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let n = e1.coords.nrows();
    let mut dev: f64 = 0.0;
    for u in (0..n).step_by(7) {
        for v in 0..n {
            dev = dev.max((d(&es.coords, u, v) - 3.0 * d(&e1.coords, u, v)).abs());
        }
    }
    eprintln!("embedding of the scaled mesh vs 3 X1: max distance deviation {dev:.2e}");
    assert!(dev < 1e-8 * 3.0 * shape.total_area().sqrt());
}

/// From the ground truth moved by 2-ring noise, RHM reaches the floor of the exact map: the
/// error and the energy that RHM started from the ground truth itself ends at (on these pairs
/// the ground truth is not the minimizer of (3.11): the free boundary of the disk and the
/// near-conformal freedom of the sphere let the Dirichlet term slide it, by about 0.05). Its two
/// maps invert each other far better than DND's denoised pair does.
#[test]
fn rhm_from_a_noisy_map_reaches_the_floor_and_beats_dnd_reversibility() {
    for (pair, k) in [
        (fixtures::sphere_pair(3, 14, 28), 40),
        (fixtures::disk_pair(9, 12), 40),
    ] {
        let p = problem(&pair, k);
        let (m1, m2) = (p.source().mesh(), p.target().mesh());
        let gt = &pair.ground_truth;
        let noisy = ring_noise(gt, m2, 11);
        let mut opts = RhmOptions::default();
        opts.embedding = small_embedding();
        let init = Init::map(PointwiseMap::Precise(noisy.clone()));
        let out = rhm(&p, &init, &opts).unwrap();
        let r = &out.result;
        let exact = rhm(&p, &Init::map(PointwiseMap::Precise(gt.clone())), &opts)
            .unwrap()
            .result;
        let (e_noisy, e_rhm, e_floor) = (
            mean_err(&noisy, gt, m2),
            mean_err(&r.map12, gt, m2),
            mean_err(&exact.map12, gt, m2),
        );
        let (en_rhm, en_floor) = (
            r.info.history.last().unwrap().energy,
            exact.info.history.last().unwrap().energy,
        );
        let rt_rhm = round_trip(&r.map12, &r.map21, m1, m2);
        // DND both ways from the same start.
        let dopts = DndOptions::default().with_k(k, k * 3 / 4);
        let d12 = denoise(&p, &PointwiseMap::Precise(noisy.clone()), &dopts).unwrap();
        let q = p.reversed();
        let rev = init.reversed(&p).unwrap();
        let Init::Pointwise { map12: n21, .. } = rev else {
            panic!()
        };
        let d21 = denoise(&q, &n21, &dopts).unwrap();
        let e_dnd = mean_err(&d12.map, gt, m2);
        let rt_dnd = round_trip(&d12.map, &d21.map, m1, m2);
        eprintln!(
            "{}: noisy {e_noisy:.4}; RHM from noisy {e_rhm:.4} (Ē {en_rhm:.6e}, round trip {rt_rhm:.4}, {} iterations), RHM from the ground truth {e_floor:.4} (Ē {en_floor:.6e}); DND {e_dnd:.4} (round trip {rt_dnd:.4})",
            pair.name, r.info.iterations
        );
        assert!(
            e_rhm < e_floor * 1.1 + 1e-3,
            "{}: RHM {e_rhm} vs its floor {e_floor}",
            pair.name
        );
        assert!(
            (en_rhm - en_floor).abs() < 5e-3 * en_floor,
            "{}: Ē {en_rhm} vs {en_floor}",
            pair.name
        );
        assert!(e_rhm < e_noisy);
        assert!(
            rt_rhm < 0.25 * rt_dnd,
            "{}: RHM round trip {rt_rhm} vs DND {rt_dnd}",
            pair.name
        );
    }
}

#[test]
fn every_initialization_runs_and_the_weak_landmarks_pull() {
    let pair = fixtures::sphere_pair(3, 12, 24);
    let p = problem(&pair, 30);
    let m2 = p.target().mesh();
    let gt = &pair.ground_truth;
    let mut opts = RhmOptions::default().with_iterations(20);
    opts.embedding = small_embedding();
    let lm: Vec<(u32, u32)> = [0u32, 60, 200, 333, 500, 600, 120, 420]
        .iter()
        .map(|&v| (v, gt.points[v as usize].nearest_corner_vertex(m2)))
        .collect();
    let c12 = noniso_spectral::FunctionalMap::from_pointwise(
        p.basis1(),
        p.basis2(),
        &PointwiseMap::Precise(gt.clone()),
        m2,
        20,
        20,
    )
    .unwrap();
    for (name, init) in [
        ("landmarks", Init::Landmarks(lm.clone())),
        ("pointwise", Init::map(PointwiseMap::Precise(gt.clone()))),
        ("functional", Init::fmap(c12)),
    ] {
        let out = rhm(&p, &init, &opts).unwrap();
        let e = mean_err(&out.result.map12, gt, m2);
        eprintln!(
            "{name}: error {e:.4} after {} iterations",
            out.result.info.iterations
        );
        assert!(e < 0.1, "{name}: {e}");
        assert_eq!(out.result.map21.points.len(), m2.n_vertices());
    }
    assert!(rhm(&p, &Init::Automatic, &opts).is_err());
    // The weak landmark term (3.13) pulls the landmarks' images towards their targets.
    let far = |o: &RhmOptions| {
        let r = rhm(&p, &Init::Landmarks(lm.clone()), o).unwrap().result;
        let img = r.map12.images(m2);
        lm.iter()
            .map(|&(a, b)| {
                let (x, y) = (img[a as usize], m2.vertices()[b as usize]);
                ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt()
            })
            .sum::<f64>()
    };
    let mut strong = opts.clone();
    strong.landmark_weight = 10.0;
    let (loose, tight) = (far(&opts), far(&strong));
    eprintln!("landmark distance: γ = 0 {loose:.4}, γ = 10 {tight:.4}");
    assert!(tight < loose);
}
