"""The validation report as text and plots: a scene's README (setup, metric, per-case and
secondary-metric tables, results in words) and its work-precision / convergence figure."""
from __future__ import annotations

import math

import numpy as np

from .cases import AS_ACCURATE, series_key


def plot(plt, scene, records, res, path):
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
            series.setdefault(series_key(scene, r["case"]), []).append(r)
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
        if scene == "silo":
            ax[0].set_title("work-precision (dx series, D = 24 mm)")
        ax[1].set_xlabel(knob + (" (m)" if knob == "dx" else "")); ax[1].set_ylabel("error")
        ax[1].legend(fontsize=7); ax[1].set_title("convergence (fitted order: dashed)")
    fig.tight_layout(); fig.savefig(path, dpi=110); plt.close(fig)


METRIC_TEXT = {
    "incline": "L2 error of the steady v_x(z) against the model-consistent analytic profile (docs/method/scenes.md §3, "
               "mu_ss of the stationary state, the run's settled height and mean density), normalised by "
               "its surface speed. The paper's tan 25 deg target is reported beside it in each run's summary.",
    "element": "Relative error of the SPH block's sigma_xz at gamma = 0.3 (e0 = 0.890, Table 1, "
               "p0 = 100 kPa) against the stress-point driver (Radau, rtol 1e-9), which reproduces "
               "the reference 3.354 kPa (docs/constitutive.md, Validation); resolution = strain increment "
               "per step (dgamma_max).",
    "collapse": "Final run-out against its Richardson extrapolation from the three finest dx.",
    "drum": "Flowing depth (speed in the rotating frame below 10 % of its surface value, along the "
            "surface normal through the centre) against the paper's Table 5.",
    "silo": "Steady discharge rate W (kg/m/s: the slope of the discharged mass between 10 % and 60 % of the "
            "fill out) against its Richardson extrapolation over dx at D = 24 mm; over the orifice widths, "
            "the Beverloo fit W = C rho_b sqrt(g) (D - k)^n (n free, and n = 3/2).",
}


SETUP_TEXT = {
    "incline": "Steady flow down a rough incline (paper 5.1, docs/method/scenes.md §3): a periodic H x H layer, H = 0.03 m, "
               "Table 4 sand (e0 = 0.8966), 4 layers of fixed boundary particles, from rest for 3 s; the "
               "profiles are averaged over the last 5 snapshots (0.5 s). Jobs `jobs/incline_27_5.toml`, "
               "`jobs/incline_30.toml`, `jobs/incline_26.toml` as committed (chi = 1, the rest-state keys of "
               "docs/rest_state.md, no MLS filter) with the cases' `--set` overrides: the chi cases change chi "
               "alone, the regularise cases switch the MLS filter on. Wall times of cases that ran while other work "
               "shared the two cores are pessimistic; records.json gives each case's finish time (finished_utc).",
    "element": "Undrained simple shear of a periodic block (paper 4.1, docs/method/scenes.md §1), imposed velocity gradient "
               "(no momentum solve), Table 1 sand at p0 = 100 kPa, L_xz = 0.01 1/s to gamma = 0.3; the full "
               "study adds the hardening e0 = 0.800 and the annular shear cell (Table 2, e0 = 0.908, "
               "j = 10 1/s, to t = 0.5 s), i.e. the reference rows of docs/constitutive.md (Validation).",
    "collapse": "Collapse of a granular column (paper 5.2, docs/method/scenes.md §4): a 0.2 m x 0.1 m pile against the left "
                "wall on a rough floor, collapse set (e0 = 0.870), settled for 0.1 s under a retaining wall "
                "that is then removed, run to 1 s (`jobs/collapse_coarse.toml` as committed: chi = 0.5, the "
                "rest-state keys of docs/rest_state.md, no MLS filter; the chi cases change chi alone). "
                "Run-out: the toe's outer edge; height: the pile's top within 2 dx of the left wall.",
    "silo": "2-D flat-bottomed silo (docs/method/scenes.md §10, issue 18): 0.16 m wide, filled 0.16 m high with the "
            "collapse set (e0 = 0.870, the rest-state keys), walls from polygons, a plug in the orifice removed at t = 0, "
            "particles leave 8 cm below the floor (`jobs/silo/silo2d_D*.toml`, `jobs/silo2d.toml` = D 24 mm; written "
            "by `scripts/make_silo_jobs.py`); the wide (0.24 m) and tall (0.32 m fill) checks and a hopper "
            "(30 deg from the vertical). Discharge W(t): `discharge_D24.png`; the fit: `beverloo.png`.",
    "drum": "Rotating drum (paper 5.3, docs/method/scenes.md §5): R = 0.144 m, half filled, Table 4 sand, settled for 0.1 s "
            "then rotated at omega = 0.5, 1, 2 rad/s (ramped over 0.5 s) for 6 s (`jobs/drum_w*.toml`). Depth and inclination "
            "are means over the snapshots from 1 s after the first avalanche (the steady avalanching regime).",
}


