//! `cargo xtask repro match [--dataset tosca|faust|both] [--pairs N]`: the correspondence
//! pipeline on the benchmark test pairs (tosca_noniso_5k: 95 pairs; faust_5k: the test pairs
//! of subjects 0–7), written to `docs/repro/30_match.md` with cumulative-error figures.
//!
//! Rows: the automatic (descriptor-only) start, then ZoomOut, then ZoomOut + DND; from the
//! published WKSini_direct maps (TOSCA), ZoomOut and ZoomOut + DND; pyFM's `zoomout_refine`
//! (pyfmaps 1.3.1) from the same initial functional maps on our bases, the peer row; the
//! published BCICP maps (TOSCA), the reference row. ZoomOut runs k = 20 → 80 in steps of 2
//! (the protocol of the pyFM comparison) for both implementations.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::time::Instant;

use noniso_eval::{Curve, Dataset, DatasetPaths, EvalReport, Series, read_test_pairs};
use noniso_match::{BenchmarkPair, MatchOptions, Stage, run};
use noniso_mesh::io::npy;
use noniso_mesh::{PointwiseMap, VertexMap};
use noniso_refine::Init;
use noniso_spectral::FunctionalMap;
use noniso_spectral::fmap::VertexRecovery;

use crate::pyenv::{run_script, workspace_root};
use crate::repro::{spread, write_section};

type R<T> = Result<T, String>;

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

const K0: usize = 20;
const K_END: usize = 80;
const STEP: usize = 2;
/// Pairs handed to one pyFM process.
const PY_CHUNK: usize = 12;

#[derive(Default)]
struct Acc {
    mean: Vec<f64>,
    sym: Vec<f64>,
    conformal: Vec<f64>,
    coverage: Vec<f64>,
    seconds: Vec<f64>,
    curves: Vec<(usize, Curve)>,
}

impl Acc {
    fn push(&mut self, r: &EvalReport, seconds: f64) {
        if let Some(g) = &r.geodesic_error {
            self.mean.push(g.mean);
            self.sym.push(g.sym_mean.unwrap_or(f64::NAN));
            self.curves.push((g.n_rows, g.curve.clone()));
        }
        self.conformal.push(r.conformal_distortion.median);
        self.coverage.push(r.coverage);
        self.seconds.push(seconds);
    }
    fn pooled(&self) -> Option<Curve> {
        let c: Vec<(usize, &Curve)> = self.curves.iter().map(|(n, c)| (*n, c)).collect();
        Curve::pooled(&c)
    }
}

fn mean(v: &[f64]) -> f64 {
    noniso_eval::finite_mean(v)
}

/// A value with ∞ for infinities (a per-pair median is ∞ when more than half of the image
/// triangles are degenerate, as for most vertex maps).
fn fmt_inf(x: f64) -> String {
    if x.is_infinite() {
        "∞".into()
    } else {
        format!("{x:.4}")
    }
}

/// A pyFM job: our bases and the starting C12, and where its answer goes.
struct PyJob {
    dir: std::path::PathBuf,
    pair: usize,
}

pub fn run_repro(args: &[&str]) -> R<()> {
    let mut which = "both".to_string();
    let mut n_pairs = usize::MAX;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match *a {
            "--dataset" => which = it.next().ok_or("--dataset tosca|faust|both")?.to_string(),
            "--pairs" => n_pairs = it.next().and_then(|x| x.parse().ok()).ok_or("--pairs N")?,
            _ => return Err(format!("unknown argument {a:?}")),
        }
    }
    let t0 = Instant::now();
    let root = crate::data::data_root();
    let mut md =
        String::from("## match: the correspondence pipeline on the benchmark test pairs\n\n");
    let _ = writeln!(
        md,
        "ZoomOut k = {K0} → {K_END} in steps of {STEP} (ours and pyFM's `zoomout_refine`, pyfmaps 1.3.1, on the same bases from the same {K0} × {K0} functional map of the initial map), DND denoising at k1 = 60, k2 = 50 (Fig. 2.3). Errors ÷ √area against the sparse ground truth (symmetry-aware: the smaller of the direct and mirrored errors per row); means over pairs of the per-pair means; conformal distortion: median over pairs of the per-pair medians (∞ when more than half of the image triangles are degenerate, as for most vertex maps); coverage: fraction of the target area touched by image points. Seconds per pair of the stage (bases excluded).\n"
    );
    let sets: Vec<Dataset> = match which.as_str() {
        "tosca" => vec![Dataset::ToscaNoniso5k],
        "faust" => vec![Dataset::Faust5k],
        _ => vec![Dataset::ToscaNoniso5k, Dataset::Faust5k],
    };
    for ds in sets {
        md += &dataset(&root, ds, n_pairs)?;
    }
    let _ = writeln!(
        md,
        "Command: `{}` ({:.0} s).\n",
        crate::repro::command_line("repro match", args),
        t0.elapsed().as_secs_f64()
    );
    if n_pairs == usize::MAX && which == "both" {
        write_section("30_match", &md)?;
    } else {
        // A partial run does not replace the documented section.
        crate::repro::write_partial("match", &md)?;
    }
    println!("{md}");
    Ok(())
}

