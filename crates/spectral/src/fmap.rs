//! Functional maps in the thesis' direction (§2.1): C12 (k1 × k2) maps functions on M2 to
//! functions on M1, C12 = Ψ1† P12 Ψ2 with Ψ† = Ψᵀ A. Conversions to and from vertex / precise
//! maps (nearest neighbour in the spectral embedding: eq. 2.4 restricted to vertices, and the
//! original OBCS12 recovery eq. 2.6 of §2.1.3), estimation from descriptors (descriptor
//! preservation + Laplacian commutativity, as used with WKS/WKM in §2.3.1), ICP refinement
//! (Ovsjanikov et al. 2012) and ZoomOut (Melzi et al. 2019).
//!
//! Relation to pyFM: pyFM's `FM_12` (k2 × k1) maps functions on mesh 1 to mesh 2, i.e. it is
//! our C21; our C12 corresponds to pyFM's `FM_21`. pyFM's `p2p_21` (for each vertex of mesh 2 a
//! vertex of mesh 1) is our vertex map T21.

use faer::{Mat, MatRef};

use crate::basis::LaplaceBasis;
use crate::dense::{matmul, matmul_tn};
use crate::error::{Result, SpectralError};
use crate::nn::nearest_rows;
use noniso_mesh::{PreciseMap, TriMesh};

/// A functional map C12 (k1 × k2) from functions on M2 to functions on M1.
#[derive(Debug, Clone)]
pub struct FunctionalMap {
    /// The matrix C12 (k1 × k2).
    pub c12: Mat<f64>,
}

fn check_vertex_map(targets: &[u32], n1: usize, n2: usize) -> Result<()> {
    if targets.len() != n1 {
        return Err(SpectralError::Shape {
            what: "vertex map".into(),
            expected: format!("{n1} entries (vertices of M1)"),
            got: format!("{} entries", targets.len()),
        });
    }
    if let Some((i, &t)) = targets.iter().enumerate().find(|&(_, &t)| t as usize >= n2) {
        return Err(SpectralError::Shape {
            what: format!("vertex map entry {i}"),
            expected: format!("a vertex of M2 (< {n2})"),
            got: t.to_string(),
        });
    }
    Ok(())
}

/// Ψ1† (P12 Ψ2) for P12 Ψ2 given row by row.
fn project_rows(b1: &LaplaceBasis, p_psi2: MatRef<'_, f64>) -> Mat<f64> {
    let ap = Mat::<f64>::from_fn(p_psi2.nrows(), p_psi2.ncols(), |i, j| {
        b1.mass[i] * p_psi2[(i, j)]
    });
    matmul_tn(b1.evecs.as_ref(), ap.as_ref())
}

impl FunctionalMap {
    /// Rows k1.
    pub fn k1(&self) -> usize {
        self.c12.nrows()
    }
    /// Columns k2.
    pub fn k2(&self) -> usize {
        self.c12.ncols()
    }

    /// C12 = Ψ1† P12 Ψ2 for a vertex map T12 (`targets[i]` = vertex of M2 for vertex i of M1).
    ///
    /// # Errors
    /// If the map length is not #V1 or an entry is not a vertex of M2.
    pub fn from_vertex_map(b1: &LaplaceBasis, b2: &LaplaceBasis, targets: &[u32]) -> Result<Self> {
        check_vertex_map(targets, b1.n_vertices(), b2.n_vertices())?;
        let p = Mat::<f64>::from_fn(targets.len(), b2.k(), |i, j| {
            b2.evecs[(targets[i] as usize, j)]
        });
        Ok(Self {
            c12: project_rows(b1, p.as_ref()),
        })
    }

    /// C12 = Ψ1† P12 Ψ2 for a precise map (barycentric rows of P12).
    ///
    /// # Errors
    /// If the map does not fit the bases' vertex counts.
    pub fn from_precise_map(
        b1: &LaplaceBasis,
        b2: &LaplaceBasis,
        map: &PreciseMap,
        target: &TriMesh,
    ) -> Result<Self> {
        if map.len() != b1.n_vertices() || target.n_vertices() != b2.n_vertices() {
            return Err(SpectralError::Shape {
                what: "precise map".into(),
                expected: format!(
                    "{} source points onto {} target vertices",
                    b1.n_vertices(),
                    b2.n_vertices()
                ),
                got: format!("{} points onto {} vertices", map.len(), target.n_vertices()),
            });
        }
        let mut p = Mat::<f64>::zeros(map.len(), b2.k());
        for (i, v, w) in map.triplets(target) {
            for j in 0..b2.k() {
                p[(i, j)] += w * b2.evecs[(v, j)];
            }
        }
        Ok(Self {
            c12: project_rows(b1, p.as_ref()),
        })
    }

