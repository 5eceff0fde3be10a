"""Parallel reading of a run's snapshots for the scenes' post-processing (docs/output.md
"Post-processing at scale").

``open_blocks(run_dir) -> BlockRun``: the run's complete snapshots (steps, times) and the
reads each rank does for its own share, so no rank holds more than its part of a snapshot:

* ``read_block(i, fields)`` (collective): this rank's block of global ids
  [n_ids r/P, n_ids (r+1)/P) of snapshot i, only the named datasets. Rows are ids, so the
  block is the same id range in every snapshot; a compact snapshot (particles have left,
  ``Snapshot.compact``) holds that id range in the rows its ascending ``id`` dataset gives,
  found by bisection (log2 n single-element reads). Each rank reads its hyperslab
  independently (an empty block must not be a collective transfer); a file of at least
  MPIO_MIN_BYTES is opened by all ranks together with h5py's 'mpio' driver, a smaller one by
  every rank itself;
* ``read_ids(i, fields, ids)``: a few rows by id, on this rank alone (tracked particles);
* ``read_sample(i, fields, max_rows)``: every k-th row, at most max_rows, this rank alone (plots);
* ``mine(n)``, ``gather``, ``bcast``, ``history()``: the snapshots this rank handles, small
  results to rank 0, rank 0's history.csv on every rank;
* ``reducer``: min / max / sum over the ranks (``parallel.reductions.Reducer``, or
  ``LocalReducer`` on one rank), for the analyses' block reductions.

``run_collective(comm, fn, *args)`` runs fn (a scene's ``postprocess``) on every rank with
``open_blocks`` bound to comm; outside it ``open_blocks`` is serial (one rank, the whole run).
A scene's ``postprocess(run_dir, job)`` has no communicator argument (scenes/base.py), hence
the scoped binding.
"""
from __future__ import annotations

import contextlib
import contextvars
import csv
import math
import os
import time
import warnings

import h5py
import numpy as np

from .metadata import read_attrs
from .reader import Snapshot, snapshot_files

FAILED_RANK_WAIT_S = 120.0    # a rank whose post-processing raised waits this long for the others
MPIO_MIN_BYTES = 256 << 20    # snapshot files from this size are opened with the 'mpio' driver


def _as_reduced(x):
    """x as Reducer returns it: float64 / int64 array, a 0-d input as a numpy scalar."""
    a = np.asarray(x)
    kind = a.dtype.kind
    out = np.array(a, dtype=np.float64 if kind == "f" else np.int64 if kind in "iub" else a.dtype)
    return out[()] if out.ndim == 0 else out


class LocalReducer:
    """``parallel.reductions.Reducer`` of one rank: min / max / sum of one operand (no MPI)."""

    def min(self, x):
        return _as_reduced(x)

    max = sum = min


class PostprocessError(Exception):
    """Raised on every rank together (a read failed on some rank), so every rank leaves the
    post-processing at the same point and the run records the message instead of hanging."""


