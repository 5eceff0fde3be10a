import math

import numpy as np
import pytest

from mpigran.materials import params as P
from mpigran.materials import presets
from mpigran.materials.voigt import from_33, from_33_array, is_tensile6, to_33, to_33_array


def test_pack_converts_units_and_indexes():
    mat = P.material_from_preset("table1", e0=0.85)
    prm = P.pack(mat)
    assert prm.shape == (P.NPARAM,)
    assert prm[P.I_P3] == pytest.approx(presets.TABLE1["p3"] * 1e-3)     # 1/kPa -> 1/Pa
    assert prm[P.I_Q3] == pytest.approx(presets.TABLE1["q3"] * 1e-3)
    assert prm[P.I_TAN_AI] == pytest.approx(math.tan(math.radians(35.0)))
    assert prm[P.I_C4] == presets.TABLE1["c4"] and prm[P.I_E0] == 0.85
    # e_crt reaches e_min at |tr T| = 1058.1 kPa (REFERENCE.md): checks the s convention
    s_star = math.log((prm[P.I_EMIN] - prm[P.I_P1]) / prm[P.I_P2]) / prm[P.I_P3]
    assert s_star == pytest.approx(1058.1e3, rel=1e-4)


def test_pack_rejects_seed_that_would_be_cut_again():
    with pytest.raises(ValueError):
        P.pack(P.material_from_preset("table1", p_seed=1e-3, p_tol=1e-2))
    with pytest.raises(KeyError):
        P.pack({"c1": 1.0})


def test_voigt_round_trip():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(3, 3))
    a = a + a.T
    v = np.empty(6)
    from_33(a, v)
    b = np.empty((3, 3))
    to_33(v, b)
    assert np.array_equal(a, b)
    assert np.allclose(to_33_array(from_33_array(a[None]))[0], a)
    assert v[4] == a[0, 2] and v[3] == a[1, 2] and v[5] == a[0, 1]


def test_is_tensile_matches_eigenvalues():
    rng = np.random.default_rng(2)
    for _ in range(500):
        a = rng.normal(size=(3, 3))
        t = -(a @ a.T) + rng.normal() * 0.3 * np.eye(3)
        v = np.empty(6)
        from_33(t, v)
        assert is_tensile6(v) == (np.linalg.eigvalsh(t)[-1] > 0.0)
