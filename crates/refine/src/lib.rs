//! # noniso-refine
//!
//! Refinement of maps between non-isometric shapes: the map-level methods of the thesis
//! "Non Isometric Shape Correspondence" (D. Ezuz), on one shared layer:
//! - [`problem`]: [`Shape`] (a connected mesh at unit area with its basis), [`PairProblem`]
//!   (source and target, checked once) and [`Init`] (landmarks, a pointwise map, a functional
//!   map, or automatic);
//! - [`history`]: the per-iteration [`Progress`] record and its callback;
//! - [`error`]: [`RefineError`], typed variants with fields;
//! - [`dnd`]: deblurring of functional maps into precise maps and denoising of pointwise maps
//!   (chapter 2, Ezuz & Ben-Chen 2017), with its ICP and ZoomOut loops and the bidirectional
//!   consistency variant;
//! - [`rhm`]: reversible harmonic maps (chapter 3, Ezuz, Solomon & Ben-Chen 2019): geodesic
//!   Dirichlet and reversibility energies in R^8 embeddings, half-quadratic splitting, block
//!   coordinate descent;
//! - [`elastic`]: elastic correspondence (chapter 4, Ezuz, Heeren, Azencot, Rumpf & Ben-Chen
//!   2019): thin-shell membrane and cosine bending energies of a deformation projected onto
//!   the target, alternating exact projections in R^6 and L-BFGS steps.
//!
//! The functional-map conversions, the two nearest-neighbour recoveries, the Procrustes step
//! and the ICP / ZoomOut loops live once in `noniso_spectral::fmap`; DND plugs its precise
//! recovery into those loops.
//!
//! ```
//! use noniso_mesh::{PointwiseMap, fixtures};
//! use noniso_refine::{PairProblem, dnd};
//! use noniso_spectral::EigenOptions;
//! let pair = fixtures::sphere_pair(3, 12, 24);
//! let p = PairProblem::from_meshes(&pair.source, &pair.target, 40, &EigenOptions::default()).unwrap();
//! // Denoise the ground truth rounded to vertices (k1 = 40, k2 = 30): a precise map.
//! let noisy = PointwiseMap::Vertex(pair.ground_truth.to_vertex_map(&pair.target));
//! let r = dnd::denoise(&p, &noisy, &dnd::DndOptions::default().with_k(40, 30)).unwrap();
//! assert_eq!(r.map.points.len(), pair.source.n_vertices());
//! ```

pub mod dnd;
pub mod elastic;
pub mod error;
pub mod history;
pub mod problem;
pub mod rhm;

pub use dnd::{DndInfo, DndOptions, DndResult, Recovery, deblur, denoise};
pub use error::{RefineError, Result, Side};
pub use history::{Progress, ProgressFn};
pub use problem::{Init, PairProblem, Shape};
