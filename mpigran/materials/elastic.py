"""Isotropic linear elasticity with the Jaumann rate (verification material).

    dsigma/dt = 2 G D* + K tr(D) I + W sigma - sigma W

with D = sym L, W = skew L, L[a, b] = dv_a/dx_b (docs/method.md §1); the
spin terms are those of the hypoplastic eq. 4, so wave-speed and rotation
tests of the SPH machinery can run on a material with a known answer.
Stress in Voigt order (xx, yy, zz, yz, xz, xy), tension positive.
"""
from __future__ import annotations

import numpy as np
from numba import njit


def elastic_moduli(mat):
    """(K, G) in Pa from the material's Young's modulus E and Poisson's ratio nu."""
    E, nu = mat["E"], mat["nu"]
    K = E / (3.0 * (1.0 - 2.0 * nu))
    G = E / (2.0 * (1.0 + nu))
    return K, G


@njit(cache=True, fastmath=False)
def _component(a, b, D, W, S, trd, lam, G):
    # 2G D_ab + (K - 2G/3) trD delta_ab  (= 2G D* + K trD I)  + (W S - S W)_ab
    r = 2.0 * G * D[a, b]
    if a == b:
        r += lam * trd
    for c in range(3):
        r += W[a, c] * S[c, b] - S[a, c] * W[c, b]
    return r


@njit(cache=True, fastmath=False)
def elastic_rates(sigma, L, K, G, dsig):
    """Stress rate dsig [n, 6] (Pa/s) from sigma [n, 6] (Pa) and L [n, 3, 3] (1/s).

    K bulk and G shear modulus in Pa (float64).
    """
    n = sigma.shape[0]
    D = np.empty((3, 3))
    W = np.empty((3, 3))
    S = np.empty((3, 3))
    lam = K - 2.0 * G / 3.0
    for i in range(n):
        for a in range(3):
            for b in range(3):
                D[a, b] = 0.5 * (L[i, a, b] + L[i, b, a])
                W[a, b] = 0.5 * (L[i, a, b] - L[i, b, a])
        S[0, 0] = sigma[i, 0]
        S[1, 1] = sigma[i, 1]
        S[2, 2] = sigma[i, 2]
        S[1, 2] = S[2, 1] = sigma[i, 3]
        S[0, 2] = S[2, 0] = sigma[i, 4]
        S[0, 1] = S[1, 0] = sigma[i, 5]
        trd = D[0, 0] + D[1, 1] + D[2, 2]
        dsig[i, 0] = _component(0, 0, D, W, S, trd, lam, G)
        dsig[i, 1] = _component(1, 1, D, W, S, trd, lam, G)
        dsig[i, 2] = _component(2, 2, D, W, S, trd, lam, G)
        dsig[i, 3] = _component(1, 2, D, W, S, trd, lam, G)
        dsig[i, 4] = _component(0, 2, D, W, S, trd, lam, G)
        dsig[i, 5] = _component(0, 1, D, W, S, trd, lam, G)


def p_wave_speed(K, G, rho):
    """P-wave speed sqrt((K + 4G/3)/rho) in m/s."""
    return np.sqrt((K + 4.0 * G / 3.0) / rho)
