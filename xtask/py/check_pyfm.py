"""Peer check for `cargo xtask check pyfm`: pyFM's functional map of a vertex map, in pyFM's own
convention, from arrays written by the xtask. usage: check_pyfm.py DIR
DIR holds evects1.npy (n1 x k1), evects2.npy (n2 x k2), A2.npy (n2,), p2p_21.npy (n2,).
Writes DIR/FM_12.npy (k2 x k1) and prints its shape as JSON."""
import json
import sys

import numpy as np
from pyFM.spectral.convert import FM_to_p2p, p2p_to_FM

d = sys.argv[1]
e1 = np.load(f"{d}/evects1.npy")
e2 = np.load(f"{d}/evects2.npy")
a2 = np.load(f"{d}/A2.npy")
p2p_21 = np.load(f"{d}/p2p_21.npy").astype(np.int64)
fm12 = p2p_to_FM(p2p_21, e1, e2, A2=a2)
np.save(f"{d}/FM_12.npy", fm12)
# And back to vertex maps, with both of pyFM's recoveries.
back = FM_to_p2p(fm12, e1, e2)  # default: nearest of Psi2 rows among Psi1 FM_12^T (eq. 2.6 form)
np.save(f"{d}/p2p_21_back.npy", np.asarray(back).astype(np.float64))
adj = FM_to_p2p(fm12, e1, e2, use_adj=True)  # adjoint: Psi2 FM_12 among Psi1 (eq. 2.4)
np.save(f"{d}/p2p_21_adj.npy", np.asarray(adj).astype(np.float64))
print(json.dumps({"shape": list(fm12.shape)}))
