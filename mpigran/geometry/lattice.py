"""Lattice points inside a shape, counted and generated column by column (docs/geometry.md).

A lattice point is ``origin + (index + 1/2) dx`` per axis, as scenes/segments.lattice.
``LatticeRegion`` keeps, for every lattice column (fixed x in 2-D, fixed (x, y)
in 3-D), only the integer ranges [k0, k1) of the z indices of its points: the
inside stretches of ``include`` along the column, less those of every
``exclude`` shape (and, for a wall of thickness ``shell``, less ``include``
eroded by ``shell``). That is O(N^((d-1)/d)) data, the same on every rank;
``positions(local)`` then builds any subset of the N points in closed form, so
a rank makes only its own id block and no rank ever holds the whole set.
Counting and generating read the same integer ranges, so they cannot disagree.
"""
from __future__ import annotations

import numpy as np

from .shapes import GeometryError, Shape, fail

SNAP = 1e-5        # in dx: a point closer than this to a boundary is taken as on it


def first_index(z, origin, dx):
    """Smallest lattice index k with origin + (k + 1/2) dx >= z (within SNAP dx): int64, same shape as z."""
    r = (np.asarray(z, dtype=np.float64) - origin) / dx - 0.5
    near = np.rint(r)
    return np.where(np.abs(r - near) <= SNAP, near, np.ceil(r)).astype(np.int64)


def _sweep(inc, exc):
    """Index ranges inside some ``inc`` range and no ``exc`` range, column by column.

    inc, exc: lists of (col [m] int64, k0 [m], k1 [m]). Returns (col, k0, k1),
    sorted by column then k, disjoint, touching ranges merged. An event sweep:
    +1 at every k0, -1 at every k1, two counters (included, excluded).
    """
    col, k, d_in, d_ex = [], [], [], []
    for lst, is_inc in ((inc, True), (exc, False)):
        for c, a, b in lst:
            keep = b > a
            c, a, b = c[keep], a[keep], b[keep]
            one = np.ones(len(c), dtype=np.int64)
            col += [c, c]
            k += [a, b]
            d = [one, -one] if is_inc else [0 * one, 0 * one]
            e = [0 * one, 0 * one] if is_inc else [one, -one]
            d_in += d
            d_ex += e
    if not col:
        z = np.zeros(0, dtype=np.int64)
        return z, z, z
    col, k, d_in, d_ex = (np.concatenate(v).astype(np.int64) for v in (col, k, d_in, d_ex))
    order = np.lexsort((k, col))
    col, k = col[order], k[order]
    n_in, n_ex = np.cumsum(d_in[order]), np.cumsum(d_ex[order])   # every column's events sum to 0
    seg = np.flatnonzero((n_in[:-1] > 0) & (n_ex[:-1] == 0) & (col[1:] == col[:-1]) & (k[1:] > k[:-1]))
    c, s0, s1 = col[seg], k[seg], k[seg + 1]
    if len(c) == 0:
        return c, s0, s1
    new = np.ones(len(c), dtype=bool)
    new[1:] = (c[1:] != c[:-1]) | (s0[1:] != s1[:-1])
    last = np.flatnonzero(np.append(new[1:], True))
    return c[new], s0[new], s1[last]


