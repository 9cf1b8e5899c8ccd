//! Discrete differential operators (faer sparse matrices): the weak cotangent Laplacian W, the
//! lumped and Galerkin mass matrices, and the face gradient / weak divergence used by the heat
//! method.
//!
//! Sign convention: W is symmetric positive semi-definite with W 1 = 0,
//! (W u)_i = Σ_j w_ij (u_i − u_j), w_ij = (cot α_ij + cot β_ij) / 2. libigl's `cotmatrix` is −W.

use faer::sparse::{SparseColMat, Triplet};

use crate::geometry::{corner_cotangents, cross, face_corners, face_normals, sub};
use crate::trimesh::TriMesh;

/// Sparse matrix type used across noniso.
pub type SparseMat = SparseColMat<usize, f64>;

/// Builds an `nrows × ncols` sparse matrix from (row, col, value) triplets; duplicates are
/// summed.
#[track_caller]
pub fn sparse_from_triplets(nrows: usize, ncols: usize, t: &[(usize, usize, f64)]) -> SparseMat {
    let trip: Vec<Triplet<usize, usize, f64>> =
        t.iter().map(|&(r, c, v)| Triplet::new(r, c, v)).collect();
    SparseColMat::try_new_from_triplets(nrows, ncols, &trip)
        .expect("triplet indices are within the matrix shape")
}

/// A diagonal sparse matrix.
pub fn sparse_diagonal(d: &[f64]) -> SparseMat {
    let t: Vec<_> = d.iter().enumerate().map(|(i, &x)| (i, i, x)).collect();
    sparse_from_triplets(d.len(), d.len(), &t)
}

/// The weak cotangent Laplacian W (#V × #V), symmetric PSD, W 1 = 0.
pub fn cotan_laplacian(mesh: &TriMesh) -> SparseMat {
    let n = mesh.n_vertices();
    let cots = corner_cotangents(mesh);
    let mut t = Vec::with_capacity(mesh.n_faces() * 12);
    for (f, tri) in mesh.faces().iter().enumerate() {
        for c in 0..3 {
            let i = tri[(c + 1) % 3] as usize;
            let j = tri[(c + 2) % 3] as usize;
            let w = 0.5 * cots[f][c];
            t.push((i, j, -w));
            t.push((j, i, -w));
            t.push((i, i, w));
            t.push((j, j, w));
        }
    }
    sparse_from_triplets(n, n, &t)
}

/// Lumped (diagonal) mass matrix A: one third of the incident face areas.
pub fn vertex_lumped_mass_matrix(mesh: &TriMesh) -> SparseMat {
    sparse_diagonal(mesh.vertex_dual_areas())
}

/// Galerkin (consistent) mass matrix of piecewise-linear hat functions: A_f / 6 on the
/// diagonal and A_f / 12 off it, per face.
pub fn vertex_galerkin_mass_matrix(mesh: &TriMesh) -> SparseMat {
    let n = mesh.n_vertices();
    let mut t = Vec::with_capacity(mesh.n_faces() * 9);
    for (tri, &a) in mesh.faces().iter().zip(mesh.face_areas()) {
        for r in 0..3 {
            for c in 0..3 {
                let v = if r == c { a / 6.0 } else { a / 12.0 };
                t.push((tri[r] as usize, tri[c] as usize, v));
            }
        }
    }
    sparse_from_triplets(n, n, &t)
}

/// Face gradient operator G (3·#F × #V): rows 3f..3f+3 give the (constant) gradient of a
/// piecewise-linear function on face f, ∇u = Σ_c u_c (n × e_c) / (2 A_f), e_c the edge opposite
/// corner c oriented counter-clockwise.
pub fn face_gradient(mesh: &TriMesh) -> SparseMat {
    let nrm = face_normals(mesh);
    let areas = mesh.face_areas();
    let mut t = Vec::with_capacity(mesh.n_faces() * 9);
    for (f, tri) in mesh.faces().iter().enumerate() {
        let p = face_corners(mesh, f);
        for c in 0..3 {
            let e = sub(p[(c + 2) % 3], p[(c + 1) % 3]);
            let g = cross(nrm[f], e);
            for d in 0..3 {
                t.push((3 * f + d, tri[c] as usize, g[d] / (2.0 * areas[f])));
            }
        }
    }
    sparse_from_triplets(3 * mesh.n_faces(), mesh.n_vertices(), &t)
}

/// Weak divergence D = Gᵀ diag(face areas) (#V × 3·#F), so that W = D G. For a face vector
/// field X, −(D X)_i = ∫ φ_i div X (the integrated divergence against hat function i).
pub fn weak_divergence(mesh: &TriMesh, gradient: &SparseMat) -> SparseMat {
    let areas = mesh.face_areas();
    let g = gradient.as_ref();
    let mut t = Vec::with_capacity(g.compute_nnz());
    for col in 0..g.ncols() {
        let rows = g.row_idx_of_col_raw(col);
        let vals = g.val_of_col(col);
        for (&r, &v) in rows.iter().zip(vals) {
            t.push((col, r, v * areas[r / 3]));
        }
    }
    sparse_from_triplets(mesh.n_vertices(), 3 * mesh.n_faces(), &t)
}

/// y = M x for a sparse matrix and a dense vector.
pub fn spmv(m: &SparseMat, x: &[f64]) -> Vec<f64> {
    assert_eq!(m.ncols(), x.len(), "spmv: dimension mismatch");
    let mut y = vec![0.0; m.nrows()];
    let mr = m.as_ref();
    for col in 0..mr.ncols() {
        let xc = x[col];
        if xc == 0.0 {
            continue;
        }
        for (&r, &v) in mr.row_idx_of_col_raw(col).iter().zip(mr.val_of_col(col)) {
            y[r] += v * xc;
        }
    }
    y
}