fn dataset(root: &std::path::Path, ds: Dataset, n_pairs: usize) -> R<String> {
    let t0 = Instant::now();
    let paths = DatasetPaths::new(root, ds);
    let pairs = spread(&read_test_pairs(paths.test_pairs()).map_err(s)?, n_pairs);
    let tosca = ds == Dataset::ToscaNoniso5k;
    let mut acc: BTreeMap<&'static str, Acc> = BTreeMap::new();
    let order: Vec<&str> = if tosca {
        vec![
            "automatic start",
            "automatic → zoomout",
            "automatic → zoomout,dnd",
            "WKSini_direct (published)",
            "WKSini → zoomout",
            "WKSini → zoomout,dnd",
            "WKSini → pyFM zoomout_refine (peer)",
            "WKSini_direct_BCICP (published)",
        ]
    } else {
        vec![
            "automatic start",
            "automatic → zoomout",
            "automatic → zoomout,dnd",
            "automatic → pyFM zoomout_refine (peer)",
        ]
    };
    let mut opts = MatchOptions::default();
    opts.k0 = K0;
    opts.k = K_END;
    opts.zoomout_step = STEP;
    let chain = Stage::parse_chain("zoomout,dnd").map_err(s)?;
    let work = workspace_root().join("target").join("repro-match");
    let mut jobs: Vec<PyJob> = Vec::new();
    let mut loaded: Vec<BenchmarkPair> = Vec::new();
    let flush = |jobs: &mut Vec<PyJob>,
                 loaded: &mut Vec<BenchmarkPair>,
                 acc: &mut BTreeMap<&'static str, Acc>|
     -> R<()> {
        if jobs.is_empty() {
            return Ok(());
        }
        let dirs: Vec<String> = jobs.iter().map(|j| j.dir.display().to_string()).collect();
        let mut a = vec!["zoomout".to_string()];
        a.extend(dirs);
        let out = run_script("bench_match.py", &a)?;
        let lines: Vec<&str> = out.trim().lines().filter(|l| l.starts_with('{')).collect();
        for (j, line) in jobs.iter().zip(lines) {
            let v: serde_json::Value = serde_json::from_str(line).map_err(s)?;
            let t = v["zoomout_s"].as_f64().unwrap_or(f64::NAN);
            let p = npy::read_npy(j.dir.join("zo_p2p_21.npy")).map_err(s)?;
            let m = PointwiseMap::Vertex(VertexMap {
                targets: p.data.iter().map(|&x| x as u32).collect(),
            });
            let b = &loaded[j.pair];
            let peer = if tosca {
                "WKSini → pyFM zoomout_refine (peer)"
            } else {
                "automatic → pyFM zoomout_refine (peer)"
            };
            acc.entry(peer)
                .or_default()
                .push(&b.evaluate(&m).map_err(s)?, t);
            let _ = std::fs::remove_dir_all(&j.dir);
        }
        jobs.clear();
        loaded.clear();
        Ok(())
    };
    for (i, (a, bname)) in pairs.iter().enumerate() {
        let b = BenchmarkPair::load(root, ds, a, bname, 100).map_err(s)?;
        let p = &b.problem;
        let tgt = p.target().mesh();
        // Automatic start, then the chain.
        let c_auto = Init::Automatic.start_fmap(p, K0, &opts.auto).map_err(s)?;
        let t = Instant::now();
        let v0 = c_auto
            .to_vertex_map(p.basis1(), p.basis2(), tgt, VertexRecovery::Obcs)
            .map_err(s)?;
        let t_v0 = t.elapsed().as_secs_f64();
        let r = run(p, &Init::Automatic, &chain, &opts, &mut |_| {}).map_err(s)?;
        acc.entry("automatic start").or_default().push(
            &b.evaluate(&PointwiseMap::Vertex(v0)).map_err(s)?,
            r.report.init.seconds + t_v0,
        );
        acc.entry("automatic → zoomout").or_default().push(
            &b.evaluate(&r.stage_maps[0]).map_err(s)?,
            r.report.stages[0].seconds,
        );
        acc.entry("automatic → zoomout,dnd").or_default().push(
            &b.evaluate(&r.stage_maps[1]).map_err(s)?,
            r.report.stages[0].seconds + r.report.stages[1].seconds,
        );
        // The peer's start: the published initial map (TOSCA) or the automatic start (FAUST).
        let peer_start: FunctionalMap = if tosca {
            let w = b.published_map("WKSini_direct").map_err(s)?;
            acc.entry("WKSini_direct (published)")
                .or_default()
                .push(&b.evaluate(&w).map_err(s)?, 0.0);
            let init = Init::map(w);
            let r = run(p, &init, &chain, &opts, &mut |_| {}).map_err(s)?;
            acc.entry("WKSini → zoomout").or_default().push(
                &b.evaluate(&r.stage_maps[0]).map_err(s)?,
                r.report.stages[0].seconds,
            );
            acc.entry("WKSini → zoomout,dnd").or_default().push(
                &b.evaluate(&r.stage_maps[1]).map_err(s)?,
                r.report.stages[0].seconds + r.report.stages[1].seconds,
            );
            let bc = b.published_map("WKSini_direct_BCICP").map_err(s)?;
            acc.entry("WKSini_direct_BCICP (published)")
                .or_default()
                .push(&b.evaluate(&bc).map_err(s)?, 0.0);
            init.start_fmap(p, K0, &opts.auto).map_err(s)?
        } else {
            c_auto
        };
        // pyFM's job: pyFM's mesh 1 is our target, its mesh 2 our source.
        let dir = work.join(format!("{}__{}", a, bname));
        std::fs::create_dir_all(&dir).map_err(s)?;
        let rows = |m: faer::MatRef<'_, f64>| -> Vec<f64> {
            (0..m.nrows())
                .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
                .collect()
        };
        let w =
            |n: &str, shape: &[usize], d: &[f64]| npy::write_npy(dir.join(n), shape, d).map_err(s);
        let (b1, b2) = (p.basis1(), p.basis2());
        w(
            "evects1.npy",
            &[b2.n_vertices(), K_END],
            &rows(b2.evecs.as_ref().subcols(0, K_END)),
        )?;
        w(
            "evects2.npy",
            &[b1.n_vertices(), K_END],
            &rows(b1.evecs.as_ref().subcols(0, K_END)),
        )?;
        w("A2.npy", &[b1.n_vertices()], &b1.mass)?;
        w("zo_fm.npy", &[K0, K0], &rows(peer_start.c12.as_ref()))?;
        std::fs::write(
            dir.join("zo.json"),
            format!("{{\"nit\": {}, \"step\": {STEP}}}", (K_END - K0) / STEP),
        )
        .map_err(s)?;
        jobs.push(PyJob {
            dir,
            pair: loaded.len(),
        });
        loaded.push(b);
        if jobs.len() >= PY_CHUNK {
            flush(&mut jobs, &mut loaded, &mut acc)?;
        }
        eprintln!(
            "  repro match {}: {}/{} pairs, {:.0} s",
            ds.dir_name(),
            i + 1,
            pairs.len(),
            t0.elapsed().as_secs_f64()
        );
    }
    flush(&mut jobs, &mut loaded, &mut acc)?;
    let mut md = format!(
        "### {} ({} test pairs)\n\n| map | geodesic_error.mean | geodesic_error.sym_mean | conformal_distortion.median | coverage | seconds per pair |\n|---|---:|---:|---:|---:|---:|\n",
        ds.dir_name(),
        pairs.len()
    );
    let mut series = Vec::new();
    for name in &order {
        let Some(a) = acc.get(name) else { continue };
        let _ = writeln!(
            md,
            "| {name} | {:.4} | {:.4} | {} | {:.4} | {:.2} |",
            mean(&a.mean),
            mean(&a.sym),
            fmt_inf(noniso_eval::median(&a.conformal)),
            mean(&a.coverage),
            mean(&a.seconds)
        );
        if let Some(c) = a.pooled() {
            series.push(Series::new(*name, c));
        }
    }
    let fig = format!("match_{}", ds.dir_name());
    crate::repro::write_error_curves(&fig, ds.dir_name(), &series)?;
    let _ = writeln!(md, "\n![](figures/{fig}.svg)\n");
    Ok(md)
}
