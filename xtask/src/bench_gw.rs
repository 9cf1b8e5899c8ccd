//! `cargo xtask bench gw`: entropic Gromov–Wasserstein (thesis Alg. C.1) beside POT's
//! `ot.gromov.entropic_gromov_wasserstein` (square loss, PGD, epsilon = 4 alpha) on the same
//! inputs in the same run, plus the cost of the implicit gradient w.r.t. D0 (App. C) for
//! n = 1000, n0 = 1024. Medians over repetitions.

use std::time::Instant;

use faer::Mat;
use noniso_gw::{GwOptions, GwProblem, GwStart, SinkhornOptions, entropic_gw, entropic_gw_taped};
use noniso_mesh::io::npy::write_npy;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

use crate::pyenv::{median, run_script, workspace_root};

const USAGE: &str = "usage: cargo xtask bench gw [--sizes 250,500,1000] [--iters I] [--reps R] [--pot-reps R] [--no-grad] [--mesh PATH | --no-layer] [--layer-alphas 0.005,0.002,0.001,0.00125,0.00025]";

fn dist(p: &[[f64; 3]]) -> Mat<f64> {
    noniso_gw::euclidean_distances(p).0
}

fn cloud(rng: &mut SmallRng, n: usize, flat: bool) -> Vec<[f64; 3]> {
    (0..n)
        .map(|_| {
            let z = if flat { 0.0 } else { rng.random::<f64>() };
            [rng.random::<f64>(), 1.3 * rng.random::<f64>(), z]
        })
        .collect()
}

fn col_major(m: &Mat<f64>) -> Vec<f64> {
    // .npy is C order: write row-major.
    let mut v = Vec::with_capacity(m.nrows() * m.ncols());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            v.push(m[(i, j)]);
        }
    }
    v
}

fn save(dir: &std::path::Path, name: &str, m: &Mat<f64>) -> Result<(), String> {
    write_npy(dir.join(name), &[m.nrows(), m.ncols()], &col_major(m)).map_err(|e| e.to_string())
}

/// Comma-separated values, e.g. `250,500,1000`.
fn parse_list<T: std::str::FromStr>(v: &str, what: &str) -> Result<Vec<T>, String> {
    v.split(',')
        .map(|s| {
            s.trim()
                .parse::<T>()
                .map_err(|_| format!("bad {what} {s:?}"))
        })
        .collect()
}

