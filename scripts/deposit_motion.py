#!/usr/bin/env python
"""What still moves in a collapse deposit, and how (docs/rest_state.md §3, "Ringing, not creep").

From a finished 2-D collapse run folder (one process, the snapshots):

* displacement of the granular particles from --t-from to the last snapshot, by bins of x
  (largest and mean), the particles that moved more than --moved, and the front particles;
* the stress column at each --column x: sigma_zz, sigma_xx, sigma_xz per particle from the
  floor up, beside the overburden rho g (H - z) of a uniform deposit.

With --probe N: restarts the run's job from its last checkpoint in this process and prints,
every --every evaluations of N steps, the mean velocity and acceleration of the body
(x < --body-x) and the median |v_x| there: an elastic ringing shows as an oscillation about
zero, a creep as a mean of one sign.

    .venv/bin/python scripts/deposit_motion.py runs/collapse_coarse --column 0.25 --column 0.30
    .venv/bin/python scripts/deposit_motion.py runs/collapse_coarse --probe 1500 --every 100
"""
from __future__ import annotations

import argparse
import glob
import os
import tempfile

import numpy as np


def by_id(s):
    o = np.argsort(np.asarray(s["id"]))
    return {k: np.asarray(s[k])[o] for k in ("id", "x", "v", "sigma", "kind", "e") if k in s}


def displacements(run, t_from, moved, dx):
    ts = np.array([run[i].attrs["t"] for i in range(len(run))])
    a, b = by_id(run[int(np.argmin(abs(ts - t_from)))]), by_id(run[len(run) - 1])
    g = np.flatnonzero(a["kind"] == 0)
    d = np.hypot(*(b["x"] - a["x"]).T)
    print(f"granular particles {len(g)}; t {ts[int(np.argmin(abs(ts - t_from)))]:.3f} -> {ts[-1]:.3f} s; "
          f"median displacement {np.median(d[g]) * 1e6:.2f} um; run-out {a['x'][g, 0].max():.5f} -> "
          f"{b['x'][g, 0].max():.5f} m")
    xb = b["x"][g]
    for x0 in np.arange(0.0, xb[:, 0].max() + 0.02, 0.02):
        sel = (xb[:, 0] >= x0) & (xb[:, 0] < x0 + 0.02)
        if sel.any():
            dd = d[g][sel]
            print(f"  x {x0:.2f}-{x0 + 0.02:.2f} m: {sel.sum():4d} particles, height {xb[sel, 1].max() * 1e3:6.1f} mm, "
                  f"mean dx {np.mean((b['x'] - a['x'])[g][sel, 0]) * 1e6:+8.1f} um, largest {dd.max() * 1e3:6.2f} mm, "
                  f"moved > {moved * 1e3:g} mm: {(dd > moved).sum()}")
    front = g[np.argsort(b["x"][g, 0])[-6:]]
    print("front particles (end): id, x, z (m), displacement (mm), |v| (mm/s), e, sigma_xx, sigma_zz, sigma_xz (Pa)")
    for k in front[::-1]:
        s = b["sigma"][k]
        print(f"  {int(b['id'][k]):6d} {b['x'][k, 0]:.4f} {b['x'][k, 1]:.4f} {d[k] * 1e3:6.2f} "
              f"{np.hypot(*b['v'][k]) * 1e3:6.3f} {b['e'][k]:.3f} {s[0, 0]:8.2f} {s[2, 2]:8.2f} {s[0, 2]:7.2f}")
    return b


def column(b, x0, dx, rho_g):
    sel = np.flatnonzero(abs(b["x"][:, 0] - x0) < 0.5 * dx)
    sel = sel[np.argsort(b["x"][sel, 1])]
    top = b["x"][sel[b["kind"][sel] == 0], 1].max()
    print(f"column x = {x0} m (top granular particle at z = {top * 1e3:.1f} mm): kind, x, z (mm), "
          f"sigma_zz (overburden), sigma_xx, sigma_xz (Pa)")
    for k in sel:
        z = b["x"][k, 1]
        s = b["sigma"][k]
        print(f"  {b['kind'][k]} {b['x'][k, 0] * 1e3:6.1f} {z * 1e3:6.1f} {s[2, 2]:8.1f} "
              f"({-rho_g * (top + 0.5 * dx - z):7.1f}) {s[0, 0]:8.1f} {s[0, 2]:7.1f}")


def probe(run_dir, job_path, steps, every, body_x):
    from mpigran.jobfile import load_job
    from mpigran.log import Log
    from mpigran.parallel.context import ParallelContext
    from mpigran.simulation import Simulation
    ckpts = sorted(glob.glob(os.path.join(run_dir, "checkpoints", "ckpt_*.h5")))
    if not ckpts:
        raise SystemExit(f"deposit_motion: no checkpoint in {run_dir}/checkpoints")
    out = os.path.join(tempfile.mkdtemp(prefix="deposit-probe-"), "run")
    job = load_job(job_path, [f"output.path={out}", "time.t_end=1e9"])   # the run's job file
    sim = Simulation(job, ParallelContext.world(), Log(0, quiet=True))
    sim.restore(ckpts[-1])
    sim.start()
    p, rec, inner = sim.p, [], sim._evaluate

    def evaluate(t):
        body = (p.owned("kind") == 0) & (p.owned("x")[:, 0] < body_x)
        v = p.owned("v")[body].copy()
        inner(t)
        a = p.owned("dv")[body]
        rec.append((t, *v.mean(axis=0), *a.mean(axis=0), np.median(np.abs(v[:, 0]))))
    sim._evaluate = evaluate
    for _ in range(steps):
        sim.advance(1e9)
    print(f"body x < {body_x} m from the checkpoint {os.path.basename(ckpts[-1])}: t (s), mean v_x, v_z (m/s), "
          f"mean a_x, a_z (m/s^2), median |v_x| (m/s)")
    for r in rec[::every]:
        print("  %.6f %+.3e %+.3e %+.3e %+.3e %.2e" % r)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--t-from", type=float, default=0.6, help="displacements from this snapshot time (s)")
    ap.add_argument("--moved", type=float, default=5e-4, help="count particles that moved more than this (m)")
    ap.add_argument("--column", type=float, action="append", default=[], help="stress column at this x (m)")
    ap.add_argument("--probe", type=int, default=0, help="restart from the last checkpoint for N steps")
    ap.add_argument("--every", type=int, default=100, help="probe: print every k-th evaluation")
    ap.add_argument("--body-x", type=float, default=0.2, help="probe: the body is x < this (m)")
    a = ap.parse_args(argv)
    from mpigran.io.reader import open_run
    run = open_run(a.run_dir)
    attrs = run[0].attrs
    import tomllib
    job = tomllib.loads(attrs["job_toml"])             # the resolved job the run wrote (SI)
    dx = job["scene"]["dx"]
    rho_b = job["material"]["rho_s"] / (1.0 + job["material"]["e0"])
    b = displacements(run, a.t_from, a.moved, dx)
    for x0 in a.column:
        column(b, x0, dx, rho_b * job["scene"]["g"])
    if a.probe:
        probe(a.run_dir, job["_source"]["path"], a.probe, a.every, a.body_x)


if __name__ == "__main__":
    main()
