//! Geodesic distances: Dijkstra on the edge graph, the heat method (Crane et al. 2013) and fast marching (Kimmel & Sethian 1998).
//!
//! The thesis uses geodesic distances for the geodesic error of a map (§2.4, §3.4, §4.5), for the
//! geodesic MDS embedding of RHM (§3.2) and as the metric of Gromov–Wasserstein (§5.2). Three
//! methods are offered:
//!
//! - [`dijkstra_distances`]: shortest paths in the edge graph. Exact on the graph, an upper
//!   bound of the surface geodesic distance (paths are restricted to edges).
//! - [`FastMarching`] / [`fast_marching_distances`]: the first-order fast marching method on
//!   triangulated domains (Kimmel & Sethian 1998), with the unfolding of obtuse corners.
//! - [`HeatSolver`]: the heat method (Crane, Weischedel & Wardetzky 2013): prefactor once, solve
//!   many sources.
//!
//! All return one distance per vertex; vertices not connected to any source get `+inf`.

mod dijkstra;
mod fmm;
mod heat;

pub use dijkstra::{DijkstraGraph, dijkstra_distances};
pub use fmm::{FastMarching, FrontModel, fast_marching_distances};
pub use heat::{HeatBoundary, HeatInfo, HeatOptions, HeatSolver};

use std::cmp::Ordering;

use crate::error::{MeshError, Result};
use crate::map::SurfacePoint;
use crate::trimesh::TriMesh;

/// Which geodesic distance algorithm to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GeodesicMethod {
    /// Shortest paths in the edge graph (Dijkstra 1959); an upper bound of the true distance.
    Dijkstra,
    /// The heat method (Crane, Weischedel & Wardetzky 2013) with the default [`HeatOptions`].
    Heat,
    /// Fast marching on triangulated domains (Kimmel & Sethian 1998).
    FastMarching,
}

/// Geodesic distances from each source vertex to every vertex: row `i` holds the `#V` distances
/// from `sources[i]`. Rows are computed in parallel over sources (feature `parallel`); each row
/// is computed independently, so the result does not depend on the number of threads.
///
/// The per-mesh setup (edge graph, fast-marching geometry, heat-method factorizations) is done
/// once and shared by all rows.
///
/// # Errors
/// [`MeshError::InvalidArgument`] when a source index is out of range; [`MeshError::Numerical`] when the
/// heat method's factorization fails.
pub fn distance_matrix(
    mesh: &TriMesh,
    sources: &[u32],
    method: GeodesicMethod,
) -> Result<Vec<Vec<f64>>> {
    check_sources(mesh, sources)?;
    match method {
        GeodesicMethod::Dijkstra => {
            let g = DijkstraGraph::new(mesh);
            Ok(map_rows(sources, |s| g.distances(&[s])))
        }
        GeodesicMethod::FastMarching => {
            let fm = FastMarching::new(mesh);
            Ok(map_rows(sources, |s| fm.distances_from_vertices(&[s])))
        }
        GeodesicMethod::Heat => {
            let h = HeatSolver::new(mesh, &HeatOptions::default())?;
            Ok(map_rows(sources, |s| h.distances(&[s])))
        }
    }
}

/// Checks that every source is a vertex of `mesh`.
pub(crate) fn check_sources(mesh: &TriMesh, sources: &[u32]) -> Result<()> {
    if let Some((i, &s)) = sources
        .iter()
        .enumerate()
        .find(|(_, s)| **s as usize >= mesh.n_vertices())
    {
        return Err(MeshError::InvalidArgument(format!(
            "geodesic source {i} is vertex {s} but the mesh has {} vertices",
            mesh.n_vertices()
        )));
    }
    Ok(())
}

#[track_caller]
pub(crate) fn assert_sources(n_vertices: usize, sources: &[u32]) {
    for (i, &s) in sources.iter().enumerate() {
        assert!(
            (s as usize) < n_vertices,
            "geodesic source {i} is vertex {s} but the mesh has {n_vertices} vertices"
        );
    }
}

#[cfg(feature = "parallel")]
fn map_rows(sources: &[u32], f: impl Fn(u32) -> Vec<f64> + Sync + Send) -> Vec<Vec<f64>> {
    use rayon::prelude::*;
    sources.par_iter().map(|&s| f(s)).collect()
}

#[cfg(not(feature = "parallel"))]
fn map_rows(sources: &[u32], f: impl Fn(u32) -> Vec<f64>) -> Vec<Vec<f64>> {
    sources.iter().map(|&s| f(s)).collect()
}

/// The value at surface point `p` of a per-vertex distance field `dist`, by barycentric
/// interpolation. Corners with zero weight are ignored (so an `+inf` there does not give NaN);
/// `+inf` is returned when a corner with positive weight is unreachable.
///
/// # Panics
/// When `p.face` is not a face of `mesh` or `dist` is shorter than the vertex count.
#[track_caller]
pub fn distance_at_point(dist: &[f64], mesh: &TriMesh, p: &SurfacePoint) -> f64 {
    assert!(
        (p.face as usize) < mesh.n_faces(),
        "distance_at_point: face {} but the mesh has {} faces",
        p.face,
        mesh.n_faces()
    );
    assert_eq!(
        dist.len(),
        mesh.n_vertices(),
        "distance_at_point: one distance per vertex expected"
    );
    let f = mesh.faces()[p.face as usize];
    let mut s = 0.0;
    for c in 0..3 {
        if p.bary[c] != 0.0 {
            s += p.bary[c] * dist[f[c] as usize];
        }
    }
    s
}

/// Min-heap entry keyed by distance (ties broken by vertex index, for determinism).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MinItem {
    pub(crate) d: f64,
    pub(crate) v: u32,
}

impl Eq for MinItem {}

impl Ord for MinItem {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .d
            .total_cmp(&self.d)
            .then_with(|| other.v.cmp(&self.v))
    }
}

impl PartialOrd for MinItem {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
