"""SIGKILL of one rank in the middle of a snapshot write damages no earlier output."""
import os
import signal
import subprocess
import time
import xml.etree.ElementTree as ET

import h5py
import numpy as np

import mpigran
from io_helpers import mpi_cmd, mpi_env

N = 100_000


def test_kill9_mid_write_leaves_complete_snapshots(tmp_path):
    run = tmp_path / "crash"
    proc = subprocess.Popen(mpi_cmd(2, "write_run.py", run, N, 10_000, 2, "float64"), env=mpi_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    snaps = run / "snapshots"
    killed = False
    try:
        deadline = time.time() + 60
        while time.time() < deadline and proc.poll() is None:
            names = os.listdir(snaps) if snaps.is_dir() else []
            done = [p for p in names if p.endswith(".h5")]
            if len(done) >= 3 and any(p.endswith(".tmp") for p in names):
                pid = int((tmp_path / "pid.crash.1").read_text())
                os.kill(pid, signal.SIGKILL)  # rank 1, while a temporary snapshot exists
                killed = True
                break
            time.sleep(0.005)
        assert killed, "never saw a write in progress after 3 snapshots"
        proc.wait(timeout=30)  # mpirun tears the job down after a rank dies
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode != 0
    complete = sorted(p for p in os.listdir(snaps) if p.endswith(".h5"))
    assert len(complete) >= 3
    for name in complete:
        with h5py.File(snaps / name, "r") as f:
            assert np.array_equal(f["id"][()], np.arange(N))
            assert f["sigma"].shape == (N, 3, 3)
    run_obj = mpigran.open_run(run)
    assert len(run_obj) == len(complete)
    assert np.array_equal(run_obj.steps, [int(p[5:13]) for p in complete])
    named = {it.text.split(":")[0] for it in ET.parse(run / "run.xdmf").getroot().iter("DataItem")}
    assert named and named <= {f"snapshots/{p}" for p in complete}
