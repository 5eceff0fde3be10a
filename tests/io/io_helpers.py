"""Helpers for io tests: run MPI scripts under mpirun with a hard timeout (a hang fails)."""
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
