//! DND: deblurring of functional maps into precise (vertex-to-point) maps and denoising of
//! pointwise maps (thesis ch. 2; Ezuz & Ben-Chen, SGP 2017).
//!
//! Deblurring solves eq. (2.4), min over P12 ∈ 𝒫12 of ‖Ψ1 C12 − P12 Ψ2‖²_{M1}, which is row
//! separable (§2.2.2): row i is the projection of the point (Ψ1)_i C12 ∈ R^k2 onto the target
//! mesh M2 embedded in R^k2 by the rows of Ψ2 (eq. 2.8). The projection engine
//! (`noniso-project`) solves it exactly with a ball tree and the distance bounds of App. A.2.
//! Denoising (eq. 2.5) is deblurring of C12 = Ψ1⁺ P̃12 Ψ2. The vertex-to-vertex variant
//! (§2.2.3) restricts rows to vertices (nearest neighbour in R^k2).
//!
//! Loops: [`deblur_icp`] alternates the recovery with the functional-map update of the ICP of
//! Ovsjanikov et al. 2012 (§2.3.1: "we incorporated our reconstruction into the ICP process");
//! [`zoomout`] is ZoomOut (Melzi et al. 2019) with either recovery; [`deblur_consistent`] is the
//! bidirectional consistency variant (used with α = 0.8 in §3.4.4), whose energy is documented
//! on the function.

use std::time::Instant;

use faer::Mat;
use noniso_mesh::{PreciseMap, TriMesh};
use noniso_project::{EmbeddedMesh, ProjectOptions, ProjectionStats, Projector};
use noniso_spectral::LaplaceBasis;

use crate::error::{RefineError, Result};
use crate::fmap::{check_c12, check_fmap, check_k, functional_map_from_precise, rows_of, to_rows};

/// How a pointwise map is recovered from a functional map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Recovery {
    /// Precise map: projection onto the embedded target mesh (eq. 2.8).
    Precise,
    /// Vertex-to-vertex map: nearest embedded target vertex (§2.2.3).
    VertexToVertex,
}

/// Options of DND.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct DndOptions {
    /// Recovery kind. Default `Precise` (the method of the chapter).
    pub recovery: Recovery,
    /// ICP iterations after the first recovery (§2.3.1). Default 0 (plain deblurring).
    pub icp_iterations: usize,
    /// In ICP, replace C12 by the closest matrix with orthonormal columns (Procrustes), as in
    /// the ICP of Ovsjanikov et al. 2012. Default true. Set false to use the unconstrained
    /// least-squares update C12 = Ψ1⁺ P12 Ψ2 (better suited to strongly non-isometric pairs).
    pub icp_orthogonal: bool,
    /// Options of the projection engine. Default: the dense App. A.2 elimination for the face
    /// search (the thesis's own algorithm, made exact and blocked), because DND embeds in
    /// R^k2 with k2 ≥ 20 where it wins; `FaceMethod::Auto` would spend a timing probe on
    /// building both search structures (0.18 s vs 0.063 s on a 5k pair at k2 = 50,
    /// `cargo xtask bench dnd`).
    pub project: ProjectOptions,
}

impl Default for DndOptions {
    fn default() -> Self {
        Self {
            recovery: Recovery::Precise,
            icp_iterations: 0,
            icp_orthogonal: true,
            project: {
                let mut p = ProjectOptions::default();
                p.faces = noniso_project::FaceMethod::Dense;
                p
            },
        }
    }
}

impl DndOptions {
    /// Sets [`DndOptions::recovery`].
    pub fn with_recovery(mut self, r: Recovery) -> Self {
        self.recovery = r;
        self
    }
    /// Sets [`DndOptions::icp_iterations`].
    pub fn with_icp(mut self, iterations: usize) -> Self {
        self.icp_iterations = iterations;
        self
    }
    /// Sets [`DndOptions::icp_orthogonal`].
    pub fn with_icp_orthogonal(mut self, on: bool) -> Self {
        self.icp_orthogonal = on;
        self
    }
    /// Sets [`DndOptions::project`].
    pub fn with_project(mut self, p: ProjectOptions) -> Self {
        self.project = p;
        self
    }
}

/// One step of an iterative refinement.
#[derive(Debug, Clone, PartialEq)]
pub struct RefineStep {
    /// Energy (2.4) of the recovered map: Σ_i A1_ii ‖(Ψ1)_i C12 − (P12 Ψ2)_i‖².
    pub energy: f64,
    /// Fraction of source vertices whose image face changed from the previous step.
    pub changed_fraction: f64,
    /// Basis sizes used at this step (k1, k2).
    pub k: (usize, usize),
}

