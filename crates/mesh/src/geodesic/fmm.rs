//! Fast marching on triangulated domains (Kimmel & Sethian 1998, "Computing geodesic paths on
//! manifolds", PNAS 95(15)): a Dijkstra-like ordered sweep (binary heap) where each vertex is
//! updated from the triangles whose other two corners are already accepted.
//!
//! Update in a triangle (C, A, B) with accepted A, B: a local front model is fitted to T_A and
//! T_B and evaluated at C; it is used only when it is *causal*, i.e. the characteristic through
//! C enters the triangle through the edge AB (for the planar model also T_C ≥ max(T_A, T_B));
//! the edge updates T_A + |CA|, T_B + |CB| are always candidates. Two models ([`FrontModel`]):
//! - `Planar`: the planar front of Kimmel & Sethian (first order; a few percent near sources).
//! - `Circular` (default): a virtual point source at the intersection of the circles of radius
//!   T_A about A and T_B about B in the plane of the triangle. Exact on flat meshes; on curved
//!   surfaces still first order, but far smaller errors (measured in `tests/geodesic.rs`: unit
//!   icosphere, max relative error 0.74% at subdivision 5, 1.3% at subdivision 4 — there only at
//!   the antipode, where all geodesics meet; ≤ 0.82% elsewhere).
//!
//! Obtuse corners (Kimmel & Sethian, "obtuse angles"): the triangle is unfolded across the
//! opposite edge, strip by strip, until a vertex V appears inside the section of directions
//! that split the obtuse angle at C into two acute angles; C is then updated from the two acute
//! virtual triangles (C, A, V) and (C, V, B). The virtual vertex is found once per corner, in
//! [`FastMarching::new`]. Obtuse corners for which none is found within 32 unfolded triangles
//! (next to the boundary) use edge updates only.
//!
//! Several sources: each vertex carries the label of the source its value came from, and a
//! triangle update only combines corners with the same label.

use std::collections::BinaryHeap;
use std::f64::consts::FRAC_PI_2;

use super::{MinItem, assert_sources};
use crate::map::SurfacePoint;
use crate::topology::NO_FACE;
use crate::trimesh::{TriMesh, dist};

/// Maximum number of triangles unfolded when looking for the virtual vertex of an obtuse corner.
const MAX_UNFOLD: usize = 32;

/// Corners with cos θ below this are treated as obtuse.
const OBTUSE_COS: f64 = -1e-9;

/// Local model of the front used in the triangle update of fast marching.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrontModel {
    /// A circular front: the update is the distance to the virtual point source S with
    /// |S − A| = T_A, |S − B| = T_B in the unfolded triangle plane. Exact for distances from a
    /// point on a flat mesh; more accurate near sources. Default.
    #[default]
    Circular,
    /// A planar front T(x) = T_C + g·(x − C), |g| = 1, fitted to T_A and T_B: the original update
    /// of Kimmel & Sethian 1998 (first order).
    Planar,
}

/// Precomputed split of an obtuse corner: the virtual vertex and the two acute sub-angles.
#[derive(Debug, Clone, Copy)]
struct Split {
    /// The real mesh vertex found by unfolding.
    vertex: u32,
    /// Its distance to C in the unfolded plane.
    len: f64,
    /// cos of the angle between CA and CV.
    cos_a: f64,
    /// cos of the angle between CV and CB.
    cos_b: f64,
}

/// Fast marching solver for one mesh: per-face edge lengths and angles, and the virtual vertices
/// of obtuse corners, computed once and reused for every source set.
#[derive(Debug)]
pub struct FastMarching<'a> {
    mesh: &'a TriMesh,
    model: FrontModel,
    /// `len[f][c]`: length of the edge of face f opposite corner c.
    len: Vec<[f64; 3]>,
    /// `cos[f][c]`: cosine of the angle at corner c of face f.
    cos: Vec<[f64; 3]>,
    /// Split of obtuse corners (`None` for acute/right corners and for obtuse corners where no
    /// virtual vertex was found, e.g. next to the boundary).
    split: Vec<[Option<Split>; 3]>,
    /// CSR list, per vertex V, of the (face, corner) pairs whose split uses V.
    virtual_offsets: Vec<usize>,
    virtual_users: Vec<(u32, u8)>,
    n_obtuse: usize,
    n_split: usize,
}

