//! Error type of the refinement crate: typed variants whose fields name what is wrong and
//! where, so callers can react to them (the CLI adds the file and the flag that mends it).

use std::fmt;

/// Which mesh of a pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The source M1.
    Source,
    /// The target M2.
    Target,
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Side::Source => "source",
            Side::Target => "target",
        })
    }
}

/// Errors of map refinement.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RefineError {
    /// A basis has fewer functions than the method needs.
    #[error("the {side} basis has {available} functions but {needed} are needed")]
    BasisTooSmall {
        /// Which basis.
        side: Side,
        /// Functions needed.
        needed: usize,
        /// Functions available.
        available: usize,
    },
    /// A basis does not belong to its mesh (vertex count or total mass).
    #[error(
        "the {side} basis has {basis_vertices} vertices and mass {mass}, but the mesh has {mesh_vertices} vertices at unit area"
    )]
    BasisMismatch {
        /// Which side.
        side: Side,
        /// Rows of the basis.
        basis_vertices: usize,
        /// Vertices of the mesh.
        mesh_vertices: usize,
        /// Σ of the basis's lumped mass (1 for a basis of the unit-area mesh).
        mass: f64,
    },
    /// A pointwise map does not have one row per vertex of its source.
    #[error("the {direction} map has {rows} rows but its source mesh has {vertices} vertices")]
    MapLength {
        /// "forward" (M1 → M2) or "reverse" (M2 → M1).
        direction: &'static str,
        /// Rows given.
        rows: usize,
        /// Vertices of the map's source mesh.
        vertices: usize,
    },
    /// A functional map has the wrong size.
    #[error(
        "the functional map is {rows} × {cols} but {expected_rows} × {expected_cols} is needed"
    )]
    FmapShape {
        /// Rows given.
        rows: usize,
        /// Columns given.
        cols: usize,
        /// Rows needed.
        expected_rows: usize,
        /// Columns needed.
        expected_cols: usize,
    },
    /// A reference mesh of the elastic energies has a face of zero area (â_t divides (4.7)).
    #[error(
        "the elastic reference mesh has face {face} of area {area}; the membrane energy (4.7) needs non-degenerate reference faces (mend the mesh with --repair)"
    )]
    DegenerateReference {
        /// The face.
        face: usize,
        /// Its area.
        area: f64,
    },
    /// An input holds a NaN or infinite value.
    #[error("{what} has the non-finite value {value} at ({row}, {col})")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The value.
        value: f64,
    },
    /// An option is outside its range.
    #[error("option {name} = {value} is invalid: {expected}")]
    InvalidOption {
        /// Option name (with its symbol and section).
        name: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        expected: &'static str,
    },
    /// A mesh of the pair has several connected components.
    #[error(
        "the {side} mesh has {components} connected components; correspondence needs a connected mesh (repair keeps the largest component)"
    )]
    Disconnected {
        /// Which side.
        side: Side,
        /// Component count.
        components: usize,
    },
    /// A landmark is outside its mesh.
    #[error(
        "landmark {index} ({source_vertex}, {target_vertex}) is outside the meshes ({source_vertices} and {target_vertices} vertices)"
    )]
    LandmarkRange {
        /// Row of the landmark.
        index: usize,
        /// Its source vertex.
        source_vertex: u32,
        /// Its target vertex.
        target_vertex: u32,
        /// Vertices of the source.
        source_vertices: usize,
        /// Vertices of the target.
        target_vertices: usize,
    },
    /// The projection engine failed.
    #[error(transparent)]
    Project(#[from] noniso_project::ProjectError),
    /// A mesh or map error.
    #[error(transparent)]
    Mesh(#[from] noniso_mesh::MeshError),
    /// A spectral error (eigensolver, functional-map conversions).
    #[error(transparent)]
    Spectral(#[from] noniso_spectral::SpectralError),
}

/// Result alias of the refinement crate.
pub type Result<T, E = RefineError> = std::result::Result<T, E>;

/// Checks that every entry of `m` is finite.
pub(crate) fn check_finite_mat(what: &'static str, m: faer::MatRef<'_, f64>) -> Result<()> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            let v = m[(i, j)];
            if !v.is_finite() {
                return Err(RefineError::NonFinite {
                    what,
                    row: i,
                    col: j,
                    value: v,
                });
            }
        }
    }
    Ok(())
}
