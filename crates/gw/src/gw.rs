//! Entropic Gromov–Wasserstein matching (Solomon, Peyré, Kim & Sra 2016, as used in thesis
//! §5.2.2 and Alg. C.1), with an optional tape for the implicit gradient of App. C.
//!
//! # Iteration
//! For i = 1..I: Z^i = (η/α) D0 \[μ0\] Γ^{i-1} \[μ\] Dᵀ + (1 − η) ln Γ^{i-1},
//! Γ^i = Sinkhorn-Projection(exp Z^i; μ0, μ) (Alg. C.1). Γ is the `n0 × n` density of the
//! coupling π = \[μ0\]Γ\[μ\] (see [`crate::sinkhorn`]). Both GEMMs run on faer (parallel); the
//! working memory is a handful of `n0 × n` buffers.
//!
//! # Objective and relation to POT
//! Fixed points of the η = 1 iteration are the stationary points of
//! Σ (D0_ij − D_kl)² π_ik π_jl − 4α H(Γ), i.e. of (5.1) with entropy weight 4α (the factor
//! comes from the quadratic's gradient, −4 D0 π Dᵀ, being absorbed into α in Alg. C.1). The same
//! iteration is POT's `entropic_gromov_wasserstein(C1 = D0, C2 = D, p = μ0, q = μ,
//! loss_fun = "square_loss", epsilon = 4α, solver = "PGD")`, whose plan is π. We report
//! `gw_loss` = Σ (D0_ij − D_kl)² π_ik π_jl (POT's `gw_dist`) and the entropy H(Γ) separately.

use std::time::Instant;

use faer::{Mat, MatRef};
use rayon::prelude::*;

use crate::dense::{ColMat, MixedProduct, gemm};
use crate::error::{GwError, Result};
use crate::sinkhorn::{
    SinkhornInfo, SinkhornOptions, SinkhornWorkspace, check_finite, check_masses, check_opts,
    exp_flush, project_in_place,
};

/// Options of the entropic GW iteration (Alg. C.1).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct GwOptions {
    /// Entropic regularization α of Alg. C.1; 0.005 with max-normalized distances (§5.2.2).
    pub alpha: f64,
    /// Step η ∈ (0, 1] of Alg. C.1 (Solomon et al. 2016); 1 gives the fixed-point iteration
    /// Γ ← Proj(exp(D0\[μ0\]Γ\[μ\]Dᵀ/α)). Default 1.
    pub eta: f64,
    /// Number of outer iterations I (§5.2.2: 50 for an initial map, then 5 warm-started ones).
    /// Default 50.
    pub iterations: usize,
    /// Optional early stop: finish once ‖π^i − π^{i−1}‖₁ < tol (0 = always run I iterations).
    /// Default 0.
    pub tol: f64,
    /// Options of each Sinkhorn projection.
    pub sinkhorn: SinkhornOptions,
    /// Warm-start each projection from the previous iteration's potentials. Default true.
    pub warm_potentials: bool,
    /// With [`Self::warm_potentials`]: start each projection from the potentials extrapolated
    /// along their last change, f^i + ρ̂ (f^i − f^{i−1}), with ρ̂ the observed ratio of
    /// successive changes of (f, g) clipped to \[0, 1\] (only f is moved: the projection's
    /// first kernel rebuild recomputes g from f). Only the starting point moves: every
    /// projection still runs to [`SinkhornOptions::tol`]. On the thesis's layer workload
    /// (n = 1000, 32 × 32 grid, I = 50) it cut the sweeps from 1027 to 810 at α = 0.005 and
    /// from 6107 to 4821 at α = 0.00025, plans moving 0.9e-9–1.6e-9 in L1. Default true.
    pub extrapolate_potentials: bool,
    /// Update X = D0\[μ0\]Γ\[μ\]Dᵀ by its increment X ← X + D0\[μ0\](Γ^i − Γ^{i−1})\[μ\]Dᵀ
    /// with the two products in f32 (about 2.3× the f64 GEMM rate here), recomputing X exactly
    /// in f64 every [`Self::refresh_every`] iterations, whenever the changes accumulated since
    /// the last recomputation exceed [`Self::refresh_budget`], and at the last iteration. The
    /// f32 rounding is relative to the increments, which shrink as the iteration settles, so
    /// the result stays within the Sinkhorn tolerance of the all-f64 one: plan L1 differences
    /// 5.7e-10–1.2e-9 on the thesis's layer workload (n = 1000, 32 × 32 grid, I = 50,
    /// α = 0.005–0.00025; 2.48 s instead of 4.41 s at α = 0.005 in the session-9 benchmark)
    /// and, on 2026-12-14, 5e-10–6e-10 on n = 1000 random clouds (I = 10; 0.49 s instead of
    /// 0.58 s). Default true; false runs every product in f64.
    pub mixed_precision: bool,
    /// With [`Self::mixed_precision`]: iterations between exact f64 recomputations of X.
    /// Default 10.
    pub refresh_every: usize,
    /// With [`Self::mixed_precision`]: also recompute X in f64 as soon as the changes
    /// Σ‖π^i − π^{i−1}‖₁ accumulated in f32 since the last recomputation exceed this (the f32
    /// error of X is proportional to that sum). Default 0.1.
    pub refresh_budget: f64,
}

