//! Block Krylov–Schur eigensolver (thick-restart block Lanczos with full block
//! reorthogonalization) for the largest eigenvalues of a symmetric operator. Applied to the
//! shift-invert operator it yields the first Laplace–Beltrami eigenpairs used throughout the
//! thesis (functional maps §2.1.2, spectral embeddings §2.2).
//!
//! Algorithm (Zhou & Saad 2008, "Block Krylov–Schur method for large symmetric eigenvalue
//! problems"; Stewart 2001 for Krylov–Schur): the basis V (n × m) is grown block by block,
//! V_{j+1} R_j = T V_j − V H_{:,j}; the projection H = Vᵀ T V is filled from the Gram–Schmidt
//! coefficients. Orthogonalization is classical Gram–Schmidt applied twice to the whole block
//! with matrix–matrix products (BLAS-3), then a small in-block pass. When the basis is full the
//! Rayleigh–Ritz pairs of H are computed, a monitor (supplied by the caller) decides
//! convergence, and the p best Ritz vectors plus the next Krylov block are kept (thick restart).

use std::time::Instant;

use faer::{Accum, Mat, MatMut, MatRef};

use crate::dense::{matmul, matmul_nn, matmul_tn, sym_eig};

use crate::op::SymmetricOp;

/// Options of the block Krylov–Schur iteration.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct LanczosOptions {
    /// Block size b (vectors the operator is applied to at once). Default 8.
    pub block_size: usize,
    /// Maximum basis size m before a restart; `None` = max(2p, p + 3b) for p kept vectors.
    pub basis_size: Option<usize>,
    /// Maximum number of restarts. Default 200.
    pub max_restarts: usize,
    /// Seed of the random starting block. Default 0x5eed.
    pub seed: u64,
}

impl Default for LanczosOptions {
    fn default() -> Self {
        Self {
            block_size: 8,
            basis_size: None,
            max_restarts: 200,
            seed: 0x5eed,
        }
    }
}

/// What the monitor sees after each Rayleigh–Ritz step.
#[derive(Debug)]
pub struct RitzSnapshot<'a> {
    /// Restart index (0 for the first full basis).
    pub restart: usize,
    /// All Ritz values of the current basis, descending.
    pub theta: &'a [f64],
    /// The first p Ritz vectors (n × p), orthonormal, in the order of `theta`.
    pub vectors: MatRef<'a, f64>,
    /// Krylov residual estimates ‖T x − θ x‖ of the first p Ritz pairs (exact in exact
    /// arithmetic unless the basis was re-seeded by [`Control::Grow`]).
    pub estimates: &'a [f64],
}

/// Decision of the monitor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Restart and continue iterating.
    Continue,
    /// Stop and return the current Ritz pairs.
    Stop,
    /// Keep `n` more Ritz vectors from now on and add a fresh random block (used when a
    /// count check shows eigenvalues were missed).
    Grow(usize),
}

/// Timings (seconds) and counters of a run.
#[derive(Debug, Clone, Default)]
pub struct LanczosStats {
    /// Restarts performed.
    pub restarts: usize,
    /// Number of single-vector operator applications.
    pub applications: usize,
    /// Final basis size m.
    pub basis_size: usize,
    /// Final number of kept vectors p.
    pub kept: usize,
    /// Whether the monitor stopped the iteration (false: `max_restarts` reached).
    pub stopped_by_monitor: bool,
    /// Time in operator applications.
    pub time_operator: f64,
    /// Time in block Gram–Schmidt.
    pub time_orthogonalization: f64,
    /// Time in the dense Rayleigh–Ritz eigenproblems.
    pub time_rayleigh_ritz: f64,
    /// Time forming Ritz vectors and restarting.
    pub time_restart: f64,
    /// Time in the monitor.
    pub time_monitor: f64,
}

/// Result of [`block_krylov_schur`].
#[derive(Debug, Clone)]
pub struct LanczosOutcome {
    /// The p largest Ritz values, descending.
    pub theta: Vec<f64>,
    /// Their orthonormal Ritz vectors (n × p).
    pub vectors: Mat<f64>,
    /// Counters and timings.
    pub stats: LanczosStats,
}

