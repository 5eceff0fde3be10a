"""Issue 19 item 5 (per-step overhead): the cached and fused paths give what the plain ones give.

One rank (COMM_SELF): cached halo routes against a fresh build, cached particle views
after every kind of change, the one-pass wrap + leaver search against Domain.wrap and
the owner lookup, the fused guard check against the field-by-field one, and the posted
dt reduction against the blocking one.
"""
import numpy as np
import pytest

from mpigran.domain import Domain
from mpigran.guards import _first_problem, check_state
from mpigran.parallel.context import ParallelContext
from mpigran.parallel.decomposition import RCB
from mpigran.parallel.exchange import Halo
from mpigran.parallel.migration import wrap_and_leavers
from mpigran.parallel.reductions import Reducer
from mpigran.particles import GRANULAR, WALL, Particles

FIELDS = ["v", "rho", "m", "kind", "sigma", "L", "sigma_h"]


def _cloud(n=400, seed=3):
    rng = np.random.default_rng(seed)
    dom = Domain([0.0, 0.0], [1.0, 0.5], (True, False))
    p = Particles(2, FIELDS)
    p.append_owned({"id": np.arange(n), "x": rng.random((n, 2)) * [1.0, 0.5],
                    "v": rng.normal(size=(n, 2)), "rho": 1000 + rng.random(n), "m": rng.random(n),
                    "kind": (np.arange(n) % 3 == 0).astype(np.int8),
                    "sigma": rng.normal(size=(n, 6)), "L": rng.normal(size=(n, 3, 3)),
                    "sigma_h": rng.normal(size=(n, 6))})
    ctx = ParallelContext.self_()
    halo = Halo(ctx, dom, RCB(dom, 1).compute(ctx, p.owned("x"), p.owned("id")), 0.1)
    halo.migrate(p)
    return p, halo, rng


def _expected_ghosts(p, f):
    """A ghost row is its owner's row (x shifted by the periodic length)."""
    g = p.owned(f)[np.searchsorted(p.owned("id"), p.ghosts("id"))].copy()
    if f == "x":
        g[:, 0] += np.round((p.ghosts("x")[:, 0] - g[:, 0]) / 1.0)
    return g


def test_cached_routes_refresh_every_field_list_like_a_build():
    p, halo, rng = _cloud()
    halo.build(p, ["v", "rho", "m", "kind", "id"])
    assert p.n_ghost > 0
    for step in range(3):
        for f in FIELDS:
            p.owned(f)[...] = rng.normal(size=p.owned(f).shape) if f != "kind" else step % 2
        for fields in (["sigma"], ["sigma", "L"], ["x", "v", "rho"], ["v"], ["kind", "m", "sigma_h"],
                       ["sigma"]):             # a route made once, then reused
            halo.refresh(p, fields)
            for f in fields:
                assert np.array_equal(p.ghosts(f), _expected_ghosts(p, f)), (step, fields, f)
    # a reallocated particle buffer: the cached routes are made again, still exact
    p.reserve(4 * p.capacity)
    p.owned("sigma")[...] = 7.0
    halo.refresh(p, ["sigma"])
    assert np.all(p.ghosts("sigma") == 7.0)
    # migrate drops the ghosts: a refresh without a new build is refused
    halo.migrate(p)
    with pytest.raises(RuntimeError, match="call build"):
        halo.refresh(p, ["sigma"])


def test_start_refresh_handle_fills_on_wait():
    p, halo, _ = _cloud()
    halo.build(p, ["v", "id"])
    p.owned("v")[...] = 3.5
    h = halo.start_refresh(p, ["v"])
    halo.finish_refresh(h)
    h.wait()                                   # a second wait does nothing
    assert np.all(p.ghosts("v") == 3.5)
    assert halo.counters["refresh"]["calls"] == 1


