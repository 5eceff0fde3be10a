"""Shapes: boxes, 2-D polygons (shapely) and prisms; 3-D meshes (trimesh) are in ``mesh.py``,
and ``loading.load_shape`` turns a job-file spec into one of them.

Every shape answers the few questions the lattice fill and the checks ask:

- ``column_intervals(cols, snap)``: the inside stretches [z0, z1) of the
  vertical lines through the columns ``cols`` [c, dim-1] (x, or (x, y));
- ``line_intervals(p0, p1)``: the inside stretches of the segment p0 -> p1 as
  parameters t in [0, 1] (the orifice-width check);
- ``eroded(d)``: the points of the shape farther than d from its surface
  (a wall of thickness d is the shape minus this), or None when nothing is left;
- ``nearest(points)``: the nearest surface point and the outward unit normal there;
- ``contains(points)``, ``bounds()``, ``measure()`` (area in 2-D, volume in 3-D).

Conventions: positions are (x, z) in 2-D and (x, y, z) in 3-D, z vertical.
A column within ``snap`` of a vertical boundary is evaluated ``2 snap`` to its
right (+x, +y): the limit from the right, so that vertical boundaries are
half-open like the horizontal ones (docs/geometry.md "Boundaries").
"""
from __future__ import annotations

import numpy as np

SHAPE_KEYS = ("box", "polygon", "polygon_file", "mesh_file")
MODIFIER_KEYS = {"holes": ("polygon",),
                 "extrude_y": ("polygon", "polygon_file"),
                 "scale": ("polygon_file", "mesh_file"),
                 "translate": ("polygon_file", "mesh_file")}
AXES = {2: "xz", 3: "xyz"}
GOLDEN = 0.6180339887498949        # y offset of mesh rays relative to x: no lattice direction shared


class GeometryError(ValueError):
    """One clear message, starting with the job key it is about."""


def fail(where, text):
    raise GeometryError(f"{where}: {text}" if where else text)


class Shape:
    """A solid body in 2-D (x, z) or 3-D (x, y, z). Subclasses: Box, Polygon2D, Prism, Mesh."""
    dim: int
    name: str                      # what the messages call it: 'box', 'polygon', a file path

    def bounds(self):
        """(lo [dim], hi [dim]) m."""
        raise NotImplementedError

    def measure(self):
        """Area (2-D, m^2) or volume (3-D, m^3)."""
        raise NotImplementedError

    def contains(self, points):
        """[k] bool: the library's point-in-solid test (boundary points: as the library decides)."""
        raise NotImplementedError

    def inside(self, points):
        """[k] bool: a point-in-solid test as fast as the shape allows (Mesh: vertical rays, not trimesh's)."""
        return self.contains(points)

    def column_intervals(self, cols, snap):
        """Inside stretches of the vertical lines at ``cols`` [c, dim-1]: (col [m] int64, z0 [m], z1 [m])."""
        raise NotImplementedError

    def line_intervals(self, p0, p1):
        """Inside stretches of the segment p0 -> p1: [m, 2] parameters in [0, 1], sorted, disjoint."""
        raise NotImplementedError

    def eroded(self, d):
        """The shape's points farther than d from its surface, as a Shape, or None if none are left."""
        raise NotImplementedError

    def nearest(self, points):
        """(q [k, dim] nearest surface points, n [k, dim] unit outward normals of the surface at q)."""
        raise NotImplementedError

    def _extent(self):
        lo, hi = self.bounds()
        return float(np.max(hi - lo))


def union_intervals(t):
    """Union of 1-D intervals t [m, 2] -> sorted disjoint [m', 2] (touching ones merged)."""
    t = np.asarray(t, dtype=np.float64).reshape(-1, 2)
    t = t[t[:, 1] > t[:, 0]]
    if len(t) == 0:
        return t
    t = t[np.argsort(t[:, 0], kind="stable")]
    reach = np.maximum.accumulate(t[:, 1])                 # [m] furthest end so far
    new = np.ones(len(t), dtype=bool)
    new[1:] = t[1:, 0] > reach[:-1]                        # a gap before interval i
    group = np.cumsum(new) - 1
    out = np.empty((group[-1] + 1, 2))
    out[:, 0] = t[new, 0]
    out[:, 1] = np.maximum.reduceat(t[:, 1], np.flatnonzero(new))
    return out


