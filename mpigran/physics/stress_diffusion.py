"""Diffusion of the frictional stress, exact for linear fields (numerics.delta_stress; docs/rest_state.md §3).

A deposit left by a flow keeps a particle-scale pattern of stress: in the 4 mm collapse at
rest, sigma_zz alternates between rows (-644, -38, -224, -7 ... Pa against an overburden of
-181 ... -12 Pa). The MLS filter removes it but moves a resting body off equilibrium at every
pass (docs/rest_state.md §1). This is the delta-SPH diffusion term of Molteni & Colagrossi
(2009) and Antuono et al. (2010), written for density there and applied here to each Voigt
component s of sigma_h:

    ds_i/dt += delta h c  sum_j V_j psi_ij . grad_i W_ij,
    psi_ij = 2 (s_j - s_i) (x_j - x_i) / |x_j - x_i|^2 - (grad s_i + grad s_j),

with grad s the first-order consistent (renormalised) gradient. For a field that is linear in
space, each pair's psi_ij . grad_i W_ij is zero, whatever the neighbourhood. A geostatic body,
a layer's stress on an incline, or the linear part of any smooth field therefore gets no rate,
also at a free surface or next to a wall. Only the curvature and the noise diffuse: a 2 dx
pattern decays at a rate of order delta c / h.

Pairs are granular-granular only, both for the gradient and for the diffusion. The walls'
dummy stress is an extrapolation of the material's, not material, so no flux crosses a wall.
The gradient is renormalised with the granular neighbours' own matrix A_g (exactness needs
the same pairs as the sum), by ``renormalisation.renormalise`` and its near-singular test. A
particle whose A_g falls back there gets no gradient and takes part in no pair. This happens to a particle with too few granular neighbours, e.g. a spray
particle. The rows of Voigt components that a 2-D run does not use (yz, xy) stay zero.

Arrays: x [row, dim], m, rho, kind [row], s = sigma_h [row, 6]; grad [row, 6, dim]; ok [row]
int8; ds [n_owned, 6] (the rate, added to).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..kernels import grad_factor, kernel_constants
from ..particles import GRANULAR
from .renormalisation import COND_MAX, DET_MIN, renormalise



@njit(cache=True, fastmath=False)
def _gradient_sums(pi, pj, x, m, rho, kind, s, n_owned, inv_h, fac, Ag, grad):
    """Over granular pairs: A_g [n_owned, dim, dim] = sum_j V_j (x_j - x_i) (x) grad_i W_ij and
    grad [n_owned, 6, dim] = sum_j V_j (s_j - s_i) grad_i W_ij (uncorrected; ``_solve`` corrects)."""
    dim = x.shape[1]
    nc = s.shape[1]
    Ag[:n_owned] = 0.0
    grad[:n_owned] = 0.0
    g = np.empty(3)
    d = np.empty(3)
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        if kind[i] != GRANULAR or kind[j] != GRANULAR:
            continue
        r2 = 0.0
        for a in range(dim):
            d[a] = x[j, a] - x[i, a]           # x_j - x_i
            r2 += d[a] * d[a]
        f = grad_factor(r2, inv_h, fac)
        for a in range(dim):
            g[a] = -f * d[a]                   # grad_i W_ij = f (x_i - x_j)
        vj = m[j] / rho[j]
        jo = j < n_owned
        vi = m[i] / rho[i]
        for a in range(dim):
            for b in range(dim):
                # both factors flip sign for the j side: A_g keeps its sign
                Ag[i, a, b] += vj * d[a] * g[b]
                if jo:
                    Ag[j, a, b] += vi * d[a] * g[b]
        for c in range(nc):
            ds = s[j, c] - s[i, c]
            if ds == 0.0:
                continue
            for b in range(dim):
                grad[i, c, b] += vj * ds * g[b]
                if jo:
                    grad[j, c, b] += vi * ds * g[b]   # (s_i - s_j)(grad_j W_ji) = same product


@njit(cache=True, fastmath=False)
def _solve(M, fallback, kind, n_owned, grad, ok):
    """grad_i = M_i rhs_i per component (M = A_g^-T from renormalise) where A_g is regular; else
    no gradient (ok 0)."""
    nc = grad.shape[1]
    dim = grad.shape[2]
    r = np.empty(3)
    for i in range(n_owned):
        ok[i] = 1 if kind[i] == GRANULAR and fallback[i] == 0 else 0
        for c in range(nc):
            for a in range(dim):
                r[a] = grad[i, c, a]
            for a in range(dim):
                y = 0.0
                if ok[i]:
                    for b in range(dim):
                        y += M[i, a, b] * r[b]
                grad[i, c, a] = y


@njit(cache=True, fastmath=False)
def _diffuse(pi, pj, x, m, rho, kind, s, grad, ok, n_owned, coef, inv_h, fac, ds_out):
    """ds_out [n_owned, 6] += coef sum_j V_j psi_ij . grad_i W_ij (module doc); pairs of two ok rows."""
    dim = x.shape[1]
    nc = s.shape[1]
    d = np.empty(3)
    g = np.empty(3)
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        if kind[i] != GRANULAR or kind[j] != GRANULAR or ok[i] == 0 or ok[j] == 0:
            continue
        r2 = 0.0
        for a in range(dim):
            d[a] = x[j, a] - x[i, a]
            r2 += d[a] * d[a]
        if r2 == 0.0:
            continue
        f = grad_factor(r2, inv_h, fac)
        if f == 0.0:
            continue
        for a in range(dim):
            g[a] = -f * d[a]
        dg = 0.0                                # (x_j - x_i) . grad_i W_ij
        for a in range(dim):
            dg += d[a] * g[a]
        jo = j < n_owned
        cj = coef * m[j] / rho[j]
        ci = coef * m[i] / rho[i]
        for c in range(nc):
            q = 2.0 * (s[j, c] - s[i, c]) * dg / r2
            for a in range(dim):
                q -= (grad[i, c, a] + grad[j, c, a]) * g[a]
            ds_out[i, c] += cj * q
            if jo:
                ds_out[j, c] -= ci * q          # psi_ji = psi_ij, grad_j W_ji = -grad_i W_ij


def sigma_gradient(pi, pj, x, m, rho, kind, s, n_owned, inv_h, fac, grad, ok, Ag=None, M=None, fallback=None):
    """grad [n_owned, 6, dim] = the renormalised gradient of s over granular pairs, ok [n_owned]
    = 1 where it exists; Ag, M [>= n_owned, dim, dim] and fallback [>= n_owned] are optional scratch."""
    dim = x.shape[1]
    if Ag is None:
        Ag, M, fallback = np.zeros((n_owned, dim, dim)), np.zeros((n_owned, dim, dim)), np.zeros(n_owned, np.int8)
    Ag, M, fallback = Ag[:n_owned], M[:n_owned], fallback[:n_owned]
    _gradient_sums(pi, pj, x, m, rho, kind, s, n_owned, inv_h, fac, Ag, grad)
    renormalise(Ag, DET_MIN, COND_MAX, M, fallback)
    _solve(M, fallback, kind, n_owned, grad, ok)


class StressDiffusion:
    """The two pair passes and their scratch, per rank (physics/rates.py calls ``add_rate``)."""

    def __init__(self, dim, h, delta, c):
        self.dim = dim
        self.coef = float(delta) * float(h) * float(c)     # delta h c, m^2/s
        self.inv_h, self.fac = kernel_constants(float(h), dim)
        self._n = -1

    def fields(self):
        return ["grad_sigma_h", "sdiff_ok"]

    def gradient(self, pi, pj, p):
        n = p.n_owned
        if n > self._n:
            cap = n + n // 4 + 16
            self._Ag = np.zeros((cap, self.dim, self.dim))   # [particle, dim, dim] A_g
            self._M = np.zeros((cap, self.dim, self.dim))    # [particle, dim, dim] A_g^-T
            self._fb = np.zeros(cap, np.int8)                # [particle] 1: A_g near singular
            self._n = cap
        sigma_gradient(pi, pj, p.x, p.m, p.rho, p.kind, p.sigma_h, n, self.inv_h, self.fac,
                       p.grad_sigma_h, p.sdiff_ok, self._Ag, self._M, self._fb)

    def add_rate(self, pi, pj, p):
        """dsigma_h of the owned rows += the diffusion (ghost grad_sigma_h, sdiff_ok refreshed)."""
        _diffuse(pi, pj, p.x, p.m, p.rho, p.kind, p.sigma_h, p.grad_sigma_h, p.sdiff_ok, p.n_owned,
                 self.coef, self.inv_h, self.fac, p.owned("dsigma_h"))
