//! Entropic GW (Alg. C.1) and its implicit gradient w.r.t. D0 (App. C) against central finite
//! differences.

mod common;
use common::*;
use faer::Mat;
use noniso_gw::{
    GwOptions, GwProblem, GwResult, GwStart, SinkhornOptions, entropic_gw, entropic_gw_taped,
};

#[test]
fn identical_point_sets_give_a_near_permutation() {
    let mut r = rng(11);
    let n = 40;
    let pts = points(&mut r, n, 3);
    // Source = the same points in a shuffled order: D = P D0 Pᵀ.
    let mut perm: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = (rand::Rng::random::<u64>(&mut r) % (i as u64 + 1)) as usize;
        perm.swap(i, j);
    }
    let shuffled: Vec<Vec<f64>> = perm.iter().map(|&i| pts[i].clone()).collect();
    let d0 = dist(&pts);
    let d = dist(&shuffled);
    let mu = uniform(n);
    let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu, &mu).unwrap();
    let o = GwOptions::with(2e-3, 50);
    let res = entropic_gw(&p, None, &o).unwrap();
    assert!(res.info.all_projections_converged);
    // Target point i is source point k with perm[k] = i.
    let mut inv = vec![0; n];
    for (k, &i) in perm.iter().enumerate() {
        inv[i] = k;
    }
    let pi = res.coupling(&mu, &mu);
    let mut on = 0.0;
    for i in 0..n {
        on += pi[(i, inv[i])];
        let arg = (0..n)
            .max_by(|&a, &b| pi[(i, a)].total_cmp(&pi[(i, b)]))
            .unwrap();
        assert_eq!(arg, inv[i], "row {i}");
    }
    // Entropic blur at alpha = 2e-3 keeps ~1/3 of the mass off the permutation; a uniform
    // plan would put 1/n = 0.025 on it.
    assert!(on > 0.6, "mass on the permutation {on}");
    // GW loss near 0, far below the product coupling's.
    let prod: f64 = {
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    for l in 0..n {
                        s += (d0[(i, j)] - d[(k, l)]).powi(2);
                    }
                }
            }
        }
        s / (n as f64).powi(4)
    };
    assert!(res.gw_loss < 0.1 * prod, "{} vs {prod}", res.gw_loss);
}

/// The GW objective of the product coupling equals the brute-force quadruple sum: a check of
/// `gw_loss` on an arbitrary plan (0 iterations, explicit start).
#[test]
fn gw_loss_matches_brute_force() {
    let mut r = rng(12);
    let (n0, n) = (7, 9);
    let d0 = dist(&points(&mut r, n0, 2));
    let d = dist(&points(&mut r, n, 2));
    let mu0 = random_measure(&mut r, n0);
    let mu = random_measure(&mut r, n);
    let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu0, &mu).unwrap();
    let o = GwOptions::with(0.05, 3);
    let res = entropic_gw(&p, None, &o).unwrap();
    let pi = res.coupling(&mu0, &mu);
    let mut s = 0.0;
    let mut h = 0.0;
    for i in 0..n0 {
        for k in 0..n {
            h -= pi[(i, k)] * res.gamma[(i, k)].ln();
            for j in 0..n0 {
                for l in 0..n {
                    s += (d0[(i, j)] - d[(k, l)]).powi(2) * pi[(i, k)] * pi[(j, l)];
                }
            }
        }
    }
    assert!((s - res.gw_loss).abs() < 1e-12, "{s} vs {}", res.gw_loss);
    assert!((h - res.entropy).abs() < 1e-12);
}

struct Fd {
    d0: Mat<f64>,
    d: Mat<f64>,
    mu0: Vec<f64>,
    mu: Vec<f64>,
    g0: Mat<f64>,
    opts: GwOptions,
}

