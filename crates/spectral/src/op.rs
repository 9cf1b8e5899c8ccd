//! Symmetric linear operators applied to blocks of vectors: the interface the block Lanczos
//! eigensolver works on, with the shift-invert operator A^{1/2}(W − σA)^{-1}A^{1/2} of the
//! generalized Laplace–Beltrami problem W φ = λ A φ and a dense reference operator.

use faer::{Mat, MatMut, MatRef};

use crate::factor::SparseCholesky;

/// A symmetric linear operator on R^n applied to a block of vectors at a time.
///
/// Implementations must be symmetric (xᵀ(Op y) = (Op x)ᵀ y up to rounding); the eigensolver
/// relies on it.
pub trait SymmetricOp: Sync {
    /// Dimension n.
    fn dim(&self) -> usize;
    /// Writes `Op · x` into `out` (both n × m, m ≥ 1). Implementations may parallelize but
    /// should give results independent of the thread count.
    fn apply(&self, x: MatRef<'_, f64>, out: MatMut<'_, f64>);
}

/// A dense symmetric matrix as an operator (reference and tests).
#[derive(Debug, Clone)]
pub struct DenseSymOp {
    /// The matrix (n × n, symmetric).
    pub matrix: Mat<f64>,
}

impl SymmetricOp for DenseSymOp {
    fn dim(&self) -> usize {
        self.matrix.nrows()
    }
    fn apply(&self, x: MatRef<'_, f64>, out: MatMut<'_, f64>) {
        crate::dense::matmul_nn(out, faer::Accum::Replace, self.matrix.as_ref(), x, 1.0);
    }
}

/// The symmetric shift-invert operator T = A^{1/2} (W − σA)^{-1} A^{1/2} for a diagonal mass A.
/// Its eigenvalues are θ = 1/(λ − σ) for the pencil eigenvalues λ of (W, A); the eigenvectors
/// are x = A^{1/2} φ.
#[derive(Debug)]
pub struct ShiftInvertOp {
    chol: SparseCholesky,
    sqrt_mass: Vec<f64>,
}

impl ShiftInvertOp {
    /// Wraps a Cholesky factorization of W − σA and the diagonal mass.
    #[track_caller]
    pub fn new(chol: SparseCholesky, mass: &[f64]) -> Self {
        assert_eq!(
            chol.dim(),
            mass.len(),
            "ShiftInvertOp: mass length mismatch"
        );
        Self {
            chol,
            sqrt_mass: mass.iter().map(|m| m.sqrt()).collect(),
        }
    }
}

impl SymmetricOp for ShiftInvertOp {
    fn dim(&self) -> usize {
        self.sqrt_mass.len()
    }
    fn apply(&self, x: MatRef<'_, f64>, out: MatMut<'_, f64>) {
        use rayon::prelude::*;
        // Fixed groups of right-hand sides (independent of the thread count), each solved
        // sequentially in the factor's interleaved layout; groups run in parallel.
        let group = GROUP.min(SparseCholesky::max_interleaved());
        let mut groups = Vec::new();
        let mut rest = out;
        let mut j = 0;
        while j < x.ncols() {
            let len = group.min(x.ncols() - j);
            let (head, tail) = rest.split_at_col_mut(len);
            groups.push((j, head));
            rest = tail;
            j += len;
        }
        let solve = |(j0, g): (usize, MatMut<'_, f64>)| {
            let len = g.ncols();
            self.solve_group(x.subcols(j0, len), g);
        };
        if groups.len() == 1 {
            groups.into_iter().for_each(solve);
        } else {
            groups.into_par_iter().for_each(solve);
        }
    }
}

/// Right-hand sides per interleaved solve in [`ShiftInvertOp`].
const GROUP: usize = 16;

impl ShiftInvertOp {
    /// `out = A^{1/2} K⁻¹ A^{1/2} x` for at most [`SparseCholesky::max_interleaved`] columns:
    /// gathers the scaled, permuted rows into the interleaved layout, solves, scatters back.
    fn solve_group(&self, x: MatRef<'_, f64>, mut out: MatMut<'_, f64>) {
        let n = self.sqrt_mass.len();
        let len = x.ncols();
        let width = SparseCholesky::interleaved_width(len);
        let pat = self.chol.pattern();
        let (fwd, inv) = (pat.perm_fwd(), pat.perm_inv());
        let d = &self.sqrt_mass;
        let mut buf = vec![0.0; n * width];
        // Gather (scaled, permuted), one interleaved row at a time.
        let owned;
        let x = if (0..len).all(|c| x.col(c).try_as_col_major().is_some()) {
            x
        } else {
            owned = x.to_owned();
            owned.as_ref()
        };
        let cols: Vec<&[f64]> = (0..len)
            .map(|c| {
                x.col(c)
                    .try_as_col_major()
                    .expect("contiguous column")
                    .as_slice()
            })
            .collect();
        for (&src, chunk) in fwd.iter().zip(buf.chunks_exact_mut(width)) {
            let ds = d[src];
            for (b, xc) in chunk.iter_mut().zip(&cols) {
                *b = ds * xc[src];
            }
        }
        self.chol.solve_interleaved(&mut buf, width);
        // Scatter back (scaled, unpermuted).
        let contiguous = (0..len).all(|c| out.rb_mut().col_mut(c).try_as_col_major_mut().is_some());
        if contiguous {
            let mut outs: Vec<&mut [f64]> = out
                .col_iter_mut()
                .map(|c| {
                    c.try_as_col_major_mut()
                        .expect("contiguous column")
                        .as_slice_mut()
                })
                .collect();
            for (i, (&p, &di)) in inv.iter().zip(d).enumerate() {
                let row = &buf[p * width..p * width + len];
                for (oc, &v) in outs.iter_mut().zip(row) {
                    oc[i] = di * v;
                }
            }
        } else {
            for c in 0..len {
                let mut oc = out.rb_mut().col_mut(c);
                for (i, &p) in inv.iter().enumerate() {
                    oc[i] = d[i] * buf[p * width + c];
                }
            }
        }
    }
}

use faer::prelude::ReborrowMut;
