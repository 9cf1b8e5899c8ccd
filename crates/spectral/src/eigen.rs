//! The generalized symmetric eigenproblem W φ = λ A φ of the Laplace–Beltrami operator (W the
//! weak cotangent Laplacian, A the lumped mass), solved for its first k eigenpairs by
//! shift-invert block Krylov–Schur on T = A^{1/2}(W − σA)^{-1}A^{1/2}, with true-residual
//! convergence and a Sylvester inertia check of the count. These eigenpairs are the spectral
//! bases of the functional maps in §2.1.2 and the spectral embeddings of §2.2 of the thesis.
//!
//! Scaling: the problem is solved internally for the mass normalized to unit total (the mesh
//! scaled to unit area), so the shift σ, the tolerance and the gap thresholds are
//! scale-invariant; eigenvalues and eigenvectors are returned for the input scale
//! (λ = λ̂ / ΣA, φ = φ̂ / √ΣA, φᵀAφ = I).
//!
//! Residual: for an A-normalized pair the reported relative residual is
//! ρ = ‖Wφ − λAφ‖_{A⁻¹} / (|λ̂| + 1) with ‖r‖²_{A⁻¹} = Σ r_i²/a_i and λ̂ the unit-area
//! eigenvalue (|λ − λ_true| ≤ ‖r‖_{A⁻¹} for the pencil, so ρ bounds the relative eigenvalue
//! error).

use std::sync::Arc;
use std::time::Instant;

use faer::{Mat, MatMut, MatRef, Par};

use crate::dense::{
    gram, matmul, matmul_tn, scaled_sparse_times_dense, sparse_times_dense, sym_eig,
};
use crate::lanczos::small_cholesky;

use crate::error::{Result, SpectralError};
use crate::factor::{Inertia, SparseCholesky, SymbolicPattern, inertia, shifted_matrix};
use crate::lanczos::{Control, LanczosOptions, RitzSnapshot, block_krylov_schur};
use crate::op::{ShiftInvertOp, SymmetricOp};
use noniso_mesh::SparseMat;

/// Options of [`generalized_eigen`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct EigenOptions {
    /// Shift σ of the shift-invert operator, in unit-area units (the problem is solved for the
    /// mass scaled to total 1). Must be below the spectrum (W PSD ⇒ any σ < 0). Default −1e-2,
    /// the value pyFM/scipy users pass to `eigsh(..., sigma=-0.01)`.
    pub shift: f64,
    /// Convergence tolerance on the relative residual ρ = ‖Wφ − λAφ‖_{A⁻¹}/(|λ̂|+1).
    /// Default 1e-10. A pair is accepted when ρ ≤ max(tol, floor) where
    /// floor = 8 ε ‖S‖/(|λ̂|+1) is the rounding level of the residual itself
    /// (S = Â^{-1/2} W Â^{-1/2}, ‖S‖ bounded by Gershgorin, ε = 2.2e-16); the floor matters for
    /// fine meshes (‖S‖ grows like #V).
    pub tol: f64,
    /// Extra Ritz vectors kept beyond k at every restart; `None` = max(k/2, 20).
    pub extra: Option<usize>,
    /// Block size b of the block Lanczos iteration; `None` = 8 for k ≤ 128, else 16
    /// (measured fastest on 5k–134k-vertex meshes).
    pub block_size: Option<usize>,
    /// Basis size m before a restart; `None` = max(2p, p + 8b) with p = k + extra (2.5p
    /// instead of 2p when p < 100).
    pub basis_size: Option<usize>,
    /// Maximum number of restarts. Default 100.
    pub max_restarts: usize,
    /// Verify the count with Sylvester's law of inertia (an LBLᵀ of W − τA). Default true.
    pub check_inertia: bool,
    /// How many times missed eigenvalues found by the inertia check are searched for again
    /// (growing the kept set). Default 3.
    pub max_rescues: usize,
    /// Relative gap (λ̂_j − λ̂_{j−1})/(|λ̂_j|+1) required to place the inertia shift τ between
    /// two computed eigenvalues. Default 1e-6.
    pub gap_tol: f64,
    /// Problems with at most this many rows are solved densely. Default 400.
    pub dense_threshold: usize,
    /// Seed of the random starting block. Default 0x5eed.
    pub seed: u64,
}

