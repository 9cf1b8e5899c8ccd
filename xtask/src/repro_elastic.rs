//! `cargo xtask repro elastic [--dataset tosca|faust|both] [--pairs N] [--faust-pairs N]
//! [--jobs J] [--iterations K] [--warm-memory | --fresh-memory] [--tosca-start wksini|bcicp]`:
//! the elastic correspondence (thesis ch. 4) on benchmark test pairs, written to
//! `docs/repro/40_elastic.md` (TOSCA), `docs/repro/40c_elastic_tosca_bcicp.md` (TOSCA with
//! `--tosca-start bcicp`: every method started from the published BCICP maps, one good start
//! for all as Table 4.1's HOT) and `docs/repro/40b_elastic_faust.md` (FAUST), each rewriting
//! only its own section:
//! - table4.1 analogue (SHREC'07 is not in the shared data): TOSCA non-iso 5k, per class pair
//!   set, the mean-curvature error summed over the pairs (as Table 4.1) and the mean geodesic
//!   error and median conformal distortion, for the published WKSini_direct start, ZoomOut and
//!   ZoomOut + DND from it, RHM from both published maps, elastic from RHM's maps (E_bij,
//!   η = 0.1, the thesis's value for strongly non-isometric pairs) and the published BCICP maps;
//! - fig4.9: FAUST 5k intra-subject pairs (E_inj, η = 0.01) and inter-subject pairs (E_bij,
//!   η = 0.001), from the automatic start: ZoomOut (the initialization; the thesis used HOT from
//!   17 landmarks, not available), RHM from it, elastic from RHM; cumulative curves of the
//!   geodesic error, the conformal distortion and the area distortion.
//!
//! Finished pairs are kept in
//! `target/repro-elastic/<dataset>-<K>[-<start weights>][-warm]-deg<threshold>.jsonl`, so an
//! interrupted run resumes (FAUST's key names the automatic start's weights, so a change of the
//! default starts a new log; `-warm` marks runs whose V-steps carry their L-BFGS pairs over,
//! `ElasticOptions::warm_memory`, which the two flags override; `-deg` names
//! `ElasticOptions::degenerate`).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::time::Instant;

use noniso_eval::{Curve, Dataset, DatasetPaths, EvalReport, PlotOptions, Series, read_test_pairs};
use noniso_match::{BenchmarkPair, MatchOptions, MatchResult, Stage, run};
use noniso_mesh::PointwiseMap;
use noniso_refine::Init;
use noniso_refine::elastic::Model;
use serde_json::{Value, json};

use crate::repro::{figures as fig_dir, run_pairs_resumable, spread, write_section};

type R<T> = Result<T, String>;

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The refinements of the TOSCA table, in row order, each run from the published start.
const TOSCA_STAGES: [&str; 4] = ["zoomout", "zoomout,dnd", "rhm", "rhm,elastic"];

/// Which published TOSCA maps the refinements start from, and everything of the section that
/// depends on it.
#[derive(Clone, Copy, PartialEq, Eq)]
enum ToscaStart {
    /// WKSini_direct, the published initialization (the default); BCICP is a row beside it.
    Wksini,
    /// WKSini_direct_BCICP (`--tosca-start bcicp`): every method refines the same, mostly
    /// right start, as Table 4.1 starts every method from HOT.
    Bcicp,
}

impl ToscaStart {
    /// The published method name of the start.
    fn published(self) -> &'static str {
        match self {
            ToscaStart::Wksini => "WKSini_direct",
            ToscaStart::Bcicp => "WKSini_direct_BCICP",
        }
    }

    /// The row of a published map, or of `stage` run from this start.
    fn row(self, stage: Option<&str>) -> String {
        match (stage, self) {
            (None, _) => format!("{} (published)", self.published()),
            (Some(st), ToscaStart::Wksini) => format!("WKSini → {st}"),
            (Some(st), ToscaStart::Bcicp) => format!("BCICP → {st}"),
        }
    }

    /// The table's rows in order: the start, its refinements, and (from WKSini) BCICP.
    fn rows(self) -> Vec<String> {
        let mut r = vec![self.row(None)];
        r.extend(TOSCA_STAGES.iter().map(|st| self.row(Some(st))));
        if self == ToscaStart::Wksini {
            r.push(ToscaStart::Bcicp.row(None));
        }
        r
    }

    /// Suffix of the log key, the section id, its heading's qualifier, the curves' file prefix
    /// and their title.
    fn section(
        self,
    ) -> (
        &'static str,
        &'static str,
        &'static str,
        &'static str,
        &'static str,
    ) {
        match self {
            ToscaStart::Wksini => ("", "40_elastic", "", "elastic_tosca", "tosca_noniso_5k"),
            ToscaStart::Bcicp => (
                "-bcicp",
                "40c_elastic_tosca_bcicp",
                " from the BCICP maps",
                "elastic_tosca_bcicp",
                "tosca_noniso_5k from BCICP",
            ),
        }
    }
}

