"""Checkpoint / restart files (docs/output.md, "Checkpoints").

``<run>/checkpoints/ckpt_<step:08d>.h5`` holds every evolved field at full
dtype (no precision cast: a restart must be bit-identical), in rank-major
order: rank r's particles occupy rows ``rank_offsets[r]:rank_offsets[r+1]``
in that rank's local row order, and ``owner`` [N] records the rank. A restart
with the same rank count gives each rank exactly its previous rows in the
previous order; with another rank count each rank gets a contiguous block of
rows and the caller re-decomposes and migrates.

Written collectively to a hidden temporary file, renamed by rank 0 after all
ranks closed it; then ``checkpoints/latest`` (text: the file name) is
replaced atomically, so ``latest`` always names a complete checkpoint.
"""
from __future__ import annotations

import json
import os
import re
import time

import h5py
import numpy as np

from .metadata import provenance, read_attrs, to_json, write_attrs
from .snapshots import collective_dxpl, require_space, row_bytes, write_rows

CKPT_DIR = "checkpoints"
LATEST = "latest"
FORMAT = "mpigran-checkpoint"
FORMAT_VERSION = 1
_CKPT_RE = re.compile(r"^ckpt_(\d{8})\.h5$")


def checkpoint_name(step: int) -> str:
    return f"ckpt_{int(step):08d}.h5"


def _replace_text(path, text):
    tmp = os.path.join(os.path.dirname(path), "." + os.path.basename(path) + ".tmp")
    with open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def write_checkpoint(comm, path, step, t, dt, ids, fields: dict, local_order=None,
                     decomposition: dict | None = None, state: dict | None = None,
                     keep: int | None = None) -> dict:
    """Write a checkpoint of the run in folder ``path`` (collective).

    ids [n_owned] int64; fields[name] [n_owned, ...] any shape/dtype (all
    evolved fields). local_order [n_owned]: the local row index of each
    given row (default: rows are already in local order). decomposition and
    state must be JSON-able and identical on all ranks. ``keep`` > 0 deletes
    all but the newest ``keep`` checkpoints. Returns {"path", "bytes", "seconds"}.
    """
    t0 = time.perf_counter()
    rank, size = comm.Get_rank(), comm.Get_size()
    ids = np.asarray(ids, dtype=np.int64)  # [n_owned]
    n_loc = ids.shape[0]
    order = (np.arange(n_loc) if local_order is None
             else np.argsort(np.asarray(local_order), kind="stable"))
    counts = np.array(comm.allgather(n_loc), dtype=np.int64)  # [rank]
    offsets = np.concatenate(([0], np.cumsum(counts)))  # [rank + 1]
    n_glob = int(offsets[-1])
    start = np.array([offsets[rank]], np.int64)
    length = np.array([n_loc], np.int64)

    names = sorted(fields)
    desc = [(k, np.asarray(fields[k]).shape[1:], np.asarray(fields[k]).dtype.str) for k in names]
    if comm.bcast(desc, root=0) != desc:
        raise ValueError(f"checkpoint {step}: ranks disagree on fields/shapes/dtypes")
    for k in names:
        if np.asarray(fields[k]).shape[0] != n_loc:
            raise ValueError(f"checkpoint field {k!r}: {np.asarray(fields[k]).shape[0]} rows, ids {n_loc}")

    cdir = os.path.join(os.path.abspath(path), CKPT_DIR)
    if rank == 0:
        os.makedirs(cdir, exist_ok=True)
    comm.Barrier()
    final = os.path.join(cdir, checkpoint_name(step))
    tmp = os.path.join(cdir, "." + checkpoint_name(step) + ".tmp")
    # id, owner, local_index per row beside the fields; rank_offsets
    require_space(comm, final, n_glob * (20 + sum(row_bytes(s, d) for _, s, d in desc)) + 8 * (size + 1))
    dxpl = collective_dxpl()
    with h5py.File(tmp, "w", driver="mpio", comm=comm) as f:
        write_attrs(f, {"format": FORMAT, "format_version": FORMAT_VERSION,
                        "step": int(step), "t": float(t), "dt": float(dt),
                        "n_particles": n_glob, **provenance(comm),
                        "state": to_json(state or {}),
                        "decomposition": to_json(decomposition or {})})
        # rank 0's rows in a collective write like every dataset (no independent raw-data write)
        d = f.create_dataset("rank_offsets", shape=offsets.shape, dtype=offsets.dtype)
        mine = offsets if rank == 0 else offsets[:0]
        write_rows(d, np.zeros(1, np.int64), np.array([len(mine)], np.int64), mine, dxpl)
        local = {"id": ids[order],
                 "owner": np.full(n_loc, rank, dtype=np.int32),
                 "local_index": np.arange(n_loc, dtype=np.int64)}
        for k, arr in local.items():
            d = f.create_dataset(k, shape=(n_glob,), dtype=arr.dtype)
            write_rows(d, start, length, arr, dxpl)
        g = f.create_group("fields")
        for k, shape, dt in desc:
            d = g.create_dataset(k, shape=(n_glob, *shape), dtype=np.dtype(dt))
            write_rows(d, start, length, np.asarray(fields[k])[order], dxpl)
    comm.Barrier()  # all ranks closed the file
    nbytes = 0
    if rank == 0:
        os.replace(tmp, final)
        _replace_text(os.path.join(cdir, LATEST), checkpoint_name(step) + "\n")
        nbytes = os.path.getsize(final)
        if keep:
            old = sorted(p for p in os.listdir(cdir) if _CKPT_RE.match(p))
            for p in old[:-int(keep)]:
                if p != checkpoint_name(step):
                    os.remove(os.path.join(cdir, p))
    nbytes = comm.bcast(nbytes, root=0)
    return {"path": final, "bytes": int(nbytes), "seconds": time.perf_counter() - t0}


