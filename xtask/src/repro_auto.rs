//! `cargo xtask repro auto-start [--pairs N] [--dataset faust|tosca|both] [--variants I,J,..]`:
//! how the weights of the automatic (descriptor-only)
//! start were chosen. On N test pairs spread over FAUST 5k and over TOSCA non-iso 5k, each
//! variant of the estimate's weights gives a k0 = 20 map that ZoomOut takes to k = 80 (the
//! `noniso match --method zoomout` chain); the table lists the mean geodesic error before and
//! after ZoomOut per dataset. A run on one dataset or on some variants (0-based indices into
//! the table) is written to `target/repro-auto-start-partial.md`, not to the docs.

use std::fmt::Write as _;
use std::time::Instant;

use noniso_eval::{Dataset, DatasetPaths, read_test_pairs};
use noniso_match::{BenchmarkPair, MatchOptions, Stage, run};
use noniso_mesh::PointwiseMap;
use noniso_refine::Init;
use noniso_spectral::fmap::{AutoFmapOptions, VertexRecovery};

use crate::repro::{spread, write_section};

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

struct Variant {
    name: String,
    opts: AutoFmapOptions,
}

fn variants() -> Vec<Variant> {
    let mut out = Vec::new();
    let mut add = |name: &str, orient: f64, dcomm: f64, stride: usize| {
        let mut o = AutoFmapOptions::default();
        o.estimate.orient_mu = orient;
        o.estimate.descr_comm_mu = dcomm;
        o.estimate.descr_comm_stride = stride;
        out.push(Variant {
            name: name.to_string(),
            opts: o,
        });
    };
    add("descriptors + Laplacian only", 0.0, 0.0, 5);
    add("commutativity 1 (every 5th), no orientation", 0.0, 1.0, 5);
    add("commutativity 1 (every 5th), orientation 0.1", 0.1, 1.0, 5);
    add(
        "commutativity 1 (every 5th), orientation 0.03",
        0.03,
        1.0,
        5,
    );
    add(
        "commutativity 1 (every 5th), orientation 0.01",
        0.01,
        1.0,
        5,
    );
    add("commutativity 1 (all 100), orientation 0.1", 0.1, 1.0, 1);
    add("commutativity 1 (all 100), orientation 0.03", 0.03, 1.0, 1);
    add("commutativity 1 (all 100), orientation 0.01", 0.01, 1.0, 1);
    add(
        "commutativity 1 (all 100), orientation 0.003",
        0.003,
        1.0,
        1,
    );
    out
}