const FAUST_ROWS: [&str; 3] = [
    "automatic → zoomout",
    "automatic → zoomout,rhm",
    "automatic → zoomout,rhm,elastic",
];

fn curve_json(c: &Curve) -> Value {
    json!({"thresholds": c.thresholds, "fractions": c.fractions})
}

fn figures(r: &EvalReport, seconds: f64) -> Value {
    let g = r.geodesic_error.as_ref();
    let fin = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
    json!({
        "geodesic_error": {
            "mean": g.map(|g| g.mean),
            "sym_mean": g.and_then(|g| g.sym_mean),
            "n_rows": g.map(|g| g.n_rows),
            "curve": g.map(|g| curve_json(&g.curve)),
        },
        "conformal_distortion": {
            "median": fin(r.conformal_distortion.median),
            "curve": curve_json(&r.conformal_distortion.curve),
        },
        "area_distortion": {
            "median": fin(r.area_distortion.median),
            "curve": curve_json(&r.area_distortion.curve),
        },
        "mean_curvature_error": r.mean_curvature_error,
        "mean_curvature_error_cotan": r.mean_curvature_error_cotan,
        "reversibility": {"mean": r.reversibility.as_ref().map(|x| x.mean)},
        "image_area_ratio": r.image_area_ratio,
        "seconds": seconds,
    })
}

/// FAUST subject of a shape name `tr_reg_NNN` (10 poses per subject).
fn subject(name: &str) -> Option<usize> {
    name.rsplit('_')
        .next()?
        .parse::<usize>()
        .ok()
        .map(|i| i / 10)
}

/// The class of a TOSCA name `8_gorilla_01`.
fn class(name: &str) -> &str {
    name.split('_').nth(1).unwrap_or(name)
}

fn stage_seconds(r: &MatchResult, i: usize) -> f64 {
    r.report.stages.get(i).map_or(0.0, |x| x.seconds)
}

