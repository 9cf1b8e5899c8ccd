//! Batches: one pipeline run per pair of a collection, resumable, shardable and parallel.
//!
//! - Outputs, per pair `NAME` (`source__target`): `maps/NAME.map` (precise map text, or a
//!   vertex map when the chain ends in one; in the files' ids) and `reports/NAME.json`, both
//!   written atomically, the report last: a pair is complete exactly when its report says
//!   `"status": "ok"` and its map exists. A rerun skips complete pairs and redoes the others
//!   (killed, half-written or failed ones; a killed write leaves at most a hidden temporary
//!   file, which is removed).
//! - A failure of one pair is recorded in its report and in the table; the others go on.
//! - Each mesh is loaded and its basis computed once per run, however many pairs use it.
//! - `Shard { index: I, count: N }` keeps the pairs at positions p with p mod N = I − 1 of the
//!   list, so N shards together cover every pair exactly once.
//! - The table `results.csv` / `results.json` lists every pair of the list (that this shard
//!   owns) with its status, timings and, with ground truth, the evaluation columns; with
//!   ground truth a cumulative-error plot of all rows is written too. [`merge`] joins the
//!   tables of several shards.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use noniso_eval::{
    Curve, EvalInputs, EvalOptions, GroundTruth, MapPoints, PlotOptions, Series, evaluate,
    read_vts, write_curves_png, write_curves_svg,
};
use noniso_mesh::io::{atomic_write, loaded};
use noniso_mesh::{LoadOptions, LoadedMesh};
use noniso_refine::{Init, PairProblem, Shape, Side};
use serde::{Deserialize, Serialize};

use crate::error::{MatchError, Result};
use crate::options::MatchOptions;
use crate::pipeline::{MatchReport, run};
use crate::stage::Stage;

/// One pair of a batch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PairSpec {
    /// Source mesh file.
    pub source: PathBuf,
    /// Target mesh file.
    pub target: PathBuf,
    /// Initial map M1 → M2 (vertex or precise map file), if given.
    pub init: Option<PathBuf>,
    /// Landmark file, if given.
    pub landmarks: Option<PathBuf>,
}

impl PairSpec {
    /// `source__target` from the file stems: the name of the pair's outputs.
    pub fn name(&self) -> String {
        format!("{}__{}", stem(&self.source), stem(&self.target))
    }
}

fn stem(p: &Path) -> String {
    p.file_stem().map_or_else(
        || p.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

/// Reads a pair list: one pair per line, `source,target[,init][,landmarks]` separated by
/// commas or tabs; `#` starts a comment; a first line starting with `source` is a header.
/// Relative paths are relative to the list's folder; an empty field is absent.
///
/// # Errors
/// `PairList` naming the line of a row with fewer than two or more than four fields.
pub fn read_pair_list(path: &Path) -> Result<Vec<PairSpec>> {
    let text = std::fs::read_to_string(path).map_err(|e| MatchError::io(path, e))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.split('#').next().unwrap_or("").trim();
        if t.is_empty() || (out.is_empty() && t.to_ascii_lowercase().starts_with("source")) {
            continue;
        }
        let f: Vec<&str> = t.split([',', '\t']).map(str::trim).collect();
        if f.len() < 2 || f.len() > 4 || f[0].is_empty() || f[1].is_empty() {
            return Err(MatchError::PairList {
                path: path.to_path_buf(),
                line: i + 1,
                message: format!(
                    "expected `source,target[,init][,landmarks]`, found {} field(s): {t:?}",
                    f.len()
                ),
            });
        }
        let abs = |s: &str| -> Option<PathBuf> {
            (!s.is_empty()).then(|| {
                let p = Path::new(s);
                if p.is_absolute() {
                    p.to_path_buf()
                } else {
                    base.join(p)
                }
            })
        };
        out.push(PairSpec {
            source: abs(f[0]).expect("checked non-empty"),
            target: abs(f[1]).expect("checked non-empty"),
            init: f.get(2).and_then(|s| abs(s)),
            landmarks: f.get(3).and_then(|s| abs(s)),
        });
    }
    Ok(out)
}

/// Mesh files of a folder (by extension: off, obj, ply, gltf, glb), sorted.
///
/// # Errors
/// `Io` when the folder cannot be read.
pub fn mesh_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| MatchError::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| {
                ["off", "obj", "ply", "gltf", "glb"]
                    .contains(&e.to_string_lossy().to_ascii_lowercase().as_str())
            })
        })
        .collect();
    v.sort();
    Ok(v)
}

