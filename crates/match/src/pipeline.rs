//! The pair pipeline, written once for the CLI, the demo, the suite, the benches and the
//! reproductions: [`prepare`] a pair (unit-area shapes with their bases), then [`run`] a chain
//! of methods from an [`Init`], and get every stage's map and a serializable report.
//!
//! A chain carries a state: the current pointwise map and/or functional map.
//! - The start: automatic and landmark initializations give a k0 × k0 C12; a given functional
//!   map is taken as it is; a given pointwise map is the current map.
//! - `zoomout`: from the current C12 (or the k0 × k0 C12 of the current map) up to k, with the
//!   published recovery; gives C12 (k × k) and a vertex map.
//! - `icp`: ICP at the size of the current C12 (k0 without one); gives C12 and a vertex map.
//! - `dnd`: denoises the current pointwise map into a precise map with DND's k1 × k2 (Fig. 2.3:
//!   60 × 50), or deblurs the current C12 when there is no pointwise map yet.
//! - `rhm`: reversible harmonic maps (thesis ch. 3), joint in both directions: it starts from
//!   chain's current map and its nearest-neighbour inverse (or its functional map), or, as the
//!   first stage, from the initialization itself (landmarks: the geodesic Voronoi start of
//!   §3.3.2), and leaves a precise map in each direction; the reverse chain continues from
//!   RHM's map M2 → M1.
//! - `elastic`: elastic correspondence (thesis ch. 4), joint in both directions: from the
//!   chain's current map and the reverse map of a joint stage before it (`zoomout,rhm,elastic`),
//!   or the one given with `--map/--reverse` when it is the first stage, else the current
//!   map's nearest-neighbour inverse; it leaves a precise map in each direction.

use std::sync::Arc;
use std::time::Instant;

use noniso_mesh::{PointwiseMap, TriMesh};
use noniso_refine::dnd::{self, DndResult};
use noniso_refine::elastic::{self, ElasticStart, Model};
use noniso_refine::history::forward_steps;
use noniso_refine::rhm::{self, RhmOutput};
use noniso_refine::{Init, PairProblem, ProgressFn, Shape, Side};
use noniso_spectral::FunctionalMap;
use noniso_spectral::fmap::{
    IcpOptions, RefineResult, RefineStep, VertexRecoverer, icp_with, zoomout_with,
};
use serde::Serialize;

use crate::error::{MatchError, Result};
use crate::options::MatchOptions;
use crate::stage::Stage;

/// Prepares a pair: both meshes scaled to unit area with the eigenpairs the chain needs.
///
/// # Errors
/// `Disconnected` for a mesh with several components; eigensolver errors.
pub fn prepare(
    source: &TriMesh,
    target: &TriMesh,
    init: &Init,
    opts: &MatchOptions,
) -> Result<(PairProblem, f64)> {
    let t = Instant::now();
    let k = opts.basis_size(matches!(init, Init::Automatic));
    let s = Shape::new(source, k, &opts.eigen, Side::Source)?;
    let g = Shape::new(target, k, &opts.eigen, Side::Target)?;
    Ok((
        PairProblem::new(Arc::new(s), Arc::new(g)),
        t.elapsed().as_secs_f64(),
    ))
}

/// How a chain started.
#[derive(Debug, Clone, Serialize)]
pub struct InitReport {
    /// `automatic`, `landmarks`, `pointwise` or `functional`; `rhm` for a reverse chain that
    /// starts at the joint `rhm` stage.
    pub kind: &'static str,
    /// Size of the starting C12 (None for a pointwise start).
    pub k: Option<usize>,
    /// Seconds spent building the start.
    pub seconds: f64,
}

/// What one stage did.
#[derive(Debug, Clone, Serialize)]
pub struct StageReport {
    /// The method.
    pub method: Stage,
    /// What its input was: `fmap` (a functional map), `map` (a pointwise map).
    pub input: &'static str,
    /// `vertex` or `precise`: the kind of map it produced.
    pub output: &'static str,
    /// Recovery used (`obcs`, `adjoint`, `precise`).
    pub recovery: &'static str,
    /// Size k1 × k2 of its final functional map.
    pub k1: usize,
    /// See `k1`.
    pub k2: usize,
    /// Recoveries performed.
    pub recoveries: usize,
    /// Objective of the first recovery.
    pub energy_first: f64,
    /// Objective of the last recovery.
    pub energy_last: f64,
    /// Rows whose image changed in the last recovery.
    pub changed_last: usize,
    /// Mean faces solved per query of the last projection (precise recoveries).
    pub faces_examined_mean: Option<f64>,
    /// RHM's alternation (stage `rhm` only; the same record in both directions).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rhm: Option<RhmStageReport>,
    /// The elastic alternation (stage `elastic` only; the same record in both directions).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub elastic: Option<ElasticStageReport>,
    /// Wall time, seconds (a joint stage counts once, in the forward chain).
    pub seconds: f64,
}

