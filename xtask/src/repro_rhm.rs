//! `cargo xtask repro rhm [--dataset tosca|faust|both] [--pairs N] [--faust-pairs N]
//! [--jobs J] [--iterations N]`: RHM (thesis ch. 3) on the benchmark test pairs beside ZoomOut,
//! DND and the published BCICP maps, written to `docs/repro/32_rhm.md`.
//!
//! Every row is a pair of maps, M1 → M2 and M2 → M1, so that reversibility can be measured:
//! - the published WKSini_direct maps (both directions, TOSCA) and the chains started from
//!   them: `zoomout` and `zoomout,dnd` run each way from its own published map; `rhm` starts
//!   from both published maps (§3.3.2: a pointwise map and its reverse);
//! - the automatic start of `noniso match`: `zoomout` and `zoomout,dnd` each way from the
//!   automatic start of that direction; `zoomout,rhm` from the forward ZoomOut map and its
//!   nearest-neighbour inverse (the pipeline's joint stage);
//! - the published WKSini_direct_BCICP maps (both directions, TOSCA), the reference row.
//!
//! ZoomOut runs k = 20 → 80 in steps of 2 (as `repro match`); DND denoises at 60 × 50; RHM uses
//! the paper's defaults (α = 5e-4, β = 5e-3·k up to k = 100, at most 200 precise iterations).
//! Finished pairs are kept in `target/repro-rhm/<dataset>.jsonl`, so an interrupted run resumes.

use std::fmt::Write as _;
use std::time::Instant;

use noniso_eval::{Curve, Dataset, DatasetPaths, EvalReport, Series, read_test_pairs};
use noniso_match::{BenchmarkPair, MatchOptions, Stage, run};
use noniso_mesh::PointwiseMap;
use noniso_refine::Init;
use serde_json::{Value, json};

use crate::repro::{spread, write_section};

type R<T> = Result<T, String>;

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

const K0: usize = 20;
const K_END: usize = 80;
const STEP: usize = 2;

const TOSCA_ROWS: [&str; 8] = [
    "WKSini_direct (published)",
    "WKSini → zoomout",
    "WKSini → zoomout,dnd",
    "WKSini → rhm",
    "automatic → zoomout",
    "automatic → zoomout,dnd",
    "automatic → zoomout,rhm",
    "WKSini_direct_BCICP (published)",
];

const FAUST_ROWS: [&str; 3] = [
    "automatic → zoomout",
    "automatic → zoomout,dnd",
    "automatic → zoomout,rhm",
];

/// The figures of one pair of maps.
fn figures(r: &EvalReport, seconds: f64) -> Value {
    let g = r.geodesic_error.as_ref();
    json!({
        "geodesic_error": {
            "mean": g.map(|g| g.mean),
            "sym_mean": g.and_then(|g| g.sym_mean),
            "n_rows": g.map(|g| g.n_rows),
            "curve": g.map(|g| g.curve.fractions.clone()),
            "thresholds": g.map(|g| g.curve.thresholds.clone()),
        },
        "conformal_distortion": {"median": finite_or_null(r.conformal_distortion.median)},
        "reversibility": {"mean": r.reversibility.as_ref().map(|x| x.mean)},
        "image_area_ratio": r.image_area_ratio,
        "coverage": r.coverage,
        "surface_coverage": r.surface_coverage,
        "seconds": seconds,
    })
}

