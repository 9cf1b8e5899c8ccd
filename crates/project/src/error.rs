//! Error type of the projection crate (§2.2.3): every variant names what is wrong and where.

/// Errors raised when building an embedded mesh or projecting queries onto it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProjectError {
    /// The embedding dimension is zero.
    #[error("embedding dimension k must be at least 1")]
    ZeroDimension,
    /// The mesh has no vertices or no faces.
    #[error("embedded mesh is empty: {vertices} vertices, {faces} faces")]
    Empty {
        /// Vertex count.
        vertices: usize,
        /// Face count.
        faces: usize,
    },
    /// The coordinate buffer is not a whole number of k-vectors.
    #[error("coordinate buffer has {len} values, which is not a multiple of k = {k}")]
    CoordsLength {
        /// Buffer length.
        len: usize,
        /// Embedding dimension.
        k: usize,
    },
    /// A face references a vertex that does not exist.
    #[error("face {face} references vertex {vertex} but the embedding has {n_vertices} vertices")]
    FaceIndex {
        /// Face index.
        face: usize,
        /// Offending vertex index.
        vertex: u32,
        /// Number of embedded vertices.
        n_vertices: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate {coord} ({value})")]
    NonFiniteVertex {
        /// Vertex index.
        vertex: usize,
        /// Coordinate index (0..k).
        coord: usize,
        /// The value.
        value: f64,
    },
    /// The query buffer is not a whole number of k-vectors.
    #[error("query buffer has {len} values, which is not a multiple of k = {k}")]
    QueryLength {
        /// Buffer length.
        len: usize,
        /// Embedding dimension.
        k: usize,
    },
    /// A query coordinate is NaN or infinite.
    #[error("query {query} has a non-finite coordinate {coord} ({value})")]
    NonFiniteQuery {
        /// Query index.
        query: usize,
        /// Coordinate index (0..k).
        coord: usize,
        /// The value.
        value: f64,
    },
    /// The block lengths of a weighted metric do not add up to k.
    #[error("block lengths add up to {sum} but the embedding dimension is k = {k}")]
    BlockLengths {
        /// Sum of the block lengths.
        sum: usize,
        /// Embedding dimension.
        k: usize,
    },
    /// A block weight is negative, zero or not finite.
    #[error("block {block} has weight {weight}; weights must be finite and positive")]
    BlockWeight {
        /// Block index.
        block: usize,
        /// The weight.
        weight: f64,
    },
}

/// Result alias of this crate.
pub type Result<T, E = ProjectError> = std::result::Result<T, E>;
