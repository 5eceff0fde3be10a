"""Collapse of a granular pile (paper 5.2, docs/method/scenes.md §4).

A pile ``pile_width`` x ``pile_height`` against a left wall on a no-slip floor,
held by a gate at x = pile_width. The pile settles with the gate in place for
``settle_time`` (simulation time runs from -settle_time), then at t = 0 the gate
is removed instantly: its particles are parked beyond the end of the floor,
out of reach of the flow (the global particle count, and the ids, stay fixed).
"""
from __future__ import annotations

import numpy as np

from ..domain import Domain
from ..particles import GRANULAR, WALL
from .base import Scene, cells_along
from .granular import prologue, EVOLVED, FIELDS, NEEDS, motion_recorder, bulk_density, geostatic_stress, particles
from .segments import Segments, lattice


def setup(job):
    from ..physics.wall_motion import WallMotion
    from ..physics.walls import wall_body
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
    segs = Segments()
    segs.add("granular", nx * nz, lambda l: particles(
        lattice(l, (nx, nz), (0.0, 0.0), dx), GRANULAR, rho, dx, dim,
        geostatic_stress(H - lattice(l, (nx, nz), (0.0, 0.0), dx)[:, 1], rho, g, K0, mat["p_seed"])))
    # floor under the back wall, the pile and the run-out
    segs.add("floor", (nf + nw) * nw, lambda l: particles(
        lattice(l, (nf + nw, nw), (-nw * dx, -nw * dx), dx), WALL, rho, dx, dim))
    segs.add("back_wall", nw * nh, lambda l: particles(
        lattice(l, (nw, nh), (-nw * dx, 0.0), dx), WALL, rho, dx, dim))
    segs.add("gate", nw * nh, lambda l: particles(
        lattice(l, (nw, nh), (W, 0.0), dx), WALL, rho, dx, dim))

    def remove_gate(p, walls):
        """t = 0: park the gate beyond the floor end (instant removal)."""
        gate = next(b for b in walls if b.name == "gate")
        sel = gate.holds(p.owned("id"))
        for f in ("x", "x_ref"):
            p.owned(f)[sel, 0] += park - W
        p.owned("v")[sel] = 0.0

    domain = Domain((-nw * dx - 1e-9, -nw * dx - 1e-9),
                    (park + 2 * nw * dx, nh * dx + 3.0 * H), (False, False))
    fixed = WallMotion(kind="fixed", velocity=np.zeros(dim), center=np.zeros(dim), omega=0.0,
                       ramp_time=0.0, start_time=0.0)
    walls = [wall_body(name, segs.id_range(name), fixed, dx, g, H) for name in ("floor", "back_wall", "gate")]
    return Scene(
        name="collapse", dim=dim, domain=domain, n_global=segs.n, h=h, dx=dx,
        recorder=motion_recorder(),
        fields=FIELDS, evolved=EVOLVED, generate=segs.generate, material="granular",
        momentum=True, gravity=np.array([0.0, -g]), walls=walls,
        t_start=-sc["settle_time"], events=[(0.0, remove_gate)],
        postprocess=_postprocess, needs_fields=NEEDS + ("L",),
        info={"pile_width": W, "pile_height": H, "K0": K0, "rho0": rho,
              "granular_ids": segs.id_range("granular"), "n_granular": nx * nz},
    )


def _postprocess(run_dir, job):
    from ..analysis.collapse import analyse
    return analyse(run_dir, job)
