//! The metric alignment layer (thesis §5.2, Fig. 5.5): maps k per-point features f of a shape
//! (distances D, measure μ) to a k-channel image f0 = Γ\[μ\]f on the canonical grid Σ0 with a
//! learnable metric D0, and back-propagates dL/df0 to dL/dD0 (App. C).
//!
//! Schedule of §5.2.2: an initial map with 50 GW iterations, then I = 5 iterations warm-started
//! from the previous epoch's Γ; only those 5 are differentiated (Γ from the previous epoch is
//! a constant).

use faer::{Mat, MatRef};

use crate::error::{GwError, Result};
use crate::gradient::GwGradient;
use crate::grid::{GridOptions, grid_metric};
use crate::gw::{GwInfo, GwOptions, GwProblem, GwStart, GwTape, entropic_gw, entropic_gw_taped};

/// Options of the layer (§5.2.2).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct LayerOptions {
    /// The canonical grid (32 × 32, α_x = 1.1, α_y = 1.2; §5.3).
    pub grid: GridOptions,
    /// GW options of the initial map: α = 0.005, I = 50 (§5.2.2, §5.4 "Timing"); this map is
    /// not differentiated, so its projections stop at a marginal violation of 1e-6.
    pub initial: GwOptions,
    /// GW options of each warm-started, differentiated forward pass: α = 0.005, I = 5.
    pub warm: GwOptions,
}

impl Default for LayerOptions {
    fn default() -> Self {
        let mut initial = GwOptions::with(0.005, 50);
        initial.sinkhorn.tol = 1e-6;
        Self {
            grid: GridOptions::default(),
            initial,
            warm: GwOptions::with(0.005, 5),
        }
    }
}

/// One shape as seen by the layer.
#[derive(Debug, Clone, Copy)]
pub struct LayerInput<'a> {
    /// Max-normalized distances D (n × n).
    pub d: MatRef<'a, f64>,
    /// Measure μ (length n), total mass equal to that of μ0 (1).
    pub mu: &'a [f64],
    /// Per-point features f (n × k).
    pub features: MatRef<'a, f64>,
}

/// Warm-start cache of one shape: Γ and the Sinkhorn potentials of its last forward pass.
#[derive(Debug, Clone)]
pub struct WarmState {
    /// Γ (n0 × n).
    pub gamma: Mat<f64>,
    /// ln v.
    pub log_v: Vec<f64>,
    /// ln w.
    pub log_w: Vec<f64>,
}

/// Output of [`MetricAlignmentLayer::forward`].
#[derive(Debug, Clone)]
pub struct LayerOutput {
    /// f0 = Γ\[μ\]f (n0 × k); channel c as an image: pixel (row, col) = `images[(row·side + col, c)]`.
    pub images: Mat<f64>,
    /// The new warm state (Γ of this pass).
    pub state: WarmState,
    /// GW report of this pass.
    pub info: GwInfo,
    tape: GwTape,
    fm: Mat<f64>,
}

impl LayerOutput {
    /// Channel `c` reshaped to a side × side image.
    pub fn channel(&self, side: usize, c: usize) -> Mat<f64> {
        Mat::from_fn(side, side, |r, q| self.images[(r * side + q, c)])
    }
}

/// The layer: the learnable target metric D0 and measure μ0 of the grid.
#[derive(Debug, Clone)]
pub struct MetricAlignmentLayer {
    d0: Mat<f64>,
    mu0: Vec<f64>,
    /// Options.
    pub options: LayerOptions,
}

