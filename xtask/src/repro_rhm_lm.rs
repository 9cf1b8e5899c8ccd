//! `cargo xtask repro fig3.6 [--pairs N] [--landmarks R] [--no-heads]`: landmark-initialized
//! RHM (thesis Fig. 3.6 analogue, §3.4.2) and its sensitivity to noisy landmarks (Fig. 3.9,
//! §3.4.4), on tosca_noniso_5k test pairs and the heads pair, written to
//! `docs/repro/37_fig3.6.md`.
//!
//! The BIM/SHREC'07 landmark benchmark of the thesis is not in the shared data. Instead, R
//! landmarks per TOSCA pair are taken from the sparse ground truth (farthest-point sampled in
//! R³ among its rows), and every error is measured on the held-back rows only. Rows: RHM from
//! the landmarks (Voronoi start, §3.3.2), the `zoomout,dnd` chain from the same landmarks, the
//! published BCICP maps (from WKSini, not from landmarks: the reference of the benchmark), and
//! RHM from three corrupted landmark sets: every landmark's target moved to a random vertex 5
//! rings away; two landmarks' targets replaced by their symmetric counterparts (swapped sides);
//! one landmark's target merged onto another's.

use std::fmt::Write as _;
use std::time::Instant;

use noniso_eval::{
    Dataset, DatasetPaths, EvalInputs, EvalOptions, EvalReport, GroundTruth, MapPoints, evaluate,
    read_test_pairs,
};
use noniso_match::{BenchmarkPair, MatchOptions, Stage, prepare, run};
use noniso_mesh::{PointwiseMap, TriMesh};
use noniso_refine::rhm::{RhmOptions, rhm};
use noniso_refine::{Init, PairProblem};
use noniso_viz::{Checkerboard, Frame, RenderOptions, View, texture_transfer_image};
use rand::{Rng, SeedableRng, rngs::SmallRng};

use crate::repro::{figures, spread, write_section};

type R<T> = Result<T, String>;

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

const ROWS: [&str; 6] = [
    "RHM from the landmarks",
    "zoomout,dnd from the landmarks",
    "WKSini_direct_BCICP (published)",
    "RHM, landmarks moved 5 rings",
    "RHM, 2 landmarks on the symmetric side",
    "RHM, 1 landmark merged onto another",
];

#[derive(Default, Clone)]
struct Acc {
    held: Vec<f64>,
    sym: Vec<f64>,
    at_landmarks: Vec<f64>,
    conformal: Vec<f64>,
    reversibility: Vec<f64>,
    seconds: Vec<f64>,
}

