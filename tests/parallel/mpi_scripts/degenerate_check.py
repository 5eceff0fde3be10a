"""Degenerate layouts: empty ranks, one particle, one rank holding all, points on faces."""
import numpy as np

import common
from mpigran.domain import Domain
from mpigran.parallel.context import ParallelContext
from mpigran.parallel.decomposition import RCB
from mpigran.parallel.errors import run_guarded
from mpigran.parallel.exchange import Halo
from mpigran.parallel.reductions import Reducer, gather_by_id


def roundtrip(ctx, dom, rcb, x_all, radius, mine=None):
    """Distribute, migrate, check owners and count, build halo, check ghosts."""
    red = Reducer(ctx)
    n = len(x_all)
    p = common.make_particles(ctx, x_all, mine=mine)
    halo = Halo(ctx, dom, rcb, radius)
    halo.migrate(p)
    box = rcb.box(ctx.rank)
    x = p.owned("x")
    assert np.all((x >= box[0]) & (x < box[1])), "particle outside its owner's box"
    assert red.global_count(p.n_owned) == n
    g = gather_by_id(ctx, p.owned("id"), p.owned("x"))
    if ctx.rank == 0:
        assert np.array_equal(g[0], np.arange(n)), "ids lost or duplicated"
    halo.build(p, ["v", "rho", "sigma_h", "id"])
    common.check_halo(ctx, dom, rcb, halo, p, radius)
    return p, g


def main():
    ctx = ParallelContext.world()
    red = Reducer(ctx)
    dom = Domain([0.0, 0.0], [1.0, 1.0], (True, False))
    rng = np.random.default_rng(3)
    uniform = rng.random((200, 2))
    rcb_u = RCB(dom, ctx.size).compute(ctx, uniform[ctx.rank::ctx.size],
                                       np.arange(200)[ctx.rank::ctx.size])

    # 1. all particles in one corner of a decomposition made for a uniform cloud:
    #    some ranks own nothing (empty ranks), one may hold them all.
    corner = 0.2 * rng.random((150, 2))
    p, _ = roundtrip(ctx, dom, rcb_u, corner, 0.1)
    n_empty = red.sum(int(p.n_owned == 0))
    if ctx.size > 2:
        assert n_empty >= 1, "expected an empty rank"

    # 2. one rank holds every particle (all start on rank 0 and stay there).
    own0 = rcb_u.box(0)
    inside = np.clip(uniform, np.maximum(own0[0], 0) + 0.01, np.minimum(own0[1], 1) - 0.01)
    mine = np.arange(200) if ctx.rank == 0 else np.zeros(0, dtype=np.int64)
    p, _ = roundtrip(ctx, dom, rcb_u, inside, 0.05, mine=mine)
    assert (p.n_owned == 200) == (ctx.rank == 0)

    # 3. one particle in total, near a periodic face (own periodic image on 1 rank).
    one = np.array([[0.999, 0.5]])
    rcb1 = RCB(dom, ctx.size).compute(ctx, one if ctx.rank == 0 else np.zeros((0, 2)),
                                      np.arange(1) if ctx.rank == 0 else np.zeros(0, np.int64))
    p, _ = roundtrip(ctx, dom, rcb1, one, 0.1, mine=np.arange(1) if ctx.rank == 0 else [])
    assert red.global_count(p.n_ghost) >= 1, "the single particle must see its image"

    # 4. exactly on rank cuts and on periodic faces: x == lo, x == hi - tiny, x == hi.
    cuts = sorted({float(c) for c in rcb_u.boxes[:, :, 0].ravel() if 0.0 < c < 1.0}
                  | {float(c) for c in rcb_u.boxes[:, :, 1].ravel() if np.isfinite(c)})
    zc = [float(c) for c in rcb_u.boxes[:, :, 1].ravel() if np.isfinite(c)]
    edge = [[c, 0.3] for c in cuts] + [[0.4, c] for c in zc]
    edge += [[0.0, 0.1], [np.nextafter(1.0, 0.0), 0.2], [1.0, 0.7], [0.5, 0.5]]
    edge = np.array(edge)
    p, g = roundtrip(ctx, dom, rcb_u, edge, 0.1)
    owners = rcb_u.owner_of(dom.wrap(edge.copy()))
    assert np.all(owners >= 0)
    assert np.all(rcb_u.owner_of(edge[:len(cuts)]) == rcb_u.owner_of(edge[:len(cuts)] + [1e-15, 0]))
    if ctx.rank == 0:
        assert g[1][-2, 0] == 0.0, "x == hi must wrap to lo"
    if ctx.rank == 0:
        print(f"OK empty_ranks={n_empty}", flush=True)


if __name__ == "__main__":
    run_guarded(ParallelContext.world(), main)
