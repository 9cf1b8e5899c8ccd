//! Deterministic parallel dense products for the eigensolver: row-chunked GEMMs whose chunking
//! does not depend on the thread count, so results are bitwise identical with 1 or N threads.

use faer::prelude::ReborrowMut;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use rayon::prelude::*;

/// Target rows per chunk of the row-parallel products.
const CHUNK: usize = 2048;

/// Fixed row chunks `(start, len)` of an n-row product. Their number depends only on n (never on
/// the thread pool): ⌈n / CHUNK⌉ rounded up to a multiple of 4 so that 2 or 4 threads get equal
/// shares, each chunk a multiple of 8 rows (the SIMD width).
fn row_chunks(n: usize) -> Vec<(usize, usize)> {
    let count = n.div_ceil(CHUNK);
    if count <= 1 {
        return vec![(0, n)];
    }
    let len = n.div_ceil(count.next_multiple_of(4)).next_multiple_of(8);
    let mut out = Vec::with_capacity(n.div_ceil(len));
    let mut r0 = 0;
    while r0 < n {
        let l = len.min(n - r0);
        out.push((r0, l));
        r0 += l;
    }
    out
}

/// Products below this many flops run their chunks on the calling thread: waking the pool
/// costs more than it saves for them. The chunking (and so the result) is the same either way.
const PAR_MIN_FLOPS: usize = 1 << 21;

/// `out = aᵀ b` for one row range, sequential. faer packs the left operand of a product, so the
/// operand with fewer columns is put on the left (for the tall-by-skinny products of the
/// eigensolver this avoids copying the whole basis): when q < p, bᵀ a is computed and stored
/// transposed.
fn tn_seq(mut out: MatMut<'_, f64>, a: MatRef<'_, f64>, b: MatRef<'_, f64>) {
    if b.ncols() < a.ncols() {
        faer::linalg::matmul::matmul(
            out.rb_mut().transpose_mut(),
            Accum::Replace,
            b.transpose(),
            a,
            1.0,
            Par::Seq,
        );
    } else {
        faer::linalg::matmul::matmul(out, Accum::Replace, a.transpose(), b, 1.0, Par::Seq);
    }
}

/// Returns `aᵀ b` (a: n × p, b: n × q) as a p × q matrix; partial products over fixed row
/// chunks (`row_chunks`) are summed in chunk order.
pub fn matmul_tn(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let n = a.nrows();
    let (p, q) = (a.ncols(), b.ncols());
    assert_eq!(b.nrows(), n, "matmul_tn: row mismatch");
    let chunks = row_chunks(n);
    let mut c = Mat::<f64>::zeros(p, q);
    if chunks.len() == 1 {
        tn_seq(c.as_mut(), a, b);
        return c;
    }
    let part = |(r0, len): (usize, usize)| {
        let mut out = Mat::<f64>::zeros(p, q);
        tn_seq(out.as_mut(), a.subrows(r0, len), b.subrows(r0, len));
        out
    };
    let parts: Vec<Mat<f64>> = if 2 * n * p * q < PAR_MIN_FLOPS {
        chunks.into_iter().map(part).collect()
    } else {
        chunks.into_par_iter().map(part).collect()
    };
    for part in &parts {
        c += part;
    }
    c
}

