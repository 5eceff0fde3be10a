"""mpirun -n K python write_run.py RUN N NSNAP DIM PRECISION [SLEEP [MAX_RUNS [CHUNK_ROWS]]]: writes NSNAP snapshots."""
import os
import sys
import time

from mpi4py import MPI

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fields import make_fields, owned_ids  # noqa: E402
from mpigran.io.snapshots import SnapshotWriter  # noqa: E402

run, n, nsnap, dim, prec = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
pause = float(sys.argv[6]) if len(sys.argv) > 6 else 0.0
max_runs = int(sys.argv[7]) if len(sys.argv) > 7 else 1024
chunk_rows = int(sys.argv[8]) if len(sys.argv) > 8 else 131072
comm = MPI.COMM_WORLD
with open(os.path.join(os.path.dirname(os.path.abspath(run)), f"pid.{os.path.basename(run)}.{comm.rank}"), "w") as fh:
    fh.write(str(os.getpid()))  # lets the crash test SIGKILL one rank
meta = {"job": '[output]\npath = "run"\n', "parameters": {"rho_s": {"value": 2650.0, "unit": "kg/m^3"}},
        "scene": "test"}
w = SnapshotWriter(comm, run, dim, n, meta, precision=prec, max_runs=max_runs,
                   chunk_rows=chunk_rows)
ids = owned_ids(n, comm.rank, comm.size)
for k in range(nsnap):
    t = 0.1 * k
    info = w.write(10 * k, t, 1e-4, ids, make_fields(ids, dim, t))
    if comm.rank == 0:
        print(f"wrote {info['path']} {info['bytes']} {info['seconds']:.3f} exchanged={info['exchanged']}",
              flush=True)
    time.sleep(pause)
