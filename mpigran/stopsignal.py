"""SIGTERM / SIGUSR1 during start-up: remembered, not fatal (issue 16 item 19).

A batch system's time-limit warning (Slurm ``--signal=USR1@N``) or a SIGTERM can
reach a rank while it is still starting: imports, MPI start, the run-folder
checks, the scene, the Numba kernels -- several seconds. The simulation's own
handler (``schedule.SignalFlag``) exists only once the particles are built;
before it, SIGUSR1's default action ended the rank (status 138) without a
checkpoint. ``install()`` is the first thing ``mpigran run`` does (in
``python -m mpigran`` before the command line is even parsed, and in
``cli.main``); it only records the signal. The simulation takes it over with
``take()`` and stops at its first step boundary with a checkpoint and exit 0,
as for a signal during the run. Standard library only, so it costs nothing to
import first. What it cannot cover: the interpreter's own start (tens of
milliseconds before mpigran's first line runs).
"""
import signal

STOP_SIGNALS = (signal.SIGTERM, signal.SIGUSR1)
_pending = 0
_installed = False


def _record(signum, frame):
    global _pending
    _pending = signum


def install():
    """Record SIGTERM / SIGUSR1 from now on (idempotent; a no-op outside the main thread)."""
    global _installed
    if _installed:
        return
    for s in STOP_SIGNALS:
        try:
            signal.signal(s, _record)
        except (ValueError, OSError):      # not in the main thread: leave the defaults
            return
    _installed = True


def take():
    """The signal received since ``install()`` (0: none); clears it."""
    global _pending
    s, _pending = _pending, 0
    return s
