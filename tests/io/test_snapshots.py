"""Snapshot files written collectively: layout, row = id, values, attributes."""
import json
import os

import h5py
import numpy as np
import pytest

from fields import make_fields
from mpigran.io.snapshots import id_runs, pad_to_3d, voigt_to_full
from mpigran.particles import VOIGT


def test_voigt_to_full_places_every_component_symmetrically():
    s = np.arange(12.0).reshape(2, 6)  # [n, 6]
    full = voigt_to_full(s)
    assert full.shape == (2, 3, 3)
    for k, (a, b) in enumerate(VOIGT):
        assert np.array_equal(full[:, a, b], s[:, k]) and np.array_equal(full[:, b, a], s[:, k])


def test_pad_to_3d_puts_z_in_third_component():
    v = np.array([[1.0, 2.0], [3.0, 4.0]])
    assert np.array_equal(pad_to_3d(v), [[1.0, 0.0, 2.0], [3.0, 0.0, 4.0]])


def test_id_runs_splits_at_gaps():
    starts, lengths = id_runs(np.array([0, 1, 2, 5, 7, 8]))
    assert starts.tolist() == [0, 5, 7] and lengths.tolist() == [3, 1, 2]
    assert id_runs(np.zeros(0, np.int64))[0].size == 0


def _check_file(path, dim, n, prec, step, t):
    with h5py.File(path, "r") as f:  # serial h5py reads an mpio-written file
        ids = f["id"][()]
        assert np.array_equal(ids, np.arange(n)), "row must be the global id"
        exp = make_fields(ids, dim, t)
        for k in ("x", "v", "rho", "e", "p"):
            assert f[k].dtype == np.dtype(prec)
            assert np.array_equal(f[k][()], exp[k].astype(prec)), k
        assert np.array_equal(f["sigma"][()], voigt_to_full(exp["sigma"]).astype(prec))
        assert f["kind"].dtype == np.int8 and np.array_equal(f["kind"][()], exp["kind"])
        if dim == 2:
            assert np.array_equal(f["x3"][()], pad_to_3d(exp["x"]).astype(prec))
            assert np.array_equal(f["v3"][()], pad_to_3d(exp["v"]).astype(prec))
        else:
            assert "x3" not in f
        a = f.attrs
        assert a["step"] == step and a["t"] == pytest.approx(t, rel=0, abs=0) and a["dt"] == 1e-4
        assert a["dim"] == dim and a["n_particles"] == n and a["precision"] == prec
        assert a["mpigran_version"] and "[output]" in a["job_toml"]
        assert json.loads(a["parameters"])["rho_s"]["unit"] == "kg/m^3"
        assert a["scene"] == "test"
        assert f["sigma"].attrs["unit"].startswith("Pa")
        return int(a["n_ranks"])


def test_two_rank_2d_run_float32(run2d):
    names = sorted(os.listdir(run2d / "snapshots"))
    assert names == ["snap_00000000.h5", "snap_00000010.h5", "snap_00000020.h5"]
    for k, name in enumerate(names):
        assert _check_file(run2d / "snapshots" / name, 2, 1000, "float32", 10 * k, 0.1 * k) == 2


def test_three_rank_3d_run_float64(run3d):
    names = sorted(os.listdir(run3d / "snapshots"))
    assert len(names) == 2
    for k, name in enumerate(names):
        assert _check_file(run3d / "snapshots" / name, 3, 500, "float64", 10 * k, 0.1 * k) == 3


def test_chunked_rows_give_the_same_file(tmp_path):
    """Rows written CHUNK at a time (uneven: 3 ranks, 37-row chunks) land at their ids."""
    from io_helpers import run_mpi
    out = run_mpi(3, "write_run.py", tmp_path / "chunked", 1000, 1, 2, "float64", 0, 1024, 37)
    assert "exchanged=False" in out
    assert _check_file(tmp_path / "chunked" / "snapshots" / "snap_00000000.h5", 2, 1000, "float64", 0, 0.0) == 3   # written by 3 ranks


def test_missing_particle_raises_on_every_rank(tmp_path):
    from io_helpers import run_mpi
    assert "RAISED-ON-ALL" in run_mpi(2, "bad_rows.py", tmp_path / "bad")
