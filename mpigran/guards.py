"""Instability guard (issue 6 item 5): checked on the owned particles after each step.

Returns a message naming step, global id, field and value of the first bad
particle, or None. The caller reduces the flag across ranks so all ranks
stop together and the last good snapshot stays valid.
"""
from __future__ import annotations

import numpy as np


CHECKED = ("x", "v", "rho", "sigma_h")


def check_state(p, scene, job, step):
    n = p.n_owned
    if n == 0:
        return None
    from .physics.particle_loops import fastest_granular, first_non_finite
    ids = p.owned("id")
    for f in CHECKED:
        if not p.has(f):
            continue
        a = p.owned(f).reshape(n, -1)
        i, count = first_non_finite(a)
        if i >= 0:
            return (f"step {step}: particle id {int(ids[i])} has non-finite {f} = "
                    f"{a[i].tolist()} ({int(count)} such particles on this rank)")
    if scene.momentum:
        # only solved velocities can run away; imposed ones (element tests) are the job's own
        vmax = job["guard"]["v_max"]
        i, speed = fastest_granular(p.owned("v"), p.owned("kind"))
        if i >= 0 and speed > vmax:
            return (f"step {step}: particle id {int(ids[i])} has |v| = {speed:.4g} m/s "
                    f"> guard.v_max = {vmax:g} m/s at x = {p.owned('x')[i].tolist()}")
    dom = scene.domain
    x = p.owned("x")
    for a, per in enumerate(dom.periodic):
        if per:
            continue
        out = (x[:, a] < dom.lo[a]) | (x[:, a] > dom.hi[a])
        if out.any():
            i = int(np.flatnonzero(out)[0])
            return (f"step {step}: particle id {int(ids[i])} left the domain along axis {a}: "
                    f"x = {x[i].tolist()} outside [{dom.lo[a]:g}, {dom.hi[a]:g}] m")
    return None


def report_limiting_particle(p, reducer, log, rank):
    """docs/method/time_stepping.md §5: name the particle that stalls the step (global id,
    position, |a|, stress), on the rank that holds it (the time-step floor's message points here)."""
    a = np.sqrt(np.einsum("nd,nd->n", p.owned("dv"), p.owned("dv"))) if p.has("dv") and p.n_owned \
        else np.zeros(p.n_owned)
    loc = float(a.max()) if len(a) else -1.0
    if loc == float(reducer.max(loc)) and len(a):
        i = int(np.argmax(a))
        log.error(f"[rank {rank}] limiting particle id {int(p.owned('id')[i])} at "
                  f"x = {p.owned('x')[i].tolist()} m: |a| = {a[i]:.4g} m/s^2, "
                  f"sigma (Voigt xx yy zz yz xz xy) = {p.owned('sigma')[i].round(4).tolist()} Pa",
                  all_ranks=True)
