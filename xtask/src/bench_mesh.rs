//! `cargo xtask bench mesh`: load + weak cotangent Laplacian W + lumped mass A + heat-method
//! setup on single/igea.ply (134k vertices), beside scipy, robust-laplacian and potpourri3d on
//! the same vertices/faces in the same run. Medians over repetitions.

use std::time::Instant;

use noniso_mesh::geodesic::{HeatOptions, HeatSolver};
use noniso_mesh::io::{npy, read_mesh};
use noniso_mesh::operators::{cotan_laplacian, vertex_lumped_mass_matrix};

use crate::pyenv::{median, run_script};

pub fn run(args: &[&str]) -> Result<(), String> {
    let reps: usize = match args {
        [] => 5,
        ["--reps", n] => n.parse().map_err(|_| "bad --reps")?,
        _ => return Err("usage: cargo xtask bench mesh [--reps N]".into()),
    };
    let path = crate::data::data_root().join("single").join("igea.ply");
    let mut t_load = Vec::new();
    let mut t_ops = Vec::new();
    let mut t_heat = Vec::new();
    let mut mesh = None;
    for _ in 0..reps {
        let t = Instant::now();
        let m = read_mesh(&path).map_err(|e| e.to_string())?;
        t_load.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let w = cotan_laplacian(&m);
        let a = vertex_lumped_mass_matrix(&m);
        t_ops.push(t.elapsed().as_secs_f64());
        std::hint::black_box((&w, &a));
        let t = Instant::now();
        let h = HeatSolver::new(&m, &HeatOptions::default()).map_err(|e| e.to_string())?;
        t_heat.push(t.elapsed().as_secs_f64());
        std::hint::black_box(&h);
        mesh = Some(m);
    }
    let m = mesh.ok_or("no repetitions")?;
    let dir = crate::pyenv::workspace_root()
        .join("target")
        .join("bench-mesh");
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let v: Vec<f64> = m.vertices().iter().flatten().copied().collect();
    let f: Vec<f64> = m.faces().iter().flatten().map(|&i| i as f64).collect();
    npy::write_npy(dir.join("V.npy"), &[m.n_vertices(), 3], &v).map_err(|e| e.to_string())?;
    npy::write_npy(dir.join("F.npy"), &[m.n_faces(), 3], &f).map_err(|e| e.to_string())?;
    let out = run_script(
        "bench_mesh.py",
        &[
            dir.join("V.npy").display().to_string(),
            dir.join("F.npy").display().to_string(),
            reps.to_string(),
        ],
    )?;
    let py: serde_json::Value =
        serde_json::from_str(out.trim()).map_err(|e| format!("bad peer output: {e}"))?;
    let pm = |k: &str| -> f64 {
        py[k]
            .as_array()
            .map(|a| median(&a.iter().filter_map(|x| x.as_f64()).collect::<Vec<_>>()))
            .unwrap_or(f64::NAN)
    };
    let (ours_load, ours_ops, ours_heat) = (median(&t_load), median(&t_ops), median(&t_heat));
    println!(
        "bench mesh: single/igea.ply, {} vertices, {} faces, median of {reps}",
        m.n_vertices(),
        m.n_faces()
    );
    println!("| step | noniso (s) | peer | peer (s) | peer / noniso |");
    println!("|---|---:|---|---:|---:|");
    let row = |step: &str, ours: f64, peer: &str, p: f64| {
        println!(
            "| {step} | {ours:.4} | {peer} | {p:.4} | {:.1}x |",
            p / ours
        );
    };
    println!(
        "| load (binary PLY with tristrips) + validation | {ours_load:.4} | (peers get V, F from .npy: {:.4} s) | — | — |",
        pm("load_npy")
    );
    row(
        "W + A",
        ours_ops,
        "scipy vectorized cotan",
        pm("scipy_cotan"),
    );
    row(
        "W + A",
        ours_ops,
        "robust_laplacian.mesh_laplacian",
        pm("robust_laplacian"),
    );
    row(
        "heat setup",
        ours_heat,
        "potpourri3d MeshHeatMethodDistanceSolver",
        pm("pp3d_heat_setup"),
    );
    let total_ours = ours_ops + ours_heat;
    let total_peer = pm("scipy_cotan") + pm("pp3d_heat_setup");
    row(
        "W + A + heat setup",
        total_ours,
        "scipy + potpourri3d",
        total_peer,
    );
    if let Some(e) = py.get("robust_laplacian_error").or(py.get("pp3d_error")) {
        println!("peer error: {e}");
    }
    Ok(())
}
