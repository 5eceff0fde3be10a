"""ParaView as a real client (pvbatch, under xvfb-run): run.xdmf gives one vertex cell per
particle with the reader ParaView picks by default, and a default Show() draws them; the
run_paraview.py beside it renders the granular particles coloured by speed, walls apart."""
import json
import os
import re

import numpy as np
import pytest
from PIL import Image

import mpigran
from conftest import pixel_variance
from mpigran.viz.paraview import pvbatch_command, run_pvbatch

HERE = os.path.dirname(os.path.abspath(__file__))
PV = pvbatch_command()
pytestmark = pytest.mark.skipif(PV is None, reason="no pvbatch: apt-get install paraview python3-paraview xvfb")


def _pv(*args):
    res = run_pvbatch(args)
    line = [ln for ln in res.stdout.splitlines() if ln.startswith("PVJSON")]
    assert res.returncode == 0 and line, res.stdout + res.stderr
    return json.loads(line[-1][len("PVJSON"):])


def _variance(png):
    return pixel_variance(np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255.0)


# ParaView's background is uniform: a blank view measures 1e-25; the 2-D body seen edge-on by the
# default camera (looking along -z at the x-z plane) 3e-4, the view script's face-on picture 7e-3.
BLANK = 1e-8


def test_default_open_makes_vertex_cells_and_draws(collapse_run, tmp_path):
    run_dir, _ = collapse_run
    n = mpigran.open_run(run_dir).meta["n_particles"]
    out = _pv(os.path.join(HERE, "pv_default_show.py"), run_dir / "run.xdmf", tmp_path / "d.png")
    assert out["default_reader"].startswith("Xdmf3Reader")
    for reader in ("XDMFReader", "default"):
        assert out[reader] == {"n_points": n, "n_cells": n}
    assert out["representation"].strip("'") == "Surface" and _variance(tmp_path / "d.png") > 1000 * BLANK


def test_polyvertex_without_connectivity_was_empty(collapse_run, tmp_path):
    """The control: the topology before issue 20 (no connectivity) gives 0 cells and a blank view
    with the default reader, so the test above can fail."""
    run_dir, _ = collapse_run
    old = re.sub(r'(<Topology [^>]*)>\s*<DataItem[^<]*</DataItem>\s*</Topology>', r"\1/>",
                 (run_dir / "run.xdmf").read_text())
    assert "</Topology>" not in old
    (tmp_path / "old.xdmf").write_text(old.replace("snapshots/", f"{run_dir}/snapshots/"))
    out = _pv(os.path.join(HERE, "pv_default_show.py"), tmp_path / "old.xdmf", tmp_path / "o.png")
    assert out["default"]["n_cells"] == 0
    assert _variance(tmp_path / "o.png") < BLANK


def test_view_script_renders_speed(collapse_run, tmp_path):
    run_dir, _ = collapse_run
    run = mpigran.open_run(run_dir)
    s = run[-1]
    g = s["kind"] == 0
    speed = np.linalg.norm(s["v"][g], axis=1)
    out = _pv(run_dir / "run_paraview.py", "--png", tmp_path / "v.png", "--size", "600x400")
    assert out["colour_by"] == "speed" and out["n_granular"] == int(g.sum())
    assert out["colour_range"] == pytest.approx([speed.min(), speed.max()], rel=1e-5)   # float32 in VTK
    assert out["t"] == pytest.approx(run.times[-1])
    assert _variance(tmp_path / "v.png") > 2e-3
