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
