"""Compile the Numba kernels once, serially, into the on-disk cache.

Run by scripts/setup (``python -m mpigran.warmup``) so that ranks started
together load the cache instead of racing to write it. It runs a few steps
of a tiny version of every implemented scene on one rank, which calls
exactly the kernels each scene uses.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time

JOBS = {
    "elastic_pulse": {"scene": {"kind": "elastic_pulse", "dx": 0.01, "length": 0.2, "width": 0.06},
                      "material": {"preset": "elastic", "E": 1e6, "rho": 1000.0},
                      "time": {"t_end": 1e-3, "max_steps": 3}},
    "simple_shear": {"scene": {"kind": "simple_shear", "dx": 0.01, "size": 0.1},
                     "material": {"preset": "table1", "e0": 0.85},
                     "time": {"t_end": 1.0, "max_steps": 3}},
    "column": {"scene": {"kind": "column", "dx": 0.01, "height": 0.05, "width": 0.1,
                         "h_over_dx": 2.0, "wall_layers": 4},
               "material": {"preset": "table4", "e0": 0.8966},
               "numerics": {"regularise_interval": 1},
               "time": {"t_end": 1.0, "max_steps": 3}},
}


def main():
    from .jobfile import resolve_dict
    from .run import run_job
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for name, d in JOBS.items():
            d = {**d, "output": {"path": os.path.join(tmp, name), "plots": False}}
            run_job(resolve_dict(d, name=f"warmup-{name}"), quiet=True)
    dt = time.perf_counter() - t0
    if dt > 5:
        print(f"[setup] Numba kernels compiled into the cache in {dt:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
