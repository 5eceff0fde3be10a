import pytest


@pytest.mark.mpi
def test_exception_on_one_rank_aborts_job(mpirun):
    res = mpirun("abort_check.py", 2, timeout=60)
    assert res.returncode != 0
    assert "[rank 1] RuntimeError: deliberate failure on rank one" in res.stderr
    assert "passed the barrier" not in res.stdout
    assert res.elapsed < 60
