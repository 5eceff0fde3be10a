"""Axisymmetric collapse of a granular column (docs/method/scenes.md §7), 3-D only.

A cylinder of granular material, radius ``radius`` (r0) and height ``height`` (h0),
stands centred on the z axis (x = y = 0, z vertical = the last axis) on a no-slip
floor disc of radius ``floor_radius``, held by a cylindrical wall. It settles
inside the cylinder for ``settle_time`` (simulation time runs from -settle_time);
at t = 0 the cylinder is removed instantly: its particles are lifted by the
cylinder's own height plus 2 wall thicknesses and a margin, out of reach of the
flow (the global particle count, and the ids, stay fixed), as the channel
collapse parks its gate (scenes/collapse.py).

Every body is a stack of concentric rings in the x-y plane: ring k has radius
r_k = r_in + (k + 1/2) dx, n_k = max(1, round(2 pi r_k / dx)) particles and each
particle the mass rho x (2 pi r_k dx / n_k) x dx, so the rings of the column
together hold rho pi r0^2 h0 exactly (a square lattice cut by a circle leaves a
ragged, gapped edge: scenes/drum.py). Each body is one segment numbered layer by
layer, ring by ring; a particle is built from its local index in closed form.
"""
from __future__ import annotations

import math

import numpy as np

from ..domain import Domain
from ..particles import GRANULAR, WALL
from .base import Scene, cells_along
from .granular import (prologue, EVOLVED, FIELDS, NEEDS, motion_recorder, bulk_density, geostatic_stress,
                       park_wall, particles, vertical)
from .segments import Segments


def ring_counts(r_in, n_rings, dx):
    """(radii [ring], particles per ring [ring]) of rings r_in + (k + 1/2) dx, k < n_rings."""
    r = r_in + (np.arange(n_rings) + 0.5) * dx
    n = np.maximum(1, np.rint(2.0 * math.pi * r / dx)).astype(np.int64)
    return r, n


def ring_stack(r_in, n_rings, z0, n_layers, dx, kind, rho, p_stress=None, normal=None):
    """(count, make) of a stack of ``n_layers`` ring layers from z0 (bottom face) up.

    Local index -> (layer, position in the layer); the position falls in ring k
    where the cumulative ring counts pass it (a searchsorted over n_rings values).
    ``p_stress(x) -> sigma_h [n, 6]`` gives the granular initial stress; ``normal``
    ([3] or False) adds the field n_wall (that vector, False: zero), for a Coulomb floor.
    """
    r, n = ring_counts(r_in, n_rings, dx)
    start = np.concatenate(([0], np.cumsum(n)))        # [ring + 1] first index of each ring in a layer
    per_layer = int(start[-1])
    cell = 2.0 * math.pi * r * dx / n * dx             # [ring] m^3: ring volume / its count

    def make(local):
        layer, q = np.divmod(local, per_layer)
        k = np.searchsorted(start, q, side="right") - 1  # ring of each particle
        i = q - start[k]                                 # position along its ring
        ang = 2.0 * math.pi * (i + 0.5) / n[k]
        x = np.stack([r[k] * np.cos(ang), r[k] * np.sin(ang), z0 + (layer + 0.5) * dx], axis=1)
        d = particles(x, kind, rho, dx, 3, None if p_stress is None else p_stress(x))
        d["m"][:] = rho * cell[k]
        if normal is not None:
            d["n_wall"] = np.zeros_like(x) if normal is False else np.broadcast_to(normal, x.shape).copy()
        return d
    return per_layer * int(n_layers), make


def setup(job):
    from ..physics.wall_motion import WallMotion
    from ..physics.walls import FRICTION_FIELDS, wall_body
    sc, mat = job["scene"], job["material"]
    dim, dx, h, nw = prologue(sc)
    if dim != 3:      # jobfile/validate.py refuses it first; a scene built from a dict must not pass
        raise ValueError("[scene] key 'dim': kind 'axisymmetric_collapse' is a 3-D scene: set dim = 3")
    r0, h0, Rf = sc["radius"], sc["height"], sc["floor_radius"]
    nr = cells_along(r0, dx, "radius")
    nz = cells_along(h0, dx, "height")
    nf = cells_along(Rf, dx, "floor_radius") + nw      # floor rings: out to floor_radius + nw dx
    K0 = sc["K0"]                 # the job's, or 1 - sin(phi) derived when the job is resolved
    rho, g = bulk_density(mat), sc["g"]
    nh = nz + 2 * nw                                   # cylinder height in layers (above the column)
    lift = (nh + 2 * nw + 2) * dx                      # the parked cylinder: its own height + 2 nw dx + 2 dx

    def stress(x):
        return geostatic_stress(h0 - vertical(x), rho, g, K0, mat["p_seed"])

    mu_floor = sc["floor_friction"]    # None: the no-slip dummy floor
    off = None if mu_floor is None else False            # n_wall on every segment, zero off the floor
    segs = Segments()
    segs.add("granular", *ring_stack(0.0, nr, 0.0, nz, dx, GRANULAR, rho, stress, normal=off))
    segs.add("floor", *ring_stack(0.0, nf, -nw * dx, nw, dx, WALL, rho,
                                  normal=None if mu_floor is None else np.array([0.0, 0.0, 1.0])))
    segs.add("cylinder", *ring_stack(r0, nw, 0.0, nh, dx, WALL, rho, normal=off))

    ext = Rf + nw * dx + 1e-9                          # the floor's outer edge (+ round-off)
    domain = Domain((-ext, -ext, -nw * dx - 1e-9), (ext, ext, lift + nh * dx + nw * dx), (False,) * 3)
    fixed = WallMotion(kind="fixed", velocity=np.zeros(dim), center=np.zeros(dim), omega=0.0,
                       ramp_time=0.0, start_time=0.0)
    friction = {"floor": mu_floor} if mu_floor is not None else {}
    walls = [wall_body(name, segs.id_range(name), fixed, dx, g, h0, friction.get(name, math.inf))
             for name in ("floor", "cylinder")]
    (lo, hi), fl, cy = (segs.id_range(name) for name in ("granular", "floor", "cylinder"))
    return Scene(
        name="axisymmetric_collapse", dim=dim, domain=domain, n_global=segs.n, h=h, dx=dx,
        recorder=motion_recorder(job=job, t_start=-sc["settle_time"]),   # + the analysis's per-state figures
        fields=FIELDS + (list(FRICTION_FIELDS) if mu_floor is not None else []), evolved=EVOLVED,
        generate=segs.generate, material="granular",
        momentum=True, gravity=np.array([0.0, 0.0, -g]), walls=walls,
        t_start=-sc["settle_time"], events=[(0.0, park_wall("cylinder", 2, lift))],   # t = 0: the cylinder lifted clear
        postprocess=_postprocess, needs_fields=NEEDS + ("L",),
        info={"radius": r0, "height": h0, "aspect_ratio": h0 / r0, "floor_radius": Rf, "K0": K0,
              "rho0": rho, "granular_ids": (lo, hi), "n_granular": hi - lo,
              "n_floor": fl[1] - fl[0], "n_cylinder": cy[1] - cy[0], "cylinder_lift": lift},
    )


def _postprocess(run_dir, job):
    from ..analysis.axisymmetric import analyse
    return analyse(run_dir, job)
