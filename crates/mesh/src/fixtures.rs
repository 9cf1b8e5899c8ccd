//! Generated meshes with analytic ground truth, used by tests across the workspace and written
//! to `fixtures/` by `cargo xtask fixtures`: icosphere, UV sphere, ellipsoid, torus, flat disk,
//! Enneper patch, helix tube (spring), bumpy sphere, and non-isometric pairs with exact ground
//! truth and independent tessellations.

use std::collections::HashMap;
use std::f64::consts::PI;

use crate::map::{PreciseMap, SurfacePoint};
use crate::trimesh::TriMesh;

fn normalize(p: [f64; 3]) -> [f64; 3] {
    let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    [p[0] / l, p[1] / l, p[2] / l]
}

/// Unit icosphere: the icosahedron subdivided `subdivisions` times (each time every triangle
/// into four), vertices projected to the unit sphere. 12 + 10·(4^s − 1) vertices.
pub fn icosphere(subdivisions: u32) -> TriMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<[f64; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|&p| normalize(p))
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, v: &mut Vec<[f64; 3]>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mid.entry(key).or_insert_with(|| {
                let (pa, pb) = (v[a as usize], v[b as usize]);
                v.push(normalize([
                    (pa[0] + pb[0]) / 2.0,
                    (pa[1] + pb[1]) / 2.0,
                    (pa[2] + pb[2]) / 2.0,
                ]));
                (v.len() - 1) as u32
            })
        };
        let mut nf = Vec::with_capacity(f.len() * 4);
        for &[a, b, c] in &f {
            let ab = midpoint(a, b, &mut v);
            let bc = midpoint(b, c, &mut v);
            let ca = midpoint(c, a, &mut v);
            nf.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = nf;
    }
    TriMesh::from_parts(v, f)
}

