"""Time-step rules (paper eq. 30; docs/method/time_stepping.md §3-4).

Momentum scenes:
    dt = chi * min( sqrt(h / max|a|), h / c_eff ),   dt <= C_visc h^2 / nu_max
with c_eff = max(c, 2 c_state) when ``numerics.c_from_state`` (c_state bounds
the hypoplastic P-wave speed from the tangent stiffness); otherwise a state
that needs more than the job's c stops with a message naming the c needed.
Imposed-velocity scenes carry no waves:
    dt = min( dgamma_max / ||L||, C_s / (max_k |c_k| ||D||) ).
Every rank computes its local limit; the caller reduces the minimum.
"""
from __future__ import annotations

import math

import numpy as np



C_STATE_MARGIN = 2.0    # c_eff >= 2 c_p: with this margin chi = 0.05..1 gave identical results (time_stepping.md §3)


class StabilityError(RuntimeError):
    """The run cannot continue safely; the message says why and what is needed."""


def local_dt(p, scene, num, material):
    """Local candidate (dt, limiting rule) from the rates of the last evaluation."""
    h = scene.h
    inf = math.inf
    if p.n_owned == 0:
        return inf, "empty", {}
    if not scene.momentum:
        L = p.owned("L")
        normL = float(np.sqrt(np.max(np.einsum("nij,nij->n", L, L)))) if len(L) else 0.0
        cand = {"strain_increment": num["dgamma_max"] / normL if normL > 0 else inf}
        stiff = material.stiffness_rate(p)
        cand["stress_ode"] = num["c_s"] / stiff if stiff > 0 else inf
        rule = min(cand, key=cand.get)
        return cand[rule], rule, {}
    from .physics.particle_loops import fastest_granular
    amax = float(fastest_granular(p.owned("dv"), p.owned("kind"))[1])
    c_state = material.wave_speed(p)
    c = num["c"]
    # docs/method/time_stepping.md §3: c must bound the real signal speed with margin (c >= 2 c_p).
    c_eff = max(c, C_STATE_MARGIN * c_state) if num["c_from_state"] else c
    cand = {
        "acceleration": num["chi"] * math.sqrt(h / amax) if amax > 0 else inf,
        "sound_speed": num["chi"] * h / c_eff,
    }
    nu = material.viscosity(p)
    if nu > 0:
        cand["viscosity"] = num["visc_C"] * h * h / nu
    tau = material.relaxation_time()
    if tau < inf:
        cand["damping_filter"] = tau      # the low-passed damping's relaxation, explicit (dt < 2 tau)
    rule = min(cand, key=cand.get)
    return cand[rule], rule, {"a_max": amax, "c_state": c_state, "c_eff": c_eff}


def global_dt(p, scene, job, material, reducer, v_loc, step, extra_flags=()):
    """One reduction: the global dt and the max of the guard flags, consistent on all ranks.

    Returns (dt, limiting rule, global max granular speed from ``v_loc``, reduced flags).
    """
    return finish_global_dt(start_global_dt(p, scene, job, material, reducer, v_loc, extra_flags),
                            scene, job, step)


def start_global_dt(p, scene, job, material, reducer, v_loc, extra_flags=()):
    """``global_dt``'s local part and its reduction, posted (``finish_global_dt`` completes it).
    Every reduced value is a max over particles, so it does not matter which rank holds
    which particle: the reduction may be posted before a migration and finished after it."""
    dt_loc, rule, info = local_dt(p, scene, job["numerics"], material)
    buf = np.array([-dt_loc, info.get("c_state", 0.0), v_loc, *extra_flags], dtype=np.float64)
    return reducer.start_max(buf), rule


def finish_global_dt(started, scene, job, step):
    handle, rule = started
    num = job["numerics"]
    red = handle.wait()
    dt = -red[0]
    if scene.momentum:
        check_wave_speed(num, red[1])
    t_end = job["time"]["t_end"]
    if not math.isfinite(dt):
        dt = t_end / 100.0
    check_fixed_dt(num, dt)
    if num["dt"] > 0:
        dt, rule = num["dt"], "numerics.dt (fixed)"
    if not t_end + dt > t_end:     # 0, denormal or below t_end's resolution: t would never get there
        raise StabilityError(f"time step {dt:.3g} s (rule: {rule}) at step {step} cannot "
                             f"advance t to t_end = {t_end:g} s")
    return dt, rule, float(red[2]), red[3:]


def check_wave_speed(num, c_state_global):
    """Stop if the job's c is below the state's signal speed and may not be raised."""
    if not num["c_from_state"] and c_state_global > num["c"]:
        # without the margin: c below the bare P-wave speed is certainly unsafe
        raise StabilityError(
            f"[numerics] c = {num['c']:g} m/s is below the material's signal speed "
            f"{c_state_global:.4g} m/s: set numerics.c >= {c_state_global:.4g} "
            f"or numerics.c_from_state = true")


def check_fixed_dt(num, dt_needed):
    if num["dt"] > 0 and num["dt"] > dt_needed:
        raise StabilityError(
            f"[numerics] dt = {num['dt']:g} s exceeds the stable step {dt_needed:.4g} s "
            f"the current state requires: set numerics.dt <= {dt_needed:.4g} or 0 (adaptive)")