impl<'a> FastMarching<'a> {
    /// Precomputes the geometry of `mesh` with the default [`FrontModel`].
    pub fn new(mesh: &'a TriMesh) -> Self {
        Self::with_model(mesh, FrontModel::default())
    }

    /// Precomputes the geometry of `mesh` with the given local front model.
    pub fn with_model(mesh: &'a TriMesh, model: FrontModel) -> Self {
        let v = mesh.vertices();
        let nf = mesh.n_faces();
        let mut len = vec![[0.0; 3]; nf];
        let mut cos = vec![[0.0; 3]; nf];
        for (f, t) in mesh.faces().iter().enumerate() {
            for c in 0..3 {
                len[f][c] = dist(v[t[(c + 1) % 3] as usize], v[t[(c + 2) % 3] as usize]);
            }
            for c in 0..3 {
                let a = len[f][(c + 1) % 3];
                let b = len[f][(c + 2) % 3];
                let o = len[f][c];
                cos[f][c] = ((a * a + b * b - o * o) / (2.0 * a * b)).clamp(-1.0, 1.0);
            }
        }
        let mut split = vec![[None; 3]; nf];
        let mut n_obtuse = 0;
        let mut n_split = 0;
        for f in 0..nf {
            for c in 0..3 {
                if cos[f][c] < OBTUSE_COS {
                    n_obtuse += 1;
                    split[f][c] = find_split(mesh, &len, &cos, f, c);
                    if split[f][c].is_some() {
                        n_split += 1;
                    }
                }
            }
        }
        let mut counts = vec![0usize; mesh.n_vertices() + 1];
        for s in split.iter().flatten().flatten() {
            counts[s.vertex as usize + 1] += 1;
        }
        for i in 0..mesh.n_vertices() {
            counts[i + 1] += counts[i];
        }
        let mut fill = counts.clone();
        let mut users = vec![(0u32, 0u8); counts[mesh.n_vertices()]];
        for (f, sc) in split.iter().enumerate() {
            for (c, s) in sc.iter().enumerate() {
                if let Some(s) = s {
                    users[fill[s.vertex as usize]] = (f as u32, c as u8);
                    fill[s.vertex as usize] += 1;
                }
            }
        }
        Self {
            mesh,
            model,
            len,
            cos,
            split,
            virtual_offsets: counts,
            virtual_users: users,
            n_obtuse,
            n_split,
        }
    }