pub fn run_repro(args: &[&str]) -> Result<(), String> {
    let mut n_pairs = 12usize;
    let mut which = "both".to_string();
    let mut pick: Option<Vec<usize>> = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match *a {
            "--pairs" => n_pairs = it.next().and_then(|x| x.parse().ok()).ok_or("--pairs N")?,
            "--dataset" => which = it.next().ok_or("--dataset faust|tosca|both")?.to_string(),
            "--variants" => {
                let list = it.next().ok_or("--variants I,J,..")?;
                let idx: Result<Vec<usize>, _> = list.split(',').map(str::parse).collect();
                pick = Some(idx.map_err(|_| format!("--variants {list:?}: expected I,J,.."))?);
            }
            _ => return Err(format!("unknown argument {a:?}")),
        }
    }
    let t0 = Instant::now();
    let root = crate::data::data_root();
    let all = variants();
    let n_all = all.len();
    let partial = which != "both" || pick.is_some();
    let vs: Vec<Variant> = match &pick {
        None => all,
        Some(idx) => {
            if let Some(bad) = idx.iter().find(|&&i| i >= n_all) {
                return Err(format!("--variants: {bad} is not below {n_all}"));
            }
            all.into_iter()
                .enumerate()
                .filter(|(i, _)| idx.contains(i))
                .map(|(_, v)| v)
                .collect()
        }
    };
    let sets: Vec<Dataset> = match which.as_str() {
        "faust" => vec![Dataset::Faust5k],
        "tosca" => vec![Dataset::ToscaNoniso5k],
        "both" => vec![Dataset::Faust5k, Dataset::ToscaNoniso5k],
        _ => {
            return Err(format!(
                "--dataset {which:?}: expected faust, tosca or both"
            ));
        }
    };
    // sums[variant][dataset] = (before, after, seconds of the start)
    let mut sums = vec![vec![(0.0f64, 0.0f64, 0.0f64); 2]; vs.len()];
    let mut counts = [0usize; 2];
    let mut selected = [[0.0f64; 3]; 2];
    let mut opts = MatchOptions::default();
    opts.k0 = 20;
    opts.k = 80;
    for &ds in &sets {
        // Columns: 0 FAUST, 1 TOSCA, whichever datasets run.
        let d = usize::from(ds != Dataset::Faust5k);
        let paths = DatasetPaths::new(&root, ds);
        let pairs = spread(&read_test_pairs(paths.test_pairs()).map_err(s)?, n_pairs);
        for (i, (a, b)) in pairs.iter().enumerate() {
            eprintln!(
                "repro auto-start: {ds:?} {}/{} {a} → {b}",
                i + 1,
                pairs.len()
            );
            let bp = BenchmarkPair::load(&root, ds, a, b, 100).map_err(s)?;
            let p = &bp.problem;
            let (m1, m2) = (p.source().mesh(), p.target().mesh());
            // Per variant: (error after ZoomOut, agreement of the start, agreement after).
            let mut per: Vec<(f64, f64, f64)> = Vec::new();
            for (v, var) in vs.iter().enumerate() {
                let mut o = opts.clone();
                o.auto = var.opts.clone();
                let t = Instant::now();
                let c = Init::Automatic.start_fmap(p, o.k0, &o.auto).map_err(s)?;
                let t_start = t.elapsed().as_secs_f64();
                let v0 = c
                    .to_vertex_map(
                        p.basis1(),
                        p.basis2(),
                        p.target().mesh(),
                        VertexRecovery::Obcs,
                    )
                    .map_err(s)?;
                let z = run(p, &Init::fmap(c), &[Stage::ZoomOut], &o, &mut |_| {}).map_err(s)?;
                let err = |m: &PointwiseMap| -> Result<f64, String> {
                    Ok(bp
                        .evaluate(m)
                        .map_err(s)?
                        .geodesic_error
                        .map_or(f64::NAN, |g| g.mean))
                };
                let v0 = PointwiseMap::Vertex(v0);
                let e0 = err(&v0)?;
                let e1 = err(&z.map12)?;
                per.push((
                    e1,
                    v0.orientation_agreement(m1, m2),
                    z.map12.orientation_agreement(m1, m2),
                ));
                let acc = &mut sums[v][d];
                acc.0 += e0;
                acc.1 += e1;
                acc.2 += t_start;
            }
            // Choosing among the variants run by the orientation agreement (no ground truth),
            // of the start or after ZoomOut, and the best error (an oracle, for reference).
            let pick = |key: &dyn Fn(&(f64, f64, f64)) -> f64| {
                per.iter()
                    .max_by(|x, y| key(x).total_cmp(&key(y)))
                    .map_or(f64::NAN, |x| x.0)
            };
            let chosen = [pick(&|x| x.1), pick(&|x| x.2), pick(&|x| -x.0)];
            for (acc, c) in selected[d].iter_mut().zip(chosen) {
                *acc += c;
            }
            eprintln!(
                "repro auto-start: {a} → {b}: {}",
                per.iter()
                    .map(|x| format!("{:.4} (agreement {:.3} → {:.3})", x.0, x.1, x.2))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            counts[d] += 1;
        }
    }
    let mut md =
        String::from("## auto-start: the weights of the automatic (descriptor-only) start\n\n");
    let _ = writeln!(
        md,
        "WKS (100 energies from 100 eigenpairs) on both shapes, C12 at k0 = 20 estimated with descriptor preservation 0.1 and Laplacian commutativity 1e-3 (pyFM's `fit` weights) plus the variant's descriptor commutativity (Nogneng & Ovsjanikov 2017) and orientation term (Ren et al. 2018), then ZoomOut 20 → 80 (step 1, the published recovery). Mean over {} FAUST 5k and {} TOSCA non-iso 5k test pairs (spread over the lists) of the per-pair mean geodesic error ÷ √area (direct, not symmetry-aware); start seconds per pair.\n",
        counts[0], counts[1]
    );
    let _ = writeln!(
        md,
        "| variant | FAUST start | FAUST after ZoomOut | TOSCA start | TOSCA after ZoomOut | start s (FAUST / TOSCA) |\n|---|---:|---:|---:|---:|---:|"
    );
    for (v, var) in vs.iter().enumerate() {
        let f = |d: usize, k: usize| {
            if counts[d] == 0 {
                return f64::NAN;
            }
            let x = sums[v][d];
            let val = [x.0, x.1, x.2][k];
            val / counts[d] as f64
        };
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.2} / {:.2} |",
            var.name,
            f(0, 0),
            f(0, 1),
            f(1, 0),
            f(1, 1),
            f(0, 2),
            f(1, 2)
        );
    }
    if vs.len() > 1 {
        let names = ["the start's", "the ZoomOut map's"];
        for (k, name) in names.iter().enumerate() {
            let f = |d: usize| selected[d][k] / counts[d] as f64;
            let _ = writeln!(
                md,
                "| per pair, the variant of highest orientation agreement of {name} | — | {:.4} | — | {:.4} | (all run) |",
                f(0),
                f(1)
            );
        }
        let f = |d: usize| selected[d][2] / counts[d] as f64;
        let _ = writeln!(
            md,
            "| per pair, the variant of lowest error (an oracle, for reference) | — | {:.4} | — | {:.4} | |",
            f(0),
            f(1)
        );
    }
    let _ = writeln!(
        md,
        "\nCommand: `{}` ({:.0} s).\n",
        crate::repro::command_line("repro auto-start", args),
        t0.elapsed().as_secs_f64()
    );
    if partial {
        crate::repro::write_partial("auto-start", &md)?;
    } else {
        write_section("31_auto_start", &md)?;
    }
    println!("{md}");
    Ok(())
}