/// JSON has no infinity: an infinite median (more than half of the image triangles
/// degenerate) is stored as null and printed as ∞.
fn finite_or_null(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

struct Settings {
    opts: MatchOptions,
}

/// Runs every row of one pair; returns `{"pair": "A__B", "rows": {name: figures}}`.
fn one_pair(root: &std::path::Path, ds: Dataset, a: &str, b: &str, st: &Settings) -> R<Value> {
    let bp = BenchmarkPair::load(root, ds, a, b, 100).map_err(s)?;
    let p = &bp.problem;
    let tosca = ds == Dataset::ToscaNoniso5k;
    let mut rows = serde_json::Map::new();
    let mut put = |name: &str, m12: &PointwiseMap, m21: &PointwiseMap, secs: f64| -> R<()> {
        let r = bp.evaluate_with(m12, Some(m21)).map_err(s)?;
        rows.insert(name.to_string(), figures(&r, secs));
        Ok(())
    };
    let zd = Stage::parse_chain("zoomout,dnd").map_err(s)?;
    let zr = Stage::parse_chain("zoomout,rhm").map_err(s)?;
    let rhm = Stage::parse_chain("rhm").map_err(s)?;
    let mut both = st.opts.clone();
    both.reverse = true;
    let stage_s = |r: &noniso_match::MatchResult, n: usize| -> f64 {
        let f: f64 = r.report.stages[..n].iter().map(|x| x.seconds).sum();
        let b: f64 = r
            .report
            .reverse
            .as_ref()
            .map_or(0.0, |(_, st)| st.iter().take(n).map(|x| x.seconds).sum());
        f + b
    };
    if tosca {
        let w12 = bp.published_map("WKSini_direct").map_err(s)?;
        let w21 = bp.published_reverse_map("WKSini_direct").map_err(s)?;
        put("WKSini_direct (published)", &w12, &w21, 0.0)?;
        let init = Init::Pointwise {
            map12: w12,
            map21: Some(w21),
        };
        let r = run(p, &init, &zd, &both, &mut |_| {}).map_err(s)?;
        put(
            "WKSini → zoomout",
            &r.stage_maps[0],
            &r.stage_maps21[0],
            stage_s(&r, 1),
        )?;
        put(
            "WKSini → zoomout,dnd",
            &r.stage_maps[1],
            &r.stage_maps21[1],
            stage_s(&r, 2),
        )?;
        let r = run(p, &init, &rhm, &st.opts, &mut |_| {}).map_err(s)?;
        let m21 = r.map21.as_ref().ok_or("rhm left no reverse map")?;
        put("WKSini → rhm", &r.map12, m21, r.report.timings.stages_s)?;
        let c12 = bp.published_map("WKSini_direct_BCICP").map_err(s)?;
        let c21 = bp.published_reverse_map("WKSini_direct_BCICP").map_err(s)?;
        put("WKSini_direct_BCICP (published)", &c12, &c21, 0.0)?;
    }
    let r = run(p, &Init::Automatic, &zd, &both, &mut |_| {}).map_err(s)?;
    put(
        "automatic → zoomout",
        &r.stage_maps[0],
        &r.stage_maps21[0],
        stage_s(&r, 1),
    )?;
    put(
        "automatic → zoomout,dnd",
        &r.stage_maps[1],
        &r.stage_maps21[1],
        stage_s(&r, 2),
    )?;
    let r = run(p, &Init::Automatic, &zr, &st.opts, &mut |_| {}).map_err(s)?;
    let m21 = r.map21.as_ref().ok_or("rhm left no reverse map")?;
    put(
        "automatic → zoomout,rhm",
        &r.map12,
        m21,
        r.report.timings.stages_s,
    )?;
    Ok(json!({"pair": format!("{a}__{b}"), "rows": rows}))
}

pub fn run_repro(args: &[&str]) -> R<()> {
    let mut which = "both".to_string();
    let mut n_pairs = usize::MAX;
    let mut faust_pairs = 24usize;
    let mut jobs = 2usize;
    let mut opts = MatchOptions::default();
    opts.k0 = K0;
    opts.k = K_END;
    opts.zoomout_step = STEP;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut num = |flag: &str| -> R<usize> {
            it.next()
                .and_then(|x| x.parse().ok())
                .ok_or_else(|| format!("{flag} N"))
        };
        match *a {
            "--dataset" => which = it.next().ok_or("--dataset tosca|faust|both")?.to_string(),
            "--pairs" => n_pairs = num("--pairs")?,
            "--faust-pairs" => faust_pairs = num("--faust-pairs")?,
            "--jobs" => jobs = num("--jobs")?.max(1),
            "--iterations" => opts.rhm.max_iterations = num("--iterations")?,
            _ => return Err(format!("unknown argument {a:?}")),
        }
    }
    // A run at the paper's iteration count writes the documented sections: the header and
    // TOSCA in `32_rhm`, FAUST in `32b_rhm_faust`, each only for the datasets it ran (their
    // tables say how many pairs they cover); other runs go to target/.
    let full = opts.rhm.max_iterations == MatchOptions::default().rhm.max_iterations;
    let st = Settings { opts };
    let t0 = Instant::now();
    let root = crate::data::data_root();
    let mut header = String::from(
        "## rhm: reversible harmonic maps on the benchmark test pairs (thesis ch. 3)\n\n",
    );
    let _ = writeln!(
        header,
        "Each row is a pair of maps, M1 → M2 and M2 → M1. ZoomOut k = {K0} → {K_END} in steps of {STEP}, DND denoising at 60 × 50, each direction from its own start; RHM with the paper's defaults (α = 5e-4, β = 5e-3·k for k ≤ 100, at most {} precise iterations, §3.3.1), started from both published WKSini maps, or (automatic) from the forward ZoomOut map and its nearest-neighbour inverse. Errors ÷ √area of M1 → M2 against the sparse ground truth (means over pairs of the per-pair means; sym: the smaller of the direct and mirrored errors per row); conformal distortion: median over pairs of the per-pair medians (∞ when more than half of the image triangles are degenerate); reversibility: area-weighted mean round-trip distance M1 → M2 → M1 ÷ √area; image area ratio: area of the image triangles ÷ target area; coverage: target area in faces touched by an image point (bounded by the resolutions); surface coverage: target area within one mean edge length of the image triangles (docs/architecture.md, Evaluation). Seconds per pair of the stages, both directions (bases excluded; the geodesic embeddings, about 3 s per pair, are computed by the first RHM row of a pair and reused by the second).\n",
        st.opts.rhm.max_iterations
    );
    let sets: Vec<(Dataset, usize)> = match which.as_str() {
        "tosca" => vec![(Dataset::ToscaNoniso5k, n_pairs)],
        "faust" => vec![(Dataset::Faust5k, n_pairs.min(faust_pairs))],
        "both" => vec![
            (Dataset::ToscaNoniso5k, n_pairs),
            (Dataset::Faust5k, n_pairs.min(faust_pairs)),
        ],
        _ => {
            return Err(format!(
                "--dataset {which:?}: expected tosca, faust or both"
            ));
        }
    };
    let command = format!(
        "Command: `{}`",
        crate::repro::command_line("repro rhm", args)
    );
    let mut printed = String::new();
    for (ds, n) in sets {
        let t = Instant::now();
        let mut md = if ds == Dataset::ToscaNoniso5k {
            header.clone()
        } else {
            String::new()
        };
        md += &dataset(&root, ds, n, jobs, &st)?;
        let _ = writeln!(
            md,
            "{command} ({:.0} s for this dataset on 2 cores, {jobs} pairs at a time).\n",
            t.elapsed().as_secs_f64()
        );
        if full {
            let id = if ds == Dataset::ToscaNoniso5k {
                "32_rhm"
            } else {
                "32b_rhm_faust"
            };
            write_section(id, &md)?;
        }
        printed += &md;
    }
    if !full {
        crate::repro::write_partial("rhm", &printed)?;
    }
    eprintln!("repro rhm: {:.0} s", t0.elapsed().as_secs_f64());
    println!("{printed}");
    Ok(())
}

