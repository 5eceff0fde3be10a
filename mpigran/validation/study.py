"""Run a scene's validation cases (2 ranks, resumable), fit orders, write docs/validation/<scene>/."""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time

import numpy as np

from ..launch import mpirun_command
from . import cases as C

AS_ACCURATE = 0.01                    # "as accurate as chi = 0.05": the measured value within 1 %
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
    if os.path.isdir(out):
        shutil.rmtree(out)             # a rerun must not mix its snapshots with an older run's
    os.makedirs(out)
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
           "wall_time_s": s["wall_time_s"], "resumed": resumed,
           # when it ran: wall times of runs that shared the cores are not comparable
           "finished_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime(os.path.getmtime(summ)))}
    try:
        err, val, ref, unit = C.metric(scene, s)
        rec.update(error=err, value_measured=val, reference=ref, unit=unit, value_se=C.standard_error(scene, s))
    except (KeyError, TypeError) as exc:
        rec.update(error=None, value_measured=None, reference=None, unit="", message=f"no metric: {exc}")
    rec["measured"] = s.get("measured", {})
    rec["chi"] = case_chi(case)
    rec["regularise_interval"] = int(case_numerics(case, "regularise_interval", 100))
    try:
        from ..jobfile.load import load_job
        job = load_job(os.path.join(TOP, case["job"]), case["sets"])
        rec["extras"] = C.extras(scene, case, s, os.path.dirname(summ), job)
    except (KeyError, TypeError, ValueError) as exc:
        rec["extras"] = {}
        rec["message"] = f"no secondary metrics: {exc}"
    return rec


def case_numerics(case, key, default):
    """A [numerics] value a case runs with: its --set, else the job file's, else the default."""
    sets = [s for s in case["sets"] if s.startswith(f"numerics.{key}=")]
    if sets:
        return float(sets[-1].split("=", 1)[1])         # the last --set wins
    import tomllib
    with open(os.path.join(TOP, case["job"]), "rb") as fh:
        return float(tomllib.load(fh).get("numerics", {}).get(key, default))


