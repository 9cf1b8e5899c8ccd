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

/// X += D0m · (Γ_new − Γ_old) · Dm with the two products in f32 (the increment form of the GW
/// cost update, see [`crate::GwOptions::mixed_precision`]): the f32 rounding error is relative to
/// the increment, not to X.
#[derive(Debug)]
pub(crate) struct MixedProduct {
    n0: usize,
    n: usize,
    d0m: Vec<f32>,
    dm: Vec<f32>,
    delta: Vec<f32>,
    tmp: Vec<f32>,
    out: Vec<f32>,
}

impl MixedProduct {
    /// `d0m` is `n0 × n0`, `dm` is `n × n`.
    pub fn new(d0m: &ColMat, dm: &ColMat) -> Self {
        let (n0, n) = (d0m.nrows(), dm.nrows());
        let cast = |a: &ColMat| a.data().par_iter().map(|&x| x as f32).collect::<Vec<f32>>();
        Self {
            n0,
            n,
            d0m: cast(d0m),
            dm: cast(dm),
            delta: vec![0.0; n0 * n],
            tmp: vec![0.0; n0 * n],
            out: vec![0.0; n0 * n],
        }
    }

    /// `x += d0m · (new − old) · dm`.
    pub fn add_increment(&mut self, x: &mut ColMat, new: &ColMat, old: &ColMat) {
        let (n0, n) = (self.n0, self.n);
        self.delta
            .par_iter_mut()
            .zip(new.data().par_iter().zip(old.data().par_iter()))
            .for_each(|(d, (a, b))| *d = (a - b) as f32);
        let par = faer::get_global_parallelism();
        faer::linalg::matmul::matmul(
            MatMut::from_column_major_slice_mut(&mut self.tmp, n0, n),
            faer::Accum::Replace,
            MatRef::from_column_major_slice(&self.d0m, n0, n0),
            MatRef::from_column_major_slice(&self.delta, n0, n),
            1.0f32,
            par,
        );
        faer::linalg::matmul::matmul(
            MatMut::from_column_major_slice_mut(&mut self.out, n0, n),
            faer::Accum::Replace,
            MatRef::from_column_major_slice(&self.tmp, n0, n),
            MatRef::from_column_major_slice(&self.dm, n, n),
            1.0f32,
            par,
        );
        x.data_mut()
            .par_iter_mut()
            .zip(self.out.par_iter())
            .for_each(|(x, o)| *x += f64::from(*o));
    }
}
