"""Wendland C6 smoothing kernel with support radius 2h (docs/method/kernel_and_operators.md §1).

With q = r/h in [0, 2]:

    W(q)  = alpha_d (1 - q/2)^8 (4 q^3 + 6.25 q^2 + 4 q + 1)
    dW/dr = -(5.5 alpha_d / h) q (1 - q/2)^7 (4 q^2 + 3.5 q + 1)

(the standard C6 form in u = r/(2h), rewritten in q). Because dW/dr is
proportional to r, (dW/dr)/r is finite at r = 0; the pair code uses it so
that the gradient W'(r) x_ij / r needs no division and vanishes at r = 0.

All functions take scalars (float64 r, h; int64 dim) and are Numba-compiled
so the pair loops in ``mpigran.physics.pairs`` inline them.
"""
from __future__ import annotations

import math

from numba import njit

SUPPORT = 2.0   # support radius in units of h


@njit(cache=True, fastmath=False)
def alpha_d(h, dim):
    """Normalisation alpha_d (kernel_and_operators.md §1): 78/(28 pi h^2) in 2-D, 1365/(512 pi h^3) in 3-D."""
    if dim == 2:
        return 78.0 / (28.0 * math.pi * h * h)
    return 1365.0 / (512.0 * math.pi * h * h * h)


@njit(cache=True, fastmath=False)
def w_c6(r, h, dim):
    """W(r, h) in 1/m^dim; zero for r >= 2h."""
    q = r / h
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    t2 = t * t
    t4 = t2 * t2
    return alpha_d(h, dim) * t4 * t4 * (((4.0 * q + 6.25) * q + 4.0) * q + 1.0)


@njit(cache=True, fastmath=False)
def kernel_constants(h, dim):
    """(1/h, -5.5 alpha_d / h^2): the per-call constants of ``grad_factor``."""
    return 1.0 / h, -5.5 * alpha_d(h, dim) / (h * h)


@njit(cache=True, fastmath=False, inline="always")
def grad_factor(r2, inv_h, fac):
    """(dW/dr)/r from r^2 and ``kernel_constants``; zero for q >= 2. The one place the
    derivative's polynomial is written (the pair passes call it with hoisted constants)."""
    q = math.sqrt(r2) * inv_h
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    t2 = t * t
    return fac * t2 * t2 * t2 * t * ((4.0 * q + 3.5) * q + 1.0)


@njit(cache=True, fastmath=False)
def dw_over_r_c6(r, h, dim):
    """(dW/dr)/r, finite at r = 0; grad_i W_ij = dw_over_r * (x_i - x_j)."""
    if r >= SUPPORT * h:
        return 0.0
    inv_h, fac = kernel_constants(h, dim)
    return grad_factor(r * r, inv_h, fac)


@njit(cache=True, fastmath=False)
def dw_c6(r, h, dim):
    """dW/dr in 1/m^(dim+1) (<= 0); zero for r >= 2h and at r = 0."""
    return dw_over_r_c6(r, h, dim) * r


@njit(cache=True, fastmath=False, inline="always")
def pair_r2(x, i, j):
    """|x_i - x_j|^2 of rows i, j of x [row, dim] (m^2)."""
    r2 = 0.0
    for a in range(x.shape[1]):
        d = x[i, a] - x[j, a]
        r2 += d * d
    return r2
