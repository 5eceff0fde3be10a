"""Issue 16 items 8, 9, 11-13, 16 (BOM): bad values and files refused at `check` with one
message naming the key or file, exit 2, no traceback; the particle count and memory estimate."""
import os
import pathlib
import subprocess
import sys

import pytest

from mpigran import cli
from mpigran.jobfile import JobError, load_job
from mpigran.memory import estimate_per_rank

ROOT = pathlib.Path(__file__).resolve().parents[2]
QUICK = str(ROOT / "jobs" / "collapse_quick.toml")


def _run(*args, timeout=60):
    env = {k: v for k, v in os.environ.items() if k not in cli._RANK_VARS}
    return subprocess.run([sys.executable, "-m", "mpigran", *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _refused(res, *words):
    """Exit 2, one error line holding every word, no traceback."""
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr, res.stderr
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1, res.stderr
    for w in words:
        assert w in errors[0], errors[0]


@pytest.mark.parametrize("key,value", [("material.c4", "inf"), ("material.p3", "-inf"),
                                       ("numerics.c", "inf"), ("time.t_end", "inf")])
def test_float_keys_must_be_finite(key, value):
    with pytest.raises(JobError, match=f"key '{key.split('.')[1]}'.*finite"):
        load_job(QUICK, [f"{key}={value}"])


@pytest.mark.parametrize("key", ["scene.floor_length", "scene.pile_height", "scene.g", "output.interval"])
def test_overflowing_values_refused_at_check(key):
    _refused(_run("check", QUICK, "--set", f"{key}=1e308"), f"key '{key.split('.')[1]}'")


def test_empty_output_path_refused():
    _refused(_run("check", QUICK, "--set", "output.path="), "[output] key 'path'", "empty")


def test_job_file_must_be_a_small_regular_file(tmp_path):
    _refused(_run("check", "/dev/zero"), "/dev/zero", "not a regular file")
    fifo = tmp_path / "job.toml"
    os.mkfifo(fifo)
    _refused(_run("check", fifo, timeout=20), str(fifo), "not a regular file")
    big = tmp_path / "big.toml"
    big.write_text("#" * (2 ** 20 + 1))
    _refused(_run("check", big), str(big), "larger than")


def test_utf8_bom_accepted(tmp_path):
    job = tmp_path / "bom.toml"
    job.write_bytes(b"\xef\xbb\xbf" + pathlib.Path(QUICK).read_bytes())
    assert load_job(job)["scene"] == load_job(QUICK)["scene"]


def test_element_on_a_non_element_job_is_a_named_error():
    _refused(_run("element", QUICK), "mpigran element needs an element test", "'collapse'")


def test_check_and_show_job_print_count_and_memory_per_rank():
    from mpigran.scenes import setup_scene
    sets = ["--set", "scene.dx=5e-6"]
    n = setup_scene(load_job(QUICK, sets[1:])).n_global
    for cmd in ("check", "show-job"):
        res = _run(cmd, QUICK, *sets, "--np", 4)
        assert res.returncode == 0, res.stderr
        want = f"{n} particles; estimated memory {estimate_per_rank(n, 4, 2, 2.0) / 1e9:.3g} GB per rank at 4 ranks"
        assert want in res.stdout, res.stdout
    env_np = _run("check", QUICK, *sets)          # no --np, no launcher: one rank
    assert f"{estimate_per_rank(n, 1, 2, 2.0) / 1e9:.3g} GB per rank at 1 rank" in env_np.stdout
    assert estimate_per_rank(n, 4, 2, 2.0) < estimate_per_rank(n, 1, 2, 2.0) / 3


def test_run_refuses_a_job_larger_than_the_memory(tmp_path):
    out = tmp_path / "run"
    res = _run("run", QUICK, "--set", "scene.dx=5e-6", "--set", f"output.path={out}", timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr
    assert "particles need an estimated" in res.stderr and "available" in res.stderr
    assert not out.exists()                        # refused before anything was written
