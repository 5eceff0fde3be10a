"""Turn an exception on one rank into the end of the whole job, never a hang.

Without this, a rank that raises exits while the others wait forever in the
next collective. ``abort_on_error`` / ``run_guarded`` print
"[rank r] <traceback>" to stderr, flush, and call ``comm.Abort(1)``.
"""
from __future__ import annotations

import contextlib
import sys
import traceback

# Exit status of `mpigran` (README "Exit status and failures").
EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_STOPPED, EXIT_IO = 0, 1, 2, 3, 4


class CollectiveError(Exception):
    """Raised on every rank together (decided on one rank's finding shared by broadcast or a
    reduction), so the run ends with one message and ``exit_status`` instead of an abort."""
    exit_status = EXIT_IO


def report_and_abort(ctx, exc: BaseException, code: int = 1):
    """Print exc with its traceback, every line prefixed by the rank; then Abort."""
    lines = traceback.format_exception(type(exc), exc, exc.__traceback__)
    text = "".join(lines)
    prefix = f"[rank {ctx.rank}] "
    sys.stdout.flush()
    sys.stderr.write("".join(prefix + ln + "\n" for ln in text.rstrip("\n").split("\n")))
    sys.stderr.flush()
    ctx.comm.Abort(code)


@contextlib.contextmanager
def abort_on_error(ctx):
    """``with abort_on_error(ctx): ...`` aborts the job if the body raises.

    SystemExit(0) passes through (a normal exit); any other exit code aborts.
    """
    try:
        yield
    except SystemExit as e:
        if e.code not in (None, 0):
            report_and_abort(ctx, e, code=e.code if isinstance(e.code, int) else 1)
        raise
    except BaseException as e:                  # KeyboardInterrupt too: never hang
        report_and_abort(ctx, e)


def run_guarded(ctx, fn, *args, **kwargs):
    """Call fn(*args, **kwargs); on an exception print it and abort every rank."""
    with abort_on_error(ctx):
        return fn(*args, **kwargs)