def test_particle_views_follow_every_change():
    p = Particles(2, ["v"])
    p.append_owned({"id": np.arange(5), "x": np.zeros((5, 2)), "v": np.ones((5, 2))})
    assert p.x.shape == (5, 2) and p.owned("v").shape == (5, 2) and p.ghosts("v").shape == (0, 2)
    p.set_ghost_count(3)
    assert p.x.shape == (8, 2) and p.ghosts("v").shape == (3, 2)
    p.ghosts("v")[...] = 2.0
    assert np.all(p.v[5:] == 2.0)
    p.reserve(10 * p.capacity)                 # new buffers: new views, same rows
    assert p.x.base is p.buffer("x") and np.all(p.v[5:] == 2.0) and p.x.shape == (8, 2)
    p.keep_owned(np.array([True, False, True, True, True]))
    assert p.n_ghost == 0 and p.x.shape == (4, 2) and p.owned("id").tolist() == [0, 2, 3, 4]
    p.append_owned({"id": np.array([9]), "x": np.ones((1, 2))})
    assert p.owned("id").tolist() == [0, 2, 3, 4, 9] and p.v.shape == (5, 2)
    p.add_field("rho")
    assert p.rho.shape == (5,) and p.owned("rho").shape == (5,)
    p.set_ghost_count(2)
    p.clear_ghosts()
    assert p.x.shape == (5, 2) and p.ghosts("x").shape == (0, 2)


def test_wrap_and_leavers_equals_domain_wrap_and_the_box_test():
    rng = np.random.default_rng(5)
    dom = Domain([-0.3, 0.0, 1.0], [0.7, 2.0, 1.5], (True, False, True))
    box_lo = np.array([-0.3, 0.5, 1.0])
    box_hi = np.array([0.2, np.inf, 1.5])
    x = rng.uniform(-2.0, 3.0, (3000, 3))
    x[:10, 0] = 0.7                            # exactly hi: wraps to lo
    x[10:20, 2] = 1.5 + 1e-17
    x[20, 1] = np.nan
    x[21, 0] = np.inf
    with np.errstate(invalid="ignore"):        # inf - inf: NaN, in both
        want = dom.wrap(x.copy())
    inside = np.all((box_lo <= want) & (want < box_hi), axis=1)
    got = x.copy()
    rows = wrap_and_leavers(got, dom.lo, dom.hi, np.array(dom.periodic), box_lo, box_hi)
    assert np.array_equal(got, want, equal_nan=True)
    assert np.array_equal(rows, np.flatnonzero(~inside))


def _granular_state(n=300, seed=8):
    rng = np.random.default_rng(seed)
    p = Particles(2, ["v", "rho", "sigma_h"])
    p.append_owned({"id": np.arange(n), "x": rng.random((n, 2)), "v": 0.3 * rng.normal(size=(n, 2)),
                    "rho": np.full(n, 1500.0), "sigma_h": -rng.random((n, 6)),
                    "kind": np.where(np.arange(n) % 4 == 0, WALL, GRANULAR).astype(np.int8)})
    return p


class _Scene:
    def __init__(self, momentum=True):
        self.momentum = momentum
        self.domain = Domain([0.0, 0.0], [1.0, 1.0], (True, False))


@pytest.mark.parametrize("momentum", [True, False])
def test_fused_guard_check_finds_what_the_field_by_field_one_finds(momentum):
    job = {"guard": {"v_max": 2.5}}
    sc = _Scene(momentum)
    for case in range(7):
        p = _granular_state()
        if case == 1:
            p.owned("sigma_h")[17, 3] = np.nan
        elif case == 2:
            p.owned("rho")[5] = np.inf
        elif case == 3:
            p.owned("v")[9] = [3.0, 0.0]               # granular (9 % 4 != 0): too fast
        elif case == 4:
            p.owned("v")[4] = [30.0, 0.0]              # a wall row: not checked
        elif case == 5:
            p.owned("x")[9, 1] = 1.2                   # left along the bounded axis
        elif case == 6:
            p.owned("x")[9, 0] = 1.2                   # the periodic axis: not a problem
        got = check_state(p, sc, job, 4)
        assert got == _first_problem(p, sc, job, 4), case
        assert (got is None) == (case in (0, 4, 6) or (case == 3 and not momentum)), (case, got)


def test_posted_dt_reduction_equals_the_blocking_one():
    red = Reducer(ParallelContext.self_())
    x = np.array([-1e-4, 3.0, 0.25, 0.0, 1.0])
    h = red.start_max(x)
    assert np.array_equal(h.wait(), red.max(x)) and np.array_equal(h.wait(), x)
