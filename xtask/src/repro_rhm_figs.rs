//! `cargo xtask repro fig3.1|fig3.2|fig3.3|fig3.4`: the synthetic experiments of thesis
//! ch. 3 on generated fixtures (exact ground truth, no data needed), each written to
//! `docs/repro/3x_fig3.x.md` with texture-transfer renders in `docs/figures/`.
//!
//! - fig3.1: disk → Enneper with the boundary fixed: heat flow of the Euclidean Dirichlet
//!   energy (3.3) against the geodesic one (3.4), both constrained to the surface.
//! - fig3.2: collapse of the plain harmonic map from a low- to a high-resolution sphere started
//!   at the identity, and reversibility preventing it.
//! - fig3.3: α sweep on the disk → bent disk pair: final Dirichlet energy (÷ its first value)
//!   and the sum of the relative mapped areas of both directions (ideally 2).
//! - fig3.4: a spring pair: RHM in the R³ positions against the R^8 geodesic embedding.
//! - fig3.13: robustness to the target's vertex noise, resolution and anisotropic tessellation.

use std::fmt::Write as _;
use std::time::Instant;

use faer::Mat;
use noniso_eval::{EvalInputs, EvalOptions, EvalReport, MapPoints, evaluate};
use noniso_mesh::fixtures;
use noniso_mesh::{PointwiseMap, PreciseMap, SurfacePoint, TriMesh};
use noniso_project::{EmbeddedMesh, ProjectOptions, ProjectionTarget};
use noniso_refine::rhm::{RhmOptions, RhmProblem, RhmResult, RhmSolver, RhmStart, voronoi_map};
use noniso_spectral::embedding::{EmbeddingOptions, geodesic_embedding};
use noniso_viz::{Checkerboard, RenderOptions, View, texture_transfer_image};

use crate::repro::{figures, write_section};

type R<T> = Result<T, String>;

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

pub fn run(id: &str, args: &[&str]) -> R<()> {
    if let Some(a) = args.first() {
        return Err(format!("repro {id} takes no options (got {a:?})"));
    }
    let t0 = Instant::now();
    let (section, mut md) = match id {
        "fig3.1" => ("33_fig3.1", fig3_1()?),
        "fig3.2" => ("34_fig3.2", fig3_2()?),
        "fig3.3" => ("35_fig3.3", fig3_3()?),
        "fig3.4" => ("36_fig3.4", fig3_4()?),
        "fig3.13" => ("36b_fig3.13", fig3_13()?),
        _ => return Err(format!("unknown reproduction {id}")),
    };
    let _ = writeln!(
        md,
        "Command: `cargo xtask repro {id}` ({:.0} s).\n",
        t0.elapsed().as_secs_f64()
    );
    write_section(section, &md)?;
    println!("{md}");
    Ok(())
}

/// Closest points of `points` on `mesh` in R³.
fn project_r3(mesh: &TriMesh, points: &[[f64; 3]]) -> R<PreciseMap> {
    let coords: Vec<f64> = mesh.vertices().iter().flatten().copied().collect();
    let t = ProjectionTarget::new(
        EmbeddedMesh::new(mesh.faces(), coords, 3).map_err(s)?,
        &ProjectOptions::default(),
    );
    let q: Vec<f64> = points.iter().flatten().copied().collect();
    Ok(PreciseMap {
        points: t.project(&q).map_err(s)?.points,
    })
}

/// `noniso eval`'s measures of the pair of maps.
fn report(m1: &TriMesh, m2: &TriMesh, p12: &PreciseMap, p21: &PreciseMap) -> R<EvalReport> {
    let rev = MapPoints::from_precise(p21);
    evaluate(
        m1,
        m2,
        &MapPoints::from_precise(p12),
        &EvalInputs {
            reverse: Some(&rev),
            ..Default::default()
        },
        &EvalOptions::default(),
    )
    .map_err(s)
}

