import pytest

from mpigran.element.driver import integrate_point, summary
from _element_cases import SIMPLE, table1


@pytest.fixture(scope="session")
def simple_runs():
    """Table 1 simple shear to gamma = 0.3 (fine) and gamma = 20 (coarse), by e0."""
    out = {}
    for e0 in (0.890, 0.865, 0.845, 0.800, 0.780):
        short = integrate_point(table1(e0), SIMPLE, 30.0, n_out=301)
        long = integrate_point(table1(e0), SIMPLE, 2000.0, n_out=401)
        out[e0] = dict(short=short, long=long, s_short=summary(short, SIMPLE),
                       s_long=summary(long, SIMPLE))
    return out
