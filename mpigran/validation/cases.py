"""The validation study as data: per scene, the runs (job + overrides) and the error metric.

Each case is a dict: name, job, sets (``--set`` strings), ranks, and which
knob it varies (dx, chi, integrator, regularise). Metrics read a run's
summary.json ("measured") and return (error, value, reference).
"""
from __future__ import annotations

import math

# Reference values (SPEC 6, REFERENCE.md, paper tables).
REF_SHEAR = {"sigma_xz": 3354.0, "p": 6410.0}            # e0 = 0.890, gamma = 0.3 (REFERENCE.md, Pa)
REF_PEAK = 14161.0                                       # Pa
DRUM_PAPER = {0.5: (0.046, 21.48), 1.0: (0.054, 22.43), 2.0: (0.065, 24.81)}


def _c(name, job, sets, knob, value, ranks=2):
    return {"name": name, "job": job, "sets": list(sets), "knob": knob, "value": value, "ranks": ranks}


def incline_cases(quick):
    """dx series at the job's chi; chi at H/15 (the paper's 0.05 among them) and at H/30
    (where chi = 1 compacts the layer, docs/numerics.md); Heun; MLS interval.

    Quick: the coarse grids H/8-H/15 at chi = 1 (validated there: same profile as
    chi = 0.5 within 1 %), so the quick study stays within its time budget.
    """
    H = 0.03
    t_end = 2.0 if quick else 3.0
    out = []
    for th in ("27_5",) if quick else ("27_5", "30"):
        job = f"jobs/incline_{th}.toml"
        # chi and the MLS step interval pinned (not the job's defaults): at a fixed step
        # interval a chi series also changes the filter's interval in time, which is what
        # sets the incline's density (docs/numerics.md); the regularise series varies it.
        base = [f"time.t_end={t_end}", "output.interval=0.1", "numerics.regularise_interval=100",
                f"numerics.chi={1.0 if quick else 0.5}"]
        ns = (8, 10, 15) if quick else (10, 15, 30)      # H/8 is the coarsest: periodic length >= 4h
        for n in ns:
            out.append(_c(f"theta{th}_dx{n}", job, base + [f"scene.dx={H / n!r}"], "dx", H / n))
        if th != "27_5":                                 # second angle: dx series and chi = 1 at H/30
            out.append(_c(f"theta{th}_dx30_chi1.0", job, base + [f"scene.dx={H / 30!r}", "numerics.chi=1.0"],
                          "chi", 1.0))
            continue
        n_mid = ns[1]
        chis = [(n_mid, 0.5)] if quick else [(15, 0.05), (15, 0.2), (15, 1.0), (30, 1.0), (30, 0.3)]
        for n, chi in chis:
            out.append(_c(f"theta{th}_dx{n}_chi{chi}", job,
                          base + [f"scene.dx={H / n!r}", f"numerics.chi={chi}"], "chi", chi))
        out.append(_c(f"theta{th}_dx{n_mid}_kdk", job,
                      base + [f"scene.dx={H / n_mid!r}", "numerics.integrator=kick_drift_kick"],
                      "integrator", "kick_drift_kick"))
        for reg in ((50,) if quick else (25, 50, 200)):
            out.append(_c(f"theta{th}_dx{n_mid}_reg{reg}", job,
                          base + [f"scene.dx={H / n_mid!r}", f"numerics.regularise_interval={reg}"],
                          "regularise", reg))
    if not quick:
        out.append(_c("theta26_dx30", "jobs/incline_26.toml", [f"time.t_end={t_end}", "numerics.regularise_interval=100",
                                                               "numerics.chi=0.5"], "dx", H / 30))
    return out


def element_cases(quick):
    out = []
    for dg in ((4e-4, 2e-4, 1e-4) if quick else (8e-4, 4e-4, 2e-4, 1e-4, 5e-5)):
        out.append(_c(f"e0890_dgamma{dg:g}", "jobs/simple_shear_e0890.toml",
                      [f"numerics.dgamma_max={dg!r}"], "dgamma", dg, ranks=2))
    out.append(_c("e0890_kdk", "jobs/simple_shear_e0890.toml",
                  ["numerics.dgamma_max=2e-4", "numerics.integrator=kick_drift_kick"],
                  "integrator", "kick_drift_kick"))
    return out


def collapse_cases(quick):
    dxs = (0.01, 0.005, 0.004) if quick else (0.01, 0.005, 0.004, 0.002)
    t_end = 0.6 if quick else 1.0
    out = [_c(f"dx{dx:g}", "jobs/collapse_coarse.toml", [f"scene.dx={dx!r}", f"time.t_end={t_end}",
                                                          "output.interval=0.05"], "dx", dx) for dx in dxs]
    for chi in ((0.5,) if quick else (0.05, 0.25, 0.5)):
        out.append(_c(f"dx0.01_chi{chi}", "jobs/collapse_coarse.toml",
                      ["scene.dx=0.01", f"time.t_end={t_end}", f"numerics.chi={chi}"], "chi", chi))
    return out


def drum_cases(quick):
    dxs = (0.012, 0.008) if quick else (0.012, 0.008, 0.006, 0.004)
    t_end = 3.0 if quick else 6.0
    oms = ("1",) if quick else ("0_5", "1", "2")
    # coarse resolutions of every omega first: the finest (the most expensive) run last
    return [_c(f"w{w}_dx{dx:g}", f"jobs/drum_w{w}.toml",
               [f"scene.dx={dx!r}", f"time.t_end={t_end}", "output.interval=0.1"], "dx", dx)
            for dx in dxs for w in oms]


CASES = {"incline": incline_cases, "element": element_cases, "collapse": collapse_cases, "drum": drum_cases}


# -- metrics: summary -> (error, value, reference, unit) ------------------------
def metric(scene, summary):
    m = summary.get("measured", {})
    if scene == "incline":
        return m["L2_error_model"], m["surface_speed_sph"], m["surface_speed_model"], "m/s"
    if scene == "element":
        # against the stress-point driver (Radau, rtol 1e-9), which matches REFERENCE.md's
        # 4 digits (3.354 kPa): the rounded table value alone would floor the error at 1.5e-4
        v = m["sph_final"]["sigma_xz"]
        ref = m["stress_point"]["final"]["sigma_xz"]
        return abs(v - ref) / abs(ref), v, ref, "Pa"
    if scene == "collapse":
        return None, m["runout_final_m"], None, "m"              # error from the Richardson estimate
    if scene == "drum":
        om = summary["scene_info"]["omega"]
        pd, pa = DRUM_PAPER.get(om, (math.nan, math.nan))
        return abs(m.get("flowing_depth_m", math.nan) / pd - 1), m.get("flowing_depth_m"), pd, "m"
    raise KeyError(scene)
