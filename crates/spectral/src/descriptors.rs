//! Spectral point descriptors: the Heat Kernel Signature (Sun, Ovsjanikov & Guibas 2009), the
//! Wave Kernel Signature and the landmark Wave Kernel Map (Aubry, Schlickewei & Cremers 2011),
//! used as descriptor constraints for functional maps in the thesis (§2.3.1, §3.4: "Wave
//! Kernel Map as landmark descriptors as well as Wave Kernel Signature").
//!
//! All descriptors are computed for the shape scaled to unit area (λ̂ = λ·area,
//! φ̂ = φ·√area), so they are scale invariant and comparable between shapes of different size.

use faer::Mat;

use crate::basis::LaplaceBasis;

/// Options of the WKS / landmark WKM (Aubry et al. 2011, §4 of their paper).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct WksOptions {
    /// Number of log-energies N. Default 100.
    pub n_energies: usize,
    /// Variance factor: σ = variance · δ, δ the spacing of the log-energy grid. Default 7.
    pub variance: f64,
}

impl Default for WksOptions {
    fn default() -> Self {
        Self {
            n_energies: 100,
            variance: 7.0,
        }
    }
}

/// Log-energy grid and σ of the WKS: e_j = linspace(log λ_2, log λ_max / 1.02, N) over the
/// nonzero eigenvalues, σ = variance·(e_2 − e_1) (Aubry et al.'s reference parameterization).
/// Returns (log-eigenvalues with −∞ for the null space, energies, σ).
fn unit_area(basis: &LaplaceBasis) -> (Vec<f64>, f64) {
    let area: f64 = basis.mass.iter().sum();
    (basis.evals.iter().map(|l| l * area).collect(), area.sqrt())
}

fn wks_grid(evals: &[f64], opts: &WksOptions) -> (Vec<f64>, Vec<f64>, f64) {
    let lmax = evals.iter().cloned().fold(0.0f64, f64::max);
    let zero_tol = 1e-8 * lmax.max(1e-300);
    let loge: Vec<f64> = evals
        .iter()
        .map(|&l| {
            if l > zero_tol {
                l.ln()
            } else {
                f64::NEG_INFINITY
            }
        })
        .collect();
    let first = loge
        .iter()
        .cloned()
        .filter(|x| x.is_finite())
        .fold(f64::INFINITY, f64::min);
    let last = lmax.ln() / 1.02;
    let (e0, e1) = if last > first {
        (first, last)
    } else {
        (first, first + 1.0)
    };
    let nn = opts.n_energies.max(2);
    let energies: Vec<f64> = (0..nn)
        .map(|j| e0 + (e1 - e0) * j as f64 / (nn - 1) as f64)
        .collect();
    let sigma = opts.variance * (energies[1] - energies[0]);
    (loge, energies, sigma)
}

/// Wave Kernel Signature (#V × N): WKS(x, e) = Σ_k φ_k(x)² exp(−(e − log λ_k)²/2σ²) / C_e with
/// C_e = Σ_k exp(−(e − log λ_k)²/2σ²) (zero eigenvalues excluded).
pub fn wks(basis: &LaplaceBasis, opts: &WksOptions) -> Mat<f64> {
    let (ev, s) = unit_area(basis);
    let (loge, energies, sigma) = wks_grid(&ev, opts);
    let n = basis.n_vertices();
    let weights = wks_weights(&loge, &energies, sigma);
    let sq = Mat::<f64>::from_fn(n, basis.k(), |i, k| (s * basis.evecs[(i, k)]).powi(2));
    crate::dense::matmul(sq.as_ref(), weights.as_ref())
}