/// Mean R³ distance between the images of two maps ÷ √area of the target.
fn r3_error(map: &PreciseMap, gt: &PreciseMap, target: &TriMesh) -> f64 {
    let (a, b) = (map.images(target), gt.images(target));
    let d: f64 = a
        .iter()
        .zip(&b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum();
    d / a.len() as f64 / target.total_area().sqrt()
}

fn render(name: &str, map: &PreciseMap, m1: &TriMesh, m2: &TriMesh, view: View) -> R<String> {
    let ro = RenderOptions::new(360, 360, view);
    let img = texture_transfer_image(map, m1, m2, &Checkerboard::default(), &ro).map_err(s)?;
    std::fs::create_dir_all(figures()).map_err(s)?;
    let f = format!("{name}.png");
    img.write_png(figures().join(&f)).map_err(s)?;
    Ok(f)
}

fn embedding(m: &TriMesh) -> R<Mat<f64>> {
    Ok(geodesic_embedding(m, &EmbeddingOptions::default())
        .map_err(s)?
        .coords)
}

fn rhm_run(
    m1: &TriMesh,
    m2: &TriMesh,
    x1: &Mat<f64>,
    x2: &Mat<f64>,
    start: &RhmStart,
    opts: &RhmOptions,
) -> R<RhmResult> {
    let pr = RhmProblem::new(m1, m2, x1.as_ref(), x2.as_ref()).map_err(s)?;
    RhmSolver::new(pr, &[], opts)
        .map_err(s)?
        .run(start, &mut |_| {})
        .map_err(s)
}

fn fmt_inf(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3}")
    } else {
        "∞".into()
    }
}

// ---------------------------------------------------------------------------------------
// fig3.1

/// Heat flow of a Dirichlet energy with the boundary fixed and every interior image kept on
/// M2: each sweep moves every interior vertex to the cotangent-weighted average of its
/// neighbours' images, in the coordinates `y` of M2 (R³ for (3.3), the geodesic embedding for
/// (3.4)), and projects it back onto M2 embedded by `y` (Jacobi sweeps until the largest move
/// is below 1e-10 of the target's size, or `max_sweeps`).
fn constrained_heat_flow(
    m1: &TriMesh,
    m2: &TriMesh,
    y: &Mat<f64>,
    start: &PreciseMap,
    fixed: &[bool],
    max_sweeps: usize,
) -> R<(PreciseMap, usize)> {
    let k = y.ncols();
    let coords: Vec<f64> = (0..y.nrows())
        .flat_map(|i| (0..k).map(move |j| y[(i, j)]))
        .collect();
    let target = ProjectionTarget::new(
        EmbeddedMesh::new(m2.faces(), coords, k).map_err(s)?,
        &ProjectOptions::default(),
    );
    let topo = m1.topology();
    let w = noniso_mesh::geometry::edge_cotan_weights(m1);
    let f2 = m2.faces();
    let embed = |p: &SurfacePoint| -> Vec<f64> {
        let f = f2[p.face as usize];
        (0..k)
            .map(|j| (0..3).map(|c| p.bary[c] * y[(f[c] as usize, j)]).sum())
            .collect()
    };
    let mut map = start.clone();
    let free: Vec<usize> = (0..m1.n_vertices()).filter(|&v| !fixed[v]).collect();
    let scale = m2.total_area().sqrt();
    let mut sweeps = 0;
    for it in 0..max_sweeps {
        sweeps = it + 1;
        let pos: Vec<Vec<f64>> = map.points.iter().map(embed).collect();
        let mut acc = vec![vec![0.0; k]; m1.n_vertices()];
        let mut wsum = vec![0.0; m1.n_vertices()];
        for (e, &[a, b]) in topo.edges.iter().enumerate() {
            let (a, b) = (a as usize, b as usize);
            for (u, v) in [(a, b), (b, a)] {
                wsum[u] += w[e];
                for j in 0..k {
                    acc[u][j] += w[e] * pos[v][j];
                }
            }
        }
        let q: Vec<f64> = free
            .iter()
            .flat_map(|&v| {
                let ws = wsum[v];
                acc[v].iter().map(move |x| x / ws)
            })
            .collect();
        let proj = target.project(&q).map_err(s)?;
        let mut moved: f64 = 0.0;
        for (i, &v) in free.iter().enumerate() {
            let old = &pos[v];
            let new = embed(&proj.points[i]);
            let d2: f64 = old.iter().zip(&new).map(|(a, b)| (a - b).powi(2)).sum();
            moved = moved.max(d2.sqrt());
            map.points[v] = proj.points[i];
        }
        if moved < 1e-10 * scale {
            break;
        }
    }
    Ok((map, sweeps))
}