def case_chi(case):
    """The Courant factor a case runs with."""
    return case_numerics(case, "chi", 0.2)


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
        # the height at the wall: the same extrapolation, filled into each run's secondary metric
        lab = "height at the wall (m)"
        hw = [r["extras"][lab][0] for r in dx]
        hw_inf, p_h = richardson(h, hw)
        res.update(height_richardson=hw_inf if p_h is not None else None, height_order=p_h, height_reference=hw_inf,
                   height_reference_kind="Richardson" if p_h is not None else "finest dx (non-monotone)")
        for r in records:
            v = r.get("extras", {}).get(lab, (None,))[0]
            if v is not None:
                r["extras"][lab] = (v, hw_inf, abs(v - hw_inf) / hw_inf)
    groups = {}
    for r in dx:
        groups.setdefault(_series_key(scene, r["case"]), []).append(r)   # one series per scene variant
    for key, g in groups.items():
        g = sorted(g, key=lambda r: -r["value"])
        errs = [r["error"] for r in g]
        res[f"{key}_errors_coarse_to_fine"] = errs
        res[f"{key}_observed_order"] = observed_order([r["value"] for r in g], errs)
        if scene == "drum" and len(g) >= 2:
            # the error against the paper is mostly the model's; the discretisation's own share is
            # each run's distance from the finest dx (depth and inclination)
            inc = [r.get("extras", {}).get("surface inclination (deg) vs Table 5", (None,))[0] for r in g]
            res[f"{key}_depth_coarse_to_fine_m"] = [r["value_measured"] for r in g]
            res[f"{key}_inclination_coarse_to_fine_deg"] = inc
            res[f"{key}_depth_change_vs_finest"] = [abs(r["value_measured"] / g[-1]["value_measured"] - 1) for r in g]
    # best accuracy per second (smallest error x wall time) among the runs of one resolution
    # that differ only in chi, grouped two ways: at a fixed MLS step interval (the filter's
    # period in time then scales with chi) and at a fixed period chi x interval (~ h/c units:
    # the time step alone varies), e.g. "theta27_5_dx15 interval 100" / "... period 50"
    groups = {}
    for r in records:
        if r["knob"] in ("chi", "dx") and r["status"] == "completed" and r.get("error") is not None:
            prefix = r["case"].split("_chi")[0]
            reg = r.get("regularise_interval", 100)
            groups.setdefault(f"{prefix} interval {reg}", []).append(r)
            groups.setdefault(f"{prefix} period {r['chi'] * reg:g}", []).append(r)
    seen = set()
    for key, g in sorted(groups.items()):
        members = frozenset(r["case"] for r in g)
        if len({r.get("chi") for r in g}) < 2 or members in seen:
            continue
        seen.add(members)
        best = min(g, key=lambda r: r["error"] * r["wall_time_s"])
        res[f"{key}: best_chi_accuracy_per_second"] = best.get("chi")
        # "as accurate as the paper's chi = 0.05": each chi's error and its change against that run's
        res[f"{key}: error_by_chi"] = {str(r["chi"]): r["error"] for r in sorted(g, key=lambda r: r["chi"])}
        # against the smallest chi of the group: the paper's 0.05 where it was run
        ref = min(g, key=lambda r: r["chi"])
        if ref.get("value_measured"):
            v0, c0 = ref["value_measured"], ref["chi"]
            ch = {r["chi"]: abs(r["value_measured"] - v0) / abs(v0) for r in sorted(g, key=lambda r: r["chi"])}
            res[f"{key}: change_vs_chi{c0:g}"] = {str(c): d for c, d in ch.items()}
            # the largest (cheapest) chi whose result is within AS_ACCURATE of the smallest chi's, or
            # within the two runs' combined standard error where the value is a mean (drum depth)
            tol = {r["chi"]: max(AS_ACCURATE, ((r.get("value_se") or 0.0) + (ref.get("value_se") or 0.0)) / abs(v0))
                   for r in g}
            if any(tol[c] > AS_ACCURATE for c in ch):
                res[f"{key}: tolerance_vs_chi{c0:g}"] = {str(c): tol[c] for c in ch}
            ok = [c for c, d in ch.items() if d <= tol[c]]
            res[f"{key}: largest_chi_as_accurate_as_chi{c0:g}"] = max(ok)
    return res


def write_docs(scene, records, res, docs, quick):
    from ..analysis.plotting import pyplot, write_csv
    d = os.path.join(docs, scene)
    os.makedirs(d, exist_ok=True)
    cols = ["case", "knob", "value", "status", "ranks", "particles", "steps", "wall_time_s",
            "value_measured", "reference", "error", "finished_utc"]
    write_csv(os.path.join(d, "data.csv"), cols, [[r.get(c) for c in cols] for r in records])
    plt = pyplot()
    if plt is not None:
        _plot(plt, scene, records, res, os.path.join(d, "work_precision.png"))
    with open(os.path.join(d, "README.md"), "w") as fh:
        fh.write(_readme(scene, records, res, quick))
    with open(os.path.join(d, "records.json"), "w") as fh:   # the summary merges scenes from these
        json.dump({"records": records, "results": res}, fh, indent=1, default=str)


def _series_key(scene, case):
    """The convergence series a case belongs to: "theta27_5_dx15" -> "theta27_5", "dx0.01" -> scene."""
    return case.split("_dx")[0] if "_dx" in case else scene


