//! Dense candidate-face search for high dimensions: the elimination of App. A.2 driven by
//! all query–vertex distances computed at once with matrix products (§2.2.3, App. A.2).
//!
//! For a block of queries, `‖v‖² + ‖b‖² − 2 v·b` is formed for every vertex by one dense
//! product (faer), with a rounding bound δ. With Δmin² ≤ min_v D̃²_v + δ as the initial upper
//! bound U, a face f can hold the minimizer only if every corner c passes the App. A.2 test in
//! its per-corner form `|A_c − b| − r_c(f) ≤ √U`, r_c(f) being the longest edge of f at c (the
//! farthest point of a triangle from a corner is another corner; the thesis' form
//! δmin(f) − lmax(f) ≤ Δmin is implied). Faces are grouped by their first corner so that whole
//! groups are skipped with one test per vertex. For surviving faces the point–triangle problem
//! is solved in O(1) from the three corner distances: for barycentric weights w,
//! `|Σ w_i A_i − b|² = Σ w_i |A_i − b|² − Σ_{i<j} w_i w_j |A_i − A_j|²`, so the Gram form of
//! `point_triangle` follows from `D = (D²_b − D²_a − |e0|²)/2`, `E = (D²_c − D²_a − |e1|²)/2`,
//! `F = D²_a`, and an error δ on each corner distance changes the minimum by at most δ. The
//! same identity gives a second O(1) lower bound, decisive for queries far from the surface
//! (where the A.2 test loses a whole edge length): since `Σ_{i<j} w_i w_j |A_i − A_j|²` is at
//! most ρ², the squared radius of the smallest ball enclosing the triangle,
//! `min_w |Σ w_i A_i − b|² ≥ min_i |A_i − b|² − ρ²`, and only faces passing it are solved. Every
//! face within 2δ (plus a margin) of the best approximate minimum is then solved exactly in
//! R^k, which makes the result identical to the exhaustive search.

use crate::point_triangle::{FaceGram, query_gram, solve_gram};
use faer::{Accum, MatMut, MatRef, Par};

/// Faces grouped by their first corner, with the per-corner radii of App. A.2.
#[derive(Debug, Clone)]
pub(crate) struct DenseIndex {
    /// CSR start of the faces owned by each vertex (face f is owned by `faces[f][0]`).
    pub start: Vec<u32>,
    pub owned: Vec<u32>,
    /// Vertices owning at least one face, ascending, and the largest `r_0(f)` over the faces
    /// each owns.
    pub owners: Vec<u32>,
    pub owners_r: Vec<f64>,
    /// 0 for vertices used by a face, +∞ for unreferenced ones (they are not mesh points).
    pub penalty: Vec<f64>,
    /// `r_c(f)` for the three corners of each face.
    pub corner_radius: Vec<[f64; 3]>,
    /// Squared radius of the smallest ball enclosing each face (slightly inflated).
    pub rho2: Vec<f64>,
    /// Squared norms of all vertex rows.
    pub norms: Vec<f64>,
    pub max_norm: f64,
}

