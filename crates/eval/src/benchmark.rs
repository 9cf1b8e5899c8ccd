//! Evaluation of the published maps of a dataset's test pairs (the comparison of thesis §3.4
//! and §4.5 against BIM, BCICP, PMF, ...): per method, the geodesic error pooled over all
//! ground-truth rows of all pairs, with distortion and coverage averaged over pairs.

use std::path::Path;

use serde::Serialize;

use crate::curve::{Curve, finite_mean, median};
use crate::dataset::{Dataset, DatasetPaths, Pair};
use crate::error::Result;
use crate::geodesic_error::TargetDistances;
use crate::plot::{Series, Table};
use crate::readers::read_test_pairs;
use crate::report::{EvalInputs, EvalOptions, evaluate};

/// Results of one method over the evaluated pairs.
#[derive(Debug, Clone, Serialize)]
pub struct MethodSummary {
    /// Method (map directory) name.
    pub method: String,
    /// Pairs evaluated (those with a map of this method).
    pub pairs: usize,
    /// Geodesic error statistics pooled over all rows of all pairs.
    pub geodesic_error: PooledError,
    /// Mean over pairs of the per-pair mean conformal distortion.
    pub conformal_distortion_mean: f64,
    /// Median over pairs of the per-pair median conformal distortion (+inf when most faces
    /// of most pairs collapse, as for vertex maps with low coverage).
    pub conformal_distortion_median: f64,
    /// Mean over pairs of the per-pair mean area distortion.
    pub area_distortion_mean: f64,
    /// Mean over pairs of the coverage.
    pub coverage: f64,
    /// Mean over pairs of the segmentation compatibility (non-symmetric labels), when present.
    pub segmentation_compatibility: Option<f64>,
    /// Unmatched source vertices over all pairs.
    pub unmatched: usize,
}

/// Pooled geodesic error.
#[derive(Debug, Clone, Serialize)]
pub struct PooledError {
    /// Mean over all matched rows.
    pub mean: f64,
    /// Mean of the symmetry-aware error over all matched rows.
    pub sym_mean: Option<f64>,
    /// Cumulative curve over all rows.
    pub curve: Curve,
    /// Cumulative curve of the symmetry-aware error.
    pub sym_curve: Option<Curve>,
}

/// Evaluates every published map of the first `max_pairs` test pairs of `dataset` (all pairs
/// when `None`). Methods are reported in name order.
pub fn benchmark_published_maps(
    root: impl AsRef<Path>,
    dataset: Dataset,
    max_pairs: Option<usize>,
    opts: &EvalOptions,
) -> Result<Vec<MethodSummary>> {
    let root = root.as_ref();
    let paths = DatasetPaths::new(root, dataset);
    let pairs = read_test_pairs(paths.test_pairs())?;
    let n = max_pairs.unwrap_or(pairs.len()).min(pairs.len());
    benchmark_pairs(root, dataset, &pairs[..n], None, opts)
}

/// Evaluates the published maps of the given pairs (all methods, or only `methods`), sharing
/// one set of FMM distance fields per pair across methods. `progress` is called after each
/// pair with (pairs done, pairs total).
pub fn benchmark_pairs(
    root: &Path,
    dataset: Dataset,
    pairs: &[(String, String)],
    methods: Option<&[&str]>,
    opts: &EvalOptions,
) -> Result<Vec<MethodSummary>> {
    benchmark_pairs_with_progress(root, dataset, pairs, methods, opts, &mut |_, _| {})
}

