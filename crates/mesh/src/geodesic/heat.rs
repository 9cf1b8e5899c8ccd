//! The heat method for geodesic distance (Crane, Weischedel & Wardetzky 2013, "Geodesics in
//! heat", ACM TOG 32(5)): one backward-Euler heat step, normalized negative gradient, Poisson
//! solve. Both sparse matrices are Cholesky-factored once per mesh (faer), then each source set
//! costs two triangular solve pairs and two sparse products.
//!
//! 1. (A + t W) u = δ, with A the lumped mass, W the PSD weak cotangent Laplacian and
//!    t = t_coef · h², h the mean edge length. On meshes with boundary, by default u is the mean
//!    of this (Neumann) solution and the Dirichlet one (u = 0 on the boundary).
//! 2. X = −∇u / |∇u| per face (faces where ∇u vanishes get X = 0).
//! 3. W φ = D X with D the weak divergence (W = D G). W is singular (constants); we factor
//!    W + ε A with ε = 1e-8 / area(M), which changes the solution by a relative O(ε / λ₁) (λ₁ the
//!    first non-zero eigenvalue of (W, A), ≳ 1 / area for any reasonable shape) plus a constant
//!    that the final shift removes.
//! 4. φ is shifted, per connected component, so that its minimum over the sources is 0;
//!    components without a source get `+inf`.

use faer::Side;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};

use super::assert_sources;
use crate::error::{MeshError, Result};
use crate::map::SurfacePoint;
use crate::operators::{
    SparseMat, cotan_laplacian, face_gradient, sparse_from_triplets, spmv,
    vertex_lumped_mass_matrix, weak_divergence,
};
use crate::trimesh::{TriMesh, dist};

/// Options of the heat method.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct HeatOptions {
    /// Time-step coefficient: the diffusion time is t = `t_coef` · h², h the mean edge length
    /// (Crane et al. 2013: t = m h² with m = 1). Default 1.0. Larger values give
    /// smoother (less accurate, more robust to bad meshes) distances.
    pub t_coef: f64,
    /// Boundary condition of the heat step on meshes with boundary (Crane et al. 2013,
    /// "Boundary conditions"). Default [`HeatBoundary::Averaged`]. Ignored on closed meshes.
    pub boundary: HeatBoundary,
}

/// Boundary condition of the heat step (the Poisson step always uses the natural, Neumann,
/// condition).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HeatBoundary {
    /// Zero normal derivative (the natural condition of the weak Laplacian): level sets bend to
    /// meet the boundary at right angles, which distorts distances near it.
    Neumann,
    /// u = ½ (u_Neumann + u_Dirichlet) with u_Dirichlet = 0 on the boundary: the two errors
    /// largely cancel (Crane et al. 2013). Costs a second factorization. Default.
    #[default]
    Averaged,
}

impl Default for HeatOptions {
    fn default() -> Self {
        Self {
            t_coef: 1.0,
            boundary: HeatBoundary::default(),
        }
    }
}

impl HeatOptions {
    /// Options with the given time-step coefficient (other fields default).
    pub fn with_t_coef(t_coef: f64) -> Self {
        Self {
            t_coef,
            ..Self::default()
        }
    }

    /// These options with the given boundary condition.
    pub fn boundary(mut self, boundary: HeatBoundary) -> Self {
        self.boundary = boundary;
        self
    }
}

/// Cholesky factor of the heat matrix restricted to interior vertices (Dirichlet condition).
#[derive(Debug)]
struct DirichletHeat {
    /// Interior vertex of each row of the restricted system.
    interior: Vec<u32>,
    llt: Llt<usize, f64>,
}

/// What [`HeatSolver::new`] set up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeatInfo {
    /// Mean edge length h.
    pub mean_edge_length: f64,
    /// Diffusion time t = t_coef · h².
    pub time: f64,
    /// Regularization ε of the Poisson matrix W + ε A.
    pub epsilon: f64,
}

/// Heat-method geodesic distances on one mesh: factorizations computed once, many sources.
#[derive(Debug)]
pub struct HeatSolver {
    faces: Vec<[u32; 3]>,
    vertices: Vec<[f64; 3]>,
    n_vertices: usize,
    gradient: SparseMat,
    divergence: SparseMat,
    heat: Llt<usize, f64>,
    dirichlet: Option<DirichletHeat>,
    poisson: Llt<usize, f64>,
    /// Connected component of each vertex.
    component: Vec<u32>,
    n_components: usize,
    /// Setup summary.
    pub info: HeatInfo,
}

