"""Cell-list neighbour search on one rank (owned rows first, then ghosts).

Cells are cubes of edge ``radius`` (the kernel support 2h) over the bounding
box of all rows, filled by a counting sort, so a pair closer than ``radius``
is always in the same or an adjacent cell. The edge is enlarged by a
relative 1e-9 so that floor() round-off can never put two particles closer
than ``radius`` two cells apart.

``find_pairs`` returns a HALF list: each unordered pair {i, j} with
|x_i - x_j| < radius exactly once, at least one of them owned and the owned
one (the smaller row) in ``pi``; ghost-ghost pairs are never listed. Pairs
come grouped by ``pi`` in cell order, so with cell-ordered owned rows
(``cell_order``) the pair passes walk memory nearly sequentially.

A particle flung far away must not make the grid huge (SPEC section 7): if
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
def _cell_index(x, n, lo, inv_cell, ncell, cell):
    """Flat cell index per row; x [row, dim], ncell [dim] int64, cell [row] out."""
    dim = x.shape[1]
    for i in range(n):
        c = 0
        for a in range(dim):
            k = np.int64((x[i, a] - lo[a]) * inv_cell)
            if k >= ncell[a]:       # the max-coordinate row by round-off
                k = ncell[a] - 1
            c = c * ncell[a] + k
        cell[i] = c


@njit(cache=True, fastmath=False)
def _counting_sort(cell, n, n_cells, start, sorted_rows):
    """start[c]:start[c+1] of sorted_rows = rows in cell c (stable). start [n_cells + 1]."""
    for c in range(n_cells + 1):
        start[c] = 0
    for i in range(n):
        start[cell[i] + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    # fill using start as a running cursor, then shift back
    for i in range(n):
        c = cell[i]
        sorted_rows[start[c]] = i
        start[c] += 1
    for c in range(n_cells, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0


@njit(cache=True, fastmath=False)
def _pairs(x, n_owned, r2max, ncell, cell, start, sorted_rows, pi, pj):
    """Half-list pairs, owned rows visited in cell order; returns the pair count.

    Writes at most len(pi) pairs; if more exist it keeps counting so the
    caller can grow the buffers and call again.
    """
    dim = x.shape[1]
    cap = pi.shape[0]
    npair = 0
    n_total = x.shape[0]
    nx = ncell[0]
    ny = ncell[1]
    nz = ncell[2] if dim == 3 else 1
    for s in range(n_total):
        i = sorted_rows[s]
        if i >= n_owned:
            continue
        c = cell[i]
        # decompose the flat index (row-major over dims)
        if dim == 2:
            cx = c // ny
            cy = c - cx * ny
            cz = 0
        else:
            cx = c // (ny * nz)
            rem = c - cx * ny * nz
            cy = rem // nz
            cz = rem - cy * nz
        for ax in range(max(cx - 1, 0), min(cx + 2, nx)):
            for ay in range(max(cy - 1, 0), min(cy + 2, ny)):
                for az in range(max(cz - 1, 0), min(cz + 2, nz)):
                    cc = (ax * ny + ay) * nz + az
                    for t in range(start[cc], start[cc + 1]):
                        j = sorted_rows[t]
                        # owned-owned once (i < j); owned-ghost from the owned side
                        if j <= i:
                            continue
                        r2 = 0.0
                        for a in range(dim):
                            d = x[i, a] - x[j, a]
                            r2 += d * d
                        if r2 < r2max:
                            if npair < cap:
                                pi[npair] = i
                                pj[npair] = j
                            npair += 1
    return npair


def _grid(x, n_owned, radius):
    """Bounding box, cells per axis and the size guard (Python: cheap, O(n) numpy)."""
    n, dim = x.shape
    if not np.all(np.isfinite(x)):
        row = int(np.flatnonzero(~np.all(np.isfinite(x), axis=1))[0])
        raise NeighbourGridError(
            f"non-finite position at row {row}: {x[row].tolist()}", row, x[row])
    lo = x.min(axis=0)
    hi = x.max(axis=0)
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
        self._cell = np.zeros(0, dtype=np.int64)
        self._sorted = np.zeros(0, dtype=np.int64)
        self._start = np.zeros(0, dtype=np.int64)
        self._pi = np.zeros(pair_capacity, dtype=np.int32)
        self._pj = np.zeros(pair_capacity, dtype=np.int32)

    def _sort(self, x, n_owned, radius):
        n = x.shape[0]
        lo, inv_cell, ncell = _grid(x, n_owned, radius)
        n_cells = int(np.prod(ncell))
        if self._cell.shape[0] < n:
            self._cell = np.zeros(2 * n, dtype=np.int64)
            self._sorted = np.zeros(2 * n, dtype=np.int64)
        if self._start.shape[0] < n_cells + 1:
            self._start = np.zeros(2 * n_cells + 1, dtype=np.int64)
        cell, srt = self._cell[:n], self._sorted[:n]
        _cell_index(x, n, lo, inv_cell, ncell, cell)
        _counting_sort(cell, n, n_cells, self._start, srt)
        return ncell, cell, srt

    def find(self, x, n_owned, radius):
        """(pi, pj) int32 views of the internal buffers (valid until the next call).

        x [row, dim] float64 (owned rows then ghosts), radius in m.
        """
        x = np.ascontiguousarray(x, dtype=np.float64)
        n = x.shape[0]
        if n == 0 or n_owned == 0:
            return self._pi[:0], self._pj[:0]
        if n >= 2**31:
            raise ValueError("PairFinder: int32 pair indices need fewer than 2^31 rows")
        ncell, cell, srt = self._sort(x, n_owned, radius)
        r2 = float(radius) ** 2
        npair = _pairs(x, n_owned, r2, ncell, cell, self._start, srt, self._pi, self._pj)
        if npair > self._pi.shape[0]:
            cap = int(npair * 1.25) + 16
            self._pi = np.zeros(cap, dtype=np.int32)
            self._pj = np.zeros(cap, dtype=np.int32)
            npair = _pairs(x, n_owned, r2, ncell, cell, self._start, srt, self._pi, self._pj)
        return self._pi[:npair], self._pj[:npair]

    def cell_order(self, x_owned, radius):
        """Permutation of owned rows sorting them by cell (stable), int64."""
        x = np.ascontiguousarray(x_owned, dtype=np.float64)
        n = x.shape[0]
        if n == 0:
            return np.zeros(0, dtype=np.int64)
        _, _, srt = self._sort(x, n, radius)
        return srt.copy()


def find_pairs(x, n_owned, radius):
    """One-shot half list (pi, pj) int32 (copies); see module docstring."""
    pi, pj = PairFinder(x.shape[1]).find(x, n_owned, radius)
    return pi.copy(), pj.copy()


def cell_order(x_owned, radius):
    """Permutation sorting owned particles by cell of edge ``radius`` (for locality)."""
    return PairFinder(x_owned.shape[1]).cell_order(x_owned, radius)
