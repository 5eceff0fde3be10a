"""Rank-aware Log: rank 0 prints, --quiet silences the terminal, --log tees to a file."""
import io

from mpigran.jobfile import resolve_dict
from mpigran.log import Log

ENV = {"mpigran": "9.9.9", "git": "abc123", "mpi_library": "Open MPI v4.1.4, package: Debian",
       "mpi_standard": "3.1", "mpi4py": "4.1.2", "h5py": "3.16.0", "h5py_parallel": True,
       "hdf5": "1.10.8", "numba": "0.68.1", "numpy": "2.4.6"}


def _job():
    return resolve_dict({"scene": {"kind": "column", "dx": 0.005},
                         "material": {"preset": "table4", "e0": 0.9}, "time": {"t_end": 0.5}},
                        name="col")


def test_header_names_provenance_and_job(tmp_path):
    buf = io.StringIO()
    log = Log(0, stream=buf, file=tmp_path / "run.log")
    log.header(_job(), nparticles=1234, nranks=2, env_info=ENV)
    log.close()
    out = buf.getvalue()
    for fragment in ("9.9.9", "abc123", "ranks 2", "Open MPI v4.1.4", "parallel: yes",
                     "numba 0.68.1", "column", "table4", "particles 1234"):
        assert fragment in out, fragment
    assert (tmp_path / "run.log").read_text() == out


def test_progress_percent_and_eta():
    buf = io.StringIO()
    Log(0, stream=buf).progress(step=100, t=0.25, dt=1e-5, t_end=1.0, wall_elapsed=30.0,
                                particle_steps_per_s=2e6)
    line = buf.getvalue()
    assert "step      100" in line and " 25.0%" in line
    assert "ETA 1m30s" in line        # 30 s for a quarter: 90 s to go
    assert "2e+06 particle-steps/s" in line


def test_only_rank0_and_quiet(tmp_path, capsys):
    buf = io.StringIO()
    Log(1, stream=buf, file=tmp_path / "r1.log").info("hello")
    assert buf.getvalue() == "" and not (tmp_path / "r1.log").exists()
    log = Log(0, quiet=True, stream=buf, file=tmp_path / "q.log")
    log.info("quietly")
    log.warn("loud")
    log.close()
    assert buf.getvalue() == ""
    assert "quietly" in (tmp_path / "q.log").read_text()
    assert "warning: loud" in capsys.readouterr().err


def test_rank_local_error(capsys):
    Log(3).error("collective")
    Log(3).error("particle 7 flew", all_ranks=True)
    err = capsys.readouterr().err
    assert "collective" not in err and "error: particle 7 flew" in err


def test_eta_after_a_restart_uses_only_the_time_advanced_since():
    buf = io.StringIO()
    # restarted at t = 0.5: 0.1 s simulated in 30 s of wall time, 0.4 s to go -> 120 s
    Log(0, stream=buf).progress(step=100, t=0.6, dt=1e-5, t_end=1.0, wall_elapsed=30.0,
                                particle_steps_per_s=2e6, t_wall0=0.5)
    line = buf.getvalue()
    assert " 60.0%" in line and "ETA 2m00s" in line, line
