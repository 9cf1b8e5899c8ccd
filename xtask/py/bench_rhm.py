"""Peer side of `cargo xtask bench rhm`: runs the public NumPy port of RHM (../shared/peers/rhm-port,
MIT) on the problem that the xtask wrote into DIR, so that both implementations minimize the same
energy: the same unit-area meshes, the same cotan stiffness W and lumped masses A (set on the
port's TriMesh objects in place of its intrinsic-Delaunay operators), the same geodesic embeddings
X1, X2, the same initial maps and the same alpha / beta schedule.

usage: bench_rhm.py PORT_DIR DIR ITERS [--jobs J] [--embed | --first-p21]
  refine: writes DIR/port_{12,21}_{face,bary}.npy (precise maps) and prints one JSON line with
          the refinement seconds and the port's own energy log;
  --first-p21: instead writes the port's first P-step (P21 from the start, at beta_1) as
          DIR/port_first21_{face,bary}.npy, for the exactness check;
  --embed: instead times the port's own embedding (QEM samples, heat geodesics, SMACOF, biharmonic
          fill) of both meshes and writes DIR/port_X{1,2}.npy.
"""
import json
import os
import sys
import time

import numpy as np
import scipy.sparse as sp


def load_mesh(TriMesh, d, i):
    v = np.load(os.path.join(d, f"verts{i}.npy"))
    f = np.load(os.path.join(d, f"faces{i}.npy")).astype(np.int64)
    m = TriMesh(v, f)
    r = np.load(os.path.join(d, f"W{i}_rows.npy"))
    c = np.load(os.path.join(d, f"W{i}_cols.npy"))
    x = np.load(os.path.join(d, f"W{i}_vals.npy"))
    n = v.shape[0]
    m.stiffness = sp.csr_matrix((x, (r, c)), shape=(n, n))
    m.mass = sp.diags(np.load(os.path.join(d, f"A{i}.npy"))).tocsc()
    return m


def main():
    port, d, iters = sys.argv[1], sys.argv[2], int(sys.argv[3])
    jobs = 1
    if "--jobs" in sys.argv:
        jobs = int(sys.argv[sys.argv.index("--jobs") + 1])
    sys.path.insert(0, port)
    from pyFM.mesh import TriMesh
    import densemaps.numpy as dm

    m1, m2 = load_mesh(TriMesh, d, 1), load_mesh(TriMesh, d, 2)
    if "--embed" in sys.argv:
        from rhm.geometry_utils import compute_embedding

        out = {}
        for i, path in [(1, "mesh1.off"), (2, "mesh2.off")]:
            m = TriMesh.load(os.path.join(d, path), area_normalize=True, center=True).process(
                k=50, intrinsic=True
            )
            t = time.time()
            x = compute_embedding(m, n_samples=500, n_components=8)
            out[f"embedding{i}_s"] = time.time() - t
            np.save(os.path.join(d, f"port_X{i}.npy"), np.asarray(x))
        print(json.dumps(out))
        return
    import rhm.numpy.rhm_solver as rn

    x1, x2 = np.load(os.path.join(d, "X1.npy")), np.load(os.path.join(d, "X2.npy"))

    def init(tag, faces_tgt, n_tgt):
        f = np.load(os.path.join(d, f"init{tag}_face.npy")).astype(np.int64)
        b = np.load(os.path.join(d, f"init{tag}_bary.npy"))
        return dm.PreciseMap(f, b, faces_tgt, n1=n_tgt)

    p12 = init("12", m2.faces, m2.n_vertices)
    p21 = init("21", m1.faces, m1.n_vertices)
    if "--first-p21" in sys.argv:
        x12, x21 = p12 @ x2, p21 @ x1
        p = rn.solve_P12(x2, x1, x21, x12, m2.area, m1.area, 5e-4, 5e-3, faces2=m1.faces,
                         n_jobs=jobs, precise=True)
        np.save(os.path.join(d, "port_first21_face.npy"), np.asarray(p.v2f_21, dtype=np.int64))
        np.save(os.path.join(d, "port_first21_bary.npy"), np.asarray(p.bary_coords, dtype=np.float64))
        print(json.dumps({"first_p21": True}))
        return
    t = time.time()
    p12o, p21o, log = rn.rhm_refine_fast(
        m1, m2, x1, x2, p12, p21, nit_max=iters, nit_min=iters, precise=True,
        last_precise=True, log=True, n_jobs=jobs,
    )
    refine_s = time.time() - t
    for tag, p in [("12", p12o), ("21", p21o)]:
        np.save(os.path.join(d, f"port_{tag}_face.npy"), np.asarray(p.v2f_21, dtype=np.int64))
        np.save(os.path.join(d, f"port_{tag}_bary.npy"), np.asarray(p.bary_coords, dtype=np.float64))
    print(json.dumps({
        "refine_s": refine_s,
        "iterations": iters,
        "log_total": [float(np.asarray(e).ravel()[-1]) for e in log],
    }))


if __name__ == "__main__":
    main()