impl Default for GwOptions {
    fn default() -> Self {
        Self {
            alpha: 0.005,
            eta: 1.0,
            iterations: 50,
            tol: 0.0,
            sinkhorn: SinkhornOptions::default(),
            warm_potentials: true,
            extrapolate_potentials: true,
            mixed_precision: true,
            refresh_every: 10,
            refresh_budget: 0.1,
        }
    }
}

impl GwOptions {
    /// Default options with the given α and I.
    pub fn with(alpha: f64, iterations: usize) -> Self {
        Self {
            alpha,
            iterations,
            ..Self::default()
        }
    }
}

/// A validated GW problem: target metric D0 (`n0 × n0`) with measure μ0, source metric D
/// (`n × n`) with measure μ, Σμ0 = Σμ.
#[derive(Debug, Clone, Copy)]
pub struct GwProblem<'a> {
    /// Target (canonical domain) distances D0.
    pub d0: MatRef<'a, f64>,
    /// Source distances D.
    pub d: MatRef<'a, f64>,
    /// Target measure μ0.
    pub mu0: &'a [f64],
    /// Source measure μ.
    pub mu: &'a [f64],
}

impl<'a> GwProblem<'a> {
    /// Validates shapes, finiteness, positivity of the measures and equality of the masses.
    ///
    /// # Errors
    /// [`GwError::Shape`], [`GwError::NonFinite`], [`GwError::NotPositive`],
    /// [`GwError::MassMismatch`].
    pub fn new(
        d0: MatRef<'a, f64>,
        d: MatRef<'a, f64>,
        mu0: &'a [f64],
        mu: &'a [f64],
    ) -> Result<Self> {
        square("D0", d0)?;
        square("D", d)?;
        check_masses(mu0, mu, d0.nrows(), d.nrows())?;
        check_finite("D0", d0)?;
        check_finite("D", d)?;
        Ok(Self { d0, d, mu0, mu })
    }
    /// n0 (target size).
    pub fn n0(&self) -> usize {
        self.d0.nrows()
    }
    /// n (source size).
    pub fn n(&self) -> usize {
        self.d.nrows()
    }
}

fn square(what: &'static str, a: MatRef<'_, f64>) -> Result<()> {
    if a.nrows() != a.ncols() || a.nrows() == 0 {
        return Err(GwError::Shape {
            what,
            got: format!("{} x {}", a.nrows(), a.ncols()),
            expected: "a non-empty square matrix".into(),
        });
    }
    Ok(())
}

/// Initial state: Γ⁰ and optionally the potentials (ln v, ln w) of a previous run.
#[derive(Debug, Clone, Copy)]
pub struct GwStart<'a> {
    /// Γ⁰ (`n0 × n`, strictly positive).
    pub gamma: MatRef<'a, f64>,
    /// ln v of the previous projection (length n0).
    pub log_v: Option<&'a [f64]>,
    /// ln w of the previous projection (length n).
    pub log_w: Option<&'a [f64]>,
}

/// Per-iteration record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GwIteration {
    /// Report of this iteration's Sinkhorn projection.
    pub sinkhorn: SinkhornInfo,
    /// ‖π^i − π^{i−1}‖₁.
    pub change: f64,
}

