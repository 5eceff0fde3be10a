"""Issue 18: scenes as data ([scene] kind = "geometry", [[fill]], [[walls]], [[sinks]]).

- the collapse written as geometry boxes gives the built-in collapse's run-out within 1 %;
- a silo with a sink: particles leave, the ids left are never reused, the snapshots store the
  present ids only (compact rows) and XDMF/the reader/restart follow; mass is conserved to
  round-off (in the silo + discharged = initial);
- bad geometry is refused by `mpigran check` with one message naming the key, before any
  particle is made.
"""
import json
import os
import subprocess

import numpy as np
import pytest

import mpigran
from helpers import PY, ROOT, by_id

QUICK = os.path.join(ROOT, "jobs")


def _load(name, sets=()):
    from mpigran.jobfile import load_job
    return load_job(os.path.join(QUICK, name), sets)


def _run(name, out, sets=(), restart=None):
    from mpigran.run import run_job
    job = _load(name, [f"output.path={out}", "output.plots=false", *sets])
    return run_job(job, restart=restart, quiet=True)


def _check(path, *sets):
    return subprocess.run([PY, "-m", "mpigran", "check", str(path), *sum((["--set", s] for s in sets), [])],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)


def test_collapse_as_geometry_matches_the_built_in_scene(tmp_path):
    """Same lattice, same walls: the two scenes differ only in how the gate leaves (parked vs
    removed) and in the order of the ids (summation order), so the run-outs agree closely."""
    from mpigran.scenes import setup_scene
    geo = setup_scene(_load("collapse_geometry_quick.toml"))
    ref = setup_scene(_load("collapse_quick.toml"))
    assert geo.n_global == ref.n_global
    xg = geo.generate(0, geo.n_global)["x"]
    xr = ref.generate(0, ref.n_global)["x"]
    key = lambda x: np.lexsort(np.round(x / 1e-6).T[::-1])      # noqa: E731
    assert np.allclose(xg[key(xg)], xr[key(xr)], atol=1e-12)    # the same lattice points
    a = _run("collapse_geometry_quick.toml", tmp_path / "geo")
    b = _run("collapse_quick.toml", tmp_path / "ref")
    front_a = mpigran.open_run(tmp_path / "geo")[-1]
    front_b = mpigran.open_run(tmp_path / "ref")[-1]
    ga = front_a["x"][front_a["kind"] == 0][:, 0].max()
    gb = front_b["x"][front_b["kind"] == 0][:, 0].max()
    print(f"run-out at t = {a['t']:.3g} s: geometry {ga:.5f} m, built-in {gb:.5f} m, "
          f"{100 * (ga / gb - 1):+.3f} %")
    assert abs(ga / gb - 1) < 0.01
    assert front_a.attrs["n_particles"] == geo.n_global - (geo.walls[2].ids[1] - geo.walls[2].ids[0])
    assert front_a.compact                   # the gate's ids are gone


def test_silo_discharge_conserves_mass_and_compacts_snapshots(tmp_path):
    s = _run("silo2d_quick.toml", tmp_path / "silo")
    run = mpigran.open_run(tmp_path / "silo")
    first, last = run[0], run[-1]
    assert s["discharged_particles"] > 20, s["discharged_particles"]      # the outlet flows
    n0 = s["particles_initial"]
    assert first.attrs["n_particles"] == n0 and not first.compact
    assert last.compact and last.attrs["n_particles"] == s["particles"]
    gone = n0 - last.attrs["n_particles"]
    ids = last["id"]
    assert np.all(np.diff(ids) > 0) and ids.max() < n0                    # ascending, never reused
    assert np.array_equal(last["vertex"], np.arange(len(ids)))
    rows = last.rows_of(np.array([ids[0], ids[-1], -5, n0 + 3]))
    assert rows.tolist() == [0, len(ids) - 1, -1, -1]
    # mass: in the silo + discharged = initial, to round-off, at every recorded step
    hist = np.genfromtxt(tmp_path / "silo" / "history.csv", delimiter=",", names=True)
    m0 = first["m"][first["kind"] == 0].sum()
    err = np.abs(hist["granular_mass"] + hist["discharged_mass"] - m0).max() / m0
    print(f"mass balance: max |M_in + M_out - M_0| / M_0 = {err:.2e}; discharged "
          f"{s['discharged_particles']} particles, {s['discharged_mass']:.4g} kg/m")
    assert err < 1e-12
    m_last = last["m"][last["kind"] == 0].sum()
    assert abs(m_last + s["discharged_mass"] - m0) / m0 < 1e-12
    from mpigran.scenes import setup_scene
    plug = setup_scene(_load("silo2d_quick.toml")).walls[2]
    assert plug.name == "plug"
    assert gone == s["discharged_particles"] + (plug.ids[1] - plug.ids[0])     # the plug left at t = 0
    assert not np.any(plug.holds(ids))
    # XDMF: each grid has its own count and the vertex connectivity
    xdmf = open(tmp_path / "silo" / "run.xdmf").read()
    assert f'NumberOfElements="{last.attrs["n_particles"]}"' in xdmf and ":/vertex" in xdmf


