//! Batched exact projection of query points onto a triangle mesh embedded in R^k (§2.2.3,
//! eq. 2.8) with the candidate-face elimination of App. A.2.
//!
//! For a query b, Δmin (the distance to the nearest embedded vertex) bounds the optimal
//! distance from above, since a vertex is a point of the mesh. App. A.2 then shows that a face
//! f can hold the minimizer only if δmin(f) − lmax(f) ≤ Δmin, from the triangle inequality
//! `|c − b| ≤ |q − b| + |c − q|` for a corner c and the minimizer q in f. Two exact searches
//! build on it ([`FaceMethod`]):
//!
//! - **Tree**: the same argument applied to *groups* of faces. A ball-tree node (a convex set
//!   holding all the corners, hence all the faces, of its subtree; see the `bvh` module) can
//!   hold the minimizer only if its lower bound is ≤ Δ, where Δ is the best exact face distance
//!   found so far (optionally starting at Δmin). Nodes are visited best-first by that bound; in
//!   the leaves the thesis test itself (optional, [`ProjectOptions::thesis_face_test`]) and the
//!   exact point–triangle projection are applied.
//! - **Dense**: the thesis' algorithm as such — all query–vertex distances by matrix products,
//!   Δmin, the per-face A.2 test — made cheap per face (see the `dense` module).
//!
//! No face is discarded unless a lower bound on its distance exceeds an upper bound on the
//! optimum (plus a rounding margin), and the winner is always chosen among exactly solved
//! faces by (squared distance, face index), so the result is the exact minimizer of (2.8)
//! over all faces — identical to [`exhaustive_project`], ties going to the smallest face index.

use crate::bvh::BallTree;
use crate::dense::{DenseHit, DenseIndex, DenseScratch, dense_block};
use crate::embedded::EmbeddedMesh;
use crate::error::Result;
use crate::nearest::{NearestHit, NearestMethod, VertexSearch, nearest_all};
use crate::point_triangle::{
    FaceGram, bary_from_st, face_gram, query_gram, solve_gram, sq_dist, sq_dist_bary,
};
use crate::queries::Queries;
use noniso_mesh::SurfacePoint;
use rayon::prelude::*;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::sync::OnceLock;
use std::time::Instant;

/// How candidate faces are found (both are exact and return identical results).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum FaceMethod {
    /// Tree for k ≤ 16, dense for k ≥ 64; in between, time both methods on a sample of 64
    /// queries spread over the set and use the faster one.
    #[default]
    Auto,
    /// Best-first ball-tree search (fast for low k and for queries near the surface).
    Tree,
    /// Dense App. A.2 elimination from all query–vertex distances (matrix products; fast for
    /// high k and for queries far from the surface); see the [`crate::dense`] module.
    Dense,
}

/// Options of the projector.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct ProjectOptions {
    /// How candidate faces are found (App. A.2 elimination; implementation choice). Default
    /// `Auto`.
    pub faces: FaceMethod,
    /// How the nearest embedded vertex is found (vertex-to-vertex conversion of §2.2.3, and
    /// Δmin of App. A.2 for the tree search when `use_delta_min`). Default `Auto`.
    pub nearest: NearestMethod,
    /// Start the tree search with the bound Δmin of App. A.2 found by a separate
    /// nearest-vertex search. Default false: the best-first search reaches a face as close
    /// as the nearest vertex within its first leaves, so the extra search only costs time
    /// (measured, `docs/benchmarks.md`). The dense method always uses Δmin.
    pub use_delta_min: bool,
    /// Apply the thesis' per-face test δmin(f) − lmax(f) ≤ Δ (App. A.2) in the leaves before
    /// the exact projection. The leaf's own sphere/slab bound is usually tighter, so this only
    /// pays off for large leaves. Default false.
    pub thesis_face_test: bool,
    /// Faces per ball-tree leaf (implementation choice). Default 4 (2 and 8 measured slower
    /// on FAUST at k = 30).
    pub face_leaf_size: usize,
    /// Vertices per ball-tree leaf of the nearest-vertex tree (implementation choice).
    /// Default 8.
    pub vertex_leaf_size: usize,
    /// Process queries in parallel with rayon (results are identical either way). Default true.
    pub parallel: bool,
}

