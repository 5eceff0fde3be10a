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

Wall friction (docs/walls.md §3): ``WallBody.friction`` is a Coulomb
coefficient mu_w >= 0; ``math.inf`` (the default) is the no-slip wall, whose
kernels are the ones of before, 0 is free slip. A body with a finite mu_w
needs the particle field ``n_wall`` (FRICTION_FIELDS): the unit normal of its
WALL particles in the reference configuration (x_ref), pointing from the
wall into the granular side; the kernels rotate it with the body. Its slip
state is carried from one evaluation to the next in the WALL particles'
``v`` (``place``): v_wall(x_b, t) + the slip velocity of the material over
b, v_wall where it sticks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..particles import WALL
from .wall_traction import NO_NORMALS

# Repulsion defaults (docs/walls.md), the one source for the scenes and the tests:
R0_OVER_DX = 0.8      # repulsion range r0 = 0.8 dx: inside the first dummy layer, off at r0
P1 = 12               # repulsive exponent (Monaghan 1994, Lennard-Jones type); an int,
P2 = 4                # attractive exponent: f = 0 at r = r0   (the kernel raises to int powers)
_OTHER_BODY = -1      # kind of a wall particle of another group while a group is processed
FRICTION_FIELDS = ("n_wall",)   # particle fields a scene with a frictional wall allocates
NORMAL_TOL = 1e-6     # |n_wall| of a frictional wall particle must be 1 within this
NORMAL_ALIGN = 0.5    # a frictional row slips only if its granular neighbours lie within 60 deg of
                      # its normal (-G_b . n >= 0.5 |G_b|, docs/walls.md §3.2); others are no-slip
_NO_L = np.zeros((0, 3, 3))   # no non-affine viscosity (numerics.alpha_non_affine = 0)
NO_SPRING = np.zeros((0, 1))      # no stick spring (numerics.wall_stick_stiffness = 0)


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
    friction: float = math.inf   # Coulomb mu_w >= 0: inf = no-slip, 0 = free slip (docs/walls.md §3)

    def __post_init__(self):
        mu = float(self.friction)
        if not mu >= 0.0:
            raise ValueError(f"wall body {self.name!r}: friction must be >= 0 (inf: no-slip), got {self.friction!r}")
        self.friction = mu

    @property
    def frictional(self):
        """True for a finite Coulomb coefficient (the friction kernels and ``n_wall``)."""
        return math.isfinite(self.friction)

    def holds(self, ids):
        """Mask of the rows of ``ids`` that belong to this body."""
        return (ids >= self.ids[0]) & (ids < self.ids[1])


def wall_body(name, ids, motion, dx, g, height, friction=math.inf):
    """A body with the default repulsion: range R0_OVER_DX dx, strength g x scene height."""
    return WallBody(name=name, ids=(int(ids[0]), int(ids[1])), motion=motion,
                    r0=R0_OVER_DX * dx, strength=g * height, friction=friction)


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


@njit(cache=True, fastmath=False)
def group_kinds(kind, ids, lo, hi, body_group, out):
    """out [group, row] = kind, except that a WALL row whose id lies in no body of that group
    ([lo, hi) per body, body_group its group) is _OTHER_BODY there."""
    for p in range(kind.shape[0]):
        k = kind[p]
        if k != WALL:
            for g in range(out.shape[0]):
                out[g, p] = k
            continue
        mine = -1
        for b in range(lo.shape[0]):
            if lo[b] <= ids[p] < hi[b]:
                mine = body_group[b]
                break
        for g in range(out.shape[0]):
            out[g, p] = k if g == mine else _OTHER_BODY


def wall_set(bodies, dim, h, gravity, halo, timers, repulsion, numerics=None):
    """``numerics``: the job's [numerics] (c, alpha_av, beta_av, alpha_non_affine), which a
    frictional wall needs for the viscous part of its force (docs/walls.md §3.3)."""
    return WallSet(bodies, dim, h, gravity, halo, timers, repulsion, numerics) if bodies else NO_WALLS


