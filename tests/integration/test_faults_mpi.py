"""Issue 16 at 2 ranks: a full disk at a checkpoint, two runs into one folder, a fault message
printed once for all ranks (SIGTERM to the launcher: test_run_control.py)."""
import glob
import os
import subprocess

import h5py
import pytest

import mpigran
from helpers import ROOT, mpirun

pytestmark = pytest.mark.mpi
PULSE = ["run", "jobs/elastic_pulse.toml", "--quiet", "--set", "output.plots=false"]
QUICK = ["run", "jobs/collapse_quick.toml", "--quiet", "--set", "output.plots=false"]


def _errors(res):
    return [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]


def _sizes(folder, n_steps):
    """Bytes of a snapshot and of a checkpoint of the quick job (measured, not assumed)."""
    mpirun(2, [*QUICK, "--set", f"output.path={folder}", "--set", f"time.max_steps={n_steps}",
               "--set", "output.interval=1.0"])
    snap = os.path.getsize(mpigran.open_run(folder).files[-1])
    ckpt = os.path.getsize(glob.glob(str(folder / "checkpoints" / "ckpt_*.h5"))[0])
    return snap, ckpt


def test_full_disk_at_a_checkpoint_stops_every_rank_with_one_message(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)],
                      capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (container without CAP_SYS_ADMIN?)")
    try:
        snap, ckpt = _sizes(tmp_path / "probe", 5)
        # Room for the first and the final snapshot, but not for the checkpoint after them.
        out = disk / "run"
        out.mkdir()
        st = os.statvfs(disk)
        filler = st.f_bavail * st.f_frsize - 2 * snap - ckpt // 2
        with open(disk / "filler", "wb") as fh:
            fh.write(b"\0" * filler)
        res = mpirun(2, [*QUICK, "--set", f"output.path={out}", "--set", "time.max_steps=5",
                         "--set", "output.interval=1.0"], timeout=120, check=False)
        assert res.returncode == 4, res.stdout + res.stderr
        assert "Traceback" not in res.stderr
        errs = _errors(res)
        assert len(errs) == 1 and "checkpoints/ckpt_00000005.h5" in errs[0] and "MB free" in errs[0], res.stderr
        run = mpigran.open_run(out)                       # the snapshots before are intact
        assert list(run.steps) == [0, 5] and run[-1]["x"].shape[0] == 600
        assert not glob.glob(str(out / "checkpoints" / "*.tmp"))
    finally:
        subprocess.run(["umount", "-l", str(disk)])   # lazy: also when a hung rank holds a file


def test_two_runs_started_at_once_into_one_folder(tmp_path):
    out = tmp_path / "run"
    from mpigran.launch import mpirun_command
    from helpers import PY

    def start(interval):
        cmd = mpirun_command(2) + [PY, "-m", "mpigran", *PULSE, "--set", f"output.path={out}",
                                   "--set", "time.t_end=0.01", "--set", f"output.interval={interval}"]
        return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=dict(os.environ))
    procs = [start(0.002), start(0.0025)]
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    codes = sorted(r[0] for r in results)
    assert codes == [0, 2], results
    loser = next(r for r in results if r[0] == 2)
    assert "in use by another run" in loser[2] or "holds another run" in loser[2], loser[2]
    winner = next(i for i, r in enumerate(results) if r[0] == 0)
    run = mpigran.open_run(out)
    jobs = {h5py.File(f, "r").attrs["job_toml"] for f in run.files}
    assert len(jobs) == 1 and f"interval = {(0.002, 0.0025)[winner]!r}" in jobs.pop()
    assert not (out / ".lock").exists()


def test_a_fault_is_reported_once_for_all_ranks(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("")
    res = mpirun(2, [*PULSE, "--set", f"output.path={afile}"], check=False)
    assert res.returncode == 4 and "Traceback" not in res.stderr, res.stderr
    assert len(_errors(res)) == 1 and "is a file, not a folder" in _errors(res)[0]