impl Default for ProjectOptions {
    fn default() -> Self {
        Self {
            faces: FaceMethod::Auto,
            nearest: NearestMethod::Auto,
            use_delta_min: false,
            thesis_face_test: false,
            face_leaf_size: 4,
            vertex_leaf_size: 8,
            parallel: true,
        }
    }
}

/// Statistics of a batched projection.
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectionStats {
    /// Number of queries.
    pub n_queries: usize,
    /// Number of faces of the mesh.
    pub n_faces: usize,
    /// Face search actually used (Auto resolved).
    pub face_method: FaceMethod,
    /// Mean number of faces whose point–triangle problem was solved, per query (tree: in
    /// R^k; dense: in its O(1) form from the corner distances).
    pub faces_examined_mean: f64,
    /// Maximum of the same over the queries.
    pub faces_examined_max: usize,
    /// `faces_examined_mean / n_faces` (the thesis reports 0.5 % on FAUST, §2.2.3).
    pub fraction_faces_examined: f64,
    /// Mean number of faces solved exactly in R^k per query (= examined for the tree).
    pub faces_refined_mean: f64,
    /// Mean number of faces rejected by the thesis test δmin − lmax > Δ per query (0 unless
    /// [`ProjectOptions::thesis_face_test`]).
    pub faces_culled_mean: f64,
    /// Mean number of ball-tree nodes whose bound was evaluated, per query.
    pub nodes_visited_mean: f64,
    /// Nearest-vertex method used for the tree's Δmin (Auto resolved), None if not computed.
    pub nearest_method: Option<NearestMethod>,
    /// Mean number of exact vertex distances per query in the nearest-vertex search (for brute
    /// force: all vertices plus the recomputed near-ties).
    pub vertices_examined_mean: f64,
    /// Wall time of the separate nearest-vertex phase of the tree method, seconds.
    pub time_nearest_s: f64,
    /// Total wall time, seconds.
    pub time_total_s: f64,
}

/// Result of a batched projection: for every query, the closest point of the embedded mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Projection {
    /// Closest point of each query (face + barycentric weights): row i of a `PreciseMap`.
    pub points: Vec<SurfacePoint>,
    /// Squared distance (in the mesh's possibly weighted metric) to the closest point.
    pub sq_dist: Vec<f64>,
    /// Statistics.
    pub stats: ProjectionStats,
}

/// Result of a batched nearest-vertex search.
#[derive(Debug, Clone, PartialEq)]
pub struct NearestVertices {
    /// Nearest referenced vertex of each query (smallest index among exact ties).
    pub vertices: Vec<u32>,
    /// Squared distance to it.
    pub sq_dist: Vec<f64>,
    /// Method actually used (Auto resolved).
    pub method: NearestMethod,
    /// Mean number of exact vertex distances per query.
    pub vertices_examined_mean: f64,
    /// Mean number of tree nodes whose bound was evaluated per query (0 without a tree).
    pub nodes_visited_mean: f64,
    /// Wall time, seconds.
    pub time_s: f64,
}

/// A projection target: an embedded mesh it owns, with the search structures of its exact
/// projection and nearest-vertex queries (ball trees over the faces and the vertices, the
/// dense App. A.2 index), each built on first use.
///
/// A solver that re-embeds its target every iteration (RHM in R^16, elastic matching in R^6)
/// keeps one target: [`ProjectionTarget::set_columns`] and
/// [`ProjectionTarget::set_block_weights`] change the coordinates or the metric in place and
/// refit what was built (same partition, new exact bounds: see
/// [`ProjectionTarget::refit`]); [`ProjectionTarget::rebuild`] starts the trees afresh.
/// Results never depend on the state of the trees, only the time does.
#[derive(Debug, Clone)]
pub struct ProjectionTarget {
    mesh: EmbeddedMesh,
    opts: ProjectOptions,
    /// Face ball tree, built on first use (the dense method does not need it).
    faces: OnceLock<BallTree>,
    /// Vertex search structures, built on first use.
    verts: OnceLock<VertexSearch>,
    /// Dense App. A.2 index, built on first use (the tree methods do not need it).
    dense: OnceLock<DenseIndex>,
    grams: Vec<FaceGram>,
    lmax: Vec<f64>,
    /// Rounding margin scale: squared longest edge.
    lmax2_global: f64,
    /// First face and corner of each vertex (u32::MAX if unreferenced).
    vertex_face: Vec<(u32, u8)>,
    build_time_s: f64,
}