    /// Vertex map T12 minimizing ‖Ψ1 C12 − P12 Ψ2‖_{A1} over vertex-to-vertex P12 (eq. 2.4
    /// restricted to vertices): for every vertex of M1 the vertex of M2 whose row of Ψ2 is
    /// nearest to its row of Ψ1 C12 in R^{k2}.
    ///
    /// # Panics
    /// If the bases are smaller than C12.
    #[track_caller]
    pub fn to_vertex_map(&self, b1: &LaplaceBasis, b2: &LaplaceBasis) -> Vec<u32> {
        let q = matmul(b1.evecs.as_ref().subcols(0, self.k1()), self.c12.as_ref());
        nearest_rows(q.as_ref(), b2.evecs.as_ref().subcols(0, self.k2())).0
    }

    /// Vertex map T12 of the original recovery of Ovsjanikov et al. 2012 (eq. 2.6) in the
    /// orthonormal-basis form the thesis uses to relate it to eq. 2.4 (Ψ† replaced by Ψᵀ,
    /// §2.1.3), which is also pyFM's default `FM_to_p2p`: for every vertex i of M1 the vertex j
    /// of M2 whose row of Ψ2 C12ᵀ is nearest to the row (Ψ1)_i in R^{k1}. (The literal Ψ† = ΨᵀA
    /// form would weight every row by its vertex area.)
    #[track_caller]
    pub fn to_vertex_map_obcs(&self, b1: &LaplaceBasis, b2: &LaplaceBasis) -> Vec<u32> {
        let (k1, k2) = (self.k1(), self.k2());
        let q = b1.evecs.as_ref().subcols(0, k1);
        let pts = matmul(b2.evecs.as_ref().subcols(0, k2), self.c12.transpose());
        nearest_rows(q, pts.as_ref()).0
    }

    /// Transfers a function on M2 to M1: Ψ1 C12 Ψ2† f2.
    #[track_caller]
    pub fn transfer(&self, b1: &LaplaceBasis, b2: &LaplaceBasis, f2: &[f64]) -> Vec<f64> {
        let c2 = b2.truncate(self.k2()).project_vec(f2);
        let c1: Vec<f64> = (0..self.k1())
            .map(|i| (0..self.k2()).map(|j| self.c12[(i, j)] * c2[j]).sum())
            .collect();
        let m = MatRef::from_column_major_slice(&c1, c1.len(), 1);
        let f1 = b1.truncate(self.k1()).reconstruct(m);
        (0..f1.nrows()).map(|i| f1[(i, 0)]).collect()
    }
}

/// Options of [`estimate_from_descriptors`] (pyFM's defaults).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct FmapEstimateOptions {
    /// Weight of descriptor preservation ½‖C12 B2 − B1‖²_F, B_i = Ψi† F_i. Default 1e-1.
    pub descr_mu: f64,
    /// Weight of Laplacian commutativity ½ Σ_ij C_ij² D_ij / ‖D‖_F, D_ij = (λ̂1_i − λ̂2_j)²
    /// with λ̂ the eigenvalues of the shapes scaled to unit area. Default 1e-3.
    pub lap_mu: f64,
    /// Scale every descriptor column to unit A-norm (the same factor on both shapes, from M1).
    /// Default true.
    pub normalize: bool,
    /// Weight of descriptor-operator commutativity (Nogneng & Ovsjanikov 2017)
    /// ½ Σ_f ‖C12 O2_f − O1_f C12‖²_F with O_f = Ψ† diag(f) Ψ, the multiplication by descriptor
    /// f in the reduced basis. Default 0: §2.3.1 uses WKS and the landmark WKM "without any
    /// additional constraints" (pyFM's `fit` default is 1). When positive the energy is no
    /// longer row separable and is minimized by conjugate gradients from the separable solution.
    pub descr_comm_mu: f64,
    /// Use every `descr_comm_stride`-th descriptor for the commutativity term (pyFM subsamples
    /// descriptors the same way). Default 5.
    pub descr_comm_stride: usize,
    /// Weight of the orientation-preserving term (Ren et al. 2018) ½ Σ_f ‖C12 R2_f − R1_f C12‖²_F
    /// with R_f = Ψ† ⟨n × ∇f, ∇·⟩ Ψ, the derivative along the rotated descriptor gradient
    /// (same descriptor subsampling as the commutativity term). Default 0 (pyFM's default is
    /// 0 too). Needs the meshes: use [`estimate_from_descriptors_on_meshes`]; negative values
    /// ask for orientation-reversing maps (intrinsic symmetries).
    pub orient_mu: f64,
}

