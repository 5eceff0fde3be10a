"""Point-to-point transfer of packed particle rows (numpy byte buffers, no pickling).

A message to one rank holds, for each field in a fixed order, the selected
rows of that field as one contiguous block; the receiver knows the fields and
the row count, so it can unpack without any header. Row counts go first:
``start_neighbour_counts`` (one int64 message to and from each plan neighbour, the
per-step path) or ``alltoall_counts`` (every rank, after new boxes).
"""
from __future__ import annotations

import math

import numpy as np
from mpi4py import MPI


def alltoall_counts(comm, send_counts):
    """Row counts each rank will receive from each other rank, [size] int64."""
    send = np.ascontiguousarray(send_counts, dtype=np.int64)
    recv = np.empty_like(send)
    comm.Alltoall(send, recv)
    return recv


def start_neighbour_counts(comm, send_ranks, send_counts, recv_ranks, tag):
    """Row counts from each of ``recv_ranks`` [r] int64, sending send_counts[k] to
    send_ranks[k] (zeros too: the receiver waits for one message from each), posted, not
    waited for: (recv, requests). The first len(recv_ranks) requests are the receives;
    ``recv`` is valid once they completed."""
    send = np.ascontiguousarray(send_counts, dtype=np.int64).reshape(-1)
    recv = np.zeros(len(recv_ranks), dtype=np.int64)
    reqs = [comm.Irecv([recv[k: k + 1], MPI.INT64_T], source=int(src), tag=tag)
            for k, src in enumerate(recv_ranks)]
    reqs += [comm.Isend([send[k: k + 1], MPI.INT64_T], dest=int(dst), tag=tag)
             for k, dst in enumerate(send_ranks)]
    return recv, reqs


def row_nbytes(p, fields):
    """Bytes per particle row for ``fields`` of Particles ``p``."""
    total = 0
    for f in fields:
        b = p.buffer(f)
        total += b.itemsize * math.prod(b.shape[1:])
    return total


def grow(buf, nbytes):
    """A uint8 buffer of at least nbytes, reusing ``buf`` when it is big enough."""
    if buf is None or buf.size < nbytes:
        return np.empty(max(nbytes, 2 * (0 if buf is None else buf.size)), dtype=np.uint8)
    return buf


def pack_into(buf, arrays):
    """Write arrays (each [rows, ...]) back to back into uint8 buf; return bytes used."""
    off = 0
    for a in arrays:
        b = np.ascontiguousarray(a).reshape(-1).view(np.uint8)
        buf[off: off + b.size] = b
        off += b.size
    return off


def unpack_into(buf, targets):
    """Fill target arrays (each [rows, ...], in pack order) from uint8 buf."""
    off = 0
    for t in targets:
        nb = t.dtype.itemsize * t.size
        t[...] = buf[off: off + nb].view(t.dtype).reshape(t.shape)
        off += nb
    return off


def post(comm, sends, recvs, tag):
    """Irecv every (src, buf) in recvs and Isend every (dest, buf) in sends."""
    reqs = [comm.Irecv([b, MPI.BYTE], source=src, tag=tag) for src, b in recvs]
    reqs += [comm.Isend([b, MPI.BYTE], dest=dst, tag=tag) for dst, b in sends]
    return reqs


def waitall(reqs):
    MPI.Request.Waitall(reqs)
