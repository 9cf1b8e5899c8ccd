//! Sinkhorn projection onto the fuzzy maps M(μ0, μ) (thesis App. C, Alg. C.1
//! `Sinkhorn-Projection`), log-domain stabilized so that small entropies do not overflow.
//!
//! # Convention
//! A fuzzy map Γ is an `n0 × n` *density* with respect to μ0 ⊗ μ: `Γ μ = 1`, `Γᵀ μ0 = 1`
//! (§5.2.2, eq. 5.1). The coupling in the usual optimal-transport sense (what POT returns) is
//! π = \[μ0\] Γ \[μ\], whose marginals are μ0 and μ. The projection of a kernel K is
//! Γ = \[v\] K \[w\] with the scalings v, w of Alg. C.1, whose gauge is fixed by `1ᵀv = 1ᵀw` (C.4).
//!
//! # Stabilization
//! The kernel is given by its logarithm Z = ln K. We keep log-potentials f, g and plain scalings
//! u, z with v = e^f ⊙ u, w = e^g ⊙ z, and iterate Alg. C.1 on the stabilized kernel
//! K̃ = exp(Z + f ⊕ g). Whenever a scaling leaves \[e^-τ, e^τ\] (or a sum underflows) it is absorbed
//! into (f, g) and K̃ is rebuilt with one exact log-domain (log-sum-exp) sweep, following the
//! absorption scheme of Schmitzer (2019). With max-normalized distances this is stable down to
//! α = 1e-3 and below: no exponential of a large positive number is ever formed.

use faer::{Mat, MatRef};
use rayon::prelude::*;

use crate::dense::ColMat;
use crate::error::{GwError, Result};
use crate::kernels::{column_block, exp_shifted, rows_update};

/// Columns per parallel work item; fixed so results do not depend on the thread count.
pub(crate) const CHUNK: usize = 32;

/// Below this many matrix entries the sweeps run on the calling thread (rayon overhead).
const PAR_WORK: usize = 1 << 17;

/// `with_min_len` argument: no splitting for small problems.
#[inline]
pub(crate) fn min_len(entries: usize, items: usize) -> usize {
    if entries >= PAR_WORK { 1 } else { items.max(1) }
}

/// exp(x) flushed to 0 below e^-700 (no subnormal kernel entries, which would slow every later
/// sweep; the dropped mass is < 1e-304 per entry), branch-free and free of float ↔ integer
/// conversions so loops over it vectorize (AVX2 has no packed f64 → i64 conversion):
/// x = k ln2 + r with |r| ≤ ln2/2, degree-12 Taylor polynomial (truncation < 2e-16 relative),
/// 2^k assembled from the low bits of the rounding shifter. Saturates at e^709.
#[inline]
pub(crate) fn exp_flush(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const SHIFTER: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52: round-to-nearest trick
    let xc = x.clamp(-708.0, 709.0);
    let t = xc * LOG2E + SHIFTER;
    let kf = t - SHIFTER;
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    let mut p = 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // After the clamp −1021 ≤ k ≤ 1023. The mantissa of t is 2^51 + k, so its low 12 bits are
    // k mod 4096 (2^51 is a multiple of 4096) and (bits + 1023) << 52 is the exponent field of
    // 2^k; the carries into the higher bits are shifted out.
    let scale = f64::from_bits(t.to_bits().wrapping_add(1023) << 52);
    let v = p * scale;
    if x < -700.0 { 0.0 } else { v }
}

/// ln(x) for finite x > 0, branch-free and conversion-free so loops over it vectorize:
/// x = m 2^e with m ∈ [√½, √2), ln m = 2 atanh(s), s = (m − 1)/(m + 1), |s| ≤ 0.172, by its
/// series to s^17 (truncation < 1e-16). Used for the over-relaxed scaling updates.
#[inline]
pub(crate) fn ln_fast(x: f64) -> f64 {
    const LN2: f64 = std::f64::consts::LN_2;
    const TWO52: f64 = 4_503_599_627_370_496.0;
    let bits = x.to_bits();
    // The biased exponent as an f64, via the 2^52 magic number instead of a conversion.
    let eb = f64::from_bits(0x4330_0000_0000_0000 | ((bits >> 52) & 0x7ff)) - TWO52;
    let m0 = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    let big = m0 > std::f64::consts::SQRT_2;
    let m = if big { m0 * 0.5 } else { m0 };
    let e = eb - 1023.0 + if big { 1.0 } else { 0.0 };
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut p = 1.0 / 17.0;
    p = p * s2 + 1.0 / 15.0;
    p = p * s2 + 1.0 / 13.0;
    p = p * s2 + 1.0 / 11.0;
    p = p * s2 + 1.0 / 9.0;
    p = p * s2 + 1.0 / 7.0;
    p = p * s2 + 1.0 / 5.0;
    p = p * s2 + 1.0 / 3.0;
    p = p * s2 + 1.0;
    2.0 * s * p + e * LN2
}

