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
from . import report
from .cases import AS_ACCURATE, TOP, series_key


def reanalyse(case, out):
    """Recompute a finished run's "measured" figures with today's analysis code (the scene's
    post-processing reads only the run folder) and write them into its summary.json."""
    from ..jobfile.load import load_job
    from ..scenes import setup_scene
    summ = os.path.join(out, "summary.json")
    job = load_job(os.path.join(TOP, case["job"]), [*case["sets"], f"output.path={out}"])
    post = setup_scene(job).postprocess
    if post is None:
        return
    with open(summ) as fh:
        s = json.load(fh)
    s["measured"] = post(out, job)
    with open(summ, "w") as fh:
        json.dump(s, fh, indent=2, default=float)


def run_case(scene, case, root, force=False, report_only=False, again=False):
    """Run one case unless its results exist with the same settings; returns the record.

    ``report_only``: never run; a case without results is recorded as "not run".
    ``again``: a reused case's figures are recomputed from its run folder first (reanalyse).
    """
    out = os.path.join(root, scene, case["name"])
    spec_file = os.path.join(out, "case.json")
    summ = os.path.join(out, "summary.json")
    stored = _stored_digest(out)
    if not force and os.path.exists(summ) and os.path.exists(spec_file) and stored in (None, job_digest(case)):
        with open(spec_file) as fh:
            if json.load(fh) == case:
                if again:
                    reanalyse(case, out)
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
    with open(os.path.join(out, DIGEST), "w") as fh:
        fh.write(job_digest(case) + "\n")
    return _record(scene, case, summ)


DIGEST = "job.sha256"       # in a case's run folder: the digest of the job file it ran


