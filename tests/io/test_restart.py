"""Checkpoints: bit-identical rows per rank at the same rank count, blocks otherwise."""
import os

import h5py
import numpy as np
import pytest

from io_helpers import run_mpi


@pytest.fixture(scope="module")
def ckpt_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("ckpt")
    for step in (5, 10, 15):
        run_mpi(2, "ckpt_write.py", run, 1001, step)
    return run


def test_latest_and_keep(ckpt_run):
    cdir = ckpt_run / "checkpoints"
    assert (cdir / "latest").read_text().strip() == "ckpt_00000015.h5"
    assert sorted(p for p in os.listdir(cdir) if p.endswith(".h5")) == ["ckpt_00000010.h5", "ckpt_00000015.h5"]
    assert not [p for p in os.listdir(cdir) if p.endswith(".tmp")]
    with h5py.File(cdir / "ckpt_00000015.h5", "r") as f:
        owner, off = f["owner"][()], f["rank_offsets"][()]
        assert off[0] == 0 and off[-1] == 1001 and f.attrs["n_ranks"] == 2
        for r in range(2):
            assert np.all(owner[off[r]:off[r + 1]] == r)


def test_restart_same_rank_count(ckpt_run):
    assert "OK step=15 ranks 2->2" in run_mpi(2, "ckpt_read.py", ckpt_run, 1001)


def test_restart_more_ranks(ckpt_run):
    assert "OK step=15 ranks 2->3" in run_mpi(3, "ckpt_read.py", ckpt_run, 1001)


def test_restart_path_forms_resolve_to_the_latest_checkpoint(ckpt_run):
    from mpigran.io.restart import resolve_checkpoint
    want = str(ckpt_run / "checkpoints" / "ckpt_00000015.h5")
    for form in (ckpt_run, ckpt_run / "checkpoints", ckpt_run / "checkpoints" / "latest", want):
        assert resolve_checkpoint(form) == want, form
