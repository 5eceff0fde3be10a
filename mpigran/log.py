"""Rank-aware run log: only rank 0 writes; ``--log FILE`` tees to a file.

A ``Log`` is an object passed to whoever reports (no global logger), so a
test or a library caller can have its own, silent or pointed at a buffer.
"""
import sys
import time


def _duration(seconds):
    """'1h02m03s' / '4m05s' / '6.0s'."""
    if seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m{s % 60:02d}s"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{seconds:.1f}s"


class Log:
    """Log(rank, quiet=False, file=None, stream=None).

    ``quiet`` silences the terminal (stdout) but not the file; warnings and
    errors always reach stderr. ``file`` is a path (opened for append) or an
    open text file. Ranks other than 0 discard everything except
    ``error(..., all_ranks=True)``.
    """

    def __init__(self, rank, quiet=False, file=None, stream=None):
        self.rank = rank
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stdout
        self._own_file = isinstance(file, (str, bytes)) or hasattr(file, "__fspath__")
        self.file = None
        if rank == 0 and file is not None:
            self.file = open(file, "a", encoding="utf-8") if self._own_file else file

    @property
    def active(self):
        return self.rank == 0

    def _emit(self, text, stream):
        if self.rank != 0:
            return
        if stream is not None:
            print(text, file=stream, flush=True)
        if self.file is not None:
            print(text, file=self.file, flush=True)

    def info(self, text):
        self._emit(text, None if self.quiet else self.stream)

    def warn(self, text):
        self._emit(f"warning: {text}", sys.stderr)

    def error(self, text, all_ranks=False):
        """Rank 0 only by default (collective errors print once); ``all_ranks=True`` for an
        error only this rank knows about (it goes to stderr; the file is rank 0's)."""
        if all_ranks and self.rank != 0:
            print(f"error: {text}", file=sys.stderr, flush=True)
        else:
            self._emit(f"error: {text}", sys.stderr)

    def header(self, job, nparticles, nranks, env_info):
        """Provenance and job summary at the start of a run (env_info: mpigran.info.environment())."""
        from .info import mpi_vendor
        from .jobfile import summary
        e = env_info
        lines = [
            f"mpigran {e['mpigran']} (git {e['git']})  started {time.strftime('%Y-%m-%d %H:%M:%S')}",
            f"  ranks {nranks}; MPI {mpi_vendor(e)} (standard {e['mpi_standard']}, mpi4py {e['mpi4py']})",
            f"  h5py {e['h5py']} parallel: {'yes' if e['h5py_parallel'] else 'no'} (HDF5 {e['hdf5']}); "
            f"numba {e['numba']}; numpy {e['numpy']}",
            f"  job {summary(job)}",
            f"  particles {nparticles}",
        ]
        for w in job.get("_warnings", ()):
            self.warn(w)
        self.info("\n".join(lines))

    def progress(self, step, t, dt, t_end, wall_elapsed, particle_steps_per_s, t_start=0.0,
                 t_wall0=None):
        """One line: step, t, dt, % done, wall time, ETA (from the mean rate so far).

        t_wall0: simulated time when the wall clock started (a restart's t), so the
        ETA uses the simulated time advanced in ``wall_elapsed`` only.
        """
        frac = (t - t_start) / (t_end - t_start) if t_end > t_start else 0.0
        t0 = t_start if t_wall0 is None else t_wall0
        done = t - t0
        eta = wall_elapsed * (t_end - t) / done if done > 0 else float("inf")
        self.info(f"step {step:8d}  t {t:.6g} s  dt {dt:.3e} s  {100.0 * frac:5.1f}%  "
                  f"wall {_duration(wall_elapsed)}  ETA {_duration(max(eta, 0.0))}  "
                  f"{particle_steps_per_s:.3g} particle-steps/s")

    def close(self):
        if self.file is not None and self._own_file:
            self.file.close()
        self.file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
