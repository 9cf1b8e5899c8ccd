//! Sparse symmetric factorizations used by the eigensolver: a supernodal Cholesky LLᵀ of the
//! shifted matrix W − σA (shift-invert, §2.2 uses the first k Laplace–Beltrami eigenpairs), and
//! the inertia (number of negative eigenvalues) of W − τA from a supernodal LBLᵀ
//! (Bunch–Kaufman pivoting inside supernodes), used for the Sylvester count check.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::lblt::factor::LbltParams;
use faer::linalg::cholesky::llt::factor::{LltParams, LltRegularization};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky, supernodal,
};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, MatMut, Par, Side, Spec};

use crate::error::{Result, SpectralError};
use noniso_mesh::SparseMat;

/// Returns `W − τ·diag(mass)` as a new sparse matrix (the diagonal is inserted where missing).
pub fn shifted_matrix(w: &SparseMat, mass: &[f64], tau: f64) -> SparseMat {
    let n = w.nrows();
    let wr = w.as_ref();
    let mut t = Vec::with_capacity(wr.compute_nnz() + n);
    for col in 0..n {
        for (&r, &v) in wr.row_idx_of_col_raw(col).iter().zip(wr.val_of_col(col)) {
            t.push(Triplet::new(r, col, v));
        }
        t.push(Triplet::new(col, col, -tau * mass[col]));
    }
    SparseColMat::try_new_from_triplets(n, n, &t).expect("indices are within the matrix")
}

/// Symbolic analysis (AMD ordering, supernodal structure) shared by every factorization of
/// matrices with the pattern of W + diag.
#[derive(Debug)]
pub struct SymbolicPattern {
    symbolic: SymbolicCholesky<usize>,
}

impl SymbolicPattern {
    /// Analyses the pattern of `k` (square, symmetric; only its lower triangle is read).
    pub fn new(k: &SparseMat) -> Result<Self> {
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic =
            factorize_symbolic_cholesky(k.symbolic(), Side::Lower, SymmetricOrdering::Amd, params)
                .map_err(|e| SpectralError::Factorization {
                    what: "symbolic analysis".into(),
                    message: format!("{e:?}"),
                })?;
        Ok(Self { symbolic })
    }

    /// Number of nonzeros stored in the factor.
    pub fn factor_len(&self) -> usize {
        self.symbolic.len_val()
    }
}

/// A numeric sparse Cholesky factorization K = LLᵀ (K symmetric positive definite) that solves
/// blocks of right-hand sides in place.
#[derive(Debug)]
pub struct SparseCholesky {
    pattern: std::sync::Arc<SymbolicPattern>,
    values: Vec<f64>,
    n: usize,
}

impl SparseCholesky {
    /// Factorizes `k` with a pattern analysed by [`SymbolicPattern::new`] on the same pattern.
    pub fn new(pattern: std::sync::Arc<SymbolicPattern>, k: &SparseMat, par: Par) -> Result<Self> {
        let sym = &pattern.symbolic;
        let mut values = vec![0.0; sym.len_val()];
        let req = sym.factorize_numeric_llt_scratch::<f64>(par, Spec::<LltParams, f64>::default());
        let mut mem = MemBuffer::new(req);
        sym.factorize_numeric_llt(
            &mut values,
            k.as_ref(),
            Side::Lower,
            LltRegularization::default(),
            par,
            MemStack::new(&mut mem),
            Spec::<LltParams, f64>::default(),
        )
        .map_err(|e| SpectralError::Factorization {
            what: "W − σA (Cholesky)".into(),
            message: format!("{e:?}; the shifted matrix is not positive definite"),
        })?;
        Ok(Self {
            pattern,
            values,
            n: k.nrows(),
        })
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Overwrites `rhs` (n × m) with K⁻¹ rhs.
    #[track_caller]
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>, par: Par) {
        assert_eq!(rhs.nrows(), self.n, "solve_in_place: row count mismatch");
        let sym = &self.pattern.symbolic;
        let req = sym.solve_in_place_scratch::<f64>(rhs.ncols(), par);
        let mut mem = MemBuffer::new(req);
        faer::sparse::linalg::cholesky::LltRef::new(sym, &self.values).solve_in_place_with_conj(
            Conj::No,
            rhs,
            par,
            MemStack::new(&mut mem),
        );
    }
}

/// Inertia of a symmetric matrix: counts of negative, zero and positive eigenvalues.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Inertia {
    /// Number of negative eigenvalues.
    pub negative: usize,
    /// Number of zero or non-finite pivots (a breakdown of the restricted pivoting: the count
    /// is then unreliable and the shift should be moved slightly).
    pub zero: usize,
    /// Number of positive eigenvalues.
    pub positive: usize,
}

