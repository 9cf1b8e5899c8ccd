//! Validates the shared datasets and evaluates the published maps of a few test pairs of
//! tosca_noniso_5k, printing a summary table (a real-data check for the lead's xtask).
//!
//! `cargo run --release -p noniso-eval --example eval_published [N_PAIRS] [OUT_DIR]`

use noniso_eval::*;

fn main() -> Result<()> {
    let root = data_root();
    let n_pairs: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(2);
    let out = std::env::args().nth(2);
    let t0 = std::time::Instant::now();
    let checks = check_dataset(&root)?;
    println!("check_dataset: {:.1} s", t0.elapsed().as_secs_f64());
    for c in &checks {
        println!("{}", serde_json::to_string(c).unwrap_or_default());
    }
    let paths = DatasetPaths::new(&root, Dataset::ToscaNoniso5k);
    let pairs = read_test_pairs(paths.test_pairs())?;
    let mut series_all: Vec<(String, Vec<f64>)> = Vec::new();
    let mut reports: Vec<(String, EvalReport)> = Vec::new();
    for (a, b) in pairs.iter().take(n_pairs) {
        let pair = Pair::load(&root, Dataset::ToscaNoniso5k, a, b)?;
        for sym in [false, true] {
            if let Some((l1, l2)) = pair.segmentations(sym)? {
                let gt = &pair.ground_truth;
                let agree = gt
                    .source
                    .iter()
                    .zip(&gt.target)
                    .filter(|(s, t)| l1[**s as usize] == l2[**t as usize])
                    .count();
                let mut k1 = l1.clone();
                k1.sort();
                k1.dedup();
                let mut k2 = l2.clone();
                k2.sort();
                k2.dedup();
                println!(
                    "{a} -> {b} seg.{}: {} / {} labels; ground-truth rows with equal labels {:.3}",
                    if sym { "sym" } else { "nonsym" },
                    k1.len(),
                    k2.len(),
                    agree as f64 / gt.len() as f64
                );
            }
        }
        for method in pair.map_methods() {
            let map = pair.load_map(&method)?;
            let inputs = EvalInputs {
                ground_truth: Some(&pair.ground_truth),
                ..Default::default()
            };
            let seg = pair.segmentations(false)?;
            let inputs = EvalInputs {
                segmentation: seg.as_ref().map(|(x, y)| (x.as_slice(), y.as_slice())),
                ..inputs
            };
            let t = std::time::Instant::now();
            let r = evaluate(&pair.source, &pair.target, &map, &inputs, &EvalOptions::default())?;
            let g = r.geodesic_error.as_ref().expect("ground truth given");
            println!(
                "{a} -> {b} {method:>22}: geo {:.4} sym {:.4} conf {:.3} area {:.3} cov {:.3} seg {:?} unmatched {} ({:.2} s, {} FMM)",
                g.mean,
                g.sym_mean.unwrap_or(f64::NAN),
                r.conformal_distortion.mean,
                r.area_distortion.mean,
                r.coverage,
                r.segmentation_compatibility,
                g.n_unmatched,
                t.elapsed().as_secs_f64(),
                g.info.n_fast_marching
            );
            match series_all.iter_mut().find(|(m, _)| *m == method) {
                Some((_, v)) => v.extend(&g.per_row_sym.clone().unwrap_or_default()),
                None => series_all.push((method.clone(), g.per_row_sym.clone().unwrap_or_default())),
            }
            reports.push((format!("{method} {a}->{b}"), r));
        }
    }
    let th = GeodesicErrorOptions::default().thresholds();
    let series: Vec<Series> = series_all
        .iter()
        .map(|(m, v)| Series::new(m.clone(), Curve::cumulative(v, &th)))
        .collect();
    let table = summary_table(&reports.iter().map(|(n, r)| (n.clone(), r)).collect::<Vec<_>>());
    println!("{}", table.to_markdown());
    if let Some(dir) = out {
        let dir = std::path::PathBuf::from(dir);
        std::fs::create_dir_all(&dir).map_err(|e| EvalError::Io { path: dir.clone(), source: e })?;
        let opts = PlotOptions::titled("tosca_noniso_5k, symmetry-aware", "geodesic error / sqrt(area)");
        write_curves_svg(dir.join("geodesic_error.svg"), &series, &opts)?;
        write_curves_png(dir.join("geodesic_error.png"), &series, &opts)?;
        noniso_mesh::io::atomic_write(&dir.join("summary.csv"), table.to_csv().as_bytes())?;
        println!("wrote {}", dir.display());
    }
    Ok(())
}
