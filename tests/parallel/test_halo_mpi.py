from parallel_mpirun import assert_ok, ranks_param


@ranks_param()
def test_halo_matches_brute_force(mpirun, k):
    """Ghost sets = brute force (2-D/3-D, periodic in one/all axes), fields, order, refresh."""
    assert_ok(mpirun("halo_check.py", k))
