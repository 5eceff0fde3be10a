"""Halo exchange: ghost rows from neighbour ranks and periodic images.

One mechanism for rank neighbours and periodic faces (design property 3 of
docs/architecture.md; docs/parallel.md "Design"): a
rank may send to itself (image shift s != 0), which is a local copy. Ghost
rows are ordered by source rank, then shift index, then source row, so the
ghost layout is deterministic. ``build`` finds the ghosts and sends the first
fields; ``refresh`` resends other fields to the same ghosts (e.g. sigma
between the two pair passes, design property 4). Every transfer is posted
non-blocking and waited for at once (``_Pending``); overlapping a refresh with
interior work (issue 19) would wait later instead.
"""
from __future__ import annotations

import time

import numpy as np

from . import transfer
from .haloplan import halo_send_plan, periodic_shifts
from .migration import migrate as _migrate

TAG_HALO = 7101


class _Pending:
    """An in-flight halo transfer; ``wait()`` completes it and fills ghosts."""

    def __init__(self, halo, p, fields, reqs, unpack, phase, t0, nbytes):
        self.halo, self.p, self.fields = halo, p, fields
        self.reqs, self.unpack, self.phase = reqs, unpack, phase
        self.t0, self.nbytes, self.done = t0, nbytes, False

    def wait(self):
        if self.done:
            return
        transfer.waitall(self.reqs)
        for off, cnt, buf in self.unpack:          # remote sources, in rank order
            targets = [self.p.ghosts(f)[off: off + cnt] for f in self.fields]
            transfer.unpack_into(buf, targets)
        self.done = True
        self.halo._count(self.phase, self.nbytes, time.perf_counter() - self.t0)


