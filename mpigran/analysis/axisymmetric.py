"""Axisymmetric column collapse (docs/method/scenes.md §7): run-out radius and height at the
axis vs time, time to rest, the final deposit against Lube et al. (2004) and its roundness."""
from __future__ import annotations

import os

import numpy as np

from .collapse import creep_figures, release_history, surface_profile_blocks
from .plotting import pyplot, write_csv

SECTORS = 8               # azimuthal sectors of the final run-out (its departure from a circle)
LUBE_A_BREAK = 1.7        # Lube et al. 2004: the run-out law changes at a = 1.7


def lube_2004_runout(a):
    """(r_inf - r0) / r0 of Lube et al. 2004 (JFM 508), axisymmetric: 1.24 a (a < 1.7), 1.6 a^1/2 above."""
    return 1.24 * a if a < LUBE_A_BREAK else 1.6 * np.sqrt(a)


def _radius(x):
    return np.hypot(x[:, 0], x[:, 1])


def sector_runouts(x, dx, sectors=SECTORS, reducer=None):
    """Largest radius (+ dx/2) of granular positions x [n, 3] per azimuthal sector [sector] (0: empty);
    with ``reducer``: of the rows of every rank (a max per sector)."""
    ang = np.arctan2(x[:, 1], x[:, 0])
    b = np.minimum(((ang + np.pi) / (2 * np.pi) * sectors).astype(int), sectors - 1)
    r = _radius(x)
    out = np.zeros(sectors)
    np.maximum.at(out, b, r + 0.5 * dx)
    return out if reducer is None else reducer.max(out)


# What the recorder writes at each snapshot (scenes/granular.py) and snapshot_figures gives.
SNAPSHOT_COLUMNS = ("runout_radius", "height_at_axis", "median_speed", "median_e", "e_min",
                    "n_at_e_min_cap")
SNAPSHOT_FIELDS = ("x", "v", "rho")
PLOT_ROWS = 1_000_000     # final particles drawn at most (every k-th row above)


def snapshot_figures(b, reducer, dx, mat):
    """One state's figures from granular rows b (x, v [n, 3], rho [n]) spread over the ranks of
    ``reducer``: run-out radius (largest r + dx/2), height at the axis (highest z within 2 dx of
    it + dx/2; NaN if none) and the rest figures (analysis/rest.py)."""
    from .reduce import finite_or_nan, global_max
    from .rest import rest_stats
    x = b["x"]
    r = _radius(x)
    r_max, z_axis = global_max([r, x[r < 2 * dx, 2]], reducer)
    return {"runout_radius": finite_or_nan(r_max + 0.5 * dx), "height_at_axis": finite_or_nan(z_axis + 0.5 * dx),
            **rest_stats(b, reducer, mat)}


def analyse(run_dir, job):
    """The axisymmetric collapse's figures; collective as analysis/collapse.py ``analyse``."""
    from ..io.parallel_reader import open_blocks
    from .rest import rest_rows_of
    from .section import granular_rows
    from .series import snapshot_series
    sc, mat = job["scene"], job["material"]
    dx, r0, h0 = sc["dx"], sc["radius"], sc["height"]
    a = h0 / r0
    run = open_blocks(run_dir)
    hist = run.history(run_dir)
    t, ke, vmax, _, ipk, t_rest = release_history(run_dir, hist)
    times = np.array(run.times)
    if not len(t) or times[-1] < 0.0:
        return {"aspect_ratio": a, "note": "the run ended before the release at t = 0: no run-out"}
    cols = snapshot_series(run, hist, SNAPSHOT_COLUMNS, lambda b, red: snapshot_figures(b, red, dx, mat),
                           SNAPSHOT_FIELDS, section=False)
    runouts = [float(r) for r in cols["runout_radius"]]
    heights = [float(h) for h in cols["height_at_axis"]]
    rest_rows = rest_rows_of(times, cols)
    xg = granular_rows(run.read_block(len(run) - 1, ["kind", "x"]), ["x"], section=False)["x"]
    rs, hs = surface_profile_blocks(_radius(xg), xg[:, 2], dx, runouts[-1] + dx, run.reducer)
    sectors = sector_runouts(xg, dx, reducer=run.reducer)
    r_inf, h_inf = runouts[-1], heights[-1]
    out = {"aspect_ratio": a, "runout_radius_final_m": r_inf, "height_at_axis_final_m": h_inf,
           "runout_ratio": (r_inf - r0) / r0, "lube_2004_runout_prediction": float(lube_2004_runout(a)),
           "height_over_r0": h_inf / r0, "height_over_h0": h_inf / h0,
           "runout_sector_spread": float((sectors.max() - sectors.min()) / sectors.mean()),
           "peak_kinetic_energy_J": float(ke[ipk]), "t_peak_ke_s": float(t[ipk]),
           "t_rest_s": t_rest, "t_end_s": float(t[-1])}
    creep_figures(out, t, vmax, t_rest, times, runouts, rest_rows, run)
    if run.root:
        write_csv(os.path.join(run_dir, "runout.csv"), ["t", "runout_radius", "height_at_axis"],
                  zip(times, runouts, heights))
        write_csv(os.path.join(run_dir, "final_profile.csv"), ["r", "h"], zip(rs, hs))
        s = run.read_sample(len(run) - 1, ["kind", "x"], PLOT_ROWS)
        _plots(run_dir, times, runouts, heights, t, ke, vmax, s["x"][s["kind"] == 0], rs, hs, r0, h0, out)
    return out


def _plots(run_dir, times, runouts, heights, t, ke, vmax, xg, rs, hs, r0, h0, out):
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
