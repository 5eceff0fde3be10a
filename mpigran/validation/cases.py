"""The validation study as data: per scene, the runs (job + overrides) and the error metric.

Each case is a dict: name, job, sets (``--set`` strings), ranks, and which
knob it varies (dx, chi, integrator, regularise; a 3-D scene's 2-D reference runs: REF2D).
Metrics read a run's summary.json ("measured") and return (error, value, reference).
"""
from __future__ import annotations

import json
import math
import os

from ..jobfile.validate import shortest_periodic_length

TOP = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

# Reference values (docs/method/scenes.md, docs/constitutive.md "Validation", paper tables).
# REFERENCE.md rows, Pa: simple shear at gamma = 0.3 (and the peak), the annular cell at t = 0.5 s
REFERENCE_MD = {"simple_shear_e0890": {"peak sigma_xz": 14161.0, "sigma_xz": 3354.0, "p": 6410.0},
                "simple_shear_e0800": {"sigma_xz": 30623.0, "p": 58128.0},
                "annular_C0524": {"sigma_h_xz": 36.780, "sigma_h_zz": -83.724}}
DRUM_PAPER = {0.5: (0.046, 21.48), 1.0: (0.054, 22.43), 2.0: (0.065, 24.81)}


AS_ACCURATE = 0.01        # "as accurate as chi = 0.05": the measured value within 1 %

# issue 17's targets for the 3-D scenes (the drum's is the 2-D run's own scatter, flowing_depth_std)
INCLINE3D_L2_TARGET = 0.02        # L2 against the model-consistent profile at H/20 (the job's dx)
INCLINE3D_JOB = "jobs/incline3d_27_5.toml"
CHANNEL_RUNOUT_TARGET = 0.02      # the plane-strain channel's run-out against the 2-D pile's, same dx

# The 2-D studies' end times (full, quick study); a 3-D scene's full study and its 2-D reference
# runs share them, so a 3-D case and the 2-D case it is compared with end at the same time
INCLINE_T_END = 3.0
COLLAPSE_T_END = {False: 1.0, True: 0.6}
DRUM_T_END = {False: 6.0, True: 3.0}

REF2D = "2-D reference"   # knob of a 2-D run a 3-D case of the same scene is compared with (same dx)


def series_key(scene, case):
    """The convergence series a case belongs to: "theta27_5_dx15" -> "theta27_5", "dx0.01" -> scene."""
    return case.split("_dx")[0] if "_dx" in case else scene


def _c(name, job, sets, knob, value, ranks=2):
    return {"name": name, "job": job, "sets": list(sets), "knob": knob, "value": value, "ranks": ranks}


def ref2d_name(case):
    """The name of the 2-D reference run of a 3-D scene's case: "theta27_5_dx20" -> "2d_theta27_5_dx20"."""
    return f"2d_{case}"


def job_file(path, sets=()):
    """A job file resolved as `mpigran check` reads it (defaults filled in, validated; no particle
    is made), so a case takes a job's geometry from the job instead of a second copy of it."""
    from ..jobfile.load import load_job
    return load_job(os.path.join(TOP, path), sets)


def _tag(prefix, v):
    """A case-name tag of a job's value: ("theta", 27.5) -> "theta27_5", ("a", 0.5) -> "a0_5"."""
    return f"{prefix}{v:g}".replace(".", "_")


