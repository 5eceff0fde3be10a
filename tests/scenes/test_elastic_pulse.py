"""Issue 3 item 5/9: a compression pulse travels at sqrt((K + 4G/3)/rho) within 2 %, in 2-D and 3-D."""
import numpy as np
import pytest

import mpigran
from helpers import run_serial


def pulse_speed(run_dir, dx, length):
    run = mpigran.open_run(run_dir)
    peaks = []
    nb = int(round(length / dx))
    for i in range(len(run)):
        s = run[i]
        x, v = s["x"][:, 0], s["v"][:, 0]
        b = np.floor(x / dx).astype(int) % nb
        vb = np.bincount(b, v, minlength=nb) / np.maximum(np.bincount(b, minlength=nb), 1)
        xb = (np.arange(nb) + 0.5) * dx
        k = int(np.argmax(vb))
        a2, a1, _ = np.polyfit(xb[k - 2:k + 3], vb[k - 2:k + 3], 2)   # sub-cell peak
        peaks.append(-a1 / (2 * a2))
    return np.polyfit(run.times, peaks, 1)[0]


@pytest.mark.parametrize("dim,dx,length,width", [(2, 0.005, 1.0, 0.04), (3, 0.01, 1.0, 0.06)])
def test_pulse_speed(tmp_path, dim, dx, length, width):
    E, nu, rho = 1e6, 0.3, 1000.0
    K, G = E / (3 * (1 - 2 * nu)), E / (2 * (1 + nu))
    c_p = np.sqrt((K + 4 * G / 3) / rho)
    t_end = 0.4 * length / c_p
    d = {"scene": {"kind": "elastic_pulse", "dim": dim, "dx": dx, "h_over_dx": 1.5,
                   "length": length, "width": width, "amplitude": 1e-3, "pulse_width": 0.1},
         "material": {"preset": "elastic", "E": E, "nu": nu, "rho": rho},
         "numerics": {"alpha_av": 0.0, "c": 40.0, "chi": 0.3},
         "time": {"t_end": t_end},
         "output": {"interval": t_end / 5, "fields": ["id", "x", "v"]}}
    s = run_serial(d, tmp_path / "run")
    c = pulse_speed(tmp_path / "run", dx, length)
    print(f"dim {dim}: measured {c:.4f} m/s, theory {c_p:.4f} m/s, error {100 * (c / c_p - 1):+.2f} %, "
          f"{s['steps']} steps, {s['particles']} particles")
    assert abs(c / c_p - 1) < 0.02
