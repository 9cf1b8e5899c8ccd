//! `noniso rhm SRC TGT (--landmarks L | --map INIT12 [--reverse INIT21] | --fmap C12.npy
//! [--fmap21 C21.npy]) -o MAP12 --reverse-out MAP21`: reversible harmonic maps (thesis ch. 3)
//! in both directions.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_mesh::PointwiseMap;
use noniso_refine::rhm::{RhmOptions, rhm_with_progress};
use noniso_refine::{Init, PairProblem, Side};
use serde_json::json;

use crate::common::{
    BasisFlags, MeshFlags, load_connected, load_shape, read_fmap, read_landmarks, read_map,
    write_map,
};
use crate::matching::LateProgress;
use crate::util::{CliError, print_json};

/// Arguments of `noniso rhm`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Source mesh M1.
    pub src: PathBuf,
    /// Target mesh M2.
    pub tgt: PathBuf,
    /// Landmark pairs "source_vertex target_vertex" (start: geodesic Voronoi cells, §3.3.2).
    #[arg(long, conflicts_with_all = ["map", "fmap"], required_unless_present_any = ["map", "fmap"])]
    pub landmarks: Option<PathBuf>,
    /// An initial map M1 → M2 (vertex or precise map file).
    #[arg(long, conflicts_with = "fmap")]
    pub map: Option<PathBuf>,
    /// The initial map M2 → M1 (default: the nearest-neighbour inverse of --map).
    #[arg(long, requires = "map")]
    pub reverse: Option<PathBuf>,
    /// An initial functional map C12 (.npy).
    #[arg(long)]
    pub fmap: Option<PathBuf>,
    /// The initial functional map C21 (.npy; default C12ᵀ).
    #[arg(long, requires = "fmap")]
    pub fmap21: Option<PathBuf>,
    /// Map and landmark files are 1-based.
    #[arg(long)]
    pub one_based: bool,
    /// Output map M1 → M2 (precise map; `.mtx` for Matrix Market).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Output map M2 → M1.
    #[arg(long)]
    pub reverse_out: PathBuf,
    /// Maximum iterations N (§3.3.1).
    #[arg(long, default_value_t = 200)]
    pub iterations: usize,
    /// Vertex-to-vertex P-steps for the first N iterations (the final map is precise).
    #[arg(long, default_value_t = 0)]
    pub fast_start: usize,
    /// α of (3.11).
    #[arg(long, default_value_t = 5e-4)]
    pub alpha: f64,
    /// γ of the weak landmark term (3.13), with --landmarks.
    #[arg(long, default_value_t = 0.0)]
    pub landmark_weight: f64,
    /// Samples of the geodesic embedding (§3.2.2).
    #[arg(long, default_value_t = 300)]
    pub samples: usize,
    #[command(flatten)]
    pub bases: BasisFlags,
    /// Print a JSON report (with the per-iteration history).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub mesh_flags: MeshFlags,
}