class BlockRun:
    """A run's snapshots read in parallel (module doc). ``comm`` None: one rank."""

    def __init__(self, files, comm=None):
        self.comm = comm if comm is not None and comm.Get_size() > 1 else None
        self.rank = 0 if self.comm is None else self.comm.Get_rank()
        self.size = 1 if self.comm is None else self.comm.Get_size()
        self.root = self.rank == 0
        if self.comm is None:
            self.reducer = LocalReducer()
        else:
            from ..parallel.context import ParallelContext
            from ..parallel.reductions import Reducer
            self.reducer = Reducer(ParallelContext(self.comm))
        self.stats = {"blocks_read": 0, "rows_read": 0, "bytes_read": 0, "read_seconds": 0.0}
        self.skipped = []
        recs = []
        for p in files[self.rank::self.size]:      # each rank opens its share for the attributes
            try:
                with h5py.File(p, "r", locking=False) as f:
                    recs.append((int(f.attrs["step"]), float(f.attrs["t"]), p))
            except (OSError, KeyError) as exc:      # one bad file must not hide the others
                self.skipped.append((p, str(exc)))
        if self.comm is not None:
            recs = [r for part in self.comm.allgather(recs) for r in part]
            self.skipped = [s for part in self.comm.allgather(self.skipped) for s in part]
        for p, why in self.skipped:
            if self.root:
                warnings.warn(f"{p}: unreadable snapshot skipped ({why})", stacklevel=3)
        recs.sort()
        self.files = [r[2] for r in recs]
        self.steps = np.array([r[0] for r in recs], dtype=np.int64)     # [snapshot]
        self.times = np.array([r[1] for r in recs], dtype=np.float64)   # [snapshot] s
        self._names = {}

    def __len__(self):
        return len(self.files)

    # -- small collective helpers ------------------------------------------------
    def mine(self, n):
        """Indices of range(n) this rank handles (round robin)."""
        return range(self.rank, n, self.size)

    def gather(self, obj):
        """[obj of every rank] on rank 0, None elsewhere (pickled: small objects only)."""
        return [obj] if self.comm is None else self.comm.gather(obj, root=0)

    def bcast(self, obj):
        return obj if self.comm is None else self.comm.bcast(obj, root=0)

    def check(self, exc):
        """Collective: raise PostprocessError on every rank if ``exc`` (None: fine) is set on any."""
        msg = None if exc is None else f"rank {self.rank}: {type(exc).__name__}: {exc}"
        if self.comm is not None:
            msgs = [m for m in self.comm.allgather(msg) if m]
            msg = msgs[0] if msgs else None
        if msg:
            raise PostprocessError(msg)

    def history(self, run_dir):
        """history.csv (``read_history_csv``), read on rank 0 and broadcast."""
        hist, exc = None, None
        if self.root:
            try:
                hist = read_history_csv(run_dir)
            except (OSError, ValueError) as e:
                exc = e
        if self.comm is not None:
            hist, exc = self.comm.bcast((hist, exc), root=0)
        if exc is not None:
            raise exc
        return hist

    # -- what a snapshot holds -----------------------------------------------------
    def names(self, i):
        """Dataset names of snapshot i (rank 0 opens it, every rank gets the list)."""
        if i not in self._names:
            names, exc = None, None
            if self.root:
                try:
                    with h5py.File(self.files[i], "r", locking=False) as f:
                        names = sorted(k for k in f.keys() if isinstance(f[k], h5py.Dataset))
                except OSError as e:
                    exc = e
            self.check(exc)
            self._names[i] = self.bcast(names)
        return self._names[i]

    # -- reads -------------------------------------------------------------------
    def id_block(self, n_ids):
        """[lo, hi) of the global ids this rank's blocks hold."""
        return (n_ids * self.rank) // self.size, (n_ids * (self.rank + 1)) // self.size

    def read_block(self, i, fields):
        """Collective: Snapshot of this rank's id block of snapshot i (rows ascending in id),
        only ``fields`` (those the file has; ``id`` always)."""
        t0 = time.perf_counter()
        data, attrs, exc = {}, {}, None
        path = self.files[i]
        try:
            with self._open_all(path) as f:
                attrs = read_attrs(f)
                n = int(f["id"].shape[0])
                lo, hi = self.id_block(int(attrs.get("n_ids", n)))
                if attrs.get("rows", "id") == "compact":     # rows of the present ids, ascending
                    lo, hi = _lower_bound(f["id"], lo, n), _lower_bound(f["id"], hi, n)
                else:
                    lo, hi = min(lo, n), min(hi, n)
                for k in dict.fromkeys(["id", *fields]):
                    if k in f:
                        data[k] = f[k][lo:hi]
        except (OSError, KeyError, ValueError) as e:
            exc = OSError(f"{path}: unreadable snapshot: {e}")
        self.check(exc)
        self._count(data, t0)
        return Snapshot(data, attrs)

    def read_ids(self, i, fields, ids):
        """This rank alone: ``fields`` of the rows of ``ids`` [k] of snapshot i, in the order of
        ``ids``, and the found mask [k] (an id not in the snapshot: NaN / -1 rows)."""
        t0 = time.perf_counter()
        ids = np.asarray(ids, dtype=np.int64)
        with h5py.File(self.files[i], "r", locking=False) as f:
            n = int(f["id"].shape[0])
            if f.attrs.get("rows", "id") == "compact":
                rows = np.array([_lower_bound(f["id"], d, n) for d in ids], dtype=np.int64)
                found = np.array([r < n and int(f["id"][r]) == d for r, d in zip(rows, ids)], dtype=bool)
            else:
                rows, found = ids.copy(), (ids >= 0) & (ids < n)
            want = np.unique(rows[found])              # h5py point reads need increasing rows
            at = np.searchsorted(want, rows)
            data = {}
            for k in fields:
                ds = f[k]
                got = ds[want] if len(want) else np.zeros((0, *ds.shape[1:]), ds.dtype)
                fill = np.nan if got.dtype.kind == "f" else -1
                out = np.full((len(ids), *ds.shape[1:]), fill, dtype=got.dtype)
                out[found] = got[at[found]]
                data[k] = out
        self._count(data, t0, block=False)
        return data, found

    def read_sample(self, i, fields, max_rows):
        """This rank alone: every k-th row of snapshot i, k = ceil(rows / max_rows) (all rows
        when there are at most max_rows): a bounded picture of a large snapshot."""
        t0 = time.perf_counter()
        with h5py.File(self.files[i], "r", locking=False) as f:
            n = int(f["id"].shape[0])
            k = max(1, math.ceil(n / max(1, int(max_rows))))
            data = {name: f[name][::k] for name in fields if name in f}
            attrs = read_attrs(f)
        self._count(data, t0, block=False)
        return Snapshot(data, attrs)

    def _open_all(self, path):
        # the 'mpio' driver (a collective open, metadata read once) pays for large files on a
        # parallel file system; for small ones it costs 6-12 ms more per file than every rank
        # opening it itself (local disk, 2 ranks: 8.8 vs 2.8 ms for 28 kB, 19 vs 8 ms for 2.8 MB)
        if self.comm is not None and h5py.get_config().mpi and os.path.getsize(path) >= MPIO_MIN_BYTES:
            return h5py.File(path, "r", driver="mpio", comm=self.comm, locking=False)
        return h5py.File(path, "r", locking=False)

    def _count(self, data, t0, block=True):
        self.stats["read_seconds"] += time.perf_counter() - t0
        self.stats["bytes_read"] += int(sum(a.nbytes for a in data.values()))
        if block:
            self.stats["blocks_read"] += 1
        self.stats["rows_read"] += max((len(a) for a in data.values()), default=0)

    _PER_RANK = ("blocks_read", "bytes_read", "read_seconds", "rows_read")

    def totals(self):
        """Collective: the read counters summed over the ranks and rank 0's own; the others
        (the same on every rank: snapshots taken from the history or computed) as they are."""
        tot = np.atleast_1d(self.reducer.sum(np.array([float(self.stats[k]) for k in self._PER_RANK])))
        out = {f"{k}_all_ranks": (float(v) if k.endswith("seconds") else int(v))
               for k, v in zip(self._PER_RANK, tot)}
        out.update({f"{k}_rank0": self.bcast(self.stats[k]) for k in ("bytes_read", "read_seconds")})
        out.update({k: v for k, v in self.stats.items() if k not in self._PER_RANK})
        out["ranks"] = self.size
        return out


