"""Run a scene's validation cases (2 ranks, resumable), fit orders, write docs/validation/<scene>/."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np

from ..launch import mpirun_command
from . import cases as C

TOP = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run_case(scene, case, root, force=False, report_only=False):
    """Run one case unless its results exist with the same settings; returns the record.

    ``report_only``: never run; a case without results is recorded as "not run".
    """
    out = os.path.join(root, scene, case["name"])
    spec_file = os.path.join(out, "case.json")
    summ = os.path.join(out, "summary.json")
    if not force and os.path.exists(summ) and os.path.exists(spec_file):
        with open(spec_file) as fh:
            if json.load(fh) == case:
                return _record(scene, case, summ, resumed=True)
    if report_only:
        return {"case": case["name"], "knob": case["knob"], "value": case["value"], "status": "not run"}
    os.makedirs(out, exist_ok=True)
    cmd = mpirun_command(case["ranks"]) + [sys.executable, "-m", "mpigran", "run", case["job"], "--quiet",
                                    "--set", f"output.path={out}"]
    for s in case["sets"]:
        cmd += ["--set", s]
    res = subprocess.run(cmd, cwd=TOP, capture_output=True, text=True, env=dict(os.environ))
    if res.returncode != 0 or not os.path.exists(summ):
        return {"case": case["name"], "knob": case["knob"], "value": case["value"], "status": "failed",
                "message": (res.stderr.strip().splitlines() or ["?"])[-1]}
    with open(spec_file, "w") as fh:
        json.dump(case, fh, indent=1)
    return _record(scene, case, summ)


def _record(scene, case, summ, resumed=False):
    with open(summ) as fh:
        s = json.load(fh)
    rec = {"case": case["name"], "knob": case["knob"], "value": case["value"], "status": s["status"],
           "ranks": s["ranks"], "particles": s["particles"], "steps": s["steps"],
           "wall_time_s": s["wall_time_s"], "resumed": resumed}
    try:
        err, val, ref, unit = C.metric(scene, s)
        rec.update(error=err, value_measured=val, reference=ref, unit=unit)
    except (KeyError, TypeError) as exc:
        rec.update(error=None, value_measured=None, reference=None, unit="", message=f"no metric: {exc}")
    rec["measured"] = s.get("measured", {})
    rec["chi"] = case_chi(case)
    return rec


def case_chi(case):
    """The Courant factor a case runs with: its --set, else the job file's numerics.chi."""
    sets = [s for s in case["sets"] if s.startswith("numerics.chi=")]
    if sets:
        return float(sets[-1].split("=", 1)[1])         # the last --set wins
    import tomllib
    with open(os.path.join(TOP, case["job"]), "rb") as fh:
        return float(tomllib.load(fh).get("numerics", {}).get("chi", 0.2))


def observed_order(h, err):
    """Least-squares slope of log(err) vs log(h) (None if fewer than 2 positive points)."""
    h, err = np.asarray(h, float), np.asarray(err, float)
    ok = (err > 0) & np.isfinite(err)
    if ok.sum() < 2:
        return None
    return float(np.polyfit(np.log(h[ok]), np.log(err[ok]), 1)[0])


def richardson(h, f):
    """Richardson extrapolation from the three finest (h, f): (f_inf, order)."""
    o = np.argsort(h)[:3]
    h, f = np.asarray(h, float)[o], np.asarray(f, float)[o]
    if len(h) < 3:
        return float(f[0]), None
    r1, r2 = h[1] / h[0], h[2] / h[1]
    d1, d2 = f[1] - f[0], f[2] - f[1]
    if d1 == 0 or d2 / d1 <= 0:
        return float(f[0]), None
    p = math.log(abs(d2 / d1)) / math.log(r1) if abs(r1 - r2) < 1e-9 else _solve_p(h, f)
    if p is None or p <= 0:
        return float(f[0]), None
    return float(f[0] - d1 / (r1 ** p - 1.0)), float(p)


