"""SPH pair passes over the half list (SPEC section 2, paper eqs. 20-22).

The half list (``mpigran.neighbours``) holds each pair once with the owned
row in ``pi``; ``pj`` may be owned or a ghost. Every pass updates row i and,
when j is owned (j < n_owned), row j with the mirrored term, using
grad_j W_ji = -grad_i W_ij, so each pair is visited once.

Arrays: x, v [row, dim]; m, rho [row]; gradw [pair, dim]; sigma [row, 6]
Voigt (xx, yy, zz, yz, xz, xy); per-particle outputs are [n_owned, ...] and
are zeroed inside. In 2-D the (x, z) vector components map to tensor axes
(0, 2) (``particles.AXES_2D``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..kernels import dw_over_r_c6, w_c6

# Voigt index of tensor entry (a, b), 3-D axes.
_VOIGT_OF = np.array([[0, 5, 4], [5, 1, 3], [4, 3, 2]], dtype=np.int64)
# 3-D tensor axis of vector component a (2-D: (x, z) -> (0, 2)).
_AXES = {2: np.array([0, 2], dtype=np.int64), 3: np.array([0, 1, 2], dtype=np.int64)}


@njit(cache=True, fastmath=False)
def pair_kernel_into(x, pi, pj, h, w, gradw):
    """W_ij and grad_i W_ij = W'(r) (x_i - x_j)/r into w [pair], gradw [pair, dim]."""
    dim = x.shape[1]
    d = np.empty(3)
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        r2 = 0.0
        for a in range(dim):
            d[a] = x[i, a] - x[j, a]
            r2 += d[a] * d[a]
        r = math.sqrt(r2)
        w[k] = w_c6(r, h, dim)
        f = dw_over_r_c6(r, h, dim)     # finite at r = 0, so gradw = 0 there
        for a in range(dim):
            gradw[k, a] = f * d[a]


def pair_kernel(x, pi, pj, h, dim, out=None):
    """(w [pair], gradw [pair, dim]); ``out=(w, gradw)`` reuses buffers."""
    n = pi.shape[0]
    if out is None:
        w = np.empty(n)
        gradw = np.empty((n, dim))
    else:
        w, gradw = out[0][:n], out[1][:n]
    pair_kernel_into(x, pi, pj, float(h), w, gradw)
    return w, gradw


@njit(cache=True, fastmath=False)
def pass1(pi, pj, gradw, x, v, m, rho, n_owned, A, Lt, G):
    """One pass accumulating, per owned particle (uncorrected gradient),

        A_i  = sum_j V_j (x_j - x_i) (x) grad_i W_ij      [n_owned, dim, dim]
        Lt_i = sum_j V_j (v_j - v_i) (x) grad_i W_ij      (eq. 22 before M)
        G_i  = sum_j m_j (v_i - v_j) (x) grad_i W_ij      (eq. 20 before M)

    with V_j = m_j / rho_j. For the j side all three tensors keep their sign
    (both factors flip), only the weight becomes V_i or m_i.
    """
    dim = x.shape[1]
    A[:] = 0.0
    Lt[:] = 0.0
    G[:] = 0.0
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        vol_i = m[i] / rho[i]
        vol_j = m[j] / rho[j]
        own_j = j < n_owned
        for a in range(dim):
            dx = x[j, a] - x[i, a]
            dv = v[j, a] - v[i, a]
            for b in range(dim):
                g = gradw[k, b]
                A[i, a, b] += vol_j * dx * g
                Lt[i, a, b] += vol_j * dv * g
                G[i, a, b] -= m[j] * dv * g
                if own_j:
                    A[j, a, b] += vol_i * dx * g
                    Lt[j, a, b] += vol_i * dv * g
                    G[j, a, b] -= m[i] * dv * g


@njit(cache=True, fastmath=False)
def _finish(Lt, G, M, axes, L33, drho):
    n = Lt.shape[0]
    dim = Lt.shape[1]
    L33[:] = 0.0
    for i in range(n):
        s = 0.0
        for a in range(dim):
            for b in range(dim):
                # L = Lt M^T: (v_j - v_i) (x) (M gradW) = [(v_j - v_i) (x) gradW] M^T
                acc = 0.0
                for c in range(dim):
                    acc += Lt[i, a, c] * M[i, b, c]
                L33[i, axes[a], axes[b]] = acc
                # drho = sum_j m_j (v_i - v_j) . (M gradW) = M : G   (eq. 20)
                s += M[i, a, b] * G[i, a, b]
        drho[i] = s


def finish_pass1(Lt, G, M, L33, drho):
    """L_i = Lt_i M_i^T embedded in L33 [n_owned, 3, 3] (eq. 22); drho_i = M_i : G_i (eq. 20)."""
    _finish(Lt, G, M, _AXES[Lt.shape[1]], L33, drho)


@njit(cache=True, fastmath=False)
def _momentum(pi, pj, gradw, x, v, m, rho, sigma, c, h, alpha, beta, n_owned, vidx, dv):
    dim = x.shape[1]
    dv[:] = 0.0
    eps_h2 = 0.01 * h * h
    si = np.empty((3, 3))      # sigma_i / rho_i^2 + sigma_j / rho_j^2 (dim x dim block)
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        # Monaghan artificial viscosity Pi_ij (SPEC section 2), only when approaching
        vx = 0.0
        r2 = 0.0
        for a in range(dim):
            dxa = x[i, a] - x[j, a]
            vx += (v[i, a] - v[j, a]) * dxa
            r2 += dxa * dxa
        pij = 0.0
        if vx < 0.0:
            mu = h * vx / (r2 + eps_h2)
            pij = (-alpha * c * mu + beta * mu * mu) / (0.5 * (rho[i] + rho[j]))
        ri2 = 1.0 / (rho[i] * rho[i])
        rj2 = 1.0 / (rho[j] * rho[j])
        for a in range(dim):
            for b in range(dim):
                q = vidx[a, b]
                si[a, b] = sigma[i, q] * ri2 + sigma[j, q] * rj2
            si[a, a] -= pij
        # eq. 21 with the uncorrected antisymmetric gradient: momentum exact
        for a in range(dim):
            f = 0.0
            for b in range(dim):
                f += si[a, b] * gradw[k, b]
            dv[i, a] += m[j] * f
            if j < n_owned:
                dv[j, a] -= m[i] * f


def momentum(pi, pj, gradw, x, v, m, rho, sigma_voigt, c, h, alpha, beta, n_owned, dv):
    """Acceleration dv [n_owned, dim] of eq. 21 without gravity (added by the caller).

    sigma_voigt [row, 6] is the total stress (owned and ghost rows), Pa,
    tension positive; c the numerical sound speed (m/s) in Pi_ij; alpha,
    beta the Monaghan coefficients. In 2-D only sigma_xx, sigma_xz, sigma_zz
    enter.
    """
    dim = x.shape[1]
    ax = _AXES[dim]
    vidx = _VOIGT_OF[np.ix_(ax, ax)].copy()
    _momentum(pi, pj, gradw, x, v, m, rho, sigma_voigt, float(c), float(h),
              float(alpha), float(beta), int(n_owned), vidx, dv)