class WallSet:
    """The wall steps of one rate evaluation, for every body of the scene.

    ``velocity`` (before pass 1) finds the wall-granular pairs and sets the
    dummy velocities (no-slip, or stick/slip for a frictional body); ``stress``
    (before pass 2) the dummy stresses with the hydrostatic correction (and the
    Coulomb cap where a frictional wall slips); ``repulse`` adds the short-range
    force; ``place`` puts the wall particles where their motion says at t (and
    stores a frictional wall's slip state in its v).
    """

    def __init__(self, bodies, dim, h, gravity, halo, timers, repulsion, numerics=None):
        from . import boundaries
        self._bnd = boundaries
        self.dim, self.h, self.gravity = dim, h, gravity
        self.halo, self.timers, self.repulsion = halo, timers, repulsion
        groups = {}
        for b in bodies:
            groups.setdefault((b.motion, b.r0, b.strength, b.p1, b.p2, b.friction), []).append(b)
        self.groups = list(groups.values())     # [[WallBody]] sharing motion, constants and friction
        flat = [(b, g) for g, group in enumerate(self.groups) for b in group]
        self._body_lo = np.array([b.ids[0] for b, _ in flat], dtype=np.int64)   # [body] id ranges
        self._body_hi = np.array([b.ids[1] for b, _ in flat], dtype=np.int64)
        self._body_group = np.array([g for _, g in flat], dtype=np.int64)
        self._kbuf = {}                   # slot -> [group, row] kinds of _kinds
        self._wi = self._wj = np.empty(0, np.int32)   # wall-granular pair sub-list
        self._ww = np.empty(0)
        self._g_tiled = None
        self.frictional = any(g[0].frictional for g in self.groups)
        self._fric = None                 # physics/wall_friction.py, imported only for a Coulomb wall
        if self.frictional:
            from . import wall_friction
            self._fric = wall_friction
        self._checked = False
        self._slip = self._vrel = self._state = None   # frictional walls' per-row scratch [n_owned, ...]
        self.n_slipping = 0               # this rank's slipping wall rows at the last stress stage
        self.n_no_slip_rows = 0           # frictional rows held no-slip: not facing the material
        num = numerics or {}
        # the momentum pass's artificial viscosity, part of a frictional wall's force (§3.3); the
        # non-affine term acts on wall pairs only with numerics.non_affine_walls (physics/pairs.py)
        alpha_na = float(num.get("alpha_non_affine", 0.0)) if num.get("non_affine_walls", True) else 0.0
        self._shear = num.get("wall_shear", "none") == "gravity"   # physics/wall_traction.py
        self._normals = NO_NORMALS
        self._visc = (float(num.get("c", 0.0)), float(num.get("alpha_av", 0.0)),
                      float(num.get("beta_av", 0.0)), alpha_na)
        # static friction: the stick spring of Coulomb rows (wall_friction.wall_stress_friction, docs/walls.md §3.6)
        self.kappa = float(num.get("wall_stick_stiffness", 0.0)) if self.frictional else 0.0
        if self.frictional and numerics is None:
            raise ValueError("a frictional wall needs the job's numerics (wall_set(..., numerics))")

    def _kinds(self, kind, ids, slot="owned"):
        """Per group, the kind array in which only that group's walls are WALL: rows of a
        reused [group, row] buffer, filled in one pass. ``slot`` names the buffer: "all" for
        the evaluation's kinds (owned + ghost rows, kept in ``_kind`` until the next
        evaluation), "owned" for the calls on owned rows in between."""
        if len(self.groups) == 1:
            return [kind]
        n = len(kind)
        buf = self._kbuf.get(slot)
        if buf is None or buf.shape[1] < n:
            buf = self._kbuf[slot] = np.empty((len(self.groups), n + n // 4 + 16), dtype=kind.dtype)
        out = buf[:, :n]
        group_kinds(kind, ids, self._body_lo, self._body_hi, self._body_group, out)
        return list(out)

    def _check_normals(self, p):
        """A frictional body needs unit normals n_wall on its wall particles (once per run)."""
        self._checked = True
        bad = [b for g in self.groups for b in g if b.frictional]
        if not p.has("n_wall"):
            raise ValueError(f"wall body {bad[0].name!r} has friction {bad[0].friction:g} but the scene "
                             f"allocates no particle field 'n_wall' (the unit wall normals, "
                             f"docs/walls.md §3.1)")
        ids, kind, nw = p.owned("id"), p.owned("kind"), p.owned("n_wall")
        for b in bad:
            sel = b.holds(ids) & (kind == WALL)
            norm = np.sqrt((nw[sel] ** 2).sum(axis=1))
            off = np.abs(norm - 1.0) > NORMAL_TOL
            if off.any():
                k = int(np.flatnonzero(off)[0])
                raise ValueError(f"wall body {b.name!r} (friction {b.friction:g}): n_wall of wall particle "
                                 f"id {int(ids[sel][k])} has length {norm[k]:.6g}, not 1 "
                                 f"(docs/walls.md §3.1)")

    def _scratch(self, n):
        if self._slip is None or len(self._slip) != n:
            self._slip = np.zeros(n, np.int8)
            self._vrel = np.zeros((n, self.dim))
            self._state = np.zeros((n, self.dim))

    def velocity(self, p, pi, pj, t, t0):
        """Dummy velocities about each body's motion (no-slip, or stick/slip), then pushed to the ghosts."""
        nw = self._bnd.wall_pairs(pi, pj, p.x, self.h, p.kind, self._wi, self._wj, self._ww)
        if nw > len(self._wi):         # sized to the wall pairs (a few % of the list), 1.25x to grow
            cap = nw + nw // 4 + 16
            self._wi, self._wj, self._ww = np.empty(cap, np.int32), np.empty(cap, np.int32), np.empty(cap)
            nw = self._bnd.wall_pairs(pi, pj, p.x, self.h, p.kind, self._wi, self._wj, self._ww)
        self.pairs = self._wi[:nw], self._wj[:nw], self._ww[:nw]
        self._kind = self._kinds(p.kind, p.id, "all")
        wi, wj, ww = self.pairs
        if self.frictional:
            if not self._checked:
                self._check_normals(p)
            self._scratch(p.n_owned)
        n_off = 0
        for group, kind in zip(self.groups, self._kind):
            motion = group[0].motion
            u, c, om = motion.rigid(t, self.dim)
            if not group[0].frictional:
                self._bnd.wall_velocity(wi, wj, ww, kind, p.x, p.v, p.n_owned, u, c, om, p.v)
                continue
            th = motion.theta(t)
            n_off += self._fric.wall_velocity_friction(wi, wj, ww, kind, p.x, p.v, p.m, p.n_owned, u, c, om, p.n_wall,
                                              math.cos(th), math.sin(th), group[0].friction == 0.0,
                                              self.h, NORMAL_ALIGN, p.v, self._slip, self._vrel)
        self.n_no_slip_rows = n_off
        self.halo.refresh(p, ["v"])
        return self.timers.add("walls", t0)

    def freeze_rates(self, p):
        from .particle_loops import freeze_wall_rates
        freeze_wall_rates(p.owned("drho"), p.owned("dsigma_h"), p.owned("kind"))

    def stress(self, p, t, t0):
        """Dummy stresses with the hydrostatic correction (Coulomb-capped where a wall slips),
        then pushed to the ghosts."""
        wi, wj, ww = self.pairs
        n_slip = 0
        if self.kappa > 0.0:
            xi, xi0, dxi = p.owned("wall_xi"), p.owned("wall_xi0"), p.owned("dwall_xi")
            dxi[...] = 0.0                # granular rows and no-slip bodies: no spring
        else:
            xi = xi0 = dxi = NO_SPRING
        if self._shear and self._normals.shape[0] < p.n_owned:
            self._normals = np.zeros((p.n_owned + p.n_owned // 4 + 16, self.dim))   # [row, dim]
        for group, kind in zip(self.groups, self._kind):
            motion = group[0].motion
            g_minus_a = self._g_minus_a(p, t, motion)
            normals = NO_NORMALS
            if self._shear:
                normals = self._normals[:p.n_owned]
                self._bnd.wall_normals(wi, wj, ww, kind, p.x, p.n_owned, normals)
            if not group[0].frictional:
                self._bnd.wall_stress(wi, wj, ww, kind, p.x, p.rho, p.sigma, p.n_owned, g_minus_a, normals)
                continue
            th = motion.theta(t)
            c, alpha, beta, alpha_na = self._visc
            L = p.L if alpha_na > 0 else _NO_L
            n_slip += self._fric.wall_stress_friction(
                wi, wj, ww, kind, p.x, p.v, p.m, p.rho, p.sigma, p.n_owned, g_minus_a, p.n_wall,
                math.cos(th), math.sin(th), group[0].friction, self._slip, self._vrel, self.h,
                c, alpha, beta, L, alpha_na, self._state, normals, self.kappa, xi, xi0, dxi)
        self.n_slipping = n_slip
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
        """Prescribed wall positions x_b(t) from x_ref (never incremental: no drift); a
        frictional wall's v = v_wall(x_b, t) + the slip velocity of its last stress stage
        (the slip state the next velocity stage reads)."""
        from .particle_loops import reset_fixed_walls
        state = self._state if self._state is not None and len(self._state) == p.n_owned else None
        for group, kind in zip(self.groups, self._kinds(p.owned("kind"), p.owned("id"))):
            motion = group[0].motion
            if motion.kind == "fixed":
                reset_fixed_walls(p.owned("x"), p.owned("x_ref"), kind)
                wall = kind == WALL if group[0].frictional and state is not None else None
            else:
                wall = kind == WALL
                if wall.any():
                    p.owned("x")[wall] = motion.position(p.owned("x_ref")[wall], t)
            if group[0].frictional and state is not None and wall.any():
                p.owned("v")[wall] = motion.velocity(p.owned("x")[wall], t) + state[wall]

    def speed_bound(self, p):
        """max |v| this rank's wall particles can reach (full ramp, any time of a table); 0 without any."""
        loc = 0.0
        for group, kind in zip(self.groups, self._kinds(p.owned("kind"), p.owned("id"))):
            sel = kind == WALL
            x = p.owned("x")[sel]
            if len(x):
                xr = p.owned("x_ref")[sel] if group[0].motion.kind == "table" else x
                loc = max(loc, group[0].motion.max_speed(x, xr))
        return loc
