//! `cargo xtask repro fig4.5|fig4.8`: the fixture studies of thesis ch. 4, written to
//! `docs/repro/4x_fig4.x.md` with renders in `docs/figures/`.
//! - fig4.5 top: a flap whose second face rotates about the shared edge through a full turn;
//!   the Discrete Shells energy (4.8) jumps where the faces pass through each other, the cosine
//!   energy (4.9) does not. Bottom: a degenerated mesh (vertex noise that flips faces, plus
//!   collapsed faces) restored by minimizing W_def alone, first with η = 1e-5, then 1e-3.
//! - fig4.8: a flat 2 × 1 rectangle mapped onto the unit square with the injective model
//!   (α = 10, β = 1 and 100), η increasing: from a near-isometric shell that buckles out of the
//!   plane to a flat one compressed in the plane.

use std::fmt::Write as _;
use std::time::Instant;

use noniso_mesh::{PreciseMap, TriMesh, fixtures};
use noniso_refine::elastic::energy::{flatten, unflatten};
use noniso_refine::elastic::{
    Bending, BendingWeight, BetaSchedule, ElasticOptions, ElasticProblem, ElasticSolver,
    ElasticStart, LbfgsOptions, Material, Model, Reference, relax,
};
use noniso_viz::{RenderOptions, Shading, View};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

use crate::repro::{figures, write_section};

type R<T> = Result<T, String>;

fn s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

pub fn run(id: &str, _args: &[&str]) -> R<()> {
    let t0 = Instant::now();
    let (file, md) = match id {
        "fig4.5" => ("41_fig4.5", fig4_5()?),
        "fig4.8" => ("42_fig4.8", fig4_8()?),
        _ => return Err(format!("unknown reproduction {id}")),
    };
    let md = format!(
        "{md}\nCommand: `cargo xtask repro {id}` ({:.0} s on 2 cores).\n",
        t0.elapsed().as_secs_f64()
    );
    write_section(file, &md)?;
    println!("{md}");
    Ok(())
}

/// Renders positions `x` with the faces of `mesh` in one colour; returns the file name. A
/// collapsed render (no valid mesh) is skipped.
fn render(name: &str, mesh: &TriMesh, x: &[f64], view: View) -> R<Option<String>> {
    let Ok(m) = TriMesh::new(unflatten(x), mesh.faces().to_vec()) else {
        return Ok(None);
    };
    let img = noniso_viz::render(
        &m,
        &Shading::Uniform([0.85, 0.62, 0.35]),
        &RenderOptions::new(300, 300, view),
    )
    .map_err(s)?;
    std::fs::create_dir_all(figures()).map_err(s)?;
    let f = format!("{name}.png");
    img.write_png(figures().join(&f)).map_err(s)?;
    Ok(Some(f))
}

fn link(f: Option<String>) -> String {
    f.map_or("(not a valid mesh)".into(), |f| format!("![](figures/{f})"))
}

/// Rigid-invariant distance of `x` from the reference: mean and max |l/l̂ − 1| over edges, and
/// faces whose normal turned by more than 90° against a best-rotation-free proxy (the normal
/// of the same face in the reference, after aligning by the mean of all normals is avoided:
/// we count faces whose area collapsed below 1e-3 × their reference area).
fn edge_stats(mesh: &TriMesh, x: &[f64]) -> (f64, f64, usize) {
    let v0 = mesh.vertices();
    let at = |i: u32| {
        [
            x[3 * i as usize],
            x[3 * i as usize + 1],
            x[3 * i as usize + 2],
        ]
    };
    let len = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
    let mut collapsed = 0;
    for (t, f) in mesh.faces().iter().enumerate() {
        for q in 0..3 {
            let (a, b) = (f[q], f[(q + 1) % 3]);
            let r = len(at(a), at(b)) / len(v0[a as usize], v0[b as usize]) - 1.0;
            sum += r.abs();
            max = max.max(r.abs());
            n += 1;
        }
        let (p0, p1, p2) = (at(f[0]), at(f[1]), at(f[2]));
        let u = [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]];
        let w = [p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]];
        let c = [
            u[1] * w[2] - u[2] * w[1],
            u[2] * w[0] - u[0] * w[2],
            u[0] * w[1] - u[1] * w[0],
        ];
        let a = 0.5 * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        if a < 1e-3 * mesh.face_areas()[t] {
            collapsed += 1;
        }
    }
    (sum / n as f64, max, collapsed)
}

