"""Kernel-gradient renormalisation M_i = A_i^-T (paper eqs. 23-29; docs/method/kernel_and_operators.md §3).

With A_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij (rows: position component,
columns: gradient component; built by ``pairs.pass1``), the corrected
gradient M_i grad_i W_ij makes sum_j V_j (x_j - x_i) (x) (M_i grad W) = A_i M_i^T
equal to I, hence M_i = A_i^-T (the paper's A^-1 only if A is symmetric).

Where A_i is near-singular (free surface, corners, splashes) fall back to
M_i = I, the uncorrected gradient: det A_i < det_min or cond_2(A_i) >
cond_max (measured defaults 0.1 and 1e3, docs/method/kernel_and_operators.md §3). cond_2 is the 2-norm
condition number sqrt(lambda_max / lambda_min) of A^T A, from closed-form
eigenvalues (no LAPACK call per particle).

With a radial kernel, grad_i W_ij is parallel to x_i - x_j, so A_i is
symmetric up to round-off and A^-T = A^-1; the transpose is kept so the
code stays right for any gradient. Measured on a free lattice block at
h = 1.3 dx (tests/physics/test_pair_passes.py): in 2-D no particle falls
back (min det A = 0.17; 0.13 with 15 % jitter); in 3-D the 8 corners fall
back (det A = 0.045; with jitter 34 of 343, det down to 0.012), so a 3-D
scene wanting corrected corners needs det_min ~ 0.005.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

DET_MIN = 0.1      # measured default, kernel_and_operators.md §3
COND_MAX = 1.0e3   # measured default, kernel_and_operators.md §3


@njit(cache=True, fastmath=False)
def _cond2_2x2(a00, a01, a10, a11):
    # eigenvalues of S = A^T A; lambda_min = det(S)/lambda_max avoids cancellation
    s00 = a00 * a00 + a10 * a10
    s11 = a01 * a01 + a11 * a11
    s01 = a00 * a01 + a10 * a11
    tr = s00 + s11
    det_a = a00 * a11 - a01 * a10
    disc = math.sqrt(max(0.25 * (s00 - s11) ** 2 + s01 * s01, 0.0))
    lmax = 0.5 * tr + disc
    lmin = det_a * det_a / lmax if lmax > 0.0 else 0.0
    if lmin <= 0.0:
        return math.inf
    return math.sqrt(lmax / lmin)


@njit(cache=True, fastmath=False)
def _det3(A):
    return (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
            - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
            + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))


@njit(cache=True, fastmath=False)
def _cond2_3x3(A, det_a):
    # symmetric S = A^T A, trigonometric eigenvalue formula (Smith 1961)
    s00 = A[0, 0] ** 2 + A[1, 0] ** 2 + A[2, 0] ** 2
    s11 = A[0, 1] ** 2 + A[1, 1] ** 2 + A[2, 1] ** 2
    s22 = A[0, 2] ** 2 + A[1, 2] ** 2 + A[2, 2] ** 2
    s01 = A[0, 0] * A[0, 1] + A[1, 0] * A[1, 1] + A[2, 0] * A[2, 1]
    s02 = A[0, 0] * A[0, 2] + A[1, 0] * A[1, 2] + A[2, 0] * A[2, 2]
    s12 = A[0, 1] * A[0, 2] + A[1, 1] * A[1, 2] + A[2, 1] * A[2, 2]
    p1 = s01 * s01 + s02 * s02 + s12 * s12
    q = (s00 + s11 + s22) / 3.0
    b00 = s00 - q
    b11 = s11 - q
    b22 = s22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1
    if p2 <= 0.0:       # S = q I
        return 1.0 if q > 0.0 else math.inf
    p = math.sqrt(p2 / 6.0)
    # r = det(B)/2 with B = (S - q I)/p
    detb = (b00 * (b11 * b22 - s12 * s12) - s01 * (s01 * b22 - s12 * s02)
            + s02 * (s01 * s12 - b11 * s02)) / (p * p * p)
    r = min(max(0.5 * detb, -1.0), 1.0)
    phi = math.acos(r) / 3.0
    l1 = q + 2.0 * p * math.cos(phi)                        # largest
    l3 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)  # smallest
    l2 = 3.0 * q - l1 - l3
    if l1 <= 0.0 or l2 <= 0.0:
        return math.inf
    # smallest from det(S) = det(A)^2 = l1 l2 l3 (accurate when ill-conditioned)
    lmin = det_a * det_a / (l1 * l2)
    if lmin <= 0.0:
        return math.inf
    return math.sqrt(l1 / lmin)


@njit(cache=True, fastmath=False)
def renormalise(A, det_min, cond_max, M, fallback):
    """M_i = A_i^-T into M [n, dim, dim]; fallback [n] int8 = 1 where M_i = I.

    Returns the number of fallbacks. A [n, dim, dim] from ``pass1``.
    """
    n = A.shape[0]
    dim = A.shape[1]
    nfb = 0
    for i in range(n):
        ok = False
        if dim == 2:
            a00 = A[i, 0, 0]
            a01 = A[i, 0, 1]
            a10 = A[i, 1, 0]
            a11 = A[i, 1, 1]
            det = a00 * a11 - a01 * a10
            if det >= det_min and _cond2_2x2(a00, a01, a10, a11) <= cond_max:
                ok = True
                inv = 1.0 / det
                # M = A^-T: transpose of the adjugate formula
                M[i, 0, 0] = a11 * inv
                M[i, 0, 1] = -a10 * inv
                M[i, 1, 0] = -a01 * inv
                M[i, 1, 1] = a00 * inv
        else:
            Ai = A[i]
            det = _det3(Ai)
            if det >= det_min and _cond2_3x3(Ai, det) <= cond_max:
                ok = True
                inv = 1.0 / det
                # cofactor matrix C: A^-1 = C^T / det, so A^-T = C / det
                for a in range(3):
                    a1 = (a + 1) % 3
                    a2 = (a + 2) % 3
                    for b in range(3):
                        b1 = (b + 1) % 3
                        b2 = (b + 2) % 3
                        M[i, a, b] = (Ai[a1, b1] * Ai[a2, b2] - Ai[a1, b2] * Ai[a2, b1]) * inv
        if ok:
            fallback[i] = 0
        else:       # also catches NaN (comparisons false)
            nfb += 1
            fallback[i] = 1
            for a in range(dim):
                for b in range(dim):
                    M[i, a, b] = 1.0 if a == b else 0.0
    return nfb


def identity(n, dim):
    """M for renormalisation switched off: [n, dim, dim] identities."""
    M = np.zeros((n, dim, dim))
    for a in range(dim):
        M[:, a, a] = 1.0
    return M
