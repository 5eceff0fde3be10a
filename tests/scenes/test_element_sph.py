"""Issue 5 item 5: SPH element tests (imposed velocity) vs the stress point.

The SPH stress at every particle must equal a stress-point integration with the
same time scheme (predictor-corrector, same dt) to <= 1e-6 relative, interior
and across the periodic face; and the SPH block reproduces REFERENCE.md.
"""
import csv

import numpy as np
import pytest

import mpigran
from helpers import by_id, run_serial
from mpigran.jobfile import resolve_dict
from mpigran.element.loading import initial_stress, velocity_gradient
from mpigran.materials.params import pack
from mpigran.materials.unified import constitutive_update
from mpigran.materials.hypoplastic import apply_tension_cutoff
from mpigran.particles import GRANULAR

SHEAR = {"scene": {"kind": "simple_shear", "dx": 0.01, "size": 0.1, "shear_rate": 0.01, "p0": 1e5},
         "material": {"preset": "table1", "e0": 0.890, "p_seed": 1e-3, "p_tol": 1e-3},
         "time": {"t_end": 3.0},
         "output": {"fields": ["id", "x", "sigma", "sigma_h", "kind", "rho"]}}


def point_pc(job, n_steps, dt):
    """Stress-point predictor-corrector with the SPH kernels and the same dt."""
    mat, sc = job["material"], job["scene"]
    prm = pack(mat)
    rho = np.array([mat["rho_s"] / (1 + mat["e0"])])
    s = initial_stress(sc)[None, :].copy()
    ds, tot = np.zeros((1, 6)), np.zeros((1, 6))
    t = 0.0
    for _ in range(n_steps):
        s0 = s.copy()
        L = velocity_gradient(sc, t)[None]
        constitutive_update(s, L, rho, mat["rho_s"], prm, ds, tot)
        s = s0 + 0.5 * dt * ds
        apply_tension_cutoff(s, mat["p_tol"], mat["p_seed"])
        L = velocity_gradient(sc, t + 0.5 * dt)[None]
        constitutive_update(s, L, rho, mat["rho_s"], prm, ds, tot)
        s = s0 + dt * ds
        apply_tension_cutoff(s, mat["p_tol"], mat["p_seed"])
        t += dt
    L = velocity_gradient(sc, t)[None]
    constitutive_update(s, L, rho, mat["rho_s"], prm, ds, tot)
    return s[0], tot[0]


@pytest.mark.parametrize("kind", ["simple_shear", "annular_shear", "annular_loose"])
def test_sph_equals_stress_point(tmp_path, kind):
    if kind == "simple_shear":
        d = SHEAR
    else:
        # loose: C = 0.461 gasifies within 0.04 s (the gasified-particle rule of constitutive_model.md §4 is then in play)
        e0, kv = (0.908, 0.0065) if kind == "annular_shear" else (1.169, 0.0018)
        d = {"scene": {"kind": "annular_shear", "dx": 0.01, "size": 0.06, "p0": 500.0},
             "material": {"preset": "table2", "e0": e0, "k_v": kv, "p_seed": 1e-3, "p_tol": 1e-3},
             "time": {"t_end": 0.06}, "output": SHEAR["output"]}
    s = run_serial(d, tmp_path / "run")
    job = resolve_dict(d)
    snap = mpigran.open_run(tmp_path / "run")[-1]
    x, sig_h, kinds = by_id(snap, "x", "sigma_h", "kind")
    dt = s["t"] / s["steps"]
    ref_h, _ = point_pc(job, s["steps"], dt)
    g = kinds == GRANULAR
    ref33 = np.zeros((3, 3))
    for k, (a, b) in enumerate(((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))):
        ref33[a, b] = ref33[b, a] = ref_h[k]
    err = np.abs(sig_h[g] - ref33).max(axis=(1, 2)) / np.abs(ref33).max()
    # total stress too: sigma_v from the SPH L must match the point's (the gasified-particle
    # rule of constitutive_model.md §4 must not be switched by round-off in tr D)
    _, ref_tot = point_pc(job, s["steps"], dt)
    sig = by_id(snap, "sigma")[0][g]
    tot33 = np.zeros((3, 3))
    for k, (a, b) in enumerate(((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))):
        tot33[a, b] = tot33[b, a] = ref_tot[k]
    err_tot = np.abs(sig - tot33).max(axis=(1, 2)) / np.abs(tot33).max()
    print(f"{kind}: total stress max rel. error {err_tot.max():.2e}")
    assert err_tot.max() <= 1e-6
    # particles that crossed the periodic face during the run
    crossed = x[g][:, 0] < 0.02
    print(f"{kind}: {s['steps']} steps of dt {dt:.3g} s; max rel. error {err.max():.2e} "
          f"(near the periodic face: {err[crossed].max():.2e}, {crossed.sum()} particles)")
    assert crossed.sum() > 0
    assert err.max() <= 1e-6


def test_simple_shear_reference(tmp_path):
    """e0 = 0.890 against REFERENCE.md: peak 14.161 kPa at gamma 0.0078; state at gamma = 0.3."""
    d = dict(SHEAR, time={"t_end": 30.0}, output={"interval": 30.0})
    run_serial(d, tmp_path / "run")
    rows = list(csv.DictReader(open(tmp_path / "run" / "history.csv")))
    g = np.array([float(r["gamma"]) for r in rows])
    sxz = np.array([float(r["sigma_xz"]) for r in rows]) / 1e3
    k = int(np.argmax(sxz))
    last = {key: float(v) / 1e3 for key, v in rows[-1].items()}
    print(f"SPH peak {sxz[k]:.4f} kPa at gamma {g[k]:.4f}; gamma=0.3: sxz {last['sigma_xz']:.4f} "
          f"szz {last['sigma_zz']:.4f} sxx {last['sigma_xx']:.4f} syy {last['sigma_yy']:.4f} p {last['p']:.4f}")
    # Peak: sampled every d gamma = 1e-4, so the peak value is within 2e-4 relative.
    assert abs(sxz[k] - 14.161) / 14.161 < 2e-4
    assert abs(g[k] - 0.0078) <= 1.5e-4
    assert abs(g[-1] - 0.3) < 1e-9
    ref = {"sigma_xz": 3.354, "sigma_zz": -6.875, "sigma_xx": -6.828, "sigma_yy": -5.528, "p": 6.410}
    for key, v in ref.items():
        # REFERENCE gives 4 digits: agreement to its rounding (<= 1e-3 relative)
        assert abs(last[key] - v) / abs(v) < 1e-3, (key, last[key], v)
    assert sxz[-1] < 0.5 * sxz[k]          # softening (liquefaction)
