"""The validation report as text and plots: a scene's README (setup, metric, per-case and
secondary-metric tables, results in words) and its work-precision / convergence figure."""
from __future__ import annotations

import math

import numpy as np

from .cases import AS_ACCURATE, CHANNEL_RUNOUT_TARGET, INCLINE3D_L2_TARGET, REF2D, series_key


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
        if r["knob"] in ("dx", "dgamma", REF2D):          # a 3-D scene's 2-D runs: their own line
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
    "incline3d": f"As the 2-D incline: the L2 error of the steady v_x(z) (every y at once) against the "
                 f"model-consistent profile, normalised by its surface speed; target (issue 17): "
                 f"<= {100 * INCLINE3D_L2_TARGET:g} % at H/20. The 2-D layer at the same dx is each 3-D run's "
                 f"reference (surface speed, L2).",
    "collapse3d": f"Final run-out of the plane-strain channel against the 2-D pile's at the same dx; target "
                  f"(issue 17): within {100 * CHANNEL_RUNOUT_TARGET:g} %. Also the 3-D and 2-D series' "
                  f"Richardson values (from the three dx) and the height at the wall and time to rest "
                  f"against the 2-D run.",
    "axisymmetric": "(r_inf - r0)/r0 (r: the largest radius of the deposit + dx/2) against Lube et al. 2004's "
                    "law, 1.24 a for a < 1.7, 1.6 a^1/2 above: a scale, not a target (their materials ~30 deg, "
                    "the collapse set 22 deg: it runs further, docs/method/scenes.md §7). Also h_inf/r0, "
                    "h_inf/h0, the run-out's azimuthal spread over 8 sectors and the time to rest.",
    "drum3d": "Flowing depth of the 3-D slice against the 2-D drum's at the same dx (the error column), "
              "and the inclination; target (issue 17): within the 2-D run's scatter, |3-D - 2-D| <= its "
              "std over the steady snapshots (flowing_depth_std, inclination_std).",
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
    "silo": "2-D flat-bottomed silo (docs/method/scenes.md §10, issue 18): 0.16 m wide (D = 48 mm: 0.168 m, the "
            "width rule W >= 2.5 D and >= D + 30 dx), filled 0.12 m high (D >= 32 mm: 0.2 m, so the level stays "
            "above 2.5 D) with the collapse set (e0 = 0.870, the rest-state keys), walls from polygons, a plug in the "
            "orifice removed at t = 0, particles leave 8 cm below the floor (`jobs/silo/silo2d_D*.toml`, "
            "`jobs/silo2d.toml` = D 24 mm; written by `scripts/make_silo_jobs.py`); the wide (0.24 m) and tall "
            "(0.24 m fill) checks at D = 24 mm and a hopper (30 deg from the vertical). 3-D: a quarter of a silo of "
            "radius 0.1 m between two free-slip symmetry planes, filled 0.15 m, dx 5 mm, the rate over 0.25-0.75 s "
            "(`jobs/silo/silo3d_q_D*.toml`). Discharge W(t): `discharge_D24.png`; the fit: `beverloo.png`.",
    "drum": "Rotating drum (paper 5.3, docs/method/scenes.md §5): R = 0.144 m, half filled, Table 4 sand, settled for 0.1 s "
            "then rotated at omega = 0.5, 1, 2 rad/s (ramped over 0.5 s) for 6 s (`jobs/drum_w*.toml`). Depth and inclination "
            "are means over the snapshots from 1 s after the first avalanche (the steady avalanching regime).",
    "incline3d": "The incline in 3-D (docs/method/scenes.md §9): the layer of `jobs/incline3d_27_5.toml`, H = 0.03 m, "
                 "27.5 deg, periodic along the slope and across it (span 8 dx, the shortest the halo allows), "
                 "`wall_shear = \"none\"` as committed, from rest for 3 s at H/10, H/15, H/20, profiles averaged "
                 "over the last 5 snapshots; each dx also the 2-D layer (`jobs/incline_27_5.toml` with the 3-D job's "
                 "`wall_shear`: the 2-D jobs keep \"gravity\"), the same plane-strain problem. Quick: H/10 to 0.5 s "
                 "(the flow starting, not steady).",
    "collapse3d": "The paper's pile in a 3-D channel (docs/method/scenes.md §4, §9; `jobs/collapse3d_channel.toml`), "
                  "periodic across (plane strain) at the shortest periodic width 8 dx (the committed 0.052 m is no "
                  "whole number of dx at every dx; the width changes the cost, not the plane-strain run), dx 10, 5, "
                  "4 mm (8 and 6 mm are no whole number of dx in the 0.1 m pile), to 1 s; each dx also the 2-D pile "
                  "(`jobs/collapse_coarse.toml`, the collapse study's case). Quick: 10 mm to 0.1 s (mid-collapse: "
                  "plane strain is the 2-D state at every instant).",
    "axisymmetric": "Axisymmetric column collapse (docs/method/scenes.md §7): r0 = 0.05 m columns of the collapse set "
                    "(phi = 22 deg) released by lifting their cylinder, a = h0/r0 = 0.5, 1, 2 "
                    "(`jobs/collapse3d_axisymmetric_a0_5.toml`, `collapse3d_axisymmetric.toml`, "
                    "`collapse3d_axisymmetric_a2.toml` at dx 5 mm, to 1 s) and a = 1 at dx 10 and 6.25 mm. Quick: "
                    "`jobs/collapse3d_axisymmetric_quick.toml` (dx 10 mm, h/dx 1.3, to 0.2 s: spreading, not at rest).",
    "drum3d": "Rotating drum slice (docs/method/scenes.md §5, §9; `jobs/drum3d_w1.toml`): the 2-D drum (R = 0.144 m, "
              "half filled, omega = 1 rad/s ramped over 0.5 s) repeated along its axis over 8 dx, periodic, at dx 12, "
              "8, 6 mm to 6 s as the 2-D drum study; each dx also the 2-D drum (`jobs/drum_w1.toml`, the drum "
              "study's case). Quick: 12 mm to 1.2 s (no avalanche yet: a pipeline check, not a depth).",
}


