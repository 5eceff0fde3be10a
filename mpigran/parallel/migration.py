"""Migration: hand owned particles to the rank whose box holds them.

Positions are wrapped along periodic axes first, so a particle that crosses a
periodic face and a rank boundary in the same step lands on the right owner.
Boxes are half-open, so a particle exactly on a boundary has one owner.
Kept rows keep their order; received rows are appended by source rank, then
source row (deterministic layout).

Two paths (docs/parallel.md "Neighbour-only exchange"): the general one
(``plan=None``: the owner is searched among all boxes and row counts go
through one Alltoall), used after new boxes or when particles may have moved
anywhere; and the per-step one (a ``NeighbourPlan``): a particle that left
this box is looked up among the plan's neighbour boxes only, and counts go to
and come from the plan's neighbours only. A particle that landed in a box
outside the plan raises (it moved farther than the plan radius since the
last migration, which a stable step cannot do): one rank cannot tell the
others to take the general path without a global collective.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..domain import wrap_periodic
from . import transfer

TAG_MIGRATE = 7201
TAG_MIGRATE_COUNTS = 7202


@njit(cache=True, fastmath=False)
def wrap_and_leavers(x, lo, hi, periodic, box_lo, box_hi):
    """Wrap x [n, dim] in place into [lo, hi) along the periodic axes (``wrap_periodic``,
    the arithmetic of Domain.wrap), and return the rows outside the half-open box
    [box_lo, box_hi) (non-finite ones too): one pass, for the per-step migration."""
    wrap_periodic(x, lo, hi, periodic)
    n, dim = x.shape
    out = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        for a in range(dim):
            if not (box_lo[a] <= x[i, a] < box_hi[a]):
                out[m] = i
                m += 1
                break
    return out[:m]


def migrate(ctx, domain, decomp, p, plan=None):
    """Move owned rows of Particles p to their owners.

    Returns a dict: sent, received (rows), bytes (sent), messages (sent: count
    messages, the Alltoall counted as size - 1, plus data messages),
    recv_messages, collectives (1 for the Alltoall, else 0).
    """
    x = p.owned("x")                                    # [particle, dim], view
    me = ctx.rank
    if plan is None:
        domain.wrap(x)
        owner = decomp.owner_of(x)                      # [particle]
        rows = np.flatnonzero(owner != me)
        dest = owner[rows]
    else:
        # per step: wrap and find the rows outside my box in one pass; only those are
        # looked up among the plan's neighbour boxes (the owner of the others is me)
        rows = wrap_and_leavers(x, domain.lo, domain.hi, plan.periodic,
                                plan.box_lo_me, plan.box_hi_me)
        dest = (decomp.owner_among(x[rows], plan.send_ranks) if len(rows) and len(plan.send_ranks)
                else np.full(len(rows), -1, dtype=np.int64))
    bad = rows[dest < 0]
    if len(bad):
        if plan is not None:
            where = decomp.owner_of(x[bad])
            far = np.flatnonzero(where >= 0)
            if len(far):
                i = bad[far[0]]
                raise ValueError(
                    f"migrate: particle id {int(p.owned('id')[i])} at {x[i]} left rank {me}'s "
                    f"box for rank {int(where[far[0]])}'s, which is not a neighbour within the "
                    f"plan radius {plan.radius:g} m ({len(far)} such particles): it moved "
                    f"farther than that since the last migration. After moving particles "
                    f"far (an event, a restart) call Halo.migrate(p, anywhere=True) on all "
                    f"ranks")
        i = bad[0]
        raise ValueError(f"migrate: particle id {int(p.owned('id')[i])} at {x[i]} is in "
                         f"no rank box (non-finite position?); {len(bad)} such particles")
    stats = {"sent": 0, "received": 0, "bytes": 0, "messages": 0, "recv_messages": 0,
             "collectives": 0}
    if ctx.size == 1:              # one owner: wrapping was all there is to do
        return stats
    order = np.argsort(dest, kind="stable")             # by dest, then row
    rows, dest = rows[order], dest[order]
    comm, reqs = ctx.comm, []
    if plan is None:
        dests = np.arange(ctx.size)
        send_counts = np.bincount(dest, minlength=ctx.size).astype(np.int64)
        srcs = dests
        recv_counts = transfer.alltoall_counts(comm, send_counts)
        stats["messages"] = stats["recv_messages"] = ctx.size - 1
        stats["collectives"] = 1
    else:
        dests, srcs = plan.send_ranks, plan.recv_ranks
        send_counts = (np.searchsorted(dest, dests, "right")
                       - np.searchsorted(dest, dests, "left")).astype(np.int64)
        # the counts and the data go out together: one round of messages, not two
        recv_counts, reqs = transfer.start_neighbour_counts(comm, dests, send_counts, srcs,
                                                            TAG_MIGRATE_COUNTS)
        stats["messages"], stats["recv_messages"] = len(dests), len(srcs)
    fields = list(p.names)
    row_b = transfer.row_nbytes(p, fields)

    sends, nbytes = [], 0
    if len(rows):
        bounds = np.concatenate(([0], np.cumsum(send_counts)))
        for k, d in enumerate(dests):
            r = rows[bounds[k]: bounds[k + 1]]
            if len(r) == 0:
                continue
            buf = np.empty(len(r) * row_b, dtype=np.uint8)
            nbytes += transfer.pack_into(buf, [p.owned(f)[r] for f in fields])
            sends.append((int(d), buf))
    reqs += transfer.post(comm, sends, (), TAG_MIGRATE)
    if plan is not None:
        transfer.waitall(reqs[: len(srcs)])               # the counts have arrived
    recvs = [(int(s), np.empty(int(c) * row_b, dtype=np.uint8), int(c))
             for s, c in zip(srcs, recv_counts) if c > 0 and s != me]
    reqs += transfer.post(comm, (), [r[:2] for r in recvs], TAG_MIGRATE)
    transfer.waitall(reqs)

    if len(rows):
        keep = np.ones(p.n_owned, dtype=bool)
        keep[rows] = False
        p.keep_owned(keep)
    else:
        p.clear_ghosts()
    if recvs:
        parts = []
        for s, buf, cnt in recvs:
            arrs = {f: np.empty((cnt, *p.shape_of(f)), dtype=p.buffer(f).dtype) for f in fields}
            transfer.unpack_into(buf, [arrs[f] for f in fields])
            parts.append(arrs)
        p.append_owned({f: np.concatenate([a[f] for a in parts]) for f in fields})
    stats.update(sent=int(len(rows)), received=int(sum(r[2] for r in recvs)), bytes=nbytes)
    stats["messages"] += len(sends)
    stats["recv_messages"] += len(recvs)
    return stats
