"""One evaluation of the rates: the step recipe of DESIGN.md property 4.

    halo.build(x, v, rho, m, kind)         # ranks and periodic images
    pairs = find_pairs(x)                  # half list, owned first
    pass 1: A_i, L_i (eq. 22), drho (eq. 20)   corrected gradient M_i = A_i^-T
    local : sigma_v(D), dsigma_h/dt            material stage
    halo.refresh(sigma)                    # ghost stresses consistent
    pass 2: dv/dt (eq. 21)                 # uncorrected, antisymmetric

The halo object is passed in (duck-typed: ``build``, ``refresh``); this
module never imports mpi4py. Scenes with imposed velocity stop after the
local stage (no ghost stress, no momentum pass).
"""
from __future__ import annotations

import time

import numpy as np

from ..neighbours import NeighbourGridError, PairFinder
from ..particles import GRANULAR, WALL
from .pairs import finish_pass1, momentum, pair_kernel, pass1
from .renormalisation import renormalise

GHOST_FIELDS = ["x", "v", "rho", "m", "kind", "id"]


class Timers(dict):
    """Accumulated wall seconds per phase (for progress lines and the benchmark)."""

    def add(self, name, t0):
        t1 = time.perf_counter()
        self[name] = self.get(name, 0.0) + (t1 - t0)
        return t1


