//! Geodesic error of a map against ground truth (Kim et al. 2011, §8.2; thesis §3.4.1 and
//! §4.5.1): per ground-truth row, the geodesic distance on the target between the true point and
//! the mapped point, divided by the square root of the target's total area; the mean, the
//! cumulative curve, and the symmetry-aware variant. Also the symmetry compatibility of §3.4.1.

use std::time::Instant;

use noniso_mesh::geodesic::{FastMarching, distance_at_point};
use noniso_mesh::{SurfacePoint, TriMesh, VertexMap};
use rayon::prelude::*;
use serde::Serialize;

use crate::curve::{Curve, finite_mean, linspace};
use crate::error::{EvalError, Result};
use crate::map_points::MapPoints;

/// Options of the geodesic error.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct GeodesicErrorOptions {
    /// Largest normalized error on the x axis of the cumulative curve (0.25, the range of the
    /// error plots of §3.4 and §4.5, as in Kim et al. 2011 and BCICP).
    pub max_error: f64,
    /// Number of thresholds of the curve, evenly spaced in [0, `max_error`] (default 101).
    pub n_thresholds: usize,
}

impl Default for GeodesicErrorOptions {
    fn default() -> Self {
        Self {
            max_error: 0.25,
            n_thresholds: 101,
        }
    }
}

impl GeodesicErrorOptions {
    /// The curve's thresholds.
    pub fn thresholds(&self) -> Vec<f64> {
        linspace(0.0, self.max_error, self.n_thresholds)
    }
}

/// Ground-truth correspondences: row i says that source vertex `source[i]` corresponds to
/// target vertex `target[i]` (T12(source\[i\]) = target\[i\]); `target_sym[i]`, when given, is the
/// mirrored (intrinsically symmetric) ground truth of the same row.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GroundTruth {
    /// Source vertex of each row (0-based).
    pub source: Vec<u32>,
    /// True target vertex of each row (0-based).
    pub target: Vec<u32>,
    /// Symmetric true target vertex of each row, for the symmetry-aware error.
    pub target_sym: Option<Vec<u32>>,
}

impl GroundTruth {
    /// Sparse ground truth from `.vts` rows: row i of the source list corresponds to row i of
    /// the target list.
    pub fn sparse(source: Vec<u32>, target: Vec<u32>) -> Result<Self> {
        if source.len() != target.len() {
            return Err(EvalError::Mismatch(format!(
                "ground truth has {} source rows but {} target rows",
                source.len(),
                target.len()
            )));
        }
        Ok(Self {
            source,
            target,
            target_sym: None,
        })
    }

    /// Dense ground truth from a full vertex map: every source vertex is a row.
    pub fn dense(map: &VertexMap) -> Self {
        Self {
            source: (0..map.targets.len() as u32).collect(),
            target: map.targets.clone(),
            target_sym: None,
        }
    }