impl Fd {
    fn new(seed: u64, n0: usize, n: usize, alpha: f64, eta: f64, iters: usize) -> Self {
        let mut r = rng(seed);
        let d0 = dist(&points(&mut r, n0, 2));
        let d = dist(&points(&mut r, n, 3));
        let mu0 = random_measure(&mut r, n0);
        let mu = random_measure(&mut r, n);
        let g0 = random_mat(&mut r, n0, n, 0.5, 1.5);
        let mut opts = GwOptions::with(alpha, iters);
        opts.eta = eta;
        opts.sinkhorn = SinkhornOptions::with_tol(1e-14);
        // Finite differences of the f32-increment forward would measure f32 rounding, not the
        // derivative: check the gradient of the exact map.
        opts.mixed_precision = false;
        Self {
            d0,
            d,
            mu0,
            mu,
            g0,
            opts,
        }
    }
    fn gamma(&self, d0: &Mat<f64>) -> Mat<f64> {
        let p = GwProblem::new(d0.as_ref(), self.d.as_ref(), &self.mu0, &self.mu).unwrap();
        let s = GwStart {
            gamma: self.g0.as_ref(),
            log_v: None,
            log_w: None,
        };
        let res = entropic_gw(&p, Some(&s), &self.opts).unwrap();
        assert!(res.info.all_projections_converged, "{:?}", res.info.history);
        res.gamma
    }
}

/// Loss 1: ⟨W, Γ⟩ (W random). Loss 2: ½‖Γ[μ]f − t‖² (an image-matching loss as in §5.2.1).
fn losses(
    g: &Mat<f64>,
    w: &Mat<f64>,
    mu: &[f64],
    f: &[f64],
    t: &[f64],
) -> (f64, f64, Mat<f64>, Mat<f64>) {
    let (n0, n) = (g.nrows(), g.ncols());
    let mut l1 = 0.0;
    for k in 0..n {
        for i in 0..n0 {
            l1 += w[(i, k)] * g[(i, k)];
        }
    }
    let img: Vec<f64> = (0..n0)
        .map(|i| (0..n).map(|k| g[(i, k)] * mu[k] * f[k]).sum())
        .collect();
    let res: Vec<f64> = img.iter().zip(t).map(|(a, b)| a - b).collect();
    let l2 = 0.5 * res.iter().map(|x| x * x).sum::<f64>();
    let g2 = Mat::from_fn(n0, n, |i, k| res[i] * mu[k] * f[k]);
    (l1, l2, w.clone(), g2)
}

fn fd_check(fd: &Fd, seed: u64) {
    let (n0, n) = (fd.d0.nrows(), fd.d.nrows());
    let mut r = rng(seed);
    let w = random_mat(&mut r, n0, n, -1.0, 1.0);
    let f: Vec<f64> = (0..n)
        .map(|_| rand::Rng::random::<f64>(&mut r) - 0.5)
        .collect();
    let t: Vec<f64> = (0..n0)
        .map(|_| rand::Rng::random::<f64>(&mut r) - 0.5)
        .collect();
    let p = GwProblem::new(fd.d0.as_ref(), fd.d.as_ref(), &fd.mu0, &fd.mu).unwrap();
    let s = GwStart {
        gamma: fd.g0.as_ref(),
        log_v: None,
        log_w: None,
    };
    let (res, tape) = entropic_gw_taped(&p, Some(&s), &fd.opts).unwrap();
    let (_, _, dl1, dl2) = losses(&res.gamma, &w, &fd.mu, &f, &t);
    let g1 = tape.backward(dl1.as_ref()).unwrap();
    let g2 = tape.backward(dl2.as_ref()).unwrap();
    let h = 1e-5;
    let entries: Vec<(usize, usize)> = (0..8)
        .map(|_| {
            let i = (rand::Rng::random::<u64>(&mut r) % n0 as u64) as usize;
            let j = (rand::Rng::random::<u64>(&mut r) % n0 as u64) as usize;
            (i, j)
        })
        .chain([(3, 3)])
        .collect();
    for (loss_idx, grad) in [(0usize, &g1), (1usize, &g2)] {
        let mut an = Vec::new();
        let mut num = Vec::new();
        for &(i, j) in &entries {
            for sym in [false, true] {
                let eval = |hh: f64| {
                    let mut d0 = fd.d0.clone();
                    d0[(i, j)] += hh;
                    if sym && i != j {
                        d0[(j, i)] += hh;
                    }
                    let g = fd.gamma(&d0);
                    let (l1, l2, _, _) = losses(&g, &w, &fd.mu, &f, &t);
                    if loss_idx == 0 { l1 } else { l2 }
                };
                num.push((eval(h) - eval(-h)) / (2.0 * h));
                an.push(if sym && i != j {
                    grad.d_d0_sym[(i, j)]
                } else {
                    grad.d_d0[(i, j)]
                });
            }
        }
        let nrm = an.iter().map(|x| x * x).sum::<f64>().sqrt();
        let err = an
            .iter()
            .zip(&num)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        let full: f64 = grad
            .d_d0
            .col_iter()
            .flat_map(|c| c.iter().map(|x| x * x).collect::<Vec<_>>())
            .sum::<f64>()
            .sqrt();
        eprintln!(
            "FD check loss {loss_idx}: relative error {:.2e} over {} entries",
            err / nrm,
            an.len()
        );
        assert!(
            full > 1e-3,
            "loss {loss_idx}: gradient is (near) zero: {full}"
        );
        assert!(
            nrm > 1e-6 * full,
            "loss {loss_idx}: sampled entries are zero"
        );
        assert!(
            err <= 1e-6 * nrm,
            "loss {loss_idx}: relative FD error {} (analytic {an:?}, fd {num:?})",
            err / nrm
        );
    }
}

