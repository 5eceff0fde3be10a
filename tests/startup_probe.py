"""Find a run's rank processes and tell whether they are still in start-up (Linux /proc).

Used by the start-up signal tests (issue 16 item 19): a rank "catches" a signal when its
SigCgt mask has it (a handler is installed); it is still "before MPI" while libmpi is not yet
mapped into it (mpi4py / parallel h5py load it seconds after the interpreter starts, after
numpy and the Numba kernels).
"""
import os
import time


def rank_pids(marker):
    """Pids of python processes running ``mpigran run`` with ``marker`` among their arguments
    (e.g. ``output.path=...``); launchers (mpirun, srun, the batch shell) excluded."""
    pids = []
    for d in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{d}/cmdline", "rb") as fh:
                argv = fh.read().decode(errors="replace").split("\0")
        except OSError:
            continue
        if marker in argv and "run" in argv and "mpigran" in argv \
                and os.path.basename(argv[0]).startswith("python"):
            pids.append(int(d))
    return pids


def catches(pid, sig):
    try:
        with open(f"/proc/{pid}/status") as fh:
            mask = next(ln for ln in fh if ln.startswith("SigCgt:")).split()[1]
        return bool(int(mask, 16) & (1 << (int(sig) - 1)))
    except (OSError, StopIteration, ValueError):
        return False


def mpi_loaded(pid):
    try:
        with open(f"/proc/{pid}/maps") as fh:
            return "libmpi" in fh.read()
    except OSError:
        return False


def wait_catching_before_mpi(marker, n, sig, timeout, alive=lambda: True):
    """Wait until all ``n`` ranks catch ``sig``; each must do so before it loads libmpi (else
    AssertionError: the stop handler comes too late in start-up). Returns their pids."""
    deadline = time.monotonic() + timeout
    while True:
        assert alive(), "the run ended before its ranks were seen"
        pids = rank_pids(marker)
        late = [p for p in pids if mpi_loaded(p) and not catches(p, sig)]
        assert not late, (f"ranks {late} loaded MPI before catching signal {int(sig)}: "
                          f"the stop handler is not installed first thing in start-up")
        if len(pids) == n and all(catches(p, sig) for p in pids):
            return pids
        assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {n} ranks"
        time.sleep(0.01)