/// Per-face data of the point–triangle solves: Gram matrices, longest edges, and the largest
/// squared edge (the rounding-margin scale).
fn face_data(mesh: &EmbeddedMesh) -> (Vec<FaceGram>, Vec<f64>, f64) {
    let (grams, lmax): (Vec<FaceGram>, Vec<f64>) = (0..mesh.n_faces())
        .into_par_iter()
        .map(|f| {
            let [a, b, c] = mesh.faces[f].map(|v| mesh.row(v as usize));
            let g = face_gram(a, b, c);
            let l = g.a.max(g.c).max(sq_dist(b, c)).sqrt();
            (g, l)
        })
        .unzip();
    let lmax2_global = lmax.iter().fold(0.0f64, |m, &l| m.max(l * l));
    (grams, lmax, lmax2_global)
}

/// Per-thread scratch of the face search.
#[derive(Debug, Default)]
struct Scratch {
    buf: Vec<f64>,
    heap: BinaryHeap<Reverse<(OrdF64, u32)>>,
    cache: Vec<(u32, f64)>,
}

/// An f64 ordered by `total_cmp` (heap key).
#[derive(Debug, Clone, Copy)]
struct OrdF64(f64);
impl PartialEq for OrdF64 {
    fn eq(&self, o: &Self) -> bool {
        self.0.total_cmp(&o.0).is_eq()
    }
}
impl Eq for OrdF64 {}
impl PartialOrd for OrdF64 {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for OrdF64 {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// Auto: the tree without timing for k up to this (RHM's R^16, Elastic's R^6: the tree wins
/// by far there).
const AUTO_TREE_MAX_K: usize = 16;
/// Auto: the dense method without timing from this k on (measured on FAUST and TOSCA,
/// `cargo xtask bench project`).
const AUTO_DENSE_MIN_K: usize = 64;
/// Smallest dense block.
const DENSE_BLOCK: usize = 32;
/// Queries per Auto timing sample (one dense block of this size).
const AUTO_SAMPLE: usize = 64;
/// Target size (entries) of a dense block's distance matrix: large blocks amortize the
/// packing of the vertex matrix inside the product, small ones stay in cache.
const DENSE_ENTRIES: usize = 1 << 23;

/// Per-query output.
#[derive(Debug, Clone, Copy)]
struct Out {
    point: SurfacePoint,
    sq_dist: f64,
    examined: u32,
    refined: u32,
    culled: u32,
    nodes: u32,
}

/// Best face found for one query.
#[derive(Debug, Clone, Copy)]
struct Hit {
    face: u32,
    s: f64,
    t: f64,
    q: f64,
    examined: u32,
    culled: u32,
    nodes: u32,
}

impl ProjectionTarget {
    /// A target over `mesh` (which it keeps); the search structures are built on first use.
    pub fn new(mesh: EmbeddedMesh, opts: &ProjectOptions) -> Self {
        let t0 = Instant::now();
        let (grams, lmax, lmax2_global) = face_data(&mesh);
        let mut vertex_face = vec![(u32::MAX, 0u8); mesh.n_vertices()];
        for (fi, f) in mesh.faces.iter().enumerate().rev() {
            for (c, &v) in f.iter().enumerate() {
                vertex_face[v as usize] = (fi as u32, c as u8);
            }
        }
        Self {
            mesh,
            opts: opts.clone(),
            faces: OnceLock::new(),
            verts: OnceLock::new(),
            dense: OnceLock::new(),
            grams,
            lmax,
            lmax2_global,
            vertex_face,
            build_time_s: t0.elapsed().as_secs_f64(),
        }
    }

    /// Replaces columns `first .. first + block.ncols()` of the embedding (original units,
    /// one row per vertex; see [`EmbeddedMesh::set_columns`]) and refits the search structures.
    ///
    /// # Errors
    /// As [`EmbeddedMesh::set_columns`]; nothing is changed on error.
    pub fn set_columns(&mut self, first: usize, block: faer::MatRef<'_, f64>) -> Result<()> {
        self.mesh.set_columns(first, block)?;
        self.refit();
        Ok(())
    }

