"""The shape of a job's [[walls]] / [[fill]] item in load_shape's terms (the job calls the
mesh offset ``offset``; ``scale`` has a default there and goes with the files only)."""
from __future__ import annotations

import os


def spec_of(item):
    spec = {k: item[k] for k in ("box", "polygon", "polygon_file", "mesh_file") if item.get(k) is not None}
    if "mesh_file" in spec or "polygon_file" in spec:
        spec["scale"] = item.get("scale", 1.0)
        if item.get("offset") is not None:
            spec["translate"] = item["offset"]
    if item.get("extrude_y") is not None:
        spec["extrude_y"] = item["extrude_y"]
    return spec


def job_folder(job):
    """The folder relative geometry files are read from: the job file's (else the cwd)."""
    path = (job.get("_source") or {}).get("path")
    return os.path.dirname(path) if path else os.getcwd()


def orifice_share(sink):
    """The share of the opening a sink's ``orifice`` line crosses: 1/2 where it starts at a
    symmetry plane (``symmetry_planes`` > 0), else 1; D = its gap / this share."""
    return 0.5 if sink.get("symmetry_planes") else 1.0


def orifice_width(job, sink):
    """The width of the opening along a sink's ``orifice`` line between the walls that stay
    (m, inf if none): the Beverloo D of the run (twice the gap where the line starts at a
    symmetry plane, ``symmetry_planes`` > 0)."""
    from .checks import gap_width
    from .loading import load_shape
    dim = job["scene"]["dim"]
    walls = [load_shape(spec_of(w), dim, job_folder(job), f"[[walls]] {w['name']!r}")
             for w in job["walls"] if w["removed_at"] is None]
    return gap_width(walls, sink["orifice"]) / orifice_share(sink)
