//! # noniso-gw
//!
//! The metric alignment layer of GWCNN (thesis ch. 5, Ezuz, Solomon, Kim & Ben-Chen 2017):
//! Sinkhorn projection and entropic Gromov–Wasserstein (Solomon et al. 2016, Alg. C.1), the
//! gradient of a loss of the plan with respect to the target metric D0 by implicit
//! differentiation (App. C), the "shapes to images" preprocessing of §5.2.2 and Siamese metric
//! learning with the hinge loss (5.3).

pub mod dense;
pub mod error;
pub mod sinkhorn;

pub use dense::ColMat;
pub use error::{GwError, Result};
pub use sinkhorn::{
    SinkhornInfo, SinkhornOptions, SinkhornResult, sinkhorn_projection, sinkhorn_projection_plain,
};
pub mod gradient;
pub mod gw;

pub use gradient::{BackwardInfo, GwGradient};
pub use gw::{
    GwInfo, GwIteration, GwOptions, GwProblem, GwResult, GwStart, GwTape, entropic_gw,
    entropic_gw_taped,
};
pub mod grid;
pub use grid::{GridOptions, distorted_grid_points, grid_metric};
pub mod features;
pub mod shapes;
pub use features::{shape_features, standardize_features, vertex_conformal_factor};
pub use shapes::{
    SampledShape, SamplingOptions, knn_geodesic_distances, mesh_vertex_shape, point_cloud_shape,
    sample_shape,
};
pub mod layer;
pub mod siamese;
pub use layer::{LayerInput, LayerOptions, LayerOutput, MetricAlignmentLayer, WarmState};
pub use siamese::{SiameseHistory, SiameseOptions, hinge_loss, siamese_loss, train_siamese};