/// Every ordered pair (a, b), a ≠ b, of the meshes of a folder.
///
/// # Errors
/// As [`mesh_files`].
pub fn all_pairs(dir: &Path) -> Result<Vec<PairSpec>> {
    let m = mesh_files(dir)?;
    let mut out = Vec::new();
    for a in &m {
        for b in &m {
            if a != b {
                out.push(PairSpec {
                    source: a.clone(),
                    target: b.clone(),
                    init: None,
                    landmarks: None,
                });
            }
        }
    }
    Ok(out)
}

/// The pairs of a benchmark's `test_pairs.txt` (shape names, tab-separated), the meshes being
/// `mesh_dir/NAME.off`.
///
/// # Errors
/// Reading errors; `PairList` when a mesh does not exist.
pub fn test_pairs(file: &Path, mesh_dir: &Path) -> Result<Vec<PairSpec>> {
    let names = noniso_eval::read_test_pairs(file)?;
    names
        .into_iter()
        .enumerate()
        .map(|(i, (a, b))| {
            let (s, t) = (
                mesh_dir.join(format!("{a}.off")),
                mesh_dir.join(format!("{b}.off")),
            );
            for p in [&s, &t] {
                if !p.exists() {
                    return Err(MatchError::PairList {
                        path: file.to_path_buf(),
                        line: i + 1,
                        message: format!("{} does not exist (is --mesh-dir right?)", p.display()),
                    });
                }
            }
            Ok(PairSpec {
                source: s,
                target: t,
                init: None,
                landmarks: None,
            })
        })
        .collect()
}

/// One shard of N: the pairs at list positions p with p mod N = I − 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based index I.
    pub index: usize,
    /// Number of shards N.
    pub count: usize,
}

impl Shard {
    /// Parses `I/N`.
    ///
    /// # Errors
    /// `Shard` unless 1 ≤ I ≤ N.
    pub fn parse(spec: &str) -> Result<Self> {
        let bad = || MatchError::Shard {
            spec: spec.to_string(),
        };
        let (i, n) = spec.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index == 0 || count == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// The pairs this shard owns, in list order.
    pub fn select<T: Clone>(&self, items: &[T]) -> Vec<T> {
        items
            .iter()
            .enumerate()
            .filter(|(p, _)| p % self.count == self.index - 1)
            .map(|(_, x)| x.clone())
            .collect()
    }
}

/// Ground truth of a batch: `DIR/NAME.vts` per mesh (1-based rows, the benchmark layout;
/// `NAME.sym.vts` for the symmetric ground truth when present).
#[derive(Debug, Clone)]
pub struct GroundTruthDir(pub PathBuf);

/// Options of [`run_batch`].
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct BatchOptions {
    /// The chain.
    pub methods: Vec<Stage>,
    /// The pipeline's options.
    pub matching: MatchOptions,
    /// Pairs run at the same time. Default 1. Each of the J pairs runs on its own thread pool
    /// of ⌈C / J⌉ threads (C = the current rayon pool's threads), so the pairs do not compete
    /// for one pool.
    pub jobs: usize,
    /// Ground truth for the evaluation columns.
    pub ground_truth: Option<GroundTruthDir>,
    /// Repair the meshes (see `noniso_mesh::LoadOptions`).
    pub repair: bool,
    /// Init and landmark files are 1-based.
    pub one_based: bool,
    /// Write vertex maps even when the chain ends in a precise map.
    pub vertex_maps: bool,
}

impl BatchOptions {
    /// A batch running `methods` with the default options.
    pub fn new(methods: Vec<Stage>) -> Self {
        Self {
            methods,
            matching: MatchOptions::default(),
            jobs: 1,
            ground_truth: None,
            repair: false,
            one_based: false,
            vertex_maps: false,
        }
    }
}

/// The evaluation columns of a pair.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct PairEvaluation {
    /// Mean geodesic error (÷ √area).
    pub geodesic_error_mean: f64,
    /// Mean symmetry-aware geodesic error.
    pub geodesic_error_sym_mean: Option<f64>,
    /// Ground-truth rows.
    pub n_rows: usize,
    /// Fractions of the cumulative geodesic-error curve (thresholds of
    /// `noniso_eval::GeodesicErrorOptions`).
    pub curve: Vec<f64>,
    /// The thresholds of `curve`.
    pub thresholds: Vec<f64>,
    /// Median conformal distortion.
    pub conformal_distortion_median: f64,
    /// Fraction of the target area touched by image points.
    pub coverage: f64,
    /// Image area ratio.
    pub image_area_ratio: f64,
    /// Fraction of the target area within one mean edge length of the image triangles
    /// (`noniso_eval::surface_coverage`, resolution-independent); 0 in tables written
    /// before it existed.
    #[serde(default)]
    pub surface_coverage: f64,
}