def _plot(plt, scene, records, res, path):
    """Left: error against wall time, one marker per varied knob (work-precision). Right: error
    against the resolution per series, with the least-squares power law (the observed order)."""
    ok = [r for r in records if r.get("error") is not None and r["status"] == "completed"
          and r["error"] == r["error"]]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for knob, mk in zip(sorted({r["knob"] for r in ok}), "osD^v<>"):
        g = [r for r in ok if r["knob"] == knob]
        ax[0].loglog([r["wall_time_s"] for r in g], [max(r["error"], 1e-16) for r in g], mk, label=knob)
        for r in g:
            ax[0].annotate(r["case"], (r["wall_time_s"], max(r["error"], 1e-16)), fontsize=5,
                           xytext=(2, 2), textcoords="offset points")
    ax[0].set_xlabel("wall time (s), 2 ranks"); ax[0].set_ylabel("error")
    if ok:
        ax[0].legend(fontsize=7)
    ax[0].set_title("work-precision")
    series = {}
    for r in ok:
        if r["knob"] in ("dx", "dgamma"):
            series.setdefault(_series_key(scene, r["case"]), []).append(r)
    for key, g in sorted(series.items()):
        g = sorted(g, key=lambda r: r["value"])
        h = np.array([r["value"] for r in g]); e = np.array([max(r["error"], 1e-16) for r in g])
        line, = ax[1].loglog(h, e, "o-", label=key)
        o = res.get(f"{key}_observed_order")
        pos = e > 1e-15
        if o is not None and pos.sum() >= 2:
            c = np.polyfit(np.log(h[pos]), np.log(e[pos]), 1)
            hh = np.geomspace(h[pos].min(), h[pos].max(), 20)
            ax[1].loglog(hh, np.exp(np.polyval(c, np.log(hh))), "--", color=line.get_color(), lw=0.8,
                         label=f"{key}: order {o:.2f}")
    if series:
        knob = next(iter(series.values()))[0]["knob"]
        ax[1].set_xlabel(knob + (" (m)" if knob == "dx" else "")); ax[1].set_ylabel("error")
        ax[1].legend(fontsize=7); ax[1].set_title("convergence (fitted order: dashed)")
    fig.tight_layout(); fig.savefig(path, dpi=110); plt.close(fig)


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


SETUP_TEXT = {
    "incline": "Steady flow down a rough incline (paper 5.1, SPEC 6.3): a periodic H x H layer, H = 0.03 m, "
               "Table 4 sand (e0 = 0.8966), 4 layers of fixed boundary particles, from rest for 3 s; the "
               "profiles are averaged over the last 5 snapshots (0.5 s). Jobs `jobs/incline_27_5.toml`, "
               "`jobs/incline_30.toml`, `jobs/incline_26.toml` with the cases' `--set` overrides; the cases pin "
               "chi and the MLS filter interval (100 steps) so that the dx series runs at one filter period "
               "(docs/numerics.md). Wall times: theta27_5_dx15_chi0.05 and theta27_5_dx30_chi0.3 ran (before "
               "2026-12-15 02:27 UTC) while the two cores were shared with other runs, so their wall times are "
               "pessimistic: 1228 s against 763 s for the same 600 001 steps of theta27_5_dx15_chi0.05_reg1000 "
               "on the idle machine; every other case ran alone.",
    "element": "Undrained simple shear of a periodic block (paper 4.1, SPEC 6.1), imposed velocity gradient "
               "(no momentum solve), Table 1 sand at p0 = 100 kPa, L_xz = 0.01 1/s to gamma = 0.3; the full "
               "study adds the hardening e0 = 0.800 and the annular shear cell (Table 2, e0 = 0.908, "
               "j = 10 1/s, to t = 0.5 s), i.e. the rows of ../shared/REFERENCE.md.",
    "collapse": "Collapse of a granular column (paper 5.2, SPEC 6.4): a 0.2 m x 0.1 m pile against the left "
                "wall on a rough floor, collapse set (e0 = 0.870), settled for 0.1 s under a retaining wall "
                "that is then removed, run to 1 s (`jobs/collapse_coarse.toml`). Run-out: the toe's outer edge; "
                "height: the pile's top within 2 dx of the left wall.",
    "drum": "Rotating drum (paper 5.3, SPEC 6.5): R = 0.144 m, half filled, Table 4 sand, settled for 0.1 s "
            "then rotated at omega = 0.5, 1, 2 rad/s for 6 s (`jobs/drum_w*.toml`). Depth and inclination "
            "are means over the snapshots from 1 s after the first avalanche (the steady avalanching regime).",
}