impl Default for EigenOptions {
    fn default() -> Self {
        Self {
            shift: -1e-2,
            tol: 1e-10,
            extra: None,
            block_size: None,
            basis_size: None,
            max_restarts: 100,
            check_inertia: true,
            max_rescues: 3,
            gap_tol: 1e-6,
            dense_threshold: 400,
            seed: 0x5eed,
        }
    }
}

/// Result of the Sylvester count check: the number of eigenvalues below τ equals the number of
/// negative pivots of an LBLᵀ factorization of W − τA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertiaCheck {
    /// Shift τ (input scale), placed in a gap above λ_k.
    pub tau: f64,
    /// Number of computed eigenvalues below τ.
    pub computed_below: usize,
    /// Inertia of W − τA (its negative count = true number of eigenvalues below τ).
    pub inertia: Inertia,
    /// `inertia.negative == computed_below` and no pivot breakdown.
    pub passed: bool,
}

/// Which solver produced the result.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EigenMethod {
    /// Dense symmetric eigendecomposition of A^{-1/2} W A^{-1/2} (small problems).
    Dense,
    /// Shift-invert block Krylov–Schur.
    ShiftInvertLanczos,
}

/// Wall-clock timings in seconds.
#[derive(Debug, Clone, Default)]
pub struct EigenTimings {
    /// Symbolic + numeric Cholesky of W − σA.
    pub factorization: f64,
    /// Operator applications (sparse triangular solves).
    pub operator: f64,
    /// Block Gram–Schmidt.
    pub orthogonalization: f64,
    /// Dense Rayleigh–Ritz problems.
    pub rayleigh_ritz: f64,
    /// Ritz vectors and restarts.
    pub restart: f64,
    /// True-residual evaluation.
    pub residuals: f64,
    /// Inertia factorizations.
    pub inertia: f64,
    /// Everything.
    pub total: f64,
}

/// Convergence information.
#[derive(Debug, Clone)]
pub struct EigenInfo {
    /// Solver used.
    pub method: EigenMethod,
    /// Restarts of the Krylov–Schur iteration.
    pub restarts: usize,
    /// Single-vector applications of the shift-invert operator.
    pub applications: usize,
    /// Basis size m and kept vectors p at the end.
    pub basis_size: usize,
    /// Kept Ritz vectors p = k + extra (+ growth from rescues).
    pub kept: usize,
    /// Relative residual ρ of every returned pair.
    pub residuals: Vec<f64>,
    /// Number of returned pairs with ρ ≤ max(tol, floor).
    pub converged: usize,
    /// Gershgorin bound of ‖S‖ = ‖Â^{-1/2} W Â^{-1/2}‖ (unit-area units) used for the floor.
    pub operator_norm_bound: f64,
    /// All k pairs converged and the inertia check (if enabled) passed.
    pub success: bool,
    /// The Sylvester check (None if disabled or dense).
    pub inertia_check: Option<InertiaCheck>,
    /// Times missed eigenvalues were searched for again.
    pub rescues: usize,
    /// True-residual evaluations (monitor calls that computed residuals).
    pub residual_evaluations: usize,
    /// Vectors passed through the subspace-iteration refinement (see `refine` in the source).
    pub refinements: usize,
    /// Timings.
    pub timings: EigenTimings,
}

/// First k eigenpairs of W φ = λ A φ.
#[derive(Debug, Clone)]
pub struct GeneralizedEigen {
    /// Eigenvalues λ, ascending.
    pub evals: Vec<f64>,
    /// Eigenvectors (n × k), A-orthonormal, in the order of `evals`.
    pub evecs: Mat<f64>,
    /// Convergence information.
    pub info: EigenInfo,
}

