//! The descriptor-only initialization used when nothing else is given (`noniso match` without
//! landmarks or a map): WKS descriptors (Aubry et al. 2011) on both shapes, and a square C12
//! estimated by descriptor preservation, Laplacian commutativity, descriptor-operator
//! commutativity (Nogneng & Ovsjanikov 2017) and the orientation-preserving term of Ren et al.
//! 2018, which tells a map from its mirror image (an intrinsic symmetry preserves every WKS
//! value but reverses orientation). This is the construction of the published
//! "WKSini_direct" initial maps of the BCICP benchmark (their weights are not published with
//! the maps; ours are pyFM's plus a measured orientation weight).

use faer::Mat;
use noniso_mesh::TriMesh;

use super::estimate::{FmapEstimateOptions, estimate_from_descriptors_on_meshes};
use super::map::FunctionalMap;
use crate::basis::LaplaceBasis;
use crate::descriptors::{WksOptions, wks};
use crate::error::{Result, SpectralError};

/// Options of [`estimate_automatic`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct AutoFmapOptions {
    /// Size k of the square C12 estimated. Default 20 (a usual ZoomOut start; ZoomOut grows
    /// it afterwards).
    pub k: usize,
    /// Eigenpairs the WKS is computed from (at most the basis size). Default 100.
    pub descriptor_k: usize,
    /// WKS energies and variance. Default 100 energies, variance 7 (Aubry et al. 2011).
    pub wks: WksOptions,
    /// Keep every `stride`-th WKS column as a descriptor. Default 1 (all 100).
    pub stride: usize,
    /// Weights of the estimation energy. Defaults: descriptor preservation 1e-1, Laplacian
    /// commutativity 1e-3 and descriptor commutativity 1 (pyFM's `fit` defaults), the latter
    /// on every 5th of the 100 descriptors, and the orientation term at 1e-1. Measured by
    /// `cargo xtask repro auto-start --dataset faust --pairs 206 --variants 2,3,6` on all 206
    /// FAUST 5k test pairs (mean error after ZoomOut): 0.0608 with these weights, 0.0661 at
    /// orientation 3e-2 on every 5th descriptor, 0.0658 at 3e-2 on all 100 (a 12-pair
    /// selection had preferred the latter; it did not hold on all the pairs), and the start
    /// is 3.7× cheaper than on all 100. On TOSCA's inter-class pairs no weighting gets below
    /// 0.64 (all 95 pairs: 0.6655 / 0.6624 / 0.6485): give landmarks or an initial map there.
    pub estimate: FmapEstimateOptions,
}

impl Default for AutoFmapOptions {
    fn default() -> Self {
        let estimate = FmapEstimateOptions {
            orient_mu: 1e-1,
            descr_comm_mu: 1.0,
            descr_comm_stride: 5,
            ..Default::default()
        };
        Self {
            k: 20,
            descriptor_k: 100,
            wks: WksOptions::default(),
            stride: 1,
            estimate,
        }
    }
}

/// A square C12 (k × k) from intrinsic descriptors only (see the module docs).
///
/// # Errors
/// `TooManyEigenpairs` when a basis has fewer than k functions; `Shape` when a mesh does not
/// fit its basis; estimation errors.
pub fn estimate_automatic(
    b1: &LaplaceBasis,
    b2: &LaplaceBasis,
    m1: &TriMesh,
    m2: &TriMesh,
    opts: &AutoFmapOptions,
) -> Result<FunctionalMap> {
    let k = opts.k;
    for b in [b1, b2] {
        if k == 0 || k > b.k() {
            return Err(SpectralError::TooManyEigenpairs {
                requested: k,
                dim: b.k(),
            });
        }
    }
    let stride = opts.stride.max(1);
    let descriptors = |b: &LaplaceBasis| -> Mat<f64> {
        let kd = opts.descriptor_k.clamp(2, b.k());
        let w = wks(&b.truncate(kd), &opts.wks);
        let cols: Vec<usize> = (0..w.ncols()).step_by(stride).collect();
        Mat::from_fn(w.nrows(), cols.len(), |i, j| w[(i, cols[j])])
    };
    let (f1, f2) = (descriptors(b1), descriptors(b2));
    estimate_from_descriptors_on_meshes(
        &b1.truncate(k),
        &b2.truncate(k),
        m1,
        m2,
        f1.as_ref(),
        f2.as_ref(),
        &opts.estimate,
    )
}
