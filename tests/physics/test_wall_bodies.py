"""Walls as a list of bodies (issue 15 item 3): each body has its own motion."""
import dataclasses
import os
import tomllib

import numpy as np

import mpigran.scenes as scenes
from mpigran.io.reader import open_run
from mpigran.physics.wall_motion import WallMotion

from helpers import ROOT, job_dict, run_serial


def _collapse(tmp_path, name, monkeypatch, gate_motion=None):
    with open(os.path.join(ROOT, "jobs", "collapse_quick.toml"), "rb") as fh:
        d = job_dict(tomllib.load(fh), time={"t_end": 0.02}, output={"interval": 0.01})
    if gate_motion is not None:
        setup = scenes.setup_scene

        def with_moving_gate(job):
            sc = setup(job)
            sc.walls = [dataclasses.replace(b, motion=gate_motion) if b.name == "gate" else b
                        for b in sc.walls]
            return sc
        monkeypatch.setattr("mpigran.simulation.setup_scene", with_moving_gate)
    s = run_serial(d, tmp_path / name, name="collapse_quick")
    monkeypatch.undo()
    return s, open_run(str(tmp_path / name))[-1]


def test_a_body_with_its_own_motion(tmp_path, monkeypatch):
    """The collapse's gate as a separate body: translating at zero speed it gives the fixed
    gate's numbers exactly (through the per-body masking path), and translating upwards
    it leaves the gate particles where its motion puts them while the other walls stay."""
    _, ref = _collapse(tmp_path, "fixed", monkeypatch)
    s0, same = _collapse(tmp_path, "still", monkeypatch, WallMotion("translate", velocity=(0.0, 0.0)))
    assert s0["status"] == "completed"
    for f in ("x", "v", "rho", "sigma"):
        assert np.array_equal(np.asarray(ref[f]), np.asarray(same[f])), f
    up = 0.5                                             # m/s, from t = 0 (the settling ends at 0)
    s1, moved = _collapse(tmp_path, "up", monkeypatch,
                          WallMotion("translate", velocity=(0.0, up), start_time=-0.1))
    assert s1["status"] == "completed"
    kind, x = np.asarray(moved["kind"]), np.asarray(moved["x"])
    x_ref, k_ref = np.asarray(ref["x"]), np.asarray(ref["kind"])
    wall = (kind == 1) & (k_ref == 1)
    dz = x[wall, 1] - x_ref[wall, 1]
    t_moved = s1["t"] + 0.1                              # the settling starts at -0.1 s
    assert np.isclose(dz.max(), up * t_moved, rtol=1e-9)   # the gate (parked at t = 0 as before)
    assert (np.isclose(dz, 0.0, atol=1e-15) | np.isclose(dz, up * t_moved, rtol=1e-9)).all()
    assert (np.isclose(dz, 0.0, atol=1e-15)).sum() > 0     # floor and back wall did not move


def test_group_kinds_masks_the_other_groups_walls():
    """Per group, a WALL row of a body of another group becomes _OTHER_BODY, a WALL row
    of no body too (it belongs to no group), and non-WALL rows keep their kind."""
    from mpigran.particles import GRANULAR, WALL
    from mpigran.physics.walls import _OTHER_BODY, group_kinds
    kind = np.array([GRANULAR, WALL, WALL, WALL, GRANULAR, WALL], dtype=np.int8)
    ids = np.array([0, 10, 20, 30, 11, 99], dtype=np.int64)
    lo = np.array([10, 30, 20], dtype=np.int64)      # bodies [10, 15), [30, 35) in group 0, [20, 25) in group 1
    hi = np.array([15, 35, 25], dtype=np.int64)
    out = np.empty((2, len(kind)), dtype=np.int8)
    group_kinds(kind, ids, lo, hi, np.array([0, 0, 1], dtype=np.int64), out)
    O = _OTHER_BODY
    assert out[0].tolist() == [GRANULAR, WALL, O, WALL, GRANULAR, O]
    assert out[1].tolist() == [GRANULAR, O, WALL, O, GRANULAR, O]
