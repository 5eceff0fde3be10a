"""The validation summary: one row per scene variant at its finest completed resolution."""
from mpigran.validation.__main__ import summary_table


def _r(case, value, err, knob="dx", status="completed"):
    return {"case": case, "knob": knob, "value": value, "status": status, "error": err,
            "value_measured": 0.25, "reference": 0.2577, "wall_time_s": 10.0, "ranks": 2}


def test_one_row_per_variant_at_its_finest_dx():
    recs = [_r("theta27_5_dx10", 0.003, 0.05), _r("theta27_5_dx30", 0.001, 0.013),
            _r("theta30_dx15", 0.002, 0.02), _r("theta30_dx30", 0.001, 0.03, status="failed"),
            _r("theta27_5_dx30_chi1.0", 0.001, 0.22, knob="chi")]
    rows = summary_table({"incline": (recs, {})}).splitlines()[2:]
    assert len(rows) == 2
    assert "theta27_5_dx30)" in rows[0] and "| 0.013 |" in rows[0]
    assert "theta30_dx15)" in rows[1]          # the failed finer run is not reported as a result


def test_collapse_reference_is_the_richardson_value():
    recs = [_r("dx0.01", 0.01, 0.1), _r("dx0.004", 0.004, 0.01)]
    row = summary_table({"collapse": (recs, {"runout_richardson": 0.3372})}).splitlines()[2]
    assert "(dx0.004)" in row and "| 0.3372 |" in row