/// Dot product with four independent accumulators (vectorizable, order fixed).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Options of the Sinkhorn projection (Alg. C.1 `Sinkhorn-Projection`).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct SinkhornOptions {
    /// Maximum number of sweeps `j` (one sweep updates v and w once). Default 20 000.
    pub max_iters: usize,
    /// Tolerance on the marginal violation ‖π1 − μ0‖₁ + ‖πᵀ1 − μ‖₁ of the coupling
    /// π = \[μ0\]Γ\[μ\] (relative to the total mass). Default 1e-9.
    pub tol: f64,
    /// Absorption threshold τ: scalings outside \[e^-τ, e^τ\] are moved into the log-potentials.
    /// Default 50.
    pub absorb_log: f64,
    /// Over-relaxation ω ∈ [1, 2) of the scaling updates, v ← v^{1−ω} (1 ⊘ K(w⊙μ))^ω
    /// (Thibault et al. 2017); ω = 1 is Alg. C.1 verbatim. Same fixed point; reduced
    /// automatically toward 1 whenever the violation grows. With [`Self::adaptive`] this is
    /// only the starting value. Default 1 (Alg. C.1).
    pub overrelaxation: f64,
    /// Adapt ω to the observed convergence rate. The two alternating scaling updates are a
    /// 2-cyclic block Gauss–Seidel iteration (in the log domain, near the fixed point), so
    /// Young's SOR theory applies: a rate λ observed at ω gives the Jacobi radius
    /// β² = (λ + ω − 1)² / (λ ω²) and the optimal ω* = 2 / (1 + √(1 − β²)). The estimate is
    /// refreshed every few sweeps, and inside [`crate::entropic_gw`] it carries over from one
    /// projection to the next. Same fixed point as ω = 1 (only the path changes). Default true:
    /// on the thesis's layer workload (FAUST mesh, n = 1000, 32 × 32 grid, α = 0.005, I = 50)
    /// it cut the sweeps 2.7× (to 1027), and at α = 0.001 5.7× (to 2582), measured on
    /// 2026-12-14 before the extrapolated warm potentials (`cargo xtask bench gw`,
    /// docs/benchmarks.md).
    pub adaptive: bool,
}

impl SinkhornOptions {
    /// Default options with marginal tolerance `tol`.
    pub fn with_tol(tol: f64) -> Self {
        Self {
            tol,
            ..Self::default()
        }
    }
}

impl Default for SinkhornOptions {
    fn default() -> Self {
        Self {
            max_iters: 20_000,
            tol: 1e-9,
            absorb_log: 50.0,
            overrelaxation: 1.0,
            adaptive: true,
        }
    }
}

/// Convergence report of one projection.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SinkhornInfo {
    /// Sweeps performed (log-domain rebuild sweeps included).
    pub iterations: usize,
    /// Final marginal violation ‖π1 − μ0‖₁ + ‖πᵀ1 − μ‖₁ divided by the total mass.
    pub marginal_error: f64,
    /// Whether `marginal_error <= tol` was reached within `max_iters`.
    pub converged: bool,
    /// How many times scalings were absorbed into the log-potentials (kernel rebuilds).
    pub absorptions: usize,
    /// The over-relaxation ω in use at the end (the adapted value with
    /// [`SinkhornOptions::adaptive`]).
    pub overrelaxation: f64,
}

/// Output of [`sinkhorn_projection`].
#[derive(Debug, Clone)]
pub struct SinkhornResult {
    /// The projected fuzzy map Γ = \[v\] K \[w\] (`n0 × n`, density w.r.t. μ0 ⊗ μ).
    pub gamma: Mat<f64>,
    /// ln v (length n0), gauge fixed by 1ᵀv = 1ᵀw (C.4).
    pub log_v: Vec<f64>,
    /// ln w (length n).
    pub log_w: Vec<f64>,
    /// Convergence report.
    pub info: SinkhornInfo,
}

pub(crate) fn check_measure(what: &'static str, m: &[f64], n: usize) -> Result<f64> {
    if m.len() != n {
        return Err(GwError::Shape {
            what,
            got: format!("{}", m.len()),
            expected: format!("{n}"),
        });
    }
    let mut s = 0.0;
    for (i, &x) in m.iter().enumerate() {
        if !x.is_finite() {
            return Err(GwError::NonFinite {
                what,
                at: format!("{i}"),
                value: x,
            });
        }
        if x <= 0.0 {
            return Err(GwError::NotPositive {
                what,
                index: i,
                value: x,
            });
        }
        s += x;
    }
    Ok(s)
}