impl MetricAlignmentLayer {
    /// Layer with D0 initialized to the distorted grid metric (§5.3) and uniform μ0.
    pub fn new(options: LayerOptions) -> Self {
        let (d0, mu0) = grid_metric(&options.grid);
        Self { d0, mu0, options }
    }
    /// The current target metric D0.
    pub fn d0(&self) -> MatRef<'_, f64> {
        self.d0.as_ref()
    }
    /// μ0.
    pub fn mu0(&self) -> &[f64] {
        &self.mu0
    }
    /// Grid side √n0.
    pub fn side(&self) -> usize {
        self.options.grid.side
    }
    /// Replaces D0.
    ///
    /// # Errors
    /// [`GwError::Shape`] if the size changes.
    pub fn set_d0(&mut self, d0: Mat<f64>) -> Result<()> {
        if d0.nrows() != self.d0.nrows() || d0.ncols() != self.d0.ncols() {
            return Err(GwError::Shape {
                what: "new D0",
                got: format!("{} x {}", d0.nrows(), d0.ncols()),
                expected: format!("{} x {}", self.d0.nrows(), self.d0.ncols()),
            });
        }
        self.d0 = d0;
        Ok(())
    }
    fn problem<'a>(&'a self, x: &LayerInput<'a>) -> Result<GwProblem<'a>> {
        if x.features.nrows() != x.d.nrows() {
            return Err(GwError::Shape {
                what: "features",
                got: format!("{} x {}", x.features.nrows(), x.features.ncols()),
                expected: format!("{} x k (one row per point of D)", x.d.nrows()),
            });
        }
        GwProblem::new(self.d0.as_ref(), x.d, &self.mu0, x.mu)
    }
    /// The initial map: `options.initial` GW iterations from the default start.
    ///
    /// # Errors
    /// Invalid shapes / measures (see [`GwProblem::new`]).
    pub fn initial_state(&self, x: &LayerInput<'_>) -> Result<WarmState> {
        let p = self.problem(x)?;
        let r = entropic_gw(&p, None, &self.options.initial)?;
        Ok(WarmState {
            gamma: r.gamma,
            log_v: r.log_v,
            log_w: r.log_w,
        })
    }
    /// One differentiable pass: `options.warm` GW iterations from `state`, images f0 = Γ\[μ\]f.
    ///
    /// # Errors
    /// Invalid shapes / measures, or a `state` of the wrong size.
    pub fn forward(&self, x: &LayerInput<'_>, state: &WarmState) -> Result<LayerOutput> {
        let p = self.problem(x)?;
        let start = GwStart {
            gamma: state.gamma.as_ref(),
            log_v: Some(&state.log_v),
            log_w: Some(&state.log_w),
        };
        let (r, tape) = entropic_gw_taped(&p, Some(&start), &self.options.warm)?;
        let (n, k) = (x.features.nrows(), x.features.ncols());
        let fm = Mat::from_fn(n, k, |i, c| x.mu[i] * x.features[(i, c)]);
        let mut images = Mat::<f64>::zeros(self.mu0.len(), k);
        faer::linalg::matmul::matmul(
            images.as_mut(),
            faer::Accum::Replace,
            r.gamma.as_ref(),
            fm.as_ref(),
            1.0,
            faer::get_global_parallelism(),
        );
        Ok(LayerOutput {
            images,
            state: WarmState {
                gamma: r.gamma,
                log_v: r.log_v,
                log_w: r.log_w,
            },
            info: r.info,
            tape,
            fm,
        })
    }
    /// dL/dD0 from dL/df0 (n0 × k): dL/dΓ = (dL/df0)(\[μ\]f)ᵀ, then App. C.
    ///
    /// # Errors
    /// [`GwError::Shape`] if `d_images` is not n0 × k; errors of [`GwTape::backward`].
    pub fn backward(&self, out: &LayerOutput, d_images: MatRef<'_, f64>) -> Result<GwGradient> {
        if d_images.nrows() != out.images.nrows() || d_images.ncols() != out.images.ncols() {
            return Err(GwError::Shape {
                what: "dL/df0",
                got: format!("{} x {}", d_images.nrows(), d_images.ncols()),
                expected: format!("{} x {}", out.images.nrows(), out.images.ncols()),
            });
        }
        let mut dg = Mat::<f64>::zeros(out.images.nrows(), out.fm.nrows());
        faer::linalg::matmul::matmul(
            dg.as_mut(),
            faer::Accum::Replace,
            d_images,
            out.fm.as_ref().transpose(),
            1.0,
            faer::get_global_parallelism(),
        );
        out.tape.backward(dg.as_ref())
    }
}
