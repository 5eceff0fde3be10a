"""A scene described by data: ``[scene] kind = "geometry"`` with [[fill]], [[walls]], [[sinks]]
(issue 18; docs/geometry.md, docs/method/scenes.md §10).

- ``[[fill]]``: regions filled with granular particles on the global lattice (i + 1/2) dx,
  geostatic under their free surface (K0) or at the seed stress;
- ``[[walls]]``: solids whose lattice points within ``layers`` x dx of their surface become
  wall (dummy) particles; each wall has its own rigid motion, Coulomb friction and an
  optional removal time (a gate);
- ``[[sinks]]``: regions where granular particles leave the run (sinks.py).

Shapes come from the geometry package (shapely polygons in 2-D, trimesh meshes in 3-D,
boxes in both). Every region is counted and generated column by column in closed form
(geometry/lattice.py), so each rank builds only its own id block; ids run over the fills
first, then the walls, in job order. A wall excludes the walls before it; a fill excludes
every wall solid and the fills before it, so no two particles share a lattice point.
"""
from __future__ import annotations

import math

import numpy as np

from ..domain import Domain
from ..particles import GRANULAR, WALL
from .base import Scene
from .granular import EVOLVED, FIELDS, NEEDS, bulk_density, geostatic_stress, motion_recorder, particles, \
    plane_vector, remove_wall, vertical
from .segments import Segments

AXES = {2: ("x", "z"), 3: ("x", "y", "z")}
MIN_GAP_DX = 4.0      # an orifice narrower than this many dx passes no lattice column: no flow (docs/geometry.md)


def _motion(w, dim):
    from ..physics.wall_motion import WallMotion
    if w["motion"] == "table":
        return WallMotion(kind="table", table=w["table"])
    return WallMotion(kind=w["motion"], velocity=w["velocity"] or (), center=w["center"] or (),
                      omega=w["omega"], ramp_time=w["ramp_time"], start_time=w["start_time"])


