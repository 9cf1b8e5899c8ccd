//! `noniso gw SRC [TGT | --grid 32] -o plan.npy`: entropic Gromov–Wasserstein (thesis ch. 5,
//! Alg. C.1) between a shape sampled as in §5.2.2 (n points, 5-NN graph geodesics normalized by
//! their maximum, cluster-area measure) and another shape or the distorted 32 × 32 grid of the
//! metric alignment layer. Writes the plan as `.npy` (n0 × n, target rows): by default the
//! density Γ of the thesis (Γμ = 1, Γᵀμ0 = 1), with `--coupling` the coupling π = \[μ0\]Γ\[μ\]
//! (POT's `T`, marginals μ0 and μ). `--samples FILE.npz` writes the sample points the columns
//! (and, for a mesh target, the rows) refer to.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_gw::{
    GridOptions, GwOptions, GwProblem, SampledShape, SamplingOptions, distorted_grid_points,
    entropic_gw_with_progress, grid_metric, sample_shape,
};
use serde_json::json;

use crate::common::{MeshFlags, write_fmap};
use crate::util::{CliError, print_json, progress};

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
    /// Start each Sinkhorn projection from the previous potentials as they are (default: from
    /// their linear extrapolation, which saves 20–30 % of the sweeps; same plans to ~1e-9).
    #[arg(long)]
    pub no_extrapolation: bool,
    /// Fixed Sinkhorn over-relaxation ω in [1, 2) instead of the adaptive one (1 = Alg. C.1
    /// verbatim).
    #[arg(long)]
    pub omega: Option<f64>,
    /// Proximal step η ∈ (0, 1] of Alg. C.1 (1 = the fixed-point iteration).
    #[arg(long, default_value_t = 1.0)]
    pub eta: f64,
    /// Stop early once ‖π^i − π^{i−1}‖₁ falls below this (0 = always run --iterations).
    #[arg(long, default_value_t = 0.0)]
    pub tol: f64,
    /// Output plan (.npy, n0 × n): the density Γ (Γμ = 1, Γᵀμ0 = 1) unless --coupling.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write the coupling π = \[μ0\]Γ\[μ\] (POT's `T`, marginals μ0 and μ) instead of Γ.
    #[arg(long)]
    pub coupling: bool,
    /// Also write the samples as .npz: `source_positions` (n × 3, in the unit-area frame the
    /// command works in), `source_faces` (n, 0-based face of each sample), `source_bary`
    /// (n × 3, weights of the face's corners), `source_mu` (n), and the same `target_*` arrays
    /// for a mesh target or `grid_positions` (n0 × 2) and `grid_mu` (n0) for --grid.
    #[arg(long)]
    pub samples: Option<PathBuf>,
    /// Print a JSON report.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub mesh_flags: MeshFlags,
}

