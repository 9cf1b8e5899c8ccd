//! Error type of the visualization crate: every variant names what is wrong and where.

/// Errors raised while rendering, transferring textures or exporting.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VizError {
    /// A mesh or map problem (also wraps file I/O errors of atomic writes).
    #[error(transparent)]
    Mesh(#[from] noniso_mesh::MeshError),
    /// PNG encoding or decoding failed.
    #[error("png: {0}")]
    Png(String),
    /// An attribute array does not match the mesh it is used with.
    #[error("{what} has {got} entries but the mesh has {expected} {of}")]
    AttributeLength {
        /// Which attribute ("vertex colours", "uv", ...).
        what: &'static str,
        /// Its length.
        got: usize,
        /// Expected length.
        expected: usize,
        /// What the expected count counts ("vertices").
        of: &'static str,
    },
    /// Invalid option values (e.g. a zero image size).
    #[error("invalid option: {0}")]
    Options(String),
}

/// Result alias of the visualization crate.
pub type Result<T, E = VizError> = std::result::Result<T, E>;