/// Unit UV (latitude–longitude) sphere with `n_lat` bands and `n_lon` segments, poles as single
/// vertices. A tessellation unrelated to the icosphere's.
pub fn uv_sphere(n_lat: usize, n_lon: usize) -> TriMesh {
    assert!(
        n_lat >= 2 && n_lon >= 3,
        "uv_sphere needs n_lat >= 2, n_lon >= 3"
    );
    let mut v = vec![[0.0, 0.0, 1.0]];
    for i in 1..n_lat {
        let th = PI * i as f64 / n_lat as f64;
        for j in 0..n_lon {
            // Offset alternate rings by half a segment for better-shaped triangles.
            let ph = 2.0 * PI * (j as f64 + 0.5 * (i % 2) as f64) / n_lon as f64;
            v.push([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
        }
    }
    v.push([0.0, 0.0, -1.0]);
    let ring = |i: usize, j: usize| (1 + (i - 1) * n_lon + j % n_lon) as u32;
    let south = (v.len() - 1) as u32;
    let mut f = Vec::new();
    for j in 0..n_lon {
        f.push([0, ring(1, j), ring(1, j + 1)]);
    }
    for i in 1..n_lat - 1 {
        for j in 0..n_lon {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            if i % 2 == 1 {
                f.push([a, c, d]);
                f.push([a, d, b]);
            } else {
                f.push([a, c, b]);
                f.push([b, c, d]);
            }
        }
    }
    for j in 0..n_lon {
        f.push([ring(n_lat - 1, j), south, ring(n_lat - 1, j + 1)]);
    }
    TriMesh::from_parts(v, f)
}

/// Ellipsoid with semi-axes (a, b, c): an icosphere scaled per axis.
pub fn ellipsoid(subdivisions: u32, axes: [f64; 3]) -> TriMesh {
    let s = icosphere(subdivisions);
    let v = s
        .vertices()
        .iter()
        .map(|p| [p[0] * axes[0], p[1] * axes[1], p[2] * axes[2]])
        .collect();
    TriMesh::from_parts(v, s.faces().to_vec())
}

/// Torus with major radius `r_major`, minor radius `r_minor`, `n_u × n_v` quads split in two.
pub fn torus(r_major: f64, r_minor: f64, n_u: usize, n_v: usize) -> TriMesh {
    let mut v = Vec::with_capacity(n_u * n_v);
    for i in 0..n_u {
        let u = 2.0 * PI * i as f64 / n_u as f64;
        for j in 0..n_v {
            let w = 2.0 * PI * j as f64 / n_v as f64;
            let r = r_major + r_minor * w.cos();
            v.push([r * u.cos(), r * u.sin(), r_minor * w.sin()]);
        }
    }
    let id = |i: usize, j: usize| ((i % n_u) * n_v + j % n_v) as u32;
    let mut f = Vec::with_capacity(2 * n_u * n_v);
    for i in 0..n_u {
        for j in 0..n_v {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    TriMesh::from_parts(v, f)
}

/// Flat unit disk in the z = 0 plane: `rings` concentric rings, ring k has 6k vertices.
pub fn flat_disk(rings: usize) -> TriMesh {
    let (v, f) = disk_param(rings);
    TriMesh::from_parts(v.iter().map(|p| [p[0], p[1], 0.0]).collect(), f)
}

/// Flat rectangle [0, w] × [0, h] in the z = 0 plane, an `nx` × `ny` grid of cells, each cut
/// into two triangles along alternating diagonals (no preferred shear direction), normals +z.
pub fn rectangle(w: f64, h: f64, nx: usize, ny: usize) -> TriMesh {
    assert!(nx >= 1 && ny >= 1, "rectangle needs at least one cell");
    let mut v = Vec::with_capacity((nx + 1) * (ny + 1));
    for j in 0..=ny {
        for i in 0..=nx {
            v.push([w * i as f64 / nx as f64, h * j as f64 / ny as f64, 0.0]);
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut f = Vec::with_capacity(2 * nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                f.push([a, b, c]);
                f.push([a, c, d]);
            } else {
                f.push([a, b, d]);
                f.push([b, c, d]);
            }
        }
    }
    TriMesh::from_parts(v, f)
}

/// Planar disk parameter domain: positions in the unit disk and faces.
fn disk_param(rings: usize) -> (Vec<[f64; 2]>, Vec<[u32; 3]>) {
    assert!(rings >= 1, "disk needs at least one ring");
    let mut v = vec![[0.0, 0.0]];
    let mut start = vec![0usize];
    for k in 1..=rings {
        start.push(v.len());
        let r = k as f64 / rings as f64;
        for j in 0..6 * k {
            let a = 2.0 * PI * j as f64 / (6 * k) as f64;
            v.push([r * a.cos(), r * a.sin()]);
        }
    }
    let mut f = Vec::new();
    for k in 1..=rings {
        let n_out = 6 * k;
        let n_in = if k == 1 { 1 } else { 6 * (k - 1) };
        let out = |j: usize| (start[k] + j % n_out) as u32;
        let inn = |j: usize| {
            if k == 1 {
                0
            } else {
                (start[k - 1] + j % n_in) as u32
            }
        };
        // Walk both rings by angle, emitting triangles (a merge of two sorted sequences).
        let (mut i, mut o) = (0usize, 0usize);
        while i < n_in || o < n_out {
            let ang_o = (o as f64 + 1.0) / n_out as f64;
            let ang_i = (i as f64 + 1.0) / n_in as f64;
            if k == 1 || (o < n_out && (i >= n_in || ang_o <= ang_i)) {
                f.push([inn(i), out(o), out(o + 1)]);
                o += 1;
                if k == 1 && o == n_out {
                    break;
                }
            } else {
                f.push([inn(i), out(o), inn(i + 1)]);
                i += 1;
            }
        }
    }
    (v, f)
}

/// Enneper minimal surface patch over the parameter disk of radius `radius` (≤ 1 keeps it
/// embedded): x = u − u³/3 + uv², y = v − v³/3 + vu², z = u² − v².
pub fn enneper(rings: usize, radius: f64) -> TriMesh {
    let (p, f) = disk_param(rings);
    let v = p
        .iter()
        .map(|q| {
            let (u, w) = (q[0] * radius, q[1] * radius);
            [
                u - u * u * u / 3.0 + u * w * w,
                w - w * w * w / 3.0 + w * u * u,
                u * u - w * w,
            ]
        })
        .collect();
    TriMesh::from_parts(v, f)
}

/// Helix tube ("spring"): a tube of radius `r_tube` around a helix of radius `r_helix`, pitch
/// `pitch` per turn, `turns` turns, open at both ends.
pub fn helix_tube(
    turns: f64,
    r_helix: f64,
    pitch: f64,
    r_tube: f64,
    n_along: usize,
    n_around: usize,
) -> TriMesh {
    let mut v = Vec::with_capacity((n_along + 1) * n_around);
    let c = pitch / (2.0 * PI);
    let speed = (r_helix * r_helix + c * c).sqrt();
    for i in 0..=n_along {
        let t = 2.0 * PI * turns * i as f64 / n_along as f64;
        let p = [r_helix * t.cos(), r_helix * t.sin(), c * t];
        let tan = [
            -r_helix * t.sin() / speed,
            r_helix * t.cos() / speed,
            c / speed,
        ];
        let nrm = [-t.cos(), -t.sin(), 0.0];
        let bin = [
            tan[1] * nrm[2] - tan[2] * nrm[1],
            tan[2] * nrm[0] - tan[0] * nrm[2],
            tan[0] * nrm[1] - tan[1] * nrm[0],
        ];
        for j in 0..n_around {
            let a = 2.0 * PI * j as f64 / n_around as f64;
            let (ca, sa) = (a.cos(), a.sin());
            v.push([
                p[0] + r_tube * (ca * nrm[0] + sa * bin[0]),
                p[1] + r_tube * (ca * nrm[1] + sa * bin[1]),
                p[2] + r_tube * (ca * nrm[2] + sa * bin[2]),
            ]);
        }
    }
    let id = |i: usize, j: usize| (i * n_around + j % n_around) as u32;
    let mut f = Vec::new();
    for i in 0..n_along {
        for j in 0..n_around {
            f.push([id(i, j), id(i, j + 1), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i + 1, j)]);
        }
    }
    TriMesh::from_parts(v, f)
}

/// Bumpy sphere: icosphere with radius 1 + `amplitude`·Y(θ, φ) for a smooth low-frequency
/// pattern (sin 3θ cos 4φ).
pub fn bumpy_sphere(subdivisions: u32, amplitude: f64) -> TriMesh {
    let s = icosphere(subdivisions);
    let v = s
        .vertices()
        .iter()
        .map(|p| {
            let th = p[2].clamp(-1.0, 1.0).acos();
            let ph = p[1].atan2(p[0]);
            let r = 1.0 + amplitude * (3.0 * th).sin() * (4.0 * ph).cos();
            [p[0] * r, p[1] * r, p[2] * r]
        })
        .collect();
    TriMesh::from_parts(v, s.faces().to_vec())
}

/// A pair of meshes with exact ground truth from source to target.
#[derive(Debug, Clone)]
pub struct FixturePair {
    /// Short name (used for file names).
    pub name: &'static str,
    /// Source mesh M1.
    pub source: TriMesh,
    /// Target mesh M2 (tessellated independently of M1).
    pub target: TriMesh,
    /// Ground-truth precise map M1 → M2.
    pub ground_truth: PreciseMap,
}

/// The analytic non-isometric deformation of the unit sphere used by [`sphere_pair`]: an
/// ellipsoidal stretch (1.5, 1.0, 0.75) times a radial bulge 1 + 0.35·exp(−|x − p|²/0.5) around
/// p = (0, 0.6, 0.8).
pub fn bulge_map(x: [f64; 3]) -> [f64; 3] {
    let p = [0.0, 0.6, 0.8];
    let d2 = (x[0] - p[0]).powi(2) + (x[1] - p[1]).powi(2) + (x[2] - p[2]).powi(2);
    let r = 1.0 + 0.35 * (-d2 / 0.5).exp();
    [1.5 * x[0] * r, 1.0 * x[1] * r, 0.75 * x[2] * r]
}

/// Non-isometric sphere pair: source = icosphere(`subdivisions`); target = a UV sphere
/// (`n_lat` × `n_lon`) deformed by [`bulge_map`]. The ground truth maps a source vertex x to the
/// point where the ray from the origin through x meets the (undeformed) UV sphere polyhedron,
/// carried to the target by the same face and barycentric coordinates. This is exact for the
/// piecewise-linear interpolant of the analytic map on the target's tessellation.
pub fn sphere_pair(subdivisions: u32, n_lat: usize, n_lon: usize) -> FixturePair {
    let source = icosphere(subdivisions);
    let uv = uv_sphere(n_lat, n_lon);
    let target = TriMesh::from_parts(
        uv.vertices().iter().map(|&p| bulge_map(p)).collect(),
        uv.faces().to_vec(),
    );
    let points = source
        .vertices()
        .iter()
        .map(|&x| radial_locate(&uv, x))
        .collect();
    FixturePair {
        name: "sphere_bulge",
        source,
        target,
        ground_truth: PreciseMap { points },
    }
}

/// The "blob" of [`asymmetric_pair`]: the unit sphere with four bumps of different heights and
/// widths at positions related by no rotation or reflection, r(x) = 1 + Σ a_i exp(−|x − c_i|² /
/// w_i), stretched to the ellipsoid axes (1.8, 1, 0.7) so that its low Laplace–Beltrami
/// eigenvalues are simple: the shape has no intrinsic symmetry.
pub fn blob_map(x: [f64; 3]) -> [f64; 3] {
    const BUMPS: [([f64; 3], f64, f64); 4] = [
        ([0.0, 0.0, 1.0], 0.55, 0.25),
        ([0.94, 0.0, -0.34], 0.3, 0.15),
        ([-0.47, 0.82, -0.34], 0.18, 0.35),
        ([-0.2, -0.6, 0.77], 0.4, 0.08),
    ];
    let r = 1.0
        + BUMPS
            .iter()
            .map(|(c, a, w)| {
                let d2 = (x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2) + (x[2] - c[2]).powi(2);
                a * (-d2 / w).exp()
            })
            .sum::<f64>();
    [1.8 * x[0] * r, x[1] * r, 0.7 * x[2] * r]
}

/// Non-isometric pair without intrinsic symmetries: source = icosphere(`subdivisions`)
/// deformed by [`blob_map`]; target = a UV sphere (`n_lat` × `n_lon`) deformed by the same blob
/// and then stretched by (1.2, 1.0, 0.85) (a mild non-isometry). Ground truth as in
/// [`sphere_pair`] (radial location on the undeformed UV sphere), exact for the
/// piecewise-linear interpolant of the analytic map. A descriptor-only initialization has one
/// right answer here (the bumps tell every part apart), unlike on the symmetric spheres.
pub fn asymmetric_pair(subdivisions: u32, n_lat: usize, n_lon: usize) -> FixturePair {
    let ico = icosphere(subdivisions);
    let uv = uv_sphere(n_lat, n_lon);
    let source = TriMesh::from_parts(
        ico.vertices().iter().map(|&p| blob_map(p)).collect(),
        ico.faces().to_vec(),
    );
    let target = TriMesh::from_parts(
        uv.vertices()
            .iter()
            .map(|&p| {
                let q = blob_map(p);
                [1.2 * q[0], q[1], 0.85 * q[2]]
            })
            .collect(),
        uv.faces().to_vec(),
    );
    let points = ico
        .vertices()
        .iter()
        .map(|&x| radial_locate(&uv, x))
        .collect();
    FixturePair {
        name: "asymmetric_blob",
        source,
        target,
        ground_truth: PreciseMap { points },
    }
}

/// Isometric pair with different tessellations (the same ellipsoid twice): source =
/// icosphere(`subdivisions`) scaled by `axes`, target = UV sphere (`n_lat` × `n_lon`) scaled by
/// `axes`. Ground truth by radial location on the unit spheres (exact, since the scaling is
/// linear). Used for tessellation-invariance checks (thesis Fig. 2.11).
pub fn ellipsoid_pair(
    subdivisions: u32,
    n_lat: usize,
    n_lon: usize,
    axes: [f64; 3],
) -> FixturePair {
    let ico = icosphere(subdivisions);
    let uv = uv_sphere(n_lat, n_lon);
    let scale = |m: &TriMesh| {
        TriMesh::from_parts(
            m.vertices()
                .iter()
                .map(|p| [p[0] * axes[0], p[1] * axes[1], p[2] * axes[2]])
                .collect(),
            m.faces().to_vec(),
        )
    };
    let points = ico
        .vertices()
        .iter()
        .map(|&x| radial_locate(&uv, x))
        .collect();
    FixturePair {
        name: "ellipsoid_retess",
        source: scale(&ico),
        target: scale(&uv),
        ground_truth: PreciseMap { points },
    }
}

/// The analytic deformation of the flat disk used by [`disk_pair`]: anisotropic stretch and a
/// bend, (u, v) ↦ (1.6 u, v, 0.5 (u² − 0.5 v²) + 0.2 v).
pub fn disk_bend_map(u: f64, v: f64) -> [f64; 3] {
    [1.6 * u, v, 0.5 * (u * u - 0.5 * v * v) + 0.2 * v]
}

/// Non-isometric disk pair with boundary: source = flat disk with `rings_src` rings rotated by
/// an irrational angle and shrunk to fit inside the target's polygon; target = flat disk with `rings_tgt` rings deformed by
/// [`disk_bend_map`]. Ground truth by point location in the target's parameter domain.
pub fn disk_pair(rings_src: usize, rings_tgt: usize) -> FixturePair {
    let (ps, fs) = disk_param(rings_src);
    let rot = 0.3718_f64;
    // Shrink to the inradius of the target's outer polygon so every source vertex lies inside
    // the target's parameter domain (the ground truth is then exact everywhere).
    let shrink = (PI / (6 * rings_tgt) as f64).cos() * (1.0 - 1e-9);
    let ps: Vec<[f64; 2]> = ps
        .iter()
        .map(|p| {
            [
                shrink * (p[0] * rot.cos() - p[1] * rot.sin()),
                shrink * (p[0] * rot.sin() + p[1] * rot.cos()),
            ]
        })
        .collect();
    let (pt, ft) = disk_param(rings_tgt);
    let source = TriMesh::from_parts(ps.iter().map(|p| [p[0], p[1], 0.0]).collect(), fs);
    let target = TriMesh::from_parts(
        pt.iter().map(|p| disk_bend_map(p[0], p[1])).collect(),
        ft.clone(),
    );
    let points = ps.iter().map(|&q| planar_locate(&pt, &ft, q)).collect();
    FixturePair {
        name: "disk_bend",
        source,
        target,
        ground_truth: PreciseMap { points },
    }
}

/// Face and barycentric coordinates where the ray from the origin along `x` meets `mesh`
/// (a star-shaped closed mesh around the origin).
fn radial_locate(mesh: &TriMesh, x: [f64; 3]) -> SurfacePoint {
    let v = mesh.vertices();
    let mut best = (f64::NEG_INFINITY, SurfacePoint::new(0, [1.0, 0.0, 0.0]));
    for (fi, t) in mesh.faces().iter().enumerate() {
        let (a, b, c) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
        // Solve s·x = a + β(b − a) + γ(c − a) (Cramer's rule).
        let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let m = |p: [f64; 3], q: [f64; 3], r: [f64; 3]| {
            p[0] * (q[1] * r[2] - q[2] * r[1]) - p[1] * (q[0] * r[2] - q[2] * r[0])
                + p[2] * (q[0] * r[1] - q[1] * r[0])
        };
        let neg_e1 = [-e1[0], -e1[1], -e1[2]];
        let neg_e2 = [-e2[0], -e2[1], -e2[2]];
        let det = m(x, neg_e1, neg_e2);
        if det.abs() < 1e-300 {
            continue;
        }
        let s = m(a, neg_e1, neg_e2) / det;
        let beta = m(x, a, neg_e2) / det;
        let gamma = m(x, neg_e1, a) / det;
        if s <= 0.0 {
            continue;
        }
        let alpha = 1.0 - beta - gamma;
        let worst = alpha.min(beta).min(gamma);
        if worst > best.0 {
            best = (worst, SurfacePoint::new(fi as u32, [alpha, beta, gamma]));
        }
        if worst >= 0.0 {
            break;
        }
    }
    clamp_bary(best.1)
}

fn planar_locate(p: &[[f64; 2]], f: &[[u32; 3]], q: [f64; 2]) -> SurfacePoint {
    let mut best = (f64::NEG_INFINITY, SurfacePoint::new(0, [1.0, 0.0, 0.0]));
    for (fi, t) in f.iter().enumerate() {
        let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
        let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
        let beta = ((q[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (q[1] - a[1])) / det;
        let gamma = ((b[0] - a[0]) * (q[1] - a[1]) - (q[0] - a[0]) * (b[1] - a[1])) / det;
        let alpha = 1.0 - beta - gamma;
        let worst = alpha.min(beta).min(gamma);
        if worst > best.0 {
            best = (worst, SurfacePoint::new(fi as u32, [alpha, beta, gamma]));
        }
    }
    clamp_bary(best.1)
}

fn clamp_bary(mut p: SurfacePoint) -> SurfacePoint {
    for w in &mut p.bary {
        *w = w.max(0.0);
    }
    let s: f64 = p.bary.iter().sum();
    for w in &mut p.bary {
        *w /= s;
    }
    p
}

/// Every single-mesh fixture with its name, as written to `fixtures/`.
pub fn all_meshes() -> Vec<(&'static str, TriMesh)> {
    vec![
        ("icosphere3", icosphere(3)),
        ("uv_sphere", uv_sphere(16, 32)),
        ("ellipsoid", ellipsoid(3, [1.5, 1.0, 0.6])),
        ("torus", torus(1.0, 0.35, 48, 20)),
        ("flat_disk", flat_disk(10)),
        ("enneper", enneper(10, 0.9)),
        ("helix_tube", helix_tube(2.5, 1.0, 0.8, 0.2, 120, 12)),
        ("bumpy_sphere", bumpy_sphere(3, 0.12)),
    ]
}

/// Every fixture pair, as written to `fixtures/`.
pub fn all_pairs() -> Vec<FixturePair> {
    vec![sphere_pair(3, 14, 28), disk_pair(9, 12)]
}

/// Writes every fixture into `dir` (created if needed): `<name>.off` for single meshes and, per
/// pair, `<pair>_source.off`, `<pair>_target.off`, `<pair>_gt.precise` (precise-map format)
/// and `<pair>_gt.vmap` (nearest-corner vertex map, 0-based). Returns the written paths.
pub fn write_all(dir: &std::path::Path) -> crate::Result<Vec<std::path::PathBuf>> {
    use crate::io::{maps, write_mesh};
    std::fs::create_dir_all(dir).map_err(|e| crate::MeshError::Io {
        path: dir.to_path_buf(),
        source: e,
    })?;
    let mut out = Vec::new();
    for (name, m) in all_meshes() {
        let p = dir.join(format!("{name}.off"));
        write_mesh(&m, &p)?;
        out.push(p);
    }
    for pair in all_pairs() {
        let ps = dir.join(format!("{}_source.off", pair.name));
        let pt = dir.join(format!("{}_target.off", pair.name));
        let pg = dir.join(format!("{}_gt.precise", pair.name));
        let pv = dir.join(format!("{}_gt.vmap", pair.name));
        write_mesh(&pair.source, &ps)?;
        write_mesh(&pair.target, &pt)?;
        maps::write_precise_map(&pg, &pair.ground_truth, &pair.target)?;
        maps::write_vertex_map(&pv, &pair.ground_truth.to_vertex_map(&pair.target), false)?;
        out.extend([ps, pt, pg, pv]);
    }
    Ok(out)
}

/// A map near `map` for robustness tests and reproductions: each image moved to its nearest
/// target vertex, then `rings` steps of a random walk along target edges (seeded), as a corner
/// point of a face of the vertex reached.
pub fn ring_noise(map: &PreciseMap, target: &TriMesh, rings: usize, seed: u64) -> PreciseMap {
    use rand::rngs::SmallRng;
    use rand::{Rng, SeedableRng};
    let mut rng = SmallRng::seed_from_u64(seed);
    let nb = target.vertex_neighbors();
    let vf = target.vertex_faces();
    PreciseMap {
        points: map
            .points
            .iter()
            .map(|p| {
                let mut v = p.nearest_corner_vertex(target);
                for _ in 0..rings {
                    let n = nb.of(v as usize);
                    v = n[rng.random_range(0..n.len())];
                }
                let f = vf.of(v as usize)[0];
                let c = target.faces()[f as usize]
                    .iter()
                    .position(|&x| x == v)
                    .expect("a face of v contains v");
                crate::map::SurfacePoint::at_corner(f, c)
            })
            .collect(),
    }
}
