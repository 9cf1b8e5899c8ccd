//! `noniso`: the command-line tool. Each subcommand lives in its own module; `--json` prints a
//! self-describing machine-readable result on stdout.

mod basis;
mod batch;
mod classify;
mod common;
mod demo;
mod dnd;
mod elastic;
mod eval;
mod fmap;
mod gw;
mod info;
mod matching;
mod rhm;
mod util;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Non-isometric shape correspondence between triangle meshes.
#[derive(Debug, Parser)]
#[command(name = "noniso", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Counts, area, components, boundary loops, genus and the validation report of a mesh.
    Info(info::Args),
    /// The embedded demo: a built-in non-isometric pair, landmarks → functional map → OBCS12 vs
    /// DND, with renders, curves and a report in ./noniso-demo/.
    Demo(demo::Args),
    /// Laplace–Beltrami eigenpairs as .npz (evals, evecs, mass).
    Basis(basis::Args),
    /// Functional map C12 from landmarks (WKS + landmark WKM descriptors) or from a pointwise map.
    Fmap(fmap::Args),
    /// Functional map -> pointwise map (nearest neighbour or precise projection).
    Convert(dnd::ConvertArgs),
    /// DND: deblur a functional map or denoise a pointwise map (thesis ch. 2).
    Dnd(dnd::DndArgs),
    /// The correspondence pipeline: an automatic start (or landmarks, a map, a functional map),
    /// then a chain of methods (default zoomout,dnd: a precise map).
    Match(matching::Args),
    /// RHM: reversible harmonic maps in both directions (thesis ch. 3).
    Rhm(rhm::Args),
    /// Elastic correspondence from a pair of initial maps (thesis ch. 4).
    Elastic(elastic::Args),
    /// The pipeline over a collection of pairs (resumable, shardable, parallel); `batch merge`
    /// joins the result tables of shards.
    Batch(batch::Args),
    /// Geodesic error, conformal/area distortion, coverage and reversibility of a map.
    Eval(eval::EvalArgs),
    /// Entropic Gromov–Wasserstein plan between two shapes or a shape and the distorted grid.
    Gw(gw::Args),
    /// GWCNN shape classification (thesis §5.3): `train` a model on a labelled folder of meshes,
    /// `eval` its accuracy and retrieval mAP.
    Classify(classify::Args),
    /// Texture-transfer picture: target | source with the texture pulled back through the map.
    Render(eval::RenderArgs),
}

/// A closed standard output (`noniso info MESH | head -2`) ends the command quietly, as for
/// any Unix filter: `print!` panics on EPIPE, so the hook turns exactly that panic into an
/// exit with status 141 (128 + SIGPIPE) and leaves every other panic to the default hook.
fn exit_quietly_on_closed_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    exit_quietly_on_closed_pipe();
    let cli = Cli::parse();
    let res = match cli.command {
        Command::Info(a) => info::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Basis(a) => basis::run(a),
        Command::Fmap(a) => fmap::run(a),
        Command::Convert(a) => dnd::run_convert(a),
        Command::Dnd(a) => dnd::run_dnd(a),
        Command::Match(a) => matching::run_match(a),
        Command::Batch(a) => batch::run(a),
        Command::Rhm(a) => rhm::run(a),
        Command::Elastic(a) => elastic::run(a),
        Command::Eval(a) => eval::run_eval(a),
        Command::Render(a) => eval::run_render(a),
        Command::Gw(a) => gw::run(a),
        Command::Classify(a) => classify::run(a),
    };
    match res {
        Ok(code) => code,
        Err(e) => {
            eprintln!("noniso: error: {e}");
            ExitCode::from(2)
        }
    }
}
