"""A short real collapse run (one process, 0.2 s of which 0.1 s after the gate opens), shared by
the picture, movie, summary and ParaView tests; its stdout is the end-of-run log."""
import json
import os
import subprocess

import numpy as np
import pytest
from PIL import Image

from helpers import PY, ROOT


@pytest.fixture(scope="session")
def collapse_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("viz") / "collapse"
    res = subprocess.run([PY, "-m", "mpigran", "run", "jobs/collapse_quick.toml", "--set", f"output.path={out}",
                          "--set", "time.t_end=0.1", "--set", "output.interval=0.025", "--set", "output.pictures=3"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    return out, res.stdout


def png_facts(path):
    """(pixels [h, w, 3] in 0..1, the Description metadata mpigran wrote)."""
    im = Image.open(path)
    meta = json.loads(im.info["Description"]) if "Description" in im.info else {}
    return np.asarray(im.convert("RGB"), dtype=np.float64) / 255.0, meta


def inside_axes(pixels, meta):
    x0, y0, x1, y1 = meta["axes_box_px"]
    return pixels[y0 + 3:y1 - 3, x0 + 3:x1 - 3]     # inside the frame (rounded box: 3 px in)


def pixel_variance(pixels):
    """Mean over R, G, B of each channel's variance (a uniform image: 0)."""
    return float(pixels.reshape(-1, 3).var(axis=0).mean())


# A white axes box has variance 0; the collapse pictures measure 0.03-0.08 (speed, at 110 dpi).
MIN_VARIANCE = 5e-3
MIN_INKED = 0.05     # fraction of the axes box covered by particles


def assert_not_blank(pixels):
    assert pixel_variance(pixels) > MIN_VARIANCE, pixel_variance(pixels)
    assert (pixels.min(axis=2) < 0.95).mean() > MIN_INKED
