"""The run: job -> particles on every rank -> step loop -> output.

The step is a recipe (design property 4, docs/architecture.md):

    scheme(evaluate, after_stage)      # predictor-corrector / Heun, 2 evaluations
    halo.migrate()                     # particles to their spatial owner
    dt = global_min(local_dt)          # one reduction, with the guard flags
    output / checkpoint if due

MPI is reached only through ``parallel`` (context, decomposition, exchange,
reductions) and ``io`` objects; this module never imports mpi4py.
"""
from __future__ import annotations

import math
import signal
import time

import numpy as np

from . import __version__
from .integrators import STAGE_SHIFT, evolved_fields, get_scheme
from .particles import Particles
from .physics.constitutive import make_stage
from .physics.rates import RateEvaluator
from .scenes import setup_scene
from .stopsignal import take as startup_signal
from .timestep import StabilityError, check_fixed_dt, check_wave_speed, local_dt
from .outputs import OutputFields
from .guards import check_state


class _SignalFlag:
    """SIGTERM / SIGUSR1 -> checkpoint at the next step boundary, exit 0."""

    def __init__(self):
        self.raised = 0
        for s in (signal.SIGTERM, signal.SIGUSR1):
            try:
                signal.signal(s, self._handler)
            except (ValueError, OSError):   # not in the main thread
                pass
        self.raised = self.raised or startup_signal()   # one received in start-up (stopsignal.py)

    def _handler(self, signum, frame):
        self.raised = signum


def build_particles(ctx, scene):
    """Each rank generates only its own contiguous id block (no scatter)."""
    N = scene.n_global
    lo = (N * ctx.rank) // ctx.size
    hi = (N * (ctx.rank + 1)) // ctx.size
    p = Particles(scene.dim, scene.fields, capacity=max(16, int(1.15 * (hi - lo)) + 64))   # + ghosts
    if hi > lo:
        p.append_owned(scene.generate(lo, hi))
    return p


def _landing_step(dt, rest):
    """dt, or the rest of the way to a target time when that is at most dt (1 + 1e-6): the step
    lands on the target instead of leaving a round-off remainder for a spurious extra step of
    ~1e-12 s (which used to write the final snapshot twice)."""
    return rest if rest <= dt * (1.0 + 1e-6) else dt


def filter_due(t, dt, step, period, every):
    """MLS filter after the step that ended at t? Each time t crosses a multiple of ``period``
    (s) when that is > 0 (a fixed physical period: chi then changes the time step only, and a
    function of t is restart-exact), else every ``every`` steps (0: never)."""
    if period > 0:
        return math.floor(t / period + 1e-9) > math.floor((t - dt) / period + 1e-9)
    return every > 0 and step % every == 0


def _steps_remain(t, t_end):
    return t < t_end - 1e-12 * max(1.0, abs(t_end))


