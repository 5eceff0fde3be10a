"""Observed order of the time integrators (issue 3 item 6)."""
import numpy as np
import pytest

from helpers import run_serial
from mpigran.integrators import SCHEMES, evolved_fields
from mpigran.particles import Particles


def _oscillator_error(scheme, n_steps, omega=2.0, T=1.0):
    """Harmonic oscillator x'' = -omega^2 x through the integrator's field machinery."""
    p = Particles(2, ["v", "dv", "x0", "v0"])
    p.append_owned({"id": np.array([0]), "x": np.array([[1.0, 0.0]]), "v": np.zeros((1, 2))})
    fields = evolved_fields(p, ["x", "v"])

    def evaluate(t):
        p.owned("dv")[...] = -omega ** 2 * p.owned("x")

    dt = T / n_steps
    t = 0.0
    for _ in range(n_steps):
        SCHEMES[scheme](p, fields, dt, t, evaluate, lambda t: None)
        t += dt
    return abs(p.owned("x")[0, 0] - np.cos(omega * T))


@pytest.mark.parametrize("scheme", ["predictor_corrector", "kick_drift_kick"])
def test_oscillator_order(scheme):
    errs = [_oscillator_error(scheme, n) for n in (50, 100, 200, 400)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print(scheme, "errors", errs, "orders", orders)
    assert np.all(orders > 1.9)


ELASTIC = {
    "scene": {"kind": "elastic_pulse", "dx": 0.01, "h_over_dx": 1.5, "length": 0.5, "width": 0.06,
              "amplitude": 1e-3, "pulse_width": 0.06},
    "material": {"preset": "elastic", "E": 1e6, "nu": 0.3, "rho": 1000.0},
    "numerics": {"alpha_av": 0.0, "c": 40.0, "chi": 1.0},
    "time": {"t_end": 0.0036},
    "output": {"interval": 0.0036, "fields": ["id", "x", "v", "sigma"]},
}


@pytest.mark.parametrize("scheme", ["predictor_corrector", "kick_drift_kick"])
def test_sph_elastic_pulse_order(tmp_path, scheme):
    """Fixed-dt SPH runs of the elastic pulse: error vs a dt/8 reference falls as dt^2."""
    import mpigran
    from helpers import by_id, job_dict
    dts = [2e-4, 1e-4, 5e-5, 1.25e-5]
    v = []
    for k, dt in enumerate(dts):
        d = job_dict(ELASTIC, numerics={"dt": dt, "integrator": scheme})
        run_serial(d, tmp_path / f"r{k}")
        snap = mpigran.open_run(tmp_path / f"r{k}")[-1]
        v.append(by_id(snap, "v")[0][:, 0])
    err = [np.max(np.abs(v[k] - v[-1])) for k in range(3)]
    orders = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    print(scheme, "errors", err, "orders", orders)
    assert np.all(orders > 1.9)
