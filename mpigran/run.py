"""Entry point of ``mpigran run``: claim the run folder, run the simulation, turn a clean stop
into its exit status (README: exit status and failures)."""
from __future__ import annotations


def run_job(job, restart=None, quiet=False, log_file=None, overwrite=False):
    """Every rank calls it; returns the run's summary, or None: a restart had nothing to do."""
    from .io.startup import claim_run_folder
    from .log import Log
    from .parallel.context import ParallelContext
    from .parallel.errors import EXIT_STOPPED, CollectiveError, abort_on_error
    from .simulation import Simulation, setup_scene
    from .timestep import StabilityError

    ctx = ParallelContext.world()
    log = Log(ctx.rank, quiet=quiet, file=log_file)
    stopped = None
    with abort_on_error(ctx):
        try:
            with claim_run_folder(ctx, job, restart, overwrite, setup_scene(job).n_global) as folder:
                for note in folder.notes:
                    log.warn(note)
                if folder.nothing_to_do:
                    log.warn(folder.nothing_to_do)
                    return None
                sim = Simulation(job, ctx, log)
                if restart:
                    sim.restore(restart)
                return sim.run()
        except (StabilityError, CollectiveError) as e:
            # Raised on every rank together (decided on shared or reduced values): a clean stop.
            stopped = e
    if isinstance(stopped, StabilityError):
        log.error(f"mpigran: run stopped: {stopped}")
        raise SystemExit(EXIT_STOPPED)
    log.error(f"mpigran: {stopped}")
    raise SystemExit(stopped.exit_status)
