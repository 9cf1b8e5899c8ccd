//! `noniso demo`: the embedded default. Builds a non-isometric pair in code (a sphere and a
//! stretched, bulged, independently tessellated sphere, with exact ground truth) and runs the
//! correspondence pipeline of noniso-match on it: from a few landmarks, the original method
//! (OBCS12 recovery inside ICP, Ovsjanikov et al. 2012), ZoomOut, and ZoomOut followed by DND
//! (a precise map); and with no guidance at all, the automatic initialization followed by
//! ZoomOut and DND. Maps, texture-transfer renders, error curves and a report go into
//! `./noniso-demo/` (or `--out DIR`).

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

use noniso_match::{MatchOptions, MatchResult, Stage, prepare, run as run_chain};
use noniso_mesh::PreciseMap;
use noniso_refine::Init;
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
    /// Final ZoomOut size k (the landmark functional map starts at k0 = 20).
    #[arg(long, default_value_t = 60)]
    pub k: usize,
    /// ICP iterations of the original method.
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
    // 3. The pipeline: bases once, then the chains.
    pb.set_message("bases");
    let mut opts = MatchOptions::default();
    opts.k = a.k;
    opts.k0 = 20.min(a.k);
    opts.icp = opts.icp.with_iterations(a.icp);
    let t = Instant::now();
    let lm: Vec<(u32, u32)> = lm_src.iter().copied().zip(lm_tgt.iter().copied()).collect();
    let landmarks = Init::Landmarks(lm);
    let (p, _) = prepare(&src, &tgt, &Init::Automatic, &opts)?;
    let t_basis = t.elapsed().as_secs_f64();
    pb.inc(1);
    pb.set_message("match");
    let chain =
        |init: &Init, methods: &str, o: &MatchOptions| -> Result<(MatchResult, f64), CliError> {
            let t = Instant::now();
            let r = run_chain(&p, init, &Stage::parse_chain(methods)?, o, &mut |_| {})?;
            Ok((r, t.elapsed().as_secs_f64()))
        };
    let (r_icp, t_icp) = chain(&landmarks, "icp", &opts)?;
    let (r_zo, t_zo) = chain(&landmarks, "zoomout,dnd", &opts)?;
    let (r_auto, t_auto) = chain(&Init::Automatic, "zoomout,dnd", &opts)?;
    // DND inside ICP, deblurring the landmark functional map (§2.3.1).
    let mut with_icp = opts.clone();
    with_icp.dnd = with_icp.dnd.with_icp(a.icp);
    let (r_dnd, t_dnd) = chain(&landmarks, "dnd", &with_icp)?;
    let precise = |r: &MatchResult, i: usize| r.stage_maps[i].to_precise(&tgt);
    let orig: PreciseMap = precise(&r_icp, 0);
    let zo = precise(&r_zo, 0);
    let zo_dnd = precise(&r_zo, 1);
    let auto = precise(&r_auto, 1);
    let dnd_icp = precise(&r_dnd, 0);
    let stage_time = |r: &MatchResult, i: usize| r.report.stages[i].seconds;
    if let Some(c) = &r_icp.fmap12 {
        write_fmap(&a.out.join("C12.npy"), &c.c12)?;
    }
    maps::write_vertex_map(
        a.out.join("map_obcs12_icp.vmap"),
        &orig.to_vertex_map(&tgt),
        false,
    )?;
    maps::write_vertex_map(
        a.out.join("map_zoomout.vmap"),
        &zo.to_vertex_map(&tgt),
        false,
    )?;
    maps::write_precise_map(a.out.join("map_zoomout_dnd.precise"), &zo_dnd, &tgt)?;
    maps::write_precise_map(a.out.join("map_dnd_icp.precise"), &dnd_icp, &tgt)?;
    maps::write_precise_map(a.out.join("map_automatic_zoomout_dnd.precise"), &auto, &tgt)?;
    pb.inc(1);
    pb.inc(1);
    // 5. Evaluation against the exact ground truth (dense, rounded to target vertices).
    pb.set_message("evaluate");
    let gtv = GroundTruth::dense(&gt.to_vertex_map(&tgt));
    let inputs = EvalInputs {
        ground_truth: Some(&gtv),
        ..Default::default()
    };
    let eval = |m: &PreciseMap| {
        evaluate(
            &src,
            &tgt,
            &MapPoints::from_precise(m),
            &inputs,
            &EvalOptions::default(),
        )
    };
    let rows = [
        (
            "ground truth",
            "ground truth (exact, precise)",
            eval(&gt)?,
            0.0,
        ),
        (
            "obcs12_icp",
            "landmarks → OBCS12 + ICP (vertex map)",
            eval(&orig)?,
            t_icp,
        ),
        (
            "dnd_icp",
            "landmarks → DND + ICP (precise map)",
            eval(&dnd_icp)?,
            t_dnd,
        ),
        (
            "zoomout",
            "landmarks → ZoomOut (vertex map)",
            eval(&zo)?,
            stage_time(&r_zo, 0),
        ),
        (
            "zoomout_dnd",
            "landmarks → ZoomOut → DND (precise map)",
            eval(&zo_dnd)?,
            t_zo,
        ),
        (
            "automatic_zoomout_dnd",
            "no guidance → ZoomOut → DND (precise map)",
            eval(&auto)?,
            t_auto,
        ),
    ];
    let curve = |r: &noniso_eval::EvalReport| r.geodesic_error.as_ref().map(|g| g.curve.clone());
    let series: Vec<Series> = rows
        .iter()
        .filter(|r| r.0 != "zoomout")
        .filter_map(|(_, n, r, _)| curve(r).map(|c| Series::new(*n, c)))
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
    texture_transfer_image(&dnd_icp, &src, &tgt, &tex, &ro)?
        .write_png(a.out.join("transfer_dnd_icp.png"))?;
    texture_transfer_image(&zo_dnd, &src, &tgt, &tex, &ro)?
        .write_png(a.out.join("transfer_zoomout_dnd.png"))?;
    texture_transfer_image(&auto, &src, &tgt, &tex, &ro)?
        .write_png(a.out.join("transfer_automatic_zoomout_dnd.png"))?;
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
        "Pair: icosphere ({} vertices) → UV sphere ({} vertices) deformed by a stretch (1.5, 1, 0.75) and a bulge, both scaled to unit area; exact ground truth from the analytic map. {} landmarks by geodesic farthest-point sampling give a functional map C12 ({k0}×{k0}) from WKS + landmark wave kernel maps (§2.3.1); the original method refines it by {icp} ICP iterations with the OBCS12 recovery, ZoomOut grows it to {k}×{k} (Melzi et al. 2019), DND (ch. 2) turns the result into a precise map. The last row uses no landmarks: WKS descriptors with the orientation-preserving term (the automatic start of `noniso match`). It cannot succeed here: the source is a round sphere, whose WKS is the same at every vertex, so descriptors locate nothing on it; the row shows what an unguided run gives when the descriptors carry no information (over all 206 FAUST test pairs the same start gives 0.061 after ZoomOut, docs/reproductions.md).\n",
        src.n_vertices(),
        tgt.n_vertices(),
        a.landmarks,
        k0 = opts.k0,
        k = a.k,
        icp = a.icp
    );
    let _ = writeln!(
        md,
        "| map | geodesic_error.mean (÷√area) | conformal_distortion.median | conformal_distortion.mean | coverage | time (s) |\n|---|---:|---:|---:|---:|---:|"
    );
    for (_, name, r, t) in &rows {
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
        "Files: `source.off`, `target.off`, `landmarks.txt`, `C12.npy` (after ICP), `ground_truth.precise`, `map_obcs12_icp.vmap`, `map_dnd_icp.precise`, `map_zoomout.vmap`, `map_zoomout_dnd.precise`, `map_automatic_zoomout_dnd.precise`, `error_curves.svg`, `transfer_*.png` (target | source, texture pulled back through the map).\n"
    );
    let _ = writeln!(md, "Timings: bases {t_basis:.2} s, total {total:.2} s.\n");
    let _ = writeln!(
        md,
        "![](transfer_obcs12_icp.png)\n![](transfer_zoomout_dnd.png)\n![](transfer_automatic_zoomout_dnd.png)\n![](error_curves.svg)"
    );
    atomic_write(&a.out.join("report.md"), md.as_bytes())?;
    let mut out = json!({
        "output_dir": a.out.display().to_string(),
        "source_vertices": src.n_vertices(),
        "target_vertices": tgt.n_vertices(),
        "k0": opts.k0,
        "k": a.k,
        "landmarks": a.landmarks,
        "timings": {"basis_s": t_basis, "obcs12_s": t_icp, "dnd_s": t_dnd, "zoomout_dnd_s": t_zo, "automatic_s": t_auto, "total_s": total},
    });
    for (key, _, r, t) in &rows[1..] {
        out[*key] = json!({
            "geodesic_error": {"mean": g(r)},
            "conformal_distortion": {"median": r.conformal_distortion.median, "mean": r.conformal_distortion.mean},
            "coverage": r.coverage,
            "seconds": t,
        });
    }
    if a.json {
        print_json(&out);
    } else {
        print!("{md}");
        println!("\nwrote {}", a.out.join("report.md").display());
    }
    Ok(ExitCode::SUCCESS)
}
