//! Map types shared by every crate: surface points, vertex maps and precise maps (thesis §2.1:
//! a precise map from M1 to M2 is the sparse matrix P12, n1 × n2, with three non-zeros per row,
//! the barycentric coordinates of the image of each vertex of M1 in a face of M2).

use crate::error::{MeshError, Result};
use crate::trimesh::TriMesh;

/// A point on a triangle mesh: a face and barycentric weights on its three corners.
///
/// The weights are non-negative and sum to one (up to rounding) for a point on the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Face index.
    pub face: u32,
    /// Barycentric weights of the face's corners `faces[face][0..3]`.
    pub bary: [f64; 3],
}

/// Where a surface point lies within its face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointLocation {
    /// At corner `corner` (0..3) of the face.
    OnVertex {
        /// Corner index within the face.
        corner: usize,
    },
    /// On the edge opposite corner `opposite` (0..3).
    OnEdge {
        /// Corner opposite the edge.
        opposite: usize,
    },
    /// Strictly inside the face.
    OnFace,
}

impl SurfacePoint {
    /// Creates a surface point.
    pub fn new(face: u32, bary: [f64; 3]) -> Self {
        Self { face, bary }
    }

    /// The surface point at corner `corner` of `face`.
    pub fn at_corner(face: u32, corner: usize) -> Self {
        let mut bary = [0.0; 3];
        bary[corner] = 1.0;
        Self { face, bary }
    }

    /// Classifies the point as on a vertex, an edge or inside the face, with tolerance `tol`
    /// on the barycentric weights.
    pub fn location(&self, tol: f64) -> PointLocation {
        let zero: Vec<usize> = (0..3).filter(|&i| self.bary[i].abs() <= tol).collect();
        match zero.len() {
            0 => PointLocation::OnFace,
            1 => PointLocation::OnEdge { opposite: zero[0] },
            _ => {
                let corner = (0..3)
                    .max_by(|&a, &b| self.bary[a].total_cmp(&self.bary[b]))
                    .unwrap_or(0);
                PointLocation::OnVertex { corner }
            }
        }
    }

    /// Position of the point on `mesh`.
    #[track_caller]
    pub fn position(&self, mesh: &TriMesh) -> [f64; 3] {
        let f = mesh.faces()[self.face as usize];
        let v = mesh.vertices();
        let mut p = [0.0; 3];
        for c in 0..3 {
            for d in 0..3 {
                p[d] += self.bary[c] * v[f[c] as usize][d];
            }
        }
        p
    }

    /// Interpolates a per-vertex scalar field at this point.
    #[track_caller]
    pub fn interpolate(&self, mesh: &TriMesh, field: &[f64]) -> f64 {
        let f = mesh.faces()[self.face as usize];
        (0..3).map(|c| self.bary[c] * field[f[c] as usize]).sum()
    }

    /// The mesh vertex with the largest barycentric weight.
    #[track_caller]
    pub fn nearest_corner_vertex(&self, mesh: &TriMesh) -> u32 {
        let f = mesh.faces()[self.face as usize];
        let c = (0..3)
            .max_by(|&a, &b| self.bary[a].total_cmp(&self.bary[b]))
            .unwrap_or(0);
        f[c]
    }
}

/// A vertex-to-vertex map from M1 to M2: for every vertex of M1, a vertex of M2 (0-based).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VertexMap {
    /// Target vertex of each source vertex.
    pub targets: Vec<u32>,
}

impl VertexMap {
    /// Wraps target indices, checking them against the two meshes.
    pub fn new(targets: Vec<u32>, source: &TriMesh, target: &TriMesh) -> Result<Self> {
        let m = Self { targets };
        m.validate(source, target)?;
        Ok(m)
    }

    /// Checks length and index range.
    pub fn validate(&self, source: &TriMesh, target: &TriMesh) -> Result<()> {
        if self.targets.len() != source.n_vertices() {
            return Err(MeshError::Map(format!(
                "vertex map has {} rows but the source mesh has {} vertices",
                self.targets.len(),
                source.n_vertices()
            )));
        }
        if let Some((i, &t)) = self
            .targets
            .iter()
            .enumerate()
            .find(|(_, t)| **t as usize >= target.n_vertices())
        {
            return Err(MeshError::Map(format!(
                "vertex map row {i} points to vertex {t} but the target mesh has {} vertices",
                target.n_vertices()
            )));
        }
        Ok(())
    }

    /// Converts to a precise map: each image is a corner of some face incident to the target
    /// vertex.
    pub fn to_precise(&self, target: &TriMesh) -> PreciseMap {
        let vf = target.vertex_faces();
        let points = self
            .targets
            .iter()
            .map(|&t| {
                let f = vf.faces_of(t as usize)[0];
                let corner = target.faces()[f as usize]
                    .iter()
                    .position(|&x| x == t)
                    .unwrap_or(0);
                SurfacePoint::at_corner(f, corner)
            })
            .collect();
        PreciseMap { points }
    }
}

