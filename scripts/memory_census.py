#!/usr/bin/env python
"""Where a rank's bytes per particle go (issue 17 item 3): every numpy buffer reachable from a
running Simulation, by attribute path, after a few steps of the benchmark column.

    .venv/bin/python scripts/memory_census.py --n 100000 --dim 3 [--steps 3] [--top 25]

One process (no mpirun needed). Walks the Simulation's object graph (attributes, dicts, lists,
tuples; depth-limited), counts each buffer once (views are charged to the array owning the
memory) and prints the largest ones in bytes per owned particle, then the total against the
peak RSS growth of the run. What the walk cannot see (Numba's compiled code, MPI, temporaries
freed before the end) is the difference between the two.
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def _owner(a):
    while isinstance(a.base, np.ndarray):
        a = a.base
    return a


def census(root, max_depth=6):
    """{id(owner buffer): (path, nbytes)} of every ndarray reachable from ``root``."""
    seen_obj, found = set(), {}
    stack = [(root, "sim", 0)]
    while stack:
        obj, path, depth = stack.pop()
        if id(obj) in seen_obj or depth > max_depth:
            continue
        seen_obj.add(id(obj))
        if isinstance(obj, np.ndarray):
            own = _owner(obj)
            if id(own) not in found or len(path) < len(found[id(own)][0]):
                found[id(own)] = (path, own.nbytes)
            continue
        if isinstance(obj, (str, bytes, int, float, bool, type(None))) or callable(obj) and not hasattr(obj, "__dict__"):
            continue
        if isinstance(obj, dict):
            items = [(f"{path}[{k!r}]", v) for k, v in obj.items()]
        elif isinstance(obj, (list, tuple)):
            items = [(f"{path}[{i}]", v) for i, v in enumerate(obj)]
        elif hasattr(obj, "__dict__") and type(obj).__module__.startswith("mpigran"):
            items = [(f"{path}.{k}", v) for k, v in vars(obj).items()]
        else:
            continue
        stack.extend((v, p, depth + 1) for p, v in items)
    return found


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100000)
    ap.add_argument("--dim", type=int, choices=(2, 3), default=3)
    ap.add_argument("--h-over-dx", type=float, default=2.0)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--top", type=int, default=25)
    a = ap.parse_args(argv)
    from mpigran.bench import job_for
    from mpigran.jobfile import resolve_dict
    from mpigran.log import Log
    from mpigran.parallel.context import ParallelContext
    from mpigran.simulation import Simulation
    d = job_for(a.n, h_over_dx=a.h_over_dx, dim=a.dim)
    d["output"]["path"] = os.path.join(tempfile.mkdtemp(prefix="mpigran-census-"), "run")
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0
    sim = Simulation(resolve_dict(d, name="census"), ParallelContext.world(), Log(0, quiet=True))
    sim.start()
    for _ in range(a.steps):
        sim.advance(1e9)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0
    n = sim.p.n_owned
    found = sorted(census(sim).values(), key=lambda t: -t[1])
    total = sum(b for _, b in found)
    print(f"{a.dim}-D column, {n} owned particles, {sim.p.n_total - n} ghosts, "
          f"{sim.evaluate.n_pairs / n:.1f} pairs per owned particle (half list)")
    print(f"{'bytes/particle':>14}  buffer (first path that reaches it)")
    for path, b in found[:a.top]:
        print(f"{b / n:14.1f}  {path}")
    rest = sum(b for _, b in found[a.top:])
    print(f"{rest / n:14.1f}  ({len(found) - a.top} smaller buffers)")
    print(f"{total / n:14.1f}  all numpy buffers reachable from the Simulation")
    print(f"{(rss - rss0) / n:14.1f}  peak RSS growth of this process (set-up, start, {a.steps} steps)")


if __name__ == "__main__":
    main()
