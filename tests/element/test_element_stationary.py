import pytest

from mpigran.element.stationary import e_ss, stationary_state
from mpigran.materials.params import material_from_preset


@pytest.mark.parametrize("name,i_ss,mu", [("table4", 0.913, 0.4942), ("table1", 0.91175, None),
                                          ("collapse", 0.8853, 0.4141)])
def test_stationary_matches_spec(name, i_ss, mu):
    st = stationary_state(material_from_preset(name))
    digits = len(str(i_ss).split(".")[1])
    assert st["I_ss"] == pytest.approx(i_ss, abs=0.5 * 10 ** -digits)
    if mu is not None:
        assert st["mu_ss"] == pytest.approx(mu, abs=5e-5)


def test_table1_tau_over_p_is_reference_critical_ratio():
    assert stationary_state(material_from_preset("table1"))["tau_over_p"] == pytest.approx(0.52682, abs=5e-6)


def test_e_ss_table4_and_collapse():
    m = material_from_preset("table4")
    st = stationary_state(m)
    # docs/method/scenes.md §3: 0.8966 "at low stress"; s -> 0 gives 0.89676, s = 300 Pa 0.89664
    assert st["e_ss_low"] == pytest.approx(0.8966, abs=2e-4)
    assert e_ss(m, 300.0) == pytest.approx(0.8966, abs=1e-4)
    assert e_ss(m, 3e3) < e_ss(m, 300.0)               # falls with confinement
    assert stationary_state(material_from_preset("collapse"))["e_ss_low"] == pytest.approx(0.870, abs=5e-4)
