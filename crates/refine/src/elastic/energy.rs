//! The thin-shell deformation energies of §4.3, evaluated on a fixed reference mesh and
//! deformed vertex positions (flat `[x0, y0, z0, x1, …]`, one triple per reference vertex),
//! each with its analytic gradient (checked against central differences in the tests):
//! - the non-linear membrane energy (4.7), Σ_t â_t W(G_t) with G_t = ĝ_t⁻¹ g_t and
//!   W(A) = μ/2 tr A + λ/4 det A − (μ/2 + λ/4) log det A − μ − λ/4, where log x is replaced
//!   below ε by its tangent log ε + (x − ε)/ε (§4.4.2), so W stays finite and C¹ for
//!   degenerate and flipped faces;
//! - the cosine bending energy (4.9), Σ_e (cos θ̂_e − cos θ_e)² l̂_e² / d̂_e, over the
//!   admissible edges (both adjacent faces non-degenerate, §4.4.2 "Masking edge sets");
//! - the Discrete Shells bending energy (4.8), Σ_e (θ̂_e − θ_e)² l̂_e² / d̂_e (for fig4.6).
//!
//! `TriMesh` is immutable and validated; the deformed positions change at every step, so
//! the reference quantities (areas, cotangents, flaps, weights) are computed once here.

use noniso_mesh::TriMesh;

use crate::error::{RefineError, Result};

/// Material constants of W (4.7) and the ε of its log extension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// μ (Lamé). Default 1 (every experiment of ch. 4).
    pub mu: f64,
    /// λ (Lamé). Default 1.
    pub lambda: f64,
    /// ε below which log det G is replaced by its tangent (§4.4.2; the value is not given:
    /// ours is 1e-4, an area ratio of 1e-2).
    pub log_eps: f64,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            mu: 1.0,
            lambda: 1.0,
            log_eps: 1e-4,
        }
    }
}

impl Material {
    /// W(A) from tr A and det A (4.7), with the log extension.
    pub fn w(&self, tr: f64, det: f64) -> f64 {
        let (mu, la, eps) = (self.mu, self.lambda, self.log_eps);
        let log = if det >= eps {
            det.ln()
        } else {
            eps.ln() + (det - eps) / eps
        };
        mu / 2.0 * tr + la / 4.0 * det - (mu / 2.0 + la / 4.0) * log - mu - la / 4.0
    }

    /// ∂W/∂det at det.
    fn dw_ddet(&self, det: f64) -> f64 {
        self.lambda / 4.0 - (self.mu / 2.0 + self.lambda / 4.0) / det.max(self.log_eps)
    }
}

/// Which bending energy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Bending {
    /// (4.9): (cos θ̂ − cos θ)², periodic and continuous (the thesis' choice).
    #[default]
    Cosine,
    /// (4.8) Discrete Shells: (θ̂ − θ)², discontinuous where faces pass through each other.
    DiscreteShells,
}

/// The weight d̂_e of an edge's bending term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BendingWeight {
    /// d̂_e = (â_t + â_t′)/3, as printed in §4.3.2.
    #[default]
    Thesis,
    /// d̂_e = â_t + â_t′, the weight of the public GOAST code (its periodic bending energy
    /// cites this paper): the thesis energy divided by 3.
    Goast,
}

/// An interior edge e = (i, j) with its two faces t_k = (i, j, k) and t_l = (j, i, l), in the
/// orientation of the mesh.
#[derive(Debug, Clone, Copy)]
struct Flap {
    /// i, j, k, l.
    v: [u32; 4],
    /// t_k, t_l.
    faces: [u32; 2],
    /// l̂_e² / d̂_e.
    weight: f64,
    /// cos θ̂_e.
    cos_ref: f64,
    /// θ̂_e.
    theta_ref: f64,
}