def incline_cases(quick):
    """dx series of the committed jobs as they are (chi 1, the rest-state keys, no MLS
    filter); chi alone at H/15 (the paper's 0.05 among them) and at H/30; Heun; and the MLS
    filter switched on (every 50 / 100 steps) to show what it changes (docs/rest_state.md).

    Without the filter, chi is a pure time-step knob: the earlier study had to pin the
    filter's step interval, which moved its period in time with chi (docs/numerics.md).
    """
    # 3 s in the quick study too: without the MLS filter H/15 is steady from ~1.8 s, and the
    # profile is averaged over the last 0.5 s (at 2 s that window held the transient: H/15
    # 2.3 % against H/8 1.8 %)
    base = [f"time.t_end={INCLINE_T_END}", "output.interval=0.1"]
    out = []
    for th in ("27_5",) if quick else ("27_5", "30"):
        job = f"jobs/incline_{th}.toml"
        H = job_file(job)["scene"]["height"]
        ns = (8, 10, 15) if quick else (10, 15, 30)      # H/8 is the coarsest: periodic length >= 4h
        for n in ns:
            out.append(_c(f"theta{th}_dx{n}", job, base + [f"scene.dx={H / n!r}"], "dx", H / n))
        if th != "27_5":                                 # second angle: the dx series
            continue
        n_mid = ns[1]
        chis = [(n_mid, 0.5)] if quick else [(15, 0.05), (15, 0.25), (15, 0.5), (30, 0.5)]
        for n, chi in chis:
            out.append(_c(f"theta{th}_dx{n}_chi{chi}", job,
                          base + [f"scene.dx={H / n!r}", f"numerics.chi={chi}"], "chi", chi))
        out.append(_c(f"theta{th}_dx{n_mid}_heun", job,
                      base + [f"scene.dx={H / n_mid!r}", "numerics.integrator=heun"], "integrator", "heun"))
        for reg in ((50,) if quick else (50, 100)):
            out.append(_c(f"theta{th}_dx{n_mid}_reg{reg}", job,
                          base + [f"scene.dx={H / n_mid!r}", f"numerics.regularise_interval={reg}"],
                          "regularise", reg))
    if not quick:
        H = job_file("jobs/incline_26.toml")["scene"]["height"]
        out.append(_c("theta26_dx30", "jobs/incline_26.toml", base, "dx", H / 30))
    return out


def element_cases(quick):
    """e0 = 0.890 (peak, then softening) over the strain increment, Heun; in the full study
    also the hardening e0 = 0.800 and the annular cell's residual (REFERENCE.md's rows)."""
    out = []
    for dg in ((4e-4, 2e-4, 1e-4) if quick else (8e-4, 4e-4, 2e-4, 1e-4, 5e-5)):
        out.append(_c(f"e0890_dgamma{dg:g}", "jobs/simple_shear_e0890.toml",
                      [f"numerics.dgamma_max={dg!r}"], "dgamma", dg, ranks=2))
    out.append(_c("e0890_heun", "jobs/simple_shear_e0890.toml",
                  ["numerics.dgamma_max=2e-4", "numerics.integrator=heun"], "integrator", "heun"))
    if not quick:
        out.append(_c("e0800_dgamma0.0001", "jobs/simple_shear_e0800.toml", ["numerics.dgamma_max=1e-4"],
                      "reference row", "e0 0.800"))
        out.append(_c("annular_C0524", "jobs/annular_C0524.toml", ["time.t_end=0.5"],
                      "reference row", "annular e0 0.908"))
    return out


def collapse_cases(quick):
    """dx series of the committed job as it is (chi 0.5, the rest-state keys, no MLS filter);
    chi series at dx 0.01 (the paper's 0.05 among them) and at the job's dx 0.004. Without the
    filter, chi changes the time step alone (with it, the filter's period in time moved too:
    the earlier study pinned chi x interval, docs/numerics.md)."""
    dxs = (0.01, 0.005, 0.004) if quick else (0.01, 0.005, 0.004, 0.002)
    base = _collapse_sets(COLLAPSE_T_END[quick])
    out = [_c(f"dx{dx:g}", "jobs/collapse_coarse.toml", [f"scene.dx={dx!r}"] + base, "dx", dx) for dx in dxs]
    pairs = ((0.01, (1.0,)),) if quick else ((0.01, (0.05, 0.25, 1.0)), (0.004, (0.25, 1.0)))
    for dx, chis in pairs:
        for chi in chis:
            out.append(_c(f"dx{dx:g}_chi{chi}", "jobs/collapse_coarse.toml",
                          [f"scene.dx={dx!r}"] + base + [f"numerics.chi={chi}"], "chi", chi))
    return out


