"""Pile collapse (docs/method/scenes.md §4): run-out and height vs time, time to rest, creep,
final profile, equivalent-viscosity field and the dynamic stress share at tracked particles."""
from __future__ import annotations

import os

import numpy as np

from .plotting import pyplot, write_csv

REST_FRACTION = 0.01      # at rest: kinetic energy below 1 % of its peak
REST_FROM = 0.6           # s: the pile is at rest by then (paper 5.2: final state in about 0.5 s)


def read_history(run_dir):
    """history.csv as {column: [row] float array} (io.parallel_reader.read_history_csv)."""
    from ..io.parallel_reader import read_history_csv
    return read_history_csv(run_dir)


def equivalent_viscosity(L, k_v):
    """eta = 2 k_v sqrt(J2(D)) (paper 5.2) of snapshot rows L [n, 3, 3] (any float precision)."""
    from ..materials.bagnold import equivalent_viscosity as kernel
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


def release_history(run_dir, hist=None):
    """History rows from the release (t >= 0): t, kinetic energy, max speed, front [row], the
    peak's row and t_rest (the first time after the peak below REST_FRACTION of it; None).
    Only the recorder's regular rows (analysis/series.py ``regular``); ``hist``: the history
    already read (else read from ``run_dir``)."""
    from .series import regular
    hist = regular(read_history(run_dir) if hist is None else hist)
    after = hist["t"] >= 0.0
    t, ke, vmax, front = (hist[k][after] for k in ("t", "kinetic_energy", "max_speed", "front"))
    if not len(t):
        return t, ke, vmax, front, None, None
    ipk = int(np.argmax(ke))
    rest = np.flatnonzero((np.arange(len(t)) > ipk) & (ke < REST_FRACTION * ke[ipk]))
    return t, ke, vmax, front, ipk, (float(t[rest[0]]) if len(rest) else None)


def creep_figures(out, t, vmax, t_rest, times, runouts, rest_rows, run):
    """Add the after-rest figures to ``out``: the largest speed after t_rest and at the end,
    and from REST_FROM on the rest figures, the run-out change and the particles' median
    displacement (creep, not the elastic ringing a speed also sees; docs/rest_state.md).
    Collective (``run`` an io.parallel_reader.BlockRun)."""
    from .rest import displacement_figures, rest_figures, rest_series
    if t_rest is not None:
        late = t > t_rest
        out["creep_max_speed_after_rest"] = float(vmax[late].max()) if late.any() else 0.0
        out["max_speed_at_end"] = float(vmax[-1])
    if times[-1] > REST_FROM:
        out.update(rest_figures(rest_series(rest_rows), REST_FROM))
        i0 = int(np.searchsorted(times, REST_FROM - 1e-9))
        out["runout_change_after_rest_from_m"] = runouts[-1] - runouts[i0]
        out.update(displacement_figures(run, i0, len(times) - 1))


# What the recorder writes at each snapshot (scenes/granular.py) and snapshot_figures gives.
SNAPSHOT_COLUMNS = ("front", "height_at_wall", "median_speed", "median_e", "e_min", "n_at_e_min_cap")
SNAPSHOT_FIELDS = ("x", "v", "rho")
PLOT_ROWS = 1_000_000     # rows of a snapshot drawn at most (every k-th row above)


def snapshot_figures(b, reducer, dx, mat):
    """One state's figures from granular rows b spread over the ranks of ``reducer`` (the x-z
    section: x, v [n, 2], v_y [n] in 3-D, rho [n]): front (largest x), height at the wall
    (highest z within 2 dx of it, + dx/2; NaN if none) and the rest figures (analysis/rest.py)."""
    from .reduce import finite_or_nan, global_max
    from .rest import rest_stats
    x = b["x"]
    front, zw = global_max([x[:, 0], x[x[:, 0] < 2 * dx, 1]], reducer)
    return {"front": finite_or_nan(front), "height_at_wall": finite_or_nan(zw + 0.5 * dx),
            **rest_stats(b, reducer, mat)}


def surface_profile_blocks(x, z, dx, x_max, reducer):
    """surface_profile of rows spread over the ranks of ``reducer`` (the highest z per bin is a max)."""
    from .reduce import binned_max
    edges = np.arange(0.0, x_max + dx, dx)
    top = binned_max(np.digitize(x, edges) - 1, z, len(edges) - 1, reducer)
    return 0.5 * (edges[1:] + edges[:-1]), np.where(np.isfinite(top), top + 0.5 * dx, 0.0)


