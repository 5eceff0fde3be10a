"""Recursive coordinate bisection (RCB) of the particles over ranks.

The cut tree is computed on rank 0 from the gathered (position, id, weight)
set, sorted by global id first, so the boxes depend only on the particle set,
never on how it was distributed over the ranks (determinism requirement).
A region holding k ranks is split into floor(k/2) and ceil(k/2) ranks at the
matching weighted fraction, along the longest axis of its particles' extent
(lowest axis index on ties; if exact coordinate ties on that axis make the
target split impossible, the next-longest axis that allows it). Along a cut axis particles are ordered by
(coordinate, id); a cut lies strictly between two distinct coordinates, so
boxes are half-open [lo, hi) and every point has exactly one owner.
Outer faces: ±inf on non-periodic axes, the domain's [lo, hi) on periodic ones.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from mpigran.domain import Domain

from .reductions import gatherv_rows


def _split_count_equal(n, k1, k):
    """Particles for the left k1 of k ranks so every leaf gets floor/ceil(n/k)."""
    q, r = divmod(n, k)
    return k1 * q + min(r, k1)


def _split_count_weighted(w_sorted, frac):
    """j minimising |sum(w[:j]) - frac * sum(w)|, first such j on ties."""
    c = np.concatenate(([0.0], np.cumsum(w_sorted)))
    return int(np.argmin(np.abs(c - frac * c[-1])))


def _separable_j(xs, j):
    """Nearest j' to j with xs[j'-1] < xs[j'] (or 0 / n): a plane can cut there."""
    n = len(xs)
    if j <= 0 or j >= n or xs[j - 1] < xs[j]:
        return j
    ok = np.flatnonzero(xs[1:] > xs[:-1]) + 1            # admissible interior cuts
    cand = np.concatenate(([0], ok, [n]))
    return int(cand[np.argmin(np.abs(cand - j))])         # lower one on ties


def _cut_value(xs, j, lo, hi):
    """Coordinate c with xs[:j] < c <= xs[j:], inside [lo, hi]."""
    n = len(xs)
    if n == 0:                                   # no particles: any cut covers space
        if np.isfinite(lo) and np.isfinite(hi):
            return 0.5 * (lo + hi)
        return lo + 1.0 if np.isfinite(lo) else (hi - 1.0 if np.isfinite(hi) else 0.0)
    if j == 0:
        return xs[0]
    if j == n:                                   # all left: cut above the last one
        c = 0.5 * (xs[-1] + hi) if np.isfinite(hi) else xs[-1] + max(1.0, abs(xs[-1]))
        return c if c > xs[-1] else np.nextafter(xs[-1], np.inf)
    a, b = xs[j - 1], xs[j]
    c = a + 0.5 * (b - a)
    return c if c > a else b                     # adjacent floats: b itself is a valid cut


def rcb_boxes(x, ids, weights, parts, domain):
    """Pure (serial) RCB: boxes [parts, 2, dim] for positions x [n, dim].

    ids [n] break ties; weights [n] or None (equal weights: leaves get
    floor/ceil of n/parts particles wherever coordinates allow).
    """
    x = np.asarray(x, dtype=np.float64).reshape(-1, domain.dim)
    ids = np.asarray(ids, dtype=np.int64)
    order = np.argsort(ids, kind="stable")            # canonical input order
    x, ids = x[order], ids[order]
    w = None if weights is None else np.asarray(weights, dtype=np.float64)[order]
    dim = domain.dim
    boxes = np.empty((parts, 2, dim))
    lo0 = np.where(domain.periodic, domain.lo, -np.inf)
    hi0 = np.where(domain.periodic, domain.hi, np.inf)
    stack = [(0, parts, np.arange(len(ids)), lo0, hi0)]
    while stack:
        r0, k, idx, lo, hi = stack.pop()
        if k == 1:
            boxes[r0, 0], boxes[r0, 1] = lo, hi
            continue
        k1 = k // 2
        xi = x[idx]
        if len(idx):
            span = xi.max(axis=0) - xi.min(axis=0)
        else:                                          # empty region: longest finite side
            span = np.where(np.isfinite(hi - lo), hi - lo, 0.0)
        # Longest axis first; if exact coordinate ties there block the target
        # split, the next-longest axis that reaches it (else the closest one).
        best = None
        for ax in np.argsort(-span, kind="stable"):
            srt = np.lexsort((ids[idx], xi[:, ax]))
            xs = xi[srt, ax]
            if w is None:
                jt = _split_count_equal(len(idx), k1, k)
            else:
                jt = _split_count_weighted(w[idx[srt]], k1 / k)
            j = _separable_j(xs, jt)
            if best is None or abs(j - jt) < best[0]:
                best = (abs(j - jt), int(ax), srt, xs, j)
            if j == jt:
                break
        _, ax, srt, xs, j = best
        idx = idx[srt]
        c = _cut_value(xs, j, lo[ax], hi[ax])
        hl, lr = hi.copy(), lo.copy()
        hl[ax] = c
        lr[ax] = c
        stack.append((r0 + k1, k - k1, idx[j:], lr, hi))
        stack.append((r0, k1, idx[:j], lo, hl))
    return boxes


@njit(cache=True, fastmath=False)
def _owner_kernel(x, box_lo, box_hi):
    # x [n, dim]; box_lo/hi [parts, dim]; half-open boxes -> exactly one owner
    n, dim = x.shape
    out = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        for r in range(box_lo.shape[0]):
            inside = True
            for a in range(dim):
                if not (box_lo[r, a] <= x[i, a] < box_hi[r, a]):
                    inside = False
                    break
            if inside:
                out[i] = r
                break
    return out


class RCB:
    """Recursive coordinate bisection over ``size`` parts (normally ctx.size)."""

    def __init__(self, domain, size: int):
        if size < 1:
            raise ValueError(f"RCB: size must be >= 1, got {size}")
        self.domain = domain
        self.size = int(size)
        # Before compute(): everything on rank 0 (valid cover, trivially).
        self.boxes = rcb_boxes(np.zeros((0, domain.dim)), np.zeros(0, np.int64), None,
                               self.size, domain)        # [size, 2, dim]

    def compute(self, ctx, x_owned, ids_owned, weights=None):
        """Collective: recompute boxes from every rank's owned x [n, dim], ids [n].

        weights [n] (e.g. measured cost per particle) or None for counts.
        Pass weights on all ranks or on none.
        """
        has_w = ctx.comm.allreduce(weights is not None)
        if has_w and weights is None:
            raise ValueError("RCB.compute: weights given on some ranks only")
        gx = gatherv_rows(ctx, np.asarray(x_owned, dtype=np.float64).reshape(-1, self.domain.dim))
        gi = gatherv_rows(ctx, np.asarray(ids_owned, dtype=np.int64))
        gw = gatherv_rows(ctx, np.asarray(weights, dtype=np.float64)) if has_w else None
        boxes = np.empty((self.size, 2, self.domain.dim))
        if ctx.rank == 0:
            if len(np.unique(gi)) != len(gi):
                raise ValueError("RCB.compute: duplicate global ids")
            self.domain.wrap(gx)                      # cuts assume wrapped positions
            boxes[...] = rcb_boxes(gx, gi, gw, self.size, self.domain)
        ctx.comm.Bcast(boxes, root=0)
        self.boxes = boxes
        return self

    def owner_of(self, x):
        """Owning part of each (wrapped) position x [n, dim]; -1 if outside all boxes."""
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, self.domain.dim)
        return _owner_kernel(x, np.ascontiguousarray(self.boxes[:, 0]),
                             np.ascontiguousarray(self.boxes[:, 1]))

    def box(self, rank: int):
        """[2, dim] (lo, hi) of part ``rank``; half-open."""
        return self.boxes[rank]

    @staticmethod
    def imbalance(ctx, load) -> float:
        """max/mean - 1 over ranks of a per-rank load (owned count or cost)."""
        loads = np.array(ctx.comm.allgather(float(load)))
        mean = loads.mean()
        return float(loads.max() / mean - 1.0) if mean > 0 else 0.0

    def rebalance(self, ctx, halo, p, step, every, threshold):
        """Every ``every`` steps: new boxes if the owned-count imbalance (max/mean - 1)
        exceeds ``threshold`` (deterministic by step), then migrate; True if it rebalanced."""
        if ctx.size == 1 or every <= 0 or step % every:
            return False
        if self.imbalance(ctx, p.n_owned) <= threshold:
            return False
        self.compute(ctx, p.owned("x"), p.owned("id"))
        halo.migrate(p)
        return True

    def to_dict(self):
        return {"kind": "RCB", "size": self.size, "domain": self.domain.to_dict(),
                "boxes": self.boxes.tolist()}

    @classmethod
    def from_dict(cls, d):
        obj = cls(Domain.from_dict(d["domain"]), int(d["size"]))
        obj.boxes = np.array(d["boxes"], dtype=np.float64).reshape(obj.size, 2, -1)
        return obj
