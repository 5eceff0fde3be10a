"""The scene analyses as they were before issue 19 item 6 (git d44f0dc, mpigran/analysis/
{rest,section,collapse,incline,drum,axisymmetric,column}.py, verbatim but for the names below):
rank 0 reads every snapshot serially through ``open_run``. Kept as the reference the parallel
post-processing must equal (tests/analysis/test_post_*.py) and as the "old" of
tests/analysis/bench_postprocess.py. Renamed: each module's ``analyse`` -> ``<scene>_analyse``,
``_plots`` -> ``_<scene>_plots``, ``REST_FROM`` -> ``<scene>_REST_FROM``; imports made absolute;
``read_history`` skips the rows the recorders now add at snapshots off their every-10-steps
grid (``snapshot_only`` = 1), so it sees the history it always saw.
"""
from __future__ import annotations

import csv
import math
import os

import numpy as np

from mpigran.analysis.plotting import pyplot, write_csv
from mpigran.io.reader import Run, snapshot_files


# ---- analysis/rest.py --------------------------------------------------------

REST_FIELDS = ("kind", "v", "rho")     # what rest_row reads of a snapshot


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


# ---- analysis/section.py -----------------------------------------------------

XZ = [0, 2]          # the x and z columns of a 3-D vector


class SectionRun(Run):
    """``Run`` whose snapshots carry x, v as (x, z) columns; 2-D snapshots pass unchanged."""

    def read(self, i, fields=None):
        s = super().read(i, fields)
        for name in ("x", "v"):
            a = s.get(name)
            if a is not None and a.ndim == 2 and a.shape[1] == 3:
                s[f"{name}_y"] = a[:, 1].copy()
                s[name] = a[:, XZ]
        return s


def open_section(run_dir):
    """The run folder's snapshots as x-z sections (see the module doc)."""
    return SectionRun(snapshot_files(run_dir))


# ---- analysis/collapse.py ----------------------------------------------------

REST_FRACTION = 0.01      # at rest: kinetic energy below 1 % of its peak
COLLAPSE_REST_FROM = 0.6           # s: the pile is at rest by then (paper 5.2: final state in about 0.5 s)


def read_history(run_dir):
    with open(os.path.join(run_dir, "history.csv")) as fh:
        # the rows the recorder wrote before item 6: not the ones added only for a snapshot
        rows = [r for r in csv.DictReader(fh) if float(r.get("snapshot_only", 0.0)) == 0.0]
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def equivalent_viscosity(L, k_v):
    """eta = 2 k_v sqrt(J2(D)) (paper 5.2) of snapshot rows L [n, 3, 3] (any float precision)."""
    from mpigran.materials.bagnold import equivalent_viscosity as kernel
    L = np.ascontiguousarray(L, dtype=np.float64)
    out = np.empty(len(L))
    kernel(L, float(k_v), out)
    return out


def surface_profile(x, z, dx, x_max):
    edges = np.arange(0.0, x_max + dx, dx)
    h = np.zeros(len(edges) - 1)
    b = np.digitize(x, edges) - 1
    for k in range(len(h)):
        m = b == k
        h[k] = z[m].max() + 0.5 * dx if m.any() else 0.0
    return 0.5 * (edges[1:] + edges[:-1]), h


def release_history(run_dir):
    """History rows from the release (t >= 0): t, kinetic energy, max speed, front [row], the
    peak's row and t_rest (the first time after the peak below REST_FRACTION of it; None)."""
    hist = read_history(run_dir)
    after = hist["t"] >= 0.0
    t, ke, vmax, front = (hist[k][after] for k in ("t", "kinetic_energy", "max_speed", "front"))
    if not len(t):
        return t, ke, vmax, front, None, None
    ipk = int(np.argmax(ke))
    rest = np.flatnonzero((np.arange(len(t)) > ipk) & (ke < REST_FRACTION * ke[ipk]))
    return t, ke, vmax, front, ipk, (float(t[rest[0]]) if len(rest) else None)


def displacement_figures(run, i_from, i_end):
    """Serial: the granular particles' median / largest displacement between two snapshots, by id."""
    a, b = run.read(i_from, ["id", "kind", "x"]), run.read(i_end, ["id", "kind", "x"])
    a, b = {k: np.asarray(v) for k, v in a.items()}, {k: np.asarray(v) for k, v in b.items()}
    common, ja, jb = np.intersect1d(a["id"], b["id"], return_indices=True)
    g = a["kind"][ja] == 0
    d2 = ((b["x"][jb] - a["x"][ja]) ** 2).sum(axis=1)
    if "x_y" in a:                     # a 3-D run read as its x-z section
        d2 = d2 + (b["x_y"][jb] - a["x_y"][ja]) ** 2
    d = np.sqrt(d2)[g]
    t0, t1 = float(run.times[i_from]), float(run.times[i_end])
    return {"displacement_t_from_s": t0, "displacement_t_end_s": t1, "median_displacement_m": float(np.median(d)),
            "median_displacement_rate_m_s": float(np.median(d) / (t1 - t0)), "max_displacement_m": float(d.max())}


