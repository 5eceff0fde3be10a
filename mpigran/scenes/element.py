"""Element tests as SPH runs: undrained simple shear and the annular shear cell.

A square block (side ``size``), periodic in x, with every particle's
velocity imposed, v_x = L_xz(t) z, v_z = 0 (SPEC 6.1, 6.2): the momentum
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


def setup(job):
    sc, mat = job["scene"], job["material"]
    dim, dx = sc["dim"], sc["dx"]
    h = sc["h_over_dx"] * dx
    size = sc["size"]
    n = cells_along(size, dx, "[scene] size")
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

    def recorder(sim, p, reducer):
        """Block-mean stress history (total sigma), the element test's CSV row."""
        g = p.owned("kind") == GRANULAR
        s = p.owned("sigma")[g]
        loc = np.concatenate(([g.sum()], s.sum(axis=0), [(mat["rho_s"] / p.owned("rho")[g] - 1).sum()]))
        tot = reducer.sum(loc)
        n = max(tot[0], 1.0)
        m = tot[1:7] / n                      # Voigt (xx, yy, zz, yz, xz, xy)
        pm = -(m[0] + m[1] + m[2]) / 3.0
        dev = m[:3] + pm
        q = np.sqrt(1.5 * (dev @ dev + 2.0 * (m[3:] @ m[3:])))
        return {"t": sim.t, "gamma": sim.gamma, "sigma_xx": m[0], "sigma_yy": m[1],
                "sigma_zz": m[2], "sigma_xz": m[4], "p": pm, "q": q, "e": tot[7] / n}

    return Scene(
        name=sc["kind"], dim=dim, domain=domain, n_global=int(np.prod(counts)),
        h=h, dx=dx,
        fields=["v", "rho", "sigma_h", "sigma", "L", "drho", "dsigma_h",
                "x0", "rho0", "sigma_h0"],
        evolved=["x", "rho", "sigma_h"],
        generate=generate, material="granular", momentum=False,
        gravity=np.zeros(dim), imposed_velocity=imposed_velocity,
        velocity_gradient=L_of_t, recorder=recorder,
        info={"buffer_layers": nb, "block_particles": n ** dim, "rho0": rho0},
    )
