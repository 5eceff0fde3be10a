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
    mat = _mat(f"material.igs_damping={BETA}", "material.igs_m_R=2.0", "material.igs_damping_cutoff=0")
    t = np.array([[-300.0, 0.0, 20.0], [0.0, -150.0, 0.0], [20.0, 0.0, -150.0]])
    lg = np.array([[1e-3, 0.0, 4e-3], [0.0, 0.0, 0.0], [-1e-3, 0.0, -2e-3]])   # stretch + shear + spin
    h = np.diag([1.0, 0.0, -1.0]) / math.sqrt(2.0) * rho_igs * mat["igs_R"]
    s6, h6 = np.zeros((1, 6)), np.zeros((1, 6))
    from_33(t, s6[0])
    from_33(h, h6[0])
    return mat, t, lg, s6, h6


def _run(prm, mat, lg, s6, h6, sd=None):
    rho = np.array([mat["rho_s"] / 1.87])
    out_ds, out_dh, out_s = np.zeros((1, 6)), np.zeros((1, 6)), np.zeros((1, 6))
    none = np.zeros((0, 6))
    out_dsd = np.zeros((1, 6)) if sd is not None else none
    constitutive_update_igs(s6, h6, sd if sd is not None else none, lg[None], rho, mat["rho_s"], prm,
                            out_ds, out_dh, out_dsd, out_s)
    return (out_ds, out_dh, out_s) if sd is None else (out_ds, out_dh, out_s, out_dsd)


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
    # the key at its default packs 0: the jobs without it (the incline) run the old arithmetic
    incline = load_job(os.path.join(ROOT, "jobs", "incline_27_5.toml"), [])["material"]
    assert incline["intergranular_strain"] and pack(incline)[I_IGS_DAMP] == 0.0


@pytest.mark.parametrize("rho_igs", [0.0, 0.5])
def test_time_step_viscosity_bounds_the_damping_stress(rho_igs):
    """damping_viscosity bounds the damping's acoustic tensor, v . sigma_d(sym(v n)) . n / rho over
    unit n, v (the viscous P and S modes the explicit limit dt <= visc_C h^2 / nu is about)."""
    from mpigran.materials.intergranular import damping_viscosity
    mat, t, lg, s6, h6 = _state(rho_igs)
    prm = pack(mat)
    off = prm.copy()
    off[I_IGS_DAMP] = 0.0
    rho = mat["rho_s"] / 1.87
    nu = damping_viscosity(s6, h6, np.array([rho]), prm)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(300):
        n, v = rng.normal(size=3), rng.normal(size=3)
        n, v = n / np.linalg.norm(n), v / np.linalg.norm(v)
        g = np.outer(v, n)                      # velocity gradient of a mode v exp(i k n.x)
        s_on, s_off = _run(prm, mat, g, s6, h6)[2], _run(off, mat, g, s6, h6)[2]
        d6 = (s_on - s_off)[0]
        sd = np.array([[d6[0], d6[5], d6[4]], [d6[5], d6[1], d6[3]], [d6[4], d6[3], d6[2]]])
        worst = max(worst, float(v @ sd @ n) / rho)
    assert worst <= nu * (1 + 1e-9)
    assert worst > 0.5 * nu          # and is not loose by more than 2x


def test_low_passed_damping_is_a_maxwell_element():
    """igs_damping_cutoff f_c: the state sdamp enters the total stress and relaxes towards the
    instantaneous sigma_d with tau = 1 / (2 pi f_c); the wave-speed bound gains the spring share."""
    from mpigran.materials.params import I_IGS_DAMP_TAU
    from mpigran.materials.unified import p_wave_speed_bound
    mat, t, lg, s6, h6 = _state(0.0)
    inst = pack(mat)
    filt = pack(_mat(f"material.igs_damping={BETA}", "material.igs_m_R=2.0", "material.igs_damping_cutoff=100"))
    tau = 1.0 / (2.0 * math.pi * 100.0)
    assert filt[I_IGS_DAMP_TAU] == pytest.approx(tau, rel=1e-15)
    off = inst.copy()
    off[I_IGS_DAMP] = 0.0
    sigma_d = _run(inst, mat, lg, s6, h6)[2] - _run(off, mat, lg, s6, h6)[2]
    sd = np.array([[3.0, -1.0, 0.5, 0.0, 2.0, 0.0]])          # some damper state (Pa)
    ds, dh, s_f, dsd = _run(filt, mat, lg, s6, h6, sd)
    s_off = _run(off, mat, lg, s6, h6)[2]
    assert np.allclose(s_f - s_off, sd, atol=1e-12 * np.abs(s_off).max())   # the state, not sigma_d
    assert np.allclose(dsd, (sigma_d - sd) / tau, rtol=1e-9, atol=1e-9 * np.abs(sd).max() / tau)
    rho = np.array([mat["rho_s"] / 1.87])
    c_inst, c_filt = p_wave_speed_bound(s6, rho, inst), p_wave_speed_bound(s6, rho, filt)
    assert c_filt == pytest.approx(c_inst * math.sqrt(1.0 + BETA / tau), rel=1e-12)
