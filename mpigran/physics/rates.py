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

from ..neighbours import PairFinder
from ..particles import GRANULAR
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
        pi, pj = self.pairs.find(p.x, p.n_owned, self.radius)
        self.n_pairs = len(pi)
        w, gradw = pair_kernel(p.x, pi, pj, self.h, self.dim)
        t0 = tm.add("neighbours", t0)

        n = p.n_owned
        self._scratch(n)
        pass1(pi, pj, gradw, p.x, p.v, p.m, p.rho, n, self.A, self.Lt, self.G)
        t0 = tm.add("rates", t0)
        if self.num["renormalise"]:
            self.n_fallback = renormalise(self.A, self.num["renorm_det_min"],
                                          self.num["renorm_cond_max"], self.M, self.fallback)
        else:
            self.M[...] = np.eye(self.dim)
            self.n_fallback = 0
        t0 = tm.add("renormalisation", t0)
        finish_pass1(self.Lt, self.G, self.M, p.owned("L"), p.owned("drho"))
        t0 = tm.add("rates", t0)

        self.material.update(p)
        t0 = tm.add("constitutive", t0)
        if not sc.momentum:
            return
        self.halo.refresh(p, ["sigma"])
        t0 = tm.add("halo", t0)
        dv = p.owned("dv")
        momentum(pi, pj, gradw, p.x, p.v, p.m, p.rho, p.sigma, self.num["c"], self.h,
                 self.num["alpha_av"], self.num["beta_av"], n, dv)
        dv += self.gravity
        kind = p.owned("kind")
        dv[kind != GRANULAR] = 0.0      # walls / imposed particles do not accelerate
        tm.add("rates", t0)
