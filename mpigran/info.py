"""Environment report for `mpigran info` and the run log header.

Each dependency is imported lazily and guarded, so the report still works
(and says what is missing) on a half-built environment.
"""
import os
import platform
import subprocess
import sys

from .version import __version__


def _version(module):
    try:
        mod = __import__(module)
    except Exception as exc:   # ImportError, or a broken build raising something else
        return f"not available ({type(exc).__name__}: {exc})"
    return getattr(mod, "__version__", "unknown")


def git_state():
    """Short commit hash of the source tree, '+dirty' if it has uncommitted changes; '' outside git."""
    from .io.metadata import git_hash
    commit = git_hash()
    if not commit:
        return ""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        st = subprocess.run(["git", "-C", here, "status", "--porcelain", "--untracked-files=no", "--", "."],
                            capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return commit
    return commit + ("+dirty" if st.returncode == 0 and st.stdout.strip() else "")


def environment(initialize_mpi=True):
    """Dict of versions: mpigran, git, python, numpy, numba, mpi4py, mpi, h5py, hdf5, cores."""
    env = {"mpigran": __version__, "git": git_state() or "unknown",
           "python": f"{platform.python_implementation()} {platform.python_version()} ({sys.executable})",
           "numpy": _version("numpy"), "numba": _version("numba"), "scipy": _version("scipy")}
    try:
        from .parallel.mpiinfo import mpi_library_version
        env["mpi4py"], env["mpi_standard"], env["mpi_library"] = mpi_library_version(initialize_mpi)
    except Exception as exc:
        env["mpi4py"] = env["mpi_standard"] = env["mpi_library"] = f"not available ({exc})"
    try:
        import h5py
        env["h5py"] = h5py.__version__
        env["h5py_parallel"] = bool(h5py.get_config().mpi)
        env["hdf5"] = h5py.version.hdf5_version
    except Exception as exc:
        env["h5py"] = f"not available ({exc})"
        env["h5py_parallel"] = False
        env["hdf5"] = "unknown"
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    env["cores"] = f"{os.cpu_count()} (usable by this process: {affinity or os.cpu_count()})"
    return env


def mpi_vendor(env):
    """First line, short form of the MPI library string ('Open MPI v4.1.4')."""
    return env["mpi_library"].split(",")[0].strip()


def format_environment(env):
    rows = [("mpigran", f"{env['mpigran']} (git {env['git']})"), ("python", env["python"]),
            ("numpy", env["numpy"]), ("numba", env["numba"]), ("scipy", env["scipy"]),
            ("mpi4py", env["mpi4py"]), ("MPI", f"{env['mpi_library']} (standard {env['mpi_standard']})"),
            ("h5py", f"{env['h5py']} (parallel HDF5: {'yes' if env['h5py_parallel'] else 'no'})"),
            ("HDF5", env["hdf5"]), ("cores", env["cores"])]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
