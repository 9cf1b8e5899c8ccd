//! Error type of the evaluation crate: every variant names the file, line or row at fault.

use std::path::PathBuf;

/// Errors raised while reading datasets or evaluating maps.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// An I/O error on `path`.
    #[error("{path}: {source}")]
    Io {
        /// File involved.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// A line of a text file could not be parsed.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// File involved.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// An index read from a file is outside the mesh it refers to.
    #[error(
        "{path}:{line}: index {value} ({base}-based) is out of range for a mesh with {n} vertices"
    )]
    IndexOutOfRange {
        /// File involved.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The value as written in the file.
        value: i64,
        /// Index base of the file (0 or 1).
        base: u32,
        /// Number of vertices of the mesh.
        n: usize,
    },
    /// A file has the wrong number of rows.
    #[error("{path}: {got} rows but {expected} expected ({what})")]
    RowCount {
        /// File involved.
        path: PathBuf,
        /// Rows read.
        got: usize,
        /// Rows expected.
        expected: usize,
        /// What fixes the expected count.
        what: String,
    },
    /// A dataset file or directory is missing.
    #[error("{path}: not found ({what})")]
    Missing {
        /// Path looked for.
        path: PathBuf,
        /// What it should hold.
        what: String,
    },
    /// Inputs that do not fit together (map length vs mesh, ground truth lengths, …).
    #[error("{0}")]
    Mismatch(String),
    /// A mesh problem (reading or validating).
    #[error(transparent)]
    Mesh(#[from] noniso_mesh::MeshError),
    /// PNG encoding failed.
    #[error("png: {0}")]
    Png(String),
    /// A projection onto an image surface failed.
    #[error(transparent)]
    Project(#[from] noniso_project::ProjectError),
}

/// Result alias of the evaluation crate.
pub type Result<T, E = EvalError> = std::result::Result<T, E>;

impl EvalError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        EvalError::Io {
            path: path.into(),
            source,
        }
    }
    pub(crate) fn parse(path: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        EvalError::Parse {
            path: path.into(),
            line,
            message: message.into(),
        }
    }
}
