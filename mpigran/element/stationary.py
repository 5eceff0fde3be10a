"""Stationary state of isochoric simple shear (docs/method/scenes.md §3).

Eq. 3 is homogeneous of degree 1 in T, so under a fixed L only the stress
*direction* N = T / |tr T| has an attractor; for a given I_e the magnitude
then grows or decays at the rate lambda(I_e) = -tr f(N) per unit shear strain
(f = dT/dgamma at L_xz = 1). The stationary state is lambda(I_ss) = 0; I_ss
depends only on c1..c4. The void ratio that gives it at stress measure s is
e_ss(s) = e_crt(s) - D_ss (e_crt(s) - e_min), D_ss = (I_ss - 1)/(a(s) - 1).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

from ..materials.hypoplastic import rate_given_ie
from ..materials.params import I_EMIN, I_EPS_CRT, I_P1, I_P2, I_P3, I_Q1, I_Q2, I_Q3, pack

_L = np.zeros((3, 3))
_L[0, 2] = 1.0           # unit simple shear, v_x = z
_COMP = ((0, 0), (1, 1), (2, 2), (0, 2))   # in-plane + sigma_yy; yz, xy stay 0


def _f(n4, i_e, c):
    """dT/dgamma at T = N (n_xx, n_yy, n_zz, n_xz) for unit simple shear."""
    t33 = np.zeros((3, 3))
    for k, (i, j) in enumerate(_COMP):
        t33[i, j] = t33[j, i] = n4[k]
    r33 = np.empty((3, 3))
    rate_given_ie(t33, _L, i_e, c[0], c[1], c[2], c[3], r33)
    return np.array([r33[i, j] for i, j in _COMP])


def _direction(i_e, c, n_start):
    """Attractor of dN/dgamma = f(N) + N tr f(N) (tr N = -1), then polished."""
    def rhs(_, n):
        fn = _f(n, i_e, c)
        return fn + n * (fn[0] + fn[1] + fn[2])
    n = solve_ivp(rhs, (0.0, 5.0), n_start, method="Radau", rtol=1e-10, atol=1e-12).y[:, -1]

    def res(x):   # 3 free components, n_zz = -1 - n_xx - n_yy
        nn = np.array([x[0], x[1], -1.0 - x[0] - x[1], x[2]])
        r = rhs(0.0, nn)
        return [r[0], r[1], r[3]]
    x, _, ok, _ = fsolve(res, [n[0], n[1], n[3]], xtol=1e-14, full_output=True)
    if ok == 1:
        n = np.array([x[0], x[1], -1.0 - x[0] - x[1], x[2]])
    return n


def growth_rate(i_e, c, n_start=None):
    """lambda(I_e): d ln|tr T| / d gamma at the direction attractor, and N."""
    if n_start is None:
        n_start = np.array([-1.0, -1.0, -1.0, 0.0]) / 3.0
    n = _direction(i_e, c, n_start)
    fn = _f(n, i_e, c)
    return -(fn[0] + fn[1] + fn[2]), n


def _solve_stationary(c):
    """f(N; I) = 0 for (n_xx, n_yy, n_xz, I) by Newton (fsolve), started from
    the direction attractor at I = 0.9; bisection on lambda(I) as fallback."""
    _, n0 = growth_rate(0.9, c)

    def res(x):
        nn = np.array([x[0], x[1], -1.0 - x[0] - x[1], x[2]])
        return _f(nn, x[3], c)
    x, _, ok, _ = fsolve(res, [n0[0], n0[1], n0[3], 0.9], xtol=1e-14, full_output=True)
    # accept on the residual (ok == 3 only means xtol could not be met)
    if 0.0 < x[3] < 1.0 and np.max(np.abs(res(x))) < 1e-10:
        return float(x[3]), np.array([x[0], x[1], -1.0 - x[0] - x[1], x[2]])
    lam = lambda i: growth_rate(i, c)[0]
    lo, hi = 0.3, 0.9999
    if not lam(lo) * lam(hi) < 0.0:
        raise RuntimeError(f"no stationary I_e in [{lo}, {hi}] for c = {c}")
    i_ss = brentq(lam, lo, hi, xtol=1e-13, rtol=1e-13)
    return i_ss, growth_rate(i_ss, c)[1]


def stationary_state(material: dict) -> dict:
    """I_ss, mu_ss = sigma_xz/|sigma_zz|, tau_over_p, q_over_p, e_ss_low (s -> 0)."""
    prm = pack(material)
    c = (material["c1"], material["c2"], material["c3"], material["c4"])
    i_ss, n = _solve_stationary(c)
    tr = n[0] + n[1] + n[2]
    dev = n[:3] - tr / 3.0
    q = math.sqrt(1.5 * (dev @ dev) + 3.0 * n[3] ** 2)
    return dict(I_ss=i_ss, mu_ss=n[3] / abs(n[2]), tau_over_p=n[3] / (-tr / 3.0),
                q_over_p=q / (-tr / 3.0), direction=n, e_ss_low=e_ss(material, 0.0, i_ss, prm))


def e_ss(material: dict, s_pa: float, i_ss=None, prm=None) -> float:
    """Stationary void ratio at stress measure s = |tr T| (Pa), docs/method/scenes.md §3."""
    if prm is None:
        prm = pack(material)
    if i_ss is None:
        i_ss = stationary_state(material)["I_ss"]
    a = prm[I_Q1] + prm[I_Q2] * math.exp(prm[I_Q3] * s_pa)
    e_min = prm[I_EMIN]
    e_crt = max(prm[I_P1] + prm[I_P2] * math.exp(prm[I_P3] * s_pa), e_min + prm[I_EPS_CRT])
    d_ss = (i_ss - 1.0) / (a - 1.0)
    return e_crt - d_ss * (e_crt - e_min)
