"""Issue 16 items 17-20: scripts/slurm/mpigran.sbatch on a real Slurm (one-node cluster, this machine).

The fixture brings up a private cluster -- munged, slurmctld and slurmd as root, with their
key, socket, config, state and spool in a temporary folder and free TCP ports, so a system
Slurm or munge (if any) is neither used nor touched -- and tears it down even when the test
fails: every job cancelled, the daemons stopped, and any process still carrying this
cluster's SLURM_CONF (a stray slurmstepd or rank) killed by pid. Every wait has a deadline.

The test submits the template as a user would, with options that differ from its #SBATCH
header (--ntasks=2, --time=9:00, SBATCH_SIGNAL=USR1@45 instead of 4 tasks, 1 h, USR1@120),
on Slurm's default MpiDefault=none:

  reference  one uninterrupted job (item 17: it starts only with srun --mpi=pmix);
  link 1     SIGUSR1 (scancel --signal=USR1: to every task of the step, as Slurm's
             --signal=USR1@N without "B:") while the ranks are still starting -- they have
             installed the stop handler but not yet loaded MPI (item 19):
             it stops at step 1 with a checkpoint, exit 0, and resubmits itself;
  link 2     the resubmitted job (item 18: 2 tasks, 9 min, USR1@45 carried) restarts from
             that checkpoint and gets SIGUSR1 in the middle of the run: stops and resubmits;
  link 3     restarts again and completes.

The chain's final snapshot must equal the reference's particle by particle (matched by id):
every float field within 1e-12 of the field's largest magnitude (a restart at the same rank
count is bit-identical; measured: 0).

A second test lets Slurm's own time-limit warning stop a run (--time=1 with USR1@59): checkpoint,
exit 0, resubmission with the same limit and signal. About 30 s + 35 s on 2 cores.

Skipped, with the reason, where the cluster cannot be started: not root, the Debian packages
slurm-wlm / munge missing (scripts/setup installs them when root), or a daemon that does not
come up (its log is quoted).
"""
import os
import re
import shutil
import signal
import socket
import subprocess
import time

import numpy as np
import pytest

from helpers import PY, ROOT
from startup_probe import wait_catching_before_mpi

pytestmark = pytest.mark.mpi

SBATCH = os.path.join(ROOT, "scripts", "slurm", "mpigran.sbatch")
JOB = os.path.join(ROOT, "jobs", "collapse_quick.toml")
T_END = 0.2                  # s: 0.1 s settling behind the gate + 0.2 s of collapse; ~900 steps
RTOL = 1e-12                 # of each field's largest magnitude
DAEMONS = ("munged", "slurmctld", "slurmd")


def _free_ports(n):
    """n distinct TCP ports free at the moment (bound together, then released)."""
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def _tail(path, n=15):
    try:
        with open(path, errors="replace") as fh:
            return "".join(fh.readlines()[-n:])
    except OSError:
        return "(no log)"


def _wait(what, predicate, timeout, interval=0.2):
    """predicate() until truthy (returned) or the deadline (AssertionError naming ``what``)."""
    deadline = time.monotonic() + timeout
    while True:
        got = predicate()
        if got:
            return got
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(interval)


def _environ_has(pid, needle):
    try:
        with open(f"/proc/{pid}/environ", "rb") as fh:
            return needle in fh.read().split(b"\0")
    except OSError:
        return False


