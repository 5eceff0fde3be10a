"""Issue 19 item 6 at 2 ranks: the collapse run at 2 ranks (the recorder's figures reduced over
both, the post-processing collective, each rank reading its id block) gives the figures of the
same folder post-processed on 1 rank and of the serial analysis of before; so does the
fallback that computes every snapshot from the blocks of both ranks."""
import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from helpers import PY, mpirun
from post_helpers import HERE, ROOT, job_of, measured, postprocess, reference, report, strip_history, summary

TOL = 1e-12


@pytest.mark.mpi
def test_two_ranks_give_the_figures_of_one(tmp_path):
    import legacy_analysis as legacy
    from mpigran.launch import mpirun_command
    run = tmp_path / "run"
    # to 0.65 s: past the rest figures' REST_FROM = 0.6 s, so the rest medians and the particles'
    # displacement (each rank matching its id block of two snapshots) are compared too
    mpirun(2, ["run", os.path.join(ROOT, "jobs", "collapse_quick.toml"), "--set", f"output.path={run}",
               "--set", "time.t_end=0.65"])
    two, st = measured(run), summary(run)["postprocess"]
    assert st["ranks"] == 2 and st["snapshot_rows_from_history"] >= 6, st
    one, _ = postprocess(str(run))
    old = reference(str(run))
    assert report("2 ranks vs 1 rank", one, two) <= TOL
    assert report("2 ranks vs the serial analysis", old, two) <= TOL
    # every snapshot from the blocks of 2 ranks (no history rows), and the per-snapshot figures
    cp = tmp_path / "stripped"
    shutil.copytree(run, cp)
    strip_history(cp)
    out = tmp_path / "post.json"
    cmd = mpirun_command(2) + [PY, os.path.join(HERE, "mpi_post_run.py"), str(cp), str(out)]
    # env: os.environ, not this process's C environment, which the MPI singleton initialised in
    # this pytest process (by postprocess above) has filled with PMIx variables: a child mpirun
    # inheriting them exits 1 without a word (Open MPI 4)
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT, env=dict(os.environ))
    assert res.returncode == 0, res.stdout + res.stderr
    got = json.load(open(out))
    assert got["error"] is None and got["stats"]["snapshots_computed_from_blocks"] == len(got["series"]["front"])
    assert report("fallback at 2 ranks vs the serial analysis", old, got["measured"]) <= TOL
    sec = legacy.open_section(str(run))
    job = job_of(str(run))
    mat, dx = job["material"], job["scene"]["dx"]
    for i in range(len(sec)):                  # exact: maxima and medians by selection
        s = sec.read(i, ["x", *legacy.REST_FIELDS])
        xg = s["x"][s["kind"] == 0]
        want = [xg[:, 0].max(), xg[xg[:, 0] < 2 * dx, 1].max() + 0.5 * dx, *legacy.rest_row(0.0, s, mat)[1:]]
        have = [got["series"][k][i] for k in ("front", "height_at_wall", "median_speed", "median_e", "e_min",
                                               "n_at_e_min_cap")]
        assert np.array_equal(np.array(have, dtype=float), np.array(want, dtype=float)), (i, have, want)
    # a read failing on one rank only is everyone's error, not a hang
    assert got["result_fail"] is None and got["error_fail"].startswith("PostprocessError: rank 1: OSError")