/// The reference state of one mesh: what (4.7)–(4.9) need of the undeformed surface.
#[derive(Debug, Clone)]
pub struct Reference {
    faces: Vec<[u32; 3]>,
    n: usize,
    /// â_t.
    area: Vec<f64>,
    /// cot θ̂ at the three corners.
    cot: Vec<[f64; 3]>,
    /// |N̂_t|² = 4 â_t².
    n2: Vec<f64>,
    flaps: Vec<Flap>,
    /// Lumped (barycentric) vertex areas, the norm (4.3).
    mass: Vec<f64>,
}

type V3 = [f64; 3];

#[inline]
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
fn scale(s: f64, a: V3) -> V3 {
    [s * a[0], s * a[1], s * a[2]]
}
#[inline]
fn at(x: &[f64], v: u32) -> V3 {
    let i = 3 * v as usize;
    [x[i], x[i + 1], x[i + 2]]
}

/// The corners x_i, x_j, x_k, x_l of a flap and the (unnormalized) normals N_k of t_k = (i, j, k)
/// and N_l of t_l = (j, i, l).
#[inline]
fn flap_geometry(x: &[f64], fl: &Flap) -> ([V3; 4], V3, V3) {
    let [i, j, k, l] = fl.v;
    let (xi, xj, xk, xl) = (at(x, i), at(x, j), at(x, k), at(x, l));
    let nk = cross(sub(xj, xi), sub(xk, xi));
    let nl = cross(sub(xi, xj), sub(xl, xj));
    ([xi, xj, xk, xl], nk, nl)
}

#[inline]
fn add_to(g: &mut [f64], v: u32, s: f64, a: V3) {
    let i = 3 * v as usize;
    g[i] += s * a[0];
    g[i + 1] += s * a[1];
    g[i + 2] += s * a[2];
}

/// Items per parallel chunk of an energy evaluation (below 2 chunks' worth it runs serially).
const CHUNK: usize = 2048;

/// Σ over `n` items of `f(range, grad)`, in parallel chunks; each chunk adds its gradient
/// into a buffer of its own, and the buffers are summed into `grad` in chunk order, so the
/// result does not depend on the scheduling.
fn par_sum<F>(n: usize, grad: Option<(&mut [f64], f64)>, f: F) -> f64
where
    F: Fn(std::ops::Range<usize>, Option<(&mut [f64], f64)>) -> f64 + Sync,
{
    use rayon::prelude::*;
    let threads = rayon::current_num_threads();
    if threads < 2 || n < 2 * CHUNK {
        return f(0..n, grad);
    }
    let parts = threads.min(n / CHUNK).max(2);
    let bounds: Vec<std::ops::Range<usize>> = (0..parts).map(|i| part(n, parts, i)).collect();
    match grad {
        None => bounds
            .into_par_iter()
            .map(|r| f(r, None))
            .collect::<Vec<_>>()
            .iter()
            .sum(),
        Some((g, s)) => {
            let len = g.len();
            let outs: Vec<(f64, Vec<f64>)> = bounds
                .into_par_iter()
                .map(|r| {
                    let mut local = vec![0.0; len];
                    let e = f(r, Some((&mut local, s)));
                    (e, local)
                })
                .collect();
            let mut e = 0.0;
            for (ei, local) in outs {
                e += ei;
                for (gi, li) in g.iter_mut().zip(&local) {
                    *gi += li;
                }
            }
            e
        }
    }
}

/// The `p`-th of `parts` near-equal consecutive ranges of `0..n`.
pub(crate) fn part(n: usize, parts: usize, p: usize) -> std::ops::Range<usize> {
    p * n / parts..(p + 1) * n / parts
}

/// Reusable buffers of the V-steps: the gradients of [`Reference::fused`], one per parallel
/// part but the first (which writes into the caller's gradient), and the face flags of the
/// admissible edge set.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch {
    grads: Vec<Vec<f64>>,
    /// Unit normal and 1/|N| per deformed face.
    normals: Vec<[f64; 4]>,
    /// Per part, the bending gradient's vector W_t per face (see [`Reference::fused`]).
    face_w: Vec<Vec<[f64; 3]>>,
    /// Per-face flags of [`Reference::update_admissible`].
    pub(crate) faces_ok: Vec<bool>,
}