def creep_figures(out, t, vmax, t_rest, times, runouts, rest_rows, run):
    """Add the after-rest figures to ``out``: the largest speed after t_rest and at the end,
    and from COLLAPSE_REST_FROM on the rest figures and the run-out change (docs/rest_state.md)."""
    if t_rest is not None:
        late = t > t_rest
        out["creep_max_speed_after_rest"] = float(vmax[late].max()) if late.any() else 0.0
        out["max_speed_at_end"] = float(vmax[-1])
    if times[-1] > COLLAPSE_REST_FROM:
        out.update(rest_figures(rest_series(rest_rows), COLLAPSE_REST_FROM))
        i0 = int(np.searchsorted(times, COLLAPSE_REST_FROM - 1e-9))
        out["runout_change_after_rest_from_m"] = runouts[-1] - runouts[i0]
        out.update(displacement_figures(run, i0, len(times) - 1))


def collapse_analyse(run_dir, job):
    sc, mat = job["scene"], job["material"]
    dx, W, H = sc["dx"], sc["pile_width"], sc["pile_height"]
    t, ke, vmax, front, ipk, t_rest = release_history(run_dir)
    front = front + 0.5 * dx                               # toe = outer edge of the last particle
    run = open_section(run_dir)
    times = np.array(run.times)
    if not len(t) or times[-1] < 0.0:
        return {"note": "the run ended before the gate's removal at t = 0: no run-out"}
    heights, runouts, rest_rows = [], [], []
    for i in range(len(run)):
        s = run.read(i, ["x", *REST_FIELDS])     # one read per snapshot for all the series
        rest_rows.append(rest_row(times[i], s, mat))
        g = s["kind"] == 0
        xg = s["x"][g]
        heights.append(float(xg[xg[:, 0] < 2 * dx, 1].max() + 0.5 * dx))
        runouts.append(float(xg[:, 0].max() + 0.5 * dx))
    final = run[-1]
    g = final["kind"] == 0
    xs, hs = surface_profile(final["x"][g, 0], final["x"][g, 1], dx, runouts[-1] + dx)
    out = {"runout_final_m": runouts[-1], "height_at_wall_final_m": heights[-1],
           "runout_ratio": (runouts[-1] - W) / W, "lube_2005_prediction": 1.2 * (H / W),
           # 2-D: per metre of depth; 3-D: the whole channel (docs/method/scenes.md §9)
           ("peak_kinetic_energy_J_per_m" if sc["dim"] == 2 else "peak_kinetic_energy_J"): float(ke[ipk]),
           "t_peak_ke_s": float(t[ipk]),
           "t_rest_s": t_rest, "t_end_s": float(t[-1])}
    creep_figures(out, t, vmax, t_rest, times, runouts, rest_rows, run)
    tracked = _tracked(run, times, mat, dx, W, H)
    out["dynamic_share_tracked"] = {k: float(np.nanmax(v["share"])) for k, v in tracked.items()}
    write_csv(os.path.join(run_dir, "runout.csv"), ["t", "runout", "height_at_wall"],
              zip(times, runouts, heights))
    write_csv(os.path.join(run_dir, "final_profile.csv"), ["x", "h"], zip(xs, hs))
    write_csv(os.path.join(run_dir, "tracked_dynamic_share.csv"),
              ["t"] + [f"{k}_share" for k in tracked], zip(times, *[v["share"] for v in tracked.values()]))
    _collapse_plots(run_dir, run, times, runouts, heights, t, ke, vmax, xs, hs, tracked, mat, dx, out)
    return out


def _tracked(run, times, mat, dx, W, H):
    """Three particles at x ~ 3/4 W: near the surface, mid-depth, deep (ids from the t >= 0 state)."""
    i0 = int(np.searchsorted(times, 0.0))
    s0 = run.read(i0, ["id", "kind", "x"])
    g = s0["kind"] == 0
    ids, x = s0["id"][g], s0["x"][g]
    picks = {}
    for name, zf in (("surface", 0.92), ("mid", 0.5), ("deep", 0.08)):
        d = (x[:, 0] - 0.75 * W) ** 2 + (x[:, 1] - zf * H) ** 2
        picks[name] = int(ids[np.argmin(d)])
    res = {k: {"id": v, "share": np.full(len(times), np.nan)} for k, v in picks.items()}
    for i in range(len(run)):
        s = run.read(i, ["id", "sigma", "sigma_h"])
        order = np.argsort(s["id"])
        for k, r in res.items():
            j = order[np.searchsorted(s["id"], r["id"], sorter=order)]
            szz = s["sigma"][j, 2, 2]
            r["share"][i] = (szz - s["sigma_h"][j, 2, 2]) / szz if szz != 0 else np.nan
    return res


