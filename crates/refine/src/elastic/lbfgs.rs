//! A lean L-BFGS with a strong-Wolfe line search (Nocedal & Wright, Alg. 7.4 for the
//! two-loop recursion, Alg. 3.5/3.6 for bracketing and zoom with safeguarded cubic
//! interpolation), for the V-steps of Alg. 4.1.
//!
//! The thesis used BFGS with Armijo backtracking (ε = 1e-8, at most 50 iterations, §4.4.2).
//! The curvature condition of a Wolfe search keeps every accepted pair with sᵀy > 0, so the
//! inverse-Hessian model stays positive definite; Armijo-only backtracking does not, and was
//! seen to stall L-BFGS (issue of this method). Every accepted step lowers the objective, so
//! a V-step never raises the energy.

use std::time::Instant;

/// What the minimizer needs of an objective.
pub trait Objective {
    /// f(x), writing ∇f(x) into `g` (overwritten).
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64;
    /// Called after every accepted step; returns true when the objective changed (the
    /// admissible edge set of the bending energy), so f and ∇f are re-evaluated at x.
    fn accepted(&mut self, _x: &[f64]) -> bool {
        false
    }
}

/// Options of [`minimize`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LbfgsOptions {
    /// Pairs (s, y) kept. Default 20.
    pub memory: usize,
    /// Iterations at most. Default 50 (§4.4.2).
    pub max_iterations: usize,
    /// Stop when ‖∇f‖₂ ≤ this. Default 1e-8 (§4.4.2's ε).
    pub grad_tol: f64,
    /// Sufficient decrease c1. Default 1e-4.
    pub c1: f64,
    /// Curvature c2 (strong Wolfe). Default 0.9.
    pub c2: f64,
    /// Objective evaluations per line search at most. Default 20.
    pub max_line_evals: usize,
}

impl Default for LbfgsOptions {
    fn default() -> Self {
        Self {
            memory: 10,
            max_iterations: 50,
            grad_tol: 1e-8,
            c1: 1e-4,
            c2: 0.9,
            max_line_evals: 20,
        }
    }
}

/// Why the minimizer stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LbfgsStop {
    /// ‖∇f‖ ≤ grad_tol.
    Gradient,
    /// max_iterations reached.
    Iterations,
    /// No step along the search direction (even steepest descent) lowered f.
    LineSearch,
}

/// Report of one minimization.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LbfgsReport {
    /// Accepted steps.
    pub iterations: usize,
    /// Objective evaluations (with gradient), all of them.
    pub evaluations: usize,
    /// Of those, the re-evaluations after an accepted step changed the objective
    /// ([`Objective::accepted`]).
    pub refreshes: usize,
    /// Line searches that found no lower f (each followed by a steepest-descent retry, or the
    /// stop [`LbfgsStop::LineSearch`] when the failed one already was steepest descent).
    pub failed_line_searches: usize,
    /// f at the start.
    pub f0: f64,
    /// f at the end.
    pub f: f64,
    /// ‖∇f‖ at the end.
    pub grad_norm: f64,
    /// Why it stopped.
    pub stop: LbfgsStop,
    /// Seconds inside the objective.
    pub eval_s: f64,
    /// Seconds in total.
    pub total_s: f64,
}

/// aᵀb with eight independent partial sums (a single running sum is one dependent add per
/// element, the latency bound that made the two-loop recursion cost half an evaluation).
fn dotp(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

struct Counted<'a, O: Objective> {
    obj: &'a mut O,
    evals: usize,
    eval_s: f64,
}

impl<O: Objective> Counted<'_, O> {
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        let t = Instant::now();
        let f = self.obj.eval(x, g);
        self.eval_s += t.elapsed().as_secs_f64();
        self.evals += 1;
        if f.is_finite() { f } else { f64::INFINITY }
    }
}

