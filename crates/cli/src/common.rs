//! Inputs shared by several subcommands: meshes (validated, optionally repaired), shapes (a
//! mesh at unit area with its basis, computed or loaded), functional maps (.npy) and map files.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use faer::Mat;
use noniso_mesh::io::{loaded, npy};
use noniso_mesh::{LoadOptions, LoadedMesh, PointwiseMap, TriMesh};
use noniso_refine::{Shape, Side};
use noniso_spectral::{EigenOptions, FunctionalMap, LaplaceBasis};

use crate::util::CliError;

/// Mesh-loading flags.
#[derive(Debug, Clone, clap::Args)]
pub struct MeshFlags {
    /// Repair what is safely repairable (duplicate faces and fins, bow-tie vertices,
    /// unreferenced vertices) and run on the largest connected component, instead of refusing
    /// the mesh. Files indexed by the file's vertices (maps, landmarks, ground truth) keep
    /// working, and every map written uses the file's vertex and face ids.
    #[arg(long)]
    pub repair: bool,
}

/// Precomputed bases (`.npz` from `noniso basis`) for the source and the target; computed when
/// absent.
#[derive(Debug, Clone, clap::Args)]
pub struct BasisFlags {
    /// Precomputed source basis (.npz from `noniso basis`).
    #[arg(long)]
    pub basis_src: Option<PathBuf>,
    /// Precomputed target basis (.npz).
    #[arg(long)]
    pub basis_tgt: Option<PathBuf>,
}

/// Loads a mesh with the flags' policy, in its own units, and says on stderr what repair
/// changed. Several components are accepted here (see [`load_connected`]).
pub fn load_mesh(path: &Path, flags: &MeshFlags) -> Result<LoadedMesh, CliError> {
    let m = LoadedMesh::read(path, &LoadOptions::repairing(flags.repair))?;
    if !m.report().is_empty() {
        eprintln!(
            "noniso: warning: repaired {}: {}; maps and landmarks use the file's {} vertex ids",
            path.display(),
            m.report(),
            m.file_vertices()
        );
    }
    Ok(m)
}

/// [`load_mesh`] for correspondence: a mesh of several components is refused (with the flag
/// that keeps the largest one).
pub fn load_connected(path: &Path, flags: &MeshFlags) -> Result<LoadedMesh, CliError> {
    let m = load_mesh(path, flags)?;
    let c = m.mesh().n_components();
    if c > 1 {
        return Err(format!(
            "{}: the mesh has {c} connected components; correspondence needs a connected mesh (`--repair` runs on the largest component, the other vertices taking the image of their nearest kept vertex)",
            path.display()
        )
        .into());
    }
    Ok(m)
}

/// Reads a map file (vertex or precise) indexed by the files' vertices.
pub fn read_map(
    path: &Path,
    src: &LoadedMesh,
    tgt: &LoadedMesh,
    one_based: bool,
) -> Result<PointwiseMap, CliError> {
    Ok(loaded::read_map_between(path, src, tgt, one_based)?)
}

/// Reads landmark pairs indexed by the files' vertices.
pub fn read_landmarks(
    path: &Path,
    one_based: bool,
    src: &LoadedMesh,
    tgt: &LoadedMesh,
) -> Result<Vec<(u32, u32)>, CliError> {
    Ok(loaded::read_landmarks_between(path, one_based, src, tgt)?)
}

/// Writes a map in the files' ids: `.mtx` → Matrix Market P12; otherwise precise-map text, or a
/// vertex map when `vertex` is set or the map is one.
pub fn write_map(
    path: &Path,
    map: &PointwiseMap,
    src: &LoadedMesh,
    tgt: &LoadedMesh,
    vertex: bool,
) -> Result<(), CliError> {
    Ok(loaded::write_map_between(path, map, src, tgt, vertex)?)
}