/// Normalized weights W[k, j] = exp(−(e_j − log λ_k)²/2σ²)/C_{e_j} (k × N).
fn wks_weights(loge: &[f64], energies: &[f64], sigma: f64) -> Mat<f64> {
    let mut w = Mat::<f64>::from_fn(loge.len(), energies.len(), |k, j| {
        if loge[k].is_finite() {
            (-(energies[j] - loge[k]).powi(2) / (2.0 * sigma * sigma)).exp()
        } else {
            0.0
        }
    });
    for j in 0..energies.len() {
        let c: f64 = (0..loge.len()).map(|k| w[(k, j)]).sum();
        if c > 0.0 {
            for k in 0..loge.len() {
                w[(k, j)] /= c;
            }
        }
    }
    w
}

/// Landmark Wave Kernel Map (#V × (L·N)): for landmark p and energy e,
/// WKM_p(x, e) = Σ_k φ_k(p) φ_k(x) exp(−(e − log λ_k)²/2σ²) / C_e. Columns are grouped by
/// landmark (landmark-major). Corresponding landmarks on two shapes give corresponding columns.
///
/// # Panics
/// If a landmark index is out of range.
#[track_caller]
pub fn landmark_wkm(basis: &LaplaceBasis, landmarks: &[usize], opts: &WksOptions) -> Mat<f64> {
    let (ev, s) = unit_area(basis);
    let (loge, energies, sigma) = wks_grid(&ev, opts);
    let weights = wks_weights(&loge, &energies, sigma);
    let (n, k, ne) = (basis.n_vertices(), basis.k(), energies.len());
    let mut coef = Mat::<f64>::zeros(k, landmarks.len() * ne);
    for (l, &p) in landmarks.iter().enumerate() {
        assert!(
            p < n,
            "landmark_wkm: landmark {p} out of range ({n} vertices)"
        );
        for j in 0..ne {
            for kk in 0..k {
                coef[(kk, l * ne + j)] = s * s * basis.evecs[(p, kk)] * weights[(kk, j)];
            }
        }
    }
    crate::dense::matmul(basis.evecs.as_ref(), coef.as_ref())
}

/// Options of the HKS.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct HksOptions {
    /// Number of times. Default 100.
    pub n_times: usize,
    /// Divide by the heat trace Σ_k exp(−λ_k t) ("scaled HKS"). Default true.
    pub scaled: bool,
}

impl Default for HksOptions {
    fn default() -> Self {
        Self {
            n_times: 100,
            scaled: true,
        }
    }
}

/// Heat Kernel Signature (#V × T): HKS(x, t) = Σ_k exp(−λ_k t) φ_k(x)², times log-spaced in
/// [4 ln 10 / λ̂_max, 4 ln 10 / λ̂_2] (Sun et al. 2009), for the unit-area shape.
pub fn hks(basis: &LaplaceBasis, opts: &HksOptions) -> Mat<f64> {
    let (ev, s) = unit_area(basis);
    let lmax = ev.iter().cloned().fold(0.0f64, f64::max);
    let l2 = ev
        .iter()
        .cloned()
        .filter(|&l| l > 1e-8 * lmax)
        .fold(f64::INFINITY, f64::min);
    let (tmin, tmax) = (4.0 * 10f64.ln() / lmax, 4.0 * 10f64.ln() / l2.min(lmax));
    let nt = opts.n_times.max(1);
    let times: Vec<f64> = (0..nt)
        .map(|j| {
            let s = if nt == 1 {
                0.0
            } else {
                j as f64 / (nt - 1) as f64
            };
            (tmin.ln() + (tmax.ln() - tmin.ln()) * s).exp()
        })
        .collect();
    let mut w = Mat::<f64>::from_fn(basis.k(), nt, |k, j| (-ev[k].max(0.0) * times[j]).exp());
    if opts.scaled {
        for j in 0..nt {
            let c: f64 = (0..basis.k()).map(|k| w[(k, j)]).sum();
            for k in 0..basis.k() {
                w[(k, j)] /= c;
            }
        }
    }
    let sq = Mat::<f64>::from_fn(basis.n_vertices(), basis.k(), |i, k| {
        (s * basis.evecs[(i, k)]).powi(2)
    });
    crate::dense::matmul(sq.as_ref(), w.as_ref())
}