class Halo:
    """Ghost layer of width ``radius`` around this rank's box (see module doc)."""

    def __init__(self, ctx, domain, decomposition, radius):
        self.ctx, self.domain, self.decomp = ctx, domain, decomposition
        self.radius = float(radius)
        for a in range(domain.dim):
            if domain.periodic[a] and domain.length[a] < 2.0 * self.radius:
                raise ValueError(
                    f"Halo: periodic length {domain.length[a]:g} m along axis {a} is "
                    f"shorter than 2 x halo radius {self.radius:g} m; enlarge the box")
        if decomposition.size != ctx.size:
            raise ValueError(f"Halo: decomposition has {decomposition.size} parts "
                             f"for {ctx.size} ranks")
        self.shifts, self.zero_shift = periodic_shifts(domain)   # [n_shift, dim]
        self._plan = None
        self._sbuf, self._rbuf = {}, {}
        self.reset_counters()

    # -- counters (for scripts/bench) ---------------------------------------
    def reset_counters(self):
        z = {"calls": 0, "bytes": 0, "seconds": 0.0, "last_bytes": 0}
        self.counters = {k: dict(z) for k in ("build", "refresh", "migrate")}

    def _count(self, phase, nbytes, seconds):
        c = self.counters[phase]
        c["calls"] += 1
        c["bytes"] += int(nbytes)
        c["last_bytes"] = int(nbytes)
        c["seconds"] += seconds

    @property
    def n_ghost(self):
        return 0 if self._plan is None else int(self._plan["n_ghost"])

    # -- build / refresh -----------------------------------------------------
    def max_radius(self):
        """Largest ghost radius the periodic box allows (half the shortest periodic length)."""
        per = [self.domain.length[a] for a in range(self.domain.dim) if self.domain.periodic[a]]
        return 0.5 * min(per) if per else float("inf")

    def build(self, p, fields, radius=None):
        """Find ghosts of p's owned rows and fill ghost rows of ``fields`` (+ x).

        ``radius`` (m) defaults to the construction radius; a larger one (the
        pair-list skin) must not exceed ``max_radius()``.
        """
        t0 = time.perf_counter()
        radius = self.radius if radius is None else float(radius)
        if radius > self.max_radius():
            raise ValueError(f"Halo.build: radius {radius:g} m exceeds half the periodic length "
                             f"({self.max_radius():g} m)")
        ctx = self.ctx
        x = np.ascontiguousarray(p.owned("x"))                      # [particle, dim]
        box = self.decomp.boxes
        dest, sidx, rows = halo_send_plan(
            x, np.ascontiguousarray(box[:, 0]), np.ascontiguousarray(box[:, 1]),
            self.shifts, self.zero_shift, ctx.rank, radius)
        send_counts = np.bincount(dest, minlength=ctx.size).astype(np.int64)
        recv_counts = transfer.alltoall_counts(ctx.comm, send_counts)
        bounds = np.concatenate(([0], np.cumsum(send_counts)))
        sends = {d: (rows[bounds[d]: bounds[d + 1]], sidx[bounds[d]: bounds[d + 1]])
                 for d in range(ctx.size) if send_counts[d] > 0}
        offs = np.concatenate(([0], np.cumsum(recv_counts)))         # ghost offset by source
        self._plan = {"sends": sends, "recv_counts": recv_counts, "offs": offs,
                      "n_ghost": int(offs[-1]), "n_owned": p.n_owned, "p": id(p)}
        p.set_ghost_count(int(offs[-1]))
        self._start(p, fields, "build", t0).wait()

    def refresh(self, p, fields):
        """Resend ``fields`` to the ghosts of the last ``build`` (same rows, same order)."""
        t0 = time.perf_counter()
        pl = self._plan
        if pl is None or pl["p"] != id(p) or pl["n_owned"] != p.n_owned \
                or p.n_ghost != pl["n_ghost"]:
            raise RuntimeError("Halo.refresh: owned set or ghosts changed since "
                               "build(); call build() again (e.g. after migrate)")
        self._start(p, fields, "refresh", t0).wait()

    def _start(self, p, fields, phase, t0):
        fields = list(dict.fromkeys(["x", *fields] if phase == "build" else fields))
        ctx, pl = self.ctx, self._plan
        row_b = transfer.row_nbytes(p, fields)
        recvs, unpack = [], []
        for src in range(ctx.size):
            cnt = int(pl["recv_counts"][src])
            if cnt == 0 or src == ctx.rank:
                continue
            buf = self._rbuf[src] = transfer.grow(self._rbuf.get(src), cnt * row_b)
            recvs.append((src, buf[: cnt * row_b]))
            unpack.append((int(pl["offs"][src]), cnt, buf))
        sends, nbytes = [], 0
        for d, (rows, sidx) in pl["sends"].items():
            data = [self._gather(p, f, rows, sidx) for f in fields]
            if d == ctx.rank:                                      # own periodic images
                off = int(pl["offs"][d])
                for f, a in zip(fields, data):
                    p.ghosts(f)[off: off + len(rows)] = a
                continue
            buf = self._sbuf[d] = transfer.grow(self._sbuf.get(d), len(rows) * row_b)
            nb = transfer.pack_into(buf, data)
            sends.append((d, buf[:nb]))
            nbytes += nb
        reqs = transfer.post(ctx.comm, sends, recvs, TAG_HALO)
        return _Pending(self, p, fields, reqs, unpack, phase, t0, nbytes)

    def _gather(self, p, f, rows, sidx):
        a = p.owned(f)[rows]
        if f == "x":
            a += self.shifts[sidx]                                 # image positions
        return a

    # -- migration -------------------------------------------------------------
    def migrate(self, p):
        """Wrap, send owned particles outside this rank's box to their owners.

        All fields travel, ids kept; ghosts are dropped (build again).
        Returns (n_sent, n_received) on this rank.
        """
        t0 = time.perf_counter()
        n_sent, n_recv, nbytes = _migrate(self.ctx, self.domain, self.decomp, p)
        self._plan = None
        self._count("migrate", nbytes, time.perf_counter() - t0)
        return n_sent, n_recv