/// A shape (the mesh at unit area with a basis of at least `k` functions): the basis loaded
/// from `.npz` when `path` is given (checked against the mesh), computed otherwise. Returns
/// the shape and the seconds spent on the basis.
pub fn load_shape(
    mesh: &TriMesh,
    k: usize,
    path: Option<&PathBuf>,
    side: Side,
) -> Result<(Arc<Shape>, f64), CliError> {
    let t = Instant::now();
    if k == 0 {
        return Err(format!(
            "a {} basis of 0 functions was requested: the basis size (--k1, --k2 or --k) must be at least 1",
            match side {
                Side::Source => "source",
                Side::Target => "target",
            }
        )
        .into());
    }
    let shape = match path {
        Some(p) => {
            let b = LaplaceBasis::load_npz(p)?;
            if b.k() < k {
                return Err(format!(
                    "{}: basis has {} functions but {k} are needed (recompute it with `noniso basis -k {k}`)",
                    p.display(),
                    b.k()
                )
                .into());
            }
            Shape::with_basis(mesh, b, side).map_err(|e| format!("{}: {e}", p.display()))?
        }
        None => Shape::new(mesh, k, &EigenOptions::default(), side)?,
    };
    Ok((Arc::new(shape), t.elapsed().as_secs_f64()))
}

/// Reads a functional map from `.npy` (2-D, k1 × k2).
pub fn read_fmap(path: &Path) -> Result<FunctionalMap, CliError> {
    let a = npy::read_npy(path)?;
    let [r, c] = a.shape[..] else {
        return Err(format!(
            "{}: a functional map is 2-D, found shape {:?}",
            path.display(),
            a.shape
        )
        .into());
    };
    if let Some(i) = a.data.iter().position(|x| !x.is_finite()) {
        return Err(format!(
            "{}: entry ({}, {}) is {}",
            path.display(),
            i / c,
            i % c,
            a.data[i]
        )
        .into());
    }
    if r == 0 || c == 0 {
        return Err(format!(
            "{}: the functional map is empty ({r} × {c})",
            path.display()
        )
        .into());
    }
    Ok(FunctionalMap::new(Mat::from_fn(r, c, |i, j| {
        a.data[i * c + j]
    }))?)
}

/// Writes a dense matrix as `.npy` (C order).
pub fn write_fmap(path: &Path, m: &Mat<f64>) -> Result<(), CliError> {
    let (r, c) = (m.nrows(), m.ncols());
    let mut d = Vec::with_capacity(r * c);
    for i in 0..r {
        for j in 0..c {
            d.push(m[(i, j)]);
        }
    }
    npy::write_npy(path, &[r, c], &d)?;
    Ok(())
}

/// The flags of the joint refinement stages (`rhm`, `elastic`) of a method chain, shared by
/// `noniso match` and `noniso batch`.
#[derive(Debug, Clone, clap::Args)]
pub struct RefineFlags {
    /// Maximum iterations N of the `rhm` method (§3.3.1).
    #[arg(long, default_value_t = 200)]
    pub rhm_iterations: usize,
    /// Vertex-to-vertex P-steps for the first N iterations of `rhm` (its final maps are
    /// precise).
    #[arg(long, default_value_t = 0)]
    pub rhm_fast_start: usize,
    /// Outer iterations K of the `elastic` method (Alg. 4.1).
    #[arg(long, default_value_t = 300)]
    pub elastic_iterations: usize,
    /// η of the `elastic` method: 0.1 strongly non-isometric, 0.01 FAUST intra, 0.001 FAUST
    /// inter, 0.002 otherwise (§4.5).
    #[arg(long, default_value_t = 0.002)]
    pub elastic_eta: f64,
    /// The injective model E_inj (4.4) for the `elastic` method (the reverse map is then left
    /// as the stage before it gave it).
    #[arg(long)]
    pub elastic_injective: bool,
    /// Degenerate-face threshold of the `elastic` method: a deformed face below this fraction
    /// of its reference area leaves the bending sum (as `noniso elastic --degenerate`).
    #[arg(long, default_value_t = noniso_refine::elastic::ElasticOptions::default().degenerate)]
    pub elastic_degenerate: f64,
}

impl RefineFlags {
    /// Sets the `rhm` and `elastic` stage options of `opts` from the flags.
    pub fn apply(&self, opts: &mut noniso_match::MatchOptions) -> Result<(), CliError> {
        opts.rhm = opts
            .rhm
            .clone()
            .with_iterations(self.rhm_iterations)
            .with_fast_start(self.rhm_fast_start);
        opts.elastic = opts
            .elastic
            .clone()
            .with_iterations(self.elastic_iterations)
            .with_eta(self.elastic_eta);
        if self.elastic_injective {
            opts.elastic.model = noniso_refine::elastic::Model::Injective;
        }
        opts.elastic.degenerate =
            crate::elastic::degenerate_flag("--elastic-degenerate", self.elastic_degenerate)?;
        Ok(())
    }
}
