//! Contiguous column-major dense buffer used by the hot loops of Sinkhorn / GW (App. C).
//!
//! faer's owned `Mat` may pad its columns; the Sinkhorn sweeps want each column as one slice
//! and the whole matrix as one slice for parallel chunking, so the solvers keep their `n0 × n`
//! buffers here and hand faer views (`MatRef`/`MatMut`) to the GEMMs.

use faer::{Mat, MatMut, MatRef};
use rayon::prelude::*;

/// Column-major `nrows × ncols` matrix stored in one `Vec<f64>` (column stride = `nrows`).
#[derive(Debug, Clone, PartialEq)]
pub struct ColMat {
    nrows: usize,
    ncols: usize,
    data: Vec<f64>,
}

impl ColMat {
    /// All-zero matrix.
    pub fn zeros(nrows: usize, ncols: usize) -> Self {
        Self {
            nrows,
            ncols,
            data: vec![0.0; nrows * ncols],
        }
    }
    /// Matrix with every entry equal to `x`.
    pub fn filled(nrows: usize, ncols: usize, x: f64) -> Self {
        Self {
            nrows,
            ncols,
            data: vec![x; nrows * ncols],
        }
    }
    /// Copy of a faer view.
    pub fn from_ref(a: MatRef<'_, f64>) -> Self {
        let (nrows, ncols) = (a.nrows(), a.ncols());
        let mut data = Vec::with_capacity(nrows * ncols);
        for j in 0..ncols {
            for i in 0..nrows {
                data.push(a[(i, j)]);
            }
        }
        Self { nrows, ncols, data }
    }
    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.nrows
    }
    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.ncols
    }
    /// Column `j` as a slice.
    #[inline]
    pub fn col(&self, j: usize) -> &[f64] {
        &self.data[j * self.nrows..(j + 1) * self.nrows]
    }
    /// Column `j` as a mutable slice.
    #[inline]
    pub fn col_mut(&mut self, j: usize) -> &mut [f64] {
        &mut self.data[j * self.nrows..(j + 1) * self.nrows]
    }
    /// Entry (i, j).
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[j * self.nrows + i]
    }
    /// The whole storage.
    pub fn data(&self) -> &[f64] {
        &self.data
    }
    /// The whole storage, mutable.
    pub fn data_mut(&mut self) -> &mut [f64] {
        &mut self.data
    }
    /// Parallel iterator over mutable columns.
    pub fn par_cols_mut(&mut self) -> rayon::slice::ChunksMut<'_, f64> {
        let nr = self.nrows.max(1);
        self.data.par_chunks_mut(nr)
    }
    /// faer view.
    pub fn as_ref(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.data, self.nrows, self.ncols)
    }
    /// faer mutable view.
    pub fn as_mut(&mut self) -> MatMut<'_, f64> {
        MatMut::from_column_major_slice_mut(&mut self.data, self.nrows, self.ncols)
    }
    /// Owned faer copy.
    pub fn to_mat(&self) -> Mat<f64> {
        Mat::from_fn(self.nrows, self.ncols, |i, j| self.get(i, j))
    }
    /// Transposed copy.
    pub fn transpose(&self) -> Self {
        let mut t = Self::zeros(self.ncols, self.nrows);
        let nr = self.nrows;
        t.par_cols_mut().enumerate().for_each(|(i, col)| {
            for (j, x) in col.iter_mut().enumerate() {
                *x = self.data[j * nr + i];
            }
        });
        t
    }
}

/// `dst = alpha * a * b` with faer's parallel GEMM.
pub(crate) fn gemm(dst: &mut ColMat, a: MatRef<'_, f64>, b: MatRef<'_, f64>, alpha: f64) {
    faer::linalg::matmul::matmul(
        dst.as_mut(),
        faer::Accum::Replace,
        a,
        b,
        alpha,
        faer::get_global_parallelism(),
    );
}
