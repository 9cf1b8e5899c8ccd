//! Times entropic GW on the thesis's layer workload (§5.2.2): FAUST `tr_reg_000` sampled to
//! n = 1000 points onto the 32 × 32 distorted grid, I = 50 iterations.
//!
//! `cargo run --release -p noniso-gw --example layer_run -- ALPHA [REPS]`
//! reads `$NONISO_DATA/faust_5k/vtx_5k/tr_reg_000.off` (default `NONISO_DATA=../shared/data`)
//! and prints one line per repetition: wall time, GW objective, Sinkhorn sweeps. Used to
//! alternate two builds of the solver on the same host (docs/benchmarks.md).
use noniso_gw::{GridOptions, GwOptions, GwProblem, SamplingOptions, entropic_gw};
use std::path::PathBuf;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: layer_run ALPHA [REPS]";
    let alpha: f64 = args.get(1).ok_or(usage)?.parse()?;
    let reps: usize = args.get(2).map_or(Ok(1), |x| x.parse())?;
    let data = std::env::var_os("NONISO_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared/data"));
    let path = data.join("faust_5k/vtx_5k/tr_reg_000.off");
    let mesh = noniso_mesh::io::read_mesh(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut so = SamplingOptions::default();
    so.n = 1000;
    let shape = noniso_gw::sample_shape(&mesh, &so)?;
    let (d0, mu0) = noniso_gw::grid_metric(&GridOptions::default());
    let p = GwProblem::new(d0.as_ref(), shape.d.as_ref(), &mu0, &shape.mu)?;
    let o = GwOptions::with(alpha, 50);
    for _ in 0..reps {
        let t = Instant::now();
        let r = entropic_gw(&p, None, &o)?;
        println!(
            "alpha {alpha}: {:.3} s, GW objective {:.12}, {} Sinkhorn sweeps",
            t.elapsed().as_secs_f64(),
            r.gw_loss,
            r.info.sinkhorn_iterations
        );
    }
    Ok(())
}