def _collapse_sets(t_end):
    return [f"time.t_end={t_end}", "output.interval=0.05"]


def drum_cases(quick):
    dxs = (0.012, 0.008) if quick else (0.012, 0.008, 0.006, 0.004)
    t_end = DRUM_T_END[quick]
    oms = ("1",) if quick else ("0_5", "1", "2")
    # coarse resolutions of every omega first: the finest (the most expensive) run last. In the
    # full study the 6 and 4 mm runs are omega = 1 only (the paper's Fig. 20 case): omega = 0.5
    # and 2 at 12 and 8 mm give their trend, and the study stays within ~50 minutes
    out = [_c(f"w{w}_dx{dx:g}", f"jobs/drum_w{w}.toml", _drum_sets(dx, t_end), "dx", dx)
           for dx in dxs for w in oms if quick or dx > 0.006 or w == "1"]
    if not quick:
        # chi alone (the job has no MLS filter), omega = 1, coarsest dx, 3 s
        # (first avalanche ~1.3 s with the 0.5 s ramp, steady from ~2.3 s). chi = 0.05 (the
        # paper's) costs 20 x chi = 1; in the earlier study (MLS filter on) it gave a depth 2.6 %
        # and an inclination 0.5 deg above chi = 0.25, both inside the runs' scatter (std 0.01 m, 1 deg)
        for chi in (1.0, 0.5, 0.25):
            out.append(_c(f"w1_dx0.012_t3_chi{chi}", "jobs/drum_w1.toml",
                          ["scene.dx=0.012", "time.t_end=3.0", "output.interval=0.1", f"numerics.chi={chi}"],
                          "chi", chi))
    return out


def _drum_sets(dx, t_end):
    return [f"scene.dx={dx!r}", f"time.t_end={t_end}", "output.interval=0.1"]


def silo_cases(quick):
    """The 2-D silo (issue 18, docs/method/scenes.md §10): the Beverloo series over the orifice
    width D at dx 4 mm (the committed jobs/silo/silo2d_D*.toml), the dx series at D = 24 mm
    (jobs/silo2d.toml: 6 / 4 / 3 mm), the wide silo and the twice-as-high fill (the rate must not
    change: Mankoc et al. 2007; the clepsydra property), and the hopper."""
    # cheapest information first: the committed job, the wide orifices, then the narrow (slow,
    # jam-prone: an arch forms over an orifice of <= ~6 dx, docs/method/scenes.md §10) ones
    out = [_c("D24_dx0.004", "jobs/silo2d.toml", ["scene.dx=0.004"], "dx", 0.004)]
    Ds = (40,) if quick else (48, 40, 32)
    out += [_c(f"D{D}", f"jobs/silo/silo2d_D{D}.toml", [], "orifice", D / 1000.0) for D in Ds]
    # the dx series at D = 40 mm (10 dx at 4 mm: no jam), the "D40" case being its 4 mm point
    out.append(_c("D40_dx0.005", "jobs/silo/silo2d_D40.toml", ["scene.dx=0.005"], "dx", 0.005))
    if not quick:
        out += [_c(f"D{D}", f"jobs/silo/silo2d_D{D}.toml", [], "orifice", D / 1000.0) for D in (20, 16)]
        out.append(_c("D40_dx0.003", "jobs/silo/silo2d_D40.toml", ["scene.dx=0.003"], "dx", 0.003))
        out.append(_c("D24_wide", "jobs/silo/silo2d_D24_wide.toml", [], "check", "wide silo"))
        out.append(_c("D24_tall", "jobs/silo/silo2d_D24_tall.toml", [], "check", "tall fill"))
        out.append(_c("hopper_D24", "jobs/hopper2d.toml", [], "hopper", 0.024))
        # 3-D (coarse: dx 5 mm, D = 6 / 8 / 10 dx): the quarter STL silo between two symmetry planes,
        # 0.2 m across (>= D + 30 dx), the rate over 0.25-0.75 s; 25 026 particles, ~1 h each on 2 cores
        for D in (50, 40, 30):
            out.append(_c(f"3dq_D{D}", f"jobs/silo/silo3d_q_D{D}.toml", [], "orifice 3-D", D / 1000.0))
    return out