class Simulation:
    """Holds the pieces of one run; ``run()`` is the loop."""

    def __init__(self, job, ctx, log):
        from .parallel.decomposition import RCB
        from .parallel.exchange import Halo
        from .parallel.reductions import Reducer

        self.job, self.ctx, self.log = job, ctx, log
        self.num = job["numerics"]
        self.scene = scene = setup_scene(job)
        self.reducer = Reducer(ctx)
        self.p = build_particles(ctx, scene)
        self.decomp = RCB(scene.domain, ctx.size)
        self.decomp.compute(ctx, self.p.owned("x"), self.p.owned("id"))
        self.halo = Halo(ctx, scene.domain, self.decomp, 2.0 * scene.h)
        self.halo.migrate(self.p)
        self.stage = make_stage(scene, job["material"])
        self.evaluate = RateEvaluator(scene, self.num, self.stage, self.halo)
        self.scheme = get_scheme(self.num["integrator"])
        self.fields = evolved_fields(self.p, scene.evolved)
        self.t, self.step, self.dt = scene.t_start, 0, 0.0
        self.events = sorted(scene.events, key=lambda e: e[0])
        self.gamma = 0.0                       # imposed shear strain, element scenes
        self.out = OutputFields(job, scene, ctx)
        self.signals = _SignalFlag()
        self.history = []
        self.restored = None                   # checkpoint state after a restart
        self.n_rebalances = 0
        self.next_out = 0.0
        self.v_max = None                      # global max granular speed after the last step
        self.wall_speed = 0.0                  # bound of any wall particle's speed (m/s)

    # -- stages ---------------------------------------------------------------
    def _evaluate(self, t):
        self.evaluate(self.p, t)

    def _after_stage(self, t):
        self.stage.after_stage(self.p)
        self.evaluate.place_walls(self.p, t)

    # -- time step --------------------------------------------------------------
    def _global_dt(self, extra_flags=()):
        """One reduction: min dt and max of the guard flags, consistent on all ranks."""
        dt_loc, rule, info = local_dt(self.p, self.scene, self.num, self.stage)
        c_state = info.get("c_state", 0.0)
        _, v_loc = self._fastest()
        vec = np.array([-dt_loc, c_state, v_loc, *extra_flags], dtype=np.float64)
        red = self.reducer.max(vec)
        dt = -red[0]
        self.v_max = float(red[2])
        if self.scene.momentum:
            check_wave_speed(self.num, red[1])
        if not math.isfinite(dt):
            dt = self.job["time"]["t_end"] / 100.0
        check_fixed_dt(self.num, dt)
        if self.num["dt"] > 0:
            dt, rule = self.num["dt"], "numerics.dt (fixed)"
        self.dt_rule = rule
        t_end = self.job["time"]["t_end"]
        if not t_end + dt > t_end:     # 0, denormal or below t_end's resolution: t would never get there
            raise StabilityError(f"time step {dt:.3g} s (rule: {rule}) at step {self.step} cannot "
                                 f"advance t to t_end = {t_end:g} s")
        return dt, red[3:]

    # -- loop -----------------------------------------------------------------
    def start(self):
        """Header, initial rates and time step (or the checkpoint's), first snapshot."""
        job, log = self.job, self.log
        self.n_global = self.reducer.global_count(self.p.n_owned)
        if self.n_global != self.scene.n_global:
            raise StabilityError(f"built {self.n_global} particles, expected {self.scene.n_global}")
        from .info import environment
        log.header(job, self.n_global, self.ctx.size, environment())
        self.wall_speed = self._wall_speed_bound()
        if self.restored is None:
            self._evaluate(self.t)
            self.dt, _ = self._global_dt()
            self.dt0 = self.dt
            self.next_out = self.t + job["output"]["interval"]   # before the write: its checkpoint resumes there
            self.out.write(self, self.p)
        else:
            # Continue exactly: the checkpoint's dt, dt0 and output schedule.
            st = self.restored
            self.dt, self.dt0, self.next_out = st["dt"], st["dt0"], st["next_out"]
            _, v_loc = self._fastest()
            self.v_max = float(self.reducer.max(v_loc))
            log.info(f"restarted from step {self.step}, t = {self.t:.6g} s")

    def advance(self, t_end):
        """One step: integrate, events, migrate, regularise, guards + next dt (one reduction).

        Returns the reduced signal flag (> 0: a signal asked the run to stop).
        """
        dt = _landing_step(self.dt, t_end - self.t)
        if self.events and self.events[0][0] > self.t:
            dt = min(dt, _landing_step(self.dt, self.events[0][0] - self.t))   # land exactly on an event
        L0 = self._shear_rate(self.t)
        self.evaluate.begin_step(self._pair_skin(dt))
        self.scheme(self.p, self.fields, dt, self.t, self._evaluate, self._after_stage)
        self.evaluate.end_step()
        self.gamma += 0.5 * dt * (L0 + self._shear_rate(self.t + dt))
        self.t += dt
        self.step += 1
        while self.events and self.t >= self.events[0][0] - 1e-12 * max(1.0, abs(self.t)):
            self.events.pop(0)[1](self.p, self.scene.walls)
        t0 = time.perf_counter()
        self.halo.migrate(self.p)
        self.evaluate.timers.add("halo", t0)
        self._rebalance_if_needed()
        if self.scene.material == "granular" and self.scene.momentum and self._filter_due(dt):
            self.n_mls_skipped = self.evaluate.regularise(self.p)
        bad = check_state(self.p, self.scene, self.job, self.step)
        self.dt, flags = self._global_dt((float(bad is not None), float(self.signals.raised)))
        if flags[0] > 0:
            if bad is not None:
                self.log.error(f"[rank {self.ctx.rank}] {bad}", all_ranks=True)
            raise StabilityError(f"instability guard tripped at step {self.step}, "
                                 f"t = {self.t:.6g} s; last good snapshot kept in "
                                 f"{self.out.run_dir}")
        if self.dt < self.num["dt_floor_ratio"] * self.dt0:
            self._report_limiting_particle()
            raise StabilityError(self._dt_floor_message())
        self._record()
        return flags[1]

    def _filter_due(self, dt):
        return filter_due(self.t, dt, self.step, self.num["regularise_period"] * self.scene.h / self.num["c"],
                          self.num["regularise_interval"])

    def _fastest(self):
        from .physics.stage_kernels import fastest_granular
        return fastest_granular(self.p.owned("v"), self.p.owned("kind"))

    def _wall_speed_bound(self):
        """max |v| a wall particle can reach (full ramp), reduced over ranks; 0 without walls."""
        return float(self.reducer.max(self.evaluate.walls.speed_bound(self.p)))

    def _pair_skin(self, dt):
        """Skin (m) of this step's pair list, or None: search at every evaluation.

        Between the evaluations of a step a particle moves by at most
        STAGE_SHIFT x dt x its speed (granular: v^n; walls: the prescribed
        motion), so no pair distance changes by more than
        2 x STAGE_SHIFT x dt x max speed. Scenes with imposed velocity (speed
        known only after the first evaluation) search every time, and so does
        a step whose skin would exceed h/2 or the periodic box.
        """
        if self.scene.imposed_velocity is not None or self.v_max is None or not self.num["pair_reuse"]:
            return None
        shift = STAGE_SHIFT.get(self.num["integrator"], 1.0)
        speed = max(self.v_max, self.wall_speed)
        skin = 2.0 * shift * dt * speed * (1.0 + 1e-6) + 1e-12 * self.scene.h
        radius = 2.0 * self.scene.h + skin
        if not math.isfinite(skin) or skin > 0.5 * self.scene.h or radius > self.halo.max_radius():
            return None
        return skin

    def _rebalance_if_needed(self):
        """Every parallel.rebalance_check_interval steps: new RCB boxes if the owned-count
        imbalance (max/mean - 1) exceeds parallel.rebalance_threshold (deterministic by step)."""
        par = self.job["parallel"]
        every = par["rebalance_check_interval"]
        if self.ctx.size == 1 or every <= 0 or self.step % every:
            return
        imb = self.decomp.imbalance(self.ctx, self.p.n_owned)
        if imb > par["rebalance_threshold"]:
            t0 = time.perf_counter()
            self.decomp.compute(self.ctx, self.p.owned("x"), self.p.owned("id"))
            self.halo.migrate(self.p)
            self.n_rebalances += 1
            self.evaluate.timers.add("rebalance", t0)

    def output_if_due(self, t_end):
        out_dt = self.job["output"]["interval"]
        eps = 1e-9 * out_dt
        if self.t >= self.next_out - eps or self.t >= t_end - eps:
            n_now = self.reducer.global_count(self.p.n_owned)
            if n_now != self.n_global:
                raise StabilityError(f"particle count changed: {n_now} != {self.n_global}")
            self.next_out += out_dt * max(1, math.floor((self.t - self.next_out) / out_dt) + 1)
            self.out.write(self, self.p)          # after: a checkpoint it takes resumes at the next output

    def run(self):
        job, log = self.job, self.log
        t_end = job["time"]["t_end"]
        max_steps = job["time"]["max_steps"] or 2 ** 62
        self.start()
        wall0 = time.perf_counter()
        steps0, t0 = self.step, self.t
        last_progress = wall0
        status = "completed"
        while _steps_remain(self.t, t_end) and self.step < max_steps:
            signalled = self.advance(t_end)
            self.output_if_due(t_end)
            now = time.perf_counter()
            if now - last_progress > job["output"]["progress_interval"]:
                last_progress = now
                rate = self.n_global * (self.step - steps0) / max(now - wall0, 1e-9)
                log.progress(self.step, self.t, self.dt, t_end, now - wall0, rate,
                             t_start=self.scene.t_start, t_wall0=t0)
            if signalled > 0:
                status = f"stopped by signal {int(signalled)}"
                break
        return self.finish(time.perf_counter() - wall0, status)

    def finish(self, wall, status):
        if self.out.last_step != self.step:
            self.out.write(self, self.p)          # the final state is always written
        self.out.checkpoint(self)
        summary = self.out.finish(self, self._summary(wall, self.n_global, status), self.history)
        self.log.info(f"{status}: {self.step} steps, t = {self.t:.6g} s, wall {wall:.2f} s, "
                      f"{summary['particle_steps_per_s']:.3g} particle-steps/s")
        if self.ctx.rank == 0:       # summary.json is rank 0's (outputs.finish): pictures, then the result
            from .summary import end_of_run
            end_of_run(self.out.run_dir, self.job, self.scene, self.log)
        return summary

    def _shear_rate(self, t):
        L = self.scene.velocity_gradient
        return float(L(t)[0, 2]) if L is not None else 0.0

    def _record(self):
        rec = self.scene.recorder
        if rec is not None:
            row = rec(self, self.p, self.reducer)
            if row is not None and self.ctx.rank == 0:
                self.history.append(row)

    def _dt_floor_message(self):
        return (f"time step {self.dt:.3g} s fell below {self.num['dt_floor_ratio']:g} of its "
                f"initial value {self.dt0:.3g} s at step {self.step} (rule: {self.dt_rule}); "
                f"the particle with the largest acceleration is named above")

    def _report_limiting_particle(self):
        """docs/method/time_stepping.md §5: name the particle that stalls the step (global id, position, |a|, stress)."""
        p = self.p
        a = np.sqrt(np.einsum("nd,nd->n", p.owned("dv"), p.owned("dv"))) if p.has("dv") and p.n_owned \
            else np.zeros(p.n_owned)
        loc = float(a.max()) if len(a) else -1.0
        if loc == float(self.reducer.max(loc)) and len(a):
            i = int(np.argmax(a))
            self.log.error(f"[rank {self.ctx.rank}] limiting particle id {int(p.owned('id')[i])} at "
                           f"x = {p.owned('x')[i].tolist()} m: |a| = {a[i]:.4g} m/s^2, "
                           f"sigma (Voigt xx yy zz yz xz xy) = {p.owned('sigma')[i].round(4).tolist()} Pa",
                           all_ranks=True)

    def _summary(self, wall, n_global, status):
        counts = {k: int(self.reducer.sum(v)) for k, v in self.stage.counts.items()}
        return {
            "scene": self.scene.name, "status": status, "steps": self.step, "t": self.t,
            "dt_last": self.dt, "ranks": self.ctx.size, "particles": n_global,
            "wall_time_s": wall, "mpigran_version": __version__,
            "renorm_fallback_last": int(self.reducer.sum(self.evaluate.n_fallback)),
            "rebalances": self.n_rebalances,
            "pair_searches": int(self.evaluate.n_builds),
            "imbalance_final": self.decomp.imbalance(self.ctx, self.p.n_owned),
            "guard_counts": counts,
            "phase_seconds": {k: float(v) for k, v in self.evaluate.timers.items()},
            "scene_info": {k: (float(v) if isinstance(v, (int, float, np.floating)) else v)
                           for k, v in self.scene.info.items()},
        }


def run_job(job, restart=None, quiet=False, log_file=None, overwrite=False):
    """Entry point of ``mpigran run`` (every rank calls it). None: a restart had nothing to do."""
    from .io.startup import claim_run_folder
    from .log import Log
    from .parallel.context import ParallelContext
    from .parallel.errors import EXIT_STOPPED, CollectiveError, abort_on_error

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
                    sim.out.restore(sim, restart)
                return sim.run()
        except (StabilityError, CollectiveError) as e:
            # Raised on every rank together (decided on shared or reduced values): a clean stop.
            stopped = e
    if isinstance(stopped, StabilityError):
        log.error(f"mpigran: run stopped: {stopped}")
        raise SystemExit(EXIT_STOPPED)
    log.error(f"mpigran: {stopped}")
    raise SystemExit(stopped.exit_status)
