"""Random moves across rank boundaries and periodic faces: owner, fields, count, ids."""
import numpy as np

import common
from mpigran.domain import Domain
from mpigran.parallel.context import ParallelContext
from mpigran.parallel.decomposition import RCB
from mpigran.parallel.errors import run_guarded
from mpigran.parallel.exchange import Halo
from mpigran.parallel.reductions import Reducer, gather_by_id, diagnostics


def check_owned(ctx, dom, rcb, p, n, red):
    x = p.owned("x")
    box = rcb.box(ctx.rank)
    assert np.all((x >= box[0]) & (x < box[1])), f"rank {ctx.rank}: particle outside own box"
    for a in range(dom.dim):
        if dom.periodic[a]:
            assert np.all((x[:, a] >= dom.lo[a]) & (x[:, a] < dom.hi[a])), "not wrapped"
    vals = common.field_values(p.owned("id"), dom.dim)
    for f in ("rho", "sigma_h", "m", "kind"):
        assert np.array_equal(p.owned(f), vals[f]), f"field {f} lost in migration"
    assert red.global_count(p.n_owned) == n
    g = gather_by_id(ctx, p.owned("id"), p.owned("x"))
    if ctx.rank == 0:
        assert np.array_equal(g[0], np.arange(n)), "ids not unique / lost"
    return g


def main():
    ctx = ParallelContext.world()
    red = Reducer(ctx)
    for dim, per in ((2, (True, False)), (3, (True, True, False))):
        n = 600
        dom = Domain(np.zeros(dim), np.ones(dim), per)
        rng = np.random.default_rng(7 + dim)
        x = rng.random((n, dim))
        p = common.make_particles(ctx, x)
        rcb = RCB(dom, ctx.size).compute(ctx, p.owned("x"), p.owned("id"))
        halo = Halo(ctx, dom, rcb, 0.1)
        halo.migrate(p)
        check_owned(ctx, dom, rcb, p, n, red)
        e0 = diagnostics(ctx, p.owned("m"), p.owned("v"))
        for step in range(3):
            # random moves (same on every rank: keyed by id), some large
            ids = p.owned("id")
            dx = np.random.default_rng(1000 + step).normal(0.0, 0.15, (n, dim))[ids]
            # every 5th particle: push across the periodic face of axis 0
            face = ids % 5 == 0
            dx[face, 0] = np.where(p.owned("x")[face, 0] < 0.5, -0.6, 0.6)
            xo = p.owned("x")
            xo += dx
            for a in range(dim):                              # keep non-periodic in-box
                if not per[a]:
                    xo[:, a] = np.clip(xo[:, a], 0.0, 1.0 - 1e-12)
            xw = dom.wrap(xo.copy())
            both = (xw[:, 0] != xo[:, 0]) & (rcb.owner_of(xw) != ctx.rank)
            if ctx.size > 1 and step == 0:                    # face + rank crossing at once
                assert red.sum(int(both.sum())) > 0, "no periodic-face + rank crossing"
            want = gather_by_id(ctx, p.owned("id"), p.owned("x"))
            sent, recv = halo.migrate(p)
            assert red.sum(sent) == red.sum(recv)
            if ctx.size > 1 and step == 0:
                assert red.sum(sent) > 0, "test moved nobody across a rank boundary"
            got = check_owned(ctx, dom, rcb, p, n, red)
            if ctx.rank == 0:
                w = want[1].copy()
                dom.wrap(w)
                assert np.allclose(got[1], w, atol=1e-12, rtol=0), "positions changed"
        halo.build(p, ["v", "rho", "sigma_h", "id"])
        common.check_halo(ctx, dom, rcb, halo, p, 0.1)
        e1 = diagnostics(ctx, p.owned("m"), p.owned("v"))
        assert abs(e1[0] - e0[0]) <= 1e-12 * abs(e0[0]) and np.allclose(e1[1], e0[1], rtol=1e-12)
        if ctx.rank == 0:
            print(f"dim={dim}: KE={e0[0]:.6e} moved ok", flush=True)
    if ctx.rank == 0:
        print("OK", flush=True)


if __name__ == "__main__":
    run_guarded(ParallelContext.world(), main)
