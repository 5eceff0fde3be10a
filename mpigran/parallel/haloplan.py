"""Who sends which particle to whom as a ghost (no MPI here, plain arrays).

A periodic face is just a neighbour relation with a position shift (design
property 3, docs/parallel.md "Design"): an owned particle is a ghost of rank
d under image shift s in {-1, 0, 1}^k along the k periodic axes (s != 0 when
d is this rank) if its shifted position lies within ``radius`` of d's box
(Euclidean distance to an axis-aligned box, inclusive). Shifts beyond +-1 are
never needed when every periodic length is >= 2 radius (checked by the
caller).

``NeighbourPlan`` (docs/parallel.md "Neighbour-only exchange") lists, once
per decomposition, the (rank, shift) pairs whose boxes come within a plan
radius of this rank's shifted box, and the ranks that will send to this one;
it is derived from the boxes alone (every rank holds them), so building it
needs no communication and it is symmetric by construction.
``halo_send_pairs`` tests particles against those pairs only;
``halo_send_plan`` is the same search over every (rank, shift) pair (the
reference).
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
def _boxes_near(lo_a, hi_a, shift, lo_b, hi_b, r2):
    # box a shifted by ``shift`` within sqrt(r2) of box b (closed boxes, +-inf faces).
    # For x in [lo_a, hi_a], x + shift is rounded monotonically, so this squared gap is
    # <= _box_dist2(x + shift, lo_b, hi_b) in floating point too: a pair that fails
    # here holds no ghost of radius <= sqrt(r2).
    d2 = 0.0
    for a in range(lo_a.shape[0]):
        up = hi_a[a] + shift[a]
        dn = lo_a[a] + shift[a]
        if up < lo_b[a]:
            d2 += (lo_b[a] - up) ** 2
        elif dn > hi_b[a]:
            d2 += (dn - hi_b[a]) ** 2
    return d2 <= r2


@njit(cache=True, fastmath=False)
def neighbour_pairs(box_lo, box_hi, shifts, zero_shift, src, radius):
    """(rank [m], shift [m]) int64, sorted: the pairs (d, s) != (src, zero) whose box d
    comes within ``radius`` of box ``src`` shifted by shifts[s]."""
    size = box_lo.shape[0]
    ns = shifts.shape[0]
    r2 = radius * radius
    rank = np.empty(size * ns, dtype=np.int64)
    shift = np.empty(size * ns, dtype=np.int64)
    m = 0
    for d in range(size):
        for s in range(ns):
            if d == src and s == zero_shift:
                continue
            if _boxes_near(box_lo[src], box_hi[src], shifts[s], box_lo[d], box_hi[d], r2):
                rank[m] = d
                shift[m] = s
                m += 1
    return rank[:m], shift[:m]


@njit(cache=True, fastmath=False)
def _senders_to(box_lo, box_hi, shifts, zero_shift, dst, radius):
    # ranks e != dst with some pair (dst, s) in neighbour_pairs(..., e, radius): the
    # same test, so "e sends to dst" is decided bit for bit as e decides it.
    size = box_lo.shape[0]
    ns = shifts.shape[0]
    r2 = radius * radius
    out = np.empty(size, dtype=np.int64)
    m = 0
    for e in range(size):
        if e == dst:
            continue
        for s in range(ns):
            if _boxes_near(box_lo[e], box_hi[e], shifts[s], box_lo[dst], box_hi[dst], r2):
                out[m] = e
                m += 1
                break
    return out[:m]


class NeighbourPlan:
    """This rank's halo/migration neighbours for one set of boxes and a plan radius.

    ``pair_rank``/``pair_shift`` [m]: the (rank, shift) pairs a ghost of radius
    <= ``radius`` can go to (sorted; the own rank with s != 0 when its box is
    its own periodic neighbour); ``send_ranks``: the other ranks among them;
    ``recv_ranks``: the other ranks that have this rank in their pairs (they
    will send to it). Rank e has d in its send_ranks exactly when d has e in
    its recv_ranks: both sides evaluate e's test. ``boxes`` is the array the
    plan was made from (the halo compares it by identity to notice new boxes).
    """

    def __init__(self, boxes, shifts, zero_shift, rank, radius):
        self.boxes, self.rank, self.radius = boxes, int(rank), float(radius)
        lo = np.ascontiguousarray(boxes[:, 0])
        hi = np.ascontiguousarray(boxes[:, 1])
        self.pair_rank, self.pair_shift = neighbour_pairs(lo, hi, shifts, zero_shift,
                                                          self.rank, self.radius)
        self.send_ranks = np.unique(self.pair_rank[self.pair_rank != self.rank])
        self.recv_ranks = _senders_to(lo, hi, shifts, zero_shift, self.rank, self.radius)
        self.self_images = bool(np.any(self.pair_rank == self.rank))
        # the halo build's per-step bookkeeping, fixed for these boxes: destinations in
        # send order (the others, then me), and the sources (recv_ranks and me) in rank
        # order with the positions of the others' counts and of mine in that order
        self.ranks_and_me = np.concatenate((self.send_ranks, [self.rank])).astype(np.int64)
        srcs = np.concatenate((self.recv_ranks, [self.rank])).astype(np.int64)
        order = np.argsort(srcs, kind="stable")
        pos = np.empty(len(srcs), dtype=np.int64)
        pos[order] = np.arange(len(srcs))
        self.ranks_and_me_sorted = srcs[order]
        self.others_pos, self.me_pos = pos[:-1], int(pos[-1])
        # the per-step migration's arguments: this rank's box, the periodic axes
        self.box_lo_me = np.ascontiguousarray(boxes[self.rank, 0], dtype=np.float64)
        self.box_hi_me = np.ascontiguousarray(boxes[self.rank, 1], dtype=np.float64)
        self.periodic = np.ascontiguousarray(np.any(shifts != 0.0, axis=0))

    @property
    def n_pairs(self):
        return len(self.pair_rank)

    def __repr__(self):
        return (f"NeighbourPlan(rank={self.rank}, radius={self.radius:g}, "
                f"send={self.send_ranks.tolist()}, recv={self.recv_ranks.tolist()}, "
                f"pairs={self.n_pairs})")


@njit(cache=True)
def _grown(a, cap):
    out = np.empty(cap, dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


@njit(cache=True, fastmath=False)
def halo_send_pairs(x, box_lo, box_hi, shifts, pair_rank, pair_shift, self_rank, radius):
    """Ghost send list over the given (rank, shift) pairs, sorted by (pair, row).

    x [n, dim] owned positions; box_lo/box_hi [size, dim]; shifts [n_shift, dim];
    pair_rank/pair_shift [m] sorted by (rank, shift) (a NeighbourPlan's). Returns
    dest [k], shift [k], row [k] (int64) and the largest squared distance of an
    owned particle outside this rank's box to that box (0 when all are inside).
    """
    n, dim = x.shape
    npair = pair_rank.shape[0]
    r2 = radius * radius
    lo_me = box_lo[self_rank]
    hi_me = box_hi[self_rank]
    # Candidates: particles whose radius-ball is not strictly inside the own
    # box. Other boxes are disjoint from it and images with s != 0 lie outside
    # the periodic slab holding every box, so the rest can be ghosts nowhere.
    cand = np.empty(n, dtype=np.int64)
    nc = 0
    out2 = 0.0
    for i in range(n):
        for a in range(dim):
            if x[i, a] - lo_me[a] <= radius or hi_me[a] - x[i, a] <= radius:
                cand[nc] = i
                nc += 1
                e2 = 0.0
                for b in range(dim):
                    if x[i, b] < lo_me[b]:
                        e2 += (lo_me[b] - x[i, b]) ** 2
                    elif x[i, b] >= hi_me[b]:
                        e2 += (x[i, b] - hi_me[b]) ** 2
                if not e2 <= out2:                 # NaN positions count as outside
                    out2 = e2 if e2 == e2 else np.inf
                break
    # one pass over (pair, candidate), the hits appended (growing by 2x: no second
    # pass to count them first); the same distance test, in the same order
    cap = max(nc, 16)
    dest = np.empty(cap, dtype=np.int64)
    shift = np.empty(cap, dtype=np.int64)
    row = np.empty(cap, dtype=np.int64)
    y = np.empty(dim)
    k = 0
    for q in range(npair):
        d = pair_rank[q]
        s = pair_shift[q]
        lo_d = box_lo[d]
        hi_d = box_hi[d]
        for c in range(nc):
            i = cand[c]
            for a in range(dim):
                y[a] = x[i, a] + shifts[s, a]
            if _box_dist2(y, lo_d, hi_d) <= r2:
                if k == cap:
                    cap *= 2
                    dest = _grown(dest, cap)
                    shift = _grown(shift, cap)
                    row = _grown(row, cap)
                dest[k] = d
                shift[k] = s
                row[k] = i
                k += 1
    dest, shift, row = dest[:k].copy(), shift[:k].copy(), row[:k].copy()
    return dest, shift, row, out2


def halo_send_plan(x, box_lo, box_hi, shifts, zero_shift, self_rank, radius):
    """Ghost send list sorted by (dest rank, shift index, row), over every rank box and
    shift (the reference search; the halo uses a NeighbourPlan's pairs).

    x [n, dim] owned positions; box_lo/box_hi [size, dim]; shifts [n_shift, dim].
    Returns dest [m], shift [m], row [m] (int64).
    """
    size, ns = box_lo.shape[0], shifts.shape[0]
    pr = np.repeat(np.arange(size, dtype=np.int64), ns)
    ps = np.tile(np.arange(ns, dtype=np.int64), size)
    keep = ~((pr == self_rank) & (ps == zero_shift))
    dest, shift, row, _ = halo_send_pairs(np.ascontiguousarray(x, dtype=np.float64),
                                          box_lo, box_hi, shifts, pr[keep], ps[keep],
                                          int(self_rank), float(radius))
    return dest, shift, row