class LatticeRegion:
    """The lattice points inside ``include``, outside every ``exclude`` shape, optionally a shell.

    include: Shape; dx: spacing (m); origin [dim] (m, default 0): the lattice's
    origin, points at origin + (index + 1/2) dx; exclude: Shapes whose points are
    left out; shell: keep only the points within this distance (m) of
    ``include``'s surface (a wall of that thickness: include minus include
    eroded by shell); where: the job key, starting every message.

    Points are numbered column by column (x-major, then y, columns ascending),
    upwards in z within a column: for a box this is the row-major order of
    scenes/segments.lattice (id = (ix * ny + iy) * nz + iz).
    """

    def __init__(self, include, dx, origin=None, exclude=(), shell=None, where=""):
        if not isinstance(include, Shape):
            raise TypeError(f"include must be a Shape, got {type(include).__name__}")
        dim = include.dim
        self.dim = dim
        self.dx = float(dx)
        if not (self.dx > 0.0 and np.isfinite(self.dx)):
            fail(where, f"dx must be a positive length, got {dx!r}")
        self.origin = np.zeros(dim) if origin is None else np.asarray(origin, dtype=np.float64)   # [dim] m
        if self.origin.shape != (dim,):
            raise ValueError(f"origin must have {dim} coordinates, got {self.origin.shape}")
        self.include = include
        self.exclude = list(exclude)
        for s in self.exclude:
            if s.dim != dim:
                fail(where, f"exclude shape {s.name} is {s.dim}-D, the region is {dim}-D")
        self.where = where

        lo, hi = include.bounds()
        o, h = self.origin, self.dx
        i0 = first_index(lo[:-1], o[:-1], h) - 1            # one spare column each side: columns are cheap
        i1 = first_index(hi[:-1], o[:-1], h) + 1
        axes = [np.arange(a, b, dtype=np.int64) for a, b in zip(i0, i1)]
        grid = np.meshgrid(*axes, indexing="ij")
        idx = np.stack([g.ravel() for g in grid], axis=1)    # [column, dim-1] lattice index, x-major
        xy = o[:-1] + (idx + 0.5) * h                        # [column, dim-1] m
        snap = SNAP * h

        def ranges(shape):
            c, z0, z1 = shape.column_intervals(xy, snap)
            return c, first_index(z0, o[-1], h), first_index(z1, o[-1], h)

        inc = [ranges(include)]
        exc = [ranges(s) for s in self.exclude]
        if shell is not None:
            shell = float(shell)
            if not shell > 0.0:
                fail(where, f"shell must be a positive thickness, got {shell!r}")
            try:
                core = include.eroded(shell)
            except GeometryError as e:
                fail(where, str(e))
            if core is not None:
                exc.append(ranges(core))
        self.shell = shell
        col, k0, k1 = _sweep(inc, exc)
        self._idx = idx[col]                                 # [interval, dim-1] column lattice index
        self._k0 = k0                                        # [interval] first z index
        self._k1 = k1                                        # [interval] one past the last
        self._start = np.concatenate(([0], np.cumsum(k1 - k0))).astype(np.int64)   # [interval + 1]
        self.n = int(self._start[-1])
        self.columns = int(len(np.unique(col)))              # columns holding points

    # ---------------------------------------------------------------------------------------- points

    def lattice_index(self, local):
        """[k, dim] int64 lattice indices of the points with local indices ``local`` [k] (0 <= local < n)."""
        local = np.asarray(local, dtype=np.int64).reshape(-1)
        if len(local) and (local.min() < 0 or local.max() >= self.n):
            raise IndexError(f"local index out of range [0, {self.n})")
        j = np.searchsorted(self._start, local, side="right") - 1   # [k] interval of each point
        index = np.empty((len(local), self.dim), dtype=np.int64)
        index[:, :-1] = self._idx[j]
        index[:, -1] = self._k0[j] + (local - self._start[j])
        return index

    def positions(self, local):
        """[k, dim] m positions of the points with local indices ``local`` [k]: origin + (index + 1/2) dx."""
        return self.origin + (self.lattice_index(local) + 0.5) * self.dx

    def column_counts(self):
        """(index [column, dim-1] lattice index of the columns holding points, count [column])."""
        if self.n == 0:
            return self._idx[:0], np.zeros(0, dtype=np.int64)
        key, first, inv = np.unique(self._idx, axis=0, return_index=True, return_inverse=True)
        return key, np.bincount(inv.reshape(-1), weights=self._k1 - self._k0).astype(np.int64)

    def bounds(self):
        """(lo [dim], hi [dim]) m: the bounding box of the points (not of the cells); NaN if n == 0."""
        if self.n == 0:
            return np.full(self.dim, np.nan), np.full(self.dim, np.nan)
        ilo = np.append(self._idx.min(axis=0), self._k0.min())
        ihi = np.append(self._idx.max(axis=0), self._k1.max() - 1)
        return self.origin + (ilo + 0.5) * self.dx, self.origin + (ihi + 0.5) * self.dx

    # ---------------------------------------------------------------------------------------- normals

    def normals(self, points, toward=None):
        """[k, dim] unit outward normals of ``include``'s surface at its nearest point to each of ``points``.

        Outward = out of the solid. With ``toward`` (a Shape, e.g. the granular
        fill), a point outside it takes instead the direction to its nearest
        point of ``toward``: the normal of the face that meets the grains, also
        for the back layers of a thick wall, whose nearest surface is the back face.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, self.dim)
        n = self.include.nearest(p)[1]
        if toward is None:
            return n
        q = toward.nearest(p)[0]
        d = q - p
        out = ~toward.inside(p) & (np.linalg.norm(d, axis=1) > 1e-12 * self.dx)
        n[out] = d[out] / np.linalg.norm(d[out], axis=1)[:, None]
        return n