fn one_pair(
    root: &std::path::Path,
    ds: Dataset,
    a: &str,
    b: &str,
    k: usize,
    warm: bool,
    start: ToscaStart,
) -> R<Value> {
    let bp = BenchmarkPair::load(root, ds, a, b, 100).map_err(s)?;
    let p = &bp.problem;
    let mut rows = serde_json::Map::new();
    let mut put = |name: &str, m12: &PointwiseMap, m21: &PointwiseMap, secs: f64| -> R<()> {
        let r = bp.evaluate_with(m12, Some(m21)).map_err(s)?;
        rows.insert(name.to_string(), figures(&r, secs));
        Ok(())
    };
    let mut opts = MatchOptions::default();
    opts.zoomout_step = 2;
    opts.elastic = opts.elastic.clone().with_iterations(k);
    opts.elastic.warm_memory = warm;
    let mut model = "bijective";
    let eta;
    if ds == Dataset::ToscaNoniso5k {
        eta = 0.1;
        opts.elastic = opts.elastic.clone().with_eta(eta);
        let w12 = bp.published_map(start.published()).map_err(s)?;
        let w21 = bp.published_reverse_map(start.published()).map_err(s)?;
        put(&start.row(None), &w12, &w21, 0.0)?;
        let init = Init::Pointwise {
            map12: w12,
            map21: Some(w21),
        };
        let mut both = opts.clone();
        both.reverse = true;
        let zd = Stage::parse_chain("zoomout,dnd").map_err(s)?;
        let r = run(p, &init, &zd, &both, &mut |_| {}).map_err(s)?;
        let t = |i: usize| {
            r.report.stages[..=i].iter().map(|x| x.seconds).sum::<f64>()
                + r.report.reverse.as_ref().map_or(0.0, |(_, st)| {
                    st.iter().take(i + 1).map(|x| x.seconds).sum()
                })
        };
        put(
            &start.row(Some("zoomout")),
            &r.stage_maps[0],
            &r.stage_maps21[0],
            t(0),
        )?;
        put(
            &start.row(Some("zoomout,dnd")),
            &r.stage_maps[1],
            &r.stage_maps21[1],
            t(1),
        )?;
        let re = Stage::parse_chain("rhm,elastic").map_err(s)?;
        let r = run(p, &init, &re, &opts, &mut |_| {}).map_err(s)?;
        put(
            &start.row(Some("rhm")),
            &r.stage_maps[0],
            &r.stage_maps21[0],
            stage_seconds(&r, 0),
        )?;
        put(
            &start.row(Some("rhm,elastic")),
            &r.stage_maps[1],
            &r.stage_maps21[1],
            stage_seconds(&r, 0) + stage_seconds(&r, 1),
        )?;
        if start == ToscaStart::Wksini {
            let c = ToscaStart::Bcicp;
            let c12 = bp.published_map(c.published()).map_err(s)?;
            let c21 = bp.published_reverse_map(c.published()).map_err(s)?;
            put(&c.row(None), &c12, &c21, 0.0)?;
        }
    } else {
        let intra = subject(a).is_some() && subject(a) == subject(b);
        if intra {
            eta = 0.01;
            opts.elastic = opts
                .elastic
                .clone()
                .with_eta(eta)
                .with_model(Model::Injective);
            model = "injective";
        } else {
            eta = 0.001;
            opts.elastic = opts.elastic.clone().with_eta(eta);
        }
        let chain = Stage::parse_chain("zoomout,rhm,elastic").map_err(s)?;
        let r = run(p, &Init::Automatic, &chain, &opts, &mut |_| {}).map_err(s)?;
        let (m1, m2) = (p.source().mesh(), p.target().mesh());
        let z21 = PointwiseMap::Vertex(
            noniso_refine::problem::nearest_inverse(&r.stage_maps[0], m1, m2).map_err(s)?,
        );
        put(
            "automatic → zoomout",
            &r.stage_maps[0],
            &z21,
            stage_seconds(&r, 0),
        )?;
        put(
            "automatic → zoomout,rhm",
            &r.stage_maps[1],
            &r.stage_maps21[0],
            stage_seconds(&r, 0) + stage_seconds(&r, 1),
        )?;
        put(
            "automatic → zoomout,rhm,elastic",
            &r.stage_maps[2],
            &r.stage_maps21[1],
            (0..3).map(|i| stage_seconds(&r, i)).sum(),
        )?;
    }
    Ok(json!({"pair": format!("{a}__{b}"), "model": model, "eta": eta, "rows": rows}))
}

fn floats(v: &Value) -> Option<Vec<f64>> {
    Some(v.as_array()?.iter().filter_map(Value::as_f64).collect())
}

fn pooled(vals: &[&Value], key: &str) -> Option<Curve> {
    let curves: Vec<(usize, Curve)> = vals
        .iter()
        .filter_map(|v| {
            let c = &v[key]["curve"];
            let n = if key == "geodesic_error" {
                v[key]["n_rows"].as_u64()? as usize
            } else {
                1
            };
            Some((
                n,
                Curve {
                    thresholds: floats(&c["thresholds"])?,
                    fractions: floats(&c["fractions"])?,
                },
            ))
        })
        .collect();
    let w: Vec<(usize, &Curve)> = curves.iter().map(|(n, c)| (*n, c)).collect();
    Curve::pooled(&w)
}

