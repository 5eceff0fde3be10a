"""A granular layer sliding on frictional floors, built as a Scene for tests/physics/test_wall_friction.py.

The layer is periodic along x (a block without free ends: a cohesionless block with
vertical faces would slump), ``nz`` rows of dx on a floor of ``nw`` wall rows, gravity
tilted by theta as in scenes/layer.py: g = g (sin theta, -cos theta). Several layers may
be stacked, each on its own floor body (its own motion and friction), 6 h apart.
The initial stress is the layer's equilibrium at rest on the slope: geostatic with
sigma_xz = rho g sin(theta) (H - z) (K0 = 0.5).

``run_block(job, path, monkeypatch, ...)`` runs it through mpigran.simulation.Simulation
(``setup_scene`` monkeypatched to return it); ``job_from_quick`` resolves a valid job from
jobs/collapse_quick.toml with the material and numerics of the tests.
"""
from __future__ import annotations

import csv
import math
import os
import sys
import tomllib

import numpy as np

from mpigran.domain import Domain
from mpigran.particles import GRANULAR, WALL
from mpigran.physics.wall_motion import WallMotion
from mpigran.physics.walls import wall_body
from mpigran.scenes import add_state_fields
from mpigran.scenes.base import Scene
from mpigran.scenes.granular import EVOLVED, FIELDS, NEEDS, bulk_density, geostatic_stress, particles
from mpigran.scenes.segments import Segments, lattice

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FIXED = WallMotion("fixed")


def job_dict(t_end, dt_out=None, material=None, numerics=None):
    """A job dict from jobs/collapse_quick.toml (its scene section only makes the job valid)."""
    with open(os.path.join(ROOT, "jobs", "collapse_quick.toml"), "rb") as fh:
        d = tomllib.load(fh)
    d = {k: dict(v) for k, v in d.items()}
    d["material"].update(material or {})
    d["numerics"]["wall_stick_stiffness"] = 0.0    # the quick job's floor spring: only where asked for
    d["numerics"].update(numerics or {})
    if d["numerics"]["wall_stick_stiffness"] > 0.0:
        d["scene"]["floor_friction"] = 1.0     # the validator's check only: block_scene builds the walls
    d["time"] = {"t_end": t_end}
    d["output"] = {"interval": dt_out or t_end}
    return d


def block_scene(job, theta_deg, layers, nx=10, nz=5, nw=4, u0=0.0):
    """Scene: layers = [(name, friction, motion)], stacked from z = 0 up; u0 (m/s) the layers'
    initial velocity down the slope (their floors' v = u0 too: the slip state, docs/walls.md §3.1)."""
    sc, mat = job["scene"], job["material"]
    dx, h, g = sc["dx"], sc["h_over_dx"] * sc["dx"], sc["g"]
    theta = math.radians(theta_deg)
    rho = bulk_density(mat)
    H, Lx = nz * dx, nx * dx
    pitch = H + nw * dx + 6.0 * h               # floor base to floor base
    segs = Segments()
    info = {"layers": []}
    bodies = []

    def granular(z0):
        def make(local):
            x = lattice(local, (nx, nz), (0.0, z0), dx)
            sig = geostatic_stress(z0 + H - x[:, 1], rho, g, 0.5, mat["p_seed"], math.cos(theta),
                                   tan_shear=math.tan(theta))
            d = particles(x, GRANULAR, rho, dx, 2, sig)
            d["v"][:, 0] = u0
            d["n_wall"] = np.zeros_like(x)
            return d
        return make

    def floor(z0):
        def make(local):
            x = lattice(local, (nx, nw), (0.0, z0 - nw * dx), dx)
            d = particles(x, WALL, rho, dx, 2)
            d["v"][:, 0] = u0
            d["n_wall"] = np.tile([0.0, 1.0], (len(x), 1))
            return d
        return make

    for k, (name, mu, motion) in enumerate(layers):
        z0 = k * pitch
        segs.add(f"layer:{name}", nx * nz, granular(z0))
        segs.add(name, nx * nw, floor(z0))
        kw = {} if mu is None else {"friction": mu}      # None: the default (no-slip)
        bodies.append(wall_body(name, segs.id_range(name), motion or FIXED, dx, g, H, **kw))
        info["layers"].append((name, segs.id_range(f"layer:{name}")))
    top = (len(layers) - 1) * pitch + H + 20.0 * H
    recorder = _recorder(info["layers"], rho * dx * dx)
    return Scene(name="block", dim=2, domain=Domain((0.0, -nw * dx), (Lx, top), (True, False)),
                 n_global=segs.n, h=h, dx=dx, fields=FIELDS + ["n_wall"], evolved=EVOLVED,
                 generate=segs.generate, material="granular", momentum=True,
                 gravity=g * np.array([math.sin(theta), -math.cos(theta)]), walls=bodies,
                 recorder=recorder, needs_fields=NEEDS, info={"n_granular": len(layers) * nx * nz})


