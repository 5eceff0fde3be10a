"""MPI library identification for `mpigran info` and the log header.

Lives under parallel/ because mpi4py may be imported only here and in io/.
"""


def mpi_library_version(initialize=True):
    """(mpi4py version, MPI standard 'major.minor', library version string).

    ``initialize=False`` (only for a process that will not use MPI, e.g.
    `mpigran info`) skips MPI_Init: MPI_Get_version and MPI_Get_library_version
    may be called before it (MPI-3 standard, section 8.1.1).
    """
    import mpi4py
    import sys
    if not initialize and "mpi4py.MPI" not in sys.modules:
        mpi4py.rc.initialize = False
        mpi4py.rc.finalize = False
    from mpi4py import MPI
    major, minor = MPI.Get_version()
    return mpi4py.__version__, f"{major}.{minor}", MPI.Get_library_version().rstrip("\x00").strip()
