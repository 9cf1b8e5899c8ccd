//! Gradient of a loss L(Γ^I) with respect to the target metric D0 by implicit differentiation
//! of each converged Sinkhorn projection, chained back through the I outer GW iterations
//! (thesis §5.2.2 "Derivatives" and App. C.1–C.4).
//!
//! # Sinkhorn step (C.1–C.17), rescaled
//! Differentiating (C.1)–(C.4) with the relative variations a = dv ⊘ v, b = dw ⊘ w and the
//! relative kernel variation dZ = dK ⊘ K gives dΓ = \[a\]Γ + Γ ⊙ dZ + Γ\[b\] with
//! `M (a; b) = −((Γ⊙dZ)μ; (Γ⊙dZ)ᵀμ0)`, `M = [[I, Γ[μ]], [Γᵀ[μ0], I]]`. This is the bordered
//! system (C.9)/(C.12) multiplied by diag(v, w): it never forms v, w or K (which over/underflow
//! for small α) and only uses Γ. Its null space (1; −1) is the gauge that the border row (C.8)
//! removes; the adjoint is gauge-independent. The adjoint solve Mᵀ(p; q) = (r; c) with
//! r = (∇_Γ L ⊙ Γ)1, c = (∇_Γ L ⊙ Γ)ᵀ1 is reduced to its Schur complement on the smaller side,
//! the symmetric positive semi-definite `I − HᵀH` (H = \[μ0\]^½ Γ \[μ\]^½, null vector √μ), made
//! definite by adding the projector on √μ and factored by dense Cholesky. Then
//! ∇_Z L = Γ ⊙ (∇_Γ L − p μᵀ − μ0 qᵀ), equivalent to (C.17) with ∇_K L = ∇_Z L ⊘ K.
//!
//! # Exponential step (C.18–C.24)
//! Z^i = (η/α) D0\[μ0\]Γ^{i−1}\[μ\]Dᵀ + (1 − η) ln Γ^{i−1} gives
//! ∇_{Γ^{i−1}} L = (η/α)\[μ0\] D0ᵀ ∇_Z D \[μ\] + (1 − η) ∇_Z ⊘ Γ^{i−1} and
//! ∇_{D0} L += (η/α) ∇_Z D \[μ\] Γ^{i−1 ᵀ} \[μ0\] (the D0 analogue of C.24).
//!
//! Cost per outer iteration: four dense GEMMs of size ~n0·n·max(n0, n) and one Cholesky of size
//! min(n0, n); memory O(n0·n) besides the tape.

use std::time::Instant;

use faer::{Mat, MatRef, Side};
use rayon::prelude::*;

use crate::dense::{ColMat, gemm};
use crate::error::{GwError, Result};
use crate::gw::GwTape;

/// Output of [`GwTape::backward`].
#[derive(Debug, Clone)]
pub struct GwGradient {
    /// ∇_{D0} L treating every entry of D0 as independent (`n0 × n0`).
    pub d_d0: Mat<f64>,
    /// The symmetrized gradient ∇ + ∇ᵀ ("we also add the transposed matrix", App. C.4): its
    /// off-diagonal entry (i, j) is dL for a simultaneous unit change of D0_ij and D0_ji.
    pub d_d0_sym: Mat<f64>,
    /// ∇_{Γ⁰} L, the gradient with respect to the initial map (held constant in training).
    pub d_gamma0: Mat<f64>,
    /// Backward-pass report.
    pub info: BackwardInfo,
}

/// Report of the backward pass.
#[derive(Debug, Clone, Default)]
pub struct BackwardInfo {
    /// Outer iterations differentiated.
    pub iterations: usize,
    /// Size of each Schur-complement system (min(n0, n)).
    pub system_size: usize,
    /// Largest relative residual of the implicit systems.
    pub max_residual: f64,
    /// Wall time in seconds.
    pub seconds: f64,
}

