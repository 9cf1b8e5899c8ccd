//! # noniso-gw
//!
//! The metric alignment layer of GWCNN (thesis ch. 5, Ezuz, Solomon, Kim & Ben-Chen 2017):
//! Sinkhorn projection and entropic Gromov–Wasserstein (Solomon et al. 2016, Alg. C.1), the
//! gradient of a loss of the plan with respect to the target metric D0 by implicit
//! differentiation (App. C), the "shapes to images" preprocessing of §5.2.2 and Siamese metric
//! learning with the hinge loss (5.3). The CNN classifier of §5.3 is in `noniso-gwcnn`.
//!
//! ## Conventions
//! * A fuzzy map Γ is `n0 × n` (target grid × source shape) and is a *density* w.r.t. μ0 ⊗ μ:
//!   `Γ μ = 1`, `Γᵀ μ0 = 1` (§5.2.2). POT's coupling is π = \[μ0\] Γ \[μ\] ([`GwResult::coupling`]).
//! * Σμ0 = Σμ is required (both 1 in the pipeline); distances are max-normalized.
//! * α is the α of Alg. C.1; the η = 1 iteration equals POT's
//!   `entropic_gromov_wasserstein(..., loss_fun="square_loss", epsilon=4α, solver="PGD")`.
//! * `GwGradient::d_d0` treats the entries of D0 as independent; `d_d0_sym` = ∇ + ∇ᵀ is the
//!   derivative for symmetric perturbations (App. C.4, "add the transposed matrix").
//!
//! ## Example
//! ```
//! use faer::Mat;
//! use noniso_gw::{GwOptions, GwProblem, entropic_gw_taped};
//!
//! // Two small metric spaces: 6 points on a line and the same points reversed.
//! let n = 6;
//! let d0 = Mat::from_fn(n, n, |i, j| (i as f64 - j as f64).abs() / 5.0);
//! let d = Mat::from_fn(n, n, |i, j| ((i * i) as f64 - (j * j) as f64).abs() / 25.0);
//! let mu = vec![1.0 / n as f64; n];
//! let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu, &mu).unwrap();
//! let (res, tape) = entropic_gw_taped(&p, None, &GwOptions::with(0.02, 10)).unwrap();
//! assert!(res.info.all_projections_converged);
//! // Gradient of L(Γ) = Γ_00 w.r.t. D0.
//! let mut dl = Mat::zeros(n, n);
//! dl[(0, 0)] = 1.0;
//! let g = tape.backward(dl.as_ref()).unwrap();
//! assert_eq!(g.d_d0.nrows(), n);
//! ```

pub mod dense;
pub mod error;
pub mod features;
pub mod gradient;
pub mod grid;
pub mod gw;
mod kernels;
pub mod layer;
pub mod shapes;
pub mod siamese;
pub mod sinkhorn;

pub use dense::ColMat;
pub use error::{GwError, Result};
pub use features::{
    Feature, FeatureOptions, shape_features, shape_features_with, standardize_features,
    vertex_conformal_factor, vertex_features, vertex_wks_first,
};
pub use gradient::{BackwardInfo, GwGradient};
pub use grid::{GridOptions, distorted_grid_points, grid_metric};
pub use gw::{
    GwInfo, GwIteration, GwOptions, GwProblem, GwResult, GwStart, GwTape, entropic_gw,
    entropic_gw_taped, entropic_gw_with_progress,
};
pub use layer::{LayerInput, LayerOptions, LayerOutput, MetricAlignmentLayer, WarmState};
pub use shapes::{
    SampledShape, SamplingOptions, euclidean_distances, knn_geodesic_distances, max_normalize,
    mesh_vertex_shape, point_cloud_shape, sample_shape,
};
pub use siamese::{
    SiameseHistory, SiameseOptions, hinge_loss, siamese_loss, train_siamese,
    train_siamese_with_progress,
};
pub use sinkhorn::{
    SinkhornInfo, SinkhornOptions, SinkhornResult, sinkhorn_projection, sinkhorn_projection_plain,
};
