from parallel_mpirun import assert_ok, ranks_param


@ranks_param()
def test_degenerate_layouts(mpirun, k):
    """Empty ranks, one particle, one rank holding all, points exactly on cuts/faces."""
    res = mpirun("degenerate_check.py", k)
    assert_ok(res)
    if k > 2:
        assert "empty_ranks=0" not in res.stdout