pub fn run(a: Args) -> Result<ExitCode, CliError> {
    crate::util::check_outputs(
        &[
            ("SRC", Some(a.src.as_path())),
            ("TGT", a.tgt.as_deref()),
            ("--samples", a.samples.as_deref()),
        ],
        &[("-o", Some(a.output.as_path()))],
    )?;
    let t0 = Instant::now();
    if !(a.eta > 0.0 && a.eta <= 1.0) {
        return Err(format!("--eta must lie in (0, 1], got {}", a.eta).into());
    }
    if !(a.tol >= 0.0 && a.tol.is_finite()) {
        return Err(format!("--tol must be finite and >= 0, got {}", a.tol).into());
    }
    if !(a.alpha >= 1e-8 && a.alpha.is_finite()) {
        return Err(format!(
            "--alpha must be finite and at least 1e-8, got {}: below that the entropic problem underflows and Sinkhorn cannot converge (§5.2.1 uses 0.005; log-domain Sinkhorn was measured to converge down to 2e-4)",
            a.alpha
        )
        .into());
    }
    if a.grid.is_some_and(|g| g < 2) {
        return Err(format!(
            "--grid {} is too small: the grid needs at least 2 × 2 points (§5.2.2 uses 32)",
            a.grid.unwrap_or(0)
        )
        .into());
    }
    let mut so = SamplingOptions::default();
    so.n = a.points;
    let src = crate::common::load_connected(&a.src, &a.mesh_flags)?
        .mesh()
        .scaled_to_unit_area()
        .0;
    let s = sample_shape(&src, &so)?;
    let mut sample_arrays: Vec<(String, Vec<usize>, Vec<f64>)> = sample_arrays_of("source", &s);
    let (d0, mu0, target) = match (&a.tgt, a.grid) {
        (Some(t), None) => {
            let m = crate::common::load_connected(t, &a.mesh_flags)?
                .mesh()
                .scaled_to_unit_area()
                .0;
            let ts = sample_shape(&m, &so)?;
            sample_arrays.extend(sample_arrays_of("target", &ts));
            (ts.d, ts.mu, t.display().to_string())
        }
        (None, Some(side)) => {
            let mut go = GridOptions::default();
            go.side = side;
            let (d, mu) = grid_metric(&go);
            let pts = distorted_grid_points(&go);
            sample_arrays.push((
                "grid_positions".into(),
                vec![pts.len(), 2],
                pts.iter().flatten().copied().collect(),
            ));
            sample_arrays.push(("grid_mu".into(), vec![mu.len()], mu.clone()));
            (d, mu, format!("grid {side}x{side}"))
        }
        _ => return Err("give a target mesh or --grid SIDE".into()),
    };
    let t_setup = t0.elapsed().as_secs_f64();
    let mut go = GwOptions::default();
    go.alpha = a.alpha;
    go.iterations = a.iterations;
    go.mixed_precision = !a.exact_f64;
    go.extrapolate_potentials = !a.no_extrapolation;
    go.eta = a.eta;
    go.tol = a.tol;
    if let Some(w) = a.omega {
        go.sinkhorn.overrelaxation = w;
        go.sinkhorn.adaptive = false;
    }
    let p = GwProblem::new(d0.as_ref(), s.d.as_ref(), &mu0, &s.mu)?;
    let t = Instant::now();
    let pb = progress(go.iterations as u64, "gw");
    let r = entropic_gw_with_progress(&p, None, &go, &mut |i, h| {
        pb.set_position(i as u64);
        pb.set_message(format!(
            "{} sweeps, change {:.2e}",
            h.sinkhorn.iterations, h.change
        ));
    })?;
    pb.finish_and_clear();
    let t_gw = t.elapsed().as_secs_f64();
    if !r.gw_loss.is_finite() || r.gamma.col_iter().any(|c| c.iter().any(|x| !x.is_finite())) {
        return Err(format!(
            "entropic GW gave a non-finite plan (objective {}) at --alpha {}: the entropic kernel underflowed; raise --alpha (§5.2.1 uses 0.005)",
            r.gw_loss, a.alpha
        )
        .into());
    }
    if !r.info.all_projections_converged {
        eprintln!(
            "noniso gw: warning: not every Sinkhorn projection reached its marginal tolerance (alpha {}); the plan's marginals are approximate. Raise --alpha or the iteration budget.",
            a.alpha
        );
    }
    let plan = if a.coupling {
        r.coupling(&mu0, &s.mu)
    } else {
        r.gamma.clone()
    };
    write_fmap(&a.output, &plan)?;
    if let Some(path) = &a.samples {
        let refs: Vec<(&str, &[usize], &[f64])> = sample_arrays
            .iter()
            .map(|(n, sh, d)| (n.as_str(), sh.as_slice(), d.as_slice()))
            .collect();
        noniso_mesh::io::npy::write_npz(path, &refs)?;
    }
    let out = json!({
        "source": a.src.display().to_string(),
        "target": target,
        "n": s.d.nrows(),
        "n0": d0.nrows(),
        "alpha": a.alpha,
        "eta": a.eta,
        "tol": a.tol,
        "gw_objective": r.gw_loss,
        "entropy": r.entropy,
        "iterations": r.info.iterations,
        "sinkhorn_iterations": r.info.sinkhorn_iterations,
        "exact_f64_products": r.info.exact_products,
        "converged": r.info.all_projections_converged,
        "precision": if a.exact_f64 { "f64" } else { "mixed (f32 increments, f64 refresh every 10 iterations or 0.1 accumulated change)" },
        "sinkhorn_overrelaxation": r.info.history.last().map(|h| h.sinkhorn.overrelaxation),
        "extrapolated_potentials": go.extrapolate_potentials,
        "stopped_early": r.info.stopped_early,
        "plan_shape": [r.gamma.nrows(), r.gamma.ncols()],
        "plan_kind": if a.coupling {
            "coupling pi = diag(mu0) Gamma diag(mu): rows sum to mu0, columns to mu"
        } else {
            "density Gamma: Gamma mu = 1, Gamma^T mu0 = 1; coupling pi = diag(mu0) Gamma diag(mu)"
        },
        "output": a.output.display().to_string(),
        "samples": a.samples.as_ref().map(|p| p.display().to_string()),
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

/// The `.npz` arrays describing one sampled shape (prefix `source` or `target`).
fn sample_arrays_of(prefix: &str, s: &SampledShape) -> Vec<(String, Vec<usize>, Vec<f64>)> {
    let n = s.points.len();
    vec![
        (
            format!("{prefix}_positions"),
            vec![n, 3],
            s.positions.iter().flatten().copied().collect(),
        ),
        (
            format!("{prefix}_faces"),
            vec![n],
            s.points.iter().map(|p| f64::from(p.face)).collect(),
        ),
        (
            format!("{prefix}_bary"),
            vec![n, 3],
            s.points.iter().flat_map(|p| p.bary).collect(),
        ),
        (format!("{prefix}_mu"), vec![n], s.mu.clone()),
    ]
}
