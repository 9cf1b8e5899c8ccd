//! `noniso elastic SRC TGT --map INIT12 --reverse INIT21 [--injective] [--partial] [--eta η]
//! -o MAP12 --reverse-out MAP21 [--deformed-out V12.obj] [--json]`: elastic correspondence
//! (thesis ch. 4) from a pair of initial maps.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_mesh::{PointwiseMap, TriMesh};
use noniso_refine::elastic::{
    Bending, BendingWeight, DirectionTerms, ElasticOptions, ElasticProblem, ElasticSolver,
    ElasticStart, Model,
};
use serde_json::json;

use crate::common::{MeshFlags, load_connected, read_map, write_map};
use crate::matching::LateProgress;
use crate::util::{CliError, print_json};

/// Arguments of `noniso elastic`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Source mesh M1.
    pub src: PathBuf,
    /// Target mesh M2.
    pub tgt: PathBuf,
    /// The initial map M1 → M2 (vertex or precise map file).
    #[arg(long)]
    pub map: PathBuf,
    /// The initial map M2 → M1 (required by the bijective model; default with --injective:
    /// none).
    #[arg(long, required_unless_present_any = ["injective", "partial"])]
    pub reverse: Option<PathBuf>,
    /// The injective model E_inj (4.4): only M1 is deformed onto M2 (near-isometric pairs).
    #[arg(long)]
    pub injective: bool,
    /// Partial matching (§4.5.2): M1 is a part of M2; no unit-area scaling, α/s and β/(s s₂).
    /// Implies --injective.
    #[arg(long)]
    pub partial: bool,
    /// η, the bending weight: 0.1 strongly non-isometric, 0.01 FAUST intra, 0.001 FAUST
    /// inter, 0.002 otherwise (§4.5).
    #[arg(long, default_value_t = 0.002)]
    pub eta: f64,
    /// α, the membrane weight (§4.4.2).
    #[arg(long, default_value_t = 20.0)]
    pub alpha: f64,
    /// γ, the reversibility weight of the bijective model (§4.4.2).
    #[arg(long, default_value_t = 2e4)]
    pub gamma: f64,
    /// K, outer iterations at most (Alg. 4.1).
    #[arg(long, default_value_t = 300)]
    pub iterations: usize,
    /// Bending energy: `cosine` (4.9) or `discrete-shells` (4.8).
    #[arg(long, default_value = "cosine")]
    pub bending: String,
    /// Bending weight d̂_e: `thesis` ((â + â′)/3, as printed) or `goast` (â + â′).
    #[arg(long, default_value = "thesis")]
    pub bending_weight: String,
    /// Start every V-step's L-BFGS afresh instead of from the previous V-step's curvature
    /// pairs (the default carries them over: a lower energy in the same outer iterations).
    #[arg(long)]
    pub fresh_memory: bool,
    /// A deformed face below this fraction of its reference area is degenerate and its edges
    /// leave the bending sum (default 1e-3; docs/architecture.md, Elastic, "Sliver faces").
    #[arg(long, default_value_t = noniso_refine::elastic::ElasticOptions::default().degenerate)]
    pub degenerate: f64,
    /// Map files are 1-based.
    #[arg(long)]
    pub one_based: bool,
    /// Output map M1 → M2 (precise map; `.mtx` for Matrix Market).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Output map M2 → M1 (bijective model).
    #[arg(long, required_unless_present_any = ["injective", "partial"])]
    pub reverse_out: Option<PathBuf>,
    /// The deformed source V12 (M1's triangles at the positions near M2, in M2's units) as a
    /// mesh file (.obj, .off, .ply).
    #[arg(long)]
    pub deformed_out: Option<PathBuf>,
    /// Print a JSON report (with the per-iteration history).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub mesh_flags: MeshFlags,
}

fn terms_json(t: &DirectionTerms) -> serde_json::Value {
    json!({
        "membrane": t.membrane,
        "bending": t.bending,
        "fit": t.fit,
        "reversibility": t.reversibility,
        "admissible_edges": t.admissible,
        "folded_edges": t.folded,
        "lbfgs_iterations": t.inner_iterations,
        "evaluations": t.evaluations,
        "grad_norm": t.grad_norm,
    })
}

/// A degenerate-face threshold given on the command line: a fraction of the reference area in
/// [0, 1), or an error naming the flag.
pub(crate) fn degenerate_flag(flag: &str, v: f64) -> Result<f64, CliError> {
    if (0.0..1.0).contains(&v) {
        Ok(v)
    } else {
        let default = noniso_refine::elastic::ElasticOptions::default().degenerate;
        Err(format!(
            "{flag} {v}: expected a fraction of the reference area in [0, 1) (default {default:e})"
        )
        .into())
    }
}