/// [`benchmark_pairs`] with a progress callback (pairs done, pairs total).
pub fn benchmark_pairs_with_progress(
    root: &Path,
    dataset: Dataset,
    pairs: &[(String, String)],
    methods: Option<&[&str]>,
    opts: &EvalOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<MethodSummary>> {
    struct Acc {
        rows: Vec<f64>,
        sym: Vec<f64>,
        has_sym: bool,
        conf: Vec<f64>,
        conf_med: Vec<f64>,
        area: Vec<f64>,
        cov: Vec<f64>,
        seg: Vec<f64>,
        unmatched: usize,
        pairs: usize,
    }
    let mut acc: std::collections::BTreeMap<String, Acc> = Default::default();
    for (done, (a, b)) in pairs.iter().enumerate() {
        let pair = Pair::load(root, dataset, a, b)?;
        let seg = pair.segmentations(false)?;
        let fields = TargetDistances::for_ground_truth(&pair.target, &pair.ground_truth);
        for method in pair.map_methods() {
            if methods.is_some_and(|m| !m.contains(&method.as_str())) {
                continue;
            }
            let map = pair.load_map(&method)?;
            let inputs = EvalInputs {
                ground_truth: Some(&pair.ground_truth),
                segmentation: seg.as_ref().map(|(x, y)| (x.as_slice(), y.as_slice())),
                distances: Some(&fields),
                ..Default::default()
            };
            let r = evaluate(&pair.source, &pair.target, &map, &inputs, opts)?;
            let e = acc.entry(method).or_insert_with(|| Acc {
                rows: Vec::new(),
                sym: Vec::new(),
                has_sym: true,
                conf: Vec::new(),
                conf_med: Vec::new(),
                area: Vec::new(),
                cov: Vec::new(),
                seg: Vec::new(),
                unmatched: 0,
                pairs: 0,
            });
            let g = r.geodesic_error.expect("ground truth was given");
            e.rows.extend(&g.per_row);
            match g.per_row_sym {
                Some(s) => e.sym.extend(s),
                None => e.has_sym = false,
            }
            e.conf.push(r.conformal_distortion.mean);
            e.conf_med.push(r.conformal_distortion.median);
            e.area.push(r.area_distortion.mean);
            e.cov.push(r.coverage);
            if let Some(s) = r.segmentation_compatibility {
                e.seg.push(s);
            }
            e.unmatched += r.info.n_unmatched;
            e.pairs += 1;
        }
        progress(done + 1, pairs.len());
    }
    let th = opts.geodesic.thresholds();
    Ok(acc
        .into_iter()
        .map(|(method, e)| MethodSummary {
            method,
            pairs: e.pairs,
            geodesic_error: PooledError {
                mean: finite_mean(&e.rows),
                sym_mean: e.has_sym.then(|| finite_mean(&e.sym)),
                curve: Curve::cumulative(&e.rows, &th),
                sym_curve: e.has_sym.then(|| Curve::cumulative(&e.sym, &th)),
            },
            conformal_distortion_mean: finite_mean(&e.conf),
            conformal_distortion_median: median(&e.conf_med),
            area_distortion_mean: finite_mean(&e.area),
            coverage: finite_mean(&e.cov),
            segmentation_compatibility: (!e.seg.is_empty()).then(|| finite_mean(&e.seg)),
            unmatched: e.unmatched,
        })
        .collect())
}

/// The curves of the summaries as plot series (`symmetric` picks the symmetry-aware curves
/// where available).
pub fn summary_series(summaries: &[MethodSummary], symmetric: bool) -> Vec<Series> {
    summaries
        .iter()
        .map(|s| {
            let c = if symmetric {
                s.geodesic_error
                    .sym_curve
                    .clone()
                    .unwrap_or_else(|| s.geodesic_error.curve.clone())
            } else {
                s.geodesic_error.curve.clone()
            };
            Series::new(s.method.clone(), c)
        })
        .collect()
}

/// A table of the summaries (one row per method).
pub fn methods_table(summaries: &[MethodSummary]) -> Table {
    let f = |x: f64| format!("{x:.4}");
    Table {
        headers: [
            "method",
            "pairs",
            "geodesic_error.mean",
            "geodesic_error.sym_mean",
            "conformal_distortion.median",
            "area_distortion.mean",
            "coverage",
            "segmentation_compatibility",
            "unmatched",
        ]
        .map(String::from)
        .to_vec(),
        rows: summaries
            .iter()
            .map(|s| {
                vec![
                    s.method.clone(),
                    s.pairs.to_string(),
                    f(s.geodesic_error.mean),
                    s.geodesic_error.sym_mean.map_or("-".into(), f),
                    f(s.conformal_distortion_median),
                    f(s.area_distortion_mean),
                    f(s.coverage),
                    s.segmentation_compatibility.map_or("-".into(), f),
                    s.unmatched.to_string(),
                ]
            })
            .collect(),
    }
}
