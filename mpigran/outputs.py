"""What a run writes: snapshot fields, checkpoints, summary.json, history.csv.

Derived fields (void ratio e, pressure p) are computed here from the particle
fields; the collective writing itself is ``io.snapshots`` / ``io.restart``.
"""
from __future__ import annotations

import csv
import json
import os
import time

import numpy as np

from .particles import FIELDS

# Fields carried by a checkpoint beside the evolved ones (all a restart needs).
CHECKPOINT_EXTRA = ("id", "kind", "m", "x_ref", "v")
# Summary counters that are totals over the run: a checkpoint carries them into a restart.
_TOTALS = ("wall_time_s", "rebalances", "pair_searches", "guard_counts", "phase_seconds")


def _add(a, b):
    """Sum of two counter values: numbers, or dicts of numbers by key."""
    if isinstance(a, dict):
        return {k: a.get(k, 0) + b.get(k, 0) for k in dict.fromkeys([*a, *b])}
    return a + b


def derived_field(name, p, job, scene):
    if name == "e":
        return job["material"]["rho_s"] / p.owned("rho") - 1.0
    if name == "p":
        s = p.owned("sigma")
        return -(s[:, 0] + s[:, 1] + s[:, 2]) / 3.0
    return p.owned(name)


class OutputFields:
    def __init__(self, job, scene, ctx):
        from .io.snapshots import SnapshotWriter
        from .jobfile import dump_toml
        self.job, self.scene, self.ctx = job, scene, ctx
        out = job["output"]
        self.run_dir = os.path.abspath(out["path"])
        geometry = ["x"] if out["xdmf"] else []      # the XDMF index needs the positions
        names = [f for f in dict.fromkeys([*out["fields"], *scene.needs_fields, *geometry]) if f != "id"]
        if scene.material == "elastic":
            names = [f for f in names if f != "e"]
        self.names = [f for f in names if f in ("e", "p") or f in FIELDS]
        mat = {k: v for k, v in job["material"].items()}
        meta = {"job": dump_toml(job), "parameters": {"material": mat, "numerics": job["numerics"]},
                "scene": scene.name}
        self.writer = SnapshotWriter(ctx.comm, self.run_dir, scene.dim, scene.n_global, meta,
                                     precision=out["precision"], xdmf=out["xdmf"])
        self.ckpt_interval = out["checkpoint_interval"]
        self.next_ckpt = self.ckpt_interval if self.ckpt_interval > 0 else float("inf")
        self.log_bytes = []
        self.last_step = None
        self.carried = None                  # run totals up to the restart checkpoint
        self.clock0 = None                   # this session's stepping began (first snapshot, or restore)

    def write(self, sim, p):
        fields = {}
        for name in self.names:
            if name in ("e", "p") or p.has(name):
                fields[name] = derived_field(name, p, self.job, self.scene)
        info = self.writer.write(sim.step, sim.t, sim.dt, p.owned("id"), fields)
        self.log_bytes.append((sim.step, info["bytes"], info["seconds"]))
        self.last_step = sim.step
        sim.log.info(f"snapshot step {sim.step} t = {sim.t:.6g} s: {info['bytes'] / 1e6:.2f} MB "
                     f"in {info['seconds']:.3f} s ({info['bytes'] / 1e6 / max(info['seconds'], 1e-9):.1f} MB/s)")
        if self.clock0 is None:
            self.clock0 = time.perf_counter()
        if sim.t >= self.next_ckpt:
            self.checkpoint(sim)
            self.next_ckpt += self.ckpt_interval

    def _totals(self, sim, session):
        """Run totals: the carried ones plus this session's (rank 0's clock and timers)."""
        return session if self.carried is None else {k: _add(self.carried[k], session[k]) for k in _TOTALS}

    # -- checkpoint / restart -------------------------------------------------
    def checkpoint(self, sim):
        from .io.restart import write_checkpoint
        p = sim.p
        names = [f for f in dict.fromkeys([*sim.fields, *CHECKPOINT_EXTRA]) if p.has(f)]
        fields = {f: p.owned(f) for f in names if f != "id"}
        from .io.startup import fingerprint
        now = sim._summary(time.perf_counter() - self.clock0, sim.n_global, "")   # collective
        session = {k: now[k] for k in _TOTALS}
        state = {"t": sim.t, "step": sim.step, "dt": sim.dt, "dt0": sim.dt0, "gamma": sim.gamma,
                 "next_out": sim.next_out, "next_ckpt": self.next_ckpt,
                 "events_done": len(sim.scene.events) - len(sim.events),
                 "job": fingerprint(self.job),
                 "totals": self.ctx.comm.bcast(self._totals(sim, session), root=0)}
        write_checkpoint(self.ctx.comm, self.run_dir, sim.step,
                         sim.t, sim.dt, p.owned("id"), fields,
                         decomposition=sim.decomp.to_dict(), state=state, keep=2)

    def restore(self, sim, path):
        from .io.restart import read_checkpoint
        meta, ids, fields = read_checkpoint(self.ctx.comm, path)
        p = sim.p
        p.keep_owned(np.zeros(p.n_owned, dtype=bool))
        data = {"id": ids, **{k: v for k, v in fields.items() if p.has(k)}}
        p.append_owned(data)
        st = meta["state"]
        sim.t, sim.step, sim.dt, sim.gamma = st["t"], st["step"], st["dt"], st["gamma"]
        sim.events = sim.events[st["events_done"]:]
        self.next_ckpt = st["next_ckpt"]
        self.carried = st.get("totals")      # None: a checkpoint of an older mpigran
        self.clock0 = time.perf_counter()
        sim.restored = st
        # the time series before the checkpoint (history.csv of the interrupted run)
        hist = os.path.join(os.path.dirname(os.path.dirname(meta["file"])), "history.csv")
        if self.ctx.rank == 0 and os.path.exists(hist):
            with open(hist) as fh:
                sim.history = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)
                               if float(r["t"]) <= st["t"] + 1e-12]
        if meta.get("same_layout"):
            # the checkpoint's boxes, into the one decomposition object the halo holds
            sim.decomp.boxes = type(sim.decomp).from_dict(meta["decomposition"]).boxes
        else:
            sim.decomp.compute(self.ctx, p.owned("x"), p.owned("id"))
        sim.halo.migrate(p)

    # -- end of run -------------------------------------------------------------
    def finish(self, sim, summary, history):
        """Write history.csv and summary.json (rank 0); returns the summary with run totals."""
        summary = dict(summary, **self._totals(sim, {k: summary[k] for k in _TOTALS}))
        summary["particle_steps_per_s"] = summary["particles"] * summary["steps"] / max(summary["wall_time_s"], 1e-9)
        if self.ctx.rank != 0:
            return summary
        summary = dict(summary, snapshots=[{"step": s, "bytes": b, "seconds": t}
                                           for s, b, t in self.log_bytes])
        if history:
            keys = list(history[0])
            with open(os.path.join(self.run_dir, "history.csv"), "w", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=keys)
                w.writeheader()
                w.writerows(history)
        post = self.scene.postprocess
        if post is not None:
            try:
                summary["measured"] = post(self.run_dir, self.job)
            except Exception as exc:            # the run's data stay; say why the analysis failed
                summary["measured"] = {"error": f"{type(exc).__name__}: {exc}"}
                sim.log.warn(f"post-processing failed: {exc}")
        with open(os.path.join(self.run_dir, "summary.json"), "w") as fh:
            json.dump(summary, fh, indent=2, default=float)
        return summary