fn fig3_1() -> R<String> {
    let m1 = fixtures::flat_disk(12);
    // Radius 2: the folded Enneper (it overlaps itself beyond √3), where Euclidean averages
    // land near the wrong sheet.
    let radius = 2.0;
    let m2 = fixtures::enneper(20, radius);
    let enneper = |u: f64, w: f64| {
        let (u, w) = (u * radius, w * radius);
        [
            u - u * u * u / 3.0 + u * w * w,
            w - w * w * w / 3.0 + w * u * u,
            u * u - w * w,
        ]
    };
    // The exact harmonic map: Enneper's Weierstrass parametrization is conformal and its
    // surface minimal, so the parameter identity is harmonic with this boundary.
    let gt_pts: Vec<[f64; 3]> = m1.vertices().iter().map(|p| enneper(p[0], p[1])).collect();
    let gt = project_r3(&m2, &gt_pts)?;
    let mut fixed = vec![false; m1.n_vertices()];
    for l in m1.boundary_loops() {
        for &v in l {
            fixed[v as usize] = true;
        }
    }
    // (c): every interior vertex on the centre vertex of M2 (vertex 0, parameter (0, 0)).
    let centre = project_r3(&m2, &[m2.vertices()[0]])?.points[0];
    let start = PreciseMap {
        points: (0..m1.n_vertices())
            .map(|v| if fixed[v] { gt.points[v] } else { centre })
            .collect(),
    };
    let v2 = Mat::from_fn(m2.n_vertices(), 3, |i, j| m2.vertices()[i][j]);
    let x2 = embedding(&m2)?;
    let sweeps = 20_000;
    let mut md = String::from(
        "## fig3.1: disk → Enneper, Euclidean (3.3) against geodesic (3.4) Dirichlet energy\n\n",
    );
    let _ = writeln!(
        md,
        "Source: flat unit disk, 12 rings ({} vertices); target: Enneper's surface over the parameter disk of radius {radius} (20 rings, {} vertices). Boundary vertices fixed at their exact images; the start (c) puts every interior vertex on the centre of M2. Both flows move each interior vertex to the cotangent-weighted average of its neighbours' images and project it back onto M2, in R³ for (3.3) and in M2's R^8 geodesic embedding for (3.4), until no image moves by more than 1e-10 · √area (at most {sweeps} Jacobi sweeps). The exact harmonic map is the parameter identity (Enneper's parametrization is conformal and the surface minimal). Error: mean R³ distance to it ÷ √area of M2. Flipped: image triangles degenerate or facing against the target face under their first corner.\n\nThe radius matters. On the embedded Enneper (radius 1.0, 1.3, 1.6, 1.7, measured while building this figure) both flows reach the harmonic map (Euclidean error 1e-4, geodesic 0.017–0.019, no flipped triangles): our constrained Euclidean flow takes full Jacobi steps and does not fail there as the thesis's gradient descent did. On the folded surface below, the Euclidean averages land near the other sheet, and the flow never settles.\n",
        m1.n_vertices(),
        m2.n_vertices()
    );
    md += "| map | sweeps | error vs the harmonic map | conformal_distortion.median | flipped or degenerate image triangles | surface_coverage | render |\n|---|---:|---:|---:|---:|---:|---|\n";
    let rows: Vec<(&str, Option<&Mat<f64>>)> = vec![
        ("(c) start", None),
        ("(d) Euclidean (3.3)", Some(&v2)),
        ("(e) geodesic (3.4), R^8 embedding", Some(&x2)),
    ];
    for (i, (name, y)) in rows.into_iter().enumerate() {
        let (map, n) = match y {
            None => (start.clone(), 0),
            Some(y) => constrained_heat_flow(&m1, &m2, y, &start, &fixed, sweeps)?,
        };
        let r = evaluate(
            &m1,
            &m2,
            &MapPoints::from_precise(&map),
            &EvalInputs::default(),
            &EvalOptions::default(),
        )
        .map_err(s)?;
        let flipped = flipped_fraction(&m1, &m2, &map);
        let f = render(
            &format!("fig3.1_{}", ["c", "d", "e"][i]),
            &map,
            &m1,
            &m2,
            View::Front,
        )?;
        let _ = writeln!(
            md,
            "| {name} | {n} | {:.4} | {} | {:.3} | {:.3} | ![]({}) |",
            r3_error(&map, &gt, &m2),
            fmt_inf(r.conformal_distortion.median),
            flipped,
            r.surface_coverage,
            format_args!("figures/{f}")
        );
    }
    md.push_str("\nRenders: left the target with its checkerboard, right the source disk with the checkerboard pulled back through the map.\n\n");
    Ok(md)
}