impl Default for FmapEstimateOptions {
    fn default() -> Self {
        Self {
            descr_mu: 1e-1,
            lap_mu: 1e-3,
            normalize: true,
            descr_comm_mu: 0.0,
            descr_comm_stride: 5,
            orient_mu: 0.0,
        }
    }
}

/// Estimates C12 (k1 × k2) from corresponding descriptors F1 (#V1 × d) and F2 (#V2 × d) by
/// minimizing descriptor preservation plus Laplacian commutativity. The energy is separable
/// in the rows of C12: row i solves (μ_d B2 B2ᵀ + μ_l diag(D_i·)) c_i = μ_d B2 b1_i, solved
/// exactly by Cholesky.
///
/// # Errors
/// If the descriptor matrices do not fit the bases or have different column counts.
pub fn estimate_from_descriptors(
    b1: &LaplaceBasis,
    b2: &LaplaceBasis,
    f1: MatRef<'_, f64>,
    f2: MatRef<'_, f64>,
    opts: &FmapEstimateOptions,
) -> Result<FunctionalMap> {
    estimate_impl(b1, b2, None, f1, f2, opts)
}

/// [`estimate_from_descriptors`] with the meshes, which the orientation-preserving term
/// ([`FmapEstimateOptions::orient_mu`]) needs for descriptor gradients and face normals.
///
/// # Errors
/// As [`estimate_from_descriptors`], and if a mesh does not fit its basis.
pub fn estimate_from_descriptors_on_meshes(
    b1: &LaplaceBasis,
    b2: &LaplaceBasis,
    m1: &TriMesh,
    m2: &TriMesh,
    f1: MatRef<'_, f64>,
    f2: MatRef<'_, f64>,
    opts: &FmapEstimateOptions,
) -> Result<FunctionalMap> {
    for (m, b, w) in [(m1, b1, "source"), (m2, b2, "target")] {
        if m.n_vertices() != b.n_vertices() {
            return Err(SpectralError::Shape {
                what: format!("{w} mesh"),
                expected: format!("{} vertices (its basis)", b.n_vertices()),
                got: format!("{} vertices", m.n_vertices()),
            });
        }
    }
    estimate_impl(b1, b2, Some((m1, m2)), f1, f2, opts)
}