def _collapse_plots(run_dir, run, times, runouts, heights, t, ke, vmax, xs, hs, tracked, mat, dx, out):
    plt = pyplot()
    if plt is None:
        out["plots"] = "skipped (matplotlib not installed)"
        return
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    ax[0].plot(times, runouts, label="run-out (m)")
    ax[0].plot(times, heights, label="height at wall (m)")
    ax[0].set_xlabel("t (s)"); ax[0].legend(fontsize=7)
    ax[1].semilogy(t, np.maximum(ke, 1e-12), label="kinetic energy (J/m)")
    ax[1].semilogy(t, np.maximum(vmax, 1e-9), label="max |v| (m/s)")
    ax[1].set_xlabel("t (s)"); ax[1].legend(fontsize=7)
    ax[2].plot(xs, hs); ax[2].set_xlabel("x (m)"); ax[2].set_ylabel("final surface (m)")
    ax[2].set_aspect("equal")
    fig.tight_layout(); fig.savefig(os.path.join(run_dir, "collapse_runout.png"), dpi=110); plt.close(fig)
    picks = [t_ for t_ in (0.05, 0.1, 0.2, 0.4) if t_ <= times[-1]]
    if picks and "L" in run.read(0).keys():
        fig, ax = plt.subplots(len(picks), 1, figsize=(7, 1.5 * len(picks) + 0.6), squeeze=False,
                               sharex=True, constrained_layout=True)
        for a, tp in zip(ax[:, 0], picks):
            s = run.read(int(np.argmin(np.abs(times - tp))), ["kind", "x", "L"])
            g = s["kind"] == 0
            eta = equivalent_viscosity(s["L"][g], mat["k_v"])
            sc_ = a.scatter(s["x"][g, 0], s["x"][g, 1], c=np.log10(np.maximum(eta, 1e-4)), s=2,
                            vmin=-3, vmax=0.5, cmap="viridis")
            a.set_aspect("equal"); a.set_title(f"t = {tp} s: log10 eta (Pa s)", fontsize=8)
        fig.colorbar(sc_, ax=ax[:, 0].tolist(), shrink=0.8, label="log10 eta (Pa s)")
        fig.savefig(os.path.join(run_dir, "collapse_viscosity.png"), dpi=110); plt.close(fig)
    fig, a = plt.subplots(figsize=(5, 3.5))
    for k, v in tracked.items():
        a.plot(times, v["share"], label=f"{k} (id {v['id']})")
    a.set_xlabel("t (s)"); a.set_ylabel("sigma_v,zz / sigma_zz"); a.legend(fontsize=7)
    fig.tight_layout(); fig.savefig(os.path.join(run_dir, "collapse_dynamic_share.png"), dpi=110)
    plt.close(fig)


# ---- analysis/incline.py -----------------------------------------------------

def analytic_v(z, H, rho, g, theta, mu, k_v, alpha_i):
    A = (1.0 - mu / math.tan(alpha_i)) * k_v
    B = rho * g * (math.sin(theta) - mu * math.cos(theta))
    if B <= 0.0:
        return np.zeros_like(z), B
    d = np.clip(H - z, 0.0, None)
    return (2.0 / 3.0) * math.sqrt(B / A) * (H ** 1.5 - d ** 1.5), B


def layer_profiles(snaps, dx):
    """Time-averaged layer means over snapshots: z, v_x, sigma_zz, sigma_xz (total, frictional)."""
    acc = {}
    for s in snaps:
        g = s["kind"] == 0
        z = s["x"][g, 1]
        lay = np.floor(z / dx).astype(int)
        cols = {"z": z, "vx": s["v"][g, 0], "szz": s["sigma"][g, 2, 2], "sxz": s["sigma"][g, 0, 2]}
        if "sigma_h" in s:
            cols["szz_h"] = s["sigma_h"][g, 2, 2]
            cols["sxz_h"] = s["sigma_h"][g, 0, 2]
        for L in np.unique(lay):
            m = lay == L
            a = acc.setdefault(int(L), {k: [] for k in cols})
            for k, v in cols.items():
                a[k].append(v[m].mean())
    layers = sorted(acc)
    return {k: np.array([np.mean(acc[L][k]) for L in layers]) for k in acc[layers[0]]}


