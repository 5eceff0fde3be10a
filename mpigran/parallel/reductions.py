"""Global reductions and gathers (step recipe, docs/method/time_stepping.md §5: Δt = global_min(...)).

Sums use MPI_Allreduce: the result is the same on every rank, but its last
bits may depend on the rank count (the order of the partial sums). Where a
bit-reproducible answer is needed (rank-invariance tests, checksums), use
``gather_by_id`` and reduce the id-ordered arrays on rank 0.
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI


def _allreduce(ctx, x, op):
    a = np.asarray(x)
    scalar = a.ndim == 0
    # Reduce in the widest type of its kind so int32/float32 inputs cannot overflow.
    kind = a.dtype.kind
    work = np.array(a, dtype=np.float64 if kind == "f" else np.int64 if kind in "iub"
                    else a.dtype, order="C")       # np.array keeps 0-d shape
    out = np.empty_like(work)
    ctx.comm.Allreduce(work, out, op=op)
    return out[()] if scalar else out


def _iallreduce(ctx, x, op):
    """A posted MPI_Iallreduce of float64 ``x`` (1-D): a handle whose ``wait()`` returns the
    result (the same numbers Allreduce gives)."""
    work = np.array(x, dtype=np.float64, order="C")
    out = np.empty_like(work)
    return _PendingReduce(ctx.comm.Iallreduce(work, out, op=op), work, out)


class _PendingReduce:
    __slots__ = ("req", "work", "out")

    def __init__(self, req, work, out):
        self.req, self.work, self.out = req, work, out     # work: alive until completion

    def wait(self):
        if self.req is not None:
            self.req.Wait()
            self.req = None
        return self.out


class Reducer:
    """min / max / sum over all ranks of scalars or small arrays (elementwise)."""

    def __init__(self, ctx):
        self.ctx = ctx

    def min(self, x):
        return _allreduce(self.ctx, x, MPI.MIN)

    def max(self, x):
        return _allreduce(self.ctx, x, MPI.MAX)

    def start_max(self, x):
        """``max`` of a float64 vector, posted: ``handle.wait()`` gives it. Work (e.g. the
        migration's messages) can go in between; every rank posts its reductions in the same
        order, as for the blocking ones."""
        return _iallreduce(self.ctx, x, MPI.MAX)

    def sum(self, x):
        return _allreduce(self.ctx, x, MPI.SUM)

    def global_count(self, n: int) -> int:
        return int(_allreduce(self.ctx, np.int64(n), MPI.SUM))

    def any(self, flag: bool) -> bool:
        """True on every rank if flag is true on any (e.g. 'someone must stop')."""
        return bool(_allreduce(self.ctx, np.int64(bool(flag)), MPI.MAX))


def diagnostics(ctx, m, v):
    """(kinetic energy, momentum [dim], max |v|) of the owned particles.

    m: [particle] kg, v: [particle, dim] m/s, owned rows only.
    Plain Allreduce of per-rank partials (not bit-identical across rank counts).
    """
    m = np.asarray(m, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    dim = v.shape[1] if v.ndim == 2 else 0
    v2 = np.einsum("ij,ij->i", v, v) if len(m) else np.zeros(0)
    part = np.empty(1 + dim)                       # [KE, p_0 .. p_dim-1]
    part[0] = 0.5 * np.dot(m, v2)
    part[1:] = m @ v if len(m) else 0.0
    tot = np.empty_like(part)
    ctx.comm.Allreduce(part, tot, op=MPI.SUM)
    vmax = np.array(np.sqrt(v2.max()) if len(m) else 0.0)
    gmax = np.empty_like(vmax)
    ctx.comm.Allreduce(vmax, gmax, op=MPI.MAX)
    return float(tot[0]), tot[1:].copy(), float(gmax)


def gatherv_rows(ctx, arr, root=0, all_ranks=False):
    """Concatenate per-rank arrays along axis 0, in rank order.

    arr: [n_local, ...]; trailing shape and dtype must agree on all ranks.
    Returns the [n_global, ...] array on root (on every rank if all_ranks),
    None elsewhere. Uses numpy buffers (Gatherv/Allgatherv), no pickling.
    """
    comm = ctx.comm
    arr = np.ascontiguousarray(arr)
    tail = arr.shape[1:]
    row = int(np.prod(tail, dtype=np.int64))
    counts = np.array(comm.allgather(arr.shape[0]), dtype=np.int64)
    n = int(counts.sum())
    if all_ranks or ctx.rank == root:
        out = np.empty((n, *tail), dtype=arr.dtype)
    else:
        out = None
    send = arr.reshape(-1).view(np.uint8)
    bcounts = counts * row * arr.dtype.itemsize
    displs = np.concatenate(([0], np.cumsum(bcounts)[:-1]))
    recv = None if out is None else [out.reshape(-1).view(np.uint8), bcounts, displs, MPI.BYTE]
    if all_ranks:
        comm.Allgatherv([send, MPI.BYTE], recv)
    else:
        comm.Gatherv([send, MPI.BYTE], recv, root=root)
    return out


def gather_by_id(ctx, ids, *arrays, root=0):
    """Gather owned rows of all ranks to root, sorted by global id.

    ids: [particle] int64; arrays: each [particle, ...] (owned rows).
    Returns (ids_sorted, *arrays_sorted) on root, None elsewhere. Meant for
    rank-invariance tests and diagnostics (O(N) on root).
    """
    g_ids = gatherv_rows(ctx, np.asarray(ids, dtype=np.int64), root)
    g_arr = [gatherv_rows(ctx, a, root) for a in arrays]
    if ctx.rank != root:
        return None
    order = np.argsort(g_ids, kind="stable")
    return (g_ids[order], *[a[order] for a in g_arr])
