"""A real client: ParaView's XDMF reader loads every time step of a 2-rank run."""
import json
import shutil
import subprocess

import h5py
import numpy as np
import pytest

from io_helpers import SCRIPTS


def _client():
    for exe in ("pvbatch", "pvpython"):
        path = shutil.which(exe)
        if path:
            probe = subprocess.run([path, "-c", "import paraview.simple"], capture_output=True,
                                   text=True, timeout=120) if exe == "pvpython" else None
            if probe is None or probe.returncode == 0:
                return path
    return None


def test_paraview_reads_every_step(run2d):
    exe = _client()
    if exe is None:
        pytest.skip("no ParaView client (pvbatch/pvpython): apt-get install paraview python3-paraview")
    res = subprocess.run([exe, f"{SCRIPTS}/pv_check.py", str(run2d / "run.xdmf")],
                         capture_output=True, text=True, timeout=180)
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("PVJSON")]
    if res.returncode != 0 and "No module named 'paraview'" in res.stderr:
        pytest.skip("ParaView found but its Python modules are missing: apt-get install python3-paraview")
    assert line, f"ParaView failed:\n{res.stdout}\n{res.stderr}"
    steps = json.loads(line[0][len("PVJSON"):])
    with h5py.File(run2d / "snapshots" / "snap_00000000.h5") as f:
        n = f.attrs["n_particles"]
    assert [s["t"] for s in steps] == pytest.approx([0.0, 0.1, 0.2], abs=1e-12)
    for k, s in enumerate(steps):
        assert s["n_points"] == n
        arr = s["arrays"]
        assert arr["sigma"] == [n, 3, 3] and arr["v3"] == [n, 3] and arr["rho"] == [n]
        assert {"e", "p", "id", "kind", "x3"} <= set(arr)
        with h5py.File(run2d / "snapshots" / f"snap_{10 * k:08d}.h5") as f:
            assert s["rho_first"] == f["rho"][0]  # float32 stored -> exact in ParaView
            assert np.allclose(s["x_last"], f["x3"][-1], rtol=0, atol=0)