def _lower_bound(ds, value, n):
    """First row r of the ascending 1-D dataset ds [n] with ds[r] >= value (n if none)."""
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if int(ds[mid]) < value:
            lo = mid + 1
        else:
            hi = mid
    return lo


class History(dict):
    """{column: [row] float array}. Without rows (no columns at all) every column reads as an
    empty array, so a run shorter than the recorder's interval has empty series; with rows, a
    column it does not have is a KeyError as for any dict (an older run's history)."""

    def __missing__(self, key):
        if self:
            raise KeyError(key)
        return np.zeros(0)


def read_history_csv(run_dir):
    """history.csv of a run folder as a History {column: [row] float array} (empty without rows,
    or without the file: a run shorter than the recorder's interval writes none); an empty cell
    (a column the row's writer did not have) reads as NaN."""
    path = os.path.join(run_dir, "history.csv")
    if not os.path.exists(path):
        return History()
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return History()
    return History({k: np.array([float(r[k]) if r.get(k) not in (None, "") else np.nan for r in rows])
                    for k in rows[0]})


class _Scope:
    """The post-processing in progress: its communicator and the runs it opened."""

    def __init__(self, comm):
        self.comm = comm
        self.runs = []


_SCOPE = contextvars.ContextVar("mpigran_postprocess", default=None)


