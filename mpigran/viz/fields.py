"""Colour fields of a particle picture, computed from one snapshot (rows = ids).

Each field names the snapshot datasets it needs, so a run that did not write
them is refused with one message instead of a KeyError deep in numpy.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from typing import Callable

# No numpy at import: cli builds its parser (with these field names) before a job is validated,
# and validation must not wait for the heavy imports (tests/jobfile/test_job_cli.py).


class PlotError(ValueError):
    """A picture request that cannot be met (bad field, time, step, slice, or a missing dataset)."""


@dataclass(frozen=True)
class Field:
    label: str            # colour-bar label without unit
    unit: str
    needs: tuple          # snapshot datasets
    compute: Callable     # (snapshot, job dict) -> [N] float
    log: bool = False     # spans decades (colour bar in log scale)


def _speed(s, job):
    v = s["v"].astype("float64")
    return (v * v).sum(axis=1) ** 0.5


def _eta(s, job):
    from ..analysis.collapse import equivalent_viscosity     # the paper's 5.2 eta, one implementation
    k_v = job.get("material", {}).get("k_v")
    if k_v is None:
        raise PlotError("field 'eta' needs material.k_v, which this run's job text does not hold")
    return equivalent_viscosity(s["L"], k_v)


def _dynamic_share(s, job):
    import numpy as np
    szz = s["sigma"][:, 2, 2].astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = (szz - s["sigma_h"][:, 2, 2]) / szz           # sigma_v,zz / sigma_zz (collapse.py's)
    return np.where(szz != 0.0, share, np.nan)


FIELDS = {
    "speed": Field("speed |v|", "m/s", ("v",), _speed),
    "pressure": Field("pressure p", "Pa", ("p",), lambda s, job: s["p"].astype("float64")),
    "void_ratio": Field("void ratio e", "-", ("e",), lambda s, job: s["e"].astype("float64")),
    "eta": Field("equivalent viscosity η", "Pa s", ("L",), _eta, log=True),       # 2 k_v sqrt(J2(D))
    "dynamic_share": Field("dynamic share σ_v,zz / σ_zz", "-", ("sigma", "sigma_h"), _dynamic_share),
}
ALIASES = {"p": "pressure", "e": "void_ratio", "viscosity": "eta", "share": "dynamic_share", "v": "speed"}


def field(name) -> tuple[str, Field]:
    key = ALIASES.get(name, name)
    if key not in FIELDS:
        raise PlotError(f"unknown field {name!r}: choose one of {', '.join(FIELDS)}")
    return key, FIELDS[key]


def check_available(name, f, datasets):
    missing = [d for d in f.needs if d not in datasets]
    if missing:
        raise PlotError(f"field {name!r} needs the snapshot dataset(s) {', '.join(missing)}, which this "
                        f"run did not write (add them to output.fields)")


def run_job(run) -> dict:
    """The run's resolved job (SI) from the snapshot metadata; {} when absent or unreadable."""
    try:
        return tomllib.loads(run.meta["job"] or "")
    except (tomllib.TOMLDecodeError, KeyError):
        return {}
