"""Prescribed rigid motion of wall (dummy) particles (docs/walls.md §1.1).

One ``WallMotion`` describes one rigid wall: fixed, translating with a
velocity u, or rotating with angular speed omega about the y axis through
``center`` (2-D: in the x-z plane; 3-D: about the line through ``center``
parallel to y). omega > 0 is counter-clockwise in the (x, z) plane, i.e.
v = (-omega (z - c_z), omega (x - c_x)); in right-handed (x, y, z) this is
the angular-velocity vector -omega e_y. The same convention is used by
``boundaries.rigid_velocity`` so that v_wall(y) matches ``velocity``.

Time profile s(t) (applied to omega and to u alike): 0 before
``start_time``, linear from 0 to 1 over ``ramp_time``, then 1
(``ramp_time = 0``: a step at ``start_time``). Displacement and angle use
the exact integral S(t) = int s dt of this piecewise-linear profile, and
positions are always evaluated from the reference positions x_ref at t = 0
and theta(t), never incrementally, so rotating walls stay on their radius
to round-off for any number of steps.

Arrays: x_ref, x [n, dim] m (2-D = (x, z), z vertical, index dim - 1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ("fixed", "translate", "rotate")


@dataclass(frozen=True, init=False)
class WallMotion:
    """Rigid wall motion. The constructor takes ``velocity`` (u [dim] m/s,
    translate only) and stores it as the field ``u``, because ``velocity``
    is the method v(x, t)."""

    kind: str                   # "fixed" | "translate" | "rotate"
    u: tuple                    # [dim] m/s, translate only
    center: tuple               # [dim] m, rotate only
    omega: float                # 1/s, rotate only, > 0 counter-clockwise in (x, z)
    ramp_time: float            # s, linear ramp of s(t) from 0 to 1
    start_time: float           # s, s(t) = 0 before

    def __init__(self, kind="fixed", velocity=(), center=(), omega=0.0,
                 ramp_time=0.0, start_time=0.0):
        if kind not in KINDS:
            raise ValueError(f"WallMotion kind must be one of {KINDS}, got {kind!r}")
        if not ramp_time >= 0.0:
            raise ValueError(f"WallMotion ramp_time must be >= 0, got {ramp_time}")
        u = tuple(float(a) for a in np.ravel(velocity))
        c = tuple(float(a) for a in np.ravel(center))
        if kind == "translate" and len(u) not in (2, 3):
            raise ValueError("translating WallMotion needs velocity[dim]")
        if kind == "rotate" and len(c) not in (2, 3):
            raise ValueError("rotating WallMotion needs center[dim]")
        for name, val in (("kind", kind), ("u", u), ("center", c), ("omega", float(omega)),
                          ("ramp_time", float(ramp_time)), ("start_time", float(start_time))):
            object.__setattr__(self, name, val)

    # -- time profile ---------------------------------------------------------
    def ramp(self, t):
        """s(t) in [0, 1]."""
        tau = t - self.start_time
        if tau < 0.0:
            return 0.0
        if tau >= self.ramp_time:
            return 1.0
        return tau / self.ramp_time

    def ramp_integral(self, t):
        """S(t) = int_0^t s dt' in s (exact for the piecewise-linear s)."""
        tau = t - self.start_time
        if tau <= 0.0:
            return 0.0
        tr = self.ramp_time
        if tau < tr:
            return 0.5 * tau * tau / tr
        return tau - 0.5 * tr

    def ramp_rate(self, t):
        """ds/dt in 1/s (0 outside the ramp; the step of ramp_time = 0 is not resolved)."""
        tau = t - self.start_time
        if self.ramp_time > 0.0 and 0.0 <= tau < self.ramp_time:
            return 1.0 / self.ramp_time
        return 0.0

    def omega_at(self, t):
        return self.omega * self.ramp(t) if self.kind == "rotate" else 0.0

    def theta(self, t):
        """Rotation angle theta(t) = int omega dt in rad."""
        return self.omega * self.ramp_integral(t) if self.kind == "rotate" else 0.0

    # -- kinematics -------------------------------------------------------------
    def position(self, x_ref, t):
        """x [n, dim] at time t from x_ref [n, dim] (positions at t = 0)."""
        x_ref = np.asarray(x_ref, dtype=np.float64)
        if self.kind == "fixed":
            return x_ref.copy()
        if self.kind == "translate":
            return x_ref + np.asarray(self.u) * self.ramp_integral(t)
        dim = x_ref.shape[1]
        zi = dim - 1
        c = np.asarray(self.center)
        th = self.theta(t)
        ct, st = np.cos(th), np.sin(th)
        dx = x_ref[:, 0] - c[0]
        dz = x_ref[:, zi] - c[zi]
        x = x_ref.copy()                    # y (3-D) is unchanged
        x[:, 0] = c[0] + ct * dx - st * dz
        x[:, zi] = c[zi] + st * dx + ct * dz
        return x

    def velocity(self, x, t):
        """v [n, dim] at current positions x [n, dim]: u s(t), or omega(t) x (x - c)."""
        x = np.asarray(x, dtype=np.float64)
        v = np.zeros_like(x)
        if self.kind == "translate":
            v[:] = np.asarray(self.u) * self.ramp(t)
        elif self.kind == "rotate":
            zi = x.shape[1] - 1
            w = self.omega_at(t)
            v[:, 0] = -w * (x[:, zi] - self.center[zi])
            v[:, zi] = w * (x[:, 0] - self.center[0])
        return v

    def acceleration(self, x, t):
        """a [n, dim] at current positions x: u ds/dt, or alpha x r - omega^2 r."""
        x = np.asarray(x, dtype=np.float64)
        a = np.zeros_like(x)
        if self.kind == "translate":
            a[:] = np.asarray(self.u) * self.ramp_rate(t)
        elif self.kind == "rotate":
            zi = x.shape[1] - 1
            w = self.omega_at(t)
            al = self.omega * self.ramp_rate(t)
            dx = x[:, 0] - self.center[0]
            dz = x[:, zi] - self.center[zi]
            a[:, 0] = -al * dz - w * w * dx
            a[:, zi] = al * dx - w * w * dz
        return a

    def rigid(self, t, dim):
        """(u [dim], c [dim], omega) at t for the kernels: v_wall(y) = u + omega x (y - c)."""
        u = np.zeros(dim)
        c = np.zeros(dim)
        if self.kind == "translate":
            u[:] = np.asarray(self.u) * self.ramp(t)
        elif self.kind == "rotate":
            c[:] = self.center
        return u, c, self.omega_at(t)