/// What RHM did (one joint run for both directions).
#[derive(Debug, Clone, Serialize)]
pub struct RhmStageReport {
    /// Iterations of Alg. 3.1.
    pub iterations: usize,
    /// Stopped at |ΔĒ| < tol (else at the iteration limit).
    pub converged: bool,
    /// Ē of (3.11) after the first and the last iteration.
    pub energy_first: f64,
    /// See `energy_first`.
    pub energy_last: f64,
    /// Seconds: both geodesic embeddings (0 when cached on the shapes), P-steps, X-steps.
    pub embedding_s: f64,
    /// See `embedding_s`.
    pub p_steps_s: f64,
    /// See `embedding_s`.
    pub x_steps_s: f64,
    /// Normalized stress of the embeddings of M1 and M2.
    pub stress_source: f64,
    /// See `stress_source`.
    pub stress_target: f64,
}

/// What the elastic alternation did (one joint run for both directions).
#[derive(Debug, Clone, Serialize)]
pub struct ElasticStageReport {
    /// `bijective` or `injective`.
    pub model: &'static str,
    /// Outer iterations of Alg. 4.1.
    pub iterations: usize,
    /// Stopped at |ΔE| ≤ tol·E after the β ramp (else at K).
    pub converged: bool,
    /// E_bij (or E_inj) after the first and the last outer iteration.
    pub energy_first: f64,
    /// See `energy_first`.
    pub energy_last: f64,
    /// Seconds in P-steps (projections in R^6).
    pub p_steps_s: f64,
    /// Seconds in V-steps (L-BFGS).
    pub v_steps_s: f64,
    /// Of `v_steps_s`, seconds evaluating the energy and its gradient.
    pub eval_s: f64,
    /// Energy and gradient evaluations.
    pub evaluations: usize,
}

/// Timings of a run, seconds.
#[derive(Debug, Clone, Serialize)]
pub struct Timings {
    /// Building the start(s).
    pub init_s: f64,
    /// All stages (both directions).
    pub stages_s: f64,
    /// The whole [`run`].
    pub total_s: f64,
}

/// The report of a [`run`].
#[derive(Debug, Clone, Serialize)]
pub struct MatchReport {
    /// The chain (`zoomout,dnd`).
    pub methods: String,
    /// Vertices of M1 and M2.
    pub source_vertices: usize,
    /// See `source_vertices`.
    pub target_vertices: usize,
    /// Eigenpairs per shape.
    pub basis_k: usize,
    /// The start of the forward chain.
    pub init: InitReport,
    /// One entry per stage, M1 → M2.
    pub stages: Vec<StageReport>,
    /// The start and stages of the reverse chain M2 → M1, when run.
    pub reverse: Option<(InitReport, Vec<StageReport>)>,
    /// Timings.
    pub timings: Timings,
}

/// Output of [`run`].
#[derive(Debug, Clone)]
pub struct MatchResult {
    /// The final map M1 → M2.
    pub map12: PointwiseMap,
    /// The functional map of the last functional stage, if any.
    pub fmap12: Option<FunctionalMap>,
    /// The map after each stage (the last is `map12`).
    pub stage_maps: Vec<PointwiseMap>,
    /// The final map M2 → M1, when [`MatchOptions::reverse`].
    pub map21: Option<PointwiseMap>,
    /// The reverse chain's map after each of its stages (empty without a reverse chain; a
    /// reverse chain started by `rhm` has the stages from `rhm` on).
    pub stage_maps21: Vec<PointwiseMap>,
    /// The report.
    pub report: MatchReport,
}

/// One direction's state and outcome.
struct Chain {
    map: Option<PointwiseMap>,
    fmap: Option<FunctionalMap>,
    stage_maps: Vec<PointwiseMap>,
    init: InitReport,
    stages: Vec<StageReport>,
}