def unit_rows(v, fallback):
    """Rows of v [k, dim] scaled to unit length; rows shorter than 1e-300 take ``fallback`` [k, dim]."""
    n = np.linalg.norm(v, axis=1)
    ok = n > 1e-300
    out = np.array(fallback, dtype=np.float64, copy=True)
    out[ok] = v[ok] / n[ok, None]
    return out


# ---------------------------------------------------------------------------------------------- box

class Box(Shape):
    """Axis-aligned box [lo, hi) (half-open on every axis)."""

    def __init__(self, lo, hi, name="box"):
        self.lo = np.asarray(lo, dtype=np.float64)          # [dim] m
        self.hi = np.asarray(hi, dtype=np.float64)          # [dim] m
        self.dim = len(self.lo)
        self.name = name

    def bounds(self):
        return self.lo.copy(), self.hi.copy()

    def measure(self):
        return float(np.prod(self.hi - self.lo))

    def contains(self, points):
        p = np.asarray(points, dtype=np.float64)
        return np.all((p >= self.lo) & (p < self.hi), axis=1)

    def column_intervals(self, cols, snap):
        c = np.asarray(cols, dtype=np.float64) + 2.0 * snap  # right limit (module docstring)
        inside = np.all((c >= self.lo[:-1]) & (c < self.hi[:-1]), axis=1)
        col = np.flatnonzero(inside).astype(np.int64)
        return col, np.full(len(col), self.lo[-1]), np.full(len(col), self.hi[-1])

    def line_intervals(self, p0, p1):
        p0 = np.asarray(p0, dtype=np.float64)
        d = np.asarray(p1, dtype=np.float64) - p0
        t0, t1 = 0.0, 1.0
        for a in range(self.dim):                           # slab by slab: 1-D interval arithmetic
            if d[a] == 0.0:
                if not (self.lo[a] <= p0[a] < self.hi[a]):
                    return np.empty((0, 2))
                continue
            ta, tb = sorted(((self.lo[a] - p0[a]) / d[a], (self.hi[a] - p0[a]) / d[a]))
            t0, t1 = max(t0, ta), min(t1, tb)
        return np.array([[t0, t1]]) if t1 > t0 else np.empty((0, 2))

    def eroded(self, d):
        lo, hi = self.lo + d, self.hi - d
        return Box(lo, hi, self.name) if np.all(hi > lo) else None

    def nearest(self, points):
        p = np.asarray(points, dtype=np.float64)            # [k, dim]
        k = len(p)
        inside = np.all((p >= self.lo) & (p <= self.hi), axis=1)
        gaps = np.concatenate([p - self.lo, self.hi - p], axis=1)   # [k, 2 dim] distance to each face
        face = np.argmin(gaps, axis=1)                      # [k] nearest face of an inside point
        axis, upper = face % self.dim, face >= self.dim
        q = np.clip(p, self.lo, self.hi)                    # nearest point of an outside point
        qi = p.copy()
        qi[np.arange(k), axis] = np.where(upper, self.hi[axis], self.lo[axis])
        n_in = np.zeros((k, self.dim))
        n_in[np.arange(k), axis] = np.where(upper, 1.0, -1.0)
        q = np.where(inside[:, None], qi, q)
        n = np.where(inside[:, None], n_in, unit_rows(p - q, n_in))
        return q, n


# ------------------------------------------------------------------------------------------ polygon

def _flat_parts(geoms):
    """All single parts of a shapely geometry array: (parts [m], index of their geometry [m])."""
    import shapely
    parts, idx = shapely.get_parts(geoms, return_index=True)
    while True:                                             # a collection inside a collection
        multi = shapely.get_type_id(parts) >= 4
        if not multi.any():
            return parts, idx
        sub, j = shapely.get_parts(parts[multi], return_index=True)
        parts = np.concatenate([parts[~multi], sub])
        idx = np.concatenate([idx[~multi], idx[multi][j]])