/// Rows of one group of pairs: means, medians and the summed mean-curvature error.
fn table(title: &str, group: &[&Value], order: &[&str]) -> String {
    let mut md = format!(
        "#### {title} ({} pairs)\n\n| map | geodesic_error.mean | geodesic_error.sym_mean | conformal_distortion.median | area_distortion.median | mean_curvature_error (sum over pairs) | mean_curvature_error.mean | mean_curvature_error_cotan (sum over pairs) | reversibility.mean | seconds per pair |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        group.len()
    );
    for name in order {
        let vals: Vec<&Value> = group
            .iter()
            .map(|v| &v["rows"][*name])
            .filter(|v| !v.is_null())
            .collect();
        if vals.is_empty() {
            continue;
        }
        let col = |f: &dyn Fn(&Value) -> Option<f64>| -> Vec<f64> {
            vals.iter().filter_map(|v| f(v)).collect()
        };
        let mean = |x: Vec<f64>| noniso_eval::finite_mean(&x);
        let med = |key: &str| {
            let x: Vec<f64> = vals
                .iter()
                .map(|v| v[key]["median"].as_f64().unwrap_or(f64::INFINITY))
                .collect();
            let m = noniso_eval::median(&x);
            if m.is_finite() {
                format!("{m:.4}")
            } else {
                "∞".into()
            }
        };
        let hc = col(&|v| v["mean_curvature_error"].as_f64());
        let hcot = col(&|v| v["mean_curvature_error_cotan"].as_f64());
        let _ = writeln!(
            md,
            "| {name} | {:.4} | {:.4} | {} | {} | {:.2} | {:.3} | {:.2} | {:.4} | {:.1} |",
            mean(col(&|v| v["geodesic_error"]["mean"].as_f64())),
            mean(col(&|v| v["geodesic_error"]["sym_mean"].as_f64())),
            med("conformal_distortion"),
            med("area_distortion"),
            hc.iter().sum::<f64>(),
            mean(hc.clone()),
            hcot.iter().sum::<f64>(),
            mean(col(&|v| v["reversibility"]["mean"].as_f64())),
            mean(col(&|v| v["seconds"].as_f64())),
        );
    }
    md
}

/// fig4.9-style curves of one group: geodesic error, conformal and area distortion.
fn curves(fig: &str, title: &str, group: &[&Value], order: &[&str]) -> R<String> {
    let mut md = String::new();
    for (key, xlabel) in [
        ("geodesic_error", "geodesic error / sqrt(area)"),
        ("conformal_distortion", "conformal distortion"),
        ("area_distortion", "area distortion |log(a/a0)|"),
    ] {
        let mut series = Vec::new();
        for name in order {
            let vals: Vec<&Value> = group
                .iter()
                .map(|v| &v["rows"][*name])
                .filter(|v| !v.is_null())
                .collect();
            if let Some(c) = pooled(&vals, key) {
                series.push(Series::new(*name, c));
            }
        }
        let mut po = PlotOptions::titled(format!("{title}: {key}"), xlabel);
        po.percent = true;
        std::fs::create_dir_all(fig_dir()).map_err(s)?;
        let f = format!("{fig}_{key}");
        noniso_eval::write_curves_svg(fig_dir().join(format!("{f}.svg")), &series, &po)
            .map_err(s)?;
        noniso_eval::write_curves_png(fig_dir().join(format!("{f}.png")), &series, &po)
            .map_err(s)?;
        let _ = write!(md, "![](figures/{f}.svg) ");
    }
    md.push_str("\n\n");
    Ok(md)
}

/// The automatic start's weights, as they name FAUST's log and its section.
fn start_weights() -> (f64, usize) {
    let e = &MatchOptions::default().auto.estimate;
    (e.orient_mu, e.descr_comm_stride)
}

fn cache_key(ds: Dataset, k: usize, warm: bool, start: ToscaStart) -> String {
    let memory = if warm { "-warm" } else { "" };
    let deg = noniso_refine::elastic::ElasticOptions::default().degenerate;
    if ds == Dataset::Faust5k {
        let (o, st) = start_weights();
        format!(
            "{}-{k}-orient{o}-stride{st}{memory}-deg{deg:e}",
            ds.dir_name()
        )
    } else {
        let from = start.section().0;
        format!("{}-{k}{memory}-deg{deg:e}{from}", ds.dir_name())
    }
}

