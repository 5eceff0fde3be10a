"""Discharge of a geometry scene with sinks (silo, hopper; docs/method/scenes.md §10): the
discharged mass M(t) from history.csv (reduced during the run on all ranks, sinks.py), the
rate W(t), the steady rate and how constant it is, and the mass balance.

Steady window: from the time 10 % of the initially held granular mass has left (start-up
over) to the time 60 % has, or the end of the run if that comes first (the level is still
above the outlet's influence, which reaches a few outlet widths up: Beverloo et al. 1961;
Mankoc et al. 2007); at least MIN_SPAN of the mass must pass in it, else no rate is given.
W is the slope of a least-squares line through M(t) there; constancy is the ratio of the
slopes over the first and second halves of the window (1 = a clepsydra: the rate does not
depend on the height of the fill).
A sink's ``rate_window`` [t_a, t_b] replaces that window by one in time (a 3-D silo 30 dx wide
empties too slowly to reach 10 %): the level must stay above LEVEL_D x D through it. With
``symmetry_planes`` n the run is 1/2^n of the silo: masses and rates are reported x 2^n.
Without sinks the analysis reports the granular body's motion only (front, kinetic energy).
"""
from __future__ import annotations

import os

import numpy as np

from .collapse import read_history
from .plotting import pyplot, write_csv

JAM_SPAN = 0.1           # s: no discharge over this long after the start-up = the orifice jammed
JAM_RATIO = 0.05         # ... i.e. the rate over JAM_SPAN below this share of the median rate before
RATE_SPAN = 0.05         # s: the window of the plotted W(t)
START_FRACTION = 0.10
END_FRACTION = 0.60
MIN_SPAN = 0.15          # of the initial mass, through the window
LEVEL_D = 2.5            # the window ends when the fill above the orifice is this many D high: lower,
                         # the rate falls with the level (Beverloo et al. 1961 ask H > 2.5 D; measured:
                         # D = 40 mm in a 0.12 m fill, first/second half of a 10-60 % window 1.35)


def _slope(t, m):
    A = np.vstack([t, np.ones_like(t)]).T
    (w, c), res, *_ = np.linalg.lstsq(A, m, rcond=None)
    pred = A @ np.array([w, c])
    ss = float(((m - m.mean()) ** 2).sum())
    return float(w), 1.0 - float(((m - pred) ** 2).sum()) / ss if ss > 0 else 1.0


def jam_time(t, mass, a):
    """The first time after record ``a`` from which the outlet passes (almost) nothing for
    JAM_SPAN: an arch over the orifice (clogging), or None. [record index, time]."""
    j = np.searchsorted(t, t + JAM_SPAN)                     # [record] the record JAM_SPAN later
    ok = j < len(t)
    rate = np.full(len(t), np.nan)
    rate[ok] = (mass[j[ok]] - mass[ok]) / (t[j[ok]] - t[ok])
    for k in range(a + 1, len(t)):
        if not ok[k]:
            break
        before = rate[a:k][np.isfinite(rate[a:k])]
        if len(before) and rate[k] < JAM_RATIO * np.median(before):
            return k, float(t[k])
    return None, None


def level_end_fraction(run_dir, job):
    """The discharged share at which the fill above the orifice is LEVEL_D x D high, taking the
    level to fall in proportion to the mass (a silo of constant section); None without an
    orifice line in the job. D is the orifice check's width (scenes/geometry.py)."""
    sinks = [s for s in job.get("sinks", []) if s.get("orifice") is not None]
    if not sinks:
        return None, None
    from ..geometry.jobspec import orifice_width
    from ..io.reader import open_run
    D = orifice_width(job, sinks[0])
    first = open_run(run_dir).read(0, fields=["x", "kind"])
    z = first["x"][first["kind"] == 0][:, -1]
    H0 = float(z.max()) - float(np.asarray(sinks[0]["orifice"], float)[:, -1].mean())
    if D is None or H0 <= 0:
        return None, D
    return max(0.0, 1.0 - LEVEL_D * D / H0), D


def _window_rate(t, mass, a, b):
    """(W, r2, W_first_half / W_second_half, t_a, t_b) of the records a..b (inclusive)."""
    w, r2 = _slope(t[a:b + 1], mass[a:b + 1])
    mid = (a + b) // 2
    w1, _ = _slope(t[a:mid + 1], mass[a:mid + 1])
    w2, _ = _slope(t[mid:b + 1], mass[mid:b + 1])
    return w, r2, (w1 / w2 if w2 else None), float(t[a]), float(t[b])


def steady_rate(t, mass, m0, start=START_FRACTION, end=END_FRACTION):
    """(W, r2, W_first_half / W_second_half, t_a, t_b) over the steady window, or Nones.

    The window ends at END_FRACTION out, at the end of the run, or where the outlet jammed."""
    ia = np.flatnonzero(mass >= start * m0)
    ib = np.flatnonzero(mass >= end * m0)
    if not len(ia):
        return None, None, None, None, None
    a = int(ia[0])
    b = int(ib[0]) if len(ib) else len(t) - 1
    k, _ = jam_time(t, mass, a)
    if k is not None:
        b = min(b, k)
    if b - a < 6 or mass[b] - mass[a] < MIN_SPAN * m0:
        return None, None, None, float(t[a]), float(t[b])
    return _window_rate(t, mass, a, b)