    /// The mesh this solver works on.
    pub fn mesh(&self) -> &'a TriMesh {
        self.mesh
    }

    /// Number of obtuse corners, and how many of them got a virtual vertex by unfolding (the
    /// others, next to the boundary, use edge updates only).
    pub fn obtuse_corners(&self) -> (usize, usize) {
        (self.n_obtuse, self.n_split)
    }

    /// Geodesic distances from the nearest of `sources`; `+inf` where unreachable.
    ///
    /// # Panics
    /// When a source is not a vertex of the mesh.
    #[track_caller]
    pub fn distances_from_vertices(&self, sources: &[u32]) -> Vec<f64> {
        assert_sources(self.mesh.n_vertices(), sources);
        let mut d = vec![f64::INFINITY; self.mesh.n_vertices()];
        let seeds: Vec<(u32, f64, u32)> = sources
            .iter()
            .enumerate()
            .map(|(i, &s)| (s, 0.0, i as u32))
            .collect();
        self.march_labeled(&mut d, &seeds);
        d
    }

    /// Geodesic distances from the nearest of the surface points `sources`. The three corners of
    /// each source's face start at their exact Euclidean distance to the point (in the face
    /// plane), as do the far vertices of the edge-adjacent faces whose unfolded straight segment
    /// to the point crosses the shared edge; the march proceeds from there.
    ///
    /// # Panics
    /// When a point's face is not a face of the mesh.
    #[track_caller]
    pub fn distances_from_points(&self, sources: &[SurfacePoint]) -> Vec<f64> {
        let mut d = vec![f64::INFINITY; self.mesh.n_vertices()];
        let mut seeds = Vec::with_capacity(3 * sources.len());
        for (i, p) in sources.iter().enumerate() {
            assert!(
                (p.face as usize) < self.mesh.n_faces(),
                "source point {i} is on face {} but the mesh has {} faces",
                p.face,
                self.mesh.n_faces()
            );
            self.point_seeds(p, i as u32, &mut seeds);
        }
        self.march_labeled(&mut d, &seeds);
        d
    }

    /// Seeds of a source point: the corners of its face at their Euclidean distance, and the
    /// third vertex of each edge-adjacent face at its distance in the unfolding of that face
    /// into the plane of the source face, when the straight segment crosses the shared edge
    /// (there the unfolded distance is the exact polyhedral geodesic distance; without this,
    /// an obtuse neighbour whose virtual triangle contains the point would be misjudged).
    fn point_seeds(&self, p: &SurfacePoint, label: u32, seeds: &mut Vec<(u32, f64, u32)>) {
        let f = p.face as usize;
        let t = self.mesh.faces()[f];
        let l = self.len[f];
        // Planar frame of the face: corner 0 at the origin, corner 1 on the x axis.
        let c1 = [l[2], 0.0];
        let c2 = [
            l[1] * self.cos[f][0],
            l[1] * (1.0 - self.cos[f][0].powi(2)).max(0.0).sqrt(),
        ];
        let q = [[0.0, 0.0], c1, c2];
        let w = p.bary;
        let s = [w[1] * c1[0] + w[2] * c2[0], w[1] * c1[1] + w[2] * c2[1]];
        for k in 0..3 {
            seeds.push((
                t[k],
                ((s[0] - q[k][0]).powi(2) + (s[1] - q[k][1]).powi(2)).sqrt(),
                label,
            ));
        }
        let topo = self.mesh.topology();
        let v = self.mesh.vertices();
        for k in 0..3 {
            // Edge opposite corner k, from corner k+1 to corner k+2.
            let (i1, i2) = ((k + 1) % 3, (k + 2) % 3);
            let e = topo.face_edges[f][k] as usize;
            let ef = topo.edge_faces[e];
            let nf = if ef[0] as usize == f { ef[1] } else { ef[0] };
            if nf == NO_FACE || nf as usize == f {
                continue;
            }
            let Some(&d) = self.mesh.faces()[nf as usize]
                .iter()
                .find(|&&x| x != t[i1] && x != t[i2])
            else {
                continue;
            };
            let r1 = dist(v[t[i1] as usize], v[d as usize]);
            let r2 = dist(v[t[i2] as usize], v[d as usize]);
            let Some(pd) = unfold(q[i1], q[i2], r1, r2, q[k]) else {
                continue;
            };
            // Does the segment s -> pd cross the segment q[i1] -> q[i2]?
            let cr = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
                (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
            };
            let (s1, s2) = (cr(s, pd, q[i1]), cr(s, pd, q[i2]));
            if s1 * s2 <= 0.0 {
                let dd = ((s[0] - pd[0]).powi(2) + (s[1] - pd[1]).powi(2)).sqrt();
                seeds.push((d, dd, label));
            }
        }
    }

    /// Lowers `dist` to `min(dist, distance from source)`, marching only through the region
    /// where the new source is closer (the incremental update used by farthest-point sampling).
    ///
    /// # Panics
    /// When `dist` does not have one entry per vertex or `source` is not a vertex.
    #[track_caller]
    pub fn add_source(&self, dist: &mut [f64], source: u32) {
        assert_sources(self.mesh.n_vertices(), &[source]);
        self.march(dist, &[(source, 0.0)]);
    }

    /// Lowers `dist` with a march started from `seeds` (`(vertex, initial distance)`), all
    /// seeds being parts of one source (e.g. the corners of the face holding a source point):
    /// vertices are only updated where the new value is smaller than the current one.
    ///
    /// # Panics
    /// When `dist` does not have one entry per vertex or a seed is not a vertex.
    #[track_caller]
    pub fn march(&self, dist: &mut [f64], seeds: &[(u32, f64)]) {
        let seeds: Vec<(u32, f64, u32)> = seeds.iter().map(|&(v, d)| (v, d, 0)).collect();
        self.march_labeled(dist, &seeds);
    }

    /// The march with `(vertex, initial distance, source label)` seeds. Each vertex records the
    /// label of the source its value came from, and triangle updates only combine corners with
    /// the same label (edge updates are always allowed): where the fronts of two sources meet, a
    /// virtual source fitted to both would be meaningless.
    #[track_caller]
    fn march_labeled(&self, dist: &mut [f64], seeds: &[(u32, f64, u32)]) {
        let n = self.mesh.n_vertices();
        assert_eq!(dist.len(), n, "one distance per vertex");
        let mut accepted = vec![false; n];
        let mut label = vec![u32::MAX; n];
        let mut heap = BinaryHeap::new();
        for &(s, d0, l) in seeds {
            assert!((s as usize) < n, "seed vertex {s} out of range");
            if d0 < dist[s as usize] {
                dist[s as usize] = d0;
                label[s as usize] = l;
                heap.push(MinItem { d: d0, v: s });
            }
        }
        let mut st = State {
            dist,
            accepted: &mut accepted,
            label: &mut label,
            heap: &mut heap,
        };
        let vf = self.mesh.vertex_faces();
        let faces = self.mesh.faces();
        while let Some(MinItem { d, v }) = st.heap.pop() {
            let vi = v as usize;
            if st.accepted[vi] || d > st.dist[vi] {
                continue;
            }
            st.accepted[vi] = true;
            for &f in vf.of(vi) {
                let t = faces[f as usize];
                for c in 0..3 {
                    if t[c] != v && !st.accepted[t[c] as usize] {
                        self.update_corner(f as usize, c, &mut st);
                    }
                }
            }
            for k in self.virtual_offsets[vi]..self.virtual_offsets[vi + 1] {
                let (f, c) = self.virtual_users[k];
                let t = faces[f as usize];
                if !st.accepted[t[c as usize] as usize] {
                    self.update_corner(f as usize, c as usize, &mut st);
                }
            }
        }
    }

    /// Updates corner c of face f from its accepted neighbours in that face.
    fn update_corner(&self, f: usize, c: usize, st: &mut State<'_>) {
        let t = self.mesh.faces()[f];
        let (vc, va, vb) = (
            t[c] as usize,
            t[(c + 1) % 3] as usize,
            t[(c + 2) % 3] as usize,
        );
        let b = self.len[f][(c + 2) % 3]; // |CA|
        let a = self.len[f][(c + 1) % 3]; // |CB|
        let (ka, kb) = (st.accepted[va], st.accepted[vb]);
        let (dist, label) = (&*st.dist, &*st.label);
        let mut best = (dist[vc], label[vc]);
        let mut offer = |x: f64, l: u32| {
            if x < best.0 {
                best = (x, l);
            }
        };
        if ka {
            offer(dist[va] + b, label[va]);
        }
        if kb {
            offer(dist[vb] + a, label[vb]);
        }
        match self.split[f][c] {
            Some(s) => {
                let vv = s.vertex as usize;
                if st.accepted[vv] {
                    let (tv, lv) = (dist[vv], label[vv]);
                    offer(tv + s.len, lv);
                    if ka
                        && label[va] == lv
                        && let Some(x) = self.triangle(dist[va], tv, b, s.len, s.cos_a)
                    {
                        offer(x, lv);
                    }
                    if kb
                        && label[vb] == lv
                        && let Some(x) = self.triangle(tv, dist[vb], s.len, a, s.cos_b)
                    {
                        offer(x, lv);
                    }
                }
            }
            None => {
                if ka
                    && kb
                    && label[va] == label[vb]
                    && let Some(x) = self.triangle(dist[va], dist[vb], b, a, self.cos[f][c])
                {
                    offer(x, label[va]);
                }
            }
        }
        if best.0 < st.dist[vc] {
            st.dist[vc] = best.0;
            st.label[vc] = best.1;
            st.heap.push(MinItem {
                d: best.0,
                v: vc as u32,
            });
        }
    }

    #[inline]
    fn triangle(&self, ta: f64, tb: f64, b: f64, a: f64, cos_c: f64) -> Option<f64> {
        match self.model {
            FrontModel::Planar => planar_update(ta, tb, b, a, cos_c),
            FrontModel::Circular => circular_update(ta, tb, b, a, cos_c),
        }
    }
}

