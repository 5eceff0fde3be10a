"""Small-strain damping (material.igs_damping, materials/intergranular.py): the total stress
gains beta (1 - rho^chi) m_R L:D inside the intergranular strain's elastic range, nothing once
the intergranular strain is mobilised (rho = 1: monotonic flow keeps eq. 3), and nothing with
the key off (the same arithmetic as before, to the bit)."""
import math
import os

import numpy as np
import pytest

from mpigran.jobfile.load import load_job
from mpigran.materials.params import I_IGS_DAMP, pack
from mpigran.materials.unified import constitutive_update_igs
from mpigran.materials.voigt import from_33

BETA = 1e-4
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _mat(*sets):
    return load_job(os.path.join(ROOT, "jobs", "collapse_coarse.toml"), list(sets))["material"]


def _state(rho_igs):
    mat = _mat(f"material.igs_damping={BETA}", "material.igs_m_R=2.0")
    t = np.array([[-300.0, 0.0, 20.0], [0.0, -150.0, 0.0], [20.0, 0.0, -150.0]])
    lg = np.array([[1e-3, 0.0, 4e-3], [0.0, 0.0, 0.0], [-1e-3, 0.0, -2e-3]])   # stretch + shear + spin
    h = np.diag([1.0, 0.0, -1.0]) / math.sqrt(2.0) * rho_igs * mat["igs_R"]
    s6, h6 = np.zeros((1, 6)), np.zeros((1, 6))
    from_33(t, s6[0])
    from_33(h, h6[0])
    return mat, t, lg, s6, h6


def _run(prm, mat, lg, s6, h6):
    rho = np.array([mat["rho_s"] / 1.87])
    out_ds, out_dh, out_s = np.zeros((1, 6)), np.zeros((1, 6)), np.zeros((1, 6))
    constitutive_update_igs(s6, h6, lg[None], rho, mat["rho_s"], prm, out_ds, out_dh, out_s)
    return out_ds, out_dh, out_s


@pytest.mark.parametrize("rho_igs", [0.0, 0.5])
def test_damping_stress_is_the_rayleigh_stress_of_the_elastic_tangent(rho_igs):
    mat, t, lg, s6, h6 = _state(rho_igs)
    prm = pack(mat)
    off = prm.copy()
    off[I_IGS_DAMP] = 0.0
    ds_on, dh_on, s_on = _run(prm, mat, lg, s6, h6)
    ds_off, dh_off, s_off = _run(off, mat, lg, s6, h6)
    assert np.array_equal(ds_on, ds_off) and np.array_equal(dh_on, dh_off)   # rates unchanged
    d = 0.5 * (lg + lg.T)                                    # no spin in sigma_d
    tr = np.trace(t)
    ld = mat["c1"] * tr * d + mat["c2"] * np.sum(t * d) * t / tr
    expect = BETA * (1.0 - rho_igs ** mat["igs_chi"]) * mat["igs_m_R"] * ld
    got = np.zeros((1, 6))
    from_33(expect, got[0])
    # s_on - s_off cancels stresses of ~300 Pa: round-off 1e-12 of them
    assert np.allclose(s_on - s_off, got, rtol=1e-9, atol=1e-12 * np.abs(s_off).max())
    assert np.abs(got).max() > 1e-3                          # a stress that matters (Pa)
    # dissipative: sigma_d : D > 0
    assert np.sum(expect * d) > 0.0


def test_no_damping_once_mobilised_and_bitwise_off():
    mat, t, lg, s6, h6 = _state(1.0)
    prm = pack(mat)
    off = prm.copy()
    off[I_IGS_DAMP] = 0.0
    assert np.array_equal(_run(prm, mat, lg, s6, h6)[2], _run(off, mat, lg, s6, h6)[2])
    # the key at its default packs 0: the jobs without it run the old arithmetic
    assert pack(_mat())[I_IGS_DAMP] == 0.0


@pytest.mark.parametrize("rho_igs", [0.0, 0.5])
def test_time_step_viscosity_bounds_the_damping_stress(rho_igs):
    """damping_viscosity bounds |sigma_d| / (rho |D|) over random D at the state (the explicit
    viscous limit dt <= visc_C h^2 / nu must hold for any strain rate)."""
    from mpigran.materials.intergranular import damping_viscosity
    mat, t, lg, s6, h6 = _state(rho_igs)
    prm = pack(mat)
    off = prm.copy()
    off[I_IGS_DAMP] = 0.0
    rho = mat["rho_s"] / 1.87
    nu = damping_viscosity(s6, h6, np.array([rho]), prm)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(200):
        g = rng.normal(size=(3, 3))
        s_on, s_off = _run(prm, mat, g, s6, h6)[2], _run(off, mat, g, s6, h6)[2]
        diff = (s_on - s_off)[0]
        nd = math.sqrt(float(np.sum(diff[:3] ** 2) + 2 * np.sum(diff[3:] ** 2)))
        d = 0.5 * (g + g.T)
        worst = max(worst, nd / (rho * np.linalg.norm(d)))
    assert worst <= nu * (1 + 1e-9)
    assert worst > 0.3 * nu          # and is not loose by more than ~3x
