#!/usr/bin/env python
"""Residual motion of a granular body that should be at rest (docs/rest_state.md).

Runs a job in this process (one rank, no snapshots) and samples the granular
particles every ``--every`` steps:

* median and max speed, median and min void ratio, particles at the e_min cap;
* for a lattice body (the column: id = ix * nz + iz) the kinetic energy split
  into the layer-mean vertical motion (long-wave, acoustic in z), the 2 dx
  layer mode (-1)^iz, the 2 dx column mode (-1)^ix, the checkerboard
  (-1)^(ix+iz) and the rest;
* the dominant frequency of the layer-mean v_z at mid height (FFT over the
  samples after ``--t-spec``).

    .venv/bin/python scripts/rest_state_diag.py jobs/column.toml --t-end 2 \
        --set numerics.alpha_av=0.1 --json out.json
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("job")
    ap.add_argument("--t-end", type=float, required=True)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--every", type=int, default=10, help="sample every N steps")
    ap.add_argument("--t-spec", type=float, default=0.5, help="spectrum from this time on (s)")
    ap.add_argument("--json", help="write the time series and figures here")
    a = ap.parse_args(argv)

    from mpigran.jobfile.load import load_job
    from mpigran.log import Log
    from mpigran.parallel.context import ParallelContext
    from mpigran.simulation import Simulation

    out = tempfile.mkdtemp(prefix="restdiag_")
    sets = list(a.set) + [f"time.t_end={a.t_end}", f"output.path={out}", "output.plots=false",
                          "output.xdmf=false", f"output.interval={a.t_end}"]
    job = load_job(a.job, sets)
    ctx = ParallelContext.world()
    sim = Simulation(job, ctx, Log(0, quiet=True))
    sim.start()
    sc = job["scene"]
    lattice = sc["kind"] == "column"
    mat = job["material"]
    if lattice:
        nz = int(round(sc["height"] / sc["dx"]))
        nx = int(round(sc["width"] / sc["dx"]))
    rows = []
    vz_mid = []
    t_mid = []
    e_min_cap = mat["e_min"]
    while sim.t < a.t_end - 1e-12:
        sim.advance(a.t_end)
        if sim.step % a.every:
            continue
        p = sim.p
        g = p.owned("kind") == 0
        ids = p.owned("id")[g]
        v = p.owned("v")[g]
        rho = p.owned("rho")[g]
        e = mat["rho_s"] / rho - 1.0
        sp = np.sqrt((v * v).sum(axis=1))
        L = p.owned("L")[g]
        D = 0.5 * (L + L.transpose(0, 2, 1))
        nD = np.sqrt((D * D).sum(axis=(1, 2)))
        row = {"t": sim.t, "step": sim.step, "dt": sim.dt,
               "v_median": float(np.median(sp)), "v_max": float(sp.max()),
               "e_median": float(np.median(e)), "e_min": float(e.min()),
               "n_cap": int((e <= e_min_cap * (1 + 1e-9)).sum()),
               "D_median": float(np.median(nD)),
               "trD_median": float(np.median(np.trace(D, axis1=1, axis2=2))),
               "ke": float(0.5 * (p.owned("m")[g] * sp * sp).sum())}
        if lattice:
            o = np.argsort(ids)
            ix, iz = ids[o] // nz, ids[o] % nz
            V = v[o]                                   # [particle, dim] by id
            tot = (V * V).sum()
            # layer-mean motion (all columns of a layer move together)
            lay = np.zeros((nz, 2))
            np.add.at(lay, iz, V)
            lay /= nx
            long = (lay[iz] ** 2).sum()
            parts = {"layer_mean": long}
            for name, sgn in (("zigzag_layers", (-1.0) ** iz), ("zigzag_columns", (-1.0) ** ix),
                              ("checkerboard", (-1.0) ** (ix + iz))):
                amp = (V * sgn[:, None]).sum(axis=0) / len(V)    # projection on the mode
                parts[name] = float((amp ** 2).sum() * len(V))
            row.update({f"ke_frac_{k}": float(val / max(tot, 1e-300)) for k, val in parts.items()})
            vz_mid.append(lay[nz // 2, 1])
            t_mid.append(sim.t)
        rows.append(row)
    res = {"job": a.job, "sets": a.set, "t_end": a.t_end, "rows": rows}
    if lattice and len(t_mid) > 8:
        t_mid, vz_mid = np.array(t_mid), np.array(vz_mid)
        sel = t_mid >= a.t_spec
        if sel.sum() > 8:
            y = vz_mid[sel] - vz_mid[sel].mean()
            dt_s = np.diff(t_mid[sel]).mean()
            f = np.fft.rfftfreq(len(y), dt_s)
            P = np.abs(np.fft.rfft(y * np.hanning(len(y)))) ** 2
            res["f_dominant_layer_vz"] = float(f[1:][np.argmax(P[1:])])
    res["summary"] = summarise(rows)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)
    print(json.dumps({"sets": a.set, **res["summary"], "f_dom": res.get("f_dominant_layer_vz")}))


def summarise(rows):
    t = np.array([r["t"] for r in rows])
    em = np.array([r["e_median"] for r in rows])
    late = t >= 0.5
    slope = float(np.polyfit(t[late], em[late], 1)[0]) if late.sum() > 3 else math.nan
    last = rows[-1]
    s = {"t": last["t"], "v_median_end": last["v_median"],
         "D_median_late": float(np.median([r["D_median"] for r in rows if r["t"] >= 0.5] or [last["D_median"]])), "v_max_end": last["v_max"],
         "e_median_end": last["e_median"], "e_min_end": min(r["e_min"] for r in rows),
         "de_median_dt_after_0_5": slope, "n_cap_end": last["n_cap"]}
    for k in last:
        if k.startswith("ke_frac_"):
            s[k] = float(np.median([r[k] for r in rows if r["t"] >= 0.5] or [last[k]]))
    return s


if __name__ == "__main__":
    sys.exit(main())
