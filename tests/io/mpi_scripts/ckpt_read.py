"""mpirun -n K python ckpt_read.py RUN N: reads the latest checkpoint and checks every row."""
import os
import sys

import numpy as np
from mpi4py import MPI

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fields import make_fields  # noqa: E402
from mpigran.io.restart import read_checkpoint  # noqa: E402

run, n = sys.argv[1], int(sys.argv[2])
comm = MPI.COMM_WORLD
try:
    meta, ids, fields = read_checkpoint(comm, run)
    exp = make_fields(ids, 2, 0.37)
    exp["L"] = np.repeat(exp["x"][:, :1, None], 9, axis=1).reshape(-1, 3, 3) * np.pi
    assert sorted(fields) == sorted(exp), sorted(fields)
    for k in exp:  # bit-identical, dtype preserved
        assert fields[k].dtype == exp[k].dtype and np.array_equal(fields[k], exp[k]), k
    assert meta["t"] == 0.37 and meta["dt"] == 1.25e-5, meta
    assert meta["state"] == {"integrator": "kdk", "rng": [1, 2, 3], "wall_phase": 0.1 + 0.2}, meta["state"]
    assert meta["decomposition"] == {"kind": "rcb", "cuts": [0.5]}
    if meta["n_ranks_written"] == comm.size:
        assert meta["same_layout"]
        want = np.load(os.path.join(run, f"expect_rank{comm.rank}.npy"))
        assert np.array_equal(ids, want), "not the same particles in the same order"
    else:
        assert not meta["same_layout"]
        lo, hi = n * comm.rank // comm.size, n * (comm.rank + 1) // comm.size
        assert ids.shape[0] == hi - lo, (ids.shape, lo, hi)
    allids = np.concatenate(comm.allgather(ids))  # test-only gather
    assert np.array_equal(np.sort(allids), np.arange(n)), "ids lost or duplicated"
    if comm.rank == 0:
        print(f"OK step={meta['step']} ranks {meta['n_ranks_written']}->{comm.size}", flush=True)
except Exception as ex:
    print(f"rank {comm.rank}: FAIL {ex!r}", flush=True)
    comm.Abort(1)
