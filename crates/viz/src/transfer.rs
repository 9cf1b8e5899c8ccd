//! Texture and normal transfer through a map (thesis §4.5.1): texture coordinates of the target
//! by projection on the plane of its two largest principal axes, pulled back to the source by
//! the map (P12 applied to the coordinates), and side-by-side renders target | source.

use std::path::Path;

use noniso_mesh::geometry::vertex_normals;
use noniso_mesh::{PreciseMap, TriMesh, VertexMap};

use crate::error::Result;
use crate::image::Image;
use crate::raster::{RenderOptions, Shading, render};
use crate::texture::Checkerboard;
use noniso_mesh::geometry::{dot, normalize, sub};

/// A map from a source mesh M1 to a target mesh M2 through which per-vertex attributes of the
/// target are pulled back to the source: f1 = P12 f2.
pub trait PullBack {
    /// Checks that the map fits the two meshes.
    fn check(&self, source: &TriMesh, target: &TriMesh) -> Result<()>;
    /// Pulls back a per-vertex attribute with `N` components (unchecked lengths: call
    /// [`PullBack::check`] first).
    fn pull_back_attr<const N: usize>(&self, target: &TriMesh, field: &[[f64; N]])
    -> Vec<[f64; N]>;
}

impl PullBack for VertexMap {
    fn check(&self, source: &TriMesh, target: &TriMesh) -> Result<()> {
        Ok(self.validate(source, target)?)
    }
    fn pull_back_attr<const N: usize>(
        &self,
        _target: &TriMesh,
        field: &[[f64; N]],
    ) -> Vec<[f64; N]> {
        self.targets.iter().map(|&t| field[t as usize]).collect()
    }
}

impl PullBack for PreciseMap {
    fn check(&self, source: &TriMesh, target: &TriMesh) -> Result<()> {
        Ok(self.validate(source, target)?)
    }
    fn pull_back_attr<const N: usize>(
        &self,
        target: &TriMesh,
        field: &[[f64; N]],
    ) -> Vec<[f64; N]> {
        self.points
            .iter()
            .map(|p| {
                let f = target.faces()[p.face as usize];
                let mut out = [0.0; N];
                for c in 0..3 {
                    for d in 0..N {
                        out[d] += p.bary[c] * field[f[c] as usize][d];
                    }
                }
                out
            })
            .collect()
    }
}

/// Eigen-decomposition of a symmetric 3 × 3 matrix by cyclic Jacobi rotations: eigenvalues in
/// decreasing order and the matching unit eigenvectors.
pub(crate) fn symmetric_eigen3(m: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut a = m;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..64 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let scale = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-30 * scale.max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for k in 0..3 {
                let (vkp, vkq) = (v[k][p], v[k][q]);
                v[k][p] = c * vkp - s * vkq;
                v[k][q] = s * vkp + c * vkq;
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]));
    let vals = idx.map(|i| a[i][i]);
    let vecs = idx.map(|i| [v[0][i], v[1][i], v[2][i]]);
    (vals, vecs)
}

/// The two largest principal axes of the vertex cloud (area-weighted covariance about the
/// area-weighted centroid), as unit vectors; the second is made orthogonal to the first.
pub fn principal_plane(mesh: &TriMesh) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let c = mesh.centroid();
    let w = mesh.vertex_dual_areas();
    let mut m = [[0.0; 3]; 3];
    for (p, &wi) in mesh.vertices().iter().zip(w) {
        let d = sub(*p, c);
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += wi * d[i] * d[j];
            }
        }
    }
    let (_, vecs) = symmetric_eigen3(m);
    let e1 = normalize(vecs[0]);
    let d = dot(vecs[1], e1);
    let e2 = normalize([
        vecs[1][0] - d * e1[0],
        vecs[1][1] - d * e1[1],
        vecs[1][2] - d * e1[2],
    ]);
    (c, e1, e2)
}

