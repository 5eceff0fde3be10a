"""One benchmark case (run under mpirun by scripts/bench): the full granular step.

A block under gravity on a no-slip floor of dummy particles (periodic in x):
hypoplastic + Bagnold, renormalisation, walls, predictor-corrector, MLS filter
at its default interval. It is driven through the same ``Simulation`` as
``mpigran run`` (start / advance), so what is timed is what users run.

    python -m mpigran.bench --n 100000 --steps 5 --json out.json

Prints nothing but the JSON (rank 0); scripts/bench makes the table.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import tempfile
import time


def job_for(n, dx=0.002, h_over_dx=2.0, dim=2):
    """A column job with about n granular particles, in SI: 2:1 wide in 2-D; in 3-D a
    2:2:1 block (x, y periodic), the same column in 3-D (docs/method/scenes.md §9)."""
    if dim == 2:
        nx = max(int(round(math.sqrt(2.0 * n))), 40)
        nz = max(int(round(n / nx)), 10)
        extra = {}
    else:
        nz = max(int(round((n / 4.0) ** (1.0 / 3.0))), 10)
        nx = max(int(round(math.sqrt(n / nz))), math.ceil(4 * h_over_dx))
        extra = {"dim": 3, "span": nx * dx}
    return {
        "scene": {"kind": "column", "dx": dx, "h_over_dx": h_over_dx, "width": nx * dx,
                  "height": nz * dx, "K0": 0.5, "wall_layers": 4, **extra},
        "material": {"preset": "table4", "e0": 0.8966},
        "numerics": {"chi": 1.0, "c": 40.0},
        "time": {"t_end": 1e3},
        "output": {"interval": 1e3, "xdmf": False, "plots": False,
                   "fields": ["id", "x", "v", "rho", "e", "sigma", "p"]},
    }


def elastic_job_for(n, dx=0.001):
    """The periodic elastic bar (issue 3's benchmark), about n particles, 40 rows."""
    rows = 40
    cols = max(int(round(n / rows)), rows)
    return {
        "scene": {"kind": "elastic_pulse", "dx": dx, "h_over_dx": 1.5, "length": cols * dx,
                  "width": rows * dx, "pulse_width": 0.1 * cols * dx},
        "material": {"preset": "elastic", "E": 1e6, "nu": 0.3, "rho": 1000.0},
        "numerics": {"chi": 0.3, "c": 40.0, "alpha_av": 0.0},
        "time": {"t_end": 1e3},
        "output": {"interval": 1e3, "xdmf": False, "plots": False, "fields": ["id", "x", "v", "sigma"]},
    }


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, required=True, help="granular particles (approx.)")
    ap.add_argument("--steps", type=int, default=5, help="measured steps (median reported)")
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--h-over-dx", type=float, default=2.0)
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2, help="granular case in 2-D or 3-D")
    ap.add_argument("--json", default=None)
    ap.add_argument("--scene", choices=("granular", "elastic"), default="granular")
    a = ap.parse_args(argv)

    from .jobfile import resolve_dict
    from .log import Log
    from .parallel.context import ParallelContext
    from .simulation import Simulation
    ctx = ParallelContext.world()
    tmp = tempfile.mkdtemp(prefix="mpigran-bench-") if ctx.rank == 0 else None
    tmp = ctx.comm.bcast(tmp, root=0)
    d = job_for(a.n, h_over_dx=a.h_over_dx, dim=a.dim) if a.scene == "granular" else elastic_job_for(a.n)
    d["output"]["path"] = os.path.join(tmp, "run")
    job = resolve_dict(d, name="bench")
    log = Log(ctx.rank, quiet=True)
    rss0 = _rss_now()                             # baseline: interpreter, numpy, numba, MPI
    t0 = time.perf_counter()
    sim = Simulation(job, ctx, log)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.start()                                   # first evaluation: loads / compiles kernels
    t_first = time.perf_counter() - t0
    for _ in range(a.warmup):
        sim.advance(1e9)
    sim.evaluate.timers.clear()
    sim.halo.reset_counters()
    census = _Census(sim)                        # exact counts of the measured steps (perf model)
    step_times, cpu_times = [], []
    for _ in range(a.steps):
        ctx.barrier()
        t0, c0 = time.perf_counter(), time.process_time()
        sim.advance(1e9)
        cpu_times.append(time.process_time() - c0)    # this rank's CPU: robust on shared cores
        ctx.barrier()
        step_times.append(time.perf_counter() - t0)
    census.stop()
    phases = {k: v / a.steps for k, v in sim.evaluate.timers.items()}
    hc = {k: dict(c) for k, c in sim.halo.counters.items()}   # the measured steps only
    per_rank = census.per_rank(ctx, hc, a.steps)   # collective
    t0 = time.perf_counter()
    sim.out.write(sim.step, sim.t, sim.dt, sim.p, log)
    t_snap = time.perf_counter() - t0
    ctx.barrier()
    t0 = time.perf_counter()                     # one forced re-decomposition + migration
    sim.decomp.compute(ctx, sim.p.owned("x"), sim.p.owned("id"))
    sim.halo.migrate(sim.p)
    ctx.barrier()
    t_rebalance = time.perf_counter() - t0
    rss_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0
    red = sim.reducer
    n_loc = sim.p.n_owned
    halo_bytes = sum(c.get("bytes", 0) for c in hc.values()) / a.steps
    messages = sum(c.get("messages", 0) for c in hc.values()) / a.steps   # sent, all phases
    ghosts = hc["build"].get("rows", 0) / a.steps    # ghost rows filled by the builds of a step
    # per-rank figures -> max over ranks (the slowest rank sets the pace)
    vals = red.max([(rss_peak - rss0) / max(n_loc, 1), t_first, t_snap, halo_bytes, rss_peak,
                    messages, ghosts])
    msg_phase = red.max([hc[k].get("messages", 0) / a.steps for k in ("build", "refresh", "migrate")])
    phase_names = sorted(phases)
    ph = red.max([phases[k] for k in phase_names]) if phase_names else []
    med = statistics.median(step_times)
    n_global = sim.n_global
    out = {
        "ranks": ctx.size, "particles": n_global, "granular_target": a.n, "h_over_dx": a.h_over_dx,
        "dim": job["scene"]["dim"],
        "steps_measured": a.steps, "step_median_s": med, "step_times_s": step_times,
        "particle_steps_per_s": n_global / med,
        "particle_steps_per_s_per_core": n_global / med / ctx.size,
        "phase_s_per_step": dict(zip(phase_names, map(float, ph))),
        "snapshot_write_s": float(vals[2]), "first_evaluation_s": float(vals[1]),
        "build_s": t_build, "rebalance_s": t_rebalance, "scene": a.scene,
        "peak_rss_bytes_per_particle": float(vals[0]), "peak_rss_bytes": float(vals[4]),
        "halo_bytes_per_step": float(vals[3]), "dt_s": sim.dt,
        "messages_per_step": float(vals[5]), "ghosts_per_step": float(vals[6]),
        "messages_per_step_by_phase": dict(zip(("build", "refresh", "migrate"), map(float, msg_phase))),
        "pairs_per_particle": sim.evaluate.n_pairs / max(n_loc, 1),
        # exact per-rank counts of the measured steps (docs/performance.md "Performance model")
        "per_rank": per_rank, "allreduces_per_step": census.allreduces / a.steps,
        # CPU seconds per step (median over steps, max over ranks; without the closing
        # barrier): what the step costs when other jobs take the cores' time
        "step_cpu_median_s": float(red.max(statistics.median(cpu_times))),
        "step_cpu_times_s": cpu_times,
        "build_radius": census.radius, "boxes": sim.decomp.boxes.tolist(),
        "domain": sim.scene.domain.to_dict(), "dx": sim.scene.dx,
    }
    out["phase_s_per_step"]["integrate+other"] = max(
        0.0, med - sum(out["phase_s_per_step"].values()))
    out["output_share_at_default_interval"] = _output_share(job, sim.dt, med, out["snapshot_write_s"])
    if ctx.rank == 0:
        text = json.dumps(out, indent=1)
        if a.json:
            with open(a.json, "w") as fh:
                fh.write(text)
        print(text)