/// The Gram matrix `aᵀ a` (a: n × p), symmetric: only its lower triangle is computed (half the
/// flops of [`matmul_tn`]), over the same fixed row chunks, then mirrored.
pub fn gram(a: MatRef<'_, f64>) -> Mat<f64> {
    use faer::linalg::matmul::triangular::{BlockStructure, matmul as tri_matmul};
    let (n, p) = (a.nrows(), a.ncols());
    let part = |(r0, len): (usize, usize)| {
        let mut out = Mat::<f64>::zeros(p, p);
        let ac = a.subrows(r0, len);
        tri_matmul(
            out.as_mut(),
            BlockStructure::TriangularLower,
            Accum::Replace,
            ac.transpose(),
            BlockStructure::Rectangular,
            ac,
            BlockStructure::Rectangular,
            1.0,
            Par::Seq,
        );
        out
    };
    let chunks = row_chunks(n);
    let parts: Vec<Mat<f64>> = if chunks.len() == 1 || n * p * p < PAR_MIN_FLOPS {
        chunks.into_iter().map(part).collect()
    } else {
        chunks.into_par_iter().map(part).collect()
    };
    let mut c = Mat::<f64>::zeros(p, p);
    for part in &parts {
        for j in 0..p {
            for i in j..p {
                c[(i, j)] += part[(i, j)];
            }
        }
    }
    for j in 0..p {
        for i in 0..j {
            c[(i, j)] = c[(j, i)];
        }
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
    let chunks = row_chunks(n);
    if chunks.len() == 1 {
        faer::linalg::matmul::matmul(dst, accum, a, b, alpha, Par::Seq);
        return;
    }
    let mut parts = Vec::with_capacity(chunks.len());
    let mut rest = dst;
    for &(r0, len) in &chunks {
        let (head, tail) = rest.split_at_row_mut(len);
        parts.push((r0, head));
        rest = tail;
    }
    let part = |(r0, d): (usize, MatMut<'_, f64>)| {
        let len = d.nrows();
        faer::linalg::matmul::matmul(d, accum, a.subrows(r0, len), b, alpha, Par::Seq);
    };
    if 2 * n * a.ncols() * b.ncols() < PAR_MIN_FLOPS {
        parts.into_iter().for_each(part);
    } else {
        parts.into_par_iter().for_each(part);
    }
}

/// `a b` as a new matrix.
pub fn matmul(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(a.nrows(), b.ncols());
    matmul_nn(out.as_mut(), Accum::Replace, a, b, 1.0);
    out
}

/// `W X` for a sparse W (CSC). See [`scaled_sparse_times_dense`].
pub fn sparse_times_dense(w: &noniso_mesh::SparseMat, x: MatRef<'_, f64>) -> Mat<f64> {
    scaled_sparse_times_dense(w, None, x)
}

/// `D W D X` for a sparse W (CSC) and an optional diagonal D (`None`: the identity; with D, W
/// must be square). Columns of X are taken `SPMM_COLS` at a time: copied (scaled) into a
/// row-major buffer (rows padded to the SIMD width), every stored entry W_rk then adds one
/// scaled row of it to one row of the row-major result with SIMD multiply-adds, and the result
/// is copied (scaled) back. The two buffers are small and reused (fresh pages are costly).
/// Sequential (deterministic).
#[track_caller]
pub fn scaled_sparse_times_dense(
    w: &noniso_mesh::SparseMat,
    d: Option<&[f64]>,
    x: MatRef<'_, f64>,
) -> Mat<f64> {
    use faer::traits::pulp::{Arch, Simd, WithSimd};
    let (nr, nc, p) = (w.nrows(), w.ncols(), x.ncols());
    assert_eq!(x.nrows(), nc, "sparse_times_dense: shape mismatch");
    if let Some(d) = d {
        assert!(
            d.len() == nr && nr == nc,
            "scaled_sparse_times_dense: D must match a square W"
        );
    }
    let mut out = Mat::<f64>::zeros(nr, p);
    if p == 0 || nr == 0 {
        return out;
    }
    struct Lanes;
    impl WithSimd for Lanes {
        type Output = usize;
        #[inline(always)]
        fn with_simd<S: Simd>(self, _simd: S) -> usize {
            S::F64_LANES
        }
    }
    struct Kernel<'a> {
        w: faer::sparse::SparseColMatRef<'a, usize, f64>,
        xr: &'a [f64],
        or: &'a mut [f64],
        stride: usize,
    }
    impl WithSimd for Kernel<'_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: Simd>(self, simd: S) {
            let v = self.stride / S::F64_LANES;
            let (xs, _) = S::as_simd_f64s(self.xr);
            let (os, _) = S::as_mut_simd_f64s(self.or);
            for k in 0..self.w.ncols() {
                let xk = &xs[k * v..(k + 1) * v];
                let rows = self.w.row_idx_of_col_raw(k);
                for (&r, &val) in rows.iter().zip(self.w.val_of_col(k)) {
                    let a = simd.splat_f64s(val);
                    for (o, &b) in os[r * v..(r + 1) * v].iter_mut().zip(xk) {
                        *o = simd.mul_add_e_f64s(a, b, *o);
                    }
                }
            }
        }
    }
    let arch = Arch::new();
    let lanes = arch.dispatch(Lanes);
    let chunk = SPMM_COLS
        .next_multiple_of(lanes)
        .min(p.next_multiple_of(lanes));
    let mut xr = vec![0.0; nc * chunk];
    let mut or = vec![0.0; nr * chunk];
    let mut j0 = 0;
    while j0 < p {
        let len = chunk.min(p - j0);
        let stride = len.next_multiple_of(lanes);
        let (xr, or) = (&mut xr[..nc * stride], &mut or[..nr * stride]);
        to_row_major(x.subcols(j0, len), d, xr, stride);
        or.fill(0.0);
        arch.dispatch(Kernel {
            w: w.as_ref(),
            xr,
            or,
            stride,
        });
        from_row_major(or, d, stride, out.as_mut().subcols_mut(j0, len));
        j0 += len;
    }
    out
}

