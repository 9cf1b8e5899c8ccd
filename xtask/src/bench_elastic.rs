//! `cargo xtask bench elastic [--dataset faust|tosca|both] [--iterations K] [--start zoomout|rhm]
//! [--eta η] [--injective] [--warm-memory | --fresh-memory] [--line-evals N] [--tol T] [--history FILE.tsv] [--degenerate R]`: the elastic correspondence (thesis ch. 4) on the first test pair
//! of FAUST 5k and of TOSCA non-iso 5k, K = 300 outer iterations by default, with the time split
//! between P-steps (projections in R^6), energy/gradient evaluations and the rest of the
//! V-steps (L-BFGS two-loop recursion, line-search vector work, edge masks), and the maps
//! scored against the ground truth before and after.
//!
//! No peer implementation runs here: the authors' code is not public, and GOAST (C++, the
//! energies' origin) is not packaged. The thesis reports 1.5 s per outer iteration and 7.5 min
//! in all on 5K-vertex shapes with a GPU; the goal is K = 300 in at most 2 minutes on 2 cores.

use std::fmt::Write as _;
use std::time::Instant;

use noniso_eval::{Dataset, DatasetPaths, EvalReport, read_test_pairs};
use noniso_match::{BenchmarkPair, Stage, run};
use noniso_mesh::PointwiseMap;
use noniso_refine::Init;
use noniso_refine::elastic::{
    ElasticOptions, ElasticResult, ElasticStart, Model, elastic_with_progress,
};

const USAGE: &str = "usage: cargo xtask bench elastic [--dataset faust|tosca|both] [--iterations K] [--start zoomout|rhm] [--eta η] [--injective] [--warm-memory | --fresh-memory] [--line-evals N] [--tol T (0: all K outer iterations)] [--history FILE.tsv] [--degenerate R] | --argmin";

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn row(name: &str, e: &EvalReport, secs: f64) -> String {
    format!(
        "| {name} | {:.4} | {:.4} | {:.3} | {:.3} | {} | {:.3} | {:.3} | {:.1} |\n",
        e.geodesic_error.as_ref().map_or(f64::NAN, |g| g.mean),
        e.geodesic_error
            .as_ref()
            .and_then(|g| g.sym_mean)
            .unwrap_or(f64::NAN),
        e.conformal_distortion.median,
        e.area_distortion.median,
        e.reversibility
            .as_ref()
            .map_or("–".into(), |r| format!("{:.4}", r.mean)),
        e.mean_curvature_error,
        e.mean_curvature_error_cotan,
        secs
    )
}

