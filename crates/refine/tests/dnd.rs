//! DND on fixture pairs with exact ground truth (thesis §2.1): deblurring the ground-truth
//! functional map recovers the map, precise recovery beats nearest-vertex and OBCS12
//! recoveries, and denoising reduces the error of a noisy map.

use std::sync::Arc;

use noniso_mesh::fixtures::{self, FixturePair};
use noniso_mesh::{PointwiseMap, PreciseMap, TriMesh};
use noniso_refine::dnd::{
    ConsistencyOptions, DndOptions, DndZoomOutOptions, Recovery, deblur, deblur_consistent,
    denoise, zoomout,
};
use noniso_refine::{PairProblem, Shape, Side};
use noniso_spectral::fmap::{VertexRecovery, pull_back};
use noniso_spectral::{EigenOptions, FunctionalMap};
use rand::{Rng, SeedableRng, rngs::SmallRng};

/// Mean Euclidean distance between the images of two maps, divided by √(target area).
fn mean_err(a: &PreciseMap, b: &PreciseMap, target: &TriMesh) -> f64 {
    let (ia, ib) = (a.images(target), b.images(target));
    let s: f64 = ia
        .iter()
        .zip(&ib)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum();
    s / ia.len() as f64 / target.total_area().sqrt()
}

/// Mean conformal distortion σ1/σ2 + σ2/σ1 − 2 of the map's image triangles (Hormann &
/// Greiner 2000), over source faces with non-degenerate images.
fn conformal(source: &TriMesh, map: &PreciseMap, target: &TriMesh) -> f64 {
    let img = map.images(target);
    let mut total = 0.0;
    let mut n = 0;
    for t in source.faces() {
        let p: Vec<[f64; 3]> = t.iter().map(|&v| source.vertices()[v as usize]).collect();
        let q: Vec<[f64; 3]> = t.iter().map(|&v| img[v as usize]).collect();
        let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let (e1, e2) = (sub(p[1], p[0]), sub(p[2], p[0]));
        let (f1, f2) = (sub(q[1], q[0]), sub(q[2], q[0]));
        let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        // Metric tensors in the edge basis: G = Eᵀ E, H = Fᵀ F; singular values² are the
        // eigenvalues of G⁻¹ H.
        let g = [dot(e1, e1), dot(e1, e2), dot(e2, e2)];
        let h = [dot(f1, f1), dot(f1, f2), dot(f2, f2)];
        let det_g = g[0] * g[2] - g[1] * g[1];
        let det_h = h[0] * h[2] - h[1] * h[1];
        if det_g <= 1e-300 || det_h <= 1e-300 {
            continue;
        }
        let tr = (g[2] * h[0] - 2.0 * g[1] * h[1] + g[0] * h[2]) / det_g;
        let det = det_h / det_g;
        let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
        let (l1, l2) = (tr / 2.0 + disc, (tr / 2.0 - disc).max(1e-300));
        let r = (l1 / l2).sqrt();
        total += r + 1.0 / r - 2.0;
        n += 1;
    }
    total / n as f64
}

struct Setup {
    pair: FixturePair,
    p: PairProblem,
}

/// The fixture pair at unit area with k1 / k2 eigenpairs.
fn setup(pair: FixturePair, k1: usize, k2: usize) -> Setup {
    let e = EigenOptions::default();
    let p = PairProblem::new(
        Arc::new(Shape::new(&pair.source, k1, &e, Side::Source).unwrap()),
        Arc::new(Shape::new(&pair.target, k2, &e, Side::Target).unwrap()),
    );
    let pair = FixturePair {
        source: p.source().mesh().clone(),
        target: p.target().mesh().clone(),
        ..pair
    };
    Setup { pair, p }
}

impl Setup {
    /// C12 (k1 × k2) of a precise map.
    fn fmap(&self, m: &PreciseMap, k1: usize, k2: usize) -> FunctionalMap {
        let pm = PointwiseMap::Precise(m.clone());
        FunctionalMap::from_pointwise(
            self.p.basis1(),
            self.p.basis2(),
            &pm,
            &self.pair.target,
            k1,
            k2,
        )
        .unwrap()
    }
    fn vertex(&self, c: &FunctionalMap, how: VertexRecovery) -> PreciseMap {
        c.to_vertex_map(self.p.basis1(), self.p.basis2(), &self.pair.target, how)
            .unwrap()
            .to_precise(&self.pair.target)
    }
}

