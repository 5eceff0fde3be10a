"""Issue 16 at one rank: a run folder belongs to one run, restarts check what they continue,
faults end with one message and a documented exit status (README "Exit status and failures").

Runs whose old behaviour was a crash or a hang are started as subprocesses (a crash in
process would abort pytest's MPI); the others run in process on jobs/collapse_quick.toml.
"""
import glob
import hashlib
import json
import os
import socket
import subprocess
import sys
import tomllib

import pytest

import mpigran
from helpers import ROOT
from mpigran.jobfile import resolve_dict
from mpigran.run import run_job

QUICK = os.path.join(ROOT, "jobs", "collapse_quick.toml")
with open(QUICK, "rb") as _fh:
    BASE = tomllib.load(_fh)


def _job(path, **sections):
    d = {k: dict(v) for k, v in BASE.items()}
    d.setdefault("output", {}).update(path=str(path), plots=False, interval=0.002)
    for sec, vals in sections.items():
        d.setdefault(sec, {}).update(vals)
    return resolve_dict(d, name="quick")


def _run(path, steps, restart=None, overwrite=False, **sections):
    time_ = dict(sections.pop("time", {}), max_steps=steps)
    extra = {"overwrite": True} if overwrite else {}
    return run_job(_job(path, time=time_, **sections), restart=restart, quiet=True, **extra)


def _exit_status(fn, *args, **kwargs):
    with pytest.raises(SystemExit) as e:
        fn(*args, **kwargs)
    return e.value.code


def _files(folder):
    """Every file of a folder -> sha256 of its content."""
    out = {}
    for p in glob.glob(os.path.join(folder, "**"), recursive=True):
        if os.path.isfile(p):
            with open(p, "rb") as fh:
                out[os.path.relpath(p, folder)] = hashlib.sha256(fh.read()).hexdigest()
    return out


