"""The one object through which mpigran talks MPI (design property 2, docs/architecture.md).

Physics and materials never import mpi4py; they get plain arrays. Everything
that communicates (decomposition, halo, reductions, io) takes a
``ParallelContext`` explicitly; there is no global communicator.
"""
from __future__ import annotations

from mpi4py import MPI


class ParallelContext:
    """A communicator with its rank and size."""

    def __init__(self, comm):
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()

    @classmethod
    def world(cls) -> "ParallelContext":
        return cls(MPI.COMM_WORLD)

    @classmethod
    def self_(cls) -> "ParallelContext":
        """One-rank context (COMM_SELF) for serial unit tests and tools."""
        return cls(MPI.COMM_SELF)

    def barrier(self):
        self.comm.Barrier()

    def __repr__(self):
        return f"ParallelContext(rank={self.rank}, size={self.size})"