fn add_scaled(x: &SparseMat, sx: f64, y: &SparseMat, sy: f64) -> SparseMat {
    let mut t = Vec::with_capacity(x.compute_nnz() + y.compute_nnz());
    for (m, s) in [(x, sx), (y, sy)] {
        let r = m.as_ref();
        for col in 0..r.ncols() {
            for (&row, &v) in r.row_idx_of_col_raw(col).iter().zip(r.val_of_col(col)) {
                t.push((row, col, s * v));
            }
        }
    }
    sparse_from_triplets(x.nrows(), x.ncols(), &t)
}

impl HeatSolver {
    /// Builds the operators of `mesh` and factors A + tW and W + εA.
    ///
    /// # Errors
    /// [`MeshError::InvalidArgument`] when `t_coef` is not positive and finite;
    /// [`MeshError::Numerical`] when a Cholesky factorization fails (degenerate geometry).
    pub fn new(mesh: &TriMesh, opts: &HeatOptions) -> Result<Self> {
        if !(opts.t_coef.is_finite() && opts.t_coef > 0.0) {
            return Err(MeshError::InvalidArgument(format!(
                "heat method: t_coef must be positive and finite, got {}",
                opts.t_coef
            )));
        }
        let h = mesh.mean_edge_length();
        let time = opts.t_coef * h * h;
        let area = mesh.total_area();
        if !(time.is_finite() && time > 0.0 && area.is_finite() && area > 0.0) {
            return Err(MeshError::Numerical(format!(
                "heat method: degenerate mesh (mean edge length {h}, area {area})"
            )));
        }
        let epsilon = 1e-8 / area;
        let w = cotan_laplacian(mesh);
        let m = vertex_lumped_mass_matrix(mesh);
        let heat_mat = add_scaled(&m, 1.0, &w, time);
        let poisson_mat = add_scaled(&w, 1.0, &m, epsilon);
        let factor = |mat: &SparseMat, what: &str| -> Result<Llt<usize, f64>> {
            let sym = SymbolicLlt::try_new(mat.symbolic(), Side::Lower).map_err(|e| {
                MeshError::Numerical(format!("heat method: symbolic Cholesky of {what}: {e:?}"))
            })?;
            Llt::try_new_with_symbolic(sym, mat.as_ref(), Side::Lower).map_err(|e| {
                MeshError::Numerical(format!(
                    "heat method: Cholesky of {what} failed ({e:?}); the mesh may have \
                     degenerate or inverted triangles"
                ))
            })
        };
        let heat = factor(&heat_mat, "A + tW")?;
        let dirichlet = if opts.boundary == HeatBoundary::Averaged && !mesh.is_closed() {
            let mut on_boundary = vec![false; mesh.n_vertices()];
            for lp in mesh.boundary_loops() {
                for &b in lp {
                    on_boundary[b as usize] = true;
                }
            }
            let interior: Vec<u32> = (0..mesh.n_vertices() as u32)
                .filter(|&i| !on_boundary[i as usize])
                .collect();
            if interior.is_empty() {
                None
            } else {
                let mut row = vec![usize::MAX; mesh.n_vertices()];
                for (k, &i) in interior.iter().enumerate() {
                    row[i as usize] = k;
                }
                let hm = heat_mat.as_ref();
                let mut t = Vec::with_capacity(hm.compute_nnz());
                for col in 0..hm.ncols() {
                    if row[col] == usize::MAX {
                        continue;
                    }
                    for (&r, &val) in hm.row_idx_of_col_raw(col).iter().zip(hm.val_of_col(col)) {
                        if row[r] != usize::MAX {
                            t.push((row[r], row[col], val));
                        }
                    }
                }
                let sub = sparse_from_triplets(interior.len(), interior.len(), &t);
                Some(DirichletHeat {
                    llt: factor(&sub, "A + tW (Dirichlet, interior vertices)")?,
                    interior,
                })
            }
        } else {
            None
        };
        let poisson = factor(&poisson_mat, "W + εA")?;
        let gradient = face_gradient(mesh);
        let divergence = weak_divergence(mesh, &gradient);
        let topo = mesh.topology();
        let vf = mesh.vertex_faces();
        let component = (0..mesh.n_vertices())
            .map(|v| {
                vf.of(v)
                    .first()
                    .map_or(u32::MAX, |&f| topo.face_component[f as usize])
            })
            .collect();
        Ok(Self {
            faces: mesh.faces().to_vec(),
            vertices: mesh.vertices().to_vec(),
            n_vertices: mesh.n_vertices(),
            gradient,
            divergence,
            heat,
            dirichlet,
            poisson,
            component,
            n_components: topo.n_components,
            info: HeatInfo {
                mean_edge_length: h,
                time,
                epsilon,
            },
        })
    }