/// Minimizer of the cubic through (a, fa, da), (b, fb, db), safeguarded into the interval less
/// 1 % of its width at each end (bisection when the cubic has no minimizer).
fn cubic(a: f64, fa: f64, da: f64, b: f64, fb: f64, db: f64) -> f64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    let w = hi - lo;
    let d1 = da + db - 3.0 * (fa - fb) / (a - b);
    let disc = d1 * d1 - da * db;
    let mid = 0.5 * (a + b);
    if !disc.is_finite() || disc < 0.0 || !fb.is_finite() {
        return mid;
    }
    let d2 = (b - a).signum() * disc.sqrt();
    let t = b - (b - a) * (db + d2 - d1) / (db - da + 2.0 * d2);
    if !t.is_finite() {
        return mid;
    }
    // Safeguard: stay inside the bracket, at least 1 % of its width from its ends, so that a
    // stiff objective (its minimum far below the trial step) still shrinks the step 100-fold
    // per evaluation instead of halving it.
    t.clamp(lo + 0.01 * w, hi - 0.01 * w)
}

/// A point of the line search: step, f, directional derivative.
#[derive(Clone, Copy)]
struct Pt {
    a: f64,
    f: f64,
    d: f64,
}

/// The curvature pairs (s, y) of an L-BFGS run, to start a later run of a nearby objective
/// with them ([`minimize_from`]) instead of a scaled identity.
#[derive(Debug, Clone, Default)]
pub struct LbfgsMemory {
    s: Vec<Vec<f64>>,
    y: Vec<Vec<f64>>,
    rho: Vec<f64>,
}

impl LbfgsMemory {
    /// Pairs held.
    pub fn len(&self) -> usize {
        self.s.len()
    }
    /// True when no pair is held.
    pub fn is_empty(&self) -> bool {
        self.s.is_empty()
    }
}

/// Minimizes `obj` from `x` (overwritten with the result).
pub fn minimize<O: Objective>(obj: &mut O, x: &mut [f64], o: &LbfgsOptions) -> LbfgsReport {
    minimize_from(obj, x, o, &mut LbfgsMemory::default())
}