def _solve_p(h, f):
    from scipy.optimize import brentq
    def g(p):
        return (f[2] - f[1]) * (h[1] ** p - h[0] ** p) - (f[1] - f[0]) * (h[2] ** p - h[1] ** p)
    try:
        return brentq(g, 0.05, 8.0)
    except ValueError:
        return None


def analyse(scene, records):
    """Scene-level results: orders, Richardson, best accuracy per second."""
    res = {}
    dx = [r for r in records if r["knob"] in ("dx", "dgamma") and r["status"] == "completed"]
    if scene == "collapse" and dx:
        h = [r["value"] for r in dx]
        f = [r["value_measured"] for r in dx]
        f_inf, p = richardson(h, f)
        # without a monotone sequence there is no Richardson value: errors are then
        # relative to the finest run (reported as such)
        res.update(runout_richardson=f_inf if p is not None else None, runout_order=p,
                   runout_reference=f_inf,
                   runout_reference_kind="Richardson" if p is not None else "finest dx (non-monotone)")
        for r in records:
            if r.get("value_measured") is not None:
                r["error"] = abs(r["value_measured"] - f_inf) / f_inf
        fin = sorted(dx, key=lambda r: r["value"])
        if len(fin) >= 2:
            res["runout_change_two_finest"] = abs(fin[0]["value_measured"] - fin[1]["value_measured"]) / fin[0]["value_measured"]
    groups = {}
    for r in dx:
        # one convergence series per (scene variant): "theta27_5_dx15" -> "theta27_5", "dx0.01" -> scene
        key = r["case"].split("_dx")[0] if "_dx" in r["case"] else scene
        groups.setdefault(key, []).append(r)
    for key, g in groups.items():
        g = sorted(g, key=lambda r: -r["value"])
        errs = [r["error"] for r in g]
        res[f"{key}_errors_coarse_to_fine"] = errs
        res[f"{key}_observed_order"] = observed_order([r["value"] for r in g], errs)
    # best accuracy per second (smallest error x wall time) among the runs of one resolution
    # that differ only in chi: "theta27_5_dx30_chi0.3" and the dx series' "theta27_5_dx30"
    by_res = {}
    for r in records:
        if r["knob"] in ("chi", "dx") and r["status"] == "completed" and r.get("error") is not None:
            by_res.setdefault(r["case"].split("_chi")[0], []).append(r)
    for key, g in sorted(by_res.items()):
        if len({r.get("chi") for r in g}) < 2:
            continue
        best = min(g, key=lambda r: r["error"] * r["wall_time_s"])
        res[f"{key}_best_chi_accuracy_per_second"] = best.get("chi")
    return res


def write_docs(scene, records, res, docs, quick):
    from ..analysis.plotting import pyplot, write_csv
    d = os.path.join(docs, scene)
    os.makedirs(d, exist_ok=True)
    cols = ["case", "knob", "value", "status", "ranks", "particles", "steps", "wall_time_s",
            "value_measured", "reference", "error"]
    write_csv(os.path.join(d, "data.csv"), cols, [[r.get(c) for c in cols] for r in records])
    plt = pyplot()
    if plt is not None:
        ok = [r for r in records if r.get("error") is not None and r["status"] == "completed"]
        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        for knob in sorted({r["knob"] for r in ok}):
            g = [r for r in ok if r["knob"] == knob]
            ax[0].loglog([r["wall_time_s"] for r in g], [max(r["error"], 1e-16) for r in g], "o", label=knob)
        ax[0].set_xlabel("wall time (s), 2 ranks"); ax[0].set_ylabel("error")
        if ok:
            ax[0].legend(fontsize=7)
        ax[0].set_title("work-precision")
        g = sorted([r for r in ok if r["knob"] in ("dx", "dgamma")], key=lambda r: r["value"])
        if g:
            ax[1].loglog([r["value"] for r in g], [max(r["error"], 1e-16) for r in g], "o-")
            ax[1].set_xlabel(g[0]["knob"] + (" (m)" if g[0]["knob"] == "dx" else "")); ax[1].set_ylabel("error")
            ords = {k: v for k, v in res.items() if k.endswith("observed_order") and v is not None}
            ax[1].set_title("observed order: " + ", ".join(f"{k.split('_')[0]} {v:.2f}" for k, v in ords.items()),
                            fontsize=8)
        fig.tight_layout(); fig.savefig(os.path.join(d, "work_precision.png"), dpi=110); plt.close(fig)
    with open(os.path.join(d, "README.md"), "w") as fh:
        fh.write(_readme(scene, records, res, quick))
    with open(os.path.join(d, "records.json"), "w") as fh:   # the summary merges scenes from these
        json.dump({"records": records, "results": res}, fh, indent=1, default=str)


