"""One evaluation of the rates: the step recipe of design property 4 (docs/architecture.md).

    halo.build(x, v, rho, m, kind)         # ranks and periodic images, radius 2h + skin
    pairs = find_pairs(x)                  # half list, owned first
      (later evaluations of the same step: halo.refresh(x, v, rho), same pairs)
    pass 1: A_i, L_i (eq. 22), drho (eq. 20)   corrected gradient M_i = A_i^-T
    local : sigma_v(D), dsigma_h/dt            material stage
    halo.refresh(sigma)                    # ghost stresses consistent
    pass 2: dv/dt (eq. 21)                 # uncorrected, antisymmetric

The halo object is passed in (duck-typed: ``build``, ``refresh``); this
module never imports mpi4py. Scenes with imposed velocity stop after the
local stage (no ghost stress, no momentum pass).

Pair-list reuse within a step (issue 9): ``begin_step(skin)`` makes the next
evaluation build the ghosts and the half list with radius 2h + skin; the
other evaluations of that step refresh the ghost positions and reuse both.
The caller chooses skin >= the largest change of any pair distance between
the evaluations (2 x stage shift x dt x max speed), so every pair closer
than 2h at a later stage is in the list; pairs beyond 2h get a zero kernel
gradient, so results equal a fresh search up to summation order.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..neighbours import NeighbourGridError, PairFinder
from .pairs import finish_pass1, momentum, pair_kernel, pass1
from .renormalisation import renormalise
from .particle_loops import add_gravity
from .walls import wall_set

GHOST_FIELDS = ["x", "v", "rho", "m", "kind", "id"]
_STAGE_FIELDS = ("x", "v", "rho")              # what a later evaluation of a step refreshes


def pair_skin(dt, speed, h, shift, max_radius):
    """Skin (m) of a step's pair list, or None: search at every evaluation.

    Between the evaluations of a step a particle moves by at most ``shift`` x dt x its
    speed (granular: v^n; walls: the prescribed motion), so no pair distance changes by
    more than 2 x shift x dt x ``speed`` (the largest of them). A step whose skin would
    exceed h/2, or whose radius 2h + skin the periodic box (``max_radius``), searches
    every time.
    """
    skin = 2.0 * shift * dt * speed * (1.0 + 1e-6) + 1e-12 * h
    if not math.isfinite(skin) or skin > 0.5 * h or 2.0 * h + skin > max_radius:
        return None
    return skin


class Timers(dict):
    """Accumulated wall seconds per phase (for progress lines and the benchmark)."""

    def add(self, name, t0):
        t1 = time.perf_counter()
        self[name] = self.get(name, 0.0) + (t1 - t0)
        return t1


class RateEvaluator:
    def __init__(self, scene, numerics, material, halo):
        self.scene = scene
        self.dim = scene.dim
        self.h = scene.h
        self.radius = 2.0 * scene.h                    # Wendland C6 support
        self.num = numerics
        self.material = material                      # physics.constitutive adapter
        self.halo = halo
        self.pair_finder = PairFinder(scene.dim)
        self.gravity = np.asarray(scene.gravity, dtype=np.float64)
        self.timers = Timers()
        self.n_fallback = 0
        self.n_pairs = 0
        self._scratch_n = -1
        self._vol = np.empty(0)                        # [row] V = m / rho scratch of pass 1
        self._skin = None             # this step's pair-list skin (m); None: search every call
        self._reuse = False           # a list of this step exists and may be reused
        self.n_builds = 0             # pair searches done (for tests and the benchmark)
        # the scene's wall bodies (a scene without walls gets hooks that do nothing)
        self.walls = wall_set(scene.walls, scene.dim, scene.h, self.gravity, halo, self.timers,
                              numerics["wall_repulsion"], numerics)
        # the job's numerics of every evaluation, read once
        self._renorm = numerics["renormalise"]
        self._det_min, self._cond_max = numerics["renorm_det_min"], numerics["renorm_cond_max"]
        self._c, self._alpha_av, self._beta_av = numerics["c"], numerics["alpha_av"], numerics["beta_av"]
        self._alpha_na, self._na_walls = numerics["alpha_non_affine"], numerics["non_affine_walls"]
        self._sigma_fields = ("sigma", "L") if self._alpha_na > 0 else ("sigma",)
        self.diffusion = None         # numerics.delta_stress: diffusion of sigma_h (physics/stress_diffusion.py)
        if "grad_sigma_h" in scene.fields:
            from .stress_diffusion import StressDiffusion
            self.diffusion = StressDiffusion(scene.dim, scene.h, numerics["delta_stress"], numerics["c"])

    def _scratch(self, n):
        if n != self._scratch_n:
            d = self.dim
            self.A = np.zeros((n, d, d))     # [particle, dim, dim] moment matrix
            self.Lt = np.zeros((n, d, d))    # [particle, dim, dim] uncorrected grad v
            self.G = np.zeros((n, d, d))     # [particle, dim, dim] continuity tensor
            self.M = np.zeros((n, d, d))     # [particle, dim, dim] A^-T or I
            self.fallback = np.zeros(n, dtype=np.int8)
            self._scratch_n = n

    def begin_step(self, skin):
        """Next call builds halo + pairs with radius 2h + skin; later calls in the step reuse them."""
        self._skin = skin
        self._reuse = False

    def end_step(self):
        self._skin = None
        self._reuse = False

    def _pairs_for(self, p):
        """(pi, pj): a fresh half list (halo built first) or this step's list (ghosts refreshed)."""
        if self._reuse:
            self.halo.refresh(p, _STAGE_FIELDS)          # images get their periodic shift
            return self._pi, self._pj
        radius = self.radius + (self._skin or 0.0)
        self.halo.build(p, GHOST_FIELDS, radius)
        try:
            pi, pj = self.pair_finder.find(p.x, p.n_owned, radius)
        except NeighbourGridError as exc:      # a particle flung far away (robustness.md)
            row = exc.row
            who = f"particle id {int(p.id[row])}" if row is not None and 0 <= row < p.n_total else "a particle"
            raise NeighbourGridError(f"{who} at x = {exc.position} is far outside the cloud: {exc}",
                                     row, exc.position) from None
        self.n_builds += 1
        self._pi, self._pj = pi, pj
        self._reuse = self._skin is not None
        return pi, pj

    def __call__(self, p, t):
        if self._vol.shape[0] < p.n_total:
            self._vol = np.empty(p.n_total + p.n_total // 4 + 16)
        tm = self.timers
        t0 = time.perf_counter()
        sc = self.scene
        if sc.imposed_velocity is not None:
            p.owned("v")[...] = sc.imposed_velocity(p.owned("x"), t)
        pi, pj = self._pairs_for(p)
        self.n_pairs = len(pi)
        t0 = tm.add("neighbours", t0)

        n = p.n_owned
        t0 = self.walls.velocity(p, pi, pj, t, t0)     # dummy velocities, ghosts refreshed
        self._scratch(n)
        pass1(pi, pj, p.x, p.v, p.m, p.rho, self.h, n, self.A, self.Lt, self.G, self._vol)
        t0 = tm.add("rates", t0)
        M = self.M
        if self._renorm:
            self.n_fallback = renormalise(self.A, self._det_min, self._cond_max, M, self.fallback)
        else:
            M[...] = np.eye(self.dim)
            self.n_fallback = 0
        t0 = tm.add("renormalisation", t0)
        finish_pass1(self.Lt, self.G, M, p.owned("L"), p.owned("drho"))
        t0 = tm.add("rates", t0)

        self.material.update(p)
        if self.diffusion is not None:            # numerics.delta_stress > 0 (physics/stress_diffusion.py)
            self.halo.refresh(p, ["sigma_h"])
            self.diffusion.gradient(pi, pj, p)
            self.halo.refresh(p, self.diffusion.fields())
            self.diffusion.add_rate(pi, pj, p)
        kind = p.owned("kind")
        self.walls.freeze_rates(p)
        t0 = tm.add("constitutive", t0)
        if not sc.momentum:
            return
        recon = self._alpha_na > 0
        self.halo.refresh(p, self._sigma_fields)
        t0 = tm.add("halo", t0)
        t0 = self.walls.stress(p, t, t0)               # dummy stresses, ghosts refreshed
        dv = p.owned("dv")
        momentum(pi, pj, p.x, p.v, p.m, p.rho, p.sigma, self._c, self.h,
                 self._alpha_av, self._beta_av, n, dv, p.L if recon else None, self._alpha_na,
                 na_kind=None if self._na_walls else p.kind)
        t0 = tm.add("rates", t0)
        t0 = self.walls.repulse(p, dv, t0)
        add_gravity(dv, self.gravity, kind)     # walls / imposed particles do not accelerate
        tm.add("rates", t0)

    def regularise(self, p):
        """First-order MLS filter of sigma_h (docs/method/stabilisers.md §2); returns the skipped count."""
        from .regularisation import mls_filter
        t0 = time.perf_counter()
        self._reuse = False                    # the search below replaces the step's list
        self.halo.build(p, GHOST_FIELDS + ["sigma_h"])
        pi, pj = self.pair_finder.find(p.x, p.n_owned, self.radius)
        w, _ = pair_kernel(p.x, pi, pj, self.h, self.dim)
        n_skip = mls_filter(pi, pj, w, p.x, p.m, p.rho, p.kind, p.sigma_h, p.n_owned, self.h,
                            cond_max=self.num["regularise_cond_max"],
                            weight=self.num["regularise_weight"])
        self.timers.add("regularise", t0)
        return n_skip
