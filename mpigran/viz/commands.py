"""``mpigran summary / plot / movie RUN``: serial commands on a finished (or running) run folder.

Every refusal (no run there, bad field, time, step or slice) is one ``error: ...`` line and
exit status 2, like a bad job file (cli.EXIT_JOB_ERROR).
"""
from __future__ import annotations

import sys

EXIT_BAD_REQUEST = 2
EXIT_DIFFER = 1            # mpigran compare --tol: the runs differ by more than the tolerance


def _guarded(fn):
    def run(args):
        from ..summary import SummaryError
        from .fields import PlotError
        try:
            return fn(args)
        except (PlotError, SummaryError, FileNotFoundError) as exc:
            print(f"error: {exc}", file=sys.stderr, flush=True)
            return EXIT_BAD_REQUEST
    return run


@_guarded
def _summary(args):
    from ..summary import summary_text
    print(summary_text(args.run), flush=True)
    return 0


@_guarded
def _plot(args):
    if args.paraview:
        from .paraview import render
        info = render(args.run, args.out, args.field, args.time)
    else:
        from .pictures import plot_snapshot
        info = plot_snapshot(args.run, args.out, args.field, args.time, args.step, args.slice, args.range)
    lo, hi = info["colorbar_range"]
    print(f"wrote {info['path']}: {info['field']} at t = {info['t']:.6g} s, colour bar {lo:.4g} .. {hi:.4g}",
          flush=True)
    return 0


def _compare(args):
    from ..io.compare import CompareError, compare_runs, format_comparison
    try:
        res = compare_runs(args.run, args.other, args.step, args.field or None)
    except (CompareError, FileNotFoundError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        return EXIT_BAD_REQUEST
    print(format_comparison(res, args.run, args.other), flush=True)
    if args.tol is not None:
        worst = max((s for _, s in res["fields"].values()), default=0.0)
        missing = res["only_a"] + res["only_b"]
        if worst > args.tol or missing:
            print(f"differ: largest scaled difference {worst:.3g} > {args.tol:g}" if worst > args.tol
                  else f"differ: {missing} particles are not in both", flush=True)
            return EXIT_DIFFER
        print(f"equal within {args.tol:g}", flush=True)
    return 0


@_guarded
def _movie(args):
    from .movie import make_movie
    info = make_movie(args.run, args.out, args.field, args.every, args.fps, args.slice)
    print(f"wrote {info['path']}: {info['frames']} frames ({info['format']}), {args.field}", flush=True)
    return 0


def add_commands(sub):
    """The subparsers of the three commands (``sub``: cli's add_subparsers object)."""
    from .fields import FIELDS
    fields = ", ".join(FIELDS)

    def with_run(name, helptext):
        s = sub.add_parser(name, help=helptext, description=helptext)
        s.add_argument("run", metavar="RUN", help="run folder (output.path)")
        return s

    with_run("summary", "print a finished run's results, guard counts and outputs").set_defaults(func=_summary)
    s = with_run("compare", "compare two runs' snapshots of one step particle by particle (global id): "
                            "a restart, another rank count")
    s.add_argument("other", metavar="RUN_B", help="the other run folder (or snapshot file)")
    s.add_argument("--step", type=int, metavar="N", help="the step (default: the last step both runs wrote)")
    s.add_argument("--field", action="append", metavar="NAME", help="only this field (repeatable)")
    s.add_argument("--tol", type=float, metavar="T",
                   help="exit 1 if max |a - b| / max |a| of a field exceeds T (or a particle is missing)")
    s.set_defaults(func=_compare)
    for name, helptext in (("plot", "PNG of the particles at one snapshot, coloured by a field"),
                           ("movie", "MP4 (ffmpeg) or GIF of the snapshots, coloured by a field")):
        s = with_run(name, helptext)
        s.add_argument("--field", default="speed", help=f"colour: {fields} (default speed)")
        s.add_argument("--out", metavar="FILE", help="output file (default: in the run folder)")
        s.add_argument("--slice", metavar="AXIS=VALUE", help="3-D runs: draw the layer at e.g. y=0")
        if name == "plot":
            when = s.add_mutually_exclusive_group()
            when.add_argument("--time", type=float, metavar="T", help="nearest snapshot to T (s); default: the last")
            when.add_argument("--step", type=int, metavar="N", help="the snapshot of step N")
            s.add_argument("--range", type=float, nargs=2, metavar=("LO", "HI"), help="fix the colour range")
            s.add_argument("--paraview", action="store_true",
                           help="render through pvbatch (3-D; speed, p, e, rho) with run_paraview.py")
            s.set_defaults(func=_plot)
        else:
            s.add_argument("--every", type=int, default=1, metavar="K", help="every K-th snapshot (default 1)")
            s.add_argument("--fps", type=int, default=10, help="frames per second (default 10)")
            s.set_defaults(func=_movie)