/// Validates inputs; returns the total mass.
fn validate(w: &SparseMat, mass: &[f64], k: usize) -> Result<f64> {
    let n = w.nrows();
    if w.ncols() != n {
        return Err(SpectralError::Shape {
            what: "W".into(),
            expected: "a square matrix".into(),
            got: format!("{} × {}", n, w.ncols()),
        });
    }
    if mass.len() != n {
        return Err(SpectralError::Shape {
            what: "mass".into(),
            expected: format!("{n} entries (rows of W)"),
            got: format!("{} entries", mass.len()),
        });
    }
    for (i, &m) in mass.iter().enumerate() {
        if !(m > 0.0 && m.is_finite()) {
            return Err(SpectralError::BadMass { index: i, value: m });
        }
    }
    let wr = w.as_ref();
    for col in 0..n {
        if let Some(p) = wr.val_of_col(col).iter().position(|v| !v.is_finite()) {
            return Err(SpectralError::NonFinite {
                what: format!("W column {col}"),
                index: wr.row_idx_of_col_raw(col)[p],
            });
        }
    }
    if k == 0 || k > n {
        return Err(SpectralError::TooManyEigenpairs {
            requested: k,
            dim: n,
        });
    }
    Ok(mass.iter().sum())
}

/// Gershgorin bound on the largest eigenvalue of Â^{-1/2} W Â^{-1/2}.
fn gershgorin(w: &SparseMat, mhat: &[f64]) -> f64 {
    let wr = w.as_ref();
    let mut rows = vec![0.0; mhat.len()];
    for col in 0..mhat.len() {
        for (&r, &v) in wr.row_idx_of_col_raw(col).iter().zip(wr.val_of_col(col)) {
            rows[r] += v.abs() / (mhat[r] * mhat[col]).sqrt();
        }
    }
    rows.into_iter().fold(0.0, f64::max)
}

/// Acceptance threshold of a pair with unit-area eigenvalue `lam`.
fn accept(tol: f64, norm_s: f64, lam: f64) -> f64 {
    tol.max(8.0 * f64::EPSILON * norm_s / (lam.abs() + 1.0))
}

/// Relative residuals ρ_i of the pairs (λ̂_i, Φ_i) for (W, Â): ‖WΦ_i − λ̂_i ÂΦ_i‖_{Â⁻¹}/(|λ̂_i|+1).
fn relative_residuals(w: &SparseMat, mass: &[f64], lam: &[f64], phi: MatRef<'_, f64>) -> Vec<f64> {
    let wphi = sparse_times_dense(w, phi);
    residuals_from(wphi.as_ref(), phi, mass, lam)
}

/// Computes the first `k` eigenpairs (smallest eigenvalues) of W φ = λ A φ for a symmetric
/// positive semi-definite sparse `w` and a positive diagonal mass `mass`.
///
/// Small problems (n ≤ `dense_threshold`, or too small for a Krylov basis) are solved densely.
/// Non-convergence is reported in `info.success`, not as an error.
///
/// # Errors
/// Wrong shapes, non-positive or non-finite mass, non-finite W entries, k = 0 or k > n, or a
/// failed Cholesky (W − σA not positive definite: W not PSD or σ not below the spectrum).
pub fn generalized_eigen(
    w: &SparseMat,
    mass: &[f64],
    k: usize,
    opts: &EigenOptions,
) -> Result<GeneralizedEigen> {
    let t_total = Instant::now();
    let total_mass = validate(w, mass, k)?;
    let n = w.nrows();
    let mhat: Vec<f64> = mass.iter().map(|m| m / total_mass).collect();
    let extra = opts.extra.unwrap_or((k / 2).max(20));
    let b = opts
        .block_size
        .unwrap_or(if k <= 128 { 8 } else { 16 })
        .max(1);
    let mut resolved = opts.clone();
    resolved.block_size = Some(b);
    let opts = &resolved;
    let p = (k + extra).min(n);
    // Measured: a relatively larger basis pays off for small p (fewer restarts).
    let auto_m = if p < 100 { 5 * p / 2 } else { 2 * p };
    let m = opts
        .basis_size
        .unwrap_or(auto_m.max(p + 8 * b))
        .max(p + 2 * b);
    let mut out = if n <= opts.dense_threshold || m + b > n {
        dense_eigen(w, &mhat, k, opts)?
    } else {
        lanczos_eigen(w, &mhat, k, p, m, opts)?
    };
    // Back to the input scale.
    for l in &mut out.evals {
        *l /= total_mass;
    }
    let s = 1.0 / total_mass.sqrt();
    out.evecs = &out.evecs * faer::Scale(s);
    if let Some(c) = &mut out.info.inertia_check {
        c.tau /= total_mass;
    }
    out.info.timings.total = t_total.elapsed().as_secs_f64();
    Ok(out)
}