/// Fraction of source faces whose image triangle is degenerate or has its normal opposite
/// to the target's normal at the image of the centroid's face.
fn flipped_fraction(m1: &TriMesh, m2: &TriMesh, map: &PreciseMap) -> f64 {
    let img = map.images(m2);
    let n2 = noniso_mesh::geometry::face_normals(m2);
    let mut bad = 0usize;
    for f in m1.faces() {
        let [a, b, c] = f.map(|v| img[v as usize]);
        let n = noniso_mesh::geometry::cross(
            noniso_mesh::geometry::sub(b, a),
            noniso_mesh::geometry::sub(c, a),
        );
        let len = noniso_mesh::geometry::norm(n);
        // The target face under the first corner's image decides the orientation.
        let t = n2[map.points[f[0] as usize].face as usize];
        if len < 1e-14 || noniso_mesh::geometry::dot(n, t) <= 0.0 {
            bad += 1;
        }
    }
    bad as f64 / m1.n_faces() as f64
}

// ---------------------------------------------------------------------------------------
// fig3.2

fn fig3_2() -> R<String> {
    let m1 = fixtures::icosphere(2);
    let m2 = fixtures::icosphere(4);
    let p12 = project_r3(&m2, m1.vertices())?;
    let p21 = project_r3(&m1, m2.vertices())?;
    let (x1, x2) = (embedding(&m1)?, embedding(&m2)?);
    let start = RhmStart {
        p12: Some(p12.clone()),
        p21: Some(p21.clone()),
        ..Default::default()
    };
    let plain = 1.0 - 1e-6;
    let mut md = String::from(
        "## fig3.2: collapse of the harmonic map, and reversibility preventing it\n\n",
    );
    let _ = writeln!(
        md,
        "Low-resolution sphere ({} vertices) → high-resolution sphere ({} vertices), started at the identity (closest points in R³, both directions). The plain geodesic harmonic map is RHM at α = 1 − 1e-6 (the P-step needs a positive reversibility weight; the reversibility term is then 2·10⁹ times weaker, relative to the Dirichlet term, than at the default), against the default α = 5e-4; β ramps as in §3.2.2. Error: mean R³ distance to the identity ÷ √area. Image area: area of the image triangles of M1 → M2 ÷ area of M2. Runs of at most 1, 3, 10 and 200 iterations from the same start (a run stops earlier once |ΔĒ| < 1e-9 after the β ramp; the iterations column says where). The thesis shows the harmonic map sliding to a hemisphere and then to a point; here the half-quadratic X-step at the first, small β already pulls the auxiliary X12 to a near-constant, so the collapse completes within 3 iterations.\n",
        m1.n_vertices(),
        m2.n_vertices()
    );
    md += "| α | iterations | error vs identity | image area (M1 → M2) | surface_coverage | reversibility.mean | render |\n|---|---:|---:|---:|---:|---:|---|\n";
    let r0 = report(&m1, &m2, &p12, &p21)?;
    let f = render("fig3.2_start", &p12, &m1, &m2, View::Front)?;
    let _ = writeln!(
        md,
        "| start (identity) | 0 | {:.4} | {:.3} | {:.3} | {:.4} | ![](figures/{f}) |",
        r3_error(&p12, &p12, &m2),
        r0.image_area_ratio,
        r0.surface_coverage,
        r0.reversibility.as_ref().map_or(f64::NAN, |x| x.mean)
    );
    for (alpha, label) in [(plain, "1 − 1e-6 (harmonic)"), (5e-4, "5e-4 (default)")] {
        for n in [1usize, 3, 10, 200] {
            let opts = RhmOptions::default().with_alpha(alpha).with_iterations(n);
            let r = rhm_run(&m1, &m2, &x1, &x2, &start, &opts)?;
            let rep = report(&m1, &m2, &r.map12, &r.map21)?;
            let render_it = n == 3 || n == 200;
            let f = if render_it {
                let tag = if alpha == plain { "harmonic" } else { "rhm" };
                format!(
                    "![](figures/{})",
                    render(
                        &format!("fig3.2_{tag}_{n}"),
                        &r.map12,
                        &m1,
                        &m2,
                        View::Front
                    )?
                )
            } else {
                String::new()
            };
            let _ = writeln!(
                md,
                "| {label} | {} | {:.4} | {:.3} | {:.3} | {:.4} | {f} |",
                r.info.iterations,
                r3_error(&r.map12, &p12, &m2),
                rep.image_area_ratio,
                rep.surface_coverage,
                rep.reversibility.as_ref().map_or(f64::NAN, |x| x.mean)
            );
        }
    }
    md.push('\n');
    Ok(md)
}