pub(crate) fn check_masses(mu0: &[f64], mu: &[f64], n0: usize, n: usize) -> Result<f64> {
    let m0 = check_measure("mu0", mu0, n0)?;
    let m = check_measure("mu", mu, n)?;
    if (m0 - m).abs() > 1e-8 * m0.max(m) {
        return Err(GwError::MassMismatch { mass0: m0, mass: m });
    }
    Ok(m)
}

pub(crate) fn check_finite(what: &'static str, a: MatRef<'_, f64>) -> Result<()> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            let x = a[(i, j)];
            if !x.is_finite() {
                return Err(GwError::NonFinite {
                    what,
                    at: format!("({i}, {j})"),
                    value: x,
                });
            }
        }
    }
    Ok(())
}

/// Projects K = exp(`log_k`) onto M(μ0, μ): the Γ minimizing KL(Γ | K) subject to Γμ = 1,
/// Γᵀμ0 = 1 (Alg. C.1), computed in the log-stabilized form described in the module docs.
///
/// `warm` optionally gives initial (ln v, ln w), e.g. from the previous GW iteration.
/// Non-convergence within `max_iters` is reported in `info.converged`, not as an error.
///
/// # Errors
/// Shape mismatches, non-finite entries in `log_k`, non-positive measures, unequal masses.
pub fn sinkhorn_projection(
    log_k: MatRef<'_, f64>,
    mu0: &[f64],
    mu: &[f64],
    warm: Option<(&[f64], &[f64])>,
    opts: &SinkhornOptions,
) -> Result<SinkhornResult> {
    let (n0, n) = (log_k.nrows(), log_k.ncols());
    check_masses(mu0, mu, n0, n)?;
    check_finite("log_k", log_k)?;
    check_opts(opts)?;
    let (mut f, mut g) = match warm {
        Some((a, b)) => {
            if a.len() != n0 || b.len() != n {
                return Err(GwError::Shape {
                    what: "warm-start potentials (ln v, ln w)",
                    got: format!("({}, {})", a.len(), b.len()),
                    expected: format!("({n0}, {n})"),
                });
            }
            (a.to_vec(), b.to_vec())
        }
        None => (vec![0.0; n0], vec![0.0; n]),
    };
    let z = ColMat::from_ref(log_k);
    let mut ws = SinkhornWorkspace::new(n0, n);
    let info = project_in_place(&z, mu0, mu, &mut f, &mut g, &mut ws, opts);
    Ok(SinkhornResult {
        gamma: ws.kt.to_mat(),
        log_v: f,
        log_w: g,
        info,
    })
}

pub(crate) fn check_opts(opts: &SinkhornOptions) -> Result<()> {
    if opts.tol.is_nan() || opts.tol < 0.0 {
        return Err(GwError::Parameter {
            name: "sinkhorn.tol",
            value: opts.tol,
            reason: "must be >= 0",
        });
    }
    if !(opts.absorb_log > 1.0 && opts.absorb_log < 600.0) {
        return Err(GwError::Parameter {
            name: "sinkhorn.absorb_log (tau)",
            value: opts.absorb_log,
            reason: "must be in (1, 600)",
        });
    }
    if !(opts.overrelaxation >= 1.0 && opts.overrelaxation < 2.0) {
        return Err(GwError::Parameter {
            name: "sinkhorn.overrelaxation (omega)",
            value: opts.overrelaxation,
            reason: "must be in [1, 2)",
        });
    }
    Ok(())
}

/// Reusable buffers of the stabilized Sinkhorn iteration.
#[derive(Debug)]
pub(crate) struct SinkhornWorkspace {
    /// Stabilized kernel K̃; holds Γ on return.
    pub kt: ColMat,
    u: Vec<f64>,
    zs: Vec<f64>,
    z_new: Vec<f64>,
    r: Vec<f64>,
    partial: Vec<f64>,
    partial2: Vec<f64>,
    colerr: Vec<f64>,
    /// Adapted ω of the previous projection (carried over by the GW iteration).
    pub omega: Option<f64>,
}

impl SinkhornWorkspace {
    pub fn new(n0: usize, n: usize) -> Self {
        let nch = n.div_ceil(CHUNK).max(1);
        Self {
            kt: ColMat::zeros(n0, n),
            u: vec![1.0; n0],
            zs: vec![1.0; n],
            z_new: vec![1.0; n],
            r: vec![0.0; n0],
            partial: vec![0.0; nch * n0],
            partial2: vec![0.0; nch * n0],
            colerr: vec![0.0; nch],
            omega: None,
        }
    }
}

