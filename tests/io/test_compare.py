"""``mpigran compare``: two runs by global id (the rank-count and restart checks a user makes)."""
import subprocess

import pytest

from helpers import PY, ROOT, mpirun

pytestmark = pytest.mark.mpi
JOB = "jobs/collapse_quick.toml"
SETS = ["--set", "time.max_steps=30", "--set", "output.plots=false"]


def _compare(*args):
    return subprocess.run([PY, "-m", "mpigran", "compare", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_compare_finds_rank_invariance_and_a_real_difference(tmp_path):
    one, two, other = tmp_path / "np1", tmp_path / "np2", tmp_path / "chi"
    mpirun(1, ["run", JOB, "--quiet", "--set", f"output.path={one}", *SETS])
    mpirun(2, ["run", JOB, "--quiet", "--set", f"output.path={two}", *SETS])
    mpirun(1, ["run", JOB, "--quiet", "--set", f"output.path={other}", "--set", "numerics.chi=0.4", *SETS])
    same = _compare(one, two, "--tol", "1e-10")
    assert same.returncode == 0, same.stdout + same.stderr
    assert "equal within 1e-10" in same.stdout and "step 30:" in same.stdout
    # a changed time step: the same step is a different time and state; exit 1
    diff = _compare(one, other, "--tol", "1e-10", "--field", "x", "--field", "v")
    assert diff.returncode == 1, diff.stdout + diff.stderr
    assert "differ:" in diff.stdout
    # refusals: one line, exit 2
    bad = _compare(one, two, "--step", "7")
    assert bad.returncode == 2 and bad.stderr.startswith("error:") and "step 7" in bad.stderr
    bad = _compare(one, two, "--field", "nope")
    assert bad.returncode == 2 and "nope" in bad.stderr