impl GwTape {
    /// Back-propagates `dl_dgamma` = ∇_{Γ^I} L through the recorded iterations and returns
    /// ∇_{D0} L (App. C). The implicit system differentiates the Sinkhorn fixed point, so
    /// every recorded projection (iterations 1..=I) must have reached its tolerance; the
    /// accuracy of the gradient follows that tolerance. Γ⁰ is held constant, so the projection
    /// that forms the default start is not checked here (it is in
    /// [`crate::GwInfo::all_projections_converged`]).
    ///
    /// # Errors
    /// [`GwError::NotConverged`] if a recorded projection stopped before its tolerance;
    /// [`GwError::Shape`] if `dl_dgamma` is not `n0 × n`; [`GwError::NonFinite`] on non-finite
    /// entries; [`GwError::SingularSystem`] if an implicit system cannot be factored.
    pub fn backward(&self, dl_dgamma: MatRef<'_, f64>) -> Result<GwGradient> {
        let t0 = Instant::now();
        if let Some((i, &(violation, _))) = self
            .violations
            .iter()
            .enumerate()
            .find(|(_, (_, converged))| !converged)
        {
            return Err(GwError::NotConverged {
                iteration: i + 1,
                violation,
                tol: self.sinkhorn_tol,
            });
        }
        let (n0, n) = (self.d0.nrows(), self.d.nrows());
        if dl_dgamma.nrows() != n0 || dl_dgamma.ncols() != n {
            return Err(GwError::Shape {
                what: "dL/dGamma",
                got: format!("{} x {}", dl_dgamma.nrows(), dl_dgamma.ncols()),
                expected: format!("{n0} x {n}"),
            });
        }
        crate::sinkhorn::check_finite("dL/dGamma", dl_dgamma)?;
        let mu0 = &self.mu0;
        let mu = &self.mu;
        let c = self.eta / self.alpha;
        let mut grad = ColMat::from_ref(dl_dgamma);
        let mut dd0 = ColMat::zeros(n0, n0);
        let mut info = BackwardInfo {
            system_size: n0.min(n),
            ..BackwardInfo::default()
        };
        let mut gamma = exp_of(&self.log_gammas[self.iterations()]);
        let mut y = ColMat::zeros(n0, n);
        let mut t = ColMat::zeros(n0, n0);
        let mut gnew = ColMat::zeros(n0, n);
        for it in (1..=self.iterations()).rev() {
            let gamma_prev = exp_of(&self.log_gammas[it - 1]);
            // Sinkhorn adjoint: w = ∇_Γ L − p μᵀ − μ0 qᵀ, ∇_Z L = Γ ⊙ w.
            let (pv, qv, res) = sinkhorn_adjoint(&gamma, &grad, mu0, mu).map_err(|reason| {
                GwError::SingularSystem {
                    iteration: it,
                    reason,
                }
            })?;
            info.max_residual = info.max_residual.max(res);
            let mut gz = grad.clone();
            gz.par_cols_mut().enumerate().for_each(|(k, col)| {
                for i in 0..n0 {
                    col[i] -= pv[i] * mu[k] + mu0[i] * qv[k];
                }
            });
            // (1 − η) ∇_Z ⊘ Γ^{i−1} = (1 − η) exp(ln Γ^i − ln Γ^{i−1}) ⊙ w.
            if self.eta < 1.0 {
                let (lg, lp) = (&self.log_gammas[it], &self.log_gammas[it - 1]);
                let e = 1.0 - self.eta;
                gnew.data_mut()
                    .par_iter_mut()
                    .zip(gz.data().par_iter())
                    .enumerate()
                    .for_each(|(j, (o, w))| {
                        *o = e * crate::sinkhorn::exp_flush(lg.data()[j] - lp.data()[j]) * w
                    });
            } else {
                gnew.data_mut().fill(0.0);
            }
            // ∇_Z L.
            gz.data_mut()
                .par_iter_mut()
                .zip(gamma.data().par_iter())
                .for_each(|(w, g)| *w *= g);
            // Y = ∇_Z D [μ].
            gemm(&mut y, gz.as_ref(), self.d.as_ref(), 1.0);
            y.par_cols_mut().enumerate().for_each(|(k, col)| {
                col.iter_mut().for_each(|x| *x *= mu[k]);
            });
            // ∇_{D0} += c · Y Γ^{i−1 ᵀ} [μ0].
            gemm(&mut t, y.as_ref(), gamma_prev.as_ref().transpose(), c);
            dd0.data_mut()
                .par_chunks_mut(n0)
                .zip(t.data().par_chunks(n0))
                .enumerate()
                .for_each(|(j, (dcol, tcol))| {
                    for i in 0..n0 {
                        dcol[i] += tcol[i] * mu0[j];
                    }
                });
            // ∇_{Γ^{i−1}} = c [μ0] D0ᵀ Y + (1 − η) term.
            gemm(&mut grad, self.d0.as_ref().transpose(), y.as_ref(), c);
            grad.data_mut()
                .par_chunks_mut(n0)
                .zip(gnew.data().par_chunks(n0))
                .for_each(|(gcol, ncol)| {
                    for i in 0..n0 {
                        gcol[i] = gcol[i] * mu0[i] + ncol[i];
                    }
                });
            gamma = gamma_prev;
            info.iterations += 1;
        }
        let d_d0 = dd0.to_mat();
        let d_d0_sym = Mat::from_fn(n0, n0, |i, j| dd0.get(i, j) + dd0.get(j, i));
        info.seconds = t0.elapsed().as_secs_f64();
        Ok(GwGradient {
            d_d0,
            d_d0_sym,
            d_gamma0: grad.to_mat(),
            info,
        })
    }
}

