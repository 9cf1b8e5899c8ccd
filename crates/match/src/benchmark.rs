//! A benchmark pair (a dataset pair with its sparse ground truth) prepared for the pipeline:
//! the [`PairProblem`] of its unit-area shapes, and the target's geodesic distance fields from
//! the ground-truth rows, computed once and shared by every map evaluated on the pair. The
//! suite, the benches and the reproductions evaluate through it.

use std::path::Path;

use noniso_eval::{
    Dataset, EvalInputs, EvalOptions, EvalReport, MapPoints, Pair, TargetDistances, evaluate,
};
use noniso_mesh::PointwiseMap;
use noniso_refine::{Init, PairProblem};
use noniso_spectral::FunctionalMap;

use crate::error::Result;
use crate::options::MatchOptions;
use crate::pipeline::prepare;

/// A dataset pair, its prepared problem and its evaluation fields.
#[derive(Debug)]
pub struct BenchmarkPair {
    /// Meshes (in their own units) and ground truth, as read.
    pub pair: Pair,
    /// The unit-area shapes with their bases.
    pub problem: PairProblem,
    /// Geodesic distance fields on the target from every true target vertex.
    pub fields: TargetDistances,
    /// Seconds spent on the bases.
    pub basis_s: f64,
}

impl BenchmarkPair {
    /// Loads the pair (`source` → `target`) of `dataset` under `root` and prepares it with
    /// `k` eigenpairs per shape.
    ///
    /// # Errors
    /// Reading errors of the dataset; `Disconnected` or eigensolver errors.
    pub fn load(
        root: impl AsRef<Path>,
        dataset: Dataset,
        source: &str,
        target: &str,
        k: usize,
    ) -> Result<Self> {
        let pair = Pair::load(root, dataset, source, target)?;
        Self::prepare(pair, k)
    }

    /// Prepares a loaded pair with `k` eigenpairs per shape.
    ///
    /// # Errors
    /// As [`BenchmarkPair::load`].
    pub fn prepare(pair: Pair, k: usize) -> Result<Self> {
        let o = MatchOptions {
            basis_k: Some(k),
            ..Default::default()
        };
        let (problem, basis_s) = prepare(&pair.source, &pair.target, &Init::Automatic, &o)?;
        let fields = TargetDistances::for_ground_truth(&pair.target, &pair.ground_truth);
        Ok(Self {
            pair,
            problem,
            fields,
            basis_s,
        })
    }

    /// Every measure of `map` (M1 → M2) against the ground truth, with the shared fields.
    ///
    /// # Errors
    /// When the map does not fit the pair.
    pub fn evaluate(&self, map: &PointwiseMap) -> Result<EvalReport> {
        self.evaluate_with(map, None)
    }

    /// [`BenchmarkPair::evaluate`] with the reverse map M2 → M1 for reversibility.
    ///
    /// # Errors
    /// When a map does not fit the pair.
    pub fn evaluate_with(
        &self,
        map: &PointwiseMap,
        reverse: Option<&PointwiseMap>,
    ) -> Result<EvalReport> {
        let (s, t) = (&self.pair.source, &self.pair.target);
        let rev = reverse.map(|r| MapPoints::from_precise(&r.to_precise(s)));
        let inputs = EvalInputs {
            ground_truth: Some(&self.pair.ground_truth),
            distances: Some(&self.fields),
            reverse: rev.as_ref(),
            ..Default::default()
        };
        Ok(evaluate(
            s,
            t,
            &MapPoints::from_precise(&map.to_precise(t)),
            &inputs,
            &EvalOptions::default(),
        )?)
    }

    /// The dense extension of the ground truth ([`noniso_eval::GroundTruth::dense_extension`])
    /// as a vertex map.
    pub fn dense_ground_truth(&self) -> PointwiseMap {
        PointwiseMap::Vertex(self.pair.ground_truth.dense_extension(&self.pair.source))
    }

    /// C12 (k1 × k2) of the dense ground truth.
    ///
    /// # Errors
    /// `Refine`/`Spectral` when k exceeds the bases.
    pub fn ground_truth_fmap(&self, k1: usize, k2: usize) -> Result<FunctionalMap> {
        self.problem.check_k(k1, k2)?;
        Ok(FunctionalMap::from_pointwise(
            self.problem.basis1(),
            self.problem.basis2(),
            &self.dense_ground_truth(),
            self.problem.target().mesh(),
            k1,
            k2,
        )?)
    }

    /// A published map of this pair (`method` under the dataset's `maps/`), rows without a
    /// match sent to target vertex 0 (the convention of the reproductions; the published BIM
    /// and WKSini maps have none).
    ///
    /// # Errors
    /// Reading errors.
    pub fn published_map(&self, method: &str) -> Result<PointwiseMap> {
        let rows = self.pair.load_map_rows(method)?;
        Ok(PointwiseMap::Vertex(noniso_mesh::VertexMap {
            targets: rows.iter().map(|r| r.unwrap_or(0)).collect(),
        }))
    }

    /// The published map of `method` target → source (`B_A.map`), with the convention of
    /// [`BenchmarkPair::published_map`].
    ///
    /// # Errors
    /// Reading errors (a missing file among them).
    pub fn published_reverse_map(&self, method: &str) -> Result<PointwiseMap> {
        let rows = self.pair.load_reverse_map_rows(method)?;
        Ok(PointwiseMap::Vertex(noniso_mesh::VertexMap {
            targets: rows.iter().map(|r| r.unwrap_or(0)).collect(),
        }))
    }
}