    /// [`Self::set_block_weights`] then [`Self::set_columns`] with one refit instead of two
    /// (an alternation whose weights and coordinates both change every step).
    ///
    /// # Errors
    /// As the two; nothing is changed on error.
    pub fn set_weights_and_columns(
        &mut self,
        blocks: &[(usize, f64)],
        first: usize,
        block: faer::MatRef<'_, f64>,
    ) -> Result<()> {
        let mut mesh = self.mesh.clone();
        mesh.set_block_weights(blocks)?;
        mesh.set_columns(first, block)?;
        self.mesh = mesh;
        self.refit();
        Ok(())
    }

    /// Changes the block-weighted metric (see [`EmbeddedMesh::with_block_weights`]) and refits
    /// the search structures.
    ///
    /// # Errors
    /// As [`EmbeddedMesh::with_block_weights`]; nothing is changed on error.
    pub fn set_block_weights(&mut self, blocks: &[(usize, f64)]) -> Result<()> {
        self.mesh.set_block_weights(blocks)?;
        self.refit();
        Ok(())
    }

    /// Brings every search structure up to date after the coordinates changed: the per-face
    /// data and the dense index are recomputed (if built), and the ball trees keep their
    /// partition and axes with exact bounds for the new coordinates (`BallTree::refit`),
    /// which costs about a third of a build. Trees not yet built stay unbuilt.
    pub fn refit(&mut self) {
        let t0 = Instant::now();
        let (grams, lmax, lmax2_global) = face_data(&self.mesh);
        self.grams = grams;
        self.lmax = lmax;
        self.lmax2_global = lmax2_global;
        if self.dense.get().is_some() {
            self.dense = OnceLock::new();
            self.dense_index();
        }
        let m = &self.mesh;
        if let Some(t) = self.faces.get_mut() {
            let prims: Vec<u32> = m.faces.iter().flatten().copied().collect();
            t.refit(&m.coords, &prims, 3);
        }
        if let Some(v) = self.verts.get_mut() {
            v.refit(m);
        }
        self.build_time_s = t0.elapsed().as_secs_f64();
    }

    /// Like [`ProjectionTarget::refit`], but drops the ball trees so that the next query
    /// builds them anew for the current coordinates (tighter bounds after large changes).
    pub fn rebuild(&mut self) {
        self.faces = OnceLock::new();
        self.verts = OnceLock::new();
        self.refit();
    }

    /// Builds the face ball tree and the vertex search structures now (instead of inside the
    /// first query), e.g. to time them separately.
    pub fn build_trees(&self) {
        self.face_tree();
        self.vertex_search();
    }

    /// The dense App. A.2 index (built on first call).
    fn dense_index(&self) -> &DenseIndex {
        self.dense
            .get_or_init(|| DenseIndex::new(&self.mesh.faces, &self.mesh.coords, self.mesh.k))
    }

    /// The face ball tree (built on first call; `ProjectionTarget` is `Sync`, the build happens once).
    fn face_tree(&self) -> &BallTree {
        self.faces.get_or_init(|| {
            let m = &self.mesh;
            let prims: Vec<u32> = m.faces.iter().flatten().copied().collect();
            let ids = (0..m.n_faces() as u32).collect();
            BallTree::build(m.k, &m.coords, &prims, 3, ids, self.opts.face_leaf_size)
        })
    }

    /// The vertex search structures (built on first call).
    fn vertex_search(&self) -> &VertexSearch {
        self.verts
            .get_or_init(|| VertexSearch::new(&self.mesh, self.opts.vertex_leaf_size))
    }

    /// The embedded mesh.
    pub fn mesh(&self) -> &EmbeddedMesh {
        &self.mesh
    }

    /// The options.
    pub fn options(&self) -> &ProjectOptions {
        &self.opts
    }

    /// The embedded mesh, giving up the search structures.
    pub fn into_mesh(self) -> EmbeddedMesh {
        self.mesh
    }

    /// Wall time of the last [`ProjectionTarget::new`] or refit (per-face data; the dense index
    /// when a refit recomputed it), seconds. The ball trees and the dense index are built on
    /// first use and their time is part of that call.
    pub fn build_time_s(&self) -> f64 {
        self.build_time_s
    }

    /// Number of ball-tree nodes over the faces.
    pub fn n_face_nodes(&self) -> usize {
        self.face_tree().nodes.len()
    }