/// Runs `stages` on the pair from `init` (and M2 → M1 with [`Init::reversed`] when
/// `opts.reverse` or the chain has the joint `rhm` stage), reporting every recovery to
/// `progress`.
///
/// # Errors
/// `InvalidChain` for an empty chain; the methods' errors (a start that does not fit the pair
/// is a `Refine` error naming the mismatch).
pub fn run(
    p: &PairProblem,
    init: &Init,
    stages: &[Stage],
    opts: &MatchOptions,
    progress: ProgressFn<'_>,
) -> Result<MatchResult> {
    let t0 = Instant::now();
    if stages.is_empty() {
        return Err(MatchError::InvalidChain {
            chain: String::new(),
            reason: "no method given",
        });
    }
    init.check(p)?;
    let joint = stages.iter().any(|s| s.is_joint());
    let q = p.reversed();
    // Without `rhm` the reverse chain runs from `Init::reversed`; with it, the reverse chain
    // starts from RHM's map M2 → M1 (the stages before it would be discarded).
    let mut rev = if opts.reverse && !joint {
        Some(start_chain(&q, &init.reversed(p)?, opts)?)
    } else {
        None
    };
    let mut fwd = start_chain(p, init, opts)?;
    for (i, &stage) in stages.iter().enumerate() {
        if stage == Stage::Rhm {
            let start = if i == 0 && !matches!(init, Init::Automatic) {
                init.clone()
            } else {
                rhm_start(&fwd)
            };
            rhm_stage(p, &start, &mut fwd, &mut rev, opts, progress)?;
        } else if stage == Stage::Elastic {
            let given21 = match init {
                Init::Pointwise { map21, .. } if i == 0 => map21.clone(),
                _ => None,
            };
            elastic_stage(p, given21, &mut fwd, &mut rev, opts, progress)?;
        } else {
            step(p, &mut fwd, stage, opts, progress)?;
            if let Some(r) = rev.as_mut() {
                step(&q, r, stage, opts, progress)?;
            }
        }
    }
    let stage_time = |c: &Chain| c.stages.iter().map(|s| s.seconds).sum::<f64>();
    let init_s = fwd.init.seconds + rev.as_ref().map_or(0.0, |r| r.init.seconds);
    let stages_s = stage_time(&fwd) + rev.as_ref().map_or(0.0, stage_time);
    let report = MatchReport {
        methods: Stage::chain_name(stages),
        source_vertices: p.source().n_vertices(),
        target_vertices: p.target().n_vertices(),
        basis_k: p.basis1().k().min(p.basis2().k()),
        init: fwd.init.clone(),
        stages: fwd.stages.clone(),
        reverse: rev.as_ref().map(|r| (r.init.clone(), r.stages.clone())),
        timings: Timings {
            init_s,
            stages_s,
            total_s: t0.elapsed().as_secs_f64(),
        },
    };
    let (map21, stage_maps21) = rev.map_or((None, Vec::new()), |r| (r.map, r.stage_maps));
    Ok(MatchResult {
        map12: fwd.map.expect("every stage leaves a map"),
        fmap12: fwd.fmap,
        stage_maps: fwd.stage_maps,
        map21,
        stage_maps21,
        report,
    })
}

/// A direction's start: the given map, the given functional map, or the k0 × k0 estimate.
fn start_chain(p: &PairProblem, init: &Init, opts: &MatchOptions) -> Result<Chain> {
    let t = Instant::now();
    let (map, fmap): (Option<PointwiseMap>, Option<FunctionalMap>) = match init {
        Init::Pointwise { map12, .. } => (Some(map12.clone()), None),
        Init::Functional { c12, .. } => (None, Some(c12.clone())),
        _ => (None, Some(init.start_fmap(p, opts.k0, &opts.auto)?)),
    };
    Ok(Chain {
        init: InitReport {
            kind: init.kind(),
            k: fmap.as_ref().map(|c| c.k1()),
            seconds: t.elapsed().as_secs_f64(),
        },
        map,
        fmap,
        stage_maps: Vec::new(),
        stages: Vec::new(),
    })
}

/// RHM's start from the forward chain's state: its pointwise map with the nearest-neighbour
/// inverse (§3.3.2: the two directions then agree; an independent reverse chain can land on
/// the mirror image of a symmetric shape), else its functional map (C21 = C12ᵀ).
fn rhm_start(fwd: &Chain) -> Init {
    match (&fwd.map, &fwd.fmap) {
        (Some(m), _) => Init::map(m.clone()),
        (None, Some(c)) => Init::fmap(c.clone()),
        (None, None) => unreachable!("a chain always has a map or a fmap"),
    }
}

