//! Sinkhorn projection (Alg. C.1): marginals, KL-projection structure, log vs plain domain,
//! stability at small entropy.

mod common;
use common::*;
use faer::Mat;
use noniso_gw::{
    GwOptions, GwProblem, SinkhornOptions, entropic_gw, sinkhorn_projection,
    sinkhorn_projection_plain,
};

fn marginals(g: &Mat<f64>, mu0: &[f64], mu: &[f64]) -> (f64, f64) {
    let (n0, n) = (g.nrows(), g.ncols());
    let mut er = 0.0f64;
    for i in 0..n0 {
        let s: f64 = (0..n).map(|k| g[(i, k)] * mu[k]).sum();
        er = er.max((s - 1.0).abs());
    }
    let mut ec = 0.0f64;
    for k in 0..n {
        let s: f64 = (0..n0).map(|i| g[(i, k)] * mu0[i]).sum();
        ec = ec.max((s - 1.0).abs());
    }
    (er, ec)
}

#[test]
fn projection_satisfies_marginals_and_is_a_diagonal_scaling() {
    let mut r = rng(1);
    let (n0, n) = (37, 53);
    let mu0 = random_measure(&mut r, n0);
    let mu = random_measure(&mut r, n);
    let z = random_mat(&mut r, n0, n, -3.0, 3.0);
    let opts = SinkhornOptions::with_tol(1e-12);
    let res = sinkhorn_projection(z.as_ref(), &mu0, &mu, None, &opts).unwrap();
    assert!(res.info.converged, "{:?}", res.info);
    let (er, ec) = marginals(&res.gamma, &mu0, &mu);
    assert!(er < 1e-10 && ec < 1e-10, "row {er} col {ec}");
    // Γ = [v] K [w] exactly, with the gauge 1ᵀv = 1ᵀw (C.4).
    for k in 0..n {
        for i in 0..n0 {
            let want = (z[(i, k)] + res.log_v[i] + res.log_w[k]).exp();
            assert!((res.gamma[(i, k)] - want).abs() <= 1e-10 * want);
        }
    }
    let sv: f64 = res.log_v.iter().map(|x| x.exp()).sum();
    let sw: f64 = res.log_w.iter().map(|x| x.exp()).sum();
    assert!((sv - sw).abs() < 1e-10 * sv);
    // Not the input: the kernel alone violates the marginals.
    let kexp = Mat::from_fn(n0, n, |i, k| z[(i, k)].exp());
    let (kr, _) = marginals(&kexp, &mu0, &mu);
    assert!(kr > 0.1);
}

#[test]
fn log_domain_equals_plain_domain_where_both_work() {
    let mut r = rng(2);
    let (n0, n) = (30, 24);
    let mu0 = uniform(n0);
    let mu = random_measure(&mut r, n);
    let z = random_mat(&mut r, n0, n, -5.0, 5.0);
    let k = Mat::from_fn(n0, n, |i, j| z[(i, j)].exp());
    let opts = SinkhornOptions::with_tol(1e-13);
    let a = sinkhorn_projection(z.as_ref(), &mu0, &mu, None, &opts).unwrap();
    let b = sinkhorn_projection_plain(k.as_ref(), &mu0, &mu, &opts).unwrap();
    assert!(a.info.converged && b.info.converged);
    let mut md = 0.0f64;
    for j in 0..n {
        for i in 0..n0 {
            md = md.max((a.gamma[(i, j)] - b.gamma[(i, j)]).abs() / b.gamma[(i, j)]);
        }
    }
    assert!(md < 1e-9, "max relative difference {md}");
    for i in 0..n0 {
        assert!((a.log_v[i] - b.log_v[i]).abs() < 1e-9);
    }
    for j in 0..n {
        assert!((a.log_w[j] - b.log_w[j]).abs() < 1e-9);
    }
}

