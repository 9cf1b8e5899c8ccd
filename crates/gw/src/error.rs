//! Error type of the GW crate: every variant names what is wrong and where (thesis ch. 5).

/// Errors raised by the Gromov–Wasserstein solvers, the metric alignment layer and the shape
/// preprocessing of §5.2.2.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GwError {
    /// A matrix or vector has the wrong size.
    #[error("{what} has shape {got}, expected {expected}")]
    Shape {
        /// Which input.
        what: &'static str,
        /// Its shape.
        got: String,
        /// The shape it must have.
        expected: String,
    },
    /// An input contains a non-finite entry.
    #[error("{what} has a non-finite entry {value} at {at}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Index of the entry ("(i, j)" or "i").
        at: String,
        /// The value found.
        value: f64,
    },
    /// A measure (μ or μ0) or an initial plan has a non-positive entry.
    #[error("{what} must be strictly positive, but entry {index} is {value}")]
    NotPositive {
        /// Which input.
        what: &'static str,
        /// Index of the entry.
        index: usize,
        /// The value found.
        value: f64,
    },
    /// The two measures have different total mass, so M(μ0, μ) is empty.
    #[error(
        "total masses differ: sum(mu0) = {mass0}, sum(mu) = {mass}; normalize both (e.g. to 1) so that M(mu0, mu) is non-empty"
    )]
    MassMismatch {
        /// Σ μ0.
        mass0: f64,
        /// Σ μ.
        mass: f64,
    },
    /// A scalar parameter is outside its admissible range.
    #[error("parameter {name} = {value} is invalid: {reason}")]
    Parameter {
        /// Parameter name with its thesis symbol.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The admissible range.
        reason: &'static str,
    },
    /// The linear system of the implicit Sinkhorn derivative (C.9–C.13) could not be solved.
    #[error("implicit Sinkhorn system at GW iteration {iteration} is singular: {reason}")]
    SingularSystem {
        /// Outer GW iteration (1-based) whose projection was being differentiated.
        iteration: usize,
        /// Details.
        reason: String,
    },
    /// A Sinkhorn projection stopped before its tolerance where a fixed point is required.
    #[error(
        "the Sinkhorn projection of GW iteration {iteration} stopped at marginal violation {violation:.3e} above its tolerance {tol:.1e}; the implicit gradient (App. C) holds at the fixed point only: raise SinkhornOptions::max_iters or alpha"
    )]
    NotConverged {
        /// Outer GW iteration (1-based).
        iteration: usize,
        /// Its final marginal violation (relative L1).
        violation: f64,
        /// The tolerance it was run to.
        tol: f64,
    },
    /// An error inside a longer computation, with where it happened (training epoch, shape).
    #[error("{context}: {source}")]
    Context {
        /// Where (e.g. "Siamese epoch 12, shape 3").
        context: String,
        /// The underlying error.
        #[source]
        source: Box<GwError>,
    },
    /// Not enough points / samples for the requested operation.
    #[error("{what}: {reason}")]
    TooFew {
        /// Operation.
        what: &'static str,
        /// Details.
        reason: String,
    },
    /// Error from the mesh crate (solving the conformal-factor Poisson problem, ...).
    #[error(transparent)]
    Mesh(#[from] noniso_mesh::MeshError),
    /// Error from the spectral crate (the eigenpairs of the WKS feature).
    #[error("WKS feature: {0}")]
    Spectral(#[from] noniso_spectral::SpectralError),
    /// A sparse factorization failed.
    #[error("{what}: sparse factorization failed: {reason}")]
    Factorization {
        /// Which system.
        what: &'static str,
        /// Details.
        reason: String,
    },
}

impl GwError {
    /// Wraps the error with where it happened.
    pub fn context(self, context: impl Into<String>) -> Self {
        Self::Context {
            context: context.into(),
            source: Box::new(self),
        }
    }
}

/// Result alias of the crate.
pub type Result<T, E = GwError> = std::result::Result<T, E>;
