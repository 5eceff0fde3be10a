"""Coulomb wall friction of dummy boundary particles (docs/walls.md §3): the velocity and
stress kernels that replace the no-slip pair of ``physics/boundaries.py`` for a wall body
with a finite coefficient mu, and its static friction (the stick spring, §3.6).

Where the material sticks they compute exactly the no-slip v_b and sigma_b; where it slips
v_b keeps the material's tangential velocity (only the normal part is mirrored) and
sigma_b's shear on the wall plane is set so that the force the wall particle exerts on its
granular neighbours in the momentum pass, F_b = m_b sum_f m_f (sigma_f/rho_f^2 +
sigma_b/rho_b^2) . grad_f W_fb, has |F_t| = mu F_n, opposing the slip.
n_ref [row, dim] is the unit wall normal (wall -> granular) at the reference configuration,
rotated by (cos theta, sin theta) of the body's motion.

Same conventions as ``physics/boundaries.py``: half pair list, sums only into OWNED wall
rows; x, v [row, dim]; sigma [row, 6] Voigt (xx, yy, zz, yz, xz, xy), Pa, tension positive.
A friction kernel reads a wall row's own v (its slip state) before writing it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..kernels import grad_factor, kernel_constants
from ..particles import WALL
from .boundaries import add_dummy_stress, add_relative_velocity, rigid_velocity, wall_granular_pair
from .viscosity import monaghan_pi, non_affine_2d


@njit(cache=True, fastmath=False)
def _normal(nref, b, cth, sth, out):
    """out [dim] = the reference normal of row b rotated by theta in the x-z plane."""
    dim = nref.shape[1]
    zi = dim - 1
    for a in range(dim):
        out[a] = nref[b, a]
    out[0] = cth * nref[b, 0] - sth * nref[b, zi]
    out[zi] = sth * nref[b, 0] + cth * nref[b, zi]


@njit(cache=True, fastmath=False)
def _stress_dot(s, k, g, out):
    """out [dim] = sigma_k . g for the Voigt row s[k] (2-D: tensor axes x, z)."""
    if g.shape[0] == 2:
        out[0] = s[k, 0] * g[0] + s[k, 4] * g[1]
        out[1] = s[k, 4] * g[0] + s[k, 2] * g[1]
    else:
        out[0] = s[k, 0] * g[0] + s[k, 5] * g[1] + s[k, 4] * g[2]
        out[1] = s[k, 5] * g[0] + s[k, 1] * g[1] + s[k, 3] * g[2]
        out[2] = s[k, 4] * g[0] + s[k, 3] * g[1] + s[k, 2] * g[2]


@njit(cache=True, fastmath=False)
def _add_shear(s, k, n, d):
    """sigma_k += n (x) d + d (x) n (Voigt; 2-D vectors on tensor axes x, z)."""
    if n.shape[0] == 2:
        s[k, 0] += 2.0 * n[0] * d[0]
        s[k, 2] += 2.0 * n[1] * d[1]
        s[k, 4] += n[0] * d[1] + n[1] * d[0]
    else:
        s[k, 0] += 2.0 * n[0] * d[0]
        s[k, 1] += 2.0 * n[1] * d[1]
        s[k, 2] += 2.0 * n[2] * d[2]
        s[k, 3] += n[1] * d[2] + n[2] * d[1]
        s[k, 4] += n[0] * d[2] + n[2] * d[0]
        s[k, 5] += n[0] * d[1] + n[1] * d[0]


@njit(cache=True, fastmath=False)
def _drop_spring(xi, xi0, b):
    """Row b has no stick spring (static friction): its displacement and saved copy zero."""
    for a in range(xi.shape[1]):
        xi[b, a] = 0.0
        xi0[b, a] = 0.0


@njit(cache=True, fastmath=False)
def wall_velocity_friction(pi, pj, w, kind, x, v, m, n_owned, u, c, omega, nref, cth, sth, free,
                           h, align, vb, slip, vrel):
    """Dummy velocity of a Coulomb wall (docs/walls.md §3.2): no-slip where the material sticks,
    free slip (the relative velocity's normal part mirrored, its tangential part kept) where
    it slips.

    With v~ = sum_f W_bf (v_f - v_wall(x_f)) / sum_f W_bf and the wall normal n:

        stick: v_b = v_wall(x_b) - v~                (the no-slip kernel's arithmetic)
        slip:  v_b = v_wall(x_b) + v~ - 2 (v~ . n) n

    Only a row whose granular neighbours lie on one side of its wall plane can slip: G_b =
    sum_f m_f grad_f W_fb (the sum ``wall_stress_friction`` forms, same arithmetic) must be
    within acos(align) of the normal's line, |G_b . n| >= align |G_b| (the side is the
    material's: ``wall_stress_friction`` turns n to face it, the velocity does not depend on
    n's sign); any other row (the edge of an orifice) is no-slip (slip = -1). An aligned row slips if
    ``free`` (mu = 0), or if its slip state s = v[b] - v_wall(x_b) (the material's slip
    velocity over b stored by the last stress stage, 0 where it stuck) and the material's
    tangential v~_t still point the same way: s_t . v~_t > 0. Writes vb (may be v: row b's
    own state is read first), slip [n_owned] int8 (1 slips, 0 sticks, -1 no-slip row) and
    vrel [n_owned, dim] = v~ for owned WALL rows; without granular neighbours v_b =
    v_wall(x_b), slip 0, v~ 0. Returns the number of no-slip (-1) rows.
    """
    dim = x.shape[1]
    inv_h, fac = kernel_constants(h, dim)
    sw = np.zeros(n_owned)
    sv = np.zeros((n_owned, dim))
    G = np.zeros((n_owned, dim))
    vw = np.empty(dim)
    nb = np.empty(dim)
    gw = np.empty(dim)
    for k in range(pi.shape[0]):
        b, f = wall_granular_pair(pi[k], pj[k], kind, n_owned)
        if b < 0:
            continue
        add_relative_velocity(sw, sv, b, f, w[k], x, v, u, c, omega, vw)
        r2 = 0.0
        for a in range(dim):
            gw[a] = x[f, a] - x[b, a]
            r2 += gw[a] * gw[a]
        gf = grad_factor(r2, inv_h, fac)
        for a in range(dim):
            G[b, a] += m[f] * (gw[a] * gf)
    n_off = 0
    for b in range(n_owned):
        if kind[b] != WALL:
            continue
        rigid_velocity(x, b, u, c, omega, vw)
        if sw[b] > 0.0:
            inv = 1.0 / sw[b]
            _normal(nref, b, cth, sth, nb)
            vn = 0.0
            sn = 0.0
            gn = 0.0
            g2 = 0.0
            for a in range(dim):
                vrel[b, a] = sv[b, a] * inv
                vn += vrel[b, a] * nb[a]
                sn += (v[b, a] - vw[a]) * nb[a]
                gn += G[b, a] * nb[a]
                g2 += G[b, a] * G[b, a]
            if not abs(gn) >= align * math.sqrt(g2) or g2 == 0.0:
                slip[b] = -1                  # not a wall plane facing the material: no-slip
                n_off += 1
                for a in range(dim):
                    vb[b, a] = vw[a] - sv[b, a] * inv
                continue
            go = free
            if not go:
                dot = 0.0
                for a in range(dim):
                    dot += (v[b, a] - vw[a] - sn * nb[a]) * (vrel[b, a] - vn * nb[a])
                go = dot > 0.0
            if go:
                slip[b] = 1
                for a in range(dim):
                    vb[b, a] = vw[a] + vrel[b, a] - 2.0 * vn * nb[a]
            else:
                slip[b] = 0
                for a in range(dim):
                    vb[b, a] = vw[a] - sv[b, a] * inv
        else:
            slip[b] = 0
            for a in range(dim):
                vb[b, a] = vw[a]
                vrel[b, a] = 0.0
    return n_off


@njit(cache=True, fastmath=False)
def wall_stress_friction(pi, pj, w, kind, x, v, m, rho, sigma, n_owned, g_minus_a, nref, cth, sth,
                         mu, slip, vrel, h, c, alpha, beta, L, alpha_na, state, normals,
                         kappa, xi, xi0, dxi):
    """Dummy stress of a Coulomb wall (docs/walls.md §3.3) -> number of slipping rows.

    sigma~_b is the no-slip kernel's extrapolation (``wall_stress``, same arithmetic, the
    same ``normals``). With
    it the force of b on its granular neighbours in the momentum pass is m_b F,

        F = P + sigma~_b . G / rho_b^2 + V,  P = sum_f m_f/rho_f^2 sigma_f . grad_f W_fb,
        G = sum_f m_f grad_f W_fb,  V = -sum_f m_f Pi_fb grad_f W_fb,

    Pi_fb the momentum pass's artificial viscosity of the pair (c, alpha, beta; with L
    [row, 3, 3] non-empty also the non-affine term of alpha_na), from the dummy v_b of this
    evaluation: v, L must be the ones the momentum pass will see (ghosts refreshed).

    F_n = F . n (> 0 pushes the material off the wall), F_t = F - F_n n. The row slips if the
    velocity stage said so (``slip``; direction s^ = v~_t/|v~_t|), or if the stick force
    exceeds the cone, |F_t| > mu max(F_n, 0) (s^ = -F_t/|F_t|). A slipping row gets
    sigma_b = sigma~_b + n (x) d + d (x) n with the tangential d that makes its force
    F_t = -mu F_n s^ (F_n including the change d . G_t / rho_b^2); a sticking row, and a
    no-slip row of the velocity stage (slip = -1: not facing the material), keeps sigma~_b.
    n is taken on the material's side of the wall plane (G_b . n < 0), whichever sign
    n_ref has. Writes sigma of owned WALL rows and state [n_owned, dim] = the slip velocity
    v~_t where the row slips and the material moves along s^, else 0 (read back as the
    slip state by ``wall_velocity_friction`` through v).

    Static friction (kappa > 0, docs/walls.md §3.6): xi [row, dim] is the material's
    tangential displacement over a sticking row, an evolved field (xi0 its start-of-step
    copy, dxi its rate). The stick trial adds the spring n (x) d + d (x) n, d = k xi_t with
    k = kappa rho_b c^2 / h (F_t changes by d (G_b . n)/rho_b^2, against xi); it is kept
    if the trial force stays within the cone, and dxi = v~_t (the caller zeroes dxi
    beforehand: other rows keep no rate); else the row slips with
    s^ = -F_t/|F_t| of the trial. A row that slips, is no-slip or has no granular
    neighbour loses its spring: xi = xi0 = dxi = 0. With kappa = 0 these arrays are not
    read (the stick is the no-slip wall's, bit for bit).
    """
    dim = x.shape[1]
    inv_h, fac = kernel_constants(h, dim)
    sw = np.zeros(n_owned)
    ss = np.zeros((n_owned, 6))
    P = np.zeros((n_owned, dim))       # sum_f m_f/rho_f^2 sigma_f . grad_f W_fb - m_f Pi_fb grad_f W_fb
    G = np.zeros((n_owned, dim))       # sum_f m_f grad_f W_fb
    gw = np.empty(dim)
    tmp = np.empty(dim)
    eps_h2 = 0.01 * h * h
    recon = L.shape[0] > 0
    for k in range(pi.shape[0]):
        b, f = wall_granular_pair(pi[k], pj[k], kind, n_owned)
        if b < 0:
            continue
        wk = w[k]
        add_dummy_stress(ss, sw, b, f, wk, x, rho, sigma, g_minus_a, normals)
        r2 = 0.0
        vx = 0.0
        for a in range(dim):
            gw[a] = x[f, a] - x[b, a]
            r2 += gw[a] * gw[a]
            vx += (v[f, a] - v[b, a]) * gw[a]
        # Pi_fb exactly as the momentum pass forms it (physics/pairs.py, symmetric in f, b)
        pfb = monaghan_pi(vx, r2, rho[f], rho[b], c, h, alpha, beta, eps_h2)
        if recon:
            if dim == 2:
                vna = non_affine_2d(vx, gw[0], gw[1], L, f, b)
            else:
                vna = vx
                for a in range(3):
                    for q in range(3):
                        vna -= 0.5 * gw[a] * gw[q] * (L[f, a, q] + L[b, a, q])
            pfb += monaghan_pi(vna, r2, rho[f], rho[b], c, h, alpha_na, 0.0, eps_h2)
        gf = grad_factor(r2, inv_h, fac)
        for a in range(dim):
            gw[a] *= gf                   # grad_f W_fb
        _stress_dot(sigma, f, gw, tmp)
        cf = m[f] / (rho[f] * rho[f])
        for a in range(dim):
            P[b, a] += cf * tmp[a] - m[f] * pfb * gw[a]
            G[b, a] += m[f] * gw[a]
    nb = np.empty(dim)
    F = np.empty(dim)
    sh = np.empty(dim)
    d = np.empty(dim)
    gb = np.empty(dim)
    n_slip = 0
    spring = kappa > 0.0
    for b in range(n_owned):
        if kind[b] != WALL:
            continue
        for a in range(dim):
            state[b, a] = 0.0
        if sw[b] <= 0.0:
            for q in range(6):
                sigma[b, q] = 0.0
            if spring:
                _drop_spring(xi, xi0, b)
            continue
        inv = 1.0 / sw[b]
        for q in range(6):
            sigma[b, q] = ss[b, q] * inv
        _normal(nref, b, cth, sth, nb)
        rb2 = rho[b] * rho[b]
        gs = 0.0
        for a in range(dim):
            gb[a] = G[b, a]
            gs += gb[a] * nb[a]
        if gs > 0.0:                      # n faces away from the material (the scene gave the
            for a in range(dim):          # line of the wall plane): turn it to the material's side
                nb[a] = -nb[a]
        _stress_dot(sigma, b, gb, tmp)
        Fn = 0.0
        Gn = 0.0
        vn = 0.0
        for a in range(dim):
            F[a] = P[b, a] + tmp[a] / rb2
            Fn += F[a] * nb[a]
            Gn += gb[a] * nb[a]
            vn += vrel[b, a] * nb[a]
        ft = 0.0
        vt = 0.0
        for a in range(dim):
            F[a] -= Fn * nb[a]            # F_t
            ft += F[a] * F[a]
            vt += (vrel[b, a] - vn * nb[a]) ** 2
        ft = math.sqrt(ft)
        vt = math.sqrt(vt)
        if spring and (slip[b] != 0 or not Gn < 0.0):
            _drop_spring(xi, xi0, b)
        if slip[b] < 0:                   # a no-slip row (the velocity stage's alignment test)
            continue
        trial = False
        if spring and slip[b] == 0 and Gn < 0.0:
            # the stick trial with the spring: F_t + k xi_t (G_b . n)/rho_b^2
            kb = kappa * rho[b] * c * c / h
            xn = 0.0
            for a in range(dim):
                xn += xi[b, a] * nb[a]
            ft2 = 0.0
            for a in range(dim):
                d[a] = kb * (xi[b, a] - xn * nb[a])
                sh[a] = F[a] + d[a] * Gn / rb2
                ft2 += sh[a] * sh[a]
            ft2 = math.sqrt(ft2)
            if ft2 <= mu * max(Fn, 0.0):  # sticks, held by the spring
                _add_shear(sigma, b, nb, d)
                for a in range(dim):
                    dxi[b, a] = vrel[b, a] - vn * nb[a]
                continue
            if ft2 > 0.0:                 # leaves the cone: slips the way the trial pushes,
                trial = True              # s^ = -F_t/|F_t| of the trial (sh holds that F_t)
                for a in range(dim):
                    sh[a] = -sh[a] / ft2
            _drop_spring(xi, xi0, b)
        if not trial:                     # (a trial that left the cone has set s^)
            if slip[b] != 0 and vt > 0.0:
                for a in range(dim):
                    sh[a] = (vrel[b, a] - vn * nb[a]) / vt
            elif (slip[b] != 0 or ft > mu * max(Fn, 0.0)) and ft > 0.0:
                for a in range(dim):
                    sh[a] = -F[a] / ft
            elif slip[b] != 0:            # free slip with F_t = 0 and v~_t = 0: nothing to change
                n_slip += 1
                continue
            else:
                continue                  # sticks: sigma~_b
        if not Gn < 0.0:                  # no granular neighbour in front of the wall plane
            continue
        sg = 0.0
        fg = 0.0
        for a in range(dim):
            gt = gb[a] - Gn * nb[a]
            sg += sh[a] * gt
            fg += F[a] * gt
        # the normal force once the shear changed: F_n + d . G_t / rho_b^2 (zero on a flat
        # wall with the material symmetric about b), solved together with the cap
        Fn_new = Fn - fg / Gn
        den = 1.0 + mu * sg / Gn
        if Fn_new > 0.0 and den > 0.5:
            Fn_new /= den
        cap = mu * max(Fn_new, 0.0)
        for a in range(dim):
            d[a] = (-cap * sh[a] - F[a]) * rb2 / Gn
        _add_shear(sigma, b, nb, d)
        n_slip += 1
        along = 0.0
        for a in range(dim):
            along += (vrel[b, a] - vn * nb[a]) * sh[a]
        if along > 0.0:
            for a in range(dim):
                state[b, a] = vrel[b, a] - vn * nb[a]
    return n_slip
