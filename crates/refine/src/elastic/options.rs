//! Options of the elastic correspondence (thesis §4.4.2 and §4.5): the paper's values, each
//! with its symbol and section.

use noniso_project::ProjectOptions;

use super::energy::{Bending, BendingWeight, Material};
use super::lbfgs::LbfgsOptions;
use crate::error::{RefineError, Result};

/// Which energy is minimized.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Model {
    /// E_bij (4.6): both deformations, both fits and the reversibility terms (γ).
    #[default]
    Bijective,
    /// E_inj (4.4): the source deformed onto the target only (near-isometric pairs, partial
    /// matching, §4.2.1).
    Injective,
}

/// How the fit weight β grows (§4.4.2: "from 1e3 linearly to 2e5 over the first 200
/// iterations").
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BetaSchedule {
    /// β_k = start + (end − start) · min(k − 1, ramp)/ramp, k = 1, 2, ….
    Linear {
        /// β_1. Default 1e3.
        start: f64,
        /// β after the ramp. Default 2e5.
        end: f64,
        /// Iterations of growth. Default 200.
        ramp: usize,
    },
    /// A constant β (fig4.8 uses 1 and 100; tests at fixed β, where the energy cannot rise).
    Fixed(f64),
}

impl BetaSchedule {
    /// β of outer iteration k (1-based).
    pub fn beta(&self, k: usize) -> f64 {
        match *self {
            BetaSchedule::Linear { start, end, ramp } => {
                let t = (k.max(1) - 1).min(ramp) as f64 / ramp.max(1) as f64;
                start + (end - start) * t
            }
            BetaSchedule::Fixed(b) => b,
        }
    }

    /// True once β no longer changes (from iteration k on).
    pub fn settled(&self, k: usize) -> bool {
        match *self {
            BetaSchedule::Linear { ramp, .. } => k > ramp,
            BetaSchedule::Fixed(_) => true,
        }
    }
}

/// Options of [`super::elastic`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct ElasticOptions {
    /// E_bij or E_inj. Default bijective (every experiment of §4.5 except FAUST intra and the
    /// partial case).
    pub model: Model,
    /// α, the membrane weight of W_def (§4.2.2). Default 20 (§4.4.2).
    pub alpha: f64,
    /// η, the bending weight (§4.3.2): 0.1 for strongly non-isometric pairs (SHREC'07), 0.01
    /// FAUST intra, 0.001 FAUST inter, 0.002 otherwise (§4.5). Default 0.002.
    pub eta: f64,
    /// β of the fit terms, and β̃ = β. Default 1e3 → 2e5 over 200 iterations (§4.4.2).
    pub beta: BetaSchedule,
    /// γ of the reversibility terms, and γ̃ = γ (bijective model). Default 2e4 (§4.4.2).
    pub gamma: f64,
    /// K, outer iterations at most. Default 300 (Alg. 4.1).
    pub outer_iterations: usize,
    /// Stop once β has settled and |ΔE| ≤ tol · E between outer iterations (the threshold
    /// is not given in the thesis; ours). Default 1e-6.
    pub tol: f64,
    /// The partial variant (§4.5.2): no unit-area scaling, α/s and β/(s s₂) (and γ/(s s₂)),
    /// s, s₂ the areas of M1 and M2. Default false.
    pub partial: bool,
    /// μ, λ of W (4.7) and the ε of its log extension. Default 1, 1, 1e-4.
    pub material: Material,
    /// Cosine (4.9, default) or Discrete Shells (4.8) bending.
    pub bending: Bending,
    /// d̂_e as printed ((â + â′)/3, default) or GOAST's (â + â′).
    pub bending_weight: BendingWeight,
    /// A deformed face with area below this × its reference area is degenerate, and its
    /// edges leave the bending sum (§4.4.2, threshold ours). Default 1e-3. A sliver that stays
    /// in the sum makes the V-step stiff (its normals' derivatives grow as 1/area): on the
    /// TOSCA bench pair a face at 5.4e-6 of its reference area carried 2.2e4 of the 2.7e4 of
    /// ‖∇F‖ and froze its V-steps at 6.3 evaluations per L-BFGS iteration with the former
    /// 1e-6. With 1e-3 that pair takes 2.2× fewer evaluations to a 3 % lower energy, and the
    /// FAUST bench pair's error is unchanged; 1e-2 (= √ε of [`Material::log_eps`], where the
    /// membrane's −log det is already linear) saves more on TOSCA but raised the FAUST error
    /// (docs/architecture.md, Elastic, "Sliver faces").
    ///
    /// [`Material::log_eps`]: super::Material::log_eps
    pub degenerate: f64,
    /// The V-steps' L-BFGS (50 iterations, ‖∇F‖ ≤ 1e-8 as §4.4.2's BFGS).
    pub lbfgs: LbfgsOptions,
    /// Start each V-step's L-BFGS from the curvature pairs of the previous V-step of the same
    /// direction instead of a scaled identity (the objective changes little between outer
    /// iterations). Default true: on the FAUST bench pair the energy at outer iteration 200 is
    /// 4.2× lower (13.5 against 56.6), with better maps, though the run no longer stops early
    /// (all 300 outer iterations, 2.1× the evaluations); on the TOSCA one it ends 21 % lower
    /// with 46 % fewer evaluations (docs/architecture.md, V-step solver).
    /// The thesis's BFGS restarted each V-step (§4.4.2 is silent; this is our choice).
    pub warm_memory: bool,
    /// Options of the P-step projections (R^6, R^3 for the injective model).
    pub project: ProjectOptions,
}