/// Convergence report of a GW run.
#[derive(Debug, Clone, Default)]
#[non_exhaustive]
pub struct GwInfo {
    /// Outer iterations performed.
    pub iterations: usize,
    /// One entry per outer iteration.
    pub history: Vec<GwIteration>,
    /// Total Sinkhorn sweeps.
    pub sinkhorn_iterations: usize,
    /// Every projection (the start's included) reached its marginal tolerance.
    pub all_projections_converged: bool,
    /// Report of the projection that forms the default start Γ⁰ (`None` with a given start);
    /// its sweeps are not counted in [`Self::sinkhorn_iterations`].
    pub start_projection: Option<SinkhornInfo>,
    /// `tol > 0` and the change fell below it.
    pub stopped_early: bool,
    /// Products X = D0\[μ0\]Γ\[μ\]Dᵀ formed exactly in f64 (the start's and every refresh;
    /// with [`GwOptions::mixed_precision`] off, one per iteration plus the start's). The other
    /// iterations update X by an f32 increment.
    pub exact_products: usize,
    /// Wall time in seconds.
    pub seconds: f64,
}

/// Output of [`entropic_gw`].
#[derive(Debug, Clone)]
pub struct GwResult {
    /// The fuzzy map Γ^I (`n0 × n`, Γμ = 1, Γᵀμ0 = 1).
    pub gamma: Mat<f64>,
    /// ln v of the last projection (gauge 1ᵀv = 1ᵀw).
    pub log_v: Vec<f64>,
    /// ln w of the last projection.
    pub log_w: Vec<f64>,
    /// Σ (D0_ij − D_kl)² π_ik π_jl with π = \[μ0\]Γ\[μ\] (POT's `gw_dist`).
    pub gw_loss: f64,
    /// H(Γ) = −Σ Γ_ik ln Γ_ik μ0_i μ_k (§5.2.2).
    pub entropy: f64,
    /// Convergence report.
    pub info: GwInfo,
}

impl GwResult {
    /// The coupling π = \[μ0\] Γ \[μ\] (POT's `T`).
    pub fn coupling(&self, mu0: &[f64], mu: &[f64]) -> Mat<f64> {
        Mat::from_fn(self.gamma.nrows(), self.gamma.ncols(), |i, k| {
            mu0[i] * self.gamma[(i, k)] * mu[k]
        })
    }
}

/// Record of a GW run for the backward pass of App. C: ln Γ^i for i = 0..I and the inputs.
/// Memory: (I + 1) · n0 · n values.
#[derive(Debug, Clone)]
pub struct GwTape {
    pub(crate) d0: ColMat,
    pub(crate) d: ColMat,
    pub(crate) mu0: Vec<f64>,
    pub(crate) mu: Vec<f64>,
    pub(crate) alpha: f64,
    pub(crate) eta: f64,
    /// ln Γ^0, …, ln Γ^I.
    pub(crate) log_gammas: Vec<ColMat>,
    /// Final marginal violation of the projections 1..=I and the tolerance they were run to:
    /// the implicit derivative is that of the fixed point, so the backward pass refuses a tape
    /// whose projections stopped short of it.
    pub(crate) violations: Vec<(f64, bool)>,
    pub(crate) sinkhorn_tol: f64,
}

impl GwTape {
    /// Number of recorded outer iterations I.
    pub fn iterations(&self) -> usize {
        self.log_gammas.len().saturating_sub(1)
    }
}

fn check_gw_opts(o: &GwOptions) -> Result<()> {
    if !(o.alpha > 0.0 && o.alpha.is_finite()) {
        return Err(GwError::Parameter {
            name: "alpha (entropy, Alg. C.1)",
            value: o.alpha,
            reason: "must be finite and > 0",
        });
    }
    if !(o.eta > 0.0 && o.eta <= 1.0) {
        return Err(GwError::Parameter {
            name: "eta (step, Alg. C.1)",
            value: o.eta,
            reason: "must be in (0, 1]",
        });
    }
    if o.tol.is_nan() || o.tol < 0.0 {
        return Err(GwError::Parameter {
            name: "tol",
            value: o.tol,
            reason: "must be >= 0",
        });
    }
    if o.mixed_precision && (o.refresh_budget.is_nan() || o.refresh_budget <= 0.0) {
        return Err(GwError::Parameter {
            name: "refresh_budget (mixed precision)",
            value: o.refresh_budget,
            reason: "must be > 0",
        });
    }
    if o.mixed_precision && o.refresh_every == 0 {
        return Err(GwError::Parameter {
            name: "refresh_every (mixed precision)",
            value: 0.0,
            reason: "must be >= 1",
        });
    }
    check_opts(&o.sinkhorn)
}

