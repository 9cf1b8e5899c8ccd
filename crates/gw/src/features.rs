//! Intrinsic per-point features of §5.2.2: Gaussian curvature and the conformal factor of
//! Ben-Chen & Gotsman (2008), at mesh vertices and interpolated to sampled points; plus the
//! zero-mean / unit-variance normalization over a training set.
//!
//! Conformal factor: the φ whose conformal metric change e^{2φ}g turns the Gaussian curvature
//! into the uniform one with the same total (Gauss–Bonnet). With integrated curvatures
//! K̃ dÃ = (K − Δφ) dA and the weak PSD Laplacian W ≈ −∫Δ, the discrete equation is
//! **W φ = K_target − K**, where K are the angle defects and K_target,i = (Σ_c K) A_i / A_c
//! per connected component c (A_i the lumped vertex area). W is singular (constants per
//! component): we pin one vertex per component, solve by sparse Cholesky, and shift φ to zero
//! area-weighted mean per component. φ < 0 where the surface is more curved than average.
//!
//! Wave Kernel Signature: the first entry (lowest log-energy) of the WKS of Aubry et al. 2011
//! with `noniso-spectral`'s parameterization (unit-area scaling, 100 energies, variance 7),
//! from the first [`FeatureOptions::wks_eigenpairs`] Laplace–Beltrami eigenpairs.

use faer::Mat;
use faer::Side;
use faer::linalg::solvers::Solve;
use noniso_mesh::TriMesh;
use noniso_mesh::geometry::{vertex_angle_defects, vertex_gaussian_curvature};
use noniso_mesh::operators::{cotan_laplacian, sparse_from_triplets};

use crate::error::{GwError, Result};
use crate::shapes::SampledShape;

/// Connected components of the mesh vertices through faces.
fn vertex_components(mesh: &TriMesh) -> (Vec<usize>, usize) {
    let n = mesh.n_vertices();
    let mut comp = vec![usize::MAX; n];
    let mut c = 0;
    for s in 0..n {
        if comp[s] != usize::MAX {
            continue;
        }
        comp[s] = c;
        let mut stack = vec![s];
        while let Some(v) = stack.pop() {
            for &w in mesh.vertex_neighbors().of(v) {
                let w = w as usize;
                if comp[w] == usize::MAX {
                    comp[w] = c;
                    stack.push(w);
                }
            }
        }
        c += 1;
    }
    (comp, c)
}

/// Per-vertex conformal factor φ (module docs): W φ = K_target − K, zero area-weighted mean per
/// component.
///
/// # Errors
/// [`GwError::Factorization`] if the pinned Laplacian is not positive definite (e.g. a mesh
/// with zero-area faces).
pub fn vertex_conformal_factor(mesh: &TriMesh) -> Result<Vec<f64>> {
    let n = mesh.n_vertices();
    let k = vertex_angle_defects(mesh);
    let a = mesh.vertex_dual_areas();
    let (comp, nc) = vertex_components(mesh);
    let mut ktot = vec![0.0; nc];
    let mut atot = vec![0.0; nc];
    for v in 0..n {
        ktot[comp[v]] += k[v];
        atot[comp[v]] += a[v];
    }
    let rhs: Vec<f64> = (0..n)
        .map(|v| ktot[comp[v]] * a[v] / atot[comp[v]] - k[v])
        .collect();
    // Pin the first vertex of every component.
    let mut pinned = vec![false; n];
    let mut seen = vec![false; nc];
    for v in 0..n {
        if !seen[comp[v]] {
            seen[comp[v]] = true;
            pinned[v] = true;
        }
    }
    let mut idx = vec![usize::MAX; n];
    let mut m = 0;
    for v in 0..n {
        if !pinned[v] {
            idx[v] = m;
            m += 1;
        }
    }
    let mut phi = vec![0.0; n];
    if m > 0 {
        let w = cotan_laplacian(mesh);
        let wr = w.as_ref();
        let cp = wr.symbolic().col_ptr();
        let ri = wr.symbolic().row_idx();
        let val = wr.val();
        let mut trip = Vec::with_capacity(val.len());
        for j in 0..n {
            if pinned[j] {
                continue;
            }
            for p in cp[j]..cp[j + 1] {
                let i = ri[p];
                if !pinned[i] {
                    trip.push((idx[i], idx[j], val[p]));
                }
            }
        }
        let wm = sparse_from_triplets(m, m, &trip);
        let llt = wm
            .sp_cholesky(Side::Lower)
            .map_err(|e| GwError::Factorization {
                what: "conformal factor Poisson system (pinned cotan Laplacian)",
                reason: format!("{e:?}"),
            })?;
        let mut b = Mat::<f64>::zeros(m, 1);
        for v in 0..n {
            if !pinned[v] {
                b[(idx[v], 0)] = rhs[v];
            }
        }
        let x = llt.solve(&b);
        for v in 0..n {
            if !pinned[v] {
                phi[v] = x[(idx[v], 0)];
            }
        }
    }
    // Zero area-weighted mean per component.
    let mut mean = vec![0.0; nc];
    for v in 0..n {
        mean[comp[v]] += a[v] * phi[v];
    }
    for v in 0..n {
        phi[v] -= mean[comp[v]] / atot[comp[v]];
    }
    if phi.iter().any(|x| !x.is_finite()) {
        return Err(GwError::Factorization {
            what: "conformal factor Poisson system (pinned cotan Laplacian)",
            reason: "non-finite solution".into(),
        });
    }
    Ok(phi)
}

