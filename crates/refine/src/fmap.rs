//! Functional-map conversions used by DND (thesis §2.1): C12 = Ψ1⁺ P12 Ψ2 from a precise or
//! vertex map, and the two nearest-neighbour recoveries of a vertex map from C12 — the
//! original one of Ovsjanikov et al. 2012 (eq. 2.6) and the adjoint one (eq. 2.4 restricted to
//! vertices).
//!
//! Direction: C12 is k1 × k2 and maps coefficients of functions on M2 to coefficients of
//! functions on M1 (P12 f2 ≈ Ψ1 C12 Ψ2⁺ f2).

use faer::Mat;
use noniso_mesh::{PreciseMap, TriMesh, VertexMap};
use noniso_project::{EmbeddedMesh, ProjectOptions, Projector};
use noniso_spectral::LaplaceBasis;

use crate::error::{RefineError, Result};

/// The first `k` columns of a basis as a row-major n × k buffer (the layout of an embedding).
pub fn rows_of(basis: &LaplaceBasis, k: usize) -> Vec<f64> {
    let n = basis.n_vertices();
    let mut out = Vec::with_capacity(n * k);
    for i in 0..n {
        for j in 0..k {
            out.push(basis.evecs[(i, j)]);
        }
    }
    out
}

/// P12 Ψ2 (n1 × k2): the target basis pulled back through a precise map.
#[track_caller]
pub fn pull_back_basis(
    map: &PreciseMap,
    target: &TriMesh,
    basis2: &LaplaceBasis,
    k2: usize,
) -> Mat<f64> {
    assert!(
        k2 <= basis2.k(),
        "k2 = {k2} exceeds the target basis size {}",
        basis2.k()
    );
    Mat::from_fn(map.points.len(), k2, |i, j| {
        let p = &map.points[i];
        let f = target.faces()[p.face as usize];
        (0..3)
            .map(|c| p.bary[c] * basis2.evecs[(f[c] as usize, j)])
            .sum()
    })
}

/// C12 = Ψ1ᵀ A1 P12 Ψ2 (k1 × k2) of a precise map from M1 to M2 (thesis §2.1).
///
/// # Errors
/// `Shape` when the map's length differs from the source basis or k exceeds a basis.
pub fn functional_map_from_precise(
    map: &PreciseMap,
    target: &TriMesh,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    k1: usize,
    k2: usize,
) -> Result<Mat<f64>> {
    check_k(basis1, k1, "source")?;
    check_k(basis2, k2, "target")?;
    if map.points.len() != basis1.n_vertices() {
        return Err(RefineError::Shape(format!(
            "map has {} rows but the source basis has {} vertices",
            map.points.len(),
            basis1.n_vertices()
        )));
    }
    if basis2.n_vertices() != target.n_vertices() {
        return Err(RefineError::Shape(format!(
            "target basis has {} vertices but the target mesh has {}",
            basis2.n_vertices(),
            target.n_vertices()
        )));
    }
    let fm = noniso_spectral::fmap::FunctionalMap::from_precise_map(
        &basis1.truncate(k1),
        &basis2.truncate(k2),
        map,
        target,
    )?;
    Ok(fm.c12)
}

/// C12 of a vertex map (each image a vertex of M2).
pub fn functional_map_from_vertex_map(
    map: &VertexMap,
    target: &TriMesh,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    k1: usize,
    k2: usize,
) -> Result<Mat<f64>> {
    functional_map_from_precise(&map.to_precise(target), target, basis1, basis2, k1, k2)
}

pub(crate) fn check_k(basis: &LaplaceBasis, k: usize, which: &str) -> Result<()> {
    if k == 0 || k > basis.k() {
        return Err(RefineError::Shape(format!(
            "k = {k} but the {which} basis has {} functions",
            basis.k()
        )));
    }
    Ok(())
}

pub(crate) fn check_c12(c12: &Mat<f64>, k1: usize, k2: usize) -> Result<()> {
    if c12.nrows() != k1 || c12.ncols() != k2 {
        return Err(RefineError::Shape(format!(
            "functional map is {}×{} but k1 × k2 = {k1}×{k2}",
            c12.nrows(),
            c12.ncols()
        )));
    }
    for j in 0..c12.ncols() {
        for i in 0..c12.nrows() {
            if !c12[(i, j)].is_finite() {
                return Err(RefineError::NonFinite(format!(
                    "C12[{i}, {j}] = {}",
                    c12[(i, j)]
                )));
            }
        }
    }
    Ok(())
}

/// Checks C12 (k1 × k2) against both bases and for finite entries; returns (k1, k2).
pub(crate) fn check_fmap(
    c12: &Mat<f64>,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
) -> Result<(usize, usize)> {
    let (k1, k2) = (c12.nrows(), c12.ncols());
    check_k(basis1, k1, "source")?;
    check_k(basis2, k2, "target")?;
    check_c12(c12, k1, k2)?;
    Ok((k1, k2))
}

/// Row-major n × k buffer of a dense matrix.
pub(crate) fn to_rows(m: &Mat<f64>) -> Vec<f64> {
    let (n, k) = (m.nrows(), m.ncols());
    let mut out = Vec::with_capacity(n * k);
    for i in 0..n {
        for j in 0..k {
            out.push(m[(i, j)]);
        }
    }
    out
}