/// Entropic GW (Alg. C.1) from `start`.
///
/// Without `start`, Γ⁰ is the projection of exp(−(e0_i − e_k)²/α) where e0 = D0μ0/m and
/// e = Dμ/m are the eccentricities (mean distances): the product coupling is a fixed point of
/// the iteration and cannot be used. That default Γ⁰ depends on D0; [`GwTape::backward`] treats
/// Γ⁰ as a constant, so pass an explicit start when differentiating (the thesis warm-starts from
/// the previous epoch's Γ, §5.2.2).
///
/// # Errors
/// Invalid options or a start of the wrong shape / with non-positive entries.
pub fn entropic_gw(
    p: &GwProblem<'_>,
    start: Option<&GwStart<'_>>,
    o: &GwOptions,
) -> Result<GwResult> {
    run(p, start, o, false, &mut |_, _| {}).map(|(r, _)| r)
}

/// As [`entropic_gw`], calling `progress(i, record)` after each outer iteration i = 1..=I (for
/// progress bars on long runs; the record has the projection's report and ‖π^i − π^{i−1}‖₁).
///
/// # Errors
/// As [`entropic_gw`].
pub fn entropic_gw_with_progress(
    p: &GwProblem<'_>,
    start: Option<&GwStart<'_>>,
    o: &GwOptions,
    progress: &mut dyn FnMut(usize, &GwIteration),
) -> Result<GwResult> {
    run(p, start, o, false, progress).map(|(r, _)| r)
}

/// As [`entropic_gw`], and records the [`GwTape`] needed by [`GwTape::backward`].
///
/// # Errors
/// As [`entropic_gw`].
pub fn entropic_gw_taped(
    p: &GwProblem<'_>,
    start: Option<&GwStart<'_>>,
    o: &GwOptions,
) -> Result<(GwResult, GwTape)> {
    run(p, start, o, true, &mut |_, _| {}).map(|(r, t)| (r, t.expect("tape requested")))
}

/// Adds `c * (f_i + g_k)` to every entry.
fn add_potentials(dst: &mut ColMat, f: &[f64], g: &[f64], c: f64) {
    let n0 = dst.nrows();
    dst.par_cols_mut().enumerate().for_each(|(k, col)| {
        for i in 0..n0 {
            col[i] += c * (f[i] + g[k]);
        }
    });
}

