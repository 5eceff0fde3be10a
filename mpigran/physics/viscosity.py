"""Artificial viscosity of the momentum pass (physics/pairs.py): Monaghan's Pi_ij and the
non-affine pair velocity the rest-state viscosity acts on (docs/rest_state.md)."""
from numba import njit


@njit(cache=True, fastmath=False, inline="always")
def monaghan_pi(vx, r2, rho_i, rho_j, c, h, alpha, beta, eps_h2):
    """Monaghan Pi_ij (docs/method/stabilisers.md §1): only for approaching pairs (v_ij . x_ij < 0).

    vx = v_ij . x_ij, r2 = |x_ij|^2. Standard form Pi = (-alpha c mu + beta
    mu^2)/rho_bar with mu = h v_ij.x_ij/(r^2 + 0.01 h^2). A form sometimes written
    "-alpha c h mu", with the h already inside mu, would have units
    m^3/s^2, so the h is taken once (the form whose shear viscosity is
    ~ alpha c h/8).
    """
    if vx >= 0.0:
        return 0.0
    mu = h * vx / (r2 + eps_h2)
    return (-alpha * c * mu + beta * mu * mu) / (0.5 * (rho_i + rho_j))


@njit(cache=True, fastmath=False, inline="always")
def non_affine_2d(vx, d0, d1, L, i, j):
    """vx - 1/2 x_ij.(L_i + L_j) x_ij in the (x, z) plane (L embedded 3x3: axes 0, 2).

    The non-affine part of the pair's normal velocity: zero for any linear velocity
    field (uniform shear, compaction, rotation), so smooth flow does not feel the
    viscosity built on it; particle-scale noise (zig-zag, near-wall modes) does.
    """
    return vx - 0.5 * (d0 * d0 * (L[i, 0, 0] + L[j, 0, 0]) + d1 * d1 * (L[i, 2, 2] + L[j, 2, 2])
                       + d0 * d1 * (L[i, 0, 2] + L[j, 0, 2] + L[i, 2, 0] + L[j, 2, 0]))
