"""``python -m mpigran.validation [scene ...] [--quick] [--force] [--root DIR] [--docs DIR]``.

Scenes: cases.CASES (incline element collapse drum silo, the 3-D incline3d collapse3d axisymmetric
drum3d) and stability; none given: all but the 3-D ones (cases.DEFAULT_SCENES, stability)."""
import argparse
import json
import os
import time

from . import stability
from .cases import AZIMUTHAL_SPREAD, CASES, DEFAULT_SCENES, series_key
from .report import fmt as f
from .study import TOP, study


METRIC = {"incline": "surface speed (m/s); error: L2 of v_x(z) vs the model-consistent profile",
          "element": "final sigma_xz (Pa; gamma 0.3, annular: t = 0.5 s) vs the stress-point driver",
          "collapse": "final run-out (m) vs its Richardson extrapolation",
          "drum": "flowing depth (m) vs the paper's Table 5",
          "silo": "steady discharge rate (kg/m/s) vs its Richardson extrapolation over dx",
          "incline3d": "3-D: surface speed (m/s); error: L2 of v_x(z) vs the model-consistent profile (target <= 2 % at H/20)",
          "collapse3d": "3-D plane strain: final run-out (m) vs the 2-D pile at the same dx (target: within 2 %)",
          "axisymmetric": "3-D: (r_inf - r0)/r0 vs Lube et al. 2004 (a scale, not a target: 22 deg vs ~30 deg)",
          "drum3d": "3-D slice: flowing depth (m) vs the 2-D drum at the same dx (target: within its scatter)"}
# secondary metrics shown in the summary though they have no reference (else: with a reference, or times)
SUMMARY_EXTRAS = {"axisymmetric": ("h_inf / r0", AZIMUTHAL_SPREAD)}


def summary_table(results):
    """One row per scene variant (incline angle, drum omega) at its finest completed resolution,
    then that run's secondary metrics that have a reference (or are times); a scene without a
    completed case: one "not run" row."""
    rows = ["| scene | metric | reference | mpigran | error | dx / resolution | wall (s) | ranks |",
            "|---|---|---|---|---|---|---|---|"]
    for scene, (recs, res) in results.items():
        ok = [r for r in recs if r["status"] == "completed" and r["knob"] in ("dx", "dgamma", "reference row")]
        groups = {}
        for r in ok:
            key = r["case"] if r["knob"] == "reference row" else series_key(scene, r["case"])
            groups.setdefault(key, []).append(r)
        if not groups:
            rows.append(f"| {scene} | {METRIC[scene]} |  | not run |  |  |  |  |")
        for key in groups:
            fin = min(groups[key], key=lambda r: r["value"] if isinstance(r["value"], float) else 0.0)
            metric = METRIC[scene]
            ref = fin.get("reference")
            if scene == "silo":       # the dx series is D = 40 mm's; a lone point has no reference
                ref = res.get("rate_reference") if key == "D40" else None
            if scene == "collapse":
                ref = res.get("runout_reference", res.get("runout_richardson"))
                if res.get("runout_richardson") is None:
                    metric = "final run-out (m) vs the finest dx (no monotone sequence: no Richardson value)"
            tail = f" | {f(fin['value'])} | {f(fin['wall_time_s'])} | {fin['ranks']} |"
            rows.append(f"| {scene} ({fin['case']}) | {metric} | {f(ref)} | {f(fin.get('value_measured'))} | "
                        f"{f(fin.get('error'))}" + tail)
            no_primary = fin.get("error") is None or fin["error"] != fin["error"]     # e.g. 26 deg: no flow
            for lab, (v, r_, err) in fin.get("extras", {}).items():
                if r_ is not None or "time" in lab or lab in SUMMARY_EXTRAS.get(scene, ()) \
                        or (no_primary and scene not in ("collapse", "collapse3d", "drum3d")):
                    rows.append(f"| {scene} ({fin['case']}) | {lab} | {f(r_)} | {f(v)} | {f(err)}" + tail)
    return "\n".join(rows)