fn run(
    p: &GwProblem<'_>,
    start: Option<&GwStart<'_>>,
    o: &GwOptions,
    tape: bool,
    progress: &mut dyn FnMut(usize, &GwIteration),
) -> Result<(GwResult, Option<GwTape>)> {
    check_gw_opts(o)?;
    let t0 = Instant::now();
    let (n0, n) = (p.n0(), p.n());
    let mass: f64 = p.mu.iter().sum();
    // ln Γ⁰ and the warm potentials.
    let mut log_gamma = ColMat::filled(n0, n, -mass.ln());
    let mut f = vec![0.0; n0];
    let mut g = vec![0.0; n];
    if let Some(s) = start {
        if s.gamma.nrows() != n0 || s.gamma.ncols() != n {
            return Err(GwError::Shape {
                what: "initial map Gamma0",
                got: format!("{} x {}", s.gamma.nrows(), s.gamma.ncols()),
                expected: format!("{n0} x {n}"),
            });
        }
        for k in 0..n {
            for i in 0..n0 {
                let x = s.gamma[(i, k)];
                if !(x > 0.0 && x.is_finite()) {
                    return Err(GwError::NotPositive {
                        what: "initial map Gamma0 (column-major index)",
                        index: k * n0 + i,
                        value: x,
                    });
                }
            }
        }
        let lg = log_gamma.data_mut();
        for k in 0..n {
            for i in 0..n0 {
                lg[k * n0 + i] = s.gamma[(i, k)].ln();
            }
        }
        if let (Some(a), Some(b)) = (s.log_v, s.log_w) {
            if a.len() != n0 || b.len() != n {
                return Err(GwError::Shape {
                    what: "warm-start potentials (ln v, ln w)",
                    got: format!("({}, {})", a.len(), b.len()),
                    expected: format!("({n0}, {n})"),
                });
            }
            f.copy_from_slice(a);
            g.copy_from_slice(b);
        }
    }
    // Precomputed scaled metrics: D0[μ0] and [μ]Dᵀ.
    let d0m = ColMat::from_ref(p.d0.as_ref());
    let d0m = scale_cols(&d0m, p.mu0);
    let dt = ColMat::from_ref(p.d.transpose());
    let dm = scale_rows(&dt, p.mu);
    let mut ws = SinkhornWorkspace::new(n0, n);
    let mut tmp = ColMat::zeros(n0, n);
    let mut x = ColMat::zeros(n0, n);
    let mut z = ColMat::zeros(n0, n);
    let mut start_info = None;
    if start.is_none() {
        // Γ⁰ = Proj(exp(−(e0_i − e_k)²/α)) with the eccentricities e0 = D0μ0/m, e = Dμ/m: the
        // product coupling 1/m is a fixed point of Alg. C.1 (its kernel is separable), so we
        // start from the coupling that matches points of similar mean distance instead.
        let e0: Vec<f64> = (0..n0)
            .map(|i| (0..n0).map(|j| p.d0[(i, j)] * p.mu0[j]).sum::<f64>() / mass)
            .collect();
        let e: Vec<f64> = (0..n)
            .map(|k| (0..n).map(|l| p.d[(k, l)] * p.mu[l]).sum::<f64>() / mass)
            .collect();
        z.par_cols_mut().enumerate().for_each(|(k, col)| {
            for i in 0..n0 {
                col[i] = -(e0[i] - e[k]).powi(2) / o.alpha;
            }
        });
        start_info = Some(project_in_place(
            &z,
            p.mu0,
            p.mu,
            &mut f,
            &mut g,
            &mut ws,
            &o.sinkhorn,
        ));
        log_gamma.data_mut().copy_from_slice(z.data());
        add_potentials(&mut log_gamma, &f, &g, 1.0);
    } else {
        ws.kt
            .data_mut()
            .par_iter_mut()
            .zip(log_gamma.data().par_iter())
            // Flush entries below e^-700 (subnormal Γ⁰ entries would slow every product).
            .for_each(|(x, l)| *x = exp_flush(*l));
    }
    let mut prev = ColMat::zeros(n0, n);
    let mut tapes: Vec<ColMat> = Vec::new();
    if tape {
        tapes.push(log_gamma.clone());
    }
    let mut info = GwInfo {
        all_projections_converged: start_info
            .as_ref()
            .is_none_or(|s: &SinkhornInfo| s.converged),
        start_projection: start_info,
        ..GwInfo::default()
    };
    // X = D0 [μ0] Γ [μ] Dᵀ for the current Γ (in ws.kt).
    gemm(&mut tmp, d0m.as_ref(), ws.kt.as_ref(), 1.0);
    gemm(&mut x, tmp.as_ref(), dm.as_ref(), 1.0);
    info.exact_products = 1;
    let mut mixed = o.mixed_precision.then(|| MixedProduct::new(&d0m, &dm));
    let c = o.eta / o.alpha;
    let need_log = tape || o.eta < 1.0;
    let mut since_refresh = 0.0;
    let mut extrap = Extrapolator::new(&f, &g);
    for it in 1..=o.iterations {
        // Z = (η/α) X + (1 − η) ln Γ^{i−1}.
        {
            let lg = log_gamma.data();
            let xd = x.data();
            if need_log && o.eta < 1.0 {
                z.data_mut()
                    .par_iter_mut()
                    .enumerate()
                    .for_each(|(j, zj)| *zj = c * xd[j] + (1.0 - o.eta) * lg[j]);
            } else {
                z.data_mut()
                    .par_iter_mut()
                    .zip(xd.par_iter())
                    .for_each(|(zj, xj)| *zj = c * xj);
            }
        }
        // Γ^{i−1} moves to `prev`; the projection rebuilds every entry of ws.kt from Z.
        std::mem::swap(&mut prev, &mut ws.kt);
        if !o.warm_potentials {
            f.fill(0.0);
            g.fill(0.0);
        } else if o.extrapolate_potentials {
            extrap.predict(&mut f, &g);
        }
        let sinfo = project_in_place(&z, p.mu0, p.mu, &mut f, &mut g, &mut ws, &o.sinkhorn);
        // ln Γ^i = Z + f ⊕ g (needed by the next Z when η < 1 and by the tape; otherwise
        // only the last one is formed, after the loop).
        if need_log {
            log_gamma.data_mut().copy_from_slice(z.data());
            add_potentials(&mut log_gamma, &f, &g, 1.0);
        }
        if o.warm_potentials && o.extrapolate_potentials {
            extrap.record(&f, &g);
        }
        let change = weighted_l1_diff(&ws.kt, &prev, p.mu0, p.mu);
        info.iterations += 1;
        info.sinkhorn_iterations += sinfo.iterations;
        info.all_projections_converged &= sinfo.converged;
        info.history.push(GwIteration {
            sinkhorn: sinfo,
            change,
        });
        progress(it, &info.history[it - 1]);
        if tape {
            tapes.push(log_gamma.clone());
        }
        let stop = o.tol > 0.0 && change < o.tol;
        since_refresh += change;
        let exact = stop
            || it == o.iterations
            || it % o.refresh_every.max(1) == 0
            || since_refresh > o.refresh_budget;
        if exact {
            since_refresh = 0.0;
        }
        match mixed.as_mut() {
            Some(m) if !exact => m.add_increment(&mut x, &ws.kt, &prev),
            _ => {
                gemm(&mut tmp, d0m.as_ref(), ws.kt.as_ref(), 1.0);
                gemm(&mut x, tmp.as_ref(), dm.as_ref(), 1.0);
                info.exact_products += 1;
            }
        }
        if stop {
            info.stopped_early = true;
            break;
        }
    }
    if !need_log && info.iterations > 0 {
        // z still holds the last Z.
        log_gamma.data_mut().copy_from_slice(z.data());
        add_potentials(&mut log_gamma, &f, &g, 1.0);
    }
    let (gw_loss, entropy) = loss_and_entropy(p, &ws.kt, &x, &log_gamma);
    info.seconds = t0.elapsed().as_secs_f64();
    let result = GwResult {
        gamma: ws.kt.to_mat(),
        log_v: f,
        log_w: g,
        gw_loss,
        entropy,
        info,
    };
    let tape = tape.then(|| GwTape {
        d0: ColMat::from_ref(p.d0),
        d: ColMat::from_ref(p.d),
        mu0: p.mu0.to_vec(),
        mu: p.mu.to_vec(),
        alpha: o.alpha,
        eta: o.eta,
        log_gammas: tapes,
        violations: result
            .info
            .history
            .iter()
            .map(|h| (h.sinkhorn.marginal_error, h.sinkhorn.converged))
            .collect(),
        sinkhorn_tol: o.sinkhorn.tol,
    });
    Ok((result, tape))
}

