//! `noniso info MESH`: counts, area, components, boundary loops, genus, manifoldness and the
//! validation report.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_mesh::io::read_raw;
use noniso_mesh::validate::MeshOptions;
use serde_json::json;

use crate::util::{CliError, print_json};

/// Arguments of `noniso info`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Mesh file (.obj, .off, .ply, .gltf, .glb).
    pub mesh: PathBuf,
    /// Print a machine-readable JSON report.
    #[arg(long)]
    pub json: bool,
}

/// Runs the subcommand. Exit status 0 when the mesh is valid as it is, 1 when it has problems
/// that strict loading rejects (the report says which), 2 when the file cannot be read.
pub fn run(a: Args) -> Result<ExitCode, CliError> {
    let t0 = Instant::now();
    let raw = read_raw(&a.mesh)?;
    let t_read = t0.elapsed().as_secs_f64();
    let strict = MeshOptions::default();
    let report = raw.report(&strict);
    let valid = report.is_acceptable(&strict);
    // Topology figures are computed on the repaired mesh when repair makes it loadable.
    let loaded = raw
        .clone()
        .into_mesh(&MeshOptions::repairing().with_inconsistent_orientation(true));
    let problems: Vec<_> = report
        .problems()
        .iter()
        .map(|(k, c)| json!({"problem": k, "count": c}))
        .collect();
    let mut out = json!({
        "file": a.mesh.display().to_string(),
        "vertices": raw.vertices.len(),
        "faces": raw.faces.len(),
        "valid": valid,
        "problems": problems,
        "report": report.to_string(),
    });
    if let Ok((m, log)) = &loaded {
        let (lo, hi) = m.bounding_box();
        out["edges"] = json!(m.n_edges());
        out["area"] = json!(m.total_area());
        out["components"] = json!(m.n_components());
        out["boundary_loops"] = json!(m.boundary_loops().len());
        out["euler_characteristic"] = json!(m.euler_characteristic());
        out["genus"] = json!(m.genus());
        out["manifold"] = json!(m.is_manifold());
        out["closed"] = json!(m.is_closed());
        out["mean_edge_length"] = json!(m.mean_edge_length());
        out["bounding_box"] = json!({"min": lo, "max": hi});
        out["repair_needed"] = json!({
            "removed_vertices": log.removed_vertices.len(),
            "removed_faces": log.removed_faces.len(),
            "split_vertices": log.split_vertices.len(),
        });
    }
    out["timings"] = json!({"read_s": t_read, "total_s": t0.elapsed().as_secs_f64()});
    if a.json {
        print_json(&out);
    } else {
        println!("{}", a.mesh.display());
        println!(
            "  vertices {}  faces {}",
            raw.vertices.len(),
            raw.faces.len()
        );
        if let Ok((m, log)) = &loaded {
            println!(
                "  edges {}  area {:.6}  mean edge {:.6}",
                m.n_edges(),
                m.total_area(),
                m.mean_edge_length()
            );
            println!(
                "  components {}  boundary loops {}  euler {}  genus {}  manifold {}",
                m.n_components(),
                m.boundary_loops().len(),
                m.euler_characteristic(),
                m.genus(),
                m.is_manifold()
            );
            if !log.is_empty() {
                println!(
                    "  repair would drop {} vertices and {} faces and split {} vertices",
                    log.removed_vertices.len(),
                    log.removed_faces.len(),
                    log.split_vertices.len()
                );
            }
        } else if let Err(e) = &loaded {
            println!("  not loadable even with repair: {e}");
        }
        println!(
            "  validation: {}",
            if valid {
                "ok".to_string()
            } else {
                report.to_string()
            }
        );
    }
    Ok(if valid {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