fn estimate_impl(
    b1: &LaplaceBasis,
    b2: &LaplaceBasis,
    meshes: Option<(&TriMesh, &TriMesh)>,
    f1: MatRef<'_, f64>,
    f2: MatRef<'_, f64>,
    opts: &FmapEstimateOptions,
) -> Result<FunctionalMap> {
    if opts.orient_mu != 0.0 && meshes.is_none() {
        return Err(SpectralError::Shape {
            what: "orientation term".into(),
            expected: "the meshes (estimate_from_descriptors_on_meshes)".into(),
            got: "bases only".into(),
        });
    }
    if f1.nrows() != b1.n_vertices() || f2.nrows() != b2.n_vertices() || f1.ncols() != f2.ncols() {
        return Err(SpectralError::Shape {
            what: "descriptors".into(),
            expected: format!("{} × d and {} × d", b1.n_vertices(), b2.n_vertices()),
            got: format!(
                "{} × {} and {} × {}",
                f1.nrows(),
                f1.ncols(),
                f2.nrows(),
                f2.ncols()
            ),
        });
    }
    let d = f1.ncols();
    let scale: Vec<f64> = (0..d)
        .map(|j| {
            if !opts.normalize {
                return 1.0;
            }
            let s: f64 = (0..f1.nrows())
                .map(|i| b1.mass[i] * f1[(i, j)].powi(2))
                .sum();
            if s > 0.0 { 1.0 / s.sqrt() } else { 1.0 }
        })
        .collect();
    let g1 = Mat::<f64>::from_fn(f1.nrows(), d, |i, j| f1[(i, j)] * scale[j]);
    let g2 = Mat::<f64>::from_fn(f2.nrows(), d, |i, j| f2[(i, j)] * scale[j]);
    let bb1 = b1.project(g1.as_ref()); // k1 × d
    let bb2 = b2.project(g2.as_ref()); // k2 × d
    let (k1, k2) = (b1.k(), b2.k());
    // Eigenvalues of the unit-area shapes, so the commutativity term is scale invariant.
    let (a1, a2): (f64, f64) = (b1.mass.iter().sum(), b2.mass.iter().sum());
    let dmat = Mat::<f64>::from_fn(k1, k2, |i, j| (b1.evals[i] * a1 - b2.evals[j] * a2).powi(2));
    let dn = dmat.norm_l2().max(1e-300);
    let gram = matmul_tn(bb2.transpose(), bb2.transpose()); // k2 × k2 = B2 B2ᵀ
    let rhs = matmul_tn(bb2.transpose(), bb1.transpose()); // k2 × k1 = B2 B1ᵀ
    let mut c = Mat::<f64>::zeros(k1, k2);
    for i in 0..k1 {
        let m = Mat::<f64>::from_fn(k2, k2, |a, b| {
            opts.descr_mu * gram[(a, b)]
                + if a == b {
                    opts.lap_mu * dmat[(i, a)] / dn
                } else {
                    0.0
                }
        });
        let r = Mat::<f64>::from_fn(k2, 1, |a, _| opts.descr_mu * rhs[(a, i)]);
        let sol = match m.llt(faer::Side::Lower) {
            Ok(l) => faer::prelude::Solve::solve(&l, &r),
            Err(_) => {
                // Singular (e.g. the constant row with too few descriptors): least squares via
                // a tiny ridge.
                let mr = Mat::<f64>::from_fn(k2, k2, |a, b| {
                    m[(a, b)] + if a == b { 1e-12 } else { 0.0 }
                });
                let l = mr
                    .llt(faer::Side::Lower)
                    .map_err(|e| SpectralError::Factorization {
                        what: format!("descriptor system of row {i}"),
                        message: format!("{e:?}"),
                    })?;
                faer::prelude::Solve::solve(&l, &r)
            }
        };
        for a in 0..k2 {
            c[(i, a)] = sol[(a, 0)];
        }
    }
    let stride = opts.descr_comm_stride.max(1);
    let column =
        |g: &Mat<f64>, j: usize| -> Vec<f64> { (0..g.nrows()).map(|i| g[(i, j)]).collect() };
    let mut ops: Vec<(Mat<f64>, Mat<f64>, f64)> = Vec::new();
    if opts.descr_comm_mu > 0.0 {
        for j in (0..d).step_by(stride) {
            ops.push((
                multiplication_operator(b1, &column(&g1, j)),
                multiplication_operator(b2, &column(&g2, j)),
                opts.descr_comm_mu,
            ));
        }
    }
    if let (true, Some((m1, m2))) = (opts.orient_mu != 0.0, meshes) {
        let (p1, p2) = (OrientationPrep::new(m1, b1), OrientationPrep::new(m2, b2));
        let mu = opts.orient_mu.abs();
        let sign = opts.orient_mu.signum();
        for j in (0..d).step_by(stride) {
            let o1 = p1.operator(&column(&g1, j));
            let o2 = p2.operator(&column(&g2, j)) * faer::Scale(sign);
            ops.push((o1, o2, mu));
        }
    }
    if !ops.is_empty() {
        let lap = Mat::<f64>::from_fn(k1, k2, |i, j| opts.lap_mu * dmat[(i, j)] / dn);
        c = commutativity_cg(&c, &gram, &rhs, &lap, &ops, opts.descr_mu)?;
    }
    Ok(FunctionalMap { c12: c })
}