# -- the 3-D gravity scenes (issue 17 item 5, docs/method/scenes.md §7, §9) -----------------
# Cost estimates, on this machine's two cores shared with another 2-rank job as the studies run
# (alone: about half): measured where a comment says so, else particles x steps (the 2-D run's
# at the same dx) at the 3-D rate, 2 ranks: ~2e4 particle-steps/s for a few thousand particles
# (measured: the incline's H/10 1.4e4 under a heavier load, session 14; H/20 2.1e4, session 9),
# ~3.5e4 from ~10 000 (about half of two cores alone: one core alone ran 3.9e4 at 32 904
# particles, jobs/collapse3d_axisymmetric.toml's comment).

def incline3d_cases(quick):
    """The 3-D layer of jobs/incline3d_27_5.toml (periodic along and across the slope, span the
    shortest the halo allows, wall_shear "none") from rest over dx H/10, H/15, H/20, and, as its
    reference at each dx, the 2-D layer of jobs/incline_27_5.toml with the 3-D job's wall_shear
    (the 2-D jobs keep "gravity": docs/method/scenes.md §9): the same plane-strain problem.
    Quick: H/10 to 0.5 s (the flow starting: the 3-D layer against the 2-D one, not a steady profile)."""
    job3, job2 = INCLINE3D_JOB, "jobs/incline_27_5.toml"
    j3 = job_file(job3)
    H, th = j3["scene"]["height"], _tag("theta", j3["scene"]["theta_deg"])
    base = [f"time.t_end={0.5 if quick else INCLINE_T_END}", "output.interval=0.1"]
    ref = [f"numerics.wall_shear={json.dumps(j3['numerics']['wall_shear'])}"]
    # 2-D H/10, H/15, H/20: 140, 285, 480 particles, 20 000 / 30 000 / 40 000 steps, ~1.5 / 4 / 5 min
    # (the 2-D study's H/10 and H/15: 72 and 82-243 s). 3-D: 1 120, 2 280, 3 840 particles, the same
    # steps: ~26 min, ~1 h, ~2.1 h (H/20 ran 30 667 steps in 5 680 s in session 9). Quick, measured
    # (session 14, cores shared with three other ranks): 2-D 14 s, 3-D 262 s (3 334 steps)
    ns = (10,) if quick else (10, 15, 20)
    out = [_c(ref2d_name(f"{th}_dx{n}"), job2, base + [f"scene.dx={H / n!r}"] + ref, REF2D, H / n) for n in ns]
    out += [_c(f"{th}_dx{n}", job3, base + [f"scene.dx={H / n!r}"], "dx", H / n) for n in ns]
    return out