pub fn run(args: &[String]) -> Result<(), String> {
    let mut sizes = vec![250usize, 500, 1000];
    let mut iters = 10usize;
    let mut reps = 3usize;
    let mut pot_reps = 1usize;
    let mut grad = true;
    let mut layer_mesh: Option<std::path::PathBuf> = Some(
        crate::data::data_root()
            .join("faust_5k")
            .join("vtx_5k")
            .join("tr_reg_000.off"),
    );
    // 0.005 is the thesis's α (§5.2.2); 0.00125 and 0.00025 are POT ε = 0.005 and 0.001, the
    // settings behind the POT timings (ε = 4α, see crates/gw/src/gw.rs).
    let mut layer_alphas = vec![0.005, 0.002, 0.001, 0.00125, 0.00025];
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut val = || {
            it.next()
                .ok_or_else(|| format!("{a} needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "--sizes" => sizes = parse_list(val()?, "size")?,
            "--iters" => iters = val()?.parse().map_err(|_| "bad --iters")?,
            "--reps" => reps = val()?.parse().map_err(|_| "bad --reps")?,
            "--pot-reps" => pot_reps = val()?.parse().map_err(|_| "bad --pot-reps")?,
            "--no-grad" => grad = false,
            "--mesh" => layer_mesh = Some(val()?.into()),
            "--no-layer" => layer_mesh = None,
            "--layer-alphas" => layer_alphas = parse_list(val()?, "alpha")?,
            _ => return Err(format!("unknown argument {a:?}\n{USAGE}")),
        }
    }
    let alpha = 0.005;
    let tol = 1e-9;
    println!(
        "bench gw: entropic GW, alpha = {alpha} (POT epsilon = {}), I = {iters}, Sinkhorn marginal tol {tol}, {} threads",
        4.0 * alpha,
        rayon::current_num_threads()
    );
    println!(
        "{:>6} {:>6} | {:>10} {:>10} {:>7} | {:>13} {:>13} {:>9} | {:>9} {:>7} | {:>9}",
        "n0",
        "n",
        "ours [s]",
        "POT [s]",
        "ratio",
        "GW ours",
        "GW POT",
        "rel diff",
        "plan L1",
        "sweeps",
        "GEMMs [s]"
    );
    for &n in &sizes {
        let mut rng = SmallRng::seed_from_u64(7 + n as u64);
        let d0 = dist(&cloud(&mut rng, n, true));
        let d = dist(&cloud(&mut rng, n, false));
        let mu0 = vec![1.0 / n as f64; n];
        let mu = vec![1.0 / n as f64; n];
        let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu0, &mu).map_err(|e| e.to_string())?;
        let mut o = GwOptions::with(alpha, iters);
        o.sinkhorn = SinkhornOptions::with_tol(tol);
        o.sinkhorn.max_iters = 1_000_000;
        let mut o0 = o.clone();
        o0.iterations = 0;
        let init = entropic_gw(&p, None, &o0).map_err(|e| e.to_string())?;
        let start = GwStart {
            gamma: init.gamma.as_ref(),
            log_v: None,
            log_w: None,
        };
        let mut times = Vec::new();
        let mut res = None;
        for _ in 0..reps.max(1) {
            let t = Instant::now();
            let r = entropic_gw(&p, Some(&start), &o).map_err(|e| e.to_string())?;
            times.push(t.elapsed().as_secs_f64());
            res = Some(r);
        }
        let res = res.expect("at least one repetition");
        let dir = workspace_root()
            .join("target")
            .join("bench-gw")
            .join(format!("n{n}"));
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        save(&dir, "d0.npy", &d0)?;
        save(&dir, "d.npy", &d)?;
        write_npy(dir.join("mu0.npy"), &[n], &mu0).map_err(|e| e.to_string())?;
        write_npy(dir.join("mu.npy"), &[n], &mu).map_err(|e| e.to_string())?;
        save(&dir, "pi0.npy", &init.coupling(&mu0, &mu))?;
        save(&dir, "pi_ours.npy", &res.coupling(&mu0, &mu))?;
        let out = run_script(
            "bench_gw.py",
            &[
                dir.display().to_string(),
                alpha.to_string(),
                iters.to_string(),
                tol.to_string(),
                pot_reps.max(1).to_string(),
            ],
        )?;
        let js: serde_json::Value =
            serde_json::from_str(out.trim()).map_err(|e| format!("bad POT output {out:?}: {e}"))?;
        let pot_t = median(
            &js["time"]
                .as_array()
                .ok_or("POT output lacks time")?
                .iter()
                .filter_map(|x| x.as_f64())
                .collect::<Vec<_>>(),
        );
        let pot_gw = js["gw_dist"].as_f64().unwrap_or(f64::NAN);
        let plan = js["plan_l1_diff"].as_f64().unwrap_or(f64::NAN);
        let ours_t = median(&times);
        // The 2(I + 1) dense products D0 π Dᵀ both implementations must form (faer here).
        let gemm_t = (iters + 1) as f64
            * pair_time(
                &d0,
                &res.gamma,
                &d,
                1.0,
                faer::get_global_parallelism(),
                iters + 1,
            );
        println!(
            "{:>6} {:>6} | {:>10.4} {:>10.4} {:>6.1}x | {:>13.9} {:>13.9} {:>9.2e} | {:>9.2e} {:>7} | {:>9.4}",
            n,
            n,
            ours_t,
            pot_t,
            pot_t / ours_t,
            res.gw_loss,
            pot_gw,
            (res.gw_loss - pot_gw).abs() / pot_gw.abs(),
            plan,
            res.info.sinkhorn_iterations,
            gemm_t
        );
    }
    sinkhorn_only(*sizes.last().unwrap_or(&1000), alpha, tol, reps)?;
    println!(
        "(ratio = POT / ours, medians; GW = sum (D0_ij - D_kl)^2 pi_ik pi_jl; plan L1 = |pi_ours - pi_POT|_1; \
         GEMMs = time of the 2(I+1) n^3 products alone, a floor for both codes)"
    );
    if let Some(m) = &layer_mesh {
        if m.exists() {
            layer_workload(m, &layer_alphas, reps, pot_reps)?;
        } else {
            println!(
                "layer workload skipped: {} not found (set NONISO_DATA or pass --mesh)",
                m.display()
            );
        }
    }
    if grad {
        gradient_cost(reps)?;
    }
    Ok(())
}