class Polygon2D(Shape):
    """A shapely Polygon or MultiPolygon in the (x, z) plane (holes allowed)."""

    def __init__(self, geom, name="polygon"):
        import shapely
        self.geom = geom
        shapely.prepare(self.geom)
        self.dim = 2
        self.name = name
        self._vx = np.unique(shapely.get_coordinates(geom)[:, 0])   # [v] x of every vertex

    def bounds(self):
        b = np.asarray(self.geom.bounds, dtype=np.float64)
        return b[:2], b[2:]

    def measure(self):
        return float(self.geom.area)

    def contains(self, points):
        import shapely
        p = np.asarray(points, dtype=np.float64)
        return shapely.contains_xy(self.geom, p[:, 0], p[:, 1])

    def _columns_x(self, x, snap):
        """x [c] moved 2 snap right of a vertex within snap of it (a vertical edge is half-open)."""
        x = np.array(x, dtype=np.float64, copy=True)
        j = np.clip(np.searchsorted(self._vx, x), 1, len(self._vx) - 1)
        near = np.where(np.abs(self._vx[j - 1] - x) <= np.abs(self._vx[j] - x), self._vx[j - 1], self._vx[j])
        on = np.abs(near - x) <= snap
        x[on] = near[on] + 2.0 * snap
        return x

    def intervals_at_x(self, x, snap):
        """(col [m], z0 [m], z1 [m]) inside stretches of the vertical lines at x [c]: shapely intersection."""
        import shapely
        x = self._columns_x(x, snap)
        lo, hi = self.bounds()
        pad = 1.0 + (hi[1] - lo[1])
        ends = np.empty((len(x), 2, 2))                     # [column, end, (x, z)]
        ends[:, :, 0] = x[:, None]
        ends[:, 0, 1], ends[:, 1, 1] = lo[1] - pad, hi[1] + pad
        cut = shapely.intersection(self.geom, shapely.linestrings(ends))
        parts, col = _flat_parts(cut)
        line = (shapely.get_type_id(parts) == 1) & ~shapely.is_empty(parts)   # points (a touched vertex): no length
        b = shapely.bounds(parts[line])                     # [m, 4] (xmin, zmin, xmax, zmax)
        return col[line].astype(np.int64), b[:, 1], b[:, 3]

    def column_intervals(self, cols, snap):
        return self.intervals_at_x(np.asarray(cols, dtype=np.float64)[:, 0], snap)

    def line_intervals(self, p0, p1):
        import shapely
        seg = shapely.LineString([tuple(p0), tuple(p1)])
        if seg.length == 0.0:
            return np.array([[0.0, 1.0]]) if self.contains(np.asarray([p0]))[0] else np.empty((0, 2))
        parts, _ = _flat_parts(np.asarray([seg.intersection(self.geom)]))
        parts = parts[(shapely.get_type_id(parts) == 1) & ~shapely.is_empty(parts)]
        if len(parts) == 0:
            return np.empty((0, 2))
        a = shapely.line_locate_point(seg, shapely.get_point(parts, 0), normalized=True)
        b = shapely.line_locate_point(seg, shapely.get_point(parts, -1), normalized=True)
        return union_intervals(np.sort(np.stack([a, b], axis=1), axis=1))

    def eroded(self, d):
        inner = self.geom.buffer(-d)                        # Minkowski erosion: round joins, exact up to arcs
        return None if inner.is_empty else Polygon2D(inner, self.name)

    def nearest(self, points):
        import shapely
        p = np.asarray(points, dtype=np.float64)            # [k, 2]
        pts = shapely.points(p)
        q = shapely.get_coordinates(shapely.get_point(shapely.shortest_line(self.geom.boundary, pts), 0))
        inside = shapely.contains_xy(self.geom, p[:, 0], p[:, 1])
        d = np.where(inside[:, None], q - p, p - q)         # outward
        on = np.linalg.norm(d, axis=1) <= 1e-12 * self._extent()
        fallback = np.zeros_like(p)
        fallback[:, 1] = 1.0
        if on.any():                                        # on the surface: away from a slightly eroded copy
            inner = self.geom.buffer(-1e-6 * self._extent())
            if not inner.is_empty:
                qi = shapely.get_coordinates(shapely.get_point(shapely.shortest_line(inner, pts[on]), 0))
                fallback[on] = unit_rows(p[on] - qi, fallback[on])
        return q, unit_rows(np.where(on[:, None], 0.0, d), fallback)


