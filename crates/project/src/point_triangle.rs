//! Exact projection of a point onto a triangle in R^k (§2.2.3: "a straightforward
//! generalization to R^k of the algorithm that projects a point to a triangle", Eberly).
//!
//! The triangle `a + s e0 + t e1`, `s, t >= 0`, `s + t <= 1`, with `e0 = b - a`, `e1 = c - a`,
//! is parametrized in 2-D whatever k is: with `d = a - p` the squared distance is the quadratic
//! `Q(s, t) = A s² + 2B st + C t² + 2D s + 2E t + F` with the Gram entries `A = e0·e0`,
//! `B = e0·e1`, `C = e1·e1`, `D = e0·d`, `E = e1·d`, `F = d·d`. Its unconstrained minimizer
//! solves the 2 × 2 Gram system; when that point is outside the triangle (or the triangle is
//! degenerate, det = AC − B² ≈ 0) the minimizer of the convex problem lies on the boundary and
//! is the best of the three clamped edge projections, which are well defined for any triangle
//! (a zero-length edge collapses to its vertex).

/// Relative threshold on `det / (A C) = sin²(angle between e0 and e1)` under which the Gram
/// system is considered singular and only the boundary is searched.
const SINGULAR: f64 = 1e-13;
/// Relative threshold under which both the interior solution and the boundary are evaluated
/// (near-degenerate triangles, where the interior solve loses accuracy).
const NEAR_SINGULAR: f64 = 1e-6;

/// Squared length `A`, `B`, `C` of the face-constant part of the Gram system.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FaceGram {
    pub a: f64,
    pub b: f64,
    pub c: f64,
}

/// Evaluates `Q(s, t)` from the Gram entries.
#[inline(always)]
fn quad(g: &FaceGram, d: f64, e: f64, f: f64, s: f64, t: f64) -> f64 {
    s * (g.a * s + g.b * t + 2.0 * d) + t * (g.b * s + g.c * t + 2.0 * e) + f
}