fn dense_eigen(
    w: &SparseMat,
    mhat: &[f64],
    k: usize,
    opts: &EigenOptions,
) -> Result<GeneralizedEigen> {
    let n = w.nrows();
    let d: Vec<f64> = mhat.iter().map(|m| 1.0 / m.sqrt()).collect();
    let mut s = Mat::<f64>::zeros(n, n);
    let wr = w.as_ref();
    for col in 0..n {
        for (&r, &v) in wr.row_idx_of_col_raw(col).iter().zip(wr.val_of_col(col)) {
            s[(r, col)] += v * d[r] * d[col];
        }
    }
    let s = Mat::<f64>::from_fn(n, n, |i, j| 0.5 * (s[(i, j)] + s[(j, i)]));
    let (ev, u) = sym_eig(s.as_ref()).map_err(|e| SpectralError::DenseEigen(format!("{e:?}")))?;
    let evals: Vec<f64> = ev[..k].to_vec();
    let evecs = Mat::<f64>::from_fn(n, k, |i, j| u[(i, j)] * d[i]);
    let residuals = relative_residuals(w, mhat, &evals, evecs.as_ref());
    let norm_s = gershgorin(w, mhat);
    let converged = residuals
        .iter()
        .zip(&evals)
        .filter(|&(&r, &l)| r <= accept(opts.tol, norm_s, l))
        .count();
    Ok(GeneralizedEigen {
        evals,
        evecs,
        info: EigenInfo {
            method: EigenMethod::Dense,
            restarts: 0,
            applications: 0,
            basis_size: n,
            kept: k,
            residuals,
            converged,
            operator_norm_bound: norm_s,
            success: true,
            inertia_check: None,
            rescues: 0,
            residual_evaluations: 1,
            refinements: 0,
            timings: EigenTimings::default(),
        },
    })
}