def _recorder(layers, m0):
    """Every step: per layer the mean velocity (u, w) and mean height of its particles."""
    def record(step, t, p, reducer):
        ids, kind = p.owned("id"), p.owned("kind")
        vals = []
        for _, (lo, hi) in layers:
            sel = (ids >= lo) & (ids < hi) & (kind == GRANULAR)
            v, x = p.owned("v")[sel], p.owned("x")[sel]
            vals += [float(v[:, 0].sum()), float(v[:, 1].sum()), float(x[:, 1].sum()), float(sel.sum())]
        tot = reducer.sum(np.array(vals))
        row = {"t": t}
        for k, (name, _) in enumerate(layers):
            su, sw, sz, n = tot[4 * k: 4 * k + 4]
            row[f"u_{name}"], row[f"w_{name}"], row[f"z_{name}"] = su / n, sw / n, sz / n
        return row
    return record


def run_block(d, path, monkeypatch, theta_deg, layers, read=True, **geom):
    """Run the scene of ``block_scene`` for the job dict d; returns (summary, history columns)."""
    import mpigran.simulation as simulation
    from helpers import run_serial

    def setup(job):
        scene = block_scene(job, theta_deg, layers, **geom)
        return add_state_fields(scene, job)      # as mpigran.scenes.setup_scene does
    monkeypatch.setattr(simulation, "setup_scene", setup)
    s = run_serial(d, path, name="block")
    return s, (read_history(path) if read else None)


def run_restarted(d, path, monkeypatch, theta_deg, layers, steps, **geom):
    """The job d run for ``steps`` steps in two halves: the second restarted from the first's
    checkpoint (same folder)."""
    import mpigran.simulation as simulation
    from mpigran.jobfile import resolve_dict
    from mpigran.run import run_job

    def setup(job):
        scene = block_scene(job, theta_deg, layers, **geom)
        return add_state_fields(scene, job)      # as mpigran.scenes.setup_scene does
    monkeypatch.setattr(simulation, "setup_scene", setup)
    for n, restart in ((steps // 2, None), (steps, os.path.join(path, "checkpoints"))):
        dd = {k: dict(v) for k, v in d.items()}
        dd["time"]["max_steps"] = n
        dd["output"].update(path=str(path), plots=False)
        run_job(resolve_dict(dd, name="block"), restart=restart, quiet=True)


def rank_difference(tmp_path, args, steps, fields=("x", "v", "rho", "sigma")):
    """Run this module under mpirun at 1 and 2 ranks (``args``: THETA STEPS [KAPPA MU NZ], see
    ``__main__``) and return {field: max |2 ranks - 1| / max |1 rank|} by id at the last snapshot."""
    import subprocess
    from helpers import PY, by_id
    from mpigran.launch import mpirun_command
    import mpigran
    snaps = {}
    for n in (1, 2):
        out = tmp_path / f"n{n}"
        cmd = mpirun_command(n) + [PY, __file__, str(out), *map(str, args)]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT, os.path.join(ROOT, "tests")]))
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
        assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
        snaps[n] = mpigran.open_run(str(out))[-1]
    assert snaps[1].attrs["step"] == snaps[2].attrs["step"] == steps
    rel = {}
    for f in fields:
        a, b = by_id(snaps[1], f)[0], by_id(snaps[2], f)[0]
        rel[f] = float(np.abs(a - b).max() / np.abs(a).max())
        print(f"field {f}: 2 ranks vs 1, max rel diff {rel[f]:.2e}")
    return rel


def read_history(path):
    with open(os.path.join(path, "history.csv")) as fh:
        return {k: np.array(v) for k, v in _columns(csv.DictReader(fh)).items()}


def _columns(rows):
    cols = {}
    for r in rows:
        for k, v in r.items():
            cols.setdefault(k, []).append(float(v))
    return cols


def slope(t, u, t0, t1):
    """Least-squares slope of u(t) over [t0, t1] (m/s^2)."""
    sel = (t >= t0) & (t <= t1)
    return float(np.polyfit(t[sel], u[sel], 1)[0])


if __name__ == "__main__":
    # under mpirun (the rank checks of test_wall_friction, test_static_friction):
    # OUT THETA STEPS [KAPPA MU NZ]: one layer on a floor of friction MU (0.2), the stick spring KAPPA (0)
    import pytest
    out, theta, steps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    kappa, mu, nz = (float(sys.argv[4]), float(sys.argv[5]), int(sys.argv[6])) if len(sys.argv) > 6 else (0.0, 0.2, 5)
    d = job_dict(1.0, 1.0, material={"preset": "table4", "e0": 0.8966},
                 numerics={"wall_stick_stiffness": kappa} if kappa > 0 else None)
    d["time"]["max_steps"] = steps
    mp = pytest.MonkeyPatch()
    # one layer, 12 columns: its x extent is the longest, so the RCB cut crosses the layer
    # and the floor (wall-granular pairs across ranks, ghosts of both)
    run_block(d, out, mp, theta, [("mu02" if kappa == 0 else "L", mu, None)], read=False, nx=12, nz=nz)