#[test]
fn deblurring_the_ground_truth_recovers_it_better_than_nearest_neighbour() {
    let s = setup(fixtures::sphere_pair(3, 14, 28), 60, 30);
    let (src, tgt, gt) = (&s.pair.source, &s.pair.target, &s.pair.ground_truth);
    let c12 = s.fmap(gt, 60, 30);
    let precise = deblur(&s.p, &c12, &DndOptions::default()).unwrap();
    let e_precise = mean_err(&precise.map, gt, tgt);
    let vv = s.vertex(&c12, VertexRecovery::Adjoint);
    let e_vv = mean_err(&vv, gt, tgt);
    let c_sq = s.fmap(gt, 30, 30);
    let ob = s.vertex(&c_sq, VertexRecovery::Obcs);
    let e_ob = mean_err(&ob, gt, tgt);
    let (cd_p, cd_v) = (conformal(src, &precise.map, tgt), conformal(src, &vv, tgt));
    eprintln!(
        "error: precise {e_precise:.5}, vertex {e_vv:.5}, obcs12 {e_ob:.5}; conformal: precise {cd_p:.4}, vertex {cd_v:.4}"
    );
    // The target's mean edge is ~0.1 of √area: vertex maps cannot beat half of it.
    assert!(e_precise < 0.01, "precise error {e_precise}");
    assert!(
        e_precise < 0.5 * e_vv,
        "precise {e_precise} vs vertex {e_vv}"
    );
    assert!(e_precise < e_ob, "precise {e_precise} vs OBCS12 {e_ob}");
    assert!(cd_p < cd_v, "conformal precise {cd_p} vs vertex {cd_v}");
    let stats = precise.info.projection.unwrap();
    assert!(stats.fraction_faces_examined < 0.5, "{stats:?}");
    // Vertex-to-vertex recovery through the same entry point equals the adjoint NN map.
    let opts = DndOptions::default().with_recovery(Recovery::VertexToVertex);
    let r = deblur(&s.p, &c12, &opts).unwrap();
    assert_eq!(r.map.to_vertex_map(tgt), vv.to_vertex_map(tgt));
}

#[test]
fn denoising_reduces_the_error_of_a_noisy_map() {
    let s = setup(fixtures::disk_pair(12, 10), 40, 20);
    let (tgt, gt) = (&s.pair.target, &s.pair.ground_truth);
    // Noise: move each image to a random vertex of the 2-ring around its nearest vertex.
    let noisy = fixtures::ring_noise(gt, tgt, 2, 3);
    let e_noisy = mean_err(&noisy, gt, tgt);
    let noisy_map = PointwiseMap::Precise(noisy.clone());
    let r = denoise(&s.p, &noisy_map, &DndOptions::default().with_k(30, 20)).unwrap();
    let e_den = mean_err(&r.map, gt, tgt);
    eprintln!("noisy {e_noisy:.5} -> denoised {e_den:.5}");
    assert!(e_den < 0.7 * e_noisy, "noisy {e_noisy}, denoised {e_den}");
}