    /// A full vertex map M1 → M2 extending a sparse ground truth: a covered source vertex keeps
    /// its (first) true image, every other vertex takes the image of the covered vertex
    /// nearest to it in R³. Used to build "the functional map of the ground truth" where the
    /// published ground truth covers only part of the vertices (the remeshed FAUST `.vts`
    /// rows cover about 3,460 of 5,000); errors are still measured on the true rows only.
    ///
    /// # Panics
    /// If a row's source vertex is outside `source`.
    #[track_caller]
    pub fn dense_extension(&self, source: &TriMesh) -> VertexMap {
        let n = source.n_vertices();
        let mut img = vec![u32::MAX; n];
        for (&a, &b) in self.source.iter().zip(&self.target) {
            if img[a as usize] == u32::MAX {
                img[a as usize] = b;
            }
        }
        let covered: Vec<u32> = (0..n as u32)
            .filter(|&v| img[v as usize] != u32::MAX)
            .collect();
        let v = source.vertices();
        let d2 = |a: [f64; 3], b: [f64; 3]| {
            (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
        };
        let targets = (0..n)
            .map(|i| {
                if img[i] != u32::MAX {
                    return img[i];
                }
                let best = covered
                    .iter()
                    .min_by(|&&a, &&b| d2(v[i], v[a as usize]).total_cmp(&d2(v[i], v[b as usize])))
                    .copied()
                    .unwrap_or(0);
                img[best as usize]
            })
            .collect();
        VertexMap { targets }
    }

    /// Adds the symmetric ground truth (one target vertex per row).
    pub fn with_symmetric(mut self, target_sym: Vec<u32>) -> Result<Self> {
        if target_sym.len() != self.target.len() {
            return Err(EvalError::Mismatch(format!(
                "symmetric ground truth has {} rows but the ground truth has {}",
                target_sym.len(),
                self.target.len()
            )));
        }
        self.target_sym = Some(target_sym);
        Ok(self)
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.source.len()
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.source.is_empty()
    }

    fn validate(&self, n_source: usize, n_target: usize) -> Result<()> {
        let check = |what: &str, v: &[u32], n: usize| match v
            .iter()
            .enumerate()
            .find(|(_, x)| **x as usize >= n)
        {
            Some((i, x)) => Err(EvalError::Mismatch(format!(
                "ground truth row {i}: {what} vertex {x} but the mesh has {n} vertices"
            ))),
            None => Ok(()),
        };
        check("source", &self.source, n_source)?;
        check("target", &self.target, n_target)?;
        if let Some(s) = &self.target_sym {
            check("symmetric target", s, n_target)?;
        }
        Ok(())
    }
}

/// Geodesic error of a map (all errors divided by √(area of the target)).
#[derive(Debug, Clone, Serialize)]
pub struct GeodesicError {
    /// Mean error over the matched rows.
    pub mean: f64,
    /// Mean of the symmetry-aware error (per row the smaller of the errors against the direct
    /// and the symmetric ground truth), when symmetric ground truth was given.
    pub sym_mean: Option<f64>,
    /// Cumulative curve of the errors (unmatched rows count as never within a threshold).
    pub curve: Curve,
    /// Cumulative curve of the symmetry-aware errors.
    pub sym_curve: Option<Curve>,
    /// Error of each ground-truth row (+inf for an unmatched row).
    #[serde(skip_serializing)]
    pub per_row: Vec<f64>,
    /// Symmetry-aware error of each row.
    #[serde(skip_serializing)]
    pub per_row_sym: Option<Vec<f64>>,
    /// Number of ground-truth rows.
    pub n_rows: usize,
    /// Rows whose source vertex has no image.
    pub n_unmatched: usize,
    /// How it was computed.
    pub info: GeodesicInfo,
}

/// Bookkeeping of a geodesic-distance evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct GeodesicInfo {
    /// Number of fast-marching runs (distinct true target vertices).
    pub n_fast_marching: usize,
    /// √(total area of the target), the normalization.
    pub sqrt_target_area: f64,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Geodesic distance on the target from vertex `t` (distance field `dist`) to the point `p`:
/// exact (straight segment) when `p`'s face contains `t`, otherwise the barycentric
/// interpolation of the field at `p`.
fn point_distance(target: &TriMesh, dist: &[f64], t: u32, p: &SurfacePoint) -> f64 {
    let f = target.faces()[p.face as usize];
    if f.contains(&t) {
        let x = p.position(target);
        let y = target.vertices()[t as usize];
        ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt()
    } else {
        distance_at_point(dist, target, p)
    }
}

/// Geodesic distances on `target` between `queries[i].0` (a vertex) and `queries[i].1` (a
/// surface point; `None` gives +inf), and the number of fast marches run: one per distinct
/// vertex with a matched query, in parallel; the result does not depend on the number of
/// threads.
pub fn vertex_to_point_distances(
    target: &TriMesh,
    queries: &[(u32, Option<SurfacePoint>)],
) -> (Vec<f64>, usize) {
    let mut order: Vec<usize> = (0..queries.len()).collect();
    order.sort_by_key(|&i| queries[i].0);
    let mut groups: Vec<(u32, Vec<usize>)> = Vec::new();
    for i in order {
        let v = queries[i].0;
        if queries[i].1.is_none() {
            continue;
        }
        match groups.last_mut() {
            Some((g, rows)) if *g == v => rows.push(i),
            _ => groups.push((v, vec![i])),
        }
    }
    let fm = FastMarching::new(target);
    let parts: Vec<Vec<(usize, f64)>> = groups
        .par_iter()
        .map(|(v, rows)| {
            let dist = fm.distances_from_vertices(&[*v]);
            rows.iter()
                .map(|&i| {
                    let p = queries[i].1.as_ref().expect("grouped rows are matched");
                    (i, point_distance(target, &dist, *v, p))
                })
                .collect()
        })
        .collect();
    let mut out = vec![f64::INFINITY; queries.len()];
    for part in parts {
        for (i, d) in part {
            out[i] = d;
        }
    }
    (out, groups.len())
}

/// Fast-marching distance fields on a target from a set of vertices, computed once (in
/// parallel) and shared by the evaluation of several maps onto the same target with the same
/// ground truth (e.g. every published method of a benchmark pair).
#[derive(Debug, Clone, PartialEq)]
pub struct TargetDistances {
    /// Source vertices of the fields, sorted and unique.
    pub vertices: Vec<u32>,
    /// `fields[i]` = geodesic distance from `vertices[i]` to every target vertex.
    pub fields: Vec<Vec<f64>>,
    /// Number of target vertices the fields were computed on.
    pub n_target_vertices: usize,
}

impl TargetDistances {
    /// FMM fields from every distinct vertex in `vertices`.
    pub fn new(target: &TriMesh, vertices: &[u32]) -> Self {
        let mut v = vertices.to_vec();
        v.sort_unstable();
        v.dedup();
        let fm = FastMarching::new(target);
        let fields = v
            .par_iter()
            .map(|&x| fm.distances_from_vertices(&[x]))
            .collect();
        Self {
            vertices: v,
            fields,
            n_target_vertices: target.n_vertices(),
        }
    }