/// Log-domain sweep: exact column update of g (log-sum-exp) while forming
/// K̃ = exp(Z + f ⊕ g) with one exponential per entry, then a row update of f (plain-domain
/// row sums when they are representable, a per-row log-sum-exp otherwise), so that rows are
/// exact afterwards. Resets the plain scalings to 1.
fn rebuild(
    z: &ColMat,
    ln_mu0: &[f64],
    ln_mu: &[f64],
    f: &mut [f64],
    g: &mut [f64],
    ws: &mut SinkhornWorkspace,
) {
    let n0 = z.nrows();
    let ncols = z.ncols();
    let nch = ncols.div_ceil(CHUNK);
    let ml_cols = min_len(n0 * ncols, ncols);
    let ml_ch = min_len(n0 * ncols, nch);
    let mu0: Vec<f64> = ln_mu0.iter().map(|x| x.exp()).collect();
    // Columns: m_k = max_i (Z_ik + f_i + ln mu0_i), E_ik = exp(Z_ik + f_i − m_k),
    // s_k = Σ_i E_ik mu0_i, g_k = −(m_k + ln s_k), K̃_ik = E_ik / s_k.
    {
        let fr: &[f64] = f;
        ws.kt
            .par_cols_mut()
            .zip(g.par_iter_mut())
            .with_min_len(ml_cols)
            .enumerate()
            .for_each(|(k, (out, gk))| {
                let col = z.col(k);
                let mut m = f64::NEG_INFINITY;
                for i in 0..n0 {
                    m = m.max(col[i] + fr[i] + ln_mu0[i]);
                }
                exp_shifted(out, col, fr, m);
                let s = dot(out, &mu0);
                let inv = 1.0 / s;
                out.iter_mut().for_each(|x| *x *= inv);
                *gk = -(m + s.ln());
            });
    }
    // Rows: r_i = Σ_k K̃_ik mu_k.
    let mu: Vec<f64> = ln_mu.iter().map(|x| x.exp()).collect();
    let kt = &ws.kt;
    ws.partial
        .par_chunks_mut(n0.max(1))
        .with_min_len(ml_ch)
        .enumerate()
        .for_each(|(c, pr)| {
            pr.fill(0.0);
            for k in c * CHUNK..((c + 1) * CHUNK).min(ncols) {
                let col = kt.col(k);
                for i in 0..n0 {
                    pr[i] += col[i] * mu[k];
                }
            }
        });
    ws.r.copy_from_slice(&ws.partial[..n0]);
    for c in 1..nch {
        for (r, x) in ws.r.iter_mut().zip(&ws.partial[c * n0..(c + 1) * n0]) {
            *r += x;
        }
    }
    if ws.r.iter().all(|r| *r > 1e-200 && r.is_finite()) {
        let inv: Vec<f64> = ws.r.iter().map(|r| 1.0 / r).collect();
        for (fi, r) in f.iter_mut().zip(&ws.r) {
            *fi -= r.ln();
        }
        ws.kt.par_cols_mut().with_min_len(ml_cols).for_each(|col| {
            for i in 0..n0 {
                col[i] *= inv[i];
            }
        });
    } else {
        // Some row underflowed entirely: exact log-domain row update, then rebuild K̃.
        let gr: &[f64] = g;
        ws.partial
            .par_chunks_mut(n0.max(1))
            .zip(ws.partial2.par_chunks_mut(n0.max(1)))
            .with_min_len(ml_ch)
            .enumerate()
            .for_each(|(c, (pm, ps))| {
                pm.fill(f64::NEG_INFINITY);
                ps.fill(0.0);
                for k in c * CHUNK..((c + 1) * CHUNK).min(ncols) {
                    let col = z.col(k);
                    let ck = gr[k] + ln_mu[k];
                    for i in 0..n0 {
                        let x = col[i] + ck;
                        if x > pm[i] {
                            ps[i] = ps[i] * exp_flush(pm[i] - x) + 1.0;
                            pm[i] = x;
                        } else {
                            ps[i] += exp_flush(x - pm[i]);
                        }
                    }
                }
            });
        let (pmax, psum) = (&ws.partial, &ws.partial2);
        f.par_iter_mut()
            .with_min_len(min_len(n0 * ncols, n0))
            .enumerate()
            .for_each(|(i, fi)| {
                let mut m = f64::NEG_INFINITY;
                for c in 0..nch {
                    m = m.max(pmax[c * n0 + i]);
                }
                let mut s = 0.0;
                for c in 0..nch {
                    let pm = pmax[c * n0 + i];
                    if pm > f64::NEG_INFINITY {
                        s += psum[c * n0 + i] * (pm - m).exp();
                    }
                }
                *fi = -(m + s.ln());
            });
        let fr: &[f64] = f;
        ws.kt
            .par_cols_mut()
            .with_min_len(ml_cols)
            .enumerate()
            .for_each(|(k, out)| {
                let col = z.col(k);
                exp_shifted(out, col, fr, -gr[k]);
            });
    }
    ws.u.fill(1.0);
    ws.zs.fill(1.0);
}

