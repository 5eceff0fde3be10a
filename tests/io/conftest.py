"""Helpers for io tests: run MPI scripts under mpirun with a hard timeout."""
import os
import shutil
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SCRIPTS = os.path.join(HERE, "mpi_scripts")
sys.path.insert(0, SCRIPTS)
PY = os.path.join(ROOT, ".venv", "bin", "python")
if not os.path.exists(PY):
    PY = sys.executable


def mpi_cmd(n, script, *args):
    return ["mpirun", "--allow-run-as-root", "--oversubscribe", "-x", "PYTHONPATH", "-n", str(n),
            PY, os.path.join(SCRIPTS, script), *map(str, args)]


def mpi_env():
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    return env


def run_mpi(n, script, *args, timeout=90):
    """Run and fail (not hang) on a non-zero exit or after ``timeout`` s."""
    if shutil.which("mpirun") is None:
        pytest.skip("mpirun not found")
    res = subprocess.run(mpi_cmd(n, script, *args), env=mpi_env(), capture_output=True,
                         text=True, timeout=timeout)
    assert res.returncode == 0, f"{script} failed:\n{res.stdout}\n{res.stderr}"
    return res.stdout


@pytest.fixture(scope="session")
def run2d(tmp_path_factory):
    """A 2-D run of 3 snapshots of 1000 particles written by 2 ranks (float32), hyperslab runs."""
    run = tmp_path_factory.mktemp("io") / "run2d"
    out = run_mpi(2, "write_run.py", run, 1000, 3, 2, "float32")
    assert "exchanged=False" in out
    return run


@pytest.fixture(scope="session")
def run3d(tmp_path_factory):
    """A 3-D run of 2 snapshots of 500 particles by 3 ranks (float64), rows exchanged to blocks."""
    run = tmp_path_factory.mktemp("io") / "run3d"
    out = run_mpi(3, "write_run.py", run, 500, 2, 3, "float64", 0, 4)
    assert "exchanged=True" in out
    return run
