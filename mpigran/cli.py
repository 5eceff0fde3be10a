"""`mpigran` command line: run, check, show-job, element, info; summary, plot, movie (viz/commands.py).

The job is validated on every rank before anything heavy (numpy, numba,
mpi4py) is imported: validation is deterministic, so every rank reaches the
same verdict without communicating, rank 0 alone prints it, and every rank
exits with status 2 -- a bad job can never leave ranks waiting in MPI.
"""
import argparse
import os
import sys
import warnings

from .jobfile import JobError, dump_toml, load_job, summary

EXIT_JOB_ERROR = 2
_RANK_VARS = ("OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK")


def launcher_rank():
    """This process's rank as the MPI launcher announced it (0 when not launched by one)."""
    for var in _RANK_VARS:
        if os.environ.get(var, "").isdigit():
            return int(os.environ[var])
    return 0


def _say(text, stream=None):
    if launcher_rank() == 0:
        print(text, file=stream or sys.stdout, flush=True)


def _load(args, warn=True):
    """The resolved job, or None after printing the error (rank 0). ``warn=False``: the run's
    log header prints the warnings."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            job = load_job(args.job, args.set)
    except JobError as exc:
        _say(f"error: {exc}", sys.stderr)
        return None
    for w in job["_warnings"] if warn else ():
        _say(f"warning: {w}", sys.stderr)
    return job


def _check_scene(job, args):
    """Scene geometry checks (lattice fits, dimensions): the scene set-up builds no particles.
    Returns the scene, or None after printing the error."""
    from .scenes import SceneError, setup_scene
    try:
        return setup_scene(job)
    except SceneError as exc:
        _say(f"error: {args.job}: {exc}", sys.stderr)
        return None


def _memory_line(job, scene, args):
    from .memory import describe, launcher_size
    return describe(scene.n_global, args.np or launcher_size(), job["scene"]["dim"], job["scene"]["h_over_dx"])


def _cmd_run(args):
    job = _load(args, warn=False)
    if job is None or _check_scene(job, args) is None:
        return EXIT_JOB_ERROR
    from .run import run_job   # heavy (numba, mpi4py): only after the job is known good
    run_job(job, restart=args.restart, quiet=args.quiet, log_file=args.log, overwrite=args.overwrite)
    return 0


def _cmd_check(args):
    job = _load(args)
    scene = None if job is None else _check_scene(job, args)
    if scene is None:
        return EXIT_JOB_ERROR
    _say(f"OK: {summary(job)}\n  {_memory_line(job, scene, args)}")
    return 0


def _cmd_show_job(args):
    job = _load(args)
    scene = None if job is None else _check_scene(job, args)
    if scene is None:
        return EXIT_JOB_ERROR
    _say(dump_toml(job).rstrip("\n") + f"\n\n# {_memory_line(job, scene, args)}")
    return 0


ELEMENT_KINDS = ("simple_shear", "annular_shear")


def _cmd_element(args):
    job = _load(args)
    if job is None:
        return EXIT_JOB_ERROR
    if job["scene"]["kind"] not in ELEMENT_KINDS or job["material"]["model"] == "elastic":
        _say(f"error: {args.job}: mpigran element needs an element test ([scene] kind "
             f"{' or '.join(map(repr, ELEMENT_KINDS))} with a hypoplastic material), got kind "
             f"'{job['scene']['kind']}', model '{job['material']['model']}'", sys.stderr)
        return EXIT_JOB_ERROR
    from .element.driver import run_element
    out = run_element(job, args.csv)
    if isinstance(out, dict):   # report the scalar results (the full path is in the CSV)
        for key, v in out.items():
            if isinstance(v, (int, float, str)):
                _say(f"{key} = {v:.6g}" if isinstance(v, float) else f"{key} = {v}")
    return 0


def _cmd_info(args):
    from .info import environment, format_environment
    # This process does no communication: skip MPI_Init (allowed for version queries).
    _say(format_environment(environment(initialize_mpi=False)))
    return 0


def build_parser():
    p = argparse.ArgumentParser(prog="mpigran", description="MPI-parallel SPH for granular media "
                                "(Peng et al. 2016). Job files: docs/jobfile.md.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def with_job(name, helptext):
        s = sub.add_parser(name, help=helptext, description=helptext)
        s.add_argument("job", metavar="JOB", help="job file (TOML)")
        s.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override a job key; VALUE is a TOML literal (else a string); repeatable")
        return s

    s = with_job("run", "run a simulation (under mpirun for several ranks)")
    s.add_argument("--restart", metavar="FILE", help="continue from this checkpoint")
    s.add_argument("--overwrite", action="store_true",
                   help="replace the run already in output.path (its snapshots, checkpoints, summary)")
    s.add_argument("--quiet", action="store_true", help="no progress on the terminal")
    s.add_argument("--log", metavar="FILE", help="also write the log to FILE (rank 0)")
    s.set_defaults(func=_cmd_run)
    for name, helptext, func in (("check", "validate a job file; exit 0 if valid, 2 if not", _cmd_check),
                                 ("show-job", "print the fully resolved job (SI, defaults filled)", _cmd_show_job)):
        s = with_job(name, helptext + "; with the particle count and memory per rank")
        s.add_argument("--np", type=int, metavar="N",
                       help="ranks for the memory estimate (default: the mpirun size, else 1)")
        s.set_defaults(func=func)
    s = with_job("element", "run the stress-point (element test) driver on a job")
    s.add_argument("--csv", metavar="FILE", help="write the stress path to this CSV file")
    s.set_defaults(func=_cmd_element)
    sub.add_parser("info", help="print versions of mpigran and its MPI/HDF5 stack",
                   description="print versions of mpigran and its MPI/HDF5 stack").set_defaults(func=_cmd_info)
    from .viz.commands import add_commands     # summary, plot, movie (on a run folder)
    add_commands(sub)
    return p


def main(argv=None):
    if (sys.argv[1:] if argv is None else list(argv))[:1] == ["run"]:
        from .stopsignal import install   # SIGTERM / SIGUSR1 in start-up: checkpoint, not death
        install()
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
