"""Static friction of Coulomb walls (numerics.wall_stick_stiffness, docs/walls.md §3.6).

Where a wall row sticks, a tangential spring on the material's displacement over the row holds
the material up to the Coulomb cone; without it a sticking row is the no-slip dummy wall, whose
tangential force is only the material's own shear and the pair viscosity. The scenes are the
block layers of tests/physics/_block_scene.py (Table 4 sand, dx 0.01 m, on mu_w = 0.7 floors)."""
import math
import os

import h5py
import numpy as np
import pytest

import mpigran

import _block_scene as B

DX = 0.01
KAPPA = 0.5
T_END = 0.25
G = 9.81


def _run(tmp_path, name, theta, nz, kappa, mu=0.7, t_end=T_END):
    num = {"wall_stick_stiffness": kappa} if kappa > 0 else None
    d = B.job_dict(t_end, t_end / 2, material={"preset": "table4", "e0": 0.8966}, numerics=num)
    mp = pytest.MonkeyPatch()
    s, h = B.run_block(d, tmp_path / name, mp, theta, [("L", mu, None)], nz=nz)
    mp.undo()
    assert s["status"] == "completed"
    t, u = h["t"], h["u_L"]
    disp = np.concatenate([[0.0], np.cumsum(0.5 * (u[1:] + u[:-1]) * np.diff(t))])
    return t, u, disp


def _acceleration_error(t, u, theta, mu):
    """Relative error of the mean velocity's slope (0.05 s to the end) against g (sin - mu cos)."""
    a = B.slope(t, u, 0.05, T_END)
    th = math.radians(theta)
    an = G * (math.sin(th) - mu * math.cos(th))
    print(f"a = {a:.5f} m/s^2, analytic {an:.5f} ({a / an - 1:+.2e})")
    return a / an - 1


def test_thin_layer_is_held_below_the_cone(tmp_path):
    """One particle row at 20 deg on mu_w = 0.7 (tan 20 = 0.36): with the spring it stops within
    the first 0.05 s, 7e-7 m from where it started (measured), and stays: displacement < 1e-3 dx,
    speed at 0.25 s < 1e-6 m/s. The same layer without the spring slides, measured 3.2 mm in
    0.25 s and accelerating (the creep of the collapse's one-particle tip, docs/rest_state.md):
    asserted > 0.1 dx, so the scene tests what it claims."""
    _, u0, x0 = _run(tmp_path, "off", 20.0, 1, 0.0)
    t, u, x = _run(tmp_path, "on", 20.0, 1, KAPPA)
    print(f"no spring: displacement {x0[-1]:.3e} m, u at the end {u0[-1]:.3e} m/s; "
          f"kappa {KAPPA}: {x[-1]:.3e} m, {u[-1]:.3e} m/s")
    assert x0[-1] > 0.1 * DX
    assert abs(x[-1]) < 1e-3 * DX and np.abs(x[t > 0.05] - x[-1]).max() < 1e-4 * DX
    assert abs(u[-1]) < 1e-6


def test_thin_layer_slides_at_the_coulomb_acceleration(tmp_path):
    """Beyond the cone the spring is dropped and the row slips on it: one particle row at 40 deg
    on mu_w = 0.7 accelerates at g (sin - mu cos) = 1.0453 m/s^2, measured -1.2e-5 relative
    (fit 0.05-0.25 s). Without the spring the same row came out 22 % fast: its rows flipped
    between the no-slip stick, which did not hold it, and the slip."""
    t, u, _ = _run(tmp_path, "slide", 40.0, 1, KAPPA)
    assert abs(_acceleration_error(t, u, 40.0, 0.7)) < 5e-3


def test_sliding_layer_unchanged_by_the_spring(tmp_path):
    """A 5-row layer sliding at 25 deg on mu_w = 0.2: the spring acts on sticking rows only,
    so the acceleration stays g (sin - mu cos) within the sliding tests' 0.5 % (measured -4.9e-4)."""
    t, u, _ = _run(tmp_path, "mu02", 25.0, 5, KAPPA, mu=0.2)
    assert abs(_acceleration_error(t, u, 25.0, 0.2)) < 5e-3


