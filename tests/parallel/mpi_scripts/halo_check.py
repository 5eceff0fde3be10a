"""Halo ghost sets vs brute force: random clouds, 2-D/3-D, periodic in one / all axes."""
import numpy as np

import common
from mpigran.domain import Domain
from mpigran.parallel.context import ParallelContext
from mpigran.parallel.decomposition import RCB
from mpigran.parallel.errors import run_guarded
from mpigran.parallel.exchange import Halo
from mpigran.parallel.reductions import Reducer

CASES = [  # (dim, periodic, n, radius)
    (2, (True, False), 400, 0.12),
    (2, (True, True), 400, 0.2),
    (2, (False, False), 300, 0.1),
    (3, (True, False, False), 500, 0.15),
    (3, (True, True, True), 500, 0.25),
]


def main():
    ctx = ParallelContext.world()
    red = Reducer(ctx)
    for c, (dim, per, n, radius) in enumerate(CASES):
        dom = Domain(np.zeros(dim), np.array([1.0, 0.8, 1.2][:dim]), per)
        rng = np.random.default_rng(100 + c)
        x = dom.lo + rng.random((n, dim)) * dom.length        # same cloud on every rank
        p = common.make_particles(ctx, x)
        rcb = RCB(dom, ctx.size).compute(ctx, p.owned("x"), p.owned("id"))
        halo = Halo(ctx, dom, rcb, radius)
        halo.migrate(p)
        assert red.global_count(p.n_owned) == n
        halo.build(p, ["v", "rho", "sigma_h", "id"])
        ng = common.check_halo(ctx, dom, rcb, halo, p, radius)
        total = red.sum(ng)
        assert total > 0 or (ctx.size == 1 and not any(per))
        if ctx.size > 1:
            assert red.sum(halo.counters["build"]["bytes"]) > 0
        if ctx.rank == 0:
            print(f"case {c}: dim={dim} periodic={per} ghosts={total}", flush=True)
    if ctx.rank == 0:
        print("OK", flush=True)


if __name__ == "__main__":
    run_guarded(ParallelContext.world(), main)
