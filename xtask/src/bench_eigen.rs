//! `cargo xtask bench eigen`: the first k Laplace–Beltrami eigenpairs (noniso-spectral's
//! shift-invert block Krylov–Schur) against scipy.sparse.linalg.eigsh(W, k, M=A, sigma=-0.01)
//! on the same W and unit-area lumped mass A, in the same run; medians over repetitions,
//! accuracy comparison (eigenvalues, subspace cosines, residuals) done by the Python side.

use std::path::PathBuf;
use std::time::Instant;

use noniso_mesh::io::{npy, read_mesh};
use noniso_mesh::operators::cotan_laplacian;
use noniso_spectral::{EigenOptions, generalized_eigen};

use crate::pyenv::{median, run_script, workspace_root};

const USAGE: &str = "usage: cargo xtask bench eigen [--k 50,100,200] [--runs N] [--mesh PATH]... [--no-peer] [--breakdown]";

pub fn run(args: &[String]) -> Result<(), String> {
    let mut ks = vec![50usize, 100, 200];
    let mut runs = 3usize;
    let mut meshes: Vec<PathBuf> = Vec::new();
    let mut peer = true;
    let mut breakdown = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--k" => {
                let v = it.next().ok_or(USAGE)?;
                ks = v
                    .split(',')
                    .map(|s| s.trim().parse().map_err(|_| format!("bad --k {v}")))
                    .collect::<Result<_, _>>()?;
            }
            "--runs" => runs = it.next().ok_or(USAGE)?.parse().map_err(|_| USAGE)?,
            "--mesh" => meshes.push(PathBuf::from(it.next().ok_or(USAGE)?)),
            "--no-peer" => peer = false,
            "--breakdown" => breakdown = true,
            _ => return Err(USAGE.into()),
        }
    }
    if meshes.is_empty() {
        let root = crate::data::data_root();
        meshes = vec![
            root.join("faust_5k/vtx_5k/tr_reg_000.off"),
            root.join("tosca_full/cat0.off"),
            root.join("single/igea.ply"),
        ];
    }
    let sigma = EigenOptions::default().shift;
    let out_dir = workspace_root().join("target").join("bench-eigen");
    std::fs::create_dir_all(&out_dir).map_err(|e| e.to_string())?;
    println!(
        "| mesh | #V | k | noniso (s) | scipy eigsh (s) | speedup | max |Δλ|/(λ+1) | max |Δλ|/λ (λ>0) | min cos (dim) | max ρ noniso | max ρ scipy | inertia |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for path in &meshes {
        let name = path
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mesh = match read_mesh(path) {
            Ok(m) => m,
            Err(e) => {
                println!("| {name} | skipped: {e} |");
                continue;
            }
        };
        let n = mesh.n_vertices();
        let w = cotan_laplacian(&mesh);
        let area: f64 = mesh.vertex_dual_areas().iter().sum();
        let mass: Vec<f64> = mesh.vertex_dual_areas().iter().map(|a| a / area).collect();
        let wa = out_dir.join(format!("{name}.WA.npz"));
        if peer {
            let wr = w.as_ref();
            let (mut r, mut c, mut v) = (Vec::new(), Vec::new(), Vec::new());
            for col in 0..n {
                for (&row, &val) in wr.row_idx_of_col_raw(col).iter().zip(wr.val_of_col(col)) {
                    r.push(row as f64);
                    c.push(col as f64);
                    v.push(val);
                }
            }
            let nnz = v.len();
            npy::write_npz(
                &wa,
                &[
                    ("rows", &[nnz], &r),
                    ("cols", &[nnz], &c),
                    ("vals", &[nnz], &v),
                    ("mass", &[n], &mass),
                ],
            )
            .map_err(|e| e.to_string())?;
        }
        for &k in &ks {
            let mut times = Vec::new();
            let mut last = None;
            for _ in 0..runs {
                let t = Instant::now();
                let r = generalized_eigen(&w, &mass, k, &EigenOptions::default())
                    .map_err(|e| format!("{name}: {e}"))?;
                times.push(t.elapsed().as_secs_f64());
                last = Some(r);
            }
            let r = last.ok_or("--runs must be positive")?;
            if breakdown {
                let t = &r.info.timings;
                eprintln!(
                    "{name} k={k}: total {:.4} | factorization {:.4} operator {:.4} orthogonalization {:.4} rayleigh-ritz {:.4} restart {:.4} residuals {:.4} inertia {:.4} | restarts {} applications {} m {} p {} residual evaluations {} refinements {} rescues {}",
                    t.total,
                    t.factorization,
                    t.operator,
                    t.orthogonalization,
                    t.rayleigh_ritz,
                    t.restart,
                    t.residuals,
                    t.inertia,
                    r.info.restarts,
                    r.info.applications,
                    r.info.basis_size,
                    r.info.kept,
                    r.info.residual_evaluations,
                    r.info.refinements,
                    r.info.rescues,
                );
            }
            let ours_t = median(&times);
            let maxres = r.info.residuals.iter().cloned().fold(0.0, f64::max);
            let inertia = match r.info.inertia_check {
                Some(c) if c.passed => format!("ok ({} < τ)", c.computed_below),
                Some(c) => format!("FAILED ({} vs {})", c.computed_below, c.inertia.negative),
                None => "n/a".into(),
            };
            if !peer {
                println!(
                    "| {name} | {n} | {k} | {ours_t:.3} | - | - | - | - | - | {maxres:.1e} | - | {inertia} |"
                );
                continue;
            }
            let ours_path = out_dir.join(format!("{name}.k{k}.ours.npz"));
            let mut ev = Vec::with_capacity(n * k);
            for i in 0..n {
                for j in 0..k {
                    ev.push(r.evecs[(i, j)]);
                }
            }
            npy::write_npz(
                &ours_path,
                &[("evals", &[k], &r.evals), ("evecs", &[n, k], &ev)],
            )
            .map_err(|e| e.to_string())?;
            drop(ev);
            let out = run_script(
                "bench_eigen.py",
                &[
                    wa.display().to_string(),
                    ours_path.display().to_string(),
                    k.to_string(),
                    runs.to_string(),
                    sigma.to_string(),
                ],
            )?;
            let _ = std::fs::remove_file(&ours_path);
            let py: serde_json::Value = serde_json::from_str(out.trim())
                .map_err(|e| format!("bad peer output: {e}: {out}"))?;
            let pt: Vec<f64> = py["times"]
                .as_array()
                .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
                .unwrap_or_default();
            let scipy_t = median(&pt);
            let f = |key: &str| py[key].as_f64().unwrap_or(f64::NAN);
            println!(
                "| {name} | {n} | {k} | {ours_t:.3} | {scipy_t:.3} | {:.2}x | {:.1e} | {:.1e} | {:.10} ({}) | {maxres:.1e} | {:.1e} | {inertia} |",
                scipy_t / ours_t,
                f("max_rel_eval_diff_lambda_plus_1"),
                f("max_rel_eval_diff"),
                f("min_subspace_cos"),
                py["subspace_dim"].as_u64().unwrap_or(0),
                f("scipy_max_residual"),
            );
        }
        let _ = std::fs::remove_file(&wa);
    }
    println!(
        "\nσ = {sigma} (unit area, both solvers); noniso tol = {:.0e} on ρ = ‖Wφ−λAφ‖_(A⁻¹)/(λ+1); median of {runs} runs; threads = {}",
        EigenOptions::default().tol,
        rayon::current_num_threads()
    );
    Ok(())
}
