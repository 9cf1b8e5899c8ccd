//! Reproductions of chapter 5 (GWCNN) on the shared data: fig5.2 (GW maps of FAUST poses to
//! the grid), fig5.4 (metric learning on a centaur / horse pair), fig5.8 (t-SNE of the mapped
//! descriptors before / after metric learning), fig5.9 (convolution features pulled back to
//! the shapes) and table5 (TOSCA
//! classification and retrieval, the analogue of Tables 5.1–5.3; SHREC'11 is not available).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use faer::Mat;
use noniso_eval::{Dataset as EvalDataset, DatasetPaths, read_vts};
use noniso_gw::{
    Feature, GwOptions, GwProblem, LayerInput, LayerOptions, MetricAlignmentLayer, SamplingOptions,
    SiameseOptions, entropic_gw, hinge_loss, train_siamese_with_progress,
};
use noniso_gwcnn::dataset::{Dataset, repeated_splits};
use noniso_gwcnn::pipeline::{
    DistanceKind, GridKind, GwcnnOptions, MetricLearning, PrepOptions, PreparedShape, Stage,
    Standardizer, layer_options, map_images, predict_images, prepare_shape, prepare_shapes, score,
    train_classifier, train_gwcnn,
};
use noniso_mesh::TriMesh;
use noniso_mesh::io::read_mesh;
use noniso_viz::{
    ColorMap, Frame, Image, RenderOptions, Shading, View, render, scalar_colors, to_rgb8,
};
use rayon::prelude::*;

use crate::repro::{figures, write_section};

type R<T> = Result<T, String>;

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

pub fn run(id: &str, args: &[&str]) -> R<()> {
    match id {
        "fig5.2" => fig5_2(args),
        "fig5.4" => fig5_4(args),
        "fig5.8" => fig5_8(args),
        "fig5.9" => fig5_9(args),
        "table5" => table5(args),
        _ => Err(format!("unknown reproduction {id:?}")),
    }
}

fn parse_usize(args: &[&str], flag: &str, default: usize) -> R<usize> {
    match args.iter().position(|a| *a == flag) {
        Some(i) => args
            .get(i + 1)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| format!("{flag} needs a number")),
        None => Ok(default),
    }
}

fn prep_options(points: usize, features: &[Feature], distance: DistanceKind) -> PrepOptions {
    let mut p = PrepOptions::default();
    p.sampling = SamplingOptions::with_n(points);
    p.features.features = features.to_vec();
    p.distance = distance;
    p
}

const ALL: [Feature; 3] = [
    Feature::GaussianCurvature,
    Feature::ConformalFactor,
    Feature::Wks,
];

/// side × side tile of one image channel, upscaled, viridis over `range`.
fn tile(values: &[f64], side: usize, scale: usize, range: (f64, f64)) -> Image {
    let cols = scalar_colors(values, ColorMap::Viridis, Some(range));
    let px = (side * scale) as u32;
    let mut img = Image::new(px, px, [255, 255, 255]);
    for r in 0..side * scale {
        for c in 0..side * scale {
            let p = (r / scale) * side + c / scale;
            img.set(c as i64, r as i64, to_rgb8(cols[p]));
        }
    }
    img
}

fn vstack(images: &[Image], background: [u8; 3]) -> Image {
    let w = images.iter().map(|i| i.width).max().unwrap_or(1);
    let h: u32 = images.iter().map(|i| i.height).sum();
    let mut out = Image::new(w, h.max(1), background);
    let mut y0 = 0;
    for im in images {
        for y in 0..im.height {
            for x in 0..im.width {
                out.set(x as i64, (y0 + y) as i64, im.get(x, y));
            }
        }
        y0 += im.height;
    }
    out
}

/// One figure row: tiles side by side on white.
fn hrow(tiles: &[Image]) -> Image {
    let r: Vec<&Image> = tiles.iter().collect();
    Image::hstack(&r, [255, 255, 255])
}

/// Stacks the rows and writes `docs/figures/<name>`.
fn write_rows(rows: &[Image], name: &str) -> R<()> {
    std::fs::create_dir_all(figures()).map_err(s)?;
    vstack(rows, [255, 255, 255])
        .write_png(figures().join(name))
        .map_err(s)
}

fn percentile_range(v: &[f64]) -> (f64, f64) {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return (0.0, 1.0);
    }
    let q = |p: f64| s[((s.len() - 1) as f64 * p).round() as usize];
    let (lo, hi) = (q(0.02), q(0.98));
    if hi > lo { (lo, hi) } else { (lo, lo + 1.0) }
}

/// Colour of each grid cell: hue from the grid coordinates (red along columns, blue along rows).
fn grid_colors(side: usize) -> Vec<[f64; 3]> {
    (0..side * side)
        .map(|p| {
            let (r, c) = ((p / side) as f64, (p % side) as f64);
            let h = (side - 1).max(1) as f64;
            [c / h, 0.35 + 0.3 * ((r + c) / (2.0 * h)), r / h]
        })
        .collect()
}

/// Pulls the grid colours back to a shape's samples (E over the fuzzy map of the grid cell of
/// each sample: Σ_c μ0_c Γ_ci colour_c) and then to its vertices (nearest sample).
fn pulled_back_colors(
    mesh: &TriMesh,
    positions: &[[f64; 3]],
    gamma: &Mat<f64>,
    mu0: &[f64],
    cell_colors: &[[f64; 3]],
) -> Vec<[f64; 3]> {
    let n = gamma.ncols();
    let sample_col: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let mut c = [0.0; 3];
            for (p, cc) in cell_colors.iter().enumerate() {
                let w = mu0[p] * gamma[(p, i)];
                for k in 0..3 {
                    c[k] += w * cc[k];
                }
            }
            c
        })
        .collect();
    vertex_colors(mesh, positions, &sample_col)
}

/// Per-vertex colours: each vertex takes the colour of its nearest sample point.
fn vertex_colors(mesh: &TriMesh, positions: &[[f64; 3]], sample_col: &[[f64; 3]]) -> Vec<[f64; 3]> {
    mesh.vertices()
        .par_iter()
        .map(|v| {
            let mut best = (f64::INFINITY, 0);
            for (i, p) in positions.iter().enumerate() {
                let d = (v[0] - p[0]).powi(2) + (v[1] - p[1]).powi(2) + (v[2] - p[2]).powi(2);
                if d < best.0 {
                    best = (d, i);
                }
            }
            sample_col[best.1]
        })
        .collect()
}

/// Grey (0) to red (1) for an indicator-like function scaled by its maximum.
fn indicator_colors(values: &[f64]) -> Vec<[f64; 3]> {
    let m = values.iter().copied().fold(0.0f64, f64::max).max(1e-300);
    values
        .iter()
        .map(|&x| {
            let t = (x / m).clamp(0.0, 1.0);
            [0.75 + 0.25 * t, 0.75 * (1.0 - t), 0.75 * (1.0 - t)]
        })
        .collect()
}

/// Transfers a function on the samples of shape a to the samples of shape b through the
/// common grid: f_b = Γ_bᵀ \[μ0\] Γ_a \[μ_a\] f_a (the layer's image f0 = Γ_a\[μ_a\]f_a, read
/// back on b by its fuzzy map). Constants map to constants since Γ_bᵀμ0 = 1.
fn transfer_through_grid(
    gamma_a: &Mat<f64>,
    mu_a: &[f64],
    f_a: &[f64],
    gamma_b: &Mat<f64>,
    mu0: &[f64],
) -> Vec<f64> {
    let n0 = gamma_a.nrows();
    let f0: Vec<f64> = (0..n0)
        .map(|p| {
            (0..f_a.len())
                .map(|k| gamma_a[(p, k)] * mu_a[k] * f_a[k])
                .sum()
        })
        .collect();
    (0..gamma_b.ncols())
        .map(|l| (0..n0).map(|p| gamma_b[(p, l)] * mu0[p] * f0[p]).sum())
        .collect()
}

/// Samples within normalized geodesic distance `r` of the highest sample (z-up TOSCA: the
/// centaur's human head, the standing horse's head).
fn top_region(sh: &PreparedShape, r: f64) -> (usize, Vec<bool>) {
    let top = (0..sh.positions.len())
        .max_by(|&a, &b| sh.positions[a][2].total_cmp(&sh.positions[b][2]))
        .unwrap_or(0);
    let inside = (0..sh.positions.len())
        .map(|k| sh.d[(top, k)] < r)
        .collect();
    (top, inside)
}

fn render_colored(mesh: &TriMesh, colors: &[[f64; 3]], frame: Frame, view: View) -> R<Image> {
    let mut o = RenderOptions::default();
    o.width = 192;
    o.height = 192;
    o.view = view;
    o.frame = frame;
    render(mesh, &Shading::VertexColors(colors), &o).map_err(s)
}

/// Expected distance Σ_j P(j|i) D_B(j, t_i) of a fuzzy map given column-wise conditionals
/// P (nB × nA) and target samples t_i (None = no ground truth for that row); mean over rows.
fn expected_error(p: &Mat<f64>, db: &Mat<f64>, targets: &[Option<usize>]) -> f64 {
    let vals: Vec<f64> = targets
        .iter()
        .enumerate()
        .filter_map(|(i, t)| t.map(|t| (0..p.nrows()).map(|j| p[(j, i)] * db[(j, t)]).sum::<f64>()))
        .collect();
    vals.iter().sum::<f64>() / vals.len().max(1) as f64
}

