"""3-D runs: a slice one spacing thick (--slice y=...), or ParaView (--paraview). The run is
written here by SnapshotWriter (one rank): a 3-D block on a floor, speed growing with height."""
import numpy as np
import pytest

from conftest import assert_not_blank, inside_axes, pixel_variance, png_facts
from mpigran.viz.fields import PlotError
from mpigran.viz.pictures import plot_snapshot

DX = 0.01


@pytest.fixture(scope="module")
def run3(tmp_path_factory):
    from mpi4py import MPI
    from mpigran.io.snapshots import SnapshotWriter
    out = tmp_path_factory.mktemp("viz3") / "block"
    g = np.stack(np.meshgrid(np.arange(12), np.arange(5), np.arange(8), indexing="ij"), -1).reshape(-1, 3)
    w = np.stack(np.meshgrid(np.arange(16), np.arange(5), np.arange(-3, 0), indexing="ij"), -1).reshape(-1, 3)
    x = (np.concatenate([g, w - [2, 0, 0]]) + 0.5) * DX
    kind = np.r_[np.zeros(len(g)), np.ones(len(w))].astype(np.int8)
    n = len(x)
    job = f'[scene]\nkind = "block"\ndx = {DX}\n[material]\nk_v = 0.1\n'
    wr = SnapshotWriter(MPI.COMM_WORLD, str(out), 3, n, {"job": job, "parameters": {}, "scene": "block"})
    ids = np.arange(n, dtype=np.int64)
    for k, t in enumerate((0.0, 0.1)):
        v = np.zeros((n, 3))
        v[kind == 0, 0] = (1 + k) * x[kind == 0, 2]           # shear: v_x grows with z
        wr.write(k, t, 1e-4, ids, {"x": x, "v": v, "kind": kind, "rho": np.full(n, 1500.0)})
    return out, x, kind


def test_slice_picture(run3, tmp_path):
    out, x, kind = run3
    y = 2.5 * DX
    info = plot_snapshot(str(out), str(tmp_path / "s.png"), "speed", slice_="y=0.025")
    sel = (kind == 0) & (np.abs(x[:, 1] - y) <= 0.5 * DX)
    speed = 2 * x[sel, 2]
    pixels, meta = png_facts(tmp_path / "s.png")
    assert meta["colorbar_range"] == pytest.approx([speed.min(), speed.max()], rel=1e-9)
    assert info["t"] == 0.1
    assert_not_blank(inside_axes(pixels, meta))


@pytest.mark.parametrize("kw, named", [({}, "a 3-D run is drawn as a slice (--slice y=0)"),
                                       ({"slice_": "y=0.5"}, "holds no particle"),
                                       ({"slice_": "w=0"}, "expected AXIS=VALUE")])
def test_slice_refusals(run3, tmp_path, kw, named):
    out, _, _ = run3
    with pytest.raises(PlotError, match=named.replace("(", r"\(").replace(")", r"\)")):
        plot_snapshot(str(out), str(tmp_path / "x.png"), "speed", **kw)


def test_paraview_render_3d(run3, tmp_path):
    from mpigran.viz.paraview import pvbatch_command, render
    if pvbatch_command() is None:
        pytest.skip("no pvbatch")
    out, x, kind = run3
    info = render(str(out), str(tmp_path / "p.png"), "speed", time=0.0)
    speed = x[kind == 0, 2]
    assert info["t"] == 0.0 and info["colorbar_range"] == pytest.approx([speed.min(), speed.max()], rel=1e-5)
    pixels, _ = png_facts(tmp_path / "p.png")
    assert pixel_variance(pixels) > 2e-3
    with pytest.raises(PlotError, match="computed by mpigran, not ParaView"):
        render(str(out), str(tmp_path / "q.png"), "eta")