    /// The fields needed by ground truth `gt` (its target rows and symmetric rows).
    pub fn for_ground_truth(target: &TriMesh, gt: &GroundTruth) -> Self {
        let mut v = gt.target.clone();
        if let Some(s) = &gt.target_sym {
            v.extend(s);
        }
        Self::new(target, &v)
    }

    fn field(&self, v: u32) -> Option<&[f64]> {
        self.vertices
            .binary_search(&v)
            .ok()
            .map(|i| self.fields[i].as_slice())
    }
}

/// The geodesic error of `map` (images of the source vertices on `target`) against `gt`
/// (Kim et al. 2011 protocol): for each row i, d_M2(T12(source\[i\]), target\[i\]) / √area(M2).
pub fn geodesic_error(
    source: &TriMesh,
    target: &TriMesh,
    map: &MapPoints,
    gt: &GroundTruth,
    opts: &GeodesicErrorOptions,
) -> Result<GeodesicError> {
    geodesic_error_with(source, target, map, gt, opts, None)
}

/// [`geodesic_error`] reusing precomputed distance fields (which must cover every target row
/// of `gt`; missing fields are computed on the fly).
pub fn geodesic_error_with(
    source: &TriMesh,
    target: &TriMesh,
    map: &MapPoints,
    gt: &GroundTruth,
    opts: &GeodesicErrorOptions,
    cache: Option<&TargetDistances>,
) -> Result<GeodesicError> {
    let t0 = Instant::now();
    map.validate(source, target)?;
    gt.validate(source.n_vertices(), target.n_vertices())?;
    if let Some(c) = cache
        && c.n_target_vertices != target.n_vertices()
    {
        return Err(crate::error::EvalError::Mismatch(format!(
            "distance cache was computed on {} vertices, the target has {}",
            c.n_target_vertices,
            target.n_vertices()
        )));
    }
    let norm = target.total_area().sqrt();
    let mut queries: Vec<(u32, Option<SurfacePoint>)> = gt
        .source
        .iter()
        .zip(&gt.target)
        .map(|(&s, &t)| (t, map.points[s as usize]))
        .collect();
    let n = queries.len();
    if let Some(sym) = &gt.target_sym {
        queries.extend(
            gt.source
                .iter()
                .zip(sym)
                .map(|(&s, &t)| (t, map.points[s as usize])),
        );
    }
    let (d, n_fm) = match cache {
        Some(c) => {
            let missing: Vec<(u32, Option<SurfacePoint>)> = queries
                .iter()
                .filter(|(v, p)| p.is_some() && c.field(*v).is_none())
                .cloned()
                .collect();
            let (dm, n_fm) = vertex_to_point_distances(target, &missing);
            let mut it = dm.into_iter();
            let d = queries
                .iter()
                .map(|(v, p)| match (p, c.field(*v)) {
                    (None, _) => f64::INFINITY,
                    (Some(p), Some(field)) => point_distance(target, field, *v, p),
                    (Some(_), None) => it.next().unwrap_or(f64::INFINITY),
                })
                .collect::<Vec<f64>>();
            (d, n_fm)
        }
        None => vertex_to_point_distances(target, &queries),
    };
    let d: Vec<f64> = d.iter().map(|x| x / norm).collect();
    let per_row = d[..n].to_vec();
    let per_row_sym = gt
        .target_sym
        .as_ref()
        .map(|_| (0..n).map(|i| d[i].min(d[n + i])).collect::<Vec<f64>>());
    let th = opts.thresholds();
    let n_unmatched = gt
        .source
        .iter()
        .filter(|&&s| map.points[s as usize].is_none())
        .count();
    Ok(GeodesicError {
        mean: finite_mean(&per_row),
        sym_mean: per_row_sym.as_ref().map(|v| finite_mean(v)),
        curve: Curve::cumulative(&per_row, &th),
        sym_curve: per_row_sym.as_ref().map(|v| Curve::cumulative(v, &th)),
        per_row,
        per_row_sym,
        n_rows: n,
        n_unmatched,
        info: GeodesicInfo {
            n_fast_marching: n_fm,
            sqrt_target_area: norm,
            seconds: t0.elapsed().as_secs_f64(),
        },
    })
}

/// Compatibility of a map with the intrinsic symmetries of the two shapes (thesis §3.4.1): for
/// every source vertex v, d_M2(S2(T12(v)), T12(S1(v))) / √area(M2), with T12(v) rounded to its
/// nearest target vertex before S2 is applied.
#[derive(Debug, Clone, Serialize)]
pub struct SymmetryCompatibility {
    /// Mean over the source vertices where both images exist.
    pub mean: f64,
    /// Cumulative curve.
    pub curve: Curve,
    /// Per source vertex (+inf where T12(v) or T12(S1(v)) is unmatched).
    #[serde(skip_serializing)]
    pub per_vertex: Vec<f64>,
    /// How it was computed.
    pub info: GeodesicInfo,
}

/// See [`SymmetryCompatibility`]; `s1` and `s2` are the symmetry vertex maps of the source and
/// the target.
pub fn symmetry_compatibility(
    source: &TriMesh,
    target: &TriMesh,
    map: &MapPoints,
    s1: &VertexMap,
    s2: &VertexMap,
    opts: &GeodesicErrorOptions,
) -> Result<SymmetryCompatibility> {
    let t0 = Instant::now();
    map.validate(source, target)?;
    s1.validate(source, source)?;
    s2.validate(target, target)?;
    let norm = target.total_area().sqrt();
    let queries: Vec<(u32, Option<SurfacePoint>)> = (0..source.n_vertices())
        .map(|v| match map.points[v] {
            Some(p) => {
                let a = s2.targets[p.nearest_corner_vertex(target) as usize];
                (a, map.points[s1.targets[v] as usize])
            }
            None => (0, None),
        })
        .collect();
    let (d, n_fm) = vertex_to_point_distances(target, &queries);
    let per_vertex: Vec<f64> = d.iter().map(|x| x / norm).collect();
    Ok(SymmetryCompatibility {
        mean: finite_mean(&per_vertex),
        curve: Curve::cumulative(&per_vertex, &opts.thresholds()),
        per_vertex,
        info: GeodesicInfo {
            n_fast_marching: n_fm,
            sqrt_target_area: norm,
            seconds: t0.elapsed().as_secs_f64(),
        },
    })
}
