//! sprs interop (feature `sprs`): W survives a round trip through `sprs::CsMat` and products
//! agree.
#![cfg(feature = "sprs")]

use noniso_mesh::fixtures;
use noniso_mesh::operators::{cotan_laplacian, spmv, sprs_interop};

#[test]
fn round_trip_through_sprs() {
    let m = fixtures::torus(1.0, 0.3, 16, 8);
    let w = cotan_laplacian(&m);
    let s = sprs_interop::to_sprs(&w);
    assert_eq!(s.nnz(), w.compute_nnz());
    let x: Vec<f64> = (0..m.n_vertices())
        .map(|i| (i as f64 * 0.37).sin())
        .collect();
    let y1 = spmv(&w, &x);
    let y2 = &s * &ndarray_free(&x);
    let mut dense = vec![0.0; y1.len()];
    for (i, v) in y2.iter() {
        dense[i] = *v;
    }
    for (a, b) in y1.iter().zip(&dense) {
        assert!((a - b).abs() < 1e-12);
    }
    let back = sprs_interop::from_sprs(&s);
    assert_eq!(spmv(&back, &x), y1);
}

fn ndarray_free(x: &[f64]) -> sprs::CsVec<f64> {
    sprs::CsVec::new(x.len(), (0..x.len()).collect(), x.to_vec())
}