/// One row of the results table (and the per-pair report).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PairResult {
    /// `source__target`.
    pub name: String,
    /// Source mesh file.
    pub source: String,
    /// Target mesh file.
    pub target: String,
    /// `ok` or `failed` (or `pending` in a table for pairs not run yet).
    pub status: String,
    /// The error of a failed pair.
    pub error: Option<String>,
    /// The map written (relative to the batch folder).
    pub map: Option<String>,
    /// Vertices of the source and target meshes.
    pub source_vertices: usize,
    /// See `source_vertices`.
    pub target_vertices: usize,
    /// Wall time of the pair (pipeline and evaluation, bases excluded when cached), seconds.
    pub seconds: f64,
    /// The evaluation, with ground truth.
    pub evaluation: Option<PairEvaluation>,
}

/// What a batch run did.
#[derive(Debug, Clone, Serialize)]
pub struct BatchSummary {
    /// Pairs this shard owns.
    pub pairs: usize,
    /// Pairs run now.
    pub ran: usize,
    /// Pairs skipped because complete.
    pub skipped: usize,
    /// Pairs that failed now.
    pub failed: usize,
    /// Meshes whose basis was computed.
    pub bases_computed: usize,
    /// Wall time, seconds.
    pub seconds: f64,
    /// The table.
    pub rows: Vec<PairResult>,
}

/// A finished pair, for progress output.
#[derive(Debug, Clone)]
pub struct BatchEvent<'a> {
    /// Pairs finished so far (run or skipped).
    pub done: usize,
    /// Pairs in the shard.
    pub total: usize,
    /// The pair's row.
    pub result: &'a PairResult,
    /// Skipped as complete.
    pub skipped: bool,
}

/// The shared per-mesh cache of a run: each mesh loaded and its basis computed once.
struct ShapeCache {
    repair: bool,
    k: usize,
    eigen: noniso_spectral::EigenOptions,
    #[allow(clippy::type_complexity)]
    cells: Mutex<HashMap<PathBuf, Arc<OnceLock<std::result::Result<Prepared, String>>>>>,
    computed: Mutex<usize>,
}

#[derive(Clone)]
struct Prepared {
    loaded: Arc<LoadedMesh>,
    shape: Arc<Shape>,
}

impl ShapeCache {
    fn get(&self, path: &Path, side: Side) -> std::result::Result<Prepared, String> {
        let key = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        let cell = {
            let mut m = self.cells.lock().expect("cache lock");
            Arc::clone(m.entry(key).or_default())
        };
        cell.get_or_init(|| {
            let l = LoadedMesh::read(path, &LoadOptions::repairing(self.repair))
                .map_err(|e| e.to_string())?;
            let c = l.mesh().n_components();
            if c > 1 {
                return Err(format!(
                    "{}: the mesh has {c} connected components (repair keeps the largest)",
                    path.display()
                ));
            }
            let s = Shape::new(l.mesh(), self.k, &self.eigen, side).map_err(|e| e.to_string())?;
            *self.computed.lock().expect("count lock") += 1;
            Ok(Prepared {
                loaded: Arc::new(l),
                shape: Arc::new(s),
            })
        })
        .clone()
    }
}

fn map_path(out: &Path, name: &str) -> PathBuf {
    out.join("maps").join(format!("{name}.map"))
}

fn report_path(out: &Path, name: &str) -> PathBuf {
    out.join("reports").join(format!("{name}.json"))
}

/// The pair's stored result when it is complete (report says ok and the map exists).
fn completed(out: &Path, name: &str) -> Option<PairResult> {
    let text = std::fs::read_to_string(report_path(out, name)).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let r: PairResult = serde_json::from_value(v.get("result")?.clone()).ok()?;
    (r.status == "ok" && map_path(out, name).exists()).then_some(r)
}