class _Census:
    """Counts of the measured steps that the halo counters do not keep: per build the rows
    sent to other ranks, the own periodic images and the data destinations (from the
    halo's send plan), the build radius, and every Allreduce of the Reducer (wrapping
    reductions._allreduce and _iallreduce, which all its methods call). Timing is not affected."""

    def __init__(self, sim):
        from .parallel import reductions
        self.sim, self.mod = sim, reductions
        self.builds, self.sent, self.images, self.dests, self.radius = 0, 0, 0, 0, None
        self.ghosts = 0
        self.allreduces = 0
        self._orig_allreduce = reductions._allreduce
        self._orig_iallreduce = reductions._iallreduce
        self._orig_build = sim.halo.build

        def allreduce(*args, **kw):
            self.allreduces += 1
            return self._orig_allreduce(*args, **kw)

        def iallreduce(*args, **kw):            # the step's posted dt reduction (Reducer.start_max)
            self.allreduces += 1
            return self._orig_iallreduce(*args, **kw)

        def build(p, fields, radius=None):
            self._orig_build(p, fields, radius)
            halo = sim.halo
            me = halo.ctx.rank
            sends = halo._plan["sends"]            # {dest: (rows, shifts)}, own images at me
            self.builds += 1
            self.sent += sum(len(r) for d, (r, _) in sends.items() if d != me)
            self.images += len(sends[me][0]) if me in sends else 0
            self.dests = sum(1 for d in sends if d != me)
            self.ghosts = p.n_ghost                  # migrate drops them at the step's end
            self.radius = halo.radius if radius is None else float(radius)
        reductions._allreduce = allreduce
        reductions._iallreduce = iallreduce
        sim.halo.build = build                     # instance attribute: RateEvaluator calls it

    def stop(self):
        self.mod._allreduce = self._orig_allreduce
        self.mod._iallreduce = self._orig_iallreduce
        del self.sim.halo.build

    def per_rank(self, ctx, hc, steps):
        """[rank] lists on every rank (gathered): owned, ghosts, pairs, plan, per-step rows,
        messages and bytes by phase."""
        import numpy as np
        from .parallel.reductions import gatherv_rows
        sim, nb = self.sim, self.sim.halo.neighbours()
        b = max(self.builds, 1)
        cols = {
            "n_owned": sim.p.n_owned, "n_ghost": self.ghosts, "pairs": sim.evaluate.n_pairs,
            "plan_send_ranks": len(nb.send_ranks), "plan_recv_ranks": len(nb.recv_ranks),
            "data_dests": self.dests, "remote_rows_sent_per_build": self.sent / b,
            "own_images_per_build": self.images / b, "builds_per_step": self.builds / steps,
        }
        for ph in ("build", "refresh", "migrate"):
            for k in ("calls", "messages", "bytes", "rows", "collectives"):
                cols[f"{ph}_{k}_per_step"] = hc[ph][k] / steps
        names = list(cols)
        rows = gatherv_rows(ctx, np.array([[float(cols[k]) for k in names]]), all_ranks=True)
        return {k: rows[:, i].tolist() for i, k in enumerate(names)}


def _output_share(job, dt, step_s, snap_s):
    """Snapshot share of run time at the job schema's default interval (t_end / 20 of a 1 s run)."""
    interval = 1.0 / 20.0
    steps_between = max(interval / dt, 1.0)
    return snap_s / (snap_s + steps_between * step_s)


def _rss_now():
    """Current resident set size in bytes (Linux /proc)."""
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


if __name__ == "__main__":
    main()
