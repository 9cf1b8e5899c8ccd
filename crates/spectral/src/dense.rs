//! Deterministic parallel dense products for the eigensolver: row-chunked GEMMs whose chunking
//! does not depend on the thread count, so results are bitwise identical with 1 or N threads.

use faer::{Accum, Mat, MatMut, MatRef, Par};
use rayon::prelude::*;

/// Rows per chunk (fixed, independent of the thread pool).
const CHUNK: usize = 4096;

/// Returns `aᵀ b` (a: n × p, b: n × q) as a p × q matrix; partial products over fixed row
/// chunks are summed in chunk order.
pub fn matmul_tn(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let n = a.nrows();
    let (p, q) = (a.ncols(), b.ncols());
    assert_eq!(b.nrows(), n, "matmul_tn: row mismatch");
    let nchunks = n.div_ceil(CHUNK).max(1);
    if nchunks == 1 || rayon::current_num_threads() == 1 && n <= CHUNK {
        let mut c = Mat::<f64>::zeros(p, q);
        faer::linalg::matmul::matmul(c.as_mut(), Accum::Replace, a.transpose(), b, 1.0, Par::Seq);
        return c;
    }
    let parts: Vec<Mat<f64>> = (0..nchunks)
        .into_par_iter()
        .map(|c| {
            let r0 = c * CHUNK;
            let len = CHUNK.min(n - r0);
            let mut out = Mat::<f64>::zeros(p, q);
            faer::linalg::matmul::matmul(
                out.as_mut(),
                Accum::Replace,
                a.subrows(r0, len).transpose(),
                b.subrows(r0, len),
                1.0,
                Par::Seq,
            );
            out
        })
        .collect();
    let mut it = parts.into_iter();
    let mut c = it.next().expect("at least one chunk");
    for part in it {
        c += &part;
    }
    c
}

/// `dst (+)= alpha · a b` (a: n × p, b: p × q, dst: n × q), rows in parallel chunks.
pub fn matmul_nn(
    dst: MatMut<'_, f64>,
    accum: Accum,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    alpha: f64,
) {
    let n = a.nrows();
    assert_eq!(dst.nrows(), n, "matmul_nn: row mismatch");
    let mut chunks = Vec::new();
    let mut rest = dst;
    let mut r0 = 0;
    while r0 < n {
        let len = CHUNK.min(n - r0);
        let (head, tail) = rest.split_at_row_mut(len);
        chunks.push((r0, head));
        rest = tail;
        r0 += len;
    }
    chunks.into_par_iter().for_each(|(r0, d)| {
        let len = d.nrows();
        faer::linalg::matmul::matmul(d, accum, a.subrows(r0, len), b, alpha, Par::Seq);
    });
}

/// `a b` as a new matrix.
pub fn matmul(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(a.nrows(), b.ncols());
    matmul_nn(out.as_mut(), Accum::Replace, a, b, 1.0);
    out
}

/// `W X` for a sparse W, columns of X in parallel (each column sequential: deterministic).
pub fn sparse_times_dense(w: &noniso_mesh::SparseMat, x: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(w.nrows(), x.ncols());
    let cols: Vec<(usize, MatMut<'_, f64>)> = {
        let mut v = Vec::new();
        let mut rest = out.as_mut();
        let mut j = 0;
        let step = 4;
        while j < x.ncols() {
            let len = step.min(x.ncols() - j);
            let (head, tail) = rest.split_at_col_mut(len);
            v.push((j, head));
            rest = tail;
            j += len;
        }
        v
    };
    cols.into_par_iter().for_each(|(j, d)| {
        let len = d.ncols();
        faer::sparse::linalg::matmul::sparse_dense_matmul(
            d,
            Accum::Replace,
            w.as_ref(),
            x.subcols(j, len),
            1.0,
            Par::Seq,
        );
    });
    out
}

/// Eigendecomposition of a symmetric matrix (lower triangle read), sequential (deterministic):
/// eigenvalues ascending and the orthonormal eigenvectors as columns.
pub fn sym_eig(a: MatRef<'_, f64>) -> Result<(Vec<f64>, Mat<f64>), faer::linalg::evd::EvdError> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
    let n = a.nrows();
    let mut s = faer::diag::Diag::<f64>::zeros(n);
    let mut u = Mat::<f64>::zeros(n, n);
    let params = Default::default();
    let req = self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, Par::Seq, params);
    let mut mem = MemBuffer::new(req);
    self_adjoint_evd(
        a,
        s.as_mut(),
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut mem),
        params,
    )?;
    Ok(((0..n).map(|i| s[i]).collect(), u))
}
