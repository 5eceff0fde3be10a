"""First-order (linear-exact) MLS filter of the frictional stress (docs/method/stabilisers.md §2).

The hypoplastic stress grows a 2 dx checkerboard that eqs. 21-22 cannot
see; it is removed by periodically replacing, for each owned GRANULAR i,

    sigma_i <- sum_j V_j sigma_j W~_ij,   W~_ij = [beta0_i + beta_i . (x_j - x_i)/h] W_ij

over GRANULAR neighbours j including i itself (self term W(0)), with
(beta0, beta) solving M_i (beta0, beta) = (1, 0) for the moment matrix

    M_i = sum_j V_j W_ij [1, (x_j - x_i)/h] (x) [1, (x_j - x_i)/h]   [(dim+1), (dim+1)].

Then sum_j V_j W~_ij = 1 and sum_j V_j W~_ij (x_j - x_i) = 0, so any linear
field is reproduced exactly, also at a free surface, a wall or a corner,
where zeroth-order Shepard (beta = 0) is not (and must not be used: stabilisers.md §2).
Scaling the offsets by h makes M_i dimensionless, so its condition number
is a meaningful threshold; beta is then per unit (x/h).

Particles with fewer than ``min_neighbours`` (default dim + 2) granular
neighbours (self excluded) or with cond_2(M_i) > ``cond_max`` (the job's
numerics.regularise_cond_max) are left unfiltered and counted. cond_2 = lambda_max /
lambda_min of the symmetric M_i, from a small cyclic Jacobi eigen-solve
that also gives M_i^-1 e0 (no LAPACK call, no allocation per particle).

Weights (the job's numerics.regularise_weight; its default is the hat). ``weight="sph"``
uses the pair list's W_ij (Wendland C6)
(the kernel itself). On a regular lattice its one-pass response
to the 2 dx layer mode (-1)^k_z is sum_j W_ij (-1)^k_j / sum_j W_ij = 0.45
in 2-D and 0.47 in 3-D at h = 1.3 dx (checkerboard (-1)^(i+k): 0.18 / 0.07):
the C6 kernel is too peaked at this h to remove the mode in one pass.
``weight="hat"`` uses the linear hat W_f(r) = 1 - r/(2h) on the same
support (and the same pairs), still linear-exact, with responses 0.013 /
-0.012 (layer) and 0.023 / -0.025 (checkerboard); it also damps a 4 dx
mode more (0.23 against 0.73). Measured with tests/physics/test_regularisation.py.

Walls and imposed particles neither take part nor change. Ghost rows must
carry current m, rho, sigma_h (refresh the halo before filtering).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..kernels import pair_r2, w_c6
from ..particles import GRANULAR

JACOBI_SWEEPS = 30    # cyclic Jacobi on <= 4x4 converges in < 10 sweeps
JACOBI_TOL = 1e-30    # relative off-diagonal size at which Jacobi stops


@njit(cache=True, fastmath=False)
def mls_moments(pi, pj, w, x, m, rho, kind, n_owned, w0, h, Mom, nnb):
    """Moment matrices Mom [n_owned, dim+1, dim+1] and granular-neighbour counts
    nnb [n_owned] (self excluded); both zeroed inside. w0 = W(0; h)."""
    dim = x.shape[1]
    nb = dim + 1
    inv_h = 1.0 / h
    Mom[:] = 0.0
    nnb[:] = 0
    e = np.empty(4)                    # [1, (x_j - x_i)/h]
    sg = np.empty(4)                   # basis sign for the j side: [1, -1, -1, -1]
    sg[0] = 1.0
    for a in range(1, 4):
        sg[a] = -1.0
    for i in range(n_owned):
        if kind[i] == GRANULAR:
            Mom[i, 0, 0] += m[i] / rho[i] * w0       # self term, offset 0
    e[0] = 1.0
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        if kind[i] != GRANULAR or kind[j] != GRANULAR:
            continue
        for a in range(dim):
            e[1 + a] = (x[j, a] - x[i, a]) * inv_h
        cj = m[j] / rho[j] * w[k]
        for a in range(nb):
            for b in range(nb):
                Mom[i, a, b] += cj * e[a] * e[b]
        nnb[i] += 1
        if j < n_owned:                # offsets flip sign for j
            ci = m[i] / rho[i] * w[k]
            for a in range(nb):
                for b in range(nb):
                    Mom[j, a, b] += ci * sg[a] * sg[b] * e[a] * e[b]
            nnb[j] += 1


@njit(cache=True, fastmath=False)
def _jacobi_eig(A, V, n, sweeps, tol):
    """Cyclic Jacobi on symmetric A[:n, :n] in place: A -> diag(lambda), V -> eigenvectors."""
    for p in range(n):
        for q in range(n):
            V[p, q] = 1.0 if p == q else 0.0
    for _ in range(sweeps):
        off = 0.0
        dia = 0.0
        for p in range(n):
            dia += A[p, p] * A[p, p]
            for q in range(p + 1, n):
                off += A[p, q] * A[p, q]
        if off <= tol * dia:
            return
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                th = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(th) + math.sqrt(th * th + 1.0))
                if th < 0.0:
                    t = -t
                cs = 1.0 / math.sqrt(t * t + 1.0)
                sn = t * cs
                for k in range(n):       # A J
                    akp = A[k, p]
                    akq = A[k, q]
                    A[k, p] = cs * akp - sn * akq
                    A[k, q] = sn * akp + cs * akq
                for k in range(n):       # J^T (A J)
                    apk = A[p, k]
                    aqk = A[q, k]
                    A[p, k] = cs * apk - sn * aqk
                    A[q, k] = sn * apk + cs * aqk
                for k in range(n):
                    vkp = V[k, p]
                    vkq = V[k, q]
                    V[k, p] = cs * vkp - sn * vkq
                    V[k, q] = sn * vkp + cs * vkq


@njit(cache=True, fastmath=False)
def mls_solve(Mom, kind, nnb, n_owned, cond_max, min_neighbours, beta, ok):
    """beta [n_owned, dim+1] = M_i^-1 e0 and ok [n_owned] (1 = filter, 0 = leave);
    returns the number of skipped GRANULAR rows (too few neighbours, or
    M_i singular / cond_2 > cond_max)."""
    nb = Mom.shape[1]
    A = np.empty((nb, nb))
    V = np.empty((nb, nb))
    n_skip = 0
    for i in range(n_owned):
        ok[i] = 0
        for a in range(nb):
            beta[i, a] = 0.0
        if kind[i] != GRANULAR:
            continue
        if nnb[i] < min_neighbours:
            n_skip += 1
            continue
        for a in range(nb):
            for b in range(nb):
                A[a, b] = Mom[i, a, b]
        _jacobi_eig(A, V, nb, JACOBI_SWEEPS, JACOBI_TOL)
        lmin = A[0, 0]
        lmax = A[0, 0]
        for a in range(1, nb):
            lmin = min(lmin, A[a, a])
            lmax = max(lmax, A[a, a])
        if not (lmin > 0.0) or lmax > cond_max * lmin:
            n_skip += 1
            continue
        for a in range(nb):            # beta = V diag(1/lambda) V^T e0
            s = 0.0
            for k in range(nb):
                s += V[a, k] * V[0, k] / A[k, k]
            beta[i, a] = s
        ok[i] = 1
    return n_skip


@njit(cache=True, fastmath=False)
def mls_apply(pi, pj, w, x, m, rho, kind, sigma_h, n_owned, w0, h, beta, ok, sigma_new):
    """sigma_new [n_owned, 6] = sum_j V_j sigma_j W~_ij for rows with ok, else a copy of sigma_h."""
    dim = x.shape[1]
    inv_h = 1.0 / h
    nc = sigma_h.shape[1]
    for i in range(n_owned):
        if ok[i]:
            c = m[i] / rho[i] * beta[i, 0] * w0          # self term
            for q in range(nc):
                sigma_new[i, q] = c * sigma_h[i, q]
        else:
            for q in range(nc):
                sigma_new[i, q] = sigma_h[i, q]
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        if kind[i] != GRANULAR or kind[j] != GRANULAR:
            continue
        jo = j < n_owned and ok[j] == 1
        if not ok[i] and not jo:
            continue
        lin = 0.0                      # beta_i . (x_j - x_i)/h
        lin_j = 0.0                    # beta_j . (x_j - x_i)/h
        for a in range(dim):
            d = (x[j, a] - x[i, a]) * inv_h
            lin += beta[i, 1 + a] * d
            if jo:
                lin_j += beta[j, 1 + a] * d
        if ok[i]:
            c = m[j] / rho[j] * (beta[i, 0] + lin) * w[k]
            for q in range(nc):
                sigma_new[i, q] += c * sigma_h[j, q]
        if jo:
            c = m[i] / rho[i] * (beta[j, 0] - lin_j) * w[k]
            for q in range(nc):
                sigma_new[j, q] += c * sigma_h[i, q]


@njit(cache=True, fastmath=False)
def hat_weights(x, pi, pj, h, wf):
    """Linear hat filter weight wf [pair] = max(0, 1 - r_ij/(2h)); W_f(0) = 1."""
    inv_2h = 0.5 / h
    for k in range(pi.shape[0]):
        wf[k] = max(0.0, 1.0 - math.sqrt(pair_r2(x, pi[k], pj[k])) * inv_2h)


class MlsScratch:
    """Work arrays of ``mls_filter`` kept between calls (resized on demand)."""

    def __init__(self):
        self.n = -1
        self.dim = -1

    def ensure(self, n, dim, ncomp):
        if n > self.n or dim != self.dim:
            cap = max(n, 16)
            self.Mom = np.zeros((cap, dim + 1, dim + 1))   # [particle, dim+1, dim+1]
            self.nnb = np.zeros(cap, dtype=np.int64)        # [particle]
            self.beta = np.zeros((cap, dim + 1))            # [particle, dim+1]
            self.ok = np.zeros(cap, dtype=np.int8)          # [particle] 1 = filtered
            self.sigma = np.zeros((cap, ncomp))             # [particle, voigt]
            self.n, self.dim = cap, dim
        return (self.Mom[:n], self.nnb[:n], self.beta[:n], self.ok[:n], self.sigma[:n])

    def pair_weights(self, npair):
        if getattr(self, "wf", None) is None or self.wf.shape[0] < npair:
            self.wf = np.zeros(max(int(1.25 * npair), 16))          # [pair]
        return self.wf[:npair]


def mls_filter(pi, pj, w, x, m, rho, kind, sigma_h, n_owned, h, *,
               cond_max, weight, min_neighbours=None, scratch=None):
    """Filter sigma_h [row, 6] in place on owned GRANULAR rows; returns n_skipped.

    pi, pj, w: half pair list and W_ij (the same list as the pair passes);
    x [row, dim], m, rho [row], kind [row]; h the smoothing length (m);
    cond_max the threshold on cond_2(M_i); min_neighbours defaults to dim + 2;
    weight "sph" (w = W_ij) or "hat" (1 - r/2h on the same pairs; see above).
    Ghost rows are read, never written. ``scratch`` (MlsScratch) avoids
    reallocation between calls.
    """
    dim = x.shape[1]
    n_owned = int(n_owned)
    if min_neighbours is None:
        min_neighbours = dim + 2
    if scratch is None:
        scratch = MlsScratch()
    Mom, nnb, beta, ok, out = scratch.ensure(n_owned, dim, sigma_h.shape[1])
    if weight == "sph":
        w0 = w_c6(0.0, float(h), dim)
    elif weight == "hat":
        wf = scratch.pair_weights(pi.shape[0])
        hat_weights(x, pi, pj, float(h), wf)
        w, w0 = wf, 1.0
    else:
        raise ValueError(f"mls_filter weight must be 'sph' or 'hat', got {weight!r}")
    mls_moments(pi, pj, w, x, m, rho, kind, n_owned, w0, float(h), Mom, nnb)
    n_skip = mls_solve(Mom, kind, nnb, n_owned, float(cond_max), int(min_neighbours), beta, ok)
    mls_apply(pi, pj, w, x, m, rho, kind, sigma_h, n_owned, w0, float(h), beta, ok, out)
    rows = np.flatnonzero(ok)          # skipped and non-granular rows are unchanged
    sigma_h[rows] = out[rows]
    return int(n_skip)
