//! Error type of the mesh crate: every variant names what is wrong and where.

use std::path::PathBuf;

/// Errors raised when reading, validating or using a mesh or a map.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// An I/O error while reading or writing `path`.
    #[error("{path}: {source}")]
    Io {
        /// File involved.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// A file could not be parsed.
    #[error("{path}: {message}")]
    Parse {
        /// File involved.
        path: PathBuf,
        /// What went wrong and where (line / element).
        message: String,
    },
    /// The file extension / content is not a mesh format we read.
    #[error("{path}: unsupported mesh format (expected .obj, .off, .ply, .gltf or .glb)")]
    UnsupportedFormat {
        /// File involved.
        path: PathBuf,
    },
    /// The mesh has no vertices or no faces.
    #[error("mesh is empty: {vertices} vertices, {faces} faces")]
    Empty {
        /// Vertex count.
        vertices: usize,
        /// Face count.
        faces: usize,
    },
    /// A face references a vertex that does not exist.
    #[error("face {face} references vertex {vertex} but the mesh has {n_vertices} vertices")]
    IndexOutOfRange {
        /// Face index.
        face: usize,
        /// Offending vertex index.
        vertex: i64,
        /// Number of vertices.
        n_vertices: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate {coords:?}")]
    NonFinite {
        /// Vertex index.
        vertex: usize,
        /// Its coordinates.
        coords: [f64; 3],
    },
    /// A vertex coordinate is so large that squared lengths and areas overflow f64.
    #[error(
        "vertex {vertex} has coordinates {coords:?}: beyond 1e150 their squares overflow, so lengths and areas would be infinite; rescale the mesh"
    )]
    CoordinateOverflow {
        /// Vertex index.
        vertex: usize,
        /// Its coordinates.
        coords: [f64; 3],
    },
    /// The mesh fails validation; the report lists every problem found.
    #[error("invalid mesh: {0}")]
    Invalid(Box<crate::validate::ValidationReport>),
    /// A map does not fit the meshes it is used with.
    #[error("invalid map: {0}")]
    Map(String),
    /// An argument is outside its valid range (a source index, a parameter).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A numerical step (factorization, solve) failed.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// Result alias of the mesh crate.
pub type Result<T, E = MeshError> = std::result::Result<T, E>;

impl MeshError {
    pub(crate) fn parse(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        MeshError::Parse {
            path: path.into(),
            message: message.into(),
        }
    }
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        MeshError::Io {
            path: path.into(),
            source,
        }
    }
}