fn rhm_stage(
    p: &PairProblem,
    start: &Init,
    fwd: &mut Chain,
    rev: &mut Option<Chain>,
    opts: &MatchOptions,
    progress: ProgressFn<'_>,
) -> Result<()> {
    let t = Instant::now();
    let input = if fwd.map.is_some() || matches!(start, Init::Landmarks(_)) {
        "map"
    } else {
        "fmap"
    };
    let out: RhmOutput = rhm::rhm_with_progress(p, start, &opts.rhm, progress)?;
    let r = &out.result;
    let h = &r.info.history;
    let details = RhmStageReport {
        iterations: r.info.iterations,
        converged: r.info.converged,
        energy_first: h.first().map_or(f64::NAN, |x| x.energy),
        energy_last: h.last().map_or(f64::NAN, |x| x.energy),
        embedding_s: out.embedding_s,
        p_steps_s: r.info.time_p_s,
        x_steps_s: r.info.time_x_s,
        stress_source: out.embeddings.0.stress,
        stress_target: out.embeddings.1.stress,
    };
    let report = StageReport {
        method: Stage::Rhm,
        input,
        output: "precise",
        recovery: "precise",
        k1: 0,
        k2: 0,
        recoveries: r.info.iterations,
        energy_first: details.energy_first,
        energy_last: details.energy_last,
        changed_last: 0,
        faces_examined_mean: None,
        rhm: Some(details),
        elastic: None,
        seconds: t.elapsed().as_secs_f64(),
    };
    record_joint(
        fwd,
        rev,
        report,
        PointwiseMap::Precise(r.map12.clone()),
        PointwiseMap::Precise(r.map21.clone()),
    );
    Ok(())
}

/// The elastic stage: from the forward chain's map and the reverse map of a joint stage before
/// it (or the one given with the start), else the forward map's nearest-neighbour inverse.
fn elastic_stage(
    p: &PairProblem,
    given21: Option<PointwiseMap>,
    fwd: &mut Chain,
    rev: &mut Option<Chain>,
    opts: &MatchOptions,
    progress: ProgressFn<'_>,
) -> Result<()> {
    let t = Instant::now();
    let (m1, m2) = (p.source().mesh(), p.target().mesh());
    let Some(map12) = fwd.map.clone() else {
        return Err(MatchError::InvalidChain {
            chain: "elastic".into(),
            reason: "elastic starts from a pointwise map: give --map, or put a stage before it (e.g. zoomout,rhm,elastic)",
        });
    };
    let joint_rev = rev
        .as_ref()
        .filter(|r| r.stages.last().is_some_and(|s| s.method.is_joint()))
        .and_then(|r| r.map.clone());
    let map21 = match given21.or(joint_rev) {
        Some(m) => m,
        None => PointwiseMap::Vertex(noniso_refine::problem::nearest_inverse(&map12, m1, m2)?),
    };
    let start = ElasticStart {
        p12: map12.to_precise(m2),
        p21: Some(map21.to_precise(m1)),
        v12: None,
        v21: None,
    };
    let r = elastic::elastic_with_progress(p, &start, &opts.elastic, progress)?;
    let h = &r.info.history;
    let details = ElasticStageReport {
        model: match opts.elastic.model {
            Model::Bijective => "bijective",
            Model::Injective => "injective",
        },
        iterations: r.info.iterations,
        converged: r.info.converged,
        energy_first: h.first().map_or(f64::NAN, |x| x.energy),
        energy_last: h.last().map_or(f64::NAN, |x| x.energy),
        p_steps_s: r.info.time_p_s,
        v_steps_s: r.info.time_v_s,
        eval_s: r.info.time_eval_s,
        evaluations: r.info.evaluations,
    };
    let report = StageReport {
        method: Stage::Elastic,
        input: "map",
        output: "precise",
        recovery: "precise",
        k1: 0,
        k2: 0,
        recoveries: r.info.iterations,
        energy_first: details.energy_first,
        energy_last: details.energy_last,
        changed_last: 0,
        faces_examined_mean: None,
        rhm: None,
        elastic: Some(details),
        seconds: t.elapsed().as_secs_f64(),
    };
    // The injective model leaves M2 → M1 as it was.
    let map21_out = r.map21.clone().map(PointwiseMap::Precise).unwrap_or(map21);
    record_joint(
        fwd,
        rev,
        report,
        PointwiseMap::Precise(r.map12.clone()),
        map21_out,
    );
    Ok(())
}

/// Records a joint stage (`rhm`, `elastic`) in both chains: its report (its time counts once,
/// in the forward chain) and its maps; the reverse chain starts here when there was none.
fn record_joint(
    fwd: &mut Chain,
    rev: &mut Option<Chain>,
    report: StageReport,
    map12: PointwiseMap,
    map21: PointwiseMap,
) {
    let rev = rev.get_or_insert_with(|| Chain {
        map: None,
        fmap: None,
        stage_maps: Vec::new(),
        init: InitReport {
            kind: report.method.name(),
            k: None,
            seconds: 0.0,
        },
        stages: Vec::new(),
    });
    let reverse_report = StageReport {
        seconds: 0.0,
        ..report.clone()
    };
    for (chain, map, rep) in [(fwd, map12, report), (rev, map21, reverse_report)] {
        chain.stages.push(rep);
        chain.stage_maps.push(map.clone());
        chain.map = Some(map);
        chain.fmap = None;
    }
}