/// The thesis's own workload (§5.2.2): a real mesh sampled to n = 1000 points (5-NN graph
/// geodesics, max-normalized) mapped onto the 32 × 32 distorted grid (n0 = 1024), I = 50 outer
/// iterations from the default start Γ⁰ (the same Γ⁰ is given to POT as G0; POT's own default,
/// the product coupling, is a fixed point), for each α in `alphas`. Ours runs four ways (the
/// defaults; without the extrapolated warm potentials; all products in f64 (potentials still
/// extrapolated); f64 with plain ω = 1 Sinkhorn and unextrapolated potentials, the
/// configuration before the adaptive over-relaxation), POT with its default inner budget (`numItermax` = 1000), with a
/// budget large enough to converge every projection, and with `warmstart = True` (each the
/// median of `pot_reps` runs). Every row reports the objective and the plan's L1 distance to our
/// default run.
fn layer_workload(
    mesh_path: &std::path::Path,
    alphas: &[f64],
    reps: usize,
    pot_reps: usize,
) -> Result<(), String> {
    let mesh = noniso_mesh::io::read_mesh(mesh_path).map_err(|e| e.to_string())?;
    let mut so = noniso_gw::SamplingOptions::default();
    so.n = 1000;
    let s = noniso_gw::sample_shape(&mesh, &so).map_err(|e| e.to_string())?;
    let (d0, mu0) = noniso_gw::grid_metric(&noniso_gw::GridOptions::default());
    let p = GwProblem::new(d0.as_ref(), s.d.as_ref(), &mu0, &s.mu).map_err(|e| e.to_string())?;
    let iters = 50;
    let (n0, n) = (d0.nrows(), s.d.nrows());
    println!(
        "layer workload (§5.2.2): {} sampled to n = {n}, 32x32 distorted grid n0 = {n0}, I = {iters} from the default start, Sinkhorn tol {:e}",
        mesh_path.display(),
        SinkhornOptions::default().tol
    );
    println!(
        "  {:>6} {:<40} {:>9} {:>8} {:>14} {:>10} {:>10} {:>9}",
        "alpha", "solver", "time [s]", "POT/ours", "GW objective", "rel diff", "plan L1", "sweeps"
    );
    // The dense-product floor: every outer iteration of Alg. C.1 (ours and POT's) needs the
    // pair D0\[μ0\]·Γ·\[μ\]Dᵀ (two n³ products), plus one for the start. faer runs on the
    // workload's own matrices in f32 (our cheapest product) and f64, numpy (POT's BLAS) on
    // random ones of the same shapes (GEMM time does not depend on the values).
    let floor = gemm_floor(&d0, &s.d, iters + 1)?;
    println!(
        "  dense-product floor for {} product pairs: noniso (faer, f32) {:.3} s ({:.0} GFLOP/s), faer f64 {:.3} s ({:.0} GFLOP/s); POT (numpy/OpenBLAS, f64) {:.3} s ({:.0} GFLOP/s), numpy f32 {:.3} s",
        iters + 1,
        floor.ours_f32,
        floor.gflops(floor.ours_f32),
        floor.ours_f64,
        floor.gflops(floor.ours_f64),
        floor.pot_f64,
        floor.gflops(floor.pot_f64),
        floor.pot_f32,
    );
    for &alpha in alphas {
        let o = GwOptions::with(alpha, iters);
        let mut o_noex = o.clone();
        o_noex.extrapolate_potentials = false;
        let mut o64 = o.clone();
        o64.mixed_precision = false;
        let mut o_plain = o64.clone();
        o_plain.sinkhorn.adaptive = false;
        o_plain.extrapolate_potentials = false;
        let mut runs: Vec<(&str, f64, noniso_gw::GwResult)> = Vec::new();
        for (name, opts) in [
            ("noniso (defaults)", &o),
            ("noniso, potentials not extrapolated", &o_noex),
            ("noniso, all products f64", &o64),
            ("noniso, f64, plain Sinkhorn (omega = 1)", &o_plain),
        ] {
            let mut times = Vec::new();
            let mut res = None;
            for _ in 0..reps.max(1) {
                let t = Instant::now();
                let r = entropic_gw(&p, None, opts).map_err(|e| e.to_string())?;
                times.push(t.elapsed().as_secs_f64());
                res = Some(r);
            }
            runs.push((name, median(&times), res.expect("at least one repetition")));
        }
        let mut o0 = o.clone();
        o0.iterations = 0;
        let init = entropic_gw(&p, None, &o0).map_err(|e| e.to_string())?;
        let dir = workspace_root()
            .join("target")
            .join("bench-gw")
            .join("layer");
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        save(&dir, "d0.npy", &d0)?;
        save(&dir, "d.npy", &s.d)?;
        write_npy(dir.join("mu0.npy"), &[n0], &mu0).map_err(|e| e.to_string())?;
        write_npy(dir.join("mu.npy"), &[n], &s.mu).map_err(|e| e.to_string())?;
        save(&dir, "pi0.npy", &init.coupling(&mu0, &s.mu))?;
        let ours = runs[0].2.coupling(&mu0, &s.mu);
        save(&dir, "pi_ours.npy", &ours)?;
        let out = run_script(
            "bench_gw.py",
            &[
                "layer".into(),
                dir.display().to_string(),
                alpha.to_string(),
                iters.to_string(),
                o.sinkhorn.tol.to_string(),
                pot_reps.max(1).to_string(),
            ],
        )?;
        let js: serde_json::Value =
            serde_json::from_str(out.trim()).map_err(|e| format!("bad POT output {out:?}: {e}"))?;
        let variants = js["variants"]
            .as_array()
            .ok_or("POT output lacks variants")?;
        // The fastest POT configuration is the baseline of the ratio column, whether or not its
        // projections converged; the speed-up over the fastest *converged* one is printed beside
        // it. POT stops on ‖πᵀ1 − μ‖₂ ≤ tol, which allows an L1 violation of both marginals up
        // to about √(n0 + n)·tol; a run counts as converged within 10x that.
        let pot_best = variants
            .iter()
            .filter_map(|v| v["time"].as_f64())
            .fold(f64::INFINITY, f64::min);
        let converged = |v: &serde_json::Value| {
            v["marginal_error"]
                .as_f64()
                .is_some_and(|e| e <= 10.0 * ((n0 + n) as f64).sqrt() * o.sinkhorn.tol)
        };
        let pot_best_conv = variants
            .iter()
            .filter(|v| converged(v))
            .filter_map(|v| v["time"].as_f64())
            .fold(f64::INFINITY, f64::min);
        let (ours_t, ours_gw) = (runs[0].1, runs[0].2.gw_loss);
        for (name, t, r) in &runs {
            let pr = r.coupling(&mu0, &s.mu);
            let mut l1 = 0.0;
            for k in 0..n {
                for i in 0..n0 {
                    l1 += (pr[(i, k)] - ours[(i, k)]).abs();
                }
            }
            println!(
                "  {:>6} {:<40} {:>9.3} {:>7.1}x {:>14.9} {:>10.2e} {:>10.2e} {:>9}",
                alpha,
                name,
                t,
                pot_best / t,
                r.gw_loss,
                (r.gw_loss - ours_gw).abs() / ours_gw.abs(),
                l1,
                r.info.sinkhorn_iterations
            );
        }
        for v in variants {
            let t = v["time"].as_f64().unwrap_or(f64::NAN);
            let gw = v["gw_dist"].as_f64().unwrap_or(f64::NAN);
            println!(
                "  {:>6} {:<40} {:>9.3} {:>7.1}x {:>14.9} {:>10.2e} {:>10.2e} {:>9}  marginal violation {:.1e}{}",
                alpha,
                format!("POT {}", v["name"].as_str().unwrap_or("?")),
                t,
                pot_best / t,
                gw,
                (gw - ours_gw).abs() / ours_gw.abs(),
                v["plan_l1_diff"].as_f64().unwrap_or(f64::NAN),
                v["sinkhorn_iterations"]
                    .as_u64()
                    .map_or("?".to_string(), |x| x.to_string()),
                v["marginal_error"].as_f64().unwrap_or(f64::NAN),
                if converged(v) { "" } else { " (NOT converged)" }
            );
        }
        println!(
            "  {:>6} speed-up of the defaults over the fastest POT configuration: {:.1}x; over the fastest converged one: {:.1}x (POT epsilon = {})",
            alpha,
            pot_best / ours_t,
            pot_best_conv / ours_t,
            4.0 * alpha
        );
        println!(
            "  {:>6} largest speed-up any code doing these products in f32 could reach over the fastest POT (POT time / f32 product floor): {:.1}x",
            alpha,
            pot_best / floor.ours_f32
        );
    }
    Ok(())
}

