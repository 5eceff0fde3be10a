"""Symmetric 3x3 <-> Voigt (xx, yy, zz, yz, xz, xy) helpers (njit).

Order as ``particles.VOIGT``; stress components are stored unscaled (no
factor 2 on shear terms).
"""
import numpy as np
from numba import njit

VI = np.array([0, 1, 2, 1, 0, 0], dtype=np.int64)  # row of Voigt component
VJ = np.array([0, 1, 2, 2, 2, 1], dtype=np.int64)  # column of Voigt component


@njit(cache=True, fastmath=False)
def to_33(v6, out33):
    """Voigt [6] -> symmetric [3, 3] (written into out33)."""
    out33[0, 0] = v6[0]
    out33[1, 1] = v6[1]
    out33[2, 2] = v6[2]
    out33[1, 2] = v6[3]
    out33[2, 1] = v6[3]
    out33[0, 2] = v6[4]
    out33[2, 0] = v6[4]
    out33[0, 1] = v6[5]
    out33[1, 0] = v6[5]


@njit(cache=True, fastmath=False)
def from_33(t33, out6):
    """Symmetric part of [3, 3] -> Voigt [6]."""
    out6[0] = t33[0, 0]
    out6[1] = t33[1, 1]
    out6[2] = t33[2, 2]
    out6[3] = 0.5 * (t33[1, 2] + t33[2, 1])
    out6[4] = 0.5 * (t33[0, 2] + t33[2, 0])
    out6[5] = 0.5 * (t33[0, 1] + t33[1, 0])


@njit(cache=True, fastmath=False)
def trace6(v6):
    return v6[0] + v6[1] + v6[2]


@njit(cache=True, fastmath=False)
def is_tensile6(v6):
    """True if a principal value of the Voigt tensor is > 0.

    -T is positive semidefinite iff all its principal minors are >= 0
    (no eigen-solver needed in the kernel).
    """
    a, b, c = -v6[0], -v6[1], -v6[2]
    d, e, f = -v6[3], -v6[4], -v6[5]   # yz, xz, xy of -T
    if a < 0.0 or b < 0.0 or c < 0.0:
        return True
    if a * b - f * f < 0.0 or b * c - d * d < 0.0 or a * c - e * e < 0.0:
        return True
    det = a * (b * c - d * d) - f * (f * c - d * e) + e * (f * d - b * e)
    return det < 0.0


def to_33_array(v):
    """numpy helper: [n, 6] -> [n, 3, 3] (not a hot path)."""
    v = np.asarray(v, dtype=np.float64)
    out = np.empty(v.shape[:-1] + (3, 3))
    out[..., VI, VJ] = v
    out[..., VJ, VI] = v
    return out


def from_33_array(t):
    """numpy helper: [n, 3, 3] -> [n, 6] (symmetric part)."""
    t = np.asarray(t, dtype=np.float64)
    return 0.5 * (t[..., VI, VJ] + t[..., VJ, VI])