def scenes_3d_section():
    """The 3-D scenes (issue 17 item 5) under the summary: cases, metric, target and estimated
    wall time, from cases.py and report.py."""
    from .cases import ESTIMATE_3D_S
    from .report import TARGET_TEXT
    rows = ["## The 3-D scenes (issue 17)", "",
            "`scripts/validate incline3d collapse3d axisymmetric drum3d [--quick]`, one scene at a time (2 ranks; "
            "the cases run cheapest first and finished ones are reused). Each 3-D case of the incline, channel "
            "and drum has a 2-D run at the same dx (`2d_*`: the 3-D job's settings but for the dimension).", "",
            "| scene | cases, full study (cheapest first) | quick | metric | target | estimated wall time |",
            "|---|---|---|---|---|---|"]
    for sc, (full_s, quick_s) in ESTIMATE_3D_S.items():
        names = [", ".join(c["name"] for c in CASES[sc](q)) for q in (False, True)]
        rows.append(f"| {sc} | {names[0]} | {names[1]} | {METRIC[sc].removeprefix('3-D: ').split(' (target')[0]} | "
                    f"{TARGET_TEXT.get(sc, 'none: a scale (docs/method/scenes.md §7)')} | "
                    f"~{full_s / 3600:.1f} h (quick ~{quick_s / 60:.0f} min) |")
    return "\n".join(rows + ["", "Estimated on the two cores shared with another 2-rank job (alone: about half); "
                              "the case builders in `mpigran/validation/cases.py` give each case's estimate."])


def main(argv=None):
    ap = argparse.ArgumentParser(prog="scripts/validate")
    ap.add_argument("scenes", nargs="*", default=[])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--force", action="store_true", help="rerun cases whose results exist")
    ap.add_argument("--rerun", action="append", default=[], metavar="CASE",
                    help="run this case again even if finished (repeatable)")
    ap.add_argument("--only", action="append", default=[], metavar="CASE",
                    help="run no case but this one (repeatable); the others are reused")
    ap.add_argument("--report-only", action="store_true",
                    help="run nothing: rebuild the report from the cases finished so far")
    ap.add_argument("--reanalyse", action="store_true",
                    help="recompute the finished cases' figures from their run folders (analysis changed)")
    ap.add_argument("--root", default=None, help="run folders (default runs/validation[-quick])")
    ap.add_argument("--docs", default=None, help="report folder (default docs/validation[/quick])")
    a = ap.parse_args(argv)
    scenes = a.scenes or [*DEFAULT_SCENES, "stability"]
    root = a.root or os.path.join(TOP, "runs", "validation-quick" if a.quick else "validation")
    docs = a.docs or os.path.join(TOP, "docs", "validation", "quick" if a.quick else "")
    t0 = time.time()
    results = {}
    for sc in scenes:
        if sc == "stability":
            if not a.report_only:
                stability.run_all(root, docs)
            continue
        results[sc] = study(sc, a.quick, root, docs, force=a.force, report_only=a.report_only,
                            rerun=set(a.rerun), again=a.reanalyse, only=set(a.only))
    if results:
        # one table over every scene studied so far (scenes may be run one at a time)
        from .study import load_scene
        for sc in CASES:
            if sc not in results and load_scene(docs, sc) is not None:
                results[sc] = load_scene(docs, sc)
        results = {sc: results[sc] for sc in CASES if sc in results}
        case_time = sum(r.get("wall_time_s") or 0.0 for recs, _ in results.values() for r in recs)
        n_pending = sum(r["status"] == "not run" for recs, _ in results.values() for r in recs)
        path = os.path.join(docs, "README.md")
        with open(path, "w") as fh:
            fh.write("# mpigran validation summary\n\n" + summary_table(results) + "\n\n"
                     f"Generated by `scripts/validate {' '.join(results)}{' --quick' if a.quick else ''}` "
                     f"(scenes may be run one at a time; this table merges every scene's last study); "
                     f"the cases' run time adds up to {case_time:.0f} s on this machine (2 cores, 2 ranks; "
                     f"this invocation {time.time() - t0:.0f} s, finished cases are reused).\n"
                     "Per scene: `<scene>/README.md`, `data.csv`, `work_precision.png`; "
                     "stiff/extreme cases: `stability.md`.\n"
                     + (f"\n**Incomplete**: {n_pending} cases not run yet (see the scene READMEs).\n"
                        if n_pending else "") + "\n" + scenes_3d_section() + "\n")
        with open(os.path.join(docs, "results.json"), "w") as fh:
            json.dump({k: v[1] for k, v in results.items()}, fh, indent=1, default=str)
    print(f"scripts/validate: done in {time.time() - t0:.0f} s; report in {docs}")


if __name__ == "__main__":
    main()