def job_digest(case):
    """sha256 of the case's job file as it is now (not of the files it names: meshes, polygons).
    A run or a kept record made from other job contents is not reused (a job edited since)."""
    import hashlib
    with open(os.path.join(TOP, case["job"]), "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def _stored_digest(out):
    path = os.path.join(out, DIGEST)
    if not os.path.exists(path):
        return None                   # a run folder older than the digest: taken as it is
    with open(path) as fh:
        return fh.read().strip()


def _record(scene, case, summ, resumed=False):
    with open(summ) as fh:
        s = json.load(fh)
    # "completed: <why>" (a stop rule ended the run, e.g. a silo emptied far enough) is completed
    status = "completed" if s["status"].startswith("completed") else s["status"]
    rec = {"case": case["name"], "knob": case["knob"], "value": case["value"], "status": status,
           "stop": s["status"].partition(": ")[2] or None,
           "ranks": s["ranks"], "particles": s["particles"], "steps": s["steps"],
           "wall_time_s": s["wall_time_s"], "resumed": resumed,
           # when it ran: wall times of runs that shared the cores are not comparable
           "finished_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime(os.path.getmtime(summ))),
           "job_sha256": _stored_digest(os.path.dirname(summ))}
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
    if scene == "silo":
        _silo(records, dx, res)
    if scene in C.VS_2D:
        _against_2d(scene, records, res)
    if scene == "collapse3d":
        _collapse3d(records, res)
    if scene == "axisymmetric":
        _axisymmetric(records, res)
    groups = {}
    for r in dx + [r for r in records if r["knob"] == C.REF2D and r["status"] == "completed"]:
        groups.setdefault(series_key(scene, r["case"]), []).append(r)   # one series per scene variant
    for key, g in groups.items():
        g = sorted(g, key=lambda r: -r["value"])
        errs = [r["error"] for r in g]
        res[f"{key}_errors_coarse_to_fine"] = errs
        res[f"{key}_observed_order"] = observed_order([r["value"] for r in g], errs)
        if scene in ("drum", "drum3d") and len(g) >= 2 and all(r["value_measured"] is not None for r in g):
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


def _against_2d(scene, records, res):
    """Each completed 3-D case (knob dx) against its 2-D reference run (cases.ref2d_name): the
    figures of cases.VS_2D as secondary metrics; the channel's run-out and the drum's depth also
    as the case's primary error (issue 17: within 2 %; within the 2-D run's scatter), the
    incline's primary error staying its own L2 (issue 17: <= 2 % at H/20). ``target_met``: every
    case the target could be checked on so far meets it (None: none yet; ``target_cases``: which)."""
    done = {r["case"]: r for r in records if r["status"] == "completed"}
    verdicts = {}
    for r in records:
        if r["knob"] != "dx" or r["status"] != "completed":
            continue
        r2 = done.get(C.ref2d_name(r["case"]))
        m3, m2 = r.get("measured", {}), (r2 or {}).get("measured", {})
        ex = r.setdefault("extras", {})
        for lab, (key, relative, replaces) in C.VS_2D[scene].items():
            ex.pop(replaces, None)
            ex[lab] = (m3.get(key), m2.get(key), C._rel(m3.get(key), m2.get(key)) if relative else None)
        if r2 is None:
            continue
        if scene in ("collapse3d", "drum3d"):
            r["reference"], r["error"] = r2["value_measured"], C._rel(r["value_measured"], r2["value_measured"])
        if scene == "collapse3d" and r["error"] is not None:
            verdicts[r["case"]] = r["error"] <= C.CHANNEL_RUNOUT_TARGET
        if scene == "drum3d":
            # the target: the 2-D run's own scatter over its steady snapshots (its std)
            for what, key, std in (("depth", "flowing_depth_m", "flowing_depth_std"),
                                   ("inclination", "inclination_deg", "inclination_std")):
                v3, v2, sd = m3.get(key), m2.get(key), m2.get(std)
                q = abs(v3 - v2) / sd if None not in (v3, v2, sd) and sd > 0 else None
                ex[f"|{what} 3-D - 2-D| / the 2-D run's scatter (std)"] = (q, 1.0, None)
                if q is not None:
                    verdicts[r["case"]] = verdicts.get(r["case"], True) and q <= 1.0
    if scene == "incline3d":
        # the target is at the committed job's dx (H/20)
        dx_job = C.job_file(C.INCLINE3D_JOB)["scene"]["dx"]
        verdicts = {r["case"]: r["error"] <= C.INCLINE3D_L2_TARGET for r in records
                    if r["knob"] == "dx" and r["status"] == "completed" and r.get("error") is not None
                    and math.isclose(r["value"], dx_job)}
    res["target_met"] = all(verdicts.values()) if verdicts else None
    res["target_cases"] = sorted(verdicts)


def _collapse3d(records, res):
    """The channel: the Richardson value of the 3-D and of the 2-D run-out over dx (as the
    collapse study's, from the three finest), their difference, each 3-D run against its own."""
    for tag, knob in (("3d", "dx"), ("2d", C.REF2D)):
        g = [r for r in records if r["knob"] == knob and r["status"] == "completed" and r.get("value_measured")]
        if len(g) < 3:
            continue
        f_inf, p = richardson([r["value"] for r in g], [r["value_measured"] for r in g])
        res[f"runout_richardson_{tag}"], res[f"runout_order_{tag}"] = (f_inf if p is not None else None), p
        if tag == "3d" and p is not None:
            for r in g:
                r["extras"]["final run-out (m) vs the 3-D Richardson value"] = (
                    r["value_measured"], f_inf, C._rel(r["value_measured"], f_inf))
    if res.get("runout_richardson_3d") and res.get("runout_richardson_2d"):
        res["runout_richardson_3d_vs_2d"] = C._rel(res["runout_richardson_3d"], res["runout_richardson_2d"])


def _axisymmetric(records, res):
    """(r_inf - r0)/r0 per aspect ratio at its finest dx against Lube et al. 2004, and the a = 1
    dx series' Richardson value of it (from its three finest runs)."""
    series = {}
    for r in records:
        if r["knob"] == "dx" and r["status"] == "completed" and r.get("value_measured") is not None:
            series.setdefault(series_key("axisymmetric", r["case"]), []).append(r)
    for key, g in sorted(series.items()):
        fin = min(g, key=lambda r: r["value"])
        res[f"{key}_runout_ratio"], res[f"{key}_lube_2004"] = fin["value_measured"], fin["reference"]
        if len(g) >= 3:
            f_inf, p = richardson([r["value"] for r in g], [r["value_measured"] for r in g])
            res[f"{key}_runout_ratio_richardson"], res[f"{key}_runout_ratio_order"] = (f_inf if p is not None else None), p
        if len(g) >= 2:
            two = sorted(g, key=lambda r: r["value"])[:2]
            res[f"{key}_runout_ratio_change_two_finest"] = C._rel(two[1]["value_measured"], two[0]["value_measured"])


def _silo(records, dx, res):
    """The silo: the rate's Richardson value over dx (errors against it), the Beverloo fit over
    the orifice series at dx 4 mm, and the wide / tall checks against the D = 24 mm run."""
    from . import beverloo
    # the dx series: D = 40 mm at 5 / 4 / 3 mm ("D40" is its 4 mm point)
    dx = [r for r in records if r["status"] == "completed" and r.get("value_measured")
          and (r["case"].startswith("D40_dx") or r["case"] == "D40")]
    for r in dx:
        if r["case"] == "D40":
            r["dx"] = 0.004
    if len(dx) >= 2:
        h = [r.get("dx", r["value"]) for r in dx]
        f_inf, p = richardson(h, [r["value_measured"] for r in dx])
        kind = ("Richardson" if p is not None else
                "finest dx (two points: no Richardson value)" if len(dx) < 3 else "finest dx (non-monotone)")
        res.update(rate_richardson=f_inf if p is not None else None, rate_order=p, rate_reference=f_inf,
                   rate_reference_kind=kind)
        for r in dx:
            r["error"] = abs(r["value_measured"] - f_inf) / f_inf
        res["rate_dx_series"] = {f"{r.get('dx', r['value']):g}": r["value_measured"] for r in dx}
    base = next((r for r in records if r["case"] == "D24_dx0.004" and r["status"] == "completed"), None)
    pts = [r for r in records if r["knob"] == "orifice" and r["status"] == "completed"] + ([base] if base else [])
    pts = [r for r in pts if r.get("value_measured")]
    if len(pts) >= 3:
        D = [r["extras"]["orifice width D (m)"][0] or r["value"] for r in pts]
        W = [r["value_measured"] for r in pts]
        rho_b = 1095.0 / 1.87
        res["beverloo"] = beverloo.fit(D, W, rho_b)
        res["beverloo"]["D_m"], res["beverloo"]["W"] = D, W
        for key in ("n_free", "n_fixed"):
            f = res["beverloo"].get(key, {})
            if "k_m" in f:
                f["k_over_dx"], f["k_over_h"] = f["k_m"] / 0.004, f["k_m"] / 0.008
    pts3 = [r for r in records if r["knob"] == "orifice 3-D" and r["status"] == "completed" and r.get("value_measured")]
    if len(pts3) >= 3:
        D = [r["extras"]["orifice width D (m)"][0] or r["value"] for r in pts3]
        W = [r["value_measured"] for r in pts3]
        res["beverloo_3d"] = beverloo.fit(D, W, 1095.0 / 1.87, dim=3)
        res["beverloo_3d"]["D_m"], res["beverloo_3d"]["W"] = D, W
        for key in ("n_free", "n_fixed"):
            f = res["beverloo_3d"].get(key, {})
            if "k_m" in f:
                f["k_over_dx"], f["k_over_h"] = f["k_m"] / 0.005, f["k_m"] / 0.010
    if base:
        for r in records:
            if r["knob"] == "check" and r.get("value_measured"):
                res[f"{r['case']}_rate_change_vs_D24"] = r["value_measured"] / base["value_measured"] - 1


def write_docs(scene, records, res, docs, quick, root=None):
    from ..analysis.plotting import pyplot, write_csv
    d = os.path.join(docs, scene)
    os.makedirs(d, exist_ok=True)
    cols = ["case", "knob", "value", "status", "ranks", "particles", "steps", "wall_time_s",
            "value_measured", "reference", "error", "finished_utc"]
    write_csv(os.path.join(d, "data.csv"), cols, [[r.get(c) for c in cols] for r in records])
    plt = pyplot()
    if plt is not None:
        report.plot(plt, scene, records, res, os.path.join(d, "work_precision.png"))
    if scene == "silo" and plt is not None and "beverloo" in res:
        from . import beverloo
        bv = res["beverloo"]
        beverloo.plot(plt, bv["D_m"], bv["W"], bv, 1095.0 / 1.87, os.path.join(d, "beverloo.png"))
    if scene == "silo" and plt is not None and "beverloo_3d" in res:
        from . import beverloo
        bv = res["beverloo_3d"]
        beverloo.plot(plt, bv["D_m"], bv["W"], bv, 1095.0 / 1.87, os.path.join(d, "beverloo_3d.png"), dim=3)
    if scene == "silo" and root:        # W(t) of the job as committed (D = 24 mm, dx 4 mm)
        src = os.path.join(root, scene, "D24_dx0.004", "discharge.png")
        if os.path.exists(src):
            shutil.copyfile(src, os.path.join(d, "discharge_D24.png"))
    from .pictures import scene_picture
    with open(os.path.join(d, "README.md"), "w") as fh:
        fh.write(report.readme(scene, records, res, quick, scene_picture(scene, records, root, d)))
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


def _kept(previous, case):
    """The last report's record of ``case`` if it finished with the same settings and the same
    job file contents (records of older reports carry no spec or digest: matched by name and
    spec), else None."""
    for r in previous:
        if r.get("case") == case["name"] and r.get("status") == "completed" \
                and r.get("spec", case) == case and r.get("job_sha256") in (None, job_digest(case)):
            return dict(r, kept=True, resumed=True)
    return None


def study(scene, quick, root, docs, force=False, log=print, report_only=False, rerun=(), again=False,
          only=()):
    """Run (or reuse) a scene's cases and write its report; ``rerun``: case names to run again
    even if finished (e.g. to re-time runs that shared the cores); ``again``: recompute the
    reused cases' figures from their run folders (the analysis changed, the runs did not);
    ``only``: run no case but these (the others are reused).

    A case that is not run and has no run folder under ``root`` (another machine's study, a
    cleaned run tree) keeps the record of the last report in ``docs`` if that one finished with
    the same settings, so a study can be completed case by case."""
    recs = []
    previous = (load_scene(docs, scene) or ([], {}))[0]
    for case in C.CASES[scene](quick):
        skip = report_only or bool(only) and case["name"] not in only
        r = run_case(scene, case, root, force or case["name"] in rerun, skip and case["name"] not in rerun,
                     again=again)
        if r["status"] == "not run":
            r = _kept(previous, case) or r
        else:
            r["spec"] = case
        log(f"  {scene}/{case['name']}: {r['status']} {r.get('message', '')} error={r.get('error')} "
            f"wall={r.get('wall_time_s', 0):.1f}s"
            f"{' (kept from the last report)' if r.get('kept') else ' (reused)' if r.get('resumed') else ''}")
        recs.append(r)
    res = analyse(scene, recs)
    write_docs(scene, recs, res, docs, quick, root)
    return recs, res