def steady_window(times, mean_v, frac=0.02):
    """First time after which the layer-mean speed stays within frac of its final value."""
    final = mean_v[-1]
    ok = np.abs(mean_v - final) <= frac * max(abs(final), 1e-12)
    i = len(ok) - 1
    while i > 0 and ok[i - 1]:
        i -= 1
    return times[i], i


AVERAGE_LAST = 5          # snapshots averaged for the profiles; a steady state must hold over them


def incline_analyse(run_dir, job, average_last=AVERAGE_LAST):
    """Profiles, both analytic targets, L2 errors, mean-velocity series -> dict (+ CSV, PNG)."""
    from mpigran.element.stationary import stationary_state
    sc, mat = job["scene"], job["material"]
    run = open_section(run_dir)
    dx, g, theta = sc["dx"], sc["g"], math.radians(sc["theta_deg"])
    times, mean_v = [], []
    for i in range(len(run)):
        s = run.read(i, ["kind", "v"])
        gr = s["kind"] == 0
        times.append(run.times[i])
        mean_v.append(float(s["v"][gr, 0].mean()))
    times, mean_v = np.array(times), np.array(mean_v)
    t_steady, i_steady = steady_window(times, mean_v)
    last = [run[i] for i in range(max(0, len(run) - average_last), len(run))]
    prof = layer_profiles(last, dx)
    gr = last[-1]["kind"] == 0
    H = float(last[-1]["x"][gr, 1].max() + 0.5 * dx)          # settled height
    rho = float(np.mean(last[-1]["rho"][gr]))                    # mean bulk density
    mu_ss = stationary_state(mat)["mu_ss"]
    targets = {"model": mu_ss, "paper": math.tan(math.radians(25.0))}
    out = {"settled_height_m": H, "mean_density": rho, "mu_ss": mu_ss,
           "t_steady_s": float(t_steady), "steady_reached": bool(len(times) - i_steady >= average_last),
           "surface_speed_sph": float(prof["vx"][-1]), "mean_speed_final": float(mean_v[-1])}
    rows_an = {}
    for name, mu in targets.items():
        v_an, B = analytic_v(prof["z"], H, rho, g, theta, mu, mat["k_v"], mat["alpha_i"])
        v_s, _ = analytic_v(np.array([H]), H, rho, g, theta, mu, mat["k_v"], mat["alpha_i"])
        rows_an[name] = v_an
        vs = float(v_s[0])
        out[f"surface_speed_{name}"] = vs
        out[f"B_{name}"] = B
        out[f"L2_error_{name}"] = (float(np.sqrt(np.mean((prof["vx"] - v_an) ** 2)) / vs)
                                   if vs > 0 else float("nan"))
    # frictional / collisional shear against the model-consistent target
    write_csv(os.path.join(run_dir, "profile.csv"),
              ["z", "vx", "vx_model", "vx_paper", "sigma_zz", "sigma_xz", "sigma_zz_h", "sigma_xz_h"],
              zip(prof["z"], prof["vx"], rows_an["model"], rows_an["paper"], prof["szz"], prof["sxz"],
                  prof.get("szz_h", prof["szz"]), prof.get("sxz_h", prof["sxz"])))
    write_csv(os.path.join(run_dir, "mean_velocity.csv"), ["t", "mean_vx"], zip(times, mean_v))
    plt = pyplot()
    if plt is None:
        out["plots"] = "skipped (matplotlib not installed)"
        return out
    Hn, vscale = H, math.sqrt(g * H) * (1.1e-3 / H)           # scenes.md §3 dimensionless form
    fig, ax = plt.subplots(1, 3, figsize=(12, 4))
    ax[0].plot(prof["vx"] / vscale, prof["z"] / Hn, "o", ms=3, label="SPH")
    ax[0].plot(rows_an["model"] / vscale, prof["z"] / Hn, "-", label=f"analytic, mu_ss={mu_ss:.4f}")
    ax[0].plot(rows_an["paper"] / vscale, prof["z"] / Hn, "--", label="analytic, tan 25 deg (paper)")
    ax[0].set_xlabel("v* = v_x / sqrt(gH) (d/H)"); ax[0].set_ylabel("z/H"); ax[0].legend(fontsize=7)
    sn = rho * g * H
    ax[1].plot(-prof["szz"] / sn, prof["z"] / Hn, "o", ms=3, label="-sigma_zz total")
    ax[1].plot(prof["sxz"] / sn, prof["z"] / Hn, "s", ms=3, label="sigma_xz total")
    if "sxz_h" in prof:
        ax[1].plot(prof["sxz_h"] / sn, prof["z"] / Hn, "^", ms=3, label="sigma_xz frictional")
        ax[1].plot((prof["sxz"] - prof["sxz_h"]) / sn, prof["z"] / Hn, "v", ms=3, label="sigma_xz collisional")
    zz = np.linspace(0, H, 50)
    ax[1].plot(math.cos(theta) * (H - zz) / H, zz / H, "k-", lw=0.8, label="rho g (H-z) cos")
    ax[1].plot(math.sin(theta) * (H - zz) / H, zz / H, "k--", lw=0.8, label="rho g (H-z) sin")
    ax[1].set_xlabel("sigma* = sigma/(rho g H)"); ax[1].legend(fontsize=7)
    ax[2].plot(times, mean_v); ax[2].set_xlabel("t (s)"); ax[2].set_ylabel("layer mean v_x (m/s)")
    fig.suptitle(f"incline {sc['theta_deg']} deg, dx = {dx} m")
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "incline_profiles.png"), dpi=110)
    plt.close(fig)
    return out


