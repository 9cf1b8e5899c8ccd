//! Error type of the refinement crate.

/// Errors of map refinement: inputs that do not fit each other, and failures of the
/// underlying solvers (each message names the offending size or item).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RefineError {
    /// Sizes of bases, functional maps or maps do not agree.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A functional map or an embedding holds NaN or infinite values.
    #[error("non-finite input: {0}")]
    NonFinite(String),
    /// The projection engine failed.
    #[error(transparent)]
    Project(#[from] noniso_project::ProjectError),
    /// A mesh or map error.
    #[error(transparent)]
    Mesh(#[from] noniso_mesh::MeshError),
    /// An eigen-solver error.
    #[error(transparent)]
    Spectral(#[from] noniso_spectral::SpectralError),
    /// A dense factorization failed.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// Result alias of the refinement crate.
pub type Result<T, E = RefineError> = std::result::Result<T, E>;
