"""Fused per-particle loops of the material adapters and the step control.

Each replaces a chain of numpy temporaries (masks, fancy-indexed copies,
einsum) that cost ~10 % of a 100k-particle step (issue 9 profile) with one
pass over the owned rows. Arrays: sigma* [n, 6] Voigt, rho [n], kind [n],
v / dv [n, dim], L [n, 3, 3].
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..materials.bagnold import shear_viscosity
from ..particles import GRANULAR, WALL


@njit(cache=True, fastmath=False)
def viscous_part(sigma, sigma_h, out):
    """out = sigma - sigma_h (the collisional stress of the last evaluation)."""
    for p in range(sigma.shape[0]):
        for k in range(6):
            out[p, k] = sigma[p, k] - sigma_h[p, k]


@njit(cache=True, fastmath=False)
def cap_density_and_total_stress(rho, rho_min, rho_max, sigma_h, sigma_v, kind, sigma, rebuild):
    """Void-ratio caps on rho (docs/method/constitutive_model.md §6.4), then (if ``rebuild``) sigma = sigma_h + sigma_v
    (walls keep theirs).

    Returns (n capped at e_max, n capped at e_min).
    """
    n_lo = 0
    n_hi = 0
    for p in range(rho.shape[0]):
        if rho[p] < rho_min:
            rho[p] = rho_min
            n_lo += 1
        elif rho[p] > rho_max:
            rho[p] = rho_max
            n_hi += 1
        if rebuild and kind[p] != WALL:
            for k in range(6):
                sigma[p, k] = sigma_h[p, k] + sigma_v[p, k]
    return n_lo, n_hi


@njit(cache=True, fastmath=False)
def fastest_granular(v, kind):
    """(row, |v_i|) of the GRANULAR row with the largest |v_i| (any [n, dim] field: speeds,
    accelerations); row -1 and 0.0 if there is none."""
    best = -1
    m = -1.0
    for p in range(v.shape[0]):
        if kind[p] != GRANULAR:
            continue
        s = 0.0
        for d in range(v.shape[1]):
            s += v[p, d] * v[p, d]
        if s > m:
            m = s
            best = p
    return best, math.sqrt(max(m, 0.0))


@njit(cache=True, fastmath=False)
def first_non_finite(a):
    """(first row with a non-finite entry or -1, number of such rows); a [n, k]."""
    first = -1
    count = 0
    for p in range(a.shape[0]):
        for k in range(a.shape[1]):
            if not math.isfinite(a[p, k]):
                if first < 0:
                    first = p
                count += 1
                break
    return first, count


@njit(cache=True, fastmath=False)
def max_kinematic_viscosity(l, rho, k_v):
    """max_i 2 k_v sqrt(J2(D_i)) / rho_i (m^2/s), the Bagnold viscosity bound of the time step."""
    dstar = np.empty((3, 3))
    m = 0.0
    for p in range(l.shape[0]):
        m = max(m, shear_viscosity(l[p], k_v, dstar) / rho[p])
    return m


@njit(cache=True, fastmath=False)
def freeze_wall_rates(drho, dsigma_h, kind):
    """Walls keep their density and take their stress from the extrapolation (docs/walls.md §1)."""
    for p in range(kind.shape[0]):
        if kind[p] == WALL:
            drho[p] = 0.0
            for k in range(6):
                dsigma_h[p, k] = 0.0


@njit(cache=True, fastmath=False)
def add_gravity(dv, g, kind):
    """dv += g for GRANULAR rows; walls / imposed rows do not accelerate (dv = 0)."""
    for p in range(kind.shape[0]):
        for a in range(dv.shape[1]):
            dv[p, a] = dv[p, a] + g[a] if kind[p] == GRANULAR else 0.0


@njit(cache=True, fastmath=False)
def reset_fixed_walls(x, x_ref, kind):
    """x = x_ref for WALL rows (fixed walls: the integrator moved them with v_b)."""
    for p in range(kind.shape[0]):
        if kind[p] == WALL:
            for a in range(x.shape[1]):
                x[p, a] = x_ref[p, a]