def fmt(v, digits=4):
    if v is None:
        return ""
    if isinstance(v, float):
        return "nan" if v != v else f"{v:.{digits}g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(fmt(x, digits) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {fmt(x, digits)}" for k, x in v.items()) + "}"
    return str(v)


def _result_lines(scene, records, res):
    """The study's findings in words: per series the errors coarse to fine and the fitted order,
    the extrapolated values, the chi comparisons."""
    out = []
    for k, v in res.items():
        if k.endswith("_errors_coarse_to_fine"):
            key = k.removesuffix("_errors_coarse_to_fine")
            o = res.get(f"{key}_observed_order")
            if all(e is None or e != e for e in v) and scene == "silo":
                continue                                      # a lone dx point (the committed silo job)
            if all(e is None or e != e for e in v):          # e.g. 26 deg: the model has no steady flow
                fin = [r for r in records if series_key(scene, r["case"]) == key and r["status"] == "completed"]
                sp = {lab: x[0] for r in fin[-1:] for lab, x in r.get("extras", {}).items() if "mean speed" in lab}
                out.append(f"- {key}: no reference (the model-consistent target has no steady flow: "
                           f"B = rho g (sin theta - mu_ss cos theta) <= 0); what the run does: "
                           + ", ".join(f"{lab.removeprefix('layer ')} {fmt(x)}" for lab, x in sorted(sp.items())))
                continue
            if scene == "drum":        # against the paper: the model's error, not a convergence order
                out.append(f"- {key}: depth error against Table 5, coarse to fine " + " / ".join(fmt(e) for e in v))
                continue
            out.append(f"- {key}: error coarse to fine " + " / ".join(fmt(e) for e in v)
                       + (f", observed order {o:.2f} (fitted, not asserted)" if o is not None else ""))
        elif k.endswith(": best_chi_accuracy_per_second"):
            key = k.split(": ")[0]
            errs = res.get(f"{key}: error_by_chi", {})
            out.append(f"- {key}: error by chi " + ", ".join(f"{c}: {fmt(e)}" for c, e in errs.items())
                       + f"; best accuracy per second (smallest error x wall time) at chi = {fmt(v)}")
        elif ": change_vs_chi" in k:
            key, c0 = k.split(": ")[0], k.split("change_vs_chi")[1]
            out.append(f"- {key}: change of the measured value against chi = {c0}: "
                       + ", ".join(f"chi {c}: {100 * d:.3g} %" for c, d in v.items())
                       + (f" (tolerance: the runs' combined standard error, " + ", ".join(
                           f"chi {c}: {100 * t:.3g} %" for c, t in res[f"{key}: tolerance_vs_chi{c0}"].items()) + ")"
                          if f"{key}: tolerance_vs_chi{c0}" in res else "")
                       + f"; the largest chi within {100 * AS_ACCURATE:g} %"
                       + (" (or that tolerance)" if f"{key}: tolerance_vs_chi{c0}" in res else "") + " of it: "
                       + fmt(res.get(f"{key}: largest_chi_as_accurate_as_chi{c0}")))
    for k, v in res.items():
        if k.endswith("_depth_coarse_to_fine_m"):
            key = k.removesuffix("_depth_coarse_to_fine_m")
            out.append(f"- {key}: flowing depth coarse to fine " + " / ".join(fmt(x) for x in v) + " m, inclination "
                       + " / ".join(fmt(x) for x in res.get(f"{key}_inclination_coarse_to_fine_deg", [])) + " deg")
    if scene == "silo":
        if "rate_reference" in res:
            out.append(f"- discharge rate: reference {fmt(res['rate_reference'])} kg/m/s ({res['rate_reference_kind']}"
                       + (f", order {res['rate_order']:.2f}" if res.get("rate_order") else "") + ")")
        for tag, n0 in (("beverloo", "3/2"), ("beverloo_3d", "5/2")):
            bv = res.get(tag, {})
            for key, what in (("n_free", "exponent free"), ("n_fixed", f"exponent {n0}")):
                f_ = bv.get(key, {})
                if "C" in f_:
                    out.append(f"- Beverloo fit, {'3-D' if tag.endswith('3d') else '2-D'} ({what}, {bv['points']} widths): "
                               f"n = {f_['n']:.3g}, C = {f_['C']:.3g}, "
                               f"k = {1e3 * f_['k_m']:.3g} mm = {f_['k_over_dx']:.3g} dx = {f_['k_over_h']:.3g} h; "
                               f"largest residual {100 * f_['max_rel_residual']:.2g} %")
        for k_, v in res.items():
            if k_.endswith("_rate_change_vs_D24"):
                out.append(f"- {k_.removesuffix('_rate_change_vs_D24')}: rate {100 * v:+.2f} % against the 0.16 m "
                           f"silo filled 0.16 m (D = 24 mm)")
    if scene == "collapse" and "runout_reference" in res:
        out.append(f"- run-out: reference {fmt(res['runout_reference'])} m ({res['runout_reference_kind']}"
                   + (f", order {res['runout_order']:.2f}" if res.get("runout_order") else "") + "); change "
                   f"between the two finest dx {100 * res.get('runout_change_two_finest', math.nan):.2f} %")
        out.append(f"- height at the wall: reference {fmt(res.get('height_reference'))} m "
                   f"({res.get('height_reference_kind')}" + (f", order {res['height_order']:.2f}"
                                                             if res.get("height_order") else "") + ")")
    return out or ["- (no completed series)"]


