//! `noniso dnd` (deblur a functional map or denoise a pointwise map, thesis §2.1) and
//! `noniso convert` (functional → pointwise map by nearest neighbour or precise projection).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_mesh::PointwiseMap;
use noniso_refine::dnd::{DndOptions, DndResult, Recovery, deblur, denoise};
use noniso_refine::{PairProblem, Side};
use noniso_spectral::fmap::VertexRecovery;
use serde_json::{Value, json};

use crate::common::{
    BasisFlags, MeshFlags, load_connected, load_shape, read_fmap, read_map, write_map,
};
use crate::util::{CliError, print_json};

/// Arguments of `noniso dnd`.
#[derive(Debug, clap::Args)]
pub struct DndArgs {
    /// Source mesh M1.
    pub src: PathBuf,
    /// Target mesh M2.
    pub tgt: PathBuf,
    /// Functional map C12 (.npy, k1 × k2) to deblur.
    #[arg(long, conflicts_with = "map", required_unless_present = "map")]
    pub fmap: Option<PathBuf>,
    /// Pointwise map M1 → M2 to denoise (vertex map or precise map file).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// The vertex map given with --map is 1-based (the published .map files, except BIM's).
    #[arg(long)]
    pub one_based: bool,
    /// Source basis size k1 (default: rows of C12, or 60 for --map; Fig. 2.3 uses 50–60).
    #[arg(long)]
    pub k1: Option<usize>,
    /// Target basis size k2 (default: columns of C12, or 50 for --map; Fig. 2.3 uses 50).
    #[arg(long)]
    pub k2: Option<usize>,
    /// ICP iterations with DND's recovery inside (§2.3.1).
    #[arg(long, default_value_t = 0)]
    pub icp: usize,
    /// Unconstrained C12 update in ICP instead of the orthonormal (Procrustes) one.
    #[arg(long)]
    pub icp_free: bool,
    /// Vertex-to-vertex recovery (nearest vertex, §2.2.3) instead of the precise map.
    #[arg(long)]
    pub vertex: bool,
    #[command(flatten)]
    pub bases: BasisFlags,
    /// Output map (precise-map text; `.mtx` for Matrix Market; a vertex map with --vertex).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print a JSON report.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub mesh_flags: MeshFlags,
}

fn report(r: &DndResult, t_load: f64, t_basis: f64, t_total: f64) -> Value {
    let p = r.info.projection.as_ref();
    json!({
        "k1": r.info.k1,
        "k2": r.info.k2,
        "energy": r.info.history.last().map(|h| h.energy),
        "history": r.info.history.iter().map(|h| json!({"energy": h.energy, "changed_fraction": h.changed as f64 / r.map.points.len().max(1) as f64, "changed": h.changed, "k1": h.k1, "k2": h.k2, "seconds": h.seconds})).collect::<Vec<_>>(),
        "projection": p.map(|s| json!({
            "queries": s.n_queries,
            "faces": s.n_faces,
            "faces_examined_mean": s.faces_examined_mean,
            "faces_examined_max": s.faces_examined_max,
            "fraction_faces_examined": s.fraction_faces_examined,
            "method": format!("{:?}", s.face_method),
        })),
        "timings": {
            "load_s": t_load,
            "basis_s": t_basis,
            "setup_s": r.info.time_setup_s,
            "projection_s": r.info.time_projection_s,
            "dnd_s": r.info.time_total_s,
            "total_s": t_total,
        },
    })
}

