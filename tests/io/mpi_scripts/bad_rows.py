"""mpirun -n 2 python bad_rows.py RUN: a missing particle must raise on every rank, writing nothing."""
import os
import sys

import numpy as np
from mpi4py import MPI

from mpigran.io.snapshots import SnapshotWriter

comm = MPI.COMM_WORLD
w = SnapshotWriter(comm, sys.argv[1], 2, 10, {})
ids = np.arange(5 * comm.rank, 5 * comm.rank + 5 - comm.rank, dtype=np.int64)  # rank 1 lacks id 9
try:
    w.write(0, 0.0, 1.0, ids, {"rho": np.ones(ids.shape[0])})
    ok = 0
except ValueError:
    ok = 1
if comm.allreduce(ok) == comm.size and not os.listdir(os.path.join(sys.argv[1], "snapshots")):
    if comm.rank == 0:
        print("RAISED-ON-ALL", flush=True)
