//! [`TriMesh`]: an immutable, validated triangle mesh with lazily cached topology and geometry.

use std::sync::OnceLock;

use crate::error::{MeshError, Result};
use crate::topology::{Adjacency, Topology};
use crate::validate::{MeshOptions, ValidationReport};

/// What [`TriMesh::with_options`] repaired.
#[derive(Debug, Clone, Default)]
pub struct RepairLog {
    /// Original indices of the vertices that were dropped (unreferenced).
    pub removed_vertices: Vec<u32>,
    /// Original index → new index (`None` for dropped vertices); empty when nothing was dropped.
    pub vertex_remap: Vec<Option<u32>>,
    /// Original indices of the faces that were dropped (duplicates, and both copies of a
    /// triangle present twice with opposite orientations).
    pub removed_faces: Vec<u32>,
    /// Dropped same-orientation duplicates and the original index of the kept copy:
    /// (dropped face, kept face).
    pub duplicate_of: Vec<(u32, u32)>,
    /// Original index of every face of the repaired mesh, in order (empty when no face was
    /// dropped).
    pub face_origin: Vec<u32>,
    /// Vertices added by splitting non-manifold vertices: (new index before any unreferenced
    /// vertex removal, original vertex).
    pub split_vertices: Vec<(u32, u32)>,
}

impl RepairLog {
    /// True when nothing was changed.
    pub fn is_empty(&self) -> bool {
        self.removed_vertices.is_empty()
            && self.removed_faces.is_empty()
            && self.split_vertices.is_empty()
    }
}

/// An immutable triangle mesh: `f64` vertex positions and `u32` faces, validated at
/// construction (see [`MeshOptions`]). Derived quantities (topology, areas, …) are computed on
/// first use and cached.
pub struct TriMesh {
    vertices: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
    topology: OnceLock<Topology>,
    face_areas: OnceLock<Vec<f64>>,
    vertex_areas: OnceLock<Vec<f64>>,
}

impl std::fmt::Debug for TriMesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TriMesh")
            .field("n_vertices", &self.vertices.len())
            .field("n_faces", &self.faces.len())
            .finish()
    }
}

impl Clone for TriMesh {
    fn clone(&self) -> Self {
        Self::from_parts(self.vertices.clone(), self.faces.clone())
    }
}

impl TriMesh {
    /// Builds a mesh with the default (strict) options: any problem other than several
    /// connected components or boundaries is an error naming the problem and where it is.
    pub fn new(vertices: Vec<[f64; 3]>, faces: Vec<[u32; 3]>) -> Result<Self> {
        let faces_i: Vec<[i64; 3]> = faces
            .iter()
            .map(|t| [t[0] as i64, t[1] as i64, t[2] as i64])
            .collect();
        Ok(Self::with_options(vertices, &faces_i, &MeshOptions::default())?.0)
    }

