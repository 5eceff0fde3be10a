"""``mpigran compare RUN_A RUN_B``: two runs' snapshots of one step, particle by global id.

What a user checks a restart or a rank count with (the project's standard: the same
particles by id to round-off). Serial, reads the two files only (fields one at a time, so a
snapshot of 10^6 particles needs twice one field in memory). Rows are matched by id, so
compact snapshots (sinks) compare their common ids and count the others.

The difference of a field is reported as max |a - b| over the common particles and as that
over the field's scale max |a| (its largest magnitude in run A); ``--tol`` makes the command a
check (exit 1 if a scaled difference exceeds it).
"""
from __future__ import annotations

import numpy as np

from .reader import open_run


class CompareError(ValueError):
    """A request that cannot be compared (no snapshots, no common step, unknown field)."""


def _step_index(run, step, name):
    hits = np.flatnonzero(run.steps == step)
    if not len(hits):
        raise CompareError(f"{name} has no snapshot of step {step} (steps {run.steps.min()}..{run.steps.max()})")
    return int(hits[-1])


def compare_runs(run_a, run_b, step=None, fields=None):
    """{"step", "t_a", "t_b", "common", "only_a", "only_b", "fields": {name: (max_abs, scaled)}}."""
    ra, rb = open_run(run_a), open_run(run_b)
    for r, name in ((ra, run_a), (rb, run_b)):
        if not len(r):
            raise CompareError(f"no snapshots in {name!r}")
    if step is None:
        common = np.intersect1d(ra.steps, rb.steps)
        if not len(common):
            raise CompareError(f"{run_a!r} and {run_b!r} have no snapshot of the same step")
        step = int(common[-1])
    ia, ib = _step_index(ra, step, run_a), _step_index(rb, step, run_b)
    ida = ra.read(ia, ["id"])
    idb = rb.read(ib, ["id"])
    ids_a, ids_b = np.asarray(ida["id"]), np.asarray(idb["id"])
    both, pa, pb = np.intersect1d(ids_a, ids_b, assume_unique=True, return_indices=True)
    out = {"step": step, "t_a": float(ida.attrs["t"]), "t_b": float(idb.attrs["t"]),
           "common": int(len(both)), "only_a": int(len(ids_a) - len(both)),
           "only_b": int(len(ids_b) - len(both)), "fields": {}}
    import h5py
    with h5py.File(ra.files[ia], "r", locking=False) as fa, h5py.File(rb.files[ib], "r", locking=False) as fb:
        names = [k for k in fa.keys() if isinstance(fa[k], h5py.Dataset) and k in fb and k != "id"]
        if fields:
            bad = [f for f in fields if f not in names]
            if bad:
                raise CompareError(f"field(s) {', '.join(bad)} not in both snapshots (have: {', '.join(names)})")
            names = list(fields)
        for k in names:
            a = np.asarray(fa[k][()])[pa]
            b = np.asarray(fb[k][()])[pb]
            if a.dtype.kind not in "fiu":
                continue
            a, b = a.astype(np.float64), b.astype(np.float64)
            d = float(np.max(np.abs(a - b))) if a.size else 0.0
            scale = float(np.max(np.abs(a))) if a.size else 0.0
            out["fields"][k] = (d, d / scale if scale > 0 else (0.0 if d == 0 else np.inf))
    return out


def format_comparison(res, run_a, run_b):
    lines = [f"step {res['step']}: t = {res['t_a']:.9g} s ({run_a}), {res['t_b']:.9g} s ({run_b}); "
             f"{res['common']} particles in both"
             + (f", {res['only_a']} only in the first, {res['only_b']} only in the second"
                if res["only_a"] or res["only_b"] else "")]
    w = max((len(k) for k in res["fields"]), default=5)
    lines.append(f"  {'field':<{w}}  {'max |a - b|':>12}  {'/ max |a|':>10}")
    for k, (d, s) in res["fields"].items():
        lines.append(f"  {k:<{w}}  {d:12.3e}  {s:10.2e}")
    return "\n".join(lines)
