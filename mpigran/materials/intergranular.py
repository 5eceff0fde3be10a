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

Small-strain damping (``igs_damping`` = beta > 0, off by default): inside the elastic range
the model is hypoelastic and dissipates nothing, so a resting deposit rings with only the
numerical viscosities' damping (docs/rest_state.md §3: zeta ~ 1.2 % at 20 Hz). Sands dissipate
~1-3 % per cycle at strains below 1e-5 (the minimum damping ratio D_min of resonant-column
tests). With ``igs_damping`` the total stress gains the Rayleigh (stiffness-proportional)
viscous stress of the elastic tangent,

    sigma_d = beta (1 - rho^chi) m_R L:D,     damping ratio zeta = pi f beta at frequency f,

the standard Rayleigh damping of dynamic soil analyses, faded out as the intergranular strain
mobilises: in monotonic flow rho -> 1 and sigma_d -> 0, so steady and slow flow keep eq. 3.
It takes no spin, so a rigid rotation is not damped. As is it is an instantaneous stress, like
sigma_v (time-step bound: ``damping_viscosity``); with ``igs_damping_cutoff`` it is low-passed
(materials/unified.constitutive_update_igs: a Maxwell element, the evolved field sdamp).
"""
import math

import numpy as np
from numba import njit

from .hypoplastic import _rate_given_ie, density_function
from .params import (I_C1, I_C2, I_C3, I_C4, I_IGS_BR, I_IGS_CHI, I_IGS_DAMP, I_IGS_MR,
                     I_IGS_MT, I_IGS_R)


@njit(cache=True, fastmath=False)
def igs_rate_scratch(t33, l33, e, prm, h33, out_t, out_h, d, w, ts, l_eff):
    """dT/dt and d(delta)/dt at one point (T, L, delta [3, 3]); d, w, ts, l_eff: scratch [3, 3]."""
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
    # T° = L:(f1 D + f2 d) + f3 I_e N + spin. L: is linear, so this is eq. 3's rate for the
    # velocity gradient L_eff = f1 D + f2 d + W with the density factor f3 I_e / |f1 D + f2 d|.
    f1 = r_chi * prm[I_IGS_MT] + (1.0 - r_chi) * prm[I_IGS_MR]
    if hd > 0.0:
        f2 = r_chi * (1.0 - prm[I_IGS_MT]) * hd
        f3 = r_chi * hd
    else:
        f2 = r_chi * (prm[I_IGS_MR] - prm[I_IGS_MT]) * hd
        f3 = 0.0
    n_eff = 0.0
    for i in range(3):
        for j in range(3):
            de = f1 * d[i, j] + f2 * h33[i, j] * inv_nh
            n_eff += de * de
            l_eff[i, j] = de + w[i, j]
    n_eff = math.sqrt(n_eff)
    tr_t = t33[0, 0] + t33[1, 1] + t33[2, 2]
    # on loading |f1 D + f2 d| >= |D| > 0 (f1 >= m_T, |f2| <= (m_T - 1)|D|), so the division is safe
    i_e = f3 * density_function(tr_t, e, prm) / n_eff if f3 > 0.0 else 0.0
    _rate_given_ie(t33, l_eff, i_e, prm[I_C1], prm[I_C2], prm[I_C3], prm[I_C4], out_t, d, w, ts)


@njit(cache=True, fastmath=False)
def igs_rate(t33, l33, e, prm, h33, out_t, out_h):
    """igs_rate_scratch with its own scratch (tests, element scripts)."""
    igs_rate_scratch(t33, l33, e, prm, h33, out_t, out_h,
                     np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)))


@njit(cache=True, fastmath=False)
def voigt_norm(a):
    """|a| of a symmetric tensor in Voigt form [6] (off-diagonals counted twice)."""
    s = 0.0
    for k in range(3):
        s += a[k] * a[k]
    for k in range(3, 6):
        s += 2.0 * a[k] * a[k]
    return math.sqrt(s)


@njit(cache=True, fastmath=False)
def clip_intergranular(igs, r_max):
    """|delta| <= R after an explicit step (the exact flow keeps it there; a finite step may
    overshoot by O(dt)). igs [n, 6] Voigt; returns the number of rows clipped."""
    n_clip = 0
    for p in range(igs.shape[0]):
        nrm = voigt_norm(igs[p])
        if nrm > r_max:
            f = r_max / nrm
            for k in range(6):
                igs[p, k] *= f
            n_clip += 1
    return n_clip


@njit(cache=True, fastmath=False)
def add_small_strain_damping(t33, l33, h33, prm, out33):
    """out33 += beta (1 - rho^chi) m_R L:D at one point (see the module docstring); T, L, delta,
    out [3, 3]. Nothing for beta = 0 or a stress-free point (no elastic stiffness)."""
    beta = prm[I_IGS_DAMP]
    if beta <= 0.0:
        return
    tr_t = t33[0, 0] + t33[1, 1] + t33[2, 2]
    if tr_t >= 0.0:
        return
    nh = 0.0
    for i in range(3):
        for j in range(3):
            nh += h33[i, j] * h33[i, j]
    r = min(math.sqrt(nh) / prm[I_IGS_R], 1.0)
    f = beta * (1.0 - r ** prm[I_IGS_CHI]) * prm[I_IGS_MR]
    if f <= 0.0:
        return
    tr_td = 0.0
    for i in range(3):
        for j in range(3):
            tr_td += t33[i, j] * 0.5 * (l33[i, j] + l33[j, i])
    a = f * prm[I_C1] * tr_t
    b = f * prm[I_C2] * tr_td / tr_t
    for i in range(3):
        for j in range(3):
            out33[i, j] += a * 0.5 * (l33[i, j] + l33[j, i]) + b * t33[i, j]


@njit(cache=True, fastmath=False)
def damping_viscosity(sigma_h, igs, rho, prm):
    """max_i beta (1 - rho_i^chi) m_R (|c1| |tr T_i| + |c2| g_i^2 / |tr T_i|) / rho_i (m^2/s), g_i
    a Gershgorin bound on T_i's largest principal magnitude: a bound on the acoustic tensor of
    ``add_small_strain_damping``, v . sigma_d(sym(v (x) n)) . n / rho for unit n, v (the
    modulus of the viscous P and S modes; with T:D = v . T . n it is at most c1 tr T + c2
    (v . T . n)^2 / tr T), for the explicit limit dt <= visc_C h^2 / nu. For a Newtonian
    stress 2 mu D this measure is 2 mu / rho, twice Morris et al.'s nu, so visc_C = 0.125
    keeps a factor 2 of margin. sigma_h, igs [n, 6] Voigt (xx, yy, zz, yz, xz, xy)."""
    beta = prm[I_IGS_DAMP]
    if beta <= 0.0:
        return 0.0
    k = beta * prm[I_IGS_MR]
    c1, c2 = abs(prm[I_C1]), abs(prm[I_C2])
    m = 0.0
    for p in range(sigma_h.shape[0]):
        t = sigma_h[p]
        tr_t = t[0] + t[1] + t[2]
        if tr_t >= 0.0:
            continue
        g = max(abs(t[0]) + abs(t[5]) + abs(t[4]),
                max(abs(t[1]) + abs(t[5]) + abs(t[3]), abs(t[2]) + abs(t[4]) + abs(t[3])))
        r = min(voigt_norm(igs[p]) / prm[I_IGS_R], 1.0)
        m = max(m, k * (1.0 - r ** prm[I_IGS_CHI]) * (c1 * (-tr_t) + c2 * g * g / (-tr_t)) / rho[p])
    return m
