"""File-level metadata shared by snapshots and checkpoints (docs/output.md).

Every rank must pass identical values: HDF5 attribute writes under the
'mpio' driver are collective metadata operations.
"""
from __future__ import annotations

import json
import os
import subprocess
from functools import lru_cache

import numpy as np

from ..version import __version__

# Units of output fields (SI, docs/method.md §1); per-dataset attribute "unit".
UNITS = {
    "id": "1", "kind": "1", "m": "kg (2-D: kg/m)", "x": "m", "x3": "m",
    "v": "m/s", "v3": "m/s", "rho": "kg/m^3", "e": "1 (void ratio)", "p": "Pa",
    "sigma": "Pa (tension +)", "sigma_h": "Pa (tension +)", "L": "1/s",
    "dv": "m/s^2", "drho": "kg/m^3/s", "dsigma_h": "Pa/s",
}


@lru_cache(maxsize=1)
def git_hash() -> str:
    """Commit of the source tree, '' when not a git checkout (e.g. installed)."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        out = subprocess.run(["git", "-C", here, "rev-parse", "--short=12", "HEAD"],
                             capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def _json_default(o):
    # numpy scalars/arrays appear in states and parameter tables.
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


def to_json(obj) -> str:
    """JSON text; floats round-trip exactly (Python repr), keys sorted so all ranks agree."""
    return json.dumps(obj, default=_json_default, sort_keys=True)


def provenance(comm) -> dict:
    """Attributes every mpigran file carries."""
    return {"mpigran_version": __version__, "git_hash": git_hash(),
            "n_ranks": int(comm.Get_size())}


def write_attrs(h5obj, attrs: dict):
    """Write scalar/str attributes; dicts and lists become JSON text."""
    for k, v in attrs.items():
        if v is None:
            continue
        if isinstance(v, (dict, list, tuple)):
            v = to_json(v)
        h5obj.attrs[k] = v


def read_attrs(h5obj) -> dict:
    """Attributes as plain Python values (bytes decoded, 0-d arrays unwrapped)."""
    out = {}
    for k, v in h5obj.attrs.items():
        if isinstance(v, bytes):
            v = v.decode()
        elif isinstance(v, np.ndarray) and v.shape == ():
            v = v.item()
        elif isinstance(v, np.generic):
            v = v.item()
        out[k] = v
    return out
