//! Dijkstra's shortest paths on the edge graph of a mesh (edge lengths as weights): exact graph
//! distances, an upper bound of the surface geodesic distance.

use std::collections::BinaryHeap;

use super::{MinItem, assert_sources};
use crate::trimesh::{TriMesh, dist};

/// The edge graph of a mesh in CSR form with Euclidean edge lengths, reusable for many sources.
#[derive(Debug, Clone)]
pub struct DijkstraGraph {
    offsets: Vec<usize>,
    targets: Vec<u32>,
    lengths: Vec<f64>,
}

impl DijkstraGraph {
    /// Builds the edge graph of `mesh`.
    pub fn new(mesh: &TriMesh) -> Self {
        let nb = mesh.vertex_neighbors();
        let v = mesh.vertices();
        let offsets = nb.offsets.clone();
        let targets = nb.indices.clone();
        let mut lengths = Vec::with_capacity(targets.len());
        for i in 0..mesh.n_vertices() {
            for &j in nb.of(i) {
                lengths.push(dist(v[i], v[j as usize]));
            }
        }
        Self {
            offsets,
            targets,
            lengths,
        }
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Graph distances from the nearest of `sources` (multi-source); `+inf` where unreachable.
    ///
    /// # Panics
    /// When a source is not a vertex.
    #[track_caller]
    pub fn distances(&self, sources: &[u32]) -> Vec<f64> {
        assert_sources(self.n_vertices(), sources);
        let mut d = vec![f64::INFINITY; self.n_vertices()];
        let seeds: Vec<(u32, f64)> = sources.iter().map(|&s| (s, 0.0)).collect();
        self.relax_from(&mut d, &seeds);
        d
    }

    /// Lowers `dist` to `min(dist, distance from the seeds)` where each seed `(v, d0)` starts at
    /// distance `d0`. Only vertices whose distance decreases are visited, so adding a source to
    /// an existing multi-source field costs time proportional to the region it takes over.
    ///
    /// # Panics
    /// When `dist` does not have one entry per vertex or a seed is not a vertex.
    #[track_caller]
    pub fn relax_from(&self, dist: &mut [f64], seeds: &[(u32, f64)]) {
        assert_eq!(dist.len(), self.n_vertices(), "one distance per vertex");
        let mut heap = BinaryHeap::new();
        for &(s, d0) in seeds {
            assert!(
                (s as usize) < self.n_vertices(),
                "seed vertex {s} out of range"
            );
            if d0 < dist[s as usize] {
                dist[s as usize] = d0;
                heap.push(MinItem { d: d0, v: s });
            }
        }
        while let Some(MinItem { d, v }) = heap.pop() {
            let v = v as usize;
            if d > dist[v] {
                continue;
            }
            for k in self.offsets[v]..self.offsets[v + 1] {
                let w = self.targets[k] as usize;
                let nd = d + self.lengths[k];
                if nd < dist[w] {
                    dist[w] = nd;
                    heap.push(MinItem { d: nd, v: w as u32 });
                }
            }
        }
    }
}

/// Edge-graph (Dijkstra) distances from the nearest of `sources`; `+inf` where unreachable.
///
/// # Panics
/// When a source is not a vertex of `mesh`.
#[track_caller]
pub fn dijkstra_distances(mesh: &TriMesh, sources: &[u32]) -> Vec<f64> {
    DijkstraGraph::new(mesh).distances(sources)
}