/// One step of subspace iteration followed by Rayleigh–Ritz in the pencil (W, Â):
/// Φ' = (W − σÂ)⁻¹ Â Φ (computed as Â^{-1/2} T X), columns rescaled by λ_i − σ, then the
/// p × p problem Φ'ᵀWΦ' z = μ Φ'ᵀÂΦ' z. Removes the rounding-level high-frequency error that
/// limits the residual of shift-invert Ritz vectors (≈ ε‖S‖/|σ|). Returns λ, Φ and the relative
/// residuals ρ of the first `keep` refined pairs.
///
/// Everything is computed in the scaled variables B = Â^{1/2}Φ' (= T X diag(λ − σ)) and
/// S B = Â^{-1/2} W Φ': the Gram matrices are BᵀB and Bᵀ(SB), and for a refined pair
/// (μ, Φ'z) the residual W Φ'z − μ Â Φ'z = Â^{1/2}(SBz − μBz), whose Â⁻¹-norm is the plain
/// norm of SBz − μBz (so Φ'z and W Φ'z are never formed separately).
fn refine(
    op: &ShiftInvertOp,
    w: &SparseMat,
    inv_sqrt: &[f64],
    x: MatRef<'_, f64>,
    lam: &[f64],
    sigma: f64,
    keep: usize,
) -> Option<(Vec<f64>, Mat<f64>, Vec<f64>)> {
    use faer::linalg::triangular_solve::{
        solve_lower_triangular_in_place, solve_upper_triangular_in_place,
    };
    let (n, p) = (x.nrows(), x.ncols());
    let mut b = Mat::<f64>::zeros(n, p);
    op.apply(x, b.as_mut());
    for j in 0..p {
        let s = lam[j] - sigma;
        for v in col_mut(b.as_mut(), j) {
            *v *= s;
        }
    }
    // G_A = BᵀB and G_W = Bᵀ(SB); SB is formed a few columns at a time and not kept.
    let ga = gram(b.as_ref());
    let mut gw = Mat::<f64>::zeros(p, p);
    let mut j0 = 0;
    while j0 < p {
        let len = REFINE_COLS.min(p - j0);
        let sb = scaled_sparse_times_dense(w, Some(inv_sqrt), b.as_ref().subcols(j0, len));
        gw.as_mut()
            .subcols_mut(j0, len)
            .copy_from(matmul_tn(b.as_ref(), sb.as_ref()).as_ref());
        j0 += len;
    }
    let gw = Mat::<f64>::from_fn(p, p, |i, j| 0.5 * (gw[(i, j)] + gw[(j, i)]));
    // Reduction with the Cholesky factor G_A = RᵀR (G_A ≈ I: the columns are nearly
    // A-orthonormal): C = R⁻ᵀ G_W R⁻¹, C u = μ u, z = R⁻¹ u.
    let r = small_cholesky(ga.as_ref())?;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for j in 0..p {
        lo = lo.min(r[(j, j)]);
        hi = hi.max(r[(j, j)]);
    }
    if lo * lo <= 1e-12 * hi * hi {
        return None;
    }
    let mut t = gw;
    solve_lower_triangular_in_place(r.transpose(), t.as_mut(), Par::Seq);
    let mut c = t.transpose().to_owned();
    solve_lower_triangular_in_place(r.transpose(), c.as_mut(), Par::Seq);
    let c = Mat::<f64>::from_fn(p, p, |i, j| 0.5 * (c[(i, j)] + c[(j, i)]));
    let (mu, u) = sym_eig(c.as_ref()).ok()?;
    let q = keep.min(p);
    let mut z = u.as_ref().subcols(0, q).to_owned();
    solve_upper_triangular_in_place(r.as_ref(), z.as_mut(), Par::Seq);
    let mut bz = matmul(b.as_ref(), z.as_ref());
    drop(b);
    // Residuals ‖S Bz − μ Bz‖ / (|μ| + 1), S Bz again a few columns at a time.
    let mut res = Vec::with_capacity(q);
    let mut j0 = 0;
    while j0 < q {
        let len = REFINE_COLS.min(q - j0);
        let sbz = scaled_sparse_times_dense(w, Some(inv_sqrt), bz.as_ref().subcols(j0, len));
        for jj in 0..len {
            let m = mu[j0 + jj];
            let s: f64 = col(sbz.as_ref(), jj)
                .iter()
                .zip(col(bz.as_ref(), j0 + jj))
                .map(|(&a, &b)| (a - m * b) * (a - m * b))
                .sum();
            res.push(s.sqrt() / (m.abs() + 1.0));
        }
        j0 += len;
    }
    for j in 0..q {
        for (v, &d) in col_mut(bz.as_mut(), j).iter_mut().zip(inv_sqrt) {
            *v *= d;
        }
    }
    Some((mu[..q].to_vec(), bz, res))
}

/// Columns of SB formed at a time in [`refine`].
const REFINE_COLS: usize = 16;

/// Column `j` of a column-major matrix as a slice.
fn col(m: MatRef<'_, f64>, j: usize) -> &[f64] {
    m.col(j)
        .try_as_col_major()
        .expect("contiguous column")
        .as_slice()
}

/// Column `j` of a column-major matrix as a mutable slice.
fn col_mut(m: MatMut<'_, f64>, j: usize) -> &mut [f64] {
    m.col_mut(j)
        .try_as_col_major_mut()
        .expect("contiguous column")
        .as_slice_mut()
}

