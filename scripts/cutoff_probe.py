#!/usr/bin/env python
"""Which particles sit at the tension cut-off's seed stress (docs/rest_state.md §3, "The loosest state").

Restarts a finished run's job from its last checkpoint in this process (one rank), advances
STEPS steps and counts, per particle id, the steps after which sigma_h is exactly the seed
-p_seed I (the cut-off's reset); prints the most frequent ones with position, speed and
displacement, and the fastest granular particles with their counts.

    .venv/bin/python scripts/cutoff_probe.py RUN_DIR JOB STEPS [--set key=value ...]
"""
import argparse
import glob
import os
import tempfile

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("job", help="the run's job file")
    ap.add_argument("steps", type=int)
    ap.add_argument("--set", action="append", default=[], help="job override, as for mpigran run")
    a = ap.parse_args(argv)
    from mpigran.jobfile import load_job
    from mpigran.log import Log
    from mpigran.parallel.context import ParallelContext
    from mpigran.simulation import Simulation
    ckpts = sorted(glob.glob(os.path.join(a.run_dir, "checkpoints", "ckpt_*.h5")))
    if not ckpts:
        raise SystemExit(f"cutoff_probe: no checkpoint in {a.run_dir}/checkpoints")
    out = os.path.join(tempfile.mkdtemp(prefix="cutoff-probe-"), "run")
    job = load_job(a.job, [f"output.path={out}", "time.t_end=1e9", *a.set])
    sim = Simulation(job, ParallelContext.world(), Log(0, quiet=True))
    sim.restore(ckpts[-1])
    sim.start()
    p = sim.p
    ps = job["material"]["p_seed"]
    seed = np.array([-ps, -ps, -ps, 0.0, 0.0, 0.0])
    x0 = dict(zip(p.owned("id").tolist(), p.owned("x").copy()))
    counts = {}
    for _ in range(a.steps):
        sim.advance(1e9)
        at_seed = (p.owned("kind") == 0) & (np.abs(p.owned("sigma_h") - seed).max(axis=1) < 1e-12)
        for i in p.owned("id")[at_seed].tolist():
            counts[i] = counts.get(i, 0) + 1
    ids = p.owned("id").tolist()
    row = {i: k for k, i in enumerate(ids)}
    speed = np.sqrt((p.owned("v") ** 2).sum(axis=1))
    print(f"t {sim.t:.4f} s after {a.steps} steps from {os.path.basename(ckpts[-1])}: "
          f"{len(counts)} granular particles ended a step at the seed stress")
    for i, c in sorted(counts.items(), key=lambda kv: -kv[1])[:25]:
        k = row[i]
        moved = np.sqrt(((p.owned("x")[k] - x0[i]) ** 2).sum())
        print(f"  id {i:7d} steps at the seed {c:6d}  x {p.owned('x')[k, 0]:.4f} z {p.owned('x')[k, -1]:.4f} m  "
              f"|v| {speed[k] * 1e3:7.2f} mm/s  moved {moved * 1e3:.3f} mm")
    g = np.flatnonzero(p.owned("kind") == 0)
    fast = g[np.argsort(-speed[g])[:10]]
    print("fastest granular (id, mm/s, steps at the seed):",
          [(ids[k], round(float(speed[k]) * 1e3, 2), counts.get(ids[k], 0)) for k in fast])


if __name__ == "__main__":
    main()
