"""Migration: hand owned particles to the rank whose box holds them.

Positions are wrapped along periodic axes first, so a particle that crosses a
periodic face and a rank boundary in the same step lands on the right owner.
Boxes are half-open, so a particle exactly on a boundary has one owner.
Kept rows keep their order; received rows are appended by source rank, then
source row (deterministic layout).
"""
from __future__ import annotations

import numpy as np

from . import transfer

TAG_MIGRATE = 7201


def migrate(ctx, domain, decomp, p):
    """Move owned rows of Particles p to their owners. Returns (sent, received, bytes)."""
    x = p.owned("x")                                    # [particle, dim], view
    domain.wrap(x)
    owner = decomp.owner_of(x)                          # [particle]
    bad = np.flatnonzero(owner < 0)
    if len(bad):
        i = bad[0]
        raise ValueError(f"migrate: particle id {int(p.owned('id')[i])} at {x[i]} is in "
                         f"no rank box (non-finite position?); {len(bad)} such particles")
    if ctx.size == 1:              # one owner: wrapping was all there is to do
        return 0, 0, 0
    leaving = owner != ctx.rank
    rows = np.flatnonzero(leaving)
    order = np.argsort(owner[rows], kind="stable")      # by dest, then row
    rows, dest = rows[order], owner[rows][order]
    send_counts = np.bincount(dest, minlength=ctx.size).astype(np.int64)
    recv_counts = transfer.alltoall_counts(ctx.comm, send_counts)
    fields = list(p.names)
    row_b = transfer.row_nbytes(p, fields)

    bounds = np.concatenate(([0], np.cumsum(send_counts)))
    sends, nbytes = [], 0
    for d in range(ctx.size):
        r = rows[bounds[d]: bounds[d + 1]]
        if len(r) == 0:
            continue
        buf = np.empty(len(r) * row_b, dtype=np.uint8)
        nbytes += transfer.pack_into(buf, [p.owned(f)[r] for f in fields])
        sends.append((d, buf))
    recvs = [(s, np.empty(int(c) * row_b, dtype=np.uint8))
             for s, c in enumerate(recv_counts) if c > 0 and s != ctx.rank]
    transfer.waitall(transfer.post(ctx.comm, sends, recvs, TAG_MIGRATE))

    p.keep_owned(~leaving)
    if recvs:
        parts = []
        for s, buf in recvs:
            cnt = int(recv_counts[s])
            arrs = {f: np.empty((cnt, *p.shape_of(f)), dtype=p.buffer(f).dtype) for f in fields}
            transfer.unpack_into(buf, [arrs[f] for f in fields])
            parts.append(arrs)
        p.append_owned({f: np.concatenate([a[f] for a in parts]) for f in fields})
    return int(len(rows)), int(recv_counts.sum() - recv_counts[ctx.rank]), nbytes
