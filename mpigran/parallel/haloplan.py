"""Who sends which particle to whom as a ghost (no MPI here, plain arrays).

A periodic face is just a neighbour relation with a position shift (design
property 3, docs/parallel.md "Design"): for every owned particle, every rank box and
every image shift s in {-1, 0, 1}^k along the k periodic axes (s != 0 when the
box is this rank's own), the particle is a ghost of that box if its shifted
position lies within ``radius`` of the box (Euclidean distance to an
axis-aligned box, inclusive). Shifts beyond +-1 are never needed when every
periodic length is >= 2 radius (checked by the caller).
"""
from __future__ import annotations

import itertools

import numpy as np
from numba import njit


def periodic_shifts(domain):
    """Image shifts s*L [n_shift, dim] (m) in a fixed order, and the index of s = 0."""
    per = [a for a in range(domain.dim) if domain.periodic[a]]
    shifts = []
    for s in itertools.product((-1, 0, 1), repeat=len(per)):
        v = np.zeros(domain.dim)
        for a, sa in zip(per, s):
            v[a] = sa * domain.length[a]
        shifts.append(v)
    shifts = np.array(shifts).reshape(-1, domain.dim)
    zero = int(np.flatnonzero(~shifts.any(axis=1))[0])
    return shifts, zero


@njit(cache=True, fastmath=False)
def _box_dist2(y, lo, hi):
    # squared distance from point y [dim] to the box [lo, hi] (0 inside)
    d2 = 0.0
    for a in range(y.shape[0]):
        if y[a] < lo[a]:
            d2 += (lo[a] - y[a]) ** 2
        elif y[a] > hi[a]:
            d2 += (y[a] - hi[a]) ** 2
    return d2


@njit(cache=True, fastmath=False)
def halo_send_plan(x, box_lo, box_hi, shifts, zero_shift, self_rank, radius):
    """Ghost send list sorted by (dest rank, shift index, row).

    x [n, dim] owned positions; box_lo/box_hi [size, dim]; shifts [n_shift, dim].
    Returns dest [m], shift [m], row [m] (int64).
    """
    n, dim = x.shape
    size = box_lo.shape[0]
    ns = shifts.shape[0]
    r2 = radius * radius
    # Candidates: particles whose radius-ball is not strictly inside the own
    # box. Other boxes are disjoint from it and images with s != 0 lie outside
    # the periodic slab holding every box, so the rest can be ghosts nowhere.
    cand = np.empty(n, dtype=np.int64)
    nc = 0
    for i in range(n):
        for a in range(dim):
            if (x[i, a] - box_lo[self_rank, a] <= radius
                    or box_hi[self_rank, a] - x[i, a] <= radius):
                cand[nc] = i
                nc += 1
                break
    y = np.empty(dim)
    counts = np.zeros((size, ns), dtype=np.int64)
    for pass_ in range(2):
        if pass_ == 1:
            m = counts.sum()
            dest = np.empty(m, dtype=np.int64)
            shift = np.empty(m, dtype=np.int64)
            row = np.empty(m, dtype=np.int64)
            start = np.zeros((size, ns), dtype=np.int64)
            k = 0
            for d in range(size):
                for s in range(ns):
                    start[d, s] = k
                    k += counts[d, s]
        for d in range(size):
            for s in range(ns):
                if d == self_rank and s == zero_shift:
                    continue
                for c in range(nc):
                    i = cand[c]
                    for a in range(dim):
                        y[a] = x[i, a] + shifts[s, a]
                    if _box_dist2(y, box_lo[d], box_hi[d]) <= r2:
                        if pass_ == 0:
                            counts[d, s] += 1
                        else:
                            k = start[d, s]
                            dest[k] = d
                            shift[k] = s
                            row[k] = i
                            start[d, s] = k + 1
    return dest, shift, row