class RateEvaluator:
    def __init__(self, scene, numerics, material_stage, halo):
        self.scene = scene
        self.dim = scene.dim
        self.h = scene.h
        self.radius = 2.0 * scene.h                    # Wendland C6 support
        self.num = numerics
        self.material = material_stage
        self.halo = halo
        self.pairs = PairFinder(scene.dim)
        self.gravity = np.asarray(scene.gravity, dtype=np.float64)
        self.timers = Timers()
        self.n_fallback = 0
        self.n_pairs = 0
        self._scratch_n = -1
        self._w, self._gw = np.empty(0), np.empty((0, scene.dim))
        self.walls = scene.walls
        if self.walls is not None:
            # Only scenes with walls import (and so compile) the wall kernels.
            from . import boundaries
            self._bnd = boundaries
            self._wi = self._wj = np.empty(0, np.int32)   # wall-granular pair sub-list
            self._ww = np.empty(0)

    def _scratch(self, n):
        if n != self._scratch_n:
            d = self.dim
            self.A = np.zeros((n, d, d))     # [particle, dim, dim] moment matrix
            self.Lt = np.zeros((n, d, d))    # [particle, dim, dim] uncorrected grad v
            self.G = np.zeros((n, d, d))     # [particle, dim, dim] continuity tensor
            self.M = np.zeros((n, d, d))     # [particle, dim, dim] A^-T or I
            self.fallback = np.zeros(n, dtype=np.int8)
            self._scratch_n = n

    def __call__(self, p, t):
        tm = self.timers
        t0 = time.perf_counter()
        sc = self.scene
        if sc.imposed_velocity is not None:
            p.owned("v")[...] = sc.imposed_velocity(p.owned("x"), t)
        self.halo.build(p, GHOST_FIELDS)
        t0 = tm.add("halo", t0)
        try:
            pi, pj = self.pairs.find(p.x, p.n_owned, self.radius)
        except NeighbourGridError as exc:      # SPEC 7: a particle flung far away
            row = exc.row
            who = f"particle id {int(p.id[row])}" if row is not None and 0 <= row < p.n_total else "a particle"
            raise NeighbourGridError(f"{who} at x = {exc.position} is far outside the cloud: {exc}",
                                     row, exc.position) from None
        self.n_pairs = len(pi)
        if len(self._w) < len(pi):                   # pair buffers reused across calls
            self._w, self._gw = np.empty(2 * len(pi)), np.empty((2 * len(pi), self.dim))
        w, gradw = pair_kernel(p.x, pi, pj, self.h, self.dim,
                               out=(self._w[:len(pi)], self._gw[:len(pi)]))
        t0 = tm.add("neighbours", t0)

        n = p.n_owned
        if self.walls is not None:
            # SPEC 5: no-slip wall velocity mirrored about the rigid wall motion,
            # then pushed to the ghosts of the other ranks.
            if len(self._wi) < len(pi):
                self._wi, self._wj = np.empty(len(pi), np.int32), np.empty(len(pi), np.int32)
                self._ww = np.empty(len(pi))
            nw = self._bnd.wall_pairs(pi, pj, w, p.kind, self._wi, self._wj, self._ww)
            wi, wj, ww = self._wi[:nw], self._wj[:nw], self._ww[:nw]
            u, c, om = self.walls.motion.rigid(t, self.dim)
            self._bnd.wall_velocity(wi, wj, ww, p.kind, p.x, p.v, n, u, c, om, p.v)
            self.halo.refresh(p, ["v"])
            t0 = tm.add("walls", t0)
        self._scratch(n)
        pass1(pi, pj, gradw, p.x, p.v, p.m, p.rho, n, self.A, self.Lt, self.G)
        t0 = tm.add("rates", t0)
        M = self.M
        if self.num["renormalise"]:
            self.n_fallback = renormalise(self.A, self.num["renorm_det_min"],
                                          self.num["renorm_cond_max"], M, self.fallback)
        else:
            M[...] = np.eye(self.dim)
            self.n_fallback = 0
        t0 = tm.add("renormalisation", t0)
        finish_pass1(self.Lt, self.G, M, p.owned("L"), p.owned("drho"))
        t0 = tm.add("rates", t0)

        self.material.update(p)
        kind = p.owned("kind")
        if self.walls is not None:
            wall = kind == WALL               # walls keep their density; their stress is extrapolated
            p.owned("drho")[wall] = 0.0
            p.owned("dsigma_h")[wall] = 0.0
        t0 = tm.add("constitutive", t0)
        if not sc.momentum:
            return
        self.halo.refresh(p, ["sigma"])
        t0 = tm.add("halo", t0)
        if self.walls is not None:
            g_minus_a = self.gravity - self.walls.motion.acceleration(p.owned("x"), t)
            self._bnd.wall_stress(wi, wj, ww, p.kind, p.x, p.rho, p.sigma, n, g_minus_a)
            t0 = tm.add("walls", t0)
            self.halo.refresh(p, ["sigma"])
            t0 = tm.add("halo", t0)
        dv = p.owned("dv")
        momentum(pi, pj, gradw, p.x, p.v, p.m, p.rho, p.sigma, self.num["c"], self.h,
                 self.num["alpha_av"], self.num["beta_av"], n, dv)
        t0 = tm.add("rates", t0)
        if self.walls is not None and self.num["wall_repulsion"]:
            wl = self.walls
            self._bnd.wall_repulsion(wi, wj, p.kind, p.x, wl.r0, wl.strength, wl.p1, wl.p2, n, dv)
            t0 = tm.add("walls", t0)
        dv += self.gravity
        dv[kind != GRANULAR] = 0.0      # walls / imposed particles do not accelerate
        tm.add("rates", t0)

    def place_walls(self, p, t):
        """Prescribed wall positions x_b(t) from x_ref (never incremental: no drift)."""
        if self.walls is None:
            return
        wall = p.owned("kind") == WALL
        if wall.any():
            p.owned("x")[wall] = self.walls.motion.position(p.owned("x_ref")[wall], t)

    def regularise(self, p):
        """First-order MLS filter of sigma_h (SPEC 2.3); returns the skipped count."""
        from .regularisation import mls_filter
        t0 = time.perf_counter()
        self.halo.build(p, GHOST_FIELDS + ["sigma_h"])
        pi, pj = self.pairs.find(p.x, p.n_owned, self.radius)
        w, _ = pair_kernel(p.x, pi, pj, self.h, self.dim)
        n_skip = mls_filter(pi, pj, w, p.x, p.m, p.rho, p.kind, p.sigma_h, p.n_owned, self.h,
                            cond_max=self.num["regularise_cond_max"],
                            weight=self.num["regularise_weight"])
        self.timers.add("regularise", t0)
        return n_skip