/// Mutable state of one march.
struct State<'s> {
    dist: &'s mut [f64],
    accepted: &'s mut [bool],
    label: &'s mut [u32],
    heap: &'s mut BinaryHeap<MinItem>,
}

/// Geodesic distances from the nearest of `sources` by fast marching; `+inf` where unreachable.
/// Builds a [`FastMarching`] solver; keep one to answer many source sets on the same mesh.
///
/// # Panics
/// When a source is not a vertex of `mesh`.
#[track_caller]
pub fn fast_marching_distances(mesh: &TriMesh, sources: &[u32]) -> Vec<f64> {
    FastMarching::new(mesh).distances_from_vertices(sources)
}

// Both updates work in the plane of the triangle with C at the origin, A = (b, 0) and
// B = a (cos θ, sin θ). With M = [A; B] (rows) the Gram matrix is G = M Mᵀ =
// [[b², ab cos θ], [ab cos θ, a²]] and Q = G⁻¹ = adj(G) / det, det = a² b² sin² θ. Points are
// written X = Mᵀ λ (λ = coefficients on A and B); X lies in the cone of the corner iff λ ≥ 0.

/// Applies adj(G) to (x0, x1).
#[inline]
fn adj_mul(b: f64, a: f64, abc: f64, x0: f64, x1: f64) -> (f64, f64) {
    (a * a * x0 - abc * x1, -abc * x0 + b * b * x1)
}

