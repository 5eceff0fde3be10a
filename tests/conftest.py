import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def pytest_collection_modifyitems(config, items):
    # tests/io builds its fixtures with mpirun at 2-3 ranks: run them in the MPI phase.
    for item in items:
        path = str(item.fspath)
        if os.sep + "io" + os.sep in path[len(HERE):] and not any(
                m.name in ("mpi", "ranks") for m in item.iter_markers()):
            item.add_marker(pytest.mark.mpi)


@pytest.fixture(autouse=True)
def _raise_instead_of_abort(monkeypatch):
    """A job run in the pytest process (size-1 COMM_WORLD) that raises must fail its test, not
    MPI_Abort the whole session (which ends pytest with exit 1 and no report of the rest).
    Runs under mpirun are subprocesses and keep the real abort."""
    from mpigran.parallel import errors

    def reraise(ctx, exc, code=1):
        raise exc
    monkeypatch.setattr(errors, "report_and_abort", reraise)