/// Linear extrapolation of the Sinkhorn potentials across outer iterations.
struct Extrapolator {
    /// (f, g) after the last projection.
    last: Vec<f64>,
    /// Their change over the last projection (empty until two are known).
    delta: Vec<f64>,
    /// The change before that.
    delta_prev: Vec<f64>,
}

impl Extrapolator {
    fn new(f: &[f64], g: &[f64]) -> Self {
        Self {
            last: f.iter().chain(g).copied().collect(),
            delta: Vec::new(),
            delta_prev: Vec::new(),
        }
    }

    /// Records the potentials a projection returned.
    fn record(&mut self, f: &[f64], g: &[f64]) {
        std::mem::swap(&mut self.delta, &mut self.delta_prev);
        self.delta.clear();
        self.delta
            .extend(f.iter().chain(g).zip(&self.last).map(|(x, l)| x - l));
        self.last.clear();
        self.last.extend(f.iter().chain(g));
    }

    /// Moves f, which holds the last recorded potential, by ρ̂ times its last change. ρ̂ is
    /// read from the changes of (f, g); g itself is not moved, because the projection's first
    /// kernel rebuild overwrites it with the column normalization of f.
    fn predict(&self, f: &mut [f64], g: &[f64]) {
        if self.delta_prev.len() != self.delta.len() || self.delta.is_empty() {
            return;
        }
        let num = crate::sinkhorn::dot(&self.delta, &self.delta_prev);
        let den = crate::sinkhorn::dot(&self.delta_prev, &self.delta_prev);
        if !(den > 0.0 && num.is_finite()) {
            return;
        }
        let rho = (num / den).clamp(0.0, 1.0);
        debug_assert_eq!(f.len() + g.len(), self.delta.len());
        for (x, d) in f.iter_mut().zip(&self.delta) {
            *x += rho * d;
        }
    }
}

