"""Walls as a list of rigid bodies of dummy particles (docs/walls.md).

A scene declares its walls as a list of ``WallBody``: the global id range of
its WALL particles, its own rigid motion (``WallMotion``) and its repulsion
constants. ``wall_set(bodies, ...)`` gives the rate evaluation what it calls
at each wall step of the recipe: a ``WallSet`` for a scene with walls, or
``NO_WALLS`` (every hook does nothing) for a scene without, which so runs no
wall code and never compiles the wall kernels.

Bodies that share motion and repulsion constants form one group and go
through the kernels in one call; each further group sees the particles of
the other groups' walls masked (their kind set to ``_OTHER_BODY``, which no
kernel treats as WALL or GRANULAR), so every wall particle takes its
velocity, stress and repulsion from its own body's motion. A scene whose
bodies all form one group runs exactly the kernels of a single wall.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..particles import WALL

# Repulsion defaults (docs/walls.md), the one source for the scenes and the tests:
R0_OVER_DX = 0.8      # repulsion range r0 = 0.8 dx: inside the first dummy layer, off at r0
P1 = 12               # repulsive exponent (Monaghan 1994, Lennard-Jones type); an int,
P2 = 4                # attractive exponent: f = 0 at r = r0   (the kernel raises to int powers)
_OTHER_BODY = -1      # kind of a wall particle of another group while a group is processed


@dataclass
class WallBody:
    """One rigid wall: the WALL particles with global ids in [ids[0], ids[1])."""
    name: str
    ids: tuple              # [lo, hi) global ids
    motion: object          # physics.wall_motion.WallMotion
    r0: float               # m, repulsion range
    strength: float         # m^2/s^2, repulsion D (~ g x scene height)
    p1: int = P1
    p2: int = P2

    def holds(self, ids):
        """Mask of the rows of ``ids`` that belong to this body."""
        return (ids >= self.ids[0]) & (ids < self.ids[1])


def wall_body(name, ids, motion, dx, g, height):
    """A body with the default repulsion: range R0_OVER_DX dx, strength g x scene height."""
    return WallBody(name=name, ids=(int(ids[0]), int(ids[1])), motion=motion,
                    r0=R0_OVER_DX * dx, strength=g * height)


class _NoWalls:
    """The wall hooks of a scene without walls: nothing to do."""

    def velocity(self, p, pi, pj, t, t0):
        return t0

    def freeze_rates(self, p):
        pass

    def stress(self, p, t, t0):
        return t0

    def repulse(self, p, dv, t0):
        return t0

    def place(self, p, t):
        pass

    def speed_bound(self, p):
        return 0.0


NO_WALLS = _NoWalls()


def wall_set(bodies, dim, h, gravity, halo, timers, repulsion):
    return WallSet(bodies, dim, h, gravity, halo, timers, repulsion) if bodies else NO_WALLS


class WallSet:
    """The wall steps of one rate evaluation, for every body of the scene.

    ``velocity`` (before pass 1) finds the wall-granular pairs and sets the
    no-slip dummy velocities; ``stress`` (before pass 2) the dummy stresses
    with the hydrostatic correction; ``repulse`` adds the short-range force;
    ``place`` puts the wall particles where their motion says at t.
    """

    def __init__(self, bodies, dim, h, gravity, halo, timers, repulsion):
        from . import boundaries
        self._bnd = boundaries
        self.dim, self.h, self.gravity = dim, h, gravity
        self.halo, self.timers, self.repulsion = halo, timers, repulsion
        groups = {}
        for b in bodies:
            groups.setdefault((b.motion, b.r0, b.strength, b.p1, b.p2), []).append(b)
        self.groups = list(groups.values())     # [[WallBody]] sharing motion and constants
        self._wi = self._wj = np.empty(0, np.int32)   # wall-granular pair sub-list
        self._ww = np.empty(0)
        self._g_tiled = None

    def _kinds(self, kind, ids):
        """Per group, the kind array in which only that group's walls are WALL."""
        if len(self.groups) == 1:
            return [kind]
        out = []
        for group in self.groups:
            k = kind.copy()
            mine = np.zeros(len(ids), dtype=bool)
            for b in group:
                mine |= b.holds(ids)
            k[(kind == WALL) & ~mine] = _OTHER_BODY
            out.append(k)
        return out

    def velocity(self, p, pi, pj, t, t0):
        """No-slip wall velocity mirrored about each body's motion, then pushed to the ghosts."""
        if len(self._wi) < len(pi):
            self._wi, self._wj = np.empty(len(pi), np.int32), np.empty(len(pi), np.int32)
            self._ww = np.empty(len(pi))
        nw = self._bnd.wall_pairs(pi, pj, p.x, self.h, p.kind, self._wi, self._wj, self._ww)
        self.pairs = self._wi[:nw], self._wj[:nw], self._ww[:nw]
        self._kind = self._kinds(p.kind, p.id)
        wi, wj, ww = self.pairs
        for group, kind in zip(self.groups, self._kind):
            u, c, om = group[0].motion.rigid(t, self.dim)
            self._bnd.wall_velocity(wi, wj, ww, kind, p.x, p.v, p.n_owned, u, c, om, p.v)
        self.halo.refresh(p, ["v"])
        return self.timers.add("walls", t0)

    def freeze_rates(self, p):
        from .particle_loops import freeze_wall_rates
        freeze_wall_rates(p.owned("drho"), p.owned("dsigma_h"), p.owned("kind"))

    def stress(self, p, t, t0):
        """Dummy stresses with the hydrostatic correction, then pushed to the ghosts."""
        wi, wj, ww = self.pairs
        for group, kind in zip(self.groups, self._kind):
            g_minus_a = self._g_minus_a(p, t, group[0].motion)
            self._bnd.wall_stress(wi, wj, ww, kind, p.x, p.rho, p.sigma, p.n_owned, g_minus_a)
        t0 = self.timers.add("walls", t0)
        self.halo.refresh(p, ["sigma"])
        return self.timers.add("halo", t0)

    def repulse(self, p, dv, t0):
        if not self.repulsion:
            return t0
        wi, wj, _ = self.pairs
        for group, kind in zip(self.groups, self._kind):
            b = group[0]
            self._bnd.wall_repulsion(wi, wj, kind, p.x, b.r0, b.strength, b.p1, b.p2, p.n_owned, dv)
        return self.timers.add("walls", t0)

    def _g_minus_a(self, p, t, motion):
        """g - a_wall(x) [n_owned, dim] for the hydrostatic wall-stress correction (docs/walls.md)."""
        n = p.n_owned
        if motion.kind != "fixed":
            return self.gravity - motion.acceleration(p.owned("x"), t)
        if self._g_tiled is None or len(self._g_tiled) != n:
            self._g_tiled = np.ascontiguousarray(np.broadcast_to(self.gravity, (n, self.dim)))
        return self._g_tiled

    def place(self, p, t):
        """Prescribed wall positions x_b(t) from x_ref (never incremental: no drift)."""
        from .particle_loops import reset_fixed_walls
        for group, kind in zip(self.groups, self._kinds(p.owned("kind"), p.owned("id"))):
            motion = group[0].motion
            if motion.kind == "fixed":
                reset_fixed_walls(p.owned("x"), p.owned("x_ref"), kind)
                continue
            wall = kind == WALL
            if wall.any():
                p.owned("x")[wall] = motion.position(p.owned("x_ref")[wall], t)

    def speed_bound(self, p):
        """max |v| this rank's wall particles can reach (full ramp); 0 without any."""
        loc = 0.0
        for group, kind in zip(self.groups, self._kinds(p.owned("kind"), p.owned("id"))):
            x = p.owned("x")[kind == WALL]
            if len(x):
                v = group[0].motion.velocity(x, 1e300)
                loc = max(loc, float(np.sqrt((v * v).sum(axis=1)).max()))
        return loc