def collapse3d_cases(quick):
    """The pile in the channel of jobs/collapse3d_channel.toml, periodic across (plane strain), at
    the 2-D study's dx 10, 5 and 4 mm (8 or 6 mm is no whole number of dx in the 0.1 m pile) and the
    shortest periodic width, 8 dx (plane strain: the width changes the cost, not the run), and
    as the reference at each dx the 2-D pile of jobs/collapse_coarse.toml (the collapse study's
    case). Quick: 10 mm to t = 0.1 s, mid-collapse (plane strain is the 2-D state at every instant)."""
    job3, job2 = "jobs/collapse3d_channel.toml", "jobs/collapse_coarse.toml"
    hdx = job_file(job3)["scene"]["h_over_dx"]
    base = _collapse_sets(0.1 if quick else COLLAPSE_T_END[False])
    # 2-D: 600, 1 520, 2 130 particles, 25 / 85 / 188 s (the collapse study, measured). 3-D:
    # 4 800, 12 160, 17 040 particles, 6 384 (measured at 10 mm, docs/method/scenes.md §9),
    # ~15 000, ~20 000 steps: ~26 min, ~1.4 h, ~2.7 h; quick (10 mm, 0.2 s from the settling's
    # start): ~1 200 steps, ~5 min
    dxs = (0.01,) if quick else (0.01, 0.005, 0.004)
    out = [_c(ref2d_name(f"dx{dx:g}"), job2, [f"scene.dx={dx!r}"] + base, REF2D, dx) for dx in dxs]
    out += [_c(f"dx{dx:g}", job3, [f"scene.dx={dx!r}", f"scene.channel_width={shortest_periodic_length(dx, hdx)!r}"]
               + base, "dx", dx) for dx in dxs]
    return out


def axisymmetric_cases(quick):
    """The columns of jobs/collapse3d_axisymmetric*.toml as committed (a = h0/r0 = 0.5, 1, 2 at
    dx 5 mm, to 1 s) and the a = 1 column at dx 10 and 6.25 mm (whole numbers of dx in r0 = 0.05 m:
    7.5 mm is not). Quick: jobs/collapse3d_axisymmetric_quick.toml (a = 1, dx 10 mm, h/dx 1.3,
    to 0.2 s: spreading, not at rest; 4 797 particles, 896 steps: measured 19 s at 2 ranks alone,
    69 s on cores shared with three other ranks, session 14)."""
    if quick:
        job = "jobs/collapse3d_axisymmetric_quick.toml"
        sc = job_file(job)["scene"]
        return [_c(f"{_tag('a', sc['height'] / sc['radius'])}_dx{sc['dx']:g}_hdx{sc['h_over_dx']:g}", job, [],
                   "dx", sc["dx"])]
    a1 = "jobs/collapse3d_axisymmetric.toml"
    # a = 1 at 10 / 6.25 mm: 9 918 / 21 912 particles, ~7 700 / ~12 400 steps (the 2-D collapse's
    # at chi 0.5): ~36 min / ~2.1 h; at 5 mm a = 0.5, 1, 2: 20 024, 32 904, 66 208 particles,
    # ~15 900 steps: ~2.5 h, ~4.1 h, ~8.3 h
    out = [_c(f"a1_dx{dx:g}", a1, [f"scene.dx={dx!r}"], "dx", dx) for dx in (0.01, 0.00625)]
    for job in ("jobs/collapse3d_axisymmetric_a0_5.toml", a1, "jobs/collapse3d_axisymmetric_a2.toml"):
        sc = job_file(job)["scene"]
        out.append(_c(f"{_tag('a', sc['height'] / sc['radius'])}_dx{sc['dx']:g}", job, [], "dx", sc["dx"]))
    return out


def drum3d_cases(quick):
    """The drum slice of jobs/drum3d_w1.toml (periodic along its axis over 8 dx) at dx 12, 8 and 6 mm
    (the job's) to the 2-D drum study's 6 s, and as the reference at each dx the 2-D drum of
    jobs/drum_w1.toml (the drum study's case). Quick: 12 mm to 1.2 s (no avalanche yet: the depth
    window, from 1 s after the start of the rotation, holds two snapshots: a pipeline check)."""
    job3, job2 = "jobs/drum3d_w1.toml", "jobs/drum_w1.toml"
    w = _tag("w", job_file(job3)["scene"]["omega"])
    t_end = 1.2 if quick else DRUM_T_END[False]
    # 2-D: 579, 1 013, 1 560 particles, 88 / 399 / 522 s (the drum study, measured). 3-D: 4 632,
    # 8 104, 12 480 particles at the 2-D runs' 28 919 / 49 277 / 65 247 steps: ~1.1 h, ~3.2 h,
    # ~6.4 h; quick: ~2 200 steps (dt ~5.8e-4 s before the avalanche), ~9 min
    dxs = (0.012,) if quick else (0.012, 0.008, 0.006)
    out = [_c(ref2d_name(f"{w}_dx{dx:g}"), job2, _drum_sets(dx, t_end), REF2D, dx) for dx in dxs]
    out += [_c(f"{w}_dx{dx:g}", job3, _drum_sets(dx, t_end), "dx", dx) for dx in dxs]
    return out