/// Median time of one product pair (a·g)·b over `reps` runs.
fn pair_time<T: faer::traits::ComplexField + Copy>(
    a: &Mat<T>,
    g: &Mat<T>,
    b: &Mat<T>,
    one: T,
    par: faer::Par,
    reps: usize,
) -> f64 {
    let mut tmp = Mat::<T>::zeros(a.nrows(), g.ncols());
    let mut out = Mat::<T>::zeros(a.nrows(), b.ncols());
    let mut ts = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t = Instant::now();
        faer::linalg::matmul::matmul(
            tmp.as_mut(),
            faer::Accum::Replace,
            a.as_ref(),
            g.as_ref(),
            one,
            par,
        );
        faer::linalg::matmul::matmul(
            out.as_mut(),
            faer::Accum::Replace,
            tmp.as_ref(),
            b.as_ref(),
            one,
            par,
        );
        ts.push(t.elapsed().as_secs_f64());
    }
    median(&ts)
}

/// Times of `pairs` product pairs D0\[μ0\]·Γ·\[μ\]Dᵀ (medians of 7 single pairs, scaled).
struct GemmFloor {
    pairs: usize,
    flops_per_pair: f64,
    ours_f32: f64,
    ours_f64: f64,
    pot_f64: f64,
    pot_f32: f64,
}