pub fn run(a: Args) -> Result<ExitCode, CliError> {
    crate::util::check_outputs(
        &[
            ("SRC", Some(a.src.as_path())),
            ("TGT", Some(a.tgt.as_path())),
            ("--map", Some(a.map.as_path())),
            ("--reverse", a.reverse.as_deref()),
        ],
        &[
            ("-o", Some(a.output.as_path())),
            ("--reverse-out", a.reverse_out.as_deref()),
            ("--deformed-out", a.deformed_out.as_deref()),
        ],
    )?;
    let t0 = Instant::now();
    let mut opts = ElasticOptions::default()
        .with_eta(a.eta)
        .with_iterations(a.iterations);
    opts.alpha = a.alpha;
    opts.gamma = a.gamma;
    opts.partial = a.partial;
    if a.injective || a.partial {
        opts.model = Model::Injective;
    }
    opts.bending = match a.bending.as_str() {
        "cosine" => Bending::Cosine,
        "discrete-shells" => Bending::DiscreteShells,
        b => return Err(format!("--bending {b:?}: expected cosine or discrete-shells").into()),
    };
    opts.bending_weight = match a.bending_weight.as_str() {
        "thesis" => BendingWeight::Thesis,
        "goast" => BendingWeight::Goast,
        b => return Err(format!("--bending-weight {b:?}: expected thesis or goast").into()),
    };
    opts.warm_memory = !a.fresh_memory;
    opts.degenerate = degenerate_flag("--degenerate", a.degenerate)?;
    let bij = opts.model == Model::Bijective;
    if bij && (a.reverse.is_none() || a.reverse_out.is_none()) {
        return Err("the bijective model needs --reverse INIT21 and --reverse-out MAP21 (or use --injective)".into());
    }
    let (src, tgt) = (
        load_connected(&a.src, &a.mesh_flags)?,
        load_connected(&a.tgt, &a.mesh_flags)?,
    );
    let (m1, m2) = (src.mesh(), tgt.mesh());
    let map12 = read_map(&a.map, &src, &tgt, a.one_based)?;
    let map21 = a
        .reverse
        .as_ref()
        .map(|r| read_map(r, &tgt, &src, a.one_based))
        .transpose()?;
    let start = ElasticStart {
        p12: map12.to_precise(m2),
        p21: map21.as_ref().filter(|_| bij).map(|m| m.to_precise(m1)),
        v12: None,
        v21: None,
    };
    let solver = ElasticSolver::new(
        ElasticProblem {
            mesh1: m1,
            mesh2: m2,
        },
        &opts,
    )?;
    let mut bar = LateProgress::new();
    let r = solver.run(&start, &mut |x| bar.report(x))?;
    bar.finish();
    let last = r.info.history.last();
    if let Some(h) = last
        && !h.energy.is_finite()
    {
        return Err(format!(
            "the elastic energy became {} at outer iteration {}; nothing was written (check the initial maps, or lower --eta)",
            h.energy, h.iteration
        )
        .into());
    }
    let t = Instant::now();
    let mut deformed_note = None;
    if let Some(path) = &a.deformed_out {
        // V12 with M1's triangles: a valid mesh unless the deformation collapsed a face.
        let mesh = TriMesh::new(r.v12.clone(), m1.faces().to_vec()).map_err(|e| {
            format!(
                "--deformed-out {}: the deformed source is not a valid mesh ({e}); nothing was written",
                path.display()
            )
        })?;
        noniso_mesh::io::write_mesh(&mesh, path)?;
        deformed_note = Some(path.display().to_string());
    }
    write_map(
        &a.output,
        &PointwiseMap::Precise(r.map12.clone()),
        &src,
        &tgt,
        false,
    )?;
    if let (Some(p), Some(m)) = (&a.reverse_out, &r.map21) {
        write_map(p, &PointwiseMap::Precise(m.clone()), &tgt, &src, false)?;
    }
    let t_write = t.elapsed().as_secs_f64();
    let i = &r.info;
    let doc = json!({
        "source": a.src.display().to_string(),
        "target": a.tgt.display().to_string(),
        "output": a.output.display().to_string(),
        "reverse_output": a.reverse_out.as_ref().map(|p| p.display().to_string()),
        "deformed_output": deformed_note,
        "model": if bij { "bijective" } else { "injective" },
        "partial": opts.partial,
        "parameters": {
            "alpha": opts.alpha,
            "eta": opts.eta,
            "degenerate": opts.degenerate,
            "gamma": if bij { Some(opts.gamma) } else { None },
            "beta_first": opts.beta.beta(1),
            "beta_last": opts.beta.beta(i.iterations.max(1)),
            "bending": a.bending,
            "bending_weight": a.bending_weight,
            "lbfgs_iterations_max": opts.lbfgs.max_iterations,
            "lbfgs_memory_carried": opts.warm_memory,
        },
        "iterations": i.iterations,
        "converged": i.converged,
        "energy": last.map(|h| h.energy),
        "history": i.history.iter().map(|h| json!({
            "iteration": h.iteration,
            "beta": h.beta,
            "energy": h.energy,
            "forward": terms_json(&h.forward),
            "reverse": if bij { Some(terms_json(&h.reverse)) } else { None },
            "seconds": h.seconds,
        })).collect::<Vec<_>>(),
        "repair": {"source": src.report().to_string(), "target": tgt.report().to_string()},
        "timings": {
            "p_steps_s": i.time_p_s,
            "v_steps_s": i.time_v_s,
            "eval_s": i.time_eval_s,
            "evaluations": i.evaluations,
            "elastic_s": i.time_total_s,
            "write_s": t_write,
            "total_s": t0.elapsed().as_secs_f64(),
        },
    });
    if a.json {
        print_json(&doc);
    } else {
        println!(
            "elastic ({} model): {} outer iterations ({}), energy {:.6e}; P-steps {:.2} s, V-steps {:.2} s ({} evaluations)",
            if bij { "bijective" } else { "injective" },
            i.iterations,
            if i.converged {
                "converged"
            } else {
                "iteration limit"
            },
            last.map_or(f64::NAN, |h| h.energy),
            i.time_p_s,
            i.time_v_s,
            i.evaluations
        );
        println!(
            "  wrote {}{}{}; total {:.2} s",
            a.output.display(),
            a.reverse_out
                .as_ref()
                .map_or(String::new(), |p| format!(" and {}", p.display())),
            a.deformed_out.as_ref().map_or(String::new(), |p| format!(
                " (deformed source {})",
                p.display()
            )),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(ExitCode::SUCCESS)
}
