import time

import numpy as np
import pytest
from scipy.integrate import quad

from mpigran.element import loading
from mpigran.element.stationary import stationary_state
from mpigran.materials.params import material_from_preset

from _element_cases import CASES, run_case


def test_annular_rate_and_strain():
    sc = dict(kind="annular_shear", j0=10.0, j1=500.0, t_hold=0.5, t_ramp=20.0, p0=500.0)
    assert loading.velocity_gradient(sc, 0.2)[0, 2] == 20.0
    assert loading.shear_rate(sc, 10.5) == pytest.approx(2 * 255.0)
    assert loading.shear_rate(sc, 30.0) == 1000.0
    for t in (0.3, 5.0, 20.5, 25.0):
        ref = quad(lambda s: loading.shear_rate(sc, s), 0, t, points=[0.5, 20.5], limit=200)[0]
        assert loading.shear_strain(sc, t) == pytest.approx(ref, rel=1e-10)
    l = loading.velocity_gradient(dict(kind="simple_shear", shear_rate=0.01, p0=1.0), 3.0)
    assert np.count_nonzero(l) == 1 and l[0, 2] == 0.01


def test_initial_stress():
    assert np.allclose(loading.initial_stress(dict(p0=100.0)), [-100, -100, -100, 0, 0, 0])
    s = loading.initial_stress(dict(p0=100.0, K0=0.5))
    assert -s[:3].sum() / 3 == pytest.approx(100.0) and s[0] == pytest.approx(0.5 * s[2])


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_stiff_case_finite_and_bounded(case):
    t0 = time.perf_counter()
    r = run_case(case)
    assert time.perf_counter() - t0 < 20.0
    assert r["finite"]
    name = case["name"]
    tau_p = stationary_state(r["mat"])["tau_over_p"]
    if "loose" in name:
        assert r["res"]["gasified"]
    if "e_min" in name or "loose" in name:
        return                                  # outside the critical-state branch (documented)
    sig_h = r["res"]["sigma_h"][-1]
    p_h = -sig_h[:3].sum() / 3
    assert sig_h[4] / p_h == pytest.approx(tau_p, rel=1e-3), name   # frictional part at critical state