/// Kimmel–Sethian planar-front update: T(x) = T_C + g·x with |g| = 1 through (A, T_A), (B, T_B).
/// With t = (T_A, T_B) and w = t − T_C 1, g = M⁻¹ w, so |g|² = wᵀ Q w = 1, a quadratic in T_C
/// (largest root). Causal iff the upwind direction −g = Mᵀ(−Q w) lies in the cone, i.e.
/// −Q w ≥ 0, and T_C ≥ max(T_A, T_B).
fn planar_update(ta: f64, tb: f64, b: f64, a: f64, cos_c: f64) -> Option<f64> {
    let abc = a * b * cos_c;
    let det = a * a * b * b * (1.0 - cos_c * cos_c);
    if det.is_nan() || det <= 0.0 {
        return None;
    }
    let alpha = a * a + b * b - 2.0 * abc; // det · 1ᵀQ1 = |AB|²
    let (q0, q1) = adj_mul(b, a, abc, ta, tb);
    let beta = q0 + q1; // det · 1ᵀQt
    let gamma = ta * q0 + tb * q1; // det · tᵀQt
    let disc = beta * beta - alpha * (gamma - det);
    if disc < 0.0 {
        return None;
    }
    let tc = (beta + disc.sqrt()) / alpha;
    let (l0, l1) = adj_mul(b, a, abc, ta - tc, tb - tc);
    let tol = 1e-12 * det.max(f64::MIN_POSITIVE) * (1.0 + tc * tc);
    if -l0 < -tol || -l1 < -tol || tc < ta.max(tb) {
        return None;
    }
    Some(tc)
}

/// Circular-front update: the virtual source S with |S − A| = T_A and |S − B| = T_B on the far
/// side of AB from C, and T_C = |S|. With S = Mᵀλ and s = |S|², G λ = (s 1 + r) / 2 where
/// r = (b² − T_A², a² − T_B²), and s = λᵀ G λ gives
/// (1ᵀQ1) s² + (2·1ᵀQr − 4) s + rᵀQr = 0 (largest root = the far intersection).
/// Causal iff λ ≥ 0 (S in the cone of the corner, so the segment SC crosses AB). T_C may be
/// below max(T_A, T_B) (C closer to S than A, e.g. next to a source inside a face); such a
/// value is still the distance to the fitted source, and C is then accepted right away.
fn circular_update(ta: f64, tb: f64, b: f64, a: f64, cos_c: f64) -> Option<f64> {
    let abc = a * b * cos_c;
    let det = a * a * b * b * (1.0 - cos_c * cos_c);
    if det.is_nan() || det <= 0.0 {
        return None;
    }
    let r0 = b * b - ta * ta;
    let r1 = a * a - tb * tb;
    let alpha = a * a + b * b - 2.0 * abc; // det · 1ᵀQ1
    let (q0, q1) = adj_mul(b, a, abc, r0, r1);
    let rho = q0 + q1; // det · 1ᵀQr
    let kappa = r0 * q0 + r1 * q1; // det · rᵀQr
    let bq = 2.0 * rho - 4.0 * det;
    let disc = bq * bq - 4.0 * alpha * kappa;
    if disc < 0.0 {
        return None;
    }
    let s = (-bq + disc.sqrt()) / (2.0 * alpha);
    if s <= 0.0 {
        return None;
    }
    let (l0, l1) = adj_mul(b, a, abc, s + r0, s + r1);
    let tol = 1e-12 * det * (1.0 + s);
    let tc = s.sqrt();
    if l0 < -tol || l1 < -tol {
        return None;
    }
    Some(tc)
}