// ---------------------------------------------------------------------------------------
// fig3.3

fn fig3_3() -> R<String> {
    let pair = fixtures::disk_pair(12, 16);
    let (m1, m2) = (&pair.source, &pair.target);
    let gt = &pair.ground_truth;
    let inv = noniso_refine::problem::nearest_inverse(&PointwiseMap::Precise(gt.clone()), m1, m2)
        .map_err(s)?
        .to_precise(m1);
    let (x1, x2) = (embedding(m1)?, embedding(m2)?);
    let start = RhmStart {
        p12: Some(gt.clone()),
        p21: Some(inv),
        ..Default::default()
    };
    let mut md = String::from("## fig3.3: the α sweep: Dirichlet energy against mapped area\n\n");
    let _ = writeln!(
        md,
        "Disk pair `disk_bend` ({} → {} vertices): a flat disk and an anisotropically stretched, bent disk, tessellated independently. RHM (200 iterations at most, β ramp of §3.2.2) from the exact map and its nearest-neighbour inverse, for each α. Dirichlet: the geodesic Dirichlet energy (3.4)–(3.5) of the final maps, Σ_{{i≠j}} (1/s_j) Σ_edges w_uv ‖X_j(T_ij(u)) − X_j(T_ij(v))‖² in the R^8 embeddings, ÷ its value at the start (the thesis normalizes by the first iteration's); mapped area: the sum over both directions of the area of the image triangles ÷ the target's area (ideally 2; the thesis's right-hand plot).\n",
        m1.n_vertices(),
        m2.n_vertices()
    );
    md += "| α | Dirichlet ÷ start | mapped area (sum of both, ideally 2) | reversibility.mean | error vs exact | iterations | render |\n|---|---:|---:|---:|---:|---:|---|\n";
    let d0 =
        dirichlet(m1, gt, m2, &x2) + dirichlet(m2, start.p21.as_ref().expect("start"), m1, &x1);
    for alpha in [
        1e-6,
        1e-5,
        1e-4,
        5e-4,
        1e-3,
        1e-2,
        0.1,
        0.5,
        0.9,
        1.0 - 1e-6,
    ] {
        let opts = RhmOptions::default().with_alpha(alpha);
        let r = rhm_run(m1, m2, &x1, &x2, &start, &opts)?;
        let d = dirichlet(m1, &r.map12, m2, &x2) + dirichlet(m2, &r.map21, m1, &x1);
        let a12 = report(m1, m2, &r.map12, &r.map21)?;
        let a21 = report(m2, m1, &r.map21, &r.map12)?;
        let area = a12.image_area_ratio + a21.image_area_ratio;
        let f = if [1e-6, 5e-4, 0.9].contains(&alpha) {
            format!(
                "![](figures/{})",
                render(
                    &format!("fig3.3_alpha_{alpha:e}"),
                    &r.map12,
                    m1,
                    m2,
                    View::Front
                )?
            )
        } else {
            String::new()
        };
        let _ = writeln!(
            md,
            "| {alpha:e} | {:.3} | {:.3} | {:.4} | {:.4} | {} | {f} |",
            d / d0,
            area,
            a12.reversibility.as_ref().map_or(f64::NAN, |x| x.mean),
            r3_error(&r.map12, gt, m2),
            r.info.iterations
        );
    }
    md.push('\n');
    Ok(md)
}