# -------------------------------------------------------------------------------------------- prism

class Prism(Shape):
    """A 2-D section (x, z) extruded over y0 <= y < y1 in 3-D."""

    def __init__(self, section, y0, y1, name="polygon"):
        self.section = section                              # Polygon2D
        self.y0, self.y1 = float(y0), float(y1)
        self.dim = 3
        self.name = name

    def bounds(self):
        lo, hi = self.section.bounds()
        return np.array([lo[0], self.y0, lo[1]]), np.array([hi[0], self.y1, hi[1]])

    def measure(self):
        return self.section.measure() * (self.y1 - self.y0)

    def contains(self, points):
        p = np.asarray(points, dtype=np.float64)
        return self.section.contains(p[:, [0, 2]]) & (p[:, 1] >= self.y0) & (p[:, 1] < self.y1)

    def column_intervals(self, cols, snap):
        c = np.asarray(cols, dtype=np.float64)
        y = c[:, 1] + 2.0 * snap                            # right limit, as the box
        sel = np.flatnonzero((y >= self.y0) & (y < self.y1))
        col, z0, z1 = self.section.intervals_at_x(c[sel, 0], snap)
        return sel[col].astype(np.int64), z0, z1

    def line_intervals(self, p0, p1):
        p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
        dy = p1[1] - p0[1]
        if dy == 0.0:
            if not (self.y0 <= p0[1] < self.y1):
                return np.empty((0, 2))
            ty = (0.0, 1.0)
        else:
            ty = sorted(((self.y0 - p0[1]) / dy, (self.y1 - p0[1]) / dy))
        t = self.section.line_intervals(p0[[0, 2]], p1[[0, 2]])   # the same t along the projection
        t = np.clip(t, max(ty[0], 0.0), min(ty[1], 1.0))
        return t[t[:, 1] > t[:, 0]]

    def eroded(self, d):
        inner = self.section.eroded(d)
        if inner is None or self.y1 - self.y0 <= 2.0 * d:
            return None
        return Prism(inner, self.y0 + d, self.y1 - d, self.name)

    def nearest(self, points):
        p = np.asarray(points, dtype=np.float64)            # [k, 3]
        xz = p[:, [0, 2]]
        q2, n2 = self.section.nearest(xz)                   # lateral surface
        in2 = self.section.contains(xz) | (np.linalg.norm(q2 - xz, axis=1) == 0.0)
        iny = (p[:, 1] >= self.y0) & (p[:, 1] <= self.y1)
        inside = in2 & iny
        # inside: the nearest of the lateral surface and the two end faces
        d_lat = np.linalg.norm(q2 - xz, axis=1)
        d0, d1 = p[:, 1] - self.y0, self.y1 - p[:, 1]
        lat = (d_lat <= d0) & (d_lat <= d1)
        q = p.copy()
        n = np.zeros_like(p)
        q[:, 0], q[:, 2] = np.where(lat, q2[:, 0], p[:, 0]), np.where(lat, q2[:, 1], p[:, 2])
        q[:, 1] = np.where(lat, p[:, 1], np.where(d0 <= d1, self.y0, self.y1))
        n[:, 0], n[:, 2] = np.where(lat, n2[:, 0], 0.0), np.where(lat, n2[:, 1], 0.0)
        n[:, 1] = np.where(lat, 0.0, np.where(d0 <= d1, -1.0, 1.0))
        # outside: the nearest point of a product set is the product of the nearest points
        qo = np.empty_like(p)
        qo[:, [0, 2]] = np.where(in2[:, None], xz, q2)
        qo[:, 1] = np.clip(p[:, 1], self.y0, self.y1)
        no = unit_rows(p - qo, n)
        return np.where(inside[:, None], q, qo), np.where(inside[:, None], n, no)
