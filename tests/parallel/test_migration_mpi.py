from parallel_mpirun import assert_ok, ranks_param


@ranks_param()
def test_migration_owner_fields_count(mpirun, k):
    """Random moves across rank boundaries and periodic faces end on the right owner."""
    assert_ok(mpirun("migration_check.py", k))
