"""Peer for `cargo xtask bench project`: pyFM's precise projection (DND, Ezuz & Ben-Chen 2017,
App. A.2 culling) of query points onto a triangle mesh embedded in R^k.

usage: bench_project.py DIR [--batch B] [--limit N]
DIR holds verts.npy (n1 x k), faces.npy (m1 x 3, float), queries.npy (n2 x k).
Writes DIR/pyfm_faces.npy and DIR/pyfm_sqdist.npy (float64) and prints one JSON line with the
wall time in seconds.
"""

import json
import sys
import time

import numpy as np
from pyFM.spectral.projection_utils import nn_query_precise_np


def main():
    d = sys.argv[1]
    args = sys.argv[2:]
    batch = None
    limit = None
    if "--batch" in args:
        batch = int(args[args.index("--batch") + 1])
    if "--limit" in args:
        limit = int(args[args.index("--limit") + 1])
    verts = np.load(f"{d}/verts.npy")
    faces = np.load(f"{d}/faces.npy").astype(np.int64)
    queries = np.load(f"{d}/queries.npy")
    if limit is not None:
        queries = queries[:limit]
    t0 = time.perf_counter()
    face_match, bary, dist = nn_query_precise_np(
        verts, faces, queries, return_dist=True, batch_size=batch
    )
    dt = time.perf_counter() - t0
    np.save(f"{d}/pyfm_faces.npy", face_match.astype(np.float64))
    np.save(f"{d}/pyfm_sqdist.npy", (dist.astype(np.float64)) ** 2)
    print(json.dumps({"time_s": dt, "n_queries": int(queries.shape[0]), "batch": batch}))


if __name__ == "__main__":
    main()