#[test]
fn gradient_matches_finite_differences_eta_one() {
    fd_check(&Fd::new(21, 20, 26, 0.05, 1.0, 3), 5);
}

#[test]
fn gradient_matches_finite_differences_eta_below_one() {
    fd_check(&Fd::new(22, 24, 18, 0.04, 0.6, 4), 6);
}

#[test]
fn gradient_matches_finite_differences_at_the_issues_sizes_and_smaller_alpha() {
    // n0, n in the 20–50 range of the check's specification, α five times smaller than above.
    fd_check(&Fd::new(23, 40, 48, 0.01, 1.0, 5), 7);
}

#[test]
fn backward_refuses_a_tape_whose_projections_did_not_converge() {
    let fd = Fd::new(24, 20, 22, 0.02, 1.0, 3);
    let p = GwProblem::new(fd.d0.as_ref(), fd.d.as_ref(), &fd.mu0, &fd.mu).unwrap();
    let mut o = fd.opts.clone();
    o.sinkhorn.max_iters = 2;
    let (res, tape) = entropic_gw_taped(&p, None, &o).unwrap();
    assert!(!res.info.all_projections_converged);
    let start = res
        .info
        .start_projection
        .expect("default start is projected");
    assert!(!start.converged && start.marginal_error > o.sinkhorn.tol);
    let dl = Mat::<f64>::from_fn(20, 22, |i, k| (i + 2 * k) as f64);
    let err = tape.backward(dl.as_ref()).unwrap_err().to_string();
    assert!(
        err.contains("GW iteration 1") && err.contains("max_iters"),
        "{err}"
    );
    // The progress callback sees every outer iteration's record, in order.
    let mut seen = Vec::new();
    let r2 =
        noniso_gw::entropic_gw_with_progress(&p, None, &o, &mut |i, h| seen.push((i, *h))).unwrap();
    assert_eq!(seen.len(), 3);
    for (k, (i, h)) in seen.iter().enumerate() {
        assert_eq!((*i, h), (k + 1, &r2.info.history[k]));
    }
    // The same problem with the default budget converges and differentiates.
    let (res, tape) = entropic_gw_taped(&p, None, &fd.opts).unwrap();
    assert!(res.info.all_projections_converged);
    assert!(res.info.start_projection.unwrap().converged);
    assert!(tape.backward(dl.as_ref()).is_ok());
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let mut r = rng(13);
    let (n0, n) = (400, 350); // above the parallel threshold (2^17 entries) of the sweeps
    let d0 = dist(&points(&mut r, n0, 2));
    let d = dist(&points(&mut r, n, 3));
    let (mu0, mu) = (uniform(n0), random_measure(&mut r, n));
    let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu0, &mu).unwrap();
    let o = GwOptions::with(0.01, 4);
    let many = entropic_gw(&p, None, &o).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let one = pool.install(|| entropic_gw(&p, None, &o).unwrap());
    assert_eq!(many.gw_loss.to_bits(), one.gw_loss.to_bits());
    assert!(many.gamma == one.gamma);
}