def resolve_checkpoint(path) -> str:
    """Run folder, its checkpoints/ folder, the ``latest`` pointer itself, or a checkpoint file."""
    path = os.path.abspath(os.fspath(path))
    if os.path.isfile(path) and os.path.basename(path) == LATEST:
        path = os.path.dirname(path)
    if os.path.isfile(path):
        return path
    cdir = path if os.path.isfile(os.path.join(path, LATEST)) else os.path.join(path, CKPT_DIR)
    latest = os.path.join(cdir, LATEST)
    if not os.path.isfile(latest):
        raise FileNotFoundError(f"no checkpoint at {path!r} (missing {latest})")
    with open(latest) as fh:
        return os.path.join(cdir, fh.read().strip())


def read_checkpoint(comm, path):
    """Read a checkpoint (collective) -> (meta, ids [n], fields {name: [n, ...]}).

    Same rank count as written: each rank gets its previous particles in its
    previous local order (meta["same_layout"] True). Otherwise rank r gets
    the contiguous rows [N r / P, N (r+1) / P) and must migrate them.
    meta: step, t, dt, state, decomposition, n_particles, n_ranks_written, file.
    """
    rank, size = comm.Get_rank(), comm.Get_size()
    fname = resolve_checkpoint(path) if rank == 0 else None
    fname = comm.bcast(fname, root=0)
    with h5py.File(fname, "r", driver="mpio", comm=comm) as f:
        a = read_attrs(f)
        if a.get("format") != FORMAT:
            raise ValueError(f"{fname} is not an mpigran checkpoint")
        n_glob = int(a["n_particles"])
        same = int(a["n_ranks"]) == size
        if same:
            offsets = f["rank_offsets"][()]
            lo, hi = int(offsets[rank]), int(offsets[rank + 1])
        else:
            lo, hi = n_glob * rank // size, n_glob * (rank + 1) // size
        ids = f["id"][lo:hi]
        fields = {k: f["fields"][k][lo:hi] for k in sorted(f["fields"].keys())}
    meta = {"step": int(a["step"]), "t": float(a["t"]), "dt": float(a["dt"]),
            "state": json.loads(a["state"]), "decomposition": json.loads(a["decomposition"]),
            "n_particles": n_glob, "n_ranks_written": int(a["n_ranks"]),
            "same_layout": same, "file": fname,
            "mpigran_version": a.get("mpigran_version", ""), "git_hash": a.get("git_hash", "")}
    return meta, ids, fields
