"""Fixtures for io tests: small runs written under mpirun, shared by the session."""
import pytest

from io_helpers import run_mpi


@pytest.fixture(scope="session")
def run2d(tmp_path_factory):
    """A 2-D run of 3 snapshots of 1000 particles written by 2 ranks (float32), hyperslab runs."""
    run = tmp_path_factory.mktemp("io") / "run2d"
    out = run_mpi(2, "write_run.py", run, 1000, 3, 2, "float32")
    assert "exchanged=False" in out
    return run


@pytest.fixture(scope="session")
def run3d(tmp_path_factory):
    """A 3-D run of 2 snapshots of 500 particles by 3 ranks (float64), rows exchanged to blocks."""
    run = tmp_path_factory.mktemp("io") / "run3d"
    out = run_mpi(3, "write_run.py", run, 500, 2, 3, "float64", 0, 4)
    assert "exchanged=True" in out
    return run
