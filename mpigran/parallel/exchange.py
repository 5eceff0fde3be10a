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

Neighbour-only (docs/parallel.md "Neighbour-only exchange"): a
``NeighbourPlan`` made from the boxes (no communication) when they change or
a build asks for a larger radius than it covers lists the (rank, shift)
pairs to test and the ranks to talk to; builds exchange row counts with
those ranks only (one int64 message each way), and the per-step ``migrate``
too. Nothing per step scales with the rank count. ``counters`` holds the
exact messages, bytes and rows per phase.

Per-step overhead (issue 19 item 5): a build posts its row counts and its data
together (one round of messages, not two); each field list gets a ``_Route`` per
build (typed views of the message buffers and ghost rows), reused by the later
refreshes of the step, so a refresh is one ``take`` per field and destination.
"""
from __future__ import annotations

import math
import time

import numpy as np

from . import transfer
from .haloplan import NeighbourPlan, halo_send_pairs, periodic_shifts
from .migration import migrate as _migrate

TAG_HALO = 7101
TAG_HALO_COUNTS = 7102
PLAN_MARGIN = 1.25        # plan radius / halo radius: covers the pair-list skin (<= h/2 of 2h)
COUNTER_KEYS = ("calls", "bytes", "last_bytes", "seconds", "messages", "last_messages",
                "recv_messages", "rows", "last_rows", "collectives")


class _Route:
    """How one field list travels to the ghosts of the current build (made once per build
    and field list, then reused: the σ refresh runs four times a step, the wall v twice).

    A message holds each field's rows as one block, fields by decreasing item size so
    every block is aligned for its dtype; sends gather straight into typed views of the
    message buffer (``np.take``), receives copy typed views into the ghost rows.
    ``bufs`` are the particle buffers it was made for (a reallocation makes it stale).
    """

    __slots__ = ("bufs", "own", "sends", "recvs", "nbytes")

    def __init__(self, bufs, own, sends, recvs, nbytes):
        self.bufs, self.own, self.sends, self.recvs, self.nbytes = bufs, own, sends, recvs, nbytes


def _fill(parts):
    """Gather owned rows into their targets: parts [(owned view, rows, out, shift or None)]
    (the owned view, not the whole buffer: its extent does not overlap the ghost rows, so
    np.take writes ``out`` directly instead of through a temporary)."""
    for src, rows, out, shift in parts:
        src.take(rows, axis=0, out=out, mode="clip")          # rows are valid: no bounds pass
        if shift is not None:
            out += shift                                       # image positions


class _Pending:
    """An in-flight halo transfer; ``wait()`` completes it and fills ghosts."""

    def __init__(self, halo, p, route, reqs, phase, t0):
        self.halo, self.p, self.route, self.reqs = halo, p, route, reqs
        self.phase, self.t0, self.done = phase, t0, False

    def wait(self):
        if self.done:
            return
        self.halo._finish(self.p, self.route, self.reqs, self.phase, self.t0)
        self.done = True


class Halo:
    """Ghost layer of width ``radius`` around this rank's box (see module doc).

    ``build``, ``refresh`` and ``migrate`` are collective: every rank calls them
    in the same order with the same radius (the plan each rank derives must be
    the same function of the boxes on all of them).
    """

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
        self._nb = None               # NeighbourPlan of the current boxes
        self.n_plans = 0              # neighbour plans made (for tests)
        self._sbuf, self._rbuf = {}, {}   # message buffers per peer, reused
        self._routes = {}             # field list -> _Route of the current build
        self._orders = {}             # field list -> message layout (_order), per particle set
        self._max_radius = None
        self.reset_counters()

    # -- counters (for scripts/bench) ---------------------------------------
    def reset_counters(self):
        """Zero ``counters[phase]`` (build/refresh/migrate): calls, bytes (sent to other
        ranks), seconds, messages (sent), recv_messages, rows (ghost rows filled by
        build/refresh, incl. own images; particles received by migrate), collectives
        (Alltoalls: general migrations); last_* the latest call's value."""
        z = {k: 0.0 if k == "seconds" else 0 for k in COUNTER_KEYS}
        self.counters = {k: dict(z) for k in ("build", "refresh", "migrate")}

    def _count(self, phase, nbytes, seconds, msgs=0, recv_msgs=0, rows=0, collectives=0):
        c = self.counters[phase]
        c["calls"] += 1
        c["bytes"] += int(nbytes)
        c["last_bytes"] = int(nbytes)
        c["seconds"] += seconds
        c["messages"] += int(msgs)
        c["last_messages"] = int(msgs)
        c["recv_messages"] += int(recv_msgs)
        c["rows"] += int(rows)
        c["last_rows"] = int(rows)
        c["collectives"] += int(collectives)

    @property
    def n_ghost(self):
        return 0 if self._plan is None else int(self._plan["n_ghost"])

    # -- neighbour plan --------------------------------------------------------
    def neighbours(self, radius=None):
        """The NeighbourPlan for the current boxes covering ``radius`` (default: the
        construction radius); made anew when the boxes array changed (new object:
        RCB.compute, a restart) or the radius exceeds the plan's. No communication."""
        radius = self.radius if radius is None else float(radius)
        nb = self._nb
        if nb is None or nb.boxes is not self.decomp.boxes or radius > nb.radius:
            self._nb = nb = NeighbourPlan(self.decomp.boxes, self.shifts, self.zero_shift,
                                          self.ctx.rank, PLAN_MARGIN * max(radius, self.radius))
            self._box_lo = np.ascontiguousarray(nb.boxes[:, 0])     # the build's kernel arguments
            self._box_hi = np.ascontiguousarray(nb.boxes[:, 1])
            self.n_plans += 1
        return nb

    def _plan_current(self):
        return self._nb is not None and self._nb.boxes is self.decomp.boxes

    # -- build / refresh -----------------------------------------------------
    def max_radius(self):
        """Largest ghost radius the periodic box allows (half the shortest periodic length)."""
        if self._max_radius is None:
            per = [self.domain.length[a] for a in range(self.domain.dim) if self.domain.periodic[a]]
            self._max_radius = 0.5 * min(per) if per else float("inf")
        return self._max_radius

    def build(self, p, fields, radius=None):
        """Find ghosts of p's owned rows and fill ghost rows of ``fields`` (+ x).

        ``radius`` (m) defaults to the construction radius; a larger one (the
        pair-list skin) must not exceed ``max_radius()``.

        The row counts and the data go out together (the data does not depend on what
        this rank receives), so a build costs one round of messages, not two: the
        counts are waited for, then the data receives are posted with known sizes.
        """
        t0 = time.perf_counter()
        radius = self.radius if radius is None else float(radius)
        if radius > self.max_radius():
            raise ValueError(f"Halo.build: radius {radius:g} m exceeds half the periodic length "
                             f"({self.max_radius():g} m)")
        ctx, me = self.ctx, self.ctx.rank
        nb = self.neighbours(radius)
        x = np.ascontiguousarray(p.owned("x"))                      # [particle, dim]
        dest, sidx, rows, out2 = halo_send_pairs(
            x, self._box_lo, self._box_hi, self.shifts, nb.pair_rank, nb.pair_shift, me, radius)
        if out2 > 0.0:
            out = float(np.sqrt(out2))
            if radius + out > nb.radius * (1.0 - 1e-9):
                self._outside_error(p, x, radius, out, nb)
        # rows per destination (dest is sorted): the other ranks of the plan, and me
        ranks = nb.ranks_and_me
        lo_i = np.searchsorted(dest, ranks, "left")
        hi_i = np.searchsorted(dest, ranks, "right")
        sends = {int(d): (rows[a:b], sidx[a:b]) for d, a, b in zip(ranks, lo_i, hi_i) if b > a}
        sends = dict(sorted(sends.items()))
        self._plan = {"sends": sends, "n_owned": p.n_owned, "p": id(p), "sources": [], "n_ghost": 0}
        self._routes = {}
        fields = tuple(dict.fromkeys(["x", *fields]))
        order = self._order(p, fields)
        # counts to and from the plan neighbours (zeros too), then this build's data
        comm = ctx.comm
        counts = (hi_i - lo_i)[:-1]
        recv_counts, reqs = transfer.start_neighbour_counts(comm, nb.send_ranks, counts,
                                                            nb.recv_ranks, TAG_HALO_COUNTS)
        sends_data, nbytes = self._send_parts(p, order)
        for d, msg, parts in sends_data:
            _fill(parts)
        reqs += transfer.post(comm, [(d, msg) for d, msg, _ in sends_data], (), TAG_HALO)
        transfer.waitall(reqs[: len(nb.recv_ranks)])               # the counts have arrived
        # ghost offsets by source rank (rank order; own images at my place)
        srcs = nb.ranks_and_me_sorted
        cnts = np.empty(len(srcs), dtype=np.int64)
        cnts[nb.me_pos] = hi_i[-1] - lo_i[-1]
        cnts[nb.others_pos] = recv_counts
        offs = np.concatenate(([0], np.cumsum(cnts)))
        sources = [(int(s_), int(o), int(c)) for s_, o, c in zip(srcs, offs[:-1], cnts) if c > 0]
        self._plan.update(sources=sources, n_ghost=int(offs[-1]))
        p.set_ghost_count(int(offs[-1]))
        recvs = self._recv_parts(p, order)
        reqs += transfer.post(comm, (), [(src, msg) for src, msg, _ in recvs], TAG_HALO)
        _fill(self._own_parts(p, order))
        route = _Route(None, (), sends_data, recvs, nbytes)
        self._finish(p, route, reqs, "build", t0,
                     (len(nb.send_ranks), len(nb.recv_ranks)))

    def _outside_error(self, p, x, radius, out, nb):
        box = self.decomp.boxes[self.ctx.rank]
        g = np.maximum(np.maximum(box[0] - x, 0.0), x - box[1])
        i = int(np.argmax(np.where(np.isnan(g), np.inf, g * g).sum(axis=1)))
        raise ValueError(
            f"Halo.build: particle id {int(p.owned('id')[i])} at {x[i]} is {out:.3g} m "
            f"outside rank {self.ctx.rank}'s box; radius {radius:g} m + that exceeds the "
            f"neighbour plan's {nb.radius:g} m (migrate before building)")

    def refresh(self, p, fields):
        """Resend ``fields`` to the ghosts of the last ``build`` (same rows, same order)."""
        t0 = time.perf_counter()
        route = self._route(p, fields, "refresh")
        self._finish(p, route, self._post(p, route), "refresh", t0)

    def start_refresh(self, p, fields, _name="start_refresh"):
        """Post a refresh of ``fields``; the handle's ``wait()`` (= ``finish_refresh``)
        completes it and fills the ghosts, so interior work can go in between. One
        transfer at a time: a field list's message buffers are reused by its next one."""
        t0 = time.perf_counter()
        route = self._route(p, fields, _name)
        return _Pending(self, p, route, self._post(p, route), "refresh", t0)

    @staticmethod
    def finish_refresh(handle):
        handle.wait()

    # -- transfers: field lists -> message parts ----------------------------------
    def _route(self, p, fields, name):
        """The cached _Route of ``fields`` for the current ghosts (made on first use)."""
        pl = self._plan
        if pl is None or pl["p"] != id(p) or pl["n_owned"] != p.n_owned \
                or p.n_ghost != pl["n_ghost"]:
            raise RuntimeError(f"Halo.{name}: owned set or ghosts changed since "
                               "build(); call build() again (e.g. after migrate)")
        key = tuple(fields)
        route = self._routes.get(key)
        if route is not None:
            for f, b in route.bufs:
                if p.buffer(f) is not b:                       # a buffer was reallocated
                    route = None
                    break
        if route is None:
            order = self._order(p, key)
            sends, nbytes = self._send_parts(p, order)
            route = _Route(tuple((f, p.buffer(f)) for f in key), self._own_parts(p, order),
                           sends, self._recv_parts(p, order), nbytes)
            self._routes[key] = route
        return route

    def _order(self, p, fields):
        """[(field, dtype, row shape, bytes per row)] in message order (decreasing item
        size: each block starts aligned for its dtype, no padding)."""
        key = (id(p), fields)
        out = self._orders.get(key)
        if out is not None:
            return out
        out = self._orders[key] = []
        for f in fields:
            b = p.buffer(f)
            out.append((f, b.dtype, b.shape[1:], b.itemsize * math.prod(b.shape[1:])))
        out.sort(key=lambda e: -e[1].itemsize)                # stable: the callers' order otherwise
        return out

    @staticmethod
    def _views(msg, order, k):
        """Typed [k, ...] views of each field's block in the uint8 message ``msg``."""
        views, off = [], 0
        for f, dt, shape, rb in order:
            nbytes = k * rb
            views.append(msg[off: off + nbytes].view(dt).reshape((k, *shape)))
            off += nbytes
        return views

    def _shift_rows(self, d):
        """[rows, dim] image shifts of the rows sent to ``d`` (made once per build)."""
        pl = self._plan
        sr = pl.setdefault("shift_rows", {})
        if d not in sr:
            sr[d] = self.shifts[pl["sends"][d][1]]
        return sr[d]

    def _send_parts(self, p, order):
        """[(dest, message, parts)] for the other ranks, and the bytes sent."""
        me, out, nbytes = self.ctx.rank, [], 0
        row_b = sum(e[3] for e in order)
        for d, (rows, _) in self._plan["sends"].items():
            if d == me:
                continue
            k = len(rows)
            buf = self._sbuf[d] = transfer.grow(self._sbuf.get(d), k * row_b)
            msg = buf[: k * row_b]
            parts = [(p.owned(f), rows, v, self._shift_rows(d) if f == "x" else None)
                     for (f, *_), v in zip(order, self._views(msg, order, k))]
            out.append((d, msg, parts))
            nbytes += k * row_b
        return out, nbytes

    def _own_parts(self, p, order):
        """Own periodic images: owned rows straight into this rank's ghost rows."""
        me, pl = self.ctx.rank, self._plan
        if me not in pl["sends"]:
            return ()
        rows = pl["sends"][me][0]
        off = p.n_owned + next(o for s_, o, c in pl["sources"] if s_ == me)
        return [(p.owned(f), rows, p.buffer(f)[off: off + len(rows)],
                 self._shift_rows(me) if f == "x" else None) for f, *_ in order]

    def _recv_parts(self, p, order):
        """[(source, message, [(typed view, ghost rows)])] for the other ranks."""
        me, n, out = self.ctx.rank, p.n_owned, []
        row_b = sum(e[3] for e in order)
        for src, off, cnt in self._plan["sources"]:
            if src == me:
                continue
            buf = self._rbuf[src] = transfer.grow(self._rbuf.get(src), cnt * row_b)
            msg = buf[: cnt * row_b]
            ghosts = [p.buffer(f)[n + off: n + off + cnt] for f, *_ in order]
            out.append((src, msg, list(zip(self._views(msg, order, cnt), ghosts))))
        return out

    def _post(self, p, route):
        comm = self.ctx.comm
        reqs = transfer.post(comm, (), [(src, msg) for src, msg, _ in route.recvs], TAG_HALO)
        for d, msg, parts in route.sends:
            _fill(parts)
        reqs += transfer.post(comm, [(d, msg) for d, msg, _ in route.sends], (), TAG_HALO)
        _fill(route.own)
        return reqs

    def _finish(self, p, route, reqs, phase, t0, count_msgs=(0, 0)):
        transfer.waitall(reqs)
        for _, _, parts in route.recvs:                   # remote sources, in rank order
            for v, ghost in parts:
                ghost[...] = v
        self._count(phase, route.nbytes, time.perf_counter() - t0,
                    count_msgs[0] + len(route.sends), count_msgs[1] + len(route.recvs),
                    p.n_ghost)

    # -- migration -------------------------------------------------------------
    def migrate(self, p, anywhere=False):
        """Wrap, send owned particles outside this rank's box to their owners.

        All fields travel, ids kept; ghosts are dropped (build again).
        Per step (the boxes unchanged since the last call): neighbour ranks
        only. The first call after new boxes, or ``anywhere=True`` (particles
        moved by more than the halo radius: an event; same value on every
        rank), takes the general path (all ranks, one Alltoall of counts).
        Returns (n_sent, n_received) on this rank.
        """
        t0 = time.perf_counter()
        general = anywhere or not self._plan_current()
        st = _migrate(self.ctx, self.domain, self.decomp, p,
                      None if general else self._nb)
        self._plan = None
        if general:
            self.neighbours()         # the plan of these boxes, for the steps that follow
        self._count("migrate", st["bytes"], time.perf_counter() - t0, st["messages"],
                    st["recv_messages"], st["received"], st["collectives"])
        return st["sent"], st["received"]
