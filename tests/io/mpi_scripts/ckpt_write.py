"""mpirun -n K python ckpt_write.py RUN N STEP: writes a checkpoint and each rank's expected rows."""
import os
import sys

import numpy as np
from mpi4py import MPI

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fields import make_fields, owned_ids  # noqa: E402
from mpigran.io.restart import write_checkpoint  # noqa: E402

run, n, step = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
comm = MPI.COMM_WORLD
try:
    ids = owned_ids(n, comm.rank, comm.size, seed=3)  # local storage order
    # Pass rows shuffled, with local_order = each row's local index.
    rng = np.random.default_rng(comm.rank)
    shuf = rng.permutation(ids.shape[0])
    f = make_fields(ids, 2, 0.37)
    f["L"] = np.repeat(f["x"][:, :1, None], 9, axis=1).reshape(-1, 3, 3) * np.pi
    state = {"integrator": "kdk", "rng": [1, 2, 3], "wall_phase": 0.1 + 0.2}
    info = write_checkpoint(comm, run, step, 0.37, 1.25e-5, ids[shuf], {k: a[shuf] for k, a in f.items()},
                            local_order=shuf, decomposition={"kind": "rcb", "cuts": [0.5]}, state=state,
                            keep=2)
    np.save(os.path.join(run, f"expect_rank{comm.rank}.npy"), ids)
    if comm.rank == 0:
        print("wrote", info["path"], info["bytes"], flush=True)
except Exception as ex:  # never hang the other rank
    print(f"rank {comm.rank}: {ex!r}", flush=True)
    comm.Abort(1)