/// Per-mesh data of the orientation operators: face normals and areas, the face gradients of
/// the basis functions and their face averages.
struct OrientationPrep {
    normals: Vec<[f64; 3]>,
    areas: Vec<f64>,
    grad: noniso_mesh::SparseMat,
    /// ∇ψ_b on each face: rows 3f..3f+3, k columns.
    grad_psi: Mat<f64>,
    /// A_face · mean of ψ_a over the face corners (F × k).
    avg_psi: Mat<f64>,
}

impl OrientationPrep {
    fn new(m: &TriMesh, b: &LaplaceBasis) -> Self {
        let grad = noniso_mesh::operators::face_gradient(m);
        let grad_psi = crate::dense::sparse_times_dense(&grad, b.evecs.as_ref());
        let areas = m.face_areas().to_vec();
        let avg_psi = Mat::<f64>::from_fn(m.n_faces(), b.k(), |f, a| {
            let t = m.faces()[f];
            areas[f] * t.iter().map(|&v| b.evecs[(v as usize, a)]).sum::<f64>() / 3.0
        });
        Self {
            normals: noniso_mesh::geometry::face_normals(m),
            areas,
            grad,
            grad_psi,
            avg_psi,
        }
    }

    /// R_f (k × k): (R_f)_{ab} = Σ_faces A_face · avg(ψ_a) · ⟨n × ∇f, ∇ψ_b⟩, the reduced form of
    /// g ↦ ⟨n × ∇f, ∇g⟩ tested against ψ_a.
    fn operator(&self, f: &[f64]) -> Mat<f64> {
        let gf = noniso_mesh::operators::spmv(&self.grad, f);
        let nf = self.areas.len();
        let k = self.grad_psi.ncols();
        let s = Mat::<f64>::from_fn(nf, k, |face, bb| {
            let g = [gf[3 * face], gf[3 * face + 1], gf[3 * face + 2]];
            let x = noniso_mesh::geometry::cross(self.normals[face], g);
            (0..3)
                .map(|d| x[d] * self.grad_psi[(3 * face + d, bb)])
                .sum()
        });
        matmul_tn(self.avg_psi.as_ref(), s.as_ref())
    }
}

/// O_f = Ψ† diag(f) Ψ = Ψᵀ A diag(f) Ψ (k × k): multiplication by f in the reduced basis.
fn multiplication_operator(b: &LaplaceBasis, f: &[f64]) -> Mat<f64> {
    let af = Mat::<f64>::from_fn(b.n_vertices(), b.k(), |i, j| {
        b.mass[i] * f[i] * b.evecs[(i, j)]
    });
    matmul_tn(b.evecs.as_ref(), af.as_ref())
}

/// Hessian of the full energy applied to C: μd C B2B2ᵀ + Λ∘C + Σ_f μ_f [R_f O2ᵀ − O1ᵀ R_f] with
/// R_f = C O2_f − O1_f C (the gradient of ½ Σ_f μ_f ‖R_f‖²).
fn hessian_apply(
    c: &Mat<f64>,
    gram: &Mat<f64>,
    lap: &Mat<f64>,
    ops: &[(Mat<f64>, Mat<f64>, f64)],
    mu_d: f64,
) -> Mat<f64> {
    // gram = B2 B2ᵀ (k2 × k2, symmetric).
    let mut h = matmul(c.as_ref(), gram.as_ref()) * faer::Scale(mu_d);
    for i in 0..c.nrows() {
        for j in 0..c.ncols() {
            h[(i, j)] += lap[(i, j)] * c[(i, j)];
        }
    }
    for (o1, o2, mu) in ops {
        let r = matmul(c.as_ref(), o2.as_ref()) - matmul(o1.as_ref(), c.as_ref());
        let g = matmul(r.as_ref(), o2.transpose()) - matmul(o1.transpose(), r.as_ref());
        h += g * faer::Scale(*mu);
    }
    h
}