/// One fused plain sweep on K̃: w-update column by column while accumulating K̃(z ⊙ μ) for
/// the v-update. Returns the column-marginal violation of the state *before* the sweep, or
/// `None` if a sum under/overflowed (the state is then left unchanged).
fn sweep(mu0: &[f64], mu: &[f64], ws: &mut SinkhornWorkspace, omega: f64) -> Option<f64> {
    let n0 = ws.kt.nrows();
    let ncols = ws.kt.ncols();
    let kt = &ws.kt;
    let u = &ws.u;
    let zs = &ws.zs;
    let a: Vec<f64> = u.iter().zip(mu0).map(|(x, m)| x * m).collect();
    let ok = ws
        .partial
        .par_chunks_mut(n0.max(1))
        .zip(ws.z_new.par_chunks_mut(CHUNK))
        .zip(ws.colerr.par_iter_mut())
        .with_min_len(min_len(n0 * ncols, ncols.div_ceil(CHUNK)))
        .enumerate()
        .map(|(c, ((pr, zn), ce))| {
            let k0 = c * CHUNK;
            let cols = &kt.data()[k0 * n0..(k0 + zn.len()) * n0];
            let mut err = 0.0;
            let ok = column_block(cols, n0, &a, pr, &mut |jj, t| {
                let k = k0 + jj;
                err += mu[k] * (zs[k] * t - 1.0).abs();
                if !(t > 1e-280 && t.is_finite()) {
                    return None;
                }
                let zk = if omega == 1.0 {
                    1.0 / t
                } else {
                    // z^{1−ω} t^{−ω} = (1/t) (z t)^{1−ω}
                    exp_flush((1.0 - omega) * ln_fast(zs[k] * t)) / t
                };
                zn[jj] = zk;
                Some(zk * mu[k])
            });
            *ce = err;
            ok
        })
        .reduce(|| true, |x, y| x && y);
    if !ok {
        return None;
    }
    let nch = ncols.div_ceil(CHUNK);
    let row_err = rows_update(&ws.partial[..nch * n0], mu0, &mut ws.u, &mut ws.r, omega)?;
    let err = ws.colerr.iter().sum::<f64>() + row_err;
    std::mem::swap(&mut ws.zs, &mut ws.z_new);
    Some(err)
}

