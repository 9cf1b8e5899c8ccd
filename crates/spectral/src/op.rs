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
    /// Writes `Op · x` into `out` (both n × m, m ≥ 1).
    fn apply(&self, x: MatRef<'_, f64>, out: MatMut<'_, f64>, par: Par);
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
    fn apply(&self, x: MatRef<'_, f64>, out: MatMut<'_, f64>, par: Par) {
        faer::linalg::matmul::matmul(out, faer::Accum::Replace, self.matrix.as_ref(), x, 1.0, par);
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
        assert_eq!(chol.dim(), mass.len(), "ShiftInvertOp: mass length mismatch");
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
    fn apply(&self, x: MatRef<'_, f64>, mut out: MatMut<'_, f64>, par: Par) {
        let d = &self.sqrt_mass;
        for j in 0..x.ncols() {
            let xc = x.col(j);
            let mut oc = out.rb_mut().col_mut(j);
            for i in 0..d.len() {
                oc[i] = d[i] * xc[i];
            }
        }
        self.chol.solve_in_place(out.rb_mut(), par);
        for j in 0..out.ncols() {
            let mut oc = out.rb_mut().col_mut(j);
            for i in 0..d.len() {
                oc[i] *= d[i];
            }
        }
    }
}

use faer::prelude::ReborrowMut;