impl Default for ElasticOptions {
    fn default() -> Self {
        Self {
            model: Model::Bijective,
            alpha: 20.0,
            eta: 0.002,
            beta: BetaSchedule::Linear {
                start: 1e3,
                end: 2e5,
                ramp: 200,
            },
            gamma: 2e4,
            outer_iterations: 300,
            tol: 1e-6,
            partial: false,
            material: Material::default(),
            bending: Bending::Cosine,
            bending_weight: BendingWeight::Thesis,
            degenerate: 1e-3,
            lbfgs: LbfgsOptions::default(),
            warm_memory: true,
            project: ProjectOptions::default(),
        }
    }
}

impl ElasticOptions {
    /// Sets [`ElasticOptions::outer_iterations`].
    pub fn with_iterations(mut self, k: usize) -> Self {
        self.outer_iterations = k;
        self
    }
    /// Sets [`ElasticOptions::eta`].
    pub fn with_eta(mut self, eta: f64) -> Self {
        self.eta = eta;
        self
    }
    /// Sets [`ElasticOptions::model`].
    pub fn with_model(mut self, m: Model) -> Self {
        self.model = m;
        self
    }
    /// Sets [`ElasticOptions::beta`].
    pub fn with_beta(mut self, b: BetaSchedule) -> Self {
        self.beta = b;
        self
    }

    pub(crate) fn check(&self) -> Result<()> {
        let pos = |x: f64| x > 0.0 && x.is_finite();
        let nonneg = |x: f64| x >= 0.0 && x.is_finite();
        let bad = |name: &'static str, value: String, expected: &'static str| {
            Err(RefineError::InvalidOption {
                name,
                value,
                expected,
            })
        };
        if !pos(self.alpha) {
            return bad(
                "alpha (membrane weight α, §4.2.2)",
                self.alpha.to_string(),
                "positive and finite",
            );
        }
        if !nonneg(self.eta) {
            return bad(
                "eta (bending weight η, §4.3.2)",
                self.eta.to_string(),
                "non-negative and finite",
            );
        }
        let beta_ok = match self.beta {
            BetaSchedule::Linear { start, end, ramp } => pos(start) && pos(end) && ramp > 0,
            BetaSchedule::Fixed(b) => pos(b),
        };
        if !beta_ok {
            return bad(
                "beta (fit weight β, §4.4.2)",
                format!("{:?}", self.beta),
                "positive and finite, with a ramp of at least 1 iteration",
            );
        }
        if !nonneg(self.gamma) {
            return bad(
                "gamma (reversibility weight γ, §4.4.2)",
                self.gamma.to_string(),
                "non-negative and finite",
            );
        }
        if self.outer_iterations == 0 {
            return bad("outer_iterations (K, Alg. 4.1)", "0".into(), "at least 1");
        }
        if !(nonneg(self.tol) && (0.0..1.0).contains(&self.degenerate)) {
            return bad(
                "tol / degenerate",
                format!("{} / {}", self.tol, self.degenerate),
                "tol ≥ 0, degenerate in [0, 1)",
            );
        }
        let m = &self.material;
        if !pos(m.mu) || !nonneg(m.lambda) || !pos(m.log_eps) || m.log_eps >= 1.0 {
            return bad(
                "material (μ, λ, ε of (4.7))",
                format!("{m:?}"),
                "μ > 0, λ ≥ 0, 0 < ε < 1",
            );
        }
        if self.lbfgs.memory == 0 || self.lbfgs.max_iterations == 0 {
            return bad(
                "lbfgs (memory, iterations)",
                format!("{:?}", self.lbfgs),
                "both at least 1",
            );
        }
        Ok(())
    }
}