/// Runs the stabilized Sinkhorn iteration on kernel exp(z) with warm potentials (f, g); on
/// return `ws.kt` holds Γ and (f, g) hold (ln v, ln w) with the gauge 1ᵀv = 1ᵀw (C.4).
pub(crate) fn project_in_place(
    z: &ColMat,
    mu0: &[f64],
    mu: &[f64],
    f: &mut [f64],
    g: &mut [f64],
    ws: &mut SinkhornWorkspace,
    opts: &SinkhornOptions,
) -> SinkhornInfo {
    let mass: f64 = mu.iter().sum();
    let ln_mu0: Vec<f64> = mu0.iter().map(|x| x.ln()).collect();
    let ln_mu: Vec<f64> = mu.iter().map(|x| x.ln()).collect();
    let (lo, hi) = ((-opts.absorb_log).exp(), opts.absorb_log.exp());
    let mut info = SinkhornInfo::default();
    rebuild(z, &ln_mu0, &ln_mu, f, g, ws);
    info.iterations = 1;
    info.absorptions = 1;
    let mut omega = match ws.omega {
        Some(w) if opts.adaptive => w,
        _ => opts.overrelaxation,
    };
    let mut prev_err = f64::INFINITY;
    let mut rate = RateEstimator::default();
    // The in-sweep estimate mixes the column violation before and the row violation after the
    // w-update; when it passes, Γ is materialized and both marginals are measured exactly, and
    // the sweeps resume if that exact violation is still above tol.
    loop {
        while info.iterations < opts.max_iters.max(1) {
            match sweep(mu0, mu, ws, omega) {
                Some(err) => {
                    info.iterations += 1;
                    if err <= opts.tol * mass {
                        break;
                    }
                    if err > 2.0 * prev_err && omega > 1.0 {
                        omega = 1.0 + 0.7 * (omega - 1.0);
                        if omega < 1.05 {
                            omega = 1.0;
                        }
                        rate.reset();
                    } else if opts.adaptive
                        && let Some(w) = rate.push(err, omega)
                    {
                        omega = w;
                    }
                    prev_err = err;
                    let out = |x: &f64| *x < lo || *x > hi;
                    if ws.u.iter().any(out) || ws.zs.iter().any(out) {
                        absorb(f, g, ws);
                        rebuild(z, &ln_mu0, &ln_mu, f, g, ws);
                        info.absorptions += 1;
                        info.iterations += 1;
                        rate.reset();
                    }
                }
                None => {
                    absorb(f, g, ws);
                    rebuild(z, &ln_mu0, &ln_mu, f, g, ws);
                    info.absorptions += 1;
                    info.iterations += 1;
                    rate.reset();
                }
            }
        }
        // Materialize Γ = [u] K̃ [z] in place, fold the scalings into (f, g) and measure both
        // marginals exactly.
        absorb(f, g, ws);
        let err = finalize(mu0, mu, ws);
        info.marginal_error = err / mass;
        info.converged = info.marginal_error <= opts.tol;
        if info.converged || info.iterations >= opts.max_iters.max(1) {
            break;
        }
    }
    info.overrelaxation = omega;
    if opts.adaptive {
        ws.omega = Some(omega);
    }
    // Gauge (C.4): 1ᵀv = 1ᵀw.
    let c = 0.5 * (logsumexp(f) - logsumexp(g));
    f.iter_mut().for_each(|x| *x -= c);
    g.iter_mut().for_each(|x| *x += c);
    info
}

/// Observed linear rate of the marginal violation and Young's optimal ω from it.
#[derive(Debug, Default)]
struct RateEstimator {
    /// Violations since the last change of ω (or reset).
    errs: Vec<f64>,
}

impl RateEstimator {
    /// Sweeps at one ω before the rate is read off (the first ones after a change are
    /// transient).
    const WINDOW: usize = 6;
    /// Largest ω proposed.
    const MAX_OMEGA: f64 = 1.95;

    fn reset(&mut self) {
        self.errs.clear();
    }

    /// Records the violation of a sweep run at `omega`; returns a new ω when the rate over the
    /// last sweeps calls for one.
    fn push(&mut self, err: f64, omega: f64) -> Option<f64> {
        self.errs.push(err);
        let m = self.errs.len();
        if m < Self::WINDOW {
            return None;
        }
        // Geometric-mean rate over the second half of the window.
        let h = Self::WINDOW / 2;
        let (a, b) = (self.errs[m - 1 - h], self.errs[m - 1]);
        self.errs.clear();
        if !(a > 0.0 && b > 0.0) {
            return None;
        }
        let lambda = (b / a).powf(1.0 / h as f64);
        let w = young_omega(lambda, omega)?;
        ((w - omega).abs() > 0.02).then_some(w)
    }
}

/// Young's relation for 2-cyclic (consistently ordered) iterations: SOR with parameter ω has
/// rate λ with (λ + ω − 1)² = λ ω² β², where β is the Jacobi spectral radius (β² = the plain
/// Gauss–Seidel rate); the optimal ω is 2 / (1 + √(1 − β²)). At or past the optimum the rate
/// is ω − 1 whatever β is; ω is then lowered by 10 % of ω − 1 to probe where the optimum is
/// (a carried-over ω may be too large for the next kernel). Returns `None` when λ ≥ 1 (not in
/// the linear regime).
pub(crate) fn young_omega(lambda: f64, omega: f64) -> Option<f64> {
    if !(lambda > 0.0 && lambda < 1.0) {
        return None;
    }
    if lambda <= (omega - 1.0) * 1.05 {
        return Some(1.0 + 0.9 * (omega - 1.0));
    }
    let beta2 = ((lambda + omega - 1.0).powi(2) / (lambda * omega * omega)).min(0.9999);
    let w = 2.0 / (1.0 + (1.0 - beta2).sqrt());
    Some(w.clamp(1.0, RateEstimator::MAX_OMEGA))
}

