"""RCB from a distributed cloud: writes boxes for parts 1..5 to OUT.npz (rank 0).

argv: OUT LAYOUT. LAYOUT 'mod' gives rank r the ids with id % size == r,
'block' gives contiguous reversed blocks: the same set, distributed differently.
Also asserts balance (equal weights: leaf counts differ by <= 1).
"""
import sys

import numpy as np

import common  # noqa: F401  (sys.path)
from mpigran.domain import Domain
from mpigran.parallel.context import ParallelContext
from mpigran.parallel.decomposition import RCB
from mpigran.parallel.errors import run_guarded
from mpigran.parallel.reductions import gatherv_rows

N = 1001


def cloud():
    rng = np.random.default_rng(11)
    x = rng.random((N, 2)) * [2.0, 1.0]
    x[::10, 1] = 0.5                                    # many exact coordinate ties
    w = 1.0 + (np.arange(N) % 7)
    return x, w


def main(out, layout):
    ctx = ParallelContext.world()
    x, w = cloud()
    ids = np.arange(N)
    if layout == "mod":
        mine = ids[ids % ctx.size == ctx.rank]
    else:
        mine = np.array_split(ids[::-1], ctx.size)[ctx.size - 1 - ctx.rank]
    dom = Domain([0.0, 0.0], [2.0, 1.0], (True, False))
    res = {}
    for parts in range(1, 6):
        for weighted in (False, True):
            rcb = RCB(dom, parts).compute(ctx, x[mine], ids[mine],
                                          w[mine] if weighted else None)
            res[f"boxes_{parts}_{int(weighted)}"] = rcb.boxes
            own = rcb.owner_of(x)
            assert np.all(own >= 0)
            if not weighted:
                cnt = np.bincount(own, minlength=parts)
                assert cnt.max() - cnt.min() <= 1, f"parts={parts}: counts {cnt}"
            else:
                load = np.bincount(own, weights=w, minlength=parts)
                depth = int(np.ceil(np.log2(parts))) if parts > 1 else 0
                assert load.max() - load.min() <= 2 * depth * w.max(), f"loads {load}"
            rt = RCB.from_dict(rcb.to_dict())
            assert np.array_equal(rt.boxes, rcb.boxes)
    if ctx.size > 1:                                    # imbalance of a skewed load
        imb = RCB.imbalance(ctx, 2.0 if ctx.rank == 0 else 1.0)
        assert abs(imb - (2.0 / ((ctx.size + 1) / ctx.size) - 1.0)) < 1e-12
    got = gatherv_rows(ctx, x[mine])
    if ctx.rank == 0:
        assert len(got) == N
        np.savez(out, **res)
        print("OK", flush=True)


if __name__ == "__main__":
    run_guarded(ParallelContext.world(), main, sys.argv[1], sys.argv[2])