def open_blocks(run_dir) -> BlockRun:
    """The run folder's snapshots, read by the ranks of the post-processing in progress
    (``run_collective``), else by this process alone."""
    scope = _SCOPE.get()
    run = BlockRun(snapshot_files(os.fspath(run_dir)), None if scope is None else scope.comm)
    if scope is not None:
        scope.runs.append(run)
    return run


@contextlib.contextmanager
def collective(comm):
    """Bind ``open_blocks`` to comm (None: serial) for the body, which every rank runs; yields
    the scope (its ``runs``: the BlockRuns opened)."""
    scope = _Scope(comm)
    token = _SCOPE.set(scope)
    try:
        yield scope
    finally:
        _SCOPE.reset(token)


def _stats(scope, seconds):
    """Collective: the read counters of the scope's runs (summed over its runs), wall seconds."""
    out = {}
    for run in scope.runs:
        for k, v in run.totals().items():
            out[k] = v if k == "ranks" else out.get(k, 0) + v
    out["seconds"] = seconds
    return out


def run_collective(comm, fn, *args):
    """fn(*args) on every rank of comm with ``open_blocks`` bound to it -> (result, error, stats).

    error is None or "Type: message", the same on every rank; stats: what the post-processing
    read (``BlockRun.totals``) and its wall time. An exception raised on every rank (a
    ``PostprocessError``, or one raised by all from reduced data) is recorded like a serial
    run's; one raised on some ranks only leaves the others waiting inside a collective of
    comm, so the failed ranks give them FAILED_RANK_WAIT_S on a duplicate communicator (no
    message on comm can match it) and then abort the job: never a hang.
    """
    t0 = time.perf_counter()
    if comm is None or comm.Get_size() == 1:
        try:
            with collective(None) as scope:
                out = fn(*args)
            return out, None, _stats(scope, time.perf_counter() - t0)
        except Exception as exc:            # the run's data stay; say why the analysis failed
            return None, f"{type(exc).__name__}: {exc}", {}
    from mpi4py import MPI
    side = comm.Dup()
    err = None
    try:
        with collective(comm) as scope:
            out = fn(*args)
    except Exception as exc:
        out, err = None, exc
    flag = np.array([comm.Get_size() if err is None else comm.Get_rank()], dtype=np.int64)
    first = np.empty(1, dtype=np.int64)
    req = side.Iallreduce(flag, first, op=MPI.MIN)    # lowest failed rank, or size: none
    if err is None:
        req.Wait()
    else:
        t_give_up = time.monotonic() + FAILED_RANK_WAIT_S
        while not req.Test():
            if time.monotonic() > t_give_up:       # the others are stuck in a collective of comm
                from ..parallel.context import ParallelContext
                from ..parallel.errors import report_and_abort
                report_and_abort(ParallelContext(comm), err)
            time.sleep(0.01)
    msg = None
    if int(first[0]) < comm.Get_size():
        msg = side.bcast(None if err is None else f"{type(err).__name__}: {err}", root=int(first[0]))
    side.Free()
    if msg is not None:
        return None, msg, {}
    return out, None, _stats(scope, time.perf_counter() - t0)