fn absorb(f: &mut [f64], g: &mut [f64], ws: &mut SinkhornWorkspace) {
    // Γ = [u]K̃[z] is already what `finalize` writes; here only move the scalings into (f, g)
    // and scale K̃ so that the represented Γ is unchanged.
    let n0 = ws.kt.nrows();
    let (u, zs) = (&ws.u, &ws.zs);
    let ml = min_len(n0 * zs.len(), zs.len());
    ws.kt
        .par_cols_mut()
        .with_min_len(ml)
        .enumerate()
        .for_each(|(k, col)| {
            let zk = zs[k];
            for i in 0..n0 {
                col[i] *= u[i] * zk;
            }
        });
    for (fi, ui) in f.iter_mut().zip(ws.u.iter_mut()) {
        *fi += ui.ln();
        *ui = 1.0;
    }
    for (gk, zk) in g.iter_mut().zip(ws.zs.iter_mut()) {
        *gk += zk.ln();
        *zk = 1.0;
    }
}

/// Exact marginal violation of the current Γ (= K̃ once scalings are absorbed).
fn finalize(mu0: &[f64], mu: &[f64], ws: &mut SinkhornWorkspace) -> f64 {
    let n0 = ws.kt.nrows();
    let ncols = ws.kt.ncols();
    let kt = &ws.kt;
    let nch = ncols.div_ceil(CHUNK);
    let colerr: f64 = ws
        .partial
        .par_chunks_mut(n0.max(1))
        .zip(ws.colerr.par_iter_mut())
        .with_min_len(min_len(n0 * ncols, nch))
        .enumerate()
        .map(|(c, (pr, ce))| {
            let k0 = c * CHUNK;
            let kend = ((c + 1) * CHUNK).min(ncols);
            let mut e = 0.0;
            column_block(&kt.data()[k0 * n0..kend * n0], n0, mu0, pr, &mut |jj, t| {
                e += mu[k0 + jj] * (t - 1.0).abs();
                Some(mu[k0 + jj])
            });
            *ce = e;
            0.0
        })
        .sum::<f64>()
        + ws.colerr.iter().sum::<f64>();
    let mut rowerr = 0.0;
    for i in 0..n0 {
        let r: f64 = (0..nch).map(|c| ws.partial[c * n0 + i]).sum();
        rowerr += mu0[i] * (r - 1.0).abs();
    }
    colerr + rowerr
}

pub(crate) fn logsumexp(x: &[f64]) -> f64 {
    let m = x.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + x.iter().map(|v| (v - m).exp()).sum::<f64>().ln()
}