/// Minimizes the quadratic energy with the commutativity term by conjugate gradients (the
/// Hessian is symmetric positive semi-definite), starting from the separable solution `c0`.
fn commutativity_cg(
    c0: &Mat<f64>,
    gram: &Mat<f64>,
    rhs: &Mat<f64>,
    lap: &Mat<f64>,
    ops: &[(Mat<f64>, Mat<f64>, f64)],
    mu_d: f64,
) -> Result<Mat<f64>> {
    let b = rhs.transpose().to_owned() * faer::Scale(mu_d); // k1 × k2 = μd B1 B2ᵀ
    let dotm = |x: &Mat<f64>, y: &Mat<f64>| -> f64 {
        (0..x.ncols())
            .map(|j| (0..x.nrows()).map(|i| x[(i, j)] * y[(i, j)]).sum::<f64>())
            .sum()
    };
    let mut x = c0.clone();
    let mut r = &b - hessian_apply(&x, gram, lap, ops, mu_d);
    let mut p = r.clone();
    let mut rr = dotm(&r, &r);
    let bnorm = dotm(&b, &b).sqrt().max(1e-300);
    for _ in 0..(4 * x.nrows() * x.ncols()).max(100) {
        if rr.sqrt() <= 1e-10 * bnorm {
            break;
        }
        let hp = hessian_apply(&p, gram, lap, ops, mu_d);
        let php = dotm(&p, &hp);
        if php.is_nan() || php <= 0.0 {
            break;
        }
        let alpha = rr / php;
        x += &p * faer::Scale(alpha);
        r -= &hp * faer::Scale(alpha);
        let rr_new = dotm(&r, &r);
        p = &r + &p * faer::Scale(rr_new / rr);
        rr = rr_new;
    }
    if x.has_nan() {
        return Err(SpectralError::Factorization {
            what: "descriptor-commutativity system".into(),
            message: "conjugate gradients produced NaN".into(),
        });
    }
    Ok(x)
}

/// One iteration of a refinement.
#[derive(Debug, Clone, PartialEq)]
pub struct RefineStep {
    /// Iteration index.
    pub iteration: usize,
    /// Size of C12 after the step.
    pub k1: usize,
    /// Size of C12 after the step.
    pub k2: usize,
    /// Vertices of M1 whose image changed in this step.
    pub changed: usize,
    /// ‖Ψ1 C12 − P12 Ψ2‖²_{A1} of the vertex map of this step (the eq. 2.4 objective).
    pub energy: f64,
}

/// Result of ICP / ZoomOut.
#[derive(Debug, Clone)]
pub struct RefineResult {
    /// The refined functional map.
    pub map: FunctionalMap,
    /// The vertex map T12 of the last step.
    pub vertex_map: Vec<u32>,
    /// Per-iteration history.
    pub history: Vec<RefineStep>,
    /// Stopped because no vertex changed.
    pub converged: bool,
}

fn objective(c: &FunctionalMap, b1: &LaplaceBasis, b2: &LaplaceBasis, t: &[u32]) -> f64 {
    let q = matmul(b1.evecs.as_ref().subcols(0, c.k1()), c.c12.as_ref());
    (0..t.len())
        .map(|i| {
            let s: f64 = (0..c.k2())
                .map(|j| (q[(i, j)] - b2.evecs[(t[i] as usize, j)]).powi(2))
                .sum();
            b1.mass[i] * s
        })
        .sum()
}

/// Options of [`icp`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct IcpOptions {
    /// Maximum iterations. Default 10.
    pub max_iterations: usize,
    /// Project C12 to the nearest orthogonal matrix each step (the original method, valid for
    /// near-isometries). Default true.
    pub orthogonal: bool,
}

impl Default for IcpOptions {
    fn default() -> Self {
        Self {
            max_iterations: 10,
            orthogonal: true,
        }
    }
}

