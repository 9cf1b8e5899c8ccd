//! Symmetric linear operators applied to blocks of vectors: the interface the block Lanczos
//! eigensolver works on, with the shift-invert operator A^{1/2}(W − σA)^{-1}A^{1/2} of the
//! generalized Laplace–Beltrami problem W φ = λ A φ and a dense reference operator.

use faer::{Mat, MatMut, MatRef, Par};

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
        let d = &self.sqrt_mass;
        // Fixed groups of right-hand sides solved in parallel (each group sequentially), so the
        // result does not depend on the thread count.
        const GROUP: usize = 8;
        let mut groups = Vec::new();
        let mut rest = out;
        let mut j = 0;
        while j < x.ncols() {
            let len = GROUP.min(x.ncols() - j);
            let (head, tail) = rest.split_at_col_mut(len);
            groups.push((j, head));
            rest = tail;
            j += len;
        }
        groups.into_par_iter().for_each(|(j0, mut g)| {
            for jj in 0..g.ncols() {
                let xc = x.col(j0 + jj);
                let mut oc = g.rb_mut().col_mut(jj);
                for i in 0..d.len() {
                    oc[i] = d[i] * xc[i];
                }
            }
            self.chol.solve_in_place(g.rb_mut(), Par::Seq);
            for jj in 0..g.ncols() {
                let mut oc = g.rb_mut().col_mut(jj);
                for i in 0..d.len() {
                    oc[i] *= d[i];
                }
            }
        });
    }
}

use faer::prelude::ReborrowMut;
