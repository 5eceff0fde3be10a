"""Cell-list neighbour search on one rank (owned rows first, then ghosts).

Cells are cubes of edge ``radius`` (the kernel support 2h) over the bounding
box of all rows, filled by a counting sort, so a pair closer than ``radius``
is always in the same or an adjacent cell. The edge is enlarged by a
relative 1e-9 so that floor() round-off can never put two particles closer
than ``radius`` two cells apart.

``find_pairs`` returns a HALF list: each unordered pair {i, j} with
|x_i - x_j| < radius exactly once, at least one of them owned and an owned
one in ``pi`` (pi < n_owned; for owned-owned pairs either order may come);
ghost-ghost pairs are never listed. Pairs come grouped by ``pi`` in cell
order, so with cell-ordered owned rows (``cell_order``) the pair passes walk
memory nearly sequentially and can keep row i's sums in registers.

A particle flung far away must not make the grid huge (docs/method/robustness.md): if
the grid would exceed max(4 n, 1e6) cells, ``NeighbourGridError`` names the
row and position of the outermost particle (the caller maps row -> global id).
"""
from __future__ import annotations

import numpy as np
from numba import njit

CELL_GROW = 1.0 + 1e-9       # cell edge / radius (round-off margin, see above)
MIN_CELL_CAP = 1_000_000     # grids up to this many cells are always allowed


class NeighbourGridError(RuntimeError):
    """The cell grid would be too large (a particle far outside the cloud) or a position is not finite."""

    def __init__(self, message, row, position):
        super().__init__(message)
        self.row = int(row)
        self.position = np.asarray(position, dtype=np.float64).copy()


@njit(cache=True, fastmath=False)
def _cell_key(x, n_owned, lo, inv_cell, ncell, key):
    """Sort key per row: 2 * flat cell index + (1 if ghost); x [row, dim], key [row] out.

    Owned rows of a cell come before its ghosts, so the pair loop can take
    the ghosts of a cell alone.
    """
    dim = x.shape[1]
    for i in range(x.shape[0]):
        c = 0
        for a in range(dim):
            k = np.int64((x[i, a] - lo[a]) * inv_cell)
            if k >= ncell[a]:       # the max-coordinate row by round-off
                k = ncell[a] - 1
            c = c * ncell[a] + k
        key[i] = 2 * c + (1 if i >= n_owned else 0)