    /// Projects every query (row-major, `n × k`) onto the embedded mesh exactly.
    ///
    /// # Errors
    /// `QueryLength` or `NonFiniteQuery` (naming the query).
    pub fn project(&self, queries: &[f64]) -> Result<Projection> {
        self.project_queries(&Queries::RowMajor {
            data: queries,
            k: self.mesh.k,
        })
    }

    /// Projects every row of `queries` (`n × k`, any layout: a column-major `Mat` is read in
    /// place) onto the embedded mesh exactly.
    ///
    /// # Errors
    /// `QueryLength` (not k columns) or `NonFiniteQuery` (naming the query).
    pub fn project_mat(&self, queries: faer::MatRef<'_, f64>) -> Result<Projection> {
        self.project_queries(&Queries::Matrix(queries))
    }

    /// Projects every query onto the embedded mesh exactly.
    ///
    /// # Errors
    /// `QueryLength` or `NonFiniteQuery` (naming the query).
    pub fn project_queries(&self, queries: &Queries<'_>) -> Result<Projection> {
        let mesh = &self.mesh;
        let n = queries.check(mesh.k)?;
        let k = mesh.k;
        let t0 = Instant::now();
        let mut time_nearest = 0.0;
        let mut near_info: Option<(NearestMethod, f64)> = None;
        let method = match self.opts.faces {
            FaceMethod::Auto if k <= AUTO_TREE_MAX_K => FaceMethod::Tree,
            FaceMethod::Auto if k >= AUTO_DENSE_MIN_K => FaceMethod::Dense,
            FaceMethod::Auto if n >= 4 * AUTO_SAMPLE => {
                // Time both exact methods (identical results by construction) on the same
                // sample spread over the whole set (query order is often spatially coherent),
                // trees already built, then run the faster on everything.
                self.face_tree();
                self.dense_index();
                let stride = n / AUTO_SAMPLE;
                let mut sample = Vec::with_capacity(AUTO_SAMPLE * k);
                for j in 0..AUTO_SAMPLE {
                    queries.push_row(j * stride, None, &mut sample);
                }
                let sample = Queries::RowMajor { data: &sample, k };
                let (mut tn, mut ni) = (0.0, None);
                let ta = Instant::now();
                let _ = self.run_tree(&sample, false, &mut tn, &mut ni);
                let ta = ta.elapsed().as_secs_f64();
                let tb = Instant::now();
                let _ = self.run_dense(&sample, false);
                let tb = tb.elapsed().as_secs_f64();
                if tb < ta {
                    FaceMethod::Dense
                } else {
                    FaceMethod::Tree
                }
            }
            FaceMethod::Auto => FaceMethod::Tree,
            m => m,
        };
        let par = self.opts.parallel;
        let out = match method {
            FaceMethod::Dense => self.run_dense(queries, par),
            _ => self.run_tree(queries, par, &mut time_nearest, &mut near_info),
        };
        let t2 = Instant::now();
        let nq = n.max(1) as f64;
        let ex_sum: f64 = out.iter().map(|r| r.examined as f64).sum();
        let stats = ProjectionStats {
            n_queries: n,
            n_faces: mesh.n_faces(),
            face_method: method,
            faces_examined_mean: ex_sum / nq,
            faces_examined_max: out.iter().map(|r| r.examined as usize).max().unwrap_or(0),
            fraction_faces_examined: ex_sum / nq / mesh.n_faces() as f64,
            faces_refined_mean: out.iter().map(|r| r.refined as f64).sum::<f64>() / nq,
            faces_culled_mean: out.iter().map(|r| r.culled as f64).sum::<f64>() / nq,
            nodes_visited_mean: out.iter().map(|r| r.nodes as f64).sum::<f64>() / nq,
            nearest_method: near_info.map(|x| x.0),
            vertices_examined_mean: near_info.map_or(0.0, |x| x.1),
            time_nearest_s: time_nearest,
            time_total_s: (t2 - t0).as_secs_f64(),
        };
        let (points, sq_dist) = out.into_iter().map(|r| (r.point, r.sq_dist)).unzip();
        Ok(Projection {
            points,
            sq_dist,
            stats,
        })
    }