/// Removes leftover temporary files of killed writes (`.NAME.PID.tmp`) in `dir`.
fn clean_temporaries(dir: &Path) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if n.starts_with('.') && n.ends_with(".tmp") {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// Runs the batch into `out` (see the module docs), calling `progress` after every pair.
///
/// # Errors
/// `Io` when the output folder cannot be made or the table cannot be written; a pair's own
/// failure is not an error of the batch.
pub fn run_batch(
    pairs: &[PairSpec],
    out: &Path,
    opts: &BatchOptions,
    progress: &(dyn Fn(&BatchEvent<'_>) + Sync),
) -> Result<BatchSummary> {
    let t0 = Instant::now();
    for d in [out.to_path_buf(), out.join("maps"), out.join("reports")] {
        std::fs::create_dir_all(&d).map_err(|e| MatchError::io(&d, e))?;
        clean_temporaries(&d);
    }
    let automatic = pairs
        .iter()
        .any(|p| p.init.is_none() && p.landmarks.is_none());
    let cache = ShapeCache {
        repair: opts.repair,
        k: opts.matching.basis_size(automatic),
        eigen: opts.matching.eigen.clone(),
        cells: Mutex::new(HashMap::new()),
        computed: Mutex::new(0),
    };
    let next = Mutex::new(0usize);
    let done = Mutex::new(0usize);
    let rows: Mutex<Vec<Option<(PairResult, bool)>>> = Mutex::new(vec![None; pairs.len()]);
    let jobs = opts.jobs.max(1);
    let threads_per_job = rayon::current_num_threads().div_ceil(jobs).max(1);
    let worker = || {
        let pool = if jobs > 1 {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads_per_job)
                .build()
                .ok()
        } else {
            None
        };
        loop {
            let i = {
                let mut n = next.lock().expect("queue lock");
                if *n >= pairs.len() {
                    break;
                }
                *n += 1;
                *n - 1
            };
            let spec = &pairs[i];
            let name = spec.name();
            let (row, skipped) = match completed(out, &name) {
                Some(r) => (r, true),
                None => {
                    let job = || run_one(spec, &name, out, opts, &cache);
                    let row = match &pool {
                        Some(p) => p.install(job),
                        None => job(),
                    };
                    (row, false)
                }
            };
            let d = {
                let mut d = done.lock().expect("count lock");
                *d += 1;
                *d
            };
            progress(&BatchEvent {
                done: d,
                total: pairs.len(),
                result: &row,
                skipped,
            });
            rows.lock().expect("rows lock")[i] = Some((row, skipped));
        }
    };
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(worker);
        }
    });
    let rows: Vec<(PairResult, bool)> = rows
        .into_inner()
        .expect("rows lock")
        .into_iter()
        .map(|r| r.expect("every pair ran"))
        .collect();
    let summary = BatchSummary {
        pairs: pairs.len(),
        ran: rows.iter().filter(|r| !r.1).count(),
        skipped: rows.iter().filter(|r| r.1).count(),
        failed: rows.iter().filter(|r| r.0.status != "ok").count(),
        bases_computed: *cache.computed.lock().expect("count lock"),
        seconds: t0.elapsed().as_secs_f64(),
        rows: rows.into_iter().map(|r| r.0).collect(),
    };
    write_table(out, &summary.rows)?;
    Ok(summary)
}

fn run_one(
    spec: &PairSpec,
    name: &str,
    out: &Path,
    opts: &BatchOptions,
    cache: &ShapeCache,
) -> PairResult {
    let t = Instant::now();
    let mut row = PairResult {
        name: name.to_string(),
        source: spec.source.display().to_string(),
        target: spec.target.display().to_string(),
        status: "failed".into(),
        error: None,
        map: None,
        source_vertices: 0,
        target_vertices: 0,
        seconds: 0.0,
        evaluation: None,
    };
    let mut report: Option<MatchReport> = None;
    let res = (|| -> std::result::Result<(), String> {
        let s = cache.get(&spec.source, Side::Source)?;
        let g = cache.get(&spec.target, Side::Target)?;
        row.source_vertices = s.loaded.mesh().n_vertices();
        row.target_vertices = g.loaded.mesh().n_vertices();
        let init = if let Some(l) = &spec.landmarks {
            Init::Landmarks(
                loaded::read_landmarks_between(l, opts.one_based, &s.loaded, &g.loaded)
                    .map_err(|e| e.to_string())?,
            )
        } else if let Some(m) = &spec.init {
            Init::map(
                loaded::read_map_between(m, &s.loaded, &g.loaded, opts.one_based)
                    .map_err(|e| e.to_string())?,
            )
        } else {
            Init::Automatic
        };
        let p = PairProblem::new(Arc::clone(&s.shape), Arc::clone(&g.shape));
        let r = run(&p, &init, &opts.methods, &opts.matching, &mut |_| {})
            .map_err(|e| e.to_string())?;
        let mp = map_path(out, name);
        loaded::write_map_between(&mp, &r.map12, &s.loaded, &g.loaded, opts.vertex_maps)
            .map_err(|e| e.to_string())?;
        row.map = Some(format!("maps/{name}.map"));
        if let Some(gt) = &opts.ground_truth {
            row.evaluation = Some(evaluate_pair(spec, &r.map12, &s.loaded, &g.loaded, gt)?);
        }
        report = Some(r.report);
        Ok(())
    })();
    match res {
        Ok(()) => row.status = "ok".into(),
        Err(e) => row.error = Some(e),
    }
    row.seconds = t.elapsed().as_secs_f64();
    let doc = serde_json::json!({ "result": row, "match": report });
    let text = serde_json::to_string_pretty(&doc).unwrap_or_default();
    if let Err(e) = atomic_write(&report_path(out, name), text.as_bytes()) {
        row.status = "failed".into();
        row.error = Some(e.to_string());
    }
    row
}

