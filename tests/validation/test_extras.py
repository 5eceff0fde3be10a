"""Secondary metrics of the validation report: REFERENCE.md rows, the incline stress profiles,
the collapse height's extrapolation and the comparison against the paper's chi = 0.05."""
import math

import pytest

from mpigran.analysis.plotting import write_csv
from mpigran.validation import cases as C
from mpigran.validation.study import analyse, richardson


def test_element_rows_are_compared_with_reference_md():
    case = {"job": "jobs/simple_shear_e0890.toml"}
    summ = {"measured": {"sph_peak_sigma_xz": 14161.0 * 1.001, "sph_final": {"sigma_xz": 3354.0},
                         "sph_final_p": 6410.0 * 0.99}}
    ex = C.extras("element", case, summ, "", {})
    assert ex["peak sigma_xz (Pa) vs REFERENCE.md"][2] == pytest.approx(1e-3)
    assert ex["sigma_xz (Pa) vs REFERENCE.md"][2] == 0.0
    assert ex["p (Pa) vs REFERENCE.md"][2] == pytest.approx(1e-2)
    annular = C.extras("element", {"job": "jobs/annular_C0524.toml"},
                       {"measured": {"sph_at_t_hold": {"sigma_h_xz": 36.78, "sigma_h_zz": -83.724}}}, "", {})
    assert set(annular) == {"sigma_h_xz (Pa) vs REFERENCE.md", "sigma_h_zz (Pa) vs REFERENCE.md"}


@pytest.mark.parametrize("perturb", [0.0, 0.02])
def test_incline_stress_profiles_against_equilibrium(tmp_path, perturb):
    H, rho, g, th = 0.03, 577.0, 9.81, math.radians(27.5)
    z = [(k + 0.5) * 0.001 for k in range(30)]
    szz = [-(1 + perturb) * rho * g * math.cos(th) * (H - zi) for zi in z]
    sxz = [rho * g * math.sin(th) * (H - zi) for zi in z]
    write_csv(str(tmp_path / "profile.csv"), ["z", "sigma_zz", "sigma_xz"], zip(z, szz, sxz))
    # layer mean speed: rising, steady from 1.7 s, the final snapshot written twice
    t = [0.1 * k for k in range(31)] + [3.0 + 4e-12]
    v = [min(tk, 1.7) * 0.1 for tk in t]
    write_csv(str(tmp_path / "mean_velocity.csv"), ["t", "mean_vx"], zip(t, v))
    summ = {"measured": {"settled_height_m": H, "mean_density": rho, "surface_speed_sph": 0.25,
                         "surface_speed_paper": 0.34, "L2_error_paper": 0.18, "steady_reached": True,
                         "t_steady_s": 1.7}}
    ex = C.extras("incline", {}, summ, str(tmp_path), {"scene": {"theta_deg": 27.5, "g": g}})
    e_zz = ex["sigma_zz(z) vs rho g cos(theta) (H - z); error: L2 / base"][2]
    e_xz = ex["sigma_xz(z) vs rho g sin(theta) (H - z); error: L2 / base"][2]
    assert e_xz == pytest.approx(0.0, abs=1e-12)
    # the L2 over the layers of a 2 % scaling, relative to the base value: 2 % x rms((H - z)/H)
    rms = math.sqrt(sum(((H - zi) / H) ** 2 for zi in z) / len(z))
    assert e_zz == pytest.approx(perturb * rms, rel=1e-9, abs=1e-12)
    assert ex["time to steady state (s)"][0] == pytest.approx(1.7)
    assert ex["layer mean speed at 3 s (m/s)"][0] == pytest.approx(0.17)


def test_incline_decaying_layer_has_no_steady_time(tmp_path):
    # 26 deg: creep decaying by ~1 % per snapshot; a duplicated final snapshot must not look steady
    t = [0.1 * k for k in range(31)] + [3.0 + 4e-12]
    v = [0.03 * 0.99 ** (10 * tk) for tk in t]
    write_csv(str(tmp_path / "mean_velocity.csv"), ["t", "mean_vx"], zip(t, v))
    ex = C.extras("incline", {}, {"measured": {}}, str(tmp_path), {"scene": {"theta_deg": 26.0, "g": 9.81}})
    assert ex["time to steady state (s)"][0] is None
    assert ex["layer mean speed at 1 s (m/s)"][0] == pytest.approx(0.03 * 0.99 ** 10)


def _collapse(case, dx, runout, height, chi=None, knob="dx"):
    return {"case": case, "knob": knob, "value": dx if knob == "dx" else chi, "status": "completed",
            "value_measured": runout, "error": None, "wall_time_s": 1.0, "chi": chi or 1.0,
            "extras": {"height at the wall (m)": (height, None, None)}}


def test_collapse_height_extrapolated_and_chi_compared_with_the_paper():
    # run-out and height converge at first order towards 0.30 m and 0.09 m
    recs = [_collapse(f"dx{dx:g}", dx, 0.30 + 2.0 * dx, 0.09 - 0.5 * dx) for dx in (0.008, 0.004, 0.002)]
    recs += [_collapse("dx0.008_chi0.05", 0.008, 0.316, 0.0861, chi=0.05, knob="chi")]
    res = analyse("collapse", recs)
    assert res["runout_richardson"] == pytest.approx(0.30)
    assert res["height_richardson"] == pytest.approx(0.09)
    assert recs[-2]["extras"]["height at the wall (m)"][2] == pytest.approx(0.001 / 0.09)
    change = res["dx0.008 interval 100: change_vs_chi0.05"]
    assert change["0.05"] == 0.0 and change["1.0"] == pytest.approx(0.0, abs=1e-12)   # 0.316 both


def test_richardson_none_without_monotone_sequence():
    assert richardson([0.01, 0.005, 0.004], [0.343, 0.334, 0.337])[1] is None
