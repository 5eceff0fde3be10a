"""open_run on a folder or a file; temporary files are ignored."""
import shutil

import numpy as np
import pytest

import mpigran
from fields import make_fields


def test_open_run_folder(run2d):
    run = mpigran.open_run(run2d)
    assert len(run) == 3
    assert run.steps.tolist() == [0, 10, 20]
    assert np.allclose(run.times, [0.0, 0.1, 0.2], rtol=0, atol=0)
    snap = run[-1]
    assert snap.attrs["step"] == 20
    assert np.array_equal(snap["rho"], make_fields(np.arange(1000), 2, 0.2)["rho"].astype(np.float32))
    assert snap["sigma"].shape == (1000, 3, 3)
    assert run.meta["parameters"]["rho_s"]["value"] == 2650.0
    assert run.meta["job"].startswith("[output]") and run.meta["n_ranks"] == 2
    assert set(run.read(0, fields=["x"])) == {"x"}
    assert [s.attrs["step"] for s in run] == [0, 10, 20]


def test_open_snapshots_folder(run2d):
    assert mpigran.open_run(run2d / "snapshots").steps.tolist() == [0, 10, 20]


def test_open_single_file(run2d):
    run = mpigran.open_run(run2d / "snapshots" / "snap_00000010.h5")
    assert len(run) == 1 and run.steps.tolist() == [10]
    assert run[0]["id"].shape == (1000,)


def test_tmp_files_are_ignored(run2d, tmp_path):
    copy = tmp_path / "r"
    shutil.copytree(run2d, copy)
    (copy / "snapshots" / ".snap_00000030.h5.tmp").write_bytes(b"half a file")
    (copy / "snapshots" / "snap_00000040.h5.tmp").write_bytes(b"")
    assert mpigran.open_run(copy).steps.tolist() == [0, 10, 20]


def test_missing_path_raises(tmp_path):
    with pytest.raises(FileNotFoundError):
        mpigran.open_run(tmp_path / "nope")
