//! Per-element geometric quantities: face areas and normals, corner angles, cotangent weights,
//! vertex normals, mean curvature (cotangent formula, Meyer et al. 2003) and Gaussian curvature
//! (angle defect).

use std::f64::consts::PI;

use crate::trimesh::TriMesh;

/// a − b.
#[inline]
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
/// a · b.
#[inline]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// a × b.
#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// |a|.
#[inline]
pub fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
/// a / |a| (a itself when it is zero).
#[inline]
pub fn normalize(a: [f64; 3]) -> [f64; 3] {
    let l = norm(a);
    if l > 0.0 { a.map(|x| x / l) } else { a }
}

/// Area of the triangle (a, b, c).
#[inline]
pub fn triangle_area(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    0.5 * norm(cross(sub(b, a), sub(c, a)))
}

pub(crate) fn compute_face_areas(mesh: &TriMesh) -> Vec<f64> {
    let v = mesh.vertices();
    mesh.faces()
        .iter()
        .map(|t| triangle_area(v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]))
        .collect()
}

/// Corner positions of face `f`.
#[inline]
pub fn face_corners(mesh: &TriMesh, f: usize) -> [[f64; 3]; 3] {
    let t = mesh.faces()[f];
    let v = mesh.vertices();
    [v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]]
}

/// Unit normal of each face (counter-clockwise orientation).
pub fn face_normals(mesh: &TriMesh) -> Vec<[f64; 3]> {
    (0..mesh.n_faces())
        .map(|f| {
            let [a, b, c] = face_corners(mesh, f);
            let n = cross(sub(b, a), sub(c, a));
            let l = norm(n);
            [n[0] / l, n[1] / l, n[2] / l]
        })
        .collect()
}

/// Interior angle at each corner of each face.
pub fn corner_angles(mesh: &TriMesh) -> Vec<[f64; 3]> {
    (0..mesh.n_faces())
        .map(|f| {
            let p = face_corners(mesh, f);
            let mut ang = [0.0; 3];
            for c in 0..3 {
                let e1 = sub(p[(c + 1) % 3], p[c]);
                let e2 = sub(p[(c + 2) % 3], p[c]);
                ang[c] = norm(cross(e1, e2)).atan2(dot(e1, e2));
            }
            ang
        })
        .collect()
}

/// Cotangent of the angle at each corner of each face.
pub fn corner_cotangents(mesh: &TriMesh) -> Vec<[f64; 3]> {
    (0..mesh.n_faces())
        .map(|f| {
            let p = face_corners(mesh, f);
            let mut ct = [0.0; 3];
            for c in 0..3 {
                let e1 = sub(p[(c + 1) % 3], p[c]);
                let e2 = sub(p[(c + 2) % 3], p[c]);
                ct[c] = dot(e1, e2) / norm(cross(e1, e2));
            }
            ct
        })
        .collect()
}

/// Cotangent weight of each edge (indexed as `topology().edges`): w_ij = (cot α + cot β) / 2,
/// one term per incident face.
pub fn edge_cotan_weights(mesh: &TriMesh) -> Vec<f64> {
    let topo = mesh.topology();
    let cots = corner_cotangents(mesh);
    let mut w = vec![0.0; topo.n_edges()];
    for (f, fe) in topo.face_edges.iter().enumerate() {
        for c in 0..3 {
            w[fe[c] as usize] += 0.5 * cots[f][c];
        }
    }
    w
}

/// Unit vertex normals, weighted by incident corner angles.
pub fn vertex_normals(mesh: &TriMesh) -> Vec<[f64; 3]> {
    let fnor = face_normals(mesh);
    let ang = corner_angles(mesh);
    let mut n = vec![[0.0; 3]; mesh.n_vertices()];
    for (f, t) in mesh.faces().iter().enumerate() {
        for c in 0..3 {
            for d in 0..3 {
                n[t[c] as usize][d] += ang[f][c] * fnor[f][d];
            }
        }
    }
    for x in &mut n {
        let l = norm(*x);
        if l > 0.0 {
            *x = [x[0] / l, x[1] / l, x[2] / l];
        }
    }
    n
}

/// Integrated Gaussian curvature (angle defect) per vertex: 2π − Σθ for interior vertices and
/// π − Σθ for boundary vertices, so that Σ_v K_v = 2πχ (Gauss–Bonnet).
pub fn vertex_angle_defects(mesh: &TriMesh) -> Vec<f64> {
    let ang = corner_angles(mesh);
    let mut k = vec![2.0 * PI; mesh.n_vertices()];
    for lp in mesh.boundary_loops() {
        for &v in lp {
            k[v as usize] = PI;
        }
    }
    for (f, t) in mesh.faces().iter().enumerate() {
        for c in 0..3 {
            k[t[c] as usize] -= ang[f][c];
        }
    }
    k
}

/// Pointwise Gaussian curvature: angle defect divided by the lumped vertex area.
pub fn vertex_gaussian_curvature(mesh: &TriMesh) -> Vec<f64> {
    vertex_angle_defects(mesh)
        .iter()
        .zip(mesh.vertex_dual_areas())
        .map(|(k, a)| k / a)
        .collect()
}

/// Signed pointwise mean curvature H = ⟨(W X)_i / A_i, n_i⟩ / 2 (cotangent formula), positive on
/// a sphere with outward normals (H = 1/r there).
pub fn vertex_mean_curvature(mesh: &TriMesh) -> Vec<f64> {
    let topo = mesh.topology();
    let w = edge_cotan_weights(mesh);
    let v = mesh.vertices();
    let mut lx = vec![[0.0; 3]; mesh.n_vertices()];
    for (e, &[a, b]) in topo.edges.iter().enumerate() {
        let d = sub(v[a as usize], v[b as usize]);
        for k in 0..3 {
            lx[a as usize][k] += w[e] * d[k];
            lx[b as usize][k] -= w[e] * d[k];
        }
    }
    let n = vertex_normals(mesh);
    let a = mesh.vertex_dual_areas();
    (0..mesh.n_vertices())
        .map(|i| 0.5 * dot(lx[i], n[i]) / a[i])
        .collect()
}