    /// Final answer of a query from its winning face: barycentric weights and the squared
    /// distance evaluated directly in R^k.
    fn finish(&self, p: &[f64], face: u32, s: f64, t: f64) -> (SurfacePoint, f64) {
        let mesh = &self.mesh;
        let w = bary_from_st(s, t);
        let [a, b, c] = mesh.faces[face as usize].map(|v| mesh.row(v as usize));
        (SurfacePoint::new(face, w), sq_dist_bary(p, a, b, c, w))
    }

    /// Tree search for a set of queries.
    fn run_tree(
        &self,
        queries: &Queries<'_>,
        parallel: bool,
        time_nearest: &mut f64,
        near_info: &mut Option<(NearestMethod, f64)>,
    ) -> Vec<Out> {
        let mesh = &self.mesh;
        let n = queries.len();
        let near = if self.opts.use_delta_min && n > 0 {
            let t = Instant::now();
            let (h, m) = nearest_all(
                mesh,
                self.vertex_search(),
                queries,
                self.opts.nearest,
                parallel,
            );
            *time_nearest += t.elapsed().as_secs_f64();
            let ex = h.iter().map(|x| x.examined as f64).sum::<f64>() / h.len() as f64;
            *near_info = Some((m, ex));
            Some(h)
        } else {
            None
        };
        let arch = pulp::Arch::new();
        let scale = mesh.scale.as_deref();
        let one = |i: usize, sc: &mut Scratch| {
            let bound = near.as_ref().map_or(f64::INFINITY, |h| h[i].sq_dist);
            let mut p = std::mem::take(&mut sc.buf);
            p.clear();
            queries.push_row(i, scale, &mut p);
            // Runtime SIMD dispatch (AVX2/AVX-512 where available): the kernels are inlined
            // into the dispatched closure; no contraction or reassociation is introduced, so
            // results are bit-identical to the portable build.
            let mut hit = arch.dispatch(|| self.search(&p, bound, sc));
            if hit.face == u32::MAX {
                // Only reachable through rounding at the Δmin bound: search unbounded.
                hit = arch.dispatch(|| self.search(&p, f64::INFINITY, sc));
            }
            let (point, sq_dist) = self.finish(&p, hit.face, hit.s, hit.t);
            sc.buf = p;
            Out {
                point,
                sq_dist,
                examined: hit.examined,
                refined: hit.examined,
                culled: hit.culled,
                nodes: hit.nodes,
            }
        };
        if parallel {
            (0..n)
                .into_par_iter()
                .map_init(Scratch::default, |sc, i| one(i, sc))
                .collect()
        } else {
            let mut sc = Scratch::default();
            (0..n).map(|i| one(i, &mut sc)).collect()
        }
    }

    /// Dense search for a set of queries, in blocks of `DENSE_BLOCK` to 256 queries.
    fn run_dense(&self, queries: &Queries<'_>, parallel: bool) -> Vec<Out> {
        let mesh = &self.mesh;
        let k = mesh.k;
        let n = queries.len();
        let dense = self.dense_index();
        let rows = (DENSE_ENTRIES / mesh.n_vertices()).clamp(DENSE_BLOCK, 256);
        let scale = mesh.scale.as_deref();
        let block = |sc: &mut (DenseScratch, Vec<DenseHit>, Vec<f64>), b: usize| -> Vec<Out> {
            let (dsc, hits, buf) = sc;
            queries.block(b * rows, ((b + 1) * rows).min(n), scale, buf);
            dense_block(
                dense,
                &mesh.faces,
                &self.grams,
                &mesh.coords,
                k,
                self.lmax2_global,
                buf,
                dsc,
                hits,
            );
            hits.iter()
                .enumerate()
                .map(|(i, h)| {
                    let p = &buf[i * k..(i + 1) * k];
                    let (face, s, t) = if h.face == u32::MAX {
                        // Defensive: the face at the nearest vertex always passes every test,
                        // so this is unreachable; fall back to the unbounded tree search.
                        let hit = self.search(p, f64::INFINITY, &mut Scratch::default());
                        (hit.face, hit.s, hit.t)
                    } else {
                        (h.face, h.s, h.t)
                    };
                    let (point, sq_dist) = self.finish(p, face, s, t);
                    Out {
                        point,
                        sq_dist,
                        examined: h.examined,
                        refined: h.refined,
                        culled: 0,
                        nodes: 0,
                    }
                })
                .collect()
        };
        let init = || (DenseScratch::default(), Vec::new(), Vec::new());
        let blocks = n.div_ceil(rows);
        if parallel {
            (0..blocks)
                .into_par_iter()
                .map_init(init, |sc, b| block(sc, b))
                .flatten_iter()
                .collect()
        } else {
            let mut sc = init();
            (0..blocks).flat_map(|b| block(&mut sc, b)).collect()
        }
    }

