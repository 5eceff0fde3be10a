"""Isotropic linear elasticity with the Jaumann rate (verification material).

    dsigma/dt = 2 G D* + K tr(D) I + W sigma - sigma W

with D = sym L, W = skew L, L[a, b] = dv_a/dx_b (SPEC section 0); the
spin terms are those of the hypoplastic eq. 4, so wave-speed and rotation
tests of the SPH machinery can run on a material with a known answer.
Stress in Voigt order (xx, yy, zz, yz, xz, xy), tension positive.
"""
from __future__ import annotations

import numpy as np
from numba import njit

# Voigt index -> (row, col), as particles.VOIGT
_VR = np.array([0, 1, 2, 1, 0, 0], dtype=np.int64)
_VC = np.array([0, 1, 2, 2, 2, 1], dtype=np.int64)
_VOIGT_OF = np.array([[0, 5, 4], [5, 1, 3], [4, 3, 2]], dtype=np.int64)


@njit(cache=True, fastmath=False)
def _rates(sigma, L, K, G, vr, vc, vof, dsig):
    n = sigma.shape[0]
    D = np.empty((3, 3))
    W = np.empty((3, 3))
    S = np.empty((3, 3))
    for i in range(n):
        for a in range(3):
            for b in range(3):
                D[a, b] = 0.5 * (L[i, a, b] + L[i, b, a])
                W[a, b] = 0.5 * (L[i, a, b] - L[i, b, a])
                S[a, b] = sigma[i, vof[a, b]]
        trd = D[0, 0] + D[1, 1] + D[2, 2]
        lam = K - 2.0 * G / 3.0     # 2G D* + K trD I = 2G D + (K - 2G/3) trD I
        for q in range(6):
            a = vr[q]
            b = vc[q]
            r = 2.0 * G * D[a, b]
            if a == b:
                r += lam * trd
            for c in range(3):      # Jaumann spin terms (W sigma - sigma W)_ab
                r += W[a, c] * S[c, b] - S[a, c] * W[c, b]
            dsig[i, q] = r


def elastic_rates(sigma, L, K, G, dsig):
    """Stress rate dsig [n, 6] (Pa/s) from sigma [n, 6] (Pa) and L [n, 3, 3] (1/s).

    K bulk and G shear modulus in Pa.
    """
    _rates(sigma, L, float(K), float(G), _VR, _VC, _VOIGT_OF, dsig)


def p_wave_speed(K, G, rho):
    """P-wave speed sqrt((K + 4G/3)/rho) in m/s."""
    return np.sqrt((K + 4.0 * G / 3.0) / rho)