class Cluster:
    """A one-node Slurm in ``base`` (a temporary folder); commands go through ``self.run``."""

    def __init__(self, base):
        self.base = base
        self.conf = os.path.join(base, "slurm.conf")
        self.procs = {}
        self.node = socket.gethostname().split(".")[0]
        self.env = {k: v for k, v in os.environ.items() if not k.startswith(("SLURM_", "SBATCH_", "SRUN_"))}
        self.env["SLURM_CONF"] = self.conf
        self.env["PATH"] = self.env.get("PATH", "/usr/bin:/bin") + ":/usr/sbin"

    def start(self):
        b = self.base
        for d in ("state", "spool", "munge"):
            os.makedirs(os.path.join(b, d), mode=0o700, exist_ok=True)
        key = os.path.join(b, "munge", "munge.key")
        with open(key, "wb") as fh:
            fh.write(os.urandom(1024))
        os.chmod(key, 0o600)
        self.sock = os.path.join(b, "munge", "munge.sock")
        self._spawn("munged", ["munged", "-F", "-f", f"--socket={self.sock}", f"--key-file={key}",
                               f"--pid-file={b}/munge/munged.pid", f"--seed-file={b}/munge/munged.seed",
                               f"--log-file={b}/munged.log"])
        _wait_or_skip("munged's socket", lambda: os.path.exists(self.sock), 20, f"{b}/munged.log")
        cpus = max(2, os.cpu_count() or 1)
        ctld_port, slurmd_port = _free_ports(2)
        with open(self.conf, "w") as fh:
            fh.write(f"""\
ClusterName=mpigrantest
SlurmctldHost={self.node}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={self.sock}
StateSaveLocation={b}/state
SlurmdSpoolDir={b}/spool
SlurmctldPidFile={b}/slurmctld.pid
SlurmdPidFile={b}/slurmd.pid
SlurmctldLogFile={b}/slurmctld.log
SlurmdLogFile={b}/slurmd.log
SlurmdParameters=config_overrides
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
KillWait=5
MinJobAge=600
InactiveLimit=0
NodeName={self.node} NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
""")
        self._spawn("slurmctld", ["slurmctld", "-D", "-i", "-f", self.conf])
        self._spawn("slurmd", ["slurmd", "-D", "-f", self.conf, "-N", self.node])

        def idle():
            r = self.run(["sinfo", "-h", "-N", "-o", "%t"], check=False)
            return r.returncode == 0 and r.stdout.strip() == "idle"
        _wait_or_skip("the node to be idle", idle, 45, f"{b}/slurmctld.log", f"{b}/slurmd.log")

    def _spawn(self, name, cmd):
        log = open(os.path.join(self.base, f"{name}.stdout"), "w")
        self.procs[name] = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL, start_new_session=True)
        log.close()
        time.sleep(0.3)
        if self.procs[name].poll() is not None:
            pytest.skip(f"Slurm cannot be started here: {name} exited with status "
                        f"{self.procs[name].returncode}: {_tail(log.name)} {_tail(os.path.join(self.base, name + '.log'))}")

    def run(self, cmd, check=True, timeout=30, **kw):
        r = subprocess.run(cmd, env=kw.pop("env", self.env), capture_output=True, text=True,
                           timeout=timeout, **kw)
        if check:
            assert r.returncode == 0, f"{' '.join(cmd)}: {r.returncode}\n{r.stdout}\n{r.stderr}"
        return r

    def job(self, jobid):
        """scontrol's fields of a job (a dict), {} once it is forgotten."""
        r = self.run(["scontrol", "show", "job", "-o", str(jobid)], check=False)
        return dict(kv.split("=", 1) for kv in r.stdout.split() if "=" in kv) if r.returncode == 0 else {}

    def stop(self):
        """Cancel every job, stop the daemons, kill what still runs under this cluster (by pid)."""
        if "slurmctld" in self.procs and self.procs["slurmctld"].poll() is None:
            self.run(["scancel", "--user=root"], check=False)
            try:
                _wait("the queue to empty", lambda: not self.run(["squeue", "-h"], check=False).stdout.strip(), 30)
            except (AssertionError, subprocess.TimeoutExpired):
                pass
        for name in reversed(DAEMONS):
            p = self.procs.get(name)
            if p is not None and p.poll() is None:
                p.terminate()
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(5)
        mark = f"SLURM_CONF={self.conf}".encode()
        for pid in (int(d) for d in os.listdir("/proc") if d.isdigit()):
            if pid != os.getpid() and _environ_has(pid, mark):
                try:
                    os.kill(pid, signal.SIGKILL)
                except OSError:
                    pass


def _wait_or_skip(what, predicate, timeout, *logs):
    try:
        _wait(what, predicate, timeout)
    except AssertionError as exc:
        pytest.skip(f"Slurm cannot be started here: {exc}; " + " | ".join(_tail(p, 5) for p in logs))


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    if os.geteuid() != 0:
        pytest.skip("the one-node Slurm test runs slurmctld/slurmd/munged as root; not root here")
    missing = [d for d in DAEMONS + ("sbatch", "srun", "scancel", "scontrol", "squeue", "sinfo")
               if shutil.which(d) is None and not os.path.exists(f"/usr/sbin/{d}")]
    if missing:
        pytest.skip(f"Slurm/munge not installed (missing {', '.join(missing)}): "
                    f"apt-get install slurm-wlm munge (scripts/setup does as root)")
    c = Cluster(str(tmp_path_factory.mktemp("slurm")))
    try:
        c.start()
        yield c
    finally:
        c.stop()