# ---- analysis/drum.py --------------------------------------------------------

PAPER = {0.5: (0.046, 21.48), 1.0: (0.054, 22.43), 2.0: (0.065, 24.81)}   # depth m, angle deg


def surface_line(x, z, dx, R):
    """Fit z = a x + b to the free surface over 20-80 % of its chord; returns (a, b, xs, zs)."""
    edges = np.arange(-R, R + dx, dx)
    b = np.digitize(x, edges) - 1
    xs, zs = [], []
    for k in range(len(edges) - 1):
        m = b == k
        if m.sum() >= 1:
            xs.append(0.5 * (edges[k] + edges[k + 1]))
            zs.append(z[m].max() + 0.5 * dx)
    xs, zs = np.array(xs), np.array(zs)
    lo, hi = xs.min(), xs.max()
    sel = (xs >= lo + 0.2 * (hi - lo)) & (xs <= lo + 0.8 * (hi - lo))
    a, c = np.polyfit(xs[sel], zs[sel], 1)
    return a, c, xs, zs


def rotating_frame_speed(x, v, omega):
    """|v - omega x r| of positions x [n, 2] (x, z) about the drum centre, velocities v [n, 2]."""
    return np.sqrt(((v - omega * np.stack([-x[:, 1], x[:, 0]], axis=1)) ** 2).sum(axis=1))


def depth_profile(snap, omega, k_v, dx, a, c):
    """Rotating-frame speed and eta vs depth along the surface normal through the centre."""
    g = snap["kind"] == 0
    x = snap["x"][g]
    v = snap["v"][g]
    sp = rotating_frame_speed(x, v, omega)
    eta = equivalent_viscosity(snap["L"][g], k_v) if "L" in snap else np.zeros(len(sp))
    nrm = np.array([-a, 1.0]) / math.hypot(a, 1.0)                  # upward surface normal
    tang = np.array([nrm[1], -nrm[0]])
    d_surf = c * nrm[1]                                              # surface offset along nrm
    along = x @ tang
    depth = d_surf - x @ nrm
    m = np.abs(along) < dx
    bins = np.floor(depth[m] / dx).astype(int)
    keep = bins >= 0
    nb = bins[keep].max() + 1 if keep.any() else 0
    cnt = np.bincount(bins[keep], minlength=nb)
    ok = cnt > 0
    z = (np.arange(nb) + 0.5) * dx
    s = np.bincount(bins[keep], sp[m][keep], minlength=nb)[ok] / cnt[ok]
    e = np.bincount(bins[keep], eta[m][keep], minlength=nb)[ok] / cnt[ok]
    return z[ok], s, e


def first_below(z, f, frac):
    """Depth where f first falls below 10 % of its surface value ("surface") or of its maximum."""
    thr = 0.1 * (f[0] if len(f) else 0.0) if frac == "surface" else 0.1 * f.max()
    idx = np.flatnonzero(f < thr)
    return float(z[idx[0]]) if len(idx) else float("nan")


