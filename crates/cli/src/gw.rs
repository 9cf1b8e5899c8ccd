//! `noniso gw SRC [TGT | --grid 32] -o plan.npy`: entropic Gromov–Wasserstein (thesis ch. 5,
//! Alg. C.1) between a shape sampled as in §5.2.2 (n points, 5-NN graph geodesics normalized by
//! their maximum, cluster-area measure) and another shape or the distorted 32 × 32 grid of the
//! metric alignment layer. Writes the plan Γ (n0 × n, target rows) as `.npy`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_gw::{
    GridOptions, GwOptions, GwProblem, SamplingOptions, entropic_gw, grid_metric, sample_shape,
};
use serde_json::json;

use crate::common::{MeshFlags, write_fmap};
use crate::util::{CliError, print_json};

/// Arguments of `noniso gw`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Source shape (sampled to --points points).
    pub src: PathBuf,
    /// Target shape (omit with --grid).
    #[arg(required_unless_present = "grid", conflicts_with = "grid")]
    pub tgt: Option<PathBuf>,
    /// Target = the distorted grid with this side (§5.2.2: 32).
    #[arg(long)]
    pub grid: Option<usize>,
    /// Points sampled per shape (§5.2.2: about 1000).
    #[arg(long, default_value_t = 1000)]
    pub points: usize,
    /// Entropic regularization α with max-normalized distances (§5.2.2: 0.005).
    #[arg(long, default_value_t = 0.005)]
    pub alpha: f64,
    /// Outer iterations I.
    #[arg(long, default_value_t = 50)]
    pub iterations: usize,
    /// Run every product of the cost update in f64 (default: f32 increments between exact f64
    /// recomputations; plans agree with the all-f64 run to ~6e-10 in L1).
    #[arg(long)]
    pub exact_f64: bool,
    /// Fixed Sinkhorn over-relaxation ω in [1, 2) instead of the adaptive one (1 = Alg. C.1
    /// verbatim).
    #[arg(long)]
    pub omega: Option<f64>,
    /// Output plan (.npy, n0 × n).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print a JSON report.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub mesh_flags: MeshFlags,
}

pub fn run(a: Args) -> Result<ExitCode, CliError> {
    let t0 = Instant::now();
    let mut so = SamplingOptions::default();
    so.n = a.points;
    let src = crate::common::load_mesh(&a.src, &a.mesh_flags)?;
    let s = sample_shape(&src, &so)?;
    let (d0, mu0, target) = match (&a.tgt, a.grid) {
        (Some(t), None) => {
            let m = crate::common::load_mesh(t, &a.mesh_flags)?;
            let ts = sample_shape(&m, &so)?;
            (ts.d, ts.mu, t.display().to_string())
        }
        (None, Some(side)) => {
            let mut go = GridOptions::default();
            go.side = side;
            let (d, mu) = grid_metric(&go);
            (d, mu, format!("grid {side}x{side}"))
        }
        _ => return Err("give a target mesh or --grid SIDE".into()),
    };
    let t_setup = t0.elapsed().as_secs_f64();
    let mut go = GwOptions::default();
    go.alpha = a.alpha;
    go.iterations = a.iterations;
    go.mixed_precision = !a.exact_f64;
    if let Some(w) = a.omega {
        go.sinkhorn.overrelaxation = w;
        go.sinkhorn.adaptive = false;
    }
    let p = GwProblem::new(d0.as_ref(), s.d.as_ref(), &mu0, &s.mu)?;
    let t = Instant::now();
    let r = entropic_gw(&p, None, &go)?;
    let t_gw = t.elapsed().as_secs_f64();
    write_fmap(&a.output, &r.gamma)?;
    let out = json!({
        "source": a.src.display().to_string(),
        "target": target,
        "n": s.d.nrows(),
        "n0": d0.nrows(),
        "alpha": a.alpha,
        "gw_objective": r.gw_loss,
        "entropy": r.entropy,
        "iterations": r.info.iterations,
        "sinkhorn_iterations": r.info.sinkhorn_iterations,
        "converged": r.info.all_projections_converged,
        "precision": if a.exact_f64 { "f64" } else { "mixed (f32 increments, f64 refresh every 10 iterations or 0.1 accumulated change)" },
        "sinkhorn_overrelaxation": r.info.history.last().map(|h| h.sinkhorn.overrelaxation),
        "plan_shape": [r.gamma.nrows(), r.gamma.ncols()],
        "output": a.output.display().to_string(),
        "timings": {"setup_s": t_setup, "gw_s": t_gw, "total_s": t0.elapsed().as_secs_f64()},
    });
    if a.json {
        print_json(&out);
    } else {
        println!(
            "gw: {} ({} points) -> {target} ({} points): objective {:.6e}, {} iterations, {:.2} s -> {}",
            a.src.display(),
            s.d.nrows(),
            d0.nrows(),
            r.gw_loss,
            r.info.iterations,
            t0.elapsed().as_secs_f64(),
            a.output.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