/// What a section's rows are: the settings shared by both datasets and those of `ds`.
fn method(ds: Dataset, k: usize, warm: bool, start: ToscaStart) -> String {
    let memory = if warm {
        "each V-step's L-BFGS (memory 10) starts from the curvature pairs of the previous V-step of its direction"
    } else {
        "each V-step's L-BFGS (memory 10) starts afresh"
    };
    let deg = noniso_refine::elastic::ElasticOptions::default().degenerate;
    let mut m = format!(
        "Each row is a pair of maps M1 → M2 and M2 → M1. Elastic: Alg. 4.1 with the paper's α = 20, β 1e3 → 2e5 over 200 of K = {k} outer iterations, γ = 2e4, cosine bending with d̂ = (â + â′)/3 as printed, {memory}, faces below {deg:e} of their reference area out of the bending sum (the default since 2026-12-25, was 1e-6); RHM with its paper defaults; ZoomOut 20 → 80 in steps of 2; DND at 60 × 50. Errors ÷ √area against the sparse ground truth (means over pairs); conformal (σ1/σ2 + σ2/σ1 − 2) and area (|log(a/â)|, unit areas) distortion: medians over pairs of the per-pair medians; mean-curvature error: ‖P12 H2 − H1‖ in the lumped norm on unit-area meshes, summed over the pairs of a set as in Table 4.1 and averaged; H from a robust least-squares fit of the shape operator to the normal variation over each vertex's 2-ring (after [KSNS07], which the thesis uses; fixed ring instead of its adaptive neighbourhood), and in the `_cotan` column from the cotangent formula, which the tables before 2026-12-24 used. Seconds per pair of the stages, both directions. "
    );
    if ds == Dataset::ToscaNoniso5k {
        let why = match start {
            ToscaStart::Wksini => "",
            ToscaStart::Bcicp => {
                ", so that every method refines the same mostly right start, as Table 4.1 starts every method from HOT (not available here)"
            }
        };
        let _ = write!(
            m,
            "SHREC'07 is not in the shared data; the class pair sets of TOSCA non-iso stand in for its classes. Starts: the published {} maps in both directions{why}; elastic is E_bij with η = 0.1 (the thesis's value for strongly non-isometric pairs) from RHM's two maps (the pipeline's `rhm,elastic`).\n\n",
            start.published()
        );
    } else {
        let (o, st) = start_weights();
        let _ = write!(
            m,
            "Start: the automatic one of `noniso match` (orientation weight {o}, descriptor commutativity on every {st}th WKS; the thesis used HOT from 17 landmarks, not available), then `zoomout,rhm,elastic`. Intra-subject pairs: E_inj with η = 0.01, which leaves M2 → M1 as RHM gave it; inter-subject pairs: E_bij with η = 0.001.\n\n"
        );
    }
    m
}