/// [`minimize`] starting from the curvature pairs in `memory` (of the same dimension, or
/// empty), which is left holding this run's pairs. A stale pair costs at most one steepest-
/// descent restart: a first direction that is not a descent direction clears the memory.
pub fn minimize_from<O: Objective>(
    obj: &mut O,
    x: &mut [f64],
    o: &LbfgsOptions,
    memory: &mut LbfgsMemory,
) -> LbfgsReport {
    let t0 = Instant::now();
    let n = x.len();
    let mut c = Counted {
        obj,
        evals: 0,
        eval_s: 0.0,
    };
    let mut g = vec![0.0; n];
    let mut f = c.eval(x, &mut g);
    let f0 = f;
    if memory.s.first().is_some_and(|s| s.len() != n) {
        *memory = LbfgsMemory::default();
    }
    let LbfgsMemory {
        s: s_hist,
        y: y_hist,
        rho,
    } = memory;
    while s_hist.len() > o.memory.max(1) {
        s_hist.remove(0);
        y_hist.remove(0);
        rho.remove(0);
    }
    let mut d = vec![0.0; n];
    let mut xt = vec![0.0; n];
    let mut gt = vec![0.0; n];
    let mut iterations = 0;
    let mut stop = LbfgsStop::Iterations;
    let mut alpha_buf = vec![0.0; o.memory.max(1)];
    let mut refreshes = 0;
    let mut failed_line_searches = 0;
    let mut spare: Option<(Vec<f64>, Vec<f64>)> = None;
    while iterations < o.max_iterations {
        let gn = dotp(&g, &g).sqrt();
        if gn <= o.grad_tol || !f.is_finite() {
            stop = LbfgsStop::Gradient;
            break;
        }
        // Two-loop recursion: d = −H ∇f.
        d.copy_from_slice(&g);
        let m = s_hist.len();
        for i in (0..m).rev() {
            let a = rho[i] * dotp(&s_hist[i], &d);
            alpha_buf[i] = a;
            for (dj, yj) in d.iter_mut().zip(&y_hist[i]) {
                *dj -= a * yj;
            }
        }
        let h0 = if m > 0 {
            dotp(&s_hist[m - 1], &y_hist[m - 1]) / dotp(&y_hist[m - 1], &y_hist[m - 1])
        } else {
            // First step: a step of length ~1/‖∇f‖ × |f| or 1 unit, whichever smaller.
            (1.0 / gn).min(f.abs().max(1e-12) / (gn * gn))
        };
        for dj in d.iter_mut() {
            *dj *= h0;
        }
        for i in 0..m {
            let b = rho[i] * dotp(&y_hist[i], &d);
            for (dj, sj) in d.iter_mut().zip(&s_hist[i]) {
                *dj += (alpha_buf[i] - b) * sj;
            }
        }
        for dj in d.iter_mut() {
            *dj = -*dj;
        }
        let mut dphi0 = dotp(&g, &d);
        if dphi0.is_nan() || dphi0 >= 0.0 {
            // Not a descent direction (a stale memory): restart with steepest descent.
            s_hist.clear();
            y_hist.clear();
            rho.clear();
            let h = (1.0 / gn).min(f.abs().max(1e-12) / (gn * gn));
            for (dj, gj) in d.iter_mut().zip(&g) {
                *dj = -h * gj;
            }
            dphi0 = dotp(&g, &d);
        }
        let found = line_search(&mut c, x, f, &d, dphi0, o, &mut xt, &mut gt);
        let Some(ft) = found else {
            failed_line_searches += 1;
            if s_hist.is_empty() {
                stop = LbfgsStop::LineSearch;
                break;
            }
            // Retry once from steepest descent.
            s_hist.clear();
            y_hist.clear();
            rho.clear();
            continue;
        };
        // s = xt − x, y = gt − g, in spare buffers (those of the last pair dropped or
        // rejected), so that a full memory allocates nothing.
        let (mut s, mut y) = spare.take().unwrap_or_else(|| (vec![0.0; n], vec![0.0; n]));
        s.resize(n, 0.0);
        y.resize(n, 0.0);
        for (si, (a, b)) in s.iter_mut().zip(xt.iter().zip(x.iter())) {
            *si = a - b;
        }
        for (yi, (a, b)) in y.iter_mut().zip(gt.iter().zip(&g)) {
            *yi = a - b;
        }
        let sy = dotp(&s, &y);
        x.copy_from_slice(&xt);
        g.copy_from_slice(&gt);
        f = ft;
        iterations += 1;
        if sy > 1e-16 * dotp(&y, &y).max(f64::MIN_POSITIVE) {
            if s_hist.len() >= o.memory.max(1) {
                rho.remove(0);
                spare = Some((s_hist.remove(0), y_hist.remove(0)));
            }
            rho.push(1.0 / sy);
            s_hist.push(s);
            y_hist.push(y);
        } else {
            spare = Some((s, y));
        }
        if c.obj.accepted(x) {
            f = c.eval(x, &mut g);
            refreshes += 1;
        }
    }
    let grad_norm = dotp(&g, &g).sqrt();
    if stop == LbfgsStop::Iterations && grad_norm <= o.grad_tol {
        stop = LbfgsStop::Gradient;
    }
    LbfgsReport {
        iterations,
        evaluations: c.evals,
        refreshes,
        failed_line_searches,
        f0,
        f,
        grad_norm,
        stop,
        eval_s: c.eval_s,
        total_s: t0.elapsed().as_secs_f64(),
    }
}

fn probe<O: Objective>(
    c: &mut Counted<'_, O>,
    x: &[f64],
    d: &[f64],
    a: f64,
    xt: &mut [f64],
    gt: &mut [f64],
) -> Pt {
    for ((t, xi), di) in xt.iter_mut().zip(x).zip(d) {
        *t = xi + a * di;
    }
    let f = c.eval(xt, gt);
    Pt {
        a,
        f,
        d: if f.is_finite() { dotp(gt, d) } else { f64::NAN },
    }
}

