"""Job files: TOML schema, validation and resolution to SI (docs/jobfile.md).

Stdlib only, so the CLI can validate on every rank before importing MPI or Numba.
"""
from .validate import JobError
from .load import load_job, resolve_dict, dump_toml, summary, parse_set

__all__ = ["JobError", "load_job", "resolve_dict", "dump_toml", "summary", "parse_set"]