/// The intrinsic per-point features of §5.4: Gaussian curvature (GC), conformal factor (CF)
/// and the first WKS entry (WKS).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Feature {
    /// Angle defect / lumped area.
    GaussianCurvature,
    /// Ben-Chen & Gotsman's conformal factor ([`vertex_conformal_factor`]).
    ConformalFactor,
    /// First entry of the Wave Kernel Signature ([`vertex_wks_first`]).
    Wks,
}

impl Feature {
    /// Short name used in files and tables: "gc", "cf", "wks".
    pub fn name(self) -> &'static str {
        match self {
            Self::GaussianCurvature => "gc",
            Self::ConformalFactor => "cf",
            Self::Wks => "wks",
        }
    }
    /// Parses "gc", "cf" or "wks" (case-insensitive).
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "gc" => Some(Self::GaussianCurvature),
            "cf" => Some(Self::ConformalFactor),
            "wks" => Some(Self::Wks),
            _ => None,
        }
    }
}

/// Which features to compute, in order (columns of the feature matrix).
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct FeatureOptions {
    /// Feature columns. Default GC, CF, WKS (§5.4, Table 5.3's first row).
    pub features: Vec<Feature>,
    /// Laplace–Beltrami eigenpairs used by the WKS. Default 100.
    pub wks_eigenpairs: usize,
}

impl Default for FeatureOptions {
    fn default() -> Self {
        Self {
            features: vec![
                Feature::GaussianCurvature,
                Feature::ConformalFactor,
                Feature::Wks,
            ],
            wks_eigenpairs: 100,
        }
    }
}

/// First entry (lowest energy) of the Wave Kernel Signature at every vertex, from the first
/// `k` eigenpairs (k is clamped to #V − 1).
///
/// # Errors
/// [`GwError::Spectral`] if the eigenproblem fails (e.g. a degenerate mesh).
pub fn vertex_wks_first(mesh: &TriMesh, k: usize) -> Result<Vec<f64>> {
    use noniso_spectral::descriptors::{WksOptions, wks};
    use noniso_spectral::{EigenOptions, LaplaceBasis};
    let k = k.clamp(2, mesh.n_vertices().saturating_sub(1).max(2));
    let (basis, _) = LaplaceBasis::compute(mesh, k, &EigenOptions::default())?;
    let w = wks(&basis, &WksOptions::default());
    Ok((0..mesh.n_vertices()).map(|v| w[(v, 0)]).collect())
}

/// Per-vertex values of the requested features (one Vec per feature).
///
/// # Errors
/// As [`vertex_conformal_factor`] and [`vertex_wks_first`].
pub fn vertex_features(mesh: &TriMesh, o: &FeatureOptions) -> Result<Vec<Vec<f64>>> {
    o.features
        .iter()
        .map(|f| match f {
            Feature::GaussianCurvature => Ok(vertex_gaussian_curvature(mesh)),
            Feature::ConformalFactor => vertex_conformal_factor(mesh),
            Feature::Wks => vertex_wks_first(mesh, o.wks_eigenpairs),
        })
        .collect()
}

/// The requested features per sampled point (n × #features), linearly interpolated from the
/// vertices with the samples' barycentric coordinates.
///
/// # Errors
/// As [`vertex_features`].
pub fn shape_features_with(
    mesh: &TriMesh,
    shape: &SampledShape,
    o: &FeatureOptions,
) -> Result<Mat<f64>> {
    let per_vertex = vertex_features(mesh, o)?;
    Ok(Mat::from_fn(
        shape.points.len(),
        per_vertex.len(),
        |i, c| shape.points[i].interpolate(mesh, &per_vertex[c]),
    ))
}

/// Gaussian curvature and conformal factor per sampled point (n × 2): column 0 GC, column 1
/// CF ([`shape_features_with`] with those two features; the WKS is omitted here because it
/// needs an eigen-decomposition).
///
/// # Errors
/// As [`vertex_conformal_factor`].
pub fn shape_features(mesh: &TriMesh, shape: &SampledShape) -> Result<Mat<f64>> {
    shape_features_with(
        mesh,
        shape,
        &FeatureOptions {
            features: vec![Feature::GaussianCurvature, Feature::ConformalFactor],
            ..FeatureOptions::default()
        },
    )
}

/// Per-column mean and standard deviation over all rows of all `features` (the training set),
/// and applies (x − mean)/std in place (§5.2.2: "normalized to have zero mean and unit variance
/// on the training set"). Returns (means, stds) to normalize test data the same way.
pub fn standardize_features(features: &mut [Mat<f64>]) -> (Vec<f64>, Vec<f64>) {
    let k = features.first().map_or(0, |f| f.ncols());
    let mut mean = vec![0.0; k];
    let mut cnt = 0.0;
    for f in features.iter() {
        for c in 0..k {
            for i in 0..f.nrows() {
                mean[c] += f[(i, c)];
            }
        }
        cnt += f.nrows() as f64;
    }
    mean.iter_mut().for_each(|m| *m /= cnt.max(1.0));
    let mut var = vec![0.0; k];
    for f in features.iter() {
        for c in 0..k {
            for i in 0..f.nrows() {
                var[c] += (f[(i, c)] - mean[c]).powi(2);
            }
        }
    }
    let std: Vec<f64> = var
        .iter()
        .map(|v| {
            let s = (v / cnt.max(1.0)).sqrt();
            if s > 0.0 { s } else { 1.0 }
        })
        .collect();
    for f in features.iter_mut() {
        for c in 0..k {
            for i in 0..f.nrows() {
                f[(i, c)] = (f[(i, c)] - mean[c]) / std[c];
            }
        }
    }
    (mean, std)
}