fn step(
    p: &PairProblem,
    c: &mut Chain,
    stage: Stage,
    opts: &MatchOptions,
    progress: ProgressFn<'_>,
) -> Result<()> {
    let t = Instant::now();
    let input = if c.fmap.is_some() { "fmap" } else { "map" };
    let report = match stage {
        Stage::ZoomOut | Stage::Icp => {
            let start = match (&c.fmap, &c.map) {
                (Some(f), _) if stage == Stage::Icp || f.k1() == f.k2() => f.clone(),
                (Some(f), _) => f.truncated(f.k1().min(f.k2()), f.k1().min(f.k2()))?,
                (None, Some(m)) => Init::map(m.clone()).start_fmap(p, opts.k0, &opts.auto)?,
                (None, None) => unreachable!("a chain always has a map or a fmap"),
            };
            let r = run_vertex_loop(p, &start, stage, opts, t, progress)?;
            let rep = stage_report(
                stage,
                input,
                "vertex",
                recovery_name(stage, opts),
                &r.history,
                None,
                t,
            );
            c.map = Some(r.map);
            c.fmap = Some(r.fmap);
            rep
        }
        Stage::Dnd => {
            let r: DndResult = match &c.map {
                Some(m) => dnd::denoise_with_progress(p, m, &opts.dnd, progress)?,
                None => dnd::deblur_with_progress(
                    p,
                    c.fmap.as_ref().expect("a chain always has a map or a fmap"),
                    &opts.dnd,
                    progress,
                )?,
            };
            let rep = stage_report(
                stage,
                if c.map.is_some() { "map" } else { "fmap" },
                "precise",
                match opts.dnd.recovery {
                    dnd::Recovery::Precise => "precise",
                    dnd::Recovery::VertexToVertex => "adjoint",
                },
                &r.info.history,
                r.info.projection.as_ref().map(|s| s.faces_examined_mean),
                t,
            );
            c.map = Some(PointwiseMap::Precise(r.map));
            c.fmap = Some(r.fmap);
            rep
        }
        Stage::Rhm | Stage::Elastic => unreachable!("joint stages run in `run`"),
    };
    c.stage_maps
        .push(c.map.clone().expect("every stage leaves a map"));
    c.stages.push(report);
    Ok(())
}

fn recovery_name(stage: Stage, opts: &MatchOptions) -> &'static str {
    match stage {
        Stage::Icp => opts.icp.recovery.name(),
        _ => opts.zoomout_recovery.name(),
    }
}

fn run_vertex_loop(
    p: &PairProblem,
    start: &FunctionalMap,
    stage: Stage,
    opts: &MatchOptions,
    t0: Instant,
    progress: ProgressFn<'_>,
) -> Result<RefineResult> {
    let target = p.target().mesh();
    let (b1, b2) = (p.basis1(), p.basis2());
    let mut fwd = forward_steps(stage.name(), None, t0, progress);
    Ok(match stage {
        Stage::Icp => {
            let o: &IcpOptions = &opts.icp;
            let mut rec = VertexRecoverer::new(target, o.recovery);
            icp_with(
                b1,
                b2,
                target,
                start,
                o.max_iterations,
                o.orthogonal,
                &mut rec,
                &mut fwd,
            )?
        }
        _ => {
            p.check_k(opts.k, opts.k)?;
            let mut rec = VertexRecoverer::new(target, opts.zoomout_recovery);
            zoomout_with(
                b1,
                b2,
                target,
                start,
                opts.k,
                opts.zoomout_step,
                &mut rec,
                &mut fwd,
            )?
        }
    })
}

fn stage_report(
    method: Stage,
    input: &'static str,
    output: &'static str,
    recovery: &'static str,
    history: &[RefineStep],
    faces_examined_mean: Option<f64>,
    t: Instant,
) -> StageReport {
    let first = history.first().expect("at least one recovery");
    let last = history.last().expect("at least one recovery");
    StageReport {
        method,
        input,
        output,
        recovery,
        k1: last.k1,
        k2: last.k2,
        recoveries: history.len(),
        energy_first: first.energy,
        energy_last: last.energy,
        changed_last: last.changed,
        faces_examined_mean,
        rhm: None,
        elastic: None,
        seconds: t.elapsed().as_secs_f64(),
    }
}
