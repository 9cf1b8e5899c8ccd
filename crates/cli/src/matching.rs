//! `noniso match SRC TGT [--landmarks L | --init MAP | --fmap C12.npy] [--method zoomout,dnd]
//! -o MAP12 [--reverse-output MAP21]`: the whole correspondence pipeline of noniso-match on one
//! pair. Without guidance it starts from the automatic (descriptor-only) initialization.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_match::{MatchOptions, Stage, run};
use noniso_refine::{Init, PairProblem, Side};
use noniso_spectral::fmap::VertexRecovery;
use serde_json::json;

use crate::common::{
    BasisFlags, MeshFlags, RefineFlags, load_connected, load_shape, read_fmap, read_landmarks,
    read_map, write_map,
};
use crate::util::{CliError, print_json};

/// Vertex recoveries on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RecoveryArg {
    /// Eq. (2.6) in orthonormal form (Ovsjanikov et al. 2012; ZoomOut and pyFM).
    Obcs,
    /// Eq. (2.4) restricted to vertices (the adjoint form).
    Adjoint,
}

impl From<RecoveryArg> for VertexRecovery {
    fn from(r: RecoveryArg) -> Self {
        match r {
            RecoveryArg::Obcs => VertexRecovery::Obcs,
            RecoveryArg::Adjoint => VertexRecovery::Adjoint,
        }
    }
}

/// Arguments of `noniso match`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Source mesh M1.
    pub src: PathBuf,
    /// Target mesh M2.
    pub tgt: PathBuf,
    /// Landmark pairs "source_vertex target_vertex" per line.
    #[arg(long, conflicts_with_all = ["init", "fmap"])]
    pub landmarks: Option<PathBuf>,
    /// An initial pointwise map M1 → M2 (vertex map or precise map file).
    #[arg(long, conflicts_with = "fmap")]
    pub init: Option<PathBuf>,
    /// An initial functional map C12 (.npy, k × k for ZoomOut).
    #[arg(long)]
    pub fmap: Option<PathBuf>,
    /// The landmark or vertex-map file is 1-based (the published .map files, except BIM's).
    #[arg(long)]
    pub one_based: bool,
    /// Methods to chain, comma-separated: zoomout, dnd, icp, rhm, elastic (rhm and elastic
    /// are joint in both directions; e.g. zoomout,rhm,elastic).
    #[arg(long, default_value = "zoomout,dnd")]
    pub method: String,
    /// Final ZoomOut size k.
    #[arg(long, default_value_t = 80)]
    pub k: usize,
    /// Size k0 of the starting functional map (automatic, landmarks, or of --init).
    #[arg(long, default_value_t = 20)]
    pub k0: usize,
    /// ZoomOut increment.
    #[arg(long, default_value_t = 1)]
    pub step: usize,
    /// ZoomOut's and ICP's vertex recovery.
    #[arg(long, value_enum, default_value_t = RecoveryArg::Obcs)]
    pub recovery: RecoveryArg,
    /// DND's source basis size k1 (Fig. 2.3: 60).
    #[arg(long, default_value_t = 60)]
    pub dnd_k1: usize,
    /// DND's target basis size k2 (Fig. 2.3: 50).
    #[arg(long, default_value_t = 50)]
    pub dnd_k2: usize,
    /// ICP iterations inside DND (§2.3.1).
    #[arg(long, default_value_t = 0)]
    pub dnd_icp: usize,
    /// Iterations of the `icp` method.
    #[arg(long, default_value_t = 10)]
    pub icp: usize,
    #[command(flatten)]
    pub refine: RefineFlags,
    #[command(flatten)]
    pub bases: BasisFlags,
    /// Output map M1 → M2: a precise map when the last method gives one, else a vertex map;
    /// `.mtx` for Matrix Market.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also run the chain M2 → M1 and write that map here.
    #[arg(long)]
    pub reverse_output: Option<PathBuf>,
    /// Write vertex maps even when the last method gives a precise map.
    #[arg(long)]
    pub vertex: bool,
    /// Print a JSON report.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub mesh_flags: MeshFlags,
}

/// A spinner on stderr that appears once a run has taken more than a second (never when stderr
/// is not a terminal).
pub struct LateProgress {
    start: Instant,
    bar: Option<indicatif::ProgressBar>,
    tty: bool,
}

impl LateProgress {
    /// A silent spinner, started now.
    pub fn new() -> Self {
        Self {
            start: Instant::now(),
            bar: None,
            tty: std::io::stderr().is_terminal(),
        }
    }