fn fig4_5() -> R<String> {
    let mut md = String::from(
        "## fig4.5: cosine against dihedral bending; restoring a degenerated mesh (thesis §4.3.2)\n\n",
    );
    // Top: the flap.
    let phi0: f64 = 30f64.to_radians();
    let flap = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, -phi0.cos(), -phi0.sin()],
        ],
        vec![[0, 1, 2], [1, 0, 3]],
    )
    .map_err(s)?;
    let r = Reference::new(&flap, BendingWeight::Thesis).map_err(s)?;
    md += "Top: two triangles sharing the edge (0,0,0)–(1,0,0), the second bent by φ̂ = 30° in the reference and rotated about the edge to φ. The Discrete Shells energy (θ̂ − θ)² l̂²/d̂ jumps at φ = 180°, where the faces pass through each other and θ wraps from +π to −π; the cosine energy (cos θ̂ − cos θ)² l̂²/d̂ is periodic and continuous.\n\n| φ (degrees) | Discrete Shells (4.8) | cosine (4.9) |\n|---:|---:|---:|\n";
    for deg in [
        0.0, 30.0, 90.0, 150.0, 179.0, 181.0, 210.0, 270.0, 330.0, 360.0,
    ] {
        let phi = f64::to_radians(deg);
        let mut x = flatten(flap.vertices());
        x[10] = -phi.cos();
        x[11] = -phi.sin();
        let _ = writeln!(
            md,
            "| {deg:.0} | {:.4} | {:.4} |",
            r.bending(Bending::DiscreteShells, &x, None, None),
            r.bending(Bending::Cosine, &x, None, None)
        );
    }
    // Bottom: restoration.
    let mesh = fixtures::bumpy_sphere(3, 0.25);
    let r = Reference::new(&mesh, BendingWeight::Thesis).map_err(s)?;
    let h = mesh.mean_edge_length();
    let mut rng = SmallRng::seed_from_u64(45);
    let mut x: Vec<f64> = flatten(mesh.vertices())
        .iter()
        .map(|v| v + 0.8 * h * (rng.random::<f64>() - 0.5))
        .collect();
    // Collapse 30 faces onto their centroids.
    for _ in 0..30 {
        let f = mesh.faces()[rng.random_range(0..mesh.n_faces())];
        let mut c = [0.0; 3];
        for &v in &f {
            for d in 0..3 {
                c[d] += x[3 * v as usize + d] / 3.0;
            }
        }
        for &v in &f {
            for d in 0..3 {
                x[3 * v as usize + d] = c[d];
            }
        }
    }
    let m = Material::default();
    let mut o = ElasticOptions::default();
    o.lbfgs = LbfgsOptions {
        max_iterations: 4000,
        grad_tol: 1e-10,
        ..LbfgsOptions::default()
    };
    let _ = writeln!(
        md,
        "\nBottom: a bumpy sphere ({} vertices) degenerated by uniform vertex noise of ±0.4 mean edge lengths and 30 faces collapsed onto their centroids, then restored by minimizing W_def = α W_mem + η W_bnd alone (α = 1; only η/α matters), first with η = 1e-5, then from there with η = 1e-3 (L-BFGS, at most 4000 iterations each). Edge error: |l/l̂ − 1| over all edges; collapsed: faces below 1e-3 of their reference area. A rigid motion of the reference scores 0 on every column.\n\n| state | membrane W_mem | bending W_bnd | edge error mean | edge error max | collapsed faces | L-BFGS iterations | render |\n|---|---:|---:|---:|---:|---:|---:|---|",
        mesh.n_vertices()
    );
    let row = |md: &mut String, name: &str, x: &[f64], its: usize, tag: &str| -> R<()> {
        let (mean, max, col) = edge_stats(&mesh, x);
        let f = render(&format!("fig4.5_{tag}"), &mesh, x, View::Front)?;
        let _ = writeln!(
            md,
            "| {name} | {:.4e} | {:.4e} | {mean:.4} | {max:.4} | {col} | {its} | {} |",
            r.membrane(&m, x, None),
            r.bending(Bending::Cosine, x, None, None),
            link(f)
        );
        Ok(())
    };
    row(&mut md, "degenerated", &x, 0, "degenerated")?;
    let rep = relax(&r, &mut x, 1.0, 1e-5, &o);
    row(&mut md, "after η = 1e-5", &x, rep.iterations, "eta1e-5")?;
    let rep = relax(&r, &mut x, 1.0, 1e-3, &o);
    row(&mut md, "then η = 1e-3", &x, rep.iterations, "eta1e-3")?;
    row(
        &mut md,
        "reference",
        &flatten(mesh.vertices()),
        0,
        "reference",
    )?;
    Ok(md)
}