/// A pointwise map M1 → M2 of either kind: what a map file holds and what a refinement step
/// recovers.
#[derive(Debug, Clone, PartialEq)]
pub enum PointwiseMap {
    /// A vertex-to-vertex map.
    Vertex(VertexMap),
    /// A vertex-to-point map.
    Precise(PreciseMap),
}

impl PointwiseMap {
    /// As a precise map (vertex maps become corner points).
    pub fn to_precise(&self, target: &TriMesh) -> PreciseMap {
        match self {
            PointwiseMap::Vertex(v) => v.to_precise(target),
            PointwiseMap::Precise(p) => p.clone(),
        }
    }
    /// Consumes the map into a precise map (vertex maps become corner points).
    pub fn into_precise(self, target: &TriMesh) -> PreciseMap {
        match self {
            PointwiseMap::Vertex(v) => v.to_precise(target),
            PointwiseMap::Precise(p) => p,
        }
    }
    /// As a vertex map (precise points rounded to the corner of largest weight).
    pub fn to_vertex_map(&self, target: &TriMesh) -> VertexMap {
        match self {
            PointwiseMap::Vertex(v) => v.clone(),
            PointwiseMap::Precise(p) => p.to_vertex_map(target),
        }
    }
    /// Number of rows (source vertices).
    pub fn len(&self) -> usize {
        match self {
            PointwiseMap::Vertex(v) => v.targets.len(),
            PointwiseMap::Precise(p) => p.points.len(),
        }
    }
    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Checks length and index ranges against the two meshes.
    pub fn validate(&self, source: &TriMesh, target: &TriMesh) -> Result<()> {
        match self {
            PointwiseMap::Vertex(v) => v.validate(source, target),
            PointwiseMap::Precise(p) => p.validate(source, target),
        }
    }
    /// Orientation agreement in [−1, 1] (see [`orientation_agreement`]).
    pub fn orientation_agreement(&self, source: &TriMesh, target: &TriMesh) -> f64 {
        let pts: Vec<Option<SurfacePoint>> = self
            .to_precise(target)
            .points
            .into_iter()
            .map(Some)
            .collect();
        orientation_agreement(source, target, &pts)
    }
    /// Number of rows whose image differs from `other`'s (a different target vertex, or a
    /// different face or weights); rows of different kinds compare their precise forms.
    pub fn count_changed(&self, other: &PointwiseMap, target: &TriMesh) -> usize {
        match (self, other) {
            (PointwiseMap::Vertex(a), PointwiseMap::Vertex(b)) => a
                .targets
                .iter()
                .zip(&b.targets)
                .filter(|(x, y)| x != y)
                .count(),
            _ => {
                let (a, b) = (self.to_precise(target), other.to_precise(target));
                a.points
                    .iter()
                    .zip(&b.points)
                    .filter(|(x, y)| x != y)
                    .count()
            }
        }
    }
}

/// A precise (vertex-to-point) map from M1 to M2: for every vertex of M1 a point on M2.
/// As a matrix, this is P12 (n1 × n2) with row i holding `points[i].bary` in the columns of the
/// corners of `points[i].face`.
#[derive(Debug, Clone, PartialEq)]
pub struct PreciseMap {
    /// Image of each source vertex.
    pub points: Vec<SurfacePoint>,
}

impl PreciseMap {
    /// Wraps surface points, checking them against the two meshes.
    pub fn new(points: Vec<SurfacePoint>, source: &TriMesh, target: &TriMesh) -> Result<Self> {
        let m = Self { points };
        m.validate(source, target)?;
        Ok(m)
    }

    /// Checks length, face range, and that weights are finite, non-negative (to 1e-9) and sum to
    /// one (to 1e-6).
    pub fn validate(&self, source: &TriMesh, target: &TriMesh) -> Result<()> {
        if self.points.len() != source.n_vertices() {
            return Err(MeshError::Map(format!(
                "precise map has {} rows but the source mesh has {} vertices",
                self.points.len(),
                source.n_vertices()
            )));
        }
        for (i, p) in self.points.iter().enumerate() {
            if p.face as usize >= target.n_faces() {
                return Err(MeshError::Map(format!(
                    "precise map row {i} points to face {} but the target mesh has {} faces",
                    p.face,
                    target.n_faces()
                )));
            }
            let s: f64 = p.bary.iter().sum();
            if p.bary.iter().any(|w| !w.is_finite() || *w < -1e-9) || (s - 1.0).abs() > 1e-6 {
                return Err(MeshError::Map(format!(
                    "precise map row {i} has invalid barycentric weights {:?}",
                    p.bary
                )));
            }
        }
        Ok(())
    }