# Each 3-D scene's estimated wall time, s, (full study, quick): the sums of the estimates above
# (validation/__main__.py lists them under the summary table)
ESTIMATE_3D_S = {"incline3d": (3.7 * 3600, 280), "collapse3d": (4.6 * 3600, 300),
                 "axisymmetric": (17.6 * 3600, 70), "drum3d": (11.0 * 3600, 540)}


CASES = {"incline": incline_cases, "element": element_cases, "collapse": collapse_cases, "drum": drum_cases,
         "silo": silo_cases, "incline3d": incline3d_cases, "collapse3d": collapse3d_cases,
         "axisymmetric": axisymmetric_cases, "drum3d": drum3d_cases}
# named on the command line only: their full study is ~37 h on two cores (ESTIMATE_3D_S)
SCENES_3D = ("incline3d", "collapse3d", "axisymmetric", "drum3d")
DEFAULT_SCENES = tuple(s for s in CASES if s not in SCENES_3D)

# A 3-D case's figures against its 2-D reference run (study.analyse): label -> (measured key,
# relative difference or not, the 2-D scene's label the comparison replaces in the 3-D row).
# The channel's run-out and the drum's depth are the primary error; the incline's is its own L2.
VS_2D = {
    "incline3d": {"surface speed (m/s) vs the 2-D layer at the same dx": ("surface_speed_sph", True, None),
                  "L2 vs the model-consistent profile: 3-D / the 2-D layer at the same dx":
                      ("L2_error_model", False, None)},
    "collapse3d": {"height at the wall (m) vs the 2-D pile at the same dx":
                       ("height_at_wall_final_m", True, "height at the wall (m)"),
                   "time to rest (s) vs the 2-D pile at the same dx": ("t_rest_s", True, "time to rest (s)")},
    "drum3d": {"surface inclination (deg) vs the 2-D drum at the same dx": ("inclination_deg", True, None)},
}


# -- metrics: summary -> (error, value, reference, unit) ------------------------
def metric(scene, summary):
    m = summary.get("measured", {})
    if scene in ("incline", "incline3d"):
        return m["L2_error_model"], m["surface_speed_sph"], m["surface_speed_model"], "m/s"
    if scene == "element":
        # against the stress-point driver (Radau, rtol 1e-9), which matches REFERENCE.md's
        # 4 digits (3.354 kPa): the rounded table value alone would floor the error at 1.5e-4
        v = m["sph_final"]["sigma_xz"]
        ref = m["stress_point"]["final"]["sigma_xz"]
        return abs(v - ref) / abs(ref), v, ref, "Pa"
    if scene == "collapse":
        return None, m["runout_final_m"], None, "m"              # error from the Richardson estimate
    if scene in ("collapse3d", "drum3d"):        # error against the 2-D run at the same dx (study.analyse)
        return None, m["runout_final_m" if scene == "collapse3d" else "flowing_depth_m"], None, "m"
    if scene == "axisymmetric":
        # Lube et al. 2004's law is a scale, not a target: their materials ~30 deg, the collapse set 22 deg
        from ..analysis.axisymmetric import lube_2004_runout
        ref = float(lube_2004_runout(m["aspect_ratio"]))
        return abs(m["runout_ratio"] / ref - 1.0), m["runout_ratio"], ref, ""
    if scene == "silo":
        return None, m["discharge_rate"], None, "kg/m/s"          # error from the Richardson estimate
    if scene == "drum":
        om = summary["scene_info"]["omega"]
        pd, pa = DRUM_PAPER.get(om, (math.nan, math.nan))
        return abs(m.get("flowing_depth_m", math.nan) / pd - 1), m.get("flowing_depth_m"), pd, "m"
    raise KeyError(scene)