def readme(scene, records, res, quick, picture=None):
    lines = [f"# Validation: {scene}", "", f"Setup: {SETUP_TEXT[scene]}", "",
             f"Metric: {METRIC_TEXT[scene]}", "",
             f"Mode: {'quick' if quick else 'full'}; reproduce with `scripts/validate {scene}"
             f"{' --quick' if quick else ''}` (2 ranks; finished cases are reused; "
             f"`--report-only` rebuilds this page from the finished runs, `--only CASE` runs that case alone; "
             f"a case marked (kept) is the last report's record, its run folder is not on this machine). "
             f"The cases' wall time adds up to "
             f"{sum(r.get('wall_time_s') or 0.0 for r in records):.0f} s on this machine (2 cores).", "",
             "| case | varies | value | status | particles | steps | wall (s) | measured | reference | error | finished (UTC) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        lines.append(f"| {r['case']} | {r['knob']} | {fmt(r['value'])} | {r['status']}{' (kept)' if r.get('kept') else ''} | {fmt(r.get('particles'))} | "
                     f"{fmt(r.get('steps'))} | {fmt(r.get('wall_time_s'))} | {fmt(r.get('value_measured'), 6)} | "
                     f"{fmt(r.get('reference'), 6)} | {fmt(r.get('error'))} | {r.get('finished_utc', '')} |")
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
                cells.append(fmt(v, 6) + (f" / {fmt(ref, 6)}" if ref is not None else "")
                             + (f" ({100 * err:.2f} %)" if err is not None else ""))
            lines.append(f"| {r['case']} | " + " | ".join(cells) + " |")
    lines += ["", "Result:", ""] + _result_lines(scene, records, res)
    lines += ["", "All results (results.json):", ""] + [f"- {k}: {fmt(v)}" for k, v in res.items()] + ["",
              "![work-precision](work_precision.png)", ""]
    if picture:               # validation/pictures.py: the finest case's particles
        lines += [f"Particles of the finest case, {picture['case']}, at t = {picture['t']:.4g} s, coloured by "
                  f"{picture['field']} (`mpigran plot`):", "", f"![particles: {picture['case']}]({picture['file']})", ""]
    return "\n".join(lines)
