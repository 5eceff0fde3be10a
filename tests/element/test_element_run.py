import csv

import numpy as np
import pytest

from mpigran.element.driver import CSV_HEADER, plot_element, run_element
from mpigran.materials.params import material_from_preset


def test_run_element_writes_csv_and_summary(tmp_path):
    job = dict(scene=dict(kind="annular_shear", j0=10.0, j1=20.0, t_hold=0.05, t_ramp=0.05, p0=500.0),
               material=material_from_preset("table2", e0=0.908, p_seed=1e-3, p_tol=1e-3),
               time=dict(t_end=0.2), element=dict(n_out=21), output=dict(path=str(tmp_path)))
    out = run_element(job)
    assert out["csv"] == str(tmp_path / "element.csv")
    with open(out["csv"]) as f:
        rows = list(csv.reader(f))
    assert rows[0] == CSV_HEADER and len(rows) == 22
    data = np.array(rows[1:], dtype=float)
    res = out["result"]
    assert np.allclose(data[:, 5], res["sigma"][:, 4]) and np.allclose(data[:, 1], res["gamma"])
    tr = data[:, 2] + data[:, 3] + data[:, 4]
    assert np.allclose(data[:, 6], -tr / 3.0)
    assert out["final"]["sigma_xz"] == pytest.approx(data[-1, 5])
    assert data[-1, 1] == pytest.approx(2 * (10 * 0.05 + 15 * 0.05 + 20 * 0.1))
    pytest.importorskip("matplotlib")
    files = plot_element(res, job["scene"], job["material"], str(tmp_path / "el"))
    assert len(files) == 2 and all((tmp_path / f).exists() for f in files)
