"""Headless ParaView rendering of a run (3-D runs without a slice): pvbatch runs the
run_paraview.py written beside run.xdmf, under xvfb-run when there is no X display."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import time

from .fields import PlotError, field
from .pictures import select_index

PV_ARRAYS = {"speed": "speed", "pressure": "p", "void_ratio": "e"}   # fields ParaView has as arrays


def pvbatch_command(attempt=0):
    """[xvfb-run -a] pvbatch, or None when ParaView is not installed. ``attempt`` moves the
    display search's start, so a retry does not meet the same half-started Xvfb again."""
    exe = shutil.which("pvbatch")
    if exe is None:
        return None
    if not os.environ.get("DISPLAY") and shutil.which("xvfb-run"):
        # -a alone starts its search at :99 and races with concurrent xvfb-runs: start elsewhere
        return ["xvfb-run", "-a", "-n", str(100 + (os.getpid() + 977 * attempt) % 5000), exe]
    return [exe]


def run_pvbatch(args, timeout=300, attempts=3):
    """pvbatch ARGS (under xvfb-run without a display). A loaded machine sometimes hands pvbatch
    an Xvfb that is not accepting connections yet ("bad X server connection") or one that dies
    under it (SIGABRT, exit 134): try again. The environment is os.environ, not the C environment
    of a process whose MPI singleton has set PMIx variables: pvbatch is an MPI program too."""
    for k in range(attempts):
        if k:
            time.sleep(1.0)                # let the loaded machine settle before the next Xvfb
        res = subprocess.run(pvbatch_command(k) + [*map(str, args)], capture_output=True, text=True,
                             timeout=timeout, env=dict(os.environ))
        if "bad X server connection" not in res.stderr and res.returncode not in (134, -6):
            break
    return res


def run_script(run_dir, args, timeout=300):
    """Run the run folder's ParaView script with ``args``; returns its PVJSON dict."""
    from ..io.xdmf import PARAVIEW_SCRIPT, write_paraview_script
    if pvbatch_command() is None:
        raise PlotError("ParaView's pvbatch is not installed (apt-get install paraview python3-paraview xvfb)")
    if not os.path.exists(os.path.join(run_dir, "run.xdmf")):
        raise PlotError(f"no run.xdmf in {run_dir!r} (output.xdmf = false?)")
    write_paraview_script(run_dir)                        # runs written before the script existed
    res = run_pvbatch([os.path.join(run_dir, PARAVIEW_SCRIPT), *args], timeout)
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("PVJSON")]
    if res.returncode != 0 or not line:
        tail = " | ".join((res.stderr.strip().splitlines() or ["?"])[-4:])
        raise PlotError(f"pvbatch failed (exit {res.returncode}): {tail}")
    return json.loads(line[-1][len("PVJSON"):])


def render(run_dir, out=None, field_name="speed", time=None):
    from ..io.reader import open_run
    name, _ = field(field_name)
    if name not in PV_ARRAYS:
        raise PlotError(f"field {name!r} is computed by mpigran, not ParaView: use --slice for 3-D runs "
                        f"(ParaView colours by {', '.join(PV_ARRAYS)})")
    run = open_run(run_dir)
    i = select_index(run, time)
    out = os.path.abspath(out or os.path.join(run_dir, f"{name}_{int(run.steps[i]):08d}_paraview.png"))
    info = run_script(os.path.abspath(run_dir), ["--png", out, "--time", repr(float(run.times[i])),
                                                 "--field", PV_ARRAYS[name]])
    return {"path": out, "field": name, "t": info["t"], "colorbar_range": info["colour_range"]}