fn exp_of(a: &ColMat) -> ColMat {
    let mut b = a.clone();
    // Flushed below e^-700: subnormal results would take the slow path of libm's exp.
    b.data_mut()
        .par_iter_mut()
        .for_each(|x| *x = crate::sinkhorn::exp_flush(*x));
    b
}

/// Solves Mᵀ (p; q) = (r; c) with r = (G ⊙ Γ)1, c = (G ⊙ Γ)ᵀ1 (see module docs). Returns
/// (p, q, relative residual).
pub(crate) fn sinkhorn_adjoint(
    gamma: &ColMat,
    g: &ColMat,
    mu0: &[f64],
    mu: &[f64],
) -> std::result::Result<(Vec<f64>, Vec<f64>, f64), String> {
    let (n0, n) = (gamma.nrows(), gamma.ncols());
    // r, c.
    let c: Vec<f64> = (0..n)
        .into_par_iter()
        .map(|k| gamma.col(k).iter().zip(g.col(k)).map(|(a, b)| a * b).sum())
        .collect();
    let mut r = vec![0.0; n0];
    for k in 0..n {
        let (gc, hc) = (gamma.col(k), g.col(k));
        for i in 0..n0 {
            r[i] += gc[i] * hc[i];
        }
    }
    // H = [μ0]^½ Γ [μ]^½.
    let s0: Vec<f64> = mu0.iter().map(|x| x.sqrt()).collect();
    let s: Vec<f64> = mu.iter().map(|x| x.sqrt()).collect();
    let mut h = gamma.clone();
    h.par_cols_mut().enumerate().for_each(|(k, col)| {
        for i in 0..n0 {
            col[i] *= s0[i] * s[k];
        }
    });
    // Γ x and Γᵀ y helpers.
    let gam_t = |y: &[f64]| -> Vec<f64> {
        (0..n)
            .into_par_iter()
            .map(|k| gamma.col(k).iter().zip(y).map(|(a, b)| a * b).sum())
            .collect()
    };
    let gam = |x: &[f64]| -> Vec<f64> {
        let mut out = vec![0.0; n0];
        for k in 0..n {
            let col = gamma.col(k);
            for i in 0..n0 {
                out[i] += col[i] * x[k];
            }
        }
        out
    };
    let (p, q) = if n <= n0 {
        // (I − HᵀH + ŝŝᵀ) y = [μ]^-½ (c − [μ]Γᵀ r), q = [μ]^½ y, p = r − [μ0]Γ q.
        let gtr = gam_t(&r);
        let b: Vec<f64> = (0..n).map(|k| (c[k] - mu[k] * gtr[k]) / s[k]).collect();
        let mut a = ColMat::zeros(n, n);
        gemm(&mut a, h.as_ref().transpose(), h.as_ref(), -1.0);
        let y = solve_shifted(&mut a, &s, &b)?;
        let q: Vec<f64> = (0..n).map(|k| s[k] * y[k]).collect();
        let gq = gam(&q);
        let p: Vec<f64> = (0..n0).map(|i| r[i] - mu0[i] * gq[i]).collect();
        (p, q)
    } else {
        // (I − HHᵀ + ŝ0ŝ0ᵀ) y = [μ0]^-½ (r − [μ0]Γ c), p = [μ0]^½ y, q = c − [μ]Γᵀ p.
        let gc = gam(&c);
        let b: Vec<f64> = (0..n0).map(|i| (r[i] - mu0[i] * gc[i]) / s0[i]).collect();
        let mut a = ColMat::zeros(n0, n0);
        gemm(&mut a, h.as_ref(), h.as_ref().transpose(), -1.0);
        let y = solve_shifted(&mut a, &s0, &b)?;
        let p: Vec<f64> = (0..n0).map(|i| s0[i] * y[i]).collect();
        let gtp = gam_t(&p);
        let q: Vec<f64> = (0..n).map(|k| c[k] - mu[k] * gtp[k]).collect();
        (p, q)
    };
    // Residual of both blocks of Mᵀ(p; q) = (r; c).
    let gq = gam(&q);
    let gtp = gam_t(&p);
    let mut num = 0.0f64;
    let mut den = 0.0f64;
    for i in 0..n0 {
        num = num.max((p[i] + mu0[i] * gq[i] - r[i]).abs());
        den = den.max(r[i].abs());
    }
    for k in 0..n {
        num = num.max((mu[k] * gtp[k] + q[k] - c[k]).abs());
        den = den.max(c[k].abs());
    }
    Ok((p, q, if den > 0.0 { num / den } else { num }))
}

