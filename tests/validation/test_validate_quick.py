"""Issue 8 item 4: the quick validation variants assert bounds that could fail.

- incline: the L2 error against the model-consistent profile decreases from the coarsest to
  the finest resolution (the observed order is printed, not asserted);
- collapse: the final run-out changes by less than 5 % between the two finest resolutions;
- element: SPH sigma_xz at gamma = 0.3 within 1e-4 of the stress-point driver at the finest
  strain increment, and within REFERENCE.md's rounding (3.354 kPa, 1.5e-4) of the table.
"""
import pytest

from mpigran.validation.study import study

pytestmark = pytest.mark.mpi
RUNOUT_CHANGE_MAX = 0.05


def test_incline_error_decreases(tmp_path):
    recs, res = study("incline", True, str(tmp_path / "runs"), str(tmp_path / "docs"))
    errs = res["theta27_5_errors_coarse_to_fine"]
    print("incline quick errors (coarse -> fine):", errs, "order", res["theta27_5_observed_order"])
    assert all(r["status"] == "completed" for r in recs)
    assert errs[-1] < errs[0]
    assert (tmp_path / "docs" / "incline" / "data.csv").exists()


def test_collapse_runout_converges(tmp_path):
    recs, res = study("collapse", True, str(tmp_path / "runs"), str(tmp_path / "docs"))
    print("collapse quick:", res)
    assert res["runout_change_two_finest"] < RUNOUT_CHANGE_MAX
    # issue 20 item 5: the finest case's particles beside the plots
    assert "![particles: dx0.004](particles.png)" in (tmp_path / "docs" / "collapse" / "README.md").read_text()


def test_element_matches_reference(tmp_path):
    recs, res = study("element", True, str(tmp_path / "runs"), str(tmp_path / "docs"))
    fine = min((r for r in recs if r["knob"] == "dgamma"), key=lambda r: r["value"])
    print("element quick:", res)
    assert fine["error"] < 1e-4
    assert abs(fine["value_measured"] - 3354.0) / 3354.0 < 1.5e-4
