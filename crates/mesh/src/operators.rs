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
    let cots = corner_cotangents(mesh);
    assemble_per_face(mesh, |f| {
        let mut k = [[0.0; 3]; 3];
        for c in 0..3 {
            let (i, j) = ((c + 1) % 3, (c + 2) % 3);
            let w = 0.5 * cots[f][c];
            k[i][j] -= w;
            k[j][i] -= w;
            k[i][i] += w;
            k[j][j] += w;
        }
        k
    })
}

/// Column pointers and sorted row indices of the vertex–vertex pattern (each vertex with
/// itself and its edge neighbours): the sparsity of W and of the Galerkin mass matrix.
fn vertex_pattern(mesh: &TriMesh) -> (Vec<usize>, Vec<usize>) {
    let n = mesh.n_vertices();
    let mut count = vec![0usize; n + 1];
    for t in mesh.faces() {
        for &v in t {
            count[v as usize + 1] += 3;
        }
    }
    for i in 0..n {
        count[i + 1] += count[i];
    }
    let mut fill = count.clone();
    let mut raw = vec![0usize; count[n]];
    for t in mesh.faces() {
        for &v in t {
            for &u in t {
                raw[fill[v as usize]] = u as usize;
                fill[v as usize] += 1;
            }
        }
    }
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::with_capacity(raw.len() / 2 + n);
    col_ptr.push(0);
    for v in 0..n {
        let seg = &mut raw[count[v]..count[v + 1]];
        seg.sort_unstable();
        let mut last = usize::MAX;
        for &u in seg.iter() {
            if u != last {
                row_idx.push(u);
                last = u;
            }
        }
        col_ptr.push(row_idx.len());
    }
    (col_ptr, row_idx)
}

/// Assembles Σ_f (local 3 × 3 matrix of face f, indexed by its corners) directly into the
/// compressed vertex pattern, without a triplet sort.
fn assemble_per_face(mesh: &TriMesh, local: impl Fn(usize) -> [[f64; 3]; 3]) -> SparseMat {
    let n = mesh.n_vertices();
    let (col_ptr, row_idx) = vertex_pattern(mesh);
    let mut val = vec![0.0; row_idx.len()];
    for (f, t) in mesh.faces().iter().enumerate() {
        let k = local(f);
        for (c, &col) in t.iter().enumerate() {
            let (s, e) = (col_ptr[col as usize], col_ptr[col as usize + 1]);
            let rows = &row_idx[s..e];
            for (r, &row) in t.iter().enumerate() {
                let pos = s + rows.partition_point(|&x| x < row as usize);
                val[pos] += k[r][c];
            }
        }
    }
    let sym = faer::sparse::SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    SparseColMat::new(sym, val)
}

/// Lumped (diagonal) mass matrix A: one third of the incident face areas.
pub fn vertex_lumped_mass_matrix(mesh: &TriMesh) -> SparseMat {
    sparse_diagonal(mesh.vertex_dual_areas())
}

/// Galerkin (consistent) mass matrix of piecewise-linear hat functions: A_f / 6 on the
/// diagonal and A_f / 12 off it, per face.
pub fn vertex_galerkin_mass_matrix(mesh: &TriMesh) -> SparseMat {
    let areas = mesh.face_areas();
    assemble_per_face(mesh, |f| {
        let a = areas[f];
        let mut k = [[a / 12.0; 3]; 3];
        for (i, row) in k.iter_mut().enumerate() {
            row[i] = a / 6.0;
        }
        k
    })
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

/// Conversions to and from `sprs::CsMat` (feature `sprs`), for code that holds sprs matrices.
#[cfg(feature = "sprs")]
pub mod sprs_interop {
    use super::SparseMat;
    use faer::sparse::{SparseColMat, SymbolicSparseColMat};

    /// Converts to a CSC `sprs::CsMat` (same entries, sorted indices).
    pub fn to_sprs(m: &SparseMat) -> sprs::CsMat<f64> {
        let r = m.as_ref();
        let mut indptr = Vec::with_capacity(r.ncols() + 1);
        let mut indices = Vec::with_capacity(r.compute_nnz());
        let mut data = Vec::with_capacity(r.compute_nnz());
        indptr.push(0);
        for c in 0..r.ncols() {
            let mut col: Vec<(usize, f64)> = r
                .row_idx_of_col_raw(c)
                .iter()
                .copied()
                .zip(r.val_of_col(c).iter().copied())
                .collect();
            col.sort_by_key(|x| x.0);
            for (i, v) in col {
                indices.push(i);
                data.push(v);
            }
            indptr.push(indices.len());
        }
        sprs::CsMat::new_csc((r.nrows(), r.ncols()), indptr, indices, data)
    }

    /// Converts any `sprs::CsMat` (CSR or CSC) to our faer matrix.
    pub fn from_sprs(m: &sprs::CsMat<f64>) -> SparseMat {
        let csc = m.to_csc();
        let (indptr, indices, data) = (csc.indptr(), csc.indices(), csc.data());
        let col_ptr: Vec<usize> = indptr
            .as_slice()
            .map(|s| s.to_vec())
            .unwrap_or_else(|| (0..=csc.cols()).map(|c| indptr.index(c)).collect());
        let base = col_ptr[0];
        let col_ptr: Vec<usize> = col_ptr.iter().map(|&p| p - base).collect();
        let sym = SymbolicSparseColMat::new_checked(
            csc.rows(),
            csc.cols(),
            col_ptr,
            None,
            indices.to_vec(),
        );
        SparseColMat::new(sym, data.to_vec())
    }
}