/// Deterministic pseudo-random numbers (SplitMix64) for starting blocks.
#[derive(Debug, Clone)]
pub(crate) struct SplitMix(pub u64);

impl SplitMix {
    pub(crate) fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn col_slice<'a>(m: MatRef<'a, f64>, j: usize) -> &'a [f64] {
    m.col(j)
        .try_as_col_major()
        .expect("contiguous column")
        .as_slice()
}

fn col_slice_mut<'a>(m: MatMut<'a, f64>, j: usize) -> &'a mut [f64] {
    m.col_mut(j)
        .try_as_col_major_mut()
        .expect("contiguous column")
        .as_slice_mut()
}

/// Orthogonalizes the columns of `w` against `basis` (classical Gram–Schmidt twice, as two
/// matrix products each) and returns the accumulated coefficients basisᵀ w (before removal).
fn block_cgs2(basis: MatRef<'_, f64>, mut w: MatMut<'_, f64>) -> Mat<f64> {
    if basis.ncols() == 0 {
        return Mat::<f64>::zeros(0, w.ncols());
    }
    let mut c = matmul_tn(basis, w.rb());
    matmul_nn(w.rb_mut(), Accum::Add, basis, c.as_ref(), -1.0);
    let c2 = matmul_tn(basis, w.rb());
    matmul_nn(w.rb_mut(), Accum::Add, basis, c2.as_ref(), -1.0);
    c += &c2;
    c
}

/// One classical Gram–Schmidt pass of `w` against `basis` (two matrix products); returns the
/// removed coefficients.
fn block_cgs1(basis: MatRef<'_, f64>, mut w: MatMut<'_, f64>) -> Mat<f64> {
    let c = matmul_tn(basis, w.rb());
    matmul_nn(w.rb_mut(), Accum::Add, basis, c.as_ref(), -1.0);
    c
}

