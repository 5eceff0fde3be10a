"""Unified model sigma = sigma_h + sigma_v (paper eq. 13; docs/method/constitutive_model.md §1).

One Numba call per stage for all particles: void ratio from density
(docs/method/constitutive_model.md §5, e = rho_s / rho - 1), the frictional rate (eqs. 3-7) and the total
stress. Also the stiffness figures the time-step control needs (docs/method/constitutive_model.md §7).
"""
import math

import numpy as np
from numba import njit

from .bagnold import bagnold_stress
from .hypoplastic import TR_TINY, density_function, rate_given_ie, hypoplastic_rate_scratch
from .intergranular import add_small_strain_damping, igs_rate_scratch
from .params import (I_BAGNOLD, I_IGS, I_IGS_DAMP, I_IGS_DAMP_TAU, I_IGS_MR, I_C1, I_C2, I_C3, I_C4, I_GAS_TRACE, I_KV,
                     I_RHO_S, I_TAN_AI)
from .voigt import from_33, to_33


@njit(cache=True, fastmath=False)
def _total_stress(sigma_h_p, l_p, prm, t33, v33, out_sigma_p):
    """sigma = sigma_h + sigma_v(D) of one particle (t33 holds sigma_h as 3x3 and is overwritten)."""
    if prm[I_BAGNOLD] != 0.0:
        tr_h = sigma_h_p[0] + sigma_h_p[1] + sigma_h_p[2]
        bagnold_stress(l_p, prm[I_KV], prm[I_TAN_AI], tr_h, prm[I_GAS_TRACE], v33)
        for i in range(3):
            for j in range(3):
                t33[i, j] += v33[i, j]
    from_33(t33, out_sigma_p)


@njit(cache=True, fastmath=False)
def constitutive_update(sigma_h, l, rho, rho_s, prm, out_dsig_h, out_sigma):
    """sigma_h [n,6], L [n,3,3], rho [n] -> dsigma_h/dt [n,6], sigma [n,6]."""
    t33 = np.empty((3, 3))
    r33 = np.empty((3, 3))
    v33 = np.empty((3, 3))
    d, w, ts = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))   # scratch, once per call
    for p in range(sigma_h.shape[0]):
        e = rho_s / rho[p] - 1.0                      # constitutive_model.md §5
        to_33(sigma_h[p], t33)
        hypoplastic_rate_scratch(t33, l[p], e, prm, r33, d, w, ts)
        from_33(r33, out_dsig_h[p])
        _total_stress(sigma_h[p], l[p], prm, t33, v33, out_sigma[p])


@njit(cache=True, fastmath=False)
def constitutive_update_igs(sigma_h, igs, sdamp, l, rho, rho_s, prm, out_dsig_h, out_digs, out_dsdamp,
                            out_sigma):
    """constitutive_update with the intergranular strain igs [n,6] (materials/intergranular.py):
    also its rate out_digs [n,6] (1/s). With igs_damping the total stress includes the
    small-strain damping stress sigma_d (intergranular.add_small_strain_damping): as is
    (sdamp, out_dsdamp of shape (0, 6)), or low-passed with the filter time tau = prm[I_IGS_DAMP_TAU]:
    the state sdamp [n,6] enters the total stress and out_dsdamp = (sigma_d - sdamp) / tau."""
    t33 = np.empty((3, 3))
    h33 = np.empty((3, 3))
    r33 = np.empty((3, 3))
    rh33 = np.empty((3, 3))
    v33 = np.empty((3, 3))
    a6 = np.empty(6)
    d, w, ts, l_eff = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    damp = prm[I_IGS_DAMP] > 0.0
    filtered = damp and sdamp.shape[0] == sigma_h.shape[0]
    inv_tau = 1.0 / prm[I_IGS_DAMP_TAU] if filtered else 0.0
    for p in range(sigma_h.shape[0]):
        e = rho_s / rho[p] - 1.0
        to_33(sigma_h[p], t33)
        to_33(igs[p], h33)
        igs_rate_scratch(t33, l[p], e, prm, h33, r33, rh33, d, w, ts, l_eff)
        from_33(r33, out_dsig_h[p])
        from_33(rh33, out_digs[p])
        if damp:                                   # sigma_d (materials/intergranular.py)
            r33[:, :] = 0.0
            add_small_strain_damping(t33, l[p], h33, prm, r33)
            if filtered:                           # Maxwell: the state enters, sigma_d drives it
                from_33(r33, a6)
                for k in range(6):
                    out_dsdamp[p, k] = (a6[k] - sdamp[p, k]) * inv_tau
                to_33(sdamp[p], r33)
            for i in range(3):
                for j in range(3):
                    t33[i, j] += r33[i, j]
        _total_stress(sigma_h[p], l[p], prm, t33, v33, out_sigma[p])