#[test]
fn small_entropy_does_not_overflow() {
    // Kernel of a GW step with alpha = 1e-3 and max-normalized distances: exponents up to 1e3,
    // far beyond f64's exp range. The plain iteration breaks, the stabilized one converges.
    let mut r = rng(3);
    let (n0, n) = (40, 50);
    let d0 = dist(&points(&mut r, n0, 2));
    let d = dist(&points(&mut r, n, 3));
    let (mu0, mu) = (uniform(n0), uniform(n));
    let g0 = random_mat(&mut r, n0, n, 0.5, 1.5);
    let alpha = 1e-3;
    let mut x = Mat::<f64>::zeros(n0, n);
    for i in 0..n0 {
        for k in 0..n {
            let mut s = 0.0;
            for j in 0..n0 {
                for l in 0..n {
                    s += d0[(i, j)] * mu0[j] * g0[(j, l)] * mu[l] * d[(k, l)];
                }
            }
            x[(i, k)] = s / alpha;
        }
    }
    let zmax = (0..n0)
        .flat_map(|i| (0..n).map(move |k| (i, k)))
        .map(|(i, k)| x[(i, k)])
        .fold(0.0, f64::max);
    assert!(
        zmax > 300.0,
        "test needs a dynamic range beyond 1e130, got {zmax}"
    );
    let opts = SinkhornOptions::with_tol(1e-10);
    let res = sinkhorn_projection(x.as_ref(), &mu0, &mu, None, &opts).unwrap();
    assert!(res.info.converged, "{:?}", res.info);
    assert!(
        res.gamma
            .col_iter()
            .all(|c| c.iter().all(|v| v.is_finite()))
    );
    let (er, ec) = marginals(&res.gamma, &mu0, &mu);
    assert!(er < 1e-8 && ec < 1e-8);
    // At alpha = 4e-4 the kernel itself overflows (exponents > 709): the plain iteration of
    // Alg. C.1 cannot even form K, the stabilized one still converges.
    let x4 = Mat::from_fn(n0, n, |i, k| x[(i, k)] * 2.5);
    let kexp = Mat::from_fn(n0, n, |i, k| x4[(i, k)].exp());
    let broken = match sinkhorn_projection_plain(kexp.as_ref(), &mu0, &mu, &opts) {
        Err(_) => true,
        Ok(p) => !p.info.converged,
    };
    assert!(broken, "plain domain unexpectedly handled exp overflow");
    let res4 = sinkhorn_projection(x4.as_ref(), &mu0, &mu, None, &opts).unwrap();
    assert!(res4.info.converged, "{:?}", res4.info);
    let (er, ec) = marginals(&res4.gamma, &mu0, &mu);
    assert!(er < 1e-8 && ec < 1e-8);
    // Full GW at alpha = 1e-3: no NaN anywhere.
    let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu0, &mu).unwrap();
    let mut o = GwOptions::with(1e-3, 10);
    o.sinkhorn = opts;
    let res = entropic_gw(&p, None, &o).unwrap();
    assert!(res.gw_loss.is_finite() && res.entropy.is_finite());
    assert!(
        res.gamma
            .col_iter()
            .all(|c| c.iter().all(|v| v.is_finite() && *v >= 0.0))
    );
    let (er, ec) = marginals(&res.gamma, &mu0, &mu);
    assert!(er < 1e-7 && ec < 1e-7, "{er} {ec}");
}

#[test]
fn bad_inputs_are_typed_errors() {
    let z = Mat::<f64>::zeros(3, 4);
    let opts = SinkhornOptions::default();
    assert!(sinkhorn_projection(z.as_ref(), &uniform(3), &uniform(5), None, &opts).is_err());
    assert!(sinkhorn_projection(z.as_ref(), &[0.5, 0.5, 0.0], &uniform(4), None, &opts).is_err());
    assert!(sinkhorn_projection(z.as_ref(), &[1.0, 1.0, 1.0], &uniform(4), None, &opts).is_err());
    let mut zn = z.clone();
    zn[(1, 2)] = f64::NAN;
    let e = sinkhorn_projection(zn.as_ref(), &uniform(3), &uniform(4), None, &opts).unwrap_err();
    assert!(e.to_string().contains("(1, 2)"), "{e}");
}

#[test]
fn adaptive_overrelaxation_reaches_the_same_projection_in_fewer_sweeps() {
    // A slowly mixing kernel: a GW-like log-kernel at small α.
    let mut r = rng(11);
    let (n0, n) = (60, 70);
    let a = points(&mut r, n0, 2);
    let b = points(&mut r, n, 2);
    let alpha = 2e-3;
    let z = Mat::from_fn(n0, n, |i, k| {
        let d2: f64 = (0..2).map(|c| (a[i][c] - b[k][c]).powi(2)).sum();
        -d2 / alpha
    });
    let (mu0, mu) = (random_measure(&mut r, n0), random_measure(&mut r, n));
    let mut plain = SinkhornOptions::with_tol(1e-11);
    plain.adaptive = false;
    plain.max_iters = 200_000;
    let mut adaptive = plain.clone();
    adaptive.adaptive = true;
    let rp = sinkhorn_projection(z.as_ref(), &mu0, &mu, None, &plain).unwrap();
    let ra = sinkhorn_projection(z.as_ref(), &mu0, &mu, None, &adaptive).unwrap();
    assert!(rp.info.converged && ra.info.converged);
    assert_eq!(rp.info.overrelaxation, 1.0);
    assert!(ra.info.overrelaxation > 1.2, "{:?}", ra.info);
    assert!(
        (ra.info.iterations as f64) < 0.5 * rp.info.iterations as f64,
        "adaptive {} vs plain {} sweeps",
        ra.info.iterations,
        rp.info.iterations
    );
    let mut l1 = 0.0;
    for k in 0..n {
        for i in 0..n0 {
            l1 += mu0[i] * mu[k] * (ra.gamma[(i, k)] - rp.gamma[(i, k)]).abs();
        }
    }
    assert!(l1 < 1e-9, "plans differ by {l1}");
}