/// Flattens vertex positions.
pub fn flatten(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter().flat_map(|p| p.iter().copied()).collect()
}

/// Groups flat positions into triples.
pub fn unflatten(x: &[f64]) -> Vec<[f64; 3]> {
    x.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// The dihedral angle θ at the flap and cos θ, from unit normals oriented alike (θ = 0 on a
/// flat flap; GOAST's sign: lifting x_k along n_k gives θ < 0). None when a face is degenerate.
fn dihedral(xi: V3, xj: V3, xk: V3, xl: V3) -> Option<(f64, f64)> {
    let nk = cross(sub(xj, xi), sub(xk, xi));
    let nl = cross(sub(xi, xj), sub(xl, xj));
    let (ak, al) = (dot(nk, nk).sqrt(), dot(nl, nl).sqrt());
    if !(ak > 0.0 && al > 0.0) {
        return None;
    }
    let (nk, nl) = (scale(1.0 / ak, nk), scale(1.0 / al, nl));
    let e = sub(xj, xi);
    let le = dot(e, e).sqrt();
    let c = dot(nk, nl);
    let s = dot(cross(nk, nl), e) / le;
    Some((s.atan2(c), c))
}

impl Reference {
    /// The reference quantities of `mesh` at `scale` × its positions (scale 1 for the mesh as
    /// it is), with the bending weight convention `weight`.
    ///
    /// # Errors
    /// `DegenerateReference` naming a face of zero area (the membrane energy divides by â).
    pub fn new(mesh: &TriMesh, weight: BendingWeight) -> Result<Self> {
        let x = flatten(mesh.vertices());
        let faces = mesh.faces().to_vec();
        let mut area = Vec::with_capacity(faces.len());
        let mut cot = Vec::with_capacity(faces.len());
        let mut n2 = Vec::with_capacity(faces.len());
        for (fi, f) in faces.iter().enumerate() {
            let p = [at(&x, f[0]), at(&x, f[1]), at(&x, f[2])];
            let nn = cross(sub(p[1], p[0]), sub(p[2], p[0]));
            let nn2 = dot(nn, nn);
            let a = 0.5 * nn2.sqrt();
            if !(a > 0.0 && a.is_finite()) {
                return Err(RefineError::DegenerateReference { face: fi, area: a });
            }
            let e = [sub(p[2], p[1]), sub(p[0], p[2]), sub(p[1], p[0])];
            let mut c = [0.0; 3];
            for q in 0..3 {
                c[q] = -dot(e[(q + 1) % 3], e[(q + 2) % 3]) / (2.0 * a);
            }
            area.push(a);
            cot.push(c);
            n2.push(nn2);
        }
        // Interior edges: the face holding i → j and the one holding j → i.
        let mut half: std::collections::HashMap<(u32, u32), (u32, u32)> =
            std::collections::HashMap::with_capacity(faces.len() * 3);
        for (fi, f) in faces.iter().enumerate() {
            for q in 0..3 {
                half.insert((f[q], f[(q + 1) % 3]), (fi as u32, f[(q + 2) % 3]));
            }
        }
        let mut flaps = Vec::new();
        for (fi, f) in faces.iter().enumerate() {
            for q in 0..3 {
                let (i, j, k) = (f[q], f[(q + 1) % 3], f[(q + 2) % 3]);
                if i > j {
                    continue;
                }
                let Some(&(g, l)) = half.get(&(j, i)) else {
                    continue;
                };
                let (xi, xj) = (at(&x, i), at(&x, j));
                let le2 = dot(sub(xj, xi), sub(xj, xi));
                let d = match weight {
                    BendingWeight::Thesis => (area[fi] + area[g as usize]) / 3.0,
                    BendingWeight::Goast => area[fi] + area[g as usize],
                };
                let (theta, c) = dihedral(xi, xj, at(&x, k), at(&x, l)).unwrap_or((0.0, 1.0));
                flaps.push(Flap {
                    v: [i, j, k, l],
                    faces: [fi as u32, g],
                    weight: le2 / d,
                    cos_ref: c,
                    theta_ref: theta,
                });
            }
        }
        Ok(Self {
            faces,
            n: mesh.n_vertices(),
            area,
            cot,
            n2,
            flaps,
            mass: mesh.vertex_dual_areas().to_vec(),
        })
    }

    /// Vertices.
    pub fn n_vertices(&self) -> usize {
        self.n
    }

    /// Interior edges (bending terms).
    pub fn n_flaps(&self) -> usize {
        self.flaps.len()
    }

    /// Faces.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// The lumped vertex areas (the diagonal of A in (4.3)).
    pub fn mass(&self) -> &[f64] {
        &self.mass
    }

    /// Reference face areas â_t.
    pub fn face_areas(&self) -> &[f64] {
        &self.area
    }

    /// The membrane energy W_mem (4.7) at positions `x`, adding its gradient into `grad`
    /// (scaled by `s`) when given.
    pub fn membrane(&self, m: &Material, x: &[f64], grad: Option<(&mut [f64], f64)>) -> f64 {
        par_sum(self.faces.len(), grad, |r, g| {
            self.membrane_range(m, x, r, g, None)
        })
    }

    /// The membrane terms of the faces in `range`; when `normals` is given (one slot per face
    /// of the range), it receives each face's unit normal and 1/|N| (zeros for a degenerate
    /// face), for [`Self::fused`]'s bending pass.
    fn membrane_range(
        &self,
        m: &Material,
        x: &[f64],
        range: std::ops::Range<usize>,
        grad: Option<(&mut [f64], f64)>,
        mut normals: Option<&mut [[f64; 4]]>,
    ) -> f64 {
        let mu = m.mu;
        let mut e = 0.0;
        let mut grad = grad;
        let first = range.start;
        for t in range {
            let f = &self.faces[t];
            let p = [at(x, f[0]), at(x, f[1]), at(x, f[2])];
            let a = self.area[t];
            let c = self.cot[t];
            let ed = [sub(p[2], p[1]), sub(p[0], p[2]), sub(p[1], p[0])];
            let tr =
                (c[0] * dot(ed[0], ed[0]) + c[1] * dot(ed[1], ed[1]) + c[2] * dot(ed[2], ed[2]))
                    / (2.0 * a);
            let nn = cross(ed[2], scale(-1.0, ed[1]));
            let nn2 = dot(nn, nn);
            let det = nn2 / self.n2[t];
            if let Some(out) = normals.as_mut() {
                let l = nn2.sqrt();
                out[t - first] = if l > 0.0 && l.is_finite() {
                    [nn[0] / l, nn[1] / l, nn[2] / l, 1.0 / l]
                } else {
                    [0.0; 4]
                };
            }
            e += a * m.w(tr, det);
            if let Some((g, s)) = grad.as_mut() {
                let cd = m.dw_ddet(det) / (2.0 * a);
                for q in 0..3 {
                    let (q1, q2) = ((q + 1) % 3, (q + 2) % 3);
                    let mut v = scale(c[q1] * mu / 2.0, sub(p[q], p[q2]));
                    let w = scale(c[q2] * mu / 2.0, sub(p[q], p[q1]));
                    let u = scale(cd, cross(nn, ed[q]));
                    for d in 0..3 {
                        v[d] += w[d] + u[d];
                    }
                    add_to(g, f[q], *s, v);
                }
            }
        }
        e
    }

    /// α W_mem + η W_bnd (over the flaps with `mask[e]` true) plus `extra(p, parts, grad)`,
    /// writing the gradient of the sum into `grad` (overwritten), in parallel parts: part p
    /// of `parts` takes its share of the faces, of the flaps and (through `extra`) of any
    /// further terms, adding into a gradient buffer of its own (the caller's `grad` for part
    /// 0); the buffers are summed in part order, so the result does not depend on the
    /// scheduling. The same sums as [`Self::membrane`] and [`Self::bending`] without
    /// allocating, which is what the V-steps repeat.
    ///
    /// The cosine bending runs in three passes instead of one loop over flaps: (A) per face,
    /// the membrane term and the unit normal n̂_t; (B) per flap, w (ĉ − c)² with c = n̂_k·n̂_l,
    /// and the vectors W_t += ∂/∂n̂_t projected, (I − n̂ n̂ᵀ) ∂/∂n̂_t / |N_t|, of both faces;
    /// (C) per face (a, b, c), ∇_a += (x_b − x_c) × W_t and cyclically. The gradient of a
    /// flap term is linear in those vectors, so each face's normal and its three cross
    /// products are computed once instead of once per adjacent flap.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn fused<F>(
        &self,
        m: &Material,
        kind: Bending,
        x: &[f64],
        mask: Option<&[bool]>,
        (alpha, eta): (f64, f64),
        grad: &mut [f64],
        scratch: &mut Scratch,
        extra: F,
    ) -> f64
    where
        F: Fn(usize, usize, &mut [f64]) -> f64 + Sync,
    {
        use rayon::prelude::*;
        let (nf, ne) = (self.faces.len(), self.flaps.len());
        let parts = rayon::current_num_threads().min(nf.max(ne) / CHUNK).max(1);
        let len = grad.len();
        scratch.grads.resize_with(parts - 1, Vec::new);
        let mut bufs: Vec<&mut [f64]> = Vec::with_capacity(parts);
        bufs.push(grad);
        for b in scratch.grads.iter_mut() {
            b.resize(len, 0.0);
            bufs.push(&mut b[..]);
        }
        let cosine = eta > 0.0 && kind == Bending::Cosine;
        let e: f64 = if !cosine {
            let run = |p: usize, buf: &mut [f64]| -> f64 {
                buf.fill(0.0);
                let mut e = alpha
                    * self.membrane_range(m, x, part(nf, parts, p), Some((&mut *buf, alpha)), None);
                if eta > 0.0 {
                    e += eta
                        * self.bending_range(
                            kind,
                            x,
                            mask,
                            part(ne, parts, p),
                            Some((&mut *buf, eta)),
                        );
                }
                e + extra(p, parts, buf)
            };
            bufs.par_iter_mut()
                .enumerate()
                .map(|(p, b)| run(p, b))
                .collect::<Vec<f64>>()
                .iter()
                .sum()
        } else {
            // (A) membrane and normals.
            scratch.normals.resize(nf, [0.0; 4]);
            let mut chunks: Vec<&mut [[f64; 4]]> = Vec::with_capacity(parts);
            let mut rest = &mut scratch.normals[..];
            for p in 0..parts {
                let (a, b) = rest.split_at_mut(part(nf, parts, p).len());
                chunks.push(a);
                rest = b;
            }
            let e_mem: Vec<f64> = bufs
                .par_iter_mut()
                .zip(chunks.par_iter_mut())
                .enumerate()
                .map(|(p, (b, nc))| {
                    b.fill(0.0);
                    alpha
                        * self.membrane_range(
                            m,
                            x,
                            part(nf, parts, p),
                            Some((&mut **b, alpha)),
                            Some(&mut **nc),
                        )
                })
                .collect();
            // (B) flaps.
            scratch.face_w.resize_with(parts, Vec::new);
            let normals = &scratch.normals;
            let e_bnd: Vec<f64> = scratch
                .face_w
                .par_iter_mut()
                .enumerate()
                .map(|(p, w)| {
                    w.clear();
                    w.resize(nf, [0.0; 3]);
                    eta * self.cosine_flaps(normals, mask, part(ne, parts, p), w, eta)
                })
                .collect();
            // (C) the vectors W_t to vertex gradients, and the extra terms.
            let face_w = &scratch.face_w;
            let e_extra: Vec<f64> = bufs
                .par_iter_mut()
                .enumerate()
                .map(|(p, b)| {
                    for t in part(nf, parts, p) {
                        let mut w = [0.0; 3];
                        for fw in face_w {
                            for d in 0..3 {
                                w[d] += fw[t][d];
                            }
                        }
                        if w == [0.0; 3] {
                            continue;
                        }
                        let f = self.faces[t];
                        let q = [at(x, f[0]), at(x, f[1]), at(x, f[2])];
                        add_to(b, f[0], 1.0, cross(sub(q[1], q[2]), w));
                        add_to(b, f[1], 1.0, cross(sub(q[2], q[0]), w));
                        add_to(b, f[2], 1.0, cross(sub(q[0], q[1]), w));
                    }
                    extra(p, parts, b)
                })
                .collect();
            e_mem.iter().sum::<f64>() + e_bnd.iter().sum::<f64>() + e_extra.iter().sum::<f64>()
        };
        let (first, rest) = bufs.split_first_mut().expect("one part or more");
        for b in rest {
            for (gi, bi) in first.iter_mut().zip(b.iter()) {
                *gi += bi;
            }
        }
        e
    }

    /// Pass (B) of [`Self::fused`]: the cosine bending terms of the flaps in `range` from
    /// the faces' unit normals, adding s × each term's gradient with respect to the two
    /// normals, projected and divided by |N|, into `w` (per face).
    fn cosine_flaps(
        &self,
        normals: &[[f64; 4]],
        mask: Option<&[bool]>,
        range: std::ops::Range<usize>,
        w: &mut [[f64; 3]],
        s: f64,
    ) -> f64 {
        let mut e = 0.0;
        for idx in range {
            if let Some(m) = mask
                && !m[idx]
            {
                continue;
            }
            let fl = &self.flaps[idx];
            let [tk, tl] = fl.faces.map(|t| t as usize);
            let (a, b) = (normals[tk], normals[tl]);
            if a[3] == 0.0 || b[3] == 0.0 {
                continue;
            }
            let (nk, nl) = ([a[0], a[1], a[2]], [b[0], b[1], b[2]]);
            let c = dot(nk, nl);
            let r = fl.cos_ref - c;
            e += fl.weight * r * r;
            let f = -2.0 * fl.weight * r * s;
            for d in 0..3 {
                w[tk][d] += f * a[3] * (nl[d] - c * nk[d]);
                w[tl][d] += f * b[3] * (nk[d] - c * nl[d]);
            }
        }
        e
    }

    /// Which interior edges are admissible at `x` (§4.4.2): both adjacent faces have an area
    /// of at least `rel` × their reference area, and a finite normal.
    pub fn admissible(&self, x: &[f64], rel: f64) -> Vec<bool> {
        let mut out = Vec::new();
        self.update_admissible(x, rel, &mut Vec::new(), &mut out);
        out
    }

    /// [`Self::admissible`] into `mask` (resized), with `faces_ok` as a reusable buffer;
    /// true when `mask` changed.
    pub(crate) fn update_admissible(
        &self,
        x: &[f64],
        rel: f64,
        faces_ok: &mut Vec<bool>,
        mask: &mut Vec<bool>,
    ) -> bool {
        faces_ok.clear();
        faces_ok.extend(self.faces.iter().enumerate().map(|(t, f)| {
            // |N|² against (2 rel â)²: the area test without a square root per face.
            let nn = cross(sub(at(x, f[1]), at(x, f[0])), sub(at(x, f[2]), at(x, f[0])));
            let n2 = dot(nn, nn);
            let min = 2.0 * rel * self.area[t];
            n2.is_finite() && n2 >= min * min && n2 > 0.0
        }));
        let mut changed = mask.len() != self.flaps.len();
        mask.resize(self.flaps.len(), false);
        for (m, fl) in mask.iter_mut().zip(&self.flaps) {
            let v = faces_ok[fl.faces[0] as usize] && faces_ok[fl.faces[1] as usize];
            changed |= *m != v;
            *m = v;
        }
        changed
    }

    /// Fraction of interior edges folded at `x`: the two adjacent faces' normals make an
    /// obtuse angle (cos θ_e < 0) where the reference's make an acute one (cos θ̂_e > 0). Such
    /// folds sit near a stationary point of the cosine bending term (4.9) (its gradient vanishes
    /// at a full fold, θ_e = π), so the V-steps rarely undo them: a start with many folds is
    /// what §4.6 warns against. Flaps with a degenerate face are not counted.
    pub fn folded_fraction(&self, x: &[f64]) -> f64 {
        if self.flaps.is_empty() {
            return 0.0;
        }
        let folded = self
            .flaps
            .iter()
            .filter(|fl| {
                let (_, nk, nl) = flap_geometry(x, fl);
                fl.cos_ref > 0.0 && dot(nk, nl) < 0.0
            })
            .count();
        folded as f64 / self.flaps.len() as f64
    }

    /// The bending energy (`kind`) over the flaps with `mask[e]` true (all when `mask` is
    /// None; a flap with a degenerate face is skipped then), adding its gradient × `s` into
    /// `grad` when given.
    pub fn bending(
        &self,
        kind: Bending,
        x: &[f64],
        mask: Option<&[bool]>,
        grad: Option<(&mut [f64], f64)>,
    ) -> f64 {
        par_sum(self.flaps.len(), grad, |r, g| {
            self.bending_range(kind, x, mask, r, g)
        })
    }

    fn bending_range(
        &self,
        kind: Bending,
        x: &[f64],
        mask: Option<&[bool]>,
        range: std::ops::Range<usize>,
        grad: Option<(&mut [f64], f64)>,
    ) -> f64 {
        let mut e = 0.0;
        let mut grad = grad;
        for idx in range {
            let fl = &self.flaps[idx];
            if let Some(m) = mask
                && !m[idx]
            {
                continue;
            }
            let [i, j, k, l] = fl.v;
            let ([xi, xj, xk, xl], nk, nl) = flap_geometry(x, fl);
            let (lk, ll) = (dot(nk, nk).sqrt(), dot(nl, nl).sqrt());
            if !(lk > 0.0 && ll > 0.0 && lk.is_finite() && ll.is_finite()) {
                continue;
            }
            let (nk, nl) = (scale(1.0 / lk, nk), scale(1.0 / ll, nl));
            match kind {
                Bending::Cosine => {
                    let c = dot(nk, nl);
                    let r = fl.cos_ref - c;
                    e += fl.weight * r * r;
                    if let Some((g, s)) = grad.as_mut() {
                        // ∂ w (ĉ − c)² = −2 w (ĉ − c) ∂c; ∂⟨n, v⟩/∂x_q = (x_{q+1} − x_{q+2}) × (I − nnᵀ) v / |N|
                        // for the triangle (a, b, c) in cyclic order.
                        let f = -2.0 * fl.weight * r * *s;
                        let wk = scale(1.0 / lk, sub(nl, scale(dot(nk, nl), nk)));
                        let wl = scale(1.0 / ll, sub(nk, scale(dot(nk, nl), nl)));
                        // t_k = (i, j, k)
                        add_to(g, i, f, cross(sub(xj, xk), wk));
                        add_to(g, j, f, cross(sub(xk, xi), wk));
                        add_to(g, k, f, cross(sub(xi, xj), wk));
                        // t_l = (j, i, l)
                        add_to(g, j, f, cross(sub(xi, xl), wl));
                        add_to(g, i, f, cross(sub(xl, xj), wl));
                        add_to(g, l, f, cross(sub(xj, xi), wl));
                    }
                }
                Bending::DiscreteShells => {
                    let ev = sub(xj, xi);
                    let le2 = dot(ev, ev);
                    let le = le2.sqrt();
                    let theta = (dot(cross(nk, nl), ev) / le).atan2(dot(nk, nl));
                    let r = fl.theta_ref - theta;
                    e += fl.weight * r * r;
                    if let Some((g, s)) = grad.as_mut() {
                        let f = -2.0 * fl.weight * r * *s;
                        // |N| = 2A.
                        let gk = scale(-le / lk, nk);
                        let gl = scale(-le / ll, nl);
                        let gi = {
                            let a = dot(sub(xk, xj), ev) / le2;
                            let b = dot(sub(xl, xj), ev) / le2;
                            [
                                a * gk[0] + b * gl[0],
                                a * gk[1] + b * gl[1],
                                a * gk[2] + b * gl[2],
                            ]
                        };
                        let gj = {
                            let a = dot(sub(xi, xk), ev) / le2;
                            let b = dot(sub(xi, xl), ev) / le2;
                            [
                                a * gk[0] + b * gl[0],
                                a * gk[1] + b * gl[1],
                                a * gk[2] + b * gl[2],
                            ]
                        };
                        add_to(g, i, f, gi);
                        add_to(g, j, f, gj);
                        add_to(g, k, f, gk);
                        add_to(g, l, f, gl);
                    }
                }
            }
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use noniso_mesh::fixtures;
    use rand::rngs::SmallRng;
    use rand::{Rng, SeedableRng};

    /// The fused pass of the V-steps sums the same terms as the separate energies, on a mesh
    /// large enough to be split into parts (and serially on one thread), with an extra term
    /// that each part adds for its share of the rows.
    #[test]
    fn fused_evaluation_equals_the_separate_terms() {
        let mesh = fixtures::bumpy_sphere(4, 0.2);
        let r = Reference::new(&mesh, BendingWeight::Thesis).expect("reference");
        assert!(r.faces.len() >= 2 * CHUNK);
        let mut rng = SmallRng::seed_from_u64(3);
        let x: Vec<f64> = flatten(mesh.vertices())
            .iter()
            .map(|v| v * 1.3 + rng.random_range(-0.02..0.02))
            .collect();
        let mask: Vec<bool> = (0..r.n_flaps()).map(|e| e % 7 != 0).collect();
        let m = Material::default();
        let (alpha, eta) = (20.0, 0.3);
        let n = r.n_vertices();
        let sq = |p: usize, parts: usize, g: &mut [f64]| -> f64 {
            part(3 * n, parts, p)
                .map(|i| {
                    g[i] += 2.0 * x[i];
                    x[i] * x[i]
                })
                .sum()
        };
        for kind in [Bending::Cosine, Bending::DiscreteShells] {
            let mut g_ref = vec![0.0; 3 * n];
            let e_ref = alpha * r.membrane(&m, &x, Some((&mut g_ref, alpha)))
                + eta * r.bending(kind, &x, Some(&mask), Some((&mut g_ref, eta)))
                + sq(0, 1, &mut g_ref);
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("pool");
                let mut g = vec![f64::NAN; 3 * n];
                let mut scratch = Scratch::default();
                let e = pool.install(|| {
                    // Twice, so the second pass reuses dirty buffers.
                    let mut e = 0.0;
                    for _ in 0..2 {
                        e = r.fused(
                            &m,
                            kind,
                            &x,
                            Some(&mask),
                            (alpha, eta),
                            &mut g,
                            &mut scratch,
                            sq,
                        );
                    }
                    e
                });
                assert_eq!(scratch.grads.len(), threads - 1);
                assert!(
                    (e - e_ref).abs() <= 1e-12 * e_ref.abs(),
                    "{kind:?}: {e} vs {e_ref}"
                );
                let scale = g_ref.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let diff = g
                    .iter()
                    .zip(&g_ref)
                    .fold(0.0f64, |a, (u, v)| a.max((u - v).abs()));
                assert!(
                    diff <= 1e-12 * scale,
                    "{kind:?}, {threads} threads: {diff} of {scale}"
                );
            }
        }
    }
}