/// The geodesic Dirichlet energy (3.4) of a map M_i → M_j measured in M_j's embedding
/// (1/s_j) Σ_edges w_uv ‖y_u − y_v‖², y = P_ij X_j, with our weak cotangent weights.
fn dirichlet(mi: &TriMesh, map: &PreciseMap, mj: &TriMesh, xj: &Mat<f64>) -> f64 {
    let fj = mj.faces();
    let y: Vec<Vec<f64>> = map
        .points
        .iter()
        .map(|p| {
            let f = fj[p.face as usize];
            (0..xj.ncols())
                .map(|k| (0..3).map(|c| p.bary[c] * xj[(f[c] as usize, k)]).sum())
                .collect()
        })
        .collect();
    let w = noniso_mesh::geometry::edge_cotan_weights(mi);
    let e: f64 = mi
        .topology()
        .edges
        .iter()
        .zip(&w)
        .map(|(&[a, b], w)| {
            let d2: f64 = y[a as usize]
                .iter()
                .zip(&y[b as usize])
                .map(|(p, q)| (p - q).powi(2))
                .sum();
            w * d2
        })
        .sum();
    e / mj.total_area()
}

// ---------------------------------------------------------------------------------------
// fig3.4

/// Parameters of the spring fixtures: (turns, helix radius, pitch, tube radius, n_along,
/// n_around).
type Spring = (f64, f64, f64, f64, usize, usize);

const SPRING1: Spring = (3.0, 1.0, 0.5, 0.2, 180, 16);
const SPRING2: Spring = (3.0, 1.3, 0.62, 0.25, 150, 14);

/// The exact correspondence of two springs by their parameters: vertex (i, j) of `a` at
/// (t = i / n_along, φ = j / n_around) ↦ the same (t, φ) on `b`.
fn spring_gt(a: Spring, b: Spring) -> PreciseMap {
    let (na, ma) = (a.4, a.5);
    let (nb, mb) = (b.4, b.5);
    let mut points = Vec::with_capacity((na + 1) * ma);
    for i in 0..=na {
        for j in 0..ma {
            let u = i as f64 / na as f64 * nb as f64;
            let w = j as f64 / ma as f64 * mb as f64;
            let (ci, cj) = ((u.floor() as usize).min(nb - 1), (w.floor() as usize) % mb);
            let (fu, fw) = (u - ci as f64, w - w.floor());
            let base = 2 * (ci * mb + cj);
            // Cell faces: [(0,0), (0,1), (1,1)] covers fw ≥ fu, [(0,0), (1,1), (1,0)] the rest
            // (corners as (along, around) offsets).
            let (face, bary) = if fw >= fu {
                (base, [1.0 - fw, fw - fu, fu])
            } else {
                (base + 1, [1.0 - fu, fw, fu - fw])
            };
            points.push(SurfacePoint {
                face: face as u32,
                bary,
            });
        }
    }
    PreciseMap { points }
}

/// Along-the-tube parameters (t ∈ [0, 1], φ ∈ [0, 1)) of the images of a map onto spring `b`.
fn spring_params(map: &PreciseMap, b: Spring) -> Vec<(f64, f64)> {
    let (nb, mb) = (b.4, b.5);
    map.points
        .iter()
        .map(|p| {
            let cell = p.face as usize / 2;
            let (ci, cj) = (cell / mb, cell % mb);
            // Corner offsets (along, around) of the two faces of a cell.
            let off: [[f64; 2]; 3] = if p.face % 2 == 0 {
                [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]]
            } else {
                [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0]]
            };
            let (mut u, mut w) = (ci as f64, cj as f64);
            for c in 0..3 {
                u += p.bary[c] * off[c][0];
                w += p.bary[c] * off[c][1];
            }
            (u / nb as f64, (w / mb as f64).rem_euclid(1.0))
        })
        .collect()
}

/// Mean intrinsic distance on spring `b` between the images of `map` and of `gt`, along the
/// helix and around the tube (the tube is a flat cylinder up to its bending), ÷ √area.
fn spring_error(map: &PreciseMap, gt: &PreciseMap, b: Spring, area: f64) -> (f64, f64) {
    let c = b.2 / (2.0 * std::f64::consts::PI);
    let length = 2.0 * std::f64::consts::PI * b.0 * (b.1 * b.1 + c * c).sqrt();
    let circ = 2.0 * std::f64::consts::PI * b.3;
    let (p, q) = (spring_params(map, b), spring_params(gt, b));
    let (mut d, mut along) = (0.0, 0.0);
    for (x, y) in p.iter().zip(&q) {
        let dt = (x.0 - y.0).abs() * length;
        let dp = (x.1 - y.1).abs();
        let dp = dp.min(1.0 - dp) * circ;
        d += (dt * dt + dp * dp).sqrt();
        along += dt;
    }
    let n = p.len() as f64 * area.sqrt();
    (d / n, along / n)
}

