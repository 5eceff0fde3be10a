"""Imposed velocity gradients and initial stress of element scenes (docs/method/scenes.md §1-2).

Kinds (scene["kind"]):
- ``simple_shear``: v_x = rate z, L_xz = scene["shear_rate"] (1/s).
- ``annular_shear``: v_x = 2 j z, L_xz = 2 j(t); j = j0 for t < t_hold, then
  linear to j1 over t_ramp, constant after (scene keys j0, j1, t_hold, t_ramp;
  j1 defaults to j0, i.e. no ramp).
Only L_xz is non-zero, so the volume is constant (e = e0) and the direction
of L is fixed: the driver relies on that (rate independence, see driver).
"""
import math

import numpy as np

KINDS = ("simple_shear", "annular_shear")


def _annular(scene):
    j0 = float(scene["j0"])
    j1 = float(scene.get("j1", j0))
    t_hold = float(scene.get("t_hold", math.inf))
    t_ramp = float(scene.get("t_ramp", 0.0))
    return j0, j1, t_hold, t_ramp


def shear_rate(scene: dict, t: float) -> float:
    """L_xz(t) in 1/s."""
    kind = scene["kind"]
    if kind == "simple_shear":
        return float(scene["shear_rate"])
    if kind == "annular_shear":
        j0, j1, t_hold, t_ramp = _annular(scene)
        if t < t_hold:
            return 2.0 * j0
        if t_ramp > 0.0 and t < t_hold + t_ramp:
            return 2.0 * (j0 + (j1 - j0) * (t - t_hold) / t_ramp)
        return 2.0 * j1
    raise ValueError(f"unknown element scene kind '{kind}' (known: {KINDS})")


def shear_strain(scene: dict, t: float) -> float:
    """gamma(t) = integral of L_xz from 0 to t (engineering shear strain)."""
    if scene["kind"] == "simple_shear":
        return float(scene["shear_rate"]) * t
    j0, j1, t_hold, t_ramp = _annular(scene)
    if t <= t_hold:
        return 2.0 * j0 * t
    g = 2.0 * j0 * t_hold
    tr = min(t - t_hold, t_ramp)
    if t_ramp > 0.0:
        g += 2.0 * (j0 * tr + 0.5 * (j1 - j0) * tr * tr / t_ramp)
    return g + 2.0 * j1 * max(t - t_hold - t_ramp, 0.0)


def velocity_gradient(scene: dict, t: float) -> np.ndarray:
    """L [3, 3] (L[a, b] = dv_a/dx_b) at time t."""
    l33 = np.zeros((3, 3))
    l33[0, 2] = shear_rate(scene, t)
    return l33


def initial_stress(scene: dict) -> np.ndarray:
    """Voigt [6] (Pa): sigma_xx = sigma_yy = K0 sigma_zz with mean pressure p0.

    sigma_zz = -3 p0 / (1 + 2 K0); K0 = 1 (default) gives -p0 I.
    """
    p0 = float(scene["p0"])
    k0 = float(scene.get("K0", 1.0))
    szz = -3.0 * p0 / (1.0 + 2.0 * k0)
    return np.array([k0 * szz, k0 * szz, szz, 0.0, 0.0, 0.0])