/// Upper-triangular Cholesky factor R (Rᵀ R = g) of a small SPD matrix, or None if a pivot is
/// not positive.
pub(crate) fn small_cholesky(g: MatRef<'_, f64>) -> Option<Mat<f64>> {
    let b = g.nrows();
    let mut r = Mat::<f64>::zeros(b, b);
    for j in 0..b {
        let mut d = g[(j, j)];
        for t in 0..j {
            d -= r[(t, j)] * r[(t, j)];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let djj = d.sqrt();
        r[(j, j)] = djj;
        for i in j + 1..b {
            let mut s = g[(j, i)];
            for t in 0..j {
                s -= r[(t, j)] * r[(t, i)];
            }
            r[(j, i)] = s / djj;
        }
    }
    Some(r)
}

/// Inverse of an upper-triangular matrix.
fn upper_inverse(r: MatRef<'_, f64>) -> Mat<f64> {
    let b = r.nrows();
    let mut x = Mat::<f64>::zeros(b, b);
    for j in 0..b {
        x[(j, j)] = 1.0 / r[(j, j)];
        for i in (0..j).rev() {
            let mut s = 0.0;
            for t in i + 1..=j {
                s += r[(i, t)] * x[(t, j)];
            }
            x[(i, j)] = -s / r[(i, i)];
        }
    }
    x
}

/// Upper-triangular factor of one Cholesky QR pass (from the Gram matrix of `q`), or None when
/// the block is too ill-conditioned for it (a pivot not positive, or a diagonal ratio below
/// 1e-5, i.e. cond(q) ≳ 1e5).
fn cholqr_factor(q: MatRef<'_, f64>) -> Option<Mat<f64>> {
    let g = matmul_tn(q, q);
    let r = small_cholesky(g.as_ref())?;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for j in 0..q.ncols() {
        lo = lo.min(r[(j, j)]);
        hi = hi.max(r[(j, j)]);
    }
    if lo <= 1e-5 * hi {
        return None;
    }
    Some(r)
}

/// Cholesky QR applied twice (BLAS-3): `out` = Q with `w` = Q R, using `w` as scratch for the
/// intermediate block. Returns None when the block is too ill-conditioned for it (then `w` is
/// unchanged, `out` is garbage and the column-wise path must be used).
fn block_cholqr2(mut w: MatMut<'_, f64>, mut out: MatMut<'_, f64>) -> Option<Mat<f64>> {
    let r1 = cholqr_factor(w.rb())?;
    matmul_nn(
        out.rb_mut(),
        Accum::Replace,
        w.rb(),
        upper_inverse(r1.as_ref()).as_ref(),
        1.0,
    );
    let r2 = cholqr_factor(out.rb())?;
    matmul_nn(
        w.rb_mut(),
        Accum::Replace,
        out.rb(),
        upper_inverse(r2.as_ref()).as_ref(),
        1.0,
    );
    out.copy_from(w.rb());
    Some(&r2 * &r1)
}

/// Orthonormalizes the columns of `w` in place after they were made orthogonal to `basis`;
/// returns R (b × b, upper triangular) with w_in = Q R. Columns that are numerically dependent
/// (norm below 1e-10 of `ref_norms`) are replaced by random vectors orthogonal to `basis` and
/// the previous columns, with a zero diagonal entry in R.
fn block_qr(
    basis: MatRef<'_, f64>,
    mut w: MatMut<'_, f64>,
    ref_norms: &[f64],
    rng: &mut SplitMix,
) -> Mat<f64> {
    let b = w.ncols();
    let n = w.nrows();
    let mut r = Mat::<f64>::zeros(b, b);
    for j in 0..b {
        for _pass in 0..2 {
            for i in 0..j {
                let (left, right) = w.rb_mut().split_at_col_mut(j);
                let qi = col_slice(left.rb(), i);
                let wj = col_slice_mut(right, 0);
                let s = dot(qi, wj);
                for (x, q) in wj.iter_mut().zip(qi) {
                    *x -= s * q;
                }
                r[(i, j)] += s;
            }
        }
        let nrm = col_slice(w.rb(), j)
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt();
        if nrm > 1e-10 * ref_norms[j] && nrm > 0.0 {
            r[(j, j)] = nrm;
            for x in col_slice_mut(w.rb_mut(), j) {
                *x /= nrm;
            }
            continue;
        }
        // Breakdown: an invariant subspace was found; continue with a random direction.
        for attempt in 0..4 {
            {
                let wj = col_slice_mut(w.rb_mut(), j);
                for x in wj.iter_mut() {
                    *x = rng.next_f64();
                }
            }
            let mut col = w.rb_mut().subcols_mut(j, 1);
            let _ = block_cgs2(basis, col.rb_mut());
            for _pass in 0..2 {
                for i in 0..j {
                    let (left, right) = w.rb_mut().split_at_col_mut(j);
                    let qi = col_slice(left.rb(), i);
                    let wj = col_slice_mut(right, 0);
                    let s = dot(qi, wj);
                    for (x, q) in wj.iter_mut().zip(qi) {
                        *x -= s * q;
                    }
                }
            }
            let nrm = col_slice(w.rb(), j)
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt();
            if nrm > 1e-3 || attempt == 3 {
                let inv = if nrm > 0.0 { 1.0 / nrm } else { 0.0 };
                for x in col_slice_mut(w.rb_mut(), j) {
                    *x *= inv;
                }
                break;
            }
        }
        let _ = n;
    }
    r
}

fn random_orthonormal_block(basis: MatRef<'_, f64>, mut w: MatMut<'_, f64>, rng: &mut SplitMix) {
    for j in 0..w.ncols() {
        for x in col_slice_mut(w.rb_mut(), j) {
            *x = rng.next_f64();
        }
    }
    let _ = block_cgs2(basis, w.rb_mut());
    let norms: Vec<f64> = (0..w.ncols())
        .map(|j| {
            col_slice(w.rb(), j)
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let _ = block_qr(basis, w, &norms, rng);
}

/// Computes the largest eigenpairs of the symmetric operator `op` by block Krylov–Schur,
/// keeping `nkeep` Ritz vectors at each restart; `monitor` decides convergence.
///
/// # Panics
/// If the basis (`basis_size` + block) does not fit in the dimension of `op`, or `nkeep == 0`.
#[track_caller]
pub fn block_krylov_schur(
    op: &dyn SymmetricOp,
    nkeep: usize,
    opts: &LanczosOptions,
    monitor: &mut dyn FnMut(&RitzSnapshot<'_>) -> Control,
) -> LanczosOutcome {
    let n = op.dim();
    let b = opts.block_size.max(1);
    assert!(nkeep > 0, "block_krylov_schur: nkeep must be positive");
    let mut p = nkeep;
    let default_m = |p: usize| (2 * p).max(p + 3 * b);
    let mut m = opts
        .basis_size
        .unwrap_or_else(|| default_m(p))
        .max(p + 2 * b);
    assert!(
        m + b <= n,
        "block_krylov_schur: basis {m} + block {b} exceeds the dimension {n}; use a dense solver"
    );
    let mut rng = SplitMix(opts.seed);
    let mut stats = LanczosStats::default();
    let mut v = Mat::<f64>::zeros(n, m + 2 * b);
    let mut h = Mat::<f64>::zeros(m + b, m + b);
    random_orthonormal_block(
        Mat::<f64>::zeros(n, 0).as_ref(),
        v.as_mut().subcols_mut(0, b),
        &mut rng,
    );
    let mut members = 0usize;
    let mut wb = Mat::<f64>::zeros(n, b);
    let mut last_r = Mat::<f64>::zeros(b, b);
    let mut reseeded = false;
    let mut x = Mat::<f64>::zeros(n, p);
    loop {
        // Expansion.
        let first = members;
        while members + b <= m {
            let j0 = members;
            let t0 = Instant::now();
            op.apply(v.as_ref().subcols(j0, b), wb.as_mut());
            stats.applications += b;
            stats.time_operator += t0.elapsed().as_secs_f64();
            let t1 = Instant::now();
            let ref_norms: Vec<f64> = (0..b)
                .map(|j| {
                    col_slice(wb.as_ref(), j)
                        .iter()
                        .map(|x| x * x)
                        .sum::<f64>()
                        .sqrt()
                })
                .collect();
            let total = j0 + b;
            // Local three-term step against the previous block and the block itself (after a
            // restart: against everything, the kept Ritz vectors couple to the next block),
            // then one full classical Gram–Schmidt pass, repeated when it removed a large part
            // of a column (Daniel–Gragg–Kaufman–Stewart criterion).
            let lo = if j0 >= first + b { j0 - b } else { 0 };
            let mut c = Mat::<f64>::zeros(total, b);
            {
                let vl = v.as_ref().subcols(lo, total - lo);
                let cl = matmul_tn(vl, wb.as_ref());
                matmul_nn(wb.as_mut(), Accum::Add, vl, cl.as_ref(), -1.0);
                c.as_mut()
                    .subrows_mut(lo, total - lo)
                    .copy_from(cl.as_ref());
            }
            for _pass in 0..3 {
                let before: Vec<f64> = (0..b)
                    .map(|j| {
                        col_slice(wb.as_ref(), j)
                            .iter()
                            .map(|x| x * x)
                            .sum::<f64>()
                            .sqrt()
                    })
                    .collect();
                let c2 = block_cgs1(v.as_ref().subcols(0, total), wb.as_mut());
                c += &c2;
                let again = (0..b).any(|j| {
                    let after = col_slice(wb.as_ref(), j)
                        .iter()
                        .map(|x| x * x)
                        .sum::<f64>()
                        .sqrt();
                    after < std::f64::consts::FRAC_1_SQRT_2 * before[j]
                });
                if !again {
                    break;
                }
            }
            for jj in 0..b {
                for i in 0..total {
                    h[(i, j0 + jj)] = c[(i, jj)];
                }
                for i in 0..j0 {
                    h[(j0 + jj, i)] = c[(i, jj)];
                }
            }
            for a in 0..b {
                for bb in 0..a {
                    let s = 0.5 * (h[(j0 + a, j0 + bb)] + h[(j0 + bb, j0 + a)]);
                    h[(j0 + a, j0 + bb)] = s;
                    h[(j0 + bb, j0 + a)] = s;
                }
            }
            let (basis, mut next) = v.as_mut().split_at_col_mut(total);
            let mut next = next.rb_mut().subcols_mut(0, b);
            last_r = match block_cholqr2(wb.as_mut(), next.rb_mut()) {
                Some(r) => r,
                None => {
                    next.copy_from(wb.as_ref());
                    block_qr(basis.rb(), next, &ref_norms, &mut rng)
                }
            };
            members += b;
            stats.time_orthogonalization += t1.elapsed().as_secs_f64();
        }
        // Rayleigh–Ritz.
        let t2 = Instant::now();
        let hm = h.as_ref().submatrix(0, 0, members, members);
        let hs = Mat::<f64>::from_fn(members, members, |i, j| 0.5 * (hm[(i, j)] + hm[(j, i)]));
        let (s, u) =
            sym_eig(hs.as_ref()).expect("dense symmetric eigensolver converges on a finite matrix");
        let theta: Vec<f64> = (0..members).rev().map(|i| s[i]).collect();
        let y = Mat::<f64>::from_fn(members, members, |i, j| u[(i, members - 1 - j)]);
        let mut estimates = vec![0.0; p];
        for (jj, e) in estimates.iter_mut().enumerate() {
            let mut acc = 0.0;
            for a in 0..b {
                let mut sum = 0.0;
                for bb in 0..b {
                    sum += last_r[(a, bb)] * y[(members - b + bb, jj)];
                }
                acc += sum * sum;
            }
            *e = if reseeded { f64::NAN } else { acc.sqrt() };
        }
        stats.time_rayleigh_ritz += t2.elapsed().as_secs_f64();
        let t3 = Instant::now();
        // Ritz vectors into a buffer kept across restarts (fresh pages are costly).
        if x.ncols() != p {
            x = Mat::<f64>::zeros(n, p);
        }
        matmul_nn(
            x.as_mut(),
            Accum::Replace,
            v.as_ref().subcols(0, members),
            y.as_ref().subcols(0, p),
            1.0,
        );
        stats.time_restart += t3.elapsed().as_secs_f64();
        let t4 = Instant::now();
        let ctl = monitor(&RitzSnapshot {
            restart: stats.restarts,
            theta: &theta,
            vectors: x.as_ref(),
            estimates: &estimates,
        });
        stats.time_monitor += t4.elapsed().as_secs_f64();
        let exhausted = stats.restarts >= opts.max_restarts;
        if ctl == Control::Stop || exhausted {
            stats.stopped_by_monitor = ctl == Control::Stop;
            stats.basis_size = m;
            stats.kept = p;
            return LanczosOutcome {
                theta: theta[..p].to_vec(),
                vectors: x,
                stats,
            };
        }
        let t5 = Instant::now();
        stats.restarts += 1;
        let mut grow = 0;
        if let Control::Grow(g) = ctl {
            grow = g.min(n.saturating_sub(p + 3 * b));
        }
        if grow > 0 {
            let p_new = p + grow;
            let m_new = m.max(default_m(p_new)).max(p_new + 2 * b).min(n - b);
            // Ritz vectors for the enlarged kept set.
            let pe = p_new.min(members);
            let xe = matmul(v.as_ref().subcols(0, members), y.as_ref().subcols(0, pe));
            let mut v2 = Mat::<f64>::zeros(n, m_new + 2 * b);
            v2.as_mut().subcols_mut(0, pe).copy_from(xe.as_ref());
            random_orthonormal_block(xe.as_ref(), v2.as_mut().subcols_mut(pe, b), &mut rng);
            v = v2;
            h = Mat::<f64>::zeros(m_new + b, m_new + b);
            for i in 0..pe {
                h[(i, i)] = theta[i];
            }
            p = pe;
            m = m_new;
            reseeded = true;
        } else {
            // Thick restart: V = [X_p, V_next], H = diag(θ_p).
            v.as_mut().subcols_mut(0, p).copy_from(x.as_ref());
            let (left, right) = v.as_mut().split_at_col_mut(members);
            left.subcols_mut(p, b).copy_from(right.rb().subcols(0, b));
            h.fill(0.0);
            for i in 0..p {
                h[(i, i)] = theta[i];
            }
        }
        members = p;
        stats.time_restart += t5.elapsed().as_secs_f64();
    }
}

use faer::prelude::{Reborrow, ReborrowMut};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::op::DenseSymOp;

    fn test_matrix(n: usize, spectrum: &[f64]) -> (Mat<f64>, Vec<f64>) {
        // Q diag(spectrum) Qᵀ with a deterministic random orthogonal Q.
        let mut rng = SplitMix(7);
        let g = Mat::<f64>::from_fn(n, n, |_, _| rng.next_f64());
        let q = g.qr().compute_Q();
        let d = Mat::<f64>::from_fn(n, n, |i, j| if i == j { spectrum[i] } else { 0.0 });
        let a = &q * &d * q.transpose();
        let mut s = spectrum.to_vec();
        s.sort_by(|a, b| b.total_cmp(a));
        (a, s)
    }

    #[test]
    fn finds_largest_eigenvalues_with_multiplicities() {
        let n = 400;
        // Clusters of exact multiplicity 1, 3, 5 at the top, then a decaying tail.
        let mut spec: Vec<f64> = (0..n).map(|i| 1.0 / (1.0 + i as f64)).collect();
        spec[0] = 10.0;
        for s in spec.iter_mut().take(4).skip(1) {
            *s = 5.0;
        }
        for s in spec.iter_mut().take(9).skip(4) {
            *s = 3.0;
        }
        let (a, sorted) = test_matrix(n, &spec);
        let op = DenseSymOp { matrix: a.clone() };
        let opts = LanczosOptions {
            block_size: 2,
            ..Default::default()
        };
        let out = block_krylov_schur(&op, 20, &opts, &mut |snap| {
            let conv = snap.estimates[..12].iter().all(|&e| e < 1e-11);
            if conv {
                Control::Stop
            } else {
                Control::Continue
            }
        });
        for i in 0..12 {
            assert!(
                (out.theta[i] - sorted[i]).abs() < 1e-9,
                "theta[{i}] = {} vs {}",
                out.theta[i],
                sorted[i]
            );
        }
        // Residuals and orthonormality.
        let ax = &a * &out.vectors;
        for j in 0..12 {
            let r = (ax.col(j) - out.vectors.col(j) * out.theta[j]).norm_l2();
            assert!(r < 1e-8, "residual {j}: {r}");
        }
        let g = out.vectors.transpose() * &out.vectors;
        let e = (&g - Mat::<f64>::identity(20, 20)).norm_max();
        assert!(e < 1e-12, "orthonormality error {e}");
        assert!(out.stats.restarts > 0, "the problem needs restarts");
    }

    #[test]
    fn invariant_subspace_breakdown_is_handled() {
        // Rank-3 operator: the Krylov space becomes invariant after one block.
        let n = 120;
        let mut spec = vec![0.0; n];
        spec[0] = 3.0;
        spec[1] = 2.0;
        spec[2] = 1.0;
        let (a, _) = test_matrix(n, &spec);
        let op = DenseSymOp { matrix: a };
        let opts = LanczosOptions {
            block_size: 4,
            ..Default::default()
        };
        let out = block_krylov_schur(&op, 6, &opts, &mut |_| Control::Stop);
        assert!((out.theta[0] - 3.0).abs() < 1e-10);
        assert!((out.theta[1] - 2.0).abs() < 1e-10);
        assert!((out.theta[2] - 1.0).abs() < 1e-10);
        assert!(out.theta[3].abs() < 1e-10);
        let g = out.vectors.transpose() * &out.vectors;
        assert!((&g - Mat::<f64>::identity(6, 6)).norm_max() < 1e-10);
    }
}