def standard_error(scene, summary):
    """Standard error of a run's primary value where it is a mean over snapshots (the drum's
    depth: std / sqrt(snapshots)); None where the value is one deterministic number."""
    m = summary.get("measured", {})
    if scene in ("drum", "drum3d") and m.get("flowing_depth_std") is not None and m.get("steady_snapshots"):
        return m["flowing_depth_std"] / math.sqrt(m["steady_snapshots"])
    return None


def _rel(v, ref):
    return None if v is None or not ref else abs(v - ref) / abs(ref)


AZIMUTHAL_SPREAD = "run-out azimuthal spread ((max - min) / mean over 8 sectors)"


def extras(scene, case, summary, run_dir, job):
    """Secondary metrics of one run: {label: (value, reference or None, relative error or None)}.

    A 3-D scene has its 2-D scene's (incline3d, collapse3d, drum3d; the comparisons with the 2-D
    reference runs are added by the study: VS_2D); axisymmetric: the final height over r0 and
    h0, the run-out's azimuthal spread, time to rest.
    incline: the paper's tan 25 deg target, the stress profiles against the layer's
    equilibrium (docs/method/scenes.md §3: sigma_zz = -rho g cos(theta) (H - z), sigma_xz = rho g sin(theta) (H - z)),
    time to steady state; collapse: height at the wall (its Richardson value is filled in by
    the study), time to rest; drum: the surface inclination against Table 5, first avalanche;
    element: REFERENCE.md's peak and state at gamma = 0.3 / the annular residual.
    """
    m = summary.get("measured", {})
    out = {}
    if scene in ("incline", "incline3d"):
        out["surface speed vs tan 25 deg (paper); error: L2"] = (
            m.get("surface_speed_sph"), m.get("surface_speed_paper"), m.get("L2_error_paper"))
        sig = _incline_stress_errors(summary, run_dir, job["scene"])
        if sig:
            out["sigma_zz(z) vs rho g cos(theta) (H - z); error: L2 / base"] = sig["zz"]
            out["sigma_xz(z) vs rho g sin(theta) (H - z); error: L2 / base"] = sig["xz"]
        t_st, v_at = _incline_mean_speed(run_dir)
        out["time to steady state (s)"] = (t_st, None, None)
        for t_s, v in v_at.items():
            out[f"layer mean speed at {t_s:g} s (m/s)"] = (v, None, None)
        out["settled height (m)"] = (m.get("settled_height_m"), None, None)
        out["mean density (kg/m^3)"] = (m.get("mean_density"), None, None)
    elif scene in ("collapse", "collapse3d"):
        out["height at the wall (m)"] = (m.get("height_at_wall_final_m"), None, None)
        out["time to rest (s)"] = (m.get("t_rest_s"), None, None)
    elif scene == "silo":
        out["orifice width D (m)"] = (summary.get("scene_info", {}).get("orifice_width_m"), None, None)
        out["rate first / second half of the window"] = (m.get("discharge_rate_half_ratio"), 1.0,
                                                         _rel(m.get("discharge_rate_half_ratio"), 1.0))
        out["fraction discharged at the end"] = (m.get("discharged_fraction_final"), None, None)
        out["mass balance error"] = (m.get("mass_balance_error"), None, None)
    elif scene == "axisymmetric":
        out["run-out radius r_inf (m)"] = (m.get("runout_radius_final_m"), None, None)
        out["h_inf / r0"] = (m.get("height_over_r0"), None, None)
        out["h_inf / h0"] = (m.get("height_over_h0"), None, None)
        out[AZIMUTHAL_SPREAD] = (m.get("runout_sector_spread"), None, None)
        out["time to rest (s)"] = (m.get("t_rest_s"), None, None)
    elif scene in ("drum", "drum3d"):
        pa = m.get("paper_inclination_deg")
        out["surface inclination (deg) vs Table 5"] = (m.get("inclination_deg"), pa, _rel(m.get("inclination_deg"), pa))
        out["first avalanche (s)"] = (m.get("first_avalanche_t_s"), None, None)
        out["flowing depth scatter (m)"] = (m.get("flowing_depth_std"), None, None)
    elif scene == "element":
        ref = REFERENCE_MD.get(case["job"].rsplit("/", 1)[-1].removesuffix(".toml"))
        fin = m.get("sph_final", {})
        vals = {"peak sigma_xz": m.get("sph_peak_sigma_xz"), "sigma_xz": fin.get("sigma_xz"),
                "p": m.get("sph_final_p")}
        hold = m.get("sph_at_t_hold", {})
        vals.update({"sigma_h_xz": hold.get("sigma_h_xz"), "sigma_h_zz": hold.get("sigma_h_zz")})
        for k, r in (ref or {}).items():
            out[f"{k} (Pa) vs REFERENCE.md"] = (vals[k], r, _rel(vals[k], r))
    return out