/// Given a = −HᵀH (or −HHᵀ) and the null vector s of I + a, solves (I + a + ŝŝᵀ) y = b.
fn solve_shifted(a: &mut ColMat, s: &[f64], b: &[f64]) -> std::result::Result<Vec<f64>, String> {
    let m = s.len();
    let ss: f64 = s.iter().map(|x| x * x).sum();
    {
        let d = a.data_mut();
        for j in 0..m {
            for i in 0..m {
                d[j * m + i] += s[i] * s[j] / ss;
            }
            d[j * m + j] += 1.0;
        }
    }
    let rhs = Mat::from_fn(m, 1, |i, _| b[i]);
    use faer::linalg::solvers::Solve;
    let x = match a.as_ref().llt(Side::Lower) {
        Ok(l) => l.solve(&rhs),
        Err(_) => {
            let lu = a.as_ref().partial_piv_lu();
            lu.solve(&rhs)
        }
    };
    let y: Vec<f64> = (0..m).map(|i| x[(i, 0)]).collect();
    if y.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "the {m} x {m} Schur complement gave a non-finite solution"
        ));
    }
    Ok(y)
}

#[cfg(test)]
mod tests {
    use crate::{GwOptions, GwProblem, entropic_gw_taped};
    use faer::Mat;

    #[test]
    fn backward_names_the_first_unconverged_iteration() {
        let (n0, n) = (9, 7);
        let d0 = Mat::from_fn(n0, n0, |i, j| (i as f64 - j as f64).abs() / 8.0);
        let d = Mat::from_fn(n, n, |i, j| ((i as f64 - j as f64).abs() / 6.0).sqrt());
        let (mu0, mu) = (vec![1.0 / n0 as f64; n0], vec![1.0 / n as f64; n]);
        let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu0, &mu).unwrap();
        let (res, mut tape) = entropic_gw_taped(&p, None, &GwOptions::with(0.05, 4)).unwrap();
        assert!(res.info.all_projections_converged);
        let dl = Mat::from_fn(n0, n, |i, k| (i * k) as f64 / 10.0);
        assert!(tape.backward(dl.as_ref()).is_ok());
        // Only the third projection stopped short: the error names it and its violation.
        tape.violations[2] = (3.5e-4, false);
        let e = tape.backward(dl.as_ref()).unwrap_err().to_string();
        assert!(
            e.contains("GW iteration 3") && e.contains("3.500e-4"),
            "{e}"
        );
    }
}