def steady_rate_between(t, mass, ta, tb):
    """(W, r2, W_first_half / W_second_half, t_a, t_b) over the records in [ta, tb] (a sink's
    ``rate_window``), or Nones for the rate if fewer than 7 records or nothing left there."""
    a, b = int(np.searchsorted(t, ta)), int(np.searchsorted(t, tb, side="right")) - 1
    if a >= len(t) or b - a < 6 or not mass[b] > mass[a]:
        return None, None, None, (float(t[a]) if a < len(t) else None), (float(t[b]) if b >= 0 else None)
    return _window_rate(t, mass, a, b)


def analyse(run_dir, job):
    hist = read_history(run_dir)
    out = {}
    t = hist["t"]
    if "front" in hist and len(t):
        out["front_final_m"] = float(hist["front"][-1])
        out["peak_kinetic_energy"] = float(hist["kinetic_energy"].max())
        out["max_speed_at_end"] = float(hist["max_speed"][-1])
    if "discharged_mass" not in hist or not len(t):
        return out
    sinks = [sk for sk in job.get("sinks", []) if sk.get("orifice") is not None] or job.get("sinks", [])
    sink = sinks[0] if sinks else {}
    # a half or quarter silo between symmetry planes: masses and rates of the whole silo
    whole = 2.0 ** int(sink.get("symmetry_planes") or 0)
    out["symmetry_factor"] = whole
    mass = whole * hist["discharged_mass"]            # kg (kg/m in 2-D)
    held = whole * hist["granular_mass"]
    m0 = float(held[0] + mass[0])                     # granular mass at the first record
    out["granular_mass_initial"] = m0
    out["discharged_mass_final"] = float(mass[-1])
    out["discharged_fraction_final"] = float(mass[-1] / m0) if m0 else None
    out["mass_balance_error"] = float(np.max(np.abs(held + mass - m0)) / m0) if m0 else None
    f_level, D = level_end_fraction(run_dir, job)
    end = END_FRACTION if f_level is None else min(END_FRACTION, f_level)
    out["orifice_width_m"] = D
    out["window_end_fraction"] = end
    if sink.get("rate_window") is not None:           # a window in time (a silo too wide to empty far)
        w, r2, ratio, ta, tb = steady_rate_between(t, mass, *sink["rate_window"])
        out["rate_window_s"] = list(sink["rate_window"])
        if w is not None and f_level is not None and np.interp(tb, t, mass) > f_level * m0:
            out["rate_window_note"] = f"the level fell below {LEVEL_D:g} D in the window: no rate"
            w = r2 = ratio = None
    else:
        w, r2, ratio, ta, tb = steady_rate(t, mass, m0, end=end)
    ia = np.flatnonzero(mass >= START_FRACTION * m0)
    out["jammed_at_s"] = jam_time(t, mass, int(ia[0]))[1] if len(ia) else None
    window = None
    if ta is not None and tb is not None:
        fa, fb = (float(np.interp(x, t, mass) / m0) for x in (ta, tb))
        window = {"t_s": [ta, tb], "discharged_fraction": [fa, fb]}
    out.update({"discharge_rate": w, "discharge_rate_r2": r2, "discharge_rate_half_ratio": ratio,
                "steady_window": window})
    # W(t): centred differences over RATE_SPAN s (particles leave one by one: over a few steps
    # the rate is a train of spikes), for the CSV and the plot
    lo = np.searchsorted(t, t - 0.5 * RATE_SPAN)
    hi = np.minimum(np.searchsorted(t, t + 0.5 * RATE_SPAN), len(t) - 1)
    ok = (t - t[lo] >= 0.45 * RATE_SPAN) & (t[hi] - t >= 0.45 * RATE_SPAN)
    rate = np.full(len(t), np.nan)
    rate[ok] = (mass[hi[ok]] - mass[lo[ok]]) / (t[hi[ok]] - t[lo[ok]])
    write_csv(os.path.join(run_dir, "discharge.csv"), ["t_s", "discharged_mass", "rate", "held_mass"],
              zip(t, mass, rate, held))
    plt = pyplot() if job["output"]["plots"] else None
    if plt is not None:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
        a1.plot(t, mass, label="discharged")
        a1.plot(t, held, label="in the silo")
        a1.set_ylabel("mass (kg/m)" if job["scene"]["dim"] == 2 else "mass (kg)")
        a1.legend()
        a2.plot(t, rate, label="W(t)")
        if w is not None:
            a2.axhline(w, color="k", ls="--", label=f"steady W = {w:.4g}")
            a2.axvspan(ta, tb, color="0.9")
        a2.set_xlabel("t (s)")
        a2.set_ylabel("W (kg/m/s)" if job["scene"]["dim"] == 2 else "W (kg/s)")
        a2.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(run_dir, "discharge.png"), dpi=110)
        plt.close(fig)
    return out
