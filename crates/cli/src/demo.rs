//! `noniso demo`: the embedded default. Builds a non-isometric pair in code (a sphere and a
//! stretched, bulged, independently tessellated sphere, with exact ground truth), computes a
//! functional map from a few landmarks (WKS + landmark wave kernel maps, §2.3.1), recovers a
//! pointwise map with the original method (OBCS12 nearest neighbour inside ICP) and with DND
//! (precise projection inside ICP), and writes maps, texture-transfer renders, error curves and
//! a report into `./noniso-demo/` (or `--out DIR`).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use noniso_eval::{
    EvalInputs, EvalOptions, GroundTruth, MapPoints, PlotOptions, Series, evaluate,
    write_curves_png, write_curves_svg,
};
use noniso_mesh::fixtures;
use noniso_mesh::io::{atomic_write, maps, write_mesh};
use noniso_mesh::sampling::{SamplingMetric, farthest_point_sampling};

use noniso_refine::dnd::{DndOptions, deblur};
use noniso_refine::fmap::{functional_map_from_landmarks, functional_map_from_precise, obcs12_icp};
use noniso_spectral::{EigenOptions, LaplaceBasis};
use noniso_viz::{Checkerboard, RenderOptions, View, texture_transfer_image};
use serde_json::json;

use crate::common::write_fmap;
use crate::util::{CliError, print_json, progress};