@njit(cache=True, fastmath=False)
def _counting_sort(key, n_keys, start, sorted_rows):
    """start[k]:start[k+1] of sorted_rows = rows with key k (stable). start [n_keys + 1]."""
    n = key.shape[0]
    for c in range(n_keys + 1):
        start[c] = 0
    for i in range(n):
        start[key[i] + 1] += 1
    for c in range(n_keys):
        start[c + 1] += start[c]
    for i in range(n):          # start as a running cursor, shifted back below
        c = key[i]
        sorted_rows[start[c]] = i
        start[c] += 1
    for c in range(n_keys, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0


@njit(cache=True, fastmath=False)
def _pairs(x, r2max, ncell, start, sorted_rows, xs, pi, pj):
    """Half-list pairs, owned rows visited in cell order; returns the pair count.

    For an owned row: later owned rows of its own cell and all its ghosts,
    all rows of the 13 (3-D; 4 in 2-D) "forward" neighbour cells, and only
    the ghosts of the "backward" ones (owned pairs there are found from the
    other side). Writes at most len(pi) pairs; if more exist it keeps
    counting so the caller can grow the buffers and call again.
    """
    dim = x.shape[1]
    cap = pi.shape[0]
    n = sorted_rows.shape[0]
    for s in range(n):              # positions in sorted order: contiguous reads
        for a in range(dim):
            xs[s, a] = x[sorted_rows[s], a]
    nx, ny, nz = ncell[0], ncell[1], ncell[2]
    npair = 0
    for cx in range(nx):
        for cy in range(ny):
            for cz in range(nz):
                c = (cx * ny + cy) * nz + cz
                for s in range(start[2 * c], start[2 * c + 1]):
                    i = sorted_rows[s]
                    for ox in range(-1, 2):
                        ax = cx + ox
                        if ax < 0 or ax >= nx:
                            continue
                        for oy in range(-1, 2):
                            ay = cy + oy
                            if ay < 0 or ay >= ny:
                                continue
                            for oz in range(-1, 2):
                                az = cz + oz
                                if az < 0 or az >= nz:
                                    continue
                                code = (ox * 3 + oy) * 3 + oz   # < 0 backward, > 0 forward
                                cc = (ax * ny + ay) * nz + az
                                if code == 0:
                                    t0 = s + 1
                                elif code > 0:
                                    t0 = start[2 * cc]
                                else:
                                    t0 = start[2 * cc + 1]
                                for t in range(t0, start[2 * cc + 2]):
                                    r2 = 0.0
                                    for a in range(dim):
                                        d = xs[s, a] - xs[t, a]
                                        r2 += d * d
                                    if r2 < r2max:
                                        if npair < cap:
                                            pi[npair] = i
                                            pj[npair] = sorted_rows[t]
                                        npair += 1
    return npair


@njit(cache=True, fastmath=False)
def _bbox(x, lo, hi):
    """Bounding box into lo, hi [dim]; returns the first row with a non-finite coordinate or -1."""
    dim = x.shape[1]
    for a in range(dim):
        lo[a] = np.inf
        hi[a] = -np.inf
    for i in range(x.shape[0]):
        for a in range(dim):
            xa = x[i, a]
            if not np.isfinite(xa):
                return i
            lo[a] = min(lo[a], xa)
            hi[a] = max(hi[a], xa)
    return -1


def _grid(x, n_owned, radius):
    """Bounding box, cells per axis and the size guard."""
    n, dim = x.shape
    lo = np.empty(dim)
    hi = np.empty(dim)
    bad = _bbox(x, lo, hi)
    if bad >= 0:
        raise NeighbourGridError(
            f"non-finite position at row {bad}: {x[bad].tolist()}", bad, x[bad])
    cell_edge = radius * CELL_GROW
    ncell_f = np.floor((hi - lo) / cell_edge) + 1.0       # float: no overflow
    cap = max(4 * n, MIN_CELL_CAP)
    if float(np.prod(ncell_f)) > cap:
        centre = np.median(x, axis=0)
        row = int(np.argmax(np.sum((x - centre) ** 2, axis=1)))
        raise NeighbourGridError(
            f"neighbour grid would need {np.prod(ncell_f):.3g} cells (> {cap}): "
            f"outermost particle row {row} at {x[row].tolist()} "
            f"({'owned' if row < n_owned else 'ghost'}), cloud median {centre.tolist()}",
            row, x[row])
    ncell = np.ones(3, dtype=np.int64)
    ncell[:dim] = ncell_f.astype(np.int64)
    return lo, 1.0 / cell_edge, ncell


class PairFinder:
    """Cell list with scratch buffers kept between calls (one per rank)."""

    def __init__(self, dim: int, pair_capacity: int = 1024):
        self.dim = dim
        self._key = np.zeros(0, dtype=np.int64)
        self._sorted = np.zeros(0, dtype=np.int64)
        self._xs = np.zeros((0, dim), dtype=np.float64)
        self._start = np.zeros(0, dtype=np.int64)
        self._pi = np.zeros(pair_capacity, dtype=np.int32)
        self._pj = np.zeros(pair_capacity, dtype=np.int32)

    def _sort(self, x, n_owned, radius):
        n, dim = x.shape
        if dim != self.dim:
            raise ValueError(f"PairFinder({self.dim}-D) given {dim}-D positions")
        lo, inv_cell, ncell = _grid(x, n_owned, radius)
        n_keys = 2 * int(np.prod(ncell))
        if self._key.shape[0] < n:
            cap = n + n // 4 + 16               # 1.25x: room to grow without doubling memory
            self._key = np.zeros(cap, dtype=np.int64)
            self._sorted = np.zeros(cap, dtype=np.int64)
            self._xs = np.zeros((cap, dim), dtype=np.float64)
        if self._start.shape[0] < n_keys + 1:
            self._start = np.zeros(2 * n_keys + 1, dtype=np.int64)
        key, srt = self._key[:n], self._sorted[:n]
        _cell_key(x, n_owned, lo, inv_cell, ncell, key)
        _counting_sort(key, n_keys, self._start, srt)
        return ncell, srt

    def find(self, x, n_owned, radius):
        """(pi, pj) int32 views of the internal buffers (valid until the next call).

        x [row, dim] float64 (owned rows then ghosts), radius in m.
        """
        x = np.ascontiguousarray(x, dtype=np.float64)
        n = x.shape[0]
        if not 0 <= n_owned <= n or not radius > 0.0:
            raise ValueError(f"PairFinder.find: need 0 <= n_owned ({n_owned}) <= rows ({n}) "
                             f"and radius ({radius}) > 0")
        if n == 0 or n_owned == 0:
            return self._pi[:0], self._pj[:0]
        if n >= 2**31:
            raise ValueError("PairFinder: int32 pair indices need fewer than 2^31 rows")
        ncell, srt = self._sort(x, n_owned, radius)
        r2 = float(radius) ** 2
        args = (x, r2, ncell, self._start, srt, self._xs[:n])
        npair = _pairs(*args, self._pi, self._pj)
        if npair > self._pi.shape[0]:
            cap = int(npair * 1.25) + 16
            self._pi = np.zeros(cap, dtype=np.int32)
            self._pj = np.zeros(cap, dtype=np.int32)
            npair = _pairs(*args, self._pi, self._pj)
        return self._pi[:npair], self._pj[:npair]

    def cell_order(self, x_owned, radius):
        """Permutation of owned rows sorting them by cell (stable), int64."""
        x = np.ascontiguousarray(x_owned, dtype=np.float64)
        n = x.shape[0]
        if n == 0:
            return np.zeros(0, dtype=np.int64)
        _, srt = self._sort(x, n, radius)
        return srt.copy()


def find_pairs(x, n_owned, radius):
    """One-shot half list (pi, pj) int32 (copies); see module docstring."""
    pi, pj = PairFinder(x.shape[1]).find(x, n_owned, radius)
    return pi.copy(), pj.copy()


def cell_order(x_owned, radius):
    """Permutation sorting owned particles by cell of edge ``radius`` (for locality)."""
    return PairFinder(x_owned.shape[1]).cell_order(x_owned, radius)