def load_scene(docs, scene):
    """(records, results) a previous study of ``scene`` wrote to docs/<scene>/, or None."""
    path = os.path.join(docs, scene, "records.json")
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        d = json.load(fh)
    return d["records"], d["results"]


METRIC_TEXT = {
    "incline": "L2 error of the steady v_x(z) against the model-consistent analytic profile (SPEC 6.3, "
               "mu_ss of the stationary state, the run's settled height and mean density), normalised by "
               "its surface speed. The paper's tan 25 deg target is reported beside it in each run's summary.",
    "element": "Relative error of the SPH block's sigma_xz at gamma = 0.3 (e0 = 0.890, Table 1, "
               "p0 = 100 kPa) against the stress-point driver (Radau, rtol 1e-9), which reproduces "
               "REFERENCE.md's 3.354 kPa; resolution = strain increment per step (dgamma_max).",
    "collapse": "Final run-out against its Richardson extrapolation from the three finest dx.",
    "drum": "Flowing depth (speed in the rotating frame below 10 % of its surface value, along the "
            "surface normal through the centre) against the paper's Table 5.",
}


def _readme(scene, records, res, quick):
    lines = [f"# Validation: {scene}", "", f"Metric: {METRIC_TEXT[scene]}", "",
             f"Mode: {'quick' if quick else 'full'}; reproduce with `scripts/validate {scene}"
             f"{' --quick' if quick else ''}` (2 ranks; finished cases are reused).", "",
             "| case | varies | value | status | particles | steps | wall (s) | measured | reference | error |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        f = lambda v: "" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))
        lines.append(f"| {r['case']} | {r['knob']} | {f(r['value'])} | {r['status']} | {f(r.get('particles'))} | "
                     f"{f(r.get('steps'))} | {f(r.get('wall_time_s'))} | {f(r.get('value_measured'))} | "
                     f"{f(r.get('reference'))} | {f(r.get('error'))} |")
    pending = [r["case"] for r in records if r["status"] == "not run"]
    if pending:
        lines += ["", f"**Incomplete study**: {len(pending)} of {len(records)} cases not run yet "
                      f"({', '.join(pending)}); `scripts/validate {scene}` runs them and keeps the rest."]
    lines += ["", "Results:", ""] + [f"- {k}: {v}" for k, v in res.items()] + ["",
              "![work-precision](work_precision.png)", ""]
    return "\n".join(lines)


def study(scene, quick, root, docs, force=False, log=print, report_only=False):
    recs = []
    for case in C.CASES[scene](quick):
        r = run_case(scene, case, root, force, report_only)
        log(f"  {scene}/{case['name']}: {r['status']} {r.get('message', '')} error={r.get('error')} "
            f"wall={r.get('wall_time_s', 0):.1f}s{' (reused)' if r.get('resumed') else ''}")
        recs.append(r)
    res = analyse(scene, recs)
    write_docs(scene, recs, res, docs, quick)
    return recs, res
