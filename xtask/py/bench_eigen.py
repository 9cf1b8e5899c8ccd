"""Peer side of `cargo xtask bench eigen`: scipy.sparse.linalg.eigsh on the same W and unit-area
lumped mass A that noniso exported, timed over several runs, then compared with noniso's
eigenpairs. Prints one JSON object on stdout.

usage: bench_eigen.py WA.npz OURS.npz K RUNS SIGMA
"""
import json
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla


def residuals(W, m, lam, phi):
    r = W @ phi - (m[:, None] * phi) * lam[None, :]
    return np.sqrt((r * r / m[:, None]).sum(axis=0)) / (np.abs(lam) + 1.0)


def main():
    wa_path, ours_path, k, runs, sigma = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
    wa = np.load(wa_path)
    n = wa["mass"].shape[0]
    W = sp.csc_matrix((wa["vals"], (wa["rows"].astype(np.int64), wa["cols"].astype(np.int64))), shape=(n, n))
    m = wa["mass"]
    M = sp.diags(m).tocsc()
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        lam_s, phi_s = sla.eigsh(W, k=k, M=M, sigma=sigma, which="LM")
        times.append(time.perf_counter() - t)
    order = np.argsort(lam_s)
    lam_s, phi_s = lam_s[order], phi_s[:, order]
    ours = np.load(ours_path)
    lam_o, phi_o = ours["evals"], ours["evecs"]
    d = np.abs(lam_o - lam_s)
    rel1 = float(np.max(d / (np.abs(lam_s) + 1.0)))
    rel = float(np.max(d[1:] / np.abs(lam_s[1:]))) if k > 1 else 0.0
    # Subspace comparison on the largest leading block that ends at a clear gap.
    j = k
    for jj in range(k - 1, 0, -1):
        if (lam_s[jj] - lam_s[jj - 1]) / (abs(lam_s[jj]) + 1.0) > 1e-3:
            j = jj
            break
    c = phi_o[:, :j].T @ (m[:, None] * phi_s[:, :j])
    sv = np.linalg.svd(c, compute_uv=False)
    print(json.dumps({
        "times": times,
        "max_rel_eval_diff_lambda_plus_1": rel1,
        "max_rel_eval_diff": rel,
        "min_subspace_cos": float(sv.min()),
        "subspace_dim": int(j),
        "scipy_max_residual": float(residuals(W, m, lam_s, phi_s).max()),
        "ours_max_residual_recomputed": float(residuals(W, m, lam_o, phi_o).max()),
        "ours_A_orth_error": float(np.abs(phi_o.T @ (m[:, None] * phi_o) - np.eye(k)).max()),
    }))


if __name__ == "__main__":
    main()
