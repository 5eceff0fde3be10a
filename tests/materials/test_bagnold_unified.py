import math

import numpy as np
import pytest

from mpigran.materials import params as P
from mpigran.materials.bagnold import bagnold_stress, bagnold_stresses, equivalent_viscosity
from mpigran.materials.hypoplastic import hypoplastic_rates
from mpigran.materials.unified import (constitutive_update, max_stiffness_rate,
                                       p_wave_speed_bound, uniaxial_modulus)
from mpigran.materials.voigt import to_33_array


def _shear(rate):
    l = np.zeros((3, 3))
    l[0, 2] = rate
    return l


def test_bagnold_simple_shear_relations():
    kv, tan_a, g = 0.0065, math.tan(math.radians(27.0)), 20.0
    out = np.empty((3, 3))
    bagnold_stress(_shear(g), kv, tan_a, -500.0, 10.0, out)
    assert out[0, 2] == pytest.approx(kv * g * g, rel=1e-14)          # 2.6 Pa (REFERENCE)
    for i in range(3):
        assert out[i, i] == pytest.approx(-kv * g * g / tan_a, rel=1e-14)
    eta = np.empty(1)
    equivalent_viscosity(_shear(g)[None], kv, eta)
    assert eta[0] == pytest.approx(kv * g, rel=1e-14)                 # tau / gamma_dot


def test_gasified_rule_drops_only_isotropic_part():
    l = np.diag([1.0, 0.0, 0.5]) + _shear(2.0)                         # tr D > 0
    dense, gas = np.empty((3, 3)), np.empty((3, 3))
    bagnold_stress(l, 0.1, 0.7, -1000.0, 10.0, dense)
    bagnold_stress(l, 0.1, 0.7, -3.0, 10.0, gas)
    assert abs(np.trace(gas)) < 1e-14 and np.trace(dense) < 0.0
    dev = lambda a: a - np.trace(a) / 3.0 * np.eye(3)
    assert np.allclose(dev(gas), dev(dense), rtol=1e-14)
    comp = np.empty((3, 3))
    bagnold_stress(-np.diag([1.0, 0.0, 0.5]) + _shear(2.0), 0.1, 0.7, -3.0, 10.0, comp)
    assert np.trace(comp) < 0.0                                        # compacting: kept


def test_constitutive_update_combines_parts():
    mat = P.material_from_preset("table4", e0=0.9)
    prm = P.pack(mat)
    rng = np.random.default_rng(7)
    n = 5
    sig_h = np.tile([-300.0, -200, -400, 5, 30, -4], (n, 1)) * rng.uniform(0.5, 2, (n, 1))
    l = rng.normal(size=(n, 3, 3))
    rho = rng.uniform(560.0, 600.0, n)
    dsig, sig = np.empty((n, 6)), np.empty((n, 6))
    constitutive_update(sig_h, l, rho, mat["rho_s"], prm, dsig, sig)
    ref = np.empty((n, 6))
    hypoplastic_rates(sig_h, l, mat["rho_s"] / rho - 1.0, prm, ref)
    assert np.allclose(dsig, ref, rtol=1e-14, atol=0)
    sv = np.empty((n, 6))
    bagnold_stresses(l, sig_h, prm, sv)
    assert np.allclose(sig, sig_h + sv, rtol=1e-14) and np.abs(sv).max() > 1e-3
    prm[P.I_BAGNOLD] = 0.0
    constitutive_update(sig_h, l, rho, mat["rho_s"], prm, dsig, sig)
    assert np.array_equal(sig, sig_h)


def test_max_stiffness_rate():
    prm = P.pack(P.material_from_preset("table1"))
    l = np.zeros((3, 3, 3))
    l[1, 0, 2] = 2.0
    assert max_stiffness_rate(l, prm) == pytest.approx(1220.8 * math.sqrt(2.0), rel=1e-14)


def test_p_wave_modulus_table4_k0_half():
    """constitutive_model.md §7: M = k |tr T| with k ~ 440 on unloading, ~110 on loading (I_e = 1)."""
    prm = P.pack(P.material_from_preset("table4"))
    t = np.diag([-0.5, -0.5, -1.0]) * 10.0
    m = uniaxial_modulus(t, 1.0, prm)
    assert m / 20.0 == pytest.approx(438.9, rel=1e-3)
    # loading branch along z, from eq. 3 directly
    c = [prm[i] for i in (P.I_C1, P.I_C2, P.I_C3, P.I_C4)]
    k_load = (c[0] * -2.0 + c[1] * 1.0 / -2.0 - (c[2] / -2.0 + c[3] * (1 / 9) / -2.0)) / 2.0
    assert k_load == pytest.approx(111.0, rel=1e-2)
    # c_p ~ 4 m/s at sigma_zz = -10 Pa, rho = 577 (constitutive_model.md §7)
    sig = np.array([[-5.0, -5.0, -10.0, 0, 0, 0]])
    rho = np.array([577.0])
    assert p_wave_speed_bound(sig, rho, prm) == pytest.approx(math.sqrt(438.9 * 20 / 577), rel=2e-3)
    assert math.isfinite(p_wave_speed_bound(np.zeros((1, 6)), rho, prm))
