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
    from .physics.stage_kernels import fastest_granular, first_non_finite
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