pub fn run_bench(args: &[String]) -> Result<(), String> {
    if args.iter().any(|a| a == "--argmin") {
        return argmin_comparison(args);
    }
    let mut sets = vec![Dataset::Faust5k, Dataset::ToscaNoniso5k];
    let mut opts = ElasticOptions::default();
    let mut start_rhm = false;
    let mut history: Option<std::path::PathBuf> = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--dataset" => {
                sets = match it.next().map(String::as_str) {
                    Some("faust") => vec![Dataset::Faust5k],
                    Some("tosca") => vec![Dataset::ToscaNoniso5k],
                    Some("both") => vec![Dataset::Faust5k, Dataset::ToscaNoniso5k],
                    _ => return Err(USAGE.into()),
                }
            }
            "--iterations" => {
                opts.outer_iterations = it.next().and_then(|v| v.parse().ok()).ok_or(USAGE)?
            }
            "--eta" => opts.eta = it.next().and_then(|v| v.parse().ok()).ok_or(USAGE)?,
            "--injective" => opts.model = Model::Injective,
            "--warm-memory" => opts.warm_memory = true,
            "--fresh-memory" => opts.warm_memory = false,
            "--tol" => opts.tol = it.next().and_then(|v| v.parse().ok()).ok_or(USAGE)?,
            "--line-evals" => {
                opts.lbfgs.max_line_evals = it.next().and_then(|v| v.parse().ok()).ok_or(USAGE)?
            }
            "--degenerate" => {
                opts.degenerate = it.next().and_then(|v| v.parse().ok()).ok_or(USAGE)?
            }
            "--history" => history = Some(it.next().ok_or(USAGE)?.into()),
            "--start" => {
                start_rhm = match it.next().map(String::as_str) {
                    Some("rhm") => true,
                    Some("zoomout") => false,
                    _ => return Err(USAGE.into()),
                }
            }
            _ => return Err(format!("unknown argument {a:?}\n{USAGE}")),
        }
    }
    let root = crate::data::data_root();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "## bench elastic: Alg. 4.1 on a 5k ↔ 5k pair (thesis ch. 4)\n\n\
         {} model, α = {}, η = {}, β {:?}, γ = {}, K = {} outer iterations, at most {} L-BFGS iterations per V-step (‖∇F‖ ≤ {:e}); start: {} in both directions (reverse: the nearest-neighbour inverse{}).{} 2 cores.\n",
        match opts.model {
            Model::Bijective => "Bijective (4.6)",
            Model::Injective => "Injective (4.4)",
        },
        opts.alpha,
        opts.eta,
        opts.beta,
        opts.gamma,
        opts.outer_iterations,
        opts.lbfgs.max_iterations,
        opts.lbfgs.grad_tol,
        if start_rhm {
            "automatic ZoomOut 20 → 80 then RHM (200 iterations)"
        } else {
            "automatic ZoomOut 20 → 80"
        },
        if start_rhm {
            " for ZoomOut; RHM's own reverse map"
        } else {
            ""
        },
        if opts.warm_memory {
            " Each V-step's L-BFGS starts from the previous V-step's curvature pairs (the default)."
        } else {
            " Each V-step's L-BFGS starts afresh (`--fresh-memory`)."
        },
    );
    for ds in sets {
        let paths = DatasetPaths::new(&root, ds);
        let pairs = read_test_pairs(paths.test_pairs()).map_err(s)?;
        let (sa, sb) = pairs.first().cloned().ok_or("no test pairs")?;
        eprintln!("bench elastic: {ds:?} {sa} → {sb}");
        let b = BenchmarkPair::load(&root, ds, &sa, &sb, 100).map_err(s)?;
        let p = &b.problem;
        let (m1, m2) = (p.source().mesh(), p.target().mesh());
        let chain = if start_rhm {
            vec![Stage::ZoomOut, Stage::Rhm]
        } else {
            vec![Stage::ZoomOut]
        };
        let t = Instant::now();
        let z = run(
            p,
            &Init::Automatic,
            &chain,
            &crate::repro::pinned_start(),
            &mut |_| {},
        )
        .map_err(s)?;
        let t_start = t.elapsed().as_secs_f64();
        let map21 = match &z.map21 {
            Some(m) => m.clone(),
            None => PointwiseMap::Vertex(
                noniso_refine::problem::nearest_inverse(&z.map12, m1, m2).map_err(s)?,
            ),
        };
        let start = ElasticStart {
            p12: z.map12.to_precise(m2),
            p21: Some(map21.to_precise(m1)),
            v12: None,
            v21: None,
        };
        let t = Instant::now();
        let k_all = opts.outer_iterations;
        let r: ElasticResult = elastic_with_progress(p, &start, &opts, &mut |x| {
            if x.iteration % 25 == 0 || x.iteration == 1 {
                eprintln!(
                    "  elastic {}/{k_all}: E {:.6e}, {:.1} s",
                    x.iteration, x.energy, x.elapsed_s
                );
            }
        })
        .map_err(s)?;
        let t_el = t.elapsed().as_secs_f64();
        let i = &r.info;
        if let Some(h) = &history {
            // One row per outer iteration and direction; the file of the last dataset run.
            let mut tsv = String::from(
                "iteration\tbeta\tenergy\tseconds\tdirection\tinner_iterations\tevaluations\trefreshes\tfailed_line_searches\tgrad_norm\n",
            );
            for h in &i.history {
                for (name, d) in [("forward", &h.forward), ("reverse", &h.reverse)] {
                    let _ = writeln!(
                        tsv,
                        "{}\t{}\t{:.9e}\t{:.4}\t{name}\t{}\t{}\t{}\t{}\t{:.3e}",
                        h.iteration,
                        h.beta,
                        h.energy,
                        h.seconds,
                        d.inner_iterations,
                        d.evaluations,
                        d.refreshes,
                        d.failed_line_searches,
                        d.grad_norm
                    );
                }
            }
            noniso_mesh::io::atomic_write(h, tsv.as_bytes())
                .map_err(|e| format!("{}: {e}", h.display()))?;
        }
        let e0 = b
            .evaluate_with(&PointwiseMap::Precise(start.p12.clone()), Some(&map21))
            .map_err(s)?;
        let out21 = r.map21.clone().map(PointwiseMap::Precise);
        let e1 = b
            .evaluate_with(
                &PointwiseMap::Precise(r.map12.clone()),
                out21.as_ref().or(Some(&map21)),
            )
            .map_err(s)?;
        let inner: Vec<f64> = i
            .history
            .iter()
            .map(|h| (h.forward.inner_iterations + h.reverse.inner_iterations) as f64)
            .collect();
        let mean_inner = inner.iter().sum::<f64>() / inner.len().max(1) as f64;
        let last = i.history.last().ok_or("no iterations")?;
        let _ = writeln!(
            md,
            "### {ds:?} {sa} → {sb} ({} ↔ {} vertices)\n\n\
             | | seconds | share |\n|---|---:|---:|\n\
             | P-steps (R^6 projections, refits) | {:.1} | {:.0} % |\n\
             | energy + gradient evaluations ({} in all, {} of them refreshes after an edge-set change; {:.2} ms each) | {:.1} | {:.0} % |\n\
             | rest of the V-steps (two-loop recursion, line-search vectors, edge masks) | {:.1} | {:.0} % |\n\
             | records (all terms per iteration) | {:.1} | {:.0} % |\n\
             | **{} outer iterations** ({}) | **{:.1}** ({:.2} s each) | |\n\n\
             L-BFGS iterations per outer iteration (both V-steps): {:.1} on average; admissible edges at the end: {:.4} / {:.4}; last energy {:.6e}. The start took {:.1} s.\n\n\
             | map M1 → M2 | geodesic error | sym | conformal median | area median | reversibility | mean-curvature error (fit) | (cotangent) | seconds |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n{}{}",
            m1.n_vertices(),
            m2.n_vertices(),
            i.time_p_s,
            100.0 * i.time_p_s / t_el,
            i.evaluations,
            i.refreshes,
            1e3 * i.time_eval_s / i.evaluations.max(1) as f64,
            i.time_eval_s,
            100.0 * i.time_eval_s / t_el,
            i.time_v_s - i.time_eval_s,
            100.0 * (i.time_v_s - i.time_eval_s) / t_el,
            t_el - i.time_p_s - i.time_v_s,
            100.0 * (t_el - i.time_p_s - i.time_v_s) / t_el,
            i.iterations,
            if i.converged {
                "converged"
            } else {
                "iteration limit"
            },
            t_el,
            t_el / i.iterations.max(1) as f64,
            mean_inner,
            last.forward.admissible,
            last.reverse.admissible,
            last.energy,
            t_start,
            row("start", &e0, t_start),
            row("elastic", &e1, t_el),
        );
    }
    let _ = writeln!(
        md,
        "Command: `{}`.\n",
        crate::repro::command_line("bench elastic", args)
    );
    println!("{md}");
    Ok(())
}

