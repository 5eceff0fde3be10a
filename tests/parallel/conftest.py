"""Fixtures for tests/parallel; the mpirun helpers live in parallel_mpirun.py."""
import pytest

from parallel_mpirun import run_mpi


def pytest_configure(config):
    # scripts/test selects these phases; registered here so pytest knows them.
    config.addinivalue_line("markers", "ranks: launches mpirun with 3 or 4 ranks")


@pytest.fixture
def mpirun():
    return run_mpi