pub fn run_dnd(a: DndArgs) -> Result<ExitCode, CliError> {
    crate::util::check_outputs(
        &[
            ("SRC", Some(a.src.as_path())),
            ("TGT", Some(a.tgt.as_path())),
            ("--fmap", a.fmap.as_deref()),
            ("--map", a.map.as_deref()),
            ("--basis-src", a.bases.basis_src.as_deref()),
            ("--basis-tgt", a.bases.basis_tgt.as_deref()),
        ],
        &[("-o", Some(a.output.as_path()))],
    )?;
    let t0 = Instant::now();
    let (src_l, tgt_l) = (
        load_connected(&a.src, &a.mesh_flags)?,
        load_connected(&a.tgt, &a.mesh_flags)?,
    );
    let (src, tgt) = (src_l.mesh(), tgt_l.mesh());
    let t_load = t0.elapsed().as_secs_f64();
    let opts = DndOptions::default()
        .with_icp(a.icp)
        .with_icp_orthogonal(!a.icp_free)
        .with_recovery(if a.vertex {
            Recovery::VertexToVertex
        } else {
            Recovery::Precise
        });
    let (res, t_basis, mode) = if let Some(fp) = &a.fmap {
        let c = read_fmap(fp)?;
        let (k1, k2) = (a.k1.unwrap_or(c.k1()), a.k2.unwrap_or(c.k2()));
        if k1 > c.k1() || k2 > c.k2() {
            return Err(format!(
                "{}: C12 is {}×{}, cannot use --k1 {k1} --k2 {k2}",
                fp.display(),
                c.k1(),
                c.k2()
            )
            .into());
        }
        let c = c.truncated(k1, k2)?;
        let (s1, t1) = load_shape(src, k1, a.bases.basis_src.as_ref(), Side::Source)?;
        let (s2, t2) = load_shape(tgt, k2, a.bases.basis_tgt.as_ref(), Side::Target)?;
        let p = PairProblem::new(s1, s2);
        (deblur(&p, &c, &opts)?, t1 + t2, "deblur")
    } else {
        let mp = a.map.as_ref().expect("clap requires --fmap or --map");
        let noisy = read_map(mp, &src_l, &tgt_l, a.one_based)?;
        let (k1, k2) = (a.k1.unwrap_or(opts.k1), a.k2.unwrap_or(opts.k2));
        let (s1, t1) = load_shape(src, k1, a.bases.basis_src.as_ref(), Side::Source)?;
        let (s2, t2) = load_shape(tgt, k2, a.bases.basis_tgt.as_ref(), Side::Target)?;
        let p = PairProblem::new(s1, s2);
        (
            denoise(&p, &noisy, &opts.clone().with_k(k1, k2))?,
            t1 + t2,
            "denoise",
        )
    };
    write_map(
        &a.output,
        &PointwiseMap::Precise(res.map.clone()),
        &src_l,
        &tgt_l,
        a.vertex,
    )?;
    let mut out = report(&res, t_load, t_basis, t0.elapsed().as_secs_f64());
    out["mode"] = json!(mode);
    out["recovery"] = json!(if a.vertex { "vertex" } else { "precise" });
    out["output"] = json!(a.output.display().to_string());
    if a.json {
        print_json(&out);
    } else {
        println!(
            "dnd {mode}: {} -> {} (k1 = {}, k2 = {}), {} rows -> {}",
            a.src.display(),
            a.tgt.display(),
            res.info.k1,
            res.info.k2,
            res.map.points.len(),
            a.output.display()
        );
        if let Some(s) = &res.info.projection {
            println!(
                "  projection: {:.3}% of faces examined per query, {:.2} s",
                100.0 * s.fraction_faces_examined,
                res.info.time_projection_s
            );
        }
        println!(
            "  total {:.2} s (bases {t_basis:.2} s)",
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Recovery methods of `noniso convert`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Nearest vertex of (Ψ1)_i C12 among the rows of Ψ2 (eq. 2.4 restricted to vertices).
    Nn,
    /// The original recovery of Ovsjanikov et al. 2012 (eq. 2.6, orthonormal-basis form).
    Obcs12,
    /// Precise map by projection onto the embedded target (DND deblurring, eq. 2.8).
    Precise,
}

/// Arguments of `noniso convert`.
#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    /// Source mesh M1.
    pub src: PathBuf,
    /// Target mesh M2.
    pub tgt: PathBuf,
    /// Functional map C12 (.npy, k1 × k2).
    #[arg(long)]
    pub fmap: PathBuf,
    /// Recovery method.
    #[arg(long, value_enum, default_value_t = Method::Precise)]
    pub method: Method,
    #[command(flatten)]
    pub bases: BasisFlags,
    /// Output map: vertex map for nn/obcs12, precise map for precise (`.mtx` = Matrix Market).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print a JSON report.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub mesh_flags: MeshFlags,
}

pub fn run_convert(a: ConvertArgs) -> Result<ExitCode, CliError> {
    crate::util::check_outputs(
        &[
            ("SRC", Some(a.src.as_path())),
            ("TGT", Some(a.tgt.as_path())),
            ("--fmap", Some(a.fmap.as_path())),
            ("--basis-src", a.bases.basis_src.as_deref()),
            ("--basis-tgt", a.bases.basis_tgt.as_deref()),
        ],
        &[("-o", Some(a.output.as_path()))],
    )?;
    let t0 = Instant::now();
    let (src_l, tgt_l) = (
        load_connected(&a.src, &a.mesh_flags)?,
        load_connected(&a.tgt, &a.mesh_flags)?,
    );
    let (src, tgt) = (src_l.mesh(), tgt_l.mesh());
    let c = read_fmap(&a.fmap)?;
    let (k1, k2) = (c.k1(), c.k2());
    let (s1, t1) = load_shape(src, k1, a.bases.basis_src.as_ref(), Side::Source)?;
    let (s2, t2) = load_shape(tgt, k2, a.bases.basis_tgt.as_ref(), Side::Target)?;
    let p = PairProblem::new(s1, s2);
    let t = Instant::now();
    let vertex = |how| -> Result<_, CliError> {
        Ok(c.to_vertex_map(p.basis1(), p.basis2(), tgt, how)?
            .to_precise(tgt))
    };
    let (map, vertex_out, extra) = match a.method {
        Method::Nn => (vertex(VertexRecovery::Adjoint)?, true, json!(null)),
        Method::Obcs12 => {
            if k1 != k2 {
                eprintln!("noniso: note: OBCS12 recovery with k1 = {k1} != k2 = {k2}");
            }
            (vertex(VertexRecovery::Obcs)?, true, json!(null))
        }
        Method::Precise => {
            let r = deblur(&p, &c, &DndOptions::default())?;
            let x = report(&r, 0.0, 0.0, 0.0)["projection"].clone();
            (r.map, false, x)
        }
    };
    let t_conv = t.elapsed().as_secs_f64();
    write_map(
        &a.output,
        &PointwiseMap::Precise(map),
        &src_l,
        &tgt_l,
        vertex_out,
    )?;
    let out = json!({
        "method": format!("{:?}", a.method).to_lowercase(),
        "k1": k1,
        "k2": k2,
        "output": a.output.display().to_string(),
        "projection": extra,
        "timings": {"basis_s": t1 + t2, "convert_s": t_conv, "total_s": t0.elapsed().as_secs_f64()},
    });
    if a.json {
        print_json(&out);
    } else {
        println!(
            "convert ({:?}): {}×{} functional map -> {} ({t_conv:.2} s, total {:.2} s)",
            a.method,
            k1,
            k2,
            a.output.display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(ExitCode::SUCCESS)
}
