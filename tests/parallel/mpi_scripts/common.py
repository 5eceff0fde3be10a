"""Shared helpers for the MPI test scripts (run under mpirun, assert inside).

Every script wraps its body in run_guarded so a failed assertion on any rank
aborts the whole job (non-zero exit), never a hang.
"""
import itertools
import os
import sys

import numpy as np

sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "..")))

from mpigran.domain import Domain                           # noqa: E402
from mpigran.particles import Particles                     # noqa: E402
from mpigran.parallel.context import ParallelContext        # noqa: E402
from mpigran.parallel.reductions import gatherv_rows        # noqa: E402

FIELDS = ["v", "rho", "sigma_h"]


def field_values(ids, dim):
    """Deterministic per-id field values, so any rank can check any particle."""
    ids = np.asarray(ids, dtype=np.float64)
    return {
        "v": np.stack([ids * (a + 1) + 0.5 for a in range(dim)], axis=1),
        "rho": 1000.0 + ids,
        "sigma_h": ids[:, None] * np.arange(1, 7)[None, :] * -1.0,
        "m": 1.0 + 0.001 * ids,
        "kind": (np.asarray(ids, dtype=np.int64) % 3).astype(np.int8),
    }


def make_particles(ctx, x_all, ids_all=None, mine=None):
    """Particles holding rows ``mine`` (default: id % size == rank) of a global set."""
    n, dim = x_all.shape
    ids_all = np.arange(n, dtype=np.int64) if ids_all is None else ids_all
    if mine is None:
        mine = np.flatnonzero(ids_all % ctx.size == ctx.rank)
    p = Particles(dim, FIELDS)
    data = field_values(ids_all[mine], dim)
    data["id"] = ids_all[mine]
    data["x"] = x_all[mine]
    p.append_owned(data)
    return p


def all_shifts(domain):
    per = [a for a in range(domain.dim) if domain.periodic[a]]
    out = []
    for s in itertools.product((-1, 0, 1), repeat=len(per)):
        v = np.zeros(domain.dim)
        for a, sa in zip(per, s):
            v[a] = sa * domain.length[a]
        out.append(v)
    return np.array(out).reshape(-1, domain.dim)


def brute_ghosts(domain, box, x_all, id_all, own_all, rank, radius):
    """Set of (id, shift index) within radius of box: plain numpy, no shared code."""
    shifts = all_shifts(domain)
    zero = int(np.flatnonzero(~shifts.any(axis=1))[0])
    out = set()
    for s, sv in enumerate(shifts):
        y = x_all + sv
        d = np.maximum(np.maximum(box[0] - y, 0.0), y - box[1])
        d = np.where(np.isfinite(d), d, 0.0)
        hit = np.einsum("ij,ij->i", d, d) <= radius * radius
        if s == zero:
            hit &= own_all != rank
        out.update((int(i), s) for i in id_all[hit])
    return out, shifts


def check_halo(ctx, domain, decomp, halo, p, radius):
    """Ghost set, ghost fields, ghost order and refresh against brute force."""
    ids = np.asarray(p.owned("id"))
    x_all = gatherv_rows(ctx, p.owned("x"), all_ranks=True)
    id_all = gatherv_rows(ctx, ids, all_ranks=True)
    own_all = gatherv_rows(ctx, np.full(p.n_owned, ctx.rank, dtype=np.int64), all_ranks=True)
    row_all = gatherv_rows(ctx, np.arange(p.n_owned, dtype=np.int64), all_ranks=True)
    want, shifts = brute_ghosts(domain, decomp.box(ctx.rank), x_all, id_all, own_all,
                                ctx.rank, radius)
    by_id = np.full(id_all.max() + 1 if len(id_all) else 1, -1, dtype=np.int64)
    by_id[id_all] = np.arange(len(id_all))
    gid = np.asarray(p.ghosts("id"))
    src = by_id[gid]
    dx = np.asarray(p.ghosts("x")) - x_all[src]              # must be one of the shifts
    sidx = np.array([int(np.flatnonzero(np.all(np.abs(shifts - d) < 1e-12, axis=1))[0])
                     for d in dx], dtype=np.int64)
    got = list(zip(gid.tolist(), sidx.tolist()))
    assert len(got) == len(set(got)), f"rank {ctx.rank}: duplicate ghosts"
    assert set(got) == want, (f"rank {ctx.rank}: ghost set differs: missing "
                              f"{sorted(want - set(got))[:5]} extra {sorted(set(got) - want)[:5]}")
    assert np.array_equal(p.ghosts("x"), x_all[src] + shifts[sidx]), "ghost x not shifted exactly"
    vals = field_values(gid, domain.dim)
    for f in ("v", "rho", "sigma_h"):
        assert np.array_equal(p.ghosts(f), vals[f]), f"ghost field {f} wrong"
    key = np.stack([own_all[src], sidx, row_all[src]], axis=1)
    if len(key) > 1:
        d = np.diff(key, axis=0)
        first = np.array([next((c for c in r if c != 0), 0) for r in d])
        assert np.all(first > 0), "ghosts not ordered by (source rank, shift, row)"
    # refresh: new owned values must reach the ghosts
    p.owned("v")[:] *= 3.0
    p.owned("x")[:] += 1e-9
    halo.refresh(p, ["v", "x"])
    assert np.array_equal(p.ghosts("v"), 3.0 * vals["v"]), "refresh v wrong"
    x_all2 = gatherv_rows(ctx, p.owned("x"), all_ranks=True)
    assert np.array_equal(p.ghosts("x"), x_all2[src] + shifts[sidx]), "refresh x wrong"
    p.owned("v")[:] /= 3.0
    p.owned("x")[:] -= 1e-9
    return len(got)
