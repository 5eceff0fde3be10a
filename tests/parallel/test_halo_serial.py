"""One rank (COMM_SELF): the rank is its own periodic neighbour; plan vs brute force."""
import numpy as np
import pytest

from mpigran.domain import Domain
from mpigran.particles import Particles
from mpigran.parallel.context import ParallelContext
from mpigran.parallel.decomposition import RCB, rcb_boxes
from mpigran.parallel.exchange import Halo
from mpigran.parallel.haloplan import halo_send_plan, periodic_shifts


def _brute(x, lo, hi, shifts, zero, me, radius):
    out = []
    for d in range(len(lo)):
        for s, sv in enumerate(shifts):
            if d == me and s == zero:
                continue
            y = x + sv
            g = np.maximum(np.maximum(lo[d] - y, 0), y - hi[d])
            g = np.where(np.isfinite(g), g, 0)
            out += [(d, s, i) for i in np.flatnonzero((g * g).sum(1) <= radius ** 2)]
    return out


def test_plan_matches_brute_force_sorted():
    dom = Domain([0, 0], [1, 1], (True, True))
    rng = np.random.default_rng(2)
    x = rng.random((300, 2))
    r = RCB(dom, 3)
    r.boxes = rcb_boxes(x, np.arange(300), None, 3, dom)
    shifts, zero = periodic_shifts(dom)
    for me in range(3):
        mine = x[r.owner_of(x) == me]
        d, s, i = halo_send_plan(mine, r.boxes[:, 0].copy(), r.boxes[:, 1].copy(),
                                 shifts, zero, me, 0.15)
        assert list(zip(d, s, i)) == _brute(mine, r.boxes[:, 0], r.boxes[:, 1], shifts,
                                            zero, me, 0.15)


def test_single_rank_periodic_images_and_refresh():
    ctx = ParallelContext.self_()
    dom = Domain([0, 0], [1, 2], (True, False))
    p = Particles(2, ["v"])
    x = np.array([[0.02, 0.5], [0.5, 0.5], [0.97, 1.9], [1.0, 1.0]])   # x == hi wraps
    p.append_owned({"id": np.arange(4), "x": x, "v": np.arange(8.0).reshape(4, 2)})
    halo = Halo(ctx, dom, RCB(dom, 1).compute(ctx, x, np.arange(4)), 0.1)
    assert halo.migrate(p) == (0, 0)
    assert p.owned("x")[3, 0] == 0.0
    halo.build(p, ["v", "id"])
    # images: id 0 at x + 1, id 2 at x - 1, id 3 (now at x = 0) at x + 1; order by shift
    assert list(p.ghosts("id")) == [2, 0, 3]
    assert np.allclose(p.ghosts("x")[:, 0], [0.97 - 1.0, 1.02, 1.0])
    p.owned("v")[:] = -1.0
    halo.refresh(p, ["v"])
    assert np.all(p.ghosts("v") == -1.0)
    assert halo.counters["build"]["calls"] == 1 and halo.counters["refresh"]["calls"] == 1
    p.keep_owned(np.ones(4, bool))
    with pytest.raises(RuntimeError):
        halo.refresh(p, ["v"])


def test_periodic_length_must_hold_two_radii():
    ctx = ParallelContext.self_()
    dom = Domain([0, 0], [0.15, 1], (True, False))
    with pytest.raises(ValueError, match="shorter than 2 x halo radius"):
        Halo(ctx, dom, RCB(dom, 1), 0.1)
