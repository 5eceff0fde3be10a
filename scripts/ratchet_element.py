#!/usr/bin/env python
"""Compaction of the material model itself under small strain cycles (docs/rest_state.md).

A stress point at a geostatic state (sigma_zz = -rho g d, sigma_xx = sigma_yy
= K0 sigma_zz) is cycled with zero-mean strain-rate oscillations of the size
the SPH noise has, with the vertical stress held (mixed control, as in a body
that must stay in equilibrium under its own weight):

* ``oedometric``: D_zz cyclic in sign, lateral strain zero, sigma_zz(t) =
  sigma_0 + ds sin(w t) (stress amplitude ds);
* ``shear``: D_xz = (gamma_a w / 2) cos(w t) imposed, D_zz free so that
  sigma_zz stays constant, lateral strain zero.

It prints the void-ratio change per cycle. With ``--igs`` the same with the
intergranular-strain extension (materials/intergranular.py) switched on.

    .venv/bin/python scripts/ratchet_element.py --job jobs/column.toml --e0 0.8966
"""
from __future__ import annotations

import argparse
import json
import math

import numpy as np


def material(job_path, e0, extra=()):
    """The resolved [material] of a job file (SI), e0 and extra keys overridden. The
    intergranular-strain keys start from the schema's defaults (off), whatever the job says."""
    from mpigran.jobfile.load import load_job
    from mpigran.jobfile.schema import MATERIAL_GRANULAR
    igs = [f"material.{k}={str(s.default).lower()}" for k, s in MATERIAL_GRANULAR.items()
           if k == "intergranular_strain" or k.startswith("igs_")]
    sets = [f"material.e0={e0}"] + igs + [f"material.{k}={v}" for k, v in extra]
    return load_job(job_path, sets)["material"]


def geostatic(depth, rho, g=9.81, K0=0.5):
    T = np.zeros((3, 3))
    T[2, 2] = -rho * g * depth
    T[0, 0] = T[1, 1] = K0 * T[2, 2]
    return T


def cycle(rate_fn, T, e, mode, amp, n_cycles, steps_per_cycle=400):
    """Integrate n_cycles of the mixed-control cycle; returns (e history per cycle, T)."""
    w = 2.0 * math.pi           # period 1 (rate-independent model: the period is irrelevant)
    dt = 1.0 / steps_per_cycle
    s0 = T[2, 2]
    out = np.zeros((3, 3))
    es = [e]
    t = 0.0
    for _ in range(n_cycles):
        for _ in range(steps_per_cycle):
            tm = t + 0.5 * dt
            L = np.zeros((3, 3))
            if mode == "oedometric":
                target = amp * abs(s0) * w * math.cos(w * tm)       # d sigma_zz / dt
                # The rate is homogeneous of degree 1 in D: for D_zz = |d| sgn it is |d|
                # times the rate at D_zz = sgn; take the sign whose |d| comes out >= 0.
                for sgn in (1.0, -1.0):
                    L[2, 2] = sgn
                    rate_fn(T, L, e, out)
                    mag = target / out[2, 2] if out[2, 2] != 0 else 0.0
                    if mag >= 0:
                        break
                L[2, 2] = sgn * mag
            else:
                L[0, 2] = amp * w * math.cos(w * tm)                 # engineering shear rate
                lo, hi = -10 * abs(L[0, 2]) - 1e-30, 10 * abs(L[0, 2]) + 1e-30
                for _ in range(60):                                  # sigma_zz rate = 0 by bisection
                    L[2, 2] = 0.5 * (lo + hi)
                    rate_fn(T, L, e, out)
                    if out[2, 2] > 0:          # d T_zz/dt grows with D_zz: too much extension
                        hi = L[2, 2]
                    else:
                        lo = L[2, 2]
            rate_fn(T, L, e, out, dt)
            T = T + dt * out
            e = e + dt * (1.0 + e) * L[2, 2]
            t += dt
        es.append(e)
    return np.array(es), T


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--job", default="jobs/column.toml", help="its [material] is used")
    ap.add_argument("--e0", type=float, default=0.8966)
    ap.add_argument("--depth", type=float, default=0.05, help="m below the surface")
    ap.add_argument("--cycles", type=int, default=20)
    ap.add_argument("--set", action="append", default=[], help="material key=value (e.g. igs=true)")
    a = ap.parse_args(argv)
    extra = []
    for s in a.set:
        k, v = s.split("=", 1)
        extra.append((k, v))
    mat = material(a.job, a.e0, extra)
    from mpigran.materials.hypoplastic import hypoplastic_rate
    from mpigran.materials.intergranular import igs_rate
    from mpigran.materials.params import pack
    prm = pack(mat)
    rho = mat["rho_s"] / (1 + a.e0)
    igs = np.zeros((3, 3))             # intergranular strain (used when the material has it)
    d_igs = np.zeros((3, 3))

    def rate(T, L, e, out, advance=0.0):
        if mat["intergranular_strain"]:
            igs_rate(T, L, e, prm, igs, out, d_igs)
            if advance:
                igs[...] += advance * d_igs
        else:
            hypoplastic_rate(T, L, e, prm, out)

    rows = []
    for mode, amps in (("oedometric", (1e-3, 3e-3, 1e-2, 3e-2)), ("shear", (1e-6, 1e-5, 1e-4, 1e-3))):
        for amp in amps:
            igs[...] = 0.0
            es, T = cycle(rate, geostatic(a.depth, rho), a.e0, mode, amp, a.cycles)
            de = np.diff(es)
            rows.append({"mode": mode, "amplitude": amp, "de_per_cycle_first": float(de[0]),
                         "de_per_cycle_last": float(de[-1]), "de_total": float(es[-1] - es[0]),
                         "sigma_zz_end": float(T[2, 2])})
            print(f"{mode:10s} amp {amp:8.1e}: de/cycle first {de[0]:+.3e} last {de[-1]:+.3e} "
                  f"after {a.cycles} cycles {es[-1] - es[0]:+.3e}")
    return rows


if __name__ == "__main__":
    main()