def test_restart_continues_the_spring(tmp_path):
    """The spring's displacement is an evolved particle field (wall_xi), in the checkpoint:
    200 steps of the held row and 100 + 100 restarted give the same particles bit for bit."""
    d = B.job_dict(1.0, 1.0, material={"preset": "table4", "e0": 0.8966},
                   numerics={"wall_stick_stiffness": KAPPA})
    d["time"]["max_steps"] = 200
    mp = pytest.MonkeyPatch()
    B.run_block(d, tmp_path / "full", mp, 20.0, [("L", 0.7, None)], read=False, nz=1)
    mp.undo()
    B.run_restarted(d, tmp_path / "half", mp, 20.0, [("L", 0.7, None)], 200, nz=1)
    mp.undo()
    a, b = (mpigran.open_run(str(tmp_path / k))[-1] for k in ("full", "half"))
    assert a.attrs["step"] == b.attrs["step"] == 200
    for f in ("x", "v", "rho", "sigma"):
        assert np.array_equal(np.asarray(a[f]), np.asarray(b[f])), f
    xi = {}
    for k in ("full", "half"):          # wall_xi is not a snapshot field: the checkpoints, by id
        with h5py.File(tmp_path / k / "checkpoints" / "ckpt_00000200.h5") as fh:
            xi[k] = np.asarray(fh["fields/wall_xi"])[np.argsort(np.asarray(fh["id"]))]
    assert np.abs(xi["full"]).max() > 0.0      # the springs are loaded
    assert np.array_equal(xi["full"], xi["half"])


def test_collapse_floor_friction_builds_a_coulomb_floor():
    """[scene] floor_friction makes the collapse's floor a Coulomb body with n_wall = +z on its
    rows (zero elsewhere) and, with the spring, the evolved wall_xi; without the two keys the
    scene has neither (the no-slip floor, nothing allocated)."""
    from mpigran.jobfile import load_job
    from mpigran.particles import WALL
    from mpigran.scenes import setup_scene
    quick = os.path.join(B.ROOT, "jobs", "collapse_quick.toml")
    sc = setup_scene(load_job(quick, ["scene.floor_friction=0.7", "numerics.wall_stick_stiffness=0.5"]))
    floor = [w for w in sc.walls if w.name == "floor"][0]
    assert floor.friction == 0.7 and all(not w.frictional for w in sc.walls if w.name != "floor")
    assert "wall_xi" in sc.evolved and "n_wall" in sc.fields
    d = sc.generate(0, sc.n_global)
    ids = np.arange(sc.n_global)
    on = floor.holds(ids)
    assert np.all(d["kind"][on] == WALL)
    assert np.array_equal(d["n_wall"][on], np.tile([0.0, 1.0], (on.sum(), 1)))
    assert np.all(d["n_wall"][~on] == 0.0)
    import tomllib
    from mpigran.jobfile import resolve_dict
    with open(quick, "rb") as fh:
        d = tomllib.load(fh)
    del d["scene"]["floor_friction"], d["numerics"]["wall_stick_stiffness"]
    plain = setup_scene(resolve_dict(d, name="plain"))
    assert "wall_xi" not in plain.evolved and "n_wall" not in plain.fields
    assert not any(w.frictional for w in plain.walls)


def test_axisymmetric_floor_friction_builds_a_coulomb_floor():
    """The axisymmetric column's floor takes the same key: n_wall = +z on the floor's rows,
    zero on the column and the cylinder, the floor alone frictional."""
    from mpigran.jobfile import load_job
    from mpigran.scenes import setup_scene
    quick = os.path.join(B.ROOT, "jobs", "collapse3d_axisymmetric_quick.toml")
    sc = setup_scene(load_job(quick))
    assert "wall_xi" in sc.evolved          # the committed job has the floor keys
    floor = [w for w in sc.walls if w.name == "floor"][0]
    assert floor.friction == 1.0 and all(not w.frictional for w in sc.walls if w.name != "floor")
    d = sc.generate(0, sc.n_global)
    on = floor.holds(np.arange(sc.n_global))
    assert np.array_equal(d["n_wall"][on], np.tile([0.0, 0.0, 1.0], (on.sum(), 1)))
    assert np.all(d["n_wall"][~on] == 0.0)


@pytest.mark.mpi
def test_held_row_rank_invariant(tmp_path):
    """The held row (20 deg, mu_w 0.7, the spring) over 12 columns, 200 steps at 1 and 2 ranks,
    the cut across the row and its floor: the same particles by id within 1e-10 of each field's
    largest value."""
    rel = B.rank_difference(tmp_path, (20, 200, KAPPA, 0.7, 1), 200)
    assert max(rel.values()) <= 1e-10, rel