/// ICP refinement of Ovsjanikov et al. 2012: alternate the vertex map T12 (nearest neighbour,
/// [`FunctionalMap::to_vertex_map`]) and C12 = Ψ1† P12 Ψ2 (projected to the nearest orthogonal
/// matrix U Vᵀ when `orthogonal`). Stops when no vertex changes.
///
/// # Errors
/// Propagates conversion errors (none for consistent bases).
pub fn icp(
    b1: &LaplaceBasis,
    b2: &LaplaceBasis,
    init: &FunctionalMap,
    opts: &IcpOptions,
) -> Result<RefineResult> {
    let (k1, k2) = (init.k1(), init.k2());
    let (s1, s2) = (b1.truncate(k1), b2.truncate(k2));
    let mut c = init.clone();
    let mut t = c.to_vertex_map(&s1, &s2);
    let mut history = Vec::new();
    let mut converged = false;
    for it in 0..opts.max_iterations {
        let mut next = FunctionalMap::from_vertex_map(&s1, &s2, &t)?;
        if opts.orthogonal {
            let svd = next
                .c12
                .thin_svd()
                .map_err(|e| SpectralError::DenseEigen(format!("{e:?}")))?;
            next.c12 = svd.U() * svd.V().transpose();
        }
        let t2 = next.to_vertex_map(&s1, &s2);
        let changed = t.iter().zip(&t2).filter(|(a, b)| a != b).count();
        c = next;
        t = t2;
        history.push(RefineStep {
            iteration: it,
            k1,
            k2,
            changed,
            energy: objective(&c, &s1, &s2, &t),
        });
        if changed == 0 {
            converged = true;
            break;
        }
    }
    Ok(RefineResult {
        map: c,
        vertex_map: t,
        history,
        converged,
    })
}

/// Options of [`zoomout`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct ZoomOutOptions {
    /// Final size k_end of the (square) C12; `None` = min of the basis sizes.
    pub k_end: Option<usize>,
    /// Increment of k per iteration. Default 1 (Melzi et al. 2019).
    pub step: usize,
}

impl Default for ZoomOutOptions {
    fn default() -> Self {
        Self {
            k_end: None,
            step: 1,
        }
    }
}

/// ZoomOut (Melzi et al. 2019): starting from C12 (k × k), repeat: vertex map T12 by nearest
/// neighbour of the rows of Ψ1[:, :k] C12 among the rows of Ψ2[:, :k]; k ← k + step;
/// C12 = Ψ1[:, :k]† P12 Ψ2[:, :k]; until k = k_end. The last vertex map is recomputed from the
/// final C12.
///
/// # Errors
/// If k_end exceeds a basis size.
pub fn zoomout(
    b1: &LaplaceBasis,
    b2: &LaplaceBasis,
    init: &FunctionalMap,
    opts: &ZoomOutOptions,
) -> Result<RefineResult> {
    let kmax = b1.k().min(b2.k());
    let k_end = opts.k_end.unwrap_or(kmax);
    if k_end > kmax {
        return Err(SpectralError::TooManyEigenpairs {
            requested: k_end,
            dim: kmax,
        });
    }
    let step = opts.step.max(1);
    let mut c = init.clone();
    let mut t = c.to_vertex_map(b1, b2);
    let mut k = c.k1().min(c.k2());
    let mut history = Vec::new();
    let mut it = 0;
    while k < k_end {
        k = (k + step).min(k_end);
        let (s1, s2) = (b1.truncate(k), b2.truncate(k));
        c = FunctionalMap::from_vertex_map(&s1, &s2, &t)?;
        let t2 = c.to_vertex_map(&s1, &s2);
        let changed = t.iter().zip(&t2).filter(|(a, b)| a != b).count();
        t = t2;
        history.push(RefineStep {
            iteration: it,
            k1: k,
            k2: k,
            changed,
            energy: objective(&c, &s1, &s2, &t),
        });
        it += 1;
    }
    Ok(RefineResult {
        map: c,
        vertex_map: t,
        history,
        converged: true,
    })
}

/// The orientation operator of a function f in the reduced basis (k × k):
/// (R_f)_{ab} = Σ_faces A_face · avg(ψ_a) · ⟨n × ∇f, ∇ψ_b⟩ (Ren et al. 2018), as used by
/// [`FmapEstimateOptions::orient_mu`].
///
/// # Panics
/// If `f` or the basis does not have one entry per vertex of `mesh`.
#[track_caller]
pub fn orientation_operator(mesh: &TriMesh, basis: &LaplaceBasis, f: &[f64]) -> Mat<f64> {
    assert_eq!(
        f.len(),
        mesh.n_vertices(),
        "orientation_operator: f has the wrong length"
    );
    assert_eq!(
        basis.n_vertices(),
        mesh.n_vertices(),
        "orientation_operator: basis does not fit the mesh"
    );
    OrientationPrep::new(mesh, basis).operator(f)
}