impl GemmFloor {
    fn gflops(&self, total_s: f64) -> f64 {
        self.flops_per_pair * self.pairs as f64 / total_s / 1e9
    }
}

fn gemm_floor(d0: &Mat<f64>, d: &Mat<f64>, pairs: usize) -> Result<GemmFloor, String> {
    let (n0, n) = (d0.nrows(), d.nrows());
    // Any strictly positive plan of the right shape: GEMM time does not depend on the values
    // (no subnormals here).
    let gamma = Mat::<f64>::from_fn(n0, n, |i, k| 1.0 + ((i * 31 + k * 17) % 101) as f64 / 101.0);
    let par = faer::get_global_parallelism();
    let reps = 7;
    let ours_f64 = pair_time(d0, &gamma, d, 1.0, par, reps);
    let cast = |m: &Mat<f64>| Mat::<f32>::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] as f32);
    let ours_f32 = pair_time(&cast(d0), &cast(&gamma), &cast(d), 1.0f32, par, reps);
    let out = run_script(
        "bench_gw.py",
        &[
            "gemm".into(),
            n0.to_string(),
            n.to_string(),
            reps.to_string(),
        ],
    )?;
    let js: serde_json::Value =
        serde_json::from_str(out.trim()).map_err(|e| format!("bad numpy output {out:?}: {e}"))?;
    let get = |k: &str| {
        js[k]
            .as_f64()
            .ok_or_else(|| format!("numpy output lacks {k}: {out}"))
    };
    let p = pairs as f64;
    Ok(GemmFloor {
        pairs,
        flops_per_pair: 2.0 * (n0 * n0 * n + n0 * n * n) as f64,
        ours_f32: ours_f32 * p,
        ours_f64: ours_f64 * p,
        pot_f64: get("pair_f64")? * p,
        pot_f32: get("pair_f32")? * p,
    })
}

