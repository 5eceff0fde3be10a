"""`mpigran` CLI: exit codes, messages printed once, heavy imports only after validation."""
import os
import pathlib
import shutil
import subprocess
import sys
import time
import types

import pytest

from mpigran import cli

ROOT = pathlib.Path(__file__).resolve().parents[2]
BAD = ROOT / "jobs" / "bad"
PY = sys.executable
GOOD = """\
[scene]
kind = "column"
dx = 0.005

[material]
preset = "table4"
e0 = 0.9

[time]
t_end = 0.5
"""


def _env():
    env = dict(os.environ)
    for var in cli._RANK_VARS:   # pytest may itself run under mpirun
        env.pop(var, None)
    return env


def _run(*args, timeout=60):
    return subprocess.run([PY, "-m", "mpigran", *args], cwd=ROOT, env=_env(), capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture
def good(tmp_path):
    p = tmp_path / "col.toml"
    p.write_text(GOOD)
    return p


def test_check_bad_job_exits_2_with_message():
    r = _run("check", str(BAD / "unknown_key_typo.toml"))
    assert r.returncode == 2
    assert "[material] key 'c5': unknown key (did you mean 'c4'?)" in r.stderr
    assert r.stdout == ""


def test_check_good_job(good):
    r = _run("check", str(good), "--set", "time.t_end=0.2")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("OK: col: column 2-D") and "t_end=0.2 s" in r.stdout


def test_show_job_prints_resolved(good, tmp_path):
    import tomllib
    r = _run("show-job", str(good), "--set", f"output.path={tmp_path / 'out'}")
    assert r.returncode == 0, r.stderr
    shown = tomllib.loads(r.stdout)
    assert shown["material"]["p3"] == pytest.approx(-1.1e-6, rel=1e-12)
    assert shown["output"]["path"] == str(tmp_path / "out")


def test_run_validates_before_heavy_imports():
    code = ("import sys; from mpigran.cli import main; rc = main(['run', sys.argv[1]]); "
            "heavy = [m for m in ('numpy', 'numba', 'mpi4py', 'h5py', 'mpigran.simulation') "
            "if m in sys.modules]; print(rc, heavy)")
    r = subprocess.run([PY, "-c", code, str(BAD / "negative_t_end.toml")], cwd=ROOT, env=_env(),
                       capture_output=True, text=True, timeout=60)
    assert r.stdout.strip() == "2 []", r.stdout + r.stderr
    assert "[time] key 't_end': -1.0 out of range" in r.stderr


def test_run_calls_run_job(good, monkeypatch, tmp_path):
    calls = []
    fake = types.ModuleType("mpigran.run")
    fake.run_job = lambda job, **kw: calls.append((job, kw))
    monkeypatch.setitem(sys.modules, "mpigran.run", fake)
    rc = cli.main(["run", str(good), "--set", "time.t_end=0.1", "--quiet",
                   "--log", str(tmp_path / "x.log"), "--restart", "ck.h5"])
    assert rc == 0 and len(calls) == 1
    job, kw = calls[0]
    assert job["time"]["t_end"] == 0.1 and job["_source"]["name"] == "col"
    assert kw == {"restart": "ck.h5", "quiet": True, "log_file": str(tmp_path / "x.log"), "overwrite": False}


def test_element_calls_driver(good, monkeypatch, capsys):
    calls = []
    fake = types.ModuleType("mpigran.element.driver")

    def run_element(job, csv):
        calls.append((job["scene"]["kind"], csv))
        return {"peak_sigma_xz": 15950.1, "gasified": False, "result": {"t": [0.0, 1.0]}}

    fake.run_element = run_element
    monkeypatch.setitem(sys.modules, "mpigran.element.driver", fake)
    assert cli.main(["element", str(ROOT / "jobs" / "simple_shear_e0890.toml"), "--csv", "out.csv"]) == 0
    assert calls == [("simple_shear", "out.csv")]
    out = capsys.readouterr().out
    assert "peak_sigma_xz = 15950.1" in out and "gasified = False" in out and "result" not in out


def test_non_root_rank_is_silent_but_fails(monkeypatch, capsys):
    monkeypatch.setenv("OMPI_COMM_WORLD_RANK", "1")
    assert cli.main(["check", str(BAD / "malformed.toml")]) == 2
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_info():
    r = _run("info")
    assert r.returncode == 0, r.stderr
    for fragment in ("mpigran", "numba", "mpi4py", "MPI", "h5py", "HDF5", "cores"):
        assert fragment in r.stdout, fragment
    assert "parallel HDF5: " in r.stdout


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="needs mpirun")
@pytest.mark.skipif("OMPI_COMM_WORLD_SIZE" in os.environ, reason="no nested mpirun")
def test_two_ranks_bad_job_fails_fast_and_prints_once():
    bad = BAD / "e0_below_emin.toml"
    t0 = time.perf_counter()
    r = subprocess.run(["mpirun", "--allow-run-as-root", "--oversubscribe", "-n", "2",
                        PY, "-m", "mpigran.cli", "run", str(bad)],
                       cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=60)
    elapsed = time.perf_counter() - t0
    assert r.returncode != 0
    msg = f"{bad}: [material] key 'e0': e0 = 0.55 below e_min = 0.597"
    assert (r.stdout + r.stderr).count(msg) == 1, r.stdout + r.stderr
    assert elapsed < 60