/// Residuals ρ_j from precomputed WΦ (columns in parallel).
fn residuals_from(
    wphi: MatRef<'_, f64>,
    phi: MatRef<'_, f64>,
    mass: &[f64],
    lam: &[f64],
) -> Vec<f64> {
    use rayon::prelude::*;
    (0..phi.ncols())
        .into_par_iter()
        .map(|j| {
            let l = lam[j];
            if !l.is_finite() {
                return f64::INFINITY;
            }
            let wc = wphi
                .col(j)
                .try_as_col_major()
                .expect("contiguous")
                .as_slice();
            let pc = phi
                .col(j)
                .try_as_col_major()
                .expect("contiguous")
                .as_slice();
            let mut s = 0.0;
            for ((&a, &b), &m) in wc.iter().zip(pc).zip(mass) {
                let r = a - l * m * b;
                s += r * r / m;
            }
            s.sqrt() / (l.abs() + 1.0)
        })
        .collect()
}

fn lanczos_eigen(
    w: &SparseMat,
    mhat: &[f64],
    k: usize,
    p: usize,
    m: usize,
    opts: &EigenOptions,
) -> Result<GeneralizedEigen> {
    let n = w.nrows();
    let sigma = opts.shift;
    let mut timings = EigenTimings::default();
    let t0 = Instant::now();
    let ksig = shifted_matrix(w, mhat, sigma);
    let pattern = Arc::new(SymbolicPattern::new(&ksig)?);
    let chol = SparseCholesky::new(pattern.clone(), &ksig, faer::Par::Seq)?;
    timings.factorization = t0.elapsed().as_secs_f64();
    let op = ShiftInvertOp::new(chol, mhat);
    let inv_sqrt: Vec<f64> = mhat.iter().map(|m| 1.0 / m.sqrt()).collect();
    let to_phi =
        |x: MatRef<'_, f64>| Mat::<f64>::from_fn(n, x.ncols(), |i, j| x[(i, j)] * inv_sqrt[i]);
    let lam_of = |theta: f64| {
        if theta > 0.0 {
            sigma + 1.0 / theta
        } else {
            f64::INFINITY
        }
    };
    let norm_s = gershgorin(w, mhat);

    let mut rescues = 0usize;
    let mut refinements = 0usize;
    let mut evaluations = 0usize;
    let mut check: Option<InertiaCheck> = None;
    // Best candidate so far: (λ̂, Φ̂, ρ).
    let mut cand: Option<(Vec<f64>, Mat<f64>, Vec<f64>)> = None;
    let mut t_res = 0.0;
    let mut t_inertia = 0.0;
    let lopts = LanczosOptions {
        block_size: opts.block_size.unwrap_or(8).max(1),
        basis_size: Some(m),
        max_restarts: opts.max_restarts,
        seed: opts.seed,
    };
    let conv_count = |res: &[f64], lam: &[f64]| {
        res.iter()
            .zip(lam)
            .take_while(|&(&r, &l)| r <= accept(opts.tol, norm_s, l))
            .count()
    };
    let mut monitor = |snap: &RitzSnapshot<'_>| -> Control {
        let pk = snap.vectors.ncols();
        // True residuals are evaluated only when the Krylov estimates say every wanted pair may
        // pass. For a Ritz pair (θ, x) of T with ‖Tx − θx‖ = e, one step of subspace iteration
        // (as in `refine`) gives φ' = Â^{-1/2}Tx/θ with (W − λÂ)φ' = −Â^{1/2}(Tx − θx)/θ², so
        // its relative residual is about e(λ̂ − σ)²/(|λ̂| + 1). Estimates are NaN after a
        // re-seeded basis: then the residuals are always evaluated.
        let may_pass = (0..k).all(|j| {
            let e = snap.estimates[j];
            let l = lam_of(snap.theta[j]);
            !e.is_finite()
                || e * (l - sigma).powi(2) / (l.abs() + 1.0) <= accept(opts.tol, norm_s, l)
        });
        if !may_pass {
            return Control::Continue;
        }
        let tr = Instant::now();
        evaluations += 1;
        let lam: Vec<f64> = snap.theta[..pk].iter().map(|&t| lam_of(t)).collect();
        // Refine in the span of all kept pairs (the extra vectors absorb the components along
        // the next eigenvectors), keep the wanted ones plus two blocks; the raw Ritz vectors
        // (residual floor ≈ ε‖S‖/|σ|) are the fallback when the refinement breaks down.
        let keep = (k + 2 * opts.block_size.unwrap_or(8).max(1)).min(pk);
        let c = match refine(&op, w, &inv_sqrt, snap.vectors, &lam, sigma, keep) {
            Some(refined) => {
                refinements += pk;
                refined
            }
            None => {
                let phi = to_phi(snap.vectors);
                let res = relative_residuals(w, mhat, &lam, phi.as_ref());
                (lam, phi, res)
            }
        };
        t_res += tr.elapsed().as_secs_f64();
        let conv = conv_count(&c.2, &c.0);
        let lam = c.0.clone();
        cand = Some(c);
        if conv < k {
            return Control::Continue;
        }
        if !opts.check_inertia {
            return Control::Stop;
        }
        // Place τ in the first clear gap at or above λ_k among converged values; if none,
        // between the last converged value and the next Ritz value.
        let gap_ok = |lo: f64, hi: f64| (hi - lo) > opts.gap_tol * (hi.abs() + 1.0);
        let mut j = None;
        for jj in k..conv {
            if gap_ok(lam[jj - 1], lam[jj]) {
                j = Some(jj);
                break;
            }
        }
        let (jb, hi) = match j {
            Some(jj) => (jj, lam[jj]),
            None if conv == lam.len() && snap.theta.len() > lam.len() => {
                (lam.len(), lam_of(snap.theta[lam.len()]))
            }
            None => return Control::Continue,
        };
        let ti = Instant::now();
        let mut tau = 0.5 * (lam[jb - 1] + hi);
        let mut inn = inertia(&pattern, &shifted_matrix(w, mhat, tau), faer::Par::Seq);
        for attempt in 1..4 {
            if inn.zero == 0 {
                break;
            }
            tau = lam[jb - 1] + (hi - lam[jb - 1]) * (0.5 + 0.1 * attempt as f64);
            inn = inertia(&pattern, &shifted_matrix(w, mhat, tau), faer::Par::Seq);
        }
        t_inertia += ti.elapsed().as_secs_f64();
        let passed = inn.zero == 0 && inn.negative == jb;
        check = Some(InertiaCheck {
            tau,
            computed_below: jb,
            inertia: inn,
            passed,
        });
        if !passed && inn.zero == 0 && inn.negative > jb && rescues < opts.max_rescues {
            rescues += 1;
            return Control::Grow(inn.negative - jb + opts.block_size.unwrap_or(8).max(1));
        }
        Control::Stop
    };
    let outcome = block_krylov_schur(&op, p, &lopts, &mut monitor);
    let st = outcome.stats;
    timings.operator = st.time_operator;
    timings.orthogonalization = st.time_orthogonalization;
    timings.rayleigh_ritz = st.time_rayleigh_ritz;
    timings.restart = st.time_restart;
    timings.residuals = t_res;
    timings.inertia = t_inertia;
    let (lam, phi, res) = match cand {
        Some(c) => c,
        None => {
            // The iteration ended (max_restarts) before any residual was evaluated.
            let lam: Vec<f64> = outcome.theta.iter().map(|&t| lam_of(t)).collect();
            let phi = to_phi(outcome.vectors.as_ref());
            let res = relative_residuals(w, mhat, &lam, phi.as_ref());
            (lam, phi, res)
        }
    };
    let evals: Vec<f64> = lam[..k].to_vec();
    let evecs = phi.as_ref().subcols(0, k).to_owned();
    let residuals: Vec<f64> = res[..k].to_vec();
    let converged = residuals
        .iter()
        .zip(&evals)
        .filter(|&(&r, &l)| r <= accept(opts.tol, norm_s, l))
        .count();
    let success = converged == k
        && st.stopped_by_monitor
        && (!opts.check_inertia || check.is_some_and(|c| c.passed));
    Ok(GeneralizedEigen {
        evals,
        evecs,
        info: EigenInfo {
            method: EigenMethod::ShiftInvertLanczos,
            restarts: st.restarts,
            applications: st.applications + refinements,
            basis_size: st.basis_size,
            kept: st.kept,
            residuals,
            converged,
            operator_norm_bound: norm_s,
            success,
            inertia_check: check,
            rescues,
            residual_evaluations: evaluations,
            refinements,
            timings,
        },
    })
}
