"""Collapse of a granular pile (paper 5.2, docs/method/scenes.md §4).

A pile ``pile_width`` x ``pile_height`` against a left wall on a no-slip floor (or a
Coulomb floor, ``floor_friction``, with static friction from ``numerics.wall_stick_stiffness``),
held by a gate at x = pile_width. The pile settles with the gate in place for
``settle_time`` (simulation time runs from -settle_time), then at t = 0 the gate
is removed instantly: its particles are parked beyond the end of the floor,
out of reach of the flow (the global particle count, and the ids, stay fixed).

In 3-D the pile fills a channel ``channel_width`` wide along y, either periodic
across (plane strain, the 2-D run-out) or between two no-slip side walls
(``side_walls = "walls"``: the side-wall friction, docs/method/scenes.md §9).
"""
from __future__ import annotations

import math

import numpy as np

from ..domain import Domain
from ..particles import GRANULAR, WALL
from .base import Scene, cells_along
from .granular import (prologue, EVOLVED, FIELDS, NEEDS, motion_recorder, bulk_density, geostatic_stress,
                       park_wall, particles, plane_vector, vertical)
from .segments import Segments, lattice


def setup(job):
    from ..physics.wall_motion import WallMotion
    from ..physics.walls import FRICTION_FIELDS, wall_body
    sc, mat = job["scene"], job["material"]
    dim, dx, h, nw = prologue(sc)
    W, H, Lf = sc["pile_width"], sc["pile_height"], sc["floor_length"]
    nx = cells_along(W, dx, "pile_width")
    nz = cells_along(H, dx, "pile_height")
    nf = cells_along(Lf, dx, "floor_length")
    K0 = sc["K0"]                 # the job's, or 1 - sin(phi) derived when the job is resolved
    rho, g = bulk_density(mat), sc["g"]
    nh = nz + 2 * nw                           # wall height in particles (above the pile)
    park = Lf + 2.0 * nw * dx                 # x offset of the parked gate
    walled = dim == 3 and sc["side_walls"] == "walls"
    ny = cells_along(sc["channel_width"], dx, "channel_width") if dim == 3 else None
    Wy = sc["channel_width"] if dim == 3 else None

    mu_floor = sc["floor_friction"]      # None: the no-slip dummy floor
    up = plane_vector(dim, 0.0, 1.0)

    def block(counts_xz, origin_xz, kind, sig_depth=None, y_counts=ny, y0=0.0, normal=None):
        """A lattice block: (nx, nz) and (x0, z0) in 2-D; the same block over y in 3-D.
        With a frictional floor every block carries n_wall (``normal``, else zero)."""
        (cx, cz), (ox, oz) = counts_xz, origin_xz
        counts = (cx, cz) if dim == 2 else (cx, y_counts, cz)
        origin = (ox, oz) if dim == 2 else (ox, y0, oz)

        def make(local):
            x = lattice(local, counts, origin, dx)
            sig = None if sig_depth is None else geostatic_stress(sig_depth - vertical(x), rho, g, K0, mat["p_seed"])
            d = particles(x, kind, rho, dx, dim, sig)
            if mu_floor is not None:
                d["n_wall"] = np.zeros_like(x) if normal is None else np.broadcast_to(normal, x.shape).copy()
            return d
        return int(np.prod(counts)), make

    segs = Segments()
    segs.add("granular", *block((nx, nz), (0.0, 0.0), GRANULAR, sig_depth=H))
    # floor under the back wall, the pile and the run-out
    segs.add("floor", *block((nf + nw, nw), (-nw * dx, -nw * dx), WALL, normal=up))
    segs.add("back_wall", *block((nw, nh), (-nw * dx, 0.0), WALL))
    segs.add("gate", *block((nw, nh), (W, 0.0), WALL))
    if walled:        # two side walls over the whole channel, floor and back wall included
        for name, y0 in (("side_wall_lo", -nw * dx), ("side_wall_hi", Wy)):
            segs.add(name, *block((nf + nw, nh + nw), (-nw * dx, -nw * dx), WALL, y_counts=nw, y0=y0))

    lo, hi, per = [-nw * dx - 1e-9, -nw * dx - 1e-9], [park + 2 * nw * dx, nh * dx + 3.0 * H], [False, False]
    if dim == 3:      # y between x and z: periodic over the channel, or walled with the walls inside
        pad = nw * dx + 1e-9 if walled else 0.0
        lo.insert(1, -pad); hi.insert(1, Wy + pad); per.insert(1, not walled)
    domain = Domain(tuple(lo), tuple(hi), tuple(per))
    fixed = WallMotion(kind="fixed", velocity=np.zeros(dim), center=np.zeros(dim), omega=0.0,
                       ramp_time=0.0, start_time=0.0)
    names = ("floor", "back_wall", "gate") + (("side_wall_lo", "side_wall_hi") if walled else ())
    friction = {"floor": mu_floor} if mu_floor is not None else {}
    walls = [wall_body(name, segs.id_range(name), fixed, dx, g, H, friction.get(name, math.inf)) for name in names]
    return Scene(
        name="collapse", dim=dim, domain=domain, n_global=segs.n, h=h, dx=dx,
        recorder=motion_recorder(job=job, t_start=-sc["settle_time"]),   # + the analysis's per-state figures
        fields=FIELDS + (list(FRICTION_FIELDS) if mu_floor is not None else []), evolved=EVOLVED, generate=segs.generate, material="granular",
        momentum=True, gravity=g * plane_vector(dim, 0.0, -1.0), walls=walls,
        t_start=-sc["settle_time"], events=[(0.0, park_wall("gate", 0, park - W))],   # t = 0: gate parked past the floor
        postprocess=_postprocess, needs_fields=NEEDS + ("L",),
        info={"pile_width": W, "pile_height": H, "K0": K0, "rho0": rho,
              "granular_ids": segs.id_range("granular"), "n_granular": nx * nz * (ny or 1)},
    )


def _postprocess(run_dir, job):
    from ..analysis.collapse import analyse
    return analyse(run_dir, job)
