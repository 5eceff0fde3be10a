"""Frictional stress rate: hypoplasticity with critical state (paper eqs. 3-7).

Eq. 3 (Jaumann rate), eq. 4 (objective update dT/dt = T° + W T - T W) and
the density function eqs. 5-7, with the conventions and guards of
docs/method/constitutive_model.md §3 and §6:
s = |tr T| (Pa; p3, q3 in 1/Pa), e_crt,eff = max(e_crt, e_min + eps_crt),
tension cut-off to the isotropic seed -p_seed I (never T = 0).
"""
import math

import numpy as np
from numba import njit

from .params import (I_C1, I_C2, I_C3, I_C4, I_EMIN, I_EPS_CRT, I_P1, I_P2,
                     I_P3, I_Q1, I_Q2, I_Q3)
from .voigt import from_33, is_tensile6, to_33

# |tr T| below this (Pa) counts as stress-free: eq. 3 divides by tr T, and
# every term is proportional to T, so the rate there is zero.
TR_TINY = 1e-30
DENOM_TINY = 1e-12   # floor of e_crt,eff - e_min if a job sets eps_crt = 0


@njit(cache=True, fastmath=False)
def density_function(tr_t, e, prm):
    """I_e of eqs. 5-7 at stress measure s = |tr T| (Pa) and void ratio e."""
    s = abs(tr_t)
    e_min = prm[I_EMIN]
    a = prm[I_Q1] + prm[I_Q2] * math.exp(prm[I_Q3] * s)          # eq. 7
    e_crt = prm[I_P1] + prm[I_P2] * math.exp(prm[I_P3] * s)      # eq. 7
    e_crt = max(e_crt, e_min + prm[I_EPS_CRT])                   # guard, constitutive_model.md §6.3
    d_c = (e_crt - e) / max(e_crt - e_min, DENOM_TINY)           # eq. 6
    return (a - 1.0) * d_c + 1.0                                 # eq. 5


@njit(cache=True, fastmath=False)
def rate_given_ie(t33, l33, i_e, c1, c2, c3, c4, out33):
    """dT/dt of eqs. 3-4 for a given density factor I_e (written to out33)."""
    _rate_given_ie(t33, l33, i_e, c1, c2, c3, c4, out33,
                   np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)))


@njit(cache=True, fastmath=False)
def _rate_given_ie(t33, l33, i_e, c1, c2, c3, c4, out33, d, w, ts):
    """rate_given_ie with caller-owned scratch d, w, ts [3, 3] (no allocation per particle)."""
    tr_t = t33[0, 0] + t33[1, 1] + t33[2, 2]
    if abs(tr_t) < TR_TINY:
        out33[:, :] = 0.0
        return
    for i in range(3):
        for j in range(3):
            d[i, j] = 0.5 * (l33[i, j] + l33[j, i])
            w[i, j] = 0.5 * (l33[i, j] - l33[j, i])
    norm_d = 0.0
    tr_td = 0.0
    for i in range(3):
        for j in range(3):
            norm_d += d[i, j] * d[i, j]
            tr_td += t33[i, j] * d[j, i]
    norm_d = math.sqrt(norm_d)
    ts[:, :] = t33         # deviator T*
    third = tr_t / 3.0
    for i in range(3):
        ts[i, i] -= third
    k_lin = c1 * tr_t
    k_t = c2 * tr_td / tr_t
    k_nl = norm_d * i_e / tr_t
    # T, T*, D symmetric and W antisymmetric (exactly, as built above) make the
    # rate symmetric term by term, so the lower triangle is the mirror of the upper
    # bit for bit: compute 6 entries, not 9.
    for i in range(3):
        for j in range(i, 3):
            tt = 0.0
            tst = 0.0
            wt = 0.0
            for k in range(3):
                tt += t33[i, k] * t33[k, j]
                tst += ts[i, k] * ts[k, j]
                wt += w[i, k] * t33[k, j] - t33[i, k] * w[k, j]
            r = (k_lin * d[i, j] + k_t * t33[i, j]
                 + k_nl * (c3 * tt + c4 * tst) + wt)
            out33[i, j] = r
            out33[j, i] = r


