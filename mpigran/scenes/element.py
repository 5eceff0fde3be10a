"""Element tests as SPH runs: undrained simple shear and the annular shear cell.

A square block (side ``size``), periodic in x, with every particle's
velocity imposed, v_x = L_xz(t) z, v_z = 0 (docs/method/scenes.md §1-2): the momentum
equation is not solved; density and stress evolve through the SPH velocity
gradient (eq. 22). Buffer layers 2h thick below and above the block carry
the imposed velocity too (kind IMPOSED), so every block particle has a full
neighbourhood.
"""
from __future__ import annotations

import math

import numpy as np

from ..domain import Domain
from ..element.loading import initial_stress, velocity_gradient
from ..particles import GRANULAR, IMPOSED
from .base import Scene, cells_along, lattice_block

VOIGT_NAMES = ("xx", "yy", "zz", "yz", "xz", "xy")


class ShearStrain:
    """The imposed shear strain gamma = int L_xz dt, by the trapezoidal rule over the run's
    steps: the element scenes' own state (checkpointed, restored)."""

    def __init__(self, L_of_t):
        self.L_of_t = L_of_t                    # t -> L (3, 3), 1/s
        self.gamma = 0.0

    def _rate(self, t):
        return float(self.L_of_t(t)[0, 2])

    def advance(self, t, dt):
        """The step from t to t + dt has been taken."""
        self.gamma += 0.5 * dt * (self._rate(t) + self._rate(t + dt))

    def save(self):
        return {"gamma": self.gamma}

    def load(self, state):
        self.gamma = state["gamma"]


def setup(job):
    sc, mat = job["scene"], job["material"]
    dim, dx = sc["dim"], sc["dx"]
    h = sc["h_over_dx"] * dx
    size = sc["size"]
    n = cells_along(size, dx, "size")
    nb = int(math.ceil(2.0 * h / dx - 1e-12))        # buffer layers: >= 2h
    nz = n + 2 * nb
    counts = (n, nz) if dim == 2 else (n, n, nz)
    zaxis = dim - 1
    lo = np.zeros(dim)
    lo[zaxis] = -nb * dx
    hi = np.full(dim, size)
    hi[zaxis] = size + nb * dx
    periodic = (True,) * (dim - 1) + (False,)
    domain = Domain(lo, hi, periodic)
    rho0 = mat["rho_s"] / (1.0 + mat["e0"])
    sig0 = initial_stress(sc)                           # Voigt [6], Pa

    def L_of_t(t):
        return velocity_gradient(sc, t)

    def imposed_velocity(x, t):
        L = L_of_t(t)
        v = np.zeros_like(x)
        # v_x = L_xz z (the only non-zero component; 3-D axes x=0, z=2)
        v[:, 0] = L[0, 2] * x[:, zaxis]
        return v

    def generate(id_lo, id_hi):
        ids, x = lattice_block(id_lo, id_hi, counts, lo, dx)
        k = len(ids)
        inside = (x[:, zaxis] > 0.0) & (x[:, zaxis] < size)
        kind = np.where(inside, GRANULAR, IMPOSED).astype(np.int8)
        return {"id": ids, "kind": kind, "x": x, "v": imposed_velocity(x, 0.0),
                "rho": np.full(k, rho0), "m": np.full(k, rho0 * dx ** dim),
                "sigma_h": np.tile(sig0, (k, 1))}

    shear = ShearStrain(L_of_t)

    def recorder(step, t, p, reducer):
        """Block means of sigma (total) and sigma_h: the element test's history row."""
        g = p.owned("kind") == GRANULAR
        loc = np.concatenate(([g.sum()], p.owned("sigma")[g].sum(axis=0), p.owned("sigma_h")[g].sum(axis=0),
                              [(mat["rho_s"] / p.owned("rho")[g] - 1).sum()]))
        tot = reducer.sum(loc)
        n = max(tot[0], 1.0)
        m, mh = tot[1:7] / n, tot[7:13] / n         # Voigt (xx, yy, zz, yz, xz, xy)
        pm = -(m[0] + m[1] + m[2]) / 3.0
        dev = m[:3] + pm
        q = np.sqrt(1.5 * (dev @ dev + 2.0 * (m[3:] @ m[3:])))
        row = {"t": t, "gamma": shear.gamma, "sigma_xx": m[0], "sigma_yy": m[1],
               "sigma_zz": m[2], "sigma_xz": m[4], "p": pm, "q": q, "e": tot[13] / n}
        row.update({f"sigma_h_{c}": mh[k] for k, c in enumerate(VOIGT_NAMES)})
        row.update({f"sigma_{c}_v6": m[k] for k, c in enumerate(VOIGT_NAMES)})
        return row

    return Scene(
        name=sc["kind"], dim=dim, domain=domain, n_global=int(np.prod(counts)),
        h=h, dx=dx,
        fields=["v", "rho", "sigma_h", "sigma", "L", "drho", "dsigma_h",
                "x0", "rho0", "sigma_h0"],
        evolved=["x", "rho", "sigma_h"],
        generate=generate, material="granular", momentum=False,
        gravity=np.zeros(dim), imposed_velocity=imposed_velocity,
        recorder=recorder, state=shear, postprocess=_postprocess,
        info={"buffer_layers": nb, "block_particles": n ** dim, "rho0": rho0},
    )