def test_silo_restart_with_removed_particles_is_bit_identical(tmp_path):
    full = tmp_path / "full"
    _run("silo2d_quick.toml", full, ["time.max_steps=1000"])
    part = tmp_path / "part"
    _run("silo2d_quick.toml", part, ["time.max_steps=700"])     # some particles have left by then
    assert json.load(open(part / "summary.json"))["discharged_particles"] > 0
    s = _run("silo2d_quick.toml", part, ["time.max_steps=1000"], restart=str(part))
    a, b = mpigran.open_run(full)[-1], mpigran.open_run(part)[-1]
    assert a.attrs["step"] == b.attrs["step"] and a.compact and b.compact
    assert np.array_equal(a["id"], b["id"])
    for f in ("x", "v", "rho", "sigma"):
        assert np.array_equal(a[f], b[f]), f
    sa = json.load(open(full / "summary.json"))
    assert s["discharged_particles"] == sa["discharged_particles"] > 0
    assert s["discharged_mass"] == sa["discharged_mass"]


def _geometry_job(tmp_path, walls, fill="box = [[0.0, 0.0], [0.1, 0.1]]", extra=""):
    text = f"""
[scene]
kind = "geometry"
dx = 0.005
h_over_dx = 2.0
domain_lo = [-0.03, -0.12]
domain_hi = [0.13, 0.2]

[[fill]]
{fill}

{walls}
{extra}
[material]
preset = "collapse"
e0 = 0.87

[time]
t_end = 0.1
"""
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("walls, fill, needle", [
    ('[[walls]]\nname = "w"\npolygon_file = "no_such_polygon.csv"', None, "no_such_polygon.csv"),
    ('[[walls]]\nname = "floor"\nbox = [[-0.02, -0.02], [0.12, 0.0]]', "box = [[0.0, 0.0], [0.5, 0.1]]",
     "[[fill]] 1"),
    ('[[walls]]\nname = "left"\nbox = [[-0.02, -0.02], [0.045, 0.0]]\n'
     '[[walls]]\nname = "right"\nbox = [[0.06, -0.02], [0.12, 0.0]]\n'
     '[[sinks]]\nname = "out"\nbelow = -0.05\norifice = [[0.03, -0.01], [0.07, -0.01]]', None,
     "narrower than 4 dx"),
    ('[[walls]]\nname = "w"\nbox = [[0.0, 0.0], [0.1, 0.1]]\npolygon = [[0, 0], [1, 0], [1, 1]]', None,
     "exactly one shape key"),
    ('[[walls]]\nname = "w"\nmotion = "rotate"\nbox = [[-0.02, -0.02], [0.12, 0.0]]', None, "'center'"),
    ('[[walls]]\nname = "floor"\nbox = [[-0.02, -0.02], [0.12, 0.0]]\n'
     '[[sinks]]\nname = "out"\nbelow = -0.05\nsymmetry_planes = 1', None, "key 'symmetry_planes': needs an 'orifice'"),
    ('[[walls]]\nname = "left"\nbox = [[-0.02, -0.02], [0.045, 0.0]]\n'
     '[[walls]]\nname = "right"\nbox = [[0.075, -0.02], [0.12, 0.0]]\n'
     '[[sinks]]\nname = "out"\nbelow = -0.05\norifice = [[0.03, -0.01], [0.09, -0.01]]\nsymmetry_planes = 2', None,
     "at most 1 in 2-D"),
    ('[[walls]]\nname = "floor"\nbox = [[-0.02, -0.02], [0.12, 0.0]]\n'
     '[[sinks]]\nname = "out"\nbelow = -0.05\nrate_window = [0.5, 0.2]', None, "key 'rate_window'"),
])
def test_check_refuses_bad_geometry_naming_the_key(tmp_path, walls, fill, needle):
    path = _geometry_job(tmp_path, walls, **({"fill": fill} if fill else {}))
    res = _check(path)
    print(res.stdout, res.stderr)
    assert res.returncode != 0
    assert needle in res.stderr, res.stderr
    assert "Traceback" not in res.stderr and res.stderr.count("error:") == 1


