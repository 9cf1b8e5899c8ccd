"""Peer for `cargo xtask bench gw`: POT's entropic Gromov-Wasserstein on the inputs written by
the Rust side (D0, D, mu0, mu, pi0 as .npy), same iteration (square loss, PGD solver,
epsilon = 4 * alpha, see crates/gw/src/gw.rs). Prints one JSON object."""
import json
import sys
import time

import numpy as np
import ot


def sinkhorn_only():
    d, tol, reps = sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
    Z = np.load(f"{d}/z.npy")
    mu0 = np.load(f"{d}/mu0.npy")
    mu = np.load(f"{d}/mu.npy")
    M = -Z  # ot.sinkhorn's kernel is exp(-M / reg) = exp(Z) with reg = 1
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        T, log = ot.sinkhorn(mu0, mu, M, 1.0, numItermax=1_000_000, stopThr=tol, log=True)
        times.append(time.perf_counter() - t)
    marg = float(np.abs(T.sum(1) - mu0).sum() + np.abs(T.sum(0) - mu).sum())
    print(json.dumps({"time": times, "iterations": int(log.get("niter", 0)), "marginal_error": marg}))


def layer():
    """The thesis's layer workload (mesh samples vs the 32x32 grid, I outer iterations from the
    Rust side's default start), under three inner-Sinkhorn budgets of POT."""
    import ot.gromov._bregman as gb

    d, alpha, iters, tol = sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
    reps = int(sys.argv[6]) if len(sys.argv) > 6 else 1
    D0 = np.load(f"{d}/d0.npy")
    D = np.load(f"{d}/d.npy")
    mu0 = np.load(f"{d}/mu0.npy")
    mu = np.load(f"{d}/mu.npy")
    pi0 = np.load(f"{d}/pi0.npy")
    ours = np.load(f"{d}/pi_ours.npy")
    inner = gb.sinkhorn
    count = {"n": 0}

    def counting(*a, **k):
        want_log = k.get("log", False)
        k["log"] = True
        T, lg = inner(*a, **k)
        count["n"] += int(lg.get("niter", 0))
        return (T, lg) if want_log else T

    gb.sinkhorn = counting
    variants = [
        ("default budget (numItermax 1000)", dict(stopThr=tol), False),
        ("converged (numItermax 1e6)", dict(numItermax=1_000_000, stopThr=tol), False),
        ("warmstart=True, numItermax 1e6", dict(numItermax=1_000_000, stopThr=tol), True),
    ]
    out = []
    for name, kw, warm in variants:
        times = []
        for _ in range(max(reps, 1)):
            count["n"] = 0
            t = time.perf_counter()
            T, log = ot.gromov.entropic_gromov_wasserstein(
                D0, D, mu0, mu, loss_fun="square_loss", epsilon=4.0 * alpha, symmetric=True,
                G0=pi0, max_iter=iters, tol=0.0, solver="PGD", warmstart=warm, log=True, **kw)
            times.append(time.perf_counter() - t)
        out.append({
            "name": name,
            "time": float(np.median(times)),
            "gw_dist": float(log["gw_dist"]),
            "plan_l1_diff": float(np.abs(ours - T).sum()),
            "marginal_error": float(np.abs(T.sum(1) - mu0).sum() + np.abs(T.sum(0) - mu).sum()),
            "sinkhorn_iterations": count["n"],
        })
    print(json.dumps({"variants": out}))


def gemm():
    """Median time of one product pair D0 @ G @ D (n0 x n0, n0 x n, n x n) in numpy, f64 (what
    POT's iteration does) and f32: the dense-product floor of `bench gw`'s layer workload."""
    n0, n, reps = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    rng = np.random.default_rng(0)
    out = {}
    for name, dt in (("pair_f64", np.float64), ("pair_f32", np.float32)):
        a = rng.random((n0, n0)).astype(dt)
        g = rng.random((n0, n)).astype(dt)
        b = rng.random((n, n)).astype(dt)
        times = []
        for _ in range(reps):
            t = time.perf_counter()
            (a @ g) @ b
            times.append(time.perf_counter() - t)
        out[name] = float(np.median(times))
    print(json.dumps(out))


def main():
    if sys.argv[1] == "gemm":
        return gemm()
    if sys.argv[1] == "sinkhorn":
        return sinkhorn_only()
    if sys.argv[1] == "layer":
        return layer()
    d, alpha, iters, tol, reps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
    D0 = np.load(f"{d}/d0.npy")
    D = np.load(f"{d}/d.npy")
    mu0 = np.load(f"{d}/mu0.npy")
    mu = np.load(f"{d}/mu.npy")
    pi0 = np.load(f"{d}/pi0.npy")
    times = []
    T = None
    log = None
    for _ in range(reps):
        t = time.perf_counter()
        T, log = ot.gromov.entropic_gromov_wasserstein(
            D0, D, mu0, mu, loss_fun="square_loss", epsilon=4.0 * alpha, symmetric=True,
            G0=pi0, max_iter=iters, tol=0.0, solver="PGD", log=True,
            numItermax=1_000_000, stopThr=tol)
        times.append(time.perf_counter() - t)
    marg = float(np.abs(T.sum(1) - mu0).sum() + np.abs(T.sum(0) - mu).sum())
    out = {"time": times, "gw_dist": float(log["gw_dist"]), "marginal_error": marg}
    try:
        ours = np.load(f"{d}/pi_ours.npy")
        out["plan_l1_diff"] = float(np.abs(ours - T).sum())
    except FileNotFoundError:
        pass
    print(json.dumps(out))


if __name__ == "__main__":
    main()
