"""Is a body that should be at rest at rest? Figures of docs/rest_state.md from the snapshots.

Per snapshot of the granular particles: median speed, median and smallest void
ratio, the number at the e_min cap. ``rest_figures`` condenses them from a time
``t_from`` on: the median void ratio's drift per second (least squares), its
change, the smallest void ratio, and the median speed and cap count at the end.

``displacement_figures`` adds what the speed cannot tell: how far the particles moved
between two snapshots. A resting deposit rings elastically (the 4 mm collapse: its body's
mean v_x oscillates with a 0.049 s period and 1.9e-4 m/s amplitude at 1.5 s), so the
median speed at one instant measures the ringing; the median displacement over a time
span, divided by the span, measures creep (docs/rest_state.md §3, "Ringing, not creep").
"""
from __future__ import annotations

import numpy as np


REST_FIELDS = ("kind", "v", "rho")     # what rest_row reads of a snapshot
# rest_stats' figures: the history columns the scene recorders write (scenes/granular.py)
REST_COLUMNS = ("median_speed", "median_e", "e_min", "n_at_e_min_cap")


def rest_row(t, snap, mat):
    """(t, median speed, median e, smallest e, count at the e_min cap) of one snapshot."""
    g = snap["kind"] == 0
    v = snap["v"][g]
    e = mat["rho_s"] / snap["rho"][g] - 1.0
    sp2 = (v * v).sum(axis=1)
    if "v_y" in snap:                  # a 3-D run read as its x-z section (analysis/section.py)
        sp2 = sp2 + snap["v_y"][g] ** 2
    sp = np.sqrt(sp2)
    # the cap holds rho at rho_s / (1 + e_min) exactly: compare with a round-off margin
    return (t, np.median(sp), np.median(e), e.min(), int((e <= mat["e_min"] * (1.0 + 1e-9)).sum()))


def rest_stats(b, reducer, mat):
    """rest_row's figures of granular rows b (v [n, dim] or the section's (x, z) with v_y [n],
    rho [n]) spread over the ranks of ``reducer`` -> {REST_COLUMNS: value}: the same values as
    rest_row of the whole snapshot (medians and the minimum by exact selection, analysis/reduce.py)."""
    from .reduce import counts, kth_smallest, median_of, middle_ranks
    v = b["v"]
    e = mat["rho_s"] / b["rho"] - 1.0
    sp2 = (v * v).sum(axis=1)
    if "v_y" in b:
        sp2 = sp2 + b["v_y"] ** 2
    sp = np.sqrt(sp2)
    n_cap = int((e <= mat["e_min"] * (1.0 + 1e-9)).sum())
    n, cap = counts([e, np.empty(n_cap)], reducer)
    if n == 0:
        return {"median_speed": float("nan"), "median_e": float("nan"), "e_min": float("nan"),
                "n_at_e_min_cap": 0}
    lo, hi = middle_ranks(n)
    s_lo, s_hi, e_lo, e_hi, e_0 = kth_smallest([sp, sp, e, e, e], [lo, hi, lo, hi, 0], reducer)
    return {"median_speed": median_of(s_lo, s_hi, n), "median_e": median_of(e_lo, e_hi, n),
            "e_min": e_0, "n_at_e_min_cap": cap}


def rest_rows_of(times, cols):
    """rest_row tuples from [snapshot] columns of REST_COLUMNS (history rows or rest_stats)."""
    return [(t, cols["median_speed"][i], cols["median_e"][i], cols["e_min"][i],
             int(cols["n_at_e_min_cap"][i])) for i, t in enumerate(times)]


def rest_series(rows):
    """rest_row tuples -> [snapshot] arrays t, v_median, e_median, e_min, n_cap."""
    a = np.array(rows, dtype=np.float64).reshape(-1, 5)
    return {k: a[:, j] for j, k in enumerate(("t", "v_median", "e_median", "e_min", "n_cap"))}


def read_rest_series(run, mat):
    """rest_series of every snapshot of a run (reads only REST_FIELDS)."""
    return rest_series([rest_row(run.times[i], run.read(i, REST_FIELDS), mat) for i in range(len(run))])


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


def displacement_figures(run, i_from, i_end):
    """Median and largest displacement of the granular particles from snapshot i_from to
    i_end of ``run`` (io.parallel_reader.BlockRun; collective: every rank its id block, the
    median by exact selection). Rows are matched by id; a particle missing from either
    snapshot (a sink) is left out. -> {"median_displacement_rate_m_s", "median_displacement_m",
    "max_displacement_m", "displacement_t_from_s", "displacement_t_end_s"}."""
    from .reduce import counts, global_max, kth_smallest, median_of, middle_ranks
    a = run.read_block(i_from, ["kind", "x"])
    b = run.read_block(i_end, ["kind", "x"])
    ia, ib = np.asarray(a["id"]), np.asarray(b["id"])
    common, ja, jb = np.intersect1d(ia, ib, assume_unique=True, return_indices=True)
    g = np.asarray(a["kind"])[ja] == 0
    d = np.sqrt(((np.asarray(b["x"])[jb] - np.asarray(a["x"])[ja]) ** 2).sum(axis=1))[g]
    t0, t1 = float(run.times[i_from]), float(run.times[i_end])
    (n,) = counts([d], run.reducer)
    out = {"displacement_t_from_s": t0, "displacement_t_end_s": t1}
    if n == 0 or t1 <= t0:
        return {**out, "median_displacement_m": float("nan"), "median_displacement_rate_m_s": float("nan"),
                "max_displacement_m": float("nan")}
    lo, hi = middle_ranks(n)
    d_lo, d_hi = kth_smallest([d, d], [lo, hi], run.reducer)
    med = median_of(d_lo, d_hi, n)
    (dmax,) = global_max([d], run.reducer)
    return {**out, "median_displacement_m": float(med), "median_displacement_rate_m_s": float(med / (t1 - t0)),
            "max_displacement_m": float(dmax)}