def test_list_tables_only_in_geometry_jobs(tmp_path):
    text = open(os.path.join(QUICK, "collapse_quick.toml")).read() + '\n[[sinks]]\nname = "s"\nbelow = -1.0\n'
    path = tmp_path / "c.toml"
    path.write_text(text)
    res = _check(path)
    assert res.returncode != 0 and 'kind = "geometry"' in res.stderr, res.stderr


def test_check_refuses_an_open_mesh_naming_the_file(tmp_path):
    import trimesh
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.02))
    box.apply_translation((0.0, 0.0, -0.01))
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-2], process=False)   # one face of the box gone
    open_box.export(tmp_path / "floor_open.stl")
    text = f"""
[scene]
kind = "geometry"
dim = 3
dx = 0.005
h_over_dx = 2.0
domain_lo = [-0.06, -0.06, -0.05]
domain_hi = [0.06, 0.06, 0.1]

[[fill]]
box = [[-0.04, -0.04, 0.0], [0.04, 0.04, 0.04]]

[[walls]]
name = "floor"
mesh_file = "floor_open.stl"

[material]
preset = "collapse"
e0 = 0.87

[time]
t_end = 0.1
"""
    path = tmp_path / "open.toml"
    path.write_text(text)
    res = _check(path)
    print(res.stderr)
    assert res.returncode != 0 and "floor_open.stl" in res.stderr and "watertight" in res.stderr, res.stderr
    assert "Traceback" not in res.stderr and "[[walls]] 1 'floor'" in res.stderr


def test_discharge_stop_rule_ends_the_run(tmp_path):
    """[[sinks]] stop_fraction: the run ends (status "completed: ...") once that share has left."""
    text = open(os.path.join(QUICK, "silo2d_quick.toml")).read().replace(
        'name = "outlet"\n', 'name = "outlet"\nstop_fraction = 0.03\n')
    path = tmp_path / "silo_stop.toml"
    path.write_text(text)
    from mpigran.jobfile import load_job
    from mpigran.run import run_job
    s = run_job(load_job(str(path), [f"output.path={tmp_path / 'run'}", "output.plots=false"]), quiet=True)
    assert s["status"].startswith("completed: ") and "stop_fraction 0.03" in s["status"], s["status"]
    frac = s["discharged_mass"] / s["measured"]["granular_mass_initial"]
    assert 0.03 <= frac < 0.06, frac          # stopped at the first recorded step past 3 %
    assert s["t"] < 0.4                        # before t_end


def test_rate_window_is_the_slope_over_those_times():
    """analysis/discharge.steady_rate_between: the slope of M(t) over the records in [t_a, t_b]
    (a start-up before them does not enter), the half ratio 1 for a steady rate, and no rate
    over fewer than 7 records."""
    from mpigran.analysis.discharge import steady_rate_between
    t = np.linspace(0.0, 1.0, 201)
    mass = np.where(t < 0.2, 0.5 * t ** 2 / 0.2 * 3.0, 3.0 * (t - 0.1))     # W = 3 after a ramp
    w, r2, ratio, ta, tb = steady_rate_between(t, mass, 0.3, 0.9)
    assert w == pytest.approx(3.0, rel=1e-12) and ratio == pytest.approx(1.0, rel=1e-12)
    assert ta == pytest.approx(0.3) and tb == pytest.approx(0.9) and r2 == pytest.approx(1.0)
    w0, *_ = steady_rate_between(t, mass, 0.0, 0.9)                      # the ramp inside: lower
    assert w0 < 3.0
    assert steady_rate_between(t, mass, 0.3, 0.31)[0] is None
