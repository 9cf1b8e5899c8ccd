//! Test fixtures: regular grids with exact correspondences.
#![allow(dead_code)]

use noniso_mesh::{SurfacePoint, TriMesh, VertexMap};

/// An n × m grid of the rectangle [0, w] × [0, h] (vertex (i, j) has index j (n + 1) + i).
pub fn grid(n: usize, m: usize, w: f64, h: f64) -> TriMesh {
    let mut v = Vec::new();
    for j in 0..=m {
        for i in 0..=n {
            v.push([w * i as f64 / n as f64, h * j as f64 / m as f64, 0.0]);
        }
    }
    let mut f = Vec::new();
    for j in 0..m {
        for i in 0..n {
            let id = |a: usize, b: usize| (b * (n + 1) + a) as u32;
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    TriMesh::new(v, f).unwrap()
}

pub fn vid(n: usize, i: usize, j: usize) -> u32 {
    (j * (n + 1) + i) as u32
}

pub fn identity(m: &TriMesh) -> VertexMap {
    VertexMap {
        targets: (0..m.n_vertices() as u32).collect(),
    }
}

/// The vertex map (i, j) -> (n - i, j) of an n × m grid.
pub fn mirror(n: usize, m: usize) -> VertexMap {
    let mut t = Vec::new();
    for j in 0..=m {
        for i in 0..=n {
            t.push(vid(n, n - i, j));
        }
    }
    VertexMap { targets: t }
}

/// A surface point on the segment between vertices a and b (weight `t` on b).
pub fn edge_point(mesh: &TriMesh, a: u32, b: u32, t: f64) -> SurfacePoint {
    for (f, tri) in mesh.faces().iter().enumerate() {
        if let (Some(ca), Some(cb)) = (
            tri.iter().position(|&x| x == a),
            tri.iter().position(|&x| x == b),
        ) {
            let mut bary = [0.0; 3];
            bary[ca] = 1.0 - t;
            bary[cb] = t;
            return SurfacePoint::new(f as u32, bary);
        }
    }
    panic!("no face with edge {a}-{b}");
}
