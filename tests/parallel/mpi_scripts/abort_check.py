"""Rank 1 raises while rank 0 waits in a collective: the job must abort, not hang."""
import common  # noqa: F401  (sys.path)
from mpigran.parallel.context import ParallelContext
from mpigran.parallel.errors import run_guarded


def main(ctx):
    if ctx.rank == 1:
        raise RuntimeError("deliberate failure on rank one")
    ctx.comm.Barrier()                                  # would wait forever unguarded
    print("rank 0 passed the barrier: abort did not happen", flush=True)


if __name__ == "__main__":
    ctx = ParallelContext.world()
    run_guarded(ctx, main, ctx)