@njit(cache=True, fastmath=False)
def hypoplastic_rate(t33, l33, e, prm, out33):
    """dT/dt (eqs. 3-7) at one point: T [3,3] Pa, L [3,3] 1/s, void ratio e."""
    tr_t = t33[0, 0] + t33[1, 1] + t33[2, 2]
    i_e = density_function(tr_t, e, prm)
    rate_given_ie(t33, l33, i_e, prm[I_C1], prm[I_C2], prm[I_C3], prm[I_C4], out33)


@njit(cache=True, fastmath=False)
def hypoplastic_rate_scratch(t33, l33, e, prm, out33, d, w, ts):
    """hypoplastic_rate with caller-owned scratch (array kernels: one allocation per call)."""
    tr_t = t33[0, 0] + t33[1, 1] + t33[2, 2]
    i_e = density_function(tr_t, e, prm)
    _rate_given_ie(t33, l33, i_e, prm[I_C1], prm[I_C2], prm[I_C3], prm[I_C4], out33, d, w, ts)


@njit(cache=True, fastmath=False)
def hypoplastic_rates(sigma_h, l, e, prm, dsig):
    """Array kernel: sigma_h [n,6] Voigt, L [n,3,3], e [n] -> dsig [n,6] (Pa/s)."""
    t33 = np.empty((3, 3))
    r33 = np.empty((3, 3))
    for p in range(sigma_h.shape[0]):
        to_33(sigma_h[p], t33)
        hypoplastic_rate(t33, l[p], e[p], prm, r33)
        from_33(r33, dsig[p])


@njit(cache=True, fastmath=False)
def needs_cutoff(v6, p_tol):
    """Cut-off test (constitutive_model.md §6.2): tr T >= -p_tol, a tensile principal stress, or non-finite."""
    tr_t = v6[0] + v6[1] + v6[2]
    if not (tr_t < -p_tol):          # also catches NaN
        return True
    return is_tensile6(v6)


@njit(cache=True, fastmath=False)
def reset_to_seed(v6, p_seed):
    """Voigt stress v6 [6] := the seed -p_seed I."""
    for k in range(3):
        v6[k] = -p_seed
    for k in range(3, 6):
        v6[k] = 0.0


@njit(cache=True, fastmath=False)
def apply_tension_cutoff(sigma_h, p_tol, p_seed):
    """Reset cut-off points of sigma_h [n,6] to the seed -p_seed I; return count."""
    count = 0
    for p in range(sigma_h.shape[0]):
        if needs_cutoff(sigma_h[p], p_tol):
            reset_to_seed(sigma_h[p], p_seed)
            count += 1
    return count


@njit(cache=True, fastmath=False)
def apply_rankine_cutoff(sigma_h, p_tol, p_seed, k_a):
    """Cut-off that keeps the major compression (docs/rest_state.md, "toe").

    For each cut-off point of sigma_h [n,6] (``needs_cutoff``) with principal
    values l1 <= l2 <= l3 (l1 the most compressive): if l1 < -p_tol, every
    tensile principal value is replaced by k_a l1, the least compression the
    friction angle allows beside l1 (active Rankine state,
    k_a = (1 - sin phi) / (1 + sin phi)); the principal directions and the
    compressive values are kept. Otherwise (no compression to keep, or a
    non-finite stress) the point is reset to the seed -p_seed I as in
    ``apply_tension_cutoff``. Returns (clipped, reset) counts.
    """
    clipped = 0
    reset = 0
    t33 = np.empty((3, 3))
    for p in range(sigma_h.shape[0]):
        v6 = sigma_h[p]
        if not needs_cutoff(v6, p_tol):
            continue
        finite = True
        for k in range(6):
            if not math.isfinite(v6[k]):
                finite = False
        keep = False
        if finite:
            to_33(v6, t33)
            lam, vec = np.linalg.eigh(t33)       # ascending: lam[0] most compressive
            if lam[0] < -p_tol:
                keep = True
                for k in range(1, 3):
                    if lam[k] > 0.0:
                        lam[k] = k_a * lam[0]
                for i in range(3):
                    for j in range(3):
                        t33[i, j] = (vec[i, 0] * lam[0] * vec[j, 0] + vec[i, 1] * lam[1] * vec[j, 1]
                                     + vec[i, 2] * lam[2] * vec[j, 2])
                from_33(t33, v6)
        if keep:
            clipped += 1
        else:
            reset_to_seed(v6, p_seed)
            reset += 1
    return clipped, reset
