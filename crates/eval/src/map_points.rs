//! The images of the source vertices on the target as surface points, the common input of the
//! metrics: built from a vertex map, a precise map (thesis §2.1, P12) or published map rows with
//! unmatched entries.

use noniso_mesh::{PreciseMap, SurfacePoint, TriMesh, VertexMap};

use crate::error::{EvalError, Result};

/// For every source vertex, its image on the target (`None` = no match, as in PMF maps).
#[derive(Debug, Clone, PartialEq)]
pub struct MapPoints {
    /// Image of each source vertex.
    pub points: Vec<Option<SurfacePoint>>,
}

/// The surface point at target vertex `v` (corner of its first incident face).
pub(crate) fn vertex_point(target: &TriMesh, v: u32) -> SurfacePoint {
    let f = target.vertex_faces().faces_of(v as usize)[0];
    let corner = target.faces()[f as usize]
        .iter()
        .position(|&x| x == v)
        .unwrap_or(0);
    SurfacePoint::at_corner(f, corner)
}

impl MapPoints {
    /// From a vertex-to-vertex map (checked against the target).
    pub fn from_vertex_map(map: &VertexMap, target: &TriMesh) -> Result<Self> {
        let rows: Vec<Option<u32>> = map.targets.iter().map(|&t| Some(t)).collect();
        Self::from_rows(&rows, target)
    }

    /// From a precise map (each row a face and barycentric weights on the target).
    pub fn from_precise(map: &PreciseMap) -> Self {
        Self {
            points: map.points.iter().map(|&p| Some(p)).collect(),
        }
    }

    /// From 0-based target vertex rows, `None` for unmatched rows (see
    /// [`crate::readers::read_map`]).
    pub fn from_rows(rows: &[Option<u32>], target: &TriMesh) -> Result<Self> {
        let n = target.n_vertices();
        let points = rows
            .iter()
            .enumerate()
            .map(|(i, r)| match *r {
                None => Ok(None),
                Some(t) if (t as usize) < n => Ok(Some(vertex_point(target, t))),
                Some(t) => Err(EvalError::Mismatch(format!(
                    "map row {i} points to vertex {t} but the target mesh has {n} vertices"
                ))),
            })
            .collect::<Result<_>>()?;
        Ok(Self { points })
    }

    /// Checks the row count against the source and the faces and weights against the target.
    pub fn validate(&self, source: &TriMesh, target: &TriMesh) -> Result<()> {
        if self.points.len() != source.n_vertices() {
            return Err(EvalError::Mismatch(format!(
                "map has {} rows but the source mesh has {} vertices",
                self.points.len(),
                source.n_vertices()
            )));
        }
        for (i, p) in self.points.iter().enumerate() {
            if let Some(p) = p {
                if p.face as usize >= target.n_faces() {
                    return Err(EvalError::Mismatch(format!(
                        "map row {i} points to face {} but the target mesh has {} faces",
                        p.face,
                        target.n_faces()
                    )));
                }
                if p.bary.iter().any(|w| !w.is_finite()) {
                    return Err(EvalError::Mismatch(format!(
                        "map row {i} has non-finite barycentric weights {:?}",
                        p.bary
                    )));
                }
            }
        }
        Ok(())
    }

    /// Number of source vertices without an image.
    pub fn n_unmatched(&self) -> usize {
        self.points.iter().filter(|p| p.is_none()).count()
    }

    /// Image positions on the target (`None` for unmatched rows).
    pub fn positions(&self, target: &TriMesh) -> Vec<Option<[f64; 3]>> {
        self.points
            .iter()
            .map(|p| p.map(|p| p.position(target)))
            .collect()
    }

    /// Pulls back a per-vertex field of the target (P12 f); NaN for unmatched rows.
    pub fn pull_back(&self, target: &TriMesh, field: &[f64]) -> Vec<f64> {
        self.points
            .iter()
            .map(|p| p.map_or(f64::NAN, |p| p.interpolate(target, field)))
            .collect()
    }
}
