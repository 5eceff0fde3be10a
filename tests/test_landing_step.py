"""The last step lands on t_end (and on events) instead of leaving a round-off remainder:
no spurious ~1e-12 s step, no final snapshot written twice (the 3 s incline at
dt = 2.5e-5 s used to take 120 001 steps and write t = 3 - 4e-12 and t = 3)."""
from mpigran.schedule import landing_step as _landing_step, steps_remain as _steps_remain


def _count(dt, t_end, step=_landing_step):
    t, n = 0.0, 0
    while _steps_remain(t, t_end):           # the run loop's condition and dt choice
        t += step(dt, t_end - t)
        n += 1
    return n, t


def test_landing_step_takes_the_remainder_only_when_within_round_off():
    assert _landing_step(0.01, 0.01 + 1e-15) == 0.01 + 1e-15
    assert _landing_step(0.01, 0.005) == 0.005
    assert _landing_step(0.01, 0.0100001) == 0.01          # 1e-5 beyond: an ordinary step first


def test_whole_number_of_steps_to_t_end():
    assert _count(2.5e-5, 3.0, step=lambda dt, rest: min(dt, rest))[0] == 120001   # the old rule
    n, t = _count(2.5e-5, 3.0)
    assert n == 120000 and abs(t - 3.0) < 1e-12
    assert _count(0.003, 1.0)[0] == 334                     # a genuine partial last step stays


def test_filter_period_is_a_time():
    # numerics.regularise_period: one MLS pass per period whatever the step, none twice
    from mpigran.schedule import filter_due
    for dt in (0.003, 0.0007, 0.01):
        t, n = -0.1, 0
        while t < 1.0 - 1e-12:
            t += dt
            n += filter_due(t, dt, 0, 0.05, 7)
        assert n == round(1.1 / 0.05)
    assert [filter_due(0.0, 1e-3, s, 0.0, 3) for s in range(1, 7)] == [False, False, True, False, False, True]
    assert not any(filter_due(0.0, 1e-3, s, 0.0, 0) for s in range(1, 7))
