"""REFERENCE.md rows. Tolerance: 1e-3 relative (the reference error is
< 1e-6 Pa; its printed values carry 4-5 significant digits)."""
import numpy as np
import pytest

from mpigran.element.driver import integrate_point
from mpigran.element.loading import shear_rate
from mpigran.materials.params import material_from_preset

from _element_cases import SEED

REL = 1e-3
# e0: peak kPa, gamma at peak, state at 0.3 (xz, zz, xx, yy, p), state at 20
ROWS = {0.890: (14.161, 0.0078, (3.354, -6.875, -6.828, -5.528, 6.410),
                (1.5218, -3.1003, -3.0790, -2.4865, 2.8886)),
        0.800: (None, None, (30.623, -62.388, -61.958, -50.036, 58.128),
                (30.6231, -62.3890, -61.9588, -50.0367, 58.1281))}


def _state(res, k):
    s = res["sigma"][k] / 1e3
    return np.array([s[4], s[2], s[0], s[1], res["p"][k] / 1e3])


@pytest.mark.parametrize("e0", sorted(ROWS))
def test_simple_shear_rows(simple_runs, e0):
    peak, g_peak, at03, at20 = ROWS[e0]
    r = simple_runs[e0]
    assert r["short"]["gamma"][-1] == pytest.approx(0.3, rel=1e-12)
    assert np.allclose(_state(r["short"], -1), at03, rtol=REL, atol=0)
    assert np.allclose(_state(r["long"], -1), at20, rtol=REL, atol=0)
    fin = r["s_long"]["final"]
    assert fin["sigma_xz"] / fin["p"] == pytest.approx(0.52682, abs=1e-5)
    if peak is None:
        assert not r["s_short"]["has_peak"] and not r["s_long"]["has_peak"]
    else:
        assert r["s_short"]["has_peak"]
        assert r["s_short"]["peak_sigma_xz"] / 1e3 == pytest.approx(peak, rel=REL)
        assert r["s_short"]["gamma_at_peak"] == pytest.approx(g_peak, abs=5e-5)   # printed to 1e-4
    # collisional part ~1e-6 Pa (REFERENCE)
    assert r["short"]["sigma_v"][-1, 4] == pytest.approx(1.0e-6, rel=1e-9)


def test_annular_dense_components_at_half_second():
    mat = material_from_preset("table2", e0=0.908, **SEED)
    sc = dict(kind="annular_shear", j0=10.0, p0=500.0)
    r = integrate_point(mat, sc, 0.5, n_out=11)
    assert r["gamma"][-1] == pytest.approx(10.0)
    assert r["n_cutoffs"] == 0
    for part, (xz, zz) in (("sigma_h", (36.780, -83.724)), ("sigma_v", (2.600, -5.103)),
                           ("sigma", (39.380, -88.827))):
        assert r[part][-1, 4] == pytest.approx(xz, rel=REL)
        assert r[part][-1, 2] == pytest.approx(zz, rel=REL)
    # paper's Table 3 frictional residual 36.5 / 83.2 Pa: reference is +0.8 % / +0.6 %
    assert abs(r["sigma_h"][-1, 4] / 36.5 - 1.0) < 0.01
    assert abs(-r["sigma_h"][-1, 2] / 83.2 - 1.0) < 0.01


RAMP = dict(kind="annular_shear", j0=10.0, j1=500.0, t_hold=0.5, t_ramp=2.0, p0=500.0)


@pytest.mark.parametrize("e0,kv", [(1.169, 0.0018), (1.070, 0.0027), (0.984, 0.0041)])
def test_loose_annular_gasifies_and_scales_with_j_squared(e0, kv):
    mat = material_from_preset("table2", e0=e0, k_v=kv, **SEED)
    r = integrate_point(mat, RAMP, 2.5, n_out=81)
    assert r["gasified"] and r["n_cutoffs"] > 10
    assert np.all(np.isfinite(r["sigma"]))
    # frictional part at the seed scale (|tr T| <= 3 p_seed) after gasification
    late = r["t"] >= 0.5
    assert np.all(-(r["sigma_h"][late, :3].sum(axis=1)) <= 3 * SEED["p_seed"] * (1 + 1e-9))
    ramp = (r["t"] > 0.6) & (r["t"] <= 2.5)
    rate = np.array([shear_rate(RAMP, t) for t in r["t"][ramp]])
    slope = np.polyfit(np.log(rate), np.log(r["sigma"][ramp, 4]), 1)[0]
    assert abs(slope - 2.0) < 0.05
    assert r["sigma"][-1, 4] == pytest.approx(kv * 1000.0 ** 2, rel=1e-5)


def test_dense_annular_keeps_frictional_floor_on_ramp():
    mat = material_from_preset("table2", e0=0.908, **SEED)
    r = integrate_point(mat, RAMP, 2.5, n_out=41)
    assert not r["gasified"]
    late = r["t"] >= 0.5
    assert np.allclose(r["sigma_h"][late, 4], 36.7793, atol=5e-3)
    assert r["sigma"][-1, 4] == pytest.approx(36.7793 + 0.0065 * 1000.0 ** 2, rel=1e-4)