def solid_zone_compaction(run, times, omega, R, t_on):
    """Median void ratio of the solid-body zone at the end against the same particles when settled.

    Solid-body zone: granular particles whose speed in the rotating frame is
    below 10 % of omega R in the last snapshot (they turn with the drum);
    "settled": the snapshot closest to the start of rotation t_on. A resting
    body must not compact (issue 14: within 0.01).
    """
    last = run[len(run) - 1]
    i0 = int(np.argmin(np.abs(times - t_on)))
    first = run.read(i0, fields=["id", "e", "kind"])
    g = last["kind"] == 0
    solid = rotating_frame_speed(last["x"][g], last["v"][g], omega) < 0.1 * omega * R
    ids = last["id"][g][solid]
    if not len(ids):
        return {"solid_zone_particles": 0}
    e_end = last["e"][g][solid]
    order = np.argsort(first["id"])
    e_set = first["e"][order][np.searchsorted(first["id"][order], ids)]
    return {"solid_zone_particles": int(len(ids)), "solid_zone_median_e_settled": float(np.median(e_set)),
            "solid_zone_median_e_end": float(np.median(e_end)),
            "solid_zone_median_e_change": float(np.median(e_end) - np.median(e_set))}


def drum_analyse(run_dir, job):
    sc, mat = job["scene"], job["material"]
    dx, R, omega, t_on = sc["dx"], sc["radius"], sc["omega"], sc["settle_time"]
    hist = read_history(run_dir)
    t, vmax = hist["t"], hist["max_speed"]
    on = t > t_on
    # first avalanche: the first lab-frame max-speed peak at 2.5 x the rigid
    # rotation's omega R that is the largest within +-0.3 s
    ipk = None
    tv, vv = t[on], vmax[on]
    for k in range(1, len(vv) - 1):
        win = (tv > tv[k] - 0.3) & (tv < tv[k] + 0.3)
        if vv[k] > 2.5 * omega * R and vv[k] >= vv[win].max():   # above the start-up kick (~ omega R)
            ipk = k
            break
    out = {"first_avalanche_t_s": float(tv[ipk]) if ipk is not None else None,
           "first_avalanche_peak_speed": float(vv[ipk]) if ipk is not None else None}
    run = open_section(run_dir)
    times = np.array(run.times)
    out.update(solid_zone_compaction(run, times, omega, R, t_on))
    t_steady = (tv[ipk] if ipk is not None else t_on) + 1.0
    steady = [i for i in range(len(run)) if times[i] >= t_steady]
    out["steady_from_s"] = float(t_steady)
    out["steady_snapshots"] = len(steady)
    if not steady:
        out["note"] = "run too short for a steady period"
        return out
    angles, depths, depths_eta, prof_acc = [], [], [], []
    for i in steady:
        s = run[i]
        g = s["kind"] == 0
        a, c, _, _ = surface_line(s["x"][g, 0], s["x"][g, 1], dx, R)
        angles.append(math.degrees(math.atan(abs(a))))
        z, sp, eta = depth_profile(s, omega, mat["k_v"], dx, a, c)
        depths.append(first_below(z, sp, "surface"))
        depths_eta.append(first_below(z, eta, "max"))
        prof_acc.append((z, sp, eta))
    out.update({"inclination_deg": float(np.nanmean(angles)), "inclination_std": float(np.nanstd(angles)),
                "flowing_depth_m": float(np.nanmean(depths)), "flowing_depth_std": float(np.nanstd(depths)),
                "flowing_depth_eta_m": float(np.nanmean(depths_eta))})
    if omega in PAPER:
        pd, pa = PAPER[omega]
        out.update({"paper_depth_m": pd, "paper_inclination_deg": pa,
                    "depth_deviation_pct": 100 * (out["flowing_depth_m"] / pd - 1),
                    "inclination_deviation_pct": 100 * (out["inclination_deg"] / pa - 1)})
    write_csv(os.path.join(run_dir, "drum_timeseries.csv"), ["t", "max_speed", "max_speed_rotating_frame"],
              zip(t, vmax, hist["max_speed_rotating_frame"]))
    z, sp, eta = prof_acc[-1]
    write_csv(os.path.join(run_dir, "drum_depth_profile.csv"), ["depth", "speed_rot", "eta"], zip(z, sp, eta))
    plt = pyplot()
    if plt is not None:
        s = run[steady[-1]]
        g = s["kind"] == 0
        sp_all = rotating_frame_speed(s["x"][g], s["v"][g], omega)
        fig, ax = plt.subplots(1, 3, figsize=(13, 4))
        ax[0].plot(t, vmax, label="lab frame"); ax[0].plot(t, hist["max_speed_rotating_frame"], label="rotating frame")
        ax[0].set_xlabel("t (s)"); ax[0].set_ylabel("max granular speed (m/s)"); ax[0].legend(fontsize=7)
        flowing = sp_all > 0.1 * sp_all.max()
        ax[1].scatter(s["x"][g, 0], s["x"][g, 1], c=np.where(flowing, 1, 0), s=3, cmap="coolwarm")
        ax[1].set_aspect("equal"); ax[1].set_title("flowing (red) / quasi-static (blue)", fontsize=8)
        ax[2].plot(sp, z, "o-", ms=3); ax[2].invert_yaxis()
        ax[2].set_xlabel("speed in rotating frame (m/s)"); ax[2].set_ylabel("depth below surface (m)")
        fig.tight_layout(); fig.savefig(os.path.join(run_dir, "drum.png"), dpi=110); plt.close(fig)
    return out