pub fn run_repro(args: &[&str]) -> R<()> {
    let mut which = "both".to_string();
    let mut tosca_pairs = 16usize;
    let mut faust_pairs = 16usize;
    let mut jobs = 2usize;
    let mut k = 300usize;
    let mut warm = noniso_refine::elastic::ElasticOptions::default().warm_memory;
    let mut start = ToscaStart::Wksini;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut num = |flag: &str| -> R<usize> {
            it.next()
                .and_then(|x| x.parse().ok())
                .ok_or_else(|| format!("{flag} N"))
        };
        match *a {
            "--dataset" => which = it.next().ok_or("--dataset tosca|faust|both")?.to_string(),
            "--pairs" => tosca_pairs = num("--pairs")?,
            "--faust-pairs" => faust_pairs = num("--faust-pairs")?,
            "--jobs" => jobs = num("--jobs")?.max(1),
            "--iterations" => k = num("--iterations")?.max(1),
            "--warm-memory" => warm = true,
            "--fresh-memory" => warm = false,
            "--tosca-start" => {
                start = match it.next().copied() {
                    Some("wksini") => ToscaStart::Wksini,
                    Some("bcicp") => ToscaStart::Bcicp,
                    _ => return Err("--tosca-start wksini|bcicp".into()),
                }
            }
            _ => return Err(format!("unknown argument {a:?}")),
        }
    }
    let t0 = Instant::now();
    let root = crate::data::data_root();
    let command = crate::repro::command_line("repro elastic", args);
    let mut sets: Vec<(Dataset, usize)> = Vec::new();
    if which != "faust" {
        sets.push((Dataset::ToscaNoniso5k, tosca_pairs));
    }
    if which != "tosca" {
        sets.push((Dataset::Faust5k, faust_pairs));
    }
    // TOSCA (with the method's description) in `40_elastic`, FAUST in `40b_elastic_faust`:
    // each dataset rewrites only its own section, so one can be rerun alone.
    let mut printed = String::new();
    for (ds, n) in sets {
        let t_ds = Instant::now();
        let mut md = String::new();
        let (_, tosca_id, from, fig, title) = start.section();
        if ds == Dataset::ToscaNoniso5k {
            let one = if from.is_empty() {
                ""
            } else {
                ", one start for all"
            };
            let _ = write!(
                md,
                "## elastic: elastic correspondence on TOSCA non-iso{from} (thesis Table 4.1 analogue{one})\n\n"
            );
        } else {
            md.push_str("## elastic: elastic correspondence on FAUST (thesis fig4.9)\n\n");
        }
        md += &method(ds, k, warm, start);
        let paths = DatasetPaths::new(&root, ds);
        let list = read_test_pairs(paths.test_pairs()).map_err(s)?;
        let all = list.len();
        let pairs: Vec<(String, String)> = if ds == Dataset::Faust5k {
            // Half intra-subject, half inter-subject pairs, each evenly spread over the list.
            let (intra, inter): (Vec<_>, Vec<_>) = list
                .iter()
                .cloned()
                .partition(|(a, b)| subject(a) == subject(b));
            let mut p = spread(&intra, n / 2);
            p.extend(spread(&inter, n - n / 2));
            p
        } else {
            spread(&list, n)
        };
        let done: BTreeMap<String, Value> = run_pairs_resumable(
            "repro-elastic",
            &cache_key(ds, k, warm, start),
            &format!("repro elastic {}", ds.dir_name()),
            &pairs,
            jobs,
            &|a, b| one_pair(&root, ds, a, b, k, warm, start),
        )?;
        let _ = writeln!(
            md,
            "### {} ({} of {all} test pairs, evenly spread{})\n",
            ds.dir_name(),
            done.len(),
            if ds == Dataset::Faust5k {
                "; half intra-, half inter-subject"
            } else {
                ""
            }
        );
        if ds == Dataset::ToscaNoniso5k {
            // table4.1 analogue: per class pair set.
            let mut groups: BTreeMap<String, Vec<&Value>> = BTreeMap::new();
            for (name, v) in &done {
                let (a, b) = name.split_once("__").unwrap_or((name, name));
                groups
                    .entry(format!("{} → {}", class(a), class(b)))
                    .or_default()
                    .push(v);
            }
            let rows = start.rows();
            let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
            for (g, vals) in &groups {
                md += &table(g, vals, &rows);
                md.push('\n');
            }
            let all: Vec<&Value> = done.values().collect();
            md += &curves(fig, title, &all, &rows)?;
        } else {
            let (intra, inter): (Vec<&Value>, Vec<&Value>) =
                done.values().partition(|v| v["model"] == "injective");
            md += &table("intra-subject, E_inj, η = 0.01", &intra, &FAUST_ROWS);
            md.push('\n');
            md += &curves("elastic_faust_intra", "FAUST intra", &intra, &FAUST_ROWS)?;
            md += &table("inter-subject, E_bij, η = 0.001", &inter, &FAUST_ROWS);
            md.push('\n');
            md += &curves("elastic_faust_inter", "FAUST inter", &inter, &FAUST_ROWS)?;
        }

        let _ = writeln!(
            md,
            "Command: `{command}` ({:.0} s for this dataset on 2 cores, {jobs} pairs at a time).\n",
            t_ds.elapsed().as_secs_f64()
        );
        write_section(
            if ds == Dataset::ToscaNoniso5k {
                tosca_id
            } else {
                "40b_elastic_faust"
            },
            &md,
        )?;
        printed += &md;
    }
    println!("{printed}");
    eprintln!("repro elastic: {:.0} s in all", t0.elapsed().as_secs_f64());
    Ok(())
}