    /// Builds a mesh from raw (possibly bad) indices with explicit options, returning what was
    /// repaired.
    pub fn with_options(
        vertices: Vec<[f64; 3]>,
        faces: &[[i64; 3]],
        opts: &MeshOptions,
    ) -> Result<(Self, RepairLog)> {
        if vertices.is_empty() || faces.is_empty() {
            return Err(MeshError::Empty {
                vertices: vertices.len(),
                faces: faces.len(),
            });
        }
        let report = ValidationReport::check(&vertices, faces, opts);
        if let Some(&(f, v)) = report.out_of_range.items.first() {
            return Err(MeshError::IndexOutOfRange {
                face: f as usize,
                vertex: v,
                n_vertices: vertices.len(),
            });
        }
        if let Some(&v) = report.non_finite_vertices.items.first() {
            return Err(MeshError::NonFinite {
                vertex: v as usize,
                coords: vertices[v as usize],
            });
        }
        if let Some(v) = vertices
            .iter()
            .position(|p| p.iter().any(|x| x.abs() > 1e150))
        {
            return Err(MeshError::CoordinateOverflow {
                vertex: v,
                coords: vertices[v],
            });
        }
        if !report.is_acceptable(opts) {
            return Err(MeshError::Invalid(Box::new(report)));
        }
        let mut faces_u: Vec<[u32; 3]> = faces
            .iter()
            .map(|t| [t[0] as u32, t[1] as u32, t[2] as u32])
            .collect();
        let mut log = RepairLog::default();
        let mut vertices = vertices;
        if opts.repair {
            if !report.duplicate_faces.is_empty() {
                let (keep, dups) = crate::validate::duplicate_resolution(&faces_u);
                let mut kept = Vec::with_capacity(faces_u.len());
                for (f, t) in faces_u.iter().enumerate() {
                    if keep[f] {
                        kept.push(*t);
                        log.face_origin.push(f as u32);
                    } else {
                        log.removed_faces.push(f as u32);
                    }
                }
                log.duplicate_of = dups;
                faces_u = kept;
            }
            if !report.non_manifold_vertices.is_empty() {
                let topo = Topology::build(vertices.len(), &faces_u);
                let nm = crate::validate::non_manifold_vertices(vertices.len(), &faces_u, &topo);
                for v in nm {
                    let (fan, count) = crate::validate::vertex_fans(v, &faces_u, &topo);
                    let first_new = vertices.len() as u32;
                    for k in 1..count {
                        vertices.push(vertices[v as usize]);
                        log.split_vertices.push((first_new + k as u32 - 1, v));
                    }
                    for (i, &f) in topo.vertex_faces.of(v as usize).iter().enumerate() {
                        if fan[i] > 0 {
                            for x in faces_u[f as usize].iter_mut() {
                                if *x == v {
                                    *x = first_new + fan[i] as u32 - 1;
                                }
                            }
                        }
                    }
                }
            }
            let mut referenced = vec![false; vertices.len()];
            for t in &faces_u {
                for &v in t {
                    referenced[v as usize] = true;
                }
            }
            if referenced.iter().any(|r| !r) {
                let mut remap = vec![None; vertices.len()];
                let mut kept = Vec::with_capacity(vertices.len());
                for (v, p) in vertices.iter().enumerate() {
                    if referenced[v] {
                        remap[v] = Some(kept.len() as u32);
                        kept.push(*p);
                    } else {
                        log.removed_vertices.push(v as u32);
                    }
                }
                for t in &mut faces_u {
                    for v in t.iter_mut() {
                        *v = remap[*v as usize].expect("referenced vertex is kept");
                    }
                }
                vertices = kept;
                log.vertex_remap = remap;
            }
        }
        Ok((Self::from_parts(vertices, faces_u), log))
    }

    /// Wraps arrays that are known to be valid (used internally after validation and by
    /// generators that construct valid meshes by design). Indices must be in range.
    pub(crate) fn from_parts(vertices: Vec<[f64; 3]>, faces: Vec<[u32; 3]>) -> Self {
        Self {
            vertices,
            faces,
            topology: OnceLock::new(),
            face_areas: OnceLock::new(),
            vertex_areas: OnceLock::new(),
        }
    }

    /// A validation report of this mesh (with default options).
    pub fn report(&self) -> ValidationReport {
        let faces_i: Vec<[i64; 3]> = self
            .faces
            .iter()
            .map(|t| [t[0] as i64, t[1] as i64, t[2] as i64])
            .collect();
        ValidationReport::check(&self.vertices, &faces_i, &MeshOptions::default())
    }