fn spring(p: Spring) -> TriMesh {
    fixtures::helix_tube(p.0, p.1, p.2, p.3, p.4, p.5)
}

fn fig3_4() -> R<String> {
    let (m1, m2) = (spring(SPRING1), spring(SPRING2));
    let gt12 = spring_gt(SPRING1, SPRING2);
    let gt21 = spring_gt(SPRING2, SPRING1);
    // Landmark start (§3.3.2): 7 vertices along the source spring's centre line of the tube
    // wall and their exact images' nearest vertices.
    let n_along = SPRING1.4;
    let centers: Vec<u32> = (0..7)
        .map(|k| (k * n_along / 6 * SPRING1.5) as u32)
        .collect();
    let targets: Vec<u32> = centers
        .iter()
        .map(|&v| gt12.points[v as usize].nearest_corner_vertex(&m2))
        .collect();
    let v12 = voronoi_map(&m1, &centers, &targets);
    let v21 = voronoi_map(&m2, &targets, &centers);
    let start = RhmStart {
        p12: Some(PointwiseMap::Vertex(v12).to_precise(&m2)),
        p21: Some(PointwiseMap::Vertex(v21).to_precise(&m1)),
        ..Default::default()
    };
    let pos = |m: &TriMesh| Mat::from_fn(m.n_vertices(), 3, |i, j| m.vertices()[i][j]);
    let (e1, e2) = (embedding(&m1)?, embedding(&m2)?);
    let mut md = String::from("## fig3.4: R³ positions against the R^8 geodesic embedding\n\n");
    let _ = writeln!(
        md,
        "Two springs (helix tubes, 3 turns; source: helix radius {}, pitch {}, tube radius {}, {} vertices; target: {}, {}, {}, {} vertices), whose coils are 0.1 apart in R³ but one turn (≈ 6.3) apart on the surface. RHM with the paper's defaults from the geodesic Voronoi start of 7 landmarks along the spring (§3.3.2), once with X_i = the vertex positions in R³ and once with the R^8 geodesic embedding. Error: mean intrinsic distance on the target between the image and the exact image (along the helix and around the tube) ÷ √area.\n",
        SPRING1.1,
        SPRING1.2,
        SPRING1.3,
        m1.n_vertices(),
        SPRING2.1,
        SPRING2.2,
        SPRING2.3,
        m2.n_vertices()
    );
    md += "| X | error M1 → M2 | of which along the helix | error M2 → M1 | conformal_distortion.median | reversibility.mean | surface_coverage | render |\n|---|---:|---:|---:|---:|---:|---:|---|\n";
    let a1 = m1.total_area();
    let a2 = m2.total_area();
    for (name, x1, x2, tag) in [
        ("start (Voronoi cells of 7 landmarks)", None, None, "start"),
        ("R³ positions", Some(pos(&m1)), Some(pos(&m2)), "r3"),
        (
            "R^8 geodesic embedding",
            Some(e1.clone()),
            Some(e2.clone()),
            "r8",
        ),
    ] {
        let (p12, p21) = match (&x1, &x2) {
            (Some(x1), Some(x2)) => {
                let r = rhm_run(&m1, &m2, x1, x2, &start, &RhmOptions::default())?;
                (r.map12, r.map21)
            }
            _ => (
                start.p12.clone().expect("start"),
                start.p21.clone().expect("start"),
            ),
        };
        let rep = report(&m1, &m2, &p12, &p21)?;
        let f = render(&format!("fig3.4_{tag}"), &p12, &m1, &m2, View::Top)?;
        let (e12, along12) = spring_error(&p12, &gt12, SPRING2, a2);
        let _ = writeln!(
            md,
            "| {name} | {e12:.4} | {along12:.4} | {:.4} | {} | {:.4} | {:.3} | ![](figures/{f}) |",
            spring_error(&p21, &gt21, SPRING1, a1).0,
            fmt_inf(rep.conformal_distortion.median),
            rep.reversibility.as_ref().map_or(f64::NAN, |x| x.mean),
            rep.surface_coverage
        );
    }
    md.push('\n');
    Ok(md)
}

