//! # noniso-match
//!
//! The correspondence pipeline every entry point of noniso calls (the `noniso match` and
//! `noniso batch` commands, the demo, the xtask suite, benchmarks and reproductions):
//! - [`pipeline`]: [`prepare`] a pair once (unit-area shapes with their bases), [`run`] a chain
//!   of methods ([`Stage`]: ZoomOut, DND, ICP) from an [`Init`](noniso_refine::Init), get every stage's map and a
//!   serializable [`MatchReport`];
//! - [`options`]: [`MatchOptions`], the paper defaults of every method in one place;
//! - [`batch`]: [`batch::run_batch`] over a pair list, resumable (`maps/`, `reports/`), sharded
//!   ([`batch::Shard`]), parallel, each mesh's basis computed once; results table and plot;
//!   [`batch::merge`] for shards;
//! - [`benchmark`]: [`BenchmarkPair`], a dataset pair prepared once with its ground truth's
//!   distance fields, which the suite, the benches and the reproductions evaluate through.
//!
//! ```
//! use noniso_match::{MatchOptions, Stage, prepare, run};
//! use noniso_mesh::fixtures;
//! use noniso_refine::Init;
//! let pair = fixtures::sphere_pair(3, 12, 24);
//! let mut opts = MatchOptions::default();
//! opts.k = 30;
//! opts.dnd = opts.dnd.with_k(30, 30);
//! // Landmarks: four source vertices with their true images.
//! let lm: Vec<(u32, u32)> = [0u32, 100, 300, 500]
//!     .iter()
//!     .map(|&v| (v, pair.ground_truth.points[v as usize].nearest_corner_vertex(&pair.target)))
//!     .collect();
//! let init = Init::Landmarks(lm);
//! let (p, _) = prepare(&pair.source, &pair.target, &init, &opts).unwrap();
//! let chain = Stage::parse_chain("zoomout,dnd").unwrap();
//! let r = run(&p, &init, &chain, &opts, &mut |_| {}).unwrap();
//! assert_eq!(r.map12.len(), pair.source.n_vertices());
//! assert_eq!(r.report.stages.len(), 2);
//! ```

pub mod batch;
pub mod benchmark;
pub mod error;
pub mod options;
pub mod pipeline;
pub mod stage;

pub use benchmark::BenchmarkPair;
pub use error::{MatchError, Result};
pub use options::MatchOptions;
pub use pipeline::{
    ElasticStageReport, InitReport, MatchReport, MatchResult, RhmStageReport, StageReport, Timings,
    prepare, run,
};
pub use stage::Stage;
