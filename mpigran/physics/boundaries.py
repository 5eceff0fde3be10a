"""Solid walls from dummy boundary particles (paper section 3.4; docs/walls.md).

Kernels over the half pair list (``mpigran.neighbours``: pi owned, pj owned
or ghost, each unordered pair once). A pair (b, f) with b a WALL particle
and f a GRANULAR one may come in either order; each kernel accumulates only
into OWNED rows (b < n_owned for the wall sums, f < n_owned for the
repulsion), so a pair whose target row is a ghost is left to its owner.

Rigid wall motion enters as translation u [dim], rotation centre c [dim]
and angular speed omega (``WallMotion.rigid``):
v_wall(y) = u + omega x (y - c), with v_x = u_x - omega (y_z - c_z),
v_z = u_z + omega (y_x - c_x) (z is component dim - 1; rotation about y).

Arrays: x, v [row, dim]; rho [row]; kind [row] int8; w [pair] = W_ij;
sigma [row, 6] Voigt (xx, yy, zz, yz, xz, xy), Pa, tension positive.
Wall rows are written in place; only granular rows are read, so passing
the same array as input and output is safe (the friction kernels read a
wall row's own v, its slip state, before writing it).

Coulomb wall friction (docs/walls.md §3) is in ``physics/wall_friction.py``; it shares
``rigid_velocity`` and ``wall_granular_pair`` with these kernels.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..kernels import pair_r2, w_c6
from .wall_traction import add_shear_traction
from ..particles import GRANULAR, WALL

# The repulsion constants' defaults are physics/walls.py's (R0_OVER_DX, P1, P2).


@njit(cache=True, fastmath=False)
def rigid_velocity(x, k, u, c, omega, out):
    """out [dim] = v_wall(x_k) = u + omega x (x_k - c) (rotation in the x-z plane)."""
    dim = x.shape[1]
    zi = dim - 1
    for a in range(dim):
        out[a] = u[a]
    out[0] -= omega * (x[k, zi] - c[zi])
    out[zi] += omega * (x[k, 0] - c[0])


@njit(cache=True, fastmath=False)
def wall_granular_pair(i, j, kind, n_owned):
    """(b, f) for a wall-granular pair whose wall row b is owned, else (-1, -1)."""
    if kind[i] == WALL and kind[j] == GRANULAR:
        return i, j               # pi is always owned
    if kind[j] == WALL and kind[i] == GRANULAR and j < n_owned:
        return j, i
    return -1, -1


@njit(cache=True, fastmath=False)
def add_relative_velocity(sw, sv, b, f, wk, x, v, u, c, omega, vw):
    """One granular neighbour f's share of wall row b's mirrored velocity (docs/walls.md §1.2):
    sw[b] += W_bf, sv[b] += W_bf (v_f - v_wall(x_f)); vw [dim] is scratch."""
    rigid_velocity(x, f, u, c, omega, vw)
    sw[b] += wk
    for a in range(x.shape[1]):
        sv[b, a] += wk * (v[f, a] - vw[a])


@njit(cache=True, fastmath=False)
def wall_velocity(pi, pj, w, kind, x, v, n_owned, u, c, omega, vb):
    """No-slip dummy velocity relative to the rigid wall motion (docs/walls.md §1.2):

        v_b = v_wall(x_b) - sum_f W_bf (v_f - v_wall(x_f)) / sum_f W_bf

    over GRANULAR neighbours f; v_b = v_wall(x_b) without neighbours.
    Writes vb [>= n_owned, dim] for owned WALL rows only (vb may be v).
    """
    dim = x.shape[1]
    sw = np.zeros(n_owned)             # [wall row] sum_f W_bf
    sv = np.zeros((n_owned, dim))      # [wall row, dim] sum_f W_bf (v_f - v_wall(x_f))
    vw = np.empty(dim)
    for k in range(pi.shape[0]):
        b, f = wall_granular_pair(pi[k], pj[k], kind, n_owned)
        if b < 0:
            continue
        add_relative_velocity(sw, sv, b, f, w[k], x, v, u, c, omega, vw)
    for b in range(n_owned):
        if kind[b] != WALL:
            continue
        rigid_velocity(x, b, u, c, omega, vw)
        if sw[b] > 0.0:
            inv = 1.0 / sw[b]
            for a in range(dim):
                vb[b, a] = vw[a] - sv[b, a] * inv
        else:
            for a in range(dim):
                vb[b, a] = vw[a]


@njit(cache=True, fastmath=False)
def wall_normals(pi, pj, w, kind, x, n_owned, out):
    """out [n_owned, dim] = unit sum_f W_bf (x_f - x_b) at owned WALL rows b (0 without granular
    neighbours); pairs as the wall kernels take them (either order, owned wall row)."""
    dim = x.shape[1]
    out[:n_owned] = 0.0
    for k in range(pi.shape[0]):
        b, f = wall_granular_pair(pi[k], pj[k], kind, n_owned)
        if b < 0:
            continue
        for a in range(dim):
            out[b, a] += w[k] * (x[f, a] - x[b, a])
    for b in range(n_owned):
        s = 0.0
        for a in range(dim):
            s += out[b, a] * out[b, a]
        if s > 0.0:
            s = 1.0 / math.sqrt(s)
            for a in range(dim):
                out[b, a] *= s


@njit(cache=True, fastmath=False)
def add_dummy_stress(ss, sw, b, f, wk, x, rho, sigma, g_minus_a, normals):
    """One granular neighbour f's share of wall row b's dummy stress (docs/walls.md §1.3):
    ss[b] += W_bf (sigma_f - rho_f (g - a) . (x_b - x_f) on the normal components), sw[b] += W_bf,
    plus the shear traction's gradient when ``normals`` is not empty (numerics.wall_shear)."""
    dim = x.shape[1]
    hyd = 0.0
    for a in range(dim):
        hyd += g_minus_a[b, a] * (x[b, a] - x[f, a])
    hyd *= rho[f]
    sw[b] += wk
    for q in range(3):
        ss[b, q] += wk * (sigma[f, q] - hyd)
    for q in range(3, 6):
        ss[b, q] += wk * sigma[f, q]
    if normals.shape[0] > 0:
        add_shear_traction(ss, b, f, wk, x, rho, g_minus_a, normals)