    /// Reports one iteration of a method.
    pub fn report(&mut self, p: &noniso_refine::Progress) {
        if !self.tty || self.start.elapsed().as_secs_f64() < 1.0 {
            return;
        }
        let bar = self.bar.get_or_insert_with(|| {
            let b = indicatif::ProgressBar::new_spinner();
            b.set_style(
                indicatif::ProgressStyle::with_template("{spinner} {elapsed_precise} {msg}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
            );
            b
        });
        let total = p.total.map_or(String::new(), |t| format!("/{t}"));
        bar.set_message(format!(
            "{} iteration {}{total}, energy {:.4e}",
            p.method, p.iteration, p.energy
        ));
        bar.tick();
    }

    /// Removes the spinner.
    pub fn finish(self) {
        if let Some(b) = self.bar {
            b.finish_and_clear();
        }
    }
}

pub fn run_match(a: Args) -> Result<ExitCode, CliError> {
    crate::util::check_outputs(
        &[
            ("SRC", Some(a.src.as_path())),
            ("TGT", Some(a.tgt.as_path())),
            ("--landmarks", a.landmarks.as_deref()),
            ("--init", a.init.as_deref()),
            ("--fmap", a.fmap.as_deref()),
            ("--basis-src", a.bases.basis_src.as_deref()),
            ("--basis-tgt", a.bases.basis_tgt.as_deref()),
        ],
        &[
            ("-o", Some(a.output.as_path())),
            ("--reverse-output", a.reverse_output.as_deref()),
        ],
    )?;
    let t0 = Instant::now();
    let stages = Stage::parse_chain(&a.method)?;
    let (src, tgt) = (
        load_connected(&a.src, &a.mesh_flags)?,
        load_connected(&a.tgt, &a.mesh_flags)?,
    );
    let t_load = t0.elapsed().as_secs_f64();
    let mut opts = MatchOptions::default();
    opts.k = a.k;
    opts.k0 = a.k0;
    opts.zoomout_step = a.step;
    opts.zoomout_recovery = a.recovery.into();
    opts.icp = opts
        .icp
        .with_iterations(a.icp)
        .with_recovery(a.recovery.into());
    opts.dnd = opts.dnd.with_k(a.dnd_k1, a.dnd_k2).with_icp(a.dnd_icp);
    a.refine.apply(&mut opts)?;
    opts.reverse = a.reverse_output.is_some();
    let init = if let Some(l) = &a.landmarks {
        Init::Landmarks(read_landmarks(l, a.one_based, &src, &tgt)?)
    } else if let Some(m) = &a.init {
        Init::map(read_map(m, &src, &tgt, a.one_based)?)
    } else if let Some(f) = &a.fmap {
        Init::fmap(read_fmap(f)?)
    } else {
        Init::Automatic
    };
    let k = opts.basis_size(matches!(init, Init::Automatic));
    let (s1, b1) = load_shape(src.mesh(), k, a.bases.basis_src.as_ref(), Side::Source)?;
    let (s2, b2) = load_shape(tgt.mesh(), k, a.bases.basis_tgt.as_ref(), Side::Target)?;
    let p = PairProblem::new(s1, s2);
    let mut bar = LateProgress::new();
    let r = run(&p, &init, &stages, &opts, &mut |x| bar.report(x))?;
    bar.finish();
    let t = Instant::now();
    write_map(&a.output, &r.map12, &src, &tgt, a.vertex)?;
    if let (Some(path), Some(m21)) = (&a.reverse_output, &r.map21) {
        write_map(path, m21, &tgt, &src, a.vertex)?;
    }
    let t_write = t.elapsed().as_secs_f64();
    let kind = |m: &noniso_mesh::PointwiseMap| match m {
        noniso_mesh::PointwiseMap::Vertex(_) => "vertex",
        _ if a.vertex => "vertex",
        _ => "precise",
    };
    let mut out = serde_json::to_value(&r.report)?;
    out["source"] = json!(a.src.display().to_string());
    out["target"] = json!(a.tgt.display().to_string());
    out["output"] = json!(a.output.display().to_string());
    out["output_kind"] = json!(kind(&r.map12));
    out["reverse_output"] = json!(a.reverse_output.as_ref().map(|p| p.display().to_string()));
    out["direction"] =
        json!("output row i: the image on TGT of vertex i of SRC (the files' vertex ids)");
    out["repair"] = json!({
        "source": src.report().to_string(),
        "target": tgt.report().to_string(),
    });
    out["timings"]["load_s"] = json!(t_load);
    out["timings"]["basis_s"] = json!(b1 + b2);
    out["timings"]["write_s"] = json!(t_write);
    out["timings"]["total_s"] = json!(t0.elapsed().as_secs_f64());
    if a.json {
        print_json(&out);
    } else {
        println!(
            "match {}: {} ({} vertices) -> {} ({} vertices), start {}",
            r.report.methods,
            a.src.display(),
            src.mesh().n_vertices(),
            a.tgt.display(),
            tgt.mesh().n_vertices(),
            r.report.init.kind
        );
        for s in &r.report.stages {
            if let Some(h) = &s.elastic {
                println!(
                    "  {:8} both directions ({}), {} outer iterations ({}), energy {:.4e} -> {:.4e}, {:.2} s",
                    s.method.name(),
                    h.model,
                    h.iterations,
                    if h.converged {
                        "converged"
                    } else {
                        "iteration limit"
                    },
                    h.energy_first,
                    h.energy_last,
                    s.seconds
                );
                continue;
            }
            match &s.rhm {
                Some(h) => println!(
                    "  {:8} both directions, {} iterations ({}), energy {:.4e} -> {:.4e}, {:.2} s (embeddings {:.2} s)",
                    s.method.name(),
                    h.iterations,
                    if h.converged {
                        "converged"
                    } else {
                        "iteration limit"
                    },
                    h.energy_first,
                    h.energy_last,
                    s.seconds,
                    h.embedding_s
                ),
                None => println!(
                    "  {:8} {}×{}, {} recoveries, energy {:.4e} -> {:.4e}, {:.2} s",
                    s.method.name(),
                    s.k1,
                    s.k2,
                    s.recoveries,
                    s.energy_first,
                    s.energy_last,
                    s.seconds
                ),
            }
        }
        println!(
            "  wrote {} ({} map){}; total {:.2} s (bases {:.2} s)",
            a.output.display(),
            kind(&r.map12),
            a.reverse_output
                .as_ref()
                .map_or(String::new(), |p| format!(" and {}", p.display())),
            t0.elapsed().as_secs_f64(),
            b1 + b2
        );
    }
    Ok(ExitCode::SUCCESS)
}