    /// Nearest embedded vertex of every query (row-major `n × k`; vertex-to-vertex conversion,
    /// §2.2.3); only vertices used by some face are candidates.
    ///
    /// # Errors
    /// `QueryLength` or `NonFiniteQuery`.
    pub fn nearest_vertices(&self, queries: &[f64]) -> Result<(Vec<u32>, Vec<f64>)> {
        let r = self.nearest_vertices_of(&Queries::RowMajor {
            data: queries,
            k: self.mesh.k,
        })?;
        Ok((r.vertices, r.sq_dist))
    }

    /// [`ProjectionTarget::nearest_vertices`] for the rows of a matrix view (any layout).
    ///
    /// # Errors
    /// `QueryLength` (not k columns) or `NonFiniteQuery`.
    pub fn nearest_vertices_mat(&self, queries: faer::MatRef<'_, f64>) -> Result<NearestVertices> {
        self.nearest_vertices_of(&Queries::Matrix(queries))
    }

    /// Nearest embedded vertex of every query, with the method used and timings.
    ///
    /// # Errors
    /// `QueryLength` or `NonFiniteQuery`.
    pub fn nearest_vertices_of(&self, queries: &Queries<'_>) -> Result<NearestVertices> {
        let n = queries.check(self.mesh.k)?;
        let t0 = Instant::now();
        let (h, method): (Vec<NearestHit>, _) = nearest_all(
            &self.mesh,
            self.vertex_search(),
            queries,
            self.opts.nearest,
            self.opts.parallel,
        );
        let ex = h.iter().map(|x| x.examined as f64).sum::<f64>() / n.max(1) as f64;
        let h_nodes = h.iter().map(|x| x.nodes as f64).sum::<f64>() / n.max(1) as f64;
        let (vertices, sq_dist) = h.into_iter().map(|x| (x.vertex, x.sq_dist)).unzip();
        Ok(NearestVertices {
            vertices,
            sq_dist,
            method,
            vertices_examined_mean: ex,
            nodes_visited_mean: h_nodes,
            time_s: t0.elapsed().as_secs_f64(),
        })
    }

    /// The surface point at vertex `v` (a corner of its first face), for vertex-to-vertex
    /// recoveries written as precise maps; `None` for a vertex no face uses.
    pub fn vertex_point(&self, v: u32) -> Option<SurfacePoint> {
        let (f, c) = *self.vertex_face.get(v as usize)?;
        (f != u32::MAX).then(|| SurfacePoint::at_corner(f, c as usize))
    }

    /// Nearest-vertex conversion expressed as surface points (a corner of a face incident to
    /// the nearest vertex), ready for a `PreciseMap`.
    ///
    /// # Errors
    /// `QueryLength` or `NonFiniteQuery`.
    pub fn project_to_vertices(&self, queries: &[f64]) -> Result<Vec<SurfacePoint>> {
        let (v, _) = self.nearest_vertices(queries)?;
        Ok(v.iter()
            .map(|&v| {
                let (f, c) = self.vertex_face[v as usize];
                SurfacePoint::at_corner(f, c as usize)
            })
            .collect())
    }

