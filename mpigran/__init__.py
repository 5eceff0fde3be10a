"""mpigran: MPI-parallel SPH for granular media (Peng et al. 2016 unified model)."""
from .version import __version__


def open_run(path):
    """Open a run's output folder or snapshot file for reading (see docs/output.md)."""
    from .io.reader import open_run as _open_run
    return _open_run(path)