/// Texture coordinates by orthogonal projection on the plane of the two largest principal
/// axes (thesis §4.5.1), scaled uniformly so that the longer side spans [0, 1] (aspect ratio
/// kept) and shifted to start at 0.
pub fn planar_uv(mesh: &TriMesh) -> Vec<[f64; 2]> {
    let (c, e1, e2) = principal_plane(mesh);
    let raw: Vec<[f64; 2]> = mesh
        .vertices()
        .iter()
        .map(|&p| {
            let d = sub(p, c);
            [dot(d, e1), dot(d, e2)]
        })
        .collect();
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for q in &raw {
        for k in 0..2 {
            lo[k] = lo[k].min(q[k]);
            hi[k] = hi[k].max(q[k]);
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-300);
    raw.iter()
        .map(|q| [(q[0] - lo[0]) / span, (q[1] - lo[1]) / span])
        .collect()
}

/// Target texture coordinates pulled back to the source: uv1 = P12 uv2.
pub fn pull_back_uv<M: PullBack>(
    map: &M,
    source: &TriMesh,
    target: &TriMesh,
    target_uv: &[[f64; 2]],
) -> Result<Vec<[f64; 2]>> {
    map.check(source, target)?;
    if target_uv.len() != target.n_vertices() {
        return Err(crate::error::VizError::AttributeLength {
            what: "target texture coordinates",
            got: target_uv.len(),
            expected: target.n_vertices(),
            of: "target vertices",
        });
    }
    Ok(map.pull_back_attr(target, target_uv))
}

/// Target vertex normals pulled back to the source (P12 N2, renormalized).
pub fn pull_back_normals<M: PullBack>(
    map: &M,
    source: &TriMesh,
    target: &TriMesh,
) -> Result<Vec<[f64; 3]>> {
    map.check(source, target)?;
    Ok(map
        .pull_back_attr(target, &vertex_normals(target))
        .into_iter()
        .map(normalize)
        .collect())
}

/// Colours of unit normals: RGB = (n + 1) / 2, i.e. the [x, y, z] coordinates of the normal
/// mapped from [−1, 1] to [0, 1].
pub fn normal_colors(normals: &[[f64; 3]]) -> Vec<[f64; 3]> {
    normals.iter().map(|n| n.map(|x| 0.5 * (x + 1.0))).collect()
}

/// Texture transfer picture (thesis §4.5.1): the target with planar texture coordinates and a
/// checkerboard (left) and the source with those coordinates pulled back through `map`
/// (right), each rendered with `opts` (each with its own fitted camera).
pub fn texture_transfer_image<M: PullBack>(
    map: &M,
    source: &TriMesh,
    target: &TriMesh,
    texture: &Checkerboard,
    opts: &RenderOptions,
) -> Result<Image> {
    let uv2 = planar_uv(target);
    let uv1 = pull_back_uv(map, source, target, &uv2)?;
    let left = render(target, &Shading::Texture { uv: &uv2, texture }, opts)?;
    let right = render(source, &Shading::Texture { uv: &uv1, texture }, opts)?;
    Ok(Image::hstack(&[&left, &right], opts.background))
}

/// Normal transfer picture (thesis §4.5.1): the target coloured by its vertex normals (left)
/// and the source coloured by the pulled-back target normals (right).
pub fn normal_transfer_image<M: PullBack>(
    map: &M,
    source: &TriMesh,
    target: &TriMesh,
    opts: &RenderOptions,
) -> Result<Image> {
    let c2 = normal_colors(&vertex_normals(target));
    let c1 = normal_colors(&pull_back_normals(map, source, target)?);
    let left = render(target, &Shading::VertexColors(&c2), opts)?;
    let right = render(source, &Shading::VertexColors(&c1), opts)?;
    Ok(Image::hstack(&[&left, &right], opts.background))
}

/// Writes [`texture_transfer_image`] to a PNG file (atomically).
pub fn write_texture_transfer<M: PullBack>(
    path: impl AsRef<Path>,
    map: &M,
    source: &TriMesh,
    target: &TriMesh,
    opts: &RenderOptions,
) -> Result<()> {
    texture_transfer_image(map, source, target, &Checkerboard::default(), opts)?.write_png(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_matches_known_spectrum() {
        // R diag(3, 2, 1) R^T with R a rotation about a generic axis.
        let (a, b) = (0.3f64, 1.1f64);
        let r1 = [
            [a.cos(), -a.sin(), 0.0],
            [a.sin(), a.cos(), 0.0],
            [0.0, 0.0, 1.0],
        ];
        let r2 = [
            [1.0, 0.0, 0.0],
            [0.0, b.cos(), -b.sin()],
            [0.0, b.sin(), b.cos()],
        ];
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    r[i][j] += r1[i][k] * r2[k][j];
                }
            }
        }
        let d = [3.0, 2.0, 1.0];
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                for k in 0..3 {
                    m[i][j] += r[i][k] * d[k] * r[j][k];
                }
            }
        }
        let (vals, vecs) = symmetric_eigen3(m);
        for k in 0..3 {
            assert!((vals[k] - d[k]).abs() < 1e-12);
            let col = [r[0][k], r[1][k], r[2][k]];
            assert!((dot(col, vecs[k]).abs() - 1.0).abs() < 1e-12);
        }
    }
}