    /// Vertex positions.
    #[inline]
    pub fn vertices(&self) -> &[[f64; 3]] {
        &self.vertices
    }
    /// Faces (counter-clockwise corner indices).
    #[inline]
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }
    /// Number of vertices.
    #[inline]
    pub fn n_vertices(&self) -> usize {
        self.vertices.len()
    }
    /// Number of faces.
    #[inline]
    pub fn n_faces(&self) -> usize {
        self.faces.len()
    }
    /// Number of unique edges.
    pub fn n_edges(&self) -> usize {
        self.topology().n_edges()
    }

    /// Connectivity (computed on first use).
    pub fn topology(&self) -> &Topology {
        self.topology
            .get_or_init(|| Topology::build(self.vertices.len(), &self.faces))
    }
    /// Faces incident to each vertex.
    pub fn vertex_faces(&self) -> &Adjacency {
        &self.topology().vertex_faces
    }
    /// Neighbouring vertices of each vertex.
    pub fn vertex_neighbors(&self) -> &Adjacency {
        &self.topology().vertex_neighbors
    }
    /// Boundary loops (vertex cycles).
    pub fn boundary_loops(&self) -> &[Vec<u32>] {
        &self.topology().boundary_loops
    }
    /// Number of connected components.
    pub fn n_components(&self) -> usize {
        self.topology().n_components
    }
    /// Euler characteristic V − E + F.
    pub fn euler_characteristic(&self) -> i64 {
        self.n_vertices() as i64 - self.n_edges() as i64 + self.n_faces() as i64
    }
    /// Genus of a connected orientable mesh: χ = 2 − 2g − b. For several components this is
    /// the sum of the components' genera.
    pub fn genus(&self) -> i64 {
        let b = self.boundary_loops().len() as i64;
        let c = self.n_components() as i64;
        (2 * c - b - self.euler_characteristic()) / 2
    }
    /// True when every edge has at most two faces and every vertex star is a single fan.
    pub fn is_manifold(&self) -> bool {
        self.topology().non_manifold_edges.is_empty()
            && crate::validate::non_manifold_vertices(
                self.n_vertices(),
                &self.faces,
                self.topology(),
            )
            .is_empty()
    }
    /// True when the mesh has no boundary.
    pub fn is_closed(&self) -> bool {
        self.boundary_loops().is_empty()
    }

    /// Area of each face (cached).
    pub fn face_areas(&self) -> &[f64] {
        self.face_areas
            .get_or_init(|| crate::geometry::compute_face_areas(self))
    }
    /// Lumped (barycentric) vertex areas: one third of the incident face areas (cached).
    pub fn vertex_dual_areas(&self) -> &[f64] {
        self.vertex_areas.get_or_init(|| {
            let mut a = vec![0.0; self.n_vertices()];
            for (t, &fa) in self.faces.iter().zip(self.face_areas()) {
                for &v in t {
                    a[v as usize] += fa / 3.0;
                }
            }
            a
        })
    }
    /// Total surface area.
    pub fn total_area(&self) -> f64 {
        self.face_areas().iter().sum()
    }

    /// Axis-aligned bounding box (min, max).
    pub fn bounding_box(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &self.vertices {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        (lo, hi)
    }

    /// Mean edge length.
    pub fn mean_edge_length(&self) -> f64 {
        let t = self.topology();
        let s: f64 = t
            .edges
            .iter()
            .map(|&[a, b]| dist(self.vertices[a as usize], self.vertices[b as usize]))
            .sum();
        s / t.edges.len().max(1) as f64
    }

    /// A copy with vertices mapped by `f` (same connectivity; validated again).
    pub fn map_vertices(&self, f: impl Fn([f64; 3]) -> [f64; 3]) -> Result<Self> {
        Self::new(
            self.vertices.iter().map(|&p| f(p)).collect(),
            self.faces.clone(),
        )
    }

    /// A copy scaled about the area-weighted centroid to total area 1 (the unit-area
    /// normalization used throughout the thesis, e.g. §4.4.2), and the scale factor applied.
    pub fn scaled_to_unit_area(&self) -> (Self, f64) {
        let s = 1.0 / self.total_area().sqrt();
        let c = self.centroid();
        let v = self
            .vertices
            .iter()
            .map(|p| [(p[0] - c[0]) * s, (p[1] - c[1]) * s, (p[2] - c[2]) * s])
            .collect();
        (Self::from_parts(v, self.faces.clone()), s)
    }

    /// Area-weighted centroid of the surface.
    pub fn centroid(&self) -> [f64; 3] {
        let mut c = [0.0; 3];
        let mut total = 0.0;
        for (t, &a) in self.faces.iter().zip(self.face_areas()) {
            for &v in t {
                for d in 0..3 {
                    c[d] += a / 3.0 * self.vertices[v as usize][d];
                }
            }
            total += a;
        }
        c.map(|x| x / total)
    }
}

#[inline]
pub(crate) fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