/// Columns per pass of [`scaled_sparse_times_dense`].
const SPMM_COLS: usize = 16;

/// Rows per block of the blocked transposes (a block of rows of the row-major buffer stays in
/// the L1 cache while the columns are walked).
const TRANSPOSE_ROWS: usize = 32;

/// Copies `D x` (x: n × p, D optional diagonal) into the row-major buffer `xr` (row i at
/// `xr[i * stride..][..p]`).
fn to_row_major(x: MatRef<'_, f64>, d: Option<&[f64]>, xr: &mut [f64], stride: usize) {
    let (n, p) = (x.nrows(), x.ncols());
    for (b, block) in xr.chunks_mut(TRANSPOSE_ROWS * stride).enumerate() {
        let r0 = b * TRANSPOSE_ROWS;
        let len = TRANSPOSE_ROWS.min(n - r0);
        for j in 0..p {
            let col = x.col(j).subrows(r0, len);
            for (i, row) in block.chunks_exact_mut(stride).enumerate() {
                row[j] = col[i];
            }
        }
        if let Some(d) = d {
            for (row, &di) in block.chunks_exact_mut(stride).zip(&d[r0..r0 + len]) {
                for v in &mut row[..p] {
                    *v *= di;
                }
            }
        }
    }
}

/// Inverse of [`to_row_major`]: copies `D xr` from the row-major buffer into `out` (n × p).
fn from_row_major(xr: &[f64], d: Option<&[f64]>, stride: usize, mut out: MatMut<'_, f64>) {
    let (n, p) = (out.nrows(), out.ncols());
    for (b, block) in xr.chunks(TRANSPOSE_ROWS * stride).enumerate() {
        let r0 = b * TRANSPOSE_ROWS;
        let len = TRANSPOSE_ROWS.min(n - r0);
        for j in 0..p {
            let mut col = out.rb_mut().col_mut(j).subrows_mut(r0, len);
            match d {
                Some(d) => {
                    for (i, (row, &di)) in block.chunks_exact(stride).zip(&d[r0..]).enumerate() {
                        col[i] = di * row[j];
                    }
                }
                None => {
                    for (i, row) in block.chunks_exact(stride).enumerate() {
                        col[i] = row[j];
                    }
                }
            }
        }
    }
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