/// Arguments of `noniso demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "noniso-demo")]
    pub out: PathBuf,
    /// Number of landmarks.
    #[arg(long, default_value_t = 16)]
    pub landmarks: usize,
    /// Basis sizes: k for the functional map (k1 = k2), and k1 for DND's deblurring.
    #[arg(long, default_value_t = 30)]
    pub k: usize,
    /// ICP iterations for both recoveries.
    #[arg(long, default_value_t = 5)]
    pub icp: usize,
    /// Print the report as JSON too.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: Args) -> Result<ExitCode, CliError> {
    let t0 = Instant::now();
    let pb = progress(7, "demo");
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    // 1. The pair.
    pb.set_message("pair");
    let pair = fixtures::sphere_pair(4, 24, 48);
    let (src, _) = pair.source.scaled_to_unit_area();
    let (tgt, _) = pair.target.scaled_to_unit_area();
    let gt = pair.ground_truth.clone();
    write_mesh(&src, a.out.join("source.off"))?;
    write_mesh(&tgt, a.out.join("target.off"))?;
    maps::write_precise_map(a.out.join("ground_truth.precise"), &gt, &tgt)?;
    pb.inc(1);
    // 2. Landmarks: farthest-point samples on the source, their true images on the target.
    pb.set_message("landmarks");
    let lm_src = farthest_point_sampling(&src, a.landmarks, 0, SamplingMetric::Geodesic);
    let lm_tgt: Vec<u32> = lm_src
        .iter()
        .map(|&v| gt.points[v as usize].nearest_corner_vertex(&tgt))
        .collect();
    let mut lm_text = String::from("# source_vertex target_vertex (0-based)\n");
    for (s, t) in lm_src.iter().zip(&lm_tgt) {
        let _ = writeln!(lm_text, "{s} {t}");
    }
    atomic_write(&a.out.join("landmarks.txt"), lm_text.as_bytes())?;
    pb.inc(1);
    // 3. Bases and the functional map from WKS + landmark WKM descriptors.
    pb.set_message("bases");
    let t = Instant::now();
    let k1_dnd = (2 * a.k).max(a.k + 10);
    let b1 = LaplaceBasis::compute(&src, k1_dnd, &EigenOptions::default())?.0;
    let b2 = LaplaceBasis::compute(&tgt, a.k, &EigenOptions::default())?.0;
    let t_basis = t.elapsed().as_secs_f64();
    pb.inc(1);
    pb.set_message("fmap");
    let (s1, s2) = (b1.truncate(a.k), b2.truncate(a.k));
    let lm: Vec<(u32, u32)> = lm_src.iter().copied().zip(lm_tgt.iter().copied()).collect();
    let c12 = functional_map_from_landmarks(&s1, &s2, &lm)?;
    write_fmap(&a.out.join("C12.npy"), &c12)?;
    pb.inc(1);
    // 4. Recoveries.
    pb.set_message("recover");
    let t = Instant::now();
    let orig = obcs12_icp(&c12, &s1, &s2, &tgt, a.icp)?.to_precise(&tgt);
    let t_orig = t.elapsed().as_secs_f64();
    // DND: the same ICP refinement of C12 (k × k), then deblurring with k1 = 2k source functions.
    let t = Instant::now();
    let icp = deblur(&c12, &s1, &s2, &tgt, &DndOptions::default().with_icp(a.icp))?;
    let c_big = functional_map_from_precise(&icp.map, &tgt, &b1, &b2, k1_dnd, a.k)?;
    let dnd = deblur(&c_big, &b1, &b2, &tgt, &DndOptions::default())?;
    let t_dnd = t.elapsed().as_secs_f64();
    maps::write_vertex_map(
        a.out.join("map_obcs12_icp.vmap"),
        &orig.to_vertex_map(&tgt),
        false,
    )?;
    maps::write_precise_map(a.out.join("map_dnd_icp.precise"), &dnd.map, &tgt)?;
    pb.inc(1);
    // 5. Evaluation against the exact ground truth (dense, rounded to target vertices).
    pb.set_message("evaluate");
    let gtv = GroundTruth::dense(&gt.to_vertex_map(&tgt));
    let inputs = EvalInputs {
        ground_truth: Some(&gtv),
        ..Default::default()
    };
    let e_gt = evaluate(
        &src,
        &tgt,
        &MapPoints::from_precise(&gt),
        &inputs,
        &EvalOptions::default(),
    )?;
    let e_orig = evaluate(
        &src,
        &tgt,
        &MapPoints::from_precise(&orig),
        &inputs,
        &EvalOptions::default(),
    )?;
    let e_dnd = evaluate(
        &src,
        &tgt,
        &MapPoints::from_precise(&dnd.map),
        &inputs,
        &EvalOptions::default(),
    )?;
    let curve = |r: &noniso_eval::EvalReport| r.geodesic_error.as_ref().map(|g| g.curve.clone());
    let series: Vec<Series> = [
        ("ground truth", &e_gt),
        ("OBCS12 + ICP", &e_orig),
        ("DND + ICP", &e_dnd),
    ]
    .iter()
    .filter_map(|(n, r)| curve(r).map(|c| Series::new(*n, c)))
    .collect();
    let mut po = PlotOptions::default();
    po.title = "Demo: geodesic error of the recovered maps".into();
    write_curves_svg(a.out.join("error_curves.svg"), &series, &po)?;
    write_curves_png(a.out.join("error_curves.png"), &series, &po)?;
    pb.inc(1);
    // 6. Renders.
    pb.set_message("render");
    let ro = RenderOptions::new(
        480,
        480,
        View::Custom {
            yaw: 30.0,
            pitch: 20.0,
        },
    );
    let tex = Checkerboard::default();
    texture_transfer_image(&orig, &src, &tgt, &tex, &ro)?
        .write_png(a.out.join("transfer_obcs12_icp.png"))?;
    texture_transfer_image(&dnd.map, &src, &tgt, &tex, &ro)?
        .write_png(a.out.join("transfer_dnd_icp.png"))?;
    texture_transfer_image(&gt, &src, &tgt, &tex, &ro)?
        .write_png(a.out.join("transfer_ground_truth.png"))?;
    pb.inc(1);
    pb.finish_and_clear();
    let g = |r: &noniso_eval::EvalReport| {
        r.geodesic_error
            .as_ref()
            .map(|g| g.mean)
            .unwrap_or(f64::NAN)
    };
    let total = t0.elapsed().as_secs_f64();
    let mut md = String::new();
    let _ = writeln!(md, "# noniso demo report\n");
    let _ = writeln!(
        md,
        "Pair: icosphere ({} vertices) → UV sphere ({} vertices) deformed by a stretch (1.5, 1, 0.75) and a bulge, both scaled to unit area; exact ground truth from the analytic map. {} landmarks by geodesic farthest-point sampling, functional map C12 ({k}×{k}) from WKS + landmark wave kernel maps (§2.3.1), {icp} ICP iterations.\n",
        src.n_vertices(),
        tgt.n_vertices(),
        a.landmarks,
        k = a.k,
        icp = a.icp
    );
    let _ = writeln!(
        md,
        "| map | geodesic_error.mean (÷√area) | conformal_distortion.median | conformal_distortion.mean | coverage | time (s) |\n|---|---:|---:|---:|---:|---:|"
    );
    for (name, r, t) in [
        ("ground truth (exact, precise)", &e_gt, 0.0),
        ("OBCS12 + ICP (vertex map)", &e_orig, t_orig),
        ("DND + ICP (precise map)", &e_dnd, t_dnd),
    ] {
        let _ = writeln!(
            md,
            "| {name} | {:.4} | {:.4} | {:.4} | {:.3} | {t:.2} |",
            g(r),
            r.conformal_distortion.median,
            r.conformal_distortion.mean,
            r.coverage
        );
    }
    let _ = writeln!(
        md,
        "\nThe ground truth row is not exactly 0 because errors are measured against the ground truth rounded to target vertices.\n"
    );
    let _ = writeln!(
        md,
        "Files: `source.off`, `target.off`, `landmarks.txt`, `C12.npy`, `ground_truth.precise`, `map_obcs12_icp.vmap`, `map_dnd_icp.precise`, `error_curves.svg`, `transfer_*.png` (target | source, texture pulled back through the map).\n"
    );
    let _ = writeln!(md, "Timings: bases {t_basis:.2} s, total {total:.2} s.\n");
    let _ = writeln!(
        md,
        "![](transfer_obcs12_icp.png)\n![](transfer_dnd_icp.png)\n![](error_curves.svg)"
    );
    atomic_write(&a.out.join("report.md"), md.as_bytes())?;
    let out = json!({
        "output_dir": a.out.display().to_string(),
        "source_vertices": src.n_vertices(),
        "target_vertices": tgt.n_vertices(),
        "k": a.k,
        "landmarks": a.landmarks,
        "obcs12_icp": {"geodesic_error": {"mean": g(&e_orig)}, "conformal_distortion": {"median": e_orig.conformal_distortion.median, "mean": e_orig.conformal_distortion.mean}, "coverage": e_orig.coverage},
        "dnd_icp": {"geodesic_error": {"mean": g(&e_dnd)}, "conformal_distortion": {"median": e_dnd.conformal_distortion.median, "mean": e_dnd.conformal_distortion.mean}, "coverage": e_dnd.coverage},
        "timings": {"basis_s": t_basis, "obcs12_s": t_orig, "dnd_s": t_dnd, "total_s": total},
    });
    if a.json {
        print_json(&out);
    } else {
        print!("{md}");
        println!("\nwrote {}", a.out.join("report.md").display());
    }
    Ok(ExitCode::SUCCESS)
}