fn evaluate_pair(
    spec: &PairSpec,
    map: &noniso_mesh::PointwiseMap,
    s: &LoadedMesh,
    g: &LoadedMesh,
    gt: &GroundTruthDir,
) -> std::result::Result<PairEvaluation, String> {
    let vts = |mesh: &Path,
               suffix: &str,
               lm: &LoadedMesh|
     -> std::result::Result<Option<Vec<u32>>, String> {
        let p = gt.0.join(format!("{}{suffix}", stem(mesh)));
        if !p.exists() {
            return Ok(None);
        }
        let rows = read_vts(&p, Some(lm.file_vertices())).map_err(|e| e.to_string())?;
        rows.into_iter()
            .map(|v| lm.vertex_in(v).map_err(|e| format!("{}: {e}", p.display())))
            .collect::<std::result::Result<Vec<u32>, String>>()
            .map(Some)
    };
    let a = vts(&spec.source, ".vts", s)?.ok_or_else(|| {
        format!(
            "no ground truth {}/{}.vts",
            gt.0.display(),
            stem(&spec.source)
        )
    })?;
    let b = vts(&spec.target, ".vts", g)?.ok_or_else(|| {
        format!(
            "no ground truth {}/{}.vts",
            gt.0.display(),
            stem(&spec.target)
        )
    })?;
    let mut truth = GroundTruth::sparse(a, b).map_err(|e| e.to_string())?;
    if let Some(sym) = vts(&spec.target, ".sym.vts", g)? {
        truth = truth.with_symmetric(sym).map_err(|e| e.to_string())?;
    }
    let (sm, tm) = (s.mesh(), g.mesh());
    let inputs = EvalInputs {
        ground_truth: Some(&truth),
        ..Default::default()
    };
    let eo = EvalOptions::default();
    let r = evaluate(
        sm,
        tm,
        &MapPoints::from_precise(&map.to_precise(tm)),
        &inputs,
        &eo,
    )
    .map_err(|e| e.to_string())?;
    let ge = r.geodesic_error.ok_or("no geodesic error")?;
    Ok(PairEvaluation {
        geodesic_error_mean: ge.mean,
        geodesic_error_sym_mean: ge.sym_mean,
        n_rows: ge.n_rows,
        curve: ge.curve.fractions.clone(),
        thresholds: ge.curve.thresholds.clone(),
        conformal_distortion_median: r.conformal_distortion.median,
        coverage: r.coverage,
        image_area_ratio: r.image_area_ratio,
        surface_coverage: r.surface_coverage,
    })
}

