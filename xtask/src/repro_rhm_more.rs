//! `cargo xtask repro fig3.10 [--pairs N] [--k K]` and `cargo xtask repro fig3.14`: RHM from
//! functional maps against DND (thesis Fig. 3.10), and the shape-interpolation input built from
//! an RHM map (Fig. 3.14), on tosca_noniso_5k pairs.

use std::fmt::Write as _;
use std::time::Instant;

use noniso_eval::{Dataset, DatasetPaths, read_test_pairs};
use noniso_match::{BenchmarkPair, MatchOptions};
use noniso_mesh::{PointwiseMap, TriMesh};
use noniso_project::{EmbeddedMesh, ProjectOptions, ProjectionTarget};
use noniso_refine::Init;
use noniso_refine::dnd::{DndOptions, deblur};
use noniso_refine::rhm::{RhmOptions, rhm};
use noniso_viz::{Frame, RenderOptions, Shading, View, render};

use crate::repro::{figures, spread, write_section};

type R<T> = Result<T, String>;

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

pub fn fig3_10(args: &[&str]) -> R<()> {
    let mut n_pairs = 4usize;
    let mut k = 30usize;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match *a {
            "--pairs" => n_pairs = it.next().and_then(|x| x.parse().ok()).ok_or("--pairs N")?,
            "--k" => k = it.next().and_then(|x| x.parse().ok()).ok_or("--k K")?,
            _ => return Err(format!("unknown argument {a:?}")),
        }
    }
    let t0 = Instant::now();
    let root = crate::data::data_root();
    let ds = Dataset::ToscaNoniso5k;
    let pairs = spread(
        &read_test_pairs(DatasetPaths::new(&root, ds).test_pairs()).map_err(s)?,
        n_pairs,
    );
    let auto = MatchOptions::default().auto;
    let names = ["C12 → DND (deblur, §2.2.2)", "C12, C21 → RHM (§3.3.2)"];
    let mut acc: Vec<Vec<[f64; 6]>> = vec![Vec::new(); names.len()];
    for (i, (a, b)) in pairs.iter().enumerate() {
        let bp = BenchmarkPair::load(&root, ds, a, b, 100).map_err(s)?;
        let p = &bp.problem;
        let q = p.reversed();
        let w12 = bp.published_map("WKSini_direct").map_err(s)?;
        let w21 = bp.published_reverse_map("WKSini_direct").map_err(s)?;
        let c12 = Init::map(w12).start_fmap(p, k, &auto).map_err(s)?;
        let c21 = Init::map(w21).start_fmap(&q, k, &auto).map_err(s)?;
        let t = Instant::now();
        let d12 = deblur(p, &c12, &DndOptions::default()).map_err(s)?.map;
        let d21 = deblur(&q, &c21, &DndOptions::default()).map_err(s)?.map;
        let td = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let init = Init::Functional {
            c12: c12.clone(),
            c21: Some(c21.clone()),
        };
        let out = rhm(p, &init, &RhmOptions::default()).map_err(s)?;
        let tr = t.elapsed().as_secs_f64();
        for (j, (m12, m21, secs)) in [
            (PointwiseMap::Precise(d12), PointwiseMap::Precise(d21), td),
            (
                PointwiseMap::Precise(out.result.map12),
                PointwiseMap::Precise(out.result.map21),
                tr,
            ),
        ]
        .into_iter()
        .enumerate()
        {
            let e = bp.evaluate_with(&m12, Some(&m21)).map_err(s)?;
            let g = e.geodesic_error.as_ref().ok_or("no geodesic error")?;
            acc[j].push([
                g.mean,
                g.sym_mean.unwrap_or(f64::NAN),
                e.conformal_distortion.median,
                e.reversibility.as_ref().map_or(f64::NAN, |x| x.mean),
                e.image_area_ratio,
                secs,
            ]);
        }
        eprintln!("  repro fig3.10: {}/{} pairs", i + 1, pairs.len());
    }
    let mut md = String::from("## fig3.10: functional-map initialization, RHM against DND\n\n");
    let _ = writeln!(
        md,
        "On {} tosca_noniso_5k test pairs (evenly spread): C12 and C21 ({k} × {k}) are the functional maps of the published WKSini_direct maps of each direction. DND deblurs each ({k} × {k}, no ICP); RHM starts from both (X_ij = Ψ_i C_ij Ψ_j⁺ X_j) with the paper's defaults. Errors ÷ √area; means over pairs (conformal: median of the per-pair medians).\n",
        pairs.len()
    );
    md += "| map | geodesic_error.mean | sym_mean | conformal_distortion.median | reversibility.mean | image_area_ratio | seconds (both directions) |\n|---|---:|---:|---:|---:|---:|---:|\n";
    for (j, name) in names.iter().enumerate() {
        let col = |c: usize| acc[j].iter().map(|r| r[c]).collect::<Vec<f64>>();
        let _ = writeln!(
            md,
            "| {name} | {:.4} | {:.4} | {:.3} | {:.4} | {:.3} | {:.1} |",
            noniso_eval::finite_mean(&col(0)),
            noniso_eval::finite_mean(&col(1)),
            noniso_eval::median(&col(2)),
            noniso_eval::finite_mean(&col(3)),
            noniso_eval::finite_mean(&col(4)),
            noniso_eval::finite_mean(&col(5)),
        );
    }
    let _ = writeln!(
        md,
        "\nCommand: `{}` ({:.0} s).\n",
        crate::repro::command_line("repro fig3.10", args),
        t0.elapsed().as_secs_f64()
    );
    write_section("38_fig3.10", &md)?;
    println!("{md}");
    Ok(())
}