/// The first V-step of the injective model on a pair: F(V) = α W_mem + η W_bnd + β ‖V − P12 V2‖²_A1,
/// evaluated by the same code for both minimizers.
struct FitProblem<'a> {
    r: &'a noniso_refine::elastic::Reference,
    m: noniso_refine::elastic::Material,
    alpha: f64,
    eta: f64,
    beta: f64,
    fit: &'a [f64],
    /// The admissible edges at the start (fixed, as within one line search of the solver).
    mask: &'a [bool],
    evals: &'a std::cell::Cell<usize>,
    grads: &'a std::cell::Cell<usize>,
}

impl FitProblem<'_> {
    fn value(&self, x: &[f64], g: Option<&mut [f64]>) -> f64 {
        use noniso_refine::elastic::Bending;
        let a = self.r.mass();
        match g {
            Some(g) => {
                g.iter_mut().for_each(|v| *v = 0.0);
                let mut e = self.alpha * self.r.membrane(&self.m, x, Some((g, self.alpha)));
                e += self.eta
                    * self
                        .r
                        .bending(Bending::Cosine, x, Some(self.mask), Some((g, self.eta)));
                for i in 0..a.len() {
                    for d in 0..3 {
                        let r = x[3 * i + d] - self.fit[3 * i + d];
                        e += self.beta * a[i] * r * r;
                        g[3 * i + d] += 2.0 * self.beta * a[i] * r;
                    }
                }
                e
            }
            None => {
                let mut e = self.alpha * self.r.membrane(&self.m, x, None);
                e += self.eta * self.r.bending(Bending::Cosine, x, Some(self.mask), None);
                for i in 0..a.len() {
                    for d in 0..3 {
                        e += self.beta * a[i] * (x[3 * i + d] - self.fit[3 * i + d]).powi(2);
                    }
                }
                e
            }
        }
    }
}

impl noniso_refine::elastic::Objective for FitProblem<'_> {
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        self.grads.set(self.grads.get() + 1);
        self.value(x, Some(g))
    }
}

impl argmin::core::CostFunction for FitProblem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        self.evals.set(self.evals.get() + 1);
        Ok(self.value(x, None))
    }
}

impl argmin::core::Gradient for FitProblem<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, x: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        self.grads.set(self.grads.get() + 1);
        let mut g = vec![0.0; x.len()];
        self.value(x, Some(&mut g));
        Ok(g)
    }
}