/// One cold-started projection of the first GW kernel, K = exp(D0\[μ0\]Γ⁰\[μ\]Dᵀ/α), ours vs
/// `ot.sinkhorn(μ0, μ, M = −ln K, reg = 1)` (same kernel, same marginals, same tolerance).
fn sinkhorn_only(n: usize, alpha: f64, tol: f64, reps: usize) -> Result<(), String> {
    let dir = workspace_root()
        .join("target")
        .join("bench-gw")
        .join(format!("n{n}"));
    let read = |name: &str| -> Result<Mat<f64>, String> {
        let a = noniso_mesh::io::npy::read_npy(dir.join(name)).map_err(|e| e.to_string())?;
        let (r, c) = a.dims2().ok_or("expected a matrix")?;
        Ok(Mat::from_fn(r, c, |i, j| a.data[i * c + j]))
    };
    let (d0, d, pi0) = (read("d0.npy")?, read("d.npy")?, read("pi0.npy")?);
    let m = 1.0 / n as f64;
    // X = D0 π⁰ Dᵀ; Z = X / α (Γ-space log-kernel).
    let mut tmp = Mat::<f64>::zeros(n, n);
    let mut z = Mat::<f64>::zeros(n, n);
    let par = faer::get_global_parallelism();
    faer::linalg::matmul::matmul(
        tmp.as_mut(),
        faer::Accum::Replace,
        d0.as_ref(),
        pi0.as_ref(),
        1.0,
        par,
    );
    faer::linalg::matmul::matmul(
        z.as_mut(),
        faer::Accum::Replace,
        tmp.as_ref(),
        d.transpose(),
        1.0 / alpha,
        par,
    );
    save(&dir, "z.npy", &z)?;
    let mu = vec![m; n];
    let opts = SinkhornOptions::with_tol(tol);
    let mut times = Vec::new();
    let mut info = None;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        let r = noniso_gw::sinkhorn_projection(z.as_ref(), &mu, &mu, None, &opts)
            .map_err(|e| e.to_string())?;
        times.push(t.elapsed().as_secs_f64());
        info = Some(r.info);
    }
    let info = info.expect("at least one repetition");
    let out = run_script(
        "bench_gw.py",
        &[
            "sinkhorn".into(),
            dir.display().to_string(),
            tol.to_string(),
            reps.max(1).to_string(),
        ],
    )?;
    let js: serde_json::Value =
        serde_json::from_str(out.trim()).map_err(|e| format!("bad POT output {out:?}: {e}"))?;
    let pt = median(
        &js["time"]
            .as_array()
            .ok_or("POT output lacks time")?
            .iter()
            .filter_map(|x| x.as_f64())
            .collect::<Vec<_>>(),
    );
    let (ot_, pt_) = (median(&times), pt);
    println!(
        "one cold Sinkhorn projection, n0 = n = {n}: ours {ot_:.4} s ({} sweeps, violation {:.1e}) vs ot.sinkhorn {pt_:.4} s ({} iterations, violation {:.1e}): {:.1}x",
        info.iterations,
        info.marginal_error,
        js["iterations"].as_u64().unwrap_or(0),
        js["marginal_error"].as_f64().unwrap_or(f64::NAN),
        pt_ / ot_
    );
    Ok(())
}

/// Metric alignment layer timing at the thesis' size: n = 1000 source points, the 32 × 32
/// distorted grid (n0 = 1024): initial 50 iterations, then I = 5 warm-started taped iterations
/// and the backward pass to dL/dD0 (§5.4 "Timing": ~1 s, ~0.2 s and ~1 s on a GPU).
fn gradient_cost(reps: usize) -> Result<(), String> {
    let n = 1000;
    let mut rng = SmallRng::seed_from_u64(99);
    let d = dist(&cloud(&mut rng, n, false));
    let mu = vec![1.0 / n as f64; n];
    let (d0, mu0) = noniso_gw::grid_metric(&noniso_gw::GridOptions::default());
    let p = GwProblem::new(d0.as_ref(), d.as_ref(), &mu0, &mu).map_err(|e| e.to_string())?;
    let lo = noniso_gw::LayerOptions::default();
    let (o50, o5) = (lo.initial.clone(), lo.warm.clone());
    let (mut t50, mut t5, mut tb) = (Vec::new(), Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        let init = entropic_gw(&p, None, &o50).map_err(|e| e.to_string())?;
        t50.push(t.elapsed().as_secs_f64());
        let start = GwStart {
            gamma: init.gamma.as_ref(),
            log_v: Some(&init.log_v),
            log_w: Some(&init.log_w),
        };
        let t = Instant::now();
        let (res, tape) = entropic_gw_taped(&p, Some(&start), &o5).map_err(|e| e.to_string())?;
        t5.push(t.elapsed().as_secs_f64());
        let g = Mat::from_fn(1024, n, |i, k| ((i * 7 + k * 3) % 11) as f64 - 5.0);
        let t = Instant::now();
        let grad = tape.backward(g.as_ref()).map_err(|e| e.to_string())?;
        tb.push(t.elapsed().as_secs_f64());
        last = Some((res, grad));
    }
    let (res, grad) = last.expect("at least one repetition");
    println!(
        "metric alignment layer, n0 = 1024 (32x32 distorted grid), n = {n}: initial 50 iterations {:.3} s, 5 taped warm-started iterations {:.3} s ({} sweeps), backward dL/dD0 {:.3} s (5 Schur systems of size {}, max residual {:.1e}); median of {}",
        median(&t50),
        median(&t5),
        res.info.sinkhorn_iterations,
        median(&tb),
        grad.info.system_size,
        grad.info.max_residual,
        reps.max(1)
    );
    Ok(())
}