pub fn run(a: Args) -> Result<ExitCode, CliError> {
    crate::util::check_outputs(
        &[
            ("SRC", Some(a.src.as_path())),
            ("TGT", Some(a.tgt.as_path())),
            ("--landmarks", a.landmarks.as_deref()),
            ("--map", a.map.as_deref()),
            ("--reverse", a.reverse.as_deref()),
            ("--fmap", a.fmap.as_deref()),
            ("--fmap21", a.fmap21.as_deref()),
            ("--basis-src", a.bases.basis_src.as_deref()),
            ("--basis-tgt", a.bases.basis_tgt.as_deref()),
        ],
        &[
            ("-o", Some(a.output.as_path())),
            ("--reverse-out", Some(a.reverse_out.as_path())),
        ],
    )?;
    let t0 = Instant::now();
    if a.output == a.reverse_out {
        return Err("-o and --reverse-out name the same file".into());
    }
    let (src, tgt) = (
        load_connected(&a.src, &a.mesh_flags)?,
        load_connected(&a.tgt, &a.mesh_flags)?,
    );
    let init = if let Some(l) = &a.landmarks {
        Init::Landmarks(read_landmarks(l, a.one_based, &src, &tgt)?)
    } else if let Some(m) = &a.map {
        Init::Pointwise {
            map12: read_map(m, &src, &tgt, a.one_based)?,
            map21: a
                .reverse
                .as_ref()
                .map(|r| read_map(r, &tgt, &src, a.one_based))
                .transpose()?,
        }
    } else {
        let f = a.fmap.as_ref().expect("clap requires a start");
        Init::Functional {
            c12: read_fmap(f)?,
            c21: a.fmap21.as_ref().map(|p| read_fmap(p)).transpose()?,
        }
    };
    let k = match &init {
        Init::Functional { c12, .. } => c12.k1().max(c12.k2()),
        _ => 2,
    };
    let (s1, b1) = load_shape(src.mesh(), k, a.bases.basis_src.as_ref(), Side::Source)?;
    let (s2, b2) = load_shape(tgt.mesh(), k, a.bases.basis_tgt.as_ref(), Side::Target)?;
    let p = PairProblem::new(s1, s2);
    let mut opts = RhmOptions::default()
        .with_iterations(a.iterations)
        .with_fast_start(a.fast_start)
        .with_alpha(a.alpha);
    opts.landmark_weight = a.landmark_weight;
    opts.embedding.samples = a.samples;
    let mut bar = LateProgress::new();
    let out = rhm_with_progress(&p, &init, &opts, &mut |x| bar.report(x))?;
    bar.finish();
    let r = &out.result;
    let t = Instant::now();
    write_map(
        &a.output,
        &PointwiseMap::Precise(r.map12.clone()),
        &src,
        &tgt,
        false,
    )?;
    write_map(
        &a.reverse_out,
        &PointwiseMap::Precise(r.map21.clone()),
        &tgt,
        &src,
        false,
    )?;
    let t_write = t.elapsed().as_secs_f64();
    let last = r.info.history.last();
    let doc = json!({
        "source": a.src.display().to_string(),
        "target": a.tgt.display().to_string(),
        "output": a.output.display().to_string(),
        "reverse_output": a.reverse_out.display().to_string(),
        "init": init.kind(),
        "iterations": r.info.iterations,
        "converged": r.info.converged,
        "energy": last.map(|h| h.energy),
        "alpha": opts.alpha,
        "history": r.info.history.iter().map(|h| json!({
            "iteration": h.iteration,
            "beta": h.beta,
            "e_dirichlet": h.e_dirichlet,
            "e_reversibility": h.e_reversibility,
            "e_coupling": h.e_coupling,
            "e_landmarks": h.e_landmarks,
            "energy": h.energy,
            "precise": h.precise,
            "seconds": h.seconds,
        })).collect::<Vec<_>>(),
        "embedding": {
            "dim": opts.embedding.dim,
            "samples": out.embeddings.0.n_samples,
            "stress": {"source": out.embeddings.0.stress, "target": out.embeddings.1.stress},
            "classical_stress": {"source": out.embeddings.0.classical_stress, "target": out.embeddings.1.classical_stress},
        },
        "repair": {"source": src.report().to_string(), "target": tgt.report().to_string()},
        "timings": {
            "basis_s": b1 + b2,
            "embedding_s": out.embedding_s,
            "p_steps_s": r.info.time_p_s,
            "x_steps_s": r.info.time_x_s,
            "rhm_s": r.info.time_total_s,
            "write_s": t_write,
            "total_s": t0.elapsed().as_secs_f64(),
        },
    });
    if a.json {
        print_json(&doc);
    } else {
        println!(
            "rhm ({} start): {} iterations ({}), energy {:.6e}; embedding {:.2} s (stress {:.4} / {:.4}), alternation {:.2} s",
            init.kind(),
            r.info.iterations,
            if r.info.converged {
                "converged"
            } else {
                "iteration limit"
            },
            last.map_or(f64::NAN, |h| h.energy),
            out.embedding_s,
            out.embeddings.0.stress,
            out.embeddings.1.stress,
            r.info.time_total_s
        );
        println!(
            "  wrote {} and {}; total {:.2} s",
            a.output.display(),
            a.reverse_out.display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(ExitCode::SUCCESS)
}
