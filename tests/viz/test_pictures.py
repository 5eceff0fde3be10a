"""mpigran plot and the run's own pictures: not blank, colour bar = the field's range (recomputed
here from the snapshot), walls grey, the body continuous, bad requests one named error."""
import json
import subprocess

import numpy as np
import pytest

import mpigran
from conftest import MIN_VARIANCE, assert_not_blank, inside_axes, pixel_variance, png_facts
from helpers import PY, ROOT
from mpigran.viz.fields import FIELDS, run_job
from mpigran.viz.pictures import Frames, Picture, make_norm, plot_snapshot, view_limits


def oracle(snap, name, k_v):
    """The field on the granular particles, computed independently of mpigran.viz."""
    g = snap["kind"] == 0
    if name == "speed":
        return np.linalg.norm(snap["v"][g], axis=1)
    if name == "pressure":
        return -np.trace(snap["sigma"][g], axis1=1, axis2=2) / 3.0
    if name == "void_ratio":
        return snap["e"][g]
    if name == "eta":                              # 2 k_v sqrt(J2(D)), D = sym L (paper 5.2)
        L = snap["L"][g].astype(np.float64)
        D = 0.5 * (L + L.transpose(0, 2, 1))
        dev = D - np.trace(D, axis1=1, axis2=2)[:, None, None] / 3.0 * np.eye(3)
        return 2.0 * k_v * np.sqrt(0.5 * (dev * dev).sum(axis=(1, 2)))
    szz = snap["sigma"][g, 2, 2]
    return (szz - snap["sigma_h"][g, 2, 2]) / szz


def expected_range(vals, log):
    vals = vals[np.isfinite(vals)]
    vals = vals[vals > 0] if log else vals
    return vals.min(), vals.max()


@pytest.mark.parametrize("name", list(FIELDS))
def test_plot_each_field(collapse_run, tmp_path, name):
    run_dir, _ = collapse_run
    info = plot_snapshot(str(run_dir), str(tmp_path / f"{name}.png"), name, time=0.05)
    run = mpigran.open_run(run_dir)
    i = int(np.argmin(np.abs(run.times - 0.05)))
    vals = oracle(run[i], name, run_job(run)["material"]["k_v"])
    lo, hi = expected_range(vals, FIELDS[name].log)
    pixels, meta = png_facts(tmp_path / f"{name}.png")
    assert meta["colorbar_range"] == pytest.approx([lo, hi], rel=1e-9)    # read back from the PNG
    assert info["colorbar_range"] == pytest.approx([lo, hi], rel=1e-9)
    assert meta["t"] == pytest.approx(run.times[i]) and meta["field"] == name
    assert_not_blank(inside_axes(pixels, meta))


def _to_px(meta, x, z):
    (x0, x1), (z0, z1) = meta["limits"]
    l, t, r, b = meta["axes_box_px"]
    return int(l + (x - x0) / (x1 - x0) * (r - l)), int(b - (z - z0) / (z1 - z0) * (b - t))


def test_body_continuous_walls_grey(collapse_run, tmp_path):
    """At t = -0.1 s the pile [0, 0.2] x [0, 0.1] m is a full lattice: discs of the spacing
    leave (almost) no white in it; the floor below it (z in [-0.04, 0] m) is grey."""
    run_dir, _ = collapse_run
    plot_snapshot(str(run_dir), str(tmp_path / "p.png"), "pressure", step=0)
    pixels, meta = png_facts(tmp_path / "p.png")
    (c0, r0), (c1, r1) = _to_px(meta, 0.01, 0.09), _to_px(meta, 0.19, 0.01)
    pile = pixels[r0:r1, c0:c1]
    assert (pile.min(axis=2) > 0.97).mean() < 0.02          # white gaps in the body
    fc, fr = _to_px(meta, 0.1, -0.02)
    floor = pixels[fr - 2:fr + 3, fc - 2:fc + 3].reshape(-1, 3)
    assert np.allclose(floor, 0.6, atol=0.03)                # WALL_GREY "0.6"


def test_blank_picture_fails_the_check(collapse_run, tmp_path):
    """The not-blank threshold discriminates: the same picture with no particle in view."""
    run_dir, _ = collapse_run
    frames = Frames(mpigran.open_run(run_dir), "speed")
    fr = frames(-1)
    pic = Picture(frames, view_limits([fr], frames.dx), make_norm(0.0, 1.0, False))
    pic.draw(dict(fr, xy=fr["xy"] + 100.0))
    assert "t = " in pic.ax.get_title()
    meta = pic.save(str(tmp_path / "blank.png"))
    pic.close()
    pixels, _ = png_facts(tmp_path / "blank.png")
    assert pixel_variance(inside_axes(pixels, meta)) < MIN_VARIANCE * 1e-3


def test_run_writes_its_pictures(collapse_run):
    """output.pictures = 3: every 3rd snapshot in pictures/, one colour range; particles.png at the end."""
    run_dir, _ = collapse_run
    run = mpigran.open_run(run_dir)
    series = sorted((run_dir / "pictures").glob("speed_*.png"))
    assert [int(p.stem.split("_")[1]) for p in series] == list(run.steps[::3])
    vals = np.concatenate([oracle(run[i], "speed", 0) for i in range(0, len(run), 3)])
    for p in series:
        pixels, meta = png_facts(p)
        assert meta["colorbar_range"] == pytest.approx([vals.min(), vals.max()], rel=1e-9)
        assert_not_blank(inside_axes(pixels, meta))
    pixels, meta = png_facts(run_dir / "particles.png")
    assert meta["step"] == run.steps[-1]
    assert meta["colorbar_range"] == pytest.approx(expected_range(oracle(run[-1], "speed", 0), False), rel=1e-9)
    assert_not_blank(inside_axes(pixels, meta))


def _cli(*args):
    return subprocess.run([PY, "-m", "mpigran", *map(str, args)], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


@pytest.mark.parametrize("args, named", [
    (("--field", "colour"), "unknown field 'colour': choose one of speed, pressure"),
    (("--time", "5"), "time 5 s is outside the run's snapshots"),
    (("--time", "nan"), "time nan s is outside"),
    (("--step", "7"), "no snapshot at step 7"),
    (("--slice", "y=0"), "slices are for 3-D runs"),
])
def test_plot_refuses_bad_request(collapse_run, tmp_path, args, named):
    run_dir, _ = collapse_run
    res = _cli("plot", run_dir, "--out", tmp_path / "x.png", *args)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [res.stderr.strip()] and res.stderr.startswith("error: ")
    assert named in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "x.png").exists()


def test_plot_and_movie_refuse_a_folder_without_snapshots(tmp_path):
    for cmd in ("plot", "movie"):
        res = _cli(cmd, tmp_path)
        assert res.returncode == 2 and res.stderr.startswith("error: no complete snapshot there")
        assert "Traceback" not in res.stderr


def test_plot_cli_writes_png(collapse_run, tmp_path):
    run_dir, _ = collapse_run
    res = _cli("plot", run_dir, "--field", "eta", "--out", tmp_path / "eta.png")
    assert res.returncode == 0, res.stderr
    _, meta = png_facts(tmp_path / "eta.png")
    assert f"wrote {tmp_path / 'eta.png'}: eta at t = " in res.stdout and meta["field"] == "eta"