/// Nearest neighbours of `queries` (n × k, row-major) among `points` (m × k, row-major),
/// exact, via the projection crate's nearest-vertex search.
pub(crate) fn nearest(
    points: Vec<f64>,
    k: usize,
    queries: &[f64],
    faces: &[[u32; 3]],
) -> Result<Vec<u32>> {
    let emb = EmbeddedMesh::new(faces, points, k)?;
    let proj = Projector::new(&emb, &ProjectOptions::default());
    Ok(proj.nearest_vertices(queries)?.0)
}

/// Adjoint recovery (eq. 2.4 restricted to vertices, the vertex-to-vertex variant of §2.2.3),
/// the same map as `noniso_spectral::fmap::FunctionalMap::to_vertex_map` but searched with the
/// projection crate's exact nearest-vertex engine:
/// vertex i of M1 goes to the vertex j of M2 minimizing ‖(Ψ1)_i C12 − (Ψ2)_j‖ in R^k2.
pub fn vertex_map_adjoint(
    c12: &Mat<f64>,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    target: &TriMesh,
) -> Result<VertexMap> {
    let (k1, k2) = check_fmap(c12, basis1, basis2)?;
    let psi1 = Mat::from_fn(basis1.n_vertices(), k1, |i, j| basis1.evecs[(i, j)]);
    let q = &psi1 * c12;
    let targets = nearest(rows_of(basis2, k2), k2, &to_rows(&q), target.faces())?;
    Ok(VertexMap { targets })
}

/// Original recovery of Ovsjanikov et al. 2012 (eq. 2.6; `FunctionalMap::to_vertex_map_obcs`
/// with the projection crate's nearest-vertex engine), in the orthonormal-basis form the
/// thesis uses to relate it to eq. 2.4 (Ψ⁺ replaced by Ψᵀ, §2.1.3): vertex i of M1 goes to the
/// vertex j of M2 minimizing ‖(Ψ1)_i − (Ψ2 C12ᵀ)_j‖ in R^k1.
pub fn vertex_map_obcs12(
    c12: &Mat<f64>,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    target: &TriMesh,
) -> Result<VertexMap> {
    let (k1, k2) = check_fmap(c12, basis1, basis2)?;
    let psi2 = Mat::from_fn(basis2.n_vertices(), k2, |i, j| basis2.evecs[(i, j)]);
    let pts = &psi2 * c12.transpose();
    let targets = nearest(to_rows(&pts), k1, &rows_of(basis1, k1), target.faces())?;
    Ok(VertexMap { targets })
}

/// WKS columns followed by landmark wave-kernel-map columns (the descriptors of §2.3.1).
pub fn landmark_descriptors(
    basis: &LaplaceBasis,
    landmarks: &[usize],
    opts: &noniso_spectral::descriptors::WksOptions,
) -> Mat<f64> {
    let a = noniso_spectral::descriptors::wks(basis, opts);
    let b = noniso_spectral::descriptors::landmark_wkm(basis, landmarks, opts);
    Mat::from_fn(a.nrows(), a.ncols() + b.ncols(), |i, j| {
        if j < a.ncols() {
            a[(i, j)]
        } else {
            b[(i, j - a.ncols())]
        }
    })
}

/// A functional map C12 (basis1.k() × basis2.k()) from corresponding landmarks (source vertex,
/// target vertex), estimated from WKS + landmark WKM descriptors by descriptor preservation and
/// Laplacian commutativity (thesis §2.3.1, pyFM's default weights).
///
/// # Errors
/// `Shape` for a landmark outside its mesh; estimation errors from the spectral crate.
pub fn functional_map_from_landmarks(
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    landmarks: &[(u32, u32)],
) -> Result<Mat<f64>> {
    if let Some(&(a, b)) = landmarks
        .iter()
        .find(|&&(a, b)| a as usize >= basis1.n_vertices() || b as usize >= basis2.n_vertices())
    {
        return Err(RefineError::Shape(format!(
            "landmark ({a}, {b}) outside the meshes ({} and {} vertices)",
            basis1.n_vertices(),
            basis2.n_vertices()
        )));
    }
    let wo = noniso_spectral::descriptors::WksOptions::default();
    let l1: Vec<usize> = landmarks.iter().map(|p| p.0 as usize).collect();
    let l2: Vec<usize> = landmarks.iter().map(|p| p.1 as usize).collect();
    let d1 = landmark_descriptors(basis1, &l1, &wo);
    let d2 = landmark_descriptors(basis2, &l2, &wo);
    let fm = noniso_spectral::fmap::estimate_from_descriptors(
        basis1,
        basis2,
        d1.as_ref(),
        d2.as_ref(),
        &noniso_spectral::fmap::FmapEstimateOptions::default(),
    )?;
    Ok(fm.c12)
}

/// The original pipeline of Ovsjanikov et al. 2012: OBCS12 recovery (eq. 2.6) alternated
/// `iterations` times with the orthonormal (Procrustes) update of the square C12.
pub fn obcs12_icp(
    c12: &Mat<f64>,
    basis1: &LaplaceBasis,
    basis2: &LaplaceBasis,
    target: &TriMesh,
    iterations: usize,
) -> Result<VertexMap> {
    let k = c12.nrows();
    if c12.ncols() != k {
        return Err(RefineError::Shape(format!(
            "OBCS12 ICP needs a square functional map, got {}×{}",
            c12.nrows(),
            c12.ncols()
        )));
    }
    let mut map = vertex_map_obcs12(c12, basis1, basis2, target)?;
    for _ in 0..iterations {
        let c = functional_map_from_vertex_map(&map, target, basis1, basis2, k, k)?;
        let c = crate::dnd::orthonormalize(&c)?;
        map = vertex_map_obcs12(&c, basis1, basis2, target)?;
    }
    Ok(map)
}