# ---- analysis/axisymmetric.py ------------------------------------------------

SECTORS = 8               # azimuthal sectors of the final run-out (its departure from a circle)
LUBE_A_BREAK = 1.7        # Lube et al. 2004: the run-out law changes at a = 1.7


def lube_2004_runout(a):
    """(r_inf - r0) / r0 of Lube et al. 2004 (JFM 508), axisymmetric: 1.24 a (a < 1.7), 1.6 a^1/2 above."""
    return 1.24 * a if a < LUBE_A_BREAK else 1.6 * np.sqrt(a)


def _radius(x):
    return np.hypot(x[:, 0], x[:, 1])


def sector_runouts(x, dx, sectors=SECTORS):
    """Largest radius (+ dx/2) of granular positions x [n, 3] per azimuthal sector [sector] (0: empty)."""
    ang = np.arctan2(x[:, 1], x[:, 0])
    b = np.minimum(((ang + np.pi) / (2 * np.pi) * sectors).astype(int), sectors - 1)
    r = _radius(x)
    out = np.zeros(sectors)
    np.maximum.at(out, b, r + 0.5 * dx)
    return out


def axisymmetric_analyse(run_dir, job):
    from mpigran.io.reader import open_run
    sc, mat = job["scene"], job["material"]
    dx, r0, h0 = sc["dx"], sc["radius"], sc["height"]
    a = h0 / r0
    t, ke, vmax, _, ipk, t_rest = release_history(run_dir)
    run = open_run(run_dir)
    times = np.array(run.times)
    if not len(t) or times[-1] < 0.0:
        return {"aspect_ratio": a, "note": "the run ended before the release at t = 0: no run-out"}
    runouts, heights, rest_rows = [], [], []
    for i in range(len(run)):
        s = run.read(i, ["x", *REST_FIELDS])     # one read per snapshot for all the series
        rest_rows.append(rest_row(times[i], s, mat))
        xg = s["x"][s["kind"] == 0]
        r = _radius(xg)
        axis = r < 2 * dx
        runouts.append(float(r.max() + 0.5 * dx))
        heights.append(float(xg[axis, 2].max() + 0.5 * dx) if axis.any() else float("nan"))
    final = run.read(len(run) - 1, ["kind", "x"])
    xg = final["x"][final["kind"] == 0]
    rs, hs = surface_profile(_radius(xg), xg[:, 2], dx, runouts[-1] + dx)
    sectors = sector_runouts(xg, dx)
    r_inf, h_inf = runouts[-1], heights[-1]
    out = {"aspect_ratio": a, "runout_radius_final_m": r_inf, "height_at_axis_final_m": h_inf,
           "runout_ratio": (r_inf - r0) / r0, "lube_2004_runout_prediction": float(lube_2004_runout(a)),
           "height_over_r0": h_inf / r0, "height_over_h0": h_inf / h0,
           "runout_sector_spread": float((sectors.max() - sectors.min()) / sectors.mean()),
           "peak_kinetic_energy_J": float(ke[ipk]), "t_peak_ke_s": float(t[ipk]),
           "t_rest_s": t_rest, "t_end_s": float(t[-1])}
    creep_figures(out, t, vmax, t_rest, times, runouts, rest_rows, run)
    write_csv(os.path.join(run_dir, "runout.csv"), ["t", "runout_radius", "height_at_axis"],
              zip(times, runouts, heights))
    write_csv(os.path.join(run_dir, "final_profile.csv"), ["r", "h"], zip(rs, hs))
    _axisymmetric_plots(run_dir, times, runouts, heights, t, ke, vmax, xg, rs, hs, r0, h0, out)
    return out


