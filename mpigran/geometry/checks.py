"""Checks a scene runs on its geometry before any particle is made (docs/geometry.md "Checks").

Each raises GeometryError with one message that starts with the job key (``where``).
"""
from __future__ import annotations

import numpy as np

from .lattice import LatticeRegion
from .shapes import AXES, Shape, fail, union_intervals


def check_inside(obj, lo, hi, where, what="fill region"):
    """Refuse a LatticeRegion whose points, or a Shape whose bounding box, leave the box [lo, hi].

    A region is judged by its lattice points (the cells may reach dx/2 past
    them: a lattice sharing the domain's origin puts the points dx/2 inside its
    faces); a shape by its bounds, to 1e-6 of the box size (an STL's float32
    coordinates sit ~1e-8 relative off the nominal ones).
    """
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if isinstance(obj, LatticeRegion):
        if obj.n == 0:
            return
        blo, bhi = obj.bounds()
    elif isinstance(obj, Shape):
        blo, bhi = obj.bounds()
    else:
        raise TypeError(f"check_inside takes a LatticeRegion or a Shape, got {type(obj).__name__}")
    if len(blo) != len(lo):
        fail(where, f"{what} is {len(blo)}-D, the domain is {len(lo)}-D")
    tol = 1e-6 * float(np.max(hi - lo))
    ax = AXES[len(lo)]
    for a in range(len(lo)):
        for value, bad in ((blo[a], blo[a] < lo[a] - tol), (bhi[a], bhi[a] > hi[a] + tol)):
            if bad:
                fail(where, f"{what} reaches {ax[a]} = {value:.6g} m, outside the domain "
                             f"({ax[a]} from {lo[a]:.6g} to {hi[a]:.6g} m)")


def check_not_empty(region, where, what="region"):
    """Refuse a LatticeRegion that holds no lattice point."""
    if region.n == 0:
        fail(where, f"{what} holds no lattice point at dx = {region.dx:.6g} m "
                     f"(smaller than the spacing, or all of it excluded)")


def _segment(line, dim):
    line = np.asarray(line, dtype=np.float64)
    if line.shape != (2, dim):
        raise ValueError(f"a line is two points of {dim} coordinates, got shape {list(line.shape)}")
    return line[0], line[1]


def gap_widths(shapes, line):
    """[g] m: the widths of the openings along the segment ``line`` [[p0], [p1]] between the solids ``shapes``.

    The segment is cut into solid stretches (inside any shape) and free ones;
    an opening is a free stretch with solid on both sides, so the free ends
    beyond the outermost walls do not count. For an orifice: a line across it
    at the floor's mid-height, reaching into the walls on both sides.
    """
    shapes = list(shapes)
    if not shapes:
        return np.zeros(0)
    p0, p1 = _segment(line, shapes[0].dim)
    solid = union_intervals(np.concatenate([s.line_intervals(p0, p1) for s in shapes]))   # [m, 2] in t
    length = float(np.linalg.norm(p1 - p0))
    return (solid[1:, 0] - solid[:-1, 1]) * length


def gap_width(shapes, line):
    """The narrowest opening along ``line`` (m), inf if it crosses none (see gap_widths)."""
    w = gap_widths(shapes, line)
    return float(w.min()) if len(w) else float("inf")


def check_gap(shapes, line, min_width, where, what="orifice", min_text=None):
    """Refuse an opening along ``line`` narrower than ``min_width`` (m), or no opening at all.

    ``min_text`` says how the limit was set, e.g. "4 dx".
    """
    w = gap_width(shapes, line)
    limit = f"{min_text} = {min_width:.4g} m" if min_text else f"{min_width:.4g} m"
    pts = np.asarray(line, dtype=np.float64).tolist()
    if not np.isfinite(w):
        fail(where, f"{what}: no opening between the walls along the line {pts}")
    if w < min_width:
        fail(where, f"{what} is {w:.4g} m wide (along the line {pts}), narrower than {limit}")
    return w