fn fig4_8() -> R<String> {
    let mut md = String::from(
        "## fig4.8: a flat rectangle mapped onto the unit square, increasing η (thesis §4.3.2)\n\n",
    );
    let rect = fixtures::rectangle(2.0, 1.0, 24, 12);
    let square = fixtures::rectangle(1.0, 1.0, 12, 12);
    let mut rng = SmallRng::seed_from_u64(48);
    // Y starts as the source plus at most 1 % noise in z, centred on the square.
    let v12: Vec<[f64; 3]> = rect
        .vertices()
        .iter()
        .map(|p| [p[0] - 0.5, p[1], 0.01 * (2.0 * rng.random::<f64>() - 1.0)])
        .collect();
    let proj = noniso_project::ProjectionTarget::new(
        noniso_project::EmbeddedMesh::from_trimesh(&square).map_err(s)?,
        &noniso_project::ProjectOptions::default(),
    );
    let q: Vec<f64> = v12.iter().flatten().copied().collect();
    let p12 = PreciseMap {
        points: proj.project(&q).map_err(s)?.points,
    };
    let _ = writeln!(
        md,
        "The rectangle [0, 2] × [0, 1] ({} vertices) and the unit square ({} vertices), both flat; the injective model (4.4), α = 10, constant β, 100 outer iterations, the literal domains (the partial variant's scaling, no unit-area normalization). Y starts as the rectangle shifted onto the square plus at most 1 % noise in z. z extent: out-of-plane buckling; x extent: 2 is no compression, 1 is the square; fit: ‖P12 V2 − Y‖² in the lumped norm. Renders look along an oblique direction with z exaggerated 5×.\n\n| β | η | z extent | x extent | membrane | bending | fit | render |\n|---:|---:|---:|---:|---:|---:|---:|---|",
        rect.n_vertices(),
        square.n_vertices()
    );
    for beta in [1.0, 100.0] {
        for eta in [1e-4, 1e-2, 1.0, 1e2, 1e4] {
            let mut opts = ElasticOptions::default()
                .with_model(Model::Injective)
                .with_eta(eta)
                .with_beta(BetaSchedule::Fixed(beta))
                .with_iterations(100);
            opts.alpha = 10.0;
            opts.partial = true;
            let r = ElasticSolver::new(
                ElasticProblem {
                    mesh1: &rect,
                    mesh2: &square,
                },
                &opts,
            )
            .map_err(s)?
            .run(
                &ElasticStart {
                    p12: p12.clone(),
                    p21: None,
                    v12: Some(v12.clone()),
                    v21: None,
                },
                &mut |_| {},
            )
            .map_err(s)?;
            let ext = |d: usize| {
                let (lo, hi) = r
                    .v12
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[d]), b.max(p[d])));
                hi - lo
            };
            let last = r.info.history.last().ok_or("no iterations")?;
            let shown: Vec<f64> = r
                .v12
                .iter()
                .flat_map(|p| [p[0], p[1], 5.0 * p[2]])
                .collect();
            let f = render(
                &format!("fig4.8_beta{beta}_eta{eta:e}"),
                &rect,
                &shown,
                View::Custom {
                    yaw: 20.0,
                    pitch: -60.0,
                },
            )?;
            let _ = writeln!(
                md,
                "| {beta} | {eta:e} | {:.4} | {:.4} | {:.4e} | {:.4e} | {:.3e} | {} |",
                ext(2),
                ext(0),
                last.forward.membrane,
                last.forward.bending,
                last.forward.fit,
                link(f)
            );
        }
    }
    md += "\nSmall η keeps the shell near isometric: it covers the square by buckling out of the plane (x extent near 1, z extent large). Large η forbids bending: the shell stays flat and is compressed in the plane instead, as far as β pays for it (x extent between 1 and 2). Cosine bending is quartic in θ about a flat reference, so the transition needs η well above the paper's values for curved shapes.\n";
    Ok(md)
}