/// Minimizes `Q` over the triangle; returns `(s, t, Q(s, t))`, with `Q` clamped at zero.
///
/// `d = e0·(a − p)`, `e = e1·(a − p)`, `f = |a − p|²`.
#[inline(always)]
pub(crate) fn solve_gram(g: &FaceGram, d: f64, e: f64, f: f64) -> (f64, f64, f64) {
    let FaceGram { a, b, c } = *g;
    let det = a * c - b * b;
    let scale = a * c;
    let mut best = (f64::NAN, f64::NAN, f64::INFINITY);
    let mut need_boundary = true;
    if a > 0.0 && c > 0.0 && det > SINGULAR * scale {
        let s = (b * e - c * d) / det;
        let t = (b * d - a * e) / det;
        if s >= 0.0 && t >= 0.0 && s + t <= 1.0 {
            best = (s, t, quad(g, d, e, f, s, t).max(0.0));
            need_boundary = det <= NEAR_SINGULAR * scale;
        }
    }
    if need_boundary {
        // Edge a-b (t = 0).
        let s = if a > 0.0 {
            (-d / a).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = quad(g, d, e, f, s, 0.0).max(0.0);
        if q < best.2 {
            best = (s, 0.0, q);
        }
        // Edge a-c (s = 0).
        let t = if c > 0.0 {
            (-e / c).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = quad(g, d, e, f, 0.0, t).max(0.0);
        if q < best.2 {
            best = (0.0, t, q);
        }
        // Edge b-c: point b + u (c − b), i.e. s = 1 − u, t = u.
        let len2 = a - 2.0 * b + c;
        let gdot = e - d + b - a; // (b − p)·(c − b)
        let u = if len2 > 0.0 {
            (-gdot / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = quad(g, d, e, f, 1.0 - u, u).max(0.0);
        if q < best.2 {
            best = (1.0 - u, u, q);
        }
    }
    best
}

/// Gram entries of the triangle `(a, b, c)` (face-constant part).
#[inline]
pub(crate) fn face_gram(a: &[f64], b: &[f64], c: &[f64]) -> FaceGram {
    let (mut aa, mut bb, mut cc) = (0.0, 0.0, 0.0);
    for i in 0..a.len() {
        let e0 = b[i] - a[i];
        let e1 = c[i] - a[i];
        aa += e0 * e0;
        bb += e0 * e1;
        cc += e1 * e1;
    }
    FaceGram {
        a: aa,
        b: bb,
        c: cc,
    }
}

/// Lanes of the multi-accumulator kernels below: independent partial sums let the compiler
/// keep several products in flight (and use SIMD registers) without reassociating a single
/// floating-point sum, so the results are deterministic.
const LANES: usize = 4;

/// Query-dependent Gram entries `(D, E, F)` for the point `p` and the triangle `(a, b, c)`.
#[inline(always)]
pub(crate) fn query_gram(p: &[f64], a: &[f64], b: &[f64], c: &[f64]) -> (f64, f64, f64) {
    let n = p.len();
    let (a, b, c) = (&a[..n], &b[..n], &c[..n]);
    let (mut d, mut e, mut f) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let m = n - n % LANES;
    for i in (0..m).step_by(LANES) {
        for l in 0..LANES {
            let ai = a[i + l];
            let di = ai - p[i + l];
            d[l] += (b[i + l] - ai) * di;
            e[l] += (c[i + l] - ai) * di;
            f[l] += di * di;
        }
    }
    let (mut d0, mut e0, mut f0) = (0.0, 0.0, 0.0);
    for i in m..n {
        let di = a[i] - p[i];
        d0 += (b[i] - a[i]) * di;
        e0 += (c[i] - a[i]) * di;
        f0 += di * di;
    }
    let red = |x: [f64; LANES], t: f64| (x[0] + x[1]) + (x[2] + x[3]) + t;
    (red(d, d0), red(e, e0), red(f, f0))
}

/// `(|p − c|², (p − c)·e1, (p − c)·e2)`: the three sums of a ball-tree node test.
#[inline(always)]
pub(crate) fn node_sums(p: &[f64], c: &[f64], e1: &[f64], e2: &[f64]) -> (f64, f64, f64) {
    let n = p.len();
    let (c, e1, e2) = (&c[..n], &e1[..n], &e2[..n]);
    let (mut s, mut t, mut u) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
    let m = n - n % LANES;
    for i in (0..m).step_by(LANES) {
        for l in 0..LANES {
            let d = p[i + l] - c[i + l];
            s[l] += d * d;
            t[l] += d * e1[i + l];
            u[l] += d * e2[i + l];
        }
    }
    let (mut s0, mut t0, mut u0) = (0.0, 0.0, 0.0);
    for i in m..n {
        let d = p[i] - c[i];
        s0 += d * d;
        t0 += d * e1[i];
        u0 += d * e2[i];
    }
    let red = |x: [f64; LANES], t: f64| (x[0] + x[1]) + (x[2] + x[3]) + t;
    (red(s, s0), red(t, t0), red(u, u0))
}

/// Squared distance between `p` and the point with barycentric weights `w` on `(a, b, c)`,
/// evaluated directly (no cancellation from the Gram form).
#[inline]
pub(crate) fn sq_dist_bary(p: &[f64], a: &[f64], b: &[f64], c: &[f64], w: [f64; 3]) -> f64 {
    let mut s = 0.0;
    for i in 0..p.len() {
        let x = w[0] * a[i] + w[1] * b[i] + w[2] * c[i] - p[i];
        s += x * x;
    }
    s
}

/// Squared Euclidean distance between two k-vectors.
#[inline(always)]
pub(crate) fn sq_dist(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len();
    let y = &y[..n];
    let mut s = [0.0; LANES];
    let m = n - n % LANES;
    for i in (0..m).step_by(LANES) {
        for l in 0..LANES {
            let d = x[i + l] - y[i + l];
            s[l] += d * d;
        }
    }
    let mut s0 = 0.0;
    for i in m..n {
        let d = x[i] - y[i];
        s0 += d * d;
    }
    (s[0] + s[1]) + (s[2] + s[3]) + s0
}

/// Projects `p` onto the triangle `(a, b, c)` in R^k; returns the barycentric weights of the
/// closest point (non-negative, summing to one) and the squared distance.
///
/// Works for any triangle, including degenerate ones (collinear or coincident corners): the
/// closest point is then found on the best edge or vertex. The squared distance is evaluated
/// directly from the closest point, so it is accurate even for points on the triangle.
///
/// # Panics
/// If the four slices do not have the same length.
#[track_caller]
pub fn project_point_triangle(p: &[f64], a: &[f64], b: &[f64], c: &[f64]) -> ([f64; 3], f64) {
    let k = p.len();
    assert!(
        a.len() == k && b.len() == k && c.len() == k,
        "project_point_triangle: point and corners must have the same dimension"
    );
    let g = face_gram(a, b, c);
    let (d, e, f) = query_gram(p, a, b, c);
    let (s, t, _) = solve_gram(&g, d, e, f);
    let w = bary_from_st(s, t);
    (w, sq_dist_bary(p, a, b, c, w))
}

/// Barycentric weights `(1 − s − t, s, t)`, with the first clamped at zero against rounding.
#[inline]
pub(crate) fn bary_from_st(s: f64, t: f64) -> [f64; 3] {
    [(1.0 - s - t).max(0.0), s, t]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::SmallRng;
    use rand::{Rng, SeedableRng};

    fn randv(rng: &mut SmallRng, k: usize, s: f64) -> Vec<f64> {
        (0..k).map(|_| rng.random_range(-s..s)).collect()
    }

    /// Euclidean projection of a 3-vector onto the probability simplex (sort-based).
    fn simplex_proj(y: [f64; 3]) -> [f64; 3] {
        let mut u = y;
        u.sort_by(|a, b| b.total_cmp(a));
        let mut css = 0.0;
        let mut theta = 0.0;
        for (j, &uj) in u.iter().enumerate() {
            css += uj;
            let th = (css - 1.0) / (j as f64 + 1.0);
            if uj - th > 0.0 {
                theta = th;
            }
        }
        y.map(|x| (x - theta).max(0.0))
    }

    /// Independent (slow) reference: the better of a dense barycentric grid search and
    /// accelerated projected gradient descent on the simplex.
    fn grid_min(p: &[f64], a: &[f64], b: &[f64], c: &[f64], n: usize) -> f64 {
        let mut best = f64::INFINITY;
        for i in 0..=n {
            for j in 0..=(n - i) {
                let s = i as f64 / n as f64;
                let t = j as f64 / n as f64;
                best = best.min(sq_dist_bary(p, a, b, c, [1.0 - s - t, s, t]));
            }
        }
        let v = [a, b, c];
        let mut g = [[0.0; 3]; 3];
        let mut h = [0.0; 3];
        for i in 0..3 {
            for j in 0..3 {
                g[i][j] = (0..p.len()).map(|d| v[i][d] * v[j][d]).sum();
            }
            h[i] = (0..p.len()).map(|d| v[i][d] * p[d]).sum();
        }
        let lip = 2.0
            * (0..3)
                .map(|i| g[i].iter().map(|x| x.abs()).sum::<f64>())
                .fold(0.0, f64::max);
        let (mut w, mut y) = ([1.0 / 3.0; 3], [1.0 / 3.0; 3]);
        let mut tk: f64 = 1.0;
        for _ in 0..20000 {
            let grad: Vec<f64> = (0..3)
                .map(|i| 2.0 * ((0..3).map(|j| g[i][j] * y[j]).sum::<f64>() - h[i]))
                .collect();
            let wn = simplex_proj([0, 1, 2].map(|i| y[i] - grad[i] / lip));
            let tn = 0.5 * (1.0 + (1.0 + 4.0 * tk * tk).sqrt());
            y = [0, 1, 2].map(|i| wn[i] + (tk - 1.0) / tn * (wn[i] - w[i]));
            w = wn;
            tk = tn;
        }
        best.min(sq_dist_bary(p, a, b, c, w))
    }

    #[test]
    fn matches_grid_search_for_k_2_to_300() {
        let mut rng = SmallRng::seed_from_u64(7);
        let mut interior = 0;
        for &k in &[2usize, 3, 4, 6, 16, 30, 100, 300] {
            for trial in 0..12 {
                let a = randv(&mut rng, k, 1.0);
                let b = randv(&mut rng, k, 1.0);
                let c = randv(&mut rng, k, 1.0);
                // Mix of points near the triangle's plane and far away.
                let s = if trial % 2 == 0 { 0.3 } else { 2.0 };
                let mut p = randv(&mut rng, k, s);
                let (u, v) = (rng.random::<f64>(), rng.random::<f64>());
                for i in 0..k {
                    p[i] += a[i] + u * (b[i] - a[i]) * 0.7 + v * (c[i] - a[i]) * 0.3;
                }
                let (w, q) = project_point_triangle(&p, &a, &b, &c);
                assert!(w.iter().all(|&x| x >= 0.0), "{w:?}");
                assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                if w.iter().all(|&x| x > 1e-9) {
                    interior += 1;
                }
                let reference = grid_min(&p, &a, &b, &c, 100);
                assert!(
                    q <= reference + 1e-12 * (1.0 + reference),
                    "k={k}: {q} > {reference}"
                );
                assert!(
                    q >= reference - 1e-9 * (1.0 + reference),
                    "k={k}: {q} << grid {reference}"
                );
                // The reported distance is the distance to the reported point.
                assert!((q - sq_dist_bary(&p, &a, &b, &c, w)).abs() <= 1e-14 * (1.0 + q));
            }
        }
        assert!(
            interior > 5,
            "the interior case was not exercised ({interior})"
        );
    }

    #[test]
    fn first_order_optimality_in_high_dimension() {
        // KKT check: at the minimizer x*, (p − x*)·(y − x*) <= 0 for every corner y.
        let mut rng = SmallRng::seed_from_u64(11);
        for &k in &[3usize, 30, 300] {
            for _ in 0..50 {
                let a = randv(&mut rng, k, 1.0);
                let b = randv(&mut rng, k, 1.0);
                let c = randv(&mut rng, k, 1.0);
                let p = randv(&mut rng, k, 1.5);
                let (w, _) = project_point_triangle(&p, &a, &b, &c);
                let x: Vec<f64> = (0..k)
                    .map(|i| w[0] * a[i] + w[1] * b[i] + w[2] * c[i])
                    .collect();
                for y in [&a, &b, &c] {
                    let g: f64 = (0..k).map(|i| (p[i] - x[i]) * (y[i] - x[i])).sum();
                    assert!(g <= 1e-10, "k={k}: KKT violated by {g}");
                }
            }
        }
    }

    #[test]
    fn interior_point_is_its_own_projection() {
        let a = [0.0, 0.0, 0.0, 1.0];
        let b = [1.0, 0.0, 0.0, 1.0];
        let c = [0.0, 1.0, 0.0, 1.0];
        let p = [0.25, 0.5, 0.0, 1.0];
        let (w, q) = project_point_triangle(&p, &a, &b, &c);
        assert!(q < 1e-30);
        assert!((w[0] - 0.25).abs() < 1e-15 && (w[1] - 0.25).abs() < 1e-15);
        // Lifted out of the plane by a known offset orthogonal to it.
        let p = [0.25, 0.5, 3.0, 1.0];
        let (w2, q2) = project_point_triangle(&p, &a, &b, &c);
        assert!((q2 - 9.0).abs() < 1e-14);
        assert_eq!(w, w2);
    }

    #[test]
    fn degenerate_triangles() {
        let mut rng = SmallRng::seed_from_u64(3);
        for &k in &[2usize, 3, 17] {
            for _ in 0..30 {
                let a = randv(&mut rng, k, 1.0);
                let b = randv(&mut rng, k, 1.0);
                let p = randv(&mut rng, k, 1.5);
                // Collinear: c on the line through a and b (beyond b), and a needle
                // triangle whose third corner is off the line by 1e-9.
                let c: Vec<f64> = (0..k).map(|i| a[i] + 1.7 * (b[i] - a[i])).collect();
                let mut c2 = c.clone();
                c2[0] += 1e-9;
                // Exact segment reference: projection of p onto segment a-c.
                let seg = |p: &[f64], x: &[f64], y: &[f64]| {
                    let l2 = sq_dist(x, y);
                    let t = if l2 > 0.0 {
                        ((0..k).map(|i| (p[i] - x[i]) * (y[i] - x[i])).sum::<f64>() / l2)
                            .clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let z: Vec<f64> = (0..k).map(|i| x[i] + t * (y[i] - x[i])).collect();
                    sq_dist(p, &z)
                };
                let reference = seg(&p, &a, &c);
                for cc in [&c, &c2] {
                    let (w, q) = project_point_triangle(&p, &a, &b, cc);
                    assert!(w.iter().all(|x| x.is_finite() && *x >= 0.0));
                    assert!(
                        (q - reference).abs() < 1e-7 * (1.0 + reference),
                        "{q} vs {reference}"
                    );
                }
                // Two coincident corners, and all three coincident.
                let (_, q) = project_point_triangle(&p, &a, &a, &b);
                assert!((q - seg(&p, &a, &b)).abs() < 1e-12 * (1.0 + q));
                let (w, q) = project_point_triangle(&p, &a, &a, &a);
                assert!((q - sq_dist(&p, &a)).abs() < 1e-12 * (1.0 + q));
                assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            }
        }
    }
}