# -- the run's side -----------------------------------------------------------------------------

def _read(path):
    try:
        with open(path, errors="replace") as fh:
            return fh.read()
    except OSError:
        return ""


def _submit(cluster, work, out_dir, time_limit="9:00", signal_spec="USR1@45", t_end=T_END):
    env = dict(cluster.env, SBATCH_SIGNAL=signal_spec, MPIGRAN_HOME=ROOT, MPIGRAN_PYTHON=PY,
               PYTHONPATH=ROOT + (os.pathsep + os.environ["PYTHONPATH"] if os.environ.get("PYTHONPATH") else ""))
    r = cluster.run(["sbatch", "--parsable", "--ntasks=2", f"--time={time_limit}", f"--chdir={work}",
                     f"--output={work}/mpigran-%j.out", SBATCH, JOB,
                     "--set", f"output.path={out_dir}", "--set", f"time.t_end={t_end}",
                     "--set", "output.plots=false"], env=env, cwd=work)
    return int(r.stdout.strip().split(";")[0])


def _finished(cluster, jobid, work, timeout=240):
    """Wait until the job has left the queue; its state and its output (the template's stdout)."""
    def done():
        info = cluster.job(jobid)
        state = info.get("JobState", "")
        if state == "PENDING" and info.get("Reason") not in (None, "None", "Priority", "Resources"):
            raise AssertionError(f"job {jobid} pends: {info.get('Reason')} (NumTasks={info.get('NumTasks')})")
        return state if state and state not in ("PENDING", "RUNNING", "CONFIGURING", "COMPLETING") else None
    try:
        state = _wait(f"job {jobid} to finish", done, timeout, 0.5)
    except AssertionError as exc:
        raise AssertionError(f"{exc}\n{cluster.job(jobid)}\n{_read(f'{work}/mpigran-{jobid}.out')[-3000:]}")
    return state, _read(f"{work}/mpigran-{jobid}.out")


def _next_job(text):
    m = re.search(r"Submitted batch job (\d+)", text)
    assert m, f"the job did not resubmit itself:\n{text[-3000:]}"
    return int(m.group(1))


def _stopped_at(text):
    m = re.search(r"stopped by signal 10: (\d+) steps", text)
    assert m, f"no 'stopped by signal 10' line:\n{text[-3000:]}"
    return int(m.group(1))


def _running(cluster, jobid, timeout=120):
    _wait(f"job {jobid} to start", lambda: cluster.job(jobid).get("JobState") in
          ("RUNNING", "COMPLETING", "COMPLETED", "FAILED"), timeout)


def _check_carried(cluster, jobid):
    info = cluster.job(jobid)
    got = {k: info.get(k) for k in ("NumTasks", "NumNodes", "TimeLimit")}
    got["NumNodes"] = (got["NumNodes"] or "").split("-")[0]          # "1-1" while pending
    assert got == {"NumTasks": "2", "NumNodes": "1", "TimeLimit": "00:09:00"}, \
        f"job {jobid} did not get the submitted size / time limit (header: 4 tasks, 1 h): {got}"


def _final_snapshot(run_dir):
    import h5py
    snaps = sorted(f for f in os.listdir(os.path.join(run_dir, "snapshots")) if f.endswith(".h5"))
    with h5py.File(os.path.join(run_dir, "snapshots", snaps[-1]), "r") as f:
        order = np.argsort(f["id"][:])
        return snaps[-1], float(f.attrs["t"]), {k: f[k][:][order] for k in f.keys()}


