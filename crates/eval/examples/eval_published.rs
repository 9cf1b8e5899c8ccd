//! Validates the shared datasets and evaluates the published maps of the first N test pairs
//! of tosca_noniso_5k, printing a Markdown table and writing the symmetry-aware geodesic error
//! curves (SVG, PNG, CSV) — the real-data check the lead's xtask can run.
//!
//! `cargo run --release -p noniso-eval --example eval_published [N_PAIRS] [OUT_DIR]`

use noniso_eval::*;

fn main() -> Result<()> {
    let root = data_root();
    let n_pairs: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(5);
    let out = std::env::args().nth(2);
    let t0 = std::time::Instant::now();
    let checks = check_dataset(&root)?;
    println!(
        "check_dataset({}): {:.1} s",
        root.display(),
        t0.elapsed().as_secs_f64()
    );
    for c in &checks {
        println!("{}", serde_json::to_string(c).unwrap_or_default());
    }
    let t1 = std::time::Instant::now();
    let s = benchmark_published_maps(
        &root,
        Dataset::ToscaNoniso5k,
        Some(n_pairs),
        &EvalOptions::default(),
    )?;
    println!(
        "tosca_noniso_5k, first {n_pairs} test pairs: {:.1} s",
        t1.elapsed().as_secs_f64()
    );
    let table = methods_table(&s);
    println!("{}", table.to_markdown());
    if let Some(dir) = out {
        let dir = std::path::PathBuf::from(dir);
        std::fs::create_dir_all(&dir).map_err(|e| EvalError::Io {
            path: dir.clone(),
            source: e,
        })?;
        let series = summary_series(&s, true);
        let opts = PlotOptions::titled(
            "tosca_noniso_5k published maps (symmetry-aware)",
            "geodesic error / sqrt(area)",
        );
        write_curves_svg(dir.join("geodesic_error.svg"), &series, &opts)?;
        write_curves_png(dir.join("geodesic_error.png"), &series, &opts)?;
        noniso_mesh::io::atomic_write(&dir.join("curves.csv"), curves_csv(&series).as_bytes())?;
        noniso_mesh::io::atomic_write(&dir.join("methods.csv"), table.to_csv().as_bytes())?;
        println!("wrote {}", dir.display());
    }
    Ok(())
}
