//! `noniso fmap SRC TGT --landmarks L -o C12.npy`: a functional map C12 (k1 × k2) from WKS and
//! landmark wave-kernel-map descriptors (thesis §2.3.1; descriptor preservation + Laplacian
//! commutativity with pyFM's default weights), or, with `--map`, the functional map of a given
//! pointwise map (C12 = Ψ1⁺ P12 Ψ2).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_refine::{PairProblem, Side};
use noniso_spectral::FunctionalMap;
use serde_json::json;

use crate::common::{
    BasisFlags, MeshFlags, load_connected, load_shape, read_landmarks, read_map, write_fmap,
};
use crate::util::{CliError, print_json};

/// Arguments of `noniso fmap`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Source mesh M1.
    pub src: PathBuf,
    /// Target mesh M2.
    pub tgt: PathBuf,
    /// Landmark pairs "source_vertex target_vertex" per line.
    #[arg(long, required_unless_present = "map")]
    pub landmarks: Option<PathBuf>,
    /// Landmark file is 1-based.
    #[arg(long)]
    pub one_based: bool,
    /// Instead of landmarks: the functional map of this pointwise map (vertex or precise).
    #[arg(long, conflicts_with = "landmarks")]
    pub map: Option<PathBuf>,
    /// Source basis size.
    #[arg(long, default_value_t = 50)]
    pub k1: usize,
    /// Target basis size.
    #[arg(long, default_value_t = 50)]
    pub k2: usize,
    #[command(flatten)]
    pub bases: BasisFlags,
    /// Output C12 (.npy, k1 × k2).
    #[arg(short, long)]
    pub output: PathBuf,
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
            ("TGT", Some(a.tgt.as_path())),
            ("--landmarks", a.landmarks.as_deref()),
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
    let (s1, t1) = load_shape(src, a.k1, a.bases.basis_src.as_ref(), Side::Source)?;
    let (s2, t2) = load_shape(tgt, a.k2, a.bases.basis_tgt.as_ref(), Side::Target)?;
    let p = PairProblem::new(s1, s2);
    let t = Instant::now();
    let (c12, mode, n_landmarks) = if let Some(mp) = &a.map {
        let m = read_map(mp, &src_l, &tgt_l, a.one_based)?;
        (
            FunctionalMap::from_pointwise(
                p.basis1(),
                p.basis2(),
                &m,
                p.target().mesh(),
                a.k1,
                a.k2,
            )?,
            "from_map",
            0,
        )
    } else {
        let lp = a
            .landmarks
            .as_ref()
            .expect("clap requires --landmarks or --map");
        let lm = read_landmarks(lp, a.one_based, &src_l, &tgt_l)?;
        p.check_landmarks(&lm)?;
        let c = noniso_spectral::fmap::estimate_from_landmarks(
            &p.basis1().truncate(a.k1),
            &p.basis2().truncate(a.k2),
            &lm,
        )?;
        (c, "descriptors_landmarks", lm.len())
    };
    let t_fmap = t.elapsed().as_secs_f64();
    write_fmap(&a.output, &c12.c12)?;
    let out = json!({
        "mode": mode,
        "k1": a.k1,
        "k2": a.k2,
        "landmarks": n_landmarks,
        "output": a.output.display().to_string(),
        "direction": "C12 maps coefficients of functions on TGT to coefficients on SRC (bases of the unit-area meshes)",
        "timings": {"basis_s": t1 + t2, "fmap_s": t_fmap, "total_s": t0.elapsed().as_secs_f64()},
    });
    if a.json {
        print_json(&out);
    } else {
        println!(
            "fmap ({mode}): {}×{} -> {} in {:.2} s",
            a.k1,
            a.k2,
            a.output.display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(ExitCode::SUCCESS)
}