# scenes whose primary error is against another model or run (the paper's table, the 2-D run,
# an experimental law): its change over dx is reported, no convergence order
VERSUS = {"drum": "depth error against Table 5",
          "collapse3d": "run-out difference from the 2-D pile at the same dx",
          "drum3d": "depth difference from the 2-D drum at the same dx",
          "axisymmetric": "(r_inf - r0)/r0 against Lube et al. 2004 (a scale)"}
TARGET_TEXT = {"incline3d": f"L2 <= {100 * INCLINE3D_L2_TARGET:g} % at H/20",
               "collapse3d": f"run-out within {100 * CHANNEL_RUNOUT_TARGET:g} % of the 2-D pile at every dx",
               "drum3d": "depth and inclination within the 2-D run's scatter at every dx"}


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
            if all(e is None or e != e for e in v) and scene not in ("incline", "incline3d"):
                continue               # a lone silo dx point; a 3-D scene's 2-D runs or 3-D runs without them
            if all(e is None or e != e for e in v):          # e.g. 26 deg: the model has no steady flow
                fin = [r for r in records if series_key(scene, r["case"]) == key and r["status"] == "completed"]
                sp = {lab: x[0] for r in fin[-1:] for lab, x in r.get("extras", {}).items() if "mean speed" in lab}
                out.append(f"- {key}: no reference (the model-consistent target has no steady flow: "
                           f"B = rho g (sin theta - mu_ss cos theta) <= 0); what the run does: "
                           + ", ".join(f"{lab.removeprefix('layer ')} {fmt(x)}" for lab, x in sorted(sp.items())))
                continue
            if scene in VERSUS:        # against another model or run: not a convergence order
                out.append(f"- {key}: {VERSUS[scene]}, coarse to fine " + " / ".join(fmt(e) for e in v))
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
                           f"silo filled 0.12 m (D = 24 mm)")
    if scene == "collapse3d":
        for tag, what in (("3d", "3-D channel"), ("2d", "2-D pile")):
            if f"runout_order_{tag}" in res:
                out.append(f"- {what}: run-out Richardson value {fmt(res[f'runout_richardson_{tag}'])} m"
                           + (f", order {res[f'runout_order_{tag}']:.2f}" if res[f"runout_order_{tag}"] else
                              " (no monotone sequence)"))
        if res.get("runout_richardson_3d_vs_2d") is not None:
            out.append(f"- the two Richardson values differ by {100 * res['runout_richardson_3d_vs_2d']:.2f} %")
    if scene == "axisymmetric":
        for r in records:
            if r["status"] == "completed" and r.get("value_measured") is not None:
                ex = r.get("extras", {})
                out.append(f"- {r['case']}: (r_inf - r0)/r0 = {fmt(r['value_measured'])} against Lube et al. 2004's "
                           f"{fmt(r['reference'])} ({100 * (r['value_measured'] / r['reference'] - 1):+.1f} %), "
                           f"h_inf/r0 {fmt(ex.get('h_inf / r0', (None,))[0])}, azimuthal spread "
                           f"{fmt(next((x[0] for k, x in ex.items() if 'azimuthal' in k), None))}")
        for k, v in res.items():
            if k.endswith("_runout_ratio_richardson"):
                out.append(f"- {k.removesuffix('_runout_ratio_richardson')}: Richardson value of (r_inf - r0)/r0 over dx "
                           f"{fmt(v)}")
    if scene in ("incline3d", "collapse3d", "drum3d"):
        met, on = res.get("target_met"), ", ".join(res.get("target_cases", []))
        out.append(f"- issue 17's target ({TARGET_TEXT[scene]}): "
                   + ("not checked yet (no finished run it applies to)" if met is None
                      else f"met by {on}" if met else f"**not met** (checked on {on})"))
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