def _postprocess(run_dir, job):
    """element.csv (the driver's header), plots, and SPH vs stress point (peak, final state)."""
    import csv
    import os
    from ..element import driver
    with open(os.path.join(run_dir, "history.csv")) as fh:
        rows = list(csv.DictReader(fh))
    col = lambda k: np.array([float(r[k]) for r in rows])
    res = {k: col(k) for k in ("t", "gamma", "p", "q", "e")}
    res["sigma"] = np.stack([col(f"sigma_{c}_v6") for c in VOIGT_NAMES], axis=1)
    res["sigma_h"] = np.stack([col(f"sigma_h_{c}") for c in VOIGT_NAMES], axis=1)
    driver.write_csv(res, os.path.join(run_dir, "element.csv"))
    files = driver.plot_element(res, job["scene"], job["material"], os.path.join(run_dir, "sph"))
    el = job["element"]
    ref = driver.integrate_point(job["material"], job["scene"], job["time"]["t_end"], method=el["method"],
                                 rtol=el["rtol"], atol=el["atol"], n_out=max(len(rows), 200))
    sxz = res["sigma"][:, 4]
    k = int(np.argmax(sxz))
    out = {"sph_peak_sigma_xz": float(sxz[k]), "sph_gamma_at_peak": float(res["gamma"][k]),
           "sph_final": {n: float(res["sigma"][-1, i]) for i, n in ((0, "sigma_xx"), (1, "sigma_yy"),
                                                                    (2, "sigma_zz"), (4, "sigma_xz"))},
           "sph_final_p": float(res["p"][-1]), "stress_point": driver.summary(ref, job["scene"]),
           "plots": files or "skipped (matplotlib not installed)"}
    if job["scene"]["kind"] == "annular_shear":
        from ..element.loading import shear_rate
        sc = job["scene"]
        j = np.array([0.5 * shear_rate(sc, t) for t in res["t"]])
        at_hold = int(np.searchsorted(res["t"], min(sc["t_hold"], res["t"][-1]) - 1e-12))
        out["sph_at_t_hold"] = {"sigma_xz": float(res["sigma"][at_hold, 4]),
                                "sigma_zz": float(res["sigma"][at_hold, 2]),
                                "sigma_h_xz": float(res["sigma_h"][at_hold, 4]),
                                "sigma_h_zz": float(res["sigma_h"][at_hold, 2])}
        ramp = (j > 1.2 * sc["j0"]) & (res["sigma"][:, 4] > 0)
        if ramp.sum() > 10:
            out["sph_loglog_slope_total_sigma_xz_vs_j"] = float(
                np.polyfit(np.log(j[ramp]), np.log(res["sigma"][ramp, 4]), 1)[0])
            out["ramp_j_range"] = [float(j[ramp].min()), float(j[ramp].max())]
    sp = out["stress_point"]["final"]
    out["final_sigma_xz_rel_diff"] = abs(out["sph_final"]["sigma_xz"] - sp["sigma_xz"]) / max(abs(sp["sigma_xz"]), 1e-300)
    return out
