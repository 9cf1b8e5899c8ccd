//! Error type of the GWCNN crate.

use std::path::PathBuf;

/// Errors of the classifier, the dataset readers and the model files.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CnnError {
    /// An input has the wrong size.
    #[error("{what} has size {got}, expected {expected}")]
    Shape {
        /// Which input.
        what: &'static str,
        /// Its size.
        got: String,
        /// The size it must have.
        expected: String,
    },
    /// A configuration or option value is invalid.
    #[error("invalid {what}: {reason}")]
    InvalidArgument {
        /// Which option.
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// An input contains a non-finite value.
    #[error("{what} has a non-finite value at {at}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Where.
        at: String,
    },
    /// A labels file or model file is malformed.
    #[error("{path}:{line}: {reason}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line (0 when not line-based).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// An error while processing one input file (the file is named, the cause kept).
    #[error("{path}: {source}")]
    InFile {
        /// The file.
        path: PathBuf,
        /// What went wrong with it.
        source: Box<CnnError>,
    },
    /// Error of the mesh crate (reading meshes, npz files).
    #[error(transparent)]
    Mesh(#[from] noniso_mesh::MeshError),
    /// Error of the GW crate (layer, sampling, features).
    #[error(transparent)]
    Gw(#[from] noniso_gw::GwError),
    /// Error of the spectral crate (WKS).
    #[error(transparent)]
    Spectral(#[from] noniso_spectral::SpectralError),
}

/// Result alias.
pub type Result<T> = std::result::Result<T, CnnError>;
