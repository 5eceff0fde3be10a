"""The run: job -> particles on every rank -> step loop -> output.

The step is a recipe (design property 4, docs/architecture.md):

    scheme(evaluate, after_stage)      # predictor-corrector / Heun, 2 evaluations
    events(particles, walls)           # the scene's one-off actions (the collapse's gate)
    sinks.apply(particles)             # granular particles inside a sink leave (owned rows only)
    dt = global_min(local_dt)          # one reduction, with the guard flags, posted before
    halo.migrate()                     # particles to their spatial owner (neighbour ranks), and
                                       # waited for after it (after the MLS filter on its steps)
    output / checkpoint if due

Collaborators get narrow interfaces: scene state and events act on particles and
walls, recorders get (step, t, particles), ``OutputFields.restore`` returns a
``RunState``; only this class assigns its attributes. MPI is reached only through
``parallel`` and ``io`` objects; this module never imports mpi4py.
"""
from __future__ import annotations

import math
import resource
import time

import numpy as np

from .version import __version__
from .guards import check_state, report_limiting_particle
from .integrators import STAGE_SHIFT, evolved_fields, get_scheme
from .outputs import OutputFields, RunState
from .physics.constitutive import make_material
from .physics.rates import RateEvaluator, pair_skin
from .schedule import SignalFlag, filter_due, landing_step, steps_remain
from .scenes import setup_scene
from .scenes.base import build_particles
from .sinks import Sinks
from .particles import GRANULAR
from .timestep import StabilityError, finish_global_dt, global_dt, start_global_dt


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
        self.p = build_particles(scene, ctx.rank, ctx.size)
        self.decomp = RCB(scene.domain, ctx.size)
        self.decomp.compute(ctx, self.p.owned("x"), self.p.owned("id"))
        self.halo = Halo(ctx, scene.domain, self.decomp, 2.0 * scene.h)
        self.halo.migrate(self.p)
        self.material = make_material(scene, job["material"])   # adapter to the material kernels
        self.evaluate = RateEvaluator(scene, self.num, self.material, self.halo)
        self.scheme = get_scheme(self.num["integrator"])
        self.fields = evolved_fields(self.p, scene.evolved)
        self.t, self.step, self.dt, self.dt0 = scene.t_start, 0, 0.0, 0.0
        self.events = sorted(scene.events, key=lambda e: e[0])
        self.sinks = Sinks(scene.sinks, scene.stop)   # empty: no removal code runs
        self.stop_reason = None                # a discharge rule ended the run (sinks.StopRule)
        self._out_last = (0.0, None)           # (discharged mass, the time it last grew) for stop_jammed
        self.n_start = None                    # particles at the start of this session (checkpoint's on restart)
        self.out = OutputFields(job, scene, ctx)
        self.signals = SignalFlag()
        self.history = []
        self.restored = False                  # continuing from a checkpoint
        self.n_rebalances = 0
        self.next_out = 0.0
        self.v_max = None                      # global max granular speed after the last step
        self._mls_period = self.num["regularise_period"] * scene.h / self.num["c"]   # s (0: by steps)
        self.wall_speed = 0.0                  # bound of any wall particle's speed (m/s)

    def restore(self, path):
        """Continue from the checkpoint at ``path``: particles, clock, schedules, scene state."""
        st, self.history = self.out.restore(path, self.p, self.decomp, self.halo)
        self.sinks.load(st.scene, self.ctx.rank)
        for k in ("sinks_mass", "sinks_count"):
            st.scene.pop(k, None)
        self.t, self.step, self.dt, self.dt0, self.next_out = st.t, st.step, st.dt, st.dt0, st.next_out
        self.events = self.events[st.events_done:]
        if self.scene.state is not None:
            self.scene.state.load(st.scene)
        self.restored = True

    def _state(self):
        scene = self.scene.state.save() if self.scene.state is not None else {}
        if self.sinks:
            scene = {**scene, **self.sinks.save(self.reducer)}     # collective: every rank checkpoints
        return RunState(self.t, self.step, self.dt, self.dt0, self.next_out,
                        len(self.scene.events) - len(self.events), scene)

    # -- stages ---------------------------------------------------------------
    def _evaluate(self, t):
        self.evaluate(self.p, t)

    def _after_stage(self, t):
        self.material.after_stage(self.p)
        self.evaluate.walls.place(self.p, t)

    # -- time step --------------------------------------------------------------
    def _global_dt(self, extra_flags=()):
        dt, self.dt_rule, self.v_max, flags = global_dt(self.p, self.scene, self.job, self.material, self.reducer,
                                                        self._fastest()[1], self.step, extra_flags)
        return dt, flags

    def _start_global_dt(self, bad):
        """The step's one reduction (dt, guard and signal flags), posted."""
        return start_global_dt(self.p, self.scene, self.job, self.material, self.reducer,
                               self._fastest()[1], (float(bad is not None), float(self.signals.raised)))

    def _finish_global_dt(self, started):
        dt, self.dt_rule, self.v_max, flags = finish_global_dt(started, self.scene, self.job, self.step)
        return dt, flags

    def _fastest(self):
        from .physics.particle_loops import fastest_granular
        return fastest_granular(self.p.owned("v"), self.p.owned("kind"))

    def _pair_skin(self, dt):
        """This step's pair-list skin (physics.rates.pair_skin), or None: search at every
        evaluation, as scenes with imposed velocity (speed known only after the first
        evaluation) and numerics.pair_reuse = false do."""
        if self.scene.imposed_velocity is not None or self.v_max is None or not self.num["pair_reuse"]:
            return None
        return pair_skin(dt, max(self.v_max, self.wall_speed), self.scene.h,
                         STAGE_SHIFT.get(self.num["integrator"], 1.0), self.halo.max_radius())

    # -- loop -----------------------------------------------------------------
    def start(self):
        """Header, initial rates and time step (or the checkpoint's), first snapshot."""
        self.n_global = self.reducer.global_count(self.p.n_owned)
        if not self.restored and self.n_global != self.scene.n_global:   # a restart has the checkpoint's
            raise StabilityError(f"built {self.n_global} particles, expected {self.scene.n_global}")
        self.n_start = self.n_global
        from .info import environment
        self.log.header(self.job, self.n_global, self.ctx.size, environment())
        self.wall_speed = float(self.reducer.max(self.evaluate.walls.speed_bound(self.p)))
        if not self.restored:
            self._evaluate(self.t)
            self.dt, _ = self._global_dt()
            self.dt0 = self.dt
            self.next_out = self.t + self.job["output"]["interval"]   # before the write: its checkpoint resumes there
            self._write()
        else:        # continue exactly: the checkpoint's dt, dt0 and output schedule
            _, v_loc = self._fastest()
            self.v_max = float(self.reducer.max(v_loc))
            self.log.info(f"restarted from step {self.step}, t = {self.t:.6g} s")

    def advance(self, t_end):
        """One step: integrate, events, migrate, regularise, guards + next dt (one reduction).

        Returns the reduced signal flag (> 0: a signal asked the run to stop).
        """
        dt = landing_step(self.dt, t_end - self.t)
        if self.events and self.events[0][0] > self.t:
            dt = min(dt, landing_step(self.dt, self.events[0][0] - self.t))   # land exactly on an event
        self.evaluate.begin_step(self._pair_skin(dt))
        self.scheme(self.p, self.fields, dt, self.t, self._evaluate, self._after_stage)
        self.evaluate.end_step()
        if self.scene.state is not None:
            self.scene.state.advance(self.t, dt)
        self.t += dt
        self.step += 1
        moved = False                  # an event may move particles anywhere (the gate parked)
        while self.events and self.t >= self.events[0][0] - 1e-12 * max(1.0, abs(self.t)):
            self.events.pop(0)[1](self.p, self.scene.walls)
            moved = True
        if self.sinks:
            self.sinks.apply(self.p)
        mls = self.scene.material == "granular" and self.scene.momentum and filter_due(
            self.t, dt, self.step, self._mls_period, self.num["regularise_interval"])
        if not mls:
            # the guards and the next dt are maxima over particles, whichever rank holds them:
            # reduce them while the migration's messages travel (one wait for both)
            bad = check_state(self.p, self.scene, self.job, self.step)
            started = self._start_global_dt(bad)
        t0 = time.perf_counter()
        self.halo.migrate(self.p, anywhere=moved)      # neighbour ranks only, unless moved
        t0 = self.evaluate.timers.add("halo", t0)
        if not mls:
            self.dt, flags = self._finish_global_dt(started)
        par = self.job["parallel"]
        if self.decomp.rebalance(self.ctx, self.halo, self.p, self.step,
                                 par["rebalance_check_interval"], par["rebalance_threshold"]):
            self.n_rebalances += 1
            self.evaluate.timers.add("rebalance", t0)
        if mls:                       # the filter changes sigma_h, which the next dt reads
            self.n_mls_skipped = self.evaluate.regularise(self.p)
            bad = check_state(self.p, self.scene, self.job, self.step)
            self.dt, flags = self._finish_global_dt(self._start_global_dt(bad))
        if flags[0] > 0:
            if bad is not None:
                self.log.error(f"[rank {self.ctx.rank}] {bad}", all_ranks=True)
            raise StabilityError(f"instability guard tripped at step {self.step}, "
                                 f"t = {self.t:.6g} s; last good snapshot kept in "
                                 f"{self.out.run_dir}")
        if self.dt < self.num["dt_floor_ratio"] * self.dt0:
            report_limiting_particle(self.p, self.reducer, self.log, self.ctx.rank)
            raise StabilityError(
                f"time step {self.dt:.3g} s fell below {self.num['dt_floor_ratio']:g} of its "
                f"initial value {self.dt0:.3g} s at step {self.step} (rule: {self.dt_rule}); "
                f"the particle with the largest acceleration is named above")
        self._record()
        return flags[1]

    def _write(self):
        """A snapshot, and the checkpoint it makes due (resuming at the next output)."""
        if self.out.write(self.step, self.t, self.dt, self.p, self.log):
            self.out.checkpoint(self.p, self.fields, self.decomp, self._state(), self._session,
                                scheduled=True)

    def _session(self, wall):
        return self._summary(wall, self.n_global, "")

    def output_if_due(self, t_end):
        out_dt = self.job["output"]["interval"]
        eps = 1e-9 * out_dt
        if self.t >= self.next_out - eps or self.t >= t_end - eps:
            n_now = self.reducer.global_count(self.p.n_owned)
            if n_now != self.n_global and not self.scene.removes:
                raise StabilityError(f"particle count changed: {n_now} != {self.n_global}")
            self.n_global = n_now                     # sinks: fewer particles, the same ids
            self.next_out += out_dt * max(1, math.floor((self.t - self.next_out) / out_dt) + 1)
            self._write()

    def run(self):
        job, log = self.job, self.log
        t_end = job["time"]["t_end"]
        max_steps = job["time"]["max_steps"] or 2 ** 62
        self.start()
        wall0 = time.perf_counter()
        steps0, t0 = self.step, self.t
        last_progress = wall0
        status = "completed"
        while steps_remain(self.t, t_end) and self.step < max_steps:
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
            if self.stop_reason:
                status = f"completed: {self.stop_reason}"
                break
        return self.finish(time.perf_counter() - wall0, status)

    def finish(self, wall, status):
        if self.out.last_step != self.step:
            self._write()                             # the final state is always written
        self.out.checkpoint(self.p, self.fields, self.decomp, self._state(), self._session)
        summary = self.out.finish(self._summary(wall, self.n_global, status), self.history, self.log)
        self.log.info(f"{status}: {self.step} steps, t = {self.t:.6g} s, wall {wall:.2f} s, "
                      f"{summary['particle_steps_per_s']:.3g} particle-steps/s")
        if self.ctx.rank == 0:       # summary.json is rank 0's (outputs.finish): pictures, then the result
            from .summary import end_of_run
            end_of_run(self.out.run_dir, self.job, self.scene, self.log)
        return summary

    def _record(self):
        rec = self.scene.recorder
        if rec is not None:
            row = rec(self.step, self.t, self.p, self.reducer)   # collective: a row on every rank, or None
            if row is not None and self.sinks:
                # the discharge as a time series beside the scene's columns (one more small sum)
                mass, count, n, m_in = self.reducer.sum(np.array([
                    self.sinks.mass, float(self.sinks.count), float(self.p.n_owned),
                    float(self.p.owned("m")[self.p.owned("kind") == GRANULAR].sum())]))
                row = {**row, "discharged_mass": float(mass), "discharged_particles": int(round(count)),
                       "particles": int(round(n)), "granular_mass": float(m_in)}
                # reduced values: every rank takes the same decision
                if mass > self._out_last[0]:
                    self._out_last = (float(mass), self.t)
                self.stop_reason = self.stop_reason or self.sinks.stop.reason(
                    self.t, float(mass), float(mass + m_in), self._out_last[1])
            if row is not None and self.ctx.rank == 0:
                self.history.append(row)

    def _sink_summary(self):
        """Discharged mass and particles of a run with sinks (collective), else nothing."""
        if not self.sinks:
            return {}
        mass, count = self.sinks.totals(self.reducer)
        return {"discharged_mass": mass, "discharged_particles": count, "particles_initial": self.scene.n_global}

    def _peak_rss(self):
        own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0
        return {"max_rank": float(self.reducer.max(own)), "sum": float(self.reducer.sum(own))}

    def _summary(self, wall, n_global, status):
        counts = {k: int(self.reducer.sum(v)) for k, v in self.material.counts.items()}
        return {
            "scene": self.scene.name, "status": status, "steps": self.step, "t": self.t,
            "dt_last": self.dt, "ranks": self.ctx.size, "particles": n_global,
            **self._sink_summary(),
            "wall_time_s": wall, "mpigran_version": __version__,
            "renorm_fallback_last": int(self.reducer.sum(self.evaluate.n_fallback)),
            "rebalances": self.n_rebalances,
            "pair_searches": int(self.evaluate.n_builds),
            "imbalance_final": self.decomp.imbalance(self.ctx, self.p.n_owned),
            "guard_counts": counts,
            # peak resident memory (getrusage ru_maxrss, KiB on Linux): the largest rank and the
            # sum, whole run (interpreter, compiled kernels and MPI included), so a user sizes a
            # bigger job from a smaller one (mpigran check's model: mpigran/memory.py)
            "peak_rss_bytes": self._peak_rss(),
            "phase_seconds": {k: float(v) for k, v in self.evaluate.timers.items()},
            "scene_info": {k: (float(v) if isinstance(v, (int, float, np.floating)) else v)
                           for k, v in self.scene.info.items()},
        }