/// Timings and statistics of a DND run.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct DndInfo {
    /// Source basis size k1.
    pub k1: usize,
    /// Target basis size k2 (embedding dimension).
    pub k2: usize,
    /// Building the embedding and its search structure, seconds.
    pub time_setup_s: f64,
    /// All projections / nearest-neighbour searches, seconds.
    pub time_projection_s: f64,
    /// Whole call, seconds.
    pub time_total_s: f64,
    /// Statistics of the last projection (None for vertex-to-vertex recovery).
    pub projection: Option<ProjectionStats>,
    /// Per-iteration history (first entry = the initial recovery).
    pub history: Vec<RefineStep>,
}

/// Output of DND.
#[derive(Debug, Clone)]
pub struct DndResult {
    /// The recovered map M1 → M2.
    pub map: PreciseMap,
    /// The functional map the final recovery used (k1 × k2).
    pub c12: Mat<f64>,
    /// Timings, statistics, history.
    pub info: DndInfo,
}

/// The target embedded in R^k2 by its basis, with a projector, built once per (target, k2).
struct Embedding {
    emb: EmbeddedMesh,
    build_s: f64,
}

impl Embedding {
    fn new(target: &TriMesh, basis2: &LaplaceBasis, k2: usize) -> Result<Self> {
        let t = Instant::now();
        if basis2.n_vertices() != target.n_vertices() {
            return Err(RefineError::Shape(format!(
                "target basis has {} vertices but the target mesh has {}",
                basis2.n_vertices(),
                target.n_vertices()
            )));
        }
        let emb = EmbeddedMesh::new(target.faces(), rows_of(basis2, k2), k2)?;
        Ok(Self {
            emb,
            build_s: t.elapsed().as_secs_f64(),
        })
    }
}

/// Queries (Ψ1)_i C12, row-major n1 × k2.
fn queries(basis1: &LaplaceBasis, c12: &Mat<f64>) -> Vec<f64> {
    let k1 = c12.nrows();
    let psi1 = Mat::from_fn(basis1.n_vertices(), k1, |i, j| basis1.evecs[(i, j)]);
    to_rows(&(&psi1 * c12))
}

fn recover(
    proj: &Projector<'_>,
    q: &[f64],
    recovery: Recovery,
    target: &TriMesh,
) -> Result<(PreciseMap, Vec<f64>, Option<ProjectionStats>)> {
    match recovery {
        Recovery::Precise => {
            let r = proj.project(q)?;
            Ok((PreciseMap { points: r.points }, r.sq_dist, Some(r.stats)))
        }
        Recovery::VertexToVertex => {
            let (v, sq) = proj.nearest_vertices(q)?;
            let map = noniso_mesh::VertexMap { targets: v }.to_precise(target);
            Ok((map, sq, None))
        }
    }
}

fn energy(mass: &[f64], sq: &[f64]) -> f64 {
    mass.iter().zip(sq).map(|(a, d)| a * d).sum()
}

fn changed(a: &PreciseMap, b: &PreciseMap) -> f64 {
    let n = a.points.len().max(1);
    a.points
        .iter()
        .zip(&b.points)
        .filter(|(x, y)| x.face != y.face)
        .count() as f64
        / n as f64
}

/// Deblurs a functional map C12 (k1 × k2) into a pointwise map M1 → M2 (eq. 2.4), with
/// `opts.icp_iterations` ICP steps afterwards.
///
/// # Errors
/// `Shape` when C12's size does not fit the bases (k1 ≤ basis1.k(), k2 ≤ basis2.k()) or the
/// target basis does not fit the target mesh; `NonFinite` for NaN/inf entries.
pub fn deblur(
    c12: &Mat<f64>,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    target: &TriMesh,
    opts: &DndOptions,
) -> Result<DndResult> {
    deblur_icp(c12, basis1, basis2, target, opts)
}

/// Deblurring inside the ICP loop of Ovsjanikov et al. 2012 (§2.3.1): recover P12 from C12,
/// then C12 ← Ψ1⁺ P12 Ψ2 (orthonormalized if `opts.icp_orthogonal`), `opts.icp_iterations`
/// times; the map of the last recovery is returned.
pub fn deblur_icp(
    c12: &Mat<f64>,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    target: &TriMesh,
    opts: &DndOptions,
) -> Result<DndResult> {
    let t0 = Instant::now();
    let (k1, k2) = check_fmap(c12, basis1, basis2)?;
    let emb = Embedding::new(target, basis2, k2)?;
    let t = Instant::now();
    let proj = Projector::new(&emb.emb, &opts.project);
    let setup = emb.build_s + t.elapsed().as_secs_f64();
    let mut c = c12.clone();
    let mut t_proj = 0.0;
    let mut history = Vec::new();
    let mut prev: Option<PreciseMap> = None;
    let mut out = None;
    for it in 0..=opts.icp_iterations {
        if it > 0 {
            let map: &PreciseMap = prev.as_ref().expect("previous map");
            c = functional_map_from_precise(map, target, basis1, basis2, k1, k2)?;
            if opts.icp_orthogonal {
                c = orthonormalize(&c)?;
            }
        }
        let t = Instant::now();
        let (map, sq, stats) = recover(&proj, &queries(basis1, &c), opts.recovery, target)?;
        t_proj += t.elapsed().as_secs_f64();
        history.push(RefineStep {
            energy: energy(&basis1.mass, &sq),
            changed_fraction: prev.as_ref().map_or(1.0, |p| changed(p, &map)),
            k: (k1, k2),
        });
        out = Some(stats);
        prev = Some(map);
    }
    Ok(DndResult {
        map: prev.expect("at least one recovery"),
        c12: c,
        info: DndInfo {
            k1,
            k2,
            time_setup_s: setup,
            time_projection_s: t_proj,
            time_total_s: t0.elapsed().as_secs_f64(),
            projection: out.flatten(),
            history,
        },
    })
}

