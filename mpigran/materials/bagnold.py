"""Collisional stress: extended 3-D Bagnold rheology (paper eq. 12; docs/method/constitutive_model.md §4).

sigma_v = -(4 k_v / tan alpha_i) J2 I + 4 k_v sqrt(J2) D*,  J2 = 1/2 D*:D*.
Algebraic in the current D (no history). Gasified-particle rule (docs/method/constitutive_model.md §4):
the isotropic part is dropped where tr D > 0 and |tr sigma_h| < gasified_trace,
because there it does negative work on a dilating particle and blows it up.
"""
import math

import numpy as np
from numba import njit

from .params import I_BAGNOLD, I_GAS_TRACE, I_KV, I_TAN_AI


DILATION_TOL = 1e-9     # tr D / ||D|| below this counts as isochoric (round-off)


@njit(cache=True, fastmath=False)
def _dev_rate(l33, dstar):
    """D* = dev(sym L) into dstar [3,3]; returns (tr D, J2)."""
    tr_d = l33[0, 0] + l33[1, 1] + l33[2, 2]
    j2 = 0.0
    for i in range(3):
        for j in range(3):
            dstar[i, j] = 0.5 * (l33[i, j] + l33[j, i])
        dstar[i, i] -= tr_d / 3.0
    for i in range(3):
        for j in range(3):
            j2 += 0.5 * dstar[i, j] * dstar[i, j]
    return tr_d, j2


@njit(cache=True, fastmath=False)
def bagnold_stress(l33, k_v, tan_alpha_i, trace_sigma_h, gasified_trace, out33):
    """sigma_v [3,3] (Pa) from L [3,3] (1/s); see module docstring."""
    tr_d, j2 = _dev_rate(l33, out33)
    iso = -(4.0 * k_v / tan_alpha_i) * j2
    # "dilating" means tr D > 0 beyond round-off: an isochoric SPH gradient has
    # |tr D| ~ 1e-16 ||D|| of either sign, which must not switch the rule on and off
    norm_d = math.sqrt(2.0 * j2 + tr_d * tr_d / 3.0)
    if tr_d > DILATION_TOL * norm_d and abs(trace_sigma_h) < gasified_trace:
        iso = 0.0                      # gasified and dilating (constitutive_model.md §4)
    dev = 4.0 * k_v * math.sqrt(j2)
    for i in range(3):
        for j in range(3):
            out33[i, j] *= dev
        out33[i, i] += iso


@njit(cache=True, fastmath=False)
def bagnold_stresses(l, sigma_h, prm, out):
    """Array kernel: L [n,3,3], sigma_h [n,6] -> sigma_v [n,6] Voigt (Pa).

    Writes zeros when the material has bagnold = False.
    """
    s33 = np.empty((3, 3))
    on = prm[I_BAGNOLD] != 0.0
    for p in range(l.shape[0]):
        if not on:
            out[p, :] = 0.0
            continue
        tr_h = sigma_h[p, 0] + sigma_h[p, 1] + sigma_h[p, 2]
        bagnold_stress(l[p], prm[I_KV], prm[I_TAN_AI], tr_h, prm[I_GAS_TRACE], s33)
        out[p, 0] = s33[0, 0]
        out[p, 1] = s33[1, 1]
        out[p, 2] = s33[2, 2]
        out[p, 3] = s33[1, 2]
        out[p, 4] = s33[0, 2]
        out[p, 5] = s33[0, 1]


@njit(cache=True, fastmath=False)
def shear_viscosity(l33, k_v, dstar):
    """eta = 2 k_v sqrt(J2(D)) (Pa s) of L [3,3] (1/s); dstar [3,3] is scratch."""
    _, j2 = _dev_rate(l33, dstar)
    return 2.0 * k_v * math.sqrt(j2)


@njit(cache=True, fastmath=False)
def equivalent_viscosity(l, k_v, out):
    """eta = 2 k_v sqrt(J2) (Pa s, paper section 5.2): L [n,3,3] -> out [n]."""
    dstar = np.empty((3, 3))
    for p in range(l.shape[0]):
        out[p] = shear_viscosity(l[p], k_v, dstar)