def _fmt(v, digits=4):
    if v is None:
        return ""
    if isinstance(v, float):
        return "nan" if v != v else f"{v:.{digits}g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x, digits) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_fmt(x, digits)}" for k, x in v.items()) + "}"
    return str(v)


def _result_lines(scene, records, res):
    """The study's findings in words: per series the errors coarse to fine and the fitted order,
    the extrapolated values, the chi comparisons."""
    out = []
    for k, v in res.items():
        if k.endswith("_errors_coarse_to_fine"):
            key = k.removesuffix("_errors_coarse_to_fine")
            o = res.get(f"{key}_observed_order")
            if all(e is None or e != e for e in v):          # e.g. 26 deg: the model has no steady flow
                fin = [r for r in records if _series_key(scene, r["case"]) == key and r["status"] == "completed"]
                sp = {lab: x[0] for r in fin[-1:] for lab, x in r.get("extras", {}).items() if "mean speed" in lab}
                out.append(f"- {key}: no reference (the model-consistent target has no steady flow: "
                           f"B = rho g (sin theta - mu_ss cos theta) <= 0); what the run does: "
                           + ", ".join(f"{lab.removeprefix('layer ')} {_fmt(x)}" for lab, x in sorted(sp.items())))
                continue
            if scene == "drum":        # against the paper: the model's error, not a convergence order
                out.append(f"- {key}: depth error against Table 5, coarse to fine " + " / ".join(_fmt(e) for e in v))
                continue
            out.append(f"- {key}: error coarse to fine " + " / ".join(_fmt(e) for e in v)
                       + (f", observed order {o:.2f} (fitted, not asserted)" if o is not None else ""))
        elif k.endswith(": best_chi_accuracy_per_second"):
            key = k.split(": ")[0]
            errs = res.get(f"{key}: error_by_chi", {})
            out.append(f"- {key}: error by chi " + ", ".join(f"{c}: {_fmt(e)}" for c, e in errs.items())
                       + f"; best accuracy per second (smallest error x wall time) at chi = {_fmt(v)}")
        elif ": change_vs_chi" in k:
            key, c0 = k.split(": ")[0], k.split("change_vs_chi")[1]
            out.append(f"- {key}: change of the measured value against chi = {c0}: "
                       + ", ".join(f"chi {c}: {100 * d:.3g} %" for c, d in v.items())
                       + (f" (tolerance: the runs' combined standard error, " + ", ".join(
                           f"chi {c}: {100 * t:.3g} %" for c, t in res[f"{key}: tolerance_vs_chi{c0}"].items()) + ")"
                          if f"{key}: tolerance_vs_chi{c0}" in res else "")
                       + f"; the largest chi within {100 * AS_ACCURATE:g} %"
                       + (" (or that tolerance)" if f"{key}: tolerance_vs_chi{c0}" in res else "") + " of it: "
                       + _fmt(res.get(f"{key}: largest_chi_as_accurate_as_chi{c0}")))
    for k, v in res.items():
        if k.endswith("_depth_coarse_to_fine_m"):
            key = k.removesuffix("_depth_coarse_to_fine_m")
            out.append(f"- {key}: flowing depth coarse to fine " + " / ".join(_fmt(x) for x in v) + " m, inclination "
                       + " / ".join(_fmt(x) for x in res.get(f"{key}_inclination_coarse_to_fine_deg", [])) + " deg")
    if scene == "collapse" and "runout_reference" in res:
        out.append(f"- run-out: reference {_fmt(res['runout_reference'])} m ({res['runout_reference_kind']}"
                   + (f", order {res['runout_order']:.2f}" if res.get("runout_order") else "") + "); change "
                   f"between the two finest dx {100 * res.get('runout_change_two_finest', math.nan):.2f} %")
        out.append(f"- height at the wall: reference {_fmt(res.get('height_reference'))} m "
                   f"({res.get('height_reference_kind')}" + (f", order {res['height_order']:.2f}"
                                                             if res.get("height_order") else "") + ")")
    return out or ["- (no completed series)"]