/// a\[:, j\] * s\[j\].
pub(crate) fn scale_cols(a: &ColMat, s: &[f64]) -> ColMat {
    let mut b = a.clone();
    b.par_cols_mut().enumerate().for_each(|(j, col)| {
        col.iter_mut().for_each(|x| *x *= s[j]);
    });
    b
}

/// a\[i, :\] * s\[i\].
pub(crate) fn scale_rows(a: &ColMat, s: &[f64]) -> ColMat {
    let mut b = a.clone();
    b.par_cols_mut().for_each(|col| {
        col.iter_mut().zip(s).for_each(|(x, si)| *x *= si);
    });
    b
}

fn weighted_l1_diff(a: &ColMat, b: &ColMat, mu0: &[f64], mu: &[f64]) -> f64 {
    let n0 = a.nrows();
    let per: Vec<f64> = (0..a.ncols())
        .into_par_iter()
        .map(|k| {
            let (ca, cb) = (a.col(k), b.col(k));
            let s: f64 = (0..n0).map(|i| mu0[i] * (ca[i] - cb[i]).abs()).sum();
            s * mu[k]
        })
        .collect();
    per.iter().sum()
}

/// GW loss Σ (D0_ij − D_kl)² π_ik π_jl from X = D0 π Dᵀ, and the entropy H(Γ).
fn loss_and_entropy(
    p: &GwProblem<'_>,
    gamma: &ColMat,
    x: &ColMat,
    log_gamma: &ColMat,
) -> (f64, f64) {
    let (n0, n) = (p.n0(), p.n());
    let (mu0, mu) = (p.mu0, p.mu);
    // Marginals of π.
    let b: Vec<f64> = (0..n)
        .map(|k| {
            mu[k]
                * gamma
                    .col(k)
                    .iter()
                    .zip(mu0)
                    .map(|(g, m)| g * m)
                    .sum::<f64>()
        })
        .collect();
    let mut a = vec![0.0; n0];
    for k in 0..n {
        let col = gamma.col(k);
        for i in 0..n0 {
            a[i] += mu0[i] * col[i] * mu[k];
        }
    }
    let quad = |d: MatRef<'_, f64>, m: &[f64]| -> f64 {
        let nn = m.len();
        (0..nn)
            .into_par_iter()
            .map(|j| {
                let mut s = 0.0;
                for i in 0..nn {
                    let v = d[(i, j)];
                    s += v * v * m[i];
                }
                s * m[j]
            })
            .collect::<Vec<_>>()
            .iter()
            .sum()
    };
    let t0 = quad(p.d0, &a);
    let t1 = quad(p.d, &b);
    let (cross, ent): (f64, f64) = {
        let parts: Vec<(f64, f64)> = (0..n)
            .into_par_iter()
            .map(|k| {
                let (gc, xc, lc) = (gamma.col(k), x.col(k), log_gamma.col(k));
                let mut s = 0.0;
                let mut e = 0.0;
                for i in 0..n0 {
                    let pi = mu0[i] * gc[i] * mu[k];
                    s += pi * xc[i];
                    e -= pi * lc[i];
                }
                (s, e)
            })
            .collect();
        parts
            .iter()
            .fold((0.0, 0.0), |(s, e), (a, b)| (s + a, e + b))
    };
    (t0 + t1 - 2.0 * cross, ent)
}
