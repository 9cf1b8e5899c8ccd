"""Peer timings for `cargo xtask bench mesh`: numpy/scipy cotan assembly, robust-laplacian and
potpourri3d's heat-method setup on the same vertices/faces (read from .npy files written by the
xtask). Prints one JSON object with lists of seconds per repetition."""
import json, sys, time
import numpy as np
import scipy.sparse as sp

vpath, fpath, reps = sys.argv[1], sys.argv[2], int(sys.argv[3])


def cotan_scipy(V, F):
    # Vectorized weak cotangent Laplacian W (PSD) and lumped mass, the textbook numpy way.
    n = V.shape[0]
    rows, cols, vals = [], [], []
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    for c in range(3):
        i, j, k = F[:, c], F[:, (c + 1) % 3], F[:, (c + 2) % 3]
        e1, e2 = V[j] - V[i], V[k] - V[i]
        cot = np.einsum("ij,ij->i", e1, e2) / np.linalg.norm(np.cross(e1, e2), axis=1)
        w = 0.5 * cot
        rows += [j, k, j, k]
        cols += [k, j, j, k]
        vals += [-w, -w, w, w]
    W = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    A = np.bincount(F.ravel(), weights=np.repeat(area / 3.0, 3), minlength=n)
    return W, sp.diags(A)


out = {"load_npy": [], "scipy_cotan": [], "robust_laplacian": [], "pp3d_heat_setup": []}
for _ in range(reps):
    t = time.perf_counter(); V = np.load(vpath); F = np.load(fpath).astype(np.int64); out["load_npy"].append(time.perf_counter() - t)
    t = time.perf_counter(); cotan_scipy(V, F); out["scipy_cotan"].append(time.perf_counter() - t)
    try:
        import robust_laplacian
        t = time.perf_counter(); robust_laplacian.mesh_laplacian(V, F); out["robust_laplacian"].append(time.perf_counter() - t)
    except Exception as e:  # noqa: BLE001
        out["robust_laplacian_error"] = str(e)
    try:
        import potpourri3d as pp3d
        t = time.perf_counter(); pp3d.MeshHeatMethodDistanceSolver(V, F); out["pp3d_heat_setup"].append(time.perf_counter() - t)
    except Exception as e:  # noqa: BLE001
        out["pp3d_error"] = str(e)
print(json.dumps(out))