/// The literal plain-domain Sinkhorn projection of Alg. C.1 on a kernel K (not its log).
///
/// Kept as the reference the stabilized solver is tested against. It overflows (returns
/// non-finite scalings, `info.converged == false`) when K has a large dynamic range, e.g.
/// K = exp(D0\[μ0\]Γ\[μ\]Dᵀ/α) with small α; use [`sinkhorn_projection`] in practice.
///
/// # Errors
/// Shape mismatches, non-positive measures, unequal masses, negative or non-finite K.
pub fn sinkhorn_projection_plain(
    k: MatRef<'_, f64>,
    mu0: &[f64],
    mu: &[f64],
    opts: &SinkhornOptions,
) -> Result<SinkhornResult> {
    let (n0, n) = (k.nrows(), k.ncols());
    let mass = check_masses(mu0, mu, n0, n)?;
    check_finite("K", k)?;
    let mut v = vec![1.0; n0];
    let mut w = vec![1.0; n];
    let mut info = SinkhornInfo::default();
    let marg = |v: &[f64], w: &[f64]| {
        let mut e = 0.0;
        for i in 0..n0 {
            let s: f64 = (0..n).map(|j| v[i] * k[(i, j)] * w[j] * mu[j]).sum();
            e += mu0[i] * (s - 1.0).abs();
        }
        for j in 0..n {
            let s: f64 = (0..n0).map(|i| v[i] * k[(i, j)] * w[j] * mu0[i]).sum();
            e += mu[j] * (s - 1.0).abs();
        }
        e / mass
    };
    for _ in 0..opts.max_iters.max(1) {
        info.iterations += 1;
        for i in 0..n0 {
            let s: f64 = (0..n).map(|j| k[(i, j)] * w[j] * mu[j]).sum();
            v[i] = 1.0 / s;
        }
        for j in 0..n {
            let s: f64 = (0..n0).map(|i| k[(i, j)] * v[i] * mu0[i]).sum();
            w[j] = 1.0 / s;
        }
        let ratio = (v.iter().sum::<f64>() / w.iter().sum::<f64>()).sqrt();
        v.iter_mut().for_each(|x| *x /= ratio);
        w.iter_mut().for_each(|x| *x *= ratio);
        let e = marg(&v, &w);
        info.marginal_error = e;
        if !e.is_finite() {
            break;
        }
        if e <= opts.tol {
            info.converged = true;
            break;
        }
    }
    let gamma = Mat::from_fn(n0, n, |i, j| v[i] * k[(i, j)] * w[j]);
    Ok(SinkhornResult {
        gamma,
        log_v: v.iter().map(|x| x.ln()).collect(),
        log_w: w.iter().map(|x| x.ln()).collect(),
        info,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_flush_matches_std_exp() {
        let mut worst = 0.0f64;
        let mut x = -699.9;
        while x < 709.0 {
            let (a, b) = (exp_flush(x), x.exp());
            worst = worst.max((a - b).abs() / b);
            x += 0.0173;
        }
        assert!(worst < 4e-16, "worst relative error {worst}");
        assert_eq!(exp_flush(-701.0), 0.0);
        assert_eq!(exp_flush(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp_flush(0.0), 1.0);
    }

    #[test]
    fn ln_fast_matches_std_ln() {
        let mut worst = 0.0f64;
        let mut x = 1e-300;
        while x < 1e300 {
            let (a, b) = (ln_fast(x), x.ln());
            worst = worst.max((a - b).abs() / b.abs().max(1.0));
            x *= 1.0137;
        }
        for &x in &[1.0, 1.0 + 1e-12, 1.0 - 1e-12, 0.999, 1.001, 2.0, 0.5] {
            let (a, b) = (ln_fast(x), f64::ln(x));
            // Near 1 the absolute error is what the over-relaxed updates see.
            worst = worst.max((a - b).abs());
        }
        assert!(worst < 1e-15, "worst error {worst}");
    }
}

#[cfg(test)]
mod young_tests {
    use super::young_omega;

    /// SOR on the 2-cyclic system [I −B; −Bᵀ I] x = b (x = (p, q), p ← Bq + b₁, q ← Bᵀp + b₂):
    /// returns the observed rate of ‖x_k − x*‖ over the last sweeps.
    fn sor_rate(b: &[[f64; 3]; 3], omega: f64, sweeps: usize) -> f64 {
        let (mut p, mut q) = ([1.0, -0.5, 0.25], [0.3, 0.7, -0.2]);
        // b = 0, so x* = 0 and the error is x itself.
        let norm =
            |p: &[f64; 3], q: &[f64; 3]| p.iter().chain(q).map(|v| v * v).sum::<f64>().sqrt();
        let mut hist = Vec::new();
        for _ in 0..sweeps {
            for i in 0..3 {
                let gs: f64 = (0..3).map(|k| b[i][k] * q[k]).sum();
                p[i] = (1.0 - omega) * p[i] + omega * gs;
            }
            for k in 0..3 {
                let gs: f64 = (0..3).map(|i| b[i][k] * p[i]).sum();
                q[k] = (1.0 - omega) * q[k] + omega * gs;
            }
            hist.push(norm(&p, &q));
        }
        let m = hist.len();
        (hist[m - 1] / hist[m - 11]).powf(0.1)
    }

    #[test]
    fn young_relation_recovers_the_optimal_omega_of_a_two_cyclic_system() {
        // B symmetric with eigenvalues 0.95, 0.5, 0.1 (Jacobi radius β = 0.95).
        let c = std::f64::consts::FRAC_1_SQRT_2;
        let v = [[c, c, 0.0], [c, -c, 0.0], [0.0, 0.0, 1.0]];
        let lam = [0.95, 0.5, 0.1];
        let mut b = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                b[i][j] = (0..3).map(|k| v[i][k] * lam[k] * v[j][k]).sum();
            }
        }
        let exact = 2.0 / (1.0 + (1.0f64 - 0.95 * 0.95).sqrt());
        // From the plain (ω = 1) rate and from an under-relaxed ω = 1.3 rate.
        for w0 in [1.0, 1.3] {
            let rate = sor_rate(&b, w0, 200);
            let w = young_omega(rate, w0).expect("linear regime");
            assert!((w - exact).abs() < 2e-3, "from omega {w0}: {w} vs {exact}");
        }
        // The proposed ω beats its neighbours and plain Gauss-Seidel by far.
        let r_opt = sor_rate(&b, exact, 200);
        assert!(r_opt < sor_rate(&b, exact - 0.1, 200));
        assert!(r_opt < sor_rate(&b, (exact + 0.1).min(1.99), 200));
        assert!(r_opt < 0.6 * sor_rate(&b, 1.0, 200));
        // Past the optimum the rate is ω − 1 and ω is lowered; λ ≥ 1 gives nothing.
        let past = young_omega(0.9 - 1e-9, 1.9).unwrap();
        assert!(past < 1.9 && past > 1.8);
        assert!(young_omega(1.2, 1.0).is_none());
    }
}