/// `r` ground-truth rows spread by farthest-point sampling of their source vertices in R³.
fn pick_landmarks(m1: &TriMesh, gt: &GroundTruth, r: usize) -> Vec<usize> {
    let v = m1.vertices();
    let d2 = |a: u32, b: u32| {
        let (p, q) = (v[a as usize], v[b as usize]);
        (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>()
    };
    let mut chosen = vec![0usize];
    let mut best: Vec<f64> = gt.source.iter().map(|&x| d2(x, gt.source[0])).collect();
    while chosen.len() < r.min(gt.source.len()) {
        let (i, _) = best
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .expect("rows");
        chosen.push(i);
        for (j, b) in best.iter_mut().enumerate() {
            *b = b.min(d2(gt.source[j], gt.source[i]));
        }
    }
    chosen
}

/// The rows of `gt` whose source vertex is not a landmark, or only those that are.
fn subset(gt: &GroundTruth, keep: impl Fn(u32) -> bool) -> R<GroundTruth> {
    let idx: Vec<usize> = (0..gt.source.len())
        .filter(|&i| keep(gt.source[i]))
        .collect();
    let mut g = GroundTruth::sparse(
        idx.iter().map(|&i| gt.source[i]).collect(),
        idx.iter().map(|&i| gt.target[i]).collect(),
    )
    .map_err(s)?;
    g.target_sym = gt
        .target_sym
        .as_ref()
        .map(|t| idx.iter().map(|&i| t[i]).collect());
    Ok(g)
}

/// A random vertex exactly `rings` rings from `v` (or the farthest ring reached).
fn ring_move(m: &TriMesh, v: u32, rings: usize, rng: &mut SmallRng) -> u32 {
    let nb = m.vertex_neighbors();
    let mut seen = vec![false; m.n_vertices()];
    seen[v as usize] = true;
    let mut front = vec![v];
    for _ in 0..rings {
        let mut next = Vec::new();
        for &u in &front {
            for &w in nb.of(u as usize) {
                if !seen[w as usize] {
                    seen[w as usize] = true;
                    next.push(w);
                }
            }
        }
        if next.is_empty() {
            break;
        }
        front = next;
    }
    front[rng.random_range(0..front.len())]
}

fn eval(
    bp: &BenchmarkPair,
    m12: &PointwiseMap,
    m21: Option<&PointwiseMap>,
    gt: &GroundTruth,
) -> R<EvalReport> {
    let (src, tgt) = (&bp.pair.source, &bp.pair.target);
    let rev = m21.map(|r| MapPoints::from_precise(&r.to_precise(src)));
    evaluate(
        src,
        tgt,
        &MapPoints::from_precise(&m12.to_precise(tgt)),
        &EvalInputs {
            ground_truth: Some(gt),
            distances: Some(&bp.fields),
            reverse: rev.as_ref(),
            ..Default::default()
        },
        &EvalOptions::default(),
    )
    .map_err(s)
}

fn render(name: &str, map: &PointwiseMap, m1: &TriMesh, m2: &TriMesh, z_up: bool) -> R<String> {
    let mut ro = RenderOptions::new(300, 300, View::Front);
    if z_up {
        ro.frame = Frame::z_up();
    } else {
        ro.view = View::Custom {
            yaw: 180.0,
            pitch: 0.0,
        };
    }
    let img = texture_transfer_image(&map.to_precise(m2), m1, m2, &Checkerboard::default(), &ro)
        .map_err(s)?;
    let f = format!("{name}.png");
    img.write_png(figures().join(&f)).map_err(s)?;
    Ok(f)
}

fn rhm_maps(p: &PairProblem, lm: &[(u32, u32)]) -> R<(PointwiseMap, PointwiseMap, f64)> {
    let t = Instant::now();
    let out = rhm(p, &Init::Landmarks(lm.to_vec()), &RhmOptions::default()).map_err(s)?;
    Ok((
        PointwiseMap::Precise(out.result.map12),
        PointwiseMap::Precise(out.result.map21),
        t.elapsed().as_secs_f64(),
    ))
}

pub fn run_repro(args: &[&str]) -> R<()> {
    let mut n_pairs = 6usize;
    let mut r = 10usize;
    let mut heads = true;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match *a {
            "--pairs" => n_pairs = it.next().and_then(|x| x.parse().ok()).ok_or("--pairs N")?,
            "--landmarks" => {
                r = it
                    .next()
                    .and_then(|x| x.parse().ok())
                    .ok_or("--landmarks R")?
            }
            "--no-heads" => heads = false,
            _ => return Err(format!("unknown argument {a:?}")),
        }
    }
    let t0 = Instant::now();
    let root = crate::data::data_root();
    let ds = Dataset::ToscaNoniso5k;
    let paths = DatasetPaths::new(&root, ds);
    let pairs = spread(&read_test_pairs(paths.test_pairs()).map_err(s)?, n_pairs);
    let mut acc: Vec<Acc> = vec![Acc::default(); ROWS.len()];
    let chain = Stage::parse_chain("zoomout,dnd").map_err(s)?;
    let mut mo = MatchOptions::default();
    mo.reverse = true;
    let mut rng = SmallRng::seed_from_u64(36);
    let mut renders = String::new();
    for (pi, (a, b)) in pairs.iter().enumerate() {
        let bp = BenchmarkPair::load(&root, ds, a, b, 100).map_err(s)?;
        let gt = &bp.pair.ground_truth;
        let rows = pick_landmarks(&bp.pair.source, gt, r);
        let lm: Vec<(u32, u32)> = rows.iter().map(|&i| (gt.source[i], gt.target[i])).collect();
        let lm_src: Vec<u32> = lm.iter().map(|l| l.0).collect();
        let held = subset(gt, |v| !lm_src.contains(&v))?;
        let at = subset(gt, |v| lm_src.contains(&v))?;
        let p = &bp.problem;
        let mut put =
            |k: usize, m12: &PointwiseMap, m21: Option<&PointwiseMap>, secs: f64| -> R<()> {
                let e = eval(&bp, m12, m21, &held)?;
                let g = e.geodesic_error.as_ref().ok_or("no geodesic error")?;
                let el = eval(&bp, m12, None, &at)?;
                let a = &mut acc[k];
                a.held.push(g.mean);
                a.sym.push(g.sym_mean.unwrap_or(f64::NAN));
                a.at_landmarks
                    .push(el.geodesic_error.as_ref().map_or(f64::NAN, |g| g.mean));
                a.conformal.push(e.conformal_distortion.median);
                a.reversibility
                    .push(e.reversibility.as_ref().map_or(f64::NAN, |x| x.mean));
                a.seconds.push(secs);
                Ok(())
            };
        let (r12, r21, t_rhm) = rhm_maps(p, &lm)?;
        put(0, &r12, Some(&r21), t_rhm)?;
        let t = Instant::now();
        let z = run(p, &Init::Landmarks(lm.clone()), &chain, &mo, &mut |_| {}).map_err(s)?;
        let zs = t.elapsed().as_secs_f64();
        put(1, &z.map12, z.map21.as_ref(), zs)?;
        let c12 = bp.published_map("WKSini_direct_BCICP").map_err(s)?;
        let c21 = bp.published_reverse_map("WKSini_direct_BCICP").map_err(s)?;
        put(2, &c12, Some(&c21), 0.0)?;
        if pi == 0 {
            let (m1, m2) = (&bp.pair.source, &bp.pair.target);
            for (tag, m) in [("rhm", &r12), ("dnd", &z.map12), ("bcicp", &c12)] {
                let f = render(&format!("fig3.6_{a}_{b}_{tag}"), m, m1, m2, true)?;
                let _ = write!(renders, "{tag}: ![](figures/{f}) ");
            }
        }
        // Fig. 3.9: corrupted landmarks.
        let tgt = p.target().mesh();
        let moved: Vec<(u32, u32)> = lm
            .iter()
            .map(|&(x, y)| (x, ring_move(tgt, y, 5, &mut rng)))
            .collect();
        let (m12, m21, ts) = rhm_maps(p, &moved)?;
        put(3, &m12, Some(&m21), ts)?;
        if let Some(sym) = &gt.target_sym {
            let mut flipped = lm.clone();
            for &k in &[1usize, 2] {
                if k < flipped.len() {
                    flipped[k].1 = sym[rows[k]];
                }
            }
            let (m12, m21, ts) = rhm_maps(p, &flipped)?;
            put(4, &m12, Some(&m21), ts)?;
        }
        let mut merged = lm.clone();
        if merged.len() > 2 {
            merged[1].1 = merged[2].1;
        }
        let (m12, m21, ts) = rhm_maps(p, &merged)?;
        put(5, &m12, Some(&m21), ts)?;
        eprintln!(
            "  repro fig3.6: {}/{} pairs, {:.0} s",
            pi + 1,
            pairs.len(),
            t0.elapsed().as_secs_f64()
        );
    }
    let mean = |v: &[f64]| noniso_eval::finite_mean(v);
    let mut md =
        String::from("## fig3.6 / fig3.9: landmark-initialized RHM, and noisy landmarks\n\n");
    let _ = writeln!(
        md,
        "The landmark benchmark of the thesis (BIM, SHREC'07 with user landmarks) is not in the shared data. On {} tosca_noniso_5k test pairs (evenly spread over the list), {r} landmarks per pair are taken from the sparse ground truth (farthest-point sampled in R³ among its rows); errors (÷ √area) are measured on the held-back ground-truth rows, and at the landmarks' own rows against their correct targets (the landmark error of Fig. 3.9). RHM: the paper's defaults from the geodesic Voronoi start (§3.3.2), landmarks not used after it. `zoomout,dnd`: the pipeline from the same landmarks (landmark functional map at k = 20, ZoomOut to 80, DND 60 × 50), each direction. BCICP: the published maps, from WKSini rather than landmarks. Corruptions (Fig. 3.9): every landmark's target moved to a random vertex 5 rings away; two landmarks' targets replaced by their symmetric counterparts; one landmark's target merged onto another's.\n",
        pairs.len()
    );
    md += "| map | geodesic_error.mean (held back) | sym_mean | error at the landmarks | conformal_distortion.median | reversibility.mean | seconds |\n|---|---:|---:|---:|---:|---:|---:|\n";
    for (k, name) in ROWS.iter().enumerate() {
        let a = &acc[k];
        if a.held.is_empty() {
            continue;
        }
        let _ = writeln!(
            md,
            "| {name} | {:.4} | {:.4} | {:.4} | {:.3} | {:.4} | {:.1} |",
            mean(&a.held),
            mean(&a.sym),
            mean(&a.at_landmarks),
            noniso_eval::median(&a.conformal),
            mean(&a.reversibility),
            mean(&a.seconds)
        );
    }
    let _ = writeln!(
        md,
        "\nTexture transfer on the first pair (target | source): {renders}\n"
    );
    if heads {
        md += &heads_section(&root)?;
    }
    let _ = writeln!(
        md,
        "Command: `{}` ({:.0} s).\n",
        crate::repro::command_line("repro fig3.6", args),
        t0.elapsed().as_secs_f64()
    );
    write_section("37_fig3.6", &md)?;
    println!("{md}");
    Ok(())
}