@njit(cache=True, fastmath=False)
def wall_stress(pi, pj, w, kind, x, rho, sigma, n_owned, g_minus_a, normals):
    """Dummy stress with hydrostatic correction (docs/walls.md §1.3, Adami et al. 2012):

        sigma_b = sum_f [sigma_f - rho_f ((g - a_wall) . (x_b - x_f)) I] W_bf / sum_f W_bf

    g_minus_a [n_owned, dim] m/s^2 is g - a_wall(x_b) per row (read at wall
    rows only). The correction goes to the normal components xx, yy, zz;
    with normals [n_owned, dim] (``wall_traction.wall_normals``; empty: none)
    the shear traction's gradient along the normal is added too
    (``wall_traction``, numerics.wall_shear = "gravity"). Without granular
    neighbours sigma_b = 0. Writes owned WALL rows of sigma in place.
    Sign (docs/walls.md): at rest, div sigma + rho g = 0, so below the
    material g . (x_b - x_f) > 0 and sigma_b is more compressive.
    """
    sw = np.zeros(n_owned)             # [wall row] sum_f W_bf
    ss = np.zeros((n_owned, 6))        # [wall row, voigt] corrected stress sum
    for k in range(pi.shape[0]):
        b, f = wall_granular_pair(pi[k], pj[k], kind, n_owned)
        if b < 0:
            continue
        wk = w[k]
        add_dummy_stress(ss, sw, b, f, wk, x, rho, sigma, g_minus_a, normals)
    for b in range(n_owned):
        if kind[b] != WALL:
            continue
        if sw[b] > 0.0:
            inv = 1.0 / sw[b]
            for q in range(6):
                sigma[b, q] = ss[b, q] * inv
        else:
            for q in range(6):
                sigma[b, q] = 0.0


@njit(cache=True, fastmath=False)
def wall_repulsion(pi, pj, kind, x, r0, D, p1, p2, n_owned, dv):
    """Short-range wall repulsion (Monaghan 1994 type, docs/walls.md §1.4), per unit mass:

        f = D [(r0/r)^p1 - (r0/r)^p2] (x_f - x_b) / r^2     for r < r0

    added to dv [>= n_owned, dim] of OWNED GRANULAR rows f, from any WALL
    row b (owned or ghost). Defaults: r0 = 0.8 dx, D ~ g x scene height,
    p1 = 12, p2 = 4 (the force is zero at r0 and repulsive inside).
    Coincident pairs (r = 0) have no direction and are skipped. Returns
    the number of active wall-particle interactions (a diagnostic).
    """
    dim = x.shape[1]
    r02 = r0 * r0
    n_active = 0
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        if kind[i] == GRANULAR and kind[j] == WALL:
            f = i
            b = j
        elif kind[j] == GRANULAR and kind[i] == WALL and j < n_owned:
            f = j
            b = i
        else:
            continue
        r2 = 0.0
        for a in range(dim):
            d = x[f, a] - x[b, a]
            r2 += d * d
        if r2 >= r02 or r2 == 0.0:
            continue
        s = r0 / math.sqrt(r2)
        mag = D * (s ** p1 - s ** p2) / r2
        for a in range(dim):
            dv[f, a] += mag * (x[f, a] - x[b, a])
        n_active += 1
    return n_active


@njit(cache=True, fastmath=False)
def wall_pairs(pi, pj, x, h, kind, out_i, out_j, out_w):
    """Compact the pairs joining a WALL and a GRANULAR particle (either order) -> count.

    Writes (i, j, W_ij) of those pairs; the wall kernels then loop over this
    short list instead of every pair (W is only needed here, so it is not
    stored for the full list). Writes at most len(out_i) of them and returns the
    full count, so the caller sizes the buffers to the wall pairs, not to the list.
    """
    dim = x.shape[1]
    r2max = 4.0 * h * h           # the list may hold pairs of a skin beyond 2h
    n = 0
    for k in range(pi.shape[0]):
        ki = kind[pi[k]]
        kj = kind[pj[k]]
        if (ki == WALL and kj == GRANULAR) or (ki == GRANULAR and kj == WALL):
            i = pi[k]
            j = pj[k]
            r2 = pair_r2(x, i, j)
            if r2 >= r2max:
                continue
            if n < out_i.shape[0]:
                out_i[n] = i
                out_j[n] = j
                out_w[n] = w_c6(math.sqrt(r2), h, dim)
            n += 1
    return n