/// Writes `results.csv`, `results.json` and, when rows have evaluations, the pooled
/// cumulative-error plot `cumulative_error.svg` / `.png` (rows weighted by their ground-truth
/// row counts).
///
/// # Errors
/// `Io` / plotting errors.
pub fn write_table(out: &Path, rows: &[PairResult]) -> Result<()> {
    let mut csv = String::from(
        "name,source,target,status,seconds,source_vertices,target_vertices,geodesic_error.mean,geodesic_error.sym_mean,conformal_distortion.median,coverage,image_area_ratio,map,error,surface_coverage\n",
    );
    let num = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.6}"));
    let quote = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    for r in rows {
        let e = r.evaluation.as_ref();
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.3},{},{},{},{},{},{},{},{},{},{}",
            quote(&r.name),
            quote(&r.source),
            quote(&r.target),
            r.status,
            r.seconds,
            r.source_vertices,
            r.target_vertices,
            num(e.map(|e| e.geodesic_error_mean)),
            num(e.and_then(|e| e.geodesic_error_sym_mean)),
            num(e.map(|e| e.conformal_distortion_median)),
            num(e.map(|e| e.coverage)),
            num(e.map(|e| e.image_area_ratio)),
            r.map.as_deref().unwrap_or(""),
            r.error.as_deref().map(quote).unwrap_or_default(),
            num(e.map(|e| e.surface_coverage)),
        );
    }
    atomic_write(&out.join("results.csv"), csv.as_bytes())?;
    let ok: Vec<&PairResult> = rows.iter().filter(|r| r.status == "ok").collect();
    let evals: Vec<&PairEvaluation> = ok.iter().filter_map(|r| r.evaluation.as_ref()).collect();
    let pooled = pooled_curve(&evals);
    let mean = |f: &dyn Fn(&PairEvaluation) -> Option<f64>| -> Option<f64> {
        let v: Vec<f64> = evals.iter().filter_map(|e| f(e)).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let doc = serde_json::json!({
        "pairs": rows.len(),
        "ok": ok.len(),
        "failed": rows.iter().filter(|r| r.status == "failed").count(),
        "pending": rows.iter().filter(|r| r.status == "pending").count(),
        "geodesic_error": {
            "mean": mean(&|e| Some(e.geodesic_error_mean)),
            "sym_mean": mean(&|e| e.geodesic_error_sym_mean),
            "note": "means over pairs of the per-pair means",
        },
        "conformal_distortion": {"median": mean(&|e| Some(e.conformal_distortion_median)), "note": "mean over pairs of the per-pair medians"},
        "coverage": mean(&|e| Some(e.coverage)),
        "surface_coverage": mean(&|e| Some(e.surface_coverage)),
        "timings": {"total_s": rows.iter().map(|r| r.seconds).sum::<f64>()},
        "rows": rows,
    });
    atomic_write(
        &out.join("results.json"),
        serde_json::to_string_pretty(&doc)
            .unwrap_or_default()
            .as_bytes(),
    )?;
    if let Some(c) = pooled {
        let mut po =
            PlotOptions::titled("Cumulative geodesic error", "geodesic error / sqrt(area)");
        po.percent = true;
        let s = [Series::new(format!("{} pairs", evals.len()), c)];
        write_curves_svg(out.join("cumulative_error.svg"), &s, &po)?;
        write_curves_png(out.join("cumulative_error.png"), &s, &po)?;
    }
    Ok(())
}

/// The cumulative curve of all rows of all pairs: per threshold, the row-weighted mean of the
/// pairs' fractions.
fn pooled_curve(evals: &[&PairEvaluation]) -> Option<Curve> {
    let curves: Vec<Curve> = evals
        .iter()
        .map(|e| Curve {
            thresholds: e.thresholds.clone(),
            fractions: e.curve.clone(),
        })
        .collect();
    let weighted: Vec<(usize, &Curve)> = evals.iter().map(|e| e.n_rows).zip(&curves).collect();
    Curve::pooled(&weighted)
}

/// Joins the tables (`results.json`) of several batch folders (e.g. the shards of one
/// collection) into `out`: one row per pair name, later folders filling pairs the earlier
/// ones lack or did not complete.
///
/// # Errors
/// `Io` / `Format` naming the folder whose table is missing or malformed.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<PairResult>> {
    let mut rows: Vec<PairResult> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    for d in dirs {
        let p = d.join("results.json");
        let text = std::fs::read_to_string(&p).map_err(|e| MatchError::io(&p, e))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| MatchError::Format {
            path: p.clone(),
            message: e.to_string(),
        })?;
        let list: Vec<PairResult> =
            serde_json::from_value(v["rows"].clone()).map_err(|e| MatchError::Format {
                path: p.clone(),
                message: format!("rows: {e}"),
            })?;
        for mut r in list {
            if let Some(m) = &r.map {
                r.map = Some(d.join(m).display().to_string());
            }
            match index.get(&r.name) {
                Some(&i) if rows[i].status == "ok" => {}
                Some(&i) => rows[i] = r,
                None => {
                    index.insert(r.name.clone(), rows.len());
                    rows.push(r);
                }
            }
        }
    }
    std::fs::create_dir_all(out).map_err(|e| MatchError::io(out, e))?;
    write_table(out, &rows)?;
    Ok(rows)
}