@njit(cache=True, fastmath=False)
def max_stiffness_rate(l, prm):
    """max_k |c_k| * max_i ||D_i|| (1/s): explicit stress-ODE stiffness (docs/method/constitutive_model.md §7)."""
    cmax = max(max(abs(prm[I_C1]), abs(prm[I_C2])), max(abs(prm[I_C3]), abs(prm[I_C4])))
    dmax = 0.0
    for p in range(l.shape[0]):
        s = 0.0
        for i in range(3):
            for j in range(3):
                dij = 0.5 * (l[p, i, j] + l[p, j, i])
                s += dij * dij
        dmax = max(dmax, math.sqrt(s))
    return cmax * dmax


@njit(cache=True, fastmath=False)
def uniaxial_modulus(t33, i_e, prm):
    return _uniaxial_modulus(t33, i_e, prm, np.zeros((3, 3)), np.empty((3, 3)))


@njit(cache=True, fastmath=False)
def _uniaxial_modulus(t33, i_e, prm, lu, r33):
    """Largest |dT_aa/d eps_aa| over uniaxial strain along x, y, z, both signs.

    This is the P-wave modulus M of eq. 3 at the current state (loading and
    unloading differ: the ||D|| term flips sign with the strain-rate sign).
    For Table 4 at K0 = 0.5 it gives M = 439 |tr T| on unloading along z and
    111 |tr T| on loading (docs/method/constitutive_model.md §7).
    """
    m = 0.0
    for a in range(3):
        for sgn in (-1.0, 1.0):
            lu[:, :] = 0.0
            lu[a, a] = sgn
            rate_given_ie(t33, lu, i_e, prm[I_C1], prm[I_C2], prm[I_C3], prm[I_C4], r33)
            m = max(m, abs(r33[a, a]))
    return m


@njit(cache=True, fastmath=False)
def p_wave_speed_bound(sigma_h, rho, prm):
    """max_i sqrt(M_i / rho_i) (m/s), M_i the state's uniaxial modulus, in closed form.

    For D = s e_a (x) e_a (s = +-1) eq. 3 gives T°_aa = s X + Y with
    X = c1 tr T + c2 T_aa^2 / tr T and Y = I_e (c3 (TT)_aa + c4 (T*T*)_aa) / tr T
    (the spin terms vanish), so max over s of |T°_aa| = |X| + |Y|: the same
    value as ``uniaxial_modulus`` without its six rate evaluations.
    """
    c1, c2, c3, c4 = prm[I_C1], prm[I_C2], prm[I_C3], prm[I_C4]
    t = np.empty((3, 3))
    ts = np.empty((3, 3))
    c2max = 0.0
    for p in range(sigma_h.shape[0]):
        to_33(sigma_h[p], t)
        tr_t = t[0, 0] + t[1, 1] + t[2, 2]
        if tr_t > -TR_TINY:
            continue                          # stress-free (or tensile): no frictional stiffness
        e = prm[I_RHO_S] / rho[p] - 1.0
        i_e = max(abs(density_function(tr_t, e, prm)), 1.0)
        for i in range(3):
            for j in range(3):
                ts[i, j] = t[i, j] - (tr_t / 3.0 if i == j else 0.0)
        for a in range(3):
            tt = t[a, 0] * t[0, a] + t[a, 1] * t[1, a] + t[a, 2] * t[2, a]
            tsts = ts[a, 0] * ts[0, a] + ts[a, 1] * ts[1, a] + ts[a, 2] * ts[2, a]
            X = c1 * tr_t + c2 * t[a, a] * t[a, a] / tr_t
            Y = i_e * (c3 * tt + c4 * tsts) / tr_t
            c2max = max(c2max, (abs(X) + abs(Y)) / rho[p])
    if prm[I_IGS] != 0.0:
        # intergranular strain: after a reversal the tangent is m_R L (materials/intergranular.py)
        c2max *= max(prm[I_IGS_MR], 1.0)
        if prm[I_IGS_DAMP] > 0.0 and prm[I_IGS_DAMP_TAU] > 0.0:
            # the low-passed damping is a Maxwell element: above its cut-off a spring of
            # (beta / tau) m_R L in parallel, so the fast waves are stiffer by that share
            c2max *= 1.0 + prm[I_IGS_DAMP] / prm[I_IGS_DAMP_TAU]
    return math.sqrt(c2max)