#[test]
fn icp_zoomout_and_consistency_run_and_improve_or_keep_the_energy() {
    // ZoomOut on an isometric pair with different tessellations: from a corrupted k = 10
    // functional map (ground truth + noise), ZoomOut to 30 must beat recovering it directly.
    let s = setup(fixtures::ellipsoid_pair(3, 14, 28, [1.4, 1.0, 0.7]), 40, 40);
    let (tgt, gt) = (&s.pair.target, &s.pair.ground_truth);
    let mut c10 = s.fmap(gt, 10, 10);
    let mut rng = SmallRng::seed_from_u64(11);
    for j in 1..10 {
        for i in 1..10 {
            c10.c12[(i, j)] += 0.15 * (rng.random::<f64>() - 0.5);
        }
    }
    let z = zoomout(&s.p, &c10, &DndZoomOutOptions::to(30, 5)).unwrap();
    assert_eq!(z.info.history.len(), 5);
    let last = z.info.history.last().unwrap();
    assert_eq!((last.k1, last.k2), (30, 30));
    let d10 = deblur(&s.p, &c10, &DndOptions::default()).unwrap();
    let (e10, ez) = (mean_err(&d10.map, gt, tgt), mean_err(&z.map, gt, tgt));
    eprintln!("k=10 deblur {e10:.5}, zoomout to 30 {ez:.5}");
    assert!(ez < e10, "zoomout {ez} vs k=10 {e10}");
    let s = setup(fixtures::sphere_pair(3, 14, 28), 40, 40);
    let (src, tgt, gt) = (&s.pair.source, &s.pair.target, &s.pair.ground_truth);
    // ICP keeps a record of every step.
    let opts = DndOptions::default().with_icp(3);
    let c20 = s.fmap(gt, 20, 20);
    let icp = deblur(&s.p, &c20, &opts).unwrap();
    assert!(icp.info.history.len() <= 4 && !icp.info.history.is_empty());
    // Consistency: alpha = 1 is plain deblurring; alpha < 1 can only lower the consistency
    // residual ‖Ψ1 − P12 Ψ2 C21‖² (the exact minimizer of αD + (1−α)C has C ≤ C at α = 1).
    let c12 = s.fmap(gt, 30, 20);
    let c21 = FunctionalMap::new(c12.c12.transpose().to_owned()).unwrap();
    let (a1, _) = deblur_consistent(&s.p, &c12, &c21, &ConsistencyOptions::with(1.0, 1)).unwrap();
    let plain = deblur(&s.p, &c12, &DndOptions::default()).unwrap();
    assert_eq!(a1.map, plain.map);
    let (m12, m21) =
        deblur_consistent(&s.p, &c12, &c21, &ConsistencyOptions::with(0.8, 1)).unwrap();
    assert_eq!(m21.map.points.len(), tgt.n_vertices());
    let (b1, b2) = (s.p.basis1(), s.p.basis2());
    let residual = |m: &PreciseMap| {
        let pb = pull_back(&PointwiseMap::Precise(m.clone()), tgt, b2, 20).unwrap();
        let pc = &pb * &c21.c12;
        (0..src.n_vertices())
            .map(|i| {
                b1.mass[i]
                    * (0..30)
                        .map(|j| (b1.evecs[(i, j)] - pc[(i, j)]).powi(2))
                        .sum::<f64>()
            })
            .sum::<f64>()
    };
    let (r1, r8) = (residual(&plain.map), residual(&m12.map));
    eprintln!("consistency residual: alpha=1 {r1:.5}, alpha=0.8 {r8:.5}");
    assert!(
        r8 <= r1 * (1.0 + 1e-9),
        "alpha 0.8 residual {r8} > alpha 1 residual {r1}"
    );
}

/// DND inside ICP from a descriptor map (not the ground truth): WKS + landmark WKM
/// descriptors on a non-isometric pair, C12 estimated at k = 20; ICP with the precise recovery
/// must lower the error of the plain deblurring of that C12, and its energy must fall.
#[test]
fn icp_from_a_descriptor_map_lowers_the_error() {
    let s = setup(fixtures::sphere_pair(3, 14, 28), 40, 40);
    let (tgt, gt) = (&s.pair.target, &s.pair.ground_truth);
    let lm_src: Vec<u32> = (0..8).map(|i| i * 80 + 3).collect();
    let lm: Vec<(u32, u32)> = lm_src
        .iter()
        .map(|&v| (v, gt.points[v as usize].nearest_corner_vertex(tgt)))
        .collect();
    let (b1, b2) = (s.p.basis1().truncate(20), s.p.basis2().truncate(20));
    let c0 = noniso_spectral::fmap::estimate_from_landmarks(&b1, &b2, &lm).unwrap();
    let plain = deblur(&s.p, &c0, &DndOptions::default()).unwrap();
    let icp = deblur(&s.p, &c0, &DndOptions::default().with_icp(8)).unwrap();
    let (e0, e1) = (mean_err(&plain.map, gt, tgt), mean_err(&icp.map, gt, tgt));
    let h = &icp.info.history;
    eprintln!(
        "descriptor map: deblur {e0:.4}, DND + ICP {e1:.4}; energies {:?}",
        h.iter().map(|x| x.energy).collect::<Vec<_>>()
    );
    assert!(e1 < 0.8 * e0, "ICP {e1} vs plain {e0}");
    assert!(h.len() >= 2);
    assert!(h.last().unwrap().energy < h[0].energy);
}