def test_chain_under_slurm_matches_uninterrupted_run(cluster, tmp_path):
    t_start = time.monotonic()
    work = str(tmp_path)
    ref_dir, chain_dir = f"{work}/reference", f"{work}/chain"

    # Reference: one uninterrupted job through the template.
    ref = _submit(cluster, work, ref_dir)
    state, text = _finished(cluster, ref, work)
    assert state == "COMPLETED" and "mpigran.sbatch: run completed" in text, f"{state}:\n{text[-3000:]}"

    # Link 1: SIGUSR1 in start-up: once every rank catches it, each before it has loaded MPI.
    link1 = _submit(cluster, work, chain_dir)
    _running(cluster, link1)
    wait_catching_before_mpi(f"output.path={chain_dir}", 2, signal.SIGUSR1, 60)
    cluster.run(["scancel", "--signal=USR1", str(link1)])
    state, text = _finished(cluster, link1, work)
    assert state == "COMPLETED", f"link 1 ended {state} (a rank killed by the signal?):\n{text[-3000:]}"
    assert _stopped_at(text) == 1, text[-3000:]                     # stopped at the first step boundary
    assert re.search(r"resubmitting: sbatch .*--ntasks=2 .*--time=9:00 --signal=USR1@45", text), text[-3000:]

    # Link 2: the resubmission (carried options), restarted, SIGUSR1 in the middle of the run.
    link2 = _next_job(text)
    _check_carried(cluster, link2)
    _running(cluster, link2)
    out2 = f"{work}/mpigran-{link2}.out"

    def mid_run():
        m = re.findall(r"snapshot step (\d+) t = ([-0-9.e]+) s", _read(out2))
        return any(float(t) > 0.0 for _, t in m)                     # past the gate's removal at t = 0
    _wait("link 2 to step past t = 0", mid_run, 120, 0.1)
    cluster.run(["scancel", "--signal=USR1", str(link2)])
    state, text = _finished(cluster, link2, work)
    assert state == "COMPLETED" and "restarting from ckpt_00000001.h5" in text, f"{state}:\n{text[-3000:]}"
    step2 = _stopped_at(text)
    assert step2 > 1

    # Link 3: restarts from link 2's checkpoint and completes; no further job.
    link3 = _next_job(text)
    _check_carried(cluster, link3)
    state, text = _finished(cluster, link3, work)
    assert state == "COMPLETED" and f"restarting from ckpt_{step2:08d}.h5" in text \
        and "mpigran.sbatch: run completed" in text, f"{state}:\n{text[-3000:]}"
    assert "Submitted batch job" not in text

    # Same final state as the uninterrupted run, particle by particle.
    name_r, t_r, ref_f = _final_snapshot(ref_dir)
    name_c, t_c, chain_f = _final_snapshot(chain_dir)
    assert (name_c, t_c) == (name_r, t_r)
    worst = 0.0
    for k, a in ref_f.items():
        b = chain_f[k]
        if a.dtype.kind == "f":
            scale = float(np.abs(a).max()) or 1.0
            diff = float(np.abs(a - b).max()) / scale
            worst = max(worst, diff)
            assert diff <= RTOL, f"field {k}: max difference {diff:.3g} of its largest magnitude"
        else:
            assert np.array_equal(a, b), k
    print(f"\nslurm chain: reference + 3 links in {time.monotonic() - t_start:.0f} s; final {name_c} "
          f"t = {t_c:g} s; max relative difference {worst:.3g} (tolerance {RTOL:g})")


def test_time_limit_warning_stops_the_run(cluster, tmp_path):
    """Slurm's own warning: --time=1 (min) with SBATCH_SIGNAL=USR1@59 -- slurmctld, which checks
    limits every 30 s, sends SIGUSR1 to the ranks at its first check (0-30 s after the start). The
    run (5 s of collapse, far more than the minute) stops with a checkpoint, exit 0, and resubmits
    itself with the same limit and signal; the follow-up is cancelled here."""
    work, out = str(tmp_path), f"{tmp_path}/run"
    t0 = time.monotonic()
    job = _submit(cluster, work, out, time_limit="1", signal_spec="USR1@59", t_end=5.0)
    state, text = _finished(cluster, job, work, timeout=150)
    try:
        assert state == "COMPLETED", f"{state}:\n{text[-3000:]}"
        step = _stopped_at(text)
        assert re.search(r"resubmitting: sbatch .*--ntasks=2 .*--time=1:00 --signal=USR1@59", text), text[-3000:]
        with open(f"{out}/checkpoints/latest") as fh:
            assert fh.read().strip() == f"ckpt_{step:08d}.h5"
        assert time.monotonic() - t0 < 60 + 30, "stopped only by the end of the time limit"
    finally:
        m = re.search(r"Submitted batch job (\d+)", text)
        if m:
            cluster.run(["scancel", m.group(1)], check=False)
            _wait("the follow-up job to leave the queue",
                  lambda: cluster.job(m.group(1)).get("JobState") not in ("PENDING", "RUNNING", "COMPLETING", "CONFIGURING"), 60)
    print(f"\ntime-limit warning: stopped at step {step} after {time.monotonic() - t0:.0f} s")