/// A 2-D cloud of n0 points against a 3-D one of n points (max-normalized distances) with
/// random measures of equal mass.
fn clouds(seed: u64, n0: usize, n: usize) -> (Mat<f64>, Mat<f64>, Vec<f64>, Vec<f64>) {
    let mut r = rng(seed);
    let d0 = dist(&points(&mut r, n0, 2));
    let d = dist(&points(&mut r, n, 3));
    let (mu0, mu) = (random_measure(&mut r, n0), random_measure(&mut r, n));
    (d0, d, mu0, mu)
}

/// ‖π_a − π_b‖₁ of two runs' couplings.
fn coupling_l1(a: &GwResult, b: &GwResult, mu0: &[f64], mu: &[f64]) -> f64 {
    let (pa, pb) = (a.coupling(mu0, mu), b.coupling(mu0, mu));
    let mut l1 = 0.0;
    for k in 0..pa.ncols() {
        for i in 0..pa.nrows() {
            l1 += (pa[(i, k)] - pb[(i, k)]).abs();
        }
    }
    l1
}

#[test]
fn mixed_precision_matches_the_all_f64_iteration() {
    let (d0, d, mu0, mu) = clouds(21, 150, 130);
    let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu0, &mu).unwrap();
    let mut exact = GwOptions::with(5e-3, 30);
    exact.mixed_precision = false;
    let mut mixed = exact.clone();
    mixed.mixed_precision = true;
    let a = entropic_gw(&p, None, &exact).unwrap();
    let b = entropic_gw(&p, None, &mixed).unwrap();
    let l1 = coupling_l1(&a, &b, &mu0, &mu);
    // f32 rounding is present (the increments really are f32 products) ...
    assert!(l1 > 0.0);
    // ... but relative to the increments only. Products in f32 from scratch would perturb
    // ln K = X/α by about u_f32·X/α ≈ 1e-7 · 0.2 / 5e-3 = 4e-6, i.e. the plan by ~1e-6 in L1;
    // a wrong increment (sign, missing term) by O(1).
    assert!(l1 < 1e-7, "plan L1 difference {l1}");
    assert!((a.gw_loss - b.gw_loss).abs() < 1e-8 * a.gw_loss);
    // A refresh every iteration is the all-f64 iteration, bit for bit.
    let mut every = mixed.clone();
    every.refresh_every = 1;
    let c = entropic_gw(&p, None, &every).unwrap();
    assert_eq!(c.gamma, a.gamma);
    // The start's product plus one per iteration; the mixed run refreshes at least every 10
    // iterations and at the last, and forms the rest by f32 increments.
    assert_eq!(a.info.exact_products, 31);
    assert_eq!(c.info.exact_products, 31);
    assert!(
        (4..31).contains(&b.info.exact_products),
        "{}",
        b.info.exact_products
    );
    // Refresh 0 is refused.
    let mut bad = mixed.clone();
    bad.refresh_every = 0;
    assert!(entropic_gw(&p, None, &bad).is_err());
}

#[test]
fn extrapolated_potentials_reach_the_same_plans_in_fewer_sweeps() {
    let (d0, d, mu0, mu) = clouds(33, 160, 140);
    let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu0, &mu).unwrap();
    for alpha in [5e-3, 1e-3] {
        let mut plain = GwOptions::with(alpha, 30);
        plain.mixed_precision = false;
        plain.extrapolate_potentials = false;
        let mut extra = plain.clone();
        extra.extrapolate_potentials = true;
        let a = entropic_gw(&p, None, &plain).unwrap();
        let b = entropic_gw(&p, None, &extra).unwrap();
        assert!(a.info.all_projections_converged && b.info.all_projections_converged);
        let l1 = coupling_l1(&a, &b, &mu0, &mu);
        // Only the starting points of the projections differ, so the plans agree to the
        // Sinkhorn tolerance (1e-9 per projection, compounded over 30 iterations) ...
        assert!(l1 < 3e-8, "alpha {alpha}: plan L1 difference {l1}");
        assert!((a.gw_loss - b.gw_loss).abs() < 1e-8 * a.gw_loss);
        // ... and the extrapolated starts are closer to the fixed points.
        let (sa, sb) = (a.info.sinkhorn_iterations, b.info.sinkhorn_iterations);
        assert!(
            (sb as f64) < 0.9 * sa as f64,
            "alpha {alpha}: {sb} sweeps extrapolated vs {sa} plain"
        );
        eprintln!("alpha {alpha}: sweeps {sa} -> {sb}, plan L1 {l1:.2e}");
    }
}
