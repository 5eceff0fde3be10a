#!/usr/bin/env python
"""Snapshot write bandwidth: python scripts/bench_io.py [--n 1000000] [--ranks 1 2] [--dir D].

Writes 2-D snapshots of fields id, x, v, rho, sigma, p, e (float64) with
mpigran.io.snapshots.SnapshotWriter under mpirun -n K for each K and prints
MB/s and bytes per particle. 'blocks' ownership = contiguous id ranges (a
freshly generated lattice); 'scattered' = random ownership (forces the
Alltoallv exchange path).
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def worker(n, run, layout, reps):
    import numpy as np
    from mpi4py import MPI
    sys.path.insert(0, ROOT)
    from mpigran.io.snapshots import SnapshotWriter
    comm = MPI.COMM_WORLD
    r, p = comm.rank, comm.size
    if layout == "blocks":
        ids = np.arange(n * r // p, n * (r + 1) // p, dtype=np.int64)
    else:
        perm = np.random.default_rng(1).permutation(n)
        ids = perm[n * r // p: n * (r + 1) // p].astype(np.int64)
    m = ids.shape[0]
    rng = np.random.default_rng(r)
    fields = {"x": rng.random((m, 2)), "v": rng.random((m, 2)), "rho": rng.random(m),
              "sigma": rng.random((m, 6)), "p": rng.random(m), "e": rng.random(m)}
    w = SnapshotWriter(comm, run, 2, n, {"job": "", "parameters": {}}, precision="float64")
    times, nbytes = [], 0
    for k in range(reps + 1):  # first write warms up (file system, MPI-IO setup)
        comm.Barrier()
        t0 = time.perf_counter()
        info = w.write(k, 0.1 * k, 1e-4, ids, fields)
        dt = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
        nbytes = info["bytes"]
        if k:
            times.append(dt)
        if r == 0:
            os.remove(info["path"])
    if r == 0:
        best = min(times)
        print(f"ranks={p} layout={layout:9s} N={n} file={nbytes / 1e6:.1f} MB "
              f"bytes/particle={nbytes / n:.1f} time={best:.3f} s (best of {reps}) "
              f"bandwidth={nbytes / best / 1e6:.0f} MB/s", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--layouts", nargs="+", default=["blocks", "scattered"])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--dir", default=None, help="where to write (default: a temporary folder)")
    ap.add_argument("--worker", nargs=2, metavar=("RUN", "LAYOUT"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        return worker(a.n, a.worker[0], a.worker[1], a.reps)
    base = tempfile.mkdtemp(prefix="bench_io_", dir=a.dir)
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    try:
        for k in a.ranks:
            for layout in a.layouts:
                run = os.path.join(base, f"r{k}_{layout}")
                subprocess.run(["mpirun", "--allow-run-as-root", "--oversubscribe", "-x", "PYTHONPATH",
                                "-n", str(k), sys.executable, os.path.abspath(__file__), "--n", str(a.n),
                                "--reps", str(a.reps), "--worker", run, layout],
                               env=env, check=True, timeout=600)
    finally:
        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