// ---------------------------------------------------------------------------------------
// fig3.13

fn fig3_13() -> R<String> {
    let mut md = String::from(
        "## fig3.13: robustness to noise, resolution and tessellation of the target\n\n",
    );
    md += "Source: the icosphere (3 subdivisions, 642 vertices); targets: the bulged UV sphere of the `sphere_bulge` fixture in four versions, with the exact map of each. RHM (paper defaults) from the exact map moved 2 rings at random, with its nearest-neighbour inverse. Vertex noise: every target vertex moved radially by 0.3 mean edge lengths × a pseudo-random factor in [−1, 1] (the exact map keeps its faces and weights). Error: mean R³ distance to the exact map ÷ √area (the noisy target's own exact map for the noisy row). RHM's minimizer is not the exact map of this non-isometric pair; the floor column is RHM started from the exact map itself.\n\n| target | vertices | error of the start | error of RHM | RHM from the exact map (its floor) | reversibility.mean | conformal_distortion.median | render |\n|---|---:|---:|---:|---:|---:|---:|---|\n";
    let cases: Vec<(&str, fixtures::FixturePair, bool)> = vec![
        (
            "UV sphere 20 × 40 (reference)",
            fixtures::sphere_pair(3, 20, 40),
            false,
        ),
        (
            "the same with vertex noise",
            fixtures::sphere_pair(3, 20, 40),
            true,
        ),
        (
            "coarser, 10 × 20 (decimated)",
            fixtures::sphere_pair(3, 10, 20),
            false,
        ),
        (
            "anisotropic, 48 × 12 (long thin triangles)",
            fixtures::sphere_pair(3, 48, 12),
            false,
        ),
    ];
    for (i, (name, pair, noisy)) in cases.into_iter().enumerate() {
        let m1 = pair.source.clone();
        let m2 = if noisy {
            let h = pair.target.mean_edge_length() * 0.3;
            pair.target
                .map_vertices(|p| {
                    let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                    let t = ((p[0] * 12.9898 + p[1] * 78.233 + p[2] * 37.719).sin() * 43758.5453)
                        .fract();
                    let d = h * (2.0 * t.abs() - 1.0) / r;
                    [p[0] * (1.0 + d), p[1] * (1.0 + d), p[2] * (1.0 + d)]
                })
                .map_err(s)?
        } else {
            pair.target.clone()
        };
        let gt = &pair.ground_truth;
        let start12 = fixtures::ring_noise(gt, &m2, 2, 13 + i as u64);
        let start21 = noniso_refine::problem::nearest_inverse(
            &PointwiseMap::Precise(start12.clone()),
            &m1,
            &m2,
        )
        .map_err(s)?
        .to_precise(&m1);
        let (x1, x2) = (embedding(&m1)?, embedding(&m2)?);
        let start = RhmStart {
            p12: Some(start12.clone()),
            p21: Some(start21),
            ..Default::default()
        };
        let r = rhm_run(&m1, &m2, &x1, &x2, &start, &RhmOptions::default())?;
        let rep = report(&m1, &m2, &r.map12, &r.map21)?;
        let exact = RhmStart {
            p12: Some(gt.clone()),
            p21: Some(
                noniso_refine::problem::nearest_inverse(
                    &PointwiseMap::Precise(gt.clone()),
                    &m1,
                    &m2,
                )
                .map_err(s)?
                .to_precise(&m1),
            ),
            ..Default::default()
        };
        let floor = rhm_run(&m1, &m2, &x1, &x2, &exact, &RhmOptions::default())?;
        let f = render(&format!("fig3.13_{i}"), &r.map12, &m1, &m2, View::Front)?;
        let _ = writeln!(
            md,
            "| {name} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {} | ![](figures/{f}) |",
            m2.n_vertices(),
            r3_error(&start12, gt, &m2),
            r3_error(&r.map12, gt, &m2),
            r3_error(&floor.map12, gt, &m2),
            rep.reversibility.as_ref().map_or(f64::NAN, |x| x.mean),
            fmt_inf(rep.conformal_distortion.median)
        );
    }
    md.push('\n');
    Ok(md)
}