/// Finds the virtual vertex of the obtuse corner c of face f by unfolding the strip of
/// triangles crossed by the section of directions that make an acute angle with both CA and CB.
fn find_split(
    mesh: &TriMesh,
    len: &[[f64; 3]],
    cos: &[[f64; 3]],
    f: usize,
    c: usize,
) -> Option<Split> {
    let topo = mesh.topology();
    let v = mesh.vertices();
    let t = mesh.faces()[f];
    let vc = t[c];
    let theta = cos[f][c].acos();
    let b = len[f][(c + 2) % 3];
    let a = len[f][(c + 1) % 3];
    // Section of split directions, as angles measured from CA.
    let (lo, hi) = (theta - FRAC_PI_2, FRAC_PI_2);
    // Current edge (p on the A side, q on the B side), their unfolded positions, the vertex
    // behind the edge, and the face behind it.
    let (mut p, mut q) = (t[(c + 1) % 3], t[(c + 2) % 3]);
    let (mut pp, mut pq) = ([b, 0.0], [a * theta.cos(), a * theta.sin()]);
    let mut behind = [0.0, 0.0];
    let mut face = f as u32;
    for _ in 0..MAX_UNFOLD {
        let e = topo.edge_index(p, q)? as usize;
        let ef = topo.edge_faces[e];
        let next = if ef[0] == face { ef[1] } else { ef[0] };
        if next == NO_FACE || next == face {
            return None;
        }
        let nt = mesh.faces()[next as usize];
        let d = *nt.iter().find(|&&x| x != p && x != q)?;
        if d == vc {
            return None;
        }
        let rp = dist(v[p as usize], v[d as usize]);
        let rq = dist(v[q as usize], v[d as usize]);
        let pd = unfold(pp, pq, rp, rq, behind)?;
        let phi = pd[1].atan2(pd[0]);
        if phi > lo && phi < hi {
            let l = (pd[0] * pd[0] + pd[1] * pd[1]).sqrt();
            return Some(Split {
                vertex: d,
                len: l,
                cos_a: phi.cos(),
                cos_b: (theta - phi).cos(),
            });
        }
        if phi <= lo {
            // The section passes on the B side of CD: continue across edge (d, q).
            behind = pp;
            p = d;
            pp = pd;
        } else {
            behind = pq;
            q = d;
            pq = pd;
        }
        face = next;
    }
    None
}

/// Position of the point at distance `rp` from `pp` and `rq` from `pq`, on the side of the line
/// (pp, pq) opposite to `behind`.
fn unfold(pp: [f64; 2], pq: [f64; 2], rp: f64, rq: f64, behind: [f64; 2]) -> Option<[f64; 2]> {
    let ex = [pq[0] - pp[0], pq[1] - pp[1]];
    let l = (ex[0] * ex[0] + ex[1] * ex[1]).sqrt();
    if l <= 0.0 {
        return None;
    }
    let e = [ex[0] / l, ex[1] / l];
    let x = (rp * rp - rq * rq + l * l) / (2.0 * l);
    let h = (rp * rp - x * x).max(0.0).sqrt();
    let nrm = [-e[1], e[0]];
    let side = nrm[0] * (behind[0] - pp[0]) + nrm[1] * (behind[1] - pp[1]);
    let s = if side > 0.0 { -1.0 } else { 1.0 };
    Some([
        pp[0] + x * e[0] + s * h * nrm[0],
        pp[1] + x * e[1] + s * h * nrm[1],
    ])
}