/// Max Planck → David from the 7 published landmarks: RHM against `zoomout,dnd`.
fn heads_section(root: &std::path::Path) -> R<String> {
    use noniso_mesh::io::maps::read_landmarks;
    let m1 = crate::suite::load(root, "heads/maxplanck.off")?;
    let m2 = crate::suite::load(root, "heads/david.off")?;
    let lm =
        read_landmarks(root.join("heads/landmarks.txt"), false, Some((&m1, &m2))).map_err(s)?;
    let mut mo = MatchOptions::default();
    mo.reverse = true;
    let init = Init::Landmarks(lm.clone());
    let (p, _) = prepare(&m1, &m2, &init, &mo).map_err(s)?;
    let gt = GroundTruth::sparse(
        lm.iter().map(|l| l.0).collect(),
        lm.iter().map(|l| l.1).collect(),
    )
    .map_err(s)?;
    let mut md = format!(
        "### heads: Max Planck ({} vertices) → David ({} vertices), 7 landmarks\n\nNo dense ground truth; the landmark error is at the 7 input landmarks (which RHM does not keep).\n\n| map | error at the landmarks | conformal_distortion.median | reversibility.mean | seconds | render (David, then Max Planck) |\n|---|---:|---:|---:|---:|---|\n",
        m1.n_vertices(),
        m2.n_vertices()
    );
    let (r12, r21, t_rhm) = rhm_maps(&p, &lm)?;
    let t = Instant::now();
    let chain = Stage::parse_chain("zoomout,dnd").map_err(s)?;
    let z = run(&p, &init, &chain, &mo, &mut |_| {}).map_err(s)?;
    let t_z = t.elapsed().as_secs_f64();
    let z21 = z.map21.clone().ok_or("no reverse map")?;
    for (name, m12, m21, secs, tag) in [
        ("RHM from the landmarks", &r12, &r21, t_rhm, "rhm"),
        ("zoomout,dnd from the landmarks", &z.map12, &z21, t_z, "dnd"),
    ] {
        let rev = MapPoints::from_precise(&m21.to_precise(&m1));
        let e = evaluate(
            &m1,
            &m2,
            &MapPoints::from_precise(&m12.to_precise(&m2)),
            &EvalInputs {
                ground_truth: Some(&gt),
                reverse: Some(&rev),
                ..Default::default()
            },
            &EvalOptions::default(),
        )
        .map_err(s)?;
        let f = render(&format!("fig3.6_heads_{tag}"), m12, &m1, &m2, false)?;
        let _ = writeln!(
            md,
            "| {name} | {:.4} | {:.3} | {:.4} | {secs:.1} | ![](figures/{f}) |",
            e.geodesic_error.as_ref().map_or(f64::NAN, |g| g.mean),
            e.conformal_distortion.median,
            e.reversibility.as_ref().map_or(f64::NAN, |x| x.mean)
        );
    }
    md.push('\n');
    Ok(md)
}
