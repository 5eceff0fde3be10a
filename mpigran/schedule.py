"""When things happen in the step loop: the landing step, the MLS filter's schedule, the end
test and the stop signals. Pure functions of the clock and one signal flag (no MPI)."""
from __future__ import annotations

import math
import signal

from .stopsignal import take as startup_signal


class SignalFlag:
    """SIGTERM / SIGUSR1 -> checkpoint at the next step boundary, exit 0."""

    def __init__(self):
        self.raised = 0
        for s in (signal.SIGTERM, signal.SIGUSR1):
            try:
                signal.signal(s, self._handler)
            except (ValueError, OSError):   # not in the main thread
                pass
        self.raised = self.raised or startup_signal()   # one received in start-up (stopsignal.py)

    def _handler(self, signum, frame):
        self.raised = signum


def landing_step(dt, rest):
    """dt, or the rest of the way to a target time when that is at most dt (1 + 1e-6): the step
    lands on the target instead of leaving a round-off remainder for a spurious extra step of
    ~1e-12 s (which used to write the final snapshot twice)."""
    return rest if rest <= dt * (1.0 + 1e-6) else dt


def filter_due(t, dt, step, period, every):
    """MLS filter after the step that ended at t? Each time t crosses a multiple of ``period``
    (s) when that is > 0 (a fixed physical period: chi then changes the time step only, and a
    function of t is restart-exact), else every ``every`` steps (0: never)."""
    if period > 0:
        return math.floor(t / period + 1e-9) > math.floor((t - dt) / period + 1e-9)
    return every > 0 and step % every == 0


def steps_remain(t, t_end):
    """Another step before t_end? (t within 1e-12 relative of t_end counts as there)."""
    return t < t_end - 1e-12 * max(1.0, abs(t_end))