/// Strong-Wolfe line search along `d` from x; on success xt, gt hold the accepted point and
/// its f is returned. When the evaluation budget runs out, the best point with sufficient
/// decrease found so far is accepted; None when there is none.
fn line_search<O: Objective>(
    c: &mut Counted<'_, O>,
    x: &[f64],
    f0: f64,
    d: &[f64],
    dphi0: f64,
    o: &LbfgsOptions,
    xt: &mut [f64],
    gt: &mut [f64],
) -> Option<f64> {
    let armijo = |p: &Pt| p.f <= f0 + o.c1 * p.a * dphi0;
    let curvature = |p: &Pt| p.d.abs() <= -o.c2 * dphi0;
    let mut best: Option<Pt> = None;
    let mut last_a;
    let mut evals = 0;
    let mut prev = Pt {
        a: 0.0,
        f: f0,
        d: dphi0,
    };
    let mut a = 1.0;
    let (mut lo, mut hi);
    loop {
        let p = probe(c, x, d, a, xt, gt);
        evals += 1;
        last_a = p.a;
        if armijo(&p) && best.is_none_or(|b| p.f < b.f) {
            best = Some(p);
        }
        if !p.f.is_finite() || !armijo(&p) || (evals > 1 && p.f >= prev.f) {
            lo = prev;
            hi = p;
            break;
        }
        if curvature(&p) {
            return Some(p.f);
        }
        if p.d >= 0.0 {
            lo = p;
            hi = prev;
            break;
        }
        if evals >= o.max_line_evals {
            // Still descending after doubling: take the last (best) point.
            return Some(p.f);
        }
        prev = p;
        a *= 2.0;
    }
    // Zoom between lo (sufficient decrease, lowest f so far) and hi.
    while evals < o.max_line_evals && (hi.a - lo.a).abs() > 1e-14 * lo.a.abs().max(hi.a.abs()) {
        let at = if hi.f.is_finite() && hi.d.is_finite() {
            cubic(lo.a, lo.f, lo.d, hi.a, hi.f, hi.d)
        } else {
            // A non-finite end: shrink towards lo.
            lo.a + 0.1 * (hi.a - lo.a)
        };
        let p = probe(c, x, d, at, xt, gt);
        evals += 1;
        last_a = p.a;
        if armijo(&p) && best.is_none_or(|b| p.f < b.f) {
            best = Some(p);
        }
        if !p.f.is_finite() || !armijo(&p) || p.f >= lo.f {
            hi = p;
        } else {
            if curvature(&p) {
                return Some(p.f);
            }
            if p.d * (hi.a - lo.a) >= 0.0 {
                hi = lo;
            }
            lo = p;
        }
    }
    // Budget spent: accept the best point with sufficient decrease, if any.
    let b = best.filter(|b| b.f < f0)?;
    if b.a != last_a {
        return Some(probe(c, x, d, b.a, xt, gt).f);
    }
    Some(b.f)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Rosenbrock function in n dimensions.
    struct Rosen;
    impl Objective for Rosen {
        fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
            let n = x.len();
            g.iter_mut().for_each(|v| *v = 0.0);
            let mut f = 0.0;
            for i in 0..n - 1 {
                let a = x[i + 1] - x[i] * x[i];
                let b = 1.0 - x[i];
                f += 100.0 * a * a + b * b;
                g[i] += -400.0 * x[i] * a - 2.0 * b;
                g[i + 1] += 200.0 * a;
            }
            f
        }
    }

    #[test]
    fn rosenbrock_converges_to_the_minimum() {
        let mut x = vec![-1.2, 1.0, -1.2, 1.0, -1.2, 1.0];
        let o = LbfgsOptions {
            max_iterations: 500,
            ..LbfgsOptions::default()
        };
        let r = minimize(&mut Rosen, &mut x, &o);
        assert_eq!(r.stop, LbfgsStop::Gradient, "{r:?}");
        for v in &x {
            assert!((v - 1.0).abs() < 1e-6, "{x:?}");
        }
        // Each accepted step lowered f; far fewer evaluations than steepest descent needs.
        assert!(r.f < 1e-12 && r.evaluations < 400, "{r:?}");
    }

    /// A shifted quadratic ½ Σ d_i (x_i − c_i)² (c = 0 for the plain one).
    struct Quad(Vec<f64>, Vec<f64>);
    impl Quad {
        fn centred(d: Vec<f64>) -> Self {
            let n = d.len();
            Quad(d, vec![0.0; n])
        }
    }
    impl Objective for Quad {
        fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
            let mut f = 0.0;
            for (((gi, xi), di), ci) in g.iter_mut().zip(x).zip(&self.0).zip(&self.1) {
                *gi = di * (xi - ci);
                f += 0.5 * di * (xi - ci) * (xi - ci);
            }
            f
        }
    }

    /// A quadratic with condition number 1e4: within the paper's 50-iteration budget L-BFGS
    /// must do far better than steepest descent with exact line searches.
    #[test]
    fn ill_conditioned_quadratic_within_the_paper_budget() {
        let n = 100;
        let diag: Vec<f64> = (0..n)
            .map(|i| 10f64.powf(4.0 * i as f64 / (n - 1) as f64))
            .collect();
        let mut x = vec![1.0; n];
        let r = minimize(
            &mut Quad::centred(diag.clone()),
            &mut x,
            &LbfgsOptions::default(),
        );
        assert!(r.iterations <= 50 && r.evaluations <= 60, "{r:?}");
        // Steepest descent, exact steps α = gᵀg / gᵀDg, 50 iterations.
        let mut y = vec![1.0; n];
        for _ in 0..50 {
            let g: Vec<f64> = y.iter().zip(&diag).map(|(a, d)| a * d).collect();
            let gg: f64 = g.iter().map(|v| v * v).sum();
            let gdg: f64 = g.iter().zip(&diag).map(|(v, d)| v * v * d).sum();
            for (yi, gi) in y.iter_mut().zip(&g) {
                *yi -= gg / gdg * gi;
            }
        }
        let f_sd: f64 = y.iter().zip(&diag).map(|(a, d)| 0.5 * d * a * a).sum();
        assert!(
            r.f < 0.1 * f_sd,
            "L-BFGS {} vs steepest descent {f_sd}",
            r.f
        );
        assert!(r.f < 1e-3 * r.f0);
    }

    /// A trial step 1e7 times too long (a stiff direction, as a nearly collapsed face makes):
    /// the zoom must reach the minimizer within the evaluation budget. Halving the bracket
    /// whenever the cubic points near its low end, as before, needed about 24 evaluations.
    #[test]
    fn zoom_reaches_a_step_far_below_the_trial_step() {
        let k = 1e8;
        let mut q = Quad::centred(vec![k]);
        let mut c = Counted {
            obj: &mut q,
            evals: 0,
            eval_s: 0.0,
        };
        let x = [1.0];
        let f0 = 0.5 * k;
        // d = −1e7 · ∇f / k: the exact step along d is 1e-7.
        let d = [-1e7];
        let dphi0 = k * d[0];
        let (mut xt, mut gt) = ([0.0], [0.0]);
        let o = LbfgsOptions::default();
        let f = line_search(&mut c, &x, f0, &d, dphi0, &o, &mut xt, &mut gt)
            .expect("an Armijo point within the budget");
        assert!(f <= f0 + o.c1 * 1e-7 * dphi0, "f {f}");
        assert!(f < 1e-3 * f0, "f {f} against f0 {f0}");
        assert!(c.evals <= o.max_line_evals);
    }

    /// The outer loop's situation: the same Hessian, a moved minimizer. Started from the
    /// previous run's curvature pairs, the second run gets further in a 10-iteration budget
    /// than from a scaled identity; pairs of another dimension are dropped, not used.
    #[test]
    fn carried_memory_helps_the_next_nearby_problem() {
        let n = 60;
        let diag: Vec<f64> = (0..n)
            .map(|i| 10f64.powf(3.0 * i as f64 / (n - 1) as f64))
            .collect();
        let o = LbfgsOptions {
            max_iterations: 10,
            ..LbfgsOptions::default()
        };
        let mut mem = LbfgsMemory::default();
        let mut x = vec![1.0; n];
        minimize_from(&mut Quad::centred(diag.clone()), &mut x, &o, &mut mem);
        assert_eq!(mem.len(), o.memory);
        let c2: Vec<f64> = (0..n).map(|i| 0.3 * ((i as f64) * 0.7).sin()).collect();
        let (mut xw, mut xc) = (x.clone(), x.clone());
        let warm = minimize_from(&mut Quad(diag.clone(), c2.clone()), &mut xw, &o, &mut mem);
        let cold = minimize(&mut Quad(diag.clone(), c2), &mut xc, &o);
        // Measured: 8.97 against 12.10.
        assert!(warm.f < 0.85 * cold.f, "warm {warm:?} cold {cold:?}");
        // A memory of the wrong dimension is discarded.
        let mut y = vec![1.0; n / 2];
        let r = minimize_from(
            &mut Quad::centred(diag[..n / 2].to_vec()),
            &mut y,
            &o,
            &mut mem,
        );
        assert!(r.f < r.f0 && mem.s.iter().all(|s| s.len() == n / 2));
    }
}
