"""Intergranular strain (Niemunis & Herle 1997) on top of Wu's hypoplasticity.

Why (docs/rest_state.md): eq. 3 is T° = L(T):D + N(T)||D||. The ||D|| term
does not change sign when D does, so a zero-mean strain cycle of any size
leaves a net stress change that a body in equilibrium undoes by compacting:
a simple-shear cycle of amplitude gamma_a compacts Table 4 sand by
de = -3.5 gamma_a per cycle, without threshold (scripts/ratchet_element.py).
Numerical noise of 1e-4 m/s in a resting SPH column is such a cycle at the
column's acoustic frequency, so every static body compacts without end.

The intergranular strain delta (a symmetric tensor, |delta| <= R) remembers
the recent strain path. With rho = |delta|/R, d = delta/|delta| (0 at delta = 0)
and the hypoplastic L, N of eq. 3 (I_e inside N):

    d:D > 0:  T° = [rho^chi m_T + (1 - rho^chi) m_R] L:D
                   + rho^chi (1 - m_T) (L:d)(d:D) + rho^chi N (d:D)
    d:D <= 0: T° = [rho^chi m_T + (1 - rho^chi) m_R] L:D
                   + rho^chi (m_R - m_T) (L:d)(d:D)
    delta° = D - rho^beta_r d (d:D)   if d:D > 0,   else D

(Jaumann rates for T and delta: dX/dt = X° + W X - X W). After a monotonic
strain of a few R the state is rho = 1, d = D/|D| and T° is eq. 3 exactly
(steady flow is unchanged); after a reversal the response is hypoelastic
(m_R L:D, no ||D|| term), so a cycle smaller than R does not ratchet.
L:X = c1 tr(T) X + c2 tr(T X) T / tr T for any symmetric X.
"""
import math

import numpy as np
from numba import njit

from .hypoplastic import TR_TINY, density_function
from .params import (I_C1, I_C2, I_C3, I_C4, I_IGS_BR, I_IGS_CHI, I_IGS_MR,
                     I_IGS_MT, I_IGS_R)


@njit(cache=True, fastmath=False)
def igs_rate_scratch(t33, l33, e, prm, h33, out_t, out_h, d, w, ts):
    """dT/dt and d(delta)/dt at one point (T, L, delta [3, 3]); d, w, ts: scratch [3, 3]."""
    for i in range(3):
        for j in range(3):
            d[i, j] = 0.5 * (l33[i, j] + l33[j, i])
            w[i, j] = 0.5 * (l33[i, j] - l33[j, i])
    # intergranular strain: direction, mobilisation rho, d:D
    nh = 0.0
    for i in range(3):
        for j in range(3):
            nh += h33[i, j] * h33[i, j]
    nh = math.sqrt(nh)
    inv_nh = 1.0 / nh if nh > 0.0 else 0.0
    hd = 0.0                                     # d:D
    for i in range(3):
        for j in range(3):
            hd += h33[i, j] * inv_nh * d[i, j]
    r = min(nh / prm[I_IGS_R], 1.0)
    r_chi = r ** prm[I_IGS_CHI]
    r_beta = r ** prm[I_IGS_BR]
    # delta rate (Jaumann) first: it needs no stress
    for i in range(3):
        for j in range(3):
            wt = 0.0
            for k in range(3):
                wt += w[i, k] * h33[k, j] - h33[i, k] * w[k, j]
            dh = d[i, j]
            if hd > 0.0:
                dh -= r_beta * h33[i, j] * inv_nh * hd
            out_h[i, j] = dh + wt
    tr_t = t33[0, 0] + t33[1, 1] + t33[2, 2]
    if abs(tr_t) < TR_TINY:
        out_t[:, :] = 0.0
        return
    c1, c2, c3, c4 = prm[I_C1], prm[I_C2], prm[I_C3], prm[I_C4]
    m_r, m_t = prm[I_IGS_MR], prm[I_IGS_MT]
    i_e = density_function(tr_t, e, prm)
    norm_d = 0.0
    tr_td = 0.0
    tr_th = 0.0
    for i in range(3):
        for j in range(3):
            norm_d += d[i, j] * d[i, j]
            tr_td += t33[i, j] * d[j, i]
            tr_th += t33[i, j] * h33[j, i] * inv_nh
    ts[:, :] = t33
    third = tr_t / 3.0
    for i in range(3):
        ts[i, i] -= third
    f1 = r_chi * m_t + (1.0 - r_chi) * m_r        # multiplier of L:D
    if hd > 0.0:
        f2 = r_chi * (1.0 - m_t) * hd              # multiplier of L:d
        f3 = r_chi * hd                            # multiplier of N
    else:
        f2 = r_chi * (m_r - m_t) * hd
        f3 = 0.0
    k_lin = c1 * tr_t
    k_n = f3 * i_e / tr_t
    for i in range(3):
        for j in range(i, 3):
            tt = 0.0
            tst = 0.0
            wt = 0.0
            for k in range(3):
                tt += t33[i, k] * t33[k, j]
                tst += ts[i, k] * ts[k, j]
                wt += w[i, k] * t33[k, j] - t33[i, k] * w[k, j]
            ld = k_lin * d[i, j] + c2 * tr_td / tr_t * t33[i, j]             # L:D
            lh = k_lin * h33[i, j] * inv_nh + c2 * tr_th / tr_t * t33[i, j]  # L:d
            v = f1 * ld + f2 * lh + k_n * (c3 * tt + c4 * tst) + wt
            out_t[i, j] = v
            out_t[j, i] = v


@njit(cache=True, fastmath=False)
def igs_rate(t33, l33, e, prm, h33, out_t, out_h):
    """igs_rate_scratch with its own scratch (tests, element scripts)."""
    igs_rate_scratch(t33, l33, e, prm, h33, out_t, out_h,
                     np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)))


@njit(cache=True, fastmath=False)
def clip_intergranular(igs, r_max):
    """|delta| <= R after an explicit step (the exact flow keeps it there; a finite step may
    overshoot by O(dt)). igs [n, 6] Voigt; returns the number of rows clipped."""
    n_clip = 0
    for p in range(igs.shape[0]):
        s = 0.0
        for k in range(3):
            s += igs[p, k] * igs[p, k]
        for k in range(3, 6):
            s += 2.0 * igs[p, k] * igs[p, k]
        nrm = math.sqrt(s)
        if nrm > r_max:
            f = r_max / nrm
            for k in range(6):
                igs[p, k] *= f
            n_clip += 1
    return n_clip