/// Mean distance of the most likely image argmax_j P(j|i) to the true sample, and the
/// symmetry-aware variant (the smaller of the distances to the true and the mirrored sample).
fn argmax_errors(
    p: &Mat<f64>,
    db: &Mat<f64>,
    targets: &[Option<usize>],
    sym: &[Option<usize>],
) -> (f64, f64) {
    let (mut e, mut es, mut c) = (0.0, 0.0, 0usize);
    for (i, t) in targets.iter().enumerate() {
        if let Some(t) = *t {
            let j = (0..p.nrows())
                .max_by(|&x, &y| p[(x, i)].total_cmp(&p[(y, i)]))
                .unwrap_or(0);
            let d = db[(j, t)];
            e += d;
            es += sym[i].map_or(d, |ts| d.min(db[(j, ts)]));
            c += 1;
        }
    }
    (e / c.max(1) as f64, es / c.max(1) as f64)
}

fn nearest(points: &[[f64; 3]], q: [f64; 3]) -> usize {
    let mut best = (f64::INFINITY, 0);
    for (i, p) in points.iter().enumerate() {
        let d = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2);
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

/// Ground-truth target sample on B of every sample of A: the nearest A vertex of the sample,
/// its ground-truth image vertex on B (FAUST .vts rows), the nearest B sample to that vertex.
fn gt_targets(
    a_mesh: &TriMesh,
    a: &PreparedShape,
    b_mesh: &TriMesh,
    b: &PreparedShape,
    vts_a: &[u32],
    vts_b: &[u32],
) -> Vec<Option<usize>> {
    let mut img = vec![None; a_mesh.n_vertices()];
    for (&va, &vb) in vts_a.iter().zip(vts_b) {
        if img[va as usize].is_none() {
            img[va as usize] = Some(vb as usize);
        }
    }
    a.sampled
        .points
        .iter()
        .map(|sp| {
            let f = a_mesh.faces()[sp.face as usize];
            let c = (0..3)
                .max_by(|&x, &y| sp.bary[x].total_cmp(&sp.bary[y]))
                .unwrap_or(0);
            img[f[c] as usize].map(|vb| nearest(&b.positions, b_mesh.vertices()[vb]))
        })
        .collect()
}

/// fig5.2: two FAUST poses of one subject (and another subject) mapped to the distorted grid.
fn fig5_2(args: &[&str]) -> R<()> {
    let points = parse_usize(args, "--points", 1000)?;
    let t0 = Instant::now();
    let root = crate::data::data_root();
    let paths = DatasetPaths::new(&root, EvalDataset::Faust5k);
    let names = ["tr_reg_000", "tr_reg_001", "tr_reg_010"];
    let prep = prep_options(points, &ALL, DistanceKind::Geodesic);
    let meshes: Vec<TriMesh> = names
        .iter()
        .map(|n| read_mesh(paths.mesh(n)).map_err(s))
        .collect::<R<_>>()?;
    eprintln!(
        "fig5.2: preparing {} FAUST shapes ({points} points)",
        names.len()
    );
    let shapes: Vec<PreparedShape> = names
        .par_iter()
        .map(|n| prepare_shape(&paths.mesh(n), n, &prep).map_err(s))
        .collect::<R<_>>()?;
    let layer = MetricAlignmentLayer::new(LayerOptions::default());
    let side = layer.side();
    let mu0 = layer.mu0().to_vec();
    eprintln!("fig5.2: GW maps to the {side}x{side} grid");
    let tg = Instant::now();
    let states: Vec<_> = shapes
        .iter()
        .map(|sh| layer.initial_state(&sh.input()).map_err(s))
        .collect::<R<_>>()?;
    let gw_s = tg.elapsed().as_secs_f64() / shapes.len() as f64;
    // Images of the standardized features plus the height (y) of the samples.
    let refs: Vec<&PreparedShape> = shapes.iter().collect();
    let st = Standardizer::fit(&refs).map_err(s)?;
    let mut channels: Vec<Vec<Vec<f64>>> = Vec::new(); // [shape][channel][pixel]
    for (sh, state) in shapes.iter().zip(&states) {
        let mut f = sh.features.clone();
        st.apply(&mut f);
        let n = sh.mu.len();
        let (ylo, yhi) = sh
            .positions
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
        let mut per = Vec::new();
        for c in 0..=f.ncols() {
            let val = |i: usize| {
                if c < f.ncols() {
                    f[(i, c)]
                } else {
                    (sh.positions[i][1] - ylo) / (yhi - ylo).max(1e-12)
                }
            };
            let img: Vec<f64> = (0..side * side)
                .map(|p| {
                    (0..n)
                        .map(|i| state.gamma[(p, i)] * sh.mu[i] * val(i))
                        .sum()
                })
                .collect();
            per.push(img);
        }
        channels.push(per);
    }
    let labels = [
        "Gaussian curvature",
        "conformal factor",
        "WKS (first)",
        "height",
    ];
    let nch = labels.len();
    let ranges: Vec<(f64, f64)> = (0..nch)
        .map(|c| {
            let all: Vec<f64> = channels.iter().flat_map(|s| s[c].clone()).collect();
            percentile_range(&all)
        })
        .collect();
    let mut rows = Vec::new();
    let cell_col = grid_colors(side);
    for (si, sh) in shapes.iter().enumerate() {
        let mut tiles: Vec<Image> = (0..nch)
            .map(|c| tile(&channels[si][c], side, 6, ranges[c]))
            .collect();
        let cols = pulled_back_colors(
            &meshes[si],
            &sh.positions,
            &states[si].gamma,
            &mu0,
            &cell_col,
        );
        let r = render_colored(&meshes[si], &cols, Frame::default(), View::Front)?;
        tiles.insert(0, r);
        rows.push(hrow(&tiles));
    }
    write_rows(&rows, "fig5_2_grid_images.png")?;

    // Quantitative check with FAUST's ground truth: the fuzzy map A → grid → B.
    let area_b: Vec<f64> = meshes.iter().map(|m| m.total_area()).collect();
    let mut table = String::new();
    writeln!(
        table,
        "| pair | through the grid: E / argmax / argmax sym. | direct GW A→B: E / argmax / argmax sym. | independent coupling μ_B: E | samples with GT |"
    )
    .ok();
    writeln!(table, "|---|---:|---:|---:|---:|").ok();
    let mut results = Vec::new();
    for &(ia, ib) in &[(0usize, 1usize), (0, 2)] {
        let (a, b) = (&shapes[ia], &shapes[ib]);
        let vts_a = read_vts(paths.vts(names[ia]), Some(meshes[ia].n_vertices())).map_err(s)?;
        let vts_b = read_vts(paths.vts(names[ib]), Some(meshes[ib].n_vertices())).map_err(s)?;
        let t = gt_targets(&meshes[ia], a, &meshes[ib], b, &vts_a, &vts_b);
        let sym_b = read_vts(paths.sym_vts(names[ib]), Some(meshes[ib].n_vertices())).map_err(s)?;
        let ts = gt_targets(&meshes[ia], a, &meshes[ib], b, &vts_a, &sym_b);
        let unit = b.sampled.d_scale / area_b[ib].sqrt();
        // Through the grid: P(j|i) = μB_j Σ_c μ0_c Γ_B[c, j] Γ_A[c, i].
        let (ga, gb) = (&states[ia].gamma, &states[ib].gamma);
        let gbw = Mat::from_fn(gb.nrows(), gb.ncols(), |c, j| mu0[c] * gb[(c, j)]);
        let mut p = Mat::<f64>::zeros(gb.ncols(), ga.ncols());
        faer::linalg::matmul::matmul(
            p.as_mut(),
            faer::Accum::Replace,
            gbw.as_ref().transpose(),
            ga.as_ref(),
            1.0,
            faer::Par::rayon(0),
        );
        for i in 0..p.ncols() {
            for j in 0..p.nrows() {
                p[(j, i)] *= b.mu[j];
            }
        }
        let e_grid = expected_error(&p, &b.d, &t) * unit;
        let (g_arg, g_sym) = argmax_errors(&p, &b.d, &t, &ts);
        // Direct GW between the shapes (same α and iterations).
        let prob = GwProblem::new(b.d.as_ref(), a.d.as_ref(), &b.mu, &a.mu).map_err(s)?;
        let mut go = GwOptions::with(0.005, 50);
        go.sinkhorn.tol = 1e-6;
        let r = entropic_gw(&prob, None, &go).map_err(s)?;
        let pd = Mat::from_fn(b.mu.len(), a.mu.len(), |j, i| b.mu[j] * r.gamma[(j, i)]);
        let e_direct = expected_error(&pd, &b.d, &t) * unit;
        let (d_arg, d_sym) = argmax_errors(&pd, &b.d, &t, &ts);
        let pu = Mat::from_fn(b.mu.len(), a.mu.len(), |j, _| b.mu[j]);
        let e_unif = expected_error(&pu, &b.d, &t) * unit;
        let cnt = t.iter().filter(|x| x.is_some()).count();
        writeln!(
            table,
            "| {} → {} | {e_grid:.4} / {:.4} / {:.4} | {e_direct:.4} / {:.4} / {:.4} | {e_unif:.4} | {cnt} / {} |",
            names[ia],
            names[ib],
            g_arg * unit,
            g_sym * unit,
            d_arg * unit,
            d_sym * unit,
            a.mu.len()
        )
        .ok();
        results.push((e_grid, e_direct, e_unif, g_arg * unit, g_sym * unit));
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let mut md = String::new();
    writeln!(
        md,
        "## fig5.2: GW maps of FAUST shapes to the distorted grid\n"
    )
    .ok();
    writeln!(
        md,
        "`cargo xtask repro fig5.2 --points {points}` ({elapsed:.0} s). Three FAUST (5k) shapes: \
         {} and {} (one subject, two poses) and {} (another subject), each sampled to {points} \
         points (§5.2.2: 10n area-weighted samples clustered to n, 5-NN Dijkstra distances, \
         cluster-area measure) and mapped to the {side}×{side} distorted grid (α_x = 1.1, \
         α_y = 1.2) by entropic GW (α = 0.005, 50 iterations; {gw_s:.1} s per shape). Rows: the \
         shapes. Columns: the shape coloured by the grid coordinates pulled back through its \
         fuzzy map (red along grid columns, blue along rows), then the images f0 = Γ[μ]f of \
         the standardized Gaussian curvature, conformal factor and first WKS entry, and of the \
         height of the samples (colour range shared per column).\n",
        names[0], names[1], names[2]
    )
    .ok();
    writeln!(md, "![fig5.2](figures/fig5_2_grid_images.png)\n").ok();
    writeln!(
        md,
        "The fuzzy map A → grid → B (P(j|i) = μ_B,j Σ_c μ0,c Γ_B[c,j] Γ_A[c,i]) against FAUST's \
         ground truth: mean over samples of the expected geodesic distance (graph distances of \
         B's samples, ÷ √area(B)) between the mapped point and the true one (E), the distance of \
         the most likely image (argmax) and its symmetry-aware variant (the smaller distance to \
         the true or the left-right mirrored point, FAUST's .sym.vts), beside the direct GW map \
         between the two shapes and the independent coupling (every point spread over B by \
         μ_B: the chance level).\n"
    )
    .ok();
    md.push_str(&table);
    writeln!(
        md,
        "\nIn expected distance the grid route is {:.1}x / {:.1}x closer to the truth than \
         chance for the same / the other subject. Intrinsic left-right symmetry is what the \
         grid cannot resolve: the argmax error drops from {:.3} / {:.3} to {:.3} / {:.3} when \
         mirrored matches are accepted. The grid is a common domain for learning (§5.2), not a \
         correspondence method; the direct shape-to-shape GW map is given for scale.",
        results[0].2 / results[0].0,
        results[1].2 / results[1].0,
        results[0].3,
        results[1].3,
        results[0].4,
        results[1].4
    )
    .ok();
    write_section("50_fig5.2", &md)?;
    eprintln!("{md}");
    Ok(())
}

/// Mean over pairs of the relative image distance ‖f0 − g0‖ / mean(‖f0‖, ‖g0‖).
fn rel_distance(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    let n = |m: &Mat<f64>| {
        let mut s = 0.0;
        for j in 0..m.ncols() {
            for i in 0..m.nrows() {
                s += m[(i, j)] * m[(i, j)];
            }
        }
        s.sqrt()
    };
    let (l, _, _) = hinge_loss(a.as_ref(), b.as_ref(), true, 0.0);
    l / (0.5 * (n(a) + n(b)))
}

/// Images and fuzzy maps (initial map + one warm pass, as `map_images`), in parallel.
fn images_and_maps(
    layer: &MetricAlignmentLayer,
    shapes: &[&PreparedShape],
) -> R<(Vec<Mat<f64>>, Vec<noniso_gw::WarmState>)> {
    let v: Vec<(Mat<f64>, noniso_gw::WarmState)> = shapes
        .par_iter()
        .map(|sh| {
            let x = sh.input();
            let st = layer.initial_state(&x).map_err(s)?;
            let out = layer.forward(&x, &st).map_err(s)?;
            Ok((out.images, out.state))
        })
        .collect::<R<_>>()?;
    Ok(v.into_iter().unzip())
}

/// fig5.3/5.4 analogue: optimize D0 so that a centaur and a horse give similar images.
fn fig5_4(args: &[&str]) -> R<()> {
    let points = parse_usize(args, "--points", 500)?;
    let epochs = parse_usize(args, "--epochs", 100)?;
    let side = parse_usize(args, "--side", 32)?;
    // Geodesic radius (fraction of the shape's diameter) of the head indicator.
    let radius_pct = parse_usize(args, "--radius-pct", 15)?;
    let radius = radius_pct as f64 / 100.0;
    let t0 = Instant::now();
    let root = crate::data::data_root();
    let paths = DatasetPaths::new(&root, EvalDataset::ToscaIso5k);
    let train_names = ["centaur0", "horse0"];
    let held_names = ["centaur1", "horse5", "centaur2", "horse6"];
    let prep = prep_options(points, &ALL, DistanceKind::Geodesic);
    let all_names: Vec<&str> = train_names.iter().chain(&held_names).copied().collect();
    eprintln!("fig5.4: preparing {} TOSCA shapes", all_names.len());
    let shapes: Vec<PreparedShape> = all_names
        .par_iter()
        .map(|n| prepare_shape(&paths.mesh(n), n, &prep).map_err(s))
        .collect::<R<_>>()?;
    let meshes: Vec<TriMesh> = all_names
        .iter()
        .map(|n| read_mesh(paths.mesh(n)).map_err(s))
        .collect::<R<_>>()?;
    let st = Standardizer::fit(&[&shapes[0], &shapes[1]]).map_err(s)?;
    let std_shapes: Vec<PreparedShape> = shapes
        .iter()
        .map(|sh| {
            let mut c = sh.clone();
            st.apply(&mut c.features);
            c
        })
        .collect();
    let refs: Vec<&PreparedShape> = std_shapes.iter().collect();
    let mut layer = MetricAlignmentLayer::new(layer_options(GridKind::Distorted, side));
    let mu0 = layer.mu0().to_vec();
    let (before, states_before) = images_and_maps(&layer, &refs)?;
    let mut so = SiameseOptions::default();
    so.epochs = epochs;
    so.all_pairs = true;
    so.margin = 1.0;
    so.learning_rate = 2e-3;
    let inputs: Vec<LayerInput<'_>> = std_shapes[..2].iter().map(|s| s.input()).collect();
    let ts = Instant::now();
    let hist = train_siamese_with_progress(&mut layer, &inputs, &[0, 0], &so, &mut |e, l| {
        eprintln!("  metric learning epoch {}/{epochs}: loss {l:.4}", e + 1)
    })
    .map_err(s)?;
    let learn_s = ts.elapsed().as_secs_f64();
    let (after, states_after) = images_and_maps(&layer, &refs)?;
    // Image distances: the training pair and the held-out centaur/horse pairs.
    let pairs = [(0usize, 1usize), (2, 3), (4, 5), (2, 5), (4, 3)];
    let mut table = String::from(
        "| pair | role | relative image distance, grid D0 | learned D0 | change |\n|---|---|---:|---:|---:|\n",
    );
    let mut held = (0.0, 0.0, 0usize);
    for &(a, b) in &pairs {
        let (x, y) = (
            rel_distance(&before[a], &before[b]),
            rel_distance(&after[a], &after[b]),
        );
        let role = if a == 0 { "trained on" } else { "held out" };
        if a != 0 {
            held.0 += x;
            held.1 += y;
            held.2 += 1;
        }
        writeln!(
            table,
            "| {} – {} | {role} | {x:.4} | {y:.4} | {:+.1} % |",
            all_names[a],
            all_names[b],
            100.0 * (y / x - 1.0)
        )
        .ok();
    }
    // Figure: images (3 features) before/after for the trained pair, and the pulled-back grid
    // colouring on both shapes before/after.
    let cell_col = grid_colors(side);
    let scale = (192 / side).max(1);
    let mut rows = Vec::new();
    for (imgs, states) in [(&before, &states_before), (&after, &states_after)] {
        for si in 0..2 {
            let mut tiles = Vec::new();
            let cols = pulled_back_colors(
                &meshes[si],
                &shapes[si].positions,
                &states[si].gamma,
                &mu0,
                &cell_col,
            );
            // TOSCA is z-up; the side view shows the quadrupeds in profile.
            tiles.push(render_colored(
                &meshes[si],
                &cols,
                Frame::z_up(),
                View::Side,
            )?);
            for c in 0..imgs[si].ncols() {
                let v: Vec<f64> = (0..side * side).map(|p| imgs[si][(p, c)]).collect();
                let all: Vec<f64> = (0..2)
                    .flat_map(|k| (0..side * side).map(move |p| (k, p)))
                    .map(|(k, p)| before[k][(p, c)])
                    .collect();
                tiles.push(tile(&v, side, scale, percentile_range(&all)));
            }
            rows.push(hrow(&tiles));
        }
    }
    write_rows(&rows, "fig5_4_metric_learning.png")?;
    // Fig. 5.4's test: an indicator of the centaur's head carried to the horse through the
    // grid, with each metric. The horse's head region is found the same way (around its
    // highest sample); the share of the transferred mass landing there is compared with the
    // region's share of the horse's area, which is what a map that ignores the geometry gives.
    let (top_c, in_c) = top_region(&shapes[0], radius);
    let (_, in_h) = top_region(&shapes[1], radius);
    let ind: Vec<f64> = in_c.iter().map(|&b| f64::from(u8::from(b))).collect();
    let chance: f64 = (0..in_h.len())
        .filter(|&l| in_h[l])
        .map(|l| shapes[1].mu[l])
        .sum();
    let head_share = |f: &[f64]| -> f64 {
        let tot: f64 = f.iter().zip(&shapes[1].mu).map(|(x, m)| x * m).sum();
        let hit: f64 = (0..f.len())
            .filter(|&l| in_h[l])
            .map(|l| f[l] * shapes[1].mu[l])
            .sum();
        hit / tot
    };
    let mut ind_tiles = vec![render_colored(
        &meshes[0],
        &vertex_colors(&meshes[0], &shapes[0].positions, &indicator_colors(&ind)),
        Frame::z_up(),
        View::Side,
    )?];
    let mut shares = Vec::new();
    for states in [&states_before, &states_after] {
        let f_h = transfer_through_grid(
            &states[0].gamma,
            &shapes[0].mu,
            &ind,
            &states[1].gamma,
            &mu0,
        );
        shares.push(head_share(&f_h));
        ind_tiles.push(render_colored(
            &meshes[1],
            &vertex_colors(&meshes[1], &shapes[1].positions, &indicator_colors(&f_h)),
            Frame::z_up(),
            View::Side,
        )?);
    }
    write_rows(&[hrow(&ind_tiles)], "fig5_4_indicator.png")?;
    let centaur_share: f64 = (0..in_c.len())
        .filter(|&k| in_c[k])
        .map(|k| shapes[0].mu[k])
        .sum();
    let elapsed = t0.elapsed().as_secs_f64();
    let first = hist.epoch_losses.first().copied().unwrap_or(f64::NAN);
    let best = hist.epoch_losses[hist.kept_epoch];
    let mut md = String::new();
    writeln!(
        md,
        "## fig5.3/5.4 analogue: learning D0 for a centaur and a horse\n"
    )
    .ok();
    writeln!(
        md,
        "`cargo xtask repro fig5.4 --points {points} --epochs {epochs} --side {side} --radius-pct {radius_pct}` \
         ({elapsed:.0} s, metric learning {learn_s:.0} s). TOSCA centaur0 and horse0 (two \
         classes, no isometry between them) are sampled to {points} points with GC, CF and \
         WKS features (standardized on the pair) and mapped to the {side}×{side} distorted grid; \
         D0 is then optimized by the Siamese hinge loss (5.3) with both shapes labelled alike \
         (so the loss is ‖f0 − g0‖), full-batch, {epochs} epochs, steps of at most 2e-3 per \
         entry, through the implicit GW gradient of App. C. Training loss {first:.4} → \
         {best:.4} (kept epoch {}). Rows: centaur0 and horse0 with the grid metric, then with \
         the learned D0. Columns: the shape coloured by grid coordinates pulled back through \
         its map, then the GC / CF / WKS images (colour range fixed by the grid-metric \
         images).\n",
        hist.kept_epoch + 1
    )
    .ok();
    writeln!(md, "![fig5.4](figures/fig5_4_metric_learning.png)\n").ok();
    writeln!(
        md,
        "Relative image distance ‖f0 − g0‖ / mean(‖f0‖, ‖g0‖) with fresh maps (50 + 5 GW \
         iterations) under each metric, on the training pair and on held-out poses (centaur1/2, \
         horse5/6):\n"
    )
    .ok();
    md.push_str(&table);
    let held_change = 100.0 * (held.1 / held.0 - 1.0);
    writeln!(
        md,
        "\nHeld-out mean: {:.4} → {:.4} ({held_change:+.1} %).{}",
        held.0 / held.2 as f64,
        held.1 / held.2 as f64,
        if held_change > 0.0 {
            " The learned D0 is fitted to the one training pair, as in the thesis's toy \
             experiment, and does not carry over to other poses of the two classes; learning \
             D0 over a training set is what Table 5.2's Siamese row does (docs/repro/53*)."
        } else {
            ""
        }
    )
    .ok();
    writeln!(
        md,
        "\n**Transferred indicator (Fig. 5.4's test).** The indicator of the centaur's head \
         (the {} samples within geodesic distance {radius} of the diameter from its highest \
         sample {top_c}, {:.1} % of its area) is carried to horse0 through the grid, \
         f_horse = Γ_horseᵀ[μ0] Γ_centaur[μ_centaur] f, with each metric. The horse's head \
         region is defined the same way around its highest sample and holds {:.1} % of its \
         area, which is the share a map that ignores the geometry would put there. Share of \
         the transferred mass on the horse's head: grid D0 {:.1} %, learned D0 {:.1} %. \
         Left to right: the indicator on centaur0, its transfer with the grid D0, with the \
         learned D0 (red = the function's maximum).\n",
        ind.iter().filter(|&&x| x > 0.0).count(),
        100.0 * centaur_share,
        100.0 * chance,
        100.0 * shares[0],
        100.0 * shares[1]
    )
    .ok();
    writeln!(md, "![fig5.4 indicator](figures/fig5_4_indicator.png)").ok();
    write_section("51_fig5.4", &md)?;
    eprintln!("{md}");
    Ok(())
}

/// Mapped raw-feature images of every shape for one (grid, distance) and the seconds per shape.
type MappedSet = ((GridKind, DistanceKind), Vec<Mat<f64>>, f64);

#[derive(Clone)]
struct Config {
    name: &'static str,
    grid: GridKind,
    distance: DistanceKind,
    features: Vec<Feature>,
    /// Geometry images (noniso_gwcnn::geometry_image) instead of GW images.
    gi: bool,
}

/// Raw-feature geometry images (GC, CF, WKS per vertex) of every shape, seconds per shape,
/// mean flipped-face fraction and mean area distortion of the spherical maps.
fn geometry_images(items: &[ShapeItem], side: usize) -> R<(Vec<Mat<f64>>, f64, f64, f64)> {
    use noniso_gwcnn::geometry_image::GeometryImageOptions;
    let t = Instant::now();
    let mut o = GeometryImageOptions::default();
    o.side = side;
    let out = noniso_gwcnn::pipeline::prepare_geometry_images(
        items,
        &noniso_gw::FeatureOptions::default(),
        &o,
        false,
        &|d, total| {
            if d.is_multiple_of(20) || d == total {
                eprintln!("  geometry images {d}/{total}");
            }
        },
    )
    .map_err(|e| e.to_string())?;
    let n = out.len().max(1) as f64;
    let flipped = out.iter().map(|x| x.flipped_fraction).sum::<f64>() / n;
    let dist = out.iter().map(|x| x.area_distortion).sum::<f64>() / n;
    let per = t.elapsed().as_secs_f64() / n;
    Ok((
        out.into_iter().map(|x| x.image).collect(),
        per,
        flipped,
        dist,
    ))
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

/// A mesh path and its name in the labels file.
type ShapeItem = (PathBuf, String);

/// The 100 labelled TOSCA shapes: dataset, labels, (path, name) items.
fn tosca_labelled() -> R<(Dataset, Vec<usize>, Vec<ShapeItem>)> {
    let root = crate::data::data_root();
    let ds = Dataset::read(&root, root.join("classification/tosca_labels.txt")).map_err(s)?;
    let labels = ds.labels();
    let items = ds
        .shapes
        .iter()
        .map(|sh| (sh.path.clone(), sh.name.clone()))
        .collect();
    Ok((ds, labels, items))
}

/// Table 5.2's first row (metric learning vs the grid metric) at reduced size.
fn table5_learning(args: &[&str]) -> R<()> {
    let epochs = parse_usize(args, "--epochs", 200)?;
    let siamese_epochs = parse_usize(args, "--siamese-epochs", 20)?;
    let siamese_points = parse_usize(args, "--points", 300)?;
    let siamese_side = parse_usize(args, "--side", 16)?;
    let siamese_splits = parse_usize(args, "--splits", 3)?;
    // Splits first..first+count of the same seeded sequence, so a long run can be continued
    // over further splits in a later session (its section is written beside the first one's).
    let first_split = parse_usize(args, "--first-split", 0)?;
    let points = siamese_points;
    // The thesis-size run (1000 points, 32 × 32) gets its own section beside the reduced one.
    let full = siamese_points >= 1000 && siamese_side >= 32;
    let size_note = if full && siamese_epochs == 100 {
        "at the thesis's size (§5.2.2) and with its 100 Siamese epochs".to_string()
    } else if full {
        format!(
            "at the thesis's size (§5.2.2) with {siamese_epochs} Siamese epochs instead of its 100 \
             (each epoch differentiates two GW solves per training pair)"
        )
    } else {
        "at reduced size because D0 has n0² entries and every step differentiates two GW solves"
            .to_string()
    };
    let t0 = Instant::now();
    let (ds, labels, items) = tosca_labelled()?;
    let mut o = GwcnnOptions::default();
    o.metric_learning = None;
    o.train.epochs = epochs;
    let mut learn_note = String::new();
    {
        let sp_pts = siamese_points.min(points);
        eprintln!(
            "table5: metric learning, {siamese_epochs} Siamese epochs, {sp_pts} points per shape"
        );
        let small = prepare_shapes(
            &items,
            &prep_options(sp_pts, &ALL, DistanceKind::Geodesic),
            &|_, _| {},
        )
        .map_err(s)?;
        let splits = repeated_splits(&labels, 0.5, first_split + siamese_splits, 1000)
            .map_err(s)?
            .split_off(first_split);
        let (mut a0, mut m0, mut a1, mut m1) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut losses = Vec::new();
        let tl = Instant::now();
        for (si, sp) in (first_split..).zip(&splits) {
            for learn in [false, true] {
                let train_refs: Vec<&PreparedShape> = sp.train.iter().map(|&i| &small[i]).collect();
                let tr_lab: Vec<usize> = sp.train.iter().map(|&i| labels[i]).collect();
                let mut oo = o.clone();
                oo.side = siamese_side;
                oo.train.seed = si as u64;
                oo.cnn.seed = si as u64;
                oo.metric_learning = learn.then_some(MetricLearning {
                    epochs: siamese_epochs,
                    margin: None,
                    learning_rate: 1e-3,
                    seed: si as u64,
                });
                let names: Vec<String> = ALL.iter().map(|f| f.name().to_string()).collect();
                let (model, rep) =
                    train_gwcnn(&train_refs, &tr_lab, &ds.classes, &names, &oo, &mut |st| {
                        if let Stage::Siamese(e, n, l) = st {
                            eprintln!("    split {si} Siamese epoch {}/{n}: loss {l:.4}", e + 1);
                        }
                    })
                    .map_err(s)?;
                let all_refs: Vec<&PreparedShape> = small.iter().collect();
                let pred =
                    noniso_gwcnn::pipeline::predict(&model, &all_refs, &|_, _| {}).map_err(s)?;
                let all: Vec<usize> = (0..labels.len()).collect();
                let sc = score(&pred, &labels, &sp.test, &all);
                eprintln!(
                    "  split {si} learn={learn}: accuracy {:.3}, mAP {:.3} (margin {:?}, Siamese loss {:?} -> kept epoch {:?})",
                    sc.accuracy,
                    sc.map,
                    rep.margin,
                    rep.siamese_losses.first(),
                    rep.siamese_kept_epoch
                );
                if learn {
                    if let (Some(&f), Some(k)) =
                        (rep.siamese_losses.first(), rep.siamese_kept_epoch)
                    {
                        losses.push((f, rep.siamese_losses[k], rep.margin.unwrap_or(f64::NAN)));
                    }
                    a1.push(sc.accuracy);
                    m1.push(sc.map);
                } else {
                    a0.push(sc.accuracy);
                    m0.push(sc.map);
                }
            }
        }
        // Mean ± sample std over the splits (no ± for a single split).
        let f = |v: &[f64], pct: bool| {
            let (m, sd) = mean_std(v);
            match (pct, v.len() > 1) {
                (true, true) => format!("{:.1} ± {:.1}", 100.0 * m, 100.0 * sd),
                (true, false) => format!("{:.1}", 100.0 * m),
                (false, true) => format!("{m:.3} ± {sd:.3}"),
                (false, false) => format!("{m:.3}"),
            }
        };
        writeln!(
            learn_note,
            "\nMetric learning (Table 5.2's first row), {size_note}: {sp_pts} points per shape, \
             {siamese_side}×{siamese_side} grid, {siamese_epochs} Siamese epochs (automatic \
             margin = mean image distance between classes; {:.0} s for {} splits × 2 runs), \
             50 % training split, both rows at these settings:\n\n\
             | D0 | accuracy (%) | mAP |\n|---|---:|---:|\n\
             | distorted grid (no learning) | {} | {} |\n\
             | learned by the Siamese loss (5.3) | {} | {} |\n\n\
             Siamese training loss per split (first epoch → kept epoch, margin): {}.\n",
            tl.elapsed().as_secs_f64(),
            siamese_splits,
            f(&a0, true),
            f(&m0, false),
            f(&a1, true),
            f(&m1, false),
            losses
                .iter()
                .map(|(a, b, m)| format!("{a:.3} → {b:.3} (m = {m:.2})"))
                .collect::<Vec<_>>()
                .join("; ")
        )
        .ok();
        // Per-split values, so sections of continued runs (--first-split) can be pooled.
        let per: Vec<String> = (0..a0.len().min(a1.len()))
            .map(|i| {
                format!(
                    "split {}: {:.1} % / {:.3} without, {:.1} % / {:.3} with learning",
                    first_split + i,
                    100.0 * a0[i],
                    m0[i],
                    100.0 * a1[i],
                    m1[i]
                )
            })
            .collect();
        writeln!(
            learn_note,
            "\nPer split (accuracy / mAP): {}.",
            per.join("; ")
        )
        .ok();
    }
    let mut md = String::new();
    // Thesis-size runs with another epoch count than the first ones' 40 get sections of their
    // own, so they do not replace those.
    let (mut section, mut title) = if full && siamese_epochs != 40 {
        (
            format!("53c_table5-learning-full-e{siamese_epochs}"),
            format!(
                "## table5-learning (thesis size, {siamese_epochs} Siamese epochs): metric learning on TOSCA"
            ),
        )
    } else if full {
        (
            "53b_table5-learning-full".to_string(),
            "## table5-learning (thesis size): metric learning on TOSCA".to_string(),
        )
    } else {
        (
            "53_table5-learning".to_string(),
            "## table5-learning: metric learning on TOSCA".to_string(),
        )
    };
    let mut first_flag = String::new();
    if first_split > 0 {
        section.push_str(&format!("-from{first_split}"));
        title.push_str(&if siamese_splits == 1 {
            format!(", split {first_split} of the same sequence")
        } else {
            format!(
                ", splits {first_split}–{} of the same sequence",
                first_split + siamese_splits - 1
            )
        });
        first_flag = format!(" --first-split {first_split}");
    }
    writeln!(md, "{title}\n").ok();
    writeln!(
        md,
        "`cargo xtask repro table5 --learning --points {siamese_points} --side {siamese_side} \
         --siamese-epochs {siamese_epochs} --splits {siamese_splits}{first_flag} --epochs {epochs}` \
         ({:.0} s).",
        t0.elapsed().as_secs_f64()
    )
    .ok();
    md.push_str(&learn_note);
    write_section(&section, &md)?;
    eprintln!("{md}");
    Ok(())
}

/// Tables 5.1–5.3 analogue on TOSCA (100 shapes, 11 classes).
fn table5(args: &[&str]) -> R<()> {
    if args.contains(&"--learning") {
        return table5_learning(args);
    }
    let points = parse_usize(args, "--points", 1000)?;
    let repeats = parse_usize(args, "--splits", 5)?;
    let epochs = parse_usize(args, "--epochs", 200)?;
    let side = parse_usize(args, "--side", 32)?;
    let t0 = Instant::now();
    let (ds, labels, items) = tosca_labelled()?;
    eprintln!(
        "table5: preparing {} TOSCA shapes ({points} points, GC/CF/WKS)",
        items.len()
    );
    let tp = Instant::now();
    let geo = prepare_shapes(
        &items,
        &prep_options(points, &ALL, DistanceKind::Geodesic),
        &|d, n| {
            if d % 20 == 0 || d == n {
                eprintln!("  prepared {d}/{n}");
            }
        },
    )
    .map_err(s)?;
    let prep_s = tp.elapsed().as_secs_f64() / items.len() as f64;
    // Same samples and features, Euclidean distances.
    let euc: Vec<PreparedShape> = geo
        .iter()
        .map(|g| PreparedShape {
            name: g.name.clone(),
            d: noniso_gw::euclidean_distances(&g.positions).0,
            mu: g.mu.clone(),
            features: g.features.clone(),
            positions: g.positions.clone(),
            sampled: g.sampled.clone(),
            distance: DistanceKind::Euclidean,
        })
        .collect();
    // Raw-feature images per (grid, distance): Γ does not depend on the features, and
    // standardization commutes with the map (pipeline docs), so one mapping serves all
    // feature subsets and splits.
    let mut mapped: Vec<MappedSet> = Vec::new();
    for key in [
        (GridKind::Distorted, DistanceKind::Geodesic),
        (GridKind::Augmented, DistanceKind::Geodesic),
        (GridKind::Distorted, DistanceKind::Euclidean),
    ] {
        let layer = MetricAlignmentLayer::new(layer_options(key.0, side));
        let src = if key.1 == DistanceKind::Geodesic {
            &geo
        } else {
            &euc
        };
        let refs: Vec<&PreparedShape> = src.iter().collect();
        eprintln!(
            "table5: mapping to the {:?} grid ({:?} distances)",
            key.0, key.1
        );
        let tm = Instant::now();
        let imgs = map_images(&layer, &refs, &|d, n| {
            if d % 20 == 0 || d == n {
                eprintln!("  mapped {d}/{n}");
            }
        })
        .map_err(s)?;
        mapped.push((key, imgs, tm.elapsed().as_secs_f64() / refs.len() as f64));
    }
    eprintln!(
        "table5: geometry images (GI baseline) of {} shapes",
        items.len()
    );
    let (gi_imgs, gi_s, gi_flipped, gi_dist) = geometry_images(&items, side)?;
    let configs = vec![
        Config {
            name: "Geometry images (our GI baseline), GC, CF, WKS",
            grid: GridKind::Distorted,
            distance: DistanceKind::Geodesic,
            features: ALL.to_vec(),
            gi: true,
        },
        Config {
            name: "Geometry images (our GI baseline), GC, CF, WKS, dihedral augmentation",
            // `Augmented` only switches the training to the dihedral augmentation here.
            grid: GridKind::Augmented,
            distance: DistanceKind::Geodesic,
            features: ALL.to_vec(),
            gi: true,
        },
        Config {
            name: "GC, CF, WKS, geodesic — distorted grid (no learning)",
            grid: GridKind::Distorted,
            distance: DistanceKind::Geodesic,
            features: ALL.to_vec(),
            gi: false,
        },
        Config {
            name: "GC, CF, WKS, geodesic — augmented grid (no learning)",
            grid: GridKind::Augmented,
            distance: DistanceKind::Geodesic,
            features: ALL.to_vec(),
            gi: false,
        },
        Config {
            name: "GC, CF, geodesic — distorted grid",
            grid: GridKind::Distorted,
            distance: DistanceKind::Geodesic,
            features: vec![Feature::GaussianCurvature, Feature::ConformalFactor],
            gi: false,
        },
        Config {
            name: "GC, geodesic — distorted grid",
            grid: GridKind::Distorted,
            distance: DistanceKind::Geodesic,
            features: vec![Feature::GaussianCurvature],
            gi: false,
        },
        Config {
            name: "GC, CF, WKS, Euclidean — distorted grid",
            grid: GridKind::Distorted,
            distance: DistanceKind::Euclidean,
            features: ALL.to_vec(),
            gi: false,
        },
    ];
    let mut o = GwcnnOptions::default();
    o.side = side;
    o.metric_learning = None;
    o.train.epochs = epochs;
    let fractions = [0.5, 0.8];
    let mut md_rows = String::new();
    let mut summary: Vec<(String, [f64; 8])> = Vec::new();
    let tc = Instant::now();
    let mut n_trainings = 0usize;
    for cfg in &configs {
        let imgs = if cfg.gi {
            &gi_imgs
        } else {
            &mapped
                .iter()
                .find(|(k, _, _)| *k == (cfg.grid, cfg.distance))
                .expect("mapped")
                .1
        };
        let cols: Vec<usize> = cfg
            .features
            .iter()
            .map(|f| ALL.iter().position(|g| g == f).expect("feature"))
            .collect();
        let mut per_fraction = Vec::new();
        for &frac in &fractions {
            let splits = repeated_splits(&labels, frac, repeats, 1000).map_err(s)?;
            let (mut accs, mut maps) = (Vec::new(), Vec::new());
            for (si, sp) in splits.iter().enumerate() {
                let train_refs: Vec<&PreparedShape> = sp.train.iter().map(|&i| &geo[i]).collect();
                let mut st = Standardizer::fit(&train_refs).map_err(s)?;
                st.mean = cols.iter().map(|&c| st.mean[c]).collect();
                st.std = cols.iter().map(|&c| st.std[c]).collect();
                let sel: Vec<Mat<f64>> = imgs
                    .iter()
                    .map(|m| {
                        let mut x = Mat::from_fn(m.nrows(), cols.len(), |p, c| m[(p, cols[c])]);
                        st.apply(&mut x);
                        x
                    })
                    .collect();
                let tr_imgs: Vec<Mat<f64>> = sp.train.iter().map(|&i| sel[i].clone()).collect();
                let tr_lab: Vec<usize> = sp.train.iter().map(|&i| labels[i]).collect();
                let mut oo = o.clone();
                oo.grid = cfg.grid;
                oo.train.seed = si as u64;
                oo.cnn.seed = si as u64;
                let (cnn, _) =
                    train_classifier(&tr_imgs, &tr_lab, ds.classes.len(), &oo, &mut |_| {})
                        .map_err(s)?;
                n_trainings += 1;
                let pred = predict_images(&cnn, &sel).map_err(s)?;
                let all: Vec<usize> = (0..labels.len()).collect();
                let sc = score(&pred, &labels, &sp.test, &all);
                accs.push(sc.accuracy);
                maps.push(sc.map);
            }
            let (am, asd) = mean_std(&accs);
            let (mm, msd) = mean_std(&maps);
            eprintln!(
                "  {} | train {:.0} %: accuracy {:.1} ± {:.1} %, mAP {:.3} ± {:.3}",
                cfg.name,
                100.0 * frac,
                100.0 * am,
                100.0 * asd,
                mm,
                msd
            );
            per_fraction.push((am, asd, mm, msd));
        }
        summary.push((
            cfg.name.to_string(),
            [
                per_fraction[0].0,
                per_fraction[0].1,
                per_fraction[0].2,
                per_fraction[0].3,
                per_fraction[1].0,
                per_fraction[1].1,
                per_fraction[1].2,
                per_fraction[1].3,
            ],
        ));
    }
    let cnn_s = tc.elapsed().as_secs_f64() / n_trainings.max(1) as f64;
    // Metric learning (distorted grid + Siamese D0), at reduced size (D0 has n0² entries and
    // every step differentiates two GW solves).
    let sizes = ds.class_sizes();
    let chance = *sizes.iter().max().unwrap_or(&1) as f64 / labels.len() as f64;
    writeln!(
        md_rows,
        "| configuration | accuracy, 50 % train (%) | mAP, 50 % | accuracy, 80 % train (%) | mAP, 80 % |\n|---|---:|---:|---:|---:|"
    )
    .ok();
    for r in &summary {
        writeln!(
            md_rows,
            "| {} | {:.1} ± {:.1} | {:.3} ± {:.3} | {:.1} ± {:.1} | {:.3} ± {:.3} |",
            r.0,
            100.0 * r.1[0],
            100.0 * r.1[1],
            r.1[2],
            r.1[3],
            100.0 * r.1[4],
            100.0 * r.1[5],
            r.1[6],
            r.1[7]
        )
        .ok();
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let mut md = String::new();
    writeln!(
        md,
        "## table5: GWCNN classification and retrieval on TOSCA\n"
    )
    .ok();
    writeln!(
        md,
        "`cargo xtask repro table5 --points {points} --splits {repeats} --epochs {epochs} \
         --side {side}` \
         ({elapsed:.0} s). SHREC'11 (the thesis's benchmark) is not available here; this is the \
         analogue on the 100 TOSCA shapes of `classification/tosca_labels.txt` (11 classes of \
         3 to 20 shapes: {}). Splits are stratified ({repeats} random splits per fraction, \
         mean ± std): 50 % and 80 % of each class for training (the thesis's 10 / 20 and \
         16 / 20 per class), the rest for testing. Accuracy = correctly classified test shapes; \
         mAP = retrieval with the CNN's penultimate layer (each test shape queries all other \
         99 shapes). Majority-class accuracy: {:.1} %. Per shape: {points} samples, {prep_s:.1} s \
         preprocessing (sampling, 5-NN Dijkstra, GC, CF, 100-eigenpair WKS), then the GW map \
         (α = 0.005, 50 + 5 iterations) to the {side}×{side} grid: {:.1} s. The CNN (our \
         reading of Fig. 5.6: three conv3×3–BN–ReLU–maxpool blocks of 16/32/64 channels, \
         dropout, FC 128 (descriptor), FC 11) is trained {epochs} epochs with Adam, l1 1e-4, \
         l2 1e-5, weight decay 1e-5 (§5.4); {cnn_s:.1} s per training.\n",
        ds.classes
            .iter()
            .zip(&sizes)
            .map(|(c, n)| format!("{c} {n}"))
            .collect::<Vec<_>>()
            .join(", "),
        100.0 * chance,
        mapped[0].2
    )
    .ok();
    writeln!(
        md,
        "Tables 5.2 (grid variants) and 5.3 (features, distances) analogue, with Table 5.1's \
         geometry-image competitor in the first two rows (without and with the dihedral \
         training augmentation, which covers the sign ambiguity of our orientation frame): our GI (crates/gwcnn/src/geometry_image.rs: \
         Tutte embedding of the punctured mesh lifted to the sphere and Möbius-centred, \
         6 entropic-OT steps towards an authalic map, orientation from the first two \
         Laplace–Beltrami eigenfunctions, octahedral unfolding to {side}×{side}, per-vertex \
         GC/CF/WKS binned by area; {gi_s:.1} s per shape; spherical maps with {:.2} % flipped \
         faces and mean |ln area ratio| {gi_dist:.2}), trained and scored exactly like the GW \
         images. Sinha et al. (2016) use an exact authalic map, augment over rotations and use \
         other features, so this row is an analogue, not their published system:\n",
        100.0 * gi_flipped
    )
    .ok();
    md.push_str(&md_rows);
    write_section("52_table5", &md)?;
    eprintln!("{md}");
    Ok(())
}

/// Categorical colours for up to 12 classes (hue-spaced, alternating lightness).
fn class_color(c: usize) -> [u8; 3] {
    const P: [[u8; 3]; 12] = [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
        [0, 0, 128],
        [255, 215, 0],
    ];
    P[c % P.len()]
}

/// Scatter plot of a 2-D layout: filled discs coloured by class, held-out shapes ringed.
fn scatter(y: &[[f64; 2]], labels: &[usize], test: &[bool], size: u32) -> Image {
    let mut img = Image::new(size, size, [255, 255, 255]);
    // Extent from the 3rd–97th percentiles (widened by 15 %) so that a single far outlier does
    // not squeeze the rest; points outside are drawn clamped to the border.
    let (mut lo, mut hi) = ([0.0; 2], [0.0; 2]);
    for c in 0..2 {
        let mut v: Vec<f64> = y.iter().map(|p| p[c]).collect();
        v.sort_by(f64::total_cmp);
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        let (a, b) = (q(0.03), q(0.97));
        let w = 0.15 * (b - a);
        lo[c] = a - w;
        hi[c] = b + w;
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-12);
    for c in 0..2 {
        let mid = 0.5 * (lo[c] + hi[c]);
        lo[c] = mid - 0.5 * span;
        hi[c] = mid + 0.5 * span;
    }
    let y: Vec<[f64; 2]> = y
        .iter()
        .map(|p| [p[0].clamp(lo[0], hi[0]), p[1].clamp(lo[1], hi[1])])
        .collect();
    let margin = 14.0;
    let scale = (size as f64 - 2.0 * margin) / span;
    for (k, p) in y.iter().enumerate() {
        let cx = margin + (p[0] - lo[0]) * scale;
        let cy = size as f64 - margin - (p[1] - lo[1]) * scale;
        let r = 6.0;
        for dy in -8..=8 {
            for dx in -8..=8 {
                let d = ((dx * dx + dy * dy) as f64).sqrt();
                let (x, yy) = (cx as i64 + dx, cy as i64 + dy);
                if d <= r - 1.5 {
                    img.set(x, yy, class_color(labels[k]));
                } else if d <= r + 0.5 && test[k] {
                    img.set(x, yy, [0, 0, 0]);
                } else if d <= r {
                    img.set(x, yy, class_color(labels[k]));
                }
            }
        }
    }
    // Panel frame.
    for t in 0..size as i64 {
        for (x, yy) in [(t, 0), (t, size as i64 - 1), (0, t), (size as i64 - 1, t)] {
            img.set(x, yy, [170, 170, 170]);
        }
    }
    img
}

/// The labelled TOSCA shapes prepared at `points` (GC, CF, WKS; geodesic), one 50 % stratified
/// split, and a GWCNN trained on its training half (metric learning when `siamese_epochs` > 0).
struct ToscaRun {
    ds: Dataset,
    labels: Vec<usize>,
    items: Vec<ShapeItem>,
    shapes: Vec<PreparedShape>,
    split: noniso_gwcnn::dataset::Split,
    model: noniso_gwcnn::pipeline::GwcnnModel,
    report: noniso_gwcnn::pipeline::TrainReport,
}

fn tosca_trained(
    tag: &str,
    points: usize,
    side: usize,
    epochs: usize,
    siamese_epochs: usize,
) -> R<ToscaRun> {
    let (ds, labels, items) = tosca_labelled()?;
    eprintln!(
        "{tag}: preparing {} TOSCA shapes ({points} points)",
        items.len()
    );
    let shapes = prepare_shapes(
        &items,
        &prep_options(points, &ALL, DistanceKind::Geodesic),
        &|_, _| {},
    )
    .map_err(s)?;
    let split = repeated_splits(&labels, 0.5, 1, 1000).map_err(s)?.remove(0);
    let train_refs: Vec<&PreparedShape> = split.train.iter().map(|&i| &shapes[i]).collect();
    let tr_lab: Vec<usize> = split.train.iter().map(|&i| labels[i]).collect();
    let mut o = GwcnnOptions::default();
    o.side = side;
    o.train.epochs = epochs;
    o.metric_learning = (siamese_epochs > 0).then_some(MetricLearning {
        epochs: siamese_epochs,
        margin: None,
        learning_rate: 1e-3,
        seed: 0,
    });
    let names: Vec<String> = ALL.iter().map(|f| f.name().to_string()).collect();
    eprintln!("{tag}: {siamese_epochs} Siamese epochs, then the classifier ({epochs} epochs)");
    let (model, report) = train_gwcnn(&train_refs, &tr_lab, &ds.classes, &names, &o, &mut |st| {
        if let Stage::Siamese(e, n, l) = st
            && (e + 1) % 10 == 0
        {
            eprintln!("  Siamese epoch {}/{n}: loss {l:.4}", e + 1);
        }
    })
    .map_err(s)?;
    Ok(ToscaRun {
        ds,
        labels,
        items,
        shapes,
        split,
        model,
        report,
    })
}

/// Fig. 5.8 analogue: t-SNE layouts of the 100 TOSCA shapes under three representations
/// (GW images with the grid metric, GW images with the learned metric, the classifier's
/// retrieval descriptor), with 1-NN class agreement as the number behind each panel.
fn fig5_8(args: &[&str]) -> R<()> {
    let points = parse_usize(args, "--points", 300)?;
    let side = parse_usize(args, "--side", 16)?;
    let siamese_epochs = parse_usize(args, "--siamese-epochs", 60)?;
    let epochs = parse_usize(args, "--epochs", 200)?;
    let t0 = Instant::now();
    let ToscaRun {
        ds,
        labels,
        items,
        shapes,
        split: sp,
        model,
        report: rep,
    } = tosca_trained("fig5.8", points, side, epochs, siamese_epochs)?;
    let all_refs: Vec<&PreparedShape> = shapes.iter().collect();
    let n = shapes.len();
    // Images under the grid metric and under the learned one, standardized with the training
    // statistics (the model's standardizer).
    let grid_layer = MetricAlignmentLayer::new(layer_options(GridKind::Distorted, side));
    let learned_layer = noniso_gwcnn::pipeline::model_layer(&model).map_err(s)?;
    let flat = |layer: &MetricAlignmentLayer| -> R<(Vec<f64>, usize)> {
        let mut imgs = map_images(layer, &all_refs, &|_, _| {}).map_err(s)?;
        for m in &mut imgs {
            model.standardizer.apply(m);
        }
        let dim = imgs[0].nrows() * imgs[0].ncols();
        let mut v = Vec::with_capacity(n * dim);
        for m in &imgs {
            for c in 0..m.ncols() {
                for p in 0..m.nrows() {
                    v.push(m[(p, c)]);
                }
            }
        }
        Ok((v, dim))
    };
    let (x_grid, dim) = flat(&grid_layer)?;
    let (x_learned, _) = flat(&learned_layer)?;
    // Geometry images (the thesis's left panel), same features and standardization.
    eprintln!("fig5.8: geometry images of {n} shapes");
    let (mut gi, _, _, _) = geometry_images(&items, side)?;
    for m in &mut gi {
        model.standardizer.apply(m);
    }
    let gi_refs: Vec<&Mat<f64>> = gi.iter().collect();
    let x_gi = noniso_gwcnn::pipeline::pack_images(&gi_refs);
    let pred = noniso_gwcnn::pipeline::predict(&model, &all_refs, &|_, _| {}).map_err(s)?;
    let all: Vec<usize> = (0..n).collect();
    let sc = score(&pred, &labels, &sp.test, &all);
    let is_test: Vec<bool> = (0..n).map(|i| sp.test.contains(&i)).collect();
    let mut md = String::new();
    writeln!(md, "## fig5.8: t-SNE of the mapped descriptors (TOSCA)\n").ok();
    let mut panels = Vec::new();
    let mut rows = Vec::new();
    for (label, x, d) in [
        ("geometry images (our GI baseline)", &x_gi, dim),
        ("GW images, grid metric D0", &x_grid, dim),
        ("GW images, learned metric D0", &x_learned, dim),
        (
            "classifier retrieval descriptor",
            &pred.descriptors,
            pred.dim,
        ),
    ] {
        let d2 = crate::tsne::squared_distances(x, n, d);
        let to = crate::tsne::TsneOptions::default();
        let y = crate::tsne::tsne(&d2, n, &to);
        let kl = crate::tsne::kl_divergence(&crate::tsne::affinities(&d2, n, to.perplexity), &y);
        let flat_y: Vec<f64> = y.iter().flat_map(|v| [v[0], v[1]]).collect();
        let e2 = crate::tsne::squared_distances(&flat_y, n, 2);
        rows.push((
            label,
            crate::tsne::one_nn_accuracy(&d2, n, &labels, &sp.test),
            crate::tsne::one_nn_accuracy(&d2, n, &labels, &all),
            crate::tsne::one_nn_accuracy(&e2, n, &labels, &all),
            kl,
        ));
        panels.push(scatter(&y, &labels, &is_test, 360));
    }
    let refs: Vec<&Image> = panels.iter().collect();
    std::fs::create_dir_all(figures()).map_err(s)?;
    let gap = Image::new(12, 360, [255, 255, 255]);
    let spaced = [refs[0], &gap, refs[1], &gap, refs[2], &gap, refs[3]];
    Image::hstack(&spaced, [255, 255, 255])
        .write_png(figures().join("fig5_8_tsne.png"))
        .map_err(s)?;
    writeln!(
        md,
        "`cargo xtask repro fig5.8 --points {points} --side {side} --siamese-epochs \
         {siamese_epochs} --epochs {epochs}` ({:.0} s). The thesis embeds SHREC'11 (not \
         available here) and compares Geometry Images with GW images before and after metric \
         learning; our geometry images are the baseline of the table5 section \
         (crates/gwcnn/src/geometry_image.rs), with the same features and standardization. Here: the 100 labelled TOSCA shapes (11 classes), GC/CF/WKS \
         at {points} points, a {side}×{side} distorted grid, D0 learned by the Siamese loss \
         (5.3) on a 50 % stratified split ({} shapes; margin {:.3}, training loss {:.3} → \
         {:.3}), exact t-SNE (perplexity 10, 1000 iterations, our implementation). Each dot is \
         a shape coloured by class; ringed dots are held out; the few points beyond the 3rd–97th percentile extent are drawn on the panel border. The classifier (trained on the \
         same split) reaches accuracy {:.1} % and mAP {:.3} on the held-out half.\n",
        t0.elapsed().as_secs_f64(),
        sp.train.len(),
        rep.margin.unwrap_or(f64::NAN),
        rep.siamese_losses.first().copied().unwrap_or(f64::NAN),
        rep.siamese_kept_epoch
            .map_or(f64::NAN, |k| rep.siamese_losses[k]),
        100.0 * sc.accuracy,
        sc.map
    )
    .ok();
    writeln!(md, "![fig5.8](figures/fig5_8_tsne.png)\n").ok();
    writeln!(
        md,
        "Panels left to right: {}.\n",
        rows.iter().map(|r| r.0).collect::<Vec<_>>().join(" | ")
    )
    .ok();
    writeln!(
        md,
        "| representation | 1-NN class agreement, held-out shapes | 1-NN, all shapes (leave one out) | 1-NN in the 2-D t-SNE layout | t-SNE KL(P‖Q) |\n|---|---:|---:|---:|---:|"
    )
    .ok();
    for (l, a, b, c, kl) in &rows {
        writeln!(
            md,
            "| {l} | {:.1} % | {:.1} % | {:.1} % | {kl:.3} |",
            100.0 * a,
            100.0 * b,
            100.0 * c
        )
        .ok();
    }
    let legend: Vec<String> = ds
        .classes
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let [r, g, b] = class_color(c);
            format!("{name} #{r:02x}{g:02x}{b:02x}")
        })
        .collect();
    writeln!(
        md,
        "\nColours: {}. Chance for 1-NN agreement is about 1/11 per class-balanced draw; \
         the majority class is 20 %.\n",
        legend.join(", ")
    )
    .ok();
    write_section("54_fig5.8", &md)?;
    eprintln!("{md}");
    Ok(())
}

/// Per-sample features pulled back from a grid map (`channels × mside × mside`) through the
/// fuzzy map Γ (n0 × n, density): F_k = Σ_i Γ_ik μ0_i A(i), where grid node i = row·side + col
/// reads map cell (row·mside/side, col·mside/side). Returns n rows of `channels` values.
fn pull_back(
    data: &[f64],
    channels: usize,
    mside: usize,
    gamma: &Mat<f64>,
    mu0: &[f64],
    side: usize,
) -> Vec<Vec<f64>> {
    let n = gamma.ncols();
    let cell = |i: usize| {
        let (r, c) = (i / side, i % side);
        (r * mside / side) * mside + c * mside / side
    };
    (0..n)
        .into_par_iter()
        .map(|k| {
            let mut f = vec![0.0; channels];
            for i in 0..side * side {
                let w = gamma[(i, k)] * mu0[i];
                let q = cell(i);
                for (ch, v) in f.iter_mut().enumerate() {
                    *v += w * data[ch * mside * mside + q];
                }
            }
            f
        })
        .collect()
}

fn l2(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Fig. 5.9 analogue: the classifier's first and last convolution features pulled back to the
/// shapes through the GW maps, shown as feature-space distances from one point, and scored by
/// how well nearest-feature matching between two dogs follows TOSCA's ground truth.
fn fig5_9(args: &[&str]) -> R<()> {
    let points = parse_usize(args, "--points", 1000)?;
    let epochs = parse_usize(args, "--epochs", 200)?;
    let t0 = Instant::now();
    let ToscaRun {
        items,
        shapes,
        model,
        ..
    } = tosca_trained("fig5.9", points, 32, epochs, 0)?;
    let stem = |i: usize| {
        items[i]
            .0
            .file_stem()
            .map(|x| x.to_string_lossy().to_string())
            .unwrap_or_default()
    };
    let find = |name: &str| -> R<usize> {
        (0..items.len())
            .find(|&i| stem(i) == name)
            .ok_or_else(|| format!("fig5.9: {name} is not in the TOSCA labels file"))
    };
    let (iq, is, io) = (find("dog0")?, find("dog1")?, find("wolf0")?);
    let layer = noniso_gwcnn::pipeline::model_layer(&model).map_err(s)?;
    let (side, mu0) = (layer.side(), layer.mu0().to_vec());
    let root = crate::data::data_root();
    let paths = DatasetPaths::new(&root, EvalDataset::ToscaIso5k);
    let picked = [iq, is, io];
    let meshes: Vec<TriMesh> = picked
        .iter()
        .map(|&i| read_mesh(&items[i].0).map_err(s))
        .collect::<R<_>>()?;
    // Levels: standardized point features (no map), first conv block, last conv block.
    let mut feats: Vec<Vec<Vec<Vec<f64>>>> = Vec::new(); // [shape][level][sample][channel]
    let mut level_names = vec!["point features (GC, CF, WKS), no map".to_string()];
    let mut last_side = 0;
    for &i in &picked {
        let sh = &shapes[i];
        let x = sh.input();
        let st = layer.initial_state(&x).map_err(s)?;
        let out = layer.forward(&x, &st).map_err(s)?;
        let mut img = out.images.clone();
        model.standardizer.apply(&mut img);
        let buf = noniso_gwcnn::pipeline::pack_images(&[&img]);
        let maps = model.cnn.feature_maps(&buf).map_err(s)?;
        let mut f = sh.features.clone();
        model.standardizer.apply(&mut f);
        let raw: Vec<Vec<f64>> = (0..f.nrows())
            .map(|k| (0..f.ncols()).map(|c| f[(k, c)]).collect())
            .collect();
        let mut levels = vec![raw];
        for m in [&maps[0], &maps[maps.len() - 1]] {
            levels.push(pull_back(
                &m.data,
                m.channels,
                m.side,
                &out.state.gamma,
                &mu0,
                side,
            ));
        }
        if level_names.len() == 1 {
            level_names.push(format!(
                "first conv block ({} channels, {}×{})",
                maps[0].channels, maps[0].side, maps[0].side
            ));
            let l = &maps[maps.len() - 1];
            last_side = l.side;
            level_names.push(format!(
                "last conv block ({} channels, {}×{})",
                l.channels, l.side, l.side
            ));
        }
        feats.push(levels);
    }
    // Ground truth dog0 → dog1 (same class: TOSCA's correspondences apply).
    let (q, sh1) = (&shapes[iq], &shapes[is]);
    let vts_q = read_vts(paths.vts("dog0"), Some(meshes[0].n_vertices())).map_err(s)?;
    let vts_s = read_vts(paths.vts("dog1"), Some(meshes[1].n_vertices())).map_err(s)?;
    let sym_s = read_vts(paths.sym_vts("dog1"), Some(meshes[1].n_vertices())).map_err(s)?;
    let t = gt_targets(&meshes[0], q, &meshes[1], sh1, &vts_q, &vts_s);
    let ts = gt_targets(&meshes[0], q, &meshes[1], sh1, &vts_q, &sym_s);
    let unit = sh1.sampled.d_scale / meshes[1].total_area().sqrt();
    let mut table = String::from(
        "| features | nearest-feature match error | symmetric-aware | samples with GT |\n|---|---:|---:|---:|\n",
    );
    let mut chance = (0.0, 0usize);
    for tk in t.iter().flatten() {
        chance.0 += (0..sh1.mu.len()).map(|j| sh1.d[(j, *tk)]).sum::<f64>() / sh1.mu.len() as f64;
        chance.1 += 1;
    }
    let mut errs = Vec::new();
    for (lv, lname) in level_names.iter().enumerate() {
        let (fq, fs) = (&feats[0][lv], &feats[1][lv]);
        let (mut e, mut es, mut c) = (0.0, 0.0, 0usize);
        for (k, tk) in t.iter().enumerate() {
            if let Some(tk) = *tk {
                let j = (0..fs.len())
                    .min_by(|&a, &b| l2(&fs[a], &fq[k]).total_cmp(&l2(&fs[b], &fq[k])))
                    .unwrap_or(0);
                let d = sh1.d[(j, tk)];
                e += d;
                es += ts[k].map_or(d, |t2| d.min(sh1.d[(j, t2)]));
                c += 1;
            }
        }
        let (e, es) = (unit * e / c.max(1) as f64, unit * es / c.max(1) as f64);
        errs.push((e, es));
        writeln!(table, "| {lname} | {e:.3} | {es:.3} | {c} |").ok();
    }
    writeln!(
        table,
        "| chance (uniformly random match) | {:.3} | | {} |",
        unit * chance.0 / chance.1.max(1) as f64,
        chance.1
    )
    .ok();
    // Figure: distance in feature space from one point p of dog0 (its vertex farthest along
    // +x, on a front paw), on dog0, dog1 and wolf0; rows = first / last conv block.
    let pv = parse_usize(args, "--vertex", usize::MAX)?;
    let pv = if pv < meshes[0].n_vertices() {
        pv
    } else {
        (0..meshes[0].n_vertices())
            .max_by(|&a, &b| meshes[0].vertices()[a][0].total_cmp(&meshes[0].vertices()[b][0]))
            .unwrap_or(0)
    };
    let pk = nearest(&q.positions, meshes[0].vertices()[pv]);
    let mut rows = Vec::new();
    for lv in [1usize, 2] {
        let fp = feats[0][lv][pk].clone();
        let per_shape: Vec<Vec<f64>> = (0..3)
            .map(|si| {
                let sh = &shapes[picked[si]];
                let d: Vec<f64> = feats[si][lv].iter().map(|f| l2(f, &fp)).collect();
                meshes[si]
                    .vertices()
                    .iter()
                    .map(|&v| d[nearest(&sh.positions, v)])
                    .collect()
            })
            .collect();
        let hi = per_shape
            .iter()
            .flatten()
            .cloned()
            .fold(0.0f64, f64::max)
            .max(1e-12);
        let mut tiles = Vec::new();
        for si in 0..3 {
            let cols = scalar_colors(&per_shape[si], ColorMap::Viridis, Some((0.0, hi)));
            tiles.push(render_colored(
                &meshes[si],
                &cols,
                Frame::z_up(),
                View::Side,
            )?);
        }
        rows.push(hrow(&tiles));
    }
    write_rows(&rows, "fig5_9_conv_features.png")?;
    let mut md = String::new();
    writeln!(
        md,
        "## fig5.9: convolution features pulled back to the shapes (TOSCA)\n"
    )
    .ok();
    writeln!(
        md,
        "`cargo xtask repro fig5.9 --points {points} --epochs {epochs}` ({:.0} s). The thesis \
         shows SHREC'11 birds (not available here). Here the classifier is trained on a 50 % \
         stratified split of the 100 TOSCA shapes (GC/CF/WKS, {points} points, 32×32 distorted \
         grid, no metric learning); the output of its first and last convolution blocks (after \
         batch norm and ReLU) is pulled back to each shape's samples through its GW map, \
         F_k = Σ_i Γ_ik μ0_i A(i) (the last block's {}×{} cells are read at the grid node's \
         position). Rows: first block, last block; columns: dog0 (the query point p is its \
         vertex {pv}, the one farthest along +x, on a front paw), dog1 (same class), wolf0 (another class); \
         colour = ‖F(q) − F(p)‖ (dark = similar), one scale per row.\n",
        t0.elapsed().as_secs_f64(),
        last_side,
        last_side
    )
    .ok();
    writeln!(md, "![fig5.9](figures/fig5_9_conv_features.png)\n").ok();
    writeln!(
        md,
        "Matching every sample of dog0 to the dog1 sample with the nearest features, scored \
         against TOSCA's ground truth (geodesic distance ÷ √area on dog1; the symmetric-aware \
         column also accepts the mirror image):\n"
    )
    .ok();
    md.push_str(&table);
    let better = if errs[2].1 < errs[1].1 {
        "the last block's features match better than the first block's"
    } else {
        "the last block's features do not match better than the first block's"
    };
    writeln!(
        md,
        "\nWith the symmetric-aware score, {better} ({:.3} vs {:.3}); the thesis observes the \
         last layer to be the more detailed one.\n",
        errs[2].1, errs[1].1
    )
    .ok();
    write_section("55_fig5.9", &md)?;
    eprintln!("{md}");
    Ok(())
}
