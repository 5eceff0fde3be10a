import numpy as np
import pytest

from parallel_mpirun import assert_ok


def _boxes(mpirun, tmp_path, k, layout):
    out = tmp_path / f"b_{k}_{layout}.npz"
    assert_ok(mpirun("decomp_check.py", k, out, layout))
    return dict(np.load(out))


def _same(a, b):
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), key


@pytest.mark.mpi
def test_boxes_independent_of_distribution_1_2(mpirun, tmp_path):
    _same(_boxes(mpirun, tmp_path, 1, "mod"), _boxes(mpirun, tmp_path, 2, "block"))


@pytest.mark.ranks
def test_boxes_independent_of_distribution_2_3_4(mpirun, tmp_path):
    ref = _boxes(mpirun, tmp_path, 2, "mod")
    _same(ref, _boxes(mpirun, tmp_path, 3, "block"))
    _same(ref, _boxes(mpirun, tmp_path, 4, "mod"))
