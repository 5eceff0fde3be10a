import numpy as np

from mpigran.parallel.context import ParallelContext
from mpigran.parallel.reductions import Reducer, diagnostics, gather_by_id


def test_reducer_and_diagnostics_serial():
    ctx = ParallelContext.self_()
    red = Reducer(ctx)
    assert red.sum(2.5) == 2.5 and np.ndim(red.sum(2.5)) == 0
    assert np.array_equal(red.max(np.array([1, 5])), [1, 5])
    assert red.global_count(7) == 7 and red.any(True) and not red.any(False)
    m = np.array([1.0, 2.0])
    v = np.array([[1.0, 0.0], [0.0, -3.0]])
    ke, mom, vmax = diagnostics(ctx, m, v)
    assert ke == 0.5 * (1 + 2 * 9) and np.array_equal(mom, [1.0, -6.0]) and vmax == 3.0
    assert diagnostics(ctx, np.zeros(0), np.zeros((0, 2)))[0] == 0.0
    ids, a = gather_by_id(ctx, np.array([3, 1, 2]), np.array([[30.0], [10.0], [20.0]]))
    assert np.array_equal(ids, [1, 2, 3]) and np.array_equal(a[:, 0], [10, 20, 30])
