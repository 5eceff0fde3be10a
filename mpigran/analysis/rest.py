"""Is a body that should be at rest at rest? Figures of docs/rest_state.md from the snapshots.

Per snapshot of the granular particles: median speed, median and smallest void
ratio, the number at the e_min cap. ``rest_figures`` condenses them from a time
``t_from`` on: the median void ratio's drift per second (least squares), its
change, the smallest void ratio, and the median speed and cap count at the end.
"""
from __future__ import annotations

import numpy as np


def rest_series(run, mat):
    """[snapshot] arrays t, v_median, e_median, e_min, n_cap of the granular particles."""
    rows = []
    for i in range(len(run)):
        s = run.read(i, ["kind", "v", "rho"])
        g = s["kind"] == 0
        v = s["v"][g]
        e = mat["rho_s"] / s["rho"][g] - 1.0
        sp = np.sqrt((v * v).sum(axis=1))
        # the cap holds rho at rho_s / (1 + e_min) exactly: compare with a round-off margin
        rows.append((run.times[i], np.median(sp), np.median(e), e.min(),
                     int((e <= mat["e_min"] * (1.0 + 1e-9)).sum())))
    a = np.array(rows, dtype=np.float64).reshape(-1, 5)
    return {k: a[:, j] for j, k in enumerate(("t", "v_median", "e_median", "e_min", "n_cap"))}


def rest_figures(series, t_from):
    """Figures from t_from (s) to the last snapshot (needs >= 2 snapshots there)."""
    t = series["t"]
    late = t >= t_from - 1e-9
    out = {"rest_t_from_s": float(t_from), "rest_t_end_s": float(t[-1]),
           "median_speed_end_m_s": float(series["v_median"][-1]),
           "e_min_overall": float(series["e_min"].min()),
           "n_at_e_min_cap_end": int(series["n_cap"][-1])}
    if late.sum() >= 2:
        em = series["e_median"][late]
        out["median_e_change"] = float(em[-1] - em[0])
        out["median_e_drift_per_s"] = float(np.polyfit(t[late], em, 1)[0])
    return out