def setup(job):
    from ..geometry import GeometryError, LatticeRegion, check_gap, check_inside, load_shape
    from ..geometry.jobspec import job_folder, orifice_share, spec_of
    from ..physics.walls import wall_body
    sc, mat = job["scene"], job["material"]
    dim, dx = sc["dim"], sc["dx"]
    h = sc["h_over_dx"] * dx
    g = sc["g"]
    lo, hi = np.array(sc["domain_lo"], float), np.array(sc["domain_hi"], float)
    periodic = tuple(a in sc["periodic"] for a in AXES[dim])
    origin = np.zeros(dim)                       # one global lattice: (i + 1/2) dx from 0
    base = job_folder(job)
    rho = bulk_density(mat)
    try:
        wall_where = [f"[[walls]] {i} {w['name']!r}" for i, w in enumerate(job["walls"], 1)]
        fill_where = [f"[[fill]] {i} {f['name']!r}" for i, f in enumerate(job["fill"], 1)]
        wall_shapes = [load_shape(spec_of(w), dim, base, at) for w, at in zip(job["walls"], wall_where)]
        fill_shapes = [load_shape(spec_of(f), dim, base, at) for f, at in zip(job["fill"], fill_where)]
        for s, at in zip(fill_shapes, fill_where):
            check_inside(s, lo, hi, at, "fill region")
        for s, at in zip(wall_shapes, wall_where):
            check_inside(s, lo, hi, at, "wall")
        fixed_walls = [s for w, s in zip(job["walls"], wall_shapes) if w["removed_at"] is None]
        orifices = []
        for i, sk in enumerate(job["sinks"], 1):      # the opening a sink drains: >= 4 dx, else no flow
            if sk["orifice"] is not None:
                # from a symmetry plane the line crosses half the opening: D = 2 x its gap
                half = 1.0 / orifice_share(sk)
                orifices.append(half * check_gap(
                    fixed_walls, sk["orifice"], MIN_GAP_DX * dx / half * (1.0 - 1e-6),   # 4 dx passes (float32 STL vertices)
                    f"[[sinks]] {i} {sk['name']!r} key 'orifice'",
                    "the orifice" if half == 1.0 else "the orifice's half (from the symmetry plane)",
                    f"{MIN_GAP_DX / half:g} dx" + ("" if half == 1.0 else f" (D >= {MIN_GAP_DX:g} dx)")))
        fills = [LatticeRegion(s, dx, origin, exclude=wall_shapes + fill_shapes[:i], where=at)
                 for i, (s, at) in enumerate(zip(fill_shapes, fill_where))]
        walls = [LatticeRegion(s, dx, origin, exclude=wall_shapes[:i],
                               shell=(w["layers"] * dx if w["layers"] else None), where=at)
                 for i, (w, s, at) in enumerate(zip(job["walls"], wall_shapes, wall_where))]
    except GeometryError as exc:
        raise ValueError(str(exc)) from None
    for what, items, regions in (("fill", job["fill"], fills), ("walls", job["walls"], walls)):
        for i, (it, r) in enumerate(zip(items, regions), 1):
            if r.n == 0:
                raise ValueError(f"[[{what}]] {i} {it['name']!r}: no lattice point at dx = {dx:g} m lies in "
                                 f"this region (outside the others): it is empty")

    frictional = any(w["friction"] is not None for w in job["walls"])
    segs = Segments()
    for f, region in zip(job["fill"], fills):
        top = region.bounds()[1][-1] if f["surface"] is None else f["surface"]

        def make(local, region=region, f=f, top=top):
            x = region.positions(local)                 # [k, dim]
            sig = (geostatic_stress(top - vertical(x), rho, g, f["K0"], mat["p_seed"]) if f["stress"] == "geostatic"
                   else geostatic_stress(np.zeros(len(x)), rho, g, 1.0, mat["p_seed"]))
            d = particles(x, GRANULAR, rho, dx, dim, sig)
            if frictional:         # every segment carries the same fields (Segments.generate)
                d["n_wall"] = np.zeros_like(x)
            return d
        segs.add(f"fill:{f['name']}", region.n, make)
    bodies, events = [], []
    for w, region in zip(job["walls"], walls):
        def make(local, region=region, w=w):
            x = region.positions(local)
            d = particles(x, WALL, rho, dx, dim)
            if frictional:
                # the outward normal of the solid's nearest face: the face the grains slide on where
                # the wall is at least 2 x layers thick (docs/method/scenes.md §10), the orifice's
                # sides included (a normal "toward the fill" would point up there)
                d["n_wall"] = region.normals(x) if w["friction"] is not None else np.zeros_like(x)
            return d
        first = segs.add(w["name"], region.n, make)
        height = float(hi[-1] - lo[-1])
        try:
            motion = _motion(w, dim)
        except ValueError as exc:          # e.g. a table row of the wrong width: name the key
            raise ValueError(f"[[walls]] {len(bodies) + 1} {w['name']!r} key 'motion': {exc}") from None
        bodies.append(wall_body(w["name"], (first, first + region.n), motion, dx, g, height,
                                friction=math.inf if w["friction"] is None else w["friction"]))
        if w["removed_at"] is not None:
            events.append((w["removed_at"], remove_wall(w["name"])))
    from ..sinks import box_sink, plane_sink
    sinks = []
    for s in job["sinks"]:
        if s["box"] is not None:
            sinks.append(box_sink(s["name"], *s["box"]))
        else:
            sinks.append(plane_sink(s["name"], plane_vector(dim, 0.0, s["below"]), plane_vector(dim, 0.0, -1.0)))
    from ..sinks import StopRule
    fr = [s["stop_fraction"] for s in job["sinks"] if s["stop_fraction"] is not None]
    jam = [s["stop_jammed"] for s in job["sinks"] if s["stop_jammed"] is not None]
    stop = StopRule(fraction=min(fr) if fr else None, jammed=min(jam) if jam else None)
    fields = FIELDS + (["n_wall"] if frictional else [])
    n_granular = sum(r.n for r in fills)
    return Scene(
        name="geometry", dim=dim, domain=Domain(tuple(lo), tuple(hi), periodic), n_global=segs.n, h=h, dx=dx,
        fields=fields, evolved=EVOLVED, generate=segs.generate, material="granular", momentum=True,
        gravity=g * plane_vector(dim, 0.0, -1.0), walls=bodies, recorder=motion_recorder(),
        t_start=-sc["settle_time"], events=events, sinks=sinks, removes=bool(sinks or events), stop=stop,
        postprocess=_postprocess, needs_fields=NEEDS,
        info={"n_granular": n_granular, "granular_ids": (0, n_granular), "rho0": rho,
              "walls": [w["name"] for w in job["walls"]], "sinks": [s["name"] for s in job["sinks"]],
              **({"orifice_width_m": orifices[0]} if orifices else {})},
    )


def _postprocess(run_dir, job):
    from ..analysis.discharge import analyse
    return analyse(run_dir, job)