def analyse(run_dir, job):
    """The collapse's figures. Collective when called inside io.parallel_reader.run_collective
    (outputs.finish): per-snapshot figures from the history rows the recorder wrote at the
    snapshots (else from the snapshots' blocks), the final profile and the tracked particles
    from what each rank reads; rank 0 writes the CSV files and plots, every rank returns the dict."""
    from ..io.parallel_reader import open_blocks
    from .rest import rest_rows_of
    from .section import granular_rows
    from .series import snapshot_series
    sc, mat = job["scene"], job["material"]
    dx, W, H = sc["dx"], sc["pile_width"], sc["pile_height"]
    run = open_blocks(run_dir)
    hist = run.history(run_dir)
    t, ke, vmax, front, ipk, t_rest = release_history(run_dir, hist)
    times = np.array(run.times)
    if not len(t) or times[-1] < 0.0:
        return {"note": "the run ended before the gate's removal at t = 0: no run-out"}
    cols = snapshot_series(run, hist, SNAPSHOT_COLUMNS,
                           lambda b, red: snapshot_figures(b, red, dx, mat), SNAPSHOT_FIELDS)
    runouts = [float(f + 0.5 * dx) for f in cols["front"]]
    heights = [float(h) for h in cols["height_at_wall"]]
    rest_rows = rest_rows_of(times, cols)
    final = granular_rows(run.read_block(len(run) - 1, ["kind", "x"]), ["x"])
    xs, hs = surface_profile_blocks(final["x"][:, 0], final["x"][:, 1], dx, runouts[-1] + dx, run.reducer)
    out = {"runout_final_m": runouts[-1], "height_at_wall_final_m": heights[-1],
           "runout_ratio": (runouts[-1] - W) / W, "lube_2005_prediction": 1.2 * (H / W),
           # 2-D: per metre of depth; 3-D: the whole channel (docs/method/scenes.md §9)
           ("peak_kinetic_energy_J_per_m" if sc["dim"] == 2 else "peak_kinetic_energy_J"): float(ke[ipk]),
           "t_peak_ke_s": float(t[ipk]),
           "t_rest_s": t_rest, "t_end_s": float(t[-1])}
    creep_figures(out, t, vmax, t_rest, times, runouts, rest_rows, run)
    tracked = _tracked(run, times, W, H)
    out["dynamic_share_tracked"] = {k: float(np.nanmax(v["share"])) for k, v in tracked.items()}
    if run.root:
        write_csv(os.path.join(run_dir, "runout.csv"), ["t", "runout", "height_at_wall"],
                  zip(times, runouts, heights))
        write_csv(os.path.join(run_dir, "final_profile.csv"), ["x", "h"], zip(xs, hs))
        write_csv(os.path.join(run_dir, "tracked_dynamic_share.csv"),
                  ["t"] + [f"{k}_share" for k in tracked], zip(times, *[v["share"] for v in tracked.values()]))
    has_L = "L" in run.names(0)
    if run.root:
        _plots(run_dir, run, times, runouts, heights, t, ke, vmax, xs, hs, tracked, mat, dx, out, has_L)
    return out


def _tracked(run, times, W, H):
    """Three particles at x ~ 3/4 W: near the surface, mid-depth, deep (ids from the t >= 0
    state: the nearest granular particle, the lowest id among equals, as np.argmin in id order).
    Their sigma_v,zz / sigma_zz per snapshot: each rank reads the three rows of its share of
    the snapshots."""
    from .section import granular_rows
    i0 = int(np.searchsorted(times, 0.0))
    s0 = granular_rows(run.read_block(i0, ["kind", "x"]), ["id", "x"])
    ids, x = s0["id"], s0["x"]
    names = ("surface", "mid", "deep")
    d_min, d_id = [], []
    for zf in (0.92, 0.5, 0.08):
        d = (x[:, 0] - 0.75 * W) ** 2 + (x[:, 1] - zf * H) ** 2
        j = int(np.argmin(d)) if len(d) else -1
        d_min.append(d[j] if j >= 0 else np.inf)
        d_id.append(ids[j] if j >= 0 else -1)
    best = np.atleast_1d(run.reducer.min(np.array(d_min)))
    big = np.iinfo(np.int64).max
    picks = np.atleast_1d(run.reducer.min(np.array([d_id[k] if d_min[k] == best[k] else big
                                                   for k in range(3)], dtype=np.int64)))
    mine, exc = {}, None
    try:
        for i in run.mine(len(run)):
            s, _ = run.read_ids(i, ["sigma", "sigma_h"], picks)
            szz, hzz = s["sigma"][:, 2, 2], s["sigma_h"][:, 2, 2]
            mine[i] = [float((a - b) / a) if a != 0 else np.nan for a, b in zip(szz, hzz)]
    except (OSError, KeyError) as e:        # everyone's error (io.parallel_reader), not a hang
        exc = e
    run.check(exc)
    parts = run.gather(mine)
    res = {k: {"id": int(picks[j]), "share": np.full(len(times), np.nan)} for j, k in enumerate(names)}
    if parts is not None:
        for part in parts:
            for i, shares in part.items():
                for j, k in enumerate(names):
                    res[k]["share"][i] = shares[j]
    # every rank returns the same dict (the figures are rank 0's, the others must not differ)
    return run.bcast(res)


def _plots(run_dir, run, times, runouts, heights, t, ke, vmax, xs, hs, tracked, mat, dx, out, has_L):
    from .section import to_section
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
    if picks and has_L:
        fig, ax = plt.subplots(len(picks), 1, figsize=(7, 1.5 * len(picks) + 0.6), squeeze=False,
                               sharex=True, constrained_layout=True)
        for a, tp in zip(ax[:, 0], picks):
            s = to_section(run.read_sample(int(np.argmin(np.abs(times - tp))), ["kind", "x", "L"], PLOT_ROWS))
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
