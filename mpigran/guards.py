"""Instability guard (issue 6 item 5): checked on the owned particles after each step.

Returns a message naming step, global id, field and value of the first bad
particle, or None. The caller reduces the flag across ranks so all ranks
stop together and the last good snapshot stays valid.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .physics.particle_loops import fastest_granular

CHECKED = ("x", "v", "rho", "sigma_h")
_NONE = np.zeros((0, 1))
_NO_KIND = np.zeros(0, dtype=np.int8)


@njit(cache=True, fastmath=False)
def _all_finite(a):
    for p in range(a.shape[0]):
        for k in range(a.shape[1]):
            if not math.isfinite(a[p, k]):
                return False
    return True


@njit(cache=True, fastmath=False)
def state_ok(x, v, rho, sigma_h, kind, v_max, lo, hi, bounded):
    """True when check_state has nothing to report: every row of x, v, rho, sigma_h
    ([n, k] each, [0, 1] when absent) finite, the fastest GRANULAR row (``kind`` empty:
    not checked) no faster than v_max (fastest_granular's sqrt of the largest |v|^2),
    no x outside [lo, hi] along the ``bounded`` axes. One pass instead of six."""
    if not (_all_finite(x) and _all_finite(v) and _all_finite(rho) and _all_finite(sigma_h)):
        return False
    if kind.shape[0] > 0 and fastest_granular(v, kind)[1] > v_max:
        return False
    for a in range(x.shape[1]):
        if not bounded[a]:
            continue
        for p in range(x.shape[0]):
            if x[p, a] < lo[a] or x[p, a] > hi[a]:
                return False
    return True


def check_state(p, scene, job, step):
    n = p.n_owned
    if n == 0:
        return None
    dom = scene.domain
    cols = [p.owned(f).reshape(n, -1) if p.has(f) else _NONE for f in CHECKED]
    speed = scene.momentum and p.has("v")
    if state_ok(*cols, p.owned("kind") if speed else _NO_KIND, float(job["guard"]["v_max"]),
                dom.lo, dom.hi, np.logical_not(dom.periodic)):
        return None                    # the common case; else find the first problem below
    return _first_problem(p, scene, job, step)


def _first_problem(p, scene, job, step):
    n = p.n_owned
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