    /// Number of source vertices.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the map has no rows.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Images P12 V2 of the source vertices on the target.
    pub fn images(&self, target: &TriMesh) -> Vec<[f64; 3]> {
        self.points.iter().map(|p| p.position(target)).collect()
    }

    /// Pulls back a per-vertex field of the target: P12 f.
    pub fn pull_back(&self, target: &TriMesh, field: &[f64]) -> Vec<f64> {
        self.points
            .iter()
            .map(|p| p.interpolate(target, field))
            .collect()
    }

    /// Rounds each image to its nearest corner vertex.
    pub fn to_vertex_map(&self, target: &TriMesh) -> VertexMap {
        VertexMap {
            targets: self
                .points
                .iter()
                .map(|p| p.nearest_corner_vertex(target))
                .collect(),
        }
    }

    /// The sparse matrix P12 (n1 × n2) as (row, col, value) triplets, zero weights dropped.
    pub fn triplets(&self, target: &TriMesh) -> Vec<(usize, usize, f64)> {
        let mut t = Vec::with_capacity(3 * self.points.len());
        for (i, p) in self.points.iter().enumerate() {
            let f = target.faces()[p.face as usize];
            for c in 0..3 {
                if p.bary[c] != 0.0 {
                    t.push((i, f[c] as usize, p.bary[c]));
                }
            }
        }
        t
    }

    /// P12 as a faer sparse matrix (n1 × n2); duplicate entries are summed.
    pub fn to_sparse(&self, target: &TriMesh) -> faer::sparse::SparseColMat<usize, f64> {
        crate::operators::sparse_from_triplets(
            self.points.len(),
            target.n_vertices(),
            &self.triplets(target),
        )
    }
}

/// Orientation agreement of a map M1 → M2 given as the image of each source vertex (`None`
/// for an unmatched row), in [−1, 1]: over the faces of the source, weighted by their area,
/// the mean sign of (image triangle normal) · (target normal there). The image triangle of
/// face (a, b, c) has the images of a, b, c as corners; the target normal is the sum of the
/// target's vertex normals interpolated at the three images. Faces with an unmatched corner
/// or a degenerate image (collapsed to a point or a segment) are left out; 0 when all are.
///
/// An orientation-preserving map scores near 1, its mirror image (an intrinsic reflection,
/// such as a left ↔ right swap of a body, reverses orientation) near −1, and a map mirrored on
/// some parts only in between. It needs no ground truth. Measured as a way to choose among
/// automatic starts on FAUST it did not tell the mirrored ones apart (docs/architecture.md).
///
/// # Panics
/// When `images` does not have one row per source vertex or names a face the target does not
/// have (check the map against the meshes first, as `validate` does).
pub fn orientation_agreement(
    source: &TriMesh,
    target: &TriMesh,
    images: &[Option<SurfacePoint>],
) -> f64 {
    assert_eq!(
        images.len(),
        source.n_vertices(),
        "orientation_agreement: one image per source vertex"
    );
    use crate::geometry::{cross, dot, norm, sub, vertex_normals};
    let vn = vertex_normals(target);
    let at = |sp: &SurfacePoint| -> ([f64; 3], [f64; 3]) {
        let f = target.faces()[sp.face as usize];
        let mut n = [0.0; 3];
        for (c, &w) in f.iter().zip(&sp.bary) {
            for (nd, vd) in n.iter_mut().zip(vn[*c as usize]) {
                *nd += w * vd;
            }
        }
        (sp.position(target), n)
    };
    let img: Vec<Option<([f64; 3], [f64; 3])>> =
        images.iter().map(|p| p.as_ref().map(at)).collect();
    let (mut signed, mut total) = (0.0, 0.0);
    for (t, &area) in source.faces().iter().zip(source.face_areas()) {
        let [a, b, c] = t.map(|x| x as usize);
        let (Some((pa, na)), Some((pb, nb)), Some((pc, nc))) = (img[a], img[b], img[c]) else {
            continue;
        };
        let n_img = cross(sub(pb, pa), sub(pc, pa));
        let scale = norm(sub(pb, pa)).max(norm(sub(pc, pa)));
        if scale == 0.0 || norm(n_img) <= 1e-12 * scale * scale {
            continue;
        }
        let s = dot(n_img, [0, 1, 2].map(|d| na[d] + nb[d] + nc[d]));
        if s == 0.0 {
            continue;
        }
        signed += area * s.signum();
        total += area;
    }
    if total > 0.0 { signed / total } else { 0.0 }
}
