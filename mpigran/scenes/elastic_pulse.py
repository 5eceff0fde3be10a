"""1-D compression pulse in a periodic elastic bar (verification, issue 3).

Periodic along every axis, so the bar is laterally confined (uniaxial
strain): a right-going wave travels at the P-wave speed
c_p = sqrt((K + 4G/3)/rho). Initial state of a right-going Gaussian pulse
u(x - c t): v_x = A f(x), eps_xx = -v_x / c_p, sigma_xx = M eps_xx,
sigma_yy = sigma_zz = lambda eps_xx (lambda = K - 2G/3).
"""
from __future__ import annotations

import numpy as np

from ..domain import Domain
from .base import Scene, cells_along, lattice_block


def setup(job):
    from ..materials.elastic import elastic_moduli
    sc, mat = job["scene"], job["material"]
    dim, dx = sc["dim"], sc["dx"]
    h = sc["h_over_dx"] * dx
    length, width = sc["length"], sc["width"]
    nx = cells_along(length, dx, "length")
    nw = cells_along(width, dx, "width")
    counts = (nx,) + (nw,) * (dim - 1)
    lo = np.zeros(dim)
    hi = np.array([length] + [width] * (dim - 1))
    domain = Domain(lo, hi, (True,) * dim)
    K, G = elastic_moduli(mat)
    rho0 = mat["rho"]
    M = K + 4.0 * G / 3.0
    lam = K - 2.0 * G / 3.0
    c_p = np.sqrt(M / rho0)
    A, w, x0 = sc["amplitude"], sc["pulse_width"], 0.25 * length

    def generate(id_lo, id_hi):
        ids, x = lattice_block(id_lo, id_hi, counts, lo, dx)
        n = len(ids)
        v = np.zeros((n, dim))
        v[:, 0] = A * np.exp(-(((x[:, 0] - x0) / w) ** 2))
        eps = -v[:, 0] / c_p
        sig = np.zeros((n, 6))
        sig[:, 0] = M * eps
        sig[:, 1] = lam * eps
        sig[:, 2] = lam * eps
        # density consistent with the strain: rho = rho0 / (1 + eps)
        rho = rho0 / (1.0 + eps)
        return {"id": ids, "kind": np.zeros(n, np.int8), "x": x, "v": v,
                "rho": rho, "m": np.full(n, rho0 * dx ** dim), "sigma_h": sig}

    return Scene(
        name="elastic_pulse", dim=dim, domain=domain, n_global=int(np.prod(counts)),
        h=h, dx=dx,
        fields=["v", "rho", "sigma_h", "sigma", "L", "drho", "dv", "dsigma_h",
                "x0", "v0", "rho0", "sigma_h0"],
        evolved=["x", "v", "rho", "sigma_h"],
        generate=generate, material="elastic", momentum=True,
        gravity=np.zeros(dim),
        info={"c_p": c_p, "K": K, "G": G, "x0": x0, "pulse_width": w, "amplitude": A},
    )