/// Denoises a pointwise map (eq. 2.5): C12 = Ψ1⁺ P̃12 Ψ2 with k1 × k2 functions, then deblurs
/// it (with `opts.icp_iterations` ICP steps).
pub fn denoise(
    noisy: &PreciseMap,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    target: &TriMesh,
    k1: usize,
    k2: usize,
    opts: &DndOptions,
) -> Result<DndResult> {
    let c12 = functional_map_from_precise(noisy, target, basis1, basis2, k1, k2)?;
    deblur_icp(&c12, basis1, basis2, target, opts)
}

/// The matrix with orthonormal columns closest to `c` in the Frobenius norm (U Vᵀ of its thin
/// SVD; for k1 < k2 orthonormal rows).
pub fn orthonormalize(c: &Mat<f64>) -> Result<Mat<f64>> {
    let svd = c
        .thin_svd()
        .map_err(|e| RefineError::Numerical(format!("SVD of C12 failed: {e:?}")))?;
    Ok(svd.U() * svd.V().transpose())
}

/// ZoomOut (Melzi et al. 2019) with DND's recovery as an option: starting from C12 of size
/// k0 × k0, repeatedly recover a map and re-estimate C12 = Ψ1⁺ P12 Ψ2 with `step` more basis
/// functions on both sides, up to `k_final`; the map recovered at `k_final` is returned.
pub fn zoomout(
    c12_init: &Mat<f64>,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    target: &TriMesh,
    k_final: usize,
    step: usize,
    opts: &DndOptions,
) -> Result<DndResult> {
    let t0 = Instant::now();
    let k0 = c12_init.nrows();
    if c12_init.ncols() != k0 {
        return Err(RefineError::Shape(format!(
            "ZoomOut starts from a square functional map, got {}×{}",
            c12_init.nrows(),
            c12_init.ncols()
        )));
    }
    if step == 0 || k_final < k0 {
        return Err(RefineError::Shape(format!(
            "ZoomOut needs step > 0 and k_final ≥ k0 (k0 = {k0}, k_final = {k_final}, step = {step})"
        )));
    }
    check_k(basis1, k_final, "source")?;
    check_k(basis2, k_final, "target")?;
    check_c12(c12_init, k0, k0)?;
    let mut c = c12_init.clone();
    let mut k = k0;
    let mut history = Vec::new();
    let (mut t_proj, mut t_setup) = (0.0, 0.0);
    let mut prev: Option<PreciseMap> = None;
    loop {
        let emb = Embedding::new(target, basis2, k)?;
        let t = Instant::now();
        let proj = Projector::new(&emb.emb, &opts.project);
        t_setup += emb.build_s + t.elapsed().as_secs_f64();
        let t = Instant::now();
        let (map, sq, stats) = recover(&proj, &queries(basis1, &c), opts.recovery, target)?;
        t_proj += t.elapsed().as_secs_f64();
        history.push(RefineStep {
            energy: energy(&basis1.mass, &sq),
            changed_fraction: prev.as_ref().map_or(1.0, |p| changed(p, &map)),
            k: (k, k),
        });
        if k >= k_final {
            return Ok(DndResult {
                map,
                c12: c,
                info: DndInfo {
                    k1: k,
                    k2: k,
                    time_setup_s: t_setup,
                    time_projection_s: t_proj,
                    time_total_s: t0.elapsed().as_secs_f64(),
                    projection: stats,
                    history,
                },
            });
        }
        k = (k + step).min(k_final);
        c = functional_map_from_precise(&map, target, basis1, basis2, k, k)?;
        prev = Some(map);
    }
}