def _incline_mean_speed(run_dir):
    """(time to steady state or None, {t: layer mean speed} at 1 s, 2 s and the end) from the
    run's mean_velocity.csv; snapshots closer than 1e-6 s are one state (a final snapshot can
    repeat the last regular one a round-off later), so a duplicate never fakes a steady state."""
    import csv
    import os
    from ..analysis.incline import AVERAGE_LAST, steady_window
    path = os.path.join(run_dir, "mean_velocity.csv")
    if not os.path.exists(path):
        return None, {}
    t, v = [], []
    with open(path) as fh:
        for r in csv.DictReader(fh):
            if t and float(r["t"]) - t[-1] < 1e-6:
                t.pop(); v.pop()
            t.append(float(r["t"])); v.append(float(r["mean_vx"]))
    import numpy as np
    t_st, i = steady_window(np.array(t), np.array(v))
    at = {}
    for tq in (1.0, 2.0, t[-1]):
        k = int(np.argmin(np.abs(np.array(t) - tq)))
        if abs(t[k] - tq) < 1e-6:
            at[round(t[k], 6)] = v[k]
    # steady only if it holds over the profile's averaging window (the last 5 snapshots):
    # the last two points of a slow decay are always within 2 % of each other
    return (float(t_st) if len(t) - i >= AVERAGE_LAST else None), at


def _incline_stress_errors(summary, run_dir, sc):
    """L2 of the time-averaged sigma_zz(z), sigma_xz(z) against the layer's equilibrium, from the
    run's profile.csv, normalised by the base value rho g H cos / sin(theta)."""
    import csv
    import os
    m = summary.get("measured", {})
    path = os.path.join(run_dir, "profile.csv")
    if not os.path.exists(path) or "settled_height_m" not in m:
        return None
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    z = [float(r["z"]) for r in rows]
    H, rho = m["settled_height_m"], m["mean_density"]
    th, g = math.radians(sc["theta_deg"]), sc["g"]
    out = {}
    for comp, trig, sign in (("zz", math.cos(th), -1.0), ("xz", math.sin(th), 1.0)):
        base = rho * g * H * trig
        s = [float(r[f"sigma_{comp}"]) for r in rows]
        ex = [sign * rho * g * trig * (H - zi) for zi in z]
        l2 = math.sqrt(sum((a - b) ** 2 for a, b in zip(s, ex)) / len(s)) / base
        out[comp] = (s[0], ex[0], l2)            # value: the lowest layer's sigma, reference its equilibrium
    return out
