//! `cargo xtask`: data checks, the integration suite, benchmarks and reproductions.

mod bench_dnd;
mod bench_eigen;
mod bench_elastic;
mod bench_gw;
mod bench_match;
mod bench_mesh;
mod bench_project;
mod bench_rhm;
mod check_pyfm;
mod data;
mod fuzz;
mod pyenv;
mod repro;
mod repro_auto;
mod repro_dnd;
mod repro_elastic;
mod repro_elastic_figs;
mod repro_gw;
mod repro_match;
mod repro_rhm;
mod repro_rhm_figs;
mod repro_rhm_lm;
mod repro_rhm_more;
mod suite;
mod tsne;

use std::process::ExitCode;

const USAGE: &str = "usage: cargo xtask <command>

commands:
  ci                 what .ci/run does: fmt check, clippy, tests, quick real-data checks
  fixtures           regenerate fixtures/ from the generators in noniso-mesh
  check pyfm         our C12 equals pyFM's FM_12 of the same map, recoveries and ZoomOut
                     agree with pyFM's (pyFM in the venv)
  data check         load and validate every mesh under the data directory, print a table
  repro <id>         reproduce a figure/table of the thesis into docs/ (baselines, fig2.2, fig2.3,
                     fig2.5, fig2.9, fig2.11, sec2.3.2, heads, match, auto-start, fig5.2, fig5.4, fig5.8,
                     fig5.9, table5 [--learning])
  suite [--quick]    integration suite on real data; fails when a figure is worse than its floor
  bench dnd          DND deblurring vs pyFM's precise conversion on a tosca_noniso pair
  bench eigen        Laplace–Beltrami eigenpairs vs scipy eigsh (k = 50, 100, 200)
  bench gw           entropic GW vs POT (objective agreement and time)
  bench match        ZoomOut and the zoomout,dnd chain vs pyFM on a FAUST 5k pair
  bench rhm          RHM vs the NumPy RHM port (same energy, same start) on a FAUST and a TOSCA pair
  bench elastic      elastic correspondence (ch. 4), K = 300 on a FAUST and a TOSCA 5k pair, time split and maps scored
  bench project      projection in R^k vs exhaustive search, nearest vertex and pyFM
  bench mesh         load + W + A + heat setup on single/igea.ply vs robust-laplacian/scipy
  fuzz [--seconds S] [--seed N]
                     bounded mutation fuzzing of every reader (no panic, hang or outsized allocation)

data directory: $NONISO_DATA, default ../shared/data (relative to the workspace root)";

/// The system allocator, recording the largest request while `cargo xtask fuzz` runs.
#[global_allocator]
static GLOBAL: fuzz::Tracking = fuzz::Tracking;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let res = match args
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>()
        .as_slice()
    {
        ["data", "check", rest @ ..] => data::check(rest),
        ["fixtures"] => write_fixtures(),
        ["ci"] => ci(),
        ["check", "pyfm", rest @ ..] => check_pyfm::run(rest),
        ["bench", "mesh", rest @ ..] => bench_mesh::run(rest),
        ["bench", "dnd", rest @ ..] => bench_dnd::run(rest),
        ["bench", "gw", rest @ ..] => bench_gw::run(&owned(rest)),
        ["bench", "eigen", rest @ ..] => bench_eigen::run(&owned(rest)),
        ["bench", "project", rest @ ..] => bench_project::run(&owned(rest)),
        ["bench", "match", rest @ ..] => bench_match::run_bench(&owned(rest)),
        ["bench", "rhm", rest @ ..] => bench_rhm::run_bench(&owned(rest)),
        ["bench", "elastic", rest @ ..] => bench_elastic::run_bench(&owned(rest)),
        ["suite", rest @ ..] => suite::run(rest),
        ["fuzz", rest @ ..] => fuzz::run(rest),
        ["repro", rest @ ..] => repro::run(rest),
        ["-h"] | ["--help"] | ["help"] | [] => {
            println!("{USAGE}");
            Ok(())
        }
        _ => Err(format!("unknown command {:?}\n\n{USAGE}", args.join(" "))),
    };
    match res {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

fn write_fixtures() -> Result<(), String> {
    let dir = pyenv::workspace_root().join("fixtures");
    let files = noniso_mesh::fixtures::write_all(&dir).map_err(|e| e.to_string())?;
    println!("wrote {} files to {}", files.len(), dir.display());
    Ok(())
}

/// What `.ci/run` does, step by step, stopping at the first failure.
fn ci() -> Result<(), String> {
    let root = pyenv::workspace_root();
    let steps: &[&[&str]] = &[
        &["fmt", "--all", "--", "--check"],
        &[
            "clippy",
            "--release",
            "--workspace",
            "--all-targets",
            "--",
            "-D",
            "warnings",
        ],
        &["test", "--release", "--workspace", "--all-features"],
        &["xtask", "data", "check"],
        &["xtask", "suite", "--quick"],
    ];
    for s in steps {
        println!("== cargo {}", s.join(" "));
        let st = std::process::Command::new(env!("CARGO"))
            .args(*s)
            .current_dir(&root)
            .status()
            .map_err(|e| format!("cannot run cargo: {e}"))?;
        if !st.success() {
            return Err(format!("cargo {} failed", s.join(" ")));
        }
    }
    Ok(())
}

fn owned(args: &[&str]) -> Vec<String> {
    args.iter().map(|s| s.to_string()).collect()
}