/// Our L-BFGS against argmin's (More–Thuente line search, c1 = 1e-4, c2 = 0.9, memory 10) on
/// the first V-step of the FAUST pair, 50 iterations each, from the same start.
pub fn argmin_comparison(args: &[String]) -> Result<(), String> {
    use noniso_refine::elastic::{
        Bending, BendingWeight, LbfgsOptions, Material, Reference, energy,
    };
    let _ = args;
    let root = crate::data::data_root();
    let paths = DatasetPaths::new(&root, Dataset::Faust5k);
    let pairs = read_test_pairs(paths.test_pairs()).map_err(s)?;
    let (sa, sb) = pairs.first().cloned().ok_or("no test pairs")?;
    let b = BenchmarkPair::load(&root, Dataset::Faust5k, &sa, &sb, 100).map_err(s)?;
    let p = &b.problem;
    let (m1, m2) = (p.source().mesh(), p.target().mesh());
    let z = run(
        p,
        &Init::Automatic,
        &[Stage::ZoomOut],
        &crate::repro::pinned_start(),
        &mut |_| {},
    )
    .map_err(s)?;
    let fit: Vec<f64> = energy::flatten(&z.map12.to_precise(m2).images(m2));
    let r = Reference::new(m1, BendingWeight::Thesis).map_err(s)?;
    let _ = Bending::Cosine;
    let (ce, cg) = (std::cell::Cell::new(0usize), std::cell::Cell::new(0usize));
    let mask = r.admissible(&fit, 1e-6);
    let prob = |beta: f64| {
        ce.set(0);
        cg.set(0);
        FitProblem {
            r: &r,
            m: Material::default(),
            alpha: 20.0,
            eta: 0.002,
            beta,
            fit: &fit,
            mask: &mask,
            evals: &ce,
            grads: &cg,
        }
    };
    let mut md = format!(
        "## bench elastic --argmin: the V-step minimizer, ours against argmin 0.10\n\nThe first V-step of the injective model on FAUST {sa} → {sb} (unit area): F(V) = 20 W_mem + 0.002 W_bnd (over the edges admissible at the start) + β ‖V − P12 V2‖²_A1 from V = P12 V2 (the automatic ZoomOut map), 50 iterations at most, memory 10, strong Wolfe c1 = 1e-4, c2 = 0.9 for both: ours (bracketing + cubic zoom, one energy-and-gradient call per trial step) and argmin's L-BFGS with its More–Thuente line search (separate cost and gradient calls). Median of 3 runs.\n\n| β | minimizer | F start | F after | iterations | energy-only calls | energy + gradient calls | seconds |\n|---:|---|---:|---:|---:|---:|---:|---:|\n"
    );
    for beta in [1e3, 2e5] {
        let mut ours = Vec::new();
        let mut theirs = Vec::new();
        for _ in 0..3 {
            let mut pr = prob(beta);
            let mut x = fit.clone();
            let t = Instant::now();
            let rep = noniso_refine::elastic::minimize(&mut pr, &mut x, &LbfgsOptions::default());
            ours.push((
                t.elapsed().as_secs_f64(),
                rep.f0,
                rep.f,
                rep.iterations,
                pr.evals.get(),
                pr.grads.get(),
            ));
            let pr = prob(beta);
            let f0 = pr.value(&fit, None);
            let ls = argmin::solver::linesearch::MoreThuenteLineSearch::new()
                .with_c(1e-4, 0.9)
                .map_err(s)?;
            let solver = argmin::solver::quasinewton::LBFGS::new(ls, 10)
                .with_tolerance_grad(1e-8)
                .map_err(s)?;
            let t = Instant::now();
            let res = argmin::core::Executor::new(pr, solver)
                .configure(|st| st.param(fit.clone()).max_iters(50))
                .run()
                .map_err(s)?;
            let secs = t.elapsed().as_secs_f64();
            use argmin::core::State;
            let st = res.state();
            theirs.push((
                secs,
                f0,
                st.get_best_cost(),
                st.get_iter() as usize,
                ce.get(),
                cg.get(),
            ));
        }
        for (name, runs) in [
            ("noniso (ours)", &mut ours),
            ("argmin LBFGS + MoreThuente", &mut theirs),
        ] {
            runs.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (t, f0, f, it, ev, gr) = runs[1];
            let _ = writeln!(
                md,
                "| {beta:e} | {name} | {f0:.6e} | {f:.6e} | {it} | {ev} | {gr} | {t:.3} |"
            );
        }
    }
    let _ = writeln!(md, "\nCommand: `cargo xtask bench elastic --argmin`.\n");
    let _ = m1;
    println!("{md}");
    Ok(())
}