impl DenseIndex {
    pub fn new(faces: &[[u32; 3]], coords: &[f64], k: usize) -> Self {
        let n = coords.len() / k;
        let row = |v: u32| &coords[v as usize * k..(v as usize + 1) * k];
        let corner_radius: Vec<[f64; 3]> = faces
            .iter()
            .map(|f| {
                let ab = crate::point_triangle::sq_dist(row(f[0]), row(f[1])).sqrt();
                let bc = crate::point_triangle::sq_dist(row(f[1]), row(f[2])).sqrt();
                let ca = crate::point_triangle::sq_dist(row(f[2]), row(f[0])).sqrt();
                let infl = 1.0 + 1e-12;
                [ab.max(ca) * infl, ab.max(bc) * infl, bc.max(ca) * infl]
            })
            .collect();
        let rho2: Vec<f64> = faces
            .iter()
            .map(|f| {
                let g = crate::point_triangle::face_gram(row(f[0]), row(f[1]), row(f[2]));
                let bc = crate::point_triangle::sq_dist(row(f[1]), row(f[2]));
                let l2 = g.a.max(g.c).max(bc);
                let det = g.a * g.c - g.b * g.b;
                // Acute triangle: circumradius² = |e0|²|e1|²|e1 − e0|² / (4 det); otherwise
                // (or degenerate) half the longest edge. Jung's bound l²/3 caps both.
                let acute = g.b >= 0.0 && g.a - g.b >= 0.0 && g.c - g.b >= 0.0;
                let r2 = if acute && det > 1e-12 * g.a * g.c {
                    (g.a * g.c * bc / (4.0 * det)).min(l2 / 3.0)
                } else {
                    l2 / 4.0
                };
                r2 * (1.0 + 1e-9) + 1e-15 * l2
            })
            .collect();
        let mut count = vec![0u32; n + 1];
        for f in faces {
            count[f[0] as usize + 1] += 1;
        }
        for v in 0..n {
            count[v + 1] += count[v];
        }
        let start = count.clone();
        let mut fill = count;
        let mut owned = vec![0u32; faces.len()];
        let mut owner_radius = vec![0.0f64; n];
        for (fi, f) in faces.iter().enumerate() {
            let v = f[0] as usize;
            owned[fill[v] as usize] = fi as u32;
            fill[v] += 1;
            owner_radius[v] = owner_radius[v].max(corner_radius[fi][0]);
        }
        let owners: Vec<u32> = (0..n as u32)
            .filter(|&v| start[v as usize + 1] > start[v as usize])
            .collect();
        let owners_r = owners.iter().map(|&v| owner_radius[v as usize]).collect();
        let mut penalty = vec![f64::INFINITY; n];
        for f in faces {
            for &v in f {
                penalty[v as usize] = 0.0;
            }
        }
        let norms: Vec<f64> = coords
            .chunks_exact(k)
            .map(|r| r.iter().map(|x| x * x).sum())
            .collect();
        let max_norm = norms.iter().copied().fold(0.0, f64::max);
        Self {
            start,
            owned,
            owners,
            owners_r,
            penalty,
            corner_radius,
            rho2,
            norms,
            max_norm,
        }
    }
}

/// Result of the dense search for one query.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DenseHit {
    pub face: u32,
    pub s: f64,
    pub t: f64,
    /// Faces whose triangle problem was solved (O(1) form or exactly).
    pub examined: u32,
    /// Faces solved exactly in R^k.
    pub refined: u32,
}

/// Per-thread buffers.
#[derive(Debug, Default)]
pub(crate) struct DenseScratch {
    pub d2: Vec<f64>,
    cands: Vec<(f64, u32)>,
}

