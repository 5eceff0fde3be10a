"""Paper section 4.1 behaviour (docs/method/scenes.md §1), driver convergence, rate independence."""
import numpy as np
import pytest

from mpigran.element.driver import integrate_point, summary
from mpigran.element.stationary import stationary_state

from _element_cases import SIMPLE, table1


def test_softening_limited_liquefaction_hardening(simple_runs):
    r = simple_runs
    # peaks from the fine gamma <= 0.3 runs, residuals from gamma = 20
    for e0 in (0.890, 0.865):          # strain-softening liquefaction: residual well below peak
        peak = r[e0]["s_short"]
        assert peak["has_peak"] and r[e0]["s_long"]["final"]["sigma_xz"] < 0.6 * peak["peak_sigma_xz"]
    peak = r[0.845]["s_short"]         # limited: dip after the peak, residual slightly below it
    res = r[0.845]["s_long"]["final"]["sigma_xz"]
    assert peak["has_peak"] and 0.85 * peak["peak_sigma_xz"] < res < peak["peak_sigma_xz"]
    sxz = r[0.845]["short"]["sigma"][:, 4]
    dip = sxz[np.argmax(sxz):].min()
    assert 0.85 * peak["peak_sigma_xz"] < dip < sxz[-1]      # limited dip, then recovery
    for e0 in (0.800, 0.780):          # dense: no peak
        assert not r[e0]["s_long"]["has_peak"]


def test_all_reach_the_same_stress_ratio(simple_runs):
    target = stationary_state(table1(0.8))["tau_over_p"]
    for e0, r in simple_runs.items():
        fin = r["s_long"]["final"]
        assert fin["sigma_xz"] / fin["p"] == pytest.approx(target, abs=1e-6), e0


def test_halving_rtol_changes_peak_by_less_than_1e_3_pa():
    peaks = []
    for rtol in (1e-8, 5e-9):
        r = integrate_point(table1(0.890), SIMPLE, 3.0, n_out=61, rtol=rtol)
        peaks.append(summary(r, SIMPLE)["peak_sigma_xz"])
    assert abs(peaks[0] - peaks[1]) < 1e-3          # Pa, on a 14161 Pa peak


def test_frictional_part_rate_independent():
    """Eq. 3 is homogeneous of degree 1 in L: same sigma_h at the same gamma."""
    out = []
    for rate in (1e-4, 1e2):
        sc = dict(SIMPLE, shear_rate=rate)
        out.append(integrate_point(table1(0.845), sc, 0.05 / rate, n_out=11)["sigma_h"][-1])
    assert np.allclose(out[0], out[1], rtol=1e-5)