fn dataset(
    root: &std::path::Path,
    ds: Dataset,
    n_pairs: usize,
    jobs: usize,
    st: &Settings,
) -> R<String> {
    let paths = DatasetPaths::new(root, ds);
    let pairs = spread(&read_test_pairs(paths.test_pairs()).map_err(s)?, n_pairs);
    let all = read_test_pairs(paths.test_pairs()).map_err(s)?.len();
    let done = crate::repro::run_pairs_resumable(
        "repro-rhm",
        &format!("{}-{}", ds.dir_name(), st.opts.rhm.max_iterations),
        &format!("repro rhm {}", ds.dir_name()),
        &pairs,
        jobs,
        &|a, b| one_pair(root, ds, a, b, st),
    )?;
    let rows_of: Vec<&Value> = done.values().collect();
    let order: Vec<&str> = if ds == Dataset::ToscaNoniso5k {
        TOSCA_ROWS.to_vec()
    } else {
        FAUST_ROWS.to_vec()
    };
    let mut md = format!(
        "### {} ({} of {all} test pairs{})\n\n| map | geodesic_error.mean | geodesic_error.sym_mean | conformal_distortion.median | reversibility.mean | image_area_ratio | coverage | surface_coverage | seconds per pair |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        ds.dir_name(),
        rows_of.len(),
        if rows_of.len() < all {
            ", evenly spread over the list"
        } else {
            ""
        }
    );
    let mut series = Vec::new();
    for name in &order {
        let vals: Vec<&Value> = rows_of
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
        let conformal: Vec<f64> = vals
            .iter()
            .map(|v| {
                v["conformal_distortion"]["median"]
                    .as_f64()
                    .unwrap_or(f64::INFINITY)
            })
            .collect();
        let med = noniso_eval::median(&conformal);
        let _ = writeln!(
            md,
            "| {name} | {:.4} | {:.4} | {} | {:.4} | {:.3} | {:.3} | {:.3} | {:.2} |",
            mean(col(&|v| v["geodesic_error"]["mean"].as_f64())),
            mean(col(&|v| v["geodesic_error"]["sym_mean"].as_f64())),
            if med.is_finite() {
                format!("{med:.4}")
            } else {
                "∞".into()
            },
            mean(col(&|v| v["reversibility"]["mean"].as_f64())),
            mean(col(&|v| v["image_area_ratio"].as_f64())),
            mean(col(&|v| v["coverage"].as_f64())),
            mean(col(&|v| v["surface_coverage"].as_f64())),
            mean(col(&|v| v["seconds"].as_f64())),
        );
        // Pooled cumulative curve, rows weighted by their ground-truth counts.
        let curves: Vec<(usize, Curve)> = vals
            .iter()
            .filter_map(|v| {
                let g = &v["geodesic_error"];
                let floats = |x: &Value| -> Option<Vec<f64>> {
                    Some(x.as_array()?.iter().filter_map(Value::as_f64).collect())
                };
                Some((
                    g["n_rows"].as_u64()? as usize,
                    Curve {
                        thresholds: floats(&g["thresholds"])?,
                        fractions: floats(&g["curve"])?,
                    },
                ))
            })
            .collect();
        let weighted: Vec<(usize, &Curve)> = curves.iter().map(|(n, c)| (*n, c)).collect();
        if let Some(c) = Curve::pooled(&weighted) {
            series.push(Series::new(*name, c));
        }
    }
    let fig = format!("rhm_{}", ds.dir_name());
    crate::repro::write_error_curves(&fig, ds.dir_name(), &series)?;
    let _ = writeln!(md, "\n![](figures/{fig}.svg)\n");
    Ok(md)
}
