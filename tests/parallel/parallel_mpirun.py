"""Launch tests/parallel/mpi_scripts/* under mpirun with a timeout (a hang fails)."""
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).parent / "mpi_scripts"
ROOT = Path(__file__).resolve().parents[2]


def run_mpi(script, n, *args, timeout=180):
    cmd = ["mpirun", "--oversubscribe", "-n", str(n)]
    if os.geteuid() == 0:
        cmd.insert(1, "--allow-run-as-root")
    cmd += [sys.executable, str(SCRIPTS / script), *map(str, args)]
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMPI_MCA_rmaps_base_oversubscribe="1")
    t0 = time.monotonic()
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env,
                         cwd=str(ROOT))
    res.elapsed = time.monotonic() - t0
    return res


def ranks_param(ks=(1, 2, 3, 4)):
    """K = 1, 2 run in the `mpi` phase of scripts/test, K = 3, 4 in `ranks`."""
    return pytest.mark.parametrize(
        "k", [pytest.param(k, marks=pytest.mark.mpi if k <= 2 else pytest.mark.ranks)
              for k in ks])


def assert_ok(res):
    assert res.returncode == 0, f"rc={res.returncode}\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    assert "OK" in res.stdout