    /// Number of vertices of the mesh this solver was built for.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// Distances from the nearest of the source vertices.
    ///
    /// # Panics
    /// When a source is not a vertex.
    #[track_caller]
    pub fn distances(&self, sources: &[u32]) -> Vec<f64> {
        assert_sources(self.n_vertices, sources);
        let mut delta = vec![0.0; self.n_vertices];
        for &s in sources {
            delta[s as usize] = 1.0;
        }
        let phi = self.unshifted(&delta);
        let at_sources: Vec<(u32, f64)> = sources
            .iter()
            .map(|&s| (self.component[s as usize], phi[s as usize]))
            .collect();
        self.shift(phi, &at_sources)
    }

    /// Distances from the nearest of the surface points. The initial heat is a unit Dirac at
    /// each point (its barycentric weights on the face corners). The heat method's φ is not
    /// radially symmetric inside the source face (∇u is constant there), so instead of pinning
    /// φ(p) the offset of each source is fitted to the exactly known distances of its face
    /// corners: o = mean_c (φ_c − |p − x_c|); the minimum offset over the sources (per
    /// component) is subtracted.
    ///
    /// # Panics
    /// When a point's face is not a face of the mesh.
    #[track_caller]
    pub fn distances_from_points(&self, sources: &[SurfacePoint]) -> Vec<f64> {
        let mut delta = vec![0.0; self.n_vertices];
        for (i, p) in sources.iter().enumerate() {
            assert!(
                (p.face as usize) < self.faces.len(),
                "source point {i} is on face {} but the mesh has {} faces",
                p.face,
                self.faces.len()
            );
            let t = self.faces[p.face as usize];
            for c in 0..3 {
                delta[t[c] as usize] += p.bary[c];
            }
        }
        let phi = self.unshifted(&delta);
        let at_sources: Vec<(u32, f64)> = sources
            .iter()
            .map(|p| {
                let t = self.faces[p.face as usize];
                let mut x = [0.0; 3];
                for c in 0..3 {
                    for k in 0..3 {
                        x[k] += p.bary[c] * self.vertices[t[c] as usize][k];
                    }
                }
                let off: f64 = (0..3)
                    .map(|c| phi[t[c] as usize] - dist(x, self.vertices[t[c] as usize]))
                    .sum::<f64>()
                    / 3.0;
                (self.component[t[0] as usize], off)
            })
            .collect();
        self.shift(phi, &at_sources)
    }

    /// Steps 1–3: heat, normalized gradient, Poisson; returns φ up to a constant per component.
    fn unshifted(&self, delta: &[f64]) -> Vec<f64> {
        let n = self.n_vertices;
        let mut u = faer::Mat::<f64>::from_fn(n, 1, |i, _| delta[i]);
        self.heat.solve_in_place(u.as_mut());
        let mut uu: Vec<f64> = (0..n).map(|i| u[(i, 0)]).collect();
        if let Some(dh) = &self.dirichlet {
            let m = dh.interior.len();
            let mut ud = faer::Mat::<f64>::from_fn(m, 1, |k, _| delta[dh.interior[k] as usize]);
            dh.llt.solve_in_place(ud.as_mut());
            for x in &mut uu {
                *x *= 0.5;
            }
            for (k, &i) in dh.interior.iter().enumerate() {
                uu[i as usize] += 0.5 * ud[(k, 0)];
            }
        }
        let mut g = spmv(&self.gradient, &uu);
        for x in g.chunks_exact_mut(3) {
            let l = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
            if l > 0.0 && l.is_finite() {
                for y in x.iter_mut() {
                    *y = -*y / l;
                }
            } else {
                x.fill(0.0);
            }
        }
        let b = spmv(&self.divergence, &g);
        let mut phi = faer::Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
        self.poisson.solve_in_place(phi.as_mut());
        (0..n).map(|i| phi[(i, 0)]).collect()
    }

    /// Step 4: per-component shift so the minimum over the sources is 0; `+inf` elsewhere.
    fn shift(&self, mut phi: Vec<f64>, at_sources: &[(u32, f64)]) -> Vec<f64> {
        let mut offset = vec![f64::INFINITY; self.n_components];
        for &(comp, val) in at_sources {
            if let Some(o) = offset.get_mut(comp as usize) {
                *o = o.min(val);
            }
        }
        for (x, &comp) in phi.iter_mut().zip(&self.component) {
            match offset.get(comp as usize) {
                Some(&o) if o.is_finite() => *x -= o,
                _ => *x = f64::INFINITY,
            }
        }
        phi
    }
}