def _cli(*args, timeout=180):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OMPI_COMM_WORLD", "PMIX_", "PMI_"))}
    return subprocess.run([sys.executable, "-m", "mpigran", *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _one_error(res, status, *words):
    assert res.returncode == status, res.stdout + res.stderr
    assert "Traceback" not in res.stderr, res.stderr
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1, res.stderr
    for w in words:
        assert w in errors[0], errors[0]


def test_restart_of_a_finished_run_changes_nothing_and_a_raised_end_continues(tmp_path, capsys):
    run = tmp_path / "run"
    _run(run, 20)
    before = _files(run)
    assert _run(run, 20, restart=run / "checkpoints") is None
    assert "nothing to do" in capsys.readouterr().err
    assert _files(run) == before
    s = _run(run, 30, restart=run / "checkpoints")
    assert s["steps"] == 30 and s["status"] == "completed"
    after = _files(run)
    assert all(after[f] == h for f, h in before.items() if f.startswith("snapshots/"))
    assert list(mpigran.open_run(run).steps)[-1] == 30


def test_a_folder_holding_another_run_is_refused_then_overwritten(tmp_path, capsys):
    run = tmp_path / "run"
    _run(run, 10)
    capsys.readouterr()
    assert _exit_status(_run, run, 5) == 2
    err = capsys.readouterr().err
    assert f"output folder {run} holds another run" in err and "--overwrite" in err and "--restart" in err
    assert list(mpigran.open_run(run).steps)[-1] == 10          # untouched
    s = _run(run, 5, overwrite=True)
    assert s["steps"] == 5
    r = mpigran.open_run(run)
    assert r.steps[0] == 0 and r.steps[-1] == 5 and len(set(r.times)) == len(r)
    assert len(glob.glob(str(run / "checkpoints" / "ckpt_*.h5"))) == 1


def test_lock_refuses_a_live_run_and_replaces_a_stale_one(tmp_path):
    from mpigran.io.startup import LOCK, RunFolder, RunRefused, _process_start
    a, b = RunFolder(str(tmp_path)), RunFolder(str(tmp_path))
    a.acquire()
    with pytest.raises(RunRefused, match=f"in use by another run \\(pid {os.getpid()} "):
        b.acquire()
    a.release()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock = tmp_path / LOCK
    for held in ({"pid": dead.pid},                                   # process gone
                 {"pid": os.getpid(), "start": "not " + str(_process_start(os.getpid()))}):  # pid reused
        lock.write_text(json.dumps({"host": socket.gethostname(), "since": "earlier", **held}))
        c = RunFolder(str(tmp_path))
        c.acquire()
        assert any("stale lock" in n for n in c.notes)
        assert json.loads(lock.read_text())["pid"] == os.getpid()
        c.release()
    assert not lock.exists()


def test_restart_refuses_another_job_and_warns_on_changed_numerics(tmp_path, capsys):
    run = tmp_path / "run"
    _run(run, 10)
    capsys.readouterr()
    ck = run / "checkpoints"
    assert _exit_status(_run, tmp_path / "b", 20, restart=ck, scene={"g": 5.0}) == 2
    err = capsys.readouterr().err
    assert "is of another job" in err and "scene.g (9.81 -> 5.0)" in err
    assert _exit_status(_run, tmp_path / "c", 20, restart=ck, material={"e0": 0.8}) == 2
    assert "material.e0" in capsys.readouterr().err
    pulse = os.path.join(ROOT, "jobs", "elastic_pulse.toml")
    res = _cli("run", pulse, "--quiet", "--set", f"output.path={tmp_path / 'd'}", "--restart", ck)
    _one_error(res, 2, "is of another job", "scene.kind ('collapse' -> 'elastic_pulse')")
    s = _run(tmp_path / "e", 20, restart=ck, numerics={"chi": 0.5})
    assert s["steps"] == 20
    assert "numerics differ from the checkpoint's: numerics.chi" in capsys.readouterr().err


@pytest.mark.parametrize("key", ["material.c4", "numerics.c"])
def test_a_zero_time_step_stops_at_the_first_step(tmp_path, key):
    res = _cli("run", QUICK, "--quiet", "--set", f"{key}=1e308", "--set", f"output.path={tmp_path}/r",
               timeout=120)
    _one_error(res, 3, "run stopped: time step", "(rule: ", "cannot advance t to t_end")


def test_fields_without_positions_still_write_the_xdmf(tmp_path):
    out = tmp_path / "r"     # the elastic pulse's analysis needs no fields (a collapse's needs x)
    res = _cli("run", os.path.join(ROOT, "jobs", "elastic_pulse.toml"), "--quiet", "--set", f"output.path={out}",
               "--set", 'output.fields=["rho"]', "--set", "time.max_steps=3", "--set", "output.plots=false")
    assert res.returncode == 0, res.stderr
    snap = mpigran.open_run(out)[-1]
    assert set(snap) == {"id", "x", "x3", "rho"}
    assert "snap_00000003.h5:/x3" in (out / "run.xdmf").read_text()


def test_io_faults_are_one_line_with_exit_4(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("")
    long = tmp_path / ("x" * 300)
    for path, words in ((afile, [str(afile), "is a file, not a folder"]),
                        (long, ["cannot write", "File name too long"])):
        res = _cli("run", QUICK, "--quiet", "--set", f"output.path={path}", "--set", "time.max_steps=2")
        _one_error(res, 4, *words)
    run = tmp_path / "run"
    _run(run, 5)
    ck = sorted(glob.glob(str(run / "checkpoints" / "ckpt_*.h5")))[-1]
    with open(ck, "r+b") as fh:
        fh.truncate(os.path.getsize(ck) // 2)
    res = _cli("run", QUICK, "--quiet", "--set", f"output.path={run}", "--set", "time.max_steps=10",
               "--restart", run / "checkpoints")
    _one_error(res, 4, ck, "unreadable")


def test_io_fault_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m,ro", "tmpfs", str(ro)],
                                           capture_output=True).returncode:
        pytest.skip("needs root to mount a read-only tmpfs (root ignores file permissions)")
    try:
        res = _cli("run", QUICK, "--quiet", "--set", f"output.path={ro / 'r'}", "--set", "time.max_steps=2")
        _one_error(res, 4, str(ro / "r"), "Read-only file system")
    finally:
        subprocess.run(["umount", "-l", str(ro)])


def test_open_run_skips_a_truncated_snapshot(tmp_path):
    run = tmp_path / "run"
    _run(run, 12)
    files = mpigran.open_run(run).files
    bad = files[1]
    with open(bad, "r+b") as fh:
        fh.truncate(100)
    with pytest.warns(UserWarning, match=f"{bad}: unreadable snapshot skipped"):
        r = mpigran.open_run(run)
    assert r.files == [f for f in files if f != bad] and r[-1]["x"].shape[0] == 600
    assert r.skipped[0][0] == bad


def test_restart_after_a_crash_keeps_each_output_time_once(tmp_path):
    # checkpoints at output times (t >= 0: no settling), the run then "crashed" after its last output
    job = {"output": {"checkpoint_interval": 0.002}, "scene": {"settle_time": 0.0}}
    full, crashed = tmp_path / "full", tmp_path / "crashed"
    _run(full, 40, **job)
    _run(crashed, 40, **job)
    older = sorted(glob.glob(str(crashed / "checkpoints" / "ckpt_*.h5")))[0]   # of two kept
    assert int(os.path.basename(older)[5:13]) < 40
    _run(crashed, 40, restart=older, **job)
    a, b = mpigran.open_run(full), mpigran.open_run(crashed)
    assert list(b.steps) == list(a.steps) and list(b.times) == list(a.times)
    assert len(set(b.times)) == len(b)
    assert (crashed / "run.xdmf").read_text().count("<Time ") == len(b)


def test_summary_totals_are_carried_across_a_restart(tmp_path):
    full = _run(tmp_path / "full", 60)
    first = _run(tmp_path / "first", 30)
    second = _run(tmp_path / "second", 60, restart=tmp_path / "first" / "checkpoints")
    for key in ("steps", "pair_searches", "rebalances", "guard_counts"):
        assert second[key] == full[key], key
    assert second["wall_time_s"] > first["wall_time_s"]
    assert set(second["phase_seconds"]) == set(full["phase_seconds"])
    assert second["particle_steps_per_s"] == pytest.approx(600 * 60 / second["wall_time_s"], rel=1e-12)
    with open(tmp_path / "second" / "summary.json") as fh:
        assert json.load(fh)["pair_searches"] == full["pair_searches"]
