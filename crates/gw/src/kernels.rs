//! The innermost loop of the Sinkhorn sweeps, compiled twice: once for the crate's baseline
//! target and once with AVX2 + FMA, chosen at run time.
//!
//! The default `x86_64` target only guarantees SSE2 (two f64 lanes, no fused multiply-add), so
//! without this the hand-written loops run on a quarter of the vector width the machines we
//! benchmark on have. faer's GEMMs dispatch the same way internally.
//!
//! On a given machine results do not depend on the thread count: the block structure and the
//! summation order are fixed. Machines with and without AVX2 + FMA round
//! differently (an FMA rounds once), so their results differ in the last bits.

/// Defines `pub(crate) fn $name(args) -> ret`, which runs `$fast` compiled with AVX2 + FMA when
/// the CPU has both and `$base` (compiled for the crate's baseline target) otherwise.
macro_rules! dispatched {
    ($(#[$meta:meta])*
     $name:ident / $avx:ident => $base:expr, $fast:expr,
     ($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty) => {
        $(#[$meta])*
        pub(crate) fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU supports AVX2 and FMA (checked just above), the only
                // requirement of a `target_feature` function.
                #[allow(unsafe_code)]
                return unsafe { $avx($($arg),*) };
            }
            $base($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn $avx($($arg: $ty),*) -> $ret {
            $fast($($arg),*)
        }
    };
}

/// `a·b + c`, fused when `FMA` (one rounding), plain otherwise.
#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// Lanes per column accumulator in the blocked dot products (two AVX2 registers).
const LANES: usize = 8;

/// Sums the lanes of one accumulator in a fixed order.
#[inline(always)]
fn hsum(q: &[f64; LANES]) -> f64 {
    ((q[0] + q[4]) + (q[1] + q[5])) + ((q[2] + q[6]) + (q[3] + q[7]))
}

/// Dot product of one column with `a` (the remainder path of [`column_block`]).
#[inline(always)]
fn dot1<const FMA: bool>(col: &[f64], a: &[f64]) -> f64 {
    let mut acc = [0.0f64; LANES];
    let cc = col.chunks_exact(LANES);
    let ca = a.chunks_exact(LANES);
    let (rc, ra) = (cc.remainder(), ca.remainder());
    for (x, y) in cc.zip(ca) {
        for j in 0..LANES {
            acc[j] = madd::<FMA>(x[j], y[j], acc[j]);
        }
    }
    let mut tail = 0.0;
    for (x, y) in rc.iter().zip(ra) {
        tail = madd::<FMA>(*x, *y, tail);
    }
    hsum(&acc) + tail
}

/// Dot products of four columns with one vector `a`, reading `a` once.
#[inline(always)]
fn dot4<const FMA: bool>(c: [&[f64]; 4], a: &[f64]) -> [f64; 4] {
    let n = a.len();
    let body = n - n % LANES;
    let mut acc = [[0.0f64; LANES]; 4];
    let mut i = 0;
    while i < body {
        let y = &a[i..i + LANES];
        for (q, col) in acc.iter_mut().zip(&c) {
            let x = &col[i..i + LANES];
            for j in 0..LANES {
                q[j] = madd::<FMA>(x[j], y[j], q[j]);
            }
        }
        i += LANES;
    }
    let mut out = [0.0; 4];
    for ((o, q), col) in out.iter_mut().zip(&acc).zip(&c) {
        let mut tail = 0.0;
        for r in body..n {
            tail = madd::<FMA>(col[r], a[r], tail);
        }
        *o = hsum(q) + tail;
    }
    out
}

dispatched! {
    /// One block of columns of a fused Sinkhorn sweep on the stabilized kernel.
    ///
    /// For every column k of `cols` (column-major, `n0` rows each) it computes t_k = colₖ · `a`,
    /// calls `update(k, t_k)`, which returns the column's weight s_k (or `None` to abort), and
    /// accumulates `pr += Σ_k s_k colₖ`. Columns are taken four at a time, so `a` and `pr` are
    /// read once per four columns. `pr` is overwritten. Returns `false` if `update` aborted.
    column_block / column_block_avx2 => column_block_impl::<false>, column_block_impl::<true>,
    (cols: &[f64], n0: usize, a: &[f64], pr: &mut [f64],
     update: &mut dyn FnMut(usize, f64) -> Option<f64>) -> bool
}

#[inline(always)]
fn column_block_impl<const FMA: bool>(
    cols: &[f64],
    n0: usize,
    a: &[f64],
    pr: &mut [f64],
    update: &mut dyn FnMut(usize, f64) -> Option<f64>,
) -> bool {
    let a = &a[..n0];
    let pr = &mut pr[..n0];
    pr.fill(0.0);
    let ncols = cols.len().checked_div(n0).unwrap_or(0);
    let col = |k: usize| &cols[k * n0..(k + 1) * n0];
    let mut k = 0;
    while k + 4 <= ncols {
        let c = [col(k), col(k + 1), col(k + 2), col(k + 3)];
        let t = dot4::<FMA>(c, a);
        let mut s = [0.0; 4];
        for j in 0..4 {
            match update(k + j, t[j]) {
                Some(x) => s[j] = x,
                None => return false,
            }
        }
        for ((((p, x0), x1), x2), x3) in pr.iter_mut().zip(c[0]).zip(c[1]).zip(c[2]).zip(c[3]) {
            let q = madd::<FMA>(*x0, s[0], *p);
            let q = madd::<FMA>(*x1, s[1], q);
            let q = madd::<FMA>(*x2, s[2], q);
            *p = madd::<FMA>(*x3, s[3], q);
        }
        k += 4;
    }
    while k < ncols {
        let c = col(k);
        let Some(s) = update(k, dot1::<FMA>(c, a)) else {
            return false;
        };
        for (p, x) in pr.iter_mut().zip(c) {
            *p = madd::<FMA>(*x, s, *p);
        }
        k += 1;
    }
    true
}

dispatched! {
    /// `out[i] = exp_flush(col[i] + f[i] − shift)` (the kernel rebuild of the stabilized Sinkhorn
    /// iteration), vectorized with the same run-time dispatch as [`column_block`].
    exp_shifted / exp_shifted_avx2 => exp_shifted_impl, exp_shifted_impl,
    (out: &mut [f64], col: &[f64], f: &[f64], shift: f64) -> ()
}

#[inline(always)]
fn exp_shifted_impl(out: &mut [f64], col: &[f64], f: &[f64], shift: f64) {
    for ((o, c), fi) in out.iter_mut().zip(col).zip(f) {
        *o = crate::sinkhorn::exp_flush(c + fi - shift);
    }
}

dispatched! {
    /// Row half of a fused sweep: `r = Σ_c partial[c·n0..(c+1)·n0]` (chunks summed in order), then,
    /// unless some r_i is not in (1e-280, ∞) (returns `None`, `u` untouched), the row violation
    /// Σ_i μ0_i |u_i r_i − 1| of the state before the update, and the over-relaxed update
    /// u_i ← u_i^{1−ω} r_i^{−ω} (u_i ← 1/r_i when ω = 1).
    rows_update / rows_update_avx2 => rows_update_impl, rows_update_impl,
    (partial: &[f64], mu0: &[f64], u: &mut [f64], r: &mut [f64], omega: f64) -> Option<f64>
}

#[inline(always)]
fn rows_update_impl(
    partial: &[f64],
    mu0: &[f64],
    u: &mut [f64],
    r: &mut [f64],
    omega: f64,
) -> Option<f64> {
    use crate::sinkhorn::{exp_flush, ln_fast};
    let n0 = r.len();
    if n0 == 0 {
        return Some(0.0);
    }
    let (mu0, u) = (&mu0[..n0], &mut u[..n0]);
    let mut chunks = partial.chunks_exact(n0);
    match chunks.next() {
        Some(first) => r.copy_from_slice(first),
        None => r.fill(0.0),
    }
    for c in chunks {
        for (ri, x) in r.iter_mut().zip(c) {
            *ri += x;
        }
    }
    let mut bad = false;
    for ri in r.iter() {
        bad |= !(*ri > 1e-280 && *ri <= f64::MAX);
    }
    if bad {
        return None;
    }
    let mut err = 0.0;
    for ((ui, ri), m) in u.iter().zip(r.iter()).zip(mu0) {
        err += m * (ui * ri - 1.0).abs();
    }
    if omega == 1.0 {
        for (ui, ri) in u.iter_mut().zip(r.iter()) {
            *ui = 1.0 / ri;
        }
    } else {
        for (ui, ri) in u.iter_mut().zip(r.iter()) {
            *ui = exp_flush((1.0 - omega) * ln_fast(*ui * ri)) / ri;
        }
    }
    Some(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both compiled variants against a plain reference, on sizes with and without remainders.
    #[test]
    fn column_block_matches_reference() {
        for &(n0, ncols) in &[(1usize, 1usize), (7, 3), (16, 4), (37, 9), (64, 32)] {
            let cols: Vec<f64> = (0..n0 * ncols)
                .map(|i| 0.5 + ((i * 7919) % 113) as f64 / 113.0)
                .collect();
            let a: Vec<f64> = (0..n0).map(|i| 1.0 + (i % 5) as f64 * 0.25).collect();
            let mut want_t = vec![0.0; ncols];
            let mut want_pr = vec![0.0; n0];
            for k in 0..ncols {
                let c = &cols[k * n0..(k + 1) * n0];
                want_t[k] = c.iter().zip(&a).map(|(x, y)| x * y).sum();
                let s = 1.0 / want_t[k];
                for i in 0..n0 {
                    want_pr[i] += c[i] * s;
                }
            }
            let mut variants: Vec<(&str, bool, Vec<f64>, Vec<f64>)> = Vec::new();
            for which in 0..2 {
                let mut t = vec![0.0; ncols];
                let mut pr = vec![9.0; n0];
                let mut upd = |k: usize, x: f64| {
                    t[k] = x;
                    Some(1.0 / x)
                };
                let ok = if which == 0 {
                    column_block_impl::<false>(&cols, n0, &a, &mut pr, &mut upd)
                } else {
                    column_block(&cols, n0, &a, &mut pr, &mut upd)
                };
                variants.push((["baseline", "dispatched"][which], ok, t, pr));
            }
            for (name, ok, t, pr) in variants {
                assert!(ok, "{name}");
                for k in 0..ncols {
                    assert!(
                        (t[k] - want_t[k]).abs() <= 1e-13 * want_t[k],
                        "{name} t[{k}]"
                    );
                }
                for i in 0..n0 {
                    assert!(
                        (pr[i] - want_pr[i]).abs() <= 1e-13 * want_pr[i],
                        "{name} pr[{i}] {} vs {}",
                        pr[i],
                        want_pr[i]
                    );
                }
            }
        }
    }

    #[test]
    fn rows_update_matches_reference() {
        let (n0, nch) = (13usize, 3usize);
        let partial: Vec<f64> = (0..n0 * nch).map(|i| 0.2 + (i % 7) as f64 * 0.1).collect();
        let mu0: Vec<f64> = (0..n0).map(|i| 1.0 + i as f64 * 0.01).collect();
        for omega in [1.0, 1.6] {
            let u0: Vec<f64> = (0..n0).map(|i| 0.8 + (i % 4) as f64 * 0.1).collect();
            let mut u = u0.clone();
            let mut r = vec![0.0; n0];
            let err = rows_update(&partial, &mu0, &mut u, &mut r, omega).unwrap();
            let (mut u2, mut r2) = (u0.clone(), vec![0.0; n0]);
            let err2 = rows_update_impl(&partial, &mu0, &mut u2, &mut r2, omega).unwrap();
            assert!((err2 - err).abs() <= 1e-14 * err);
            for i in 0..n0 {
                assert!(
                    (u2[i] - u[i]).abs() <= 1e-14 * u[i],
                    "baseline vs dispatched u[{i}]"
                );
            }
            let mut want_err = 0.0;
            for i in 0..n0 {
                let ri: f64 = (0..nch).map(|c| partial[c * n0 + i]).sum();
                assert!((r[i] - ri).abs() <= 1e-15 * ri);
                want_err += mu0[i] * (u0[i] * ri - 1.0).abs();
                let want_u = u0[i].powf(1.0 - omega) * ri.powf(-omega);
                assert!(
                    (u[i] - want_u).abs() <= 1e-14 * want_u,
                    "omega {omega} u[{i}]"
                );
            }
            assert!((err - want_err).abs() <= 1e-14 * want_err);
        }
        // A zero, NaN, infinite or negative row sum aborts and leaves u untouched.
        for bad in [0.0, f64::NAN, f64::INFINITY, -1.0] {
            let mut p = partial.clone();
            p[5] = bad;
            if bad == 0.0 || bad == -1.0 {
                p[n0 + 5] = 0.0;
                p[2 * n0 + 5] = 0.0;
            }
            let mut u = vec![1.0; n0];
            let mut r = vec![0.0; n0];
            assert!(
                rows_update(&p, &mu0, &mut u, &mut r, 1.0).is_none(),
                "row sum {bad}"
            );
            assert!(
                u.iter().all(|x| *x == 1.0),
                "u must be untouched on failure ({bad})"
            );
        }
    }

    #[test]
    fn exp_shifted_matches_exp() {
        let col: Vec<f64> = (0..37).map(|i| -30.0 + i as f64 * 0.77).collect();
        let f: Vec<f64> = (0..37).map(|i| (i % 3) as f64 * 0.1).collect();
        let mut out = vec![0.0; 37];
        let mut base = vec![0.0; 37];
        exp_shifted(&mut out, &col, &f, 2.5);
        exp_shifted_impl(&mut base, &col, &f, 2.5);
        for i in 0..37 {
            let want = (col[i] + f[i] - 2.5).exp();
            assert!((out[i] - want).abs() <= 4e-16 * want, "{i}");
            assert!((base[i] - want).abs() <= 4e-16 * want, "baseline {i}");
        }
    }

    #[test]
    fn column_block_stops_when_update_aborts() {
        let cols = vec![1.0; 8 * 6];
        let a = vec![1.0; 8];
        // Inside a four-column block (k = 2) and in the remainder loop (k = 4).
        for (stop, want) in [(2usize, vec![0usize, 1, 2]), (4, vec![0, 1, 2, 3, 4])] {
            let mut pr = vec![0.0; 8];
            let mut seen = Vec::new();
            let ok = column_block(&cols, 8, &a, &mut pr, &mut |k, _| {
                seen.push(k);
                (k != stop).then_some(1.0)
            });
            assert!(!ok);
            assert_eq!(seen, want);
        }
    }

    #[test]
    fn empty_inputs_are_no_ops() {
        let mut pr: Vec<f64> = Vec::new();
        assert!(column_block(&[], 0, &[], &mut pr, &mut |_, _| None));
        let mut pr = vec![5.0; 3];
        assert!(column_block(&[], 3, &[1.0; 3], &mut pr, &mut |_, _| None));
        assert_eq!(pr, vec![0.0; 3]);
        let (mut u, mut r): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
        assert_eq!(rows_update(&[], &[], &mut u, &mut r, 1.5), Some(0.0));
    }
}