/// Faces of (V, F) whose area is below `rel` × the mean face area.
fn small_faces(v: &[[f64; 3]], f: &[[u32; 3]], rel: f64) -> Vec<usize> {
    let area = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|i| v[i as usize]);
        noniso_mesh::geometry::triangle_area(a, b, c)
    };
    let areas: Vec<f64> = f.iter().map(area).collect();
    let mean = areas.iter().sum::<f64>() / areas.len() as f64;
    (0..f.len()).filter(|&i| areas[i] < rel * mean).collect()
}

pub fn fig3_14(args: &[&str]) -> R<()> {
    if let Some(a) = args.first() {
        return Err(format!("repro fig3.14 takes no options (got {a:?})"));
    }
    let t0 = Instant::now();
    let root = crate::data::data_root();
    let (a, b) = ("8_gorilla_01", "8_man_01");
    let bp = BenchmarkPair::load(&root, Dataset::ToscaNoniso5k, a, b, 20).map_err(s)?;
    let init = Init::Pointwise {
        map12: bp.published_map("WKSini_direct").map_err(s)?,
        map21: Some(bp.published_reverse_map("WKSini_direct").map_err(s)?),
    };
    let out = rhm(&bp.problem, &init, &RhmOptions::default()).map_err(s)?;
    let (m1, m2) = (&bp.pair.source, &bp.pair.target);
    let faces = m1.faces().to_vec();
    // M2 remeshed with M1's connectivity: the images P12 V2, in M2's own units.
    let mut v: Vec<[f64; 3]> = out.result.map12.images(m2);
    let rel = 0.05;
    let before = small_faces(&v, &faces, rel).len();
    // Relax the vertices of degenerate faces: umbrella averaging, projected back onto M2.
    let coords: Vec<f64> = m2.vertices().iter().flatten().copied().collect();
    let onto = ProjectionTarget::new(
        EmbeddedMesh::new(m2.faces(), coords, 3).map_err(s)?,
        &ProjectOptions::default(),
    );
    let nb = m1.vertex_neighbors();
    let mut sweeps = 0;
    for _ in 0..50 {
        let bad = small_faces(&v, &faces, rel);
        if bad.is_empty() {
            break;
        }
        sweeps += 1;
        let mut verts: Vec<usize> = bad
            .iter()
            .flat_map(|&f| faces[f])
            .map(|x| x as usize)
            .collect();
        verts.sort_unstable();
        verts.dedup();
        let q: Vec<f64> = verts
            .iter()
            .flat_map(|&u| {
                let n = nb.of(u);
                let mut c = [0.0; 3];
                for &w in n {
                    for k in 0..3 {
                        c[k] += v[w as usize][k] / n.len() as f64;
                    }
                }
                c
            })
            .collect();
        let proj = onto.project(&q).map_err(s)?;
        let pts = noniso_mesh::PreciseMap {
            points: proj.points,
        }
        .images(m2);
        for (i, &u) in verts.iter().enumerate() {
            v[u] = pts[i];
        }
    }
    let after = small_faces(&v, &faces, rel).len();
    let remeshed = TriMesh::new(v.clone(), faces.clone()).map_err(s)?;
    let half: Vec<[f64; 3]> = m1
        .vertices()
        .iter()
        .zip(&v)
        .map(|(p, q)| {
            [
                0.5 * (p[0] + q[0]),
                0.5 * (p[1] + q[1]),
                0.5 * (p[2] + q[2]),
            ]
        })
        .collect();
    let blend = TriMesh::new(half, faces.clone()).map_err(s)?;
    let dir = crate::pyenv::workspace_root()
        .join("target")
        .join("repro-fig3.14");
    std::fs::create_dir_all(&dir).map_err(s)?;
    for (name, m) in [
        ("source", m1),
        ("remeshed_target", &remeshed),
        ("blend_0.5", &blend),
    ] {
        noniso_mesh::io::write_mesh(m, dir.join(format!("{name}.obj"))).map_err(s)?;
    }
    let mut ro = RenderOptions::new(300, 300, View::Front);
    ro.frame = Frame::z_up();
    let mut imgs = Vec::new();
    for m in [m1, &blend, &remeshed, m2] {
        imgs.push(render(m, &Shading::Uniform([0.75, 0.78, 0.85]), &ro).map_err(s)?);
    }
    let refs: Vec<&noniso_viz::Image> = imgs.iter().collect();
    let f = "fig3.14_interpolation.png";
    std::fs::create_dir_all(figures()).map_err(s)?;
    noniso_viz::Image::hstack(&refs, ro.background)
        .write_png(figures().join(f))
        .map_err(s)?;
    let mut md = String::from("## fig3.14: shape-interpolation input from an RHM map\n\n");
    let _ = writeln!(
        md,
        "{a} → {b} (tosca_noniso_5k), RHM with the paper's defaults from both published WKSini_direct maps. M2 remeshed with M1's connectivity: vertex v of M1 placed at its image P12 V2 ({} vertices, {} faces). Faces below {rel} × the mean face area: {before} at first; the vertices of such faces were moved to the average of their neighbours and projected back onto M2, {sweeps} sweeps, leaving {after}. The in-between shape is the linear blend ½ (V1 + P12 V2) on M1's connectivity (the input of an interpolation method, not one itself). OBJ files: `target/repro-fig3.14/{{source, remeshed_target, blend_0.5}}.obj`.\n\nLeft to right: M1, the blend, M2 remeshed with M1's connectivity, M2 itself. ![](figures/{f})\n",
        m1.n_vertices(),
        m1.n_faces()
    );
    let _ = writeln!(
        md,
        "Command: `cargo xtask repro fig3.14` ({:.0} s).\n",
        t0.elapsed().as_secs_f64()
    );
    write_section("39_fig3.14", &md)?;
    println!("{md}");
    Ok(())
}