def _axisymmetric_plots(run_dir, times, runouts, heights, t, ke, vmax, xg, rs, hs, r0, h0, out):
    plt = pyplot()
    if plt is None:
        out["plots"] = "skipped (matplotlib not installed)"
        return
    fig, ax = plt.subplots(1, 3, figsize=(14, 3.8))
    ax[0].plot(times, runouts, label="run-out radius (m)")
    ax[0].plot(times, heights, label="height at the axis (m)")
    ax[0].axhline(r0 * (1.0 + out["lube_2004_runout_prediction"]), color="k", lw=0.7, ls="--",
                  label="Lube et al. 2004 run-out")
    ax[0].set_xlabel("t (s)"); ax[0].legend(fontsize=7)
    ax[1].semilogy(t, np.maximum(ke, 1e-12), label="kinetic energy (J)")
    ax[1].semilogy(t, np.maximum(vmax, 1e-9), label="max |v| (m/s)")
    ax[1].set_xlabel("t (s)"); ax[1].legend(fontsize=7)
    ax[2].scatter(np.hypot(xg[:, 0], xg[:, 1]), xg[:, 2], s=3, c="0.5",
                  label="final particles (every azimuth)")
    ax[2].plot(rs, hs, "k", lw=0.8, label="final surface")
    ax[2].plot([0, r0, r0], [h0, h0, 0], "r--", lw=0.8, label="initial column")
    ax[2].set_xlabel("r (m)"); ax[2].set_ylabel("z (m)"); ax[2].set_aspect("equal")
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(run_dir, "axisymmetric_runout.png"), dpi=110)
    plt.close(fig)


# ---- analysis/column.py ------------------------------------------------------

COLUMN_REST_FROM = 0.5     # s: the column's start-up transient is over (docs/rest_state.md)


def layer_means(snap, dx, nz):
    """Mean z, sigma_zz, sigma_xx per initial lattice layer (id = ix * nz + iz)."""
    g = snap["kind"] == 0
    iz = snap["id"][g] % nz
    z = snap["x"][g, 1]
    szz, sxx = snap["sigma"][g, 2, 2], snap["sigma"][g, 0, 0]
    out = np.zeros((nz, 3))
    for L in range(nz):
        m = iz == L
        out[L] = z[m].mean(), szz[m].mean(), sxx[m].mean()
    return out


def zigzag(szz_layers):
    """Max second difference of layer-averaged sigma_zz over max |sigma_zz| (stabilisers.md §2)."""
    d2 = np.abs(szz_layers[2:] - 2 * szz_layers[1:-1] + szz_layers[:-2])
    return float(d2.max() / np.abs(szz_layers).max()) if len(d2) else 0.0


def column_analyse(run_dir, job):
    sc = job["scene"]
    run = open_section(run_dir)
    s = run[-1]
    dx, H, g = sc["dx"], sc["height"], sc["g"]
    nz = int(round(H / dx))
    lay = layer_means(s, dx, nz)
    gr = s["kind"] == 0
    dim = sc["dim"]
    m = float(s["m"][gr][0]) if "m" in s else job["material"]["rho_s"] / (1 + job["material"]["e0"]) * dx ** dim
    # overburden of each layer: the weight of the layers above plus half its own, per unit
    # area of the floor (one particle column covers dx^(dim - 1))
    weight = -g * m / dx ** (dim - 1) * ((nz - 1 - np.arange(nz)) + 0.5)
    ratio = lay[:, 1] / weight
    below = slice(0, nz - 3)                      # below the top 3 particle layers
    out = {"max_rel_error_below_top3": float(np.abs(ratio[below] - 1).max()),
           "K0_mean_below_top3": float(np.mean(lay[below, 2] / lay[below, 1])),
           "zigzag": zigzag(lay[:, 1]), "zigzag_below_top3": zigzag(lay[below, 1]),
           "linear_fit_rel_residual": float(_linear_residual(lay[below, 0], lay[below, 1])),
           "max_speed": float(np.sqrt((s["v"][gr] ** 2).sum(axis=1)).max()), "t": float(run.times[-1])}
    out.update(rest_figures(read_rest_series(run, job["material"]), COLUMN_REST_FROM))
    write_csv(os.path.join(run_dir, "column_profile.csv"), ["z", "sigma_zz", "sigma_xx", "overburden"],
              zip(lay[:, 0], lay[:, 1], lay[:, 2], weight))
    plt = pyplot()
    if plt is not None:
        fig, ax = plt.subplots(figsize=(4, 5))
        ax.plot(-lay[:, 1], lay[:, 0], "o", ms=3, label="-sigma_zz (SPH)")
        ax.plot(-weight, lay[:, 0], "-", label="overburden")
        ax.plot(-lay[:, 2], lay[:, 0], "s", ms=3, label="-sigma_xx (SPH)")
        ax.set_xlabel("Pa"); ax.set_ylabel("z (m)"); ax.legend(fontsize=7)
        fig.tight_layout(); fig.savefig(os.path.join(run_dir, "column_stress.png"), dpi=110)
        plt.close(fig)
    return out


def _linear_residual(z, szz):
    c = np.polyfit(z, szz, 1)
    return np.abs(np.polyval(c, z) - szz).max() / np.abs(szz).max()