    /// Best-first search of the face tree for `p` (internal units) with the initial upper
    /// bound `bound` on the squared distance.
    #[inline(always)]
    fn search(&self, p: &[f64], bound: f64, sc: &mut Scratch) -> Hit {
        let mesh = &self.mesh;
        let t = self.face_tree();
        let margin = |best: f64| best + 1e-12 * (best + self.lmax2_global);
        let mut hit = Hit {
            face: u32::MAX,
            s: 0.0,
            t: 0.0,
            q: f64::INFINITY,
            examined: 0,
            culled: 0,
            nodes: 1,
        };
        let mut ub = margin(bound);
        sc.heap.clear();
        let lb0 = t.lower_bound_sq(0, p);
        if lb0 <= ub {
            sc.heap.push(Reverse((OrdF64(lb0), 0)));
        }
        while let Some(Reverse((OrdF64(lb), i))) = sc.heap.pop() {
            if lb > ub {
                break;
            }
            let nd = t.nodes[i as usize];
            if nd.count > 0 {
                sc.cache.clear();
                for &f in &t.order[nd.start as usize..(nd.start + nd.count) as usize] {
                    let fv = mesh.faces[f as usize];
                    if self.opts.thesis_face_test {
                        // App. A.2: δmin(f) − lmax(f) ≤ Δ, vertex distances cached per leaf.
                        let mut dmin2 = f64::INFINITY;
                        for &v in &fv {
                            let d = match sc.cache.iter().find(|x| x.0 == v) {
                                Some(x) => x.1,
                                None => {
                                    let d = sq_dist(mesh.row(v as usize), p);
                                    sc.cache.push((v, d));
                                    d
                                }
                            };
                            dmin2 = dmin2.min(d);
                        }
                        let l = dmin2.sqrt() - self.lmax[f as usize];
                        if l > 0.0 && l * l > ub {
                            hit.culled += 1;
                            continue;
                        }
                    }
                    let [a, b, c] = fv.map(|v| mesh.row(v as usize));
                    let (d, e, ff) = query_gram(p, a, b, c);
                    let (s, tt, q) = solve_gram(&self.grams[f as usize], d, e, ff);
                    hit.examined += 1;
                    if q < hit.q || (q == hit.q && f < hit.face) {
                        hit = Hit {
                            face: f,
                            s,
                            t: tt,
                            q,
                            ..hit
                        };
                        ub = ub.min(margin(q));
                    }
                }
            } else {
                for ch in [i + 1, nd.right] {
                    hit.nodes += 1;
                    let l = t.lower_bound_sq(ch as usize, p);
                    if l <= ub {
                        sc.heap.push(Reverse((OrdF64(l), ch)));
                    }
                }
            }
        }
        hit
    }
}

/// Projects every query onto the embedded mesh by examining all faces (the reference the
/// accelerated search must match; for tests and benchmarks). Ties go to the smallest face
/// index. Parallel over queries.
///
/// # Errors
/// `QueryLength` or `NonFiniteQuery`.
pub fn exhaustive_project(mesh: &EmbeddedMesh, queries: &[f64]) -> Result<Projection> {
    let qs = Queries::RowMajor {
        data: queries,
        k: mesh.k,
    };
    let n = qs.check(mesh.k)?;
    let t0 = Instant::now();
    let grams: Vec<FaceGram> = mesh
        .faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|v| mesh.row(v as usize));
            face_gram(a, b, c)
        })
        .collect();
    let scale = mesh.scale.as_deref();
    let res: Vec<(SurfacePoint, f64)> = (0..n)
        .into_par_iter()
        .map_init(Vec::new, |p, i| {
            p.clear();
            qs.push_row(i, scale, p);
            let mut best = (u32::MAX, 0.0, 0.0, f64::INFINITY);
            for (f, fv) in mesh.faces.iter().enumerate() {
                let [a, b, c] = fv.map(|v| mesh.row(v as usize));
                let (d, e, ff) = query_gram(p, a, b, c);
                let (s, t, qq) = solve_gram(&grams[f], d, e, ff);
                if qq < best.3 {
                    best = (f as u32, s, t, qq);
                }
            }
            let w = bary_from_st(best.1, best.2);
            let [a, b, c] = mesh.faces[best.0 as usize].map(|v| mesh.row(v as usize));
            (SurfacePoint::new(best.0, w), sq_dist_bary(p, a, b, c, w))
        })
        .collect();
    let dt = t0.elapsed().as_secs_f64();
    let nf = mesh.n_faces();
    let (points, sq_dist) = res.into_iter().unzip();
    Ok(Projection {
        points,
        sq_dist,
        stats: ProjectionStats {
            n_queries: n,
            n_faces: nf,
            face_method: FaceMethod::Tree,
            faces_examined_mean: nf as f64,
            faces_examined_max: nf,
            fraction_faces_examined: 1.0,
            faces_refined_mean: nf as f64,
            faces_culled_mean: 0.0,
            nodes_visited_mean: 0.0,
            nearest_method: None,
            vertices_examined_mean: 0.0,
            time_nearest_s: 0.0,
            time_total_s: dt,
        },
    })
}