/// Runs the dense search for the block `q` (internal units, row-major, `nq × k`).
pub(crate) fn dense_block(
    idx: &DenseIndex,
    faces: &[[u32; 3]],
    grams: &[FaceGram],
    coords: &[f64],
    k: usize,
    lmax2_global: f64,
    q: &[f64],
    sc: &mut DenseScratch,
    out: &mut Vec<DenseHit>,
) {
    let nq = q.len() / k;
    let nv = coords.len() / k;
    if sc.d2.len() < nq * nv {
        sc.d2.resize(nq * nv, 0.0);
    }
    {
        let qm = MatRef::from_row_major_slice(q, nq, k);
        let vm = MatRef::from_row_major_slice(coords, nv, k);
        let dm = MatMut::from_row_major_slice_mut(&mut sc.d2[..nq * nv], nq, nv);
        faer::linalg::matmul::matmul(dm, Accum::Replace, qm, vm.transpose(), -2.0, Par::Seq);
    }
    let row_of = |v: u32| &coords[v as usize * k..(v as usize + 1) * k];
    out.clear();
    for i in 0..nq {
        let p = &q[i * k..(i + 1) * k];
        let qn: f64 = p.iter().map(|x| x * x).sum();
        // Rounding bound of the expanded squared distances (generous for k up to thousands).
        let delta = 1e-11 * (qn + idx.max_norm) + f64::MIN_POSITIVE;
        // Complete the squared distances (each within δ of the exact value) and take an upper
        // bound on Δmin² (hence on the optimum) over the vertices owning faces
        // (points of the mesh, so any subset gives a valid bound).
        let row = &mut sc.d2[i * nv..(i + 1) * nv];
        let mut mins = [f64::INFINITY; 4];
        for ((x4, n4), p4) in row
            .chunks_mut(4)
            .zip(idx.norms.chunks(4))
            .zip(idx.penalty.chunks(4))
        {
            for l in 0..x4.len() {
                x4[l] += n4[l] + qn;
                let y = x4[l] + p4[l];
                mins[l] = if y < mins[l] { y } else { mins[l] };
            }
        }
        let mut ub = mins[0].min(mins[1]).min(mins[2]).min(mins[3]);
        let margin = |x: f64| 1e-12 * (x.abs() + lmax2_global);
        ub += delta + margin(ub);
        let row = &*row;
        // App. A.2 per corner without square roots: |A_c − b| − r > √U  ⇔
        // |A_c − b|² > (√U + r)², with |A_c − b|² bounded below by D̃² − δ.
        let fails = |d2: f64, r: f64, sub: f64| d2 - delta > (sub + r) * (sub + r);
        let mut best = f64::INFINITY;
        let mut examined = 0u32;
        sc.cands.clear();
        let mut sub = ub.sqrt();
        const CHUNK: usize = 8;
        let no = idx.owners.len();
        let mut j0 = 0;
        while j0 < no {
            let j1 = (j0 + CHUNK).min(no);
            // Branch-free screening of a chunk of owners with the current bound (it only
            // shrinks, so a stale value is conservative); exact per-owner test below.
            let mut any = false;
            for j in j0..j1 {
                let r = idx.owners_r[j];
                any |= row[idx.owners[j] as usize] - delta <= (sub + r) * (sub + r);
            }
            if !any {
                j0 = j1;
                continue;
            }
            for j in j0..j1 {
                let v = idx.owners[j] as usize;
                let (s0, s1) = (idx.start[v] as usize, idx.start[v + 1] as usize);
                if fails(row[v], idx.owners_r[j], sub) {
                    continue;
                }
                for &f in &idx.owned[s0..s1] {
                    let fv = faces[f as usize];
                    let r = idx.corner_radius[f as usize];
                    let (da, db, dc) = (
                        row[fv[0] as usize],
                        row[fv[1] as usize],
                        row[fv[2] as usize],
                    );
                    if fails(da, r[0], sub) || fails(db, r[1], sub) || fails(dc, r[2], sub) {
                        continue;
                    }
                    if da.min(db).min(dc) - delta - idx.rho2[f as usize] > ub {
                        continue;
                    }
                    let g = &grams[f as usize];
                    let (_, _, qt) =
                        solve_gram(g, 0.5 * (db - da - g.a), 0.5 * (dc - da - g.c), da);
                    examined += 1;
                    let lim = best + 2.0 * delta + 2.0 * margin(best);
                    if qt <= lim || best.is_infinite() {
                        sc.cands.push((qt, f));
                        if qt < best {
                            best = qt;
                            ub = ub.min(qt + delta + margin(qt));
                            sub = ub.sqrt();
                            if sc.cands.len() > 32 {
                                let lim = best + 2.0 * delta + 2.0 * margin(best);
                                sc.cands.retain(|c| c.0 <= lim);
                            }
                        }
                    }
                }
            }
            j0 = j1;
        }
        let lim = best + 2.0 * delta + 2.0 * margin(best);
        let mut hit = (f64::INFINITY, u32::MAX, 0.0, 0.0);
        let mut refined = 0u32;
        for &(qt, f) in &sc.cands {
            if qt > lim {
                continue;
            }
            refined += 1;
            let [a, b, c] = faces[f as usize].map(row_of);
            let (d, e, ff) = query_gram(p, a, b, c);
            let (s, t, qq) = solve_gram(&grams[f as usize], d, e, ff);
            if qq < hit.0 || (qq == hit.0 && f < hit.1) {
                hit = (qq, f, s, t);
            }
        }
        out.push(DenseHit {
            face: hit.1,
            s: hit.2,
            t: hit.3,
            examined,
            refined,
        });
    }
}
