"""Issue 9 item 4: the Slurm template's launch line runs a quick job locally (bash for sbatch),
and a signal-stopped run restarts from its checkpoint on the next submission."""
import json
import os
import subprocess

import pytest

from helpers import ROOT

pytestmark = pytest.mark.mpi
SBATCH = os.path.join(ROOT, "scripts", "slurm", "mpigran.sbatch")


def _submit(out, *extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith("SLURM_")}
    env["MPIGRAN_NTASKS"] = "2"
    return subprocess.run(["bash", SBATCH, "jobs/elastic_pulse.toml", "--set", f"output.path={out}",
                           "--set", "output.interval=1.0", *extra],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


def test_template_runs_a_quick_job(tmp_path):
    out = tmp_path / "run"
    r = _submit(out, "--set", "time.max_steps=30", "--set", "time.t_end=1.0")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "mpigran.sbatch: run completed" in r.stdout
    s = json.load(open(out / "summary.json"))
    assert s["ranks"] == 2 and s["steps"] == 30
    assert (out / "run.log").exists()
    assert not (out / ".incomplete").exists()


def test_restart_chain_continues_from_checkpoint(tmp_path):
    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    # A first submission that "ran out of time": emulate it with max_steps and mark incomplete.
    r = _submit(out, "--set", "time.max_steps=20", "--set", "time.t_end=1.0")
    assert r.returncode == 0, r.stderr
    (out / ".incomplete").touch()
    r = _submit(out, "--set", "time.max_steps=40", "--set", "time.t_end=1.0")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "restarting from ckpt_" in r.stdout
    assert json.load(open(out / "summary.json"))["steps"] == 40