/// Bidirectional consistency variant of DND (used with α = 0.8 in §3.4.4). Given C12 (k1 × k2)
/// and C21 (k2 × k1), each map solves a row-separable problem that adds to eq. (2.4) the
/// requirement that the two maps be approximately inverse, P12 P21 ≈ Id, written in the
/// reduced bases as P12 Ψ2 C21 ≈ Ψ1 (because P21 Ψ1 ≈ Ψ2 C21):
///
/// E(P12) = α ‖Ψ1 C12 − P12 Ψ2‖²_{M1} + (1 − α) ‖Ψ1 − P12 Ψ2 C21‖²_{M1},
///
/// and symmetrically for P21. Row i is the projection of [√α (Ψ1)_i C12, √(1−α) (Ψ1)_i] onto
/// M2 embedded in R^{k2+k1} by [√α Ψ2, √(1−α) Ψ2 C21] (a block-weighted embedding, no copy).
/// α = 1 is plain deblurring. With `iterations` > 1 the functional maps are re-estimated from
/// the recovered maps (C12 = Ψ1⁺ P12 Ψ2, C21 = Ψ2⁺ P21 Ψ1) and the pair is solved again.
/// The weighting of α on the data term is our reading (the chapter gives only α); see
/// docs/architecture.md.
pub fn deblur_consistent(
    c12: &Mat<f64>,
    c21: &Mat<f64>,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    mesh1: &TriMesh,
    mesh2: &TriMesh,
    alpha: f64,
    iterations: usize,
    opts: &DndOptions,
) -> Result<(DndResult, DndResult)> {
    if !(alpha > 0.0 && alpha <= 1.0) {
        return Err(RefineError::Shape(format!(
            "alpha must be in (0, 1], got {alpha}"
        )));
    }
    let (k1, k2) = check_fmap(c12, basis1, basis2)?;
    check_c12(c21, k2, k1)?;
    let (mut c12, mut c21) = (c12.clone(), c21.clone());
    let mut res = None;
    for _ in 0..iterations.max(1) {
        let r12 = consistent_one(&c12, &c21, basis1, basis2, mesh2, alpha, opts)?;
        let r21 = consistent_one(&c21, &c12, basis2, basis1, mesh1, alpha, opts)?;
        c12 = functional_map_from_precise(&r12.map, mesh2, basis1, basis2, k1, k2)?;
        c21 = functional_map_from_precise(&r21.map, mesh1, basis2, basis1, k2, k1)?;
        res = Some((r12, r21));
    }
    Ok(res.expect("at least one iteration"))
}

fn consistent_one(
    c12: &Mat<f64>,
    c21: &Mat<f64>,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    target: &TriMesh,
    alpha: f64,
    opts: &DndOptions,
) -> Result<DndResult> {
    if alpha == 1.0 {
        let plain = DndOptions {
            icp_iterations: 0,
            ..opts.clone()
        };
        return deblur_icp(c12, basis1, basis2, target, &plain);
    }
    let t0 = Instant::now();
    let (k1, k2) = (c12.nrows(), c12.ncols());
    let n1 = basis1.n_vertices();
    let n2 = basis2.n_vertices();
    if basis2.n_vertices() != target.n_vertices() {
        return Err(RefineError::Shape(format!(
            "target basis has {} vertices but the target mesh has {}",
            basis2.n_vertices(),
            target.n_vertices()
        )));
    }
    let psi1 = Mat::from_fn(n1, k1, |i, j| basis1.evecs[(i, j)]);
    let psi2 = Mat::from_fn(n2, k2, |i, j| basis2.evecs[(i, j)]);
    let q_data = &psi1 * c12; // n1 × k2
    let p_cons = &psi2 * c21; // n2 × k1
    let kk = k2 + k1;
    let mut coords = Vec::with_capacity(n2 * kk);
    for i in 0..n2 {
        coords.extend((0..k2).map(|j| psi2[(i, j)]));
        coords.extend((0..k1).map(|j| p_cons[(i, j)]));
    }
    let mut q = Vec::with_capacity(n1 * kk);
    for i in 0..n1 {
        q.extend((0..k2).map(|j| q_data[(i, j)]));
        q.extend((0..k1).map(|j| psi1[(i, j)]));
    }
    let t = Instant::now();
    let emb = EmbeddedMesh::new(target.faces(), coords, kk)?
        .with_block_weights(&[(k2, alpha), (k1, 1.0 - alpha)])?;
    let proj = Projector::new(&emb, &opts.project);
    let setup = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (map, sq, stats) = recover(&proj, &q, opts.recovery, target)?;
    let tp = t.elapsed().as_secs_f64();
    Ok(DndResult {
        map,
        c12: c12.clone(),
        info: DndInfo {
            k1,
            k2,
            time_setup_s: setup,
            time_projection_s: tp,
            time_total_s: t0.elapsed().as_secs_f64(),
            projection: stats,
            history: vec![RefineStep {
                energy: energy(&basis1.mass, &sq),
                changed_fraction: 1.0,
                k: (k1, k2),
            }],
        },
    })
}
