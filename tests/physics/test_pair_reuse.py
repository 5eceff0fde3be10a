"""Pair-list reuse within a step (issue 9): same particles as a fresh search at every evaluation."""
import os
import tomllib

import numpy as np
import pytest

from mpigran.io.reader import open_run

from helpers import ROOT, job_dict, run_serial

FIELDS = ("x", "v", "rho", "sigma")


def _job(name, **over):
    with open(os.path.join(ROOT, "jobs", f"{name}.toml"), "rb") as fh:
        d = tomllib.load(fh)
    return job_dict(d, **over)


def _last(path):
    snap = open_run(str(path))[-1]              # rows ordered by global id
    return {f: np.asarray(snap[f]) for f in FIELDS}


@pytest.mark.parametrize("name,steps,integrator", [("collapse_quick", 120, "predictor_corrector"),
                                                   ("collapse_quick", 80, "kick_drift_kick"),
                                                   ("incline_27_5", 60, "predictor_corrector")])
def test_reuse_matches_fresh_search(tmp_path, name, steps, integrator):
    over = {"time": {"max_steps": steps}}
    if name == "incline_27_5":
        over["scene"] = {"dx": 0.003, "length": 0.036}   # periodic length > 2 (2h + skin)
    res = {}
    for reuse in (True, False):
        d = _job(name, **over)
        d.setdefault("numerics", {}).update(pair_reuse=reuse, integrator=integrator)
        s = run_serial(d, tmp_path / f"r{int(reuse)}", name=name)
        assert s["steps"] == steps
        res[reuse] = (_last(tmp_path / f"r{int(reuse)}"), s)
    for f in FIELDS:
        a, b = res[True][0][f], res[False][0][f]
        scale = max(np.abs(b).max(), 1e-30)
        assert np.abs(a - b).max() <= 1e-10 * scale, f
    # the reusing run searched about once per step, the other twice (+ the MLS filter's searches)
    builds_reuse = res[True][1]["pair_searches"]
    builds_fresh = res[False][1]["pair_searches"]
    assert builds_reuse <= steps + 1
    assert builds_fresh >= 2 * steps
