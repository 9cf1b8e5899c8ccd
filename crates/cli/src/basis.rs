//! `noniso basis MESH -k K -o basis.npz`: Laplace–Beltrami eigenpairs (W φ = λ A φ, lumped
//! mass, mesh scaled to unit area) as an `.npz` with `evals` (k), `evecs` (n × k), `mass` (n).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_spectral::{EigenOptions, LaplaceBasis};
use serde_json::json;

use crate::common::{MeshFlags, load_connected};
use crate::util::{CliError, print_json};

/// Arguments of `noniso basis`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Mesh file.
    pub mesh: PathBuf,
    /// Number of eigenpairs.
    #[arg(short, long, default_value_t = 100)]
    pub k: usize,
    /// Output `.npz`.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Print the eigenvalues and timings as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub mesh_flags: MeshFlags,
}

pub fn run(a: Args) -> Result<ExitCode, CliError> {
    crate::util::check_outputs(
        &[("MESH", Some(a.mesh.as_path()))],
        &[("-o", Some(a.output.as_path()))],
    )?;
    let t0 = Instant::now();
    let mesh = load_connected(&a.mesh, &a.mesh_flags)?
        .mesh()
        .scaled_to_unit_area()
        .0;
    let t_load = t0.elapsed().as_secs_f64();
    if a.k == 0 || a.k > mesh.n_vertices() {
        return Err(format!(
            "-k {} must be between 1 and the vertex count {}",
            a.k,
            mesh.n_vertices()
        )
        .into());
    }
    let t = Instant::now();
    let (basis, info) = LaplaceBasis::compute(&mesh, a.k, &EigenOptions::default())?;
    let t_eig = t.elapsed().as_secs_f64();
    basis.save_npz(&a.output)?;
    let out = json!({
        "mesh": a.mesh.display().to_string(),
        "output": a.output.display().to_string(),
        "vertices": mesh.n_vertices(),
        "k": a.k,
        "normalization": "mesh scaled to unit total area; evecs A-orthonormal",
        "evals": basis.evals,
        "eigen_info": format!("{info:?}"),
        "timings": {"load_s": t_load, "eigen_s": t_eig, "total_s": t0.elapsed().as_secs_f64()},
    });
    if a.json {
        print_json(&out);
    } else {
        println!(
            "{}: {} eigenpairs of {} vertices in {t_eig:.2} s -> {}",
            a.mesh.display(),
            a.k,
            mesh.n_vertices(),
            a.output.display()
        );
        let show: Vec<String> = basis
            .evals
            .iter()
            .take(8)
            .map(|x| format!("{x:.4}"))
            .collect();
        println!("  first eigenvalues: {} ...", show.join(" "));
    }
    Ok(ExitCode::SUCCESS)
}
