"""Issue 16 item 19 without a batch system: SIGUSR1 / SIGTERM to the ranks while they are still
starting (they catch it but have not loaded MPI yet: MPI start, imports, the run-folder checks,
scene and kernels still to come) stops the run at its first step boundary with a checkpoint
and exit 0. Before, the ranks installed their handler only once the particles were built and
a signal in start-up killed them (SIGUSR1: status 138) with no checkpoint.
(tests/slurm/test_slurm_chain.py does the same through srun and a real Slurm.)"""
import json
import os
import signal
import subprocess

import pytest

from helpers import PY, ROOT
from startup_probe import wait_catching_before_mpi

pytestmark = pytest.mark.mpi


@pytest.mark.parametrize("sig", [signal.SIGUSR1, signal.SIGTERM], ids=["SIGUSR1", "SIGTERM"])
def test_signal_in_startup_checkpoints_and_exits_zero(tmp_path, sig):
    from mpigran.launch import mpirun_command
    out = tmp_path / "run"
    marker = f"output.path={out}"
    cmd = mpirun_command(2) + [PY, "-m", "mpigran", "run", "jobs/collapse_quick.toml", "--set", marker,
                               "--set", "output.plots=false"]
    # env: the Python-level copy, not the C-level environ: once any test module has imported
    # mpi4py (MPI_Init in this process, at collection of the whole suite), the C environ holds
    # this process's OMPI/PMIx variables and a child mpirun given them exits 1 at once, silently
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, env=dict(os.environ))
    try:
        try:
            pids = wait_catching_before_mpi(marker, 2, sig, 60, alive=lambda: proc.poll() is None)
        except AssertionError as exc:       # say what the run printed (it may have ended early)
            so = proc.communicate(timeout=120)[0] if proc.poll() is not None else "(still running)"
            raise AssertionError(f"{exc}; exit {proc.returncode}; output:\n{so}") from None
        for p in pids:
            os.kill(p, sig)
        so, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
    assert proc.returncode == 0, so
    assert f"stopped by signal {int(sig)}: 1 steps" in so, so
    assert json.loads((out / "summary.json").read_text())["steps"] == 1
    assert (out / "checkpoints" / "latest").read_text().strip() == "ckpt_00000001.h5"