def _readme(scene, records, res, quick):
    lines = [f"# Validation: {scene}", "", f"Setup: {SETUP_TEXT[scene]}", "",
             f"Metric: {METRIC_TEXT[scene]}", "",
             f"Mode: {'quick' if quick else 'full'}; reproduce with `scripts/validate {scene}"
             f"{' --quick' if quick else ''}` (2 ranks; finished cases are reused; "
             f"`--report-only` rebuilds this page from the finished runs). The cases' wall time adds up to "
             f"{sum(r.get('wall_time_s') or 0.0 for r in records):.0f} s on this machine (2 cores).", "",
             "| case | varies | value | status | particles | steps | wall (s) | measured | reference | error | finished (UTC) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        lines.append(f"| {r['case']} | {r['knob']} | {_fmt(r['value'])} | {r['status']} | {_fmt(r.get('particles'))} | "
                     f"{_fmt(r.get('steps'))} | {_fmt(r.get('wall_time_s'))} | {_fmt(r.get('value_measured'), 6)} | "
                     f"{_fmt(r.get('reference'), 6)} | {_fmt(r.get('error'))} | {r.get('finished_utc', '')} |")
    pending = [r["case"] for r in records if r["status"] == "not run"]
    if pending:
        lines += ["", f"**Incomplete study**: {len(pending)} of {len(records)} cases not run yet "
                      f"({', '.join(pending)}); `scripts/validate {scene}` runs them and keeps the rest."]
    labels = list(dict.fromkeys(k for r in records for k in r.get("extras", {})))
    if labels:
        lines += ["", "Secondary metrics, per cell: value / reference (relative error):", "",
                  "| case | " + " | ".join(labels) + " |", "|---" * (len(labels) + 1) + "|"]
        for r in records:
            if not r.get("extras"):
                continue
            cells = []
            for lab in labels:
                v, ref, err = (list(r["extras"].get(lab, (None, None, None))) + [None] * 3)[:3]
                cells.append(_fmt(v, 6) + (f" / {_fmt(ref, 6)}" if ref is not None else "")
                             + (f" ({100 * err:.2f} %)" if err is not None else ""))
            lines.append(f"| {r['case']} | " + " | ".join(cells) + " |")
    lines += ["", "Result:", ""] + _result_lines(scene, records, res)
    lines += ["", "All results (results.json):", ""] + [f"- {k}: {_fmt(v)}" for k, v in res.items()] + ["",
              "![work-precision](work_precision.png)", ""]
    return "\n".join(lines)


def study(scene, quick, root, docs, force=False, log=print, report_only=False, rerun=()):
    """Run (or reuse) a scene's cases and write its report; ``rerun``: case names to run again
    even if finished (e.g. to re-time runs that shared the cores)."""
    recs = []
    for case in C.CASES[scene](quick):
        r = run_case(scene, case, root, force or case["name"] in rerun, report_only and case["name"] not in rerun)
        log(f"  {scene}/{case['name']}: {r['status']} {r.get('message', '')} error={r.get('error')} "
            f"wall={r.get('wall_time_s', 0):.1f}s{' (reused)' if r.get('resumed') else ''}")
        recs.append(r)
    res = analyse(scene, recs)
    write_docs(scene, recs, res, docs, quick)
    return recs, res