/// Inertia of the symmetric matrix `k` (only the lower triangle is read) from a supernodal
/// LBLᵀ factorization with Bunch–Kaufman pivoting inside each supernode (faer's intranode
/// LBLᵀ). By Sylvester's law of inertia the block-diagonal B has the inertia of `k`; 2×2
/// blocks contribute one negative and one positive eigenvalue when their determinant is
/// negative, otherwise two of the sign of their diagonal.
pub fn inertia(pattern: &SymbolicPattern, k: &SparseMat, par: Par) -> Inertia {
    let sym = &pattern.symbolic;
    let n = k.nrows();
    let mut values = vec![0.0; sym.len_val()];
    let mut subdiag = vec![0.0; n];
    let mut fwd = vec![0usize; n];
    let mut inv = vec![0usize; n];
    let params = Spec::<LbltParams, f64>::default();
    let req = sym.factorize_numeric_intranode_lblt_scratch::<f64>(par, params);
    let mut mem = MemBuffer::new(req);
    let _ = sym.factorize_numeric_intranode_lblt(
        &mut values,
        &mut subdiag,
        &mut fwd,
        &mut inv,
        k.as_ref(),
        Side::Lower,
        par,
        MemStack::new(&mut mem),
        params,
    );
    let SymbolicCholeskyRaw::Supernodal(sn) = sym.raw() else {
        unreachable!("the pattern is always analysed as supernodal")
    };
    let lref = supernodal::SupernodalLdltRef::new(sn, &values);
    let mut out = Inertia {
        negative: 0,
        zero: 0,
        positive: 0,
    };
    let mut count = |d: f64| {
        if !d.is_finite() {
            out.zero += 1;
        } else if d < 0.0 {
            out.negative += 1;
        } else if d > 0.0 {
            out.positive += 1;
        } else {
            out.zero += 1;
        }
    };
    for s in 0..sn.n_supernodes() {
        let node = lref.supernode(s);
        let b = node.val();
        let start = node.start();
        let size = b.ncols();
        let mut i = 0;
        while i < size {
            let e = subdiag[start + i];
            if !e.is_finite() {
                count(f64::NAN);
                i += 1;
            } else if e == 0.0 || i + 1 >= size {
                count(b[(i, i)]);
                i += 1;
            } else {
                let d1 = b[(i, i)];
                let d2 = b[(i + 1, i + 1)];
                let det = d1 * d2 - e * e;
                if det < 0.0 {
                    count(-1.0);
                    count(1.0);
                } else if det > 0.0 {
                    count(d1);
                    count(d1);
                } else {
                    count(d1 + d2);
                    count(0.0);
                }
                i += 2;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use noniso_mesh::operators::sparse_from_triplets;

    /// 1-D Dirichlet Laplacian tridiag(-1, 2, -1) of size n: eigenvalues 2 − 2cos(jπ/(n+1)).
    fn path_laplacian(n: usize) -> SparseMat {
        let mut t = Vec::new();
        for i in 0..n {
            t.push((i, i, 2.0));
            if i + 1 < n {
                t.push((i, i + 1, -1.0));
                t.push((i + 1, i, -1.0));
            }
        }
        sparse_from_triplets(n, n, &t)
    }

    #[test]
    fn inertia_counts_eigenvalues_below_shift() {
        let n = 300;
        let w = path_laplacian(n);
        let mass = vec![1.0; n];
        let pat = SymbolicPattern::new(&w).unwrap();
        for &tau in &[0.000_5, 0.313, 1.0171, 1.713, 3.2, 4.5] {
            let expected = (1..=n)
                .filter(|&j| {
                    2.0 - 2.0 * (j as f64 * std::f64::consts::PI / (n as f64 + 1.0)).cos() < tau
                })
                .count();
            let k = shifted_matrix(&w, &mass, tau);
            let inn = inertia(&pat, &k, Par::Seq);
            assert_eq!(inn.negative, expected, "tau = {tau}");
            assert_eq!(inn.negative + inn.zero + inn.positive, n);
        }
    }

    #[test]
    fn cholesky_solves_spd_system() {
        let n = 200;
        let w = path_laplacian(n);
        let mass: Vec<f64> = (0..n).map(|i| 1.0 + (i % 7) as f64 * 0.1).collect();
        let k = shifted_matrix(&w, &mass, -0.5);
        let pat = std::sync::Arc::new(SymbolicPattern::new(&k).unwrap());
        let chol = SparseCholesky::new(pat, &k, Par::Seq).unwrap();
        let x_true = faer::Mat::<f64>::from_fn(n, 3, |i, j| ((i * (j + 2)) as f64 * 0.37).sin());
        let mut b = faer::Mat::<f64>::zeros(n, 3);
        faer::sparse::linalg::matmul::sparse_dense_matmul(
            b.as_mut(),
            faer::Accum::Replace,
            k.as_ref(),
            x_true.as_ref(),
            1.0,
            Par::Seq,
        );
        chol.solve_in_place(b.as_mut(), Par::Seq);
        let err = (&b - &x_true).norm_max();
        assert!(err < 1e-10, "solve error {err}");
    }

    #[test]
    fn cholesky_rejects_indefinite() {
        let n = 50;
        let w = path_laplacian(n);
        let k = shifted_matrix(&w, &vec![1.0; n], 1.0);
        let pat = std::sync::Arc::new(SymbolicPattern::new(&k).unwrap());
        assert!(SparseCholesky::new(pat, &k, Par::Seq).is_err());
    }
}
